//! The frame's picture to YUYV or YU12 on the GPU, into a host-readable
//! buffer: what leaves for a virtual webcam or a recording is the YUV frame
//! (460,800 bytes at 640x480 in YU12, 37% of the RGBA), converted where the
//! picture already is. `outputs::from_rgba` is the CPU reference.
#![forbid(unsafe_code)]

use super::FilterError;
use crate::frame::Frame;
use crate::gpu::{
    self, vk, Access, Binding, Buffer, Context, FrameRecorder, Image, MemoryLocation, Pipeline,
    PipelineLayout, Recorder, PICTURE_USAGE,
};
use crate::outputs::{VideoFormat, CB_SCALE, CR_SCALE, LUMA_SCALE};

type Result<T> = std::result::Result<T, FilterError>;

const GROUP: u32 = 64;
/// Work groups per row of the dispatch grid (the x limit is 65535).
const MAX_GROUPS_X: u32 = 4096;

pub struct VideoConvert {
    layout: PipelineLayout,
    pipeline: Pipeline,
}

/// A host-readable YUV buffer bound to one picture.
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
    /// Whether this buffer serves `picture` in `format`.
    pub fn matches(&self, picture: &Image, format: VideoFormat) -> bool {
        (self.picture, self.format) == (picture.id(), format)
    }

    pub fn bytes(&self) -> usize {
        self.format.frame_bytes(self.width, self.height)
    }

    /// The converted frame (after the frame that wrote it finished).
    pub fn read(&self) -> Vec<u8> {
        self.buffer.mapped().expect("host-readable")[..self.bytes()].to_vec()
    }
}

impl VideoConvert {
    pub fn new(ctx: &Context) -> Result<VideoConvert> {
        let (layout, pipeline) = ctx.create_compute_pass(
            "picture to yuv",
            &[
                vk::DescriptorType::STORAGE_IMAGE,
                vk::DescriptorType::STORAGE_BUFFER,
            ],
            32,
            "from_rgba.comp",
        )?;
        Ok(VideoConvert { layout, pipeline })
    }

    /// A buffer for `picture` in `format`; the size must suit the format.
    pub fn buffer(
        &self,
        ctx: &Context,
        picture: &Image,
        format: VideoFormat,
    ) -> Result<VideoBuffer> {
        let (w, h) = (picture.width, picture.height);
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
                Binding::StorageImage(picture),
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
            picture: picture.id(),
        })
    }

    /// The dispatch alone (the caller has made the picture readable as a
    /// storage image and the buffer writable).
    pub fn record_dispatch(&self, rec: &mut Recorder<'_>, b: &VideoBuffer) {
        let words = b.bytes().div_ceil(4) as u32;
        let groups = words.div_ceil(GROUP);
        let gx = groups.min(MAX_GROUPS_X);
        let gy = groups.div_ceil(gx);
        let mut push = Vec::with_capacity(32);
        for v in [
            b.width,
            b.height,
            match b.format {
                VideoFormat::Yuyv => 0,
                VideoFormat::Yu12 => 1,
            },
            words,
            gx * GROUP,
            LUMA_SCALE.to_bits(),
            CB_SCALE.to_bits(),
            CR_SCALE.to_bits(),
        ] {
            push.extend_from_slice(&v.to_le_bytes());
        }
        rec.bind(&self.pipeline, b.set);
        rec.push_constants(&self.layout, &push);
        rec.dispatch(gx, gy);
    }

    /// Converts `picture` into `b` within a frame, leaving it for the host.
    pub fn record(&self, fr: &mut FrameRecorder<'_, '_>, picture: &Image, b: &VideoBuffer) {
        fr.image(picture, Access::ComputeStorageRead);
        fr.buffer(&b.buffer, Access::ComputeWrite);
        self.record_dispatch(fr.rec(), b);
        fr.count_readback(b.bytes() as u64);
        fr.buffer(&b.buffer, Access::HostRead);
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
        let b = self.buffer(ctx, &picture, format)?;
        let mut staging = ctx.create_buffer(
            "yuv test upload",
            frame.rgba.len() as u64,
            vk::BufferUsageFlags::TRANSFER_SRC,
            MemoryLocation::CpuToGpu,
        )?;
        staging.mapped_mut().expect("host-visible")[..frame.rgba.len()]
            .copy_from_slice(&frame.rgba);
        ctx.one_shot("picture to yuv", |rec| {
            use gpu::Barrier;
            rec.barrier(&[Barrier::Image {
                image: &picture,
                from: &[Access::AnyPrevious],
                to: &[Access::TransferWrite],
            }]);
            rec.copy_buffer_to_image(&staging, &picture, frame.width);
            rec.barrier(&[
                Barrier::Image {
                    image: &picture,
                    from: &[Access::TransferWrite],
                    to: &[Access::ComputeStorageRead],
                },
                Barrier::Memory {
                    from: &[Access::HostWrite],
                    to: &[Access::ComputeWrite],
                },
            ]);
            self.record_dispatch(rec, &b);
            rec.barrier(&[Barrier::Memory {
                from: &[Access::ComputeWrite],
                to: &[Access::HostRead],
            }]);
            Ok(())
        })?;
        Ok(b.read())
    }
}
