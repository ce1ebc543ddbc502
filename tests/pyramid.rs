//! Pyramid blocks (`scale = 0.5 | 0.25`): against the CPU reference (box
//! down, the block, joint bilateral up) on every path, and their quality
//! against the same steps at full resolution. Validation on.
mod common;

use common::{diff, dump_failure, finish, reference, validating_context};
use npr_ar::bench::pyramid::{cases, psnr, ssim};
use npr_ar::demo;
use npr_ar::filters::{at_full_resolution, FilterChain, PathChoice};
use npr_ar::frame::Frame;
use npr_ar::style::{Precision, Step, Style};

fn gpu_run(ctx: &npr_ar::gpu::Context, steps: &[Step], path: PathChoice, input: &Frame) -> Frame {
    let mut chain = FilterChain::from_steps(ctx, steps, Precision::Rgba8, path).unwrap();
    let mut out = Frame::new(1, 1);
    chain.run(ctx, input, &mut out).unwrap();
    out
}

#[test]
fn pyramid_blocks_match_their_reference_on_every_path() {
    let ctx = validating_context();
    let cases = [
        (
            "[[pre]]\nfilter = \"snn\"\niterations = 3\nscale = 0.5\n[[pre]]\nfilter = \"mean\"\nscale = 0.5\n[[pre]]\nfilter = \"sobel\"\n",
            demo::scene(640, 480, 3.0, 11),
        ),
        (
            "[[pre]]\nfilter = \"mean\"\niterations = 2\nscale = 0.25\n[[pre]]\nfilter = \"bilateral\"\nscale = 0.5\n",
            demo::scene(317, 239, 2.0, 5),
        ),
    ];
    for (toml, input) in cases {
        let steps = Style::parse(toml, "test.toml").unwrap().pre;
        let expected = reference::run(&input, &steps);
        for path in [
            PathChoice::ComputeBuffer,
            PathChoice::ComputeImage,
            PathChoice::Fragment,
        ] {
            let actual = gpu_run(&ctx, &steps, path, &input);
            let d = diff(&actual, &expected);
            eprintln!("{path:?}: {d:?}");
            // exp() in the up pass's weights: a value near an 8-bit rounding
            // boundary may land one step off (Sobel may widen that to ink).
            let fraction = d.beyond_one as f64 / d.pixels as f64;
            let differing = d.differing_pixels as f64 / d.pixels as f64;
            if fraction > 0.001 || differing > 0.01 {
                dump_failure(&format!("pyramid-{path:?}"), &actual, &expected);
                panic!("{toml} on {path:?}: {d:?}");
            }
        }
    }
    finish(ctx);
}

/// The built-in styles with scaled steps stay within 30 dB PSNR of the same
/// steps at full resolution (the thesis' smoothing at 0.5 is reported: its
/// Sobel edges move by a pixel, which PSNR punishes).
#[test]
fn pyramid_results_stay_close_to_full_resolution() {
    let ctx = validating_context();
    let input = demo::scene(640, 480, 3.0, 1);
    for (label, steps) in cases().unwrap() {
        let full = at_full_resolution(&steps);
        let a = gpu_run(&ctx, &full, PathChoice::Auto, &input);
        let b = gpu_run(&ctx, &steps, PathChoice::Auto, &input);
        let (p, s) = (psnr(&b, &a), ssim(&b, &a));
        eprintln!("{label}: PSNR {p:.1} dB, SSIM {s:.3}");
        if !label.starts_with("thesis") {
            assert!(p >= 30.0, "{label}: {p:.1} dB");
        }
    }
    finish(ctx);
}
