//! Where live frames leave the program: a virtual webcam (a V4L2 output
//! device such as v4l2loopback), a Y4M recording (a file or stdout), or the
//! fake device the tests use. Each runs on its own writer thread behind a
//! short queue, so a slow or stalled consumer drops frames (counted) and
//! never blocks rendering; a consumer that goes away stops its output with
//! a message and the loop goes on.
//!
//! Frames arrive already converted on the GPU (`glsl/camera/from_rgba.comp`)
//! to YUYV or YU12, BT.601 limited range; [`from_rgba`] is the CPU
//! reference the tests compare it with, byte for byte.
#![forbid(unsafe_code)]

pub mod fake;
pub mod record;
pub mod v4l2;

use crate::frame::Frame;
use std::sync::mpsc::{self, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// The pixel formats an output takes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum VideoFormat {
    /// Packed 4:2:2, Y0 U Y1 V (what most webcams give; every browser takes it).
    Yuyv,
    /// Planar 4:2:0, Y then U then V (I420; Y4M's C420).
    Yu12,
}

/// BT.601 limited range, as f32 constants the GPU receives as bits, so
/// both sides multiply by the same numbers (a division could differ on a
/// GPU by an ulp, and with it a byte).
pub const LUMA_SCALE: f32 = 219.0 / 255.0;
pub const CB_SCALE: f32 = 224.0 / 255.0 / 1.772;
pub const CR_SCALE: f32 = 224.0 / 255.0 / 1.402;

impl VideoFormat {
    pub fn name(self) -> &'static str {
        match self {
            VideoFormat::Yuyv => "YUYV",
            VideoFormat::Yu12 => "YU12",
        }
    }

    pub fn fourcc(self) -> [u8; 4] {
        match self {
            VideoFormat::Yuyv => *b"YUYV",
            VideoFormat::Yu12 => *b"YU12",
        }
    }

    /// Bytes of one frame (even sizes only; see [`VideoFormat::check_size`]).
    pub fn frame_bytes(self, width: u32, height: u32) -> usize {
        let (w, h) = (width as usize, height as usize);
        match self {
            VideoFormat::Yuyv => w * h * 2,
            VideoFormat::Yu12 => w * h + 2 * (w / 2) * (h / 2),
        }
    }

    /// Chroma is shared by pixel pairs (and, in YU12, row pairs): an odd
    /// size has no standard layout, so it is refused, not padded.
    pub fn check_size(self, width: u32, height: u32) -> Result<(), String> {
        if !width.is_multiple_of(2) {
            return Err(format!(
                "{} needs an even frame width, got {width}x{height}",
                self.name()
            ));
        }
        if self == VideoFormat::Yu12 && !height.is_multiple_of(2) {
            return Err(format!(
                "{} needs an even frame height, got {width}x{height}",
                self.name()
            ));
        }
        Ok(())
    }
}

/// Luma and the two chroma values of one pixel, before rounding.
pub(crate) fn yuv(p: &[u8]) -> (f32, f32, f32) {
    let (r, g, b) = (p[0] as f32, p[1] as f32, p[2] as f32);
    let y = 0.299 * r + 0.587 * g + 0.114 * b;
    (
        16.0 + y * LUMA_SCALE,
        (b - y) * CB_SCALE + 128.0,
        (r - y) * CR_SCALE + 128.0,
    )
}

fn q(x: f32) -> u8 {
    x.round().clamp(0.0, 255.0) as u8
}

/// The CPU reference of the GPU conversion: chroma is the mean of the
/// pixels sharing it, rounded once.
pub fn from_rgba(f: &Frame, format: VideoFormat) -> Vec<u8> {
    let (w, h) = (f.width as usize, f.height as usize);
    let px = |x: usize, y: usize| yuv(&f.rgba[(y * w + x) * 4..]);
    let mut out = Vec::with_capacity(format.frame_bytes(f.width, f.height));
    match format {
        VideoFormat::Yuyv => {
            for y in 0..h {
                for x in (0..w - w % 2).step_by(2) {
                    let (y0, u0, v0) = px(x, y);
                    let (y1, u1, v1) = px(x + 1, y);
                    out.extend([q(y0), q((u0 + u1) * 0.5), q(y1), q((v0 + v1) * 0.5)]);
                }
            }
        }
        VideoFormat::Yu12 => {
            for y in 0..h {
                for x in 0..w {
                    out.push(q(px(x, y).0));
                }
            }
            for v in [false, true] {
                for cy in 0..h / 2 {
                    for cx in 0..w / 2 {
                        let c = |dx, dy| {
                            let (_, u, vv) = px(cx * 2 + dx, cy * 2 + dy);
                            if v {
                                vv
                            } else {
                                u
                            }
                        };
                        out.push(q((c(0, 0) + c(1, 0) + c(0, 1) + c(1, 1)) * 0.25));
                    }
                }
            }
        }
    }
    out
}

/// A consumer of converted frames, driven by its output's writer thread.
pub trait VideoSink: Send {
    /// Before the first frame: its size and the loop's rate (a device is
    /// told them; a Y4M stream writes its header).
    fn start(&mut self, width: u32, height: u32, fps: u32) -> Result<(), String>;
    /// One whole frame. An error stops the output: the consumer is gone.
    fn write(&mut self, frame: &[u8]) -> Result<(), String>;
    /// Flushes at the end (a recording's last bytes).
    fn finish(&mut self) -> Result<(), String> {
        Ok(())
    }
}

/// What became of a frame handed to an output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sent {
    Queued,
    /// The queue was full (the consumer is slower than the loop).
    Dropped,
    /// The output has stopped (see [`Output::error`]).
    Stopped,
}

#[derive(Default)]
struct Shared {
    written: u64,
    error: Option<String>,
    /// Frames' buffers the writer is done with, for the next frames (so a
    /// steady stream allocates none).
    spare: Vec<Vec<u8>>,
}

impl Shared {
    /// Keeps a buffer done with for reuse, up to `keep` of them.
    fn keep_spare(&mut self, frame: Vec<u8>, keep: usize) {
        if self.spare.len() < keep {
            self.spare.push(frame);
        }
    }
}

/// Buffers kept for reuse: the queue's worth, one being written, one being filled.
fn spares_kept(queue: usize) -> usize {
    queue + 2
}

/// How long the end of a run waits for an output to write what it holds.
const FINISH_WAIT: std::time::Duration = std::time::Duration::from_secs(5);

/// An output: a sink on its writer thread behind a queue of `queue` frames.
pub struct Output {
    pub name: String,
    pub format: VideoFormat,
    fps: u32,
    tx: Option<SyncSender<Vec<u8>>>,
    shared: Arc<Mutex<Shared>>,
    thread: Option<JoinHandle<()>>,
    /// The sink until the first frame starts the thread with its size.
    sink: Option<Box<dyn VideoSink>>,
    queue: usize,
    size: Option<(u32, u32)>,
    pub dropped: u64,
    pub sent: u64,
}

/// An output's counts at the end.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct OutputStats {
    pub name: String,
    pub format: String,
    pub written: u64,
    pub dropped: u64,
    pub error: Option<String>,
}

impl Output {
    pub fn new(
        name: impl Into<String>,
        format: VideoFormat,
        sink: Box<dyn VideoSink>,
        fps: u32,
        queue: usize,
    ) -> Output {
        Output {
            name: name.into(),
            format,
            fps,
            tx: None,
            shared: Arc::default(),
            thread: None,
            sink: Some(sink),
            queue: queue.max(1),
            size: None,
            dropped: 0,
            sent: 0,
        }
    }

    /// Stops the output with `why` (kept as its error).
    pub fn fail(&mut self, why: String) {
        let mut s = self.shared.lock().unwrap_or_else(|e| e.into_inner());
        s.error.get_or_insert(why);
        drop(s);
        self.tx = None;
        self.sink = None;
    }

    /// Whether frames are still taken.
    pub fn running(&self) -> bool {
        self.error().is_none()
    }

    /// Why the output stopped, if it did.
    pub fn error(&self) -> Option<String> {
        let s = self.shared.lock().unwrap_or_else(|e| e.into_inner());
        s.error.clone()
    }

    pub fn written(&self) -> u64 {
        self.shared
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .written
    }

    /// An empty buffer to fill with the next frame: one the writer is done
    /// with where there is one (its capacity kept), else a new one.
    pub fn spare_buffer(&mut self) -> Vec<u8> {
        let mut s = self.shared.lock().unwrap_or_else(|e| e.into_inner());
        let mut b = s.spare.pop().unwrap_or_default();
        b.clear();
        b
    }

    fn give_back(&mut self, frame: Vec<u8>) {
        let keep = spares_kept(self.queue);
        let mut s = self.shared.lock().unwrap_or_else(|e| e.into_inner());
        s.keep_spare(frame, keep);
    }

    /// Hands a converted frame to the writer thread without waiting.
    pub fn send(&mut self, width: u32, height: u32, frame: Vec<u8>) -> Sent {
        if !self.running() {
            return Sent::Stopped;
        }
        match self.size {
            None => {
                if let Err(e) = self.format.check_size(width, height) {
                    self.fail(e);
                    return Sent::Stopped;
                }
                self.size = Some((width, height));
                let mut sink = self.sink.take().expect("sink until started");
                let (tx, rx) = mpsc::sync_channel::<Vec<u8>>(self.queue);
                let shared = self.shared.clone();
                let (fps, keep) = (self.fps, spares_kept(self.queue));
                let spawned = std::thread::Builder::new()
                    .name(format!("output {}", self.name))
                    .spawn(move || {
                        let fail = |e: String| {
                            let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
                            s.error.get_or_insert(e);
                        };
                        if let Err(e) = sink.start(width, height, fps) {
                            return fail(e);
                        }
                        for f in rx {
                            if let Err(e) = sink.write(&f) {
                                return fail(e);
                            }
                            let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
                            s.written += 1;
                            s.keep_spare(f, keep);
                        }
                        if let Err(e) = sink.finish() {
                            fail(e);
                        }
                    });
                match spawned {
                    Ok(t) => {
                        self.thread = Some(t);
                        self.tx = Some(tx);
                    }
                    Err(e) => {
                        self.fail(format!("cannot start its thread: {e}"));
                        return Sent::Stopped;
                    }
                }
            }
            Some(s) if s != (width, height) => {
                self.fail(format!(
                    "the frame size changed from {}x{} to {width}x{height}",
                    s.0, s.1
                ));
                return Sent::Stopped;
            }
            Some(_) => {}
        }
        let Some(tx) = &self.tx else {
            return Sent::Stopped;
        };
        match tx.try_send(frame) {
            Ok(()) => {
                self.sent += 1;
                Sent::Queued
            }
            Err(TrySendError::Full(frame)) => {
                self.dropped += 1;
                self.give_back(frame);
                Sent::Dropped
            }
            // The thread ended: its error says why.
            Err(TrySendError::Disconnected(_)) => {
                self.tx = None;
                Sent::Stopped
            }
        }
    }

    /// Closes the queue, waits for the writer to finish what it holds.
    pub fn finish(mut self) -> OutputStats {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            // A reader that stopped reading without closing (a paused pipe)
            // would block the writer forever: wait a while, then leave it.
            let until = std::time::Instant::now() + FINISH_WAIT;
            while !t.is_finished() && std::time::Instant::now() < until {
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
            if !t.is_finished() {
                self.fail(format!(
                    "its reader stopped taking frames; {} queued frames were left unwritten",
                    self.sent.saturating_sub(self.written())
                ));
            } else if t.join().is_err() {
                self.fail("its writer thread panicked".into());
            }
        }
        if let Some(mut sink) = self.sink.take() {
            // Never started (no frame came): still flushed.
            if let Err(e) = sink.finish() {
                self.fail(e);
            }
        }
        OutputStats {
            name: self.name.clone(),
            format: self.format.name().into(),
            written: self.written(),
            dropped: self.dropped,
            error: self.error(),
        }
    }
}

/// Opens `--output SPEC`: `v4l2:/dev/videoN` (a V4L2 output device) or,
/// for tests, `fake:FILE[,delay-ms=N][,gone-after=N]` (see [`fake`]).
pub fn open(spec: &str, format: VideoFormat, fps: u32) -> anyhow::Result<Output> {
    let (sink, queue): (Box<dyn VideoSink>, usize) = if let Some(path) = spec.strip_prefix("v4l2:")
    {
        (Box::new(v4l2::V4l2Output::open(path, format)?), 2)
    } else if let Some(rest) = spec.strip_prefix("fake:") {
        (
            Box::new(fake::FakeDevice::parse(rest)?.with_fourcc(format.name())),
            2,
        )
    } else {
        anyhow::bail!(
            "--output {}: expected v4l2:/dev/videoN (a v4l2loopback device; see the README)",
            crate::limits::excerpt(spec)
        );
    };
    Ok(Output::new(spec, format, sink, fps, queue))
}
