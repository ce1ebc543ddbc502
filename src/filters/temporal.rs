//! The `temporal` step (`glsl/history/temporal.comp`): blends the chain's
//! picture with the previous frame's output where the chain's input is
//! still. Its histories outlive a frame: frame N+1 reads what frame N wrote,
//! perhaps while N is still in flight, and the frame recorder orders the two
//! (they are declared like any other access).
#![forbid(unsafe_code)]

use crate::gpu::{
    self, vk, Access, Binding, Buffer, BufferView, Context, DescriptorPool, FrameRecorder, Image,
    MemoryLocation, Pipeline, PipelineLayout,
};
use std::collections::HashMap;
use std::sync::Arc;

const PUSH_BYTES: u32 = 28;
/// Rows a workgroup covers; a band of rows is a multiple.
const GROUP_ROWS: u32 = 16;
/// Pixels an invocation does in a row; rows are padded to a multiple.
const ROW_PIXELS: u32 = 8;
/// A history pixel: red | green << 16, then blue, as unorm16.
const HISTORY_PIXEL_BYTES: u64 = 8;

/// Pixels a row of the chain's input copy and of the histories.
fn stride(width: u32) -> u32 {
    width.div_ceil(ROW_PIXELS) * ROW_PIXELS
}

/// A buffer the shader reads through an R32G32B32A32_UINT view.
struct TexelBuffer {
    buffer: Buffer,
    view: BufferView,
}

impl TexelBuffer {
    fn new(
        ctx: &Context,
        name: &str,
        bytes: u64,
        usage: vk::BufferUsageFlags,
    ) -> gpu::Result<Self> {
        let info = ctx.info();
        if bytes / 16 > info.max_texel_buffer_elements as u64 {
            return Err(gpu::GpuError::Unsupported(format!(
                "the temporal step's {name} ({bytes} bytes) exceeds the texel buffer limit of {}",
                info.name
            )));
        }
        let usage = usage | vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER;
        let buffer = ctx.create_buffer(name, bytes, usage, MemoryLocation::GpuOnly)?;
        let view = ctx.create_texel_view(name, &buffer, vk::Format::R32G32B32A32_UINT)?;
        Ok(TexelBuffer { buffer, view })
    }
}

/// The chain's input as packed RGBA8 rows, copied before the first step
/// for the temporal steps to compare (one per frame slot).
pub struct ChainInput(TexelBuffer);

impl ChainInput {
    pub fn new(ctx: &Context, width: u32, height: u32) -> gpu::Result<ChainInput> {
        let bytes = stride(width) as u64 * height as u64 * 4;
        let usage = vk::BufferUsageFlags::TRANSFER_DST;
        Ok(ChainInput(TexelBuffer::new(
            ctx,
            "chain input",
            bytes,
            usage,
        )?))
    }

    /// Records the copy of `picture` (RGBA8, the size this was made for).
    pub fn record_copy(&self, fr: &mut FrameRecorder<'_, '_>, picture: &Image) {
        fr.image(picture, Access::TransferRead);
        fr.buffer(&self.0.buffer, Access::TransferWrite);
        fr.rec()
            .copy_image_to_buffer(picture, &self.0.buffer, stride(picture.width));
    }
}

/// The pipeline, shared by every temporal step of a chain.
pub struct TemporalPass {
    layout: Arc<PipelineLayout>,
    pipeline: Arc<Pipeline>,
}

impl TemporalPass {
    pub fn new(ctx: &Context) -> gpu::Result<TemporalPass> {
        // 64-bit stores where the device has them (glsl/history/temporal.glsl).
        let module = if ctx.info().shader_int64 {
            "temporal64.comp"
        } else {
            "temporal.comp"
        };
        let (layout, pipeline) = ctx.create_compute_pass(
            "temporal",
            &[
                vk::DescriptorType::STORAGE_IMAGE,
                vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
                vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
                vk::DescriptorType::STORAGE_BUFFER,
                vk::DescriptorType::UNIFORM_TEXEL_BUFFER,
                vk::DescriptorType::STORAGE_BUFFER,
            ],
            PUSH_BYTES,
            module,
        )?;
        Ok(TemporalPass { layout, pipeline })
    }
}

/// The input and the output history by frame parity (read one, write the
/// other), the size they were made for, and the rows a band writes.
struct Histories {
    input: [TexelBuffer; 2],
    output: [TexelBuffer; 2],
    size: (u32, u32),
    band_rows: u32,
}

/// Rows one dispatch may write: a storage-buffer descriptor may span at
/// most maxStorageBufferRange (lavapipe: 128 MiB, 4096x4096 of history),
/// so larger frames are written in bands of whole workgroups. A band
/// starts at a multiple of 16 rows of 8-pixel multiples, 1 KiB aligned
/// (the offset alignment is at most 256 bytes).
fn band_rows(ctx: &Context, width: u32, height: u32) -> gpu::Result<u32> {
    let info = ctx.info();
    let row_bytes = stride(width) as u64 * HISTORY_PIXEL_BYTES;
    let fit = (info.max_storage_buffer_range as u64 / row_bytes) as u32 / GROUP_ROWS * GROUP_ROWS;
    if fit == 0 {
        return Err(gpu::GpuError::Unsupported(format!(
            "a temporal history row of {width} pixels exceeds {}'s storage buffer range",
            info.name
        )));
    }
    Ok(fit.min(height.div_ceil(GROUP_ROWS) * GROUP_ROWS))
}

/// One temporal step's state across frames.
#[derive(Default)]
pub struct TemporalHistory {
    buffers: Option<Histories>,
    /// Frames recorded since the history was (re)made.
    frames: u64,
    /// Descriptor sets by (picture, chain input, parity), one per band.
    sets: HashMap<(u64, u64, usize), Vec<(DescriptorPool, vk::DescriptorSet)>>,
}

impl TemporalHistory {
    /// Records the step over `picture` (RGBA8 storage), comparing `input`
    /// (the chain's input, copied at its size) with its history. `params` are the
    /// step's strength and threshold.
    pub fn record(
        &mut self,
        ctx: &Context,
        pass: &TemporalPass,
        fr: &mut FrameRecorder<'_, '_>,
        picture: &Image,
        input: &ChainInput,
        params: [f32; 2],
    ) -> gpu::Result<()> {
        let (w, h) = (picture.width, picture.height);
        if self.buffers.as_ref().is_some_and(|b| b.size != (w, h)) {
            // A new size starts a new history; the old buffers are released
            // once the frames using them have finished.
            *self = TemporalHistory::default();
        }
        if self.buffers.is_none() {
            let bytes = stride(w) as u64 * h as u64 * HISTORY_PIXEL_BYTES;
            let make = |name: &str| {
                TexelBuffer::new(ctx, name, bytes, vk::BufferUsageFlags::STORAGE_BUFFER)
            };
            self.buffers = Some(Histories {
                input: [
                    make("temporal input history 0")?,
                    make("temporal input history 1")?,
                ],
                output: [
                    make("temporal output history 0")?,
                    make("temporal output history 1")?,
                ],
                size: (w, h),
                band_rows: band_rows(ctx, w, h)?,
            });
        }
        let b = self.buffers.as_ref().expect("made");
        let parity = (self.frames % 2) as usize;
        let read = [&b.input[parity], &b.output[parity]];
        let write = [&b.input[1 - parity], &b.output[1 - parity]];
        let key = (picture.id(), input.0.buffer.id, parity);
        let bands = (0..h).step_by(b.band_rows as usize);
        let row_bytes = stride(w) as u64 * HISTORY_PIXEL_BYTES;
        let sets = match self.sets.entry(key) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(e) => {
                let mut made = Vec::new();
                for y0 in bands.clone() {
                    let offset = y0 as u64 * row_bytes;
                    let range = (b.band_rows.min(h - y0)) as u64 * row_bytes;
                    made.push(ctx.create_one_set(
                        "temporal",
                        &pass.layout,
                        &[
                            Binding::StorageImage(picture),
                            Binding::TexelBuffer(&input.0.view),
                            Binding::TexelBuffer(&read[0].view),
                            Binding::StorageBufferRange(&write[0].buffer, offset, range),
                            Binding::TexelBuffer(&read[1].view),
                            Binding::StorageBufferRange(&write[1].buffer, offset, range),
                        ],
                    )?);
                }
                e.insert(made)
            }
        };
        let primed = self.frames > 0;
        for (y0, &(_, set)) in bands.zip(sets.iter()) {
            // Bands write their own rows; the recorder still orders them
            // (one image, whole buffers).
            fr.image(picture, Access::ComputeReadWrite);
            fr.buffer(&input.0.buffer, Access::ComputeRead);
            for b in read {
                fr.buffer(&b.buffer, Access::ComputeRead);
            }
            for b in write {
                fr.buffer(&b.buffer, Access::ComputeWrite);
            }
            let push = [
                w,
                h,
                stride(w),
                primed as u32,
                params[0].to_bits(),
                params[1].to_bits(),
                y0,
            ];
            let rows = b.band_rows.min(h - y0);
            let rec = fr.rec();
            rec.bind(&pass.pipeline, set);
            rec.push_words(&pass.layout, &push);
            // 16x4 invocations of 8x4 pixels (glsl/history/temporal.glsl).
            rec.dispatch(w.div_ceil(16 * ROW_PIXELS), rows.div_ceil(GROUP_ROWS));
        }
        self.frames += 1;
        Ok(())
    }
}
