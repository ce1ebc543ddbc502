//! Marker tracking on its own thread: the render thread hands it each new
//! unfiltered frame and never waits; the tracker works on the newest one it
//! has (older ones are skipped) and publishes the newest pose.
#![forbid(unsafe_code)]

use crate::capture::source::Pixels;
use crate::tracking::{
    apriltag::AprilTagDetector,
    filter::{OneEuroConfig, PoseFilter},
    intrinsics::Intrinsics,
    pose::{self, MarkerPose},
    Gray, MarkerDetector,
};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

pub struct TrackerConfig {
    pub families: Vec<String>,
    /// Only this marker id (`None`: the lowest id seen).
    pub marker_id: Option<u32>,
    pub marker_size: f64,
    pub intrinsics: Intrinsics,
    pub smoothing: bool,
    /// One pose from every visible tag of this board (then `marker_id` and
    /// `marker_size` do not apply).
    pub board: Option<crate::tracking::board::Board>,
}

/// The pose found in one frame.
#[derive(Clone, Debug)]
pub struct Tracked {
    /// Sequence number of the frame it was found in.
    pub sequence: u64,
    /// `None`: no marker in that frame.
    pub pose: Option<MarkerPose>,
    pub corners: Option<[[f64; 2]; 4]>,
    pub id: Option<u32>,
    pub started: Instant,
    pub finished: Instant,
}

struct Job {
    frame: Arc<Pixels>,
    sequence: u64,
    captured: Instant,
}

#[derive(Default)]
struct Shared {
    job: Mutex<Option<Job>>,
    ready: Condvar,
    result: Mutex<Option<Tracked>>,
    /// Set when detection failed hard (e.g. a bad family name at start).
    error: Mutex<Option<String>>,
}

pub struct Tracker {
    shared: Arc<Shared>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Tracker {
    pub fn start(config: TrackerConfig) -> anyhow::Result<Tracker> {
        let families: Vec<&str> = config.families.iter().map(|s| s.as_str()).collect();
        let mut detector = AprilTagDetector::new(&families)?;
        let shared = Arc::new(Shared::default());
        let stop = Arc::new(AtomicBool::new(false));
        let (sh, st) = (shared.clone(), stop.clone());
        let handle = std::thread::Builder::new()
            .name("tracking".into())
            .spawn(move || {
                let mut filter = PoseFilter::new(OneEuroConfig::default(), config.smoothing);
                let mut last: Option<(MarkerPose, u64, Instant)> = None;
                while !st.load(Ordering::Relaxed) {
                    let job = {
                        let mut slot = sh.job.lock().unwrap_or_else(|e| e.into_inner());
                        if slot.is_none() {
                            slot = sh
                                .ready
                                .wait_timeout(slot, Duration::from_millis(50))
                                .unwrap_or_else(|e| e.into_inner())
                                .0;
                        }
                        slot.take()
                    };
                    let Some(job) = job else { continue };
                    let started = Instant::now();
                    // Native camera formats are unpacked here, off the render thread.
                    let f = job.frame.to_rgba();
                    let gray = Gray::from_rgba(f.width as usize, f.height as usize, &f.rgba);
                    let found = match detector.detect(&gray) {
                        Ok(d) => d,
                        Err(e) => {
                            *sh.error.lock().unwrap_or_else(|e| e.into_inner()) =
                                Some(e.to_string());
                            Vec::new()
                        }
                    };
                    let k = &config.intrinsics;
                    let mut out = Tracked {
                        sequence: job.sequence,
                        pose: None,
                        corners: None,
                        id: None,
                        started,
                        finished: started,
                    };
                    // The previous pose disambiguates IPPE's two solutions
                    // while the marker stays in view.
                    let prev = last
                        .filter(|l| job.sequence.saturating_sub(l.1) <= 3)
                        .map(|l| l.0);
                    let raw = match &config.board {
                        Some(b) => {
                            let (object, image) = b.points(&found);
                            pose::solve_plane(k, &object, &image, prev.as_ref()).map(|p| {
                                // The overlay outlines the whole board.
                                let (w, h) = b.extent();
                                let c = [(-1.0, 1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)].map(
                                    |(x, y)| {
                                        k.project(
                                            p.rotation
                                                * glam::DVec3::new(x * w / 2.0, y * h / 2.0, 0.0)
                                                + p.translation,
                                        )
                                    },
                                );
                                (p, c, b.first_id as u32)
                            })
                        }
                        None => found
                            .iter()
                            .filter(|d| config.marker_id.is_none_or(|id| d.id == id))
                            .min_by_key(|d| d.id)
                            .and_then(|d| {
                                pose::solve(k, config.marker_size, &d.corners, prev.as_ref())
                                    .map(|p| (p, d.corners, d.id))
                            }),
                    };
                    if let Some((raw, corners, id)) = raw {
                        let dt = match last {
                            Some((_, s, t)) if job.sequence.saturating_sub(s) <= 3 => {
                                job.captured.duration_since(t).as_secs_f64().max(1e-3)
                            }
                            _ => {
                                filter.reset();
                                1.0 / 30.0
                            }
                        };
                        let smooth = filter.update(&raw, dt);
                        last = Some((raw, job.sequence, job.captured));
                        out.pose = Some(smooth);
                        out.corners = Some(corners);
                        out.id = Some(id);
                    }
                    out.finished = Instant::now();
                    *sh.result.lock().unwrap_or_else(|e| e.into_inner()) = Some(out);
                }
            })?;
        Ok(Tracker {
            shared,
            stop,
            handle: Some(handle),
        })
    }

    /// Gives the tracker a new frame (replacing one it has not started).
    pub fn submit(&self, frame: Arc<Pixels>, sequence: u64, captured: Instant) {
        *self.shared.job.lock().unwrap_or_else(|e| e.into_inner()) = Some(Job {
            frame,
            sequence,
            captured,
        });
        self.shared.ready.notify_one();
    }

    /// The newest result, if any.
    pub fn latest(&self) -> Option<Tracked> {
        self.shared
            .result
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    /// Waits up to `timeout` for the result of frame `sequence` (or newer).
    pub fn wait_for(&self, sequence: u64, timeout: Duration) -> Option<Tracked> {
        let end = Instant::now() + timeout;
        loop {
            if let Some(t) = self.latest() {
                if t.sequence >= sequence {
                    return Some(t);
                }
            }
            if Instant::now() >= end {
                return self.latest();
            }
            std::thread::sleep(Duration::from_micros(300));
        }
    }

    pub fn error(&self) -> Option<String> {
        self.shared
            .error
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
}

impl Drop for Tracker {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        self.shared.ready.notify_one();
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
