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
//! Everything size-dependent (targets, staging, descriptor sets, the recorded
//! command buffer) is built once per frame size; a frame only copies pixels
//! in, resubmits the recorded commands and copies pixels out.

use crate::frame::Frame;
use crate::gpu::{
    self, vk, Access, Barrier, Binding, Buffer, BufferView, CommandStream, Context, DescriptorPool,
    Image, MemoryLocation, Pipeline, PipelineLayout, TimestampPool,
};
use crate::shaders;
use crate::style::{Precision, Step, Style};

/// Which execution path to use; `Auto` picks per device.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PathChoice {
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
}

/// One dispatch or draw: `count` consecutive passes (2 where the
/// compute-buffer path fuses two iterations of a step in registers).
#[derive(Clone, Copy, Debug)]
struct Dispatch {
    /// Index of the first pass.
    pass: usize,
    count: u32,
    /// Index of the pipeline in the chain's list.
    pipeline: usize,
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
const BUFFER_BLOCK: (u32, u32) = (8 * 8, 16 * 2);
const IMAGE_BLOCK: (u32, u32) = (16, 16);
const PUSH_BYTES: u32 = 96;

/// The size-dependent part.
struct Targets {
    width: u32,
    height: u32,
    stride: u32,
    staging: Buffer,
    readback: Buffer,
    storage: Storage,
    pool: DescriptorPool,
    /// `sets[k]` reads target k and writes target 1-k.
    sets: [vk::DescriptorSet; 2],
    stream: CommandStream,
    timestamps: TimestampPool,
}

enum Storage {
    Images {
        ping: [Image; 2],
        io: Option<Image>,
    },
    Buffers {
        ping: [Buffer; 2],
        views: [BufferView; 2],
    },
}

pub struct FilterChain {
    path: ExecPath,
    precision: Precision,
    layout: PipelineLayout,
    pipelines: Vec<Pipeline>,
    /// (filter, fused) of each pipeline.
    keys: Vec<(&'static str, bool)>,
    passes: Vec<Pass>,
    dispatches: Vec<Dispatch>,
    targets: Option<Targets>,
    timed: bool,
}

fn format_of(p: Precision) -> vk::Format {
    match p {
        Precision::Rgba8 => vk::Format::R8G8B8A8_UNORM,
        Precision::Rgba16f => vk::Format::R16G16B16A16_SFLOAT,
    }
}

impl FilterChain {
    /// Builds the pipelines for the style's passes (pre, then post: with no
    /// objects the composite is the pre-filtered frame).
    pub fn new(ctx: &Context, style: &Style, choice: PathChoice) -> Result<FilterChain> {
        let steps: Vec<Step> = style.pre.iter().chain(&style.post).cloned().collect();
        Self::from_steps(ctx, &steps, style.precision, choice)
    }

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
            ExecPath::ComputeImage => (
                &[
                    vk::DescriptorType::COMBINED_IMAGE_SAMPLER,
                    vk::DescriptorType::STORAGE_IMAGE,
                ],
                vk::ShaderStageFlags::COMPUTE,
            ),
            ExecPath::ComputeBuffer => (
                &[
                    vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
                    vk::DescriptorType::STORAGE_BUFFER,
                ],
                vk::ShaderStageFlags::COMPUTE,
            ),
            ExecPath::Fragment => (
                &[vk::DescriptorType::COMBINED_IMAGE_SAMPLER],
                vk::ShaderStageFlags::FRAGMENT,
            ),
        };
        let layout = ctx.create_pipeline_layout(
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
            targets: None,
            timed: info.timestamps,
        };
        if let Err(e) = chain.plan(ctx, steps, Vec::new()) {
            chain.destroy(ctx);
            return Err(e);
        }
        Ok(chain)
    }

    /// The same chain with new steps (same precision and path), keeping the
    /// pipelines it already has: a key press in `live` compiles at most the
    /// filters that were not in the chain before.
    pub fn rebuild(mut self, ctx: &Context, steps: &[Step]) -> Result<FilterChain> {
        if let Some(t) = self.targets.take() {
            destroy_targets(ctx, t);
        }
        let old: Vec<((&'static str, bool), Pipeline)> = std::mem::take(&mut self.keys)
            .into_iter()
            .zip(std::mem::take(&mut self.pipelines))
            .collect();
        self.passes.clear();
        self.dispatches.clear();
        if let Err(e) = self.plan(ctx, steps, old) {
            self.destroy(ctx);
            return Err(e);
        }
        Ok(self)
    }

    /// Lays out the dispatches for `steps` and builds the pipelines they
    /// need (in parallel: pipeline compilation dominates start-up on
    /// lavapipe), taking what it can from `reuse` and destroying the rest.
    fn plan(
        &mut self,
        ctx: &Context,
        steps: &[Step],
        reuse: Vec<((&'static str, bool), Pipeline)>,
    ) -> Result<()> {
        let path = self.path;
        for step in steps {
            let mut left = step.iterations;
            while left > 0 {
                let fused = path == ExecPath::ComputeBuffer && left >= 2;
                let key = (step.filter.name, fused);
                let pipeline = match self.keys.iter().position(|k| *k == key) {
                    Some(i) => i,
                    None => {
                        self.keys.push(key);
                        self.keys.len() - 1
                    }
                };
                let count = if fused { 2 } else { 1 };
                self.dispatches.push(Dispatch {
                    pass: self.passes.len(),
                    count,
                    pipeline,
                });
                for _ in 0..count {
                    let iteration = step.iterations - left;
                    self.passes.push(Pass {
                        step: step.clone(),
                        iteration,
                    });
                    left -= 1;
                }
            }
        }
        let mut reuse: Vec<Option<((&'static str, bool), Pipeline)>> =
            reuse.into_iter().map(Some).collect();
        let mut slots: Vec<Option<Pipeline>> = self
            .keys
            .iter()
            .map(|k| {
                reuse
                    .iter_mut()
                    .find(|r| r.as_ref().is_some_and(|(rk, _)| rk == k))
                    .and_then(|r| r.take())
                    .map(|(_, p)| p)
            })
            .collect();
        for (_, p) in reuse.into_iter().flatten() {
            ctx.destroy_pipeline(p);
        }
        let format = format_of(self.precision);
        let missing: Vec<usize> = (0..slots.len()).filter(|i| slots[*i].is_none()).collect();
        let (layout, keys) = (&self.layout, &self.keys);
        let built = ctx.build_pipelines(&missing, |&i| {
            let (name, fused) = keys[i];
            build_pipeline(ctx, path, layout, name, format, fused)
        });
        match built {
            Ok(made) => {
                for (i, p) in missing.into_iter().zip(made) {
                    slots[i] = Some(p);
                }
            }
            Err(e) => {
                for p in slots.into_iter().flatten() {
                    ctx.destroy_pipeline(p);
                }
                self.keys.clear();
                return Err(e.into());
            }
        }
        self.pipelines = slots.into_iter().map(|p| p.expect("built")).collect();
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

    /// Filters one frame: upload, every pass, read back into `output`.
    pub fn run(&mut self, ctx: &Context, input: &Frame, output: &mut Frame) -> Result<()> {
        self.prepare(ctx, input.width, input.height)?;
        let t = self.targets.as_mut().unwrap();
        let row = input.width as usize * 4;
        let stride_bytes = t.stride as usize * 4;
        {
            let staging = t.staging.mapped_mut().expect("staging is host-visible");
            for (y, src) in input.rgba.chunks_exact(row).enumerate() {
                staging[y * stride_bytes..y * stride_bytes + row].copy_from_slice(src);
            }
        }
        ctx.submit(&t.stream)?;
        ctx.wait(&t.stream)?;
        if output.width != input.width || output.height != input.height {
            *output = Frame::new(input.width, input.height);
        }
        let readback = t.readback.mapped().expect("readback is host-visible");
        for (y, dst) in output.rgba.chunks_exact_mut(row).enumerate() {
            dst.copy_from_slice(&readback[y * stride_bytes..y * stride_bytes + row]);
        }
        Ok(())
    }

    /// GPU times of the last frame (`None` where the device has no timestamps).
    pub fn last_timing(&self, ctx: &Context) -> Result<Option<FrameTiming>> {
        let Some(t) = &self.targets else {
            return Ok(None);
        };
        if !self.timed {
            return Ok(None);
        }
        let n = self.dispatches.len();
        let ts = ctx.read_timestamps_ms(&t.timestamps, n as u32 + 3)?;
        // A fused dispatch counts as its passes, each half of its time.
        let pass_ms = self
            .dispatches
            .iter()
            .enumerate()
            .flat_map(|(i, d)| {
                std::iter::repeat_n((ts[i + 2] - ts[i + 1]) / d.count as f64, d.count as usize)
            })
            .collect();
        Ok(Some(FrameTiming {
            upload_ms: ts[1] - ts[0],
            pass_ms,
            readback_ms: ts[n + 2] - ts[n + 1],
            total_ms: ts[n + 2] - ts[0],
        }))
    }

    /// Creates size-dependent resources and records the frame's commands.
    fn prepare(&mut self, ctx: &Context, width: u32, height: u32) -> Result<()> {
        if let Some(t) = &self.targets {
            if t.width == width && t.height == height {
                return Ok(());
            }
        }
        if let Some(t) = self.targets.take() {
            destroy_targets(ctx, t);
        }
        let targets = self.create_targets(ctx, width, height)?;
        self.targets = Some(targets);
        let recorded = self.record(ctx);
        if recorded.is_err() {
            if let Some(t) = self.targets.take() {
                destroy_targets(ctx, t);
            }
        }
        recorded
    }

    fn create_targets(&self, ctx: &Context, width: u32, height: u32) -> Result<Targets> {
        let stride = match self.path {
            // Rows padded to whole workgroups, so no invocation needs a
            // bounds check before its stores.
            ExecPath::ComputeBuffer => width.div_ceil(BUFFER_BLOCK.0) * BUFFER_BLOCK.0,
            _ => width,
        };
        let bytes = stride as u64 * height as u64 * 4;
        if self.path == ExecPath::ComputeBuffer {
            let info = ctx.info();
            let padded =
                stride as u64 * height.div_ceil(BUFFER_BLOCK.1) as u64 * BUFFER_BLOCK.1 as u64;
            if padded / 4 > info.max_texel_buffer_elements as u64
                || padded * 4 > info.max_storage_buffer_range as u64
            {
                return Err(FilterError::Unsupported(format!(
                    "{width}x{height} exceeds the texel/storage buffer limits of {}; use --path compute-image",
                    info.name
                )));
            }
        }
        // Built step by step; on error everything made so far is destroyed.
        let mut made = Partial::default();
        let r = self.fill_targets(ctx, width, height, stride, bytes, &mut made);
        match r {
            Ok(t) => Ok(t),
            Err(e) => {
                made.destroy(ctx);
                Err(e)
            }
        }
    }

    fn fill_targets(
        &self,
        ctx: &Context,
        width: u32,
        height: u32,
        stride: u32,
        bytes: u64,
        made: &mut Partial,
    ) -> Result<Targets> {
        let usage_t = vk::BufferUsageFlags::TRANSFER_SRC | vk::BufferUsageFlags::TRANSFER_DST;
        made.buffers.push(ctx.create_buffer(
            "staging (upload)",
            bytes,
            usage_t,
            MemoryLocation::CpuToGpu,
        )?);
        made.buffers.push(ctx.create_buffer(
            "readback",
            bytes,
            usage_t,
            MemoryLocation::GpuToCpu,
        )?);
        let format = format_of(self.precision);
        let pool_sizes: &[(vk::DescriptorType, u32)] = match self.path {
            ExecPath::ComputeImage => &[
                (vk::DescriptorType::COMBINED_IMAGE_SAMPLER, 2),
                (vk::DescriptorType::STORAGE_IMAGE, 2),
            ],
            ExecPath::ComputeBuffer => &[
                (vk::DescriptorType::UNIFORM_TEXEL_BUFFER, 2),
                (vk::DescriptorType::STORAGE_BUFFER, 2),
            ],
            ExecPath::Fragment => &[(vk::DescriptorType::COMBINED_IMAGE_SAMPLER, 2)],
        };
        made.pool = Some(ctx.create_descriptor_pool("filter sets", 2, pool_sizes)?);
        let pool = made.pool.as_ref().unwrap();
        let sets = match self.path {
            ExecPath::ComputeBuffer => {
                let usage = vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER
                    | vk::BufferUsageFlags::STORAGE_BUFFER
                    | usage_t;
                // Whole workgroups of rows too: the last ones store padding.
                let padded_rows = height.div_ceil(BUFFER_BLOCK.1) * BUFFER_BLOCK.1;
                let ping_bytes = stride as u64 * padded_rows as u64 * 4;
                for k in 0..2 {
                    let b = ctx.create_buffer(
                        &format!("ping-pong buffer {k}"),
                        ping_bytes,
                        usage,
                        MemoryLocation::GpuOnly,
                    )?;
                    made.buffers.push(b);
                    let view = ctx.create_texel_view(
                        &format!("ping-pong buffer {k} texels"),
                        made.buffers.last().unwrap(),
                        vk::Format::R32G32B32A32_UINT,
                    )?;
                    made.views.push(view);
                }
                let (b, v) = (&made.buffers[2..4], &made.views);
                [
                    ctx.create_descriptor_set(
                        "0->1",
                        pool,
                        &self.layout,
                        &[Binding::TexelBuffer(&v[0]), Binding::StorageBuffer(&b[1])],
                    )?,
                    ctx.create_descriptor_set(
                        "1->0",
                        pool,
                        &self.layout,
                        &[Binding::TexelBuffer(&v[1]), Binding::StorageBuffer(&b[0])],
                    )?,
                ]
            }
            ExecPath::ComputeImage | ExecPath::Fragment => {
                let work = if self.path == ExecPath::Fragment {
                    vk::ImageUsageFlags::COLOR_ATTACHMENT
                } else {
                    vk::ImageUsageFlags::STORAGE
                };
                let usage = work
                    | vk::ImageUsageFlags::SAMPLED
                    | vk::ImageUsageFlags::TRANSFER_SRC
                    | vk::ImageUsageFlags::TRANSFER_DST;
                for k in 0..2 {
                    made.images.push(ctx.create_image(
                        &format!("ping-pong image {k}"),
                        width,
                        height,
                        format,
                        usage,
                    )?);
                }
                if self.precision != Precision::Rgba8 {
                    // 8-bit pixels cross the bus; a blit converts to and from half floats.
                    let io_usage =
                        vk::ImageUsageFlags::TRANSFER_SRC | vk::ImageUsageFlags::TRANSFER_DST;
                    made.images.push(ctx.create_image(
                        "rgba8 io image",
                        width,
                        height,
                        vk::Format::R8G8B8A8_UNORM,
                        io_usage,
                    )?);
                }
                let read_layout = if self.path == ExecPath::Fragment {
                    Access::FragmentRead.layout()
                } else {
                    Access::ComputeRead.layout()
                };
                let i = &made.images;
                let set = |k: usize| -> gpu::Result<vk::DescriptorSet> {
                    let name = format!("{k}->{}", 1 - k);
                    if self.path == ExecPath::Fragment {
                        ctx.create_descriptor_set(
                            &name,
                            pool,
                            &self.layout,
                            &[Binding::Sampled(&i[k], read_layout)],
                        )
                    } else {
                        ctx.create_descriptor_set(
                            &name,
                            pool,
                            &self.layout,
                            &[
                                Binding::Sampled(&i[k], read_layout),
                                Binding::StorageImage(&i[1 - k]),
                            ],
                        )
                    }
                };
                [set(0)?, set(1)?]
            }
        };
        made.stream = Some(ctx.create_stream("filter frame")?);
        made.timestamps =
            Some(ctx.create_timestamps("filter timestamps", self.dispatches.len() as u32 + 3)?);

        let mut buffers = std::mem::take(&mut made.buffers).into_iter();
        let staging = buffers.next().unwrap();
        let readback = buffers.next().unwrap();
        let storage = match self.path {
            ExecPath::ComputeBuffer => {
                let mut views = std::mem::take(&mut made.views).into_iter();
                Storage::Buffers {
                    ping: [buffers.next().unwrap(), buffers.next().unwrap()],
                    views: [views.next().unwrap(), views.next().unwrap()],
                }
            }
            _ => {
                let mut images = std::mem::take(&mut made.images).into_iter();
                Storage::Images {
                    ping: [images.next().unwrap(), images.next().unwrap()],
                    io: images.next(),
                }
            }
        };
        Ok(Targets {
            width,
            height,
            stride,
            staging,
            readback,
            storage,
            pool: made.pool.take().unwrap(),
            sets,
            stream: made.stream.take().unwrap(),
            timestamps: made.timestamps.take().unwrap(),
        })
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
        ];
        for (i, v) in ints.iter().enumerate() {
            b[i * 4..i * 4 + 4].copy_from_slice(&v.to_le_bytes());
        }
        for (i, v) in pass.step.params.iter().enumerate() {
            b[32 + i * 4..36 + i * 4].copy_from_slice(&v.to_le_bytes());
        }
        b
    }

    /// Records the whole frame once; every frame resubmits it.
    fn record(&mut self, ctx: &Context) -> Result<()> {
        let targets = self.targets.take().unwrap();
        let r = ctx.record(&targets.stream, |rec| {
            let t = &targets;
            rec.reset_timestamps(&t.timestamps);
            rec.timestamp(&t.timestamps, 0);
            match &t.storage {
                Storage::Buffers { ping, .. } => {
                    let bytes = t.staging.size();
                    // The previous frame's passes and readback are done
                    // (fence), but the device must order them before this
                    // frame's overwrite of buffer 0 (WAR).
                    rec.barrier(&[Barrier::Memory {
                        from: &[Access::AnyPrevious],
                        to: &[Access::TransferWrite],
                    }]);
                    rec.copy_buffer(&t.staging, &ping[0], bytes);
                    rec.timestamp(&t.timestamps, 1);
                    let mut last = Access::TransferWrite;
                    let mut cur = 0;
                    for (i, d) in self.dispatches.iter().enumerate() {
                        let pass = &self.passes[d.pass];
                        // One global barrier orders the previous pass' write
                        // before this pass' reads (RAW) and its reads before
                        // this pass' writes (WAR).
                        let from: &[Access] = if last == Access::TransferWrite {
                            &[Access::TransferWrite]
                        } else {
                            &[Access::ComputeRead, Access::ComputeWrite]
                        };
                        rec.barrier(&[Barrier::Memory {
                            from,
                            to: &[Access::ComputeRead, Access::ComputeWrite],
                        }]);
                        rec.bind(&self.pipelines[d.pipeline], t.sets[cur]);
                        rec.push_constants(&self.layout, &self.push_block(t, pass));
                        rec.dispatch(
                            t.width.div_ceil(BUFFER_BLOCK.0),
                            t.height.div_ceil(BUFFER_BLOCK.1),
                        );
                        rec.timestamp(&t.timestamps, i as u32 + 2);
                        last = Access::ComputeWrite;
                        cur = 1 - cur;
                    }
                    rec.barrier(&[Barrier::Memory {
                        from: &[last],
                        to: &[Access::TransferRead],
                    }]);
                    rec.copy_buffer(&ping[cur], &t.readback, bytes);
                }
                Storage::Images { ping, io } => {
                    let fragment = self.path == ExecPath::Fragment;
                    let (read, write) = if fragment {
                        (Access::FragmentRead, Access::ColorAttachmentWrite)
                    } else {
                        (Access::ComputeRead, Access::ComputeWrite)
                    };
                    // Frame start: both targets' old contents are discarded.
                    rec.barrier(&[
                        Barrier::Image {
                            image: &ping[0],
                            from: &[Access::AnyPrevious],
                            to: &[Access::TransferWrite],
                        },
                        Barrier::Image {
                            image: &ping[1],
                            from: &[Access::AnyPrevious],
                            to: &[write],
                        },
                    ]);
                    let mut last = [Access::TransferWrite, write];
                    if let Some(io) = io {
                        rec.barrier(&[Barrier::Image {
                            image: io,
                            from: &[Access::AnyPrevious],
                            to: &[Access::TransferWrite],
                        }]);
                        rec.copy_buffer_to_image(&t.staging, io, t.stride);
                        rec.barrier(&[Barrier::Image {
                            image: io,
                            from: &[Access::TransferWrite],
                            to: &[Access::TransferRead],
                        }]);
                        rec.blit(io, &ping[0]);
                    } else {
                        rec.copy_buffer_to_image(&t.staging, &ping[0], t.stride);
                    }
                    rec.timestamp(&t.timestamps, 1);
                    let mut cur = 0;
                    for (i, d) in self.dispatches.iter().enumerate() {
                        let pass = &self.passes[d.pass];
                        let other = 1 - cur;
                        let mut barriers = Vec::with_capacity(2);
                        if last[cur] != read {
                            barriers.push(Barrier::Image {
                                image: &ping[cur],
                                from: std::slice::from_ref(&last[cur]),
                                to: std::slice::from_ref(&read),
                            });
                        }
                        // The target was read by the previous pass (WAR) or
                        // written two passes ago; either way order it.
                        barriers.push(Barrier::Image {
                            image: &ping[other],
                            from: std::slice::from_ref(&last[other]),
                            to: std::slice::from_ref(&write),
                        });
                        rec.barrier(&barriers);
                        rec.bind(&self.pipelines[d.pipeline], t.sets[cur]);
                        rec.push_constants(&self.layout, &self.push_block(t, pass));
                        if fragment {
                            rec.draw_fullscreen(&ping[other]);
                        } else {
                            rec.dispatch(
                                t.width.div_ceil(IMAGE_BLOCK.0),
                                t.height.div_ceil(IMAGE_BLOCK.1),
                            );
                        }
                        rec.timestamp(&t.timestamps, i as u32 + 2);
                        last[cur] = read;
                        last[other] = write;
                        cur = other;
                    }
                    rec.barrier(&[Barrier::Image {
                        image: &ping[cur],
                        from: std::slice::from_ref(&last[cur]),
                        to: &[Access::TransferRead],
                    }]);
                    if let Some(io) = io {
                        rec.barrier(&[Barrier::Image {
                            image: io,
                            from: &[Access::TransferRead],
                            to: &[Access::TransferWrite],
                        }]);
                        rec.blit(&ping[cur], io);
                        rec.barrier(&[Barrier::Image {
                            image: io,
                            from: &[Access::TransferWrite],
                            to: &[Access::TransferRead],
                        }]);
                        rec.copy_image_to_buffer(io, &t.readback, t.stride);
                    } else {
                        rec.copy_image_to_buffer(&ping[cur], &t.readback, t.stride);
                    }
                }
            }
            // Make the readback visible to the host after the fence.
            rec.barrier(&[Barrier::Memory {
                from: &[Access::TransferWrite],
                to: &[Access::HostRead],
            }]);
            rec.timestamp(&t.timestamps, self.dispatches.len() as u32 + 2);
            Ok(())
        });
        self.targets = Some(targets);
        Ok(r?)
    }

    /// Destroys everything; the chain's frames must be finished (`run` waits).
    pub fn destroy(mut self, ctx: &Context) {
        if let Some(t) = self.targets.take() {
            destroy_targets(ctx, t);
        }
        for p in self.pipelines.drain(..) {
            ctx.destroy_pipeline(p);
        }
        ctx.destroy_pipeline_layout(self.layout);
    }
}

fn build_pipeline(
    ctx: &Context,
    path: ExecPath,
    layout: &PipelineLayout,
    filter: &str,
    format: vk::Format,
    fused: bool,
) -> gpu::Result<Pipeline> {
    let suffix = if fused {
        "compute_buffer2"
    } else {
        path.shader_suffix()
    };
    let module = format!("{filter}.{suffix}");
    let spirv =
        shaders::spirv(&module).ok_or_else(|| gpu::GpuError::MissingShader(module.clone()))?;
    let name = format!("{filter} ({})", path.name());
    Ok(match path {
        ExecPath::Fragment => {
            let vs = shaders::spirv("fullscreen.vert")
                .ok_or_else(|| gpu::GpuError::MissingShader("fullscreen.vert".into()))?;
            ctx.create_fullscreen_pipeline(&name, layout, vs, spirv, format)?
        }
        _ => ctx.create_compute_pipeline(&name, layout, spirv)?,
    })
}

fn destroy_targets(ctx: &Context, t: Targets) {
    // The stream waits for its pending work before anything it uses goes.
    ctx.destroy_stream(t.stream);
    ctx.destroy_timestamps(t.timestamps);
    ctx.destroy_descriptor_pool(t.pool);
    match t.storage {
        Storage::Images { ping, io } => {
            for i in ping.into_iter().chain(io) {
                ctx.destroy_image(i);
            }
        }
        Storage::Buffers { ping, views } => {
            for v in views {
                ctx.destroy_texel_view(v);
            }
            for b in ping {
                ctx.destroy_buffer(b);
            }
        }
    }
    ctx.destroy_buffer(t.readback);
    ctx.destroy_buffer(t.staging);
}

/// What `fill_targets` has made so far, destroyed if it fails midway.
#[derive(Default)]
struct Partial {
    buffers: Vec<Buffer>,
    views: Vec<BufferView>,
    images: Vec<Image>,
    pool: Option<DescriptorPool>,
    stream: Option<CommandStream>,
    timestamps: Option<TimestampPool>,
}

impl Partial {
    fn destroy(mut self, ctx: &Context) {
        if let Some(s) = self.stream.take() {
            ctx.destroy_stream(s);
        }
        if let Some(t) = self.timestamps.take() {
            ctx.destroy_timestamps(t);
        }
        if let Some(p) = self.pool.take() {
            ctx.destroy_descriptor_pool(p);
        }
        for v in self.views.drain(..) {
            ctx.destroy_texel_view(v);
        }
        for i in self.images.drain(..) {
            ctx.destroy_image(i);
        }
        for b in self.buffers.drain(..) {
            ctx.destroy_buffer(b);
        }
    }
}
