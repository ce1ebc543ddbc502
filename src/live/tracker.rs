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
    MarkerDetector,
};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// What one scene object stands on, as the tracker looks for it.
#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    /// The lowest id seen of any searched family.
    Lowest,
    /// One tag (`family` None: any searched family), side `size` metres.
    Marker {
        family: Option<String>,
        id: u32,
        size: f64,
    },
    /// Every visible tag of a board, one pose.
    Board(crate::tracking::board::Board),
}

pub struct TrackerConfig {
    pub families: Vec<String>,
    /// Side of the marker's black square for [`Target::Lowest`], metres.
    pub marker_size: f64,
    pub targets: Vec<Target>,
    pub intrinsics: Intrinsics,
    pub smoothing: bool,
}

/// One target's pose in a frame.
#[derive(Clone, Copy, Debug)]
pub struct TargetPose {
    pub pose: MarkerPose,
    /// The marker's corners, or a board's outline, in pixels.
    pub corners: [[f64; 2]; 4],
    pub id: u32,
    /// The side of the square `corners` outline (None: a board).
    pub square: Option<f64>,
}

/// The poses found in one frame.
#[derive(Clone, Debug)]
pub struct Tracked {
    /// Sequence number of the frame it was found in.
    pub sequence: u64,
    /// Per target of the config, in its order (None: not seen).
    pub targets: Vec<Option<TargetPose>>,
    pub started: Instant,
    pub finished: Instant,
}

impl Tracked {
    /// The first target seen.
    pub fn first(&self) -> Option<&TargetPose> {
        self.targets.iter().flatten().next()
    }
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
    /// Shared, so the render thread takes it without copying.
    result: Mutex<Option<Arc<Tracked>>>,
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
                let n = config.targets.len();
                let mut filters: Vec<PoseFilter> = (0..n)
                    .map(|_| PoseFilter::new(OneEuroConfig::default(), config.smoothing))
                    .collect();
                let mut last: Vec<Option<(MarkerPose, u64, Instant)>> = vec![None; n];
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
                    // Native camera formats are read here, off the render thread.
                    let gray = job.frame.to_gray();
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
                        targets: vec![None; n],
                        started,
                        finished: started,
                    };
                    for (ti, target) in config.targets.iter().enumerate() {
                        // The previous pose disambiguates IPPE's two
                        // solutions while the target stays in view.
                        let prev = last[ti]
                            .filter(|l| job.sequence.saturating_sub(l.1) <= 3)
                            .map(|l| l.0);
                        let Some(raw) =
                            locate(k, target, config.marker_size, &found, prev.as_ref())
                        else {
                            continue;
                        };
                        let dt = match last[ti] {
                            Some((_, s, t)) if job.sequence.saturating_sub(s) <= 3 => {
                                job.captured.duration_since(t).as_secs_f64().max(1e-3)
                            }
                            _ => {
                                filters[ti].reset();
                                1.0 / 30.0
                            }
                        };
                        let smooth = filters[ti].update(&raw.pose, dt);
                        last[ti] = Some((raw.pose, job.sequence, job.captured));
                        out.targets[ti] = Some(TargetPose {
                            pose: smooth,
                            ..raw
                        });
                    }
                    out.finished = Instant::now();
                    *sh.result.lock().unwrap_or_else(|e| e.into_inner()) = Some(Arc::new(out));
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
    pub fn latest(&self) -> Option<Arc<Tracked>> {
        self.shared
            .result
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    pub fn error(&self) -> Option<String> {
        self.shared
            .error
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
}

/// The raw pose of `target` among the frame's detections.
fn locate(
    k: &Intrinsics,
    target: &Target,
    lowest_size: f64,
    found: &[crate::tracking::Detection],
    prev: Option<&MarkerPose>,
) -> Option<TargetPose> {
    let tag = |d: &crate::tracking::Detection, size: f64| {
        pose::solve(k, size, &d.corners, prev).map(|p| TargetPose {
            pose: p,
            corners: d.corners,
            id: d.id,
            square: Some(size),
        })
    };
    match target {
        Target::Lowest => found
            .iter()
            .min_by_key(|d| d.id)
            .and_then(|d| tag(d, lowest_size)),
        Target::Marker { family, id, size } => found
            .iter()
            .find(|d| d.id == *id && family.as_ref().is_none_or(|f| *f == d.family))
            .and_then(|d| tag(d, *size)),
        Target::Board(b) => {
            let (object, image) = b.points(found);
            pose::solve_plane(k, &object, &image, prev).map(|p| {
                // The overlay outlines the whole board.
                let (w, h) = b.extent();
                let corners = [(-1.0, 1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)].map(|(x, y)| {
                    k.project(
                        p.rotation * glam::DVec3::new(x * w / 2.0, y * h / 2.0, 0.0)
                            + p.translation,
                    )
                });
                TargetPose {
                    pose: p,
                    corners,
                    id: b.first_id as u32,
                    square: None,
                }
            })
        }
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
