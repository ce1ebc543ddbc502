//! The `npr-ar` command line.
#![forbid(unsafe_code)]

use anyhow::Result;
use clap::{Parser, Subcommand};
use npr_ar::app::{self, StylizeOptions};
use npr_ar::bench::{self, BenchOptions, PathSel};
use npr_ar::filters::PathChoice;
use npr_ar::gpu::ContextOptions;
use npr_ar::style::{self, Style};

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
    /// Printable markers.
    Markers {
        #[command(subcommand)]
        command: MarkersCommand,
    },
    /// The live AR loop in a window: camera (or demo scene, or a file), stylized,
    /// with a virtual object on the marker; F1 in the window lists the keys.
    Live(npr_ar::live::LiveOptions),
    /// List the bundled models.
    Models,
    /// List the built-in styles.
    Styles,
    /// List Vulkan devices and the features npr-ar uses.
    Devices,
    /// Measure filter passes with GPU timestamps (the thesis' frame-rate table),
    /// or with --objects the object passes of every bundled model.
    Bench {
        /// Measure object rendering (fill and silhouette) instead of filters;
        /// --sizes applies (default there: 640x480,1280x720).
        #[arg(long)]
        objects: bool,
        /// Measure marker tracking (detection rate, accuracy, ms per frame) on
        /// synthetic 640x480 frames; --frames sets how many.
        #[arg(long)]
        tracking: bool,
        /// Measure the live frame loop without a window at 1, 2 and 3 frames
        /// in flight (frame time, GPU and CPU ms, submits, bytes per frame);
        /// --sizes applies (default there: 640x480), --frames (at least 30).
        #[arg(long)]
        live: bool,
        /// With --tracking: also write the frames and their ground truth to this
        /// folder (for scripts/compare-opencv.py).
        #[arg(long)]
        export: Option<String>,
        /// Frame sizes, WxH.
        #[arg(long, value_delimiter = ',', default_value = "320x240,640x480")]
        sizes: Vec<String>,
        /// Filters to measure; `none` measures upload and readback only.
        #[arg(long, value_delimiter = ',', default_value = "none,mean,snn")]
        filters: Vec<String>,
        #[arg(long, value_delimiter = ',', default_value = "10,20,30,40")]
        iterations: Vec<u32>,
        /// compute (the per-device default), compute-image, compute-buffer, fragment, both (compute and fragment) or all.
        #[arg(long, default_value = "both")]
        path: String,
        /// Measured frames per configuration (after 3 warm-up frames).
        #[arg(long, default_value_t = 20)]
        frames: u32,
        /// Also write the results as JSON.
        #[arg(long)]
        json: Option<String>,
        /// Replace an existing --json file or --export folder.
        #[arg(long)]
        force: bool,
    },
}

#[derive(Subcommand)]
enum MarkersCommand {
    /// A sheet of AprilTags (or template markers) at exact physical size (PDF, SVG or PNG).
    Generate {
        #[arg(long, default_value = "tag36h11")]
        family: String,
        /// Print these template patterns (.patt) instead of AprilTags.
        #[arg(long)]
        patt: Vec<String>,
        /// Ids: `0-3`, `0,5,7-9`.
        #[arg(long, default_value = "0-3")]
        ids: String,
        /// Side of the black square in millimetres.
        #[arg(long, default_value_t = 80.0)]
        size_mm: f64,
        /// PNG resolution.
        #[arg(long, default_value_t = 300.0)]
        dpi: f64,
        #[arg(short, long)]
        output: String,
        #[arg(long)]
        force: bool,
    },
    /// Make an ARToolKit .patt from an image showing the marker (black
    /// border of 25% of its side around the picture, on a light background).
    Train {
        image: String,
        #[arg(short, long)]
        output: String,
        #[arg(long)]
        force: bool,
    },
}

fn main() {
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
    let gpu = ContextOptions {
        validate: cli.validate,
        device: cli.device.clone(),
        presentation: None,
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
        Command::Markers {
            command:
                MarkersCommand::Generate {
                    family,
                    patt,
                    ids,
                    size_mm,
                    dpi,
                    output,
                    force,
                },
        } => {
            let o = app::MarkerSheetOptions {
                patt,
                family,
                ids,
                size_mm,
                output,
                dpi,
                force,
            };
            eprintln!("npr-ar: {}", app::marker_sheet(&o)?);
            Ok(())
        }
        Command::Markers {
            command:
                MarkersCommand::Train {
                    image,
                    output,
                    force,
                },
        } => {
            eprintln!(
                "npr-ar: trained {}",
                app::train_pattern(&image, &output, force)?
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
        Command::Styles => {
            for (name, _) in style::BUILTIN {
                let s = Style::load(name)?;
                let steps = |v: &[style::Step]| {
                    v.iter()
                        .map(|s| format!("{}x{}", s.filter.name, s.iterations))
                        .collect::<Vec<_>>()
                        .join(" ")
                };
                println!("{name:8} {}", s.description);
                println!(
                    "{:8} pre: {} | post: {}",
                    "",
                    steps(&s.pre),
                    if s.post.is_empty() {
                        "-".into()
                    } else {
                        steps(&s.post)
                    }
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
                    "   timestamps: {} ({} ns/tick), wideLines: {} (range {:?}), fillModeNonSolid: {}, storage write w/o format: {}, shaderInt64: {}, max texel buffer: {}, max image: {}",
                    i.timestamps, i.timestamp_period_ns, i.wide_lines, i.line_width_range, i.fill_mode_non_solid,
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
        Command::Bench {
            objects,
            tracking,
            live,
            export,
            sizes,
            filters,
            iterations,
            path,
            frames,
            json,
            force,
        } => {
            let default_sizes = sizes == ["320x240", "640x480"];
            let sizes = if objects && default_sizes {
                vec!["640x480".to_string(), "1280x720".to_string()]
            } else if live && default_sizes {
                vec!["640x480".to_string()]
            } else {
                sizes
            };
            let paths = match path.as_str() {
                "compute" => vec![PathSel::Compute],
                "compute-image" => vec![PathSel::Choice(PathChoice::ComputeImage)],
                "compute-buffer" => vec![PathSel::Choice(PathChoice::ComputeBuffer)],
                "fragment" => vec![PathSel::Choice(PathChoice::Fragment)],
                "both" => vec![PathSel::Compute, PathSel::Choice(PathChoice::Fragment)],
                "all" => vec![
                    PathSel::Choice(PathChoice::ComputeBuffer),
                    PathSel::Choice(PathChoice::ComputeImage),
                    PathSel::Choice(PathChoice::Fragment),
                ],
                other => anyhow::bail!("--path {other}: expected compute, compute-image, compute-buffer, fragment, both or all"),
            };
            let o = BenchOptions {
                objects,
                tracking,
                live,
                export,
                sizes,
                filters,
                iterations,
                paths,
                frames,
                json,
                force,
            };
            bench::run(&gpu, &o)
        }
    }
}
