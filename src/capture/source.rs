//! Sources of live frames behind one trait, and the capture thread that
//! feeds a ring from one: it never blocks on the renderer, reports a lost
//! device, and keeps trying to reconnect.
#![forbid(unsafe_code)]

use super::convert::{to_luma, to_rgba, PixelFormat};
use super::ring::FrameRing;
use crate::frame::Frame;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A frame's pixels as the source delivers them: RGBA (decoded MJPEG, files,
/// the demo scene) or a camera's native format, which crosses the bus as is
/// and is converted on the GPU.
#[derive(Clone, Debug)]
pub enum Pixels {
    Rgba(Frame),
    Native {
        /// YUYV, NV12, RGB24 or BGR24 (never MJPEG).
        format: PixelFormat,
        width: u32,
        height: u32,
        /// Tightly packed, `format.frame_bytes(width, height)` bytes.
        data: Vec<u8>,
    },
}

impl Pixels {
    pub fn size(&self) -> (u32, u32) {
        match self {
            Pixels::Rgba(f) => (f.width, f.height),
            Pixels::Native { width, height, .. } => (*width, *height),
        }
    }

    /// Grey on the CPU, the tracker's input: from a native frame's bytes
    /// directly (a tenth of the work of RGBA first).
    pub fn to_gray(&self) -> crate::tracking::Gray {
        if let Pixels::Native {
            format,
            width,
            height,
            data,
        } = self
        {
            if let Some(data) = to_luma(*format, data, *width as usize, *height as usize) {
                return crate::tracking::Gray {
                    width: *width as usize,
                    height: *height as usize,
                    data,
                };
            }
        }
        let f = self.to_rgba();
        crate::tracking::Gray::from_rgba(f.width as usize, f.height as usize, &f.rgba)
    }

    /// RGBA on the CPU (the GPU converts for the picture).
    pub fn to_rgba(&self) -> std::borrow::Cow<'_, Frame> {
        match self {
            Pixels::Rgba(f) => std::borrow::Cow::Borrowed(f),
            Pixels::Native {
                format,
                width,
                height,
                data,
            } => std::borrow::Cow::Owned(
                to_rgba(*format, data, *width as usize, *height as usize)
                    // Sizes are checked where the frame is made.
                    .unwrap_or_else(|_| Frame::new(*width, *height)),
            ),
        }
    }
}

/// A frame with the time it was captured.
#[derive(Clone, Debug)]
pub struct CapturedFrame {
    /// Shared as it is (the tracker takes it too): made by the capture
    /// thread, so the render thread allocates nothing to pass it on.
    pub pixels: Arc<Pixels>,
    pub captured: Instant,
    pub sequence: u64,
    /// The capture thread's work on this frame, start and end: rendering
    /// it (demo), repacking or decoding it (camera), reading it (file).
    pub making: (Instant, Instant),
}

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SourceError {
    /// (source name, e.g. "camera /dev/video0", and why)
    #[error("{0} is not available: {1}")]
    Unavailable(String, String),
    #[error("{0} disappeared: {1}")]
    Lost(String, String),
    #[error("{0}")]
    Unsupported(String),
}

/// Something that yields frames at its own pace (camera, demo scene, file).
pub trait LiveSource: Send {
    fn name(&self) -> String;
    /// (Re)opens the device.
    fn open(&mut self) -> Result<(), SourceError>;
    /// The next frame; blocks until one is there (or the source fails).
    fn next(&mut self) -> Result<CapturedFrame, SourceError>;
    /// A synthetic source that makes a frame only once the last one was
    /// taken: on a machine whose cores also run the renderer (lavapipe), the
    /// demo scene would otherwise spend them on frames nobody shows.
    fn on_demand(&self) -> bool {
        false
    }
    /// Frame slots of its clock that passed unmade so far (on demand): they
    /// count as captured and dropped, as a camera's would.
    fn skipped(&self) -> u64 {
        0
    }
    /// On demand: when the consumer is expected to take the next frame.
    fn expect_take(&mut self, _at: Instant) {}
    /// A synthetic source whose frames cost the host what a camera's would
    /// not: its thread runs at a lower priority (src/priority.rs).
    fn background(&self) -> bool {
        false
    }
}

/// What the capture thread reports to the window and the log.
#[derive(Clone, Debug, PartialEq)]
pub enum CaptureStatus {
    Starting,
    Running,
    /// The device failed; the message says why; reconnecting.
    Lost(String),
    Stopped,
}

pub struct CaptureThread {
    pub ring: Arc<FrameRing<CapturedFrame>>,
    pub status: Arc<Mutex<CaptureStatus>>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl CaptureThread {
    /// Starts capturing from `source` into a ring of `capacity` frames;
    /// after a failure it retries opening every `retry`.
    pub fn start(source: Box<dyn LiveSource>, capacity: usize, retry: Duration) -> CaptureThread {
        Self::start_with(source, false, capacity, retry)
    }

    /// Like [`CaptureThread::start`] for a source the caller has already
    /// opened (so that a missing device or file fails before anything else).
    pub fn start_opened(
        source: Box<dyn LiveSource>,
        capacity: usize,
        retry: Duration,
    ) -> CaptureThread {
        Self::start_with(source, true, capacity, retry)
    }

    fn start_with(
        mut source: Box<dyn LiveSource>,
        opened: bool,
        capacity: usize,
        retry: Duration,
    ) -> CaptureThread {
        let ring = Arc::new(FrameRing::new(capacity));
        let status = Arc::new(Mutex::new(CaptureStatus::Starting));
        let stop = Arc::new(AtomicBool::new(false));
        let (r, s, st) = (ring.clone(), status.clone(), stop.clone());
        let set = move |v: CaptureStatus| *s.lock().unwrap_or_else(|e| e.into_inner()) = v;
        let handle = std::thread::Builder::new()
            .name("capture".into())
            .spawn(move || {
                if source.background() {
                    // Best effort: at the default priority it only runs slower.
                    let _ = crate::priority::lower_this_thread_priority(
                        crate::priority::BACKGROUND_NICE,
                    );
                }
                let mut open = opened;
                let mut skipped = 0;
                let mut cadence = Cadence::default();
                if opened {
                    set(CaptureStatus::Running);
                }
                while !st.load(Ordering::Relaxed) {
                    if !open {
                        match source.open() {
                            Ok(()) => {
                                open = true;
                                set(CaptureStatus::Running);
                            }
                            Err(e) => {
                                set(CaptureStatus::Lost(e.to_string()));
                                std::thread::sleep(retry);
                                continue;
                            }
                        }
                    }
                    if source.on_demand() {
                        if !r.wait_taken(Duration::from_millis(50)) {
                            continue;
                        }
                        if let Some(at) = cadence.next_take(r.stats().last_taken) {
                            source.expect_take(at);
                        }
                    }
                    match source.next() {
                        Ok(f) => {
                            let s = source.skipped();
                            r.skip(s.saturating_sub(skipped));
                            skipped = s;
                            r.push(f);
                        }
                        Err(e) => {
                            open = false;
                            set(CaptureStatus::Lost(e.to_string()));
                            std::thread::sleep(retry);
                        }
                    }
                }
                set(CaptureStatus::Stopped);
                r.close();
            })
            .expect("spawn capture thread");
        CaptureThread {
            ring,
            status,
            stop,
            handle: Some(handle),
        }
    }

    pub fn status(&self) -> CaptureStatus {
        self.status
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Stops the thread and waits for it.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Drop for CaptureThread {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// The consumer's rhythm, from the times it took frames: when it will take
/// the next (an on-demand source makes that frame just in time).
#[derive(Default)]
struct Cadence {
    last: Option<Instant>,
    interval: Option<f64>,
}

impl Cadence {
    fn next_take(&mut self, taken: Option<Instant>) -> Option<Instant> {
        let taken = taken?;
        if let Some(last) = self.last.filter(|l| *l != taken) {
            // A pause (a second or more) says nothing about the rhythm.
            let d = taken.duration_since(last).as_secs_f64();
            if d < 1.0 {
                self.interval = Some(self.interval.map_or(d, |i| 0.7 * i + 0.3 * d));
            }
        }
        self.last = Some(taken);
        // Early rather than late: intervals vary, and a consumer that finds
        // nothing waits, where a webcam's ring would have a frame.
        Some(taken + Duration::from_secs_f64(0.85 * self.interval?))
    }
}

/// Test aid (`live --unplug-after N`): passes `inner` through, but after
/// `after` frames behaves like an unplugged camera for `down_for` (the read
/// fails, reopening fails), then comes back.
pub struct Unplugging {
    pub inner: Box<dyn LiveSource>,
    pub after: u64,
    pub down_for: Duration,
    sent: u64,
    since: Option<Instant>,
}

impl Unplugging {
    pub fn new(inner: Box<dyn LiveSource>, after: u64, down_for: Duration) -> Unplugging {
        Unplugging {
            inner,
            after,
            down_for,
            sent: 0,
            since: None,
        }
    }
}

impl LiveSource for Unplugging {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn open(&mut self) -> Result<(), SourceError> {
        if let Some(t) = self.since {
            if t.elapsed() < self.down_for {
                return Err(SourceError::Unavailable(
                    self.name(),
                    "no such device".into(),
                ));
            }
        }
        self.inner.open()
    }
    fn next(&mut self) -> Result<CapturedFrame, SourceError> {
        if self.sent == self.after && self.since.is_none() {
            self.since = Some(Instant::now());
            return Err(SourceError::Lost(self.name(), "read failed: ENODEV".into()));
        }
        self.sent += 1;
        self.inner.next()
    }
    fn on_demand(&self) -> bool {
        self.inner.on_demand()
    }
    fn background(&self) -> bool {
        self.inner.background()
    }
    fn skipped(&self) -> u64 {
        self.inner.skipped()
    }
    fn expect_take(&mut self, at: Instant) {
        self.inner.expect_take(at)
    }
}
