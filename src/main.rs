//! The `npr-ar` command line.
#![forbid(unsafe_code)]

use anyhow::Result;
use clap::{Parser, Subcommand};
use npr_ar::app::{self, StylizeOptions};
use npr_ar::bench::{self, BenchOptions};
use npr_ar::gpu::ContextOptions;
use npr_ar::style::{self, Style};

// Counts each thread's allocations: `live` reports its render thread's per frame.
#[global_allocator]
static ALLOCATOR: npr_ar::alloc::Counting = npr_ar::alloc::Counting;

#[derive(Parser)]
#[command(
    name = "npr-ar",
    version,
    about = "Non-photorealistic rendering of video on Vulkan: the 2007 thesis' filters as GPU passes"
)]
struct Cli {
    /// Run with VK_LAYER_KHRONOS_validation and synchronization validation;
    /// print the message count at exit and fail on any error or warning.
    #[arg(long, global = true)]
    validate: bool,
    /// Vulkan device by index or name substring (see `npr-ar devices`).
    #[arg(long, global = true)]
    device: Option<String>,
    /// Seconds the GPU may take over one submission before the run stops
    /// with an error (a style's GLSL filter that never ends); 0: no limit.
    #[arg(long, global = true, default_value_t = 120.0, value_name = "SECONDS")]
    gpu_timeout: f64,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Stylize an image, an image sequence, a Y4M video or the built-in demo.
    Stylize(StylizeOptions),
    /// Draw a glTF model with toon, Gooch or Phong shading and silhouettes
    /// over a stylized background (the thesis' virtual objects).
    Render(app::RenderOptions),
    /// Find markers and camera poses in images, sequences or Y4M video; JSON out.
    Track(app::TrackOptions),
    /// Camera intrinsics and lens distortion from views of a printed board
    /// (`markers generate --board`), written as OpenCV YAML for --intrinsics.
    Calibrate(npr_ar::calibrate::CalibrateOptions),
    /// Printable markers.
    Markers {
        #[command(subcommand)]
        command: MarkersCommand,
    },
    /// The live AR loop in a window: camera (or demo scene, or a file), stylized,
    /// with a virtual object on the marker; F1 in the window lists the keys.
    Live(Box<npr_ar::live::LiveOptions>),
    /// List the bundled models.
    Models,
    /// Lay captures out as a comic page (the thesis' AR comic book): panels in
    /// reading order with borders, gutters and caption boxes.
    Page(app::PageOptions),
    /// List the built-in styles; with --sheet, render each on the demo frame
    /// (or your own picture) into one contact sheet to pick by eye.
    Styles(StylesOptions),
    /// List Vulkan devices and the features npr-ar uses.
    Devices,
    /// Measure filter passes with GPU timestamps (the thesis' frame-rate table),
    /// or with --objects the object passes of every bundled model.
    Bench(BenchOptions),
}

#[derive(clap::Args)]
struct StylesOptions {
    /// Write a contact sheet of every built-in style (PNG).
    #[arg(long)]
    sheet: Option<String>,
    /// The sheet's picture instead of the demo frame: an image, or the first
    /// frame of a sequence or Y4M, scaled to fit 640x640.
    #[arg(long, value_name = "IMAGE", requires = "sheet")]
    input: Option<String>,
    /// List (and put on the sheet) these styles instead of the built-ins: a
    /// built-in name or a style file; repeat for several.
    #[arg(long, value_name = "STYLE")]
    style: Vec<String>,
    /// Overwrite an existing sheet.
    #[arg(long)]
    force: bool,
}

#[derive(Subcommand)]
enum MarkersCommand {
    /// A sheet of AprilTags (or template markers, or with --board a grid
    /// board and its board file) at exact physical size (PDF, SVG or PNG).
    Generate(app::MarkerSheetOptions),
    /// Make an ARToolKit .patt (ARToolKit's and AR.js's block order) from an
    /// image showing the marker (black border of 25% of its side around the
    /// picture, white margin or none), or from the inner picture (--inner).
    Train(app::TrainOptions),
}

fn main() {
    // The sandboxed compiler of user GLSL filters (src/filters/user.rs).
    if let Some(code) = npr_ar::filters::user::child_main() {
        std::process::exit(code);
    }
    if let Ok(exe) = std::env::current_exe() {
        npr_ar::filters::user::compile_in_child(exe);
    }
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("npr-ar: error: {}", chain(&e));
        std::process::exit(1);
    }
}

/// One line: the error and its causes.
fn chain(e: &anyhow::Error) -> String {
    let mut parts: Vec<String> = Vec::new();
    for c in e.chain() {
        let s = c.to_string();
        if !parts.iter().any(|p| p.contains(&s)) {
            parts.push(s);
        }
    }
    parts.join(": ")
}

fn run(cli: Cli) -> Result<()> {
    if cli.gpu_timeout.is_nan() || cli.gpu_timeout < 0.0 {
        anyhow::bail!(
            "--gpu-timeout {}: give seconds, or 0 for no limit",
            cli.gpu_timeout
        );
    }
    let gpu = ContextOptions {
        validate: cli.validate,
        device: cli.device.clone(),
        presentation: None,
        no_int64: false,
        storage_range_cap: None,
        gpu_timeout: (cli.gpu_timeout > 0.0)
            .then(|| std::time::Duration::from_secs_f64(cli.gpu_timeout.min(1e9))),
    };
    match cli.command {
        Command::Stylize(o) => {
            let s = app::stylize(&gpu, &o)?;
            if !o.quiet {
                eprintln!(
                    "npr-ar: stylized {} frame(s) with style '{}' -> {}",
                    s.frames, o.style, s.destination
                );
            }
            Ok(())
        }
        Command::Render(o) => {
            let dest = app::render(&gpu, &o)?;
            eprintln!("npr-ar: rendered {} -> {dest}", o.model);
            Ok(())
        }
        Command::Track(o) => {
            let summary = app::track(&o)?;
            eprintln!("npr-ar: {summary}");
            Ok(())
        }
        Command::Calibrate(o) => {
            eprintln!("npr-ar: {}", npr_ar::calibrate::run(&gpu, &o)?);
            Ok(())
        }
        Command::Markers {
            command: MarkersCommand::Generate(o),
        } => {
            eprintln!("npr-ar: {}", app::marker_sheet(&o)?);
            Ok(())
        }
        Command::Markers {
            command: MarkersCommand::Train(o),
        } => {
            eprintln!("npr-ar: trained {}", app::train_pattern(&o)?);
            Ok(())
        }
        Command::Page(o) => {
            eprintln!(
                "npr-ar: comic page of {} panels -> {}",
                o.panels.len(),
                app::comic_page(&o)?
            );
            Ok(())
        }
        Command::Models => {
            for name in npr_ar::scene::models::NAMES {
                let m = npr_ar::scene::models::load(name, 1.0)?;
                println!("{name:12} {:6} triangles", m.mesh.triangle_count());
            }
            Ok(())
        }
        Command::Styles(o) => {
            // Sixteen rows of four: beyond that a sheet is no longer one
            // picture to pick from (and its size grows without bound).
            if o.sheet.is_some() && o.style.len() > 64 {
                anyhow::bail!("{} styles named; a sheet holds at most 64", o.style.len());
            }
            let names: Vec<String> = if o.style.is_empty() {
                style::BUILTIN.iter().map(|(n, _)| n.to_string()).collect()
            } else {
                o.style.clone()
            };
            let mut styles = Vec::new();
            for name in &names {
                let s = Style::load(name)?;
                let steps = |v: &[style::Step]| {
                    if v.is_empty() {
                        return "-".to_string();
                    }
                    v.iter()
                        .map(|s| format!("{}x{}", s.filter.name, s.iterations))
                        .collect::<Vec<_>>()
                        .join(" ")
                };
                println!("{:12} {}", s.name, s.description);
                println!(
                    "{:12} pre: {} | post: {}",
                    "",
                    steps(&s.pre),
                    steps(&s.post)
                );
                styles.push(s);
            }
            if let Some(sheet) = &o.sheet {
                let input = o.input.as_deref();
                let dest = app::style_sheet(&gpu, sheet, o.force, input, &styles)?;
                let what = if o.style.is_empty() {
                    "every built-in style"
                } else {
                    "the styles named"
                };
                eprintln!(
                    "npr-ar: contact sheet of {what} on {} -> {dest}",
                    input.unwrap_or("the demo frame")
                );
            }
            Ok(())
        }
        Command::Live(o) => {
            let summary = npr_ar::live::run(&gpu, &o)?;
            eprintln!("npr-ar: {}", summary.text);
            Ok(())
        }
        Command::Devices => {
            let devices = npr_ar::gpu::list_devices()?;
            if devices.is_empty() {
                println!("no Vulkan devices (install mesa-vulkan-drivers for lavapipe)");
            }
            for d in devices {
                let i = &d.info;
                println!(
                    "{}: {} ({}, Vulkan {}){}",
                    i.index,
                    i.name,
                    i.device_type,
                    i.api_version,
                    d.why_not
                        .map(|w| format!(" - not usable: {w}"))
                        .unwrap_or_default()
                );
                println!(
                    "   timestamps: {} ({} ns/tick, calibrated to the CPU clock: {}), wideLines: {} (range {:?}), fillModeNonSolid: {}, storage write w/o format: {}, shaderInt64: {}, max texel buffer: {}, max image: {}",
                    i.timestamps, i.timestamp_period_ns, i.calibrated_timestamps, i.wide_lines, i.line_width_range, i.fill_mode_non_solid,
                    i.storage_image_write_without_format, i.shader_int64, i.max_texel_buffer_elements, i.max_image_dimension_2d
                );
            }
            let cameras = npr_ar::capture::v4l2::list_cameras();
            if cameras.is_empty() {
                println!("cameras: none (no V4L2 capture device; `npr-ar live --source demo` needs none)");
            }
            for c in cameras {
                println!("camera {}: {}", c.path, c.name);
                for f in c.formats {
                    println!("   {f}");
                }
            }
            Ok(())
        }
        Command::Bench(o) => bench::run(&gpu, &o),
    }
}
