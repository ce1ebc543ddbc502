//! A block of steps at reduced resolution (`scale = 0.5 | 0.25` on
//! consecutive steps, the thesis' outlook): the picture is box-averaged down
//! (`glsl/pyramid/down.comp`), the block runs as a chain of its own on the
//! small picture, and joint bilateral upsampling with the full-resolution
//! picture as guide brings it back (`glsl/pyramid/up.comp`), so edges stay
//! where the full frame has them while the block costs a quarter or a
//! sixteenth of its full-resolution passes. On the compute-buffer path the
//! two run on the chain's packed buffers (`glsl/pyramid/*_buffer.glsl`):
//! there the picture stays in the chain, and the block's own chain runs on
//! the small packed picture.
#![forbid(unsafe_code)]

use super::chain::{FilterChain, FilterError, BUFFER_BLOCK};
use crate::gpu::{
    self, vk, Access, Binding, Buffer, BufferView, Context, DescriptorPool, FrameRecorder, Image,
    MemoryLocation, Pipeline, PipelineLayout, PICTURE_USAGE,
};
use std::sync::Arc;

const PUSH_BYTES: u32 = 20;
const BUFFER_PUSH_BYTES: u32 = 32;

/// A pass's layout and pipeline (from the context's store).
type Pass = (Arc<PipelineLayout>, Arc<Pipeline>);

/// The pipelines, shared by every block of a chain: on storage images, and
/// on the compute-buffer path's packed buffers, where the chain's picture
/// stays in its buffers (`glsl/pyramid/*_buffer.glsl`, one module per
/// factor).
pub struct PyramidPass {
    /// Down and up on storage images (image and fragment chains only).
    images: Option<[Pass; 2]>,
    /// Down and up at factors 2 and 4, those the chain's blocks use
    /// (compute-buffer chains only).
    buffers: Option<[Option<[Pass; 2]>; 2]>,
}

impl PyramidPass {
    /// The passes for blocks at `factors` (2 or 4 each).
    pub fn new(ctx: &Context, buffers: bool, factors: &[u32]) -> gpu::Result<PyramidPass> {
        use vk::DescriptorType as D;
        let bindings = [D::STORAGE_IMAGE; 3];
        let buffers = if buffers {
            let down = [D::UNIFORM_TEXEL_BUFFER, D::STORAGE_BUFFER];
            let up = [
                D::UNIFORM_TEXEL_BUFFER,
                D::STORAGE_BUFFER,
                D::UNIFORM_TEXEL_BUFFER,
                D::UNIFORM_TEXEL_BUFFER,
            ];
            let pass = |f: u32| -> gpu::Result<[Pass; 2]> {
                Ok([
                    ctx.create_compute_pass(
                        &format!("pyramid down {f}x (buffers)"),
                        &down,
                        BUFFER_PUSH_BYTES,
                        &format!("down_buffer{f}.comp"),
                    )?,
                    ctx.create_compute_pass(
                        &format!("pyramid up {f}x (buffers)"),
                        &up,
                        BUFFER_PUSH_BYTES,
                        &format!("up_buffer{f}.comp"),
                    )?,
                ])
            };
            let used = |f: u32| factors.contains(&f).then(|| pass(f)).transpose();
            Some([used(2)?, used(4)?])
        } else {
            None
        };
        let images = if buffers.is_none() {
            Some([
                ctx.create_compute_pass("pyramid down", &bindings, PUSH_BYTES, "down.comp")?,
                ctx.create_compute_pass("pyramid up", &bindings, PUSH_BYTES, "up.comp")?,
            ])
        } else {
            None
        };
        Ok(PyramidPass { images, buffers })
    }

    /// The image passes, down and up.
    fn image_passes(&self) -> &[Pass; 2] {
        self.images.as_ref().expect("made for an image path")
    }

    /// The buffer path's down and up for a factor.
    fn buffer_passes(&self, factor: u32) -> &[Pass; 2] {
        let all = self.buffers.as_ref().expect("made for the buffer path");
        all[usize::from(factor == 4)]
            .as_ref()
            .expect("made for the factors of the chain's blocks")
    }
}

/// The compute-buffer path's resources of one frame slot: the block's
/// picture packed (down's output, the block's chain's input, then up's
/// guide) and the sets for either direction of the chain's ping-pong
/// buffers.
struct BufferSlot {
    /// The chain's buffers these sets read and write (ids).
    ping: [u64; 2],
    width: u32,
    height: u32,
    /// The block's picture: size and row pitch.
    small: (u32, u32),
    small_stride: u32,
    packed: (Buffer, BufferView),
    /// `down[k]` reads the chain's buffer k.
    down: Vec<(DescriptorPool, vk::DescriptorSet)>,
    /// Up sets, made as first needed: (the chain's buffer k read, the id of
    /// the block's chain's buffer holding its result, the set writing 1 - k).
    up: Vec<(usize, u64, (DescriptorPool, vk::DescriptorSet))>,
}

/// One frame slot's low-resolution images and sets (for one picture).
struct Slot {
    picture: u64,
    width: u32,
    height: u32,
    guide: Image,
    small: Image,
    down: (DescriptorPool, vk::DescriptorSet),
    up: (DescriptorPool, vk::DescriptorSet),
}

/// A block: its factor (2 or 4) and its steps as a chain of their own.
pub struct Block {
    pub factor: u32,
    pub chain: FilterChain,
    slots: Vec<Option<Slot>>,
    buffer_slots: Vec<Option<BufferSlot>>,
}

impl Block {
    pub fn new(factor: u32, chain: FilterChain) -> Block {
        Block {
            factor,
            chain,
            slots: Vec::new(),
            buffer_slots: Vec::new(),
        }
    }

    fn prepare(
        &mut self,
        ctx: &Context,
        pass: &PyramidPass,
        slot: usize,
        picture: &Image,
    ) -> gpu::Result<()> {
        if self.slots.len() <= slot {
            self.slots.resize_with(slot + 1, || None);
        }
        let (w, h) = (picture.width, picture.height);
        if self.slots[slot]
            .as_ref()
            .is_some_and(|s| s.picture == picture.id() && (s.width, s.height) == (w, h))
        {
            return Ok(());
        }
        // Released once the frames using them have finished.
        self.slots[slot] = None;
        let (sw, sh) = (w.div_ceil(self.factor), h.div_ceil(self.factor));
        let format = vk::Format::R8G8B8A8_UNORM;
        let guide = ctx.create_image(
            "pyramid guide",
            sw,
            sh,
            format,
            vk::ImageUsageFlags::STORAGE,
        )?;
        let small = ctx.create_image("pyramid picture", sw, sh, format, PICTURE_USAGE)?;
        let set = |name: &str, layout: &PipelineLayout| {
            ctx.create_one_set(
                name,
                layout,
                &[
                    Binding::StorageImage(picture),
                    Binding::StorageImage(&guide),
                    Binding::StorageImage(&small),
                ],
            )
        };
        let [down, up] = pass.image_passes();
        let down = set("pyramid down", &down.0)?;
        let up = set("pyramid up", &up.0)?;
        self.slots[slot] = Some(Slot {
            picture: picture.id(),
            width: w,
            height: h,
            guide,
            small,
            down,
            up,
        });
        Ok(())
    }

    /// Records the block over `picture` in place.
    pub fn record(
        &mut self,
        ctx: &Context,
        pass: &PyramidPass,
        fr: &mut FrameRecorder<'_, '_>,
        picture: &Image,
        stage: &str,
    ) -> Result<(), FilterError> {
        let slot = fr.slot();
        self.prepare(ctx, pass, slot, picture)?;
        let s = self.slots[slot].as_ref().expect("prepared");
        let (w, h) = (picture.width, picture.height);
        let (sw, sh) = (s.small.width, s.small.height);
        let push = [w, h, sw, sh, self.factor];
        fr.image(picture, Access::ComputeStorageRead);
        fr.image_discard(&s.guide, Access::ComputeWrite);
        fr.image_discard(&s.small, Access::ComputeWrite);
        let run = |fr: &mut FrameRecorder<'_, '_>, p: &Pass, set, w: u32, h: u32| {
            let rec = fr.rec();
            rec.bind(&p.1, set);
            rec.push_words(&p.0, &push);
            rec.dispatch(w.div_ceil(16), h.div_ceil(16));
        };
        let [down, up] = pass.image_passes();
        run(fr, down, s.down.1, sw, sh);
        self.chain.record(ctx, fr, &s.small, stage)?;
        fr.image(picture, Access::ComputeReadWrite);
        fr.image(&s.guide, Access::ComputeStorageRead);
        fr.image(&s.small, Access::ComputeStorageRead);
        run(fr, up, s.up.1, w, h);
        Ok(())
    }

    #[allow(clippy::too_many_arguments)]
    fn prepare_buffers(
        &mut self,
        ctx: &Context,
        pass: &PyramidPass,
        slot: usize,
        ping: &[Buffer],
        views: &[BufferView],
        width: u32,
        height: u32,
    ) -> gpu::Result<()> {
        if self.buffer_slots.len() <= slot {
            self.buffer_slots.resize_with(slot + 1, || None);
        }
        let ids = [ping[0].id, ping[1].id];
        if self.buffer_slots[slot]
            .as_ref()
            .is_some_and(|s| s.ping == ids && (s.width, s.height) == (width, height))
        {
            return Ok(());
        }
        self.buffer_slots[slot] = None;
        let layouts = pass.buffer_passes(self.factor);
        let (sw, sh) = (width.div_ceil(self.factor), height.div_ceil(self.factor));
        // Whole workgroups, as the chain's own buffers (store_row writes them).
        let small_stride = sw.div_ceil(BUFFER_BLOCK.0) * BUFFER_BLOCK.0;
        let rows = sh.div_ceil(BUFFER_BLOCK.1) * BUFFER_BLOCK.1;
        let bytes = small_stride as u64 * rows as u64 * 4;
        let packed =
            |name: &str, usage: vk::BufferUsageFlags| -> gpu::Result<(Buffer, BufferView)> {
                let usage = usage | vk::BufferUsageFlags::UNIFORM_TEXEL_BUFFER;
                let b = ctx.create_buffer(name, bytes, usage, MemoryLocation::GpuOnly)?;
                // A pixel per texel: the way up fetches single cells.
                let v = ctx.create_texel_view(name, &b, vk::Format::R32_UINT)?;
                Ok((b, v))
            };
        let small_packed = packed(
            "pyramid picture (packed)",
            vk::BufferUsageFlags::STORAGE_BUFFER | vk::BufferUsageFlags::TRANSFER_SRC,
        )?;
        let mut down = Vec::new();
        for view in &views[..2] {
            down.push(ctx.create_one_set(
                "pyramid down (buffers)",
                &layouts[0].0,
                &[
                    Binding::TexelBuffer(view),
                    Binding::StorageBuffer(&small_packed.0),
                ],
            )?);
        }
        self.buffer_slots[slot] = Some(BufferSlot {
            ping: ids,
            width,
            height,
            small: (sw, sh),
            small_stride,
            packed: small_packed,
            down,
            up: Vec::new(),
        });
        Ok(())
    }

    /// Records the block on the compute-buffer path: from the chain's
    /// buffer `cur` (rows of `stride` pixels) into buffer 1 - cur, the
    /// block's own chain on the low-resolution picture's buffer.
    #[allow(clippy::too_many_arguments)]
    pub fn record_buffers(
        &mut self,
        ctx: &Context,
        pass: &PyramidPass,
        fr: &mut FrameRecorder<'_, '_>,
        ping: &[Buffer],
        views: &[BufferView],
        cur: usize,
        (width, height, stride): (u32, u32, u32),
    ) -> Result<(), FilterError> {
        let slot = fr.slot();
        self.prepare_buffers(ctx, pass, slot, ping, views, width, height)?;
        let s = self.buffer_slots[slot].as_ref().expect("prepared");
        let layouts = pass.buffer_passes(self.factor);
        let (sw, sh) = s.small;
        // Seven words and the layout's padding word.
        let push = |v: [u32; 7]| [v[0], v[1], v[2], v[3], v[4], v[5], v[6], 0];
        fr.buffer(&ping[cur], Access::ComputeRead);
        fr.buffer(&s.packed.0, Access::ComputeWrite);
        {
            let rec = fr.rec();
            rec.bind(&layouts[0].1, s.down[cur].1);
            rec.push_words(
                &layouts[0].0,
                &push([sw, sh, s.small_stride, self.factor, width, height, stride]),
            );
            rec.dispatch(sw.div_ceil(BUFFER_BLOCK.0), sh.div_ceil(BUFFER_BLOCK.1));
        }
        let Block {
            chain,
            buffer_slots,
            ..
        } = self;
        let s = buffer_slots[slot].as_mut().expect("prepared");
        // The block's chain runs on the small packed picture itself.
        let Some(k) = chain.record_packed(ctx, fr, &s.packed.0, sw, sh)? else {
            return Err(FilterError::Unsupported(
                "a reduced-resolution block's steps off the compute-buffer path".into(),
            ));
        };
        let (result, pixels) = chain.packed_target(slot, k).expect("recorded");
        let key = (cur, result.id);
        let i = match s.up.iter().position(|(c, id, _)| (*c, *id) == key) {
            Some(i) => i,
            None => {
                let set = ctx.create_one_set(
                    "pyramid up (buffers)",
                    &layouts[1].0,
                    &[
                        Binding::TexelBuffer(&views[cur]),
                        Binding::StorageBuffer(&ping[1 - cur]),
                        Binding::TexelBuffer(&s.packed.1),
                        Binding::TexelBuffer(pixels),
                    ],
                )?;
                s.up.push((cur, result.id, set));
                s.up.len() - 1
            }
        };
        let up_set = s.up[i].2 .1;
        fr.buffer(result, Access::ComputeRead);
        fr.buffer(&ping[cur], Access::ComputeRead);
        fr.buffer(&s.packed.0, Access::ComputeRead);
        fr.buffer(&ping[1 - cur], Access::ComputeWrite);
        let rec = fr.rec();
        rec.bind(&layouts[1].1, up_set);
        rec.push_words(
            &layouts[1].0,
            &push([width, height, stride, self.factor, sw, sh, s.small_stride]),
        );
        rec.dispatch(
            width.div_ceil(BUFFER_BLOCK.0),
            height.div_ceil(BUFFER_BLOCK.1),
        );
        Ok(())
    }
}
