//! The frame recorder and frames in flight.
//!
//! A frame is one command buffer, submitted once. Stages declare what each
//! command does to each resource ([`FrameRecorder::image`],
//! [`FrameRecorder::buffer`]) and the recorder writes the barriers: it keeps
//! every resource's last write, the stages that read it since, what that
//! write has been made visible to, and an image's layout. The state persists
//! across frames ([`SyncState`]), and frames are submitted in the order they
//! are recorded on one queue, so a history image written by frame N and read
//! by frame N+1 gets the barrier it needs, as does a per-slot image reused
//! `frames_in_flight` frames later (WAR against the old frame's reads).
//!
//! [`FrameLoop`] holds the slots: a command buffer, fence and timestamp pool
//! each. `begin` waits only for the slot it reuses; readbacks and GPU times
//! of the frame that ran in that slot are collected then, never by stalling.

use super::{check, TimestampPool};
use super::{Access, Buffer, CommandStream, Context, Image, MemoryLocation, Recorder, Result};
use ash::vk;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant};
use vk::{AccessFlags2 as A, PipelineStageFlags2 as S};

/// What the recorder knows about one resource.
#[derive(Clone, Copy, Debug)]
struct State {
    layout: vk::ImageLayout,
    /// The last write (or layout transition) not yet waited for by a write.
    write: Option<(S, A)>,
    /// Stages that read since the last write (a write waits for them: WAR).
    readers: S,
    /// What the last write has been made visible to.
    visible: (S, A),
    /// The frame that last touched it (stale entries are pruned).
    frame: u64,
    /// Frames of the last write and the newest read: once they are known
    /// finished (a fence), nothing has to wait for them any more.
    write_frame: u64,
    read_frame: u64,
}

impl State {
    fn new(frame: u64) -> State {
        State {
            layout: vk::ImageLayout::UNDEFINED,
            write: None,
            readers: S::NONE,
            visible: (S::NONE, A::NONE),
            frame,
            write_frame: 0,
            read_frame: 0,
        }
    }

    /// The write and readers a new access must still wait for: accesses of
    /// frames that have finished (their fence was waited) drop out. A
    /// finished write still has to be made visible to a reader (the fence
    /// made it available only), so it stays as a write with no stage.
    fn pending(&self, completed: u64) -> (Option<(S, A)>, S) {
        let write = self.write.map(|(s, a)| {
            if self.write_frame < completed {
                (S::NONE, A::NONE)
            } else {
                (s, a)
            }
        });
        let readers = if self.read_frame < completed {
            S::NONE
        } else {
            self.readers
        };
        (write, readers)
    }
}

/// The last access of every resource, kept across frames.
#[derive(Default)]
pub struct SyncState {
    states: HashMap<u64, State>,
    frame: u64,
    emitted: u64,
    /// Frames before this one have finished (set by [`FrameLoop::begin`]:
    /// one queue finishes frames in order).
    completed: u64,
    /// Test aid: the barrier with this number (counted from 0 over the
    /// state's life) is not recorded, so synchronization validation must
    /// report the hazard it guarded.
    pub skip_barrier: Option<u64>,
    /// Test aid: when set, a line per barrier written ("image"/"memory",
    /// stages and accesses), in the order they are numbered.
    pub log: Option<Vec<String>>,
}

impl SyncState {
    /// Barriers written so far (image barriers, plus one per merged memory barrier).
    pub fn barriers(&self) -> u64 {
        self.emitted
    }
}

/// Per-frame counts, summed over the frames a loop ran.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct FrameCounters {
    pub frames: u64,
    pub submits: u64,
    /// `begin` calls that found the slot's fence unsignalled and blocked.
    pub fence_waits: u64,
    /// Bytes the GPU reads from host-written memory (camera frames, uniforms excluded).
    pub upload_bytes: u64,
    /// Bytes copied into host-readable memory for the CPU.
    pub readback_bytes: u64,
    pub barriers: u64,
}

/// A timestamp's name: a literal, or text made once (a chain names its
/// passes when it is built), so marking and timing a frame never allocate.
#[derive(Clone, Debug)]
pub enum Label {
    Static(&'static str),
    Shared(Arc<str>),
}

impl std::ops::Deref for Label {
    type Target = str;
    fn deref(&self) -> &str {
        match self {
            Label::Static(s) => s,
            Label::Shared(s) => s,
        }
    }
}

impl std::borrow::Borrow<str> for Label {
    fn borrow(&self) -> &str {
        self
    }
}

// Compared and hashed as its text, as `Borrow<str>` requires.
impl PartialEq for Label {
    fn eq(&self, other: &Label) -> bool {
        **self == **other
    }
}

impl Eq for Label {}

impl std::hash::Hash for Label {
    fn hash<H: std::hash::Hasher>(&self, h: &mut H) {
        (**self).hash(h)
    }
}

// `pad` keeps a format's width and alignment ("{label:<22}").
impl std::fmt::Display for Label {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self)
    }
}

impl From<&'static str> for Label {
    fn from(s: &'static str) -> Label {
        Label::Static(s)
    }
}

impl From<String> for Label {
    fn from(s: String) -> Label {
        Label::Shared(s.into())
    }
}

/// One mark's GPU time: its label, the passes it covers and milliseconds.
pub type PassTime = (Label, u32, f64);

/// A timestamp written after the named work, with how many passes it covers.
#[derive(Clone, Debug)]
pub struct Mark {
    pub label: Label,
    pub passes: u32,
}

/// Records one frame's commands with automatic barriers.
pub struct FrameRecorder<'r, 'a> {
    rec: &'r mut Recorder<'a>,
    sync: &'r mut SyncState,
    counters: &'r mut FrameCounters,
    timestamps: Option<&'r TimestampPool>,
    marks: &'r mut Vec<Mark>,
    /// Pending image barriers (the loop's vector, reused every frame).
    images: &'r mut Vec<vk::ImageMemoryBarrier2<'static>>,
    memory: Option<(S, A, S, A)>,
    slot: usize,
    frame: u64,
}

const HOST: S = S::HOST;

impl<'a> FrameRecorder<'_, 'a> {
    /// Barriers numbered so far (the next one written gets this number).
    pub fn barriers(&self) -> u64 {
        self.sync.emitted + (self.images.len() + self.memory.iter().count()) as u64
    }

    /// The slot this frame runs in (index of per-slot resources).
    pub fn slot(&self) -> usize {
        self.slot
    }

    /// The frame's number in its loop, from 0.
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// The next command does `access` to `image`, keeping its contents.
    pub fn image(&mut self, image: &Image, access: Access) {
        self.use_image(image, access, false);
    }

    /// The next command overwrites all of `image`: old contents are dropped
    /// (layout from UNDEFINED), but earlier reads and writes are still waited for.
    pub fn image_discard(&mut self, image: &Image, access: Access) {
        self.use_image(image, access, true);
    }

    /// The next command does `access` to `buffer`.
    pub fn buffer(&mut self, buffer: &Buffer, access: Access) {
        let (ds, da) = access.stages_access();
        let frame = self.frame;
        let (st, write, readers) = lookup(self.sync, buffer.id, frame);
        if access == Access::HostWrite {
            // The submission makes host writes visible to every later
            // command; the slot's fence ordered the GPU's earlier use.
            *st = State {
                write: None,
                readers: S::NONE,
                visible: (S::ALL_COMMANDS, A::MEMORY_READ),
                ..*st
            };
            return;
        }
        if access.is_write() {
            let (ws, wa) = write.unwrap_or((S::NONE, A::NONE));
            let src = (ws | readers) & !HOST;
            if !src.is_empty() {
                merge(&mut self.memory, (src, wa, ds, da));
            }
            st.write = Some((ds, da));
            st.write_frame = frame;
            st.readers = S::NONE;
            st.visible = (S::NONE, A::NONE);
        } else {
            if let Some((ws, wa)) = write {
                if !(st.visible.0.contains(ds) && st.visible.1.contains(da)) {
                    merge(&mut self.memory, (ws, wa, ds, da));
                    st.visible = (st.visible.0 | ds, st.visible.1 | da);
                }
            }
            st.readers = readers | ds;
            st.read_frame = frame;
        }
    }

    fn use_image(&mut self, image: &Image, access: Access, discard: bool) {
        let (ds, da) = access.stages_access();
        let layout = access.layout();
        let frame = self.frame;
        let (st, write, readers) = lookup(self.sync, image.id, frame);
        let transition = st.layout != layout || (discard && !access.is_write());
        let (ws, wa) = write.unwrap_or((S::NONE, A::NONE));
        if access.is_write() || transition {
            let old = if discard {
                vk::ImageLayout::UNDEFINED
            } else {
                st.layout
            };
            let src = (ws | readers) & !HOST;
            let needed = !src.is_empty() || old != layout;
            if needed {
                self.images
                    .push(image_barrier(image, (src, wa), (ds, da), (old, layout)));
            }
            st.layout = layout;
            st.write_frame = frame;
            if access.is_write() {
                st.write = Some((ds, da));
                st.readers = S::NONE;
                st.visible = (S::NONE, A::NONE);
            } else {
                // The transition is a write this read has waited for.
                st.write = Some((ds, A::NONE));
                st.readers = ds;
                st.read_frame = frame;
                st.visible = (ds, da);
            }
        } else {
            if write.is_some() && !(st.visible.0.contains(ds) && st.visible.1.contains(da)) {
                self.images
                    .push(image_barrier(image, (ws, wa), (ds, da), (layout, layout)));
                st.visible = (st.visible.0 | ds, st.visible.1 | da);
            }
            st.readers = readers | ds;
            st.read_frame = frame;
        }
    }

    /// Writes the pending barriers (one `vkCmdPipelineBarrier2`).
    fn flush(&mut self) {
        let mut memory = self.memory.take().map(|(ss, sa, ds, da)| {
            vk::MemoryBarrier2::default()
                .src_stage_mask(ss)
                .src_access_mask(sa)
                .dst_stage_mask(ds)
                .dst_access_mask(da)
        });
        let images = &mut *self.images;
        // The test aid drops one barrier by its running number.
        let first = self.sync.emitted;
        let n = (images.len() + memory.iter().count()) as u64;
        if let Some(k) = self
            .sync
            .skip_barrier
            .filter(|k| (first..first + n).contains(k))
        {
            let i = (k - first) as usize;
            if i < images.len() {
                let _ = images.remove(i);
            } else {
                memory = None;
            }
        }
        if let Some(log) = &mut self.sync.log {
            for b in images.iter() {
                log.push(format!(
                    "image {:?} {:?} -> {:?} {:?}, {:?} -> {:?}",
                    b.src_stage_mask,
                    b.src_access_mask,
                    b.dst_stage_mask,
                    b.dst_access_mask,
                    b.old_layout,
                    b.new_layout
                ));
            }
            if let Some(b) = &memory {
                log.push(format!(
                    "memory {:?} {:?} -> {:?} {:?}",
                    b.src_stage_mask, b.src_access_mask, b.dst_stage_mask, b.dst_access_mask
                ));
            }
        }
        self.sync.emitted += n;
        self.counters.barriers += n;
        if !images.is_empty() || memory.is_some() {
            self.rec.raw_barrier(memory.as_slice(), images);
        }
        images.clear();
    }

    /// The command buffer, with the barriers declared so far written.
    pub fn rec(&mut self) -> &mut Recorder<'a> {
        self.flush();
        self.rec
    }

    /// A GPU timestamp after everything recorded so far, labelled with the
    /// work since the previous mark.
    pub fn mark(&mut self, label: impl Into<Label>, passes: u32) {
        let Some(pool) = self.timestamps else {
            return;
        };
        let index = self.marks.len() as u32 + 1;
        if index >= pool.count {
            return;
        }
        self.flush();
        self.rec.timestamp(pool, index);
        self.marks.push(Mark {
            label: label.into(),
            passes,
        });
    }

    /// Counts bytes the GPU reads straight from host-written memory.
    pub fn count_upload(&mut self, bytes: u64) {
        self.counters.upload_bytes += bytes;
    }

    /// Counts bytes copied to host-readable memory.
    pub fn count_readback(&mut self, bytes: u64) {
        self.counters.readback_bytes += bytes;
    }
}

/// One image's barrier, no queue-family transfer (also `Barrier::Image`).
pub(crate) fn image_barrier(
    image: &Image,
    (ss, sa): (S, A),
    (ds, da): (S, A),
    (old, new): (vk::ImageLayout, vk::ImageLayout),
) -> vk::ImageMemoryBarrier2<'static> {
    vk::ImageMemoryBarrier2::default()
        .src_stage_mask(ss)
        .src_access_mask(sa)
        .dst_stage_mask(ds)
        .dst_access_mask(da)
        .old_layout(old)
        .new_layout(new)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .image(image.raw)
        .subresource_range(image.range())
}

/// A resource's state, touched by `frame`, with the write and readers its
/// next access still has to wait for.
fn lookup(sync: &mut SyncState, id: u64, frame: u64) -> (&mut State, Option<(S, A)>, S) {
    let completed = sync.completed;
    let st = sync.states.entry(id).or_insert(State::new(frame));
    st.frame = frame;
    let (write, readers) = st.pending(completed);
    (st, write, readers)
}

fn merge(m: &mut Option<(S, A, S, A)>, add: (S, A, S, A)) {
    *m = Some(match *m {
        None => add,
        Some((a, b, c, d)) => (a | add.0, b | add.1, c | add.2, d | add.3),
    });
}

struct Slot {
    stream: CommandStream,
    timestamps: Option<TimestampPool>,
    /// The slot's timestamps copied out by the frame (host-readable).
    times: Option<Buffer>,
    /// The marks of the frame last recorded in this slot.
    marks: Vec<Mark>,
    /// That frame's number, while its times have not been read.
    frame: Option<u64>,
    /// The number of the frame last submitted in this slot.
    frame_done: Option<u64>,
}

/// Frames in flight: one slot (command buffer, fence, timestamps) per frame
/// the GPU may be running while the CPU records the next.
pub struct FrameLoop {
    slots: Vec<Slot>,
    next: usize,
    frame: u64,
    pub sync: SyncState,
    pub counters: FrameCounters,
    /// The last frame whose times were taken, and its end on the GPU clock (ms).
    last_end: Option<(u64, f64)>,
    /// GPU idle between consecutive frames, ms: the next frame's first
    /// timestamp minus the previous frame's last.
    gpu_idle_ms: Vec<f64>,
    /// When the frame collected last began on the GPU, on the CPU's clock
    /// (with calibrated timestamps).
    last_start: Option<Instant>,
    /// The recorder's pending image barriers, kept for the next frame.
    images: Vec<vk::ImageMemoryBarrier2<'static>>,
}

/// Timestamps per slot: start, then one per mark.
const MARKS: u32 = 96;

/// Per-frame statistics reserved up front (a minute at 60 fps), so a live
/// session's first minute grows none of them; later they grow by doubling.
pub const STATS_RESERVE: usize = 3600;

impl Context {
    /// A loop of `in_flight` slots (1..=3).
    pub fn create_frame_loop(&self, name: &str, in_flight: usize) -> Result<FrameLoop> {
        if !(1..=3).contains(&in_flight) {
            return Err(super::GpuError::Unsupported(format!(
                "frames in flight must be 1, 2 or 3, got {in_flight}"
            )));
        }
        let mut l = FrameLoop {
            slots: Vec::new(),
            next: 0,
            frame: 0,
            sync: SyncState::default(),
            counters: FrameCounters::default(),
            last_end: None,
            gpu_idle_ms: Vec::with_capacity(STATS_RESERVE),
            last_start: None,
            images: Vec::new(),
        };
        for i in 0..in_flight {
            let stream = self.create_stream(&format!("{name} slot {i}"))?;
            let mut slot = Slot {
                stream,
                timestamps: None,
                times: None,
                marks: Vec::new(),
                frame: None,
                frame_done: None,
            };
            if self.info().timestamps {
                let made = self
                    .create_timestamps(&format!("{name} slot {i} times"), MARKS + 1)
                    .map(|t| slot.timestamps = Some(t))
                    .and_then(|_| {
                        self.create_buffer(
                            &format!("{name} slot {i} times"),
                            (MARKS as u64 + 1) * 8,
                            vk::BufferUsageFlags::TRANSFER_DST,
                            MemoryLocation::GpuToCpu,
                        )
                    })
                    .map(|b| slot.times = Some(b));
                made?;
            }
            l.slots.push(slot);
        }
        Ok(l)
    }
}

impl FrameLoop {
    /// GPU idle between consecutive frames whose times were taken, ms. With
    /// frames in flight the next frame is queued when one ends, so on a
    /// GPU this is the device's own gap between submissions.
    pub fn gpu_idle_ms(&self) -> &[f64] {
        &self.gpu_idle_ms
    }

    /// When the frame whose times `take_times` returned last began on the
    /// GPU, as a CPU instant: None without calibrated timestamps.
    pub fn last_start(&self) -> Option<Instant> {
        self.last_start
    }

    pub fn in_flight(&self) -> usize {
        self.slots.len()
    }

    /// The slot the next `begin` returns (the oldest frame in flight).
    pub fn next_slot(&self) -> usize {
        self.next
    }

    /// Starts the next frame: waits for the frame that last used its slot
    /// (counted in `fence_waits` when it had not finished) and returns the slot.
    pub fn begin(&mut self, ctx: &Context) -> Result<usize> {
        let slot = self.next;
        let s = &self.slots[slot];
        if ctx.wait_counted(&s.stream)? {
            self.counters.fence_waits += 1;
        }
        // One queue finishes in order: the slot's frame and all before it are done.
        if let Some(f) = s.frame_done {
            self.sync.completed = self.sync.completed.max(f + 1);
        }
        // Resources untouched for longer than any frame can be in flight
        // are finished with; their entries go (the ids are never reused).
        let oldest = self.frame.saturating_sub(8);
        if self.frame.is_multiple_of(64) {
            self.sync.states.retain(|_, st| st.frame >= oldest);
        }
        Ok(slot)
    }

    /// GPU times of the frame that last ran in `slot` (after `begin` returned
    /// it), one per mark, into `out` (emptied first; empty without
    /// timestamps). Allocates nothing once `out` has room for a frame's marks.
    pub fn take_times(
        &mut self,
        ctx: &Context,
        slot: usize,
        out: &mut Vec<PassTime>,
    ) -> Result<()> {
        out.clear();
        self.last_start = None;
        let s = &mut self.slots[slot];
        let (Some(buf), Some(frame)) = (&s.times, s.frame.take()) else {
            return Ok(());
        };
        if s.marks.is_empty() {
            return Ok(());
        }
        ctx.wait(&s.stream)?;
        // Copied out by the frame itself: no driver query (lavapipe's
        // query readback flushes the queue, stalling on the frame in flight).
        let period = ctx.info().timestamp_period_ns as f64;
        let raw = buf.mapped().expect("host-readable");
        let ts = |i: usize| {
            let c: [u8; 8] = raw[i * 8..i * 8 + 8].try_into().expect("8 bytes");
            u64::from_le_bytes(c) as f64 * period / 1e6
        };
        let (start, end) = (ts(0), ts(s.marks.len()));
        if let Some((prev, prev_end)) = self.last_end {
            if prev + 1 == frame {
                self.gpu_idle_ms.push((start - prev_end).max(0.0));
            }
        }
        self.last_end = Some((frame, end));
        // The device's clock read now puts the frame's start on the CPU's.
        if let Some((now, at)) = ctx.gpu_clock_now() {
            let ago = Duration::from_secs_f64(((now - start) / 1e3).max(0.0));
            self.last_start = at.checked_sub(ago);
        }
        out.extend(
            s.marks
                .iter()
                .enumerate()
                .map(|(i, m)| (m.label.clone(), m.passes, ts(i + 1) - ts(i))),
        );
        Ok(())
    }

    /// Records the frame into `slot` (returned by `begin`).
    pub fn record<T, E: From<super::GpuError>>(
        &mut self,
        ctx: &Context,
        slot: usize,
        f: impl FnOnce(&mut FrameRecorder<'_, '_>) -> std::result::Result<T, E>,
    ) -> std::result::Result<T, E> {
        let frame = self.frame;
        let FrameLoop {
            slots,
            sync,
            counters,
            images,
            ..
        } = self;
        let s = &mut slots[slot];
        s.marks.clear();
        // A recording that failed part-way leaves nothing for this one.
        images.clear();
        sync.frame = frame;
        let (timestamps, marks, times) = (s.timestamps.as_ref(), &mut s.marks, s.times.as_ref());
        ctx.record(&s.stream, |rec| {
            if let Some(t) = timestamps {
                rec.reset_timestamps(t);
                rec.timestamp(t, 0);
            }
            let mut fr = FrameRecorder {
                rec,
                sync,
                counters,
                timestamps,
                marks,
                images,
                memory: None,
                slot,
                frame,
            };
            let out = f(&mut fr)?;
            if let (Some(pool), Some(buf)) = (timestamps, times) {
                let n = fr.marks.len() as u32 + 1;
                fr.buffer(buf, Access::TransferWrite);
                fr.rec().copy_timestamps(pool, n, buf);
                fr.buffer(buf, Access::HostRead);
            }
            fr.flush();
            Ok(out)
        })
    }

    /// Submits the slot's frame (waiting on `waits`, signalling `signals`:
    /// the swapchain's semaphores) and moves on to the next slot.
    pub fn submit(
        &mut self,
        ctx: &Context,
        slot: usize,
        waits: &[vk::Semaphore],
        signals: &[vk::Semaphore],
    ) -> Result<()> {
        let s = &mut self.slots[slot];
        ctx.submit_with(&s.stream, waits, signals)?;
        s.frame = Some(self.frame);
        s.frame_done = Some(self.frame);
        self.counters.submits += 1;
        self.counters.frames += 1;
        self.frame += 1;
        self.next = (slot + 1) % self.slots.len();
        Ok(())
    }

    /// Waits for every frame in flight.
    pub fn wait_all(&mut self, ctx: &Context) -> Result<()> {
        for s in &self.slots {
            ctx.wait(&s.stream)?;
        }
        self.sync.completed = self.frame;
        Ok(())
    }
}

/// Usage of a frame's picture: uploaded, drawn into, filtered, sampled,
/// copied out and blitted to the window.
pub const PICTURE_USAGE: vk::ImageUsageFlags = vk::ImageUsageFlags::from_raw(
    vk::ImageUsageFlags::TRANSFER_SRC.as_raw()
        | vk::ImageUsageFlags::TRANSFER_DST.as_raw()
        | vk::ImageUsageFlags::COLOR_ATTACHMENT.as_raw()
        | vk::ImageUsageFlags::SAMPLED.as_raw()
        | vk::ImageUsageFlags::STORAGE.as_raw(),
);

/// RGBA8 frames in, recorded work, frames out: what `stylize`, `render` and
/// the tests use where a whole frame's pixels cross the bus. With more than
/// one frame in flight, [`RoundTrip::push`] returns the frame submitted
/// `in_flight` frames earlier, so decoding, GPU work and encoding overlap.
pub struct RoundTrip {
    frames: FrameLoop,
    slots: Vec<Option<RoundTripIo>>,
    /// GPU times of the frame collected last.
    times: Vec<PassTime>,
}

struct RoundTripIo {
    picture: Image,
    upload: Buffer,
    readback: Buffer,
    /// Its frame has been submitted and not collected yet.
    pending: bool,
}

impl Context {
    /// A round trip with one frame in flight: `run` returns each frame's result.
    pub fn create_round_trip(&self, name: &str) -> Result<RoundTrip> {
        self.create_pipelined_round_trip(name, 1)
    }

    pub fn create_pipelined_round_trip(&self, name: &str, in_flight: usize) -> Result<RoundTrip> {
        Ok(RoundTrip {
            frames: self.create_frame_loop(name, in_flight)?,
            slots: (0..in_flight).map(|_| None).collect(),
            times: Vec::new(),
        })
    }

    fn create_io(&self, width: u32, height: u32) -> Result<RoundTripIo> {
        let bytes = width as u64 * height as u64 * 4;
        let picture = self.create_image(
            "round-trip picture",
            width,
            height,
            vk::Format::R8G8B8A8_UNORM,
            PICTURE_USAGE,
        )?;
        let upload = self.create_buffer(
            "round-trip upload",
            bytes,
            vk::BufferUsageFlags::TRANSFER_SRC,
            MemoryLocation::CpuToGpu,
        )?;
        let readback = self.create_buffer(
            "round-trip readback",
            bytes,
            vk::BufferUsageFlags::TRANSFER_DST,
            MemoryLocation::GpuToCpu,
        )?;
        Ok(RoundTripIo {
            picture,
            upload,
            readback,
            pending: false,
        })
    }
}

impl RoundTrip {
    /// The result of the frame that ran in `slot` (its fence has been waited).
    fn collect(&mut self, ctx: &Context, slot: usize) -> Result<Option<crate::frame::Frame>> {
        let Some(io) = self.slots[slot].as_mut().filter(|io| io.pending) else {
            return Ok(None);
        };
        io.pending = false;
        let (w, h) = (io.picture.width, io.picture.height);
        let bytes = w as usize * h as usize * 4;
        let frame = crate::frame::Frame {
            width: w,
            height: h,
            rgba: io.readback.mapped().expect("host-visible")[..bytes].to_vec(),
        };
        self.frames.take_times(ctx, slot, &mut self.times)?;
        Ok(Some(frame))
    }

    /// Submits `input` through `f` (recorded over its picture, in place)
    /// and returns the oldest result once `in_flight` frames are queued.
    pub fn push<E: From<super::GpuError>>(
        &mut self,
        ctx: &Context,
        input: &crate::frame::Frame,
        f: impl FnOnce(&mut FrameRecorder<'_, '_>, &Image) -> std::result::Result<(), E>,
    ) -> std::result::Result<Option<crate::frame::Frame>, E> {
        let slot = self.frames.begin(ctx)?;
        let done = self.collect(ctx, slot)?;
        let (w, h) = (input.width, input.height);
        if self.slots[slot]
            .as_ref()
            .is_none_or(|io| (io.picture.width, io.picture.height) != (w, h))
        {
            // The old one is released once the GPU is done with it.
            self.slots[slot] = None;
            self.slots[slot] = Some(ctx.create_io(w, h)?);
        }
        let io = self.slots[slot].as_mut().expect("made");
        let bytes = input.rgba.len();
        io.upload.mapped_mut().expect("host-visible")[..bytes].copy_from_slice(&input.rgba);
        let io = &*io;
        self.frames.record::<(), E>(ctx, slot, |fr| {
            fr.buffer(&io.upload, Access::HostWrite);
            fr.count_upload(bytes as u64);
            fr.buffer(&io.upload, Access::TransferRead);
            fr.image_discard(&io.picture, Access::TransferWrite);
            fr.rec()
                .copy_buffer_to_image(&io.upload, &io.picture, io.picture.width);
            fr.mark("upload", 0);
            f(fr, &io.picture)?;
            fr.image(&io.picture, Access::TransferRead);
            fr.buffer(&io.readback, Access::TransferWrite);
            fr.rec()
                .copy_image_to_buffer(&io.picture, &io.readback, io.picture.width);
            fr.count_readback(bytes as u64);
            fr.buffer(&io.readback, Access::HostRead);
            fr.mark("readback", 0);
            Ok(())
        })?;
        self.frames.submit(ctx, slot, &[], &[])?;
        self.slots[slot].as_mut().expect("made").pending = true;
        Ok(done)
    }

    /// Waits for the frames in flight and returns their results in order.
    pub fn flush(&mut self, ctx: &Context) -> Result<Vec<crate::frame::Frame>> {
        self.frames.wait_all(ctx)?;
        let n = self.slots.len();
        let first = self.frames.next_slot();
        let mut out = Vec::new();
        for k in 0..n {
            if let Some(f) = self.collect(ctx, (first + k) % n)? {
                out.push(f);
            }
        }
        Ok(out)
    }

    /// One frame through `f`, waited for: its result in `output`.
    pub fn run<E: From<super::GpuError>>(
        &mut self,
        ctx: &Context,
        input: &crate::frame::Frame,
        output: &mut crate::frame::Frame,
        f: impl FnOnce(&mut FrameRecorder<'_, '_>, &Image) -> std::result::Result<(), E>,
    ) -> std::result::Result<(), E> {
        // Results still queued by `push` come first; a `run` caller wants its own.
        let _ = self.flush(ctx)?;
        let _ = self.push(ctx, input, f)?;
        let mut done = self.flush(ctx)?;
        *output = done.pop().expect("the frame just submitted");
        Ok(())
    }

    /// GPU times of the frame collected last: (label, passes, ms), "upload"
    /// first and "readback" last.
    pub fn times(&mut self, _ctx: &Context) -> Result<Vec<PassTime>> {
        Ok(self.times.clone())
    }

    pub fn counters(&self) -> FrameCounters {
        self.frames.counters
    }
}

impl Context {
    /// Waits for a stream's submission; true when it had not finished yet.
    pub(crate) fn wait_counted(&self, stream: &CommandStream) -> Result<bool> {
        if !stream.is_pending() {
            return Ok(false);
        }
        // SAFETY: the fence belongs to this device.
        let done = check("vkGetFenceStatus", unsafe {
            self.device.get_fence_status(stream.fence)
        })?;
        self.wait(stream)?;
        Ok(!done)
    }
}
