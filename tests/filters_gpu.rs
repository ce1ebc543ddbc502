//! GPU filters against the CPU reference, every execution path, under
//! validation with synchronization validation.
mod common;

use common::{diff, dump_failure, finish, reference, validating_context};
use npr_ar::demo;
use npr_ar::filters::{ExecPath, FilterChain, PathChoice};
use npr_ar::frame::Frame;
use npr_ar::style::{Precision, Style};

const PATHS: [PathChoice; 3] = [
    PathChoice::ComputeBuffer,
    PathChoice::ComputeImage,
    PathChoice::Fragment,
];

fn steps(toml: &str) -> Vec<npr_ar::style::Step> {
    Style::parse(toml, "test.toml").unwrap().pre
}

fn gpu_run(
    ctx: &npr_ar::gpu::Context,
    steps: &[npr_ar::style::Step],
    path: PathChoice,
    input: &Frame,
) -> Frame {
    let mut chain = FilterChain::from_steps(ctx, steps, Precision::Rgba8, path).unwrap();
    let mut out = Frame::new(1, 1);
    chain.run(ctx, input, &mut out).unwrap();
    drop(chain);
    out
}

/// Compares every path with the reference; `max_diff` per channel, and at
/// most `max_fraction` of pixels may differ at all.
fn check(name: &str, toml: &str, input: &Frame, max_diff: u8, max_fraction: f64) {
    let allowed = format!("allowed max {max_diff}, fraction {max_fraction}");
    check_by(name, toml, input, &allowed, |d| {
        d.max <= max_diff && d.differing_pixels as f64 <= max_fraction * d.pixels as f64
    });
}

/// Every path against the reference, accepted by `ok` (described by
/// `allowed` in the failure).
fn check_by(
    name: &str,
    toml: &str,
    input: &Frame,
    allowed: &str,
    ok: impl Fn(&common::Diff) -> bool,
) {
    let ctx = validating_context();
    let s = steps(toml);
    let expected = reference::run(input, &s);
    for path in PATHS {
        let actual = gpu_run(&ctx, &s, path, input);
        let d = diff(&actual, &expected);
        if !ok(&d) {
            dump_failure(&format!("{name}-{path:?}"), &actual, &expected);
            panic!("{name} on {path:?}: {d:?} ({allowed})");
        }
        eprintln!(
            "{name} {path:?}: max diff {} on {} of {} pixels, {} beyond one",
            d.max, d.differing_pixels, d.pixels, d.beyond_one
        );
    }
    finish(ctx);
}

fn scene() -> Frame {
    demo::scene(640, 480, 3.0, 11)
}

#[test]
fn mean_single_pass_is_exact() {
    check("mean", "[[pre]]\nfilter = \"mean\"\n", &scene(), 0, 0.0);
}

#[test]
fn snn_single_pass_is_exact() {
    check("snn", "[[pre]]\nfilter = \"snn\"\n", &scene(), 0, 0.0);
}

#[test]
fn sobel_masks_agree_for_every_background() {
    for bg in ["image", "white", "paper"] {
        let toml = format!("[[pre]]\nfilter = \"sobel\"\nthreshold = 0.3\nbackground = \"{bg}\"\n");
        check(&format!("sobel-{bg}"), &toml, &scene(), 255, 0.001);
    }
}

#[test]
fn thicken_after_sobel_matches() {
    let toml = "[[pre]]\nfilter = \"sobel\"\nbackground = \"white\"\n[[pre]]\nfilter = \"thicken\"\niterations = 2\n";
    check("thicken", toml, &scene(), 255, 0.001);
}

#[test]
fn toon_and_gooch_colouring_match() {
    // The palette's 0.9 * 255 = 229.5 and 0.3 * 255 = 76.5 sit on a rounding
    // tie that the GPU's unorm conversion and the reference's f32 round may
    // break differently: 1 LSB, on the toon colours only.
    check(
        "toon",
        "[[pre]]\nfilter = \"toon\"\ncolor1 = [0.9, 0.6, 0.2]\ncolor2 = [0.5, 0.3, 0.1]\n",
        &scene(),
        1,
        1.0,
    );
    check("gooch", "[[pre]]\nfilter = \"gooch\"\n", &scene(), 0, 0.0);
}

#[test]
fn iterated_mean_is_exact() {
    // Each pass rounds half-up in integer steps on both sides.
    check(
        "mean-x10",
        "[[pre]]\nfilter = \"mean\"\niterations = 10\n",
        &scene(),
        0,
        0.0,
    );
}

#[test]
fn iterated_snn_is_exact() {
    // Ties are decided at half an 8-bit step and the mean of the picks is
    // rounded like the mean filter's, so nothing drifts over iterations.
    check(
        "snn-x10",
        "[[pre]]\nfilter = \"snn\"\niterations = 10\n",
        &scene(),
        0,
        0.0,
    );
}

#[test]
fn odd_tiny_and_large_sizes() {
    let ctx = validating_context();
    // Two and three iterations: the compute-buffer path fuses pairs, whose
    // intermediate rows clamp at every border of these sizes; Gooch is
    // pointwise, so its two iterations run as two passes.
    let s = steps(
        "[[pre]]\nfilter = \"mean\"\niterations = 2\n[[pre]]\nfilter = \"snn\"\niterations = 3\n\
         [[pre]]\nfilter = \"sobel\"\n[[pre]]\nfilter = \"gooch\"\niterations = 2\n",
    );
    for (w, h) in [(1, 1), (2, 1), (1, 3), (13, 7), (70, 37), (641, 479)] {
        let input = demo::scene(w, h, 0.0, 5);
        let expected = reference::run(&input, &s);
        for path in PATHS {
            let actual = gpu_run(&ctx, &s, path, &input);
            let d = diff(&actual, &expected);
            // Mean, SNN, Sobel and Gooch on a few pixels: no tie flips here.
            assert_eq!(d.max, 0, "{w}x{h} {path:?}: {d:?}");
        }
    }
    // 3840x2160 through the default path; the reference runs one mean pass.
    let big = demo::scene(3840, 2160, 0.0, 9);
    let mean = steps("[[pre]]\nfilter = \"mean\"\n");
    let actual = gpu_run(&ctx, &mean, PathChoice::Auto, &big);
    let d = diff(&actual, &reference::run(&big, &mean));
    assert_eq!(d.max, 0, "3840x2160: {d:?}");
    finish(ctx);
}

#[test]
fn a_chain_reused_across_frames_and_sizes() {
    let ctx = validating_context();
    let s = steps("[[pre]]\nfilter = \"snn\"\niterations = 3\n");
    for path in PATHS {
        let mut chain = FilterChain::from_steps(&ctx, &s, Precision::Rgba8, path).unwrap();
        let mut out = Frame::new(1, 1);
        for (i, (w, h)) in [(320, 240), (320, 240), (200, 150), (320, 240)]
            .into_iter()
            .enumerate()
        {
            let input = demo::scene(w, h, i as f32, 2);
            chain.run(&ctx, &input, &mut out).unwrap();
            assert_eq!(
                diff(&out, &reference::run(&input, &s)).max,
                0,
                "{path:?} frame {i}"
            );
            let timing = chain.last_timing(&ctx).unwrap().unwrap();
            assert_eq!(timing.pass_ms.len(), 3);
            assert!(timing.total_ms >= timing.pass_ms.iter().sum::<f64>());
        }
        drop(chain);
    }
    finish(ctx);
}

#[test]
fn rgba16f_precision_tracks_the_float_reference() {
    // Half-float intermediates skip the per-pass 8-bit rounding: compare
    // with an f32 reference (rounded once at the end) within 1/255, and
    // check the 8-bit result differs from it somewhere (so the option works).
    let ctx = validating_context();
    let s = steps("[[pre]]\nfilter = \"mean\"\niterations = 6\n");
    let input = scene();
    let float_ref = reference::run_float(&input, &s);
    for path in [PathChoice::ComputeImage, PathChoice::Fragment] {
        let mut chain = FilterChain::from_steps(&ctx, &s, Precision::Rgba16f, path).unwrap();
        let mut out = Frame::new(1, 1);
        chain.run(&ctx, &input, &mut out).unwrap();
        drop(chain);
        let d = diff(&out, &float_ref);
        assert!(d.max <= 1, "{path:?}: {d:?}");
    }
    let eight = reference::run(&input, &s);
    assert!(diff(&eight, &float_ref).differing_pixels > 0);
    assert!(
        FilterChain::from_steps(&ctx, &s, Precision::Rgba16f, PathChoice::ComputeBuffer).is_err()
    );
    finish(ctx);
}

/// Every built-in style on every path: the three paths give the same
/// bytes, and those match the CPU reference up to the stated ties.
#[test]
fn every_builtin_style_on_every_path() {
    let ctx = validating_context();
    let input = demo::scene(640, 480, 1.0, 3);
    for (name, _) in npr_ar::style::BUILTIN {
        let style = Style::load(name).unwrap();
        let steps = style.all_steps();
        let expected = reference::run(&input, &steps);
        let mut outs = Vec::new();
        for path in [
            PathChoice::ComputeBuffer,
            PathChoice::ComputeImage,
            PathChoice::Fragment,
        ] {
            let mut chain = FilterChain::from_steps(&ctx, &steps, style.precision, path).unwrap();
            let mut out = Frame::new(1, 1);
            chain.run(&ctx, &input, &mut out).unwrap();
            drop(chain);
            outs.push((path, out));
        }
        // The thesis' filters give the same bytes on every path. The canon's
        // trigonometry (halftone screens) is compiled per path, and a float
        // contraction there may move a value across an 8-bit rounding
        // boundary: measured 3 pixels of 307,200, by one step.
        let canon = steps.iter().any(|s| s.filter.sampling);
        for (path, out) in &outs[1..] {
            let d = diff(out, &outs[0].1);
            assert!(
                *out == outs[0].1
                    || (canon && d.max <= 1 && d.differing_pixels * 10_000 <= d.pixels),
                "style {name}: {path:?} differs from compute-buffer: {d:?}"
            );
        }
        let out = &outs[0].1;
        let d = diff(out, &expected);
        // Edge masks may flip on threshold ties (a few pixels, then widened
        // by thicken and post filters).
        // Toon colours such as 0.9 * 255 = 229.5 may round either way (1 LSB)
        // anywhere; both at once are allowed.
        // A flow-guided step follows the tensor of its input, so the one-step
        // differences of the steps before it may turn a streamline or a
        // stroke's direction bin (hatching: measured 0.66% beyond one).
        let flow = steps
            .iter()
            .any(|s| s.filter.slot("flow").is_some_and(|k| s.params[k] != 0.0));
        let allowed = if flow { 100 } else { 200 };
        assert!(d.beyond_one * allowed <= d.pixels, "style {name}: {d:?}");
    }
    finish(ctx);
}

/// Chains on one context share pipelines: a style built again, in a new
/// chain or by rebuilding one (a style `live` comes back to), builds no
/// pipeline, and gives the same bytes.
#[test]
fn chains_share_the_contexts_pipelines() {
    let ctx = validating_context();
    let input = demo::scene(320, 240, 1.0, 3);
    let steps = |name: &str| Style::load(name).unwrap().all_steps();
    let run = |chain: &mut FilterChain| {
        let mut out = Frame::new(1, 1);
        chain.run(&ctx, &input, &mut out).unwrap();
        out
    };
    let path = PathChoice::ComputeBuffer;
    let mut comic = FilterChain::from_steps(&ctx, &steps("comic"), Precision::Rgba8, path).unwrap();
    let first = run(&mut comic);
    drop(comic);
    let built = ctx.pipelines_built();
    assert!(built >= 5, "{built}");
    let mut again = FilterChain::from_steps(&ctx, &steps("comic"), Precision::Rgba8, path).unwrap();
    assert_eq!(
        ctx.pipelines_built(),
        built,
        "a second comic chain built pipelines"
    );
    assert!(run(&mut again) == first);
    // Another style builds its own filters only, and coming back builds none.
    let thesis = again.rebuild(&ctx, &steps("thesis")).unwrap();
    let with_thesis = ctx.pipelines_built();
    assert!(with_thesis > built);
    let mut back = thesis.rebuild(&ctx, &steps("comic")).unwrap();
    assert_eq!(
        ctx.pipelines_built(),
        with_thesis,
        "coming back to comic built pipelines"
    );
    assert!(run(&mut back) == first);
    // Another path is other pipelines.
    let _image = FilterChain::from_steps(
        &ctx,
        &steps("comic"),
        Precision::Rgba8,
        PathChoice::ComputeImage,
    )
    .unwrap();
    assert!(ctx.pipelines_built() > with_thesis);
    drop((back, _image));
    finish(ctx);
}

/// An odd size: partial workgroups and clamped borders on every side.
fn odd_scene() -> Frame {
    demo::scene(317, 239, 2.0, 5)
}

// The modern canon (sampling filters with a footprint beyond 3x3, in CIELab
// with pow/exp/tanh): the GPU's transcendental functions are not
// correctly rounded, so a value near an 8-bit rounding boundary may land
// one step off the f32 reference; where an intermediate is stored in 8 bits
// that step can carry into the next pass.

#[test]
fn bilateral_matches_reference() {
    let toml = "[[pre]]\nfilter = \"bilateral\"\niterations = 2\n";
    check("bilateral", toml, &scene(), 1, 0.005);
    check("bilateral-odd", toml, &odd_scene(), 1, 0.005);
}

#[test]
fn dog_and_xdog_match_reference() {
    for (f, bg) in [("dog", "image"), ("xdog", "white"), ("xdog", "paper")] {
        let toml = format!("[[pre]]\nfilter = \"{f}\"\nbackground = \"{bg}\"\n");
        check(&format!("{f}-{bg}"), &toml, &scene(), 1, 0.005);
        check(&format!("{f}-{bg}-odd"), &toml, &odd_scene(), 1, 0.005);
    }
}

#[test]
fn quantize_matches_reference() {
    let toml = "[[pre]]\nfilter = \"quantize\"\nbins = 6\n";
    check("quantize", toml, &scene(), 1, 0.001);
    check("quantize-odd", toml, &odd_scene(), 1, 0.001);
}

// Halftone and hatching place dots and strokes by trigonometry on pixel
// coordinates: a halftone cell's centre tap within float error of a pixel
// boundary may land on the neighbour on the GPU, so a few pixels may
// differ by a whole dot edge (measured: 0.2% in mono, max 1 in CMYK);
// hatching strokes agree within one step (0.3% of pixels).

#[test]
fn halftone_matches_reference_in_every_mode() {
    for mode in ["cmyk", "mono", "shade", "dither"] {
        let toml = format!("[[pre]]\nfilter = \"halftone\"\nmode = \"{mode}\"\ncell = 7\n");
        check(&format!("halftone-{mode}"), &toml, &scene(), 255, 0.005);
        check(
            &format!("halftone-{mode}-odd"),
            &toml,
            &odd_scene(),
            255,
            0.005,
        );
    }
}

#[test]
fn hatching_matches_reference() {
    for bg in ["image", "paper"] {
        let toml = format!("[[pre]]\nfilter = \"hatching\"\nbackground = \"{bg}\"\n");
        check(&format!("hatching-{bg}"), &toml, &scene(), 1, 0.005);
        check(&format!("hatching-{bg}-odd"), &toml, &odd_scene(), 1, 0.005);
    }
}

#[test]
fn kuwahara_matches_reference() {
    let toml = "[[pre]]\nfilter = \"kuwahara\"\nradius = 4\n";
    check("kuwahara", toml, &scene(), 1, 0.005);
    check("kuwahara-odd", toml, &odd_scene(), 1, 0.005);
}

/// At its largest radius and stretch an ellipse holds up to 1225 taps a
/// pixel: lavapipe ends an invocation's loops after 65535 iterations in
/// all, so 16 rows of 8 pixels an invocation left rows of garbage on the
/// packed-buffer path (kuwahara.glsl's NPR_ROWS keeps them under).
#[test]
fn kuwahara_at_its_largest_ellipse_matches_reference() {
    let toml = "[[pre]]\nfilter = \"kuwahara\"\nradius = 12\nalpha = 0.1\n";
    // Taps on the ellipse's rim go either way between float evaluations,
    // more of them than at radius 4: a few pixels beyond one level (the
    // garbage rows were 3% of the frame).
    let allowed = "at most 0.5% of pixels differ, 0.01% by more than one level";
    check_by("kuwahara-r12", toml, &scene(), allowed, |d| {
        d.differing_pixels as f64 <= 0.005 * d.pixels as f64
            && d.beyond_one as f64 <= 0.0001 * d.pixels as f64
    });
}

// The flow-guided filters follow the tensor's direction through
// discontinuous choices (the nearest pixel of a streamline step, a stroke
// direction's bin, a stroke's end): where a float difference between GPU
// and CPU (cos, exp, atan) falls on one, one pixel takes the other branch.
// Measured on 640x480: 0.01% (hatching) and 0.06% (xdog, tau 20 amplifies)
// of pixels beyond one step, the rest within one.
fn check_flow(name: &str, toml: &str, input: &Frame) {
    check_by(
        name,
        toml,
        input,
        "allowed 1% differing, 0.1% beyond one",
        |d| d.differing_pixels * 100 <= d.pixels && d.beyond_one * 1000 <= d.pixels,
    );
}

#[test]
fn flow_dog_and_xdog_match_reference() {
    for (f, bg) in [("dog", "image"), ("xdog", "paper")] {
        let toml = format!("[[pre]]\nfilter = \"{f}\"\nbackground = \"{bg}\"\nflow = \"tensor\"\n");
        check_flow(&format!("flow-{f}-{bg}"), &toml, &scene());
        check_flow(&format!("flow-{f}-{bg}-odd"), &toml, &odd_scene());
    }
}

#[test]
fn flow_hatching_matches_reference() {
    let toml = "[[pre]]\nfilter = \"hatching\"\nbackground = \"white\"\nflow = \"tensor\"\n";
    check_flow("flow-hatching", toml, &scene());
    check_flow("flow-hatching-odd", toml, &odd_scene());
}

/// The canon's filters keep their intermediates at full precision with
/// `rgba16f` (Lab, 16-bit lightness and tensors stored as plain floats, not
/// in byte pairs): branches no 8-bit test runs. The CPU reference models
/// the 8-bit encodings only, so this holds them near it by measured bounds
/// (640x480 and 317x239, 2026-12-22): mean difference at most 0.53 levels,
/// at most 0.12% of pixels more than 8 levels away, 0.99% where a
/// flow-guided step's direction bins and streamlines turn on those
/// differences. A wrong decode moves whole regions. The two image paths
/// give the same bytes.
#[test]
fn rgba16f_canon_filters_stay_near_the_8bit_reference() {
    let ctx = validating_context();
    let cases = [
        ("bilateral", "filter = \"bilateral\"\niterations = 2\n"),
        ("dog", "filter = \"dog\"\n"),
        ("xdog", "filter = \"xdog\"\nbackground = \"paper\"\n"),
        ("flow-xdog", "filter = \"xdog\"\nflow = \"tensor\"\n"),
        ("flow-dog", "filter = \"dog\"\nflow = \"tensor\"\n"),
        ("quantize", "filter = \"quantize\"\nbins = 6\n"),
        ("kuwahara", "filter = \"kuwahara\"\nradius = 4\n"),
        (
            "halftone-cmyk",
            "filter = \"halftone\"\nmode = \"cmyk\"\ncell = 7\n",
        ),
        (
            "halftone-shade",
            "filter = \"halftone\"\nmode = \"shade\"\ncell = 7\n",
        ),
        ("hatching", "filter = \"hatching\"\n"),
        (
            "flow-hatching",
            "filter = \"hatching\"\nflow = \"tensor\"\n",
        ),
        ("snn", "filter = \"snn\"\niterations = 3\n"),
    ];
    for (name, case) in cases {
        let s = steps(&format!("[[pre]]\n{case}"));
        for input in [scene(), odd_scene()] {
            let expected = reference::run(&input, &s);
            let mut outs = Vec::new();
            for path in [PathChoice::ComputeImage, PathChoice::Fragment] {
                let mut chain =
                    FilterChain::from_steps(&ctx, &s, Precision::Rgba16f, path).unwrap();
                let mut out = Frame::new(1, 1);
                chain.run(&ctx, &input, &mut out).unwrap();
                drop(chain);
                outs.push(out);
            }
            let size = format!("{name} {}x{}", input.width, input.height);
            assert!(
                outs[0] == outs[1],
                "{size}: the paths differ: {:?}",
                diff(&outs[1], &outs[0])
            );
            let px = |f: &Frame| {
                f.rgba
                    .chunks_exact(4)
                    .map(|p| [p[0], p[1], p[2]])
                    .collect::<Vec<_>>()
            };
            let (got, want) = (px(&outs[0]), px(&expected));
            let sum: u64 = got
                .iter()
                .zip(&want)
                .flat_map(|(a, b)| (0..3).map(|k| a[k].abs_diff(b[k]) as u64))
                .sum();
            let mean = sum as f64 / (3 * got.len()) as f64;
            let far = got
                .iter()
                .zip(&want)
                .filter(|(a, b)| (0..3).any(|k| a[k].abs_diff(b[k]) > 8))
                .count();
            let far_allowed = if name.starts_with("flow") {
                0.015
            } else {
                0.002
            };
            if mean > 0.75 || far as f64 > far_allowed * got.len() as f64 {
                dump_failure(&format!("rgba16f-{name}"), &outs[0], &expected);
                panic!("{size}: mean difference {mean:.3} levels (allowed 0.75), {far} pixels beyond 8 (allowed {far_allowed})");
            }
        }
    }
    finish(ctx);
}

/// `--path auto` takes packed buffers on lavapipe, and the device bounds
/// their size (128 MiB of storage there: a 35 Mpx photo does not fit). A
/// frame beyond that moves the chain to images, with the same bytes; the
/// explicit path says which to use instead.
#[test]
fn auto_path_moves_to_images_beyond_the_buffer_limits() {
    // Storage buffers capped at 1 MiB: 640x480 (1.2 MB) is beyond, 320x240 not.
    let ctx = npr_ar::gpu::Context::new(&npr_ar::gpu::ContextOptions {
        validate: true,
        storage_range_cap: Some(1 << 20),
        ..Default::default()
    })
    .unwrap();
    let s = steps(
        "[[pre]]\nfilter = \"mean\"\niterations = 2\n[[pre]]\nfilter = \"sobel\"\n\
         [[pre]]\nfilter = \"toon\"\n",
    );
    let (small, big) = (demo::scene(320, 240, 1.0, 2), scene());
    let mut chain = FilterChain::from_steps(&ctx, &s, Precision::Rgba8, PathChoice::Auto).unwrap();
    assert_eq!(chain.path(), ExecPath::ComputeBuffer);
    for (input, path, same_as) in [
        (&small, ExecPath::ComputeBuffer, PathChoice::ComputeBuffer),
        (&big, ExecPath::ComputeImage, PathChoice::ComputeImage),
        (&small, ExecPath::ComputeImage, PathChoice::ComputeImage),
    ] {
        let mut out = Frame::new(1, 1);
        chain.run(&ctx, input, &mut out).unwrap();
        let size = format!("{}x{}", input.width, input.height);
        assert_eq!(chain.path(), path, "{size}");
        assert!(
            out == gpu_run(&ctx, &s, same_as, input),
            "{size}: not {same_as:?}'s bytes"
        );
    }
    drop(chain);
    let mut explicit =
        FilterChain::from_steps(&ctx, &s, Precision::Rgba8, PathChoice::ComputeBuffer).unwrap();
    let e = explicit
        .run(&ctx, &big, &mut Frame::new(1, 1))
        .unwrap_err()
        .to_string();
    assert!(e.contains("use --path compute-image"), "{e}");
    drop(explicit);
    finish(ctx);
}
