//! SPIR-V compiled from `glsl/` by build.rs.
#![forbid(unsafe_code)]

include!(concat!(env!("OUT_DIR"), "/shaders.rs"));

/// The SPIR-V bytes of module `name` (`mean.compute_buffer`, `fullscreen.vert`).
pub fn spirv(name: &str) -> Option<&'static [u8]> {
    SHADERS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, b)| *b)
        .or_else(|| crate::filters::user::module(name))
}
