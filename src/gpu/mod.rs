//! The Vulkan layer: the only module with `unsafe`.
//!
//! Design notes
//! - One [`Context`] owns the instance, device, queue, allocator and the
//!   validation messenger. Every other object ([`Buffer`], [`Image`],
//!   [`Pipeline`], ...) has exactly one owner and is released when dropped
//!   (pipelines and their layouts are shared, `Arc`s from the context's
//!   store, and released when the last goes; see `store`):
//!   it goes to a queue keyed by the submissions' fences and is destroyed
//!   once every frame submitted before the drop has finished (`retire`). So
//!   an owner may drop anything at any time, with no wait and no way to
//!   free what a frame in flight still uses. The window [`Presenter`] is the
//!   exception: it waits for the queue and goes at once (before its window).
//! - At the end, `Context` waits for the device, destroys what was dropped
//!   and checks gpu-allocator's report: a live allocation is a leak and is
//!   reported as an error, as is an object dropped after its context.
//! - With validation on, `VK_LAYER_KHRONOS_validation` runs with
//!   synchronization validation; every warning or error is counted and
//!   printed, and callers (tests, the CLI) fail on any.
//! - Barriers are spelled with [`Access`] kinds, one table mapping each to
//!   (stage, access, layout).
//! - Everything gets a debug name.

mod commands;
mod context;
mod frame;
mod pipeline;
mod present;
mod resources;
mod retire;
mod store;

pub use ash::vk;
pub use commands::{Access, Barrier, CommandStream, Recorder, TimestampPool};
pub use context::{
    list_devices, Context, ContextOptions, DeviceInfo, ListedDevice, ValidationReport,
};
pub use frame::{
    FrameCounters, FrameLoop, FrameRecorder, Label, Mark, PassTime, RoundTrip, SyncState,
    PICTURE_USAGE, STATS_RESERVE,
};
pub use gpu_allocator::MemoryLocation;
pub use pipeline::{
    Binding, DepthTest, DescriptorPool, GraphicsPipelineDesc, Pipeline, PipelineLayout,
};
pub use present::{fit_rect, Acquired, PresentMode, PresentOutcome, Presenter};
pub use resources::{Buffer, BufferView, Image};
pub use store::{PipelineId, KEEP_UNUSED};

/// Errors of the Vulkan layer.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("cannot load the Vulkan library ({0}); install libvulkan1 and a driver (mesa-vulkan-drivers)")]
    Loader(String),
    // The VkResult's name (ERROR_DEVICE_LOST) and ash's description of it.
    #[error("{call} failed: {result:?} ({result})")]
    Vulkan {
        call: &'static str,
        result: vk::Result,
    },
    #[error("no usable Vulkan device: {0}")]
    NoDevice(String),
    #[error("the validation layer VK_LAYER_KHRONOS_validation is not installed (apt-get install vulkan-validationlayers)")]
    NoValidationLayer,
    #[error("GPU memory allocation failed for {name}: {source}")]
    Allocation {
        name: String,
        source: gpu_allocator::AllocationError,
    },
    #[error("missing SPIR-V module {0}")]
    MissingShader(String),
    #[error("{0}")]
    Unsupported(String),
    /// A leak or a validation message found at the end of a run.
    #[error("{0}")]
    Teardown(String),
    #[error("the GPU did not finish a submission within {0:.0} s: a style's GLSL filter that never ends, or work too large for this device (--gpu-timeout sets the limit, 0 for none)")]
    Hung(f64),
}

pub type Result<T> = std::result::Result<T, GpuError>;

/// Maps a `VkResult` to our error, naming the call.
pub(crate) fn check<T>(call: &'static str, r: ash::prelude::VkResult<T>) -> Result<T> {
    r.map_err(|result| GpuError::Vulkan { call, result })
}

#[cfg(test)]
mod tests {
    #[test]
    fn vulkan_errors_keep_their_vkresult() {
        let e = super::check::<()>("vkQueueSubmit", Err(ash::vk::Result::ERROR_DEVICE_LOST))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("vkQueueSubmit failed: ERROR_DEVICE_LOST"),
            "{e}"
        );
    }
}
