//! Runs passes over two ping-pong targets. Three execution paths share one
//! GLSL body per filter (see `glsl/include/filter_api.glsl`):
//! - `ComputeImage`: storage images, one pixel per invocation. The design for
//!   GPUs, and the path for `rgba16f`.
//! - `ComputeBuffer`: packed RGBA8 buffers, 8x16 pixels per invocation, two
//!   iterations of a step fused per dispatch where a step has them, eight
//!   pixels per 64-bit store (needs shaderInt64). On CPU devices (lavapipe)
//!   this measured about 2x (SNN) to 3x (mean) faster per pass than the
//!   fragment path and faster than anything image-based, because
//!   per-invocation and per-store costs dominate there.
//! - `Fragment`: the thesis' approach, full-screen triangles into the other
//!   image; kept for comparison in `bench` and as a reference.
//!
//! A chain records into a frame ([`FilterChain::record`]) over the frame's
//! picture: copied into the chain's targets (the path's own layout), filtered,
//! copied back, all on the GPU; the frame recorder writes the barriers.
//! Size-dependent targets and descriptor sets are built once per frame size
//! and frame slot. [`FilterChain::run`] wraps that in a one-frame round trip.

use super::pyramid::{Block, PyramidPass};
use super::temporal::{ChainInput, TemporalHistory, TemporalPass};
use super::{Precision, Step};
use crate::frame::Frame;
use crate::gpu::{
    self, vk, Access, Binding, Buffer, BufferView, Context, DescriptorPool, FrameRecorder, Image,
    Label, MemoryLocation, Pipeline, PipelineId, PipelineLayout, RoundTrip,
};
use crate::shaders;
use std::sync::Arc;

/// Which execution path to use; `Auto` picks per device.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PathChoice {
    /// Per device: compute-buffer on CPU devices (lavapipe), compute-image on
    /// GPUs, and compute-image for frames beyond the device's buffer limits.
    Auto,
    ComputeImage,
    ComputeBuffer,
    Fragment,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum ExecPath {
    ComputeImage,
    ComputeBuffer,
    Fragment,
}

impl ExecPath {
    pub fn name(self) -> &'static str {
        match self {
            ExecPath::ComputeImage => "compute-image",
            ExecPath::ComputeBuffer => "compute-buffer",
            ExecPath::Fragment => "fragment",
        }
    }
    fn shader_suffix(self) -> &'static str {
        match self {
            ExecPath::ComputeImage => "compute_image",
            ExecPath::ComputeBuffer => "compute_buffer",
            ExecPath::Fragment => "fragment",
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum FilterError {
    #[error(transparent)]
    Gpu(#[from] gpu::GpuError),
    #[error("{0}")]
    Unsupported(String),
}

type Result<T> = std::result::Result<T, FilterError>;

/// One pass: a filter with its parameters at one iteration.
#[derive(Clone, Debug)]
pub struct Pass {
    pub step: Step,
    pub iteration: u32,
    /// The pass within the iteration (0 unless the filter has subpasses).
    pub subpass: u32,
}

/// One dispatch or draw: `count` consecutive passes (2 where the
/// compute-buffer path fuses two iterations of a step in registers).
#[derive(Clone, Copy, Debug)]
struct Dispatch {
    /// Index of the first pass.
    pass: usize,
    count: u32,
    /// Index of the pipeline in the chain's list (filters).
    pipeline: usize,
    /// Index of the history of a history step (then no pipeline).
    history: Option<usize>,
    /// Index of a reduced-resolution block (then no pipeline).
    block: Option<usize>,
}

/// GPU times of the last frame, from timestamp queries.
#[derive(Clone, Debug, Default)]
pub struct FrameTiming {
    pub upload_ms: f64,
    pub pass_ms: Vec<f64>,
    pub readback_ms: f64,
    pub total_ms: f64,
}

/// Pixels per workgroup of the buffer paths: (BW x local_size_x, BH x local_size_y)
/// of glsl/include/buffer_io.glsl.
pub(super) const BUFFER_BLOCK: (u32, u32) = (8 * 8, 16 * 2);
const IMAGE_BLOCK: (u32, u32) = (16, 16);
const PUSH_BYTES: u32 = 96;

/// The size-dependent part, one per frame slot.
struct Targets {
    width: u32,
    height: u32,
    stride: u32,
    storage: Storage,
    pool: Option<DescriptorPool>,
    /// `sets[k]` reads target k and writes target 1-k.
    sets: Vec<vk::DescriptorSet>,
    /// A copy of the chain's input, for history steps (None without them).
    input: Option<ChainInput>,
}

impl Targets {
    /// Copies `picture` into target `k` (the path's own layout; a blit
    /// converts 8-bit pixels to half floats, at rgba8 it is a plain copy).
    fn upload(&self, fr: &mut FrameRecorder<'_, '_>, picture: &Image, k: usize) {
        fr.image(picture, Access::TransferRead);
        match &self.storage {
            Storage::Buffers { ping, .. } => {
                fr.buffer(&ping[k], Access::TransferWrite);
                fr.rec()
                    .copy_image_to_buffer(picture, &ping[k], self.stride);
            }
            Storage::Images(ping) => {
                fr.image_discard(&ping[k], Access::TransferWrite);
                fr.rec().blit(picture, &ping[k]);
            }
        }
    }

    /// Copies target `k` back into `picture`.
    fn download(&self, fr: &mut FrameRecorder<'_, '_>, k: usize, picture: &Image) {
        match &self.storage {
            Storage::Buffers { ping, .. } => {
                fr.buffer(&ping[k], Access::TransferRead);
                fr.image_discard(picture, Access::TransferWrite);
                fr.rec()
                    .copy_buffer_to_image(&ping[k], picture, self.stride);
            }
            Storage::Images(ping) => {
                fr.image(&ping[k], Access::TransferRead);
                fr.image_discard(picture, Access::TransferWrite);
                fr.rec().blit(&ping[k], picture);
            }
        }
    }
}

/// Two ping-pong targets (vectors, filled one at a time).
enum Storage {
    Images(Vec<Image>),
    Buffers {
        ping: Vec<Buffer>,
        views: Vec<BufferView>,
    },
}

pub struct FilterChain {
    path: ExecPath,
    precision: Precision,
    layout: Arc<PipelineLayout>,
    pipelines: Vec<Arc<Pipeline>>,
    /// What each pipeline was built for (see PipelineKey).
    keys: Vec<PipelineKey>,
    passes: Vec<Pass>,
    dispatches: Vec<Dispatch>,
    /// Indexed by frame slot.
    targets: Vec<Option<Targets>>,
    /// For [`FilterChain::run`], made on first use.
    round_trip: Option<RoundTrip>,
    /// The temporal pass and one history per temporal step.
    temporal: Option<TemporalPass>,
    histories: Vec<TemporalHistory>,
    /// The pyramid passes and the reduced-resolution blocks.
    pyramid: Option<PyramidPass>,
    blocks: Vec<Block>,
    /// Writes GPU timestamps (false in a block's own chain: its time is
    /// the block's).
    marks: bool,
    /// The timestamps' names for the stage last recorded (made once, not
    /// per frame; a new plan drops them).
    labels: Option<StageLabels>,
    /// The steps planned (kept for a change of path).
    steps: Vec<Step>,
    /// The path was chosen for the device (`PathChoice::Auto`): a frame too
    /// large for its buffers moves the chain to compute-image.
    auto: bool,
}

/// "{stage} upload", "{stage}: {filter}" per dispatch, "{stage} readback".
struct StageLabels {
    stage: String,
    upload: Label,
    dispatches: Vec<Label>,
    readback: Label,
}

fn format_of(p: Precision) -> vk::Format {
    match p {
        Precision::Rgba8 => vk::Format::R8G8B8A8_UNORM,
        Precision::Rgba16f => vk::Format::R16G16B16A16_SFLOAT,
    }
}

impl FilterChain {
    pub fn from_steps(
        ctx: &Context,
        steps: &[Step],
        precision: Precision,
        choice: PathChoice,
    ) -> Result<FilterChain> {
        let info = ctx.info();
        let path = match choice {
            PathChoice::Auto
                if info.is_cpu && info.shader_int64 && precision == Precision::Rgba8 =>
            {
                ExecPath::ComputeBuffer
            }
            PathChoice::Auto | PathChoice::ComputeImage => ExecPath::ComputeImage,
            PathChoice::ComputeBuffer => ExecPath::ComputeBuffer,
            PathChoice::Fragment => ExecPath::Fragment,
        };
        if path == ExecPath::ComputeBuffer && precision != Precision::Rgba8 {
            return Err(FilterError::Unsupported(
                "the compute-buffer path stores packed rgba8; use compute-image for rgba16f".into(),
            ));
        }
        if path == ExecPath::ComputeBuffer && !info.shader_int64 {
            return Err(FilterError::Unsupported(format!(
                "the compute-buffer path needs shaderInt64, which {} lacks; use compute-image",
                info.name
            )));
        }
        let format = format_of(precision);
        let needed = match path {
            ExecPath::ComputeImage => {
                vk::FormatFeatureFlags::STORAGE_IMAGE | vk::FormatFeatureFlags::SAMPLED_IMAGE
            }
            ExecPath::Fragment => {
                vk::FormatFeatureFlags::COLOR_ATTACHMENT | vk::FormatFeatureFlags::SAMPLED_IMAGE
            }
            ExecPath::ComputeBuffer => vk::FormatFeatureFlags::empty(),
        };
        if !ctx.format_supports(format, needed) {
            return Err(FilterError::Unsupported(format!(
                "{format:?} lacks {needed:?} on {}",
                info.name
            )));
        }
        let (bindings, stages): (&[vk::DescriptorType], _) = match path {
            // Input, output, the iteration's input (`orig_at`).
            ExecPath::ComputeImage => (
                &[
                    vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                    vk::DescriptorType::STORAGE_IMAGE,
                    vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                ],
                vk::ShaderStageFlags::COMPUTE,
            ),
            // Input (four pixels per texel), output, then input and the
            // iteration's input a pixel per texel (single-pixel fetches of
            // sampling filters).
            ExecPath::ComputeBuffer => (
                &[
                    vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
                    vk::DescriptorType::STORAGE_BUFFER,
                    vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
                    vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
                ],
                vk::ShaderStageFlags::COMPUTE,
            ),
            ExecPath::Fragment => (
                &[
                    vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                    vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                ],
                vk::ShaderStageFlags::FRAGMENT,
            ),
        };
        let layout = ctx.shared_layout(
            &format!("{} filter layout", path.name()),
            bindings,
            stages,
            PUSH_BYTES,
        )?;
        let mut chain = FilterChain {
            path,
            precision,
            layout,
            pipelines: Vec::new(),
            keys: Vec::new(),
            passes: Vec::new(),
            dispatches: Vec::new(),
            targets: Vec::new(),
            round_trip: None,
            temporal: None,
            histories: Vec::new(),
            pyramid: None,
            blocks: Vec::new(),
            marks: true,
            labels: None,
            steps: Vec::new(),
            auto: choice == PathChoice::Auto,
        };
        chain.plan(ctx, steps)?;
        Ok(chain)
    }

    /// The same chain with new steps (same precision and path): a key press
    /// in `live` compiles at most the filters that neither this chain nor
    /// any other on the context has built (the context's store keeps
    /// them). The caller makes sure no frame using the chain is in flight.
    pub fn rebuild(mut self, ctx: &Context, steps: &[Step]) -> Result<FilterChain> {
        self.targets.clear();
        self.keys.clear();
        // Held until the new plan has taken what it keeps.
        let _old = std::mem::take(&mut self.pipelines);
        self.passes.clear();
        self.dispatches.clear();
        // A new chain starts its histories afresh.
        self.histories.clear();
        self.blocks.clear();
        self.plan(ctx, steps)?;
        Ok(self)
    }

    /// The index of the pipeline for `key`, added to those to build if new.
    fn key_index(&mut self, key: PipelineKey) -> usize {
        match self.keys.iter().position(|k| *k == key) {
            Some(i) => i,
            None => {
                self.keys.push(key);
                self.keys.len() - 1
            }
        }
    }

    /// Lays out the dispatches for `steps` and takes the pipelines they
    /// need from the context's store, which builds the missing ones (in
    /// parallel: pipeline compilation dominates start-up on lavapipe).
    fn plan(&mut self, ctx: &Context, steps: &[Step]) -> Result<()> {
        let path = self.path;
        self.labels = None;
        self.steps = steps.to_vec();
        let mut at = 0;
        while at < steps.len() {
            let step = &steps[at];
            at += 1;
            if step.scale < 1.0 {
                // Consecutive steps at the same scale: one block.
                let mut end = at;
                while end < steps.len() && steps[end].scale == step.scale {
                    end += 1;
                }
                let inner = super::at_full_resolution(&steps[at - 1..end]);
                at = end;
                let choice = match path {
                    ExecPath::ComputeImage => PathChoice::ComputeImage,
                    ExecPath::ComputeBuffer => PathChoice::ComputeBuffer,
                    ExecPath::Fragment => PathChoice::Fragment,
                };
                let mut chain = FilterChain::from_steps(ctx, &inner, self.precision, choice)?;
                chain.marks = false;
                self.dispatches.push(Dispatch {
                    pass: self.passes.len(),
                    count: 1,
                    pipeline: usize::MAX,
                    history: None,
                    block: Some(self.blocks.len()),
                });
                self.passes.push(Pass {
                    step: step.clone(),
                    iteration: 0,
                    subpass: 0,
                });
                self.blocks
                    .push(Block::new((1.0 / step.scale).round() as u32, chain));
                continue;
            }
            if step.filter.history {
                // Once per frame, whatever the iterations.
                self.dispatches.push(Dispatch {
                    pass: self.passes.len(),
                    count: 1,
                    pipeline: usize::MAX,
                    history: Some(self.histories.len()),
                    block: None,
                });
                self.passes.push(Pass {
                    step: step.clone(),
                    iteration: 0,
                    subpass: 0,
                });
                self.histories.push(TemporalHistory::default());
                continue;
            }
            let mut left = step.iterations;
            while left > 0 {
                let fused = path == ExecPath::ComputeBuffer
                    && left >= 2
                    && !step.filter.sampling
                    && !step.filter.pointwise
                    && !step.filter.user.is_some_and(|u| u.loops);
                let subpasses = step.filter.passes(&step.params);
                let variant = step.filter.variant(&step.params);
                let radius = step.filter.radius(&step.params);
                if subpasses > 1 {
                    // One dispatch per subpass of the iteration, each with a
                    // pipeline specialized to it.
                    let iteration = step.iterations - left;
                    let first = if step.filter.encodes_once && iteration > 0 {
                        1
                    } else {
                        0
                    };
                    for subpass in first..subpasses {
                        // Hands its encoding on to the next iteration.
                        let hands_on = step.filter.encodes_once
                            && subpass == subpasses - 1
                            && iteration + 1 < step.iterations;
                        let key = (step.filter.name, fused, subpass, variant, radius, hands_on);
                        let pipeline = self.key_index(key);
                        self.dispatches.push(Dispatch {
                            pass: self.passes.len(),
                            count: 1,
                            pipeline,
                            history: None,
                            block: None,
                        });
                        self.passes.push(Pass {
                            step: step.clone(),
                            iteration,
                            subpass,
                        });
                    }
                    left -= 1;
                    continue;
                }
                let pipeline = self.key_index((step.filter.name, fused, 0, variant, radius, false));
                let count = if fused { 2 } else { 1 };
                self.dispatches.push(Dispatch {
                    pass: self.passes.len(),
                    count,
                    pipeline,
                    history: None,
                    block: None,
                });
                for _ in 0..count {
                    let iteration = step.iterations - left;
                    self.passes.push(Pass {
                        step: step.clone(),
                        iteration,
                        subpass: 0,
                    });
                    left -= 1;
                }
            }
        }
        let format = format_of(self.precision);
        let layout = &self.layout;
        let built = ctx.shared_pipelines(
            layout,
            &self.keys,
            |&(name, fused, subpass, variant, radius, hands_on)| {
                let spec = [subpass, variant, radius, hands_on as u32];
                let modules = pipeline_modules(path, name, fused);
                // Unknown modules fail in the build, with their name.
                let modules: Vec<_> = modules.iter().filter_map(|(_, m)| *m).collect();
                PipelineId::new(&modules, &[&spec[..], &[format.as_raw() as u32]].concat())
            },
            |&(name, fused, subpass, variant, radius, hands_on)| {
                let spec = [subpass, variant, radius, hands_on as u32];
                build_pipeline(ctx, path, layout, name, format, fused, &spec)
            },
        );
        match built {
            Ok(made) => self.pipelines = made,
            Err(e) => {
                self.keys.clear();
                return Err(e.into());
            }
        }
        if !self.histories.is_empty() && self.temporal.is_none() {
            self.temporal = Some(TemporalPass::new(ctx)?);
        }
        if !self.blocks.is_empty() {
            // For this plan's factors (the store has those made before).
            let buffers = self.path == ExecPath::ComputeBuffer;
            let factors: Vec<u32> = self.blocks.iter().map(|b| b.factor).collect();
            self.pyramid = Some(PyramidPass::new(ctx, buffers, &factors)?);
        }
        Ok(())
    }

    pub fn precision(&self) -> Precision {
        self.precision
    }

    pub fn path(&self) -> ExecPath {
        self.path
    }

    pub fn passes(&self) -> &[Pass] {
        &self.passes
    }

    /// Filters one frame: upload, every pass, read back into `output`
    /// (waits; a frame loop records the chain with [`FilterChain::record`]).
    pub fn run(&mut self, ctx: &Context, input: &Frame, output: &mut Frame) -> Result<()> {
        let mut rt = match self.round_trip.take() {
            Some(r) => r,
            None => ctx.create_round_trip("filter chain")?,
        };
        let r = rt.run(ctx, input, output, |fr, picture| {
            self.record(ctx, fr, picture, "filters")
        });
        self.round_trip = Some(rt);
        r
    }

    /// GPU times of the last [`FilterChain::run`] (`None` where the device
    /// has no timestamps).
    pub fn last_timing(&mut self, ctx: &Context) -> Result<Option<FrameTiming>> {
        let Some(rt) = &mut self.round_trip else {
            return Ok(None);
        };
        let marks = rt.times(ctx)?;
        if marks.is_empty() {
            return Ok(None);
        }
        let n = self.dispatches.len();
        let ms = |i: usize| marks.get(i).map_or(0.0, |m| m.2);
        let timing = if n == 0 {
            FrameTiming {
                upload_ms: ms(0),
                pass_ms: Vec::new(),
                readback_ms: ms(1),
                total_ms: ms(0) + ms(1),
            }
        } else {
            // Round-trip upload, chain input, the dispatches, chain output,
            // round-trip readback. A fused dispatch counts as its passes,
            // each half of its time.
            let pass_ms = self
                .dispatches
                .iter()
                .enumerate()
                .flat_map(|(i, d)| {
                    std::iter::repeat_n(ms(i + 2) / d.count as f64, d.count as usize)
                })
                .collect();
            FrameTiming {
                upload_ms: ms(0) + ms(1),
                pass_ms,
                readback_ms: ms(n + 2) + ms(n + 3),
                total_ms: marks.iter().map(|m| m.2).sum(),
            }
        };
        Ok(Some(timing))
    }

    /// Records the chain over `picture` (RGBA8, [`gpu::PICTURE_USAGE`]) in
    /// place: copied into the chain's targets, filtered, copied back. A
    /// history step runs over `picture` itself (the targets are copied back
    /// before it and again after it where filters follow). GPU times are
    /// marked "{stage} upload", "{stage}: {filter}", "{stage} readback".
    pub fn record(
        &mut self,
        ctx: &Context,
        fr: &mut FrameRecorder<'_, '_>,
        picture: &Image,
        stage: &str,
    ) -> Result<()> {
        if self.dispatches.is_empty() {
            return Ok(());
        }
        let slot = fr.slot();
        self.prepare(ctx, slot, picture.width, picture.height)?;
        if self.labels.as_ref().is_none_or(|l| l.stage != stage) {
            self.labels = Some(self.stage_labels(stage));
        }
        let labels = self.labels.as_ref().expect("made");
        let t = self.targets[slot].as_ref().expect("prepared");
        if let Some(input) = &t.input {
            // History steps compare the chain's input with the last frame's.
            input.record_copy(fr, picture);
        }
        t.upload(fr, picture, 0);
        if self.marks {
            fr.mark(labels.upload.clone(), 0);
        }
        let fragment = self.path == ExecPath::Fragment;
        let (read, write) = if fragment {
            (Access::FragmentRead, Access::ColorAttachmentWrite)
        } else {
            (Access::ComputeRead, Access::ComputeWrite)
        };
        let mut cur = 0;
        // Whether `picture` holds the latest result (after a history step).
        let mut in_picture = false;
        for (d, label) in self.dispatches.iter().zip(&labels.dispatches) {
            let pass = &self.passes[d.pass];
            if let Some(k) = d.block {
                let pyramid = self.pyramid.as_ref().expect("made with blocks");
                if let Storage::Buffers { ping, views } = &t.storage {
                    // The picture stays in the chain's buffers.
                    if in_picture {
                        t.upload(fr, picture, cur);
                        in_picture = false;
                    }
                    let size = (t.width, t.height, t.stride);
                    self.blocks[k].record_buffers(ctx, pyramid, fr, ping, views, cur, size)?;
                    cur = 1 - cur;
                } else {
                    if !in_picture {
                        t.download(fr, cur, picture);
                        in_picture = true;
                    }
                    self.blocks[k].record(ctx, pyramid, fr, picture, stage)?;
                }
                if self.marks {
                    fr.mark(label.clone(), 1);
                }
                continue;
            }
            if let Some(k) = d.history {
                if !in_picture {
                    t.download(fr, cur, picture);
                    in_picture = true;
                }
                let input = t.input.as_ref().expect("made with history steps");
                let temporal = self.temporal.as_ref().expect("made with history steps");
                let params = [pass.step.params[0], pass.step.params[1]];
                self.histories[k].record(ctx, temporal, fr, picture, input, params)?;
                if self.marks {
                    fr.mark(label.clone(), 1);
                }
                continue;
            }
            if in_picture {
                t.upload(fr, picture, cur);
                in_picture = false;
            }
            let other = 1 - cur;
            match &t.storage {
                Storage::Buffers { ping, .. } => self.dispatch_buffers(fr, t, ping, d, cur),
                Storage::Images(ping) => {
                    let push = self.push_block(t, pass);
                    // A one-pass iteration reads its input as src_at: no copy.
                    let copies_original = pass.step.filter.passes(&pass.step.params) > 1;
                    if pass.step.filter.original {
                        if pass.subpass == 0 && copies_original {
                            fr.image(&ping[cur], Access::TransferRead);
                            fr.image_discard(&ping[2], Access::TransferWrite);
                            fr.rec().blit(&ping[cur], &ping[2]);
                        }
                        fr.image(&ping[2], read);
                    }
                    fr.image(&ping[cur], read);
                    fr.image_discard(&ping[other], write);
                    let rec = fr.rec();
                    rec.bind(&self.pipelines[d.pipeline], t.sets[cur]);
                    rec.push_constants(&self.layout, &push);
                    if fragment {
                        rec.draw_fullscreen(&ping[other]);
                    } else {
                        rec.dispatch(
                            t.width.div_ceil(IMAGE_BLOCK.0),
                            t.height.div_ceil(IMAGE_BLOCK.1),
                        );
                    }
                }
            }
            if self.marks {
                fr.mark(label.clone(), d.count);
            }
            cur = other;
        }
        if !in_picture {
            t.download(fr, cur, picture);
        }
        if self.marks {
            fr.mark(labels.readback.clone(), 0);
        }
        Ok(())
    }

    fn stage_labels(&self, stage: &str) -> StageLabels {
        let dispatches = self
            .dispatches
            .iter()
            .map(|d| {
                let step = &self.passes[d.pass].step;
                let name = &step.filter.name;
                Label::from(match d.block {
                    Some(_) => format!("{stage}: {name} at {}", step.scale),
                    None => format!("{stage}: {name}"),
                })
            })
            .collect();
        StageLabels {
            stage: stage.to_string(),
            upload: format!("{stage} upload").into(),
            dispatches,
            readback: format!("{stage} readback").into(),
        }
    }

    /// One dispatch of the compute-buffer path: target `cur` to 1 - cur.
    fn dispatch_buffers(
        &self,
        fr: &mut FrameRecorder<'_, '_>,
        t: &Targets,
        ping: &[Buffer],
        d: &Dispatch,
        cur: usize,
    ) {
        let pass = &self.passes[d.pass];
        let other = 1 - cur;
        // A one-pass iteration reads its input as src_at: no copy.
        let copies_original = pass.step.filter.passes(&pass.step.params) > 1;
        if pass.step.filter.original {
            if pass.subpass == 0 && copies_original {
                fr.buffer(&ping[cur], Access::TransferRead);
                fr.buffer(&ping[2], Access::TransferWrite);
                fr.rec().copy_buffer(&ping[cur], &ping[2], ping[2].size());
            }
            fr.buffer(&ping[2], Access::ComputeRead);
        }
        fr.buffer(&ping[cur], Access::ComputeRead);
        fr.buffer(&ping[other], Access::ComputeWrite);
        let push = self.push_block(t, pass);
        let rec = fr.rec();
        rec.bind(&self.pipelines[d.pipeline], t.sets[cur]);
        rec.push_constants(&self.layout, &push);
        rec.dispatch(
            t.width.div_ceil(BUFFER_BLOCK.0),
            t.height.div_ceil(BUFFER_BLOCK.1),
        );
    }

    /// Runs the chain on the compute-buffer path straight from `src`, a
    /// packed `width`x`height` picture in this path's layout (a pyramid
    /// block's small picture): a buffer copy in, no image on either side.
    /// Returns the target that holds the result ([`FilterChain::packed_target`]),
    /// or None where the chain needs its picture as an image (history
    /// steps, blocks) or runs on another path (a block's chain never does).
    pub(super) fn record_packed(
        &mut self,
        ctx: &Context,
        fr: &mut FrameRecorder<'_, '_>,
        src: &Buffer,
        width: u32,
        height: u32,
    ) -> Result<Option<usize>> {
        let direct = self.path == ExecPath::ComputeBuffer
            && self.histories.is_empty()
            && self.blocks.is_empty();
        if !direct || self.dispatches.is_empty() {
            return Ok(None);
        }
        let slot = fr.slot();
        self.prepare(ctx, slot, width, height)?;
        let t = self.targets[slot].as_ref().expect("prepared");
        let Storage::Buffers { ping, .. } = &t.storage else {
            return Ok(None);
        };
        fr.buffer(src, Access::TransferRead);
        fr.buffer(&ping[0], Access::TransferWrite);
        fr.rec()
            .copy_buffer(src, &ping[0], src.size().min(ping[0].size()));
        let mut cur = 0;
        for d in &self.dispatches {
            self.dispatch_buffers(fr, t, ping, d, cur);
            cur = 1 - cur;
        }
        Ok(Some(cur))
    }

    /// Target `k` of the frame slot's compute-buffer storage, and its view of
    /// a pixel per texel (R32_UINT).
    pub(super) fn packed_target(&self, slot: usize, k: usize) -> Option<(&Buffer, &BufferView)> {
        match &self.targets.get(slot)?.as_ref()?.storage {
            Storage::Buffers { ping, views } => Some((&ping[k], &views[2 + k])),
            Storage::Images(_) => None,
        }
    }

    /// Creates the slot's size-dependent resources.
    fn prepare(&mut self, ctx: &Context, slot: usize, width: u32, height: u32) -> Result<()> {
        if self.targets.len() <= slot {
            self.targets.resize_with(slot + 1, || None);
        }
        if let Some(t) = &self.targets[slot] {
            if t.width == width && t.height == height {
                return Ok(());
            }
        }
        if self.path == ExecPath::ComputeBuffer && self.auto && !buffers_fit(ctx, width, height) {
            // A photo of 35 Mpx is more than lavapipe's 128 MiB storage
            // buffers hold: the same steps on images, from here on (what
            // the old chain made is released once its frames are done).
            let steps = std::mem::take(&mut self.steps);
            let images =
                FilterChain::from_steps(ctx, &steps, self.precision, PathChoice::ComputeImage)?;
            let (marks, round_trip) = (self.marks, self.round_trip.take());
            *self = FilterChain {
                marks,
                round_trip,
                auto: true,
                ..images
            };
            return self.prepare(ctx, slot, width, height);
        }
        // A new size: the old targets are released once the frames still
        // running with them have finished.
        self.targets[slot] = None;
        self.targets[slot] = Some(self.create_targets(ctx, width, height)?);
        Ok(())
    }

    fn create_targets(&self, ctx: &Context, width: u32, height: u32) -> Result<Targets> {
        let stride = match self.path {
            // Rows padded to whole workgroups, so no invocation needs a
            // bounds check before its stores.
            ExecPath::ComputeBuffer => width.div_ceil(BUFFER_BLOCK.0) * BUFFER_BLOCK.0,
            _ => width,
        };
        if self.path == ExecPath::ComputeBuffer && !buffers_fit(ctx, width, height) {
            return Err(FilterError::Unsupported(format!(
                "{width}x{height} exceeds the texel/storage buffer limits of {}; use --path compute-image",
                ctx.info().name
            )));
        }
        let mut t = Targets {
            width,
            height,
            stride,
            storage: match self.path {
                ExecPath::ComputeBuffer => Storage::Buffers {
                    ping: Vec::new(),
                    views: Vec::new(),
                },
                _ => Storage::Images(Vec::new()),
            },
            pool: None,
            sets: Vec::new(),
            input: None,
        };
        if !self.histories.is_empty() {
            t.input = Some(ChainInput::new(ctx, width, height)?);
        }
        // On error everything made so far goes with the half-made targets.
        self.fill_targets(ctx, &mut t)?;
        Ok(t)
    }

    fn fill_targets(&self, ctx: &Context, t: &mut Targets) -> Result<()> {
        let usage_t = vk::BufferUsageFlags::TRANSFER_SRC | vk::BufferUsageFlags::TRANSFER_DST;
        let format = format_of(self.precision);
        let pool_sizes: &[(vk::DescriptorType, u32)] = match self.path {
            ExecPath::ComputeImage => &[
                (vk::DescriptorType::COMBINED_IMAGE_SAMPLER, 4),
                (vk::DescriptorType::STORAGE_IMAGE, 2),
            ],
            ExecPath::ComputeBuffer => &[
                (vk::DescriptorType::UNIFORM_TEXEL_BUFFER, 6),
                (vk::DescriptorType::STORAGE_BUFFER, 2),
            ],
            ExecPath::Fragment => &[(vk::DescriptorType::COMBINED_IMAGE_SAMPLER, 4)],
        };
        let pool = t
            .pool
            .insert(ctx.create_descriptor_pool("filter sets", 2, pool_sizes)?);
        match &mut t.storage {
            Storage::Buffers { ping, views } => {
                let usage = vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER
                    | vk::BufferUsageFlags::STORAGE_BUFFER
                    | usage_t;
                // Whole workgroups of rows too: the last ones store padding.
                let padded_rows = t.height.div_ceil(BUFFER_BLOCK.1) * BUFFER_BLOCK.1;
                let ping_bytes = t.stride as u64 * padded_rows as u64 * 4;
                // Two ping-pong buffers and the iteration's input.
                for k in 0..3 {
                    ping.push(ctx.create_buffer(
                        &format!("ping-pong buffer {k}"),
                        ping_bytes,
                        usage,
                        MemoryLocation::GpuOnly,
                    )?);
                }
                // views[k]: ping-pong buffer k, four pixels per texel (the
                // rows the passes load). views[2 + k]: buffer k, a pixel per
                // texel: a lane fetching one pixel loads a word, not four
                // and a pick.
                for (k, buffer) in ping[..2].iter().enumerate() {
                    views.push(ctx.create_texel_view(
                        &format!("ping-pong buffer {k} texels"),
                        buffer,
                        vk::Format::R32G32B32A32_UINT,
                    )?);
                }
                for (k, buffer) in ping.iter().enumerate() {
                    views.push(ctx.create_texel_view(
                        &format!("ping-pong buffer {k} pixels"),
                        buffer,
                        vk::Format::R32_UINT,
                    )?);
                }
                for k in 0..2 {
                    t.sets.push(ctx.create_descriptor_set(
                        &format!("{k}->{}", 1 - k),
                        pool,
                        &self.layout,
                        &[
                            Binding::TexelBuffer(&views[k]),
                            Binding::StorageBuffer(&ping[1 - k]),
                            Binding::TexelBuffer(&views[2 + k]),
                            Binding::TexelBuffer(&views[4]),
                        ],
                    )?);
                }
            }
            Storage::Images(ping) => {
                let work = if self.path == ExecPath::Fragment {
                    vk::ImageUsageFlags::COLOR_ATTACHMENT
                } else {
                    vk::ImageUsageFlags::STORAGE
                };
                let usage = work
                    | vk::ImageUsageFlags::SAMPLED
                    | vk::ImageUsageFlags::TRANSFER_SRC
                    | vk::ImageUsageFlags::TRANSFER_DST;
                // Two ping-pong images and the iteration's input.
                for k in 0..3 {
                    ping.push(ctx.create_image(
                        &format!("ping-pong image {k}"),
                        t.width,
                        t.height,
                        format,
                        usage,
                    )?);
                }
                let read_layout = if self.path == ExecPath::Fragment {
                    Access::FragmentRead.layout()
                } else {
                    Access::ComputeRead.layout()
                };
                for k in 0..2 {
                    let name = format!("{k}->{}", 1 - k);
                    let sampled = Binding::Sampled(&ping[k], read_layout);
                    let orig = Binding::Sampled(&ping[2], read_layout);
                    t.sets.push(if self.path == ExecPath::Fragment {
                        ctx.create_descriptor_set(&name, pool, &self.layout, &[sampled, orig])?
                    } else {
                        ctx.create_descriptor_set(
                            &name,
                            pool,
                            &self.layout,
                            &[sampled, Binding::StorageImage(&ping[1 - k]), orig],
                        )?
                    });
                }
            }
        }
        Ok(())
    }

    fn push_block(&self, t: &Targets, pass: &Pass) -> [u8; PUSH_BYTES as usize] {
        let mut b = [0u8; PUSH_BYTES as usize];
        let exact8 = (self.precision == Precision::Rgba8) as i32;
        let ints = [
            t.width as i32,
            t.height as i32,
            t.stride as i32,
            pass.iteration as i32,
            exact8,
            pass.subpass as i32,
        ];
        for (i, v) in ints.iter().enumerate() {
            b[i * 4..i * 4 + 4].copy_from_slice(&v.to_le_bytes());
        }
        for (i, v) in pass.step.params.iter().enumerate() {
            b[32 + i * 4..36 + i * 4].copy_from_slice(&v.to_le_bytes());
        }
        b
    }
}

/// Whether the compute-buffer path's packed buffers for a `width`x`height`
/// frame (rows padded to whole workgroups) are within the device's texel
/// and storage buffer limits.
fn buffers_fit(ctx: &Context, width: u32, height: u32) -> bool {
    let info = ctx.info();
    let stride = width.div_ceil(BUFFER_BLOCK.0) as u64 * BUFFER_BLOCK.0 as u64;
    let padded = stride * height.div_ceil(BUFFER_BLOCK.1) as u64 * BUFFER_BLOCK.1 as u64;
    padded <= info.max_texel_buffer_elements as u64
        && padded * 4 <= info.max_storage_buffer_range as u64
}

/// A filter pipeline: (filter, fused pair, subpass, variant, radius, hands
/// on). These but the fused pair are the shaders' specialization constants
/// NPR_SUBPASS, NPR_VARIANT, NPR_RADIUS and NPR_HANDS_ON, so a multi-pass
/// filter gets one pipeline per pass, a filter with `variant_by` one per
/// option, with the rest folded away, a separable one its tap loops
/// unrolled, and an `encodes_once` one's last pass a pipeline for the
/// iterations that hand their encoding on.
type PipelineKey = (&'static str, bool, u32, u32, u32, bool);

/// The modules of a filter's pipeline on `path`: its own, and on the
/// fragment path the full-screen vertex shader before it.
fn pipeline_modules(
    path: ExecPath,
    filter: &str,
    fused: bool,
) -> Vec<(String, Option<&'static [u8]>)> {
    let suffix = if fused {
        "compute_buffer2"
    } else {
        path.shader_suffix()
    };
    let mut names = vec![format!("{filter}.{suffix}")];
    if path == ExecPath::Fragment {
        names.insert(0, "fullscreen.vert".into());
    }
    names
        .into_iter()
        .map(|n| {
            let m = shaders::spirv(&n);
            (n, m)
        })
        .collect()
}

fn build_pipeline(
    ctx: &Context,
    path: ExecPath,
    layout: &PipelineLayout,
    filter: &str,
    format: vk::Format,
    fused: bool,
    spec: &[u32],
) -> gpu::Result<Pipeline> {
    let mut modules = Vec::new();
    for (n, m) in pipeline_modules(path, filter, fused) {
        modules.push(m.ok_or(gpu::GpuError::MissingShader(n))?);
    }
    let name = format!("{filter} ({})", path.name());
    Ok(match path {
        ExecPath::Fragment => {
            ctx.create_fullscreen_pipeline(&name, layout, modules[0], modules[1], format, spec)?
        }
        _ => ctx.create_compute_pipeline(&name, layout, modules[0], spec)?,
    })
}
