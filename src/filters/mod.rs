//! The filter chain: a style's steps expanded into passes and run on the GPU
//! over ping-pong storage.
#![forbid(unsafe_code)]

pub mod camera;
mod chain;
pub mod history;
mod pyramid;
pub mod registry;
mod temporal;
pub mod user;
pub mod video_out;

pub use chain::{ExecPath, FilterChain, FilterError, FrameTiming, Pass, PathChoice};

use registry::{FilterSpec, MAX_SLOTS};

/// Intermediate precision of a chain's targets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, clap::ValueEnum)]
pub enum Precision {
    /// 8-bit UNORM intermediates, as the thesis' framebuffer copies.
    Rgba8,
    /// Half-float intermediates: no rounding between passes.
    Rgba16f,
}

/// One filter step: a filter iterated `iterations` times with resolved
/// parameters.
#[derive(Clone, Debug)]
pub struct Step {
    pub filter: &'static FilterSpec,
    pub iterations: u32,
    /// Parameter values in the slots the shader reads as `P(i)`.
    pub params: [f32; MAX_SLOTS],
    /// Resolution the step runs at: 1, 0.5 or 0.25 (consecutive steps with
    /// the same scale below 1 form one block: down once, up once).
    pub scale: f32,
}

/// The same steps, every one at full resolution (a block's own chain, and
/// the baseline a pyramid is measured against).
pub fn at_full_resolution(steps: &[Step]) -> Vec<Step> {
    steps
        .iter()
        .map(|s| Step {
            scale: 1.0,
            ..s.clone()
        })
        .collect()
}
