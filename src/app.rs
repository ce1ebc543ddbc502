//! Wires inputs, styles, the GPU filter chain and outputs for the CLI modes.
#![forbid(unsafe_code)]

use crate::filters::{FilterChain, PathChoice};
use crate::frame::Frame;
use crate::gpu::{Context, ContextOptions};
use crate::io;
use crate::style::{Precision, Style};
use anyhow::{bail, Context as _, Result};
use std::io::IsTerminal;

pub struct StylizeOptions {
    pub input: String,
    pub output: String,
    pub style: String,
    pub force: bool,
    pub path: PathChoice,
    pub precision: Option<Precision>,
    pub quiet: bool,
}

/// Outcome of a run with the GPU: where output went, frames, validation.
pub struct RunSummary {
    pub destination: String,
    pub frames: usize,
}

/// Finishes a context: fails on any validation message or leaked allocation.
pub fn finish_context(ctx: Context) -> Result<()> {
    let validating = ctx.validating();
    let (report, leaks) = ctx.finish();
    if validating {
        eprintln!(
            "validation: {} errors, {} warnings (VK_LAYER_KHRONOS_validation with synchronization validation)",
            report.errors, report.warnings
        );
    }
    if leaks > 0 {
        bail!("{leaks} GPU allocations were leaked");
    }
    if report.total() > 0 {
        bail!(
            "validation reported {} errors and {} warnings",
            report.errors,
            report.warnings
        );
    }
    Ok(())
}

pub fn stylize(gpu: &ContextOptions, o: &StylizeOptions) -> Result<RunSummary> {
    // Everything that can fail on the user's input is checked before the GPU starts.
    let mut style = Style::load(&o.style)?;
    if let Some(p) = o.precision {
        style.precision = p;
    }
    let mut source = io::open_input(&o.input)?;
    let mut sink = io::open_output(&o.output, source.as_ref(), o.force)?;
    let ctx = Context::new(gpu).context("starting Vulkan")?;
    let result = run_chain(&ctx, &style, o, source.as_mut(), sink.as_mut());
    let finished = finish_context(ctx);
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
    let mut chain = FilterChain::new(ctx, style, o.path)?;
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
    let mut out = Frame::new(1, 1);
    let mut frames = 0;
    let result = (|| -> Result<()> {
        while let Some(frame) = source.next_frame()? {
            chain.run(ctx, &frame, &mut out)?;
            sink.write(&out)?;
            frames += 1;
            if let Some(b) = &bar {
                b.inc(1);
            }
        }
        Ok(())
    })();
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    chain.destroy(ctx);
    result.map(|_| frames)
}

/// Options of `npr-ar render` (None = the style's or the built-in default).
pub struct RenderOptions {
    pub model: String,
    /// Largest side of the model, in marker sides (the camera distance scales with it).
    pub model_size: f32,
    pub style: String,
    pub shading: Option<crate::style::Shading>,
    pub silhouette: Option<f32>,
    pub fallback_outline: bool,
    pub background: String,
    pub size: Option<(u32, u32)>,
    pub yaw: f32,
    pub pitch: f32,
    pub distance: f32,
    pub light_azimuth: f32,
    pub light_elevation: f32,
    pub output: String,
    pub force: bool,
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
    crate::scene::renderer::DrawParams {
        shading: o.shading.unwrap_or(style.object.shading),
        silhouette: o.silhouette.unwrap_or(style.object.silhouette),
        force_fallback: o.fallback_outline,
        view: camera::orbit(o.yaw, o.pitch, o.distance * o.model_size, target),
        proj: camera::perspective(40.0, width as f32 / height as f32, 0.05, 100.0),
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
    let mut src = io::open_input(spec)?;
    let frame = src
        .next_frame()?
        .with_context(|| format!("{spec}: no frame"))?;
    Ok(match size {
        Some((w, h)) if (w, h) != (frame.width, frame.height) => {
            let img = image::RgbaImage::from_raw(frame.width, frame.height, frame.rgba)
                .expect("frame size");
            let r = image::imageops::resize(&img, w, h, image::imageops::FilterType::Triangle);
            Frame {
                width: w,
                height: h,
                rgba: r.into_raw(),
            }
        }
        _ => frame,
    })
}

/// `npr-ar render`: the model over a stylized background, then post-filters.
pub fn render(gpu: &ContextOptions, o: &RenderOptions) -> Result<String> {
    let style = Style::load(&o.style)?;
    let loaded = crate::scene::models::load(&o.model, o.model_size)?;
    for w in &loaded.warnings {
        eprintln!("npr-ar: warning: {}: {w}", o.model);
    }
    let background = background_frame(&o.background, o.size)?;
    let out_path = std::path::Path::new(&o.output);
    if out_path.exists() && !o.force {
        bail!("{} already exists (use --force to overwrite)", o.output);
    }
    let one = io::DemoSource::new(1, background.width, background.height);
    let mut sink = io::open_output(&o.output, &one, o.force)?;
    let ctx = Context::new(gpu).context("starting Vulkan")?;
    let result = (|| -> Result<Frame> {
        let pre = run_steps(&ctx, &style.pre, style.precision, o.path, &background)?;
        let mut renderer = crate::scene::renderer::ObjectRenderer::new(&ctx, &loaded.mesh)?;
        let height = loaded.mesh.bounds().max.z;
        let params = draw_params(&style, o, background.width, background.height, height);
        let composite = renderer.render(&ctx, &pre, &params);
        renderer.destroy(&ctx);
        run_steps(&ctx, &style.post, style.precision, o.path, &composite?)
    })();
    let finished = finish_context(ctx);
    let frame = result?;
    finished?;
    sink.write(&frame)?;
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
    let r = chain.run(ctx, input, &mut out);
    chain.destroy(ctx);
    r?;
    Ok(out)
}
