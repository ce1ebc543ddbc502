//! The frame driver: one camera frame becomes one recorded command buffer,
//! submitted once. Native camera bytes are uploaded into the slot's buffer,
//! converted to RGBA on the GPU, filtered, drawn on, filtered again, copied
//! out only when a screenshot wants the pixels, written on by the overlay
//! (into a copy, so the picture stays clean) and blitted into the window.
//! The CPU waits only for the slot it reuses; what that slot's last frame
//! produced (readback, GPU times) is collected then.
#![forbid(unsafe_code)]

use super::overlay::OverlayPass;
use super::{App, ScreenshotInfo};
use crate::capture::source::{CapturedFrame, Pixels};
use crate::filters::camera::{CameraConvert, CameraFormat, ConvertBuffers};
use crate::filters::video_out::{VideoBuffer, VideoConvert, VideoSource};
use crate::frame::Frame;
use crate::gpu::{
    vk, Access, Acquired, Buffer, Context, FrameLoop, Image, Label, MemoryLocation, PassTime,
    PresentOutcome, PICTURE_USAGE,
};
use crate::outputs::VideoFormat;
use crate::scene::renderer::DrawParams;
use anyhow::{Context as _, Result};
use std::time::{Duration, Instant};

/// A slot's upload buffer: RGBA copied into the picture, or a native
/// format converted by a compute pass.
enum Input {
    Rgba(Buffer, (u32, u32)),
    Native(ConvertBuffers),
}

/// What a frame's readback is for.
pub(super) enum Shot {
    /// `--screenshot-at`.
    At(Box<ScreenshotInfo>),
    /// F12 / Print.
    Key,
    /// n: a comic panel of this frame, and seconds since the key.
    Comic(u64, f64),
}

#[derive(Default)]
struct SlotIo {
    input: Option<Input>,
    picture: Option<Image>,
    /// The picture with the overlay drawn on it (only while text shows).
    display: Option<Image>,
    readback: Option<Buffer>,
    /// Readbacks recorded in the slot's frame, collected when it comes round.
    pending: Vec<Shot>,
    /// The picture packed for the YUV conversions, and one buffer per
    /// format in use.
    yuv_source: Option<VideoSource>,
    yuv: Vec<VideoBuffer>,
    /// The formats the slot's frame converted (collected with `pending`).
    pending_yuv: Vec<VideoFormat>,
}

/// The GPU side of the live loop.
pub(super) struct FrameGpu {
    pub frames: FrameLoop,
    convert: CameraConvert,
    video: VideoConvert,
    overlay: OverlayPass,
    slots: Vec<SlotIo>,
    /// The slot whose picture holds the newest frame.
    last: Option<usize>,
    /// Render-thread CPU time per frame, waits excluded.
    pub cpu_ms: Vec<f64>,
}

/// Where a frame's picture comes from.
enum Source<'p> {
    Camera(&'p Pixels),
    /// The newest picture again (the camera is gone; the message shows).
    Again,
}

fn image(ctx: &Context, name: &str, w: u32, h: u32) -> Result<Image> {
    Ok(ctx.create_image(name, w, h, vk::Format::R8G8B8A8_UNORM, PICTURE_USAGE)?)
}

/// Makes `slot` hold an image of `w` x `h` (the slot's old frame is done).
fn sized(ctx: &Context, slot: &mut Option<Image>, name: &str, w: u32, h: u32) -> Result<()> {
    if slot.as_ref().is_some_and(|i| (i.width, i.height) == (w, h)) {
        return Ok(());
    }
    *slot = None;
    *slot = Some(image(ctx, name, w, h)?);
    Ok(())
}

impl FrameGpu {
    pub fn new(ctx: &Context, in_flight: usize) -> Result<FrameGpu> {
        let frames = ctx.create_frame_loop("live frame", in_flight)?;
        let convert = CameraConvert::new(ctx)?;
        let video = VideoConvert::new(ctx)?;
        let overlay = OverlayPass::new(ctx)?;
        Ok(FrameGpu {
            frames,
            convert,
            video,
            overlay,
            slots: (0..in_flight).map(|_| SlotIo::default()).collect(),
            last: None,
            cpu_ms: Vec::with_capacity(crate::gpu::STATS_RESERVE),
        })
    }

    /// Writes the camera's bytes into the slot's upload buffer.
    fn write_input(&mut self, ctx: &Context, slot: usize, pixels: &Pixels) -> Result<()> {
        let io = &mut self.slots[slot];
        match pixels {
            Pixels::Rgba(f) => {
                let fits =
                    matches!(&io.input, Some(Input::Rgba(_, s)) if *s == (f.width, f.height));
                if !fits {
                    self.drop_input(slot);
                    let b = ctx.create_buffer(
                        "camera rgba upload",
                        f.rgba.len() as u64,
                        vk::BufferUsageFlags::TRANSFER_SRC,
                        MemoryLocation::CpuToGpu,
                    )?;
                    self.slots[slot].input = Some(Input::Rgba(b, (f.width, f.height)));
                }
                let Some(Input::Rgba(b, _)) = &mut self.slots[slot].input else {
                    unreachable!("made above");
                };
                b.mapped_mut().expect("host-visible")[..f.rgba.len()].copy_from_slice(&f.rgba);
            }
            Pixels::Native {
                format,
                width,
                height,
                data,
            } => {
                let cf = CameraFormat::from_pixel_format(*format)
                    .context("MJPEG frames arrive decoded")?;
                let fits =
                    matches!(&io.input, Some(Input::Native(b)) if b.matches(cf, *width, *height));
                if !fits {
                    self.drop_input(slot);
                    let b = self.convert.buffers(ctx, cf, *width, *height, false)?;
                    self.slots[slot].input = Some(Input::Native(b));
                }
                let Some(Input::Native(b)) = &mut self.slots[slot].input else {
                    unreachable!("made above");
                };
                b.raw.mapped_mut().expect("host-visible")[..data.len()].copy_from_slice(data);
            }
        }
        Ok(())
    }

    fn drop_input(&mut self, slot: usize) {
        self.slots[slot].input = None;
    }

    fn prepare_readback(&mut self, ctx: &Context, slot: usize, w: u32, h: u32) -> Result<()> {
        let bytes = w as u64 * h as u64 * 4;
        let io = &mut self.slots[slot];
        if io.readback.as_ref().is_some_and(|b| b.size() == bytes) {
            return Ok(());
        }
        io.readback = None;
        io.readback = Some(ctx.create_buffer(
            "screenshot readback",
            bytes,
            vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
        )?);
        Ok(())
    }

    /// The pixels the slot's finished frame copied out, with what they are for.
    fn take_readback(&mut self, slot: usize) -> Option<(Frame, Vec<Shot>)> {
        let io = &mut self.slots[slot];
        if io.pending.is_empty() {
            return None;
        }
        let pic = io.picture.as_ref()?;
        let b = io.readback.as_ref()?;
        let bytes = (pic.width * pic.height * 4) as usize;
        let frame = Frame {
            width: pic.width,
            height: pic.height,
            rgba: b.mapped().expect("host-readable")[..bytes].to_vec(),
        };
        Some((frame, std::mem::take(&mut io.pending)))
    }

    /// Makes the slot hold a YUV buffer per format for its picture; a
    /// format the size does not suit is left out (its outputs are stopped
    /// by the caller).
    fn prepare_yuv(
        &mut self,
        ctx: &Context,
        slot: usize,
        formats: &[VideoFormat],
    ) -> Result<Vec<(VideoFormat, String)>> {
        let io = &mut self.slots[slot];
        let picture = io.picture.as_ref().expect("sized");
        let mut refused = Vec::new();
        for f in formats {
            if let Err(e) = f.check_size(picture.width, picture.height) {
                refused.push((*f, e));
            }
        }
        let fits = || {
            formats
                .iter()
                .copied()
                .filter(|f| f.check_size(picture.width, picture.height).is_ok())
        };
        if fits().next().is_none() {
            return Ok(refused);
        }
        if !io.yuv_source.as_ref().is_some_and(|s| s.serves(picture)) {
            io.yuv.clear();
            io.yuv_source = None;
            io.yuv_source = Some(self.video.source(ctx, picture)?);
        }
        let source = io.yuv_source.as_ref().expect("made");
        for f in fits() {
            if !io.yuv.iter().any(|b| b.format == f && b.fed_by(source)) {
                io.yuv.push(self.video.buffer(ctx, source, f)?);
            }
        }
        Ok(refused)
    }

    /// The newest picture's size.
    fn last_size(&self) -> Option<(u32, u32)> {
        let p = self.slots[self.last?].picture.as_ref()?;
        Some((p.width, p.height))
    }
}

/// Frames before the render thread's allocations are counted: every slot
/// has been used, its targets made and every label seen.
pub(super) const ALLOC_WARM_UP: u64 = 30;

impl App<'_> {
    /// One camera frame through the whole loop.
    pub(super) fn process(&mut self, cf: CapturedFrame) -> Result<()> {
        let t_frame = Instant::now();
        if self.frames == ALLOC_WARM_UP {
            self.allocs_from = crate::alloc::this_thread().map(|n| (self.frames, n));
        }
        self.timing
            .span_between("captured", "capture", cf.captured, cf.captured);
        self.timing
            .span_between("make frame", "capture", cf.making.0, cf.making.1);
        let (w, h) = cf.pixels.size();
        let k = self.intrinsics_for(w, h)?;
        let pixels = cf.pixels;
        if let Some(c) = &mut self.calib {
            let n = self.frames + 1;
            let every = self
                .o
                .calibration_every
                .is_some_and(|e| e > 0 && n.is_multiple_of(e));
            if std::mem::take(&mut c.want) || every {
                c.take(&pixels.to_rgba(), format!("frame {n}"));
            }
        }
        if self.marker_on && self.calib.is_none() {
            if let Some(t) = &self.tracker {
                t.submit(pixels.clone(), cf.sequence, cf.captured);
            }
        }
        let t = Instant::now();
        self.ensure_chains()?;
        self.update_pose();
        self.timing.span("chains + pose", "render", t);
        let minimized = self.window_size.0 == 0 || self.window_size.1 == 0;
        self.frames += 1;
        if minimized {
            // Nothing to show: no GPU work, the loop goes on (the frame
            // still counts for --frames).
            return Ok(());
        }
        let mut shots = Vec::new();
        if let Some((n, path)) = &self.shot_at {
            if *n == self.frames && self.outputs.screenshot.is_some() {
                shots.push(Shot::At(Box::new(ScreenshotInfo {
                    frame: self.frames,
                    sequence: cf.sequence,
                    tracked: self.pose.as_deref().cloned(),
                    path: path.clone(),
                })));
            }
        }
        if std::mem::take(&mut self.want_shot) {
            shots.push(Shot::Key);
        }
        if let Some((pressed, due)) = self.comic_due {
            let now = Instant::now();
            if now >= due {
                self.comic_due = None;
                shots.push(Shot::Comic(self.frames, (now - pressed).as_secs_f64()));
            }
        }
        // The frame's objects, in a vector kept from the last frame.
        let mut draw = std::mem::take(&mut self.draw);
        draw.clear();
        // While calibrating, nothing is drawn over the camera.
        let shown = if self.calib.is_some() {
            0
        } else {
            self.entries.len()
        };
        for i in 0..shown {
            if let Some(t) = self.entries[i].held {
                let o = self.object(i)?;
                draw.push((o, self.params(&self.entries[i], &t.pose, &k)));
            }
        }
        let rendered = self.render_frame(Source::Camera(&pixels), &draw, shots, Some(cf.captured));
        self.draw = draw;
        rendered?;
        self.timing.span("frame", "render", t_frame);
        self.allocs_to = crate::alloc::this_thread().map(|n| (self.frames, n));
        if let Some(saved) = self.reloaded.take() {
            let ms = std::time::SystemTime::now()
                .duration_since(saved)
                .map_or(0.0, |d| d.as_secs_f64() * 1e3);
            eprintln!(
                "npr-ar: the reloaded style's first frame was submitted {ms:.0} ms after the save"
            );
        }
        if self.frames == 1 && self.watch.is_some() {
            eprintln!(
                "npr-ar: watching {} (saving it reloads the style)",
                self.o.style
            );
        }
        Ok(())
    }

    /// The newest picture again, with the overlay (the camera is gone).
    pub(super) fn show_again(&mut self) -> Result<()> {
        let shots = if std::mem::take(&mut self.want_shot) {
            vec![Shot::Key]
        } else {
            Vec::new()
        };
        self.render_frame(Source::Again, &[], shots, None)
    }

    /// The newest tracking result: held for `hold_frames` misses.
    fn update_pose(&mut self) {
        let tracked = if self.marker_on {
            self.tracker.as_ref().and_then(|t| t.latest())
        } else {
            None
        };
        let Some(tr) = tracked else { return };
        if tr.sequence == self.last_tracked_seq {
            return;
        }
        self.last_tracked_seq = tr.sequence;
        self.last_tracking_ms = (tr.finished - tr.started).as_secs_f64() * 1e3;
        self.timing
            .span_between("detect + pose", "tracking", tr.started, tr.finished);
        // Each object is held on its own: one marker's loss hides only
        // its object.
        let hold = self.o.hold_frames;
        for (e, t) in self.entries.iter_mut().zip(&tr.targets) {
            match t {
                Some(t) => {
                    e.held = Some(*t);
                    e.misses = 0;
                }
                None => {
                    e.misses += 1;
                    if e.misses > hold {
                        e.held = None;
                    }
                }
            }
        }
        if tr.first().is_some() {
            self.pose = Some(tr);
        } else if self.entries.iter().all(|e| e.held.is_none()) {
            self.pose = None;
        }
    }

    /// Records, submits and presents one frame.
    fn render_frame(
        &mut self,
        source: Source<'_>,
        draw: &[(usize, DrawParams)],
        shots: Vec<Shot>,
        captured: Option<Instant>,
    ) -> Result<()> {
        let t_wait = Instant::now();
        let slot = self.gpu.frames.begin(&self.ctx)?;
        let waited = t_wait.elapsed();
        let t_collect = Instant::now();
        self.collect(slot)?;
        self.timing.span("collect", "render", t_collect);
        let t_cpu = Instant::now();
        let (w, h) = match &source {
            Source::Camera(p) => p.size(),
            Source::Again => self.gpu.last_size().unwrap_or(self.o.camera_size),
        };
        if let Source::Camera(p) = &source {
            self.gpu.write_input(&self.ctx, slot, p)?;
        }
        self.overlay_lines();
        // Taken for the frame and put back: the next frame rewrites them.
        let top = std::mem::take(&mut self.overlay_top);
        let bottom = std::mem::take(&mut self.overlay_bottom);
        let with_text = !top.as_slice().is_empty() || !bottom.as_slice().is_empty();
        {
            let io = &mut self.gpu.slots[slot];
            sized(&self.ctx, &mut io.picture, "picture", w, h)?;
            if with_text {
                sized(&self.ctx, &mut io.display, "picture with overlay", w, h)?;
            }
        }
        if !shots.is_empty() {
            self.gpu.prepare_readback(&self.ctx, slot, w, h)?;
        }
        // Camera frames go out; a repeated picture (the camera is gone) does not.
        let mut formats = std::mem::take(&mut self.yuv_formats);
        if let Source::Camera(_) = &source {
            self.streams.formats_into(&mut formats);
        }
        if !formats.is_empty() {
            for (f, why) in self.gpu.prepare_yuv(&self.ctx, slot, &formats)? {
                self.streams.refuse(f, &why);
                formats.retain(|x| *x != f);
            }
        }
        let t_acquire = Instant::now();
        let acquired = match &mut self.presenter {
            Some(p) => self.ctx.acquire(p, slot)?,
            None => Acquired::Skipped(PresentOutcome::Minimized),
        };
        let acquire_wait = t_acquire.elapsed();
        let App {
            ctx,
            gpu,
            pre,
            post,
            objects,
            presenter,
            ..
        } = self;
        let FrameGpu {
            frames,
            convert,
            video,
            overlay,
            slots,
            last,
            ..
        } = gpu;
        let previous = last.filter(|l| *l != slot);
        let (io, prev) = if let Some(l) = previous {
            let (a, b) = if l < slot {
                let (lo, hi) = slots.split_at_mut(slot);
                (&mut hi[0], lo[l].picture.as_ref())
            } else {
                let (lo, hi) = slots.split_at_mut(l);
                (&mut lo[slot], hi[0].picture.as_ref())
            };
            (a, b)
        } else {
            (&mut slots[slot], None)
        };
        let fresh = last.is_none();
        let want_readback = !shots.is_empty();
        frames.record(ctx, slot, |fr| -> Result<()> {
            let picture = io.picture.as_ref().expect("sized");
            match (&source, &io.input) {
                (Source::Camera(_), Some(Input::Rgba(b, _))) => {
                    fr.buffer(b, Access::HostWrite);
                    fr.count_upload(b.size());
                    fr.buffer(b, Access::TransferRead);
                    fr.image_discard(picture, Access::TransferWrite);
                    fr.rec().copy_buffer_to_image(b, picture, w);
                }
                (Source::Camera(_), Some(Input::Native(b))) => {
                    let (raw, rgba) = (&b.raw, &b.rgba);
                    fr.buffer(raw, Access::HostWrite);
                    fr.count_upload(b.bytes());
                    fr.buffer(raw, Access::ComputeStorageRead);
                    fr.buffer(rgba, Access::ComputeWrite);
                    convert.record_dispatch(fr.rec(), b);
                    fr.buffer(rgba, Access::TransferRead);
                    fr.image_discard(picture, Access::TransferWrite);
                    fr.rec().copy_buffer_to_image(rgba, picture, w);
                }
                (Source::Camera(_), None) => unreachable!("written before"),
                (Source::Again, _) => match prev {
                    Some(p) if (p.width, p.height) == (w, h) => {
                        fr.image(p, Access::TransferRead);
                        fr.image_discard(picture, Access::TransferWrite);
                        fr.rec().blit(p, picture);
                    }
                    // The slot's own picture is the newest, or nothing was
                    // shown yet (black).
                    _ if !fresh && prev.is_none() => {}
                    _ => {
                        fr.image_discard(picture, Access::TransferWrite);
                        fr.rec().clear(picture, [0.0, 0.0, 0.0, 1.0]);
                    }
                },
            }
            fr.mark("upload", 0);
            if let Source::Camera(_) = source {
                if let Some(c) = pre {
                    c.record(ctx, fr, picture, "pre")?;
                }
                for (i, params) in draw {
                    objects[*i].renderer.record(ctx, fr, picture, params)?;
                }
                if let Some(c) = post {
                    c.record(ctx, fr, picture, "post")?;
                }
            }
            if let (false, Some(src)) = (formats.is_empty(), &io.yuv_source) {
                let bufs = io.yuv.iter().filter(|b| formats.contains(&b.format));
                video.record(fr, picture, src, bufs);
                fr.mark("output yuv", 0);
            }
            if want_readback {
                let rb = io.readback.as_ref().expect("prepared");
                fr.image(picture, Access::TransferRead);
                fr.buffer(rb, Access::TransferWrite);
                fr.rec().copy_image_to_buffer(picture, rb, w);
                fr.count_readback(rb.size());
                fr.buffer(rb, Access::HostRead);
                fr.mark("readback", 0);
            }
            let shown = if with_text {
                let d = io.display.as_ref().expect("sized");
                fr.image(picture, Access::TransferRead);
                fr.image_discard(d, Access::TransferWrite);
                fr.rec().blit(picture, d);
                overlay.record(ctx, fr, d, top.as_slice(), bottom.as_slice())?;
                d
            } else {
                picture
            };
            if let (Acquired::Image(index), Some(p)) = (acquired, presenter.as_ref()) {
                ctx.record_blit(p, fr, shown, index);
                fr.mark("present blit", 0);
            }
            Ok(())
        })?;
        let semaphores = match (acquired, presenter.as_ref()) {
            (Acquired::Image(i), Some(p)) => Some(([p.acquired(slot)], [p.rendered(i)])),
            _ => None,
        };
        let (waits, signals): (&[_], &[_]) = match &semaphores {
            Some((w, s)) => (w, s),
            None => (&[], &[]),
        };
        frames.submit(ctx, slot, waits, signals)?;
        io.pending = shots;
        io.pending_yuv = formats;
        *last = Some(slot);
        let cpu = t_cpu.elapsed().saturating_sub(acquire_wait);
        gpu.cpu_ms.push(cpu.as_secs_f64() * 1e3);
        (self.overlay_top, self.overlay_bottom) = (top, bottom);
        self.timing.span("record + submit", "render", t_cpu);
        if self.first_frame_s.is_none() {
            self.first_frame_s = Some(self.launched.elapsed().as_secs_f64());
        }
        self.timing.span_between(
            "wait for slot",
            "render",
            t_wait,
            t_wait + waited.max(Duration::from_nanos(1)),
        );
        let t_present = Instant::now();
        let outcome = match (acquired, &mut self.presenter) {
            (Acquired::Image(i), Some(p)) => {
                let o = self.ctx.queue_present(p, i)?;
                self.timing.span("present", "render", t_present);
                o
            }
            // Headless, a frame is out when it is submitted.
            (_, None) if self.o.headless => PresentOutcome::Presented,
            (Acquired::Skipped(o), _) => o,
            (Acquired::Image(_), None) => PresentOutcome::Minimized,
        };
        if let (PresentOutcome::Presented, Some(c)) = (outcome, captured) {
            self.timing.presented(c);
        }
        Ok(())
    }

    /// What the frame that last ran in `slot` left: its GPU times and its readback.
    pub(super) fn collect(&mut self, slot: usize) -> Result<()> {
        self.gpu
            .frames
            .take_times(&self.ctx, slot, &mut self.marks)?;
        if !self.marks.is_empty() {
            group_marks(&self.marks, &mut self.span_names, &mut self.last_gpu);
            let started = self.gpu.frames.last_start();
            self.timing
                .gpu_spans(&self.last_gpu, started, Instant::now());
            for (label, ms) in &self.last_gpu {
                self.totals.add(label, *ms);
            }
        }
        // The YUV frames the slot's frame converted, read in place; the
        // formats' vector goes back for the next frame to fill.
        let mut formats = std::mem::take(&mut self.gpu.slots[slot].pending_yuv);
        for f in formats.drain(..) {
            if let Some(b) = self.gpu.slots[slot].yuv.iter().find(|b| b.format == f) {
                self.streams.deliver(f, b.width, b.height, b.frame());
            }
        }
        self.yuv_formats = formats;
        if let Some((frame, shots)) = self.gpu.take_readback(slot) {
            for shot in shots {
                match shot {
                    Shot::At(info) => {
                        if let Some(out) = self.outputs.screenshot.take() {
                            let png = crate::io::encode_png(
                                frame.width,
                                frame.height,
                                &frame.rgba,
                                None,
                            )?;
                            out.write_whole(&png)?;
                            self.screenshot = Some(*info);
                        }
                    }
                    Shot::Key => match self.save_screenshot(&frame) {
                        Ok(p) => eprintln!("npr-ar: screenshot {p}"),
                        Err(e) => eprintln!("npr-ar: screenshot failed: {e:#}"),
                    },
                    Shot::Comic(n, waited) => self.comic_panel(&frame, n, waited),
                }
            }
        }
        Ok(())
    }

    /// Collects every slot (at the end of the run: a last screenshot is
    /// still in flight).
    pub(super) fn collect_all(&mut self) -> Result<()> {
        self.gpu.frames.wait_all(&self.ctx)?;
        for slot in 0..self.gpu.frames.in_flight() {
            self.collect(slot)?;
        }
        Ok(())
    }
}

/// GPU spans from a frame's marks into `out`: consecutive dispatches of
/// one filter summed under "stage: filter xN". `names` keeps the "xN"
/// names made so far, so a frame like the last one allocates nothing.
fn group_marks(
    marks: &[PassTime],
    names: &mut Vec<(Label, u32, Label)>,
    out: &mut Vec<(Label, f64)>,
) {
    out.clear();
    // Passes summed in the last span so far.
    let mut run = 0;
    for (label, passes, ms) in marks {
        if let Some(l) = out.last_mut().filter(|l| l.0 == *label && *passes > 0) {
            l.1 += ms;
            run += passes;
            continue;
        }
        name_run(out, run, names);
        out.push((label.clone(), *ms));
        run = *passes;
    }
    name_run(out, run, names);
}

/// Renames the last span "label xN" when it covers `run` > 1 passes.
fn name_run(out: &mut [(Label, f64)], run: u32, names: &mut Vec<(Label, u32, Label)>) {
    let Some(last) = out.last_mut().filter(|_| run > 1) else {
        return;
    };
    let made = names.iter().find(|(l, n, _)| *n == run && *l == last.0);
    last.0 = match made {
        Some(m) => m.2.clone(),
        None => {
            let name = Label::from(format!("{} x{run}", last.0));
            names.push((last.0.clone(), run, name.clone()));
            name
        }
    };
}

#[cfg(test)]
mod tests {
    use crate::gpu::Label;

    #[test]
    fn marks_group_by_filter() {
        let m = |l: &'static str, n, ms| (Label::from(l), n, ms);
        let marks = [
            m("upload", 0, 1.0),
            m("pre: mean", 2, 2.0),
            m("pre: mean", 1, 1.0),
            m("pre: snn", 1, 3.0),
            m("pre: snn", 0, 0.5),
            m("readback", 0, 0.5),
        ];
        let (mut names, mut g) = (Vec::new(), Vec::new());
        super::group_marks(&marks, &mut names, &mut g);
        let labels: Vec<&str> = g.iter().map(|s| &*s.0).collect();
        assert_eq!(
            labels,
            ["upload", "pre: mean x3", "pre: snn", "pre: snn", "readback"]
        );
        assert_eq!(g[1].1, 3.0);
        // The next frame reuses the name made for "x3".
        let made = names.len();
        super::group_marks(&marks, &mut names, &mut g);
        assert_eq!((names.len(), &*g[1].0), (made, "pre: mean x3"));
    }
}
