//! Marker tracking against synthetic frames with exact ground truth.
use glam::{DMat3, DVec3, DVec4};
use npr_ar::tracking::apriltag::{family, AprilTagDetector};
use npr_ar::tracking::filter::{OneEuroConfig, PoseFilter};
use npr_ar::tracking::intrinsics::Intrinsics;
use npr_ar::tracking::pose::{self, rotation_angle, MarkerPose};
use npr_ar::tracking::{synth, Gray, MarkerDetector};

const SIZE: f64 = 0.08; // marker side, metres

fn k640() -> Intrinsics {
    Intrinsics::from_fov(640, 480, 60.0)
}

fn gray(f: &npr_ar::frame::Frame) -> Gray {
    Gray::from_rgba(f.width as usize, f.height as usize, &f.rgba)
}

fn corner_error(a: &[[f64; 2]; 4], b: &[[f64; 2]; 4]) -> f64 {
    (0..4)
        .map(|i| ((a[i][0] - b[i][0]).powi(2) + (a[i][1] - b[i][1]).powi(2)).sqrt())
        .fold(0.0, f64::max)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

#[test]
fn corner_order_and_pixel_centres_follow_opencv() {
    let fam = family("tag36h11").unwrap();
    let mut det = AprilTagDetector::new(&["tag36h11"]).unwrap();
    // An upright tag, then the same tag turned by 90 degrees in the image:
    // the reported TL follows the tag's own top-left.
    let upright = [
        [200.0, 100.0],
        [360.0, 100.0],
        [360.0, 260.0],
        [200.0, 260.0],
    ];
    let turned = [upright[3], upright[0], upright[1], upright[2]];
    for corners in [upright, turned] {
        let mut f = npr_ar::frame::Frame::new(640, 480);
        f.rgba.fill(200);
        synth::warp_tag(&mut f, &fam, 7, &corners, 1.0).unwrap();
        let found = det.detect(&gray(&f)).unwrap();
        assert_eq!(found.len(), 1);
        assert_eq!((found[0].id, found[0].family.as_str()), (7, "tag36h11"));
        let e = corner_error(&found[0].corners, &corners);
        assert!(
            e < 0.25,
            "corners {:?} vs {corners:?} ({e} px)",
            found[0].corners
        );
    }
}

#[test]
fn ippe_recovers_exact_poses_and_both_solutions() {
    let k = k640();
    for (i, tilt) in [0.0f64, 20.0, 45.0, 65.0].iter().enumerate() {
        let r = DMat3::from_rotation_y(tilt.to_radians())
            * DMat3::from_rotation_x(std::f64::consts::PI)
            * DMat3::from_rotation_z(0.3 * i as f64);
        let t = DVec3::new(0.02, -0.01, 0.5);
        let px = pose::marker_corners(SIZE).map(|p| k.project(r * p + t));
        let both = pose::solve_both(&k, SIZE, &px).unwrap();
        let best = &both[0];
        assert!(
            rotation_angle(&best.rotation, &r).to_degrees() < 0.01,
            "tilt {tilt}: {:?}",
            best.rotation
        );
        assert!((best.translation - t).length() < 1e-6);
        assert!(best.reprojection_error_px < 1e-6);
        // The mirror solution exists and is worse (or equal when head-on).
        assert!(both[1].reprojection_error_px >= best.reprojection_error_px);
    }
}

#[test]
fn view_and_projection_put_the_marker_where_the_camera_saw_it() {
    let mut k = k640();
    k.cx = 322.5;
    k.cy = 236.0;
    let r = DMat3::from_rotation_x(2.6) * DMat3::from_rotation_z(0.4);
    let t = DVec3::new(-0.03, 0.02, 0.4);
    let p = MarkerPose {
        rotation: r,
        translation: t,
        reprojection_error_px: 0.0,
    };
    let clip = k.projection(0.01, 10.0) * pose::view_matrix(&p);
    for m in pose::marker_corners(SIZE) {
        let expected = k.project(r * m + t);
        let c = clip * DVec4::new(m.x, m.y, m.z, 1.0);
        let (nx, ny, nz) = (c.x / c.w, c.y / c.w, c.z / c.w);
        // Vulkan: framebuffer x = (nx + 1) / 2 * w, pixel centres at +0.5.
        let u = (nx + 1.0) * 0.5 * k.width as f64 - 0.5;
        let v = (ny + 1.0) * 0.5 * k.height as f64 - 0.5;
        assert!(
            (u - expected[0]).abs() < 1e-6 && (v - expected[1]).abs() < 1e-6,
            "({u}, {v}) vs {expected:?}"
        );
        assert!((0.0..=1.0).contains(&nz));
    }
}

#[test]
fn distortion_round_trips() {
    let mut k = k640();
    k.distortion = [-0.28, 0.09, 0.001, -0.0015, -0.01];
    for (x, y) in [(0.0, 0.0), (0.2, -0.1), (-0.45, 0.3), (0.5, 0.37)] {
        let (xd, yd) = k.distort_normalized(x, y);
        let (u, v) = (k.fx * xd + k.cx, k.fy * yd + k.cy);
        let (x2, y2) = k.undistort_pixel(u, v);
        assert!(
            (x - x2).abs() < 1e-9 && (y - y2).abs() < 1e-9,
            "({x}, {y}) -> ({x2}, {y2})"
        );
    }
}

#[test]
fn intrinsics_files() {
    let d = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("intrinsics");
    std::fs::create_dir_all(&d).unwrap();
    let yaml = d.join("cam.yml");
    std::fs::write(&yaml, "%YAML:1.0\n---\nimage_width: 1280\nimage_height: 960\ncamera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1000., 0., 639.5, 0., 1000., 479.5, 0., 0., 1. ]\ndistortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n   data: [ -0.1, 0.01, 0., 0., 0. ]\n").unwrap();
    let k = Intrinsics::load(&yaml, 640, 480).unwrap();
    assert_eq!(
        (k.fx, k.cx, k.cy),
        (500.0, 319.5, 239.5),
        "scaled from 1280x960"
    );
    assert_eq!(k.distortion[0], -0.1);
    let json = d.join("cam.json");
    std::fs::write(&json, r#"{"camera_matrix": [[600, 0, 320], [0, 610, 240], [0, 0, 1]], "distortion_coefficients": [0.1, 0, 0, 0, 0]}"#).unwrap();
    let k = Intrinsics::load(&json, 640, 480).unwrap();
    assert_eq!((k.fx, k.fy), (600.0, 610.0));
    for (name, text, needle) in [
        ("bad.json", "{\"camera_matrix\": [1, 2]}", "9"),
        ("bad2.json", "{not json", "invalid JSON"),
        ("bad.yml", "hello: 1\n", "camera_matrix"),
        (
            "bad2.yml",
            "camera_matrix: !!opencv-matrix\n data: [ 1, x, 3 ]\n",
            "not a number",
        ),
        (
            "neg.json",
            "{\"camera_matrix\": [-1, 0, 0, 0, 1, 0, 0, 0, 1]}",
            "positive",
        ),
    ] {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let e = Intrinsics::load(&p, 640, 480).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(needle), "{e}");
    }
}

#[test]
fn detection_accuracy_on_synthetic_frames() {
    let k = k640();
    let fam = family("tag36h11").unwrap();
    let mut det = AprilTagDetector::new(&["tag36h11"]).unwrap();
    let n = 120;
    let (mut found, mut corner_err, mut rot_err) = (0, Vec::new(), Vec::new());
    let mut misses = Vec::new();
    for seed in 0..n {
        let s = synth::random_frame(
            &k,
            &fam,
            (seed % 50) as usize,
            SIZE,
            (16.0, 200.0),
            65.0,
            seed,
        )
        .unwrap();
        let truth = s.corners.unwrap();
        let dets = det.detect(&gray(&s.frame)).unwrap();
        assert!(
            dets.iter().all(|d| d.id == (seed % 50) as u32),
            "seed {seed}: wrong id {:?}",
            dets.iter().map(|d| d.id).collect::<Vec<_>>()
        );
        if let Some(d) = dets.first() {
            found += 1;
            corner_err.push(corner_error(&d.corners, &truth));
            if let Some(p) = pose::solve(&k, SIZE, &d.corners, None) {
                rot_err.push(rotation_angle(&p.rotation, &s.rotation).to_degrees());
            }
        } else {
            misses.push((s.side_px.round(), s.tilt_deg.round()));
        }
    }
    let rate = found as f64 / n as f64;
    let (ce, re) = (median(&mut corner_err), median(&mut rot_err));
    eprintln!("detected {found}/{n} ({:.1}%), median corner error {ce:.3} px, median rotation error {re:.3} deg; misses (side px, tilt deg): {misses:?}", rate * 100.0);
    assert!(rate >= 0.88, "detection rate {rate}");
    assert!(ce <= 0.2, "median corner error {ce}");
    assert!(re <= 0.5, "median rotation error {re}");
}

#[test]
fn no_false_positives_on_marker_free_frames() {
    let mut det = AprilTagDetector::new(&["tag36h11", "tag25h9"]).unwrap();
    for seed in 0..40 {
        let f = synth::distractor_frame(640, 480, seed);
        let dets = det.detect(&gray(&f)).unwrap();
        assert!(
            dets.is_empty(),
            "seed {seed}: false positives {:?}",
            dets.iter().map(|d| d.id).collect::<Vec<_>>()
        );
    }
}

fn noisy_pose(rng: &mut npr_ar::demo::Rng, t: DVec3, r: DMat3, sd_t: f64, sd_r: f64) -> MarkerPose {
    let n = |rng: &mut npr_ar::demo::Rng| rng.normal() as f64;
    let w = DVec3::new(n(rng), n(rng), n(rng)) * sd_r;
    let dr = if w.length() > 0.0 {
        DMat3::from_axis_angle(w.normalize(), w.length())
    } else {
        DMat3::IDENTITY
    };
    MarkerPose {
        rotation: dr * r,
        translation: t + DVec3::new(n(rng), n(rng), n(rng)) * sd_t,
        reprojection_error_px: 0.0,
    }
}

#[test]
fn pose_filter_removes_jitter_and_keeps_lag_low() {
    let mut rng = npr_ar::demo::Rng::new(3);
    let dt = 1.0 / 30.0;
    let (t0, r0) = (DVec3::new(0.0, 0.0, 0.5), DMat3::from_rotation_x(3.0));
    // Still marker: raw jitter 1 mm / 0.3 deg.
    let mut f = PoseFilter::new(OneEuroConfig::default(), true);
    let (mut raw, mut filt, mut raw_r, mut filt_r) = (0.0, 0.0, 0.0, 0.0);
    for i in 0..300 {
        let p = noisy_pose(&mut rng, t0, r0, 0.001, 0.3f64.to_radians());
        let q = f.update(&p, dt);
        if i > 30 {
            raw += (p.translation - t0).length_squared();
            filt += (q.translation - t0).length_squared();
            raw_r += rotation_angle(&p.rotation, &r0).powi(2);
            filt_r += rotation_angle(&q.rotation, &r0).powi(2);
        }
    }
    let (jt, jr) = ((filt / raw).sqrt(), (filt_r / raw_r).sqrt());
    eprintln!(
        "still marker: filtered jitter {:.0}% of raw (translation), {:.0}% (rotation)",
        jt * 100.0,
        jr * 100.0
    );
    assert!(jt < 0.5 && jr < 0.5, "jitter ratio {jt} / {jr}");
    // Moving marker, 0.3 m/s sideways: the filtered pose trails by little.
    let mut f = PoseFilter::new(OneEuroConfig::default(), true);
    let mut lag = 0.0f64;
    for i in 0..90 {
        let t = t0 + DVec3::new(0.3 * i as f64 * dt, 0.0, 0.0);
        let q = f.update(&noisy_pose(&mut rng, t, r0, 0.001, 0.0), dt);
        if i > 30 {
            lag = lag.max((q.translation.x - t.x).abs());
        }
    }
    eprintln!(
        "moving at 0.3 m/s: lag at most {:.1} mm ({:.1} frames)",
        lag * 1000.0,
        lag / (0.3 * dt)
    );
    assert!(lag < 0.3 * dt * 2.0, "lag {lag} m is more than two frames");
    // Off on request: the raw pose passes through.
    let mut off = PoseFilter::new(OneEuroConfig::default(), false);
    let p = noisy_pose(&mut rng, t0, r0, 0.01, 0.0);
    assert_eq!(off.update(&p, dt).translation, p.translation);
}

#[test]
fn bad_frames_are_errors() {
    let mut det = AprilTagDetector::new(&["tag36h11"]).unwrap();
    let tiny = Gray {
        width: 4,
        height: 4,
        data: vec![0; 16],
    };
    assert!(det.detect(&tiny).is_err());
    let wrong = Gray {
        width: 64,
        height: 64,
        data: vec![0; 10],
    };
    assert!(det.detect(&wrong).is_err());
    assert!(AprilTagDetector::new(&["tag99h1"])
        .err()
        .unwrap()
        .to_string()
        .contains("tag36h11"));
}
