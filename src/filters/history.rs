//! A pass that reads the previous frame's output: the picture becomes the
//! integer mean of itself and the history image, which then holds the
//! result for the next frame (`glsl/history/blend.comp`). One history image
//! serves every frame slot, so frame N+1 reads what frame N wrote, perhaps
//! while frame N is still in flight: the frame recorder orders the two.
#![forbid(unsafe_code)]

use crate::gpu::{
    self, vk, Access, Binding, Context, DescriptorPool, FrameRecorder, Image, Pipeline,
    PipelineLayout, PICTURE_USAGE,
};
use std::collections::HashMap;
use std::sync::Arc;

pub struct HistoryBlend {
    layout: Arc<PipelineLayout>,
    pipeline: Arc<Pipeline>,
    history: Option<Image>,
    /// Has the history image been written by an earlier frame?
    primed: bool,
    /// Descriptor sets by picture id.
    sets: HashMap<u64, (DescriptorPool, vk::DescriptorSet)>,
}

impl HistoryBlend {
    pub fn new(ctx: &Context) -> gpu::Result<HistoryBlend> {
        let (layout, pipeline) = ctx.create_compute_pass(
            "history blend",
            &[vk::DescriptorType::STORAGE_IMAGE; 2],
            12,
            "blend.comp",
        )?;
        Ok(HistoryBlend {
            layout,
            pipeline,
            history: None,
            primed: false,
            sets: HashMap::new(),
        })
    }

    /// Records the blend over `picture` (RGBA8 storage, the frame's size).
    pub fn record(
        &mut self,
        ctx: &Context,
        fr: &mut FrameRecorder<'_, '_>,
        picture: &Image,
    ) -> gpu::Result<()> {
        let (w, h) = (picture.width, picture.height);
        if self
            .history
            .as_ref()
            .is_some_and(|i| (i.width, i.height) != (w, h))
        {
            // A new size starts a new history; the old one is released
            // once the frames using it have finished.
            self.sets.clear();
            self.history = None;
            self.primed = false;
        }
        if self.history.is_none() {
            self.history = Some(ctx.create_image(
                "history",
                w,
                h,
                vk::Format::R8G8B8A8_UNORM,
                PICTURE_USAGE,
            )?);
        }
        let history = self.history.as_ref().expect("made");
        if !self.sets.contains_key(&picture.id()) {
            let made = ctx.create_one_set(
                "history blend",
                &self.layout,
                &[
                    Binding::StorageImage(picture),
                    Binding::StorageImage(history),
                ],
            )?;
            self.sets.insert(picture.id(), made);
        }
        let set = self.sets[&picture.id()].1;
        fr.image(picture, Access::ComputeReadWrite);
        if self.primed {
            fr.image(history, Access::ComputeReadWrite);
        } else {
            fr.image_discard(history, Access::ComputeWrite);
        }
        let rec = fr.rec();
        rec.bind(&self.pipeline, set);
        rec.push_words(&self.layout, &[w, h, self.primed as u32]);
        rec.dispatch(w.div_ceil(16), h.div_ceil(16));
        fr.mark("history blend", 1);
        self.primed = true;
        Ok(())
    }
}
