//! A block of steps at reduced resolution (`scale = 0.5 | 0.25` on
//! consecutive steps, the thesis' outlook): the picture is box-averaged down
//! (`glsl/pyramid/down.comp`), the block runs as a chain of its own on the
//! small picture, and joint bilateral upsampling with the full-resolution
//! picture as guide brings it back (`glsl/pyramid/up.comp`), so edges stay
//! where the full frame has them while the block costs a quarter or a
//! sixteenth of its full-resolution passes.
#![forbid(unsafe_code)]

use super::chain::{FilterChain, FilterError};
use crate::gpu::{
    self, vk, Access, Binding, Context, DescriptorPool, FrameRecorder, Image, Pipeline,
    PipelineLayout, PICTURE_USAGE,
};

const PUSH_BYTES: u32 = 20;

/// The two pipelines, shared by every block of a chain.
pub struct PyramidPass {
    down: (PipelineLayout, Pipeline),
    up: (PipelineLayout, Pipeline),
}

impl PyramidPass {
    pub fn new(ctx: &Context) -> gpu::Result<PyramidPass> {
        let bindings = [vk::DescriptorType::STORAGE_IMAGE; 3];
        Ok(PyramidPass {
            down: ctx.create_compute_pass("pyramid down", &bindings, PUSH_BYTES, "down.comp")?,
            up: ctx.create_compute_pass("pyramid up", &bindings, PUSH_BYTES, "up.comp")?,
        })
    }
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
}

impl Block {
    pub fn new(factor: u32, chain: FilterChain) -> Block {
        Block {
            factor,
            chain,
            slots: Vec::new(),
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
        let down = set("pyramid down", &pass.down.0)?;
        let up = set("pyramid up", &pass.up.0)?;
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
        let mut push = Vec::with_capacity(PUSH_BYTES as usize);
        for v in [w, h, sw, sh, self.factor] {
            push.extend_from_slice(&(v as i32).to_le_bytes());
        }
        fr.image(picture, Access::ComputeStorageRead);
        fr.image_discard(&s.guide, Access::ComputeWrite);
        fr.image_discard(&s.small, Access::ComputeWrite);
        let run = |fr: &mut FrameRecorder<'_, '_>,
                   p: &(PipelineLayout, Pipeline),
                   set,
                   w: u32,
                   h: u32| {
            let rec = fr.rec();
            rec.bind(&p.1, set);
            rec.push_constants(&p.0, &push);
            rec.dispatch(w.div_ceil(16), h.div_ceil(16));
        };
        run(fr, &pass.down, s.down.1, sw, sh);
        self.chain.record(ctx, fr, &s.small, stage)?;
        fr.image(picture, Access::ComputeReadWrite);
        fr.image(&s.guide, Access::ComputeStorageRead);
        fr.image(&s.small, Access::ComputeStorageRead);
        run(fr, &pass.up, s.up.1, w, h);
        Ok(())
    }
}
