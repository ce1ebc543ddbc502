//! `npr-ar bench`: GPU time per frame and per pass from timestamp queries,
//! for each size x filter x iterations x path, next to the thesis' 2007
//! frame rates.
#![forbid(unsafe_code)]

pub mod calibration;
pub mod pyramid;
mod templates;

use crate::demo;
use crate::filters::{ExecPath, FilterChain, PathChoice};
use crate::frame::Frame;
use crate::gpu::{Context, ContextOptions};
use crate::style::Style;
use anyhow::{bail, Context as _, Result};
use std::time::Instant;

#[derive(Clone, Copy, Debug)]
pub enum PathSel {
    /// The compute path this device uses by default.
    Compute,
    Choice(PathChoice),
}

/// `--path` of `bench`: which execution paths to measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchPath {
    /// The compute path this device uses by default.
    Compute,
    ComputeImage,
    ComputeBuffer,
    Fragment,
    /// Compute (the default path) and fragment.
    Both,
    /// Compute-buffer, compute-image and fragment.
    All,
}

impl BenchPath {
    pub fn selections(self) -> Vec<PathSel> {
        match self {
            BenchPath::Compute => vec![PathSel::Compute],
            BenchPath::ComputeImage => vec![PathSel::Choice(PathChoice::ComputeImage)],
            BenchPath::ComputeBuffer => vec![PathSel::Choice(PathChoice::ComputeBuffer)],
            BenchPath::Fragment => vec![PathSel::Choice(PathChoice::Fragment)],
            BenchPath::Both => vec![PathSel::Compute, PathSel::Choice(PathChoice::Fragment)],
            BenchPath::All => vec![
                PathSel::Choice(PathChoice::ComputeBuffer),
                PathSel::Choice(PathChoice::ComputeImage),
                PathSel::Choice(PathChoice::Fragment),
            ],
        }
    }
}

/// Options of `npr-ar bench`; the command line parses straight into them.
#[derive(Clone, Debug, clap::Args)]
pub struct BenchOptions {
    /// Measure object rendering (fill and silhouette) instead of filters;
    /// --sizes applies (default there: 640x480,1280x720).
    #[arg(long)]
    pub objects: bool,
    /// Measure marker tracking (detection rate, accuracy, ms per frame) on
    /// synthetic 640x480 frames; --frames sets how many.
    #[arg(long)]
    pub tracking: bool,
    /// Measure ARToolKit template markers (detection rate by size, corner
    /// error, false positives, ms per frame) on synthetic 640x480 frames;
    /// --frames sets how many, --export writes them for
    /// scripts/compare-artoolkit.py.
    #[arg(long)]
    pub templates: bool,
    /// Measure camera calibration on synthetic board views with a known
    /// lens (--frames views), and board against single-tag poses; --export
    /// writes the views for scripts/compare-opencv-calibration.py.
    #[arg(long)]
    pub calibration: bool,
    /// Measure the live frame loop without a window at 1, 2 and 3 frames
    /// in flight (frame time, GPU and CPU ms, submits, bytes per frame);
    /// --sizes applies (default there: 640x480), --frames (at least 30).
    #[arg(long)]
    pub live: bool,
    /// Measure pyramid blocks: the thesis' mean + SNN at half resolution and
    /// every built-in style with scaled steps, against the same steps at
    /// full resolution (GPU ms, ratio, PSNR, SSIM); --sizes applies
    /// (default there: 640x480,1280x720).
    #[arg(long)]
    pub pyramid: bool,
    /// With --tracking or --templates: also write the frames and their
    /// ground truth to this folder (for scripts/compare-opencv.py and
    /// scripts/compare-artoolkit.py).
    #[arg(long)]
    pub export: Option<String>,
    /// Frame sizes, WxH [default: 320x240,640x480; with --objects
    /// 640x480,1280x720; with --live 640x480].
    #[arg(long, value_delimiter = ',')]
    pub sizes: Vec<String>,
    /// Filters to measure; `none` measures upload and readback only;
    /// `NAME:KEY=VALUE:...` sets parameters (`xdog:flow=tensor`).
    #[arg(long, value_delimiter = ',', default_value = "none,mean,snn")]
    pub filters: Vec<String>,
    #[arg(long, value_delimiter = ',', default_value = "10,20,30,40")]
    pub iterations: Vec<u32>,
    #[arg(long, value_enum, default_value = "both")]
    pub path: BenchPath,
    /// Measured frames per configuration (after 3 warm-up frames).
    #[arg(long, default_value_t = 20)]
    pub frames: u32,
    /// Also write the results as JSON.
    #[arg(long)]
    pub json: Option<String>,
    /// Replace an existing --json file or --export folder.
    #[arg(long)]
    pub force: bool,
}

impl BenchOptions {
    /// `--sizes`, or the default of the measurement chosen.
    pub fn sizes(&self) -> Vec<String> {
        if !self.sizes.is_empty() {
            return self.sizes.clone();
        }
        let d: &[&str] = if self.objects || self.pyramid {
            &["640x480", "1280x720"]
        } else if self.live {
            &["640x480"]
        } else {
            &["320x240", "640x480"]
        };
        d.iter().map(|s| s.to_string()).collect()
    }
}

/// The thesis' measured frame rates (Radeon 9800 Pro, 2007): (filter,
/// iterations, fps at 320x240, fps at 640x480). Capped by the webcam.
pub const THESIS_FPS: &[(&str, u32, f64, f64)] = &[
    ("none", 0, 28.3, 14.8),
    ("mean", 10, 28.3, 14.6),
    ("mean", 20, 28.3, 14.6),
    ("mean", 30, 28.3, 12.8),
    ("mean", 40, 28.3, 9.3),
    ("snn", 10, 28.3, 14.6),
    ("snn", 20, 28.3, 9.8),
    ("snn", 30, 25.3, 6.6),
    ("snn", 40, 19.0, 5.8),
];

fn thesis(filter: &str, iterations: u32, w: u32, h: u32) -> Option<f64> {
    THESIS_FPS
        .iter()
        .find(|(f, i, _, _)| *f == filter && *i == iterations)
        .and_then(|(_, _, small, large)| match (w, h) {
            (320, 240) => Some(*small),
            (640, 480) => Some(*large),
            _ => None,
        })
}

#[derive(serde::Serialize)]
struct Row {
    size: String,
    filter: String,
    iterations: u32,
    path: &'static str,
    gpu_ms_per_frame: f64,
    gpu_ms_per_frame_p95: f64,
    gpu_ms_per_pass: Option<f64>,
    gpu_ms_filters: f64,
    fps: f64,
    cpu_ms_per_frame: f64,
    thesis_fps: Option<f64>,
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let i = ((v.len() - 1) as f64 * p).round() as usize;
    v[i]
}

pub fn run(gpu: &ContextOptions, o: &BenchOptions) -> Result<()> {
    if o.tracking {
        return measure_tracking(o);
    }
    if o.templates {
        return templates::measure(o.frames, o.export.as_deref(), o.force);
    }
    if o.calibration {
        return calibration::measure(o.frames, o.export.as_deref(), o.force);
    }
    if let Some(i) = o.iterations.iter().find(|i| **i > 1000) {
        bail!("--iterations {i}: expected 0 to 1000");
    }
    let sizes: Vec<(u32, u32)> = o
        .sizes()
        .iter()
        .map(|s| crate::frame::parse_size(s).map_err(anyhow::Error::msg))
        .collect::<Result<_>>()?;
    for f in &o.filters {
        let f = f.split(':').next().unwrap_or_default();
        if f != "none" && crate::filters::registry::find(f).is_none() {
            bail!(
                "unknown filter {f} (expected none or one of {})",
                crate::filters::registry::names().join(", ")
            );
        }
    }
    if o.frames == 0 {
        bail!("--frames must be at least 1");
    }
    // Created now: a bad path fails before minutes of measuring.
    let json = o
        .json
        .as_ref()
        .map(|p| crate::io::OutputFile::create(p, o.force))
        .transpose()?;
    if o.live {
        return measure_live(gpu, o, &sizes, json);
    }
    let ctx = Context::new(gpu).context("starting Vulkan")?;
    let result = if o.pyramid {
        pyramid::measure(&ctx, &sizes, o.frames)
            .and_then(|rows| write_json(json, serde_json::json!({ "pyramid": rows })))
    } else if o.objects {
        measure_objects(&ctx, o, &sizes, json)
    } else {
        measure(&ctx, o, &sizes, json)
    };
    let finished = ctx.finish_checked();
    result?;
    Ok(finished?)
}

/// The device, printed, if it can time passes (bench needs timestamps).
fn timed_device(ctx: &Context) -> Result<crate::gpu::DeviceInfo> {
    let info = ctx.info().clone();
    if !info.timestamps {
        bail!("{} has no timestamp queries; bench needs them", info.name);
    }
    println!(
        "device: {} ({}, Vulkan {})",
        info.name, info.device_type, info.api_version
    );
    Ok(info)
}

/// Writes the results into the --json file reserved at the start.
fn write_json(out: Option<crate::io::OutputFile>, doc: serde_json::Value) -> Result<()> {
    if let Some(out) = out {
        let path = out.path().display().to_string();
        out.write_whole(serde_json::to_string_pretty(&doc)?.as_bytes())?;
        println!("wrote {path}");
    }
    Ok(())
}

/// The live loop without a window (demo camera asked for 240 fps, more
/// than the loop reaches, so it never waits for a frame), at 1, 2 and 3
/// frames in flight, one after another in this run. Frame time against
/// max(GPU, render-thread CPU) shows how much of the frame overlaps; the
/// GPU's idle time between frames (from its own timestamps) shows what is
/// left when the render thread is waiting on the GPU.
fn measure_live(
    gpu: &ContextOptions,
    o: &BenchOptions,
    sizes: &[(u32, u32)],
    json: Option<crate::io::OutputFile>,
) -> Result<()> {
    let frames = o.frames.max(30) as u64;
    println!(
        "live loop, headless, demo camera (YUYV) at 240 fps requested, thesis style, {frames} frames per run"
    );
    println!(
        "{:>9} {:>9} {:>10} {:>9} {:>9} {:>9} {:>7} {:>8} {:>7} {:>10} {:>9} {:>7}",
        "size",
        "in-flight",
        "frame p50",
        "GPU/frm",
        "GPU idle",
        "CPU p50",
        "ratio",
        "submits",
        "waits",
        "up bytes",
        "back",
        "allocs"
    );
    let mut rows = Vec::new();
    for &(w, h) in sizes {
        for in_flight in 1..=3 {
            let lo = crate::live::LiveOptions {
                headless: true,
                frames: Some(frames),
                camera_size: (w, h),
                camera_fps: 240,
                frames_in_flight: in_flight,
                ..crate::live::LiveOptions::demo()
            };
            let s = crate::live::run(gpu, &lo)?.json;
            let f = |k: &str| s[k].as_f64().unwrap_or(f64::NAN);
            let frame = s["frame_ms"]["p50"].as_f64().unwrap_or(f64::NAN);
            let cpu = s["render_thread_cpu_ms"]["p50"]
                .as_f64()
                .unwrap_or(f64::NAN);
            let gpu_ms = f("gpu_ms_per_frame");
            let idle = s["gpu_idle_ms"]["p50"].as_f64().unwrap_or(f64::NAN);
            let ratio = frame / gpu_ms.max(cpu);
            // The render thread's heap allocations per frame after warm-up.
            let allocs = s["render_thread_allocations"]["per_frame"].as_f64();
            println!(
                "{:>9} {:>9} {:>8.2}ms {:>7.2}ms {:>7.2}ms {:>7.2}ms {:>7.2} {:>8.2} {:>7.2} {:>10.0} {:>9.0} {:>7}",
                format!("{w}x{h}"),
                in_flight,
                frame,
                gpu_ms,
                idle,
                cpu,
                ratio,
                f("submits_per_frame"),
                f("fence_waits_per_frame"),
                f("upload_bytes_per_frame"),
                f("readback_bytes_per_frame"),
                allocs.map_or("-".to_string(), |a| format!("{a:.2}")),
            );
            rows.push(serde_json::json!({
                "width": w, "height": h, "frames_in_flight": in_flight,
                "frame_ms_p50": frame, "gpu_ms_per_frame": gpu_ms,
                "gpu_idle_ms_p50": idle,
                "render_thread_cpu_ms_p50": cpu,
                "frame_over_max_gpu_cpu": ratio,
                "submits_per_frame": f("submits_per_frame"),
                "fence_waits_per_frame": f("fence_waits_per_frame"),
                "upload_bytes_per_frame": f("upload_bytes_per_frame"),
                "readback_bytes_per_frame": f("readback_bytes_per_frame"),
                "barriers_per_frame": f("barriers_per_frame"),
                "render_thread_allocations_per_frame": allocs,
                "dropped": s["dropped"], "captured": s["captured"],
            }));
        }
    }
    write_json(json, serde_json::json!({ "live": rows }))
}

fn measure(
    ctx: &Context,
    o: &BenchOptions,
    sizes: &[(u32, u32)],
    json: Option<crate::io::OutputFile>,
) -> Result<()> {
    let info = timed_device(ctx)?;
    println!(
        "{:>9} {:>7} {:>5} {:>14} {:>10} {:>10} {:>10} {:>9} {:>9} {:>10}",
        "size",
        "filter",
        "iter",
        "path",
        "gpu ms",
        "p95 ms",
        "ms/pass",
        "fps",
        "cpu ms",
        "2007 fps"
    );
    let mut rows = Vec::new();
    for &(w, h) in sizes {
        let input = demo::scene(w, h, 0.0, 1);
        for filter in &o.filters {
            let iteration_list: Vec<u32> = if filter == "none" {
                vec![0]
            } else {
                o.iterations.clone()
            };
            for &iterations in &iteration_list {
                let steps = if filter == "none" {
                    Vec::new()
                } else {
                    Style::parse(&filter_toml(filter, iterations), "bench")
                        .map_err(|e| anyhow::anyhow!("--filters {filter}: {}", e.message))?
                        .pre
                };
                // All paths of one configuration run interleaved, frame by
                // frame, so the machine's swings hit them alike and their
                // ratio is meaningful.
                let mut chains = Vec::new();
                for sel in &o.path.selections() {
                    let choice = match sel {
                        PathSel::Compute => PathChoice::Auto,
                        PathSel::Choice(c) => *c,
                    };
                    match FilterChain::from_steps(
                        ctx,
                        &steps,
                        crate::style::Precision::Rgba8,
                        choice,
                    ) {
                        Ok(c) => chains.push(c),
                        Err(e) => return Err(e.into()),
                    }
                }
                let measured = time_chains(ctx, &mut chains, &input, o.frames);
                let paths: Vec<ExecPath> = chains.iter().map(|c| c.path()).collect();
                drop(chains);
                for (path, samples) in paths.into_iter().zip(measured?) {
                    let (mut total, mut filters, mut per_pass, mut cpu, mut passes) = samples;
                    let row = Row {
                        size: format!("{w}x{h}"),
                        filter: filter.clone(),
                        iterations,
                        path: path_name(path),
                        gpu_ms_per_frame: percentile(&mut total.clone(), 0.5),
                        gpu_ms_per_frame_p95: percentile(&mut total, 0.95),
                        gpu_ms_per_pass: (iterations > 0).then(|| percentile(&mut per_pass, 0.5)),
                        gpu_ms_filters: percentile(&mut filters, 0.5),
                        fps: 0.0,
                        cpu_ms_per_frame: percentile(&mut cpu, 0.5),
                        thesis_fps: thesis(filter, iterations, w, h),
                    };
                    let row = Row {
                        fps: 1000.0 / row.gpu_ms_per_frame,
                        ..row
                    };
                    println!(
                        "{:>9} {:>7} {:>5} {:>14} {:>10.3} {:>10.3} {:>10} {:>9.1} {:>9.3} {:>10}",
                        row.size,
                        row.filter,
                        row.iterations,
                        row.path,
                        row.gpu_ms_per_frame,
                        row.gpu_ms_per_frame_p95,
                        row.gpu_ms_per_pass
                            .map_or("-".into(), |v| format!("{v:.3}")),
                        row.fps,
                        row.cpu_ms_per_frame,
                        row.thesis_fps.map_or("-".into(), |v| format!("{v:.1}")),
                    );
                    // A filter of several passes per iteration: where its time goes.
                    if iterations == 1 && passes.len() > 1 {
                        let each: Vec<String> = passes
                            .iter_mut()
                            .map(|p| format!("{:.3}", percentile(p, 0.5)))
                            .collect();
                        println!("{:>40} passes, ms: {}", "", each.join(" "));
                    }
                    rows.push(row);
                }
            }
        }
    }
    print_ratios(&rows);
    write_json(json, serde_json::json!({ "device": info, "results": rows }))?;
    Ok(())
}

fn path_name(p: ExecPath) -> &'static str {
    p.name()
}

/// Per frame: GPU total, filters, mean per pass, CPU wall; and each pass's
/// GPU times.
type Samples = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<Vec<f64>>);

fn time_chains(
    ctx: &Context,
    chains: &mut [FilterChain],
    input: &Frame,
    frames: u32,
) -> Result<Vec<Samples>> {
    let mut out = Frame::new(1, 1);
    let mut samples: Vec<Samples> = chains.iter().map(|_| Default::default()).collect();
    for i in 0..frames + 3 {
        for (chain, (total, filters, per_pass, cpu, passes)) in
            chains.iter_mut().zip(samples.iter_mut())
        {
            let t0 = Instant::now();
            chain.run(ctx, input, &mut out)?;
            let wall = t0.elapsed().as_secs_f64() * 1e3;
            let timing = chain.last_timing(ctx)?.context("no timestamps")?;
            if i < 3 {
                continue; // warm-up
            }
            let f: f64 = timing.pass_ms.iter().sum();
            total.push(timing.total_ms);
            filters.push(f);
            if !timing.pass_ms.is_empty() {
                per_pass.push(f / timing.pass_ms.len() as f64);
            }
            passes.resize(timing.pass_ms.len(), Vec::new());
            for (p, ms) in passes.iter_mut().zip(&timing.pass_ms) {
                p.push(*ms);
            }
            cpu.push(wall);
        }
    }
    Ok(samples)
}

/// Compute vs fragment, per pass, where both were measured.
fn print_ratios(rows: &[Row]) {
    let mut printed = false;
    for r in rows
        .iter()
        .filter(|r| r.path != "fragment" && r.gpu_ms_per_pass.is_some())
    {
        let frag = rows.iter().find(|f| {
            f.path == "fragment"
                && f.size == r.size
                && f.filter == r.filter
                && f.iterations == r.iterations
        });
        if let (Some(f), Some(c)) = (frag.and_then(|f| f.gpu_ms_per_pass), r.gpu_ms_per_pass) {
            if !printed {
                println!("\nper-pass speed-up of compute over fragment (same run):");
                printed = true;
            }
            println!(
                "{:>9} {:>7} {:>5} {:>14}: {:.2}x",
                r.size,
                r.filter,
                r.iterations,
                r.path,
                f / c
            );
        }
    }
}

#[derive(serde::Serialize)]
struct ObjectRow {
    size: String,
    model: String,
    triangles: usize,
    shading: &'static str,
    silhouette_px: f32,
    outline: String,
    /// Per frame: lines or triangles per draw, and draws.
    outline_primitives: u32,
    outline_kind: &'static str,
    outline_draws: u32,
    gpu_ms_objects: f64,
    gpu_ms_objects_p95: f64,
}

/// Object pass cost (fill + silhouette, GPU timestamps) per bundled model.
fn measure_objects(
    ctx: &Context,
    o: &BenchOptions,
    sizes: &[(u32, u32)],
    json: Option<crate::io::OutputFile>,
) -> Result<()> {
    use crate::scene::models;
    use crate::scene::renderer::{ObjectRenderer, OutlineMethod};
    let info = timed_device(ctx)?;
    println!(
        "{:>9} {:>11} {:>6} {:>6} {:>5} {:>17} {:>16} {:>10} {:>10}",
        "size", "model", "tris", "shade", "sil", "outline", "submitted", "gpu ms", "p95 ms"
    );
    let mut rows = Vec::new();
    for &(w, h) in sizes {
        let background = demo::scene(w, h, 0.0, 1);
        for name in models::NAMES {
            let mesh = models::load(name, 1.0)?.mesh;
            let mut renderer = ObjectRenderer::new(ctx, &mesh)?;
            let result = (|| -> Result<()> {
                // Each method from the back faces near the outline (the
                // default), then from all of them (the thesis' way).
                for (shading, silhouette, fallback, all) in [
                    (crate::style::Shading::Toon, 0.0, false, false),
                    (crate::style::Shading::Toon, 3.0, false, false),
                    (crate::style::Shading::Toon, 3.0, false, true),
                    (crate::style::Shading::Toon, 3.0, true, false),
                    (crate::style::Shading::Toon, 3.0, true, true),
                    (crate::style::Shading::Gooch, 3.0, false, false),
                ] {
                    renderer.set_all_back_faces(all);
                    let p = crate::scene::renderer::DrawParams {
                        force_fallback: fallback,
                        ..crate::scene::renderer::DrawParams::standard(
                            shading, silhouette, w, h, 0.3,
                        )
                    };
                    let mut ms = Vec::new();
                    for i in 0..o.frames + 3 {
                        renderer.render(ctx, &background, &p)?;
                        if i >= 3 {
                            ms.push(renderer.last_object_ms(ctx)?.context("no timestamps")?);
                        }
                    }
                    let outline = if silhouette == 0.0 {
                        "none".to_string()
                    } else {
                        match renderer.outline_method(&p) {
                            OutlineMethod::WideLines if all => "lines, all backs".into(),
                            OutlineMethod::WideLines => "wide lines".into(),
                            OutlineMethod::OffsetBackFaces if all => "offsets, all backs".into(),
                            OutlineMethod::OffsetBackFaces => "offset back faces".into(),
                        }
                    };
                    let count = renderer.last_outline();
                    let row = ObjectRow {
                        size: format!("{w}x{h}"),
                        model: name.to_string(),
                        triangles: mesh.triangle_count(),
                        shading: match shading {
                            crate::style::Shading::Toon => "toon",
                            crate::style::Shading::Gooch => "gooch",
                            crate::style::Shading::Phong => "phong",
                        },
                        silhouette_px: silhouette,
                        outline,
                        outline_primitives: count.primitives,
                        outline_kind: if count.lines { "lines" } else { "tris" },
                        outline_draws: count.draws,
                        gpu_ms_objects: percentile(&mut ms.clone(), 0.5),
                        gpu_ms_objects_p95: percentile(&mut ms, 0.95),
                    };
                    let submitted = match row.outline_draws {
                        0 => "-".to_string(),
                        1 => format!("{} {}", row.outline_primitives, row.outline_kind),
                        n => format!("{} {} x{n}", row.outline_primitives, row.outline_kind),
                    };
                    println!(
                        "{:>9} {:>11} {:>6} {:>6} {:>5} {:>17} {:>16} {:>10.3} {:>10.3}",
                        row.size,
                        row.model,
                        row.triangles,
                        row.shading,
                        row.silhouette_px,
                        row.outline,
                        submitted,
                        row.gpu_ms_objects,
                        row.gpu_ms_objects_p95
                    );
                    rows.push(row);
                }
                Ok(())
            })();
            drop(renderer);
            result?;
        }
    }
    write_json(json, serde_json::json!({ "device": info, "objects": rows }))?;
    Ok(())
}

/// Detection rate, accuracy and time of marker tracking on synthetic
/// 640x480 frames with exact ground truth (markers 16-200 px, tilt up to
/// 65 degrees, blur, noise, lighting, JPEG), plus marker-free frames.
fn measure_tracking(o: &BenchOptions) -> Result<()> {
    use crate::tracking::{apriltag, intrinsics::Intrinsics, pose, synth, Gray, MarkerDetector};
    // The detector parallelises with rayon; the figure asked for is one
    // core, so pin its pool to one thread unless the user chose otherwise.
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        std::env::set_var("RAYON_NUM_THREADS", "1");
    }
    let threads = std::env::var("RAYON_NUM_THREADS").unwrap_or_default();
    let k = Intrinsics::from_fov(640, 480, 60.0);
    let fam = apriltag::family("tag36h11")?;
    let mut det = apriltag::AprilTagDetector::new(&["tag36h11"])?;
    let n = o.frames.max(1) as u64;
    let size = 0.08;
    let (mut found, mut times, mut corner, mut rot, mut trans) =
        (0, Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut truth = Vec::new();
    if let Some(dir) = &o.export {
        prepare_export(dir, o.force)?;
    }
    let save = save_png;
    for seed in 0..n {
        let s = synth::random_frame(
            &k,
            &fam,
            (seed % 100) as usize,
            size,
            (16.0, 200.0),
            65.0,
            1000 + seed,
        )?;
        if let Some(dir) = &o.export {
            save(
                std::path::Path::new(dir).join(format!("{seed:05}.png")),
                &s.frame,
            )?;
            truth.push(serde_json::json!({
                "frame": format!("{seed:05}.png"),
                "id": seed % 100,
                "corners": s.corners,
                "side_px": s.side_px,
                "tilt_deg": s.tilt_deg,
            }));
        }
        let gray = Gray::from_rgba(640, 480, &s.frame.rgba);
        let t0 = Instant::now();
        let dets = det.detect(&gray)?;
        let p = dets
            .first()
            .and_then(|d| pose::solve(&k, size, &d.corners, None));
        times.push(t0.elapsed().as_secs_f64() * 1e3);
        if let (Some(d), Some(truth)) = (dets.first(), s.corners) {
            found += 1;
            corner.push(
                (0..4)
                    .map(|i| {
                        ((d.corners[i][0] - truth[i][0]).powi(2)
                            + (d.corners[i][1] - truth[i][1]).powi(2))
                        .sqrt()
                    })
                    .sum::<f64>()
                    / 4.0,
            );
            if let Some(p) = p {
                rot.push(pose::rotation_angle(&p.rotation, &s.rotation).to_degrees());
                trans.push(
                    (p.translation - s.translation).length() / s.translation.length() * 100.0,
                );
            }
        }
    }
    let mut false_pos = 0;
    for seed in 0..(n / 2).max(1) {
        let f = synth::distractor_frame(640, 480, 5000 + seed);
        if let Some(dir) = &o.export {
            save(
                std::path::Path::new(dir)
                    .join("free")
                    .join(format!("{seed:05}.png")),
                &f,
            )?;
        }
        false_pos += det.detect(&Gray::from_rgba(640, 480, &f.rgba))?.len();
    }
    println!(
        "marker tracking, tag36h11, 640x480, RAYON_NUM_THREADS={threads}, {n} synthetic frames + {} marker-free",
        (n / 2).max(1)
    );
    println!(
        "  detected:              {found}/{n} ({:.1}%)",
        found as f64 / n as f64 * 100.0
    );
    println!("  false positives:       {false_pos}");
    println!(
        "  ms per frame:          median {:.2}, p95 {:.2} (detection + pose)",
        percentile(&mut times.clone(), 0.5),
        percentile(&mut times, 0.95)
    );
    println!(
        "  corner error px:       median {:.3}",
        percentile(&mut corner, 0.5)
    );
    println!(
        "  rotation error deg:    median {:.3}",
        percentile(&mut rot, 0.5)
    );
    println!(
        "  translation error %:   median {:.3} of distance",
        percentile(&mut trans, 0.5)
    );
    if let Some(dir) = &o.export {
        let path = std::path::Path::new(dir).join("truth.json");
        std::fs::write(&path, serde_json::to_string_pretty(&truth)?)
            .with_context(|| format!("writing {}", path.display()))?;
        println!("  frames and truth written to {dir}");
    }
    Ok(())
}

/// One `--filters` entry as a style: `NAME[:KEY=VALUE]...` (a value that
/// is not a number is a string); errors come from the style parser.
fn filter_toml(spec: &str, iterations: u32) -> String {
    let mut parts = spec.split(':');
    let name = parts.next().unwrap_or_default();
    let mut toml = format!("[[pre]]\nfilter = {name:?}\niterations = {iterations}\n");
    for kv in parts {
        let (k, v) = kv.split_once('=').unwrap_or((kv, ""));
        if v.parse::<f64>().is_ok() {
            toml += &format!("{k:?} = {v}\n");
        } else {
            toml += &format!("{k:?} = {v:?}\n");
        }
    }
    toml
}

/// An export folder for synthetic frames: refuses to mix with an earlier
/// export unless forced; makes `DIR/free` for the marker-free frames.
fn prepare_export(dir: &str, force: bool) -> Result<()> {
    let truth = std::path::Path::new(dir).join("truth.json");
    if truth.exists() && !force {
        bail!(
            "{dir} already holds an export ({} exists; use --force to replace it)",
            truth.display()
        );
    }
    std::fs::create_dir_all(std::path::Path::new(dir).join("free"))
        .with_context(|| format!("creating {dir}"))
}

fn save_png(path: std::path::PathBuf, f: &Frame) -> Result<()> {
    image::RgbaImage::from_raw(f.width, f.height, f.rgba.clone())
        .expect("frame size")
        .save(&path)
        .with_context(|| format!("writing {}", path.display()))
}
