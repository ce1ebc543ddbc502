use super::retire::{Garbage, Shared};
use super::{check, Buffer, Context, Image, Pipeline, PipelineLayout, Result};
use ash::vk;
use std::sync::Arc;

/// What a command does to a resource. One table maps each kind to its
/// pipeline stage, access mask and image layout, so a barrier reads as
/// "from A to B".
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Access {
    /// Whatever came before (earlier submissions too); image contents are
    /// discarded. Used where a frame starts overwriting a resource.
    AnyPrevious,
    TransferRead,
    TransferWrite,
    /// Sampled or texel-buffer read in a compute shader; images in GENERAL.
    ComputeRead,
    /// Storage write in a compute shader; images in GENERAL.
    ComputeWrite,
    /// Storage-buffer or storage-image read in a compute shader.
    ComputeStorageRead,
    /// Storage read and write of the same image or buffer (in-place passes).
    ComputeReadWrite,
    /// Sampled read in a fragment shader.
    FragmentRead,
    ColorAttachmentWrite,
    /// Colour attachment that keeps its contents (load op LOAD).
    ColorAttachmentLoad,
    DepthAttachment,
    VertexInput,
    AnyShaderRead,
    /// Host writes to a mapped buffer before a submission (uniforms).
    HostWrite,
    HostRead,
}

impl Access {
    fn info(self) -> (vk::PipelineStageFlags2, vk::AccessFlags2, vk::ImageLayout) {
        use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
        match self {
            Access::AnyPrevious => (S::ALL_COMMANDS, A::NONE, L::UNDEFINED),
            Access::TransferRead => (S::COPY | S::BLIT, A::TRANSFER_READ, L::TRANSFER_SRC_OPTIMAL),
            Access::TransferWrite => (
                S::COPY | S::BLIT | S::CLEAR,
                A::TRANSFER_WRITE,
                L::TRANSFER_DST_OPTIMAL,
            ),
            Access::ComputeRead => (S::COMPUTE_SHADER, A::SHADER_SAMPLED_READ, L::GENERAL),
            Access::ComputeWrite => (S::COMPUTE_SHADER, A::SHADER_STORAGE_WRITE, L::GENERAL),
            Access::ComputeStorageRead => (S::COMPUTE_SHADER, A::SHADER_STORAGE_READ, L::GENERAL),
            Access::ComputeReadWrite => (
                S::COMPUTE_SHADER,
                A::SHADER_STORAGE_READ | A::SHADER_STORAGE_WRITE,
                L::GENERAL,
            ),
            Access::FragmentRead => (
                S::FRAGMENT_SHADER,
                A::SHADER_SAMPLED_READ,
                L::SHADER_READ_ONLY_OPTIMAL,
            ),
            Access::ColorAttachmentWrite => (
                S::COLOR_ATTACHMENT_OUTPUT,
                A::COLOR_ATTACHMENT_WRITE,
                L::COLOR_ATTACHMENT_OPTIMAL,
            ),
            Access::ColorAttachmentLoad => (
                S::COLOR_ATTACHMENT_OUTPUT,
                A::COLOR_ATTACHMENT_READ | A::COLOR_ATTACHMENT_WRITE,
                L::COLOR_ATTACHMENT_OPTIMAL,
            ),
            Access::DepthAttachment => (
                S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS,
                A::DEPTH_STENCIL_ATTACHMENT_READ | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
                L::DEPTH_ATTACHMENT_OPTIMAL,
            ),
            Access::VertexInput => (
                S::VERTEX_ATTRIBUTE_INPUT | S::INDEX_INPUT,
                A::VERTEX_ATTRIBUTE_READ | A::INDEX_READ,
                L::UNDEFINED,
            ),
            Access::AnyShaderRead => (
                S::ALL_GRAPHICS | S::COMPUTE_SHADER,
                A::SHADER_READ | A::UNIFORM_READ,
                L::GENERAL,
            ),
            Access::HostWrite => (S::HOST, A::HOST_WRITE, L::GENERAL),
            Access::HostRead => (S::HOST, A::HOST_READ, L::GENERAL),
        }
    }

    pub fn layout(self) -> vk::ImageLayout {
        self.info().2
    }

    /// Whether the access writes (a later access must wait for it).
    pub fn is_write(self) -> bool {
        matches!(
            self,
            Access::TransferWrite
                | Access::ComputeWrite
                | Access::ComputeReadWrite
                | Access::ColorAttachmentWrite
                | Access::ColorAttachmentLoad
                | Access::DepthAttachment
                | Access::HostWrite
        )
    }

    pub(crate) fn stages_access(self) -> (vk::PipelineStageFlags2, vk::AccessFlags2) {
        let (s, a, _) = self.info();
        (s, a)
    }
}

/// One dependency: everything in `from` (done before) happens-before and is
/// visible to everything in `to`.
pub enum Barrier<'a> {
    Memory {
        from: &'a [Access],
        to: &'a [Access],
    },
    /// Also transitions the image from `from[0]`'s layout to `to[0]`'s.
    Image {
        image: &'a Image,
        from: &'a [Access],
        to: &'a [Access],
    },
}

fn combine(accesses: &[Access]) -> (vk::PipelineStageFlags2, vk::AccessFlags2, vk::ImageLayout) {
    let mut stages = vk::PipelineStageFlags2::NONE;
    let mut access = vk::AccessFlags2::NONE;
    for a in accesses {
        let (s, m, _) = a.info();
        stages |= s;
        access |= m;
    }
    let layout = accesses
        .first()
        .map_or(vk::ImageLayout::UNDEFINED, |a| a.layout());
    (stages, access, layout)
}

/// A primary command buffer with its fence, reusable frame after frame.
pub struct CommandStream {
    shared: Arc<Shared>,
    pub(crate) cb: vk::CommandBuffer,
    pub(crate) fence: vk::Fence,
    pending: std::cell::Cell<bool>,
    /// The release queue's serial of the last submission.
    serial: std::cell::Cell<u64>,
}

// Released on drop once its last submission has finished.
impl Drop for CommandStream {
    fn drop(&mut self) {
        self.shared.retire(Garbage::Stream(self.cb, self.fence));
    }
}

/// Records commands into a [`CommandStream`]; obtained from [`Context::record`].
pub struct Recorder<'a> {
    ctx: &'a Context,
    pub(crate) cb: vk::CommandBuffer,
}

/// Timestamp queries, one pool per recorded frame.
pub struct TimestampPool {
    shared: Arc<Shared>,
    pub(crate) raw: vk::QueryPool,
    pub count: u32,
}

impl Drop for TimestampPool {
    fn drop(&mut self) {
        self.shared.retire(Garbage::QueryPool(self.raw));
    }
}

impl Context {
    pub fn create_stream(&self, name: &str) -> Result<CommandStream> {
        let ai = vk::CommandBufferAllocateInfo::default()
            .command_pool(self.command_pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool is live and used from this thread only.
        let cb = check("vkAllocateCommandBuffers", unsafe {
            self.device.allocate_command_buffers(&ai)
        })?[0];
        // SAFETY: valid device.
        let fence = match unsafe {
            self.device
                .create_fence(&vk::FenceCreateInfo::default(), None)
        } {
            Ok(f) => f,
            Err(e) => {
                // SAFETY: never submitted.
                unsafe { self.device.free_command_buffers(self.command_pool, &[cb]) };
                return check("vkCreateFence", Err(e));
            }
        };
        self.name(cb, name);
        self.name(fence, &format!("{name} fence"));
        Ok(CommandStream {
            shared: self.shared.clone(),
            cb,
            fence,
            pending: std::cell::Cell::new(false),
            serial: std::cell::Cell::new(0),
        })
    }

    /// Records `f` into the stream's command buffer (replacing what it held).
    pub fn record<T, E: From<super::GpuError>>(
        &self,
        stream: &CommandStream,
        f: impl FnOnce(&mut Recorder<'_>) -> std::result::Result<T, E>,
    ) -> std::result::Result<T, E> {
        self.wait(stream)?;
        // SAFETY: the buffer is not pending (waited above); pool allows reset.
        unsafe {
            check(
                "vkResetCommandBuffer",
                self.device
                    .reset_command_buffer(stream.cb, vk::CommandBufferResetFlags::empty()),
            )?;
            check(
                "vkBeginCommandBuffer",
                self.device
                    .begin_command_buffer(stream.cb, &vk::CommandBufferBeginInfo::default()),
            )?;
        }
        let mut rec = Recorder {
            ctx: self,
            cb: stream.cb,
        };
        let out = f(&mut rec);
        // SAFETY: recording state; ended even if `f` failed so the buffer can be reset.
        let ended = check("vkEndCommandBuffer", unsafe {
            self.device.end_command_buffer(stream.cb)
        });
        let out = out?;
        ended?;
        Ok(out)
    }

    /// Submits the stream's recorded commands; [`Context::wait`] waits for them.
    pub fn submit(&self, stream: &CommandStream) -> Result<()> {
        self.submit_with(stream, &[], &[])
    }

    /// [`Context::submit`] waiting on `waits` (before any of its commands)
    /// and signalling `signals` when done (swapchain semaphores).
    pub(crate) fn submit_with(
        &self,
        stream: &CommandStream,
        waits: &[vk::Semaphore],
        signals: &[vk::Semaphore],
    ) -> Result<()> {
        self.wait(stream)?;
        // On the stack: a frame submits with one wait and one signal.
        const MAX: usize = 4;
        assert!(
            waits.len() <= MAX && signals.len() <= MAX,
            "too many semaphores"
        );
        let infos = |s: &[vk::Semaphore]| {
            let mut out = [vk::SemaphoreSubmitInfo::default(); MAX];
            for (o, s) in out.iter_mut().zip(s) {
                *o = o
                    .semaphore(*s)
                    .stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS);
            }
            out
        };
        let (wait_infos, signal_infos) = (infos(waits), infos(signals));
        let cbs = [vk::CommandBufferSubmitInfo::default().command_buffer(stream.cb)];
        let submit = [vk::SubmitInfo2::default()
            .wait_semaphore_infos(&wait_infos[..waits.len()])
            .command_buffer_infos(&cbs)
            .signal_semaphore_infos(&signal_infos[..signals.len()])];
        // SAFETY: the buffer is fully recorded and not pending; fence unsignalled.
        check("vkQueueSubmit2", unsafe {
            self.device.queue_submit2(self.queue, &submit, stream.fence)
        })?;
        stream.pending.set(true);
        stream.serial.set(self.shared.submitted(stream.fence));
        Ok(())
    }

    pub fn wait(&self, stream: &CommandStream) -> Result<()> {
        if !stream.pending.get() {
            return Ok(());
        }
        self.hung_check()?;
        // SAFETY: the fence belongs to this device.
        unsafe {
            self.timed(
                "vkWaitForFences",
                self.device
                    .wait_for_fences(&[stream.fence], true, self.timeout_ns),
            )?;
            check("vkResetFences", self.device.reset_fences(&[stream.fence]))?;
        }
        stream.pending.set(false);
        self.shared.finished(stream.serial.get());
        Ok(())
    }

    /// Records, submits and waits for a one-off batch of commands.
    pub fn one_shot<T>(
        &self,
        name: &str,
        f: impl FnOnce(&mut Recorder<'_>) -> Result<T>,
    ) -> Result<T> {
        let stream = self.create_stream(name)?;
        self.record(&stream, f)
            .and_then(|v| self.submit(&stream).map(|_| v))
            .and_then(|v| self.wait(&stream).map(|_| v))
    }

    pub fn create_timestamps(&self, name: &str, count: u32) -> Result<TimestampPool> {
        let ci = vk::QueryPoolCreateInfo::default()
            .query_type(vk::QueryType::TIMESTAMP)
            .query_count(count.max(1));
        // SAFETY: valid create info.
        let raw = check("vkCreateQueryPool", unsafe {
            self.device.create_query_pool(&ci, None)
        })?;
        self.name(raw, name);
        Ok(TimestampPool {
            shared: self.shared.clone(),
            raw,
            count: count.max(1),
        })
    }

    /// Reads the first `n` timestamps (after the stream's fence), in ms.
    /// No WAIT flag: the fence says they are written, and lavapipe's wait
    /// covers the whole queue (it would stall on the frame in flight).
    /// NOT_READY (never after the fence) gives no times rather than an error.
    pub fn read_timestamps_ms(&self, pool: &TimestampPool, n: u32) -> Result<Vec<f64>> {
        let mut ticks = vec![0u64; n.min(pool.count) as usize];
        // SAFETY: the queries were written by a finished submission.
        let r = unsafe {
            self.device.get_query_pool_results(
                pool.raw,
                0,
                &mut ticks,
                vk::QueryResultFlags::TYPE_64,
            )
        };
        match r {
            Ok(()) => {}
            Err(vk::Result::NOT_READY) => return Ok(Vec::new()),
            Err(e) => return check("vkGetQueryPoolResults", Err(e)),
        }
        let period = self.info().timestamp_period_ns as f64;
        Ok(ticks.iter().map(|t| *t as f64 * period / 1e6).collect())
    }
}

impl CommandStream {
    pub(crate) fn is_pending(&self) -> bool {
        self.pending.get()
    }
}

impl Recorder<'_> {
    /// Barriers made by the frame recorder.
    pub(crate) fn raw_barrier(
        &mut self,
        memory: &[vk::MemoryBarrier2<'_>],
        images: &[vk::ImageMemoryBarrier2<'_>],
    ) {
        let dep = vk::DependencyInfo::default()
            .memory_barriers(memory)
            .image_memory_barriers(images);
        // SAFETY: recording state; the images are live (the recorder's callers hold them).
        unsafe { self.ctx.device.cmd_pipeline_barrier2(self.cb, &dep) };
    }

    pub fn barrier(&mut self, barriers: &[Barrier<'_>]) {
        let mut memory = Vec::new();
        let mut images = Vec::new();
        for b in barriers {
            match b {
                Barrier::Memory { from, to } => {
                    let (ss, sa, _) = combine(from);
                    let (ds, da, _) = combine(to);
                    memory.push(
                        vk::MemoryBarrier2::default()
                            .src_stage_mask(ss)
                            .src_access_mask(sa)
                            .dst_stage_mask(ds)
                            .dst_access_mask(da),
                    );
                }
                Barrier::Image { image, from, to } => {
                    let (ss, sa, sl) = combine(from);
                    let (ds, da, dl) = combine(to);
                    images.push(super::frame::image_barrier(
                        image,
                        (ss, sa),
                        (ds, da),
                        (sl, dl),
                    ));
                }
            }
        }
        let dep = vk::DependencyInfo::default()
            .memory_barriers(&memory)
            .image_memory_barriers(&images);
        // SAFETY: recording state; all handles are live.
        unsafe { self.ctx.device.cmd_pipeline_barrier2(self.cb, &dep) };
    }

    pub fn copy_buffer(&mut self, src: &Buffer, dst: &Buffer, bytes: u64) {
        let region = [vk::BufferCopy {
            src_offset: 0,
            dst_offset: 0,
            size: bytes,
        }];
        // SAFETY: both buffers are live and large enough (caller sizes them).
        unsafe {
            self.ctx
                .device
                .cmd_copy_buffer(self.cb, src.raw, dst.raw, &region)
        };
    }

    fn image_copy(image: &Image, row_pixels: u32) -> [vk::BufferImageCopy; 1] {
        [vk::BufferImageCopy::default()
            .buffer_row_length(row_pixels)
            .image_subresource(vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: 0,
                base_array_layer: 0,
                layer_count: 1,
            })
            .image_extent(vk::Extent3D {
                width: image.width,
                height: image.height,
                depth: 1,
            })]
    }

    /// Buffer rows of `row_pixels` pixels into `image` (in TRANSFER_DST layout).
    pub fn copy_buffer_to_image(&mut self, src: &Buffer, image: &Image, row_pixels: u32) {
        let region = Self::image_copy(image, row_pixels);
        // SAFETY: image is in TRANSFER_DST_OPTIMAL (caller's barrier), buffer large enough.
        unsafe {
            self.ctx.device.cmd_copy_buffer_to_image(
                self.cb,
                src.raw,
                image.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &region,
            )
        };
    }

    /// `image` (in TRANSFER_SRC layout) into buffer rows of `row_pixels` pixels.
    pub fn copy_image_to_buffer(&mut self, image: &Image, dst: &Buffer, row_pixels: u32) {
        let region = Self::image_copy(image, row_pixels);
        // SAFETY: as above.
        unsafe {
            self.ctx.device.cmd_copy_image_to_buffer(
                self.cb,
                image.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                dst.raw,
                &region,
            )
        };
    }

    /// Same-size format-converting copy (`src` TRANSFER_SRC, `dst` TRANSFER_DST).
    pub fn blit(&mut self, src: &Image, dst: &Image) {
        let layers = vk::ImageSubresourceLayers {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            mip_level: 0,
            base_array_layer: 0,
            layer_count: 1,
        };
        let corner = |i: &Image| {
            [
                vk::Offset3D { x: 0, y: 0, z: 0 },
                vk::Offset3D {
                    x: i.width as i32,
                    y: i.height as i32,
                    z: 1,
                },
            ]
        };
        let region = [vk::ImageBlit::default()
            .src_subresource(layers)
            .src_offsets(corner(src))
            .dst_subresource(layers)
            .dst_offsets(corner(dst))];
        // SAFETY: layouts set by the caller's barriers.
        unsafe {
            self.ctx.device.cmd_blit_image(
                self.cb,
                src.raw,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                dst.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &region,
                vk::Filter::NEAREST,
            )
        };
    }

    /// Fills `image` (in TRANSFER_DST layout) with one colour.
    pub fn clear(&mut self, image: &Image, rgba: [f32; 4]) {
        let colour = vk::ClearColorValue { float32: rgba };
        // SAFETY: layout set by the caller's barrier.
        unsafe {
            self.ctx.device.cmd_clear_color_image(
                self.cb,
                image.raw,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &colour,
                &[image.range()],
            )
        };
    }

    pub fn bind(&mut self, pipeline: &Pipeline, set: vk::DescriptorSet) {
        // SAFETY: pipeline and set are live and compatible (same layout).
        unsafe {
            self.ctx
                .device
                .cmd_bind_pipeline(self.cb, pipeline.bind_point, pipeline.raw);
            self.ctx.device.cmd_bind_descriptor_sets(
                self.cb,
                pipeline.bind_point,
                pipeline.layout,
                0,
                &[set],
                &[],
            );
        }
    }

    /// Push constants as 32-bit words (ints, or floats' bits), laid out
    /// little-endian as the shaders read them; built on the stack.
    pub fn push_words(&mut self, layout: &PipelineLayout, words: &[u32]) {
        // 128 bytes: the push-constant room every device has.
        let mut bytes = [0u8; 128];
        assert!(words.len() <= 32, "{} push-constant words", words.len());
        for (b, w) in bytes.chunks_exact_mut(4).zip(words) {
            b.copy_from_slice(&w.to_le_bytes());
        }
        self.push_constants(layout, &bytes[..words.len() * 4]);
    }

    pub fn push_constants(&mut self, layout: &PipelineLayout, bytes: &[u8]) {
        // SAFETY: the range was declared in the layout.
        unsafe {
            self.ctx
                .device
                .cmd_push_constants(self.cb, layout.raw, layout.push_stages, 0, bytes)
        };
    }

    pub fn dispatch(&mut self, x: u32, y: u32) {
        // SAFETY: a compute pipeline is bound.
        unsafe { self.ctx.device.cmd_dispatch(self.cb, x, y, 1) };
    }

    /// Draws a full-screen triangle into `target` (COLOR_ATTACHMENT layout);
    /// every pixel is overwritten, so the old contents are not loaded.
    pub fn draw_fullscreen(&mut self, target: &Image) {
        self.begin_rendering(target, None, vk::AttachmentLoadOp::DONT_CARE);
        // SAFETY: a graphics pipeline for this format is bound by the caller.
        unsafe { self.ctx.device.cmd_draw(self.cb, 3, 1, 0, 0) };
        self.end_rendering();
    }

    /// Begins rendering into `color` (with `load`) and `depth` (cleared to
    /// 1), with viewport and scissor covering `color`.
    pub fn begin_rendering(
        &mut self,
        color: &Image,
        depth: Option<&Image>,
        load: vk::AttachmentLoadOp,
    ) {
        let extent = vk::Extent2D {
            width: color.width,
            height: color.height,
        };
        let area = vk::Rect2D {
            offset: vk::Offset2D { x: 0, y: 0 },
            extent,
        };
        let colors = [vk::RenderingAttachmentInfo::default()
            .image_view(color.view)
            .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
            .load_op(load)
            .store_op(vk::AttachmentStoreOp::STORE)];
        let depth_att = vk::RenderingAttachmentInfo::default()
            .image_view(depth.map_or(vk::ImageView::null(), |d| d.view))
            .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::DONT_CARE)
            .clear_value(vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: 1.0,
                    stencil: 0,
                },
            });
        let mut info = vk::RenderingInfo::default()
            .render_area(area)
            .layer_count(1)
            .color_attachments(&colors);
        if depth.is_some() {
            info = info.depth_attachment(&depth_att);
        }
        let viewport = [vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: color.width as f32,
            height: color.height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        }];
        // SAFETY: attachments are in the layouts named above (caller's barriers).
        unsafe {
            let d = &self.ctx.device;
            d.cmd_begin_rendering(self.cb, &info);
            d.cmd_set_viewport(self.cb, 0, &viewport);
            d.cmd_set_scissor(self.cb, 0, &[area]);
        }
    }

    pub fn end_rendering(&mut self) {
        // SAFETY: inside a rendering scope begun by begin_rendering.
        unsafe { self.ctx.device.cmd_end_rendering(self.cb) };
    }

    pub fn bind_geometry(&mut self, vertices: &Buffer, indices: &Buffer) {
        // SAFETY: buffers are live with vertex/index usage.
        unsafe {
            self.ctx
                .device
                .cmd_bind_vertex_buffers(self.cb, 0, &[vertices.raw], &[0]);
            self.ctx
                .device
                .cmd_bind_index_buffer(self.cb, indices.raw, 0, vk::IndexType::UINT32);
        }
    }

    pub fn draw_indexed(&mut self, count: u32) {
        // SAFETY: a graphics pipeline and geometry are bound.
        unsafe { self.ctx.device.cmd_draw_indexed(self.cb, count, 1, 0, 0, 0) };
    }

    /// Dynamic line width (pipelines created with `dynamic_line_width`).
    pub fn set_line_width(&mut self, width: f32) {
        // SAFETY: the bound pipeline declares the dynamic state.
        unsafe { self.ctx.device.cmd_set_line_width(self.cb, width) };
    }

    pub fn reset_timestamps(&mut self, pool: &TimestampPool) {
        // SAFETY: outside a render pass; pool is live.
        unsafe {
            self.ctx
                .device
                .cmd_reset_query_pool(self.cb, pool.raw, 0, pool.count)
        };
    }

    /// Copies the first `n` timestamps into `dst` as u64s (waiting on the
    /// GPU for each to be written), so the CPU reads them from memory after
    /// the fence instead of asking the driver.
    pub fn copy_timestamps(&mut self, pool: &TimestampPool, n: u32, dst: &Buffer) {
        // SAFETY: the queries were reset and written earlier in this command
        // buffer; dst is a transfer-destination buffer of n * 8 bytes or more.
        unsafe {
            self.ctx.device.cmd_copy_query_pool_results(
                self.cb,
                pool.raw,
                0,
                n.min(pool.count),
                dst.raw,
                0,
                8,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WAIT,
            )
        };
    }

    /// Writes timestamp `index` once all previous commands have finished.
    pub fn timestamp(&mut self, pool: &TimestampPool, index: u32) {
        if index >= pool.count {
            return;
        }
        // SAFETY: the query was reset earlier in this command buffer.
        unsafe {
            self.ctx.device.cmd_write_timestamp2(
                self.cb,
                vk::PipelineStageFlags2::ALL_COMMANDS,
                pool.raw,
                index,
            )
        };
    }
}
