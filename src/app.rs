//! Wires inputs, styles, the GPU filter chain and outputs for the CLI modes.
#![forbid(unsafe_code)]

use crate::filters::{FilterChain, PathChoice};
use crate::frame::Frame;
use crate::gpu::{Context, ContextOptions};
use crate::io;
use crate::limits;
use crate::style::{Precision, Style};
use anyhow::{bail, Context as _, Result};
use std::io::IsTerminal;

/// Options of `npr-ar stylize` (the command line parses straight into them).
#[derive(Clone, Debug, clap::Args)]
pub struct StylizeOptions {
    /// demo | demo:still (camera held still: only sensor noise changes) | IMAGE.png/.jpg | DIR | PATTERN (frames/%04d.png) | VIDEO.y4m | - (Y4M on stdin)
    pub input: String,
    /// OUT.png | DIR | PATTERN (out/%04d.png) | OUT.y4m | - (Y4M on stdout)
    #[arg(short, long)]
    pub output: String,
    /// Built-in style name (see `npr-ar styles`) or a style file.
    #[arg(long, default_value = crate::style::DEFAULT_STYLE)]
    pub style: String,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
    /// Execution path of the filters.
    #[arg(long, value_enum, default_value = "auto")]
    pub path: PathChoice,
    /// Override the style's intermediate precision.
    #[arg(long, value_enum)]
    pub precision: Option<Precision>,
    /// No progress bar or summary line.
    #[arg(short, long)]
    pub quiet: bool,
    /// A numbered input sequence may skip frames (else a gap is an error).
    #[arg(long)]
    pub allow_gaps: bool,
    /// Frames on the GPU while the next is decoded and the last encoded (1..=3).
    #[arg(long, default_value_t = 2)]
    pub frames_in_flight: usize,
}

/// Outcome of a run with the GPU: where output went, frames, validation.
pub struct RunSummary {
    pub destination: String,
    pub frames: usize,
}

/// Finishes a context: fails on any validation message or leaked allocation.
pub fn stylize(gpu: &ContextOptions, o: &StylizeOptions) -> Result<RunSummary> {
    // Everything that can fail on the user's input is checked before the GPU starts.
    if !(1..=3).contains(&o.frames_in_flight) {
        bail!(
            "--frames-in-flight must be 1, 2 or 3, got {}",
            o.frames_in_flight
        );
    }
    let mut style = Style::load(&o.style)?;
    if let Some(p) = o.precision {
        style.precision = p;
    }
    let mut source = io::open_input(&o.input, o.allow_gaps)?;
    let mut sink = io::open_output(&o.output, source.as_ref(), o.force)?;
    let ctx = Context::new(gpu).context("starting Vulkan")?;
    let result = run_chain(&ctx, &style, o, source.as_mut(), sink.as_mut());
    let finished = ctx.finish_checked();
    let frames = result?;
    finished?;
    let destination = sink.finish()?;
    Ok(RunSummary {
        destination,
        frames,
    })
}

fn run_chain(
    ctx: &Context,
    style: &Style,
    o: &StylizeOptions,
    source: &mut dyn io::FrameSource,
    sink: &mut dyn io::FrameSink,
) -> Result<usize> {
    let mut chain = FilterChain::from_steps(ctx, &style.all_steps(), style.precision, o.path)?;
    let mut rt = ctx.create_pipelined_round_trip("stylize", o.frames_in_flight)?;
    let bar =
        (!o.quiet && std::io::stderr().is_terminal() && source.len_hint() != Some(1)).then(|| {
            let bar = match source.len_hint() {
                Some(n) => indicatif::ProgressBar::new(n as u64),
                None => indicatif::ProgressBar::new_spinner(),
            };
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{spinner} {pos}/{len} frames {per_sec} [{elapsed}] {wide_bar}",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            bar
        });
    let mut frames = 0;
    // Frame N is decoded while N-1 is on the GPU and N-2 is encoded: the
    // round trip hands back each result once its slot comes round.
    let result = (|| -> Result<()> {
        let mut write = |out: Frame| -> Result<()> {
            sink.write(&out)?;
            frames += 1;
            if let Some(b) = &bar {
                b.inc(1);
            }
            Ok(())
        };
        while let Some(frame) = source.next_frame()? {
            let done = rt.push(ctx, &frame, |fr, picture| {
                chain.record(ctx, fr, picture, "filters")
            })?;
            if let Some(out) = done {
                write(out)?;
            }
        }
        for out in rt.flush(ctx)? {
            write(out)?;
        }
        Ok(())
    })();
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    result.map(|_| frames)
}

/// Options of `npr-ar render` (None = the style's or the built-in default);
/// the command line parses straight into them.
#[derive(Clone, Debug, clap::Args)]
pub struct RenderOptions {
    /// Bundled model (see `npr-ar models`) or a .gltf/.glb file.
    #[arg(long, default_value = "teapot")]
    pub model: String,
    /// Largest side of the model on the marker, in marker sides (the camera
    /// distance scales with it).
    #[arg(long, default_value_t = 1.0)]
    pub model_size: f32,
    #[arg(long, default_value = crate::style::DEFAULT_STYLE)]
    pub style: String,
    /// Override the style's `[object]` shading.
    #[arg(long, value_enum)]
    pub shading: Option<crate::style::Shading>,
    /// Silhouette width in pixels (0 = none); overrides the style.
    #[arg(long)]
    pub silhouette: Option<f32>,
    /// Draw silhouettes with the offset back-face fallback instead of wide lines.
    #[arg(long = "silhouette-fallback")]
    pub fallback_outline: bool,
    /// Background: an image, `demo` or `white`.
    #[arg(long, default_value = "demo")]
    pub background: String,
    /// Output size WxH (default: the background's; demo/white: 640x480).
    #[arg(long, value_parser = crate::frame::parse_size)]
    pub size: Option<(u32, u32)>,
    /// Camera orbit around the object, degrees.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub yaw: f32,
    #[arg(long, default_value_t = 25.0, allow_negative_numbers = true)]
    pub pitch: f32,
    /// Camera distance in object sizes.
    #[arg(long, default_value_t = 2.6)]
    pub distance: f32,
    /// Light direction in eye space, degrees (0, 0 = from the camera).
    #[arg(long, default_value_t = -35.0, allow_negative_numbers = true)]
    pub light_azimuth: f32,
    #[arg(long, default_value_t = 35.0, allow_negative_numbers = true)]
    pub light_elevation: f32,
    #[arg(short, long)]
    pub output: String,
    #[arg(long)]
    pub force: bool,
    #[arg(long, value_enum, default_value = "auto")]
    pub path: PathChoice,
}

/// Camera and light for a render, from the options (object of size 1 on the marker).
pub fn draw_params(
    style: &Style,
    o: &RenderOptions,
    width: u32,
    height: u32,
    height_of_object: f32,
) -> crate::scene::renderer::DrawParams {
    use crate::scene::camera;
    let target = glam::Vec3::new(0.0, 0.0, height_of_object * 0.5);
    // The far plane moves out with a far camera (100 covers the defaults).
    let eye_distance = o.distance * o.model_size;
    let far = 100f32.max(4.0 * (eye_distance + o.model_size));
    crate::scene::renderer::DrawParams {
        shading: o.shading.unwrap_or(style.object.shading),
        silhouette: o.silhouette.unwrap_or(style.object.silhouette),
        force_fallback: o.fallback_outline,
        view: camera::orbit(o.yaw, o.pitch, o.distance * o.model_size, target),
        proj: camera::perspective(40.0, width as f32 / height as f32, 0.05, far),
        light_eye: camera::light_in_eye_space(o.light_azimuth, o.light_elevation, 10.0),
        color1: style.color1,
        color2: style.color2,
        warm: style.object.warm,
        cool: style.object.cool,
        diffuse_warm: style.object.diffuse_warm,
        diffuse_cool: style.object.diffuse_cool,
    }
}

fn background_frame(spec: &str, size: Option<(u32, u32)>) -> Result<Frame> {
    if spec == "demo" {
        let (w, h) = size.unwrap_or(crate::demo::DEMO_SIZE);
        return Ok(crate::demo::scene(w, h, 0.0, 1));
    }
    if spec == "white" || spec == "none" {
        let (w, h) = size.unwrap_or((640, 480));
        let mut f = Frame::new(w, h);
        f.rgba.fill(255);
        return Ok(f);
    }
    let mut src = io::open_input(spec, false)?;
    let frame = src
        .next_frame()?
        .with_context(|| format!("{spec}: no frame"))?;
    Ok(match size {
        Some((w, h)) => resized(frame, w, h),
        None => frame,
    })
}

/// `frame` at `w`x`h` (a triangle filter), or as it is at that size.
fn resized(frame: Frame, w: u32, h: u32) -> Frame {
    if (w, h) == (frame.width, frame.height) {
        return frame;
    }
    let img =
        image::RgbaImage::from_raw(frame.width, frame.height, frame.rgba).expect("frame size");
    let r = image::imageops::resize(&img, w, h, image::imageops::FilterType::Triangle);
    Frame {
        width: w,
        height: h,
        rgba: r.into_raw(),
    }
}

/// Every number of a render is finite and in a range that draws something.
fn check_render_options(o: &RenderOptions) -> Result<()> {
    let checks = [
        ("--model-size", o.model_size, 0.001, 100.0),
        ("--distance", o.distance, 0.1, 100.0),
        ("--yaw", o.yaw, -360.0, 360.0),
        // The orbit camera's up vector degenerates at the poles.
        ("--pitch", o.pitch, -89.0, 89.0),
        ("--light-azimuth", o.light_azimuth, -360.0, 360.0),
        ("--light-elevation", o.light_elevation, -90.0, 90.0),
    ];
    for (name, v, min, max) in checks {
        limits::check_range(name, v as f64, min, max).map_err(anyhow::Error::msg)?;
    }
    if let Some(w) = o.silhouette {
        limits::check_range("--silhouette", w as f64, 0.0, 64.0).map_err(anyhow::Error::msg)?;
    }
    Ok(())
}

/// `npr-ar render`: the model over a stylized background, then post-filters.
pub fn render(gpu: &ContextOptions, o: &RenderOptions) -> Result<String> {
    check_render_options(o)?;
    let style = Style::load(&o.style)?;
    let loaded = crate::scene::models::load(&o.model, o.model_size)?;
    for w in &loaded.warnings {
        eprintln!("npr-ar: warning: {}: {w}", o.model);
    }
    let background = background_frame(&o.background, o.size)?;
    let one = io::DemoSource::new(1, background.width, background.height);
    let mut sink = io::open_output(&o.output, &one, o.force)?;
    let ctx = Context::new(gpu).context("starting Vulkan")?;
    let result = (|| -> Result<Frame> {
        let mut renderer = crate::scene::renderer::ObjectRenderer::new(&ctx, &loaded.mesh)?;
        let height = loaded.mesh.bounds().max.z;
        render_with(&ctx, &mut renderer, &style, o, &background, height)
    })();
    let finished = ctx.finish_checked();
    let frame = result?;
    finished?;
    sink.write(&frame)?;
    Ok(sink.finish()?)
}

/// One styled composite: `pre` over the background, the object, `post`.
fn render_with(
    ctx: &Context,
    renderer: &mut crate::scene::renderer::ObjectRenderer,
    style: &Style,
    o: &RenderOptions,
    background: &Frame,
    height: f32,
) -> Result<Frame> {
    let pre = run_steps(ctx, &style.pre, style.precision, o.path, background)?;
    let params = draw_params(style, o, background.width, background.height, height);
    let composite = renderer.render(ctx, &pre, &params)?;
    run_steps(ctx, &style.post, style.precision, o.path, &composite)
}

/// `npr-ar styles --sheet`: `styles` on `input` (the demo frame when None)
/// with the teapot, as `render` draws it, in half-size tiles four to a row,
/// each named.
pub fn style_sheet(
    gpu: &ContextOptions,
    output: &str,
    force: bool,
    input: Option<&str>,
    styles: &[Style],
) -> Result<String> {
    let o = RenderOptions {
        model: "teapot".into(),
        model_size: 1.0,
        style: String::new(),
        shading: None,
        silhouette: None,
        fallback_outline: false,
        background: "demo".into(),
        size: None,
        yaw: 30.0,
        pitch: 25.0,
        distance: 2.6,
        light_azimuth: -35.0,
        light_elevation: 35.0,
        output: output.into(),
        force,
        path: PathChoice::Auto,
    };
    let loaded = crate::scene::models::load(&o.model, o.model_size)?;
    let background = match input {
        None => background_frame("demo", None)?,
        Some(spec) => {
            // Any picture, scaled to fit 640x640 (the demo frame is 640
            // wide), so that the tiles are as large as the demo's.
            let f = background_frame(spec, None)?;
            let k = 640.0 / f.width.max(f.height) as f64;
            let size = |v: u32| ((v as f64 * k).round() as u32).max(2);
            let (w, h) = (size(f.width), size(f.height));
            resized(f, w, h)
        }
    };
    let (tw, th, bar) = (background.width / 2, background.height / 2, 24);
    let cols = (styles.len() as u32).clamp(1, 4);
    let rows = (styles.len() as u32).div_ceil(cols);
    let mut sheet = Frame::new(tw * cols, (th + bar) * rows);
    for p in sheet.rgba.chunks_exact_mut(4) {
        p.copy_from_slice(&[24, 24, 24, 255]);
    }
    // The output is checked (and an existing file refused) before any GPU work.
    let one = io::DemoSource::new(1, sheet.width, sheet.height);
    let mut sink = io::open_output(output, &one, force)?;
    let ctx = Context::new(gpu).context("starting Vulkan")?;
    let result = (|| -> Result<()> {
        let mut renderer = crate::scene::renderer::ObjectRenderer::new(&ctx, &loaded.mesh)?;
        let height = loaded.mesh.bounds().max.z;
        for (i, style) in styles.iter().enumerate() {
            let f = render_with(&ctx, &mut renderer, style, &o, &background, height)?;
            let (x0, y0) = ((i as u32 % cols) * tw, (i as u32 / cols) * (th + bar));
            for y in 0..th {
                for x in 0..tw {
                    // A 2x2 box: the half-size tile.
                    let mut sum = [0u32; 4];
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let p = f.pixel(2 * x + dx, 2 * y + dy);
                        for k in 0..4 {
                            sum[k] += p[k] as u32;
                        }
                    }
                    sheet.set_pixel(x0 + x, y0 + y, sum.map(|v| ((v + 2) / 4) as u8));
                }
            }
            // As much of the name as the tile holds (16 pixels a letter).
            let fits = ((tw.saturating_sub(12)) / 16) as usize;
            let name: String = style.name.chars().take(fits).collect();
            crate::live::overlay::draw_text(&mut sheet, x0 + 6, y0 + th + 4, 2, &name);
        }
        Ok(())
    })();
    let finished = ctx.finish_checked();
    result?;
    finished?;
    sink.write(&sheet)?;
    Ok(sink.finish()?)
}

/// Runs `steps` over one frame (no steps: the frame itself).
fn run_steps(
    ctx: &Context,
    steps: &[crate::style::Step],
    precision: Precision,
    path: PathChoice,
    input: &Frame,
) -> Result<Frame> {
    if steps.iter().all(|s| s.iterations == 0) {
        return Ok(input.clone());
    }
    let mut chain = FilterChain::from_steps(ctx, steps, precision, path)?;
    let mut out = Frame::new(1, 1);
    chain.run(ctx, input, &mut out)?;
    Ok(out)
}

/// Options of `npr-ar track` (the command line parses straight into them).
#[derive(Clone, Debug, clap::Args)]
pub struct TrackOptions {
    /// Same inputs as stylize (demo, image, directory, pattern, .y4m, -).
    pub input: String,
    /// AprilTag families (repeat or comma-separate).
    #[arg(long = "family", value_delimiter = ',', default_value = "tag36h11")]
    pub families: Vec<String>,
    /// ARToolKit/AR.js template pattern(s) to find as well (repeatable).
    #[arg(long)]
    pub patt: Vec<String>,
    /// A board file (`markers generate --board`): also one pose per frame
    /// from every visible tag of the board (`"board"` in the JSON).
    #[arg(long)]
    pub board: Option<String>,
    /// Side of the marker's black square, metres.
    #[arg(long, default_value_t = 0.08)]
    pub marker_size: f64,
    /// OpenCV calibration file (YAML or JSON); default: 60 degree horizontal FOV.
    #[arg(long)]
    pub intrinsics: Option<String>,
    /// Write the per-frame JSON here (`-` or none: stdout).
    #[arg(long)]
    pub json: Option<String>,
    /// Report raw poses, without the One-Euro filter.
    #[arg(long)]
    pub no_filter: bool,
    /// One-Euro cut-off at rest, Hz (lower: less jitter, more lag).
    #[arg(long, default_value_t = 1.0)]
    pub filter_min_cutoff: f64,
    /// One-Euro speed coefficient (higher: less lag when moving).
    #[arg(long, default_value_t = 4.0)]
    pub filter_beta: f64,
    #[arg(long)]
    pub force: bool,
    /// A numbered input sequence may skip frames (else a gap is an error).
    #[arg(long)]
    pub allow_gaps: bool,
}

impl TrackOptions {
    /// The One-Euro settings, range-checked.
    fn filter_config(&self) -> Result<crate::tracking::filter::OneEuroConfig> {
        limits::check_range("--filter-min-cutoff", self.filter_min_cutoff, 1e-3, 1e3)
            .and_then(|_| limits::check_range("--filter-beta", self.filter_beta, 0.0, 1e3))
            .map_err(anyhow::Error::msg)?;
        Ok(crate::tracking::filter::OneEuroConfig {
            min_cutoff: self.filter_min_cutoff,
            beta: self.filter_beta,
            d_cutoff: 1.0,
        })
    }
}

/// `npr-ar track`: markers and poses per frame, as JSON.
pub fn track(o: &TrackOptions) -> Result<String> {
    use crate::tracking::{
        apriltag::AprilTagDetector, filter, intrinsics::Intrinsics, pose, Gray, MarkerDetector,
    };
    let filter_config = o.filter_config()?;
    check_marker_size(o.marker_size)?;
    let board = o
        .board
        .as_ref()
        .map(|p| crate::tracking::board::Board::load(std::path::Path::new(p)))
        .transpose()?;
    let mut families: Vec<&str> = o.families.iter().map(|s| s.as_str()).collect();
    if let Some(b) = &board {
        families.push(&b.family);
    }
    let mut detector = AprilTagDetector::new(&families)?;
    let mut board_track: Option<Followed> = None;
    if let Some(p) = &o.intrinsics {
        // Checked now; loaded again at each frame size.
        Intrinsics::load(std::path::Path::new(p), 640, 480)?;
    }
    let patterns = o
        .patt
        .iter()
        .map(|p| crate::tracking::template::Pattern::load(std::path::Path::new(p)))
        .collect::<Result<Vec<_>, _>>()?;
    let templates = crate::tracking::template::TemplateDetector::new(patterns);
    let mut source = io::open_input(&o.input, o.allow_gaps)?;
    let json_out = match o.json.as_deref() {
        Some("-") | None => None,
        Some(path) => Some(io::OutputFile::create(path, o.force)?),
    };
    let fps = source.fps();
    let dt = fps.1 as f64 / fps.0 as f64;
    let mut intrinsics: Option<Intrinsics> = None;
    let mut previous: std::collections::HashMap<(String, u32), Followed> = Default::default();
    let mut frames = Vec::new();
    let (mut index, mut seen, mut times) = (0usize, 0usize, Vec::new());
    while let Some(frame) = source.next_frame()? {
        let k = match &intrinsics {
            Some(k) if (k.width, k.height) == (frame.width, frame.height) => k.clone(),
            _ => {
                let k = match &o.intrinsics {
                    Some(p) => {
                        Intrinsics::load(std::path::Path::new(p), frame.width, frame.height)?
                    }
                    None => Intrinsics::from_fov(
                        frame.width,
                        frame.height,
                        crate::tracking::intrinsics::DEFAULT_HFOV_DEG,
                    ),
                };
                intrinsics = Some(k.clone());
                k
            }
        };
        let t0 = std::time::Instant::now();
        let gray = Gray::from_rgba(frame.width as usize, frame.height as usize, &frame.rgba);
        let mut found = detector.detect(&gray)?;
        if !templates.patterns.is_empty() {
            found.extend(templates.detect(&frame));
        }
        let board_json = match &board {
            Some(b) => {
                let (object, image) = b.points(&found);
                let prev = board_track
                    .as_ref()
                    .filter(|p| p.2 + 1 == index)
                    .map(|p| p.0);
                match pose::solve_plane(&k, &object, &image, prev.as_ref()) {
                    Some(raw) => {
                        let entry = board_track.get_or_insert_with(|| {
                            (
                                raw,
                                filter::PoseFilter::new(filter_config, !o.no_filter),
                                index,
                            )
                        });
                        let smooth = follow(entry, raw, index, dt);
                        serde_json::json!({
                            "tags": object.len() / 4,
                            "rotation": rows_of(&smooth.rotation),
                            "translation": smooth.translation.to_array(),
                            "reprojection_error_px": raw.reprojection_error_px,
                        })
                    }
                    None => serde_json::Value::Null,
                }
            }
            None => serde_json::Value::Null,
        };
        let mut markers = Vec::new();
        for d in found {
            let key = (d.family.clone(), d.id);
            // Undistorted corners for the pose, reported corners as detected.
            let prev = previous.get(&key).filter(|p| p.2 + 1 == index).map(|p| p.0);
            // A board's tags have the board's size.
            let size = match &board {
                Some(b) if b.family == d.family && b.cell(d.id as usize).is_some() => b.tag_size,
                _ => o.marker_size,
            };
            let Some(raw) = pose::solve(&k, size, &d.corners, prev.as_ref()) else {
                continue;
            };
            let entry = previous.entry(key).or_insert_with(|| {
                (
                    raw,
                    filter::PoseFilter::new(filter_config, !o.no_filter),
                    index,
                )
            });
            let smooth = follow(entry, raw, index, dt);
            let rows = rows_of(&smooth.rotation);
            markers.push(serde_json::json!({
                "id": d.id,
                "family": d.family,
                "corners": d.corners,
                "decision_margin": d.margin,
                "rotation": rows,
                "translation": smooth.translation.to_array(),
                "reprojection_error_px": raw.reprojection_error_px,
            }));
        }
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        seen += (!markers.is_empty()) as usize;
        let mut entry = serde_json::json!({ "frame": index, "markers": markers });
        if board.is_some() {
            entry["board"] = board_json;
        }
        frames.push(entry);
        index += 1;
    }
    if index == 0 {
        bail!("{}: no frames", o.input);
    }
    times.sort_by(|a, b| a.total_cmp(b));
    let summary = format!(
        "{index} frames, markers in {seen}, median {:.2} ms per frame (detection + pose)",
        times[times.len() / 2]
    );
    let text = serde_json::to_string_pretty(&frames)?;
    match json_out {
        None => println!("{text}"),
        Some(out) => out.write_whole(text.as_bytes())?,
    }
    Ok(summary)
}

/// A pose followed across frames: its last raw pose, its filter, its frame.
type Followed = (
    crate::tracking::pose::MarkerPose,
    crate::tracking::filter::PoseFilter,
    usize,
);

/// The filtered pose for `raw` found in frame `index` (the filter starts
/// again after a frame without it).
fn follow(
    entry: &mut Followed,
    raw: crate::tracking::pose::MarkerPose,
    index: usize,
    dt: f64,
) -> crate::tracking::pose::MarkerPose {
    if entry.2 + 1 != index {
        entry.1.reset();
    }
    let smooth = entry.1.update(&raw, dt);
    entry.0 = raw;
    entry.2 = index;
    smooth
}

/// A rotation's nine entries, row-major (the columns of the transpose are
/// the rows).
fn rows_of(r: &glam::DMat3) -> Vec<f64> {
    let t = r.transpose();
    [
        t.x_axis.to_array(),
        t.y_axis.to_array(),
        t.z_axis.to_array(),
    ]
    .concat()
}

/// The side of a marker's black square, metres: from 1 mm to 100 m.
pub fn check_marker_size(metres: f64) -> Result<()> {
    limits::check_range("--marker-size", metres, 0.001, 100.0).map_err(anyhow::Error::msg)?;
    Ok(())
}

/// Options of `npr-ar markers generate`.
#[derive(Clone, Debug, clap::Args)]
pub struct MarkerSheetOptions {
    /// Print these template patterns (.patt) instead of AprilTags.
    #[arg(long)]
    pub patt: Vec<String>,
    #[arg(long, default_value = "tag36h11")]
    pub family: String,
    /// Ids: `0-3`, `0,5,7-9`.
    #[arg(long, default_value = "0-3")]
    pub ids: String,
    /// Side of the black square in millimetres.
    #[arg(long, default_value_t = 80.0)]
    pub size_mm: f64,
    #[arg(short, long)]
    pub output: String,
    /// PNG resolution.
    #[arg(long, default_value_t = 300.0)]
    pub dpi: f64,
    /// A grid board of COLUMNSxROWS AprilTags (e.g. 6x4) on one page, ids
    /// row-major from --first-id, for `calibrate` and `--board`; its board
    /// file is written beside the sheet (see --board-file).
    #[arg(long, value_name = "COLSxROWS")]
    pub board: Option<String>,
    /// Gap between the board's black squares, mm (default: a quarter of
    /// --size-mm, the least that keeps each tag's white ring).
    #[arg(long)]
    pub spacing_mm: Option<f64>,
    /// The board's first id.
    #[arg(long, default_value_t = 0)]
    pub first_id: usize,
    /// Where to write the board file (default: the sheet's name with .toml).
    #[arg(long)]
    pub board_file: Option<String>,
    #[arg(long)]
    pub force: bool,
}

/// Options of `npr-ar markers train`.
#[derive(Clone, Debug, clap::Args)]
pub struct TrainOptions {
    /// An image showing the marker (with or without a white margin).
    pub image: String,
    /// The image is the marker's inner picture alone (as AR.js's trainer
    /// takes it), without the black border.
    #[arg(long)]
    pub inner: bool,
    #[arg(short, long)]
    pub output: String,
    #[arg(long)]
    pub force: bool,
}

/// Parses `0-3,7,9-10`.
pub fn parse_ids(s: &str) -> Result<Vec<usize>> {
    let mut ids = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (a, b) = part.split_once('-').unwrap_or((part, part));
        let (a, b): (usize, usize) = (
            a.trim()
                .parse()
                .with_context(|| format!("--ids: '{}'", limits::excerpt(part)))?,
            b.trim()
                .parse()
                .with_context(|| format!("--ids: '{}'", limits::excerpt(part)))?,
        );
        if b < a || b - a >= MAX_SHEET_MARKERS {
            bail!("--ids: '{}' is not a range", limits::excerpt(part));
        }
        ids.extend(a..=b);
        if ids.len() > MAX_SHEET_MARKERS {
            bail!("--ids: more than {MAX_SHEET_MARKERS} markers on one sheet");
        }
    }
    if ids.is_empty() {
        bail!("--ids: no ids");
    }
    Ok(ids)
}

/// Markers on one sheet (PDF pages, or one PNG row), at the most.
const MAX_SHEET_MARKERS: usize = 1000;

/// `npr-ar markers generate`.
pub fn marker_sheet(o: &MarkerSheetOptions) -> Result<String> {
    // A marker from a fingernail to a poster; print resolutions from a
    // screen's to a photo setter's.
    limits::check_range("--size-mm", o.size_mm, 1.0, 2000.0).map_err(anyhow::Error::msg)?;
    limits::check_range("--dpi", o.dpi, 36.0, 2400.0).map_err(anyhow::Error::msg)?;
    let ext = std::path::Path::new(&o.output)
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    let Some(kind) = ext.filter(|e| ["pdf", "svg", "png"].contains(&e.as_str())) else {
        bail!("{}: expected a .pdf, .svg or .png output", o.output);
    };
    if let Some(grid) = &o.board {
        return board_sheet(o, grid, &kind);
    }
    let out = io::OutputFile::create(&o.output, o.force)?;
    let markers = if o.patt.is_empty() {
        apriltag_sheet(o)?
    } else {
        template_sheet(&o.patt)?
    };
    write_sheet(o, &kind, out, &markers)
}

/// `markers generate --board`: the board's sheet and its board file.
fn board_sheet(o: &MarkerSheetOptions, grid: &str, kind: &str) -> Result<String> {
    use crate::tracking::{apriltag, board::Board, print};
    if !o.patt.is_empty() {
        bail!("--board prints AprilTags; it does not take --patt");
    }
    let (columns, rows) = Board::parse_grid(grid).map_err(anyhow::Error::msg)?;
    let fam = apriltag::family(&o.family)?;
    let spacing_mm = o
        .spacing_mm
        .unwrap_or(o.size_mm * 2.0 / fam.width_at_border as f64);
    let board = Board {
        family: apriltag::canonical_name(&o.family).to_string(),
        columns,
        rows,
        first_id: o.first_id,
        tag_size: o.size_mm / 1e3,
        spacing: spacing_mm / 1e3,
    };
    board
        .check(fam.width_at_border, fam.code_data.len())
        .map_err(|m| anyhow::anyhow!("--board {grid}: {m}"))?;
    let board_path = o.board_file.clone().unwrap_or_else(|| {
        std::path::Path::new(&o.output)
            .with_extension("toml")
            .display()
            .to_string()
    });
    // Both names are claimed before either is written.
    let out = io::OutputFile::create(&o.output, o.force)?;
    let board_out = io::OutputFile::create(&board_path, o.force)?;
    let markers = board
        .ids()
        .map(|id| {
            Ok(print::PrintMarker::from_modules(
                &apriltag::tag_modules(&fam, id)?,
                fam.total_width,
                fam.width_at_border,
                format!("{} id {id}", board.family),
            ))
        })
        .collect::<Result<Vec<_>, crate::tracking::TrackingError>>()?;
    let sheet = print::board_sheet(&board, &markers)?;
    let bytes = match kind {
        "pdf" => print::pdf_sheet(&markers, &sheet),
        "svg" => print::svg_sheet(&markers, &sheet).into_bytes(),
        _ => {
            let (w, h) = print::png_sheet_size(&sheet, o.dpi);
            crate::frame::check_size(w, h).map_err(|m| {
                anyhow::anyhow!(
                    "{}: the board at {} dpi: {m}; lower --dpi, or write a .pdf",
                    o.output,
                    o.dpi
                )
            })?;
            let (w, h, rgba) = print::png_sheet(&markers, &sheet, o.dpi);
            io::encode_png(w, h, &rgba, Some(o.dpi))?
        }
    };
    out.write_whole(&bytes)?;
    board_out.write_whole(board.to_toml().as_bytes())?;
    Ok(format!(
        "board {columns}x{rows} of {} (ids {}-{}), {} mm tags {spacing_mm} mm apart, page {:.0}x{:.0} mm -> {} and {board_path}",
        board.family,
        board.first_id,
        board.ids().end - 1,
        o.size_mm,
        sheet.page_mm.0,
        sheet.page_mm.1,
        o.output
    ))
}

fn template_sheet(files: &[String]) -> Result<Vec<crate::tracking::print::PrintMarker>> {
    use crate::tracking::{print, template};
    files
        .iter()
        .map(|f| {
            let p = template::Pattern::load(std::path::Path::new(f))?;
            let (cells, n, black) = template::print_cells(&p);
            Ok(print::PrintMarker {
                cells,
                n,
                black_modules: black,
                label: format!("pattern {}", p.name),
            })
        })
        .collect()
}

fn apriltag_sheet(o: &MarkerSheetOptions) -> Result<Vec<crate::tracking::print::PrintMarker>> {
    use crate::tracking::{apriltag, print};
    let fam = apriltag::family(&o.family)?;
    let name = apriltag::canonical_name(&o.family);
    let markers = parse_ids(&o.ids)?
        .into_iter()
        .map(|id| {
            Ok(print::PrintMarker::from_modules(
                &apriltag::tag_modules(&fam, id)?,
                fam.total_width,
                fam.width_at_border,
                format!("{name} id {id}"),
            ))
        })
        .collect::<Result<Vec<_>, crate::tracking::TrackingError>>()?;
    Ok(markers)
}

fn write_sheet(
    o: &MarkerSheetOptions,
    kind: &str,
    out: io::OutputFile,
    markers: &[crate::tracking::print::PrintMarker],
) -> Result<String> {
    use crate::tracking::print;
    let bytes = match kind {
        "pdf" => print::pdf(markers, o.size_mm)?,
        "svg" => print::svg(markers, o.size_mm)?.into_bytes(),
        _ => {
            let (w, h) = print::png_size(markers, o.size_mm, o.dpi);
            crate::frame::check_size(w, h).map_err(|m| {
                anyhow::anyhow!(
                    "{}: a PNG sheet of {} markers of {} mm at {} dpi: {m}; lower --dpi or --size-mm, or write a .pdf",
                    o.output,
                    markers.len(),
                    o.size_mm,
                    o.dpi
                )
            })?;
            let (w, h, rgba) = print::png_pixels(markers, o.size_mm, o.dpi);
            io::encode_png(w, h, &rgba, Some(o.dpi))?
        }
    };
    out.write_whole(&bytes)?;
    Ok(format!(
        "{} markers, {} mm black square, -> {}",
        markers.len(),
        o.size_mm,
        o.output
    ))
}

/// `npr-ar markers train`: a .patt from an image showing the marker.
pub fn train_pattern(o: &TrainOptions) -> Result<String> {
    let (image, output, force) = (o.image.as_str(), o.output.as_str(), o.force);
    let mut src = io::open_input(image, false)?;
    let frame = src
        .next_frame()?
        .with_context(|| format!("{image}: no frame"))?;
    let path = std::path::Path::new(output);
    let out = io::OutputFile::create(path, force)?;
    let name = path
        .file_stem()
        .map_or("pattern".into(), |s| s.to_string_lossy().into_owned());
    let p = if o.inner {
        crate::tracking::template::train_inner(&frame, image)?
    } else {
        crate::tracking::template::train(&frame, image)?
    };
    out.write_whole(
        crate::tracking::template::Pattern { name, ..p }
            .to_patt()
            .as_bytes(),
    )?;
    Ok(output.to_string())
}

/// Options of `npr-ar page` (the command line parses straight into them).
#[derive(Clone, Debug, clap::Args)]
pub struct PageOptions {
    /// The panels in reading order: images, or the first frame of a
    /// sequence or Y4M (`live` screenshots, `stylize` frames); at most 64.
    #[arg(required = true, num_args = 1..)]
    pub panels: Vec<String>,
    /// The page (PNG).
    #[arg(short, long)]
    pub output: String,
    /// Panels per row (1..=8); a last row with fewer shares the width.
    #[arg(long, default_value_t = 2)]
    pub columns: u32,
    /// Page width in pixels (300..=8000).
    #[arg(long, default_value_t = 1200)]
    pub width: u32,
    /// A title line above the panels.
    #[arg(long)]
    pub title: Option<String>,
    /// Caption of the next panel (the first --caption is panel 1's; "" for none).
    #[arg(long)]
    pub caption: Vec<String>,
    /// A speech bubble: PANEL:X,Y:TEXT, its tail pointing at X,Y (fractions
    /// of the panel: 0,0 top left) of panel PANEL (from 1); repeatable.
    #[arg(long, value_name = "PANEL:X,Y:TEXT")]
    pub bubble: Vec<String>,
    /// Overwrite an existing page.
    #[arg(long)]
    pub force: bool,
}

/// `npr-ar page`: the panels laid out as a comic page.
pub fn comic_page(o: &PageOptions) -> Result<String> {
    if o.panels.len() > crate::page::MAX_PANELS {
        bail!(
            "{} panels; a page holds at most {}",
            o.panels.len(),
            crate::page::MAX_PANELS
        );
    }
    if o.caption.len() > o.panels.len() {
        bail!("{} captions for {} panels", o.caption.len(), o.panels.len());
    }
    if !(1..=8).contains(&o.columns) {
        bail!("--columns must be 1..=8, not {}", o.columns);
    }
    if o.bubble.len() > 4 * o.panels.len() {
        bail!(
            "{} bubbles for {} panels; at most 4 a panel",
            o.bubble.len(),
            o.panels.len()
        );
    }
    let bubbles = o
        .bubble
        .iter()
        .map(|b| crate::page::Bubble::parse(b, o.panels.len()))
        .collect::<std::result::Result<Vec<_>, _>>()
        .map_err(anyhow::Error::msg)?;
    if !(300..=8000).contains(&o.width) {
        bail!("--width must be 300..=8000 pixels, not {}", o.width);
    }
    let png = std::path::Path::new(&o.output)
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !png {
        bail!("{}: a page is written as PNG (name it .png)", o.output);
    }
    // The output is checked (and an existing file refused) before any panel
    // is read.
    let one = io::DemoSource::new(1, o.width, o.width);
    let mut sink = io::open_output(&o.output, &one, o.force)?;
    let mut panels = Vec::new();
    for p in &o.panels {
        // No panel is wider than the page: a large photo is made smaller
        // first, not kept at full size for every panel.
        let f = background_frame(p, None)?;
        let k = (o.width.min(2048) as f64 / f.width.max(f.height) as f64).min(1.0);
        let size = |v: u32| ((v as f64 * k).round() as u32).max(1);
        let (w, h) = (size(f.width), size(f.height));
        panels.push(resized(f, w, h));
    }
    let layout = crate::page::Layout {
        width: o.width,
        columns: o.columns,
        title: o.title.clone().unwrap_or_default(),
        captions: o.caption.clone(),
        bubbles,
    };
    let page = crate::page::compose(&panels, &layout).map_err(anyhow::Error::msg)?;
    sink.write(&page)?;
    Ok(sink.finish()?)
}
