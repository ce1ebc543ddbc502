//! The `temporal` step (`glsl/history/temporal.comp`): blends the chain's
//! picture with the previous frame's output where the chain's input is
//! still. Its histories outlive a frame: frame N+1 reads what frame N wrote,
//! perhaps while N is still in flight, and the frame recorder orders the two
//! (they are declared like any other access).
#![forbid(unsafe_code)]

use crate::gpu::{
    self, vk, Access, Binding, Context, DescriptorPool, FrameRecorder, Image, Pipeline,
    PipelineLayout,
};
use std::collections::HashMap;

const PUSH_BYTES: u32 = 20;
const HISTORY_FORMAT: vk::Format = vk::Format::R16G16B16A16_SFLOAT;

/// The pipeline, shared by every temporal step of a chain.
pub struct TemporalPass {
    layout: PipelineLayout,
    pipeline: Pipeline,
}

impl TemporalPass {
    pub fn new(ctx: &Context) -> gpu::Result<TemporalPass> {
        let (layout, pipeline) = ctx.create_compute_pass(
            "temporal",
            &[vk::DescriptorType::STORAGE_IMAGE; 5],
            PUSH_BYTES,
            "temporal.comp",
        )?;
        Ok(TemporalPass { layout, pipeline })
    }
}

/// One temporal step's state across frames.
#[derive(Default)]
pub struct TemporalHistory {
    /// Input history by frame parity, then the output history.
    images: Option<[Image; 3]>,
    /// Frames recorded since the history was (re)made.
    frames: u64,
    /// Descriptor sets by (picture, chain input, parity).
    sets: HashMap<(u64, u64, usize), (DescriptorPool, vk::DescriptorSet)>,
}

impl TemporalHistory {
    /// Records the step over `picture` (RGBA8 storage), comparing `input`
    /// (the chain's input, same size) with its history. `params` are the
    /// step's strength and threshold.
    pub fn record(
        &mut self,
        ctx: &Context,
        pass: &TemporalPass,
        fr: &mut FrameRecorder<'_, '_>,
        picture: &Image,
        input: &Image,
        params: [f32; 2],
    ) -> gpu::Result<()> {
        let (w, h) = (picture.width, picture.height);
        if self
            .images
            .as_ref()
            .is_some_and(|i| (i[0].width, i[0].height) != (w, h))
        {
            // A new size starts a new history; the old images are released
            // once the frames using them have finished.
            *self = TemporalHistory::default();
        }
        if self.images.is_none() {
            let usage = vk::ImageUsageFlags::STORAGE;
            let make = |name: &str| ctx.create_image(name, w, h, HISTORY_FORMAT, usage);
            self.images = Some([
                make("temporal input history 0")?,
                make("temporal input history 1")?,
                make("temporal output history")?,
            ]);
        }
        let images = self.images.as_ref().expect("made");
        let parity = (self.frames % 2) as usize;
        let (read, write) = (&images[parity], &images[1 - parity]);
        let key = (picture.id(), input.id(), parity);
        let set = match self.sets.entry(key) {
            std::collections::hash_map::Entry::Occupied(e) => e.get().1,
            std::collections::hash_map::Entry::Vacant(e) => {
                let made = ctx.create_one_set(
                    "temporal",
                    &pass.layout,
                    &[
                        Binding::StorageImage(picture),
                        Binding::StorageImage(input),
                        Binding::StorageImage(read),
                        Binding::StorageImage(write),
                        Binding::StorageImage(&images[2]),
                    ],
                )?;
                e.insert(made).1
            }
        };
        let primed = self.frames > 0;
        fr.image(picture, Access::ComputeReadWrite);
        fr.image(input, Access::ComputeStorageRead);
        if primed {
            fr.image(read, Access::ComputeStorageRead);
            fr.image(&images[2], Access::ComputeReadWrite);
        } else {
            // Unread on this frame, but bound: it must be in its layout.
            fr.image_discard(read, Access::ComputeStorageRead);
            fr.image_discard(&images[2], Access::ComputeWrite);
        }
        fr.image_discard(write, Access::ComputeWrite);
        let mut push = Vec::with_capacity(PUSH_BYTES as usize);
        for v in [w as i32, h as i32, primed as i32] {
            push.extend_from_slice(&v.to_le_bytes());
        }
        for v in params {
            push.extend_from_slice(&v.to_le_bytes());
        }
        let rec = fr.rec();
        rec.bind(&pass.pipeline, set);
        rec.push_constants(&pass.layout, &push);
        // 16x16 invocations of 8 pixels in a row (glsl/history/temporal.comp).
        rec.dispatch(w.div_ceil(16 * 8), h.div_ceil(16));
        self.frames += 1;
        Ok(())
    }
}
