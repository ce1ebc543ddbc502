//! The `temporal` step: against its CPU reference over sequences (every
//! path, frames in flight), flicker on a still camera, and no trail behind
//! a moving edge. Under validation with synchronization validation.
mod common;

use common::{
    diff, dump_failure, finish, reference, validating_context, validating_context_without_int64,
};
use npr_ar::demo;
use npr_ar::filters::{FilterChain, PathChoice};
use npr_ar::frame::Frame;
use npr_ar::gpu::Context;
use npr_ar::style::{Precision, Step, Style};

fn steps(toml: &str) -> Vec<Step> {
    Style::parse(toml, "test.toml").unwrap().pre
}

/// A sequence through one chain, two frames in flight (frame N+1's
/// temporal pass reads what N wrote while N may still be running).
fn gpu_sequence(ctx: &Context, steps: &[Step], path: PathChoice, frames: &[Frame]) -> Vec<Frame> {
    let mut chain = FilterChain::from_steps(ctx, steps, Precision::Rgba8, path).unwrap();
    let mut rt = ctx.create_pipelined_round_trip("temporal test", 2).unwrap();
    let mut out = Vec::new();
    for f in frames {
        let done = rt
            .push(ctx, f, |fr, picture| chain.record(ctx, fr, picture, "test"))
            .unwrap();
        out.extend(done);
    }
    out.extend(rt.flush(ctx).unwrap());
    out
}

/// Mean absolute per-channel change between consecutive frames, in 8-bit
/// steps (frames from the third on: the first two prime the history).
fn flicker(frames: &[Frame]) -> f64 {
    let mut sum = 0.0;
    let mut n = 0usize;
    for pair in frames[2..].windows(2) {
        for (a, b) in pair[0].rgba.iter().zip(&pair[1].rgba) {
            sum += (*a as f64 - *b as f64).abs();
            n += 1;
        }
    }
    sum / n as f64
}

#[test]
fn temporal_matches_its_reference_on_every_path() {
    let ctx = validating_context();
    // Without 64-bit integers the step stores its histories 32 bits at a
    // time (glsl/history/temporal.comp, not temporal64.comp); with a
    // storage range of 96 KiB it writes them in bands of 16 rows at 640
    // pixels and 32 at 333 (as lavapipe's 128 MiB bands frames past
    // 4096x4096).
    let narrow = validating_context_without_int64(Some(96 << 10));
    let runs = [
        (&ctx, PathChoice::ComputeBuffer, ""),
        (&ctx, PathChoice::ComputeImage, ""),
        (&ctx, PathChoice::Fragment, ""),
        (
            &narrow,
            PathChoice::ComputeImage,
            " without int64, in bands",
        ),
    ];
    let cases = [
        // After a filter, on the moving demo (640x480).
        (
            "[[pre]]\nfilter = \"mean\"\n[[pre]]\nfilter = \"temporal\"\n[[pre]]\nfilter = \"sobel\"\n",
            640,
            480,
        ),
        // Alone, on an odd size.
        ("[[pre]]\nfilter = \"temporal\"\nstrength = 0.6\n", 333, 211),
    ];
    for (toml, w, h) in cases {
        let s = steps(toml);
        let frames: Vec<Frame> = (0..6).map(|i| demo::scene(w, h, i as f32, 7)).collect();
        let expected = reference::run_sequence(&frames, &s);
        for (ctx, path, what) in runs {
            let actual = gpu_sequence(ctx, &s, path, &frames);
            assert_eq!(actual.len(), frames.len());
            for (i, (a, e)) in actual.iter().zip(&expected).enumerate() {
                let d = diff(a, e);
                let fraction = d.differing_pixels as f64 / d.pixels as f64;
                // The histories round to unorm16 as the reference does; a
                // float sum an ulp apart may still put a rounding step
                // either side. Measured: max 1 on at most 2 of 307,200
                // pixels (the rgba16f histories before: 0.3%).
                eprintln!("{path:?}{what} frame {i}: {d:?}");
                if d.max > 1 || fraction > 0.001 {
                    dump_failure(&format!("temporal-{path:?}-{i}"), a, e);
                    panic!("{toml} frame {i} on {path:?}{what}: {d:?}");
                }
            }
        }
    }
    finish(narrow);
    finish(ctx);
}

/// The still demo camera: frame-to-frame change (all of it is noise and
/// what filters make of it) drops at least 3x with `temporal` after the
/// thesis' filters.
#[test]
fn temporal_calms_a_still_camera() {
    let ctx = validating_context();
    let frames: Vec<Frame> = (0..10)
        .map(|i| demo::scene_frame(640, 480, 0.0, i, 1))
        .collect();
    let style = Style::load("thesis").unwrap();
    let plain = style.all_steps();
    let mut with = plain.clone();
    with.extend(steps("[[pre]]\nfilter = \"temporal\"\n"));
    let before = flicker(&gpu_sequence(&ctx, &plain, PathChoice::Auto, &frames));
    let after = flicker(&gpu_sequence(&ctx, &with, PathChoice::Auto, &frames));
    let input = flicker(&frames);
    eprintln!("still camera flicker: input {input:.3}, thesis {before:.3}, with temporal {after:.3} ({:.1}x)", before / after);
    assert!(before > 0.05, "the still demo should flicker: {before}");
    assert!(before >= 3.0 * after, "{before} vs {after}");
    finish(ctx);
}

/// A dark square moving 9 pixels a frame over a noisy grey: wherever the
/// output with `temporal` differs from the plain output by more than the
/// noise, it is residue. None may be left 3 frames after the edge passed,
/// and the static background is still calmed.
#[test]
fn a_moving_edge_leaves_no_trail() {
    let ctx = validating_context();
    let (w, h) = (320, 160);
    let square = |i: u32, x: u32, y: u32| {
        let x0 = 40 + 9 * i;
        (x0..x0 + 50).contains(&x) && (55..105).contains(&y)
    };
    let frames: Vec<Frame> = (0..12u32)
        .map(|i| {
            let mut state = 0x9e37_79b9u32.wrapping_mul(i + 1) | 1;
            let mut f = Frame::new(w, h);
            for y in 0..h {
                for x in 0..w {
                    let base = if square(i, x, y) { 30i32 } else { 170 };
                    // Triangular noise of +-6 steps, fresh each frame.
                    let mut v = [0u8; 4];
                    for c in v.iter_mut().take(3) {
                        state ^= state << 13;
                        state ^= state >> 17;
                        state ^= state << 5;
                        let n = (state & 0xf) as i32 + ((state >> 4) & 0xf) as i32 - 15;
                        *c = (base + n * 6 / 15).clamp(0, 255) as u8;
                    }
                    v[3] = 255;
                    f.set_pixel(x, y, v);
                }
            }
            f
        })
        .collect();
    let s = steps("[[pre]]\nfilter = \"temporal\"\nstrength = 0.9\n");
    let out = gpu_sequence(&ctx, &s, PathChoice::Auto, &frames);
    for i in 3..frames.len() as u32 {
        let (a, b) = (&out[i as usize], &frames[i as usize]);
        let mut residue = 0;
        for y in 0..h {
            for x in 0..w {
                // Covered 3 or more frames ago, uncovered since.
                let left =
                    (0..=i - 3).any(|j| square(j, x, y)) && !(i - 2..=i).any(|j| square(j, x, y));
                if !left {
                    continue;
                }
                let (p, q) = (a.pixel(x, y), b.pixel(x, y));
                if (0..3).any(|k| (p[k] as i32 - q[k] as i32).abs() > 24) {
                    residue += 1;
                }
            }
        }
        assert_eq!(residue, 0, "frame {i}: {residue} pixels of trail");
    }
    // The background far from the square's path is calmed.
    let band = |f: &Frame| {
        let mut c = Frame::new(w, 40);
        for y in 0..40 {
            for x in 0..w {
                c.set_pixel(x, y, f.pixel(x, y));
            }
        }
        c
    };
    let (calm, raw) = (
        flicker(&out.iter().map(band).collect::<Vec<_>>()),
        flicker(&frames.iter().map(band).collect::<Vec<_>>()),
    );
    assert!(calm * 3.0 < raw, "background flicker {calm} vs input {raw}");
    finish(ctx);
}

fn read_y4m(path: &std::path::Path) -> Vec<Frame> {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut r = npr_ar::io::y4m::Y4mReader::new(file, "test").unwrap();
    let mut frames = Vec::new();
    while let Some(f) = r.next_frame().unwrap() {
        frames.push(f);
    }
    frames
}

/// End to end: `stylize demo:still` makes a still clip, `stylize` a Y4M
/// with a temporal step calms its Sobel flicker 3x, and the bytes are the
/// same whatever the frames in flight (frame N+1 waits for N's history).
#[test]
fn stylize_a_still_clip_with_temporal() {
    use common::bin::{npr, ok, tmp_dir};
    let d = tmp_dir("temporal", "stylize");
    let clip = d.join("still.y4m");
    let plain = d.join("input.toml");
    std::fs::write(&plain, "name = \"input\"\n").unwrap();
    ok(&npr(
        &[
            "--validate",
            "stylize",
            "demo:still",
            "-o",
            clip.to_str().unwrap(),
            "--style",
            plain.to_str().unwrap(),
            "--force",
        ],
        None,
    ));
    let sobel = d.join("sobel.toml");
    std::fs::write(&sobel, "name = \"sobel\"\n[[post]]\nfilter = \"sobel\"\n").unwrap();
    let calm = d.join("calm.toml");
    std::fs::write(
        &calm,
        "name = \"calm\"\n[[post]]\nfilter = \"sobel\"\n[[post]]\nfilter = \"temporal\"\n",
    )
    .unwrap();
    let run = |style: &std::path::Path, out: &str, in_flight: &str| {
        let out = d.join(out);
        ok(&npr(
            &[
                "--validate",
                "stylize",
                clip.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
                "--style",
                style.to_str().unwrap(),
                "--frames-in-flight",
                in_flight,
                "--force",
            ],
            None,
        ));
        out
    };
    let before = read_y4m(&run(&sobel, "sobel.y4m", "2"));
    let after1 = run(&calm, "calm1.y4m", "1");
    let after3 = run(&calm, "calm3.y4m", "3");
    assert_eq!(
        std::fs::read(&after1).unwrap(),
        std::fs::read(&after3).unwrap()
    );
    let after = read_y4m(&after1);
    assert_eq!(after.len(), npr_ar::demo::DEMO_FRAMES as usize);
    let (b, a) = (flicker(&before), flicker(&after));
    eprintln!("sobel flicker on the still clip: {b:.3} -> {a:.3} with temporal");
    assert!(b >= 3.0 * a, "{b} vs {a}");
}
