//! Camera pixel formats to RGBA on the GPU: the first pass of a frame that
//! stays on the GPU. The frame crosses the bus in its native format (YUYV
//! 640x480 is 614,400 bytes, half its RGBA) and one compute dispatch
//! (`glsl/camera/to_rgba.comp`) unpacks it; `capture::convert::to_rgba`
//! stays the CPU reference the tests compare with, byte for byte.
#![forbid(unsafe_code)]

use super::FilterError;
use crate::capture::convert::PixelFormat;
use crate::frame::Frame;
use crate::gpu::{
    self, vk, Access, Barrier, Binding, Buffer, Context, MemoryLocation, Pipeline, PipelineLayout,
    Recorder,
};
use std::sync::Arc;

type Result<T> = std::result::Result<T, FilterError>;

/// The formats the shader unpacks (MJPEG is decoded on the capture thread).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraFormat {
    Rgb24 = 0,
    Bgr24 = 1,
    Yuyv = 2,
    Nv12 = 3,
}

impl CameraFormat {
    pub const ALL: [CameraFormat; 4] = [
        CameraFormat::Rgb24,
        CameraFormat::Bgr24,
        CameraFormat::Yuyv,
        CameraFormat::Nv12,
    ];

    /// The GPU format for a camera format; None for MJPEG.
    pub fn from_pixel_format(f: PixelFormat) -> Option<CameraFormat> {
        Some(match f {
            PixelFormat::Rgb24 => CameraFormat::Rgb24,
            PixelFormat::Bgr24 => CameraFormat::Bgr24,
            PixelFormat::Yuyv => CameraFormat::Yuyv,
            PixelFormat::Nv12 => CameraFormat::Nv12,
            PixelFormat::Mjpeg => return None,
        })
    }

    pub fn pixel_format(self) -> PixelFormat {
        match self {
            CameraFormat::Rgb24 => PixelFormat::Rgb24,
            CameraFormat::Bgr24 => PixelFormat::Bgr24,
            CameraFormat::Yuyv => PixelFormat::Yuyv,
            CameraFormat::Nv12 => PixelFormat::Nv12,
        }
    }

    /// Bytes of one tightly packed frame.
    pub fn frame_bytes(self, width: u32, height: u32) -> usize {
        self.pixel_format()
            .frame_bytes(width as usize, height as usize)
            .expect("fixed-size format")
    }
}

/// The conversion pipeline; buffers and descriptor sets belong to callers
/// (one per frame slot), made with [`CameraConvert::buffers`].
pub struct CameraConvert {
    layout: Arc<PipelineLayout>,
    pipeline: Arc<Pipeline>,
}

/// A native-format input and an RGBA output for one frame size and format,
/// with the descriptor set that binds them.
pub struct ConvertBuffers {
    pub raw: Buffer,
    pub rgba: Buffer,
    /// Owns `set`.
    _pool: gpu::DescriptorPool,
    set: vk::DescriptorSet,
    format: CameraFormat,
    width: u32,
    height: u32,
}

impl CameraConvert {
    pub fn new(ctx: &Context) -> Result<CameraConvert> {
        let (layout, pipeline) = ctx.create_compute_pass(
            "camera to rgba",
            &[vk::DescriptorType::STORAGE_BUFFER; 2],
            20,
            "to_rgba.comp",
        )?;
        Ok(CameraConvert { layout, pipeline })
    }

    /// Buffers for `format` at `width`x`height`: `raw` host-visible for the
    /// upload; `rgba` host-readable where the result is read back, else in
    /// device memory (a frame loop copies it into its picture, and a
    /// discrete GPU would write and read host memory over the bus).
    pub fn buffers(
        &self,
        ctx: &Context,
        format: CameraFormat,
        width: u32,
        height: u32,
        readback: bool,
    ) -> Result<ConvertBuffers> {
        crate::frame::check_size(width as u64, height as u64).map_err(FilterError::Unsupported)?;
        // Whole words: the shader reads bytes out of 32-bit loads.
        let raw_bytes = format.frame_bytes(width, height).div_ceil(4) as u64 * 4;
        let storage = vk::BufferUsageFlags::STORAGE_BUFFER;
        let raw = ctx.create_buffer("camera raw", raw_bytes, storage, MemoryLocation::CpuToGpu)?;
        let rgba = ctx.create_buffer(
            "camera rgba",
            width as u64 * height as u64 * 4,
            // Copied into the frame's picture.
            storage | vk::BufferUsageFlags::TRANSFER_SRC,
            if readback {
                MemoryLocation::GpuToCpu
            } else {
                MemoryLocation::GpuOnly
            },
        )?;
        let (pool, set) = ctx.create_one_set(
            "camera convert",
            &self.layout,
            &[Binding::StorageBuffer(&raw), Binding::StorageBuffer(&rgba)],
        )?;
        Ok(ConvertBuffers {
            raw,
            rgba,
            _pool: pool,
            set,
            format,
            width,
            height,
        })
    }

    /// Records the conversion of `b.raw` into `b.rgba` (written by the host
    /// before the submission) and makes the result visible to `next`.
    pub fn record(&self, rec: &mut Recorder<'_>, b: &ConvertBuffers, next: &[Access]) {
        self.record_dispatch(rec, b);
        rec.barrier(&[Barrier::Memory {
            from: &[Access::ComputeWrite],
            to: next,
        }]);
    }

    /// The conversion's dispatch alone, for a frame recorder that writes
    /// the barriers (`raw` read as a storage buffer, `rgba` written).
    pub fn record_dispatch(&self, rec: &mut Recorder<'_>, b: &ConvertBuffers) {
        let push = [
            b.width,
            b.height,
            b.format as u32,
            (255.0f32 / 219.0).to_bits(),
            (255.0f32 / 224.0).to_bits(),
        ];
        rec.bind(&self.pipeline, b.set);
        rec.push_words(&self.layout, &push);
        // Runs of 8 pixels, 8x8 runs per group (glsl/camera/to_rgba.comp).
        rec.dispatch(b.width.div_ceil(8).div_ceil(8), b.height.div_ceil(8));
    }

    /// Uploads one frame, converts it and reads it back: for tests and
    /// one-off use (a frame loop keeps its buffers and reads back only
    /// where pixels leave the GPU).
    pub fn convert(
        &self,
        ctx: &Context,
        format: CameraFormat,
        data: &[u8],
        width: u32,
        height: u32,
    ) -> Result<Frame> {
        let want = format.frame_bytes(width, height);
        if data.len() < want {
            return Err(FilterError::Unsupported(format!(
                "{format:?} frame of {} bytes, expected {want} for {width}x{height}",
                data.len()
            )));
        }
        let mut b = self.buffers(ctx, format, width, height, true)?;
        b.raw.mapped_mut().expect("host-visible")[..want].copy_from_slice(&data[..want]);
        let ran = ctx.one_shot("camera convert", |rec| {
            self.record(rec, &b, &[Access::HostRead]);
            Ok(())
        });
        let out = ran.map(|_| Frame {
            width,
            height,
            rgba: b.rgba.mapped().expect("host-visible")[..width as usize * height as usize * 4]
                .to_vec(),
        });
        Ok(out?)
    }
}

impl ConvertBuffers {
    /// Whether these buffers are for this format and size.
    pub fn matches(&self, format: CameraFormat, width: u32, height: u32) -> bool {
        (self.format, self.width, self.height) == (format, width, height)
    }

    /// Bytes of one native frame (what crosses the bus).
    pub fn bytes(&self) -> u64 {
        self.format.frame_bytes(self.width, self.height) as u64
    }
}
