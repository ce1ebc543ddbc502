//! Camera capture, plain CPU code (never touches Vulkan): frames cross from
//! the capture thread to the renderer as owned buffers through a bounded
//! ring that always hands out the newest frame.
#![forbid(unsafe_code)]

pub mod convert;
pub mod demo;
pub mod file;
pub mod ring;
pub mod source;
pub mod v4l2;
