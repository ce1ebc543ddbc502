//! `bench --templates`: ARToolKit template markers on synthetic frames
//! (detection rate by size, corner error, false positives, ms per frame),
//! exportable for scripts/compare-artoolkit.py, which runs ARToolKit 5 on
//! the same frames.
#![forbid(unsafe_code)]

use super::percentile;
use crate::tracking::intrinsics::Intrinsics;
use crate::tracking::synth;
use crate::tracking::template::{self, TemplateDetector};
use anyhow::{Context as _, Result};
use std::path::Path;
use std::time::Instant;

/// Side buckets, pixels: the 20-200 range cut where detection
/// changes (below 40 the 16 cells are under 1.3 px each).
const BUCKETS: [(f64, f64); 4] = [(20.0, 40.0), (40.0, 75.0), (75.0, 120.0), (120.0, 201.0)];

pub fn measure(frames: u32, export: Option<&str>, force: bool) -> Result<()> {
    let k = Intrinsics::from_fov(640, 480, 60.0);
    let pattern = template::letters_pattern();
    let det = TemplateDetector::new(vec![pattern.clone()]);
    if let Some(dir) = export {
        super::prepare_export(dir, force)?;
        std::fs::write(Path::new(dir).join("letters.patt"), pattern.to_patt())
            .with_context(|| format!("writing {dir}/letters.patt"))?;
    }
    let save = super::save_png;
    let img = template::marker_image(&pattern, 160, 40);
    let n = frames.max(1) as u64;
    let mut by_bucket = [(0u32, 0u32); BUCKETS.len()];
    let (mut errors, mut times, mut truth) = (Vec::new(), Vec::new(), Vec::new());
    let mut missed_square = [0u32; BUCKETS.len()];
    let mut low_correlation: Vec<f32> = Vec::new();
    for seed in 0..n {
        let Some(t) = synth::template_frame(&k, &img, 7000 + seed) else {
            continue;
        };
        let Some(corners) = t.corners else {
            continue;
        };
        let (f, side, tilt) = (t.frame, t.side_px, t.tilt_deg);
        if let Some(dir) = export {
            save(Path::new(dir).join(format!("{seed:05}.png")), &f)?;
        }
        let t0 = Instant::now();
        let dets = det.detect(&f);
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        let bucket = BUCKETS
            .iter()
            .position(|b| side >= b.0 && side < b.1)
            .unwrap_or(0);
        by_bucket[bucket].1 += 1;
        let corner_error = |c: &[[f64; 2]; 4]| {
            (0..4)
                .map(|i| (c[i][0] - corners[i][0]).hypot(c[i][1] - corners[i][1]))
                .sum::<f64>()
                / 4.0
        };
        // Found = the right corners in the right order (TL first).
        let outcome = match dets.first().map(|d| corner_error(&d.corners)) {
            Some(err) if err < 3.0 => {
                by_bucket[bucket].0 += 1;
                errors.push(err);
                "found".to_string()
            }
            _ => {
                // Why not: no square there, or a square whose picture did
                // not correlate (best correlation kept).
                let near = det.candidates(&f).into_iter().find(|c| {
                    (0..4).any(|r| {
                        let turned: [[f64; 2]; 4] =
                            std::array::from_fn(|i| c.square.corners[(i + r) % 4]);
                        corner_error(&turned) < 3.0
                    })
                });
                match near {
                    None => {
                        missed_square[bucket] += 1;
                        "no square".to_string()
                    }
                    Some(c) => {
                        let best = c.sharp.correlation.max(c.seen.correlation);
                        low_correlation.push(best);
                        format!("correlation {best:.2}")
                    }
                }
            }
        };
        if export.is_some() {
            // Our outcome per frame, so a comparison can list who missed what.
            truth.push(serde_json::json!({
                "frame": format!("{seed:05}.png"),
                "corners": corners,
                "side_px": side,
                "tilt_deg": tilt,
                "ours": outcome,
            }));
        }
    }
    let mut false_pos = 0;
    // The best correlation any square of a marker-free frame reaches: the
    // acceptance thresholds must stay above it.
    let (mut free_best, mut free_blurred) = (0.0f32, 0.0f32);
    let free = (n * 2).max(1);
    for seed in 0..free {
        let f = synth::distractor_frame(640, 480, 9000 + seed);
        if let Some(dir) = export {
            save(
                Path::new(dir).join("free").join(format!("{seed:05}.png")),
                &f,
            )?;
        }
        for c in det.candidates(&f) {
            false_pos += usize::from(det.accept(&c).is_some());
            // What decides: the correlation of squares whose picture has
            // an ink contrast (accept() rejects the others).
            if c.contrast_fits(&c.sharp) {
                free_best = free_best.max(c.sharp.correlation);
            }
            if c.contrast_fits(&c.seen) {
                free_blurred = free_blurred.max(c.seen.correlation);
            }
        }
    }
    let found: u32 = by_bucket.iter().map(|b| b.0).sum();
    println!("template markers (a hiro-style letters pattern), 640x480, {n} synthetic frames (20-200 px, tilt <= 65 deg, blur, noise, gradients, JPEG 60-95) + {free} marker-free with distractors");
    println!("  found (corners < 3 px, TL first): {found}/{n}");
    for (b, (f, t)) in BUCKETS.iter().zip(by_bucket) {
        println!("    side {:3.0}-{:3.0} px: {f}/{t}", b.0, b.1.min(200.0));
    }
    println!(
        "  misses: no square found {missed_square:?} (by bucket); square found but not accepted (bars: sharp {}, seen {}), best correlation: {:?}",
        det.threshold,
        det.threshold + template::BLURRED_MARGIN,
        low_correlation
            .iter()
            .map(|c| (c * 100.0).round() / 100.0)
            .collect::<Vec<_>>()
    );
    println!("  false positives:       {false_pos} (best correlation of a marker-free square with an ink contrast: {free_best:.3}, with the seen patterns {free_blurred:.3})");
    println!(
        "  corner error px:       median {:.3}",
        percentile(&mut errors, 0.5)
    );
    println!(
        "  ms per frame:          median {:.2}, p95 {:.2}",
        percentile(&mut times.clone(), 0.5),
        percentile(&mut times, 0.95)
    );
    if let Some(dir) = export {
        let path = Path::new(dir).join("truth.json");
        std::fs::write(&path, serde_json::to_string_pretty(&truth)?)
            .with_context(|| format!("writing {}", path.display()))?;
        println!("  frames, truth and letters.patt written to {dir}");
    }
    Ok(())
}
