//! The live loop's outputs end to end (headless demo on lavapipe, with
//! validation): a recording read back frame-exact against a screenshot of
//! the same frame, the fake virtual camera getting the same frames in YUYV,
//! a device that vanishes or falls behind, `r` starting, ending and pausing
//! recordings, a killed recording that `stylize` still reads, stdout pipes.
mod common;

use common::bin::{fails_with, npr, ok, tmp_dir, Out};
use npr_ar::frame::Frame;
use npr_ar::io::y4m::{self, Chroma, Y4mReader};
use npr_ar::outputs::{self, VideoFormat};
use std::path::Path;

fn live(frames: u32, extra: &[&str]) -> Out {
    let n = frames.to_string();
    let mut args = vec![
        "--validate",
        "live",
        "--headless",
        "--source",
        "demo",
        "--frames",
        &n,
    ];
    args.extend_from_slice(extra);
    npr(&args, None)
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// A Y4M file's frames as their raw planes.
fn y4m_frames(p: &Path) -> (y4m::Header, Vec<Vec<u8>>) {
    let bytes = std::fs::read(p).unwrap();
    let r = Y4mReader::new(std::io::Cursor::new(&bytes), "test").unwrap();
    let h = r.header.clone();
    let size = h.frame_bytes();
    let head = bytes.iter().position(|b| *b == b'\n').unwrap() + 1;
    let frames = bytes[head..]
        .chunks(6 + size)
        .filter(|c| c.len() == 6 + size)
        .map(|c| {
            assert_eq!(&c[..6], b"FRAME\n");
            c[6..].to_vec()
        })
        .collect();
    (h, frames)
}

fn png(p: &Path) -> Frame {
    let i = image::open(p).unwrap().to_rgba8();
    Frame {
        width: i.width(),
        height: i.height(),
        rgba: i.into_raw(),
    }
}

#[test]
fn recording_and_virtual_camera_carry_the_frames_exactly() {
    let d = tmp_dir("streams", "exact");
    let (rec, cam, shot, sum) = (
        d.join("rec.y4m"),
        d.join("cam.raw"),
        d.join("shot7.png"),
        d.join("summary.json"),
    );
    let o = live(
        12,
        &[
            "--record",
            rec.to_str().unwrap(),
            "--output",
            &format!("fake:{}", cam.display()),
            "--screenshot-at",
            "7",
            shot.to_str().unwrap(),
            "--summary-json",
            sum.to_str().unwrap(),
        ],
    );
    ok(&o);
    let s = json(&sum);
    let outs = s["outputs"].as_array().unwrap();
    assert_eq!(outs.len(), 2, "{s}");
    for x in outs {
        assert_eq!(x["written"], 12, "{x}");
        assert_eq!(x["dropped"], 0, "{x}");
        assert!(x["error"].is_null(), "{x}");
    }
    let (h, frames) = y4m_frames(&rec);
    assert_eq!(
        (h.width, h.height, h.fps, h.chroma),
        (640, 480, (30, 1), Chroma::C420)
    );
    assert_eq!(frames.len(), 12);
    // Frame 7 of the recording is the screenshot of frame 7, converted.
    let pic = png(&shot);
    assert_eq!(frames[6], y4m::from_rgba(&pic, Chroma::C420));
    // The virtual camera got it in YUYV, announced with size and rate.
    let raw = std::fs::read(&cam).unwrap();
    let head = raw.iter().position(|b| *b == b'\n').unwrap() + 1;
    assert_eq!(&raw[..head], b"FAKE 640x480 YUYV 30\n");
    let size = 640 * 480 * 2;
    assert_eq!(raw.len() - head, 12 * size);
    let seventh = &raw[head + 6 * size..head + 7 * size];
    assert_eq!(seventh, &outputs::from_rgba(&pic, VideoFormat::Yuyv)[..]);
    // The outputs' bytes are counted as what leaves the GPU.
    let back = s["readback_bytes_per_frame"].as_f64().unwrap();
    assert!(back >= (size + 640 * 480 * 3 / 2) as f64, "{back}");
}

#[test]
fn a_vanishing_or_slow_virtual_camera_never_stops_the_loop() {
    let d = tmp_dir("streams", "gone");
    let (gone, slow, sum) = (d.join("gone.raw"), d.join("slow.raw"), d.join("s.json"));
    let gone_spec = format!("fake:{},gone-after=3", gone.display());
    let slow_spec = format!("fake:{},delay-ms=500", slow.display());
    let o = live(
        15,
        &[
            "--output",
            &gone_spec,
            "--output",
            &slow_spec,
            "--summary-json",
            sum.to_str().unwrap(),
        ],
    );
    ok(&o);
    assert!(
        o.stderr.contains(&format!("output {gone_spec} stopped")) && o.stderr.contains("is gone"),
        "{}",
        o.stderr
    );
    let s = json(&sum);
    assert_eq!(s["frames"], 15);
    let outs = s["outputs"].as_array().unwrap();
    assert_eq!(outs[0]["written"], 3);
    assert!(outs[0]["error"].as_str().unwrap().contains("is gone"));
    // The slow one dropped what it could not take, and said how many.
    let (w, dr) = (
        outs[1]["written"].as_u64().unwrap(),
        outs[1]["dropped"].as_u64().unwrap(),
    );
    assert!(dr > 0, "{}", outs[1]);
    assert_eq!(w + dr, 15, "{}", outs[1]);
}

#[test]
fn the_r_key_records_numbered_files_and_pauses_record() {
    let d = tmp_dir("streams", "r-key");
    let folder = d.join("recordings");
    // r before frames 3, 6 and 9: frames 3-5 in one file, 9-12 in the next.
    let o = live(
        12,
        &[
            "--recordings",
            folder.to_str().unwrap(),
            "--keys-at",
            "3:r,6:r,9:r",
        ],
    );
    ok(&o);
    let count = |p: &Path| y4m_frames(p).1.len();
    assert_eq!(count(&folder.join("npr-ar-0001.y4m")), 3, "{}", o.stderr);
    assert_eq!(count(&folder.join("npr-ar-0002.y4m")), 4, "{}", o.stderr);
    // The next run numbers on; nothing is replaced.
    let o = live(
        4,
        &["--recordings", folder.to_str().unwrap(), "--keys-at", "1:r"],
    );
    ok(&o);
    assert_eq!(count(&folder.join("npr-ar-0003.y4m")), 4);
    assert_eq!(count(&folder.join("npr-ar-0001.y4m")), 3);
    // With --record, r pauses (frames 4-7) and resumes the same file.
    let rec = d.join("paused.y4m");
    let o = live(
        12,
        &["--record", rec.to_str().unwrap(), "--keys-at", "4:r,8:r"],
    );
    ok(&o);
    assert!(o.stderr.contains("paused") && o.stderr.contains("resumed"));
    assert_eq!(count(&rec), 8);
}

#[test]
fn recordings_never_replace_files_and_odd_sizes_are_refused_at_start() {
    let d = tmp_dir("streams", "refuse");
    let rec = d.join("keep.y4m");
    std::fs::write(&rec, b"keep me").unwrap();
    fails_with(
        &live(3, &["--record", rec.to_str().unwrap()]),
        "a recording never replaces one",
    );
    assert_eq!(std::fs::read(&rec).unwrap(), b"keep me");
    fails_with(
        &live(3, &["--record", d.join("x.mp4").to_str().unwrap()]),
        "recordings are Y4M",
    );
    let odd = [
        "--camera-size",
        "641x480",
        "--demo-format",
        "rgba",
        "--output",
    ];
    let cam = format!("fake:{}", d.join("odd.raw").display());
    let mut args = odd.to_vec();
    args.push(&cam);
    fails_with(
        &live(3, &args),
        "YUYV needs an even frame width, got 641x480",
    );
    fails_with(
        &live(
            3,
            &[
                "--camera-size",
                "640x481",
                "--demo-format",
                "rgba",
                "--record",
                d.join("odd.y4m").to_str().unwrap(),
            ],
        ),
        "YU12 needs an even frame height",
    );
    // A run that fails before its first frame leaves no empty recording.
    assert!(!d.join("odd.y4m").exists());
    fails_with(
        &live(3, &["--output", "/dev/video7"]),
        "expected v4l2:/dev/videoN",
    );
}

#[test]
fn record_to_stdout_pipes_y4m() {
    let o = live(5, &["--record", "-"]);
    ok(&o);
    assert!(o.stdout.starts_with(b"YUV4MPEG2 W640 H480 F30:1"));
    assert_eq!(o.stdout.windows(6).filter(|w| w == b"FRAME\n").count(), 5);
    // Exactly header and frames: nothing else is printed on stdout.
    let head = o.stdout.iter().position(|b| *b == b'\n').unwrap() + 1;
    assert_eq!(o.stdout.len(), head + 5 * (6 + 640 * 480 * 3 / 2));
}

#[test]
fn a_killed_recording_is_read_up_to_its_last_whole_frame() {
    let d = tmp_dir("streams", "killed");
    let rec = d.join("killed.y4m");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_npr-ar"))
        .args([
            "live",
            "--headless",
            "--source",
            "demo",
            "--frames",
            "100000",
            "--record",
            rec.to_str().unwrap(),
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let frame = 6 + 640 * 480 * 3 / 2;
    let t = std::time::Instant::now();
    while std::fs::metadata(&rec).map_or(0, |m| m.len()) < 4 * frame as u64 {
        assert!(t.elapsed().as_secs() < 120, "no frames recorded");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL: no chance to flush or finish
    child.wait().unwrap();
    let out = d.join("restyled.y4m");
    let o = npr(
        &[
            "--validate",
            "stylize",
            rec.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--style",
            "toon",
        ],
        None,
    );
    ok(&o);
    let (_, frames) = y4m_frames(&out);
    assert!(frames.len() >= 3, "{} frames", frames.len());
}

#[test]
fn ffmpeg_reads_the_recording_and_the_pipe_frame_exact() {
    // ffmpeg (scripts/setup.sh installs it) is the reader users pipe into.
    let d = tmp_dir("streams", "ffmpeg");
    let rec = d.join("rec.y4m");
    ok(&live(6, &["--record", rec.to_str().unwrap()]));
    let probe = std::process::Command::new("ffprobe")
        .args(["-v", "error", "-count_frames", "-select_streams", "v:0"])
        .args([
            "-show_entries",
            "stream=width,height,pix_fmt,r_frame_rate,nb_read_frames",
        ])
        .args(["-of", "csv=p=0"])
        .arg(&rec)
        .output()
        .expect("ffprobe (scripts/setup.sh installs ffmpeg)");
    let info = String::from_utf8_lossy(&probe.stdout);
    assert_eq!(info.trim(), "640,480,yuv420p,30/1,6", "{info}");
    // Decoded by ffmpeg to raw YU12, the bytes are ours.
    let raw = d.join("rec.yuv");
    let st = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-i"])
        .arg(&rec)
        .args(["-f", "rawvideo", "-pix_fmt", "yuv420p"])
        .arg(&raw)
        .status()
        .unwrap();
    assert!(st.success());
    let (_, frames) = y4m_frames(&rec);
    assert_eq!(std::fs::read(&raw).unwrap(), frames.concat());
    // And straight from the pipe, as the README shows it.
    let o = live(4, &["--record", "-"]);
    ok(&o);
    let mut ff = std::process::Command::new("ffmpeg")
        .args(["-v", "error", "-i", "-", "-f", "framemd5", "-"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    ff.stdin.take().unwrap().write_all(&o.stdout).unwrap();
    let out = ff.wait_with_output().unwrap();
    let md5s = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        md5s.lines().filter(|l| !l.starts_with('#')).count(),
        4,
        "{md5s}"
    );
}

/// Ignored by default, not passed: these machines have no V4L2 output
/// device (and can load no v4l2loopback module). Where one exists:
/// `cargo test --release --test streams -- --ignored`.
#[test]
#[ignore = "needs a V4L2 output device (modprobe v4l2loopback); run with --ignored where there is one"]
fn a_real_virtual_camera_streams() {
    let devs = outputs::v4l2::output_devices();
    let dev = devs.first().expect("a V4L2 output device (v4l2loopback)");
    let o = live(30, &["--output", &format!("v4l2:{dev}")]);
    ok(&o);
    assert!(o.stderr.contains("30 frames written"), "{}", o.stderr);
}
