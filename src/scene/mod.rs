//! Virtual objects: glTF models, the bundled models, camera and light, and
//! the object renderer (toon, Gooch, Phong; two-pass silhouettes).
#![forbid(unsafe_code)]

pub mod camera;
pub mod contour;
pub mod gltf_io;
pub mod layout;
pub mod mesh;
pub mod models;
pub mod renderer;
