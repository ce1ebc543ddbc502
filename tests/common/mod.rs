//! Shared test helpers: the CPU reference of every filter, image
//! comparison, and a validating GPU context.
#![allow(dead_code)]

pub mod bin;
pub mod display;
pub mod reference;

use npr_ar::frame::Frame;
use npr_ar::gpu::{Context, ContextOptions};

/// A context with validation and synchronization validation on.
pub fn validating_context() -> Context {
    Context::new(&ContextOptions {
        validate: true,
        ..Default::default()
    })
    .expect("Vulkan context (lavapipe)")
}

/// The same device with `shaderInt64` left off, as on devices without it,
/// and with maxStorageBufferRange lowered to `range` bytes.
pub fn validating_context_without_int64(range: Option<u32>) -> Context {
    Context::new(&ContextOptions {
        validate: true,
        no_int64: true,
        storage_range_cap: range,
        ..Default::default()
    })
    .expect("Vulkan context (lavapipe)")
}

/// Destroys the context, asserting zero validation messages and no leaks.
pub fn finish(ctx: Context) {
    if let Err(e) = ctx.finish_checked() {
        panic!("{e}");
    }
}

/// Per-channel comparison statistics of two frames.
#[derive(Debug)]
pub struct Diff {
    pub max: u8,
    /// Pixels where any channel differs.
    pub differing_pixels: usize,
    /// Pixels where any channel differs by more than one 8-bit step.
    pub beyond_one: usize,
    pub pixels: usize,
}

pub fn diff(a: &Frame, b: &Frame) -> Diff {
    assert_eq!(
        (a.width, a.height),
        (b.width, b.height),
        "frame sizes differ"
    );
    let mut max = 0u8;
    let mut differing = 0;
    let mut beyond_one = 0;
    for (pa, pb) in a.rgba.chunks_exact(4).zip(b.rgba.chunks_exact(4)) {
        let d = pa
            .iter()
            .zip(pb)
            .map(|(x, y)| x.abs_diff(*y))
            .max()
            .unwrap();
        max = max.max(d);
        if d > 0 {
            differing += 1;
        }
        if d > 1 {
            beyond_one += 1;
        }
    }
    Diff {
        max,
        differing_pixels: differing,
        beyond_one,
        pixels: a.rgba.len() / 4,
    }
}

/// Writes actual and difference images next to the target dir for failures.
pub fn dump_failure(name: &str, actual: &Frame, expected: &Frame) {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("failures");
    let _ = std::fs::create_dir_all(&dir);
    let save = |f: &Frame, suffix: &str| {
        let img = image::RgbaImage::from_raw(f.width, f.height, f.rgba.clone()).unwrap();
        let _ = img.save(dir.join(format!("{name}-{suffix}.png")));
    };
    save(actual, "actual");
    save(expected, "expected");
    let mut d = actual.clone();
    for (o, (x, y)) in d.rgba.chunks_exact_mut(4).zip(
        actual
            .rgba
            .chunks_exact(4)
            .zip(expected.rgba.chunks_exact(4)),
    ) {
        for k in 0..3 {
            o[k] = x[k].abs_diff(y[k]).saturating_mul(32);
        }
        o[3] = 255;
    }
    save(&d, "difference");
    eprintln!(
        "wrote {}/{name}-{{actual,expected,difference}}.png",
        dir.display()
    );
}
