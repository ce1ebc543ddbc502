//! The frame's picture to YUYV or YU12 on the GPU, into a host-readable
//! buffer: what leaves for a virtual webcam or a recording is the YUV frame
//! (460,800 bytes at 640x480 in YU12, 37% of the RGBA), converted where the
//! picture already is. `outputs::from_rgba` is the CPU reference.
//!
//! The picture is first copied into a packed RGBA buffer (a [`VideoSource`],
//! shared by every format of the frame) that the shader reads four pixels
//! per texel fetch: image reads are per-lane loops on lavapipe, and the
//! direct version cost 5x more there.
#![forbid(unsafe_code)]

use super::FilterError;
use crate::frame::Frame;
use crate::gpu::{
    self, vk, Access, Barrier, Binding, Buffer, BufferView, Context, FrameRecorder, Image,
    MemoryLocation, Pipeline, PipelineLayout, Recorder, PICTURE_USAGE,
};
use crate::outputs::{VideoFormat, CB_SCALE, CR_SCALE, LUMA_SCALE};
use std::sync::Arc;

type Result<T> = std::result::Result<T, FilterError>;

const GROUP: u32 = 64;
/// Work groups per row of the dispatch grid (the x limit is 65535).
const MAX_GROUPS_X: u32 = 4096;

pub struct VideoConvert {
    layout: Arc<PipelineLayout>,
    pipeline: Arc<Pipeline>,
}

/// A picture's pixels as packed RGBA8, for the conversions of its frame.
pub struct VideoSource {
    rgba: Buffer,
    view: BufferView,
    width: u32,
    height: u32,
    picture: u64,
}

impl VideoSource {
    /// Whether this copy is for `picture`.
    pub fn serves(&self, picture: &Image) -> bool {
        self.picture == picture.id()
    }
}

/// A host-readable YUV buffer fed from one [`VideoSource`].
pub struct VideoBuffer {
    pub buffer: Buffer,
    _pool: gpu::DescriptorPool,
    set: vk::DescriptorSet,
    pub format: VideoFormat,
    pub width: u32,
    pub height: u32,
    picture: u64,
}

impl VideoBuffer {
    /// Whether this buffer is fed from `source`.
    pub fn fed_by(&self, source: &VideoSource) -> bool {
        self.picture == source.picture
    }

    pub fn bytes(&self) -> usize {
        self.format.frame_bytes(self.width, self.height)
    }

    /// The converted frame in place (after the frame that wrote it finished).
    pub fn frame(&self) -> &[u8] {
        &self.buffer.mapped().expect("host-readable")[..self.bytes()]
    }
}

impl VideoConvert {
    pub fn new(ctx: &Context) -> Result<VideoConvert> {
        let (layout, pipeline) = ctx.create_compute_pass(
            "picture to yuv",
            &[
                vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
                vk::DescriptorType::STORAGE_BUFFER,
            ],
            32,
            "from_rgba.comp",
        )?;
        Ok(VideoConvert { layout, pipeline })
    }

    /// The packed copy of `picture`.
    pub fn source(&self, ctx: &Context, picture: &Image) -> Result<VideoSource> {
        let (w, h) = (picture.width, picture.height);
        // Whole 16-byte texels (four pixels).
        let bytes = (w as u64 * h as u64 * 4).div_ceil(16) * 16;
        let rgba = ctx.create_buffer(
            "yuv source rgba",
            bytes,
            vk::BufferUsageFlags::TRANSFER_DST | vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER,
            MemoryLocation::GpuOnly,
        )?;
        let view =
            ctx.create_texel_view("yuv source texels", &rgba, vk::Format::R32G32B32A32_UINT)?;
        Ok(VideoSource {
            rgba,
            view,
            width: w,
            height: h,
            picture: picture.id(),
        })
    }

    /// A buffer for `source`'s frames in `format`; the size must suit it.
    pub fn buffer(
        &self,
        ctx: &Context,
        source: &VideoSource,
        format: VideoFormat,
    ) -> Result<VideoBuffer> {
        let (w, h) = (source.width, source.height);
        format.check_size(w, h).map_err(FilterError::Unsupported)?;
        let words = format.frame_bytes(w, h).div_ceil(4) as u64;
        let buffer = ctx.create_buffer(
            "yuv readback",
            words * 4,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            MemoryLocation::GpuToCpu,
        )?;
        let (pool, set) = ctx.create_one_set(
            "picture to yuv",
            &self.layout,
            &[
                Binding::TexelBuffer(&source.view),
                Binding::StorageBuffer(&buffer),
            ],
        )?;
        Ok(VideoBuffer {
            buffer,
            _pool: pool,
            set,
            format,
            width: w,
            height: h,
            picture: source.picture,
        })
    }

    /// The dispatch alone (the caller has made the source readable as a
    /// texel buffer and the buffer writable).
    pub fn record_dispatch(&self, rec: &mut Recorder<'_>, b: &VideoBuffer) {
        let (w, h) = (b.width, b.height);
        // Widths of whole 8-pixel blocks over row pairs take the block path.
        let blocks = w % 8 == 0 && h % 2 == 0;
        let count = if blocks {
            (w / 8) * (h / 2)
        } else {
            b.bytes().div_ceil(4) as u32
        };
        let groups = count.div_ceil(GROUP);
        let gx = groups.clamp(1, MAX_GROUPS_X);
        let gy = groups.div_ceil(gx).max(1);
        let mode = match b.format {
            VideoFormat::Yuyv => 0,
            VideoFormat::Yu12 => 1,
        } | if blocks { 2 } else { 0 };
        let push = [
            w,
            h,
            mode,
            count,
            gx * GROUP,
            LUMA_SCALE.to_bits(),
            CB_SCALE.to_bits(),
            CR_SCALE.to_bits(),
        ];
        rec.bind(&self.pipeline, b.set);
        rec.push_words(&self.layout, &push);
        rec.dispatch(gx, gy);
    }

    /// Copies `picture` into `source` and converts it into each of
    /// `buffers` within a frame, leaving them for the host.
    pub fn record<'b>(
        &self,
        fr: &mut FrameRecorder<'_, '_>,
        picture: &Image,
        source: &VideoSource,
        buffers: impl IntoIterator<Item = &'b VideoBuffer>,
    ) {
        fr.image(picture, Access::TransferRead);
        fr.buffer(&source.rgba, Access::TransferWrite);
        fr.rec()
            .copy_image_to_buffer(picture, &source.rgba, picture.width);
        fr.buffer(&source.rgba, Access::ComputeRead);
        for b in buffers {
            fr.buffer(&b.buffer, Access::ComputeWrite);
            self.record_dispatch(fr.rec(), b);
            fr.count_readback(b.bytes() as u64);
            fr.buffer(&b.buffer, Access::HostRead);
        }
    }

    /// Uploads a frame, converts it and reads it back: for tests.
    pub fn convert(&self, ctx: &Context, frame: &Frame, format: VideoFormat) -> Result<Vec<u8>> {
        let picture = ctx.create_image(
            "yuv test picture",
            frame.width,
            frame.height,
            vk::Format::R8G8B8A8_UNORM,
            PICTURE_USAGE,
        )?;
        let source = self.source(ctx, &picture)?;
        let b = self.buffer(ctx, &source, format)?;
        let mut staging = ctx.create_buffer(
            "yuv test upload",
            frame.rgba.len() as u64,
            vk::BufferUsageFlags::TRANSFER_SRC,
            MemoryLocation::CpuToGpu,
        )?;
        staging.mapped_mut().expect("host-visible")[..frame.rgba.len()]
            .copy_from_slice(&frame.rgba);
        ctx.one_shot("picture to yuv", |rec| {
            rec.barrier(&[Barrier::Image {
                image: &picture,
                from: &[Access::AnyPrevious],
                to: &[Access::TransferWrite],
            }]);
            rec.copy_buffer_to_image(&staging, &picture, frame.width);
            rec.barrier(&[Barrier::Image {
                image: &picture,
                from: &[Access::TransferWrite],
                to: &[Access::TransferRead],
            }]);
            rec.copy_image_to_buffer(&picture, &source.rgba, frame.width);
            rec.barrier(&[Barrier::Memory {
                from: &[Access::TransferWrite, Access::HostWrite],
                to: &[Access::ComputeRead, Access::ComputeWrite],
            }]);
            self.record_dispatch(rec, &b);
            rec.barrier(&[Barrier::Memory {
                from: &[Access::ComputeWrite],
                to: &[Access::HostRead],
            }]);
            Ok(())
        })?;
        Ok(b.frame().to_vec())
    }
}
