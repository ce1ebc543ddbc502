//! `npr-ar live` end to end in a real X server (Xvfb, started per test) on
//! lavapipe with validation: the whole AR loop, the object where the
//! tracker put the marker (from pixels), resize/minimize storms, file
//! sources, and the errors (no display, existing outputs).
use npr_ar::capture::demo::{camera_pose, MARKER_SIZE};
use npr_ar::tracking::intrinsics::Intrinsics;
use npr_ar::tracking::pose::marker_corners;
mod common;

use common::bin::{npr_on, Out};
use common::display::{xvfb, Display};
use std::path::{Path, PathBuf};
use std::process::Command;

fn npr(display: Option<&Display>, args: &[&str]) -> Out {
    npr_on(display.map(|d| d.name.as_str()), args)
}

fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("live");
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    let _ = std::fs::remove_file(&p);
    p
}

/// `npr-ar --validate live --source demo --frames N` plus `extra`.
fn live_demo(d: &Display, frames: u32, extra: &[&str]) -> Out {
    let n = frames.to_string();
    let mut args = vec!["--validate", "live", "--source", "demo", "--frames", &n];
    args.extend_from_slice(extra);
    npr(Some(d), &args)
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn assert_clean(o: &Out) {
    assert_eq!(o.code, 0, "npr-ar failed:\n{}", o.stderr);
    assert!(
        o.stderr
            .contains("validation: 0 errors, 0 warnings (VK_LAYER_KHRONOS_validation with synchronization validation)"),
        "{}",
        o.stderr
    );
}

/// A style whose object colours appear nowhere in the scene: a plain
/// smoothed video (no recolouring) and a magenta toon object.
const TEST_STYLE: &str = r#"
name = "test-magenta"
[palette]
color1 = [1.0, 0.0, 1.0]
color2 = [0.5, 0.0, 0.5]
[[pre]]
filter = "mean"
iterations = 1
[object]
shading = "toon"
silhouette = 3.0
"#;

fn is_object_colour(p: &[u8]) -> bool {
    let (r, g, b) = (p[0] as i32, p[1] as i32, p[2] as i32);
    g < 40 && r > 90 && b > 90 && (r - b).abs() < 40
}

#[test]
fn the_demo_loop_puts_the_object_where_the_tracker_found_the_marker() {
    let d = xvfb(0);
    let style = tmp("magenta.toml");
    std::fs::write(&style, TEST_STYLE).unwrap();
    let (shot, summary, trace) = (tmp("shot.png"), tmp("summary.json"), tmp("trace.json"));
    let o = live_demo(
        &d,
        120,
        &[
            "--style",
            style.to_str().unwrap(),
            "--model-size",
            "1",
            "--screenshot-at",
            "100",
            shot.to_str().unwrap(),
            "--summary-json",
            summary.to_str().unwrap(),
            "--trace",
            trace.to_str().unwrap(),
        ],
    );
    assert_clean(&o);
    eprintln!("{}", o.stderr);
    let s = read_json(&summary);
    assert_eq!(s["frames"], 120);
    assert!(s["frame_ms"]["p50"].as_f64().unwrap() > 0.0);
    assert!(s["latency_ms"]["p99"].as_f64().unwrap() > 0.0);
    // What the frame's CPU time is made of, per thread group (Linux /proc).
    let cpu = &s["cpu_ms_per_frame"];
    for group in ["capture", "tracking", "render thread"] {
        assert!(cpu[group].as_f64().unwrap() > 0.0, "{group}: {cpu}");
    }
    assert!(o.stderr.contains("CPU per frame"), "{}", o.stderr);
    let passes: Vec<&str> = s["passes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["pass"].as_str().unwrap())
        .collect();
    assert!(
        passes.contains(&"pre: mean") && passes.contains(&"objects"),
        "{passes:?}"
    );

    // The pose the frame was drawn with matches the demo camera's truth
    // for the frame it was found in (sequence n is frame n - 1).
    let shot_info = &s["screenshot"];
    let tracked = shot_info["tracked_sequence"]
        .as_u64()
        .expect("the marker was tracked when the screenshot was taken");
    assert!(tracked <= shot_info["sequence"].as_u64().unwrap());
    let k = Intrinsics::from_fov(640, 480, 60.0);
    let (r, t) = camera_pose((tracked - 1) as f64 / 30.0);
    let truth = marker_corners(MARKER_SIZE).map(|p| k.project(r * p + t));
    // Detected corners are sub-pixel; the smoothed pose the object is
    // drawn with may lag the moving camera by about a frame.
    for (key, limit) in [("detected_corners", 1.5), ("pose_corners", 4.0)] {
        let got: Vec<[f64; 2]> = serde_json::from_value(shot_info[key].clone()).unwrap();
        for (a, b) in got.iter().zip(&truth) {
            let e = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
            assert!(e < limit, "{key}: {a:?} vs truth {b:?} ({e:.2} px)");
        }
    }

    // From pixels: the magenta object is there, inside the projection of
    // the box it occupies on the marker (its largest side = marker side).
    let img = image::open(&shot).unwrap().to_rgba8();
    assert_eq!(img.dimensions(), (640, 480));
    let h = MARKER_SIZE * 0.5;
    let mut box_px = Vec::new();
    for x in [-h, h] {
        for y in [-h, h] {
            for z in [0.0, MARKER_SIZE * 0.6] {
                box_px.push(k.project(r * glam::DVec3::new(x, y, z) + t));
            }
        }
    }
    let (x0, x1) = box_px
        .iter()
        .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p[0]), a.1.max(p[0])));
    let (y0, y1) = box_px
        .iter()
        .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p[1]), a.1.max(p[1])));
    let (mut inside, mut outside) = (0usize, 0usize);
    for (x, y, p) in img.enumerate_pixels() {
        if is_object_colour(&p.0) {
            let (x, y) = (x as f64, y as f64);
            if x >= x0 - 4.0 && x <= x1 + 4.0 && y >= y0 - 4.0 && y <= y1 + 4.0 {
                inside += 1;
            } else {
                outside += 1;
            }
        }
    }
    eprintln!("object pixels: {inside} inside the projected box, {outside} outside");
    assert!(inside > 800, "object hardly visible: {inside} pixels");
    assert!(
        outside * 50 < inside,
        "{outside} object pixels outside the box"
    );

    // The trace is Chrome JSON with CPU and GPU spans.
    let tr = read_json(&trace);
    let ev = tr["traceEvents"].as_array().unwrap();
    let spans = |tid: i64| {
        ev.iter()
            .filter(|e| e["ph"] == "X" && e["tid"] == tid)
            .count()
    };
    // Per frame: wait for the slot, record + submit, present, the frame.
    assert!(spans(1) >= 120 * 3, "render-thread spans");
    assert!(spans(2) > 50, "tracking spans");
    assert!(spans(4) >= 120 * 3, "GPU spans");
    // The demo camera's rendering of each frame, on the capture track.
    let named = |tid: i64, name: &str| {
        ev.iter()
            .filter(|e| e["ph"] == "X" && e["tid"] == tid && e["name"] == name)
            .map(|e| (e["ts"].as_f64().unwrap(), e["dur"].as_f64().unwrap()))
            .collect::<Vec<_>>()
    };
    assert!(named(3, "make frame").len() >= 120, "capture spans");

    // Where the device calibrates its clock (lavapipe does), GPU spans sit
    // at their own times: one queue, so they never overlap, and none runs
    // before the first submission.
    let ctx = common::validating_context();
    let calibrated = ctx.info().calibrated_timestamps;
    common::finish(ctx);
    let clock = if calibrated { "calibrated" } else { "fence" };
    assert_eq!(s["gpu_clock"], clock);
    if calibrated {
        let mut gpu: Vec<(f64, f64)> = ev
            .iter()
            .filter(|e| e["ph"] == "X" && e["tid"] == 4)
            .map(|e| (e["ts"].as_f64().unwrap(), e["dur"].as_f64().unwrap()))
            .collect();
        gpu.sort_by(|a, b| a.0.total_cmp(&b.0));
        for w in gpu.windows(2) {
            // 5 us: the calibration's own uncertainty and rounding.
            assert!(
                w[1].0 >= w[0].0 + w[0].1 - 5.0,
                "GPU spans overlap: {:?} then {:?}",
                w[0],
                w[1]
            );
        }
        let first_submit = named(1, "record + submit")
            .iter()
            .map(|s| s.0)
            .fold(f64::MAX, f64::min);
        assert!(
            gpu[0].0 >= first_submit,
            "the first GPU span at {} us, before the first submission at {first_submit} us",
            gpu[0].0
        );
    }
}

/// Every filter in one style (pre and post), for the frames-in-flight runs.
const EVERY_FILTER: &str = r#"
name = "every-filter"
[[pre]]
filter = "mean"
iterations = 2
[[pre]]
filter = "snn"
iterations = 1
[[pre]]
filter = "gooch"
[[pre]]
filter = "sobel"
[[pre]]
filter = "thicken"
[[pre]]
filter = "bilateral"
sigma_d = 1.0
[[pre]]
filter = "kuwahara"
radius = 3.0
[[post]]
filter = "toon"
[[post]]
filter = "dog"
[[post]]
filter = "xdog"
background = "white"
[[post]]
filter = "quantize"
[[post]]
filter = "halftone"
mode = "shade"
[[post]]
filter = "hatching"
background = "image"
[[post]]
filter = "temporal"
[[post]]
filter = "mean"
"#;

#[test]
fn the_every_filter_style_has_every_filter() {
    for name in npr_ar::filters::registry::names() {
        assert!(
            EVERY_FILTER.contains(&format!("filter = \"{name}\"")),
            "{name} is missing from EVERY_FILTER"
        );
    }
}

/// The frame on the GPU: one submission per frame, the camera's native
/// bytes up (YUYV 640x480 = 614,400), pixels back only for the screenshot,
/// at 1, 2 and 3 frames in flight; a style with every filter, with the
/// overlay shown and the style switched (Tab) every 7 frames.
#[test]
fn frames_in_flight_keep_the_frame_on_the_gpu() {
    let d = xvfb(6);
    let every = tmp("every-filter.toml");
    std::fs::write(&every, EVERY_FILTER).unwrap();
    let runs: [(&str, &[&str]); 4] = [
        ("1", &["--style", "thesis"]),
        ("2", &["--style", "thesis"]),
        ("3", &["--style", "thesis"]),
        (
            "3",
            &[
                "--style",
                every.to_str().unwrap(),
                "--info",
                "--style-storm",
            ],
        ),
    ];
    for (i, (n, extra)) in runs.iter().enumerate() {
        let summary = tmp(&format!("in-flight-{i}.json"));
        let shot = tmp(&format!("in-flight-{i}.png"));
        let mut args = vec![
            "--frames-in-flight",
            n,
            "--screenshot-at",
            "10",
            shot.to_str().unwrap(),
            "--summary-json",
            summary.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = live_demo(&d, 24, &args);
        assert_clean(&o);
        let s = read_json(&summary);
        let frames = s["gpu_frames"].as_f64().unwrap();
        assert_eq!(s["frames"], 24, "{n}");
        assert_eq!(frames, 24.0, "{n}");
        assert_eq!(s["frames_in_flight"], n.parse::<u64>().unwrap());
        assert_eq!(s["submits_per_frame"], 1.0, "{n}");
        assert_eq!(s["upload_bytes_per_frame"], 614_400.0, "{n}");
        // One frame's pixels came back, for the screenshot.
        let back = s["readback_bytes_per_frame"].as_f64().unwrap() * frames;
        assert!(
            (back - 1_228_800.0).abs() < 1.0,
            "{n}: {back} bytes read back"
        );
        assert!(s["fence_waits_per_frame"].as_f64().unwrap() <= 1.0);
        assert!(s["render_thread_cpu_ms"]["p50"].as_f64().unwrap() > 0.0);
        // Nothing is compiled after start-up unless the style changes.
        let built = &s["pipelines_built"];
        assert!(built["at_start"].as_u64().unwrap() > 0, "{built}");
        let storm = extra.contains(&"--style-storm");
        assert_eq!(built["later"].as_u64().unwrap() > 0, storm, "{n}: {built}");
        // Measured from the GPU's own timestamps, so never negative.
        assert!(s["gpu_idle_ms"]["p50"].as_f64().unwrap() >= 0.0, "{n}");
        let img = image::open(&shot).unwrap().to_rgba8();
        assert_eq!(img.dimensions(), (640, 480));
    }
}

#[test]
fn resize_and_minimize_storms_leave_no_validation_messages() {
    let d = xvfb(1);
    let summary = tmp("storm.json");
    let o = live_demo(
        &d,
        60,
        &[
            "--resize-storm",
            "--present-mode",
            "mailbox",
            "--info",
            "--summary-json",
            summary.to_str().unwrap(),
        ],
    );
    assert_clean(&o);
    let s = read_json(&summary);
    // Five sizes (and a fake minimize) every 12 frames: the swapchain was
    // rebuilt for most of them.
    let builds = s["swapchain_builds"].as_u64().unwrap();
    assert!(builds >= 10, "only {builds} swapchain builds");
}

#[test]
fn a_still_image_loops_as_a_source_and_bad_sources_fail_clearly() {
    let d = xvfb(2);
    let png = tmp("still.png");
    let f = npr_ar::demo::scene(320, 240, 0.0, 4);
    image::RgbaImage::from_raw(320, 240, f.rgba)
        .unwrap()
        .save(&png)
        .unwrap();
    let o = npr(
        Some(&d),
        &[
            "--validate",
            "live",
            "--source",
            png.to_str().unwrap(),
            "--frames",
            "15",
            "--style",
            "ink",
        ],
    );
    assert_clean(&o);
    let o = npr(
        Some(&d),
        &["live", "--source", "/nonexistent/clip.y4m", "--frames", "5"],
    );
    assert_ne!(o.code, 0);
    assert!(o.stderr.contains("/nonexistent/clip.y4m"), "{}", o.stderr);
}

#[test]
fn without_a_display_live_says_so_and_points_at_headless_commands() {
    let o = npr(None, &["live", "--source", "demo", "--frames", "1"]);
    assert_ne!(o.code, 0);
    assert!(o.stderr.contains("no display"), "{}", o.stderr);
    assert!(o.stderr.contains("--headless"), "{}", o.stderr);
    assert!(o.stderr.contains("stylize"), "{}", o.stderr);
    assert_eq!(o.stderr.trim().lines().count(), 1, "{}", o.stderr);
}

/// The same frame loop without a window: no display needed, the summary
/// and an asynchronous screenshot as in a window; --frames is required.
#[test]
fn headless_live_runs_the_frame_loop_without_a_display() {
    let (summary, shot) = (tmp("headless.json"), tmp("headless.png"));
    let o = npr(
        None,
        &[
            "--validate",
            "live",
            "--headless",
            "--source",
            "demo",
            "--frames",
            "12",
            "--screenshot-at",
            "12",
            shot.to_str().unwrap(),
            "--summary-json",
            summary.to_str().unwrap(),
        ],
    );
    assert_clean(&o);
    let s = read_json(&summary);
    assert_eq!(s["gpu_frames"], 12);
    assert_eq!(s["submits_per_frame"], 1.0);
    // Start-up: the pipelines are built before the first frame goes out.
    let (first, pipelines) = (
        s["startup_s"]["first_frame"].as_f64().unwrap(),
        s["startup_s"]["pipelines"].as_f64().unwrap(),
    );
    assert!(0.0 < pipelines && pipelines < first, "{}", s["startup_s"]);
    assert!(
        o.stderr.contains("start-up: first frame submitted"),
        "{}",
        o.stderr
    );
    // The screenshot of the last frame was collected after the loop ended.
    assert_eq!(
        image::open(&shot).unwrap().to_rgba8().dimensions(),
        (640, 480)
    );
    let o = npr(None, &["live", "--headless", "--source", "demo"]);
    assert_ne!(o.code, 0);
    assert!(
        o.stderr.contains("--headless needs --frames"),
        "{}",
        o.stderr
    );
}

/// `n`, the comic book: a panel once the self-timer has run (a second n
/// meanwhile changes nothing), saved as a screenshot; with the page's last
/// panel the page, in `npr-ar page`'s layout; at exit a page of the panels
/// left.
#[test]
fn comic_panels_after_the_self_timer_make_pages() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("live-comic");
    let _ = std::fs::remove_dir_all(&dir);
    let run = |name: &str, extra: &[&str]| -> (Out, PathBuf) {
        let d = dir.join(name);
        let mut args = vec![
            "--validate",
            "live",
            "--headless",
            "--source",
            "demo",
            "--style",
            "thesis",
        ];
        args.extend_from_slice(extra);
        args.extend(["--screenshots", d.to_str().unwrap()]);
        let o = npr(None, &args);
        assert_clean(&o);
        (o, d)
    };
    let (o, d) = run(
        "timer",
        &[
            "--frames",
            "40",
            "--keys-at",
            "3:n,4:n,20:n",
            "--comic-timer",
            "0.3",
            "--comic-panels",
            "2",
        ],
    );
    // "(frame F, S s after n)"
    let panels: Vec<(u64, f64)> = o
        .stderr
        .lines()
        .filter_map(|l| l.strip_prefix("npr-ar: comic panel "))
        .map(|l| {
            let inside = l
                .split("(frame ")
                .nth(1)
                .unwrap()
                .split(')')
                .next()
                .unwrap();
            let (frame, waited) = inside.split_once(", ").unwrap();
            let waited = waited.strip_suffix(" s after n").unwrap();
            (frame.parse().unwrap(), waited.parse().unwrap())
        })
        .collect();
    assert_eq!(panels.len(), 2, "{}", o.stderr);
    // The keys at frames 3 (the one at 4 changes nothing while the timer
    // runs) and 20, each panel 0.3 s later: frames later, however many
    // frames a loaded machine gives in 0.3 s.
    assert!(panels[0].0 > 3 && panels[1].0 > 20, "{panels:?}");
    assert!(panels.iter().all(|p| p.1 >= 0.3), "{panels:?}");
    let page = image::open(d.join("npr-ar-page-0001.png"))
        .unwrap()
        .to_rgb8();
    // Two 640x480 panels in a row of a 1200-pixel page: margins 40,
    // gutter 24, cells 548x411 with 5-pixel borders.
    assert_eq!(page.dimensions(), (1200, 40 + 411 + 40));
    let first = image::open(d.join("npr-ar-0001.png")).unwrap().to_rgb8();
    let mean = |img: &image::RgbImage, x0: u32, y0: u32, w: u32, h: u32| -> [f64; 3] {
        let mut s = [0.0; 3];
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                for (acc, v) in s.iter_mut().zip(img.get_pixel(x, y).0) {
                    *acc += v as f64;
                }
            }
        }
        s.map(|v| v / (w * h) as f64)
    };
    let (a, b) = (mean(&page, 45, 45, 538, 401), mean(&first, 0, 0, 640, 480));
    assert!(
        (0..3).all(|k| (a[k] - b[k]).abs() < 3.0),
        "cell {a:?} against panel {b:?}"
    );
    assert!(
        page.get_pixel(42, 200).0 == [0, 0, 0] && page.get_pixel(600, 200).0 == [255, 255, 255]
    );
    // At once, one panel, then the end of the run: a page of one.
    let (o, d) = run(
        "exit",
        &["--frames", "12", "--keys-at", "5:n", "--comic-timer", "0"],
    );
    assert!(
        o.stderr
            .contains("comic panel 1 of 4 (frame 5, 0.00 s after n)"),
        "{}",
        o.stderr
    );
    let page = image::open(d.join("npr-ar-page-0001.png"))
        .unwrap()
        .to_rgb8();
    assert_eq!(page.dimensions(), (1200, 40 + 840 + 40));
    let bad = npr(
        None,
        &[
            "live",
            "--headless",
            "--source",
            "demo",
            "--frames",
            "2",
            "--comic-timer",
            "100",
        ],
    );
    assert!(
        bad.code != 0 && bad.stderr.contains("--comic-timer"),
        "{}",
        bad.stderr
    );
}

/// After its warm-up the render thread allocates nothing per frame: in a
/// window with the most passes (`comic`: temporal history, 11 dispatches)
/// with the timing overlay and the parameter panel open (what a profiling
/// user and one tuning a style have on), and headless
/// through a pyramid block (`abstraction`) while recording and feeding a
/// virtual camera (a streamer's run). Counted by the binary's allocator,
/// reported in the summary.
#[test]
fn the_render_thread_allocates_nothing_per_frame() {
    let d = xvfb(7);
    for (style, headless) in [("comic", false), ("abstraction", true)] {
        let summary = tmp(&format!("allocations-{style}.json"));
        let (rec, cam) = (tmp("allocations.y4m"), tmp("allocations.yuv"));
        let cam = format!("fake:{}", cam.display());
        let mut args = vec![
            "--style",
            style,
            "--summary-json",
            summary.to_str().unwrap(),
        ];
        if headless {
            args.extend([
                "--headless",
                "--record",
                rec.to_str().unwrap(),
                "--output",
                &cam,
            ]);
        } else {
            // `p` opens the parameter panel before frame 1.
            args.extend(["--info", "--keys-at", "1:p"]);
        }
        let o = live_demo(&d, 45, &args);
        assert_clean(&o);
        let s = read_json(&summary);
        if headless {
            // Both outputs took every frame.
            let written: Vec<_> = s["outputs"]
                .as_array()
                .unwrap()
                .iter()
                .map(|o| o["written"].as_u64())
                .collect();
            assert_eq!(written, [Some(45), Some(45)], "{}", s["outputs"]);
        }
        let a = &s["render_thread_allocations"];
        assert_eq!(
            (a["first_frame"].as_u64(), a["frames"].as_u64()),
            (Some(31), Some(15)),
            "{a}"
        );
        assert_eq!(a["count"], 0, "{style}: {a}\n{}", o.stderr);
        assert!(
            o.stderr
                .contains("0.00 heap allocations per frame on the render thread"),
            "{}",
            o.stderr
        );
    }
}

#[test]
fn existing_outputs_are_not_overwritten() {
    let shot = tmp("exists.png");
    std::fs::write(&shot, b"keep me").unwrap();
    let o = npr(
        None,
        &[
            "live",
            "--source",
            "demo",
            "--screenshot-at",
            "5",
            shot.to_str().unwrap(),
        ],
    );
    assert_ne!(o.code, 0);
    assert!(o.stderr.contains("already exists"), "{}", o.stderr);
    assert_eq!(std::fs::read(&shot).unwrap(), b"keep me");
}

#[test]
fn devices_lists_cameras_or_says_there_are_none() {
    let o = Command::new(env!("CARGO_BIN_EXE_npr-ar"))
        .arg("devices")
        .output()
        .unwrap();
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("camera"), "{text}");
}

#[test]
fn a_camera_that_vanishes_keeps_the_window_and_comes_back() {
    let d = xvfb(3);
    let summary = tmp("unplug.json");
    let o = live_demo(
        &d,
        40,
        &[
            "--unplug-after",
            "15",
            "--summary-json",
            summary.to_str().unwrap(),
        ],
    );
    assert_clean(&o);
    assert!(
        o.stderr.contains("demo camera disappeared: read failed"),
        "{}",
        o.stderr
    );
    assert!(o.stderr.contains("the source is back"), "{}", o.stderr);
    let s = read_json(&summary);
    // The loop went on after the gap: frames from both sides of it.
    assert_eq!(s["frames"], 40);
    let p99 = s["frame_ms"]["p99"].as_f64().unwrap();
    let worst = s["frame_ms"]["max"].as_f64().unwrap();
    assert!(
        worst >= 1000.0,
        "no gap seen (p99 {p99} ms, max {worst} ms)"
    );
}

#[test]
fn a_y4m_clip_loops_at_its_frame_rate() {
    use npr_ar::io::{open_output, DemoSource, FrameSource};
    let d = xvfb(4);
    let clip = tmp("clip.y4m");
    let mut src = DemoSource::new(4, 320, 240);
    let mut sink = open_output(clip.to_str().unwrap(), &src, true).unwrap();
    while let Some(f) = src.next_frame().unwrap() {
        sink.write(&f).unwrap();
    }
    sink.finish().unwrap();
    let summary = tmp("clip.json");
    // 4 frames, looped: 24 frames means five passes through the file.
    let o = npr(
        Some(&d),
        &[
            "--validate",
            "live",
            "--source",
            clip.to_str().unwrap(),
            "--frames",
            "24",
            "--style",
            "oil",
            "--summary-json",
            summary.to_str().unwrap(),
        ],
    );
    assert_clean(&o);
    let s = read_json(&summary);
    assert_eq!(s["frames"], 24);
    // Paced at the clip's 30 fps (the demo's rate), not as fast as it decodes.
    let p50 = s["frame_ms"]["p50"].as_f64().unwrap();
    assert!(p50 > 25.0, "frame time {p50} ms: not paced");
}

/// Ignored by default, not passed: these machines have no camera (and can
/// load no v4l2loopback or vivid module). Where one exists:
/// `cargo test --release --test live -- --ignored`, which fails without one.
#[test]
#[ignore = "needs a V4L2 capture device (/dev/video*); run with --ignored where there is one"]
fn a_real_camera_streams() {
    use npr_ar::capture::source::LiveSource;
    use npr_ar::capture::v4l2::{first_camera, V4l2Camera};
    let path = first_camera().expect("a V4L2 capture device (/dev/video*)");
    let mut cam = V4l2Camera::new(&path, (640, 480), 30);
    cam.open().expect("open the camera");
    for _ in 0..3 {
        let f = cam.next().expect("a camera frame");
        let (w, h) = f.pixels.size();
        assert!(w > 0 && h > 0);
    }
}

#[test]
fn bad_options_fail_before_any_window_opens() {
    for (args, expect) in [
        (&["--camera-fps", "0"][..], "--camera-fps"),
        (&["--family", "tag99h1"][..], "unknown tag family"),
        (
            &["--intrinsics", "/nonexistent/cam.yml"][..],
            "/nonexistent/cam.yml",
        ),
        (
            &["--model", "/nonexistent/model.glb"][..],
            "/nonexistent/model.glb",
        ),
        (&["--style", "no-such-style"][..], "unknown style"),
        (&["--marker-size", "0"][..], "--marker-size"),
    ] {
        // No display: a failure here comes from the check, not the window.
        let mut all = vec!["live", "--source", "demo"];
        all.extend_from_slice(args);
        let o = npr(None, &all);
        assert_ne!(o.code, 0, "{args:?}");
        assert!(o.stderr.contains(expect), "{args:?}: {}", o.stderr);
    }
}

#[test]
fn a_missing_or_wrong_camera_device_is_a_clear_error() {
    let d = xvfb(5);
    for (dev, expect) in [
        ("/dev/null", "not a V4L2 video capture device"),
        ("/dev/video-none", "/dev/video-none is not available"),
    ] {
        let o = npr(Some(&d), &["live", "--camera", dev, "--frames", "3"]);
        assert_ne!(o.code, 0, "{dev}");
        assert!(o.stderr.contains(expect), "{dev}: {}", o.stderr);
        // One error line (with NPR_VALIDATE=1 the validation count comes too).
        let errors = o
            .stderr
            .lines()
            .filter(|l| l.starts_with("npr-ar:"))
            .count();
        assert_eq!(errors, 1, "{}", o.stderr);
    }
}

/// `--board`: the object stands on the board's centre, posed from all of
/// its visible tags (headless, a still picture of the board as the source).
#[test]
fn a_board_carries_the_object_on_its_centre() {
    use npr_ar::bench::calibration::{bench_board, bench_camera};
    let (b, k) = (bench_board(), bench_camera());
    let (view, r, t) = npr_ar::tracking::synth::board_view(&k, &b, 1.0, 123).unwrap();
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("live-board");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (pic, board, cam, style, shot) = (
        dir.join("board.png"),
        dir.join("board.toml"),
        dir.join("cam.json"),
        dir.join("magenta.toml"),
        dir.join("shot.png"),
    );
    image::RgbaImage::from_raw(640, 480, view.rgba.clone())
        .unwrap()
        .save(&pic)
        .unwrap();
    std::fs::write(&board, b.to_toml()).unwrap();
    std::fs::write(&style, TEST_STYLE).unwrap();
    let json = serde_json::json!({
        "camera_matrix": [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
        "distortion_coefficients": k.distortion,
        "image_width": 640, "image_height": 480,
    });
    std::fs::write(&cam, json.to_string()).unwrap();
    let o = npr(
        None,
        &[
            "--validate",
            "live",
            "--headless",
            "--source",
            pic.to_str().unwrap(),
            "--board",
            board.to_str().unwrap(),
            "--intrinsics",
            cam.to_str().unwrap(),
            "--style",
            style.to_str().unwrap(),
            "--model",
            "icosphere",
            "--model-size",
            "0.3",
            "--frames",
            "8",
            "--screenshot-at",
            "8",
            shot.to_str().unwrap(),
        ],
    );
    assert_clean(&o);
    let img = image::open(&shot).unwrap().to_rgba8();
    // The sphere stands on the centre: its pixels gather around the image
    // of a point half its height above the board.
    let h = 0.3 * b.extent().1 / 2.0;
    let c = k.project(r * glam::DVec3::new(0.0, 0.0, h) + t);
    let (mut n, mut sx, mut sy, mut far) = (0.0, 0.0, 0.0, 0);
    for (x, y, p) in img.enumerate_pixels() {
        // The scene has a purple ball of its own: only new object pixels count.
        let i = (y as usize * 640 + x as usize) * 4;
        if is_object_colour(&p.0) && !is_object_colour(&view.rgba[i..i + 4]) {
            if (x as f64 - c[0]).hypot(y as f64 - c[1]) > 100.0 {
                far += 1;
                continue;
            }
            n += 1.0;
            sx += x as f64;
            sy += y as f64;
        }
    }
    assert!(n > 300.0, "object pixels: {n}");
    assert!(
        far < 300,
        "{far} object-coloured pixels far from the board's centre"
    );
    let (mx, my) = (sx / n, sy / n);
    let off = ((mx - c[0]).powi(2) + (my - c[1]).powi(2)).sqrt();
    assert!(
        off < 12.0,
        "object centre ({mx:.0}, {my:.0}) vs board centre ({:.0}, {:.0})",
        c[0],
        c[1]
    );
}

/// Object-coloured pixels of `shot` (not already so in `bg`) within 60 px
/// of `at`.
fn object_pixels_near(shot: &image::RgbaImage, bg: &[u8], at: [f64; 2]) -> usize {
    shot.enumerate_pixels()
        .filter(|(x, y, p)| {
            let i = (*y as usize * shot.width() as usize + *x as usize) * 4;
            (*x as f64 - at[0]).hypot(*y as f64 - at[1]) < 60.0
                && is_object_colour(&p.0)
                && !is_object_colour(&bg[i..i + 4])
        })
        .count()
}

/// `--scene`: an object per marker, each shown only where its own marker
/// is; a bad scene names its line.
#[test]
fn a_scene_puts_an_object_on_each_marker() {
    use npr_ar::tracking::{apriltag::family, synth};
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("live-scene");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let fam = family("tag36h11").unwrap();
    let quad = |x: f64, y: f64, s: f64| [[x, y], [x + s, y], [x + s, y + s], [x, y + s]];
    let (left, right) = (quad(90.0, 200.0, 110.0), quad(420.0, 190.0, 110.0));
    let centre = |q: &[[f64; 2]; 4]| [q[0][0] + 55.0, q[0][1] + 55.0];
    let mut both = npr_ar::demo::scene(640, 480, 0.0, 3);
    synth::warp_tag(&mut both, &fam, 0, &left, 1.0).unwrap();
    let mut only_right = npr_ar::demo::scene(640, 480, 0.0, 3);
    synth::warp_tag(&mut both, &fam, 5, &right, 1.0).unwrap();
    synth::warp_tag(&mut only_right, &fam, 5, &right, 1.0).unwrap();
    let style = dir.join("magenta.toml");
    std::fs::write(&style, TEST_STYLE).unwrap();
    let scene = dir.join("scene.toml");
    std::fs::write(
        &scene,
        "[[object]]\nmarker = 0\nmodel = \"icosphere\"\nsize = 0.6\n\n\
         [[object]]\nmarker = 5\nmodel = \"torus-knot\"\nsize = 0.8\nrotation = [90, 0, 0]\n",
    )
    .unwrap();
    let run = |name: &str, pic: &npr_ar::frame::Frame| -> image::RgbaImage {
        let (src, shot) = (
            dir.join(format!("{name}.png")),
            dir.join(format!("{name}-shot.png")),
        );
        image::RgbaImage::from_raw(640, 480, pic.rgba.clone())
            .unwrap()
            .save(&src)
            .unwrap();
        let o = npr(
            None,
            &[
                "--validate",
                "live",
                "--headless",
                "--source",
                src.to_str().unwrap(),
                "--scene",
                scene.to_str().unwrap(),
                "--style",
                style.to_str().unwrap(),
                "--frames",
                "8",
                "--screenshot-at",
                "8",
                shot.to_str().unwrap(),
            ],
        );
        assert_clean(&o);
        image::open(&shot).unwrap().to_rgba8()
    };
    let shot = run("both", &both);
    let (l, r) = (
        object_pixels_near(&shot, &both.rgba, centre(&left)),
        object_pixels_near(&shot, &both.rgba, centre(&right)),
    );
    assert!(l > 200 && r > 200, "object pixels at the markers: {l}, {r}");
    let shot = run("right", &only_right);
    let (l, r) = (
        object_pixels_near(&shot, &only_right.rgba, centre(&left)),
        object_pixels_near(&shot, &only_right.rgba, centre(&right)),
    );
    assert!(l < 20 && r > 200, "only marker 5's object: {l}, {r}");

    // Errors name the scene file's line.
    std::fs::write(
        &scene,
        "[[object]]\nmarker = 0\nmodel = \"teapot\"\n[[object]]\nmarker = 0\nmodel = \"teapot\"\n",
    )
    .unwrap();
    let o = npr(
        None,
        &[
            "live",
            "--headless",
            "--frames",
            "1",
            "--source",
            "demo",
            "--scene",
            scene.to_str().unwrap(),
        ],
    );
    assert_eq!(o.code, 1, "{}", o.stderr);
    assert!(
        o.stderr.contains("scene.toml:5:") && o.stderr.contains("already carries"),
        "{}",
        o.stderr
    );
}
