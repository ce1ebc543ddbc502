//! The modern canon's filters measured from pixels (their exactness
//! against the CPU reference is in filters_gpu.rs): edge-aware smoothing
//! removes noise and keeps edges, DoG lines sit on edges, the quantizer
//! gives its declared number of lightness levels. Validation on.
mod common;

use common::reference::{self, color};
use common::{finish, validating_context};
use npr_ar::filters::{FilterChain, PathChoice};
use npr_ar::frame::Frame;
use npr_ar::style::{Precision, Style};

fn run(ctx: &npr_ar::gpu::Context, toml: &str, input: &Frame) -> Frame {
    let steps = Style::parse(toml, "test.toml").unwrap().pre;
    let mut chain =
        FilterChain::from_steps(ctx, &steps, Precision::Rgba8, PathChoice::Auto).unwrap();
    let mut out = Frame::new(1, 1);
    chain.run(ctx, input, &mut out).unwrap();
    out
}

/// Deterministic noise, roughly Gaussian (sum of four uniforms), sd `sd`.
fn noise(seed: &mut u32, sd: f32) -> f32 {
    let mut s = 0.0;
    for _ in 0..4 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 17;
        *seed ^= *seed << 5;
        s += (*seed >> 8) as f32 / 16_777_216.0 - 0.5;
    }
    // Four uniforms on [-0.5, 0.5) have variance 1/3.
    s * sd * 3f32.sqrt()
}

fn grey_frame(w: u32, h: u32, f: impl Fn(u32, u32) -> f32) -> Frame {
    let mut out = Frame::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let v = (f(x, y).clamp(0.0, 1.0) * 255.0).round() as u8;
            let i = (y * w + x) as usize * 4;
            out.rgba[i..i + 4].copy_from_slice(&[v, v, v, 255]);
        }
    }
    out
}

fn psnr(a: &Frame, b: &Frame) -> f64 {
    let mse: f64 = a
        .rgba
        .chunks_exact(4)
        .zip(b.rgba.chunks_exact(4))
        .map(|(p, q)| {
            (0..3)
                .map(|k| (p[k] as f64 - q[k] as f64).powi(2))
                .sum::<f64>()
                / 3.0
        })
        .sum::<f64>()
        / (a.width * a.height) as f64;
    10.0 * (255.0f64 * 255.0 / mse.max(1e-9)).log10()
}

/// 10-90% width, pixels, of the step in the column means of the red channel.
fn edge_width(f: &Frame) -> f64 {
    let (w, h) = (f.width as usize, f.height as usize);
    let profile: Vec<f64> = (0..w)
        .map(|x| (0..h).map(|y| f.rgba[(y * w + x) * 4] as f64).sum::<f64>() / h as f64)
        .collect();
    let lo = profile[..w / 4].iter().sum::<f64>() / (w / 4) as f64;
    let hi = profile[3 * w / 4..].iter().sum::<f64>() / (w - 3 * w / 4) as f64;
    let crossing = |level: f64| {
        let t = lo + level * (hi - lo);
        let i = (1..w).find(|&i| profile[i] >= t).unwrap();
        // Linear interpolation between the samples around the crossing.
        (i - 1) as f64 + (t - profile[i - 1]) / (profile[i] - profile[i - 1])
    };
    crossing(0.9) - crossing(0.1)
}

#[test]
fn edge_aware_filters_remove_noise_and_keep_the_edge_better_than_the_mean() {
    let ctx = validating_context();
    let (w, h) = (256, 96);
    let clean = grey_frame(w, h, |x, _| if x < w / 2 { 0.3 } else { 0.7 });
    let mut seed = 7u32;
    let mut noisy = clean.clone();
    for p in noisy.rgba.chunks_exact_mut(4) {
        let v = (p[0] as f32 / 255.0 + noise(&mut seed, 0.03)).clamp(0.0, 1.0);
        let v = (v * 255.0).round() as u8;
        p[..3].copy_from_slice(&[v, v, v]);
    }
    let before = psnr(&noisy, &clean);
    let mean_step = &Style::parse("[[pre]]\nfilter = \"mean\"\n", "mean.toml")
        .unwrap()
        .pre[0];
    let filters = [
        (
            "bilateral x2",
            "[[pre]]\nfilter = \"bilateral\"\niterations = 2\nsigma_d = 3.0\nsigma_r = 8.0\n",
        ),
        ("kuwahara", "[[pre]]\nfilter = \"kuwahara\"\n"),
    ];
    for (name, toml) in filters {
        let out = run(&ctx, toml, &noisy);
        let (gain, width) = (psnr(&out, &clean) - before, edge_width(&out));
        // The fewest mean passes that remove as much noise, one pass at a
        // time on the CPU reference (the GPU's bytes, filters_gpu.rs): a
        // chain per count took most of this test's 38 s.
        let mut mean = None;
        let mut m = noisy.clone();
        for n in 1..=40 {
            m = reference::pass(&m, mean_step);
            if psnr(&m, &clean) - before >= gain {
                mean = Some((n, edge_width(&m)));
                break;
            }
        }
        eprintln!(
            "noisy {before:.1} dB; {name}: +{gain:.1} dB, edge {width:.2} px; mean: {mean:?}; clean edge {:.2} px",
            edge_width(&clean)
        );
        assert!(gain >= 6.0, "{name} gains {gain:.1} dB");
        assert!(width <= 1.5, "{name}: edge {width:.2} px wide");
        // Either no number of mean passes matches the gain (the edge's blur
        // costs PSNR first) or the one that does leaves a wider edge.
        if let Some((n, mean_width)) = mean {
            assert!(
                mean_width > 2.0 * width,
                "mean x{n}: edge {mean_width:.2} px vs {name} {width:.2} px"
            );
        }
    }
    finish(ctx);
}

/// Distance, pixels, from (x, y) to the boundary of the disc (cx, cy, r).
fn to_circle(x: u32, y: u32, c: (f32, f32, f32)) -> f32 {
    ((x as f32 + 0.5 - c.0).hypot(y as f32 + 0.5 - c.1) - c.2).abs()
}

#[test]
fn dog_and_xdog_lines_sit_on_the_edges() {
    let ctx = validating_context();
    let (w, h) = (240, 180);
    let disc = (120.0, 90.0, 50.0);
    let inside = |x: u32, y: u32| (x as f32 + 0.5 - disc.0).hypot(y as f32 + 0.5 - disc.1) < disc.2;
    let input = grey_frame(w, h, |x, y| if inside(x, y) { 0.55 } else { 0.9 });
    for (filter, extra) in [
        ("dog", ""),
        ("xdog", "epsilon = 0.3\n"),
        ("dog", "flow = \"tensor\"\n"),
        ("xdog", "epsilon = 0.3\nflow = \"tensor\"\n"),
    ] {
        let toml = format!("[[pre]]\nfilter = \"{filter}\"\nbackground = \"white\"\n{extra}");
        let filter = format!("{filter} {}", extra.replace('\n', " "));
        let out = run(&ctx, &toml, &input);
        let ink = |x: u32, y: u32| out.rgba[((y * w + x) * 4) as usize] < 128;
        let (mut inked, mut near) = (0, 0);
        let (mut boundary, mut covered) = (0, 0);
        for y in 0..h {
            for x in 0..w {
                let d = to_circle(x, y, disc);
                if ink(x, y) {
                    inked += 1;
                    if d <= 3.0 {
                        near += 1;
                    }
                }
                if d <= 0.5 {
                    boundary += 1;
                    let hit = (y.saturating_sub(3)..(y + 4).min(h))
                        .any(|yy| (x.saturating_sub(3)..(x + 4).min(w)).any(|xx| ink(xx, yy)));
                    if hit {
                        covered += 1;
                    }
                }
            }
        }
        eprintln!("{filter}: {inked} ink pixels, {near} within 3 px of the edge; {covered} of {boundary} edge pixels inked nearby");
        assert!(inked > 0, "{filter}: no lines");
        assert!(near * 100 >= inked * 95, "{filter}: ink off the edge");
        assert!(covered * 100 >= boundary * 95, "{filter}: edge not inked");
    }
    finish(ctx);
}

/// On a noisy frame the flow-guided XDoG smooths along the edges: fewer
/// specks of ink away from the shape's edge than the plain XDoG, with the
/// edge still inked.
#[test]
fn flow_xdog_has_fewer_specks_on_noise() {
    let ctx = validating_context();
    let (w, h) = (320, 240);
    let disc = (160.0, 120.0, 70.0);
    let inside = |x: u32, y: u32| (x as f32 + 0.5 - disc.0).hypot(y as f32 + 0.5 - disc.1) < disc.2;
    let mut seed = 11u32;
    let mut values = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let base = if inside(x, y) { 0.5 } else { 0.85 };
            values.push(base + noise(&mut seed, 0.04));
        }
    }
    let input = grey_frame(w, h, |x, y| values[(y * w + x) as usize]);
    let mut specks = Vec::new();
    for flow in ["off", "tensor"] {
        let toml = format!(
            "[[pre]]\nfilter = \"xdog\"\nbackground = \"white\"\nepsilon = 0.3\nflow = \"{flow}\"\n"
        );
        let out = run(&ctx, &toml, &input);
        let ink = |x: u32, y: u32| out.rgba[((y * w + x) * 4) as usize] < 128;
        let (mut off_edge, mut boundary, mut covered) = (0, 0, 0);
        for y in 0..h {
            for x in 0..w {
                let d = to_circle(x, y, disc);
                if ink(x, y) && d > 4.0 {
                    off_edge += 1;
                }
                if d <= 0.5 {
                    boundary += 1;
                    let hit = (y.saturating_sub(3)..(y + 4).min(h))
                        .any(|yy| (x.saturating_sub(3)..(x + 4).min(w)).any(|xx| ink(xx, yy)));
                    covered += hit as u32;
                }
            }
        }
        eprintln!("xdog flow {flow}: {off_edge} ink pixels off the edge; {covered} of {boundary} edge pixels inked");
        assert!(
            covered * 100 >= boundary * 95,
            "flow {flow}: edge not inked"
        );
        specks.push(off_edge);
    }
    assert!(
        specks[1] * 3 <= specks[0],
        "flow-guided XDoG should leave a third of the specks or fewer: {specks:?}"
    );
    finish(ctx);
}

#[test]
fn quantize_gives_its_number_of_lightness_levels() {
    let ctx = validating_context();
    let (w, h) = (600, 40);
    let ramp = grey_frame(w, h, |x, _| x as f32 / (w - 1) as f32);
    for bins in [4u32, 6, 9] {
        let out = run(
            &ctx,
            &format!("[[pre]]\nfilter = \"quantize\"\nbins = {bins}\nphi_q = 50.0\n"),
            &ramp,
        );
        let dq = 100.0 / bins as f32;
        let mut counts = vec![0usize; bins as usize];
        let mut off = 0;
        for p in out.rgba.chunks_exact(4) {
            let l = color::lightness([p[0], p[1], p[2]].map(|v| v as f32 / 255.0));
            let k = ((l / dq - 0.5).round().max(0.0) as usize).min(bins as usize - 1);
            // Within an 8-bit step's lightness of the bin's centre.
            if (l - (k as f32 + 0.5) * dq).abs() <= 0.6 {
                counts[k] += 1;
            } else {
                off += 1;
            }
        }
        let n = (w * h) as usize;
        eprintln!("bins {bins}: per level {counts:?}, {off} of {n} pixels between levels");
        // Only the steps between levels: at most two ramp columns each.
        assert!(
            off <= 2 * (bins as usize - 1) * h as usize,
            "bins {bins}: {off} pixels off the levels"
        );
        assert!(
            counts.iter().all(|&c| c * 100 >= n * 2),
            "bins {bins}: a level is missing: {counts:?}"
        );
    }
    finish(ctx);
}

/// The halftone's ink coverage over a block tracks the input's darkness
/// (mono: Lab darkness; CMYK on grey: the K screen, 1 - value) up to where
/// round dots start to touch (ink pi/4), and rises monotonically.
#[test]
fn halftone_coverage_tracks_darkness() {
    let ctx = validating_context();
    let (w, h) = (640, 96);
    let ramp = grey_frame(w, h, |x, _| 1.0 - x as f32 / (w - 1) as f32);
    for (mode, lab) in [("mono", true), ("cmyk", false)] {
        let toml = format!("[[pre]]\nfilter = \"halftone\"\nmode = \"{mode}\"\ncell = 8\n");
        let out = run(&ctx, &toml, &ramp);
        let mut last = -1.0;
        let mut worst = 0.0f32;
        // 40x96 blocks: five cells across, twelve down.
        for bx in 0..w / 40 {
            let (mut ink, mut dark, mut n) = (0.0f32, 0.0f32, 0.0f32);
            for y in 0..h {
                for x in bx * 40..bx * 40 + 40 {
                    let o = out.pixel(x, y);
                    ink += 1.0 - (o[0] as f32 + o[1] as f32 + o[2] as f32) / (3.0 * 255.0);
                    let v = ramp.pixel(x, y)[0] as f32 / 255.0;
                    dark += if lab {
                        1.0 - color::lightness([v; 3]) / 100.0
                    } else {
                        1.0 - v
                    };
                    n += 1.0;
                }
            }
            let (ink, dark) = (ink / n, dark / n);
            if dark <= 0.75 {
                worst = worst.max((ink - dark).abs());
            }
            assert!(
                ink >= last - 0.01,
                "{mode}: coverage falls at block {bx}: {ink} < {last}"
            );
            last = ink;
        }
        eprintln!("halftone {mode}: coverage within {worst:.3} of darkness");
        assert!(worst <= 0.03, "{mode}: coverage off darkness by {worst}");
    }
    finish(ctx);
}

/// Hatching: darker input, more ink, through at least four distinct tones.
#[test]
fn hatching_ink_grows_with_darkness() {
    let ctx = validating_context();
    let (w, h) = (640, 96);
    let ramp = grey_frame(w, h, |x, _| 1.0 - x as f32 / (w - 1) as f32);
    let out = run(
        &ctx,
        "[[pre]]\nfilter = \"hatching\"\nbackground = \"white\"\n",
        &ramp,
    );
    let mut inks = Vec::new();
    for bx in 0..8 {
        let mut ink = 0.0;
        for y in 0..h {
            for x in bx * 80..bx * 80 + 80 {
                ink += 1.0 - out.pixel(x, y)[0] as f32 / 255.0;
            }
        }
        inks.push(ink / (80 * h) as f32);
    }
    eprintln!("hatching ink by darkness: {inks:.3?}");
    for pair in inks.windows(2) {
        assert!(pair[1] > pair[0] + 0.02, "{inks:?}");
    }
    finish(ctx);
}

/// The dominant stroke direction of `out` in a window: the major
/// eigenvector of its gradient tensor is across the strokes, so the
/// strokes run along its normal. Radians in [0, pi).
fn stroke_direction(out: &Frame, x0: u32, y0: u32, size: u32) -> f32 {
    let v = |x: u32, y: u32| out.pixel(x, y)[0] as f32 / 255.0;
    let (mut e, mut g, mut f) = (0.0, 0.0, 0.0);
    for y in y0..y0 + size {
        for x in x0..x0 + size {
            let u = v(x + 1, y) - v(x - 1, y);
            let w = v(x, y + 1) - v(x, y - 1);
            e += u * u;
            g += w * w;
            f += u * w;
        }
    }
    // Major eigenvector angle, then a quarter turn.
    let across = 0.5 * (2.0 * f).atan2(e - g);
    (across + std::f32::consts::FRAC_PI_2).rem_euclid(std::f32::consts::PI)
}

/// With `flow = "tensor"` the strokes inside a disc run along its rim;
/// without, along the fixed angle whatever the rim does.
#[test]
fn flow_hatching_strokes_follow_the_edges() {
    let ctx = validating_context();
    let (w, h) = (320, 320);
    let (cx, cy, r) = (160.0f32, 160.0f32, 120.0f32);
    // Light enough for one layer of strokes (no cross-hatching).
    let input = grey_frame(w, h, |x, y| {
        if (x as f32 + 0.5 - cx).hypot(y as f32 + 0.5 - cy) < r {
            0.72
        } else {
            1.0
        }
    });
    let mut errors = Vec::new();
    for flow in ["off", "tensor"] {
        let toml = format!(
            "[[pre]]\nfilter = \"hatching\"\nbackground = \"white\"\nangle = 0\nflow = \"{flow}\"\n"
        );
        let out = run(&ctx, &toml, &input);
        // Windows just inside the rim, every 30 degrees.
        let mut total = 0.0;
        for k in 0..12 {
            let a = (k as f32 * 30.0 + 15.0).to_radians();
            let (wx, wy) = (cx + (r - 9.0) * a.cos(), cy + (r - 9.0) * a.sin());
            let dir = stroke_direction(&out, wx as u32 - 6, wy as u32 - 6, 12);
            let tangent = (a + std::f32::consts::FRAC_PI_2).rem_euclid(std::f32::consts::PI);
            let mut err = (dir - tangent).abs();
            err = err.min(std::f32::consts::PI - err);
            total += err.to_degrees();
        }
        errors.push(total / 12.0);
    }
    eprintln!(
        "hatching: mean stroke angle off the rim's tangent: fixed {:.1} deg, flow {:.1} deg",
        errors[0], errors[1]
    );
    assert!(
        errors[1] <= 15.0,
        "flow strokes off the rim by {} degrees",
        errors[1]
    );
    assert!(
        errors[0] >= 30.0,
        "fixed strokes should not follow the rim: {}",
        errors[0]
    );
    finish(ctx);
}

/// CIELab in float64 from the standard's formulas (pow and cbrt), to hold
/// the shaders' polynomial curves (mirrored in the reference) to account.
fn exact_lab(c: [f64; 3]) -> [f64; 3] {
    let lin = c.map(|v| {
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    });
    let x = (0.4124564 * lin[0] + 0.3575761 * lin[1] + 0.1804375 * lin[2]) / 0.95047;
    let y = 0.2126729 * lin[0] + 0.7151522 * lin[1] + 0.0721750 * lin[2];
    let z = (0.0193339 * lin[0] + 0.119192 * lin[1] + 0.9503041 * lin[2]) / 1.08883;
    let f = |t: f64| {
        if t > 0.008856452 {
            t.cbrt()
        } else {
            t * 7.787037 + 4.0 / 29.0
        }
    };
    let (fx, fy, fz) = (f(x), f(y), f(z));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

#[test]
fn the_colour_curves_are_exact_at_8_bits() {
    // Every 8-bit code and a lattice of colours: Lab within 0.002 of
    // lightness and 0.01 of a and b (the intermediates keep L to 0.0015 and
    // a, b in whole units), and back to the same 8-bit colour.
    let codes: Vec<u8> = (0..=255).collect();
    let lattice: Vec<[u8; 3]> = codes
        .iter()
        .map(|&v| [v; 3])
        .chain((0..4096).map(|i| {
            [
                (i % 16 * 17) as u8,
                (i / 16 % 16 * 17) as u8,
                (i / 256 * 17) as u8,
            ]
        }))
        .collect();
    let (mut dl, mut dab) = (0f64, 0f64);
    for c in &lattice {
        let f = c.map(|v| v as f32 / 255.0);
        let lab = color::rgb_to_lab(f);
        let want = exact_lab(c.map(|v| v as f64 / 255.0));
        dl = dl.max((lab[0] as f64 - want[0]).abs());
        dab = dab.max(
            (lab[1] as f64 - want[1])
                .abs()
                .max((lab[2] as f64 - want[2]).abs()),
        );
        let back = color::lab_to_rgb(lab).map(|v| (v * 255.0).round() as u8);
        assert_eq!(&back, c, "round trip of {c:?} through {lab:?}");
    }
    eprintln!("Lab against float64: lightness within {dl:.1e}, a and b within {dab:.1e}");
    assert!(dl <= 0.002 && dab <= 0.01, "{dl} {dab}");
    // The cube root on its whole range (Lab's f above (6/29)^3).
    let mut worst = 0f64;
    for i in 0..=100_000 {
        let t = 0.008856452 + i as f64 * (1.1 - 0.008856452) / 100_000.0;
        let got = color::cbrt(t as f32) as f64;
        worst = worst.max((got / (t as f32 as f64).cbrt() - 1.0).abs());
    }
    assert!(worst <= 5e-7, "cube root relative error {worst:e}");
}
