//! Live outputs: the GPU's YUYV/YU12 conversion against the CPU reference,
//! byte for byte; the output queue with a fake device (formats, odd sizes,
//! a device that vanishes, a consumer that falls behind); Y4M recordings.
mod common;

use common::{finish, validating_context};
use npr_ar::filters::video_out::VideoConvert;
use npr_ar::frame::Frame;
use npr_ar::outputs::{self, Output, Sent, VideoFormat, VideoSink};
use std::sync::{Arc, Mutex};
use std::time::Duration;

fn noise_frame(w: u32, h: u32, seed: u32) -> Frame {
    let mut x = seed.wrapping_mul(2_654_435_761).max(1);
    let mut f = Frame::new(w, h);
    for (i, b) in f.rgba.iter_mut().enumerate() {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        *b = if i % 4 == 3 { 255 } else { (x >> 24) as u8 };
    }
    f
}

#[test]
fn gpu_conversion_matches_the_cpu_reference_exactly() {
    let ctx = validating_context();
    let conv = VideoConvert::new(&ctx).unwrap();
    for format in [VideoFormat::Yuyv, VideoFormat::Yu12] {
        // Widths of whole 8-pixel blocks take the block path, the others
        // the word path: both against the same reference.
        for (k, (w, h)) in [(640, 480), (16, 6), (2, 2), (6, 4), (18, 10), (1282, 722)]
            .into_iter()
            .enumerate()
        {
            let f = noise_frame(w, h, k as u32 + 3);
            let gpu = conv.convert(&ctx, &f, format).unwrap();
            let cpu = outputs::from_rgba(&f, format);
            assert_eq!(gpu.len(), format.frame_bytes(w, h));
            let differing = gpu.iter().zip(&cpu).filter(|(a, b)| a != b).count();
            assert_eq!(differing, 0, "{format:?} {w}x{h}: {differing} bytes differ");
        }
        // Odd sizes have no standard layout: refused with the reason.
        let e = conv
            .convert(&ctx, &noise_frame(5, 4, 1), format)
            .unwrap_err()
            .to_string();
        assert!(e.contains("even frame width"), "{e}");
    }
    // YUYV takes odd heights (the word path).
    let f = noise_frame(8, 3, 5);
    assert_eq!(
        conv.convert(&ctx, &f, VideoFormat::Yuyv).unwrap(),
        outputs::from_rgba(&f, VideoFormat::Yuyv)
    );
    let e = conv
        .convert(&ctx, &noise_frame(4, 5, 1), VideoFormat::Yu12)
        .unwrap_err()
        .to_string();
    assert!(e.contains("even frame height"), "{e}");
    drop(conv);
    finish(ctx);
}

#[test]
fn reference_is_bt601_limited_range_and_y4m_agrees() {
    // Black, white and pure primaries land on the BT.601 limited-range codes.
    let mut f = Frame::new(2, 2);
    for (i, c) in [[0, 0, 0], [255, 255, 255], [255, 0, 0], [0, 0, 255]]
        .iter()
        .enumerate()
    {
        f.rgba[i * 4..i * 4 + 4].copy_from_slice(&[c[0], c[1], c[2], 255]);
    }
    let yu12 = outputs::from_rgba(&f, VideoFormat::Yu12);
    assert_eq!(&yu12[..4], &[16, 235, 81, 41]);
    let yuyv = outputs::from_rgba(&f, VideoFormat::Yuyv);
    // Black and white share chroma: neutral.
    assert_eq!(&yuyv[..4], &[16, 128, 235, 128]);
    // A recording's frames are the YU12 bytes: Y4M C420 is the same layout.
    let g = noise_frame(64, 48, 9);
    assert_eq!(
        npr_ar::io::y4m::from_rgba(&g, npr_ar::io::y4m::Chroma::C420),
        outputs::from_rgba(&g, VideoFormat::Yu12)
    );
}

/// A sink that records what it was given, optionally slow or vanishing.
#[derive(Clone, Default)]
struct Probe {
    log: Arc<Mutex<Vec<String>>>,
    delay: Duration,
    gone_after: Option<usize>,
}

impl VideoSink for Probe {
    fn start(&mut self, w: u32, h: u32, fps: u32) -> Result<(), String> {
        self.log
            .lock()
            .unwrap()
            .push(format!("start {w}x{h}@{fps}"));
        Ok(())
    }
    fn write(&mut self, frame: &[u8]) -> Result<(), String> {
        let log = self.log.lock().unwrap();
        let n = log.len() - 1;
        if self.gone_after.is_some_and(|g| n >= g) {
            return Err("device gone".into());
        }
        drop(log);
        std::thread::sleep(self.delay);
        self.log
            .lock()
            .unwrap()
            .push(format!("frame {} bytes {}", frame.len(), frame[0]));
        Ok(())
    }
}

#[test]
fn output_queue_announces_the_size_then_writes_in_order() {
    let p = Probe::default();
    let mut o = Output::new("probe", VideoFormat::Yuyv, Box::new(p.clone()), 30, 64);
    for i in 0..10u8 {
        assert_eq!(o.send(4, 2, vec![i; 16]), Sent::Queued);
    }
    let s = o.finish();
    assert_eq!((s.written, s.dropped, s.error), (10, 0, None));
    let log = p.log.lock().unwrap();
    assert_eq!(log[0], "start 4x2@30");
    let order: Vec<String> = (0..10).map(|i| format!("frame 16 bytes {i}")).collect();
    assert_eq!(&log[1..], &order[..]);
}

#[test]
fn a_slow_consumer_drops_frames_and_never_blocks_the_sender() {
    let p = Probe {
        delay: Duration::from_millis(40),
        ..Probe::default()
    };
    let mut o = Output::new("slow", VideoFormat::Yu12, Box::new(p.clone()), 30, 2);
    let t = std::time::Instant::now();
    let sent: Vec<Sent> = (0..40).map(|i| o.send(4, 2, vec![i; 12])).collect();
    // 40 frames handed over in far less than one write of the consumer each.
    assert!(
        t.elapsed() < Duration::from_millis(40 * 10),
        "{:?}",
        t.elapsed()
    );
    let dropped = sent.iter().filter(|s| **s == Sent::Dropped).count() as u64;
    assert!(dropped > 20, "{dropped} dropped");
    let s = o.finish();
    assert_eq!(s.dropped, dropped);
    assert_eq!(s.written + s.dropped, 40);
    assert!(s.error.is_none());
}

#[test]
fn a_vanishing_device_stops_the_output_with_its_message() {
    let p = Probe {
        gone_after: Some(3),
        ..Probe::default()
    };
    let mut o = Output::new("gone", VideoFormat::Yuyv, Box::new(p.clone()), 30, 8);
    let mut stopped = false;
    for i in 0..200u8 {
        if o.send(2, 2, vec![i; 8]) == Sent::Stopped {
            stopped = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(stopped, "the output kept taking frames");
    assert_eq!(o.error().as_deref(), Some("device gone"));
    let s = o.finish();
    assert_eq!(s.written, 3);
}

/// A consumer that never returns (a pipe whose reader paused).
struct Stuck;

impl VideoSink for Stuck {
    fn start(&mut self, _: u32, _: u32, _: u32) -> Result<(), String> {
        Ok(())
    }
    fn write(&mut self, _: &[u8]) -> Result<(), String> {
        std::thread::sleep(Duration::from_secs(3600));
        Ok(())
    }
}

#[test]
fn a_stalled_consumer_does_not_hang_the_end_of_the_run() {
    let mut o = Output::new("stuck", VideoFormat::Yuyv, Box::new(Stuck), 30, 2);
    for _ in 0..4 {
        o.send(2, 2, vec![0; 8]);
    }
    let t = std::time::Instant::now();
    let s = o.finish();
    assert!(t.elapsed() < Duration::from_secs(10));
    assert!(s.error.unwrap().contains("stopped taking frames"));
}

#[test]
fn odd_sizes_and_size_changes_stop_the_output_with_a_reason() {
    let mut o = Output::new("odd", VideoFormat::Yuyv, Box::new(Probe::default()), 30, 2);
    assert_eq!(o.send(641, 480, vec![0; 10]), Sent::Stopped);
    assert!(o.error().unwrap().contains("even frame width, got 641x480"));
    let mut o = Output::new(
        "resize",
        VideoFormat::Yu12,
        Box::new(Probe::default()),
        30,
        2,
    );
    assert_eq!(o.send(4, 2, vec![0; 12]), Sent::Queued);
    assert_eq!(o.send(8, 2, vec![0; 24]), Sent::Stopped);
    assert!(o.error().unwrap().contains("from 4x2 to 8x2"));
}

#[test]
fn output_specs_are_checked_at_start() {
    let err = |spec: &str| {
        outputs::open(spec, VideoFormat::Yuyv, 30)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    let e = err("/dev/video9");
    assert!(e.contains("expected v4l2:/dev/videoN"), "{e}");
    let e = err("v4l2:/nonexistent/video42");
    assert!(
        e.contains("cannot open") && e.contains("v4l2loopback"),
        "{e}"
    );
    // /dev/null is not a V4L2 device at all.
    let e = err("v4l2:/dev/null");
    assert!(e.contains("not a V4L2 device"), "{e}");
    let e = err("fake:/tmp/x,speed=3");
    assert!(e.contains("unknown option \"speed\""), "{e}");
}
