//! `npr-ar live`: camera (or demo, or file) -> pre-filters -> tracking (its
//! own thread, on the unfiltered frame) -> object at the marker -> post-
//! filters -> window, with the thesis' keyboard controls.
//!
//! Threads: capture (fills a drop-oldest ring), tracking (newest frame
//! only, never waited for), and the render thread running winit's event
//! loop; Vulkan is used from the render thread only.
#![forbid(unsafe_code)]

pub mod look;
pub mod overlay;
pub mod timing;
pub mod tracker;

use crate::capture::source::{CaptureStatus, CaptureThread, LiveSource};
use crate::filters::{FilterChain, PathChoice};
use crate::frame::Frame;
use crate::gpu::{Context, ContextOptions, PresentMode, PresentOutcome, Presenter};
use crate::io::OutputFile;
use crate::scene::renderer::{DrawParams, ObjectRenderer};
use crate::tracking::intrinsics::Intrinsics;
use crate::tracking::pose::{self, MarkerPose};
use anyhow::{bail, Context as _, Result};
use glam::{Mat4, Vec3};
use look::{Edit, Look};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};
use timing::{percentiles, Timing};
use tracker::{Tracked, Tracker, TrackerConfig};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::window::{Window, WindowId};

/// Options of `npr-ar live`.
#[derive(Clone, Debug)]
pub struct LiveOptions {
    /// auto | demo | camera | an image, sequence or Y4M file.
    pub source: String,
    pub camera: Option<String>,
    pub camera_size: (u32, u32),
    pub camera_fps: u32,
    pub style: String,
    pub model: String,
    /// Largest side of the object, in marker sides.
    pub model_size: f32,
    pub intrinsics: Option<String>,
    pub families: Vec<String>,
    pub marker_id: Option<u32>,
    /// Side of the marker's black square, metres.
    pub marker_size: f64,
    /// Frames the object stays after the marker is lost.
    pub hold_frames: u32,
    pub present_mode: PresentMode,
    pub frames: Option<u64>,
    pub screenshot_at: Option<(u64, String)>,
    pub screenshots: String,
    pub trace: Option<String>,
    pub summary_json: Option<String>,
    pub info: bool,
    /// Test aid: resize (and fake-minimize) the window every few frames.
    pub resize_storm: bool,
    /// Test aid: the source vanishes after this many frames for 1.5 s.
    pub unplug_after: Option<u64>,
    pub path: PathChoice,
    pub force: bool,
}

/// Keyboard and mouse actions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    Edit(Edit),
    ToggleMarker,
    NextObject,
    ToggleInfo,
    ToggleHelp,
    Screenshot,
    /// Light azimuth / elevation change, degrees.
    Light(f32, f32),
    Quit,
}

/// The thesis' key map (German layout: y where US keyboards have z, so
/// both work), plus help, screenshot, style and quit keys.
pub fn action_for(key: &Key) -> Option<Action> {
    use Edit::*;
    Some(match key {
        Key::Character(c) => match c.as_str() {
            "a" => Action::Edit(PreMean(true)),
            "y" | "z" => Action::Edit(PreMean(false)),
            "s" => Action::Edit(PostMean(true)),
            "x" => Action::Edit(PostMean(false)),
            "d" => Action::Edit(Snn(true)),
            "c" => Action::Edit(Snn(false)),
            "f" => Action::Edit(Silhouette(true)),
            "v" => Action::Edit(Silhouette(false)),
            "g" => Action::Edit(Thicken(true)),
            "b" => Action::Edit(Thicken(false)),
            "m" => Action::ToggleMarker,
            "h" => Action::Edit(NextShading),
            "j" => Action::Edit(NextEdgeMode),
            "k" => Action::Edit(NextColouring),
            "l" => Action::NextObject,
            "o" => Action::Edit(NextToonColours),
            "i" => Action::ToggleInfo,
            "?" => Action::ToggleHelp,
            "q" => Action::Quit,
            _ => return None,
        },
        Key::Named(n) => match n {
            NamedKey::F1 => Action::ToggleHelp,
            NamedKey::Tab => Action::Edit(NextStyle),
            NamedKey::F12 | NamedKey::PrintScreen => Action::Screenshot,
            NamedKey::ArrowLeft => Action::Light(-10.0, 0.0),
            NamedKey::ArrowRight => Action::Light(10.0, 0.0),
            NamedKey::ArrowUp => Action::Light(0.0, 10.0),
            NamedKey::ArrowDown => Action::Light(0.0, -10.0),
            NamedKey::Escape => Action::Quit,
            _ => return None,
        },
        _ => return None,
    })
}

pub const HELP: &[&str] = &[
    "npr-ar live - keys (F1 or ? closes)",
    "a / y,z  pre mean +1 / reset     s / x  post mean +1 / reset",
    "d / c    SNN +1 / reset          g / b  edge thickening +1 / reset",
    "f / v    silhouette thicker / reset",
    "j  next edge mode (off, image, white, paper)",
    "k  next video colouring (toon, gooch, off)",
    "h  next object shader   l  next object   o  next toon colours",
    "m  marker detection on/off   Tab  next built-in style",
    "i  frame-rate and GPU-time overlay",
    "arrows  rotate the light   mouse drag  rotate the object",
    "F12 / Print  screenshot   Esc / q  quit",
];

/// Where a source name points.
fn open_source(o: &LiveOptions) -> Result<(Box<dyn LiveSource>, Option<Intrinsics>)> {
    use crate::capture::{demo::DemoCamera, file::FileLoop, v4l2};
    let (w, h) = o.camera_size;
    let demo = || -> Result<(Box<dyn LiveSource>, Option<Intrinsics>)> {
        let cam = DemoCamera::new(w, h, o.camera_fps as f64, true)?;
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

/// The object renderer and the model it holds.
struct Object {
    name: String,
    renderer: ObjectRenderer,
}

/// GPU time per label over the run (for the share of each pass).
#[derive(Default)]
struct PassTotals {
    ms: BTreeMap<String, (f64, u32)>,
    order: Vec<String>,
}

impl PassTotals {
    fn add(&mut self, label: &str, ms: f64) {
        if !self.ms.contains_key(label) {
            self.order.push(label.to_string());
        }
        let e = self.ms.entry(label.to_string()).or_default();
        e.0 += ms;
        e.1 += 1;
    }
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
    look: Look,
    style_silhouette: f32,
    pre: Option<FilterChain>,
    post: Option<FilterChain>,
    objects: Vec<Object>,
    object_names: Vec<String>,
    object_index: usize,
    marker_on: bool,
    /// The newest tracking result with a pose, while it is held.
    pose: Option<Tracked>,
    last_tracked_seq: u64,
    misses: u32,
    light: (f32, f32),
    /// Object rotation about the marker normal (mouse drag), degrees.
    spin: f32,
    drag: Option<(f64, f64)>,
    cursor: (f64, f64),
    show_help: bool,
    show_info: bool,
    frames: u64,
    last_picture: Option<Frame>,
    /// Frames to reuse as stage outputs.
    spare: Vec<Frame>,
    last_status: CaptureStatus,
    last_lost_present: Instant,
    timing: Timing,
    totals: PassTotals,
    last_gpu: Vec<(String, f64)>,
    last_tracking_ms: f64,
    screenshot: Option<ScreenshotInfo>,
    outputs: Outputs,
    shots: u32,
    window_size: (u32, u32),
    storm_ticks: u64,
    error: Option<anyhow::Error>,
    started: Instant,
}

/// The files a run writes, created at the start and committed when written.
struct Outputs {
    trace: Option<OutputFile>,
    summary: Option<OutputFile>,
    screenshot: Option<OutputFile>,
}

/// Runs `live`; returns the exit summary.
pub fn run(gpu: &ContextOptions, o: &LiveOptions) -> Result<String> {
    if let (Some((n, _)), Some(frames)) = (&o.screenshot_at, o.frames) {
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
        screenshot: reserve(o.screenshot_at.as_ref().map(|s| &s.1))?,
    };
    if !(1..=240).contains(&o.camera_fps) {
        bail!("--camera-fps must be 1..240, got {}", o.camera_fps);
    }
    if !(o.model_size > 0.0 && o.model_size <= 100.0) {
        bail!("--model-size must be in (0, 100] marker sides");
    }
    // Bad tracking settings fail now, not at the first frame.
    let families: Vec<&str> = o.families.iter().map(|s| s.as_str()).collect();
    crate::tracking::apriltag::AprilTagDetector::new(&families)?;
    if let Some(p) = &o.intrinsics {
        let (w, h) = o.camera_size;
        Intrinsics::load(std::path::Path::new(p), w, h)?;
    }
    let style = crate::style::Style::load(&o.style)?;
    // Fail on a bad model before any window opens.
    let first = crate::scene::models::load(&o.model, 1.0)?;
    for w in &first.warnings {
        eprintln!("npr-ar: warning: {}: {w}", o.model);
    }
    let event_loop = EventLoop::new().map_err(|e| {
        anyhow::anyhow!(
            "cannot open a window: no display ({e}). `npr-ar live` needs X11 or Wayland \
             (DISPLAY / WAYLAND_DISPLAY); for headless use run `npr-ar stylize` or `npr-ar render`"
        )
    })?;
    let display = event_loop
        .display_handle()
        .context("display handle")?
        .as_raw();
    let ctx = Context::new(&ContextOptions {
        presentation: Some(display),
        ..gpu.clone()
    })
    .context("starting Vulkan")?;
    // Pipelines first (seconds on lavapipe), so the camera does not start
    // into a backlog.
    let mut gpu_parts: (Option<FilterChain>, Option<FilterChain>, Vec<Object>) =
        (None, None, Vec::new());
    // The source is made first (the demo starts drawing its table in the
    // background) but opened after the pipelines.
    let made = open_source(o);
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
        gpu_parts.2.push(Object {
            name: o.model.clone(),
            renderer: ObjectRenderer::new(&ctx, &first.mesh)?,
        });
        Ok(())
    })();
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
    let (pre, post, objects) = gpu_parts;
    let (source, source_intrinsics) = match opened {
        Ok(s) => s,
        Err(e) => {
            for c in [pre, post].into_iter().flatten() {
                c.destroy(&ctx);
            }
            for ob in objects {
                ob.renderer.destroy(&ctx);
            }
            crate::app::finish_context(ctx)?;
            return Err(e);
        }
    };
    let retry = Duration::from_millis(if o.unplug_after.is_some() { 250 } else { 1000 });
    let capture = CaptureThread::start_opened(source, 3, retry);
    let mut names = vec![o.model.clone()];
    names.extend(
        crate::scene::models::NAMES
            .iter()
            .map(|s| s.to_string())
            .filter(|n| *n != o.model),
    );
    let style_silhouette = style.object.silhouette;
    let mut app = App {
        o,
        ctx,
        window: None,
        presenter: None,
        capture,
        source_intrinsics,
        intrinsics: None,
        tracker: None,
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
        object_index: 0,
        marker_on: true,
        pose: None,
        last_tracked_seq: 0,
        misses: 0,
        light: (-35.0, 35.0),
        spin: 0.0,
        drag: None,
        cursor: (0.0, 0.0),
        show_help: false,
        show_info: o.info,
        frames: 0,
        last_picture: None,
        spare: Vec::new(),
        last_status: CaptureStatus::Starting,
        last_lost_present: Instant::now(),
        timing: Timing::new(o.trace.is_some()),
        totals: PassTotals::default(),
        last_gpu: Vec::new(),
        last_tracking_ms: 0.0,
        screenshot: None,
        outputs,
        shots: 0,
        window_size: o.camera_size,
        storm_ticks: 0,
        error: None,
        started: Instant::now(),
    };
    let ran = event_loop.run_app(&mut app);
    app.finish(ran.err().map(|e| anyhow::anyhow!("window system: {e}")))
}

impl App<'_> {
    fn fail(&mut self, el: &ActiveEventLoop, e: anyhow::Error) {
        if self.error.is_none() {
            self.error = Some(e);
        }
        el.exit();
    }

    /// Tears everything down (GPU objects before the window), writes the
    /// trace and summary, and checks validation and leaks.
    fn finish(mut self, loop_error: Option<anyhow::Error>) -> Result<String> {
        let _ = self.ctx.wait_idle();
        let rebuilds = self.presenter.as_ref().map_or(0, |p| p.rebuilds());
        if let Some(p) = self.presenter.take() {
            self.ctx.destroy_presenter(p);
        }
        if let Some(c) = self.pre.take() {
            c.destroy(&self.ctx);
        }
        if let Some(c) = self.post.take() {
            c.destroy(&self.ctx);
        }
        for ob in self.objects.drain(..) {
            ob.renderer.destroy(&self.ctx);
        }
        self.window.take();
        self.tracker.take();
        let ring = self.capture.ring.stats();
        let elapsed = self.started.elapsed().as_secs_f64();
        let App {
            ctx,
            timing,
            totals,
            frames,
            screenshot,
            outputs,
            error,
            o,
            intrinsics,
            ..
        } = self;
        let finished = crate::app::finish_context(ctx);
        if let Some(e) = error.or(loop_error) {
            return Err(e);
        }
        finished?;
        let [f50, f95, f99] = percentiles(&timing.frame_ms);
        let [l50, l95, l99] = percentiles(&timing.latency_ms);
        let gpu_total: f64 = totals
            .order
            .iter()
            .map(|k| totals.ms[k].0 / totals.ms[k].1.max(1) as f64)
            .sum();
        let mut shares = Vec::new();
        for k in &totals.order {
            let (sum, n) = totals.ms[k];
            let mean = sum / n.max(1) as f64;
            shares.push(serde_json::json!({
                "pass": k, "gpu_ms": mean,
                "share": if gpu_total > 0.0 { mean / gpu_total } else { 0.0 },
            }));
        }
        let mut text = format!(
            "{frames} frames in {elapsed:.1} s; frame time p50/p95/p99 {f50:.1}/{f95:.1}/{f99:.1} ms ({:.1} fps); \
             capture-to-present p50/p95/p99 {l50:.1}/{l95:.1}/{l99:.1} ms; dropped {} of {} captured frames",
            1e3 / f50,
            ring.dropped,
            ring.pushed
        );
        text.push_str(&format!("\nGPU per frame {gpu_total:.2} ms:"));
        for s in &shares {
            text.push_str(&format!(
                " {} {:.2} ms ({:.0}%);",
                s["pass"].as_str().unwrap_or(""),
                s["gpu_ms"].as_f64().unwrap_or(0.0),
                100.0 * s["share"].as_f64().unwrap_or(0.0)
            ));
        }
        if let (Some((n, path)), Some(_)) = (&o.screenshot_at, &outputs.screenshot) {
            text.push_str(&format!(
                "\n--screenshot-at {n} was not reached ({frames} frames); {path} was not written"
            ));
        }
        if let Some(out) = outputs.trace {
            let path = out.path().display().to_string();
            out.write_whole(timing.chrome_trace().as_bytes())?;
            text.push_str(&format!("\ntrace written to {path}"));
        }
        if let Some(out) = outputs.summary {
            let shot = screenshot.as_ref().map(|s| {
                let t = s.tracked.as_ref();
                let corners = t.and_then(|t| t.pose).and_then(|p| {
                    intrinsics.as_ref().map(|k| {
                        pose::marker_corners(o.marker_size)
                            .map(|c| k.project(p.rotation * c + p.translation))
                    })
                });
                serde_json::json!({
                    "path": s.path, "frame": s.frame, "sequence": s.sequence,
                    "tracked_sequence": t.map(|t| t.sequence),
                    "marker_id": t.and_then(|t| t.id),
                    "detected_corners": t.and_then(|t| t.corners),
                    "pose_corners": corners,
                })
            });
            let v = serde_json::json!({
                "frames": frames, "seconds": elapsed,
                "frame_ms": {"p50": f50, "p95": f95, "p99": f99,
                             "max": timing.frame_ms.iter().copied().fold(0.0, f64::max)},
                "latency_ms": {"p50": l50, "p95": l95, "p99": l99},
                "captured": ring.pushed, "dropped": ring.dropped,
                "gpu_ms_per_frame": gpu_total, "passes": shares,
                "swapchain_builds": rebuilds,
                "screenshot": shot,
            });
            out.write_whole(serde_json::to_string_pretty(&v)?.as_bytes())?;
        }
        Ok(text)
    }

    fn ensure_chains(&mut self) -> Result<()> {
        if !self.look.chains_changed {
            return Ok(());
        }
        self.ctx.wait_idle()?;
        let s = &self.look.style;
        for (slot, steps) in [(&mut self.pre, &s.pre), (&mut self.post, &s.post)] {
            *slot = match slot.take() {
                // Same kind of chain: keep its compiled pipelines.
                Some(c) if c.precision() == s.precision => Some(c.rebuild(&self.ctx, steps)?),
                old => {
                    if let Some(c) = old {
                        c.destroy(&self.ctx);
                    }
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

    /// The renderer, holding the current model (switching swaps the mesh).
    fn object(&mut self) -> Result<usize> {
        let name = self.object_names[self.object_index].clone();
        if self.objects[0].name != name {
            let loaded = crate::scene::models::load(&name, 1.0)?;
            self.objects[0]
                .renderer
                .replace_mesh(&self.ctx, &loaded.mesh)?;
            self.objects[0].name = name;
        }
        Ok(0)
    }

    fn on_resize(&mut self, w: u32, h: u32) {
        self.window_size = (w, h);
        if let Some(p) = &mut self.presenter {
            p.resize(w, h);
        }
    }

    fn act(&mut self, el: &ActiveEventLoop, a: Action) {
        match a {
            Action::Edit(e) => self.look.apply(e, self.style_silhouette),
            Action::ToggleMarker => {
                self.marker_on = !self.marker_on;
                if !self.marker_on {
                    self.pose = None;
                }
            }
            Action::NextObject => {
                self.object_index = (self.object_index + 1) % self.object_names.len()
            }
            Action::ToggleInfo => self.show_info = !self.show_info,
            Action::ToggleHelp => self.show_help = !self.show_help,
            Action::Screenshot => match self.save_screenshot() {
                Ok(p) => eprintln!("npr-ar: screenshot {p}"),
                Err(e) => eprintln!("npr-ar: screenshot failed: {e:#}"),
            },
            Action::Light(da, de) => {
                self.light.0 += da;
                self.light.1 = (self.light.1 + de).clamp(-85.0, 85.0);
            }
            Action::Quit => el.exit(),
        }
        if let Some(w) = &self.window {
            w.set_title(&format!("npr-ar - {}", self.look.style.name));
        }
    }

    /// Next free `screenshots/npr-ar-NNNN.png`; never overwrites.
    fn save_screenshot(&mut self) -> Result<String> {
        let Some(pic) = &self.last_picture else {
            bail!("no frame yet");
        };
        std::fs::create_dir_all(&self.o.screenshots)
            .with_context(|| format!("creating {}", self.o.screenshots))?;
        loop {
            self.shots += 1;
            let path = format!("{}/npr-ar-{:04}.png", self.o.screenshots, self.shots);
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(file) => {
                    encode_png(pic, file).with_context(|| format!("writing {path}"))?;
                    return Ok(path);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(e).with_context(|| format!("creating {path}")),
            }
        }
    }

    fn params(&self, pose: &MarkerPose, k: &Intrinsics) -> DrawParams {
        let s = &self.look.style;
        let scale = (self.o.marker_size as f32) * self.o.model_size;
        // Turned about the marker's normal: the object stays on the table.
        let model =
            Mat4::from_rotation_z(self.spin.to_radians()) * Mat4::from_scale(Vec3::splat(scale));
        let view = pose::view_matrix(pose).as_mat4() * model;
        DrawParams {
            shading: s.object.shading,
            silhouette: s.object.silhouette,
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
        self.tracker = Some(Tracker::start(TrackerConfig {
            families: self.o.families.clone(),
            marker_id: self.o.marker_id,
            marker_size: self.o.marker_size,
            intrinsics: k.clone(),
            smoothing: true,
        })?);
        self.pose = None;
        self.intrinsics = Some(k.clone());
        Ok(k)
    }

    /// One camera frame through the whole loop.
    fn process(&mut self, cf: crate::capture::source::CapturedFrame) -> Result<()> {
        let t_frame = Instant::now();
        self.timing
            .span_between("captured", "capture", cf.captured, cf.captured);
        let (w, h) = (cf.frame.width, cf.frame.height);
        let k = self.intrinsics_for(w, h)?;
        let frame = Arc::new(cf.frame);
        if self.marker_on {
            if let Some(t) = &self.tracker {
                t.submit(frame.clone(), cf.sequence, cf.captured);
            }
        }
        self.ensure_chains()?;
        let minimized = self.window_size.0 == 0 || self.window_size.1 == 0;
        if minimized {
            // Nothing to show: skip the GPU work, keep the loop going
            // (the frame still counts for --frames).
            self.frames += 1;
            return Ok(());
        }
        self.last_gpu.clear();
        let t = Instant::now();
        // Frames are recycled through `spare`: no 1.2 MB allocation per stage.
        let mut picture = self.spare.pop().unwrap_or_else(|| Frame::new(1, 1));
        match &mut self.pre {
            Some(chain) if !chain.passes().is_empty() => {
                chain.run(&self.ctx, &frame, &mut picture)?;
            }
            _ => {
                // Vec::clone_from reuses the allocation.
                (picture.width, picture.height) = (frame.width, frame.height);
                picture.rgba.clone_from(&frame.rgba);
            }
        }
        self.timing.span("pre filters", "render", t);
        self.record_chain_gpu(true, Instant::now())?;
        // The newest pose the tracker has (this frame's or an earlier one).
        let tracked = if self.marker_on {
            self.tracker.as_ref().and_then(|t| t.latest())
        } else {
            None
        };
        if let Some(tr) = &tracked {
            if tr.sequence != self.last_tracked_seq {
                self.last_tracked_seq = tr.sequence;
                self.last_tracking_ms = (tr.finished - tr.started).as_secs_f64() * 1e3;
                self.timing
                    .span_between("detect + pose", "tracking", tr.started, tr.finished);
                match tr.pose {
                    Some(_) => {
                        self.pose = Some(tr.clone());
                        self.misses = 0;
                    }
                    None => {
                        self.misses += 1;
                        if self.misses > self.o.hold_frames {
                            self.pose = None;
                        }
                    }
                }
            }
        }
        if let Some(pose) = self.pose.as_ref().and_then(|t| t.pose) {
            let i = self.object()?;
            let params = self.params(&pose, &k);
            let t = Instant::now();
            let drawn = self.objects[i]
                .renderer
                .render(&self.ctx, &picture, &params)?;
            self.spare.push(std::mem::replace(&mut picture, drawn));
            self.timing.span("objects", "render", t);
            if let Some(ms) = self.objects[i].renderer.last_object_ms(&self.ctx)? {
                self.last_gpu.push(("objects".into(), ms));
                self.timing
                    .gpu_spans(&[("objects".into(), ms)], Instant::now());
            }
        }
        if let Some(chain) = self.post.as_mut().filter(|c| !c.passes().is_empty()) {
            let t = Instant::now();
            let mut out = self.spare.pop().unwrap_or_else(|| Frame::new(1, 1));
            chain.run(&self.ctx, &picture, &mut out)?;
            self.spare.push(std::mem::replace(&mut picture, out));
            self.timing.span("post filters", "render", t);
        }
        self.record_chain_gpu(false, Instant::now())?;
        for (label, ms) in &self.last_gpu {
            self.totals.add(label, *ms);
        }
        self.frames += 1;
        if let Some(old) = self.last_picture.replace(picture) {
            self.spare.push(old);
        }
        self.spare.truncate(3);
        if let Some((n, path)) = &self.o.screenshot_at {
            if let Some(out) = self.outputs.screenshot.take_if(|_| *n == self.frames) {
                let pic = self.last_picture.as_ref().unwrap();
                let mut bytes = Vec::new();
                encode_png(pic, &mut bytes)?;
                out.write_whole(&bytes)?;
                self.screenshot = Some(ScreenshotInfo {
                    frame: self.frames,
                    sequence: cf.sequence,
                    tracked: self.pose.clone(),
                    path: path.clone(),
                });
            }
        }
        self.show(Some(cf.captured))?;
        self.timing.span("frame", "render", t_frame);
        Ok(())
    }

    fn record_chain_gpu(&mut self, pre: bool, done: Instant) -> Result<()> {
        let (chain, stage) = if pre {
            (self.pre.as_ref(), "pre")
        } else {
            (self.post.as_ref(), "post")
        };
        let Some(chain) = chain.filter(|c| !c.passes().is_empty()) else {
            return Ok(());
        };
        let spans = chain_spans(&self.ctx, chain, stage)?;
        self.timing.gpu_spans(&spans, done);
        self.last_gpu.extend(spans);
        Ok(())
    }

    /// Overlays, then the window; `captured` is `None` when an old picture
    /// is shown again (camera lost), which does not count as a frame.
    fn show(&mut self, captured: Option<Instant>) -> Result<()> {
        let Some(pic) = &self.last_picture else {
            return Ok(());
        };
        let mut lines_top: Vec<String> = Vec::new();
        if self.show_help {
            lines_top.extend(HELP.iter().map(|s| s.to_string()));
        } else if self.show_info {
            lines_top = self.info_lines();
        }
        let status = match &self.last_status {
            CaptureStatus::Lost(m) => Some(format!("{m} - reconnecting...")),
            _ => None,
        };
        let mut shown;
        let pic = if lines_top.is_empty() && status.is_none() {
            pic
        } else {
            shown = pic.clone();
            overlay::draw_box(&mut shown, &lines_top, false);
            if let Some(s) = status {
                overlay::draw_box(&mut shown, &[s], true);
            }
            &shown
        };
        let t = Instant::now();
        let Some(p) = &mut self.presenter else {
            return Ok(());
        };
        let outcome = self.ctx.present(p, &pic.rgba, pic.width, pic.height)?;
        self.timing.span("present", "render", t);
        if let (PresentOutcome::Presented, Some(c)) = (outcome, captured) {
            self.timing.presented(c);
        }
        Ok(())
    }

    fn info_lines(&self) -> Vec<String> {
        let recent = &self.timing.frame_ms[self.timing.frame_ms.len().saturating_sub(30)..];
        let [p50, _, p99] = percentiles(recent);
        let lat = self.timing.latency_ms.last().copied().unwrap_or(f64::NAN);
        let ring = self.capture.ring.stats();
        let mut v = vec![
            format!(
                "{:.1} fps  frame p50 {p50:.1} ms p99 {p99:.1} ms  latency {lat:.1} ms  dropped {}",
                1e3 / p50,
                ring.dropped
            ),
            self.look.describe(),
        ];
        let gpu: f64 = self.last_gpu.iter().map(|g| g.1).sum();
        v.push(format!("GPU {gpu:.2} ms per frame:"));
        for (label, ms) in &self.last_gpu {
            v.push(format!("  {label:<22} {ms:6.2} ms"));
        }
        let marker = match (&self.pose, self.marker_on) {
            (_, false) => "marker detection off".to_string(),
            (Some(t), _) => format!(
                "marker {} at {:.2} m, tracking {:.1} ms",
                t.id.unwrap_or(0),
                t.pose.map_or(0.0, |p| p.translation.length()),
                self.last_tracking_ms
            ),
            (None, _) => format!("no marker, tracking {:.1} ms", self.last_tracking_ms),
        };
        v.push(format!(
            "{}  object {}  {}",
            marker,
            self.object_names[self.object_index],
            self.presenter
                .as_ref()
                .map(|p| p.mode_name())
                .unwrap_or_default()
        ));
        v
    }

    fn tick(&mut self, el: &ActiveEventLoop) -> Result<()> {
        let status = self.capture.status();
        if status != self.last_status {
            match &status {
                CaptureStatus::Lost(m) => eprintln!("npr-ar: {m}; reconnecting"),
                CaptureStatus::Running if matches!(self.last_status, CaptureStatus::Lost(_)) => {
                    eprintln!("npr-ar: the source is back")
                }
                _ => {}
            }
            self.last_status = status.clone();
        }
        if self.o.resize_storm {
            self.storm();
        }
        match self.capture.ring.wait_newest(Duration::from_millis(5)) {
            Some(cf) => self.process(cf)?,
            None => {
                // Camera gone: keep the window alive with the last picture
                // and the message, a few times a second.
                if matches!(status, CaptureStatus::Lost(_))
                    && self.last_lost_present.elapsed() > Duration::from_millis(200)
                {
                    self.last_lost_present = Instant::now();
                    if self.last_picture.is_none() {
                        let (w, h) = self.o.camera_size;
                        self.last_picture = Some(Frame::new(w, h));
                    }
                    self.show(None)?;
                }
            }
        }
        if self.o.frames.is_some_and(|n| self.frames >= n) {
            el.exit();
        }
        Ok(())
    }

    /// Test aid: a new window size every other frame, a fake minimize
    /// (0 x 0, as Windows and some Wayland compositors report it) now and then.
    fn storm(&mut self) {
        const SIZES: [(u32, u32); 6] = [
            (320, 240),
            (800, 600),
            (1, 1),
            (0, 0),
            (1024, 300),
            (640, 480),
        ];
        self.storm_ticks += 1;
        if self.storm_ticks % 2 == 1 {
            return;
        }
        let (w, h) = SIZES[(self.storm_ticks / 2) as usize % SIZES.len()];
        if w == 0 {
            self.on_resize(0, 0);
        } else if let Some(win) = &self.window {
            if let Some(s) = win.request_inner_size(winit::dpi::PhysicalSize::new(w, h)) {
                self.on_resize(s.width, s.height);
            } else if self.window_size.0 == 0 {
                // No Resized event will undo the fake minimize.
                let s = win.inner_size();
                self.on_resize(s.width, s.height);
            }
        }
    }
}

impl ApplicationHandler for App<'_> {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.window.is_some() {
            return;
        }
        el.set_control_flow(ControlFlow::Poll);
        let (w, h) = self.o.camera_size;
        let attrs = Window::default_attributes()
            .with_title(format!("npr-ar - {}", self.look.style.name))
            .with_inner_size(winit::dpi::PhysicalSize::new(w, h));
        let made = (|| -> Result<(Window, Presenter)> {
            let window = el.create_window(attrs).context("creating the window")?;
            let size = window.inner_size();
            let presenter = self.ctx.create_presenter(
                window.display_handle()?.as_raw(),
                window.window_handle()?.as_raw(),
                (size.width, size.height),
                self.o.present_mode,
            )?;
            Ok((window, presenter))
        })();
        match made {
            Ok((w, p)) => {
                let s = w.inner_size();
                self.window_size = (s.width, s.height);
                self.window = Some(w);
                self.presenter = Some(p);
            }
            Err(e) => self.fail(el, e),
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(s) => self.on_resize(s.width, s.height),
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                if let Some(a) = action_for(&event.logical_key) {
                    self.act(el, a);
                }
            }
            WindowEvent::MouseInput {
                state,
                button: MouseButton::Left,
                ..
            } => {
                self.drag = (state == ElementState::Pressed).then_some(self.cursor);
            }
            WindowEvent::CursorMoved { position, .. } => {
                self.cursor = (position.x, position.y);
                if let Some((x0, _)) = self.drag {
                    self.spin += (position.x - x0) as f32 * 0.5;
                    self.drag = Some((position.x, position.y));
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, el: &ActiveEventLoop) {
        if self.error.is_some() || self.presenter.is_none() {
            return;
        }
        if let Err(e) = self.tick(el) {
            self.fail(el, e);
        }
    }
}

/// GPU times of a chain's last frame; the passes of one step summed under
/// "stage: filter xN".
fn chain_spans(ctx: &Context, chain: &FilterChain, stage: &str) -> Result<Vec<(String, f64)>> {
    let Some(t) = chain.last_timing(ctx)? else {
        return Ok(Vec::new());
    };
    let mut spans: Vec<(String, f64)> = vec![(format!("{stage} upload"), t.upload_ms)];
    let passes = chain.passes();
    let mut i = 0;
    while i < passes.len() {
        let filter = passes[i].step.filter;
        let (mut ms, mut n) = (0.0, 0);
        while i < passes.len()
            && std::ptr::eq(passes[i].step.filter, filter)
            && passes[i].iteration == n
        {
            ms += t.pass_ms[i];
            n += 1;
            i += 1;
        }
        let label = if n > 1 {
            format!("{stage}: {} x{n}", filter.name)
        } else {
            format!("{stage}: {}", filter.name)
        };
        spans.push((label, ms));
    }
    spans.push((format!("{stage} readback"), t.readback_ms));
    Ok(spans)
}

fn encode_png(f: &Frame, w: impl std::io::Write) -> Result<()> {
    use image::ImageEncoder;
    image::codecs::png::PngEncoder::new(w).write_image(
        &f.rgba,
        f.width,
        f.height,
        image::ExtendedColorType::Rgba8,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_key_map() {
        let ch = |c: &str| action_for(&Key::Character(c.into()));
        assert_eq!(ch("a"), Some(Action::Edit(Edit::PreMean(true))));
        // German y and US z reset the pre mean.
        assert_eq!(ch("y"), Some(Action::Edit(Edit::PreMean(false))));
        assert_eq!(ch("z"), ch("y"));
        for (k, e) in [
            ("s", Edit::PostMean(true)),
            ("x", Edit::PostMean(false)),
            ("d", Edit::Snn(true)),
            ("c", Edit::Snn(false)),
            ("f", Edit::Silhouette(true)),
            ("v", Edit::Silhouette(false)),
            ("g", Edit::Thicken(true)),
            ("b", Edit::Thicken(false)),
            ("h", Edit::NextShading),
            ("j", Edit::NextEdgeMode),
            ("k", Edit::NextColouring),
            ("o", Edit::NextToonColours),
        ] {
            assert_eq!(ch(k), Some(Action::Edit(e)), "{k}");
        }
        assert_eq!(ch("m"), Some(Action::ToggleMarker));
        assert_eq!(ch("l"), Some(Action::NextObject));
        assert_eq!(ch("i"), Some(Action::ToggleInfo));
        assert_eq!(ch("?"), Some(Action::ToggleHelp));
        let named = |n| action_for(&Key::Named(n));
        assert_eq!(named(NamedKey::F1), Some(Action::ToggleHelp));
        assert_eq!(named(NamedKey::PrintScreen), Some(Action::Screenshot));
        assert_eq!(named(NamedKey::Tab), Some(Action::Edit(Edit::NextStyle)));
        assert!(matches!(
            named(NamedKey::ArrowLeft),
            Some(Action::Light(..))
        ));
        assert_eq!(ch("w"), None);
        // Every key is in the help text.
        let help = HELP.join("\n");
        for k in [
            "a / y,z", "s / x", "d / c", "f / v", "g / b", "j ", "k ", "h ", "l ", "o ", "m ",
            "i ", "F1", "F12",
        ] {
            assert!(help.contains(k), "{k} missing from the help");
        }
    }
}
