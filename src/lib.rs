//! npr-ar: non-photorealistic rendering of video (and, later, AR scenes) on
//! Vulkan, after the 2007 thesis "Augmented Reality und Non-Photorealistic
//! Rendering". See README.md.

// Links the static glslang archives shaderc needs (user GLSL filters).
extern crate glslang_static;

pub mod alloc;
pub mod app;
pub mod bench;
pub mod calibrate;
pub mod capture;
pub mod demo;
pub mod filters;
pub mod frame;
pub mod gpu;
pub mod io;
pub mod limits;
pub mod live;
pub mod outputs;
pub mod page;
pub mod priority;
pub mod sandbox;
pub mod scene;
pub mod shaders;
pub mod style;
pub mod tracking;
