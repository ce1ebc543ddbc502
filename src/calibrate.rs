//! `npr-ar calibrate`: camera intrinsics and distortion from pictures or
//! video of a printed board, written as OpenCV YAML.
#![forbid(unsafe_code)]

use crate::io;
use crate::tracking::apriltag::AprilTagDetector;
use crate::tracking::board::Board;
use crate::tracking::calib::{self, View};
use crate::tracking::{Gray, MarkerDetector};
use anyhow::{bail, Context, Result};

#[derive(Clone, Debug, clap::Args)]
pub struct CalibrateOptions {
    /// Images, directories, numbered patterns (`views/%03d.png`) or .y4m
    /// videos showing the board; each frame is a view.
    #[arg(required_unless_present = "live")]
    pub inputs: Vec<String>,
    /// Take the views from a live camera in a window instead: Space takes
    /// a view (when the board is found), the overlay shows how much of the
    /// frame the views cover, Enter calibrates, Esc cancels.
    #[arg(long, conflicts_with = "inputs")]
    pub live: bool,
    /// With --live: auto (the first camera), camera, or a file (as `live --source`).
    #[arg(long, default_value = "auto")]
    pub source: String,
    /// With --live: the V4L2 device (default: the first capture device).
    #[arg(long)]
    pub camera: Option<String>,
    /// With --live: the camera mode to calibrate, WxH.
    #[arg(long, default_value = "640x480", value_parser = crate::frame::parse_size)]
    pub camera_size: (u32, u32),
    /// With --live: the camera's frame rate.
    #[arg(long, default_value_t = 30)]
    pub camera_fps: u32,
    /// Test aids for --live: no window, stop after N frames (counts as
    /// Enter), take a view every N frames.
    #[arg(long, hide = true)]
    pub headless: bool,
    #[arg(long, hide = true)]
    pub frames: Option<u64>,
    #[arg(long, hide = true)]
    pub take_every: Option<u64>,
    /// Test aid for --live: save frame N (with its overlay) as FILE.
    #[arg(long, hide = true, num_args = 2, value_names = ["N", "FILE"])]
    pub screenshot_at: Vec<String>,
    /// The board file `markers generate --board` wrote.
    #[arg(long)]
    pub board: String,
    /// The OpenCV YAML to write (never overwritten without --force).
    #[arg(short, long)]
    pub output: String,
    /// Views used at the most, spread evenly over the frames where the
    /// board was found (a video has many near-identical frames).
    #[arg(long, default_value_t = 40)]
    pub max_views: usize,
    /// Also write the detected board points of every used view as JSON
    /// (`scripts/compare-opencv-calibration.py` feeds them to OpenCV).
    #[arg(long)]
    pub points: Option<String>,
    #[arg(long)]
    pub force: bool,
    /// A numbered input sequence may skip frames.
    #[arg(long)]
    pub allow_gaps: bool,
}

/// What the board search over the inputs found.
pub struct Found {
    /// Views with the board, evenly spread over the frames (thinned as it
    /// goes, so an hour of video holds no more than a few hundred).
    pub views: Vec<View>,
    /// Frames read, frames with the board.
    pub frames: usize,
    pub with_board: usize,
    /// The first few frames without the board, for messages.
    pub without: Vec<String>,
    pub size: (u32, u32),
}

/// Finds the board in every frame of the inputs, keeping at most about
/// `4 * keep` views.
pub fn detect_views(
    board: &Board,
    inputs: &[String],
    allow_gaps: bool,
    keep: usize,
) -> Result<Found> {
    let mut det = AprilTagDetector::new(&[board.family.as_str()])?;
    let mut found = Found {
        views: Vec::new(),
        frames: 0,
        with_board: 0,
        without: Vec::new(),
        size: (0, 0),
    };
    let mut size = None;
    // Every `stride`-th frame with the board is kept; doubled (and every
    // other kept view dropped) whenever too many are held.
    let mut stride = 1;
    for input in inputs {
        let mut src = io::open_input(input, allow_gaps)?;
        let mut index = 0;
        while let Some(f) = src.next_frame()? {
            match size {
                None => size = Some((f.width, f.height)),
                Some(s) if s != (f.width, f.height) => bail!(
                    "{input}: frame {index} is {}x{}, the first view was {}x{}: calibrate one camera mode at a time",
                    f.width,
                    f.height,
                    s.0,
                    s.1
                ),
                _ => {}
            }
            let g = Gray::from_rgba(f.width as usize, f.height as usize, &f.rgba);
            let (object, image) = board.points(&det.detect(&g)?);
            // Named by file where frames are files, else by frame number.
            let name = match src.frame_path(index) {
                Some(p) => p.display().to_string(),
                None => format!("{input}#{index}"),
            };
            found.frames += 1;
            index += 1;
            if object.len() < calib::MIN_POINTS {
                if found.without.len() < 8 {
                    found
                        .without
                        .push(format!("{name} ({} points)", object.len()));
                }
                continue;
            }
            found.with_board += 1;
            if !(found.with_board - 1).is_multiple_of(stride) {
                continue;
            }
            found.views.push(View {
                name,
                object,
                image,
            });
            if found.views.len() >= 4 * keep.max(1) {
                let mut i = 0;
                found.views.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                stride *= 2;
            }
        }
    }
    found.size = size.context("no frames in the inputs")?;
    Ok(found)
}

/// Up to `max` views, evenly spread.
fn pick(found: Vec<View>, max: usize) -> Vec<View> {
    if found.len() <= max {
        return found;
    }
    let step = found.len() as f64 / max as f64;
    let keep: Vec<usize> = (0..max).map(|i| (i as f64 * step) as usize).collect();
    found
        .into_iter()
        .enumerate()
        .filter(|(i, _)| keep.contains(i))
        .map(|(_, v)| v)
        .collect()
}

/// Views from `live` with the calibration overlay.
fn live_views(
    gpu: &crate::gpu::ContextOptions,
    o: &CalibrateOptions,
    board: &Board,
) -> Result<Found> {
    let mut lo = crate::live::LiveOptions::demo();
    lo.source = o.source.clone();
    lo.camera = o.camera.clone();
    lo.camera_size = o.camera_size;
    lo.camera_fps = o.camera_fps;
    lo.headless = o.headless;
    lo.frames = o.frames;
    lo.calibration = Some(board.clone());
    lo.calibration_every = o.take_every;
    if let [n, file] = o.screenshot_at.as_slice() {
        lo.screenshot_at = Some(vec![
            crate::live::ScreenshotArg::Frame(n.parse().context("--screenshot-at N FILE")?),
            crate::live::ScreenshotArg::File(file.clone()),
        ]);
    }
    let summary = crate::live::run(gpu, &lo)?;
    eprintln!("npr-ar: {}", summary.text);
    let Some(crate::live::calibration::Taken { done, views, size }) = summary.calibration else {
        bail!("the live loop returned no calibration");
    };
    if !done {
        bail!(
            "calibration cancelled (Esc): {} views taken, {} not written",
            views.len(),
            o.output
        );
    }
    Ok(Found {
        frames: views.len(),
        with_board: views.len(),
        views,
        without: Vec::new(),
        size: size.unwrap_or(o.camera_size),
    })
}

pub fn run(gpu: &crate::gpu::ContextOptions, o: &CalibrateOptions) -> Result<String> {
    if !(calib::MIN_VIEWS..=calib::MAX_VIEWS).contains(&o.max_views) {
        bail!(
            "--max-views {}: expected {} to {}",
            o.max_views,
            calib::MIN_VIEWS,
            calib::MAX_VIEWS
        );
    }
    let board = Board::load(std::path::Path::new(&o.board))?;
    let out = io::OutputFile::create(&o.output, o.force)?;
    let points_out = match &o.points {
        Some(p) => Some(io::OutputFile::create(p, o.force)?),
        None => None,
    };
    let t0 = std::time::Instant::now();
    let found = if o.live {
        live_views(gpu, o, &board)?
    } else {
        detect_views(&board, &o.inputs, o.allow_gaps, o.max_views)?
    };
    let (w, h) = found.size;
    let detect_s = t0.elapsed().as_secs_f64();
    let (total, enough) = (found.frames, found.with_board);
    if o.live && enough < calib::MIN_VIEWS {
        bail!(
            "too few views: {enough} taken, at least {} are needed (10-20, tilted about different axes and reaching the frame's corners, give a good calibration)",
            calib::MIN_VIEWS
        );
    }
    if enough < calib::MIN_VIEWS {
        bail!(
            "too few views: the board was found in {enough} of {total} frames (at least {} views of two or more of its tags are needed; more, at several tilts, give a better calibration){}",
            calib::MIN_VIEWS,
            if found.without.is_empty() {
                String::new()
            } else {
                format!("; not enough of the board in {}", found.without.join(", "))
            }
        );
    }
    let used = pick(found.views, o.max_views);
    let t1 = std::time::Instant::now();
    let c = calib::calibrate(&used, w, h)?;
    let solve_ms = t1.elapsed().as_secs_f64() * 1e3;
    let k = &c.intrinsics;
    let s = &c.std_dev;
    eprintln!(
        "npr-ar: board found in {enough} of {total} frames; {} views used ({} points)",
        used.len(),
        used.iter().map(|v| v.object.len()).sum::<usize>()
    );
    eprintln!(
        "  fx {:.2} +- {:.2}  fy {:.2} +- {:.2}  cx {:.2} +- {:.2}  cy {:.2} +- {:.2} px",
        k.fx, s[0], k.fy, s[1], k.cx, s[2], k.cy, s[3]
    );
    eprintln!(
        "  k1 {:.5}  k2 {:.5}  p1 {:.5}  p2 {:.5}  k3 {:.5}",
        k.distortion[0], k.distortion[1], k.distortion[2], k.distortion[3], k.distortion[4]
    );
    let mut sorted = c.per_view_rms_px.clone();
    sorted.sort_by(|a, b| a.total_cmp(b));
    let median = sorted[sorted.len() / 2];
    for (v, e) in used.iter().zip(&c.per_view_rms_px) {
        let flag = if *e > 3.0 * median.max(0.05) {
            "  <- much worse than the others: blurred, or the board bent?"
        } else {
            ""
        };
        eprintln!(
            "  {:40} {:3} points  RMS {e:.3} px{flag}",
            v.name,
            v.object.len()
        );
    }
    let note = format!(
        "npr-ar calibrate: board {} {}x{} ({} mm tags), {} views, RMS {:.4} px",
        board.family,
        board.columns,
        board.rows,
        board.tag_size * 1e3,
        used.len(),
        c.rms_px
    );
    out.write_whole(c.to_opencv_yaml(&note).as_bytes())?;
    if let Some(p) = points_out {
        let views: Vec<serde_json::Value> = used
            .iter()
            .map(|v| {
                serde_json::json!({
                    "name": v.name,
                    "object": v.object.iter().map(|p| p.to_array()).collect::<Vec<_>>(),
                    "image": v.image,
                })
            })
            .collect();
        let json = serde_json::json!({
            "image_width": w,
            "image_height": h,
            "views": views,
            "npr_ar": {
                "camera_matrix": [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0],
                "distortion_coefficients": k.distortion,
                "rms_px": c.rms_px,
                "solve_ms": solve_ms,
            }
        });
        p.write_whole(serde_json::to_string(&json)?.as_bytes())?;
    }
    Ok(format!(
        "calibrated {w}x{h}: RMS {:.3} px over {} views ({} iterations, {solve_ms:.0} ms; detection {detect_s:.1} s) -> {}",
        c.rms_px,
        used.len(),
        c.iterations,
        o.output
    ))
}
