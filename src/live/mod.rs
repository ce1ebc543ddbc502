//! `npr-ar live`: camera (or demo, or file) -> pre-filters -> tracking (its
//! own thread, on the unfiltered frame) -> object at the marker -> post-
//! filters -> window, with the thesis' keyboard controls.
//!
//! Threads: capture (fills a drop-oldest ring), tracking (newest frame
//! only, never waited for), and the render thread running winit's event
//! loop; Vulkan is used from the render thread only.
#![forbid(unsafe_code)]

pub mod calibration;
pub mod cpu;
mod driver;
mod events;
pub mod keys;
pub mod look;
pub mod overlay;
mod reload;
mod report;
mod streams;
pub mod timing;
pub mod tracker;
pub mod tune;

pub use keys::{action_for, Action, HELP};

use crate::capture::convert::PixelFormat;
use crate::capture::source::{CaptureStatus, CaptureThread, LiveSource};
use crate::filters::{FilterChain, PathChoice};
use crate::frame::Frame;
use crate::gpu::{Context, ContextOptions, PresentMode, Presenter};
use crate::io::OutputFile;
use crate::scene::renderer::{DrawParams, ObjectRenderer};
use crate::tracking::intrinsics::Intrinsics;
use crate::tracking::pose::{self, MarkerPose};
use anyhow::{bail, Context as _, Result};
use driver::FrameGpu;
use glam::{Mat4, Vec3};
use look::Look;
use report::PassTotals;
use std::sync::Arc;
use std::time::{Duration, Instant};
use timing::Timing;
use tracker::{Target, TargetPose, Tracked, Tracker, TrackerConfig};
use winit::event_loop::EventLoop;
use winit::raw_window_handle::HasDisplayHandle;
use winit::window::Window;

/// Options of `npr-ar live` (the command line parses straight into them).
#[derive(Clone, Debug, clap::Args)]
pub struct LiveOptions {
    /// auto (the first camera, else the demo scene) | demo | camera |
    /// an image, a sequence or a Y4M file (looped at its frame rate).
    #[arg(long, default_value = "auto")]
    pub source: String,
    /// V4L2 device (default: the first capture device).
    #[arg(long)]
    pub camera: Option<String>,
    /// Camera (and demo) frame size, WxH.
    #[arg(long, default_value = "640x480", value_parser = crate::frame::parse_size)]
    pub camera_size: (u32, u32),
    #[arg(long, default_value_t = 30)]
    pub camera_fps: u32,
    /// Start style: a built-in name or a style file (Tab cycles the built-ins).
    #[arg(long, default_value = crate::style::DEFAULT_STYLE)]
    pub style: String,
    /// Bundled model or a .gltf/.glb file (l cycles through the bundled ones).
    #[arg(long, default_value = "teapot")]
    pub model: String,
    /// Largest side of the object, in marker sides.
    #[arg(long, default_value_t = 1.5)]
    pub model_size: f32,
    /// OpenCV calibration file (YAML or JSON); default: the demo camera's,
    /// else a 60 degree horizontal field of view.
    #[arg(long)]
    pub intrinsics: Option<String>,
    /// AprilTag families (comma-separated).
    #[arg(long = "family", value_delimiter = ',', default_value = "tag36h11")]
    pub families: Vec<String>,
    /// Put the object on this marker id only (default: the lowest id seen).
    #[arg(long)]
    pub marker_id: Option<u32>,
    /// Side of the marker's black square, metres.
    #[arg(long, default_value_t = 0.08)]
    pub marker_size: f64,
    /// A board file (`markers generate --board`): the object stands on the
    /// board's centre, posed from every visible tag of it, sized by the
    /// board's shorter side.
    #[arg(long)]
    pub board: Option<String>,
    /// A scene file: an object per marker or board (model, size, offset,
    /// rotation, shading); each is hidden on its own marker's loss, `l`
    /// cycles the model of the one nearest the frame's centre.
    #[arg(long, conflicts_with_all = ["board", "marker_id"])]
    pub scene: Option<String>,
    /// Frames the object stays after the marker is lost.
    #[arg(long, default_value_t = 5)]
    pub hold_frames: u32,
    #[arg(long, value_enum, default_value = "fifo")]
    pub present_mode: PresentMode,
    /// Exit after N frames.
    #[arg(long)]
    pub frames: Option<u64>,
    /// Save frame N (1-based) as a PNG: --screenshot-at N FILE.
    #[arg(long, num_args = 2, value_names = ["N", "FILE"], value_parser = screenshot_arg)]
    pub screenshot_at: Option<Vec<ScreenshotArg>>,
    /// Folder for screenshots taken with F12 / Print, and for the comic
    /// book's panels and pages (n).
    #[arg(long, default_value = "screenshots")]
    pub screenshots: String,
    /// Seconds from n to the comic panel's capture (a self-timer, so that
    /// the one pressing it can step into the picture; 0: at once).
    #[arg(long, default_value_t = 3.0)]
    pub comic_timer: f64,
    /// Panels a comic page holds: when the last is taken the page is
    /// written beside them (a page of fewer at exit).
    #[arg(long, default_value_t = 4)]
    pub comic_panels: usize,
    /// Write a Chrome trace (JSON, opens in Perfetto) of CPU and GPU spans.
    #[arg(long)]
    pub trace: Option<String>,
    /// Write the exit summary (frame times, latency, drops, GPU per pass,
    /// per-frame counters) as JSON.
    #[arg(long)]
    pub summary_json: Option<String>,
    /// A virtual webcam: `v4l2:/dev/videoN` (a v4l2loopback device; see
    /// the README). Repeat for several.
    #[arg(long = "output", value_name = "v4l2:/dev/videoN")]
    pub outputs: Vec<String>,
    /// Pixel format for --output (BT.601 limited range, converted on the GPU).
    #[arg(long, value_enum, default_value = "yuyv")]
    pub output_format: crate::outputs::VideoFormat,
    /// Record the stylized frames as Y4M from the start: a new .y4m file
    /// (never replaced) or - for stdout (`| ffmpeg -i - out.mp4`); r pauses
    /// and resumes. Without it, r starts and ends numbered recordings.
    #[arg(long)]
    pub record: Option<String>,
    /// Folder for recordings started with r.
    #[arg(long, default_value = "recordings")]
    pub recordings: String,
    /// Where `w` saves the tuned style (then FILE-2.toml, ...; never
    /// replacing a file); unsaved changes are saved there at exit.
    /// Default: styles/NAME-0001.toml, ...
    #[arg(long)]
    pub save_style: Option<String>,
    /// Start with the timing overlay shown (i toggles it).
    #[arg(long)]
    pub info: bool,
    /// Test aid: resize the window every other frame, with fake minimizes.
    #[arg(long, hide = true)]
    pub resize_storm: bool,
    /// Test aid: press keys before frames: `--keys-at 5:r,9:Tab` (see
    /// `keys::action_for_name`).
    #[arg(long, hide = true, value_delimiter = ',', value_parser = key_at_arg)]
    pub keys_at: Vec<(u64, String)>,
    /// Test aid: switch to the next built-in style (Tab) every 7 frames.
    #[arg(long, hide = true)]
    pub style_storm: bool,
    /// `calibrate --live`: take views of this board (Space) instead of
    /// drawing objects.
    #[arg(skip)]
    pub calibration: Option<crate::tracking::board::Board>,
    /// Test aid for `calibrate --live`: take a view every N frames.
    #[arg(skip)]
    pub calibration_every: Option<u64>,
    /// No window: the same frame loop without presenting (servers,
    /// benchmarks); needs --frames.
    #[arg(long)]
    pub headless: bool,
    /// Test aid: the source vanishes after N frames for 1.5 s, then returns.
    #[arg(long, hide = true)]
    pub unplug_after: Option<u64>,
    #[arg(long, value_enum, default_value = "auto")]
    pub path: PathChoice,
    /// Overwrite existing --trace, --summary-json and --screenshot-at files.
    #[arg(long)]
    pub force: bool,
    /// Frames the CPU records ahead of the GPU: 1 (no overlap), 2 or 3.
    #[arg(long, default_value_t = 2)]
    pub frames_in_flight: usize,
    /// Pixel format of the demo camera, as a webcam delivers it (converted on the GPU).
    #[arg(long, value_enum, default_value = "yuyv")]
    pub demo_format: DemoFormat,
    /// Hold the demo camera still (only its sensor noise changes): shows
    /// what a `temporal` step does to flicker.
    #[arg(long)]
    pub demo_still: bool,
}

/// One value of `--screenshot-at N FILE`: the frame number, then the file.
#[derive(Clone, Debug)]
pub enum ScreenshotArg {
    Frame(u64),
    File(String),
}

fn key_at_arg(s: &str) -> std::result::Result<(u64, String), String> {
    let (n, k) = s
        .split_once(':')
        .ok_or_else(|| format!("expected FRAME:KEY, got {s:?}"))?;
    let n = n
        .parse()
        .map_err(|_| format!("{n:?} is not a frame number"))?;
    if keys::action_for_name(k).is_none() {
        return Err(format!("{k:?} is not a key of the live loop"));
    }
    Ok((n, k.to_string()))
}

fn screenshot_arg(s: &str) -> std::result::Result<ScreenshotArg, String> {
    // The first value is the number; clap parses each value alone, so a
    // number is taken as the frame and anything else as the file.
    Ok(match s.parse::<u64>() {
        Ok(n) => ScreenshotArg::Frame(n),
        Err(_) => ScreenshotArg::File(s.to_string()),
    })
}

/// The demo camera's output format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DemoFormat {
    /// Decoded frames (what MJPEG cameras and files give).
    Rgba,
    Yuyv,
    Nv12,
    Rgb24,
    Bgr24,
}

impl DemoFormat {
    pub fn pixel_format(self) -> Option<PixelFormat> {
        match self {
            DemoFormat::Rgba => None,
            DemoFormat::Yuyv => Some(PixelFormat::Yuyv),
            DemoFormat::Nv12 => Some(PixelFormat::Nv12),
            DemoFormat::Rgb24 => Some(PixelFormat::Rgb24),
            DemoFormat::Bgr24 => Some(PixelFormat::Bgr24),
        }
    }
}

impl LiveOptions {
    /// `npr-ar live --source demo` with every default (what the CLI gives).
    pub fn demo() -> LiveOptions {
        LiveOptions {
            source: "demo".into(),
            camera: None,
            camera_size: (640, 480),
            camera_fps: 30,
            style: crate::style::DEFAULT_STYLE.into(),
            model: "teapot".into(),
            model_size: 1.5,
            intrinsics: None,
            families: vec!["tag36h11".into()],
            marker_id: None,
            marker_size: 0.08,
            board: None,
            scene: None,
            calibration: None,
            calibration_every: None,
            hold_frames: 5,
            present_mode: PresentMode::Fifo,
            frames: None,
            screenshot_at: None,
            screenshots: "screenshots".into(),
            comic_timer: 3.0,
            comic_panels: 4,
            trace: None,
            summary_json: None,
            outputs: Vec::new(),
            output_format: crate::outputs::VideoFormat::Yuyv,
            record: None,
            recordings: "recordings".into(),
            save_style: None,
            info: false,
            resize_storm: false,
            style_storm: false,
            keys_at: Vec::new(),
            headless: false,
            unplug_after: None,
            path: PathChoice::Auto,
            force: false,
            frames_in_flight: 2,
            demo_format: DemoFormat::Yuyv,
            demo_still: false,
        }
    }

    /// `--screenshot-at N FILE` as (N, FILE), checked.
    pub fn screenshot(&self) -> Result<Option<(u64, String)>> {
        match self.screenshot_at.as_deref() {
            None => Ok(None),
            Some([ScreenshotArg::Frame(n), ScreenshotArg::File(f)]) if *n > 0 => {
                Ok(Some((*n, f.clone())))
            }
            // A file named like a number is still a file.
            Some([ScreenshotArg::Frame(n), ScreenshotArg::Frame(f)]) if *n > 0 => {
                Ok(Some((*n, f.to_string())))
            }
            Some([first, _]) => {
                let got = match first {
                    ScreenshotArg::Frame(n) => n.to_string(),
                    ScreenshotArg::File(f) => f.clone(),
                };
                bail!("--screenshot-at: frame number must be a positive integer, got {got:?}")
            }
            Some(_) => bail!("--screenshot-at takes a frame number and a file"),
        }
    }
}

/// The style file `--style` names (None for a built-in style).
fn style_file(o: &LiveOptions) -> Option<std::path::PathBuf> {
    let builtin = crate::style::BUILTIN.iter().any(|(n, _)| *n == o.style);
    (!builtin && o.calibration.is_none()).then(|| o.style.clone().into())
}

/// Where a source name points.
fn open_source(o: &LiveOptions) -> Result<(Box<dyn LiveSource>, Option<Intrinsics>)> {
    use crate::capture::{demo::DemoCamera, file::FileLoop, v4l2};
    let (w, h) = o.camera_size;
    let demo = || -> Result<(Box<dyn LiveSource>, Option<Intrinsics>)> {
        let cam = DemoCamera::new(w, h, o.camera_fps as f64, true)?
            .with_format(o.demo_format.pixel_format())
            .held_still(o.demo_still);
        let k = cam.intrinsics.clone();
        Ok((Box::new(cam), Some(k)))
    };
    let camera = |path: String| -> (Box<dyn LiveSource>, Option<Intrinsics>) {
        (
            Box::new(v4l2::V4l2Camera::new(&path, (w, h), o.camera_fps)),
            None,
        )
    };
    Ok(match o.source.as_str() {
        "demo" => demo()?,
        "camera" => match o.camera.clone().or_else(v4l2::first_camera) {
            Some(p) => camera(p),
            None => bail!("no camera found (no V4L2 capture device); use --source demo"),
        },
        "auto" => match o.camera.clone().or_else(v4l2::first_camera) {
            Some(p) => camera(p),
            None => {
                eprintln!("npr-ar: no camera found; showing the built-in demo scene");
                demo()?
            }
        },
        path => (Box::new(FileLoop::new(path)), None),
    })
}

/// Writes `bytes` to the next free `{dir}/{prefix}NNNN.png` after number
/// `*n` (left at the one used); never overwrites (written aside and linked
/// into place, as every output).
fn write_numbered(dir: &str, prefix: &str, n: &mut u32, bytes: &[u8]) -> Result<String> {
    loop {
        *n += 1;
        let path = format!("{dir}/{prefix}{:04}.png", *n);
        if std::path::Path::new(&path).exists() {
            continue;
        }
        match crate::io::write_new(&path, bytes, false) {
            Ok(()) => return Ok(path),
            // Taken meanwhile (another run): the next number.
            Err(crate::io::IoError::Exists(_)) => continue,
            Err(e) => return Err(e.into()),
        }
    }
}

/// One object of the scene: what it stands on, where and how it is drawn,
/// and its pose while held.
struct Entry {
    target: Target,
    /// The object's size unit, metres: the marker's side, a board's shorter side.
    unit: f64,
    /// Largest side in units.
    size: f32,
    offset: Vec3,
    rotation: [f32; 3],
    shading: Option<crate::style::Shading>,
    silhouette: Option<f32>,
    model_name: String,
    /// Index into the app's `object_names`.
    model: usize,
    held: Option<TargetPose>,
    misses: u32,
}

/// The scene's objects: from --scene, else the one object of --model on
/// --board, --marker-id or the lowest id seen.
fn entries(o: &LiveOptions) -> Result<Vec<Entry>> {
    use crate::scene::layout::{Anchor, Scene};
    use crate::tracking::board::Board;
    let entry = |target: Target, unit: f64| Entry {
        target,
        unit,
        size: o.model_size,
        offset: Vec3::ZERO,
        rotation: [0.0; 3],
        shading: None,
        silhouette: None,
        model_name: o.model.clone(),
        model: 0,
        held: None,
        misses: 0,
    };
    let short = |b: &Board| b.extent().0.min(b.extent().1);
    let Some(path) = &o.scene else {
        return Ok(vec![match (&o.board, o.marker_id) {
            (Some(p), _) => {
                let b = Board::load(std::path::Path::new(p))?;
                let u = short(&b);
                entry(Target::Board(b), u)
            }
            (None, Some(id)) => entry(
                Target::Marker {
                    family: None,
                    id,
                    size: o.marker_size,
                },
                o.marker_size,
            ),
            (None, None) => entry(Target::Lowest, o.marker_size),
        }]);
    };
    let scene = Scene::load(std::path::Path::new(path))?;
    Ok(scene
        .objects
        .into_iter()
        .map(|so| {
            let (target, unit) = match so.anchor {
                Anchor::Marker { family, id, size } => {
                    let size = size.unwrap_or(o.marker_size);
                    (Target::Marker { family, id, size }, size)
                }
                Anchor::Board(b) => {
                    let u = short(&b);
                    (Target::Board(b), u)
                }
            };
            Entry {
                size: so.size.unwrap_or(o.model_size),
                offset: Vec3::from(so.offset),
                rotation: so.rotation,
                shading: so.shading,
                silhouette: so.silhouette,
                model_name: so.model,
                ..entry(target, unit)
            }
        })
        .collect())
}

/// The object renderer and the model it holds.
struct Object {
    name: String,
    renderer: ObjectRenderer,
}

struct ScreenshotInfo {
    frame: u64,
    sequence: u64,
    tracked: Option<Tracked>,
    path: String,
}

struct App<'o> {
    o: &'o LiveOptions,
    ctx: Context,
    window: Option<Window>,
    presenter: Option<Presenter>,
    capture: CaptureThread,
    source_intrinsics: Option<Intrinsics>,
    intrinsics: Option<Intrinsics>,
    tracker: Option<Tracker>,
    /// The scene's objects (one without --scene), parallel to `objects`.
    entries: Vec<Entry>,
    /// `calibrate --live`'s views so far.
    calib: Option<calibration::Session>,
    look: Look,
    style_silhouette: f32,
    pre: Option<FilterChain>,
    post: Option<FilterChain>,
    objects: Vec<Object>,
    object_names: Vec<String>,
    marker_on: bool,
    /// The newest tracking result with any pose, while it is held.
    pose: Option<Arc<Tracked>>,
    last_tracked_seq: u64,
    light: (f32, f32),
    /// Object rotation about the marker normal (mouse drag), degrees.
    spin: f32,
    drag: Option<(f64, f64)>,
    cursor: (f64, f64),
    show_help: bool,
    show_info: bool,
    frames: u64,
    gpu: FrameGpu,
    /// F12 was pressed: the next frame is copied out and saved.
    want_shot: bool,
    last_status: CaptureStatus,
    last_lost_present: Instant,
    timing: Timing,
    totals: PassTotals,
    /// The GPU times of the frame collected last, grouped ("pre: mean x4")
    /// into `last_gpu`; `span_names` keeps the group names made so far.
    marks: Vec<crate::gpu::PassTime>,
    /// The render thread's allocation count (`crate::alloc`) after the
    /// warm-up frames and after the newest frame: (frames, count).
    allocs_from: Option<(u64, u64)>,
    allocs_to: Option<(u64, u64)>,
    /// The formats a frame is converted to (kept: refilled every frame).
    yuv_formats: Vec<crate::outputs::VideoFormat>,
    /// The overlay's text (kept: rewritten every frame).
    overlay_top: overlay::Lines,
    overlay_bottom: overlay::Lines,
    /// The objects drawn this frame (kept: refilled every frame).
    draw: Vec<(usize, crate::scene::renderer::DrawParams)>,
    span_names: Vec<(crate::gpu::Label, u32, crate::gpu::Label)>,
    last_gpu: Vec<(crate::gpu::Label, f64)>,
    last_tracking_ms: f64,
    screenshot: Option<ScreenshotInfo>,
    /// The comic book (n): when n was pressed and the self-timer's panel
    /// is due, and the panels of the page under way.
    comic_due: Option<(Instant, Instant)>,
    comic: Vec<Frame>,
    /// `--screenshot-at` (frame, file).
    shot_at: Option<(u64, String)>,
    outputs: Outputs,
    /// Virtual webcams and the recording.
    streams: streams::Streams,
    /// The live parameter panel.
    tuner: tune::Tuner,
    /// The style file, when it is one (hot reload).
    watch: Option<reload::Watch>,
    /// Why the last edit of the style file was refused (shown until fixed).
    reload_error: Option<String>,
    /// When the style file was saved, until its chain has run.
    reloaded: Option<std::time::SystemTime>,
    shots: u32,
    /// The last comic page's number.
    pages: u32,
    window_size: (u32, u32),
    storm_ticks: u64,
    /// The frame the style storm last switched at.
    storm_styled: u64,
    error: Option<anyhow::Error>,
    /// Quit was asked for without a window (headless, `--keys-at`).
    quit: bool,
    started: Instant,
    /// When `run` began, the seconds its pipelines took to build, and the
    /// seconds from `run` to the first frame's submission (start-up).
    launched: Instant,
    pipelines_s: f64,
    /// Pipelines built by then (the summary counts those built later: a
    /// style or key that needed new ones).
    pipelines_at_start: u64,
    first_frame_s: Option<f64>,
    /// CPU time per thread group at the start (the summary's CPU per frame).
    cpu_start: cpu::CpuSample,
}

/// The files a run writes, created at the start and committed when written.
struct Outputs {
    trace: Option<OutputFile>,
    summary: Option<OutputFile>,
    screenshot: Option<OutputFile>,
}

/// What a run reports at the end: the text printed and the summary JSON.
pub struct LiveSummary {
    pub text: String,
    pub json: serde_json::Value,
    /// `calibrate --live`: whether Enter (or the frame limit) ended the
    /// session rather than Esc, the views taken and their frame size.
    pub calibration: Option<calibration::Taken>,
}

/// Runs `live`; returns the exit summary.
pub fn run(gpu: &ContextOptions, o: &LiveOptions) -> Result<LiveSummary> {
    let launched = Instant::now();
    let shot_at = o.screenshot()?;
    if let (Some((n, _)), Some(frames)) = (&shot_at, o.frames) {
        if *n > frames {
            bail!("--screenshot-at {n} is after the last frame (--frames {frames}); nothing would be saved");
        }
    }
    crate::app::check_marker_size(o.marker_size)?;
    // Every output is created now (as a hidden temporary), so a bad path
    // fails before the window opens rather than after the run.
    let reserve = |p: Option<&String>| p.map(|p| OutputFile::create(p, o.force)).transpose();
    let outputs = Outputs {
        trace: reserve(o.trace.as_ref())?,
        summary: reserve(o.summary_json.as_ref())?,
        screenshot: reserve(shot_at.as_ref().map(|s| &s.1))?,
    };
    if o.record.as_deref() == Some("-") && o.outputs.iter().any(|s| s == "-") {
        bail!("--record - and --output - cannot share stdout");
    }
    if !(1..=3).contains(&o.frames_in_flight) {
        bail!(
            "--frames-in-flight must be 1, 2 or 3, got {}",
            o.frames_in_flight
        );
    }
    if !(1..=240).contains(&o.camera_fps) {
        bail!("--camera-fps must be 1..240, got {}", o.camera_fps);
    }
    if !(0.0..=60.0).contains(&o.comic_timer) {
        bail!("--comic-timer must be 0..60 seconds, got {}", o.comic_timer);
    }
    if !(1..=16).contains(&o.comic_panels) {
        bail!("--comic-panels must be 1..16, got {}", o.comic_panels);
    }
    if !(o.model_size > 0.0 && o.model_size <= 100.0) {
        bail!("--model-size must be in (0, 100] marker sides");
    }
    // Bad tracking settings fail now, not at the first frame.
    let families: Vec<&str> = o.families.iter().map(|s| s.as_str()).collect();
    crate::tracking::apriltag::AprilTagDetector::new(&families)?;
    let mut entries = entries(o)?;
    let calib = o
        .calibration
        .clone()
        .map(calibration::Session::new)
        .transpose()?;
    if let Some(p) = &o.intrinsics {
        let (w, h) = o.camera_size;
        Intrinsics::load(std::path::Path::new(p), w, h)?;
    }
    // Calibration shows the camera as it is.
    let style = match &o.calibration {
        Some(_) => crate::style::Style::parse("name = \"camera\"\n", "calibration")?,
        None => crate::style::Style::load(&o.style)?,
    };
    // Fail on a bad model before any window opens.
    let mut names: Vec<String> = Vec::new();
    let mut meshes = Vec::new();
    for e in &mut entries {
        let name = e.model_name.clone();
        let i = match names.iter().position(|n| *n == name) {
            Some(i) => i,
            None => {
                let m = crate::scene::models::load(&name, 1.0)?;
                for w in &m.warnings {
                    eprintln!("npr-ar: warning: {name}: {w}");
                }
                names.push(name);
                meshes.push(m.mesh);
                names.len() - 1
            }
        };
        e.model = i;
    }
    if o.headless && o.frames.is_none() {
        bail!("--headless needs --frames N (there is no window to close)");
    }
    if let Some(p) = &o.save_style {
        if std::path::Path::new(p).exists() {
            bail!("--save-style {p}: the file exists; a saved style never replaces one (name another)");
        }
    }
    // Last of the checks: it creates the --record file (removed again if
    // the run ends before its first frame).
    let streams = streams::Streams::open(o)?;
    let event_loop = if o.headless {
        None
    } else {
        Some(EventLoop::new().map_err(|e| {
            anyhow::anyhow!(
                "cannot open a window: no display ({e}). `npr-ar live` needs X11 or Wayland \
                 (DISPLAY / WAYLAND_DISPLAY); without one use `npr-ar live --headless --frames N`, \
                 `npr-ar stylize` or `npr-ar render`"
            )
        })?)
    };
    let display = match &event_loop {
        Some(el) => Some(el.display_handle().context("display handle")?.as_raw()),
        None => None,
    };
    let ctx = Context::new(&ContextOptions {
        presentation: display,
        ..gpu.clone()
    })
    .context("starting Vulkan")?;
    // Pipelines first (seconds on lavapipe), so the camera does not start
    // into a backlog.
    let mut gpu_parts: (
        Option<FilterChain>,
        Option<FilterChain>,
        Vec<Object>,
        Option<FrameGpu>,
    ) = (None, None, Vec::new(), None);
    // The source is made first (the demo starts drawing its table in the
    // background) but opened after the pipelines.
    let made = open_source(o);
    let t_built = Instant::now();
    let built = (|| -> Result<()> {
        gpu_parts.0 = Some(FilterChain::from_steps(
            &ctx,
            &style.pre,
            style.precision,
            o.path,
        )?);
        gpu_parts.1 = Some(FilterChain::from_steps(
            &ctx,
            &style.post,
            style.precision,
            o.path,
        )?);
        for e in &entries {
            gpu_parts.2.push(Object {
                name: names[e.model].clone(),
                renderer: ObjectRenderer::new(&ctx, &meshes[e.model])?,
            });
        }
        gpu_parts.3 = Some(FrameGpu::new(&ctx, o.frames_in_flight)?);
        Ok(())
    })();
    let pipelines_s = t_built.elapsed().as_secs_f64();
    let pipelines_at_start = ctx.pipelines_built();
    let opened = built.and(made).and_then(|(mut s, k)| {
        if let Some(n) = o.unplug_after {
            s = Box::new(crate::capture::source::Unplugging::new(
                s,
                n,
                Duration::from_millis(1500),
            ));
        }
        // A missing camera or file is an error now; one that fails later
        // is reported in the window and reopened.
        s.open()?;
        Ok((s, k))
    });
    let (pre, post, objects, frame_gpu) = gpu_parts;
    let (source, source_intrinsics, gpu) = match (opened, frame_gpu) {
        (Ok((s, k)), Some(g)) => (s, k, g),
        (opened, frame_gpu) => {
            let e = opened
                .err()
                .unwrap_or_else(|| anyhow::anyhow!("frame setup failed"));
            drop((frame_gpu, pre, post, objects));
            ctx.finish_checked()?;
            return Err(e);
        }
    };
    let retry = Duration::from_millis(if o.unplug_after.is_some() { 250 } else { 1000 });
    let capture = CaptureThread::start_opened(source, 3, retry);
    // `l` cycles through the scene's models, then the bundled ones.
    let bundled: Vec<String> = crate::scene::models::NAMES
        .iter()
        .map(|s| s.to_string())
        .filter(|n| !names.contains(n))
        .collect();
    names.extend(bundled);
    let style_silhouette = style.object.silhouette;
    let watch = style_file(o).map(|p| {
        let mut files = vec![p];
        files.extend(style.user_files());
        reload::Watch::new(files)
    });
    let mut app = App {
        o,
        ctx,
        window: None,
        presenter: None,
        capture,
        source_intrinsics,
        intrinsics: None,
        tracker: None,
        entries,
        calib,
        look: {
            let mut l = Look::new(style);
            l.chains_changed = false; // built above
            l
        },
        style_silhouette,
        pre,
        post,
        objects,
        object_names: names,
        marker_on: true,
        pose: None,
        last_tracked_seq: 0,
        light: (-35.0, 35.0),
        spin: 0.0,
        drag: None,
        cursor: (0.0, 0.0),
        show_help: false,
        show_info: o.info,
        frames: 0,
        gpu,
        want_shot: false,
        comic_due: None,
        comic: Vec::new(),
        last_status: CaptureStatus::Starting,
        last_lost_present: Instant::now(),
        timing: Timing::new(o.trace.is_some()),
        totals: PassTotals::default(),
        marks: Vec::new(),
        allocs_from: None,
        allocs_to: None,
        draw: Vec::new(),
        yuv_formats: Vec::new(),
        overlay_top: overlay::Lines::default(),
        overlay_bottom: overlay::Lines::default(),
        span_names: Vec::new(),
        last_gpu: Vec::new(),
        last_tracking_ms: 0.0,
        screenshot: None,
        shot_at,
        outputs,
        streams,
        tuner: tune::Tuner::default(),
        watch,
        reload_error: None,
        reloaded: None,
        shots: 0,
        pages: 0,
        window_size: o.camera_size,
        storm_ticks: 0,
        storm_styled: 0,
        error: None,
        quit: false,
        started: Instant::now(),
        launched,
        pipelines_s,
        pipelines_at_start,
        first_frame_s: None,
        cpu_start: cpu::CpuSample::now(),
    };
    let Some(event_loop) = event_loop else {
        // Headless: the loop without window events.
        let ran = loop {
            match app.tick() {
                Ok(true) => break None,
                Ok(false) => {}
                Err(e) => break Some(e),
            }
        };
        return app.finish(ran);
    };
    let ran = event_loop.run_app(&mut app);
    app.finish(ran.err().map(|e| anyhow::anyhow!("window system: {e}")))
}

impl App<'_> {
    fn fail(&mut self, el: &winit::event_loop::ActiveEventLoop, e: anyhow::Error) {
        if self.error.is_none() {
            self.error = Some(e);
        }
        el.exit();
    }

    fn ensure_chains(&mut self) -> Result<()> {
        if !self.look.chains_changed {
            return Ok(());
        }
        // The old chains' objects are released once the frames using them
        // have finished: no stall.
        let s = &self.look.style;
        for (slot, steps) in [(&mut self.pre, &s.pre), (&mut self.post, &s.post)] {
            *slot = match slot.take() {
                // Same kind of chain: keep its compiled pipelines.
                Some(c) if c.precision() == s.precision => Some(c.rebuild(&self.ctx, steps)?),
                old => {
                    drop(old);
                    Some(FilterChain::from_steps(
                        &self.ctx,
                        steps,
                        s.precision,
                        self.o.path,
                    )?)
                }
            };
        }
        self.look.chains_changed = false;
        Ok(())
    }

    /// The object `l` acts on: the shown one whose marker is nearest the
    /// frame's centre, else the first.
    fn focus(&self) -> usize {
        let (w, h) = self
            .intrinsics
            .as_ref()
            .map_or((640.0, 480.0), |k| (k.width as f64, k.height as f64));
        let dist = |t: &TargetPose| {
            let c = t
                .corners
                .iter()
                .fold([0.0, 0.0], |a, p| [a[0] + p[0] / 4.0, a[1] + p[1] / 4.0]);
            (c[0] - w / 2.0).hypot(c[1] - h / 2.0)
        };
        self.entries
            .iter()
            .enumerate()
            .filter_map(|(i, e)| e.held.as_ref().map(|t| (i, dist(t))))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map_or(0, |x| x.0)
    }

    /// Entry `i`'s renderer holding the entry's current model (`l`
    /// switching it swaps the mesh).
    fn object(&mut self, i: usize) -> Result<usize> {
        let name = &self.object_names[self.entries[i].model];
        if self.objects[i].name != *name {
            let name = name.clone();
            let loaded = crate::scene::models::load(&name, 1.0)?;
            self.objects[i]
                .renderer
                .replace_mesh(&self.ctx, &loaded.mesh)?;
            self.objects[i].name = name;
        }
        Ok(i)
    }

    /// A saved style file becomes the running style; a broken one is
    /// reported (log and overlay) and the last good chain keeps running.
    pub(super) fn check_reload(&mut self) {
        let Some(saved) = self.watch.as_mut().and_then(|w| w.changed()) else {
            return;
        };
        match crate::style::Style::load(&self.o.style) {
            Ok(style) => {
                eprintln!("npr-ar: reloaded {}", self.o.style);
                if let Some(w) = &mut self.watch {
                    w.add(style.user_files());
                }
                self.style_silhouette = style.object.silhouette;
                self.look = Look::new(style);
                self.tuner.edited = false;
                self.reload_error = None;
                self.reloaded = Some(saved);
            }
            Err(e) => {
                eprintln!("npr-ar: {e} (the last good style keeps running)");
                self.reload_error = Some(e.to_string());
            }
        }
    }

    /// Writes the tuned style to the next free name (`--save-style`, then
    /// its `-2`, `-3`, ...; or `styles/NAME-NNNN.toml`); never replaces a file.
    pub(super) fn save_style(&mut self) -> Result<String> {
        let mut style = self.look.style.clone();
        if !style.name.ends_with("-tuned") {
            style.name = format!("{}-tuned", style.name);
        }
        let text = format!(
            "# Saved by npr-ar live from {} with live parameter changes.\n{}",
            self.o.style,
            style.to_toml()
        );
        let candidates: Box<dyn Iterator<Item = String>> = match &self.o.save_style {
            Some(p) => {
                let base = p.strip_suffix(".toml").unwrap_or(p).to_string();
                Box::new(
                    std::iter::once(p.clone())
                        .chain((2..10_000).map(move |n| format!("{base}-{n}.toml"))),
                )
            }
            None => {
                let name = self.look.style.name.clone();
                Box::new((1..10_000).map(move |n| format!("styles/{name}-{n:04}.toml")))
            }
        };
        for path in candidates {
            if std::path::Path::new(&path).exists() {
                continue;
            }
            match crate::io::write_new(&path, text.as_bytes(), false) {
                Ok(()) => {
                    self.tuner.edited = false;
                    return Ok(path);
                }
                Err(crate::io::IoError::Exists(_)) => continue,
                Err(e) => return Err(e.into()),
            }
        }
        bail!("no free name to save the style under")
    }

    /// Next free `screenshots/npr-ar-NNNN.png`.
    fn save_screenshot(&mut self, pic: &Frame) -> Result<String> {
        let png = crate::io::encode_png(pic.width, pic.height, &pic.rgba, None)?;
        write_numbered(&self.o.screenshots, "npr-ar-", &mut self.shots, &png)
    }

    /// A comic panel read back: saved as a screenshot, kept for the page;
    /// with the page's last panel, the page.
    fn comic_panel(&mut self, pic: &Frame, frame: u64, waited: f64) {
        match self.save_screenshot(pic) {
            Ok(p) => eprintln!(
                "npr-ar: comic panel {} of {} (frame {frame}, {waited:.2} s after n): {p}",
                self.comic.len() + 1,
                self.o.comic_panels
            ),
            Err(e) => eprintln!("npr-ar: comic panel not saved: {e:#}"),
        }
        self.comic.push(pic.clone());
        if self.comic.len() >= self.o.comic_panels {
            self.comic_page();
        }
    }

    /// The panels so far as a page (`npr-ar page`'s layout), next free
    /// `screenshots/npr-ar-page-NNNN.png`; never overwrites.
    fn comic_page(&mut self) {
        let panels = std::mem::take(&mut self.comic);
        if panels.is_empty() {
            return;
        }
        let layout = crate::page::Layout {
            width: 1200,
            columns: 2,
            title: String::new(),
            captions: Vec::new(),
            bubbles: Vec::new(),
        };
        let saved = (|| -> Result<String> {
            let page = crate::page::compose(&panels, &layout).map_err(anyhow::Error::msg)?;
            let png = crate::io::encode_png(page.width, page.height, &page.rgba, None)?;
            write_numbered(&self.o.screenshots, "npr-ar-page-", &mut self.pages, &png)
        })();
        match saved {
            Ok(p) => eprintln!("npr-ar: comic page ({} panels): {p}", panels.len()),
            Err(e) => eprintln!("npr-ar: comic page not saved: {e:#}"),
        }
    }

    fn params(&self, e: &Entry, pose: &MarkerPose, k: &Intrinsics) -> DrawParams {
        let s = &self.look.style;
        let scale = (e.unit as f32) * e.size;
        let [rx, ry, rz] = e.rotation.map(f32::to_radians);
        // Placed, then turned about the marker's normal by the mouse (the
        // object stays on the table).
        let model = Mat4::from_rotation_z(self.spin.to_radians())
            * Mat4::from_translation(e.offset)
            * Mat4::from_rotation_z(rz)
            * Mat4::from_rotation_y(ry)
            * Mat4::from_rotation_x(rx)
            * Mat4::from_scale(Vec3::splat(scale));
        let view = pose::view_matrix(pose).as_mat4() * model;
        DrawParams {
            shading: e.shading.unwrap_or(s.object.shading),
            silhouette: e.silhouette.unwrap_or(s.object.silhouette),
            force_fallback: false,
            view,
            proj: k.projection(0.01, 20.0).as_mat4(),
            light_eye: crate::scene::camera::light_in_eye_space(self.light.0, self.light.1, 10.0),
            color1: s.color1,
            color2: s.color2,
            warm: s.object.warm,
            cool: s.object.cool,
            diffuse_warm: s.object.diffuse_warm,
            diffuse_cool: s.object.diffuse_cool,
        }
    }

    fn intrinsics_for(&mut self, w: u32, h: u32) -> Result<Intrinsics> {
        if let Some(k) = &self.intrinsics {
            if (k.width, k.height) == (w, h) {
                return Ok(k.clone());
            }
        }
        let k = match (&self.o.intrinsics, &self.source_intrinsics) {
            (Some(p), _) => Intrinsics::load(std::path::Path::new(p), w, h)?,
            (None, Some(k)) if (k.width, k.height) == (w, h) => k.clone(),
            _ => Intrinsics::from_fov(w, h, crate::tracking::intrinsics::DEFAULT_HFOV_DEG),
        };
        // A new size means a new camera model: restart tracking with it.
        // Every family the scene's markers and boards use is searched.
        let mut families = self.o.families.clone();
        for e in &self.entries {
            let f = match &e.target {
                Target::Marker {
                    family: Some(f), ..
                } => f,
                Target::Board(b) => &b.family,
                _ => continue,
            };
            if !families.contains(f) {
                families.push(f.clone());
            }
        }
        self.tracker = Some(Tracker::start(TrackerConfig {
            families,
            marker_size: self.o.marker_size,
            targets: self.entries.iter().map(|e| e.target.clone()).collect(),
            intrinsics: k.clone(),
            smoothing: true,
        })?);
        for e in &mut self.entries {
            e.held = None;
        }
        self.pose = None;
        self.intrinsics = Some(k.clone());
        Ok(k)
    }
}
