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
