//! The filter chain: a style's steps expanded into passes and run on the GPU
//! over ping-pong storage.
#![forbid(unsafe_code)]

pub mod camera;
mod chain;
pub mod history;
pub mod registry;

pub use chain::{ExecPath, FilterChain, FilterError, FrameTiming, Pass, PathChoice};
