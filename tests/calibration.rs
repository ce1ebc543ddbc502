//! Camera calibration and board poses on synthetic board views made with
//! known intrinsics and lens distortion.
use npr_ar::frame::Frame;
use npr_ar::tracking::apriltag::AprilTagDetector;
use npr_ar::tracking::board::Board;
use npr_ar::tracking::calib::{self, View};
use npr_ar::tracking::intrinsics::Intrinsics;
use npr_ar::tracking::pose::{self, rotation_angle};
use npr_ar::tracking::{synth, Gray, MarkerDetector};

mod common;

use common::bin::{fails_with, npr, Out};

/// A CPU command's clean success.
fn ok(o: &Out) {
    assert_eq!(o.code, 0, "stderr: {}", o.stderr);
}

/// 6x4 tag36h11, 30 mm tags 7.5 mm apart.
fn board() -> Board {
    npr_ar::bench::calibration::bench_board()
}

/// A webcam-like lens: barrel distortion, slightly off-centre.
fn truth() -> Intrinsics {
    npr_ar::bench::calibration::bench_camera()
}

fn detect(det: &mut AprilTagDetector, b: &Board, f: &Frame, name: String) -> View {
    let g = Gray::from_rgba(f.width as usize, f.height as usize, &f.rgba);
    let found = det.detect(&g).unwrap();
    let (object, image) = b.points(&found);
    View {
        name,
        object,
        image,
    }
}

fn views(n: u64, noise: f32) -> Vec<View> {
    let (b, k) = (board(), truth());
    let mut det = AprilTagDetector::new(&["tag36h11"]).unwrap();
    (0..n)
        .map(|s| {
            let (f, _, _) = synth::board_view(&k, &b, noise, 100 + s).unwrap();
            detect(&mut det, &b, &f, format!("view {s}"))
        })
        .collect()
}

#[test]
fn calibration_recovers_the_camera_from_noisy_views() {
    let k = truth();
    let views = views(14, 2.0);
    let points: usize = views.iter().map(|v| v.object.len()).sum();
    assert!(points > 14 * 60, "the board is found: {points} points");
    let t0 = std::time::Instant::now();
    let c = calib::calibrate(&views, 640, 480).unwrap();
    let ms = t0.elapsed().as_secs_f64() * 1e3;
    let e = &c.intrinsics;
    eprintln!(
        "calibration: fx {:.2} fy {:.2} cx {:.2} cy {:.2} dist {:?}, RMS {:.3} px, {} iterations, {ms:.0} ms; std fx {:.2}",
        e.fx, e.fy, e.cx, e.cy, e.distortion, c.rms_px, c.iterations, c.std_dev[0]
    );
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    assert!(rel(e.fx, k.fx) < 0.005 && rel(e.fy, k.fy) < 0.005, "focal");
    assert!(rel(e.cx, k.cx) < 0.005 && rel(e.cy, k.cy) < 0.005, "centre");
    assert!(c.rms_px <= 0.2, "RMS {}", c.rms_px);
    // The distortion is recovered where it matters: at the frame's corner.
    let (u, v) = (5.0, 5.0);
    let (a, b) = (k.undistort_to_pixel(u, v), e.undistort_to_pixel(u, v));
    let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    assert!(d < 1.0, "corner undistorted {d:.2} px off");
    assert_eq!(c.per_view_rms_px.len(), views.len());

    // OpenCV YAML: loads back as written.
    let yaml = c.to_opencv_yaml("test");
    let back = Intrinsics::parse(&yaml, "cam.yaml", 640, 480).unwrap();
    for (a, b) in [
        (back.fx, e.fx),
        (back.fy, e.fy),
        (back.cx, e.cx),
        (back.cy, e.cy),
    ] {
        assert!((a - b).abs() < 1e-6 * b.abs(), "{a} vs {b}");
    }
    for (a, b) in back.distortion.iter().zip(e.distortion) {
        assert!((a - b).abs() < 1e-8, "{a} vs {b}");
    }
}

#[test]
fn degenerate_calibrations_are_refused_with_the_reason() {
    let mut v = views(2, 1.0);
    let e = calib::calibrate(&v, 640, 480).unwrap_err().to_string();
    assert!(e.contains("too few views"), "{e}");
    // A view without the board names itself.
    v.push(View {
        name: "blank.png".into(),
        object: Vec::new(),
        image: Vec::new(),
    });
    let e = calib::calibrate(&v, 640, 480).unwrap_err().to_string();
    assert!(e.contains("blank.png (0 points)"), "{e}");
    // Square-on views: the focal length is undetermined.
    let (b, k) = (board(), truth());
    let mut frontal = Vec::new();
    for i in 0..5 {
        let spin = (i as f64 - 2.0) * 0.2;
        let r =
            glam::DMat3::from_rotation_x(std::f64::consts::PI) * glam::DMat3::from_rotation_z(spin);
        let t = glam::DVec3::new(0.01 * i as f64, -0.01, 0.45 + 0.05 * i as f64);
        let (object, image): (Vec<_>, Vec<_>) = b
            .ids()
            .flat_map(|id| b.corners(id).unwrap())
            .map(|p| (p, k.project(r * p + t)))
            .unzip();
        frontal.push(View {
            name: format!("frontal {i}"),
            object,
            image,
        });
    }
    let e = calib::calibrate(&frontal, 640, 480)
        .unwrap_err()
        .to_string();
    assert!(e.contains("square-on"), "{e}");
}

#[test]
fn a_board_pose_beats_the_best_single_tag() {
    let (b, k) = (board(), truth());
    let mut det = AprilTagDetector::new(&["tag36h11"]).unwrap();
    let (mut board_err, mut tag_err) = (Vec::new(), Vec::new());
    for s in 0..12 {
        let (f, r, _) = synth::board_view(&k, &b, 2.0, 300 + s).unwrap();
        let g = Gray::from_rgba(f.width as usize, f.height as usize, &f.rgba);
        let found = det.detect(&g).unwrap();
        let (object, image) = b.points(&found);
        let p = pose::solve_plane(&k, &object, &image, None).expect("board pose");
        board_err.push(rotation_angle(&p.rotation, &r));
        let best = found
            .iter()
            .filter_map(|d| pose::solve(&k, b.tag_size, &d.corners, None))
            .map(|p| rotation_angle(&p.rotation, &r))
            .fold(f64::INFINITY, f64::min);
        tag_err.push(best);
        // Two tags alone still give the board's pose (object stands on the centre).
        let p2 = pose::solve_plane(&k, &object[..8], &image[..8], None).unwrap();
        assert!(rotation_angle(&p2.rotation, &r).to_degrees() < 3.0);
    }
    let med = |mut v: Vec<f64>| {
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2].to_degrees()
    };
    let (mb, mt) = (med(board_err), med(tag_err));
    eprintln!("median rotation error: board {mb:.4} deg, best single tag {mt:.4} deg");
    assert!(mb < mt, "board {mb} vs best tag {mt}");
}

#[test]
fn generate_a_board_calibrate_from_its_views_and_track_it() {
    let d = common::bin::tmp_dir("calibration", "cli");
    let sheet = d.join("board.pdf");
    let o = npr(
        &[
            "markers",
            "generate",
            "--board",
            "6x4",
            "--size-mm",
            "30",
            "-o",
            sheet.to_str().unwrap(),
        ],
        None,
    );
    ok(&o);
    let written = Board::load(&d.join("board.toml")).unwrap();
    assert_eq!(written, board());
    assert!(std::fs::read(&sheet).unwrap().starts_with(b"%PDF"));
    // The board file is never overwritten, and then the sheet is not written either.
    let svg = d.join("board.svg");
    let o = npr(
        &[
            "markers",
            "generate",
            "--board",
            "6x4",
            "-o",
            svg.to_str().unwrap(),
        ],
        None,
    );
    fails_with(&o, "board.toml already exists");
    assert!(!svg.exists());
    let o = npr(
        &[
            "markers",
            "generate",
            "--board",
            "6x",
            "-o",
            svg.to_str().unwrap(),
        ],
        None,
    );
    fails_with(&o, "COLUMNSxROWS");

    // Views with the bench's known lens.
    let views = d.join("views");
    std::fs::create_dir_all(&views).unwrap();
    let mut y4m = b"YUV4MPEG2 W640 H480 F30:1 Ip A1:1 C444\n".to_vec();
    for s in 0..8u64 {
        let (f, _, _) = synth::board_view(&truth(), &board(), 2.0, 500 + s).unwrap();
        y4m.extend_from_slice(b"FRAME\n");
        y4m.extend(npr_ar::io::y4m::from_rgba(
            &f,
            npr_ar::io::y4m::Chroma::C444,
        ));
        image::RgbaImage::from_raw(f.width, f.height, f.rgba)
            .unwrap()
            .save(views.join(format!("{s}.png")))
            .unwrap();
    }
    // A video works too, thinned to --max-views.
    let video = d.join("views.y4m");
    std::fs::write(&video, &y4m).unwrap();
    let yv = d.join("from-video.yaml");
    let o = npr(
        &[
            "calibrate",
            "--board",
            d.join("board.toml").to_str().unwrap(),
            video.to_str().unwrap(),
            "--max-views",
            "5",
            "-o",
            yv.to_str().unwrap(),
        ],
        None,
    );
    ok(&o);
    assert!(
        o.stderr
            .contains("board found in 8 of 8 frames; 5 views used"),
        "{}",
        o.stderr
    );
    assert!(o.stderr.contains("views.y4m#"), "{}", o.stderr);

    // The live path (the window's loop, headless here, Vulkan validated):
    // the video looped as a camera, a view taken every other frame.
    let yl = d.join("live.yaml");
    let o = npr(
        &[
            "--validate",
            "calibrate",
            "--live",
            "--source",
            video.to_str().unwrap(),
            "--headless",
            "--frames",
            "16",
            "--take-every",
            "2",
            "--board",
            d.join("board.toml").to_str().unwrap(),
            "-o",
            yl.to_str().unwrap(),
        ],
        None,
    );
    ok(&o);
    assert!(
        o.stderr.contains("validation: 0 errors, 0 warnings"),
        "{}",
        o.stderr
    );
    let k = Intrinsics::load(&yl, 640, 480).unwrap();
    assert!((k.fx - truth().fx).abs() / truth().fx < 0.01, "{k:?}");
    // Too few views taken: nothing written.
    let yl2 = d.join("live2.yaml");
    let o = npr(
        &[
            "calibrate",
            "--live",
            "--source",
            video.to_str().unwrap(),
            "--headless",
            "--frames",
            "4",
            "--take-every",
            "2",
            "--board",
            d.join("board.toml").to_str().unwrap(),
            "-o",
            yl2.to_str().unwrap(),
        ],
        None,
    );
    fails_with(&o, "too few views: 2 taken");
    assert!(!yl2.exists());
    let blank = d.join("blank");
    std::fs::create_dir_all(&blank).unwrap();
    let f = npr_ar::demo::scene(640, 480, 0.0, 1);
    image::RgbaImage::from_raw(640, 480, f.rgba)
        .unwrap()
        .save(blank.join("empty.png"))
        .unwrap();
    let yaml = d.join("camera.yaml");
    let board_file = d.join("board.toml");
    let (bf, yf) = (board_file.to_str().unwrap(), yaml.to_str().unwrap());
    let cal = |args: &[&str]| {
        let mut a = vec!["calibrate", "--board", bf];
        a.extend_from_slice(args);
        npr(&a, None)
    };
    let o = cal(&[blank.to_str().unwrap(), "-o", yf]);
    fails_with(&o, "too few views");
    assert!(!yaml.exists());
    let o = cal(&[views.to_str().unwrap(), "-o", yf]);
    ok(&o);
    assert!(o.stderr.contains("RMS"), "{}", o.stderr);
    let k = Intrinsics::load(&yaml, 640, 480).unwrap();
    assert!((k.fx - truth().fx).abs() / truth().fx < 0.01, "{k:?}");
    let o = cal(&[views.to_str().unwrap(), "-o", yf]);
    fails_with(&o, "already exists");

    // track --board --intrinsics: one board pose per frame.
    let first = views.join("0.png");
    let o = npr(
        &[
            "track",
            first.to_str().unwrap(),
            "--board",
            bf,
            "--intrinsics",
            yf,
        ],
        None,
    );
    ok(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let b = &v[0]["board"];
    assert_eq!(b["tags"], 24, "{b}");
    assert!(b["reprojection_error_px"].as_f64().unwrap() < 0.5, "{b}");
    // A bad board file names its line.
    let bad = d.join("bad.toml");
    std::fs::write(&bad, board().to_toml().replace("rows = 4", "rows = 99")).unwrap();
    let o = npr(
        &[
            "track",
            first.to_str().unwrap(),
            "--board",
            bad.to_str().unwrap(),
        ],
        None,
    );
    fails_with(&o, "bad.toml:5:");
}

#[test]
fn the_calibration_overlay_counts_views_and_maps_coverage() {
    use npr_ar::live::calibration::Session;
    let (b, k) = (board(), truth());
    let mut s = Session::new(b.clone()).unwrap();
    assert!(s.lines()[0].contains("0 views") && s.lines()[0].contains("at least 3"));
    let blank = npr_ar::demo::scene(640, 480, 0.0, 2);
    s.take(&blank, "blank".into());
    assert!(
        s.lines()[2].contains("board not found (0 of its tags seen)"),
        "{:?}",
        s.lines()
    );
    let mut last = blank;
    for i in 0..3 {
        let (f, _, _) = synth::board_view(&k, &b, 1.0, 40 + i).unwrap();
        s.take(&f, format!("v{i}"));
        last = f;
    }
    let lines = s.lines();
    assert!(
        lines[0].contains("3 views") && lines[0].contains("Enter: calibrate"),
        "{lines:?}"
    );
    assert!(lines[2].contains("view 3 taken (24 tags)"), "{lines:?}");
    assert!(lines.iter().all(|l| l.len() <= 80), "{lines:?}");
    // The map: 9 rows of 16 cells (two characters each), some covered, not all.
    assert_eq!(lines.len(), 4 + 9);
    let map: String = lines[4..].concat();
    assert_eq!(map.len(), 2 * 16 * 9);
    assert!(map.contains('#') && map.contains('.'), "{map}");
    assert!(s.covered() > 0.1 && s.covered() < 0.9, "{}", s.covered());
    // As the window shows it (for a look).
    npr_ar::live::overlay::draw_box(&mut last, &lines, true);
    let d = common::bin::tmp_dir("calibration", "overlay");
    image::RgbaImage::from_raw(640, 480, last.rgba)
        .unwrap()
        .save(d.join("overlay.png"))
        .unwrap();
}
