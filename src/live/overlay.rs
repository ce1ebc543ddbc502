//! Text over the frame (help, timings, camera messages). [`OverlayPass`]
//! draws it into the frame's picture on the GPU (`glsl/overlay/text.comp`),
//! so the picture never comes back to the CPU to be written on; `draw_box`
//! is the CPU reference it matches byte for byte.
#![forbid(unsafe_code)]

use crate::frame::Frame;
use crate::gpu::{
    self, vk, Access, Binding, Buffer, Context, DescriptorPool, FrameRecorder, Image,
    MemoryLocation, Pipeline, PipelineLayout,
};
use font8x8::legacy::BASIC_LEGACY;
use std::sync::Arc;

/// Characters per frame the overlay holds (both boxes).
const MAX_CHARS: usize = 64 * 160;
const FONT_WORDS: usize = 256;

/// A box's place and size in a frame (`draw_box`'s arithmetic).
#[derive(Clone, Copy, Debug, PartialEq)]
struct BoxGeometry {
    y0: u32,
    w: u32,
    h: u32,
    scale: u32,
    cols: u32,
}

fn box_geometry(width: u32, height: u32, lines: &[String], bottom: bool) -> Option<BoxGeometry> {
    if lines.is_empty() || width < 8 || height < 8 {
        return None;
    }
    let s = scale_for(width);
    let cols = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0) as u32;
    let w = (cols * 8 * s + 8 * s).min(width);
    let h = (lines.len() as u32 * 10 * s + 6 * s).min(height);
    let y0 = if bottom { height - h } else { 0 };
    Some(BoxGeometry {
        y0,
        w,
        h,
        scale: s,
        cols,
    })
}

/// An overlay box's text, kept between frames: each frame rewrites its
/// lines in place, so text no longer than before allocates nothing.
#[derive(Default)]
pub struct Lines {
    lines: Vec<String>,
    used: usize,
}

impl Lines {
    pub fn clear(&mut self) {
        self.used = 0;
    }

    /// A new last line, empty (its old buffer reused).
    pub fn line(&mut self) -> &mut String {
        if self.used == self.lines.len() {
            self.lines.push(String::new());
        }
        let l = &mut self.lines[self.used];
        l.clear();
        self.used += 1;
        l
    }

    pub fn push(&mut self, s: &str) {
        self.line().push_str(s);
    }

    pub fn as_slice(&self) -> &[String] {
        &self.lines[..self.used]
    }
}

struct SlotState {
    text: Buffer,
    /// The picture the set binds, by id.
    bound: Option<(u64, DescriptorPool, vk::DescriptorSet)>,
}

/// The overlay's compute pass, with a text buffer per frame slot.
pub struct OverlayPass {
    layout: Arc<PipelineLayout>,
    pipeline: Arc<Pipeline>,
    slots: Vec<SlotState>,
}

impl OverlayPass {
    pub fn new(ctx: &Context) -> gpu::Result<OverlayPass> {
        let (layout, pipeline) = ctx.create_compute_pass(
            "overlay text",
            &[
                vk::DescriptorType::STORAGE_IMAGE,
                vk::DescriptorType::STORAGE_BUFFER,
            ],
            28,
            "text.comp",
        )?;
        Ok(OverlayPass {
            layout,
            pipeline,
            slots: Vec::new(),
        })
    }

    fn slot(&mut self, ctx: &Context, slot: usize, picture: &Image) -> gpu::Result<()> {
        while self.slots.len() <= slot {
            let mut text = ctx.create_buffer(
                "overlay text",
                ((FONT_WORDS + MAX_CHARS) * 4) as u64,
                vk::BufferUsageFlags::STORAGE_BUFFER,
                MemoryLocation::CpuToGpu,
            )?;
            let words = text.mapped_mut().expect("host-visible");
            for (i, glyph) in BASIC_LEGACY.iter().enumerate() {
                words[i * 8..i * 8 + 8].copy_from_slice(glyph);
            }
            self.slots.push(SlotState { text, bound: None });
        }
        let st = &mut self.slots[slot];
        if st.bound.as_ref().is_some_and(|b| b.0 == picture.id()) {
            return Ok(());
        }
        // The old set is released once the frames using it have finished.
        st.bound = None;
        let (pool, set) = ctx.create_one_set(
            "overlay",
            &self.layout,
            &[
                Binding::StorageImage(picture),
                Binding::StorageBuffer(&st.text),
            ],
        )?;
        st.bound = Some((picture.id(), pool, set));
        Ok(())
    }

    /// Records `top` (a box at the top) and `bottom` over `picture`, as
    /// `draw_box` would draw them; nothing when both are empty.
    pub fn record(
        &mut self,
        ctx: &Context,
        fr: &mut FrameRecorder<'_, '_>,
        picture: &Image,
        top: &[String],
        bottom: &[String],
    ) -> gpu::Result<()> {
        let (w, h) = (picture.width, picture.height);
        let boxes =
            [(top, false), (bottom, true)].map(|(l, b)| box_geometry(w, h, l, b).map(|g| (g, l)));
        if boxes.iter().all(Option::is_none) {
            return Ok(());
        }
        let slot = fr.slot();
        self.slot(ctx, slot, picture)?;
        let st = &mut self.slots[slot];
        // Each box's first character in the text buffer (None: no room).
        let mut firsts = [None; 2];
        {
            let words = st.text.mapped_mut().expect("host-visible");
            let mut at = 0usize;
            for (k, (g, lines)) in boxes
                .iter()
                .enumerate()
                .filter_map(|(k, b)| Some((k, b.as_ref()?)))
            {
                let cols = g.cols as usize;
                let n = lines.len() * cols;
                if at + n > MAX_CHARS {
                    break;
                }
                firsts[k] = Some(at as u32);
                for (li, line) in lines.iter().enumerate() {
                    let mut chars = line.chars();
                    for k in 0..cols {
                        let c = chars.next().map_or(0u32, |c| {
                            if c.is_ascii() {
                                c as u32
                            } else {
                                b'?' as u32
                            }
                        });
                        let o = (FONT_WORDS + at + li * cols + k) * 4;
                        words[o..o + 4].copy_from_slice(&c.to_le_bytes());
                    }
                }
                at += n;
            }
        }
        let (set, text) = (st.bound.as_ref().expect("bound").2, &st.text);
        fr.buffer(text, Access::HostWrite);
        for ((g, lines), first) in boxes
            .iter()
            .zip(firsts)
            .filter_map(|(b, f)| Some((b.as_ref()?, f?)))
        {
            fr.buffer(text, Access::ComputeStorageRead);
            fr.image(picture, Access::ComputeReadWrite);
            let push = [g.y0, g.w, g.h, g.scale, lines.len() as u32, g.cols, first];
            let rec = fr.rec();
            rec.bind(&self.pipeline, set);
            rec.push_words(&self.layout, &push);
            rec.dispatch(g.w.div_ceil(16), g.h.div_ceil(16));
        }
        fr.mark("overlay", 1);
        Ok(())
    }
}

/// Pixel scale of the 8x8 glyphs for a frame of this width.
pub fn scale_for(width: u32) -> u32 {
    (width / 480).clamp(1, 4)
}

/// Draws `lines` in a darkened box at the top-left (`bottom`: at the bottom).
pub fn draw_box(frame: &mut Frame, lines: &[String], bottom: bool) {
    if lines.is_empty() || frame.width < 8 || frame.height < 8 {
        return;
    }
    let s = scale_for(frame.width);
    let line_h = 10 * s;
    let cols = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0) as u32;
    let w = (cols * 8 * s + 8 * s).min(frame.width);
    let h = (lines.len() as u32 * line_h + 6 * s).min(frame.height);
    let y0 = if bottom { frame.height - h } else { 0 };
    // Darken, so text stays legible over any style.
    for y in y0..y0 + h {
        for x in 0..w {
            let i = ((y * frame.width + x) * 4) as usize;
            for c in &mut frame.rgba[i..i + 3] {
                *c /= 4;
            }
        }
    }
    for (n, line) in lines.iter().enumerate() {
        draw_text(frame, 4 * s, y0 + 3 * s + n as u32 * line_h, s, line);
    }
}

/// Draws one line of ASCII text in white at (`x`, `y`), glyphs scaled by `s`.
pub fn draw_text(frame: &mut Frame, x: u32, y: u32, s: u32, text: &str) {
    draw_text_in(frame, x, y, s, text, [255, 255, 255]);
}

/// [`draw_text`] in colour `rgb`.
pub fn draw_text_in(frame: &mut Frame, x: u32, y: u32, s: u32, text: &str, rgb: [u8; 3]) {
    for (k, ch) in text.chars().enumerate() {
        let glyph = BASIC_LEGACY[if ch.is_ascii() {
            ch as usize
        } else {
            b'?' as usize
        }];
        let gx = x + k as u32 * 8 * s;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8u32 {
                // Bit 0 is the leftmost pixel.
                if bits >> col & 1 == 0 {
                    continue;
                }
                for dy in 0..s {
                    for dx in 0..s {
                        let (px, py) = (gx + col * s + dx, y + row as u32 * s + dy);
                        if px < frame.width && py < frame.height {
                            let i = ((py * frame.width + px) * 4) as usize;
                            frame.rgba[i..i + 3].copy_from_slice(&rgb);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_lands_in_the_box_and_nowhere_else() {
        let mut f = Frame::new(640, 480);
        f.rgba.fill(128);
        draw_box(&mut f, &["Hi".to_string()], false);
        let white: Vec<(u32, u32)> = (0..480)
            .flat_map(|y| (0..640).map(move |x| (x, y)))
            .filter(|(x, y)| f.rgba[((y * 640 + x) * 4) as usize] == 255)
            .collect();
        assert!(!white.is_empty());
        // Two glyphs of 8 px, at scale 1, from x = 4.
        assert!(white.iter().all(|(x, y)| *x >= 4 && *x < 20 && *y < 16));
        // Darkened box, untouched elsewhere.
        assert_eq!(f.rgba[((2 * 640 + 1) * 4) as usize], 32);
        assert_eq!(f.rgba[((100 * 640 + 100) * 4) as usize], 128);
    }

    #[test]
    fn tiny_frames_are_left_alone() {
        // Mid grey: darkening or text would both change it.
        for (w, h) in [(3, 3), (7, 100), (100, 7)] {
            let mut f = Frame::new(w, h);
            f.rgba.fill(128);
            draw_box(&mut f, &["text".to_string()], true);
            assert!(f.rgba.iter().all(|v| *v == 128), "{w}x{h}");
        }
        // From 8x8 on it draws, clipped to the frame.
        let mut f = Frame::new(8, 8);
        f.rgba.fill(128);
        draw_box(&mut f, &["text".to_string()], true);
        assert!(f.rgba.iter().any(|v| *v != 128));
    }
}
