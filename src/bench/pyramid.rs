//! `npr-ar bench --pyramid`: blocks of steps at reduced resolution against
//! the same steps at full resolution, cost and quality side by side.
#![forbid(unsafe_code)]

use crate::filters::{at_full_resolution, FilterChain, PathChoice};
use crate::frame::Frame;
use crate::gpu::Context;
use crate::style::{Step, Style, BUILTIN};
use anyhow::{Context as _, Result};

/// PSNR, dB, over RGB.
pub fn psnr(a: &Frame, b: &Frame) -> f64 {
    let mut se = 0.0f64;
    for (p, q) in a.rgba.chunks_exact(4).zip(b.rgba.chunks_exact(4)) {
        for k in 0..3 {
            se += (p[k] as f64 - q[k] as f64).powi(2);
        }
    }
    let mse = se / (3 * a.width as usize * a.height as usize) as f64;
    10.0 * (255.0f64 * 255.0 / mse.max(1e-12)).log10()
}

/// Mean SSIM of the luma (Wang et al. 2004 constants) over 8x8 windows.
pub fn ssim(a: &Frame, b: &Frame) -> f64 {
    let luma = |f: &Frame, x: u32, y: u32| {
        let p = f.pixel(x, y);
        0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64
    };
    let (c1, c2) = ((0.01f64 * 255.0).powi(2), (0.03f64 * 255.0).powi(2));
    let (mut sum, mut n) = (0.0, 0);
    for wy in 0..a.height / 8 {
        for wx in 0..a.width / 8 {
            let (mut ma, mut mb, mut va, mut vb, mut cov) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for y in wy * 8..wy * 8 + 8 {
                for x in wx * 8..wx * 8 + 8 {
                    let (p, q) = (luma(a, x, y), luma(b, x, y));
                    ma += p;
                    mb += q;
                    va += p * p;
                    vb += q * q;
                    cov += p * q;
                }
            }
            let k = 64.0;
            let (ma, mb) = (ma / k, mb / k);
            let (va, vb, cov) = (va / k - ma * ma, vb / k - mb * mb, cov / k - ma * mb);
            sum += ((2.0 * ma * mb + c1) * (2.0 * cov + c2))
                / ((ma * ma + mb * mb + c1) * (va + vb + c2));
            n += 1;
        }
    }
    sum / n.max(1) as f64
}

/// The cases: the thesis style with its mean + SNN smoothing at 0.5 (the
/// thesis' outlook), then every built-in style that has scaled steps.
pub fn cases() -> Result<Vec<(String, Vec<Step>)>> {
    let mut out = Vec::new();
    let mut thesis = Style::load("thesis")?.all_steps();
    for s in thesis.iter_mut() {
        if s.filter.name == "mean" || s.filter.name == "snn" {
            s.scale = 0.5;
        }
        // The post-composite seam smoothing stays at full resolution.
        if s.filter.name == "mean" && s.iterations == 1 {
            s.scale = 1.0;
        }
    }
    out.push(("thesis, mean+snn at 0.5".to_string(), thesis));
    for (name, _) in BUILTIN {
        let steps = Style::load(name)?.all_steps();
        if steps.iter().any(|s| s.scale < 1.0) {
            out.push((name.to_string(), steps));
        }
    }
    Ok(out)
}

/// GPU ms of the filter passes of two chains (medians over `frames`) and
/// their outputs. Frames alternate between the two, so a swing of the
/// machine's speed hits both alike.
fn time_pair(
    ctx: &Context,
    steps: [&[Step]; 2],
    input: &Frame,
    frames: u32,
) -> Result<[(f64, Frame); 2]> {
    let make = |s: &[Step]| {
        FilterChain::from_steps(ctx, s, crate::style::Precision::Rgba8, PathChoice::Auto)
    };
    let mut chains = [make(steps[0])?, make(steps[1])?];
    let mut outs = [Frame::new(1, 1), Frame::new(1, 1)];
    let mut ms = [Vec::new(), Vec::new()];
    // The first frames pay for first use (pipelines, memory); not counted.
    for frame in 0..frames.max(1) + 2 {
        for k in 0..2 {
            chains[k].run(ctx, input, &mut outs[k])?;
            let t = chains[k].last_timing(ctx)?.context("no timestamps")?;
            if frame >= 2 {
                ms[k].push(t.pass_ms.iter().sum::<f64>());
            }
        }
    }
    let [a, b] = outs;
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    Ok([(median(&mut ms[0]), a), (median(&mut ms[1]), b)])
}

/// One row per case and size: full-resolution and pyramid GPU ms, their
/// ratio, PSNR and SSIM of the pyramid result against the full one.
pub fn measure(ctx: &Context, sizes: &[(u32, u32)], frames: u32) -> Result<Vec<serde_json::Value>> {
    println!(
        "{:44} {:>9} {:>10} {:>10} {:>6} {:>8} {:>6}",
        "pyramid", "size", "full ms", "scaled ms", "ratio", "PSNR dB", "SSIM"
    );
    let mut rows = Vec::new();
    let mut all = Vec::new();
    for (label, steps) in cases()? {
        // The scaled steps alone too: what the block itself saves.
        let block: Vec<Step> = steps.iter().filter(|s| s.scale < 1.0).cloned().collect();
        all.push((format!("{label}: its scaled steps"), block));
        all.push((label, steps));
    }
    for (label, steps) in all {
        let full = at_full_resolution(&steps);
        for &(w, h) in sizes {
            let input = crate::demo::scene(w, h, 3.0, 1);
            let [(full_ms, a), (scaled_ms, b)] = time_pair(ctx, [&full, &steps], &input, frames)?;
            let (p, s) = (psnr(&b, &a), ssim(&b, &a));
            println!(
                "{label:44} {:>9} {full_ms:10.2} {scaled_ms:10.2} {:6.2} {p:8.1} {s:6.3}",
                format!("{w}x{h}"),
                scaled_ms / full_ms
            );
            rows.push(serde_json::json!({
                "case": label, "width": w, "height": h, "full_ms": full_ms,
                "scaled_ms": scaled_ms, "ratio": scaled_ms / full_ms, "psnr_db": p, "ssim": s,
            }));
        }
    }
    Ok(rows)
}
