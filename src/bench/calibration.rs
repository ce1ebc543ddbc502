//! `bench --calibration`: camera calibration on synthetic board views made
//! with a known lens (intrinsics error, RMS, time), and board poses against
//! single-tag poses (rotation error, jitter on a still scene). Exportable
//! for scripts/compare-opencv-calibration.py, which runs OpenCV's
//! `calibrateCamera` on the same views.
#![forbid(unsafe_code)]

use crate::tracking::apriltag::AprilTagDetector;
use crate::tracking::board::Board;
use crate::tracking::calib::{self, View};
use crate::tracking::intrinsics::Intrinsics;
use crate::tracking::pose::{self, rotation_angle};
use crate::tracking::{synth, Gray, MarkerDetector};
use anyhow::{Context as _, Result};
use std::path::Path;
use std::time::Instant;

/// The board the bench (and the tests) print: 6x4 tag36h11, 30 mm tags.
pub fn bench_board() -> Board {
    Board {
        family: "tag36h11".into(),
        columns: 6,
        rows: 4,
        first_id: 0,
        tag_size: 0.03,
        spacing: 0.0075,
    }
}

/// A webcam-like lens: barrel distortion, principal point off-centre.
pub fn bench_camera() -> Intrinsics {
    Intrinsics {
        width: 640,
        height: 480,
        fx: 612.0,
        fy: 608.0,
        cx: 327.5,
        cy: 233.0,
        distortion: [-0.21, 0.09, 0.0012, -0.0008, 0.0],
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

pub fn measure(views: u32, export: Option<&str>, force: bool) -> Result<()> {
    let (board, k) = (bench_board(), bench_camera());
    let n = views.clamp(calib::MIN_VIEWS as u32, calib::MAX_VIEWS as u32) as u64;
    if let Some(dir) = export {
        super::prepare_export(dir, force)?;
        std::fs::write(Path::new(dir).join("board.toml"), board.to_toml())
            .with_context(|| format!("writing {dir}/board.toml"))?;
        std::fs::create_dir_all(Path::new(dir).join("views"))
            .with_context(|| format!("creating {dir}/views"))?;
    }
    let mut det = AprilTagDetector::new(&["tag36h11"])?;
    let (mut found, mut detect_ms, mut truth) = (Vec::new(), Vec::new(), Vec::new());
    let (mut board_err, mut tag_err) = (Vec::new(), Vec::new());
    for s in 0..n {
        let (f, r, t) = synth::board_view(&k, &board, 2.0, 100 + s)?;
        let name = format!("{s:03}.png");
        if let Some(dir) = export {
            super::save_png(Path::new(dir).join("views").join(&name), &f)?;
            truth.push(serde_json::json!({ "frame": name, "rotation": r.transpose().to_cols_array(), "translation": t.to_array() }));
        }
        let t0 = Instant::now();
        let g = Gray::from_rgba(f.width as usize, f.height as usize, &f.rgba);
        let dets = det.detect(&g)?;
        detect_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        let (object, image) = board.points(&dets);
        // Poses with the true camera: the board's against each tag's.
        if let Some(p) = pose::solve_plane(&k, &object, &image, None) {
            board_err.push(rotation_angle(&p.rotation, &r).to_degrees());
            let best = dets
                .iter()
                .filter_map(|d| pose::solve(&k, board.tag_size, &d.corners, None))
                .map(|p| {
                    // Tag frames share the board's axes; only the origin moves.
                    rotation_angle(&p.rotation, &r).to_degrees()
                })
                .fold(f64::INFINITY, f64::min);
            tag_err.push(best);
        }
        found.push(View {
            name,
            object,
            image,
        });
    }
    let t0 = Instant::now();
    let c = calib::calibrate(&found, k.width, k.height)?;
    let solve_ms = t0.elapsed().as_secs_f64() * 1e3;
    let e = &c.intrinsics;
    let pct = |a: f64, b: f64| 100.0 * (a - b) / b;
    println!(
        "calibration, {n} synthetic 640x480 views of a 6x4 tag36h11 board (sensor noise 2 steps), true fx 612 fy 608 cx 327.5 cy 233 k1 -0.21 k2 0.09:"
    );
    println!(
        "  estimated fx {:.2} ({:+.3}%) fy {:.2} ({:+.3}%) cx {:.2} ({:+.3}%) cy {:.2} ({:+.3}%)",
        e.fx,
        pct(e.fx, k.fx),
        e.fy,
        pct(e.fy, k.fy),
        e.cx,
        pct(e.cx, k.cx),
        e.cy,
        pct(e.cy, k.cy)
    );
    println!(
        "  k1 {:.4} k2 {:.4} p1 {:.5} p2 {:.5} k3 {:.4}; RMS {:.3} px; {} iterations, {solve_ms:.0} ms to solve; detection median {:.1} ms per view",
        e.distortion[0],
        e.distortion[1],
        e.distortion[2],
        e.distortion[3],
        e.distortion[4],
        c.rms_px,
        c.iterations,
        median(detect_ms)
    );
    println!(
        "board pose vs the best single tag of the same view (true camera), median rotation error: board {:.3} deg, best tag {:.3} deg",
        median(board_err),
        median(tag_err)
    );
    // Jitter: one still view, 30 noise draws.
    let (f0, r, t) = synth::board_view(&k, &board, 0.0, 7)?;
    let (mut jb, mut jt) = (Vec::new(), Vec::new());
    for s in 0..30u64 {
        let mut f = f0.clone();
        synth::noise_and_light(&mut f, 2.0, 0.0, &mut crate::demo::Rng::new(900 + s));
        let dets = det.detect(&Gray::from_rgba(
            f.width as usize,
            f.height as usize,
            &f.rgba,
        ))?;
        let (object, image) = board.points(&dets);
        if let Some(p) = pose::solve_plane(&k, &object, &image, None) {
            jb.push(p.rotation);
        }
        if let Some(p) = dets
            .iter()
            .find(|d| d.id == 0)
            .and_then(|d| pose::solve(&k, board.tag_size, &d.corners, None))
        {
            jt.push(p.rotation);
        }
    }
    let spread = |v: &[glam::DMat3]| {
        let Some(first) = v.first() else {
            return f64::NAN;
        };
        let angles: Vec<f64> = v
            .iter()
            .map(|m| rotation_angle(m, first).to_degrees())
            .collect();
        (angles.iter().map(|a| a * a).sum::<f64>() / angles.len() as f64).sqrt()
    };
    println!(
        "still scene (tilt {:.0} deg, 30 noise draws): rotation jitter (RMS about the first) board {:.3} deg, tag 0 alone {:.3} deg",
        r.z_axis.dot(-t.normalize()).acos().to_degrees(),
        spread(&jb),
        spread(&jt)
    );
    if let Some(dir) = export {
        let camera = serde_json::json!({
            "camera_matrix": [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
            "distortion_coefficients": k.distortion,
            "views": truth,
        });
        std::fs::write(
            Path::new(dir).join("truth.json"),
            serde_json::to_string_pretty(&camera)?,
        )
        .with_context(|| format!("writing {dir}/truth.json"))?;
        println!("exported {n} views to {dir}/views, the board file and truth.json");
    }
    Ok(())
}
