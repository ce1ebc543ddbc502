//! Capture plumbing: the ring buffer, pixel-format conversion against CPU
//! references, and device failure through the source trait with a fake camera.
use npr_ar::capture::convert::{to_rgba, yuv_to_rgb, PixelFormat};
use npr_ar::capture::ring::FrameRing;
use npr_ar::capture::source::{
    CaptureStatus, CaptureThread, CapturedFrame, LiveSource, Pixels, SourceError,
};
use npr_ar::frame::Frame;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

#[test]
fn ring_hands_out_the_newest_and_counts_drops() {
    let ring = FrameRing::new(3);
    assert_eq!(ring.take_newest(), None::<u32>);
    for i in 0..10 {
        ring.push(i);
    }
    // Capacity 3: 7 overwritten; taking the newest drops the other 2.
    assert_eq!(ring.take_newest(), Some(9));
    let s = ring.stats();
    assert_eq!((s.pushed, s.taken, s.dropped), (10, 1, 9));
    assert_eq!(ring.take_newest(), None);
    // The producer never blocks, with nobody consuming.
    let t0 = Instant::now();
    for i in 0..100_000 {
        ring.push(i);
    }
    assert!(t0.elapsed() < Duration::from_secs(2));
    assert_eq!(ring.wait_newest(Duration::from_millis(1)), Some(99_999));
    // An empty ring times out instead of hanging.
    let t0 = Instant::now();
    assert_eq!(ring.wait_newest(Duration::from_millis(50)), None);
    assert!(t0.elapsed() >= Duration::from_millis(45));
}

fn test_rgb(w: usize, h: usize) -> Vec<[u8; 3]> {
    (0..w * h)
        .map(|i| {
            [
                (i * 7 % 256) as u8,
                (i * 13 % 256) as u8,
                (255 - i * 3 % 256) as u8,
            ]
        })
        .collect()
}

#[test]
fn rgb_and_bgr_convert_exactly() {
    let (w, h) = (33, 7);
    let px = test_rgb(w, h);
    let rgb: Vec<u8> = px.iter().flatten().copied().collect();
    let bgr: Vec<u8> = px.iter().flat_map(|p| [p[2], p[1], p[0]]).collect();
    for (fmt, data) in [(PixelFormat::Rgb24, rgb), (PixelFormat::Bgr24, bgr)] {
        let f = to_rgba(fmt, &data, w, h).unwrap();
        for (i, p) in px.iter().enumerate() {
            assert_eq!(
                &f.rgba[i * 4..i * 4 + 4],
                &[p[0], p[1], p[2], 255],
                "{fmt:?} pixel {i}"
            );
        }
    }
}

#[test]
fn yuyv_and_nv12_match_the_bt601_reference() {
    let (w, h): (usize, usize) = (17, 9); // odd sizes: chroma is shared by pixel pairs/quads
    let ys: Vec<u8> = (0..w * h).map(|i| (16 + i * 5 % 220) as u8).collect();
    let cw = w.div_ceil(2);
    let us: Vec<u8> = (0..cw * h).map(|i| (30 + i * 11 % 190) as u8).collect();
    let vs: Vec<u8> = (0..cw * h).map(|i| (40 + i * 17 % 180) as u8).collect();
    // YUYV: per row, pairs Y0 U Y1 V.
    let mut yuyv = Vec::new();
    for y in 0..h {
        for c in 0..cw {
            let (x0, x1) = (2 * c, (2 * c + 1).min(w - 1));
            yuyv.extend_from_slice(&[
                ys[y * w + x0],
                us[y * cw + c],
                ys[y * w + x1],
                vs[y * cw + c],
            ]);
        }
    }
    let f = to_rgba(PixelFormat::Yuyv, &yuyv, w, h).unwrap();
    for y in 0..h {
        for x in 0..w {
            let e = yuv_to_rgb(ys[y * w + x], us[y * cw + x / 2], vs[y * cw + x / 2]);
            assert_eq!(&f.rgba[(y * w + x) * 4..][..3], &e, "YUYV ({x}, {y})");
        }
    }
    // NV12: Y plane, then interleaved UV at half resolution.
    let ch = h.div_ceil(2);
    let mut nv12 = ys.clone();
    for cy in 0..ch {
        for c in 0..cw {
            nv12.extend_from_slice(&[us[cy * cw + c], vs[cy * cw + c]]);
        }
    }
    let f = to_rgba(PixelFormat::Nv12, &nv12, w, h).unwrap();
    for y in 0..h {
        for x in 0..w {
            let e = yuv_to_rgb(
                ys[y * w + x],
                us[(y / 2) * cw + x / 2],
                vs[(y / 2) * cw + x / 2],
            );
            assert_eq!(&f.rgba[(y * w + x) * 4..][..3], &e, "NV12 ({x}, {y})");
        }
    }
    // The reference itself: grey stays grey, limited range maps to full.
    assert_eq!(yuv_to_rgb(16, 128, 128), [0, 0, 0]);
    assert_eq!(yuv_to_rgb(235, 128, 128), [255, 255, 255]);
}

#[test]
fn mjpeg_decodes_and_bad_frames_are_errors() {
    let src = npr_ar::demo::scene(64, 48, 0.0, 2);
    let rgb: Vec<u8> = src
        .rgba
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
        .encode(&rgb, 64, 48, image::ExtendedColorType::Rgb8)
        .unwrap();
    let f = to_rgba(PixelFormat::Mjpeg, &jpeg, 64, 48).unwrap();
    let err: f64 = f
        .rgba
        .iter()
        .zip(&src.rgba)
        .map(|(a, b)| a.abs_diff(*b) as f64)
        .sum::<f64>()
        / f.rgba.len() as f64;
    assert!(err < 4.0, "mean abs error {err}");
    // Not a JPEG at all (a truncated one decodes, padded, as webcams need).
    assert!(to_rgba(PixelFormat::Mjpeg, &[0u8; 100], 64, 48).is_err());
    assert!(to_rgba(PixelFormat::Mjpeg, &jpeg, 32, 48)
        .unwrap_err()
        .to_string()
        .contains("negotiated"));
    let e = to_rgba(PixelFormat::Yuyv, &[0; 10], 64, 48)
        .unwrap_err()
        .to_string();
    assert!(e.contains("6144"), "{e}");
    assert_eq!(PixelFormat::from_fourcc(b"YUYV"), Some(PixelFormat::Yuyv));
    assert_eq!(PixelFormat::from_fourcc(b"H264"), None);
}

/// A scripted camera: delivers frames, vanishes after `vanish_after`,
/// refuses to open while `unplugged`, and can insist on a bad format.
struct FakeCamera {
    sent: u64,
    vanish_after: u64,
    unplugged: Arc<Mutex<bool>>,
    bad_format: bool,
}

impl LiveSource for FakeCamera {
    fn name(&self) -> String {
        "camera /dev/fake0".into()
    }
    fn open(&mut self) -> Result<(), SourceError> {
        if self.bad_format {
            return Err(SourceError::Unsupported(
                "/dev/fake0 offers only H264, which npr-ar cannot decode".into(),
            ));
        }
        if *self.unplugged.lock().unwrap() {
            return Err(SourceError::Unavailable(
                self.name(),
                "no such device".into(),
            ));
        }
        Ok(())
    }
    fn next(&mut self) -> Result<CapturedFrame, SourceError> {
        std::thread::sleep(Duration::from_millis(2));
        if self.sent == self.vanish_after {
            *self.unplugged.lock().unwrap() = true;
            self.sent += 1;
            return Err(SourceError::Lost(self.name(), "read failed: ENODEV".into()));
        }
        self.sent += 1;
        Ok(CapturedFrame {
            pixels: std::sync::Arc::new(Pixels::Rgba(Frame::new(8, 8))),
            captured: Instant::now(),
            sequence: self.sent,
            making: (Instant::now(), Instant::now()),
        })
    }
}

fn wait_for(t: &CaptureThread, want: impl Fn(&CaptureStatus) -> bool) -> CaptureStatus {
    let t0 = Instant::now();
    loop {
        let s = t.status();
        if want(&s) || t0.elapsed() > Duration::from_secs(5) {
            return s;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_vanishing_camera_is_reported_and_reconnects() {
    let unplugged = Arc::new(Mutex::new(false));
    let cam = FakeCamera {
        sent: 0,
        vanish_after: 5,
        unplugged: unplugged.clone(),
        bad_format: false,
    };
    let t = CaptureThread::start(Box::new(cam), 4, Duration::from_millis(5));
    let s = wait_for(&t, |s| matches!(s, CaptureStatus::Lost(_)));
    match &s {
        CaptureStatus::Lost(m) => assert!(
            m.contains("disappeared") || m.contains("not available"),
            "{m}"
        ),
        other => panic!("expected Lost, got {other:?}"),
    }
    let before = t.ring.stats().pushed;
    assert_eq!(before, 5, "frames before the failure arrived");
    *unplugged.lock().unwrap() = false; // plugged back in
    assert_eq!(
        wait_for(&t, |s| *s == CaptureStatus::Running),
        CaptureStatus::Running
    );
    let t0 = Instant::now();
    while t.ring.stats().pushed <= before && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(
        t.ring.stats().pushed > before,
        "frames flow again after reconnecting"
    );
    assert!(t.ring.wait_newest(Duration::from_secs(1)).is_some());
    t.stop();
}

#[test]
fn an_unsupported_format_is_a_clear_status() {
    let cam = FakeCamera {
        sent: 0,
        vanish_after: u64::MAX,
        unplugged: Arc::new(Mutex::new(false)),
        bad_format: true,
    };
    let t = CaptureThread::start(Box::new(cam), 2, Duration::from_millis(5));
    match wait_for(&t, |s| matches!(s, CaptureStatus::Lost(_))) {
        CaptureStatus::Lost(m) => assert!(m.contains("H264"), "{m}"),
        other => panic!("expected an error status, got {other:?}"),
    }
    t.stop();
}

#[test]
fn the_demo_camera_is_tracked_from_pixels() {
    use npr_ar::capture::demo::{DemoCamera, MARKER_SIZE};
    use npr_ar::tracking::{apriltag::AprilTagDetector, pose, Gray, MarkerDetector};
    let cam = DemoCamera::new(640, 480, 30.0, false).unwrap();
    let mut det = AprilTagDetector::new(&["tag36h11"]).unwrap();
    let (mut found, mut worst_rot, mut worst_t) = (0, 0.0f64, 0.0f64);
    let n = 40;
    for i in 0..n {
        let (frame, r, t) = cam.render(i * 7).unwrap();
        if i == 3 {
            let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("demo-camera.png");
            image::RgbaImage::from_raw(640, 480, frame.rgba.clone())
                .unwrap()
                .save(path)
                .unwrap();
        }
        let dets = det.detect(&Gray::from_rgba(640, 480, &frame.rgba)).unwrap();
        if let Some(d) = dets.iter().find(|d| d.id == 0) {
            found += 1;
            let p = pose::solve(&cam.intrinsics, MARKER_SIZE, &d.corners, None).unwrap();
            worst_rot = worst_rot.max(pose::rotation_angle(&p.rotation, &r).to_degrees());
            worst_t = worst_t.max((p.translation - t).length());
        }
    }
    eprintln!("demo camera: marker found in {found}/{n} frames, worst rotation error {worst_rot:.2} deg, worst translation error {:.1} mm", worst_t * 1000.0);
    assert_eq!(found, n, "the marker is always in view and large");
    assert!(
        worst_rot < 2.0 && worst_t < 0.01,
        "{worst_rot} deg, {worst_t} m"
    );
    // As a live source it delivers frames through the capture thread.
    let t = CaptureThread::start(Box::new(cam), 2, Duration::from_millis(5));
    let f = t
        .ring
        .wait_newest(Duration::from_secs(10))
        .expect("a demo frame");
    assert_eq!(f.pixels.size(), (640, 480));
    t.stop();
}

/// The tracker's grey straight from native bytes is the luma of the
/// converted RGBA: exact for RGB24/BGR24, within 2 steps for YUV where RGB
/// does not clip (colours here stay inside the RGB cube), at an odd size.
#[test]
fn luma_from_native_bytes_matches_the_luma_of_rgba() {
    use npr_ar::capture::convert::to_luma;
    use npr_ar::tracking::Gray;
    let (w, h) = (641usize, 479usize);
    let mut state = 0x2545_f491u32;
    let mut next = |lo: u32, hi: u32| {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        (lo + state % (hi - lo + 1)) as u8
    };
    let cw = w.div_ceil(2);
    let mut yuyv = Vec::with_capacity(h * cw * 4);
    for _ in 0..h * cw {
        let (y0, u, y1, v) = (next(40, 210), next(118, 138), next(40, 210), next(118, 138));
        yuyv.extend_from_slice(&[y0, u, y1, v]);
    }
    let mut nv12: Vec<u8> = (0..w * h).map(|_| next(40, 210)).collect();
    nv12.extend((0..cw * 2 * h.div_ceil(2)).map(|_| next(118, 138)));
    let rgb: Vec<u8> = (0..w * h * 3).map(|_| next(0, 255)).collect();
    for (format, data, tolerance) in [
        (PixelFormat::Yuyv, &yuyv, 2),
        (PixelFormat::Nv12, &nv12, 2),
        (PixelFormat::Rgb24, &rgb, 0),
        (PixelFormat::Bgr24, &rgb, 0),
    ] {
        let luma = to_luma(format, data, w, h).unwrap();
        let f = to_rgba(format, data, w, h).unwrap();
        let want = Gray::from_rgba(w, h, &f.rgba).data;
        assert_eq!(luma.len(), want.len(), "{format:?}");
        let worst = luma
            .iter()
            .zip(&want)
            .map(|(a, b)| a.abs_diff(*b))
            .max()
            .unwrap();
        assert!(worst <= tolerance, "{format:?}: off by {worst}");
        // The tracker's entry point takes the same path.
        let px = Pixels::Native {
            format,
            width: w as u32,
            height: h as u32,
            data: data.clone(),
        };
        assert_eq!(px.to_gray().data, luma, "{format:?}");
    }
    assert!(to_luma(PixelFormat::Yuyv, &yuyv[..100], w, h).is_none());
    assert!(to_luma(PixelFormat::Mjpeg, &yuyv, w, h).is_none());
}

/// On demand: the demo scene renders a frame only once the last was taken
/// (its cores are the renderer's on lavapipe); the clock's slots it passes
/// meanwhile count as captured and dropped, as a webcam's would.
#[test]
fn the_demo_camera_renders_on_demand_and_counts_missed_slots() {
    use npr_ar::capture::demo::DemoCamera;
    let cam = DemoCamera::new(160, 120, 20.0, true).unwrap();
    let t = CaptureThread::start(Box::new(cam), 2, Duration::from_millis(5));
    let t0 = Instant::now();
    while t.ring.stats().pushed == 0 && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(2));
    }
    // Nobody takes it: nothing more is rendered (12 slots pass).
    std::thread::sleep(Duration::from_millis(600));
    let s = t.ring.stats();
    assert_eq!((s.pushed, s.dropped), (1, 0), "rendered while untaken");
    let first = t.ring.take_newest().expect("the first frame");
    let second = t
        .ring
        .wait_newest(Duration::from_secs(10))
        .expect("a frame after the first was taken");
    assert_eq!(second.sequence, first.sequence + 1);
    let s = t.ring.stats();
    assert_eq!(s.taken, 2);
    // A third frame may be in the ring already.
    let queued = s.pushed - s.taken - s.dropped;
    assert!(queued <= 1, "{s:?}");
    assert!(s.dropped >= 9, "the slots passed while waiting: {s:?}");
    // Its thread yields to the renderer's (src/priority.rs): some capture
    // thread of this process (tests run side by side) is at that nice.
    let nices: Vec<i32> = std::fs::read_dir("/proc/self/task")
        .unwrap()
        .flatten()
        .filter(|t| {
            std::fs::read_to_string(t.path().join("comm")).is_ok_and(|c| c.trim() == "capture")
        })
        .filter_map(|t| {
            npr_ar::priority::nice_of_stat(&std::fs::read_to_string(t.path().join("stat")).ok()?)
        })
        .collect();
    assert!(
        nices.contains(&npr_ar::priority::BACKGROUND_NICE),
        "capture threads' nice values: {nices:?}"
    );
    t.stop();
}

/// Just in time: against a consumer that takes a frame every 300 ms, the
/// on-demand demo times its frame to be ready shortly before the next take,
/// so a frame is about as old when taken as a webcam's newest (not the
/// ~270 ms it would sit in the ring if rendered right after a take).
#[test]
fn the_demo_camera_makes_its_frame_just_in_time() {
    use npr_ar::capture::demo::DemoCamera;
    let cam = DemoCamera::new(160, 120, 20.0, true).unwrap();
    let t = CaptureThread::start(Box::new(cam), 2, Duration::from_millis(5));
    let mut ages = Vec::new();
    for i in 0..10 {
        std::thread::sleep(Duration::from_millis(300));
        let f = t.ring.wait_newest(Duration::from_secs(5)).expect("a frame");
        if i >= 3 {
            ages.push(f.captured.elapsed().as_secs_f64() * 1e3);
        }
    }
    t.stop();
    ages.sort_by(f64::total_cmp);
    let median = ages[ages.len() / 2];
    eprintln!("frame ages at take, ms: {ages:?}");
    assert!(median < 170.0, "median age {median:.0} ms: {ages:?}");
}
