//! The built-in "camera" for live AR without hardware: the demo tabletop
//! with a printed tag36h11 marker (id 0, 8 cm) lying on it, seen by a camera
//! moving on a smooth path, with webcam artefacts. The tracker has to find
//! the marker from pixels; the true pose is kept for tests.
#![forbid(unsafe_code)]

use super::source::{CapturedFrame, LiveSource, SourceError};
use crate::demo::Rng;
use crate::tracking::intrinsics::Intrinsics;
use crate::tracking::{apriltag, pose::marker_corners, synth};
use glam::{DMat3, DVec3};
use std::time::{Duration, Instant};

pub const MARKER_SIZE: f64 = 0.08;
pub const MARKER_ID: usize = 0;

/// Marker-to-camera pose at time `t` seconds: an orbit 0.35-0.45 m away,
/// 45-65 degrees above the table, sweeping +-35 degrees around it.
pub fn camera_pose(t: f64) -> (DMat3, DVec3) {
    let az = (35.0f64).to_radians() * (0.31 * t).sin();
    let el = (55.0f64 + 10.0 * (0.23 * t).sin()).to_radians();
    let d = 0.40 + 0.05 * (0.17 * t).sin();
    let eye = DVec3::new(el.cos() * az.sin(), -el.cos() * az.cos(), el.sin()) * d;
    // Look slightly past the marker so it drifts around the frame.
    let target = DVec3::new(0.03 * (0.5 * t).sin(), 0.02 * (0.4 * t).cos(), 0.0);
    let z = (target - eye).normalize();
    let x = z.cross(DVec3::Z).normalize();
    let y = z.cross(x);
    let r = DMat3::from_cols(x, y, z).transpose();
    (r, -(r * eye))
}

pub struct DemoCamera {
    pub intrinsics: Intrinsics,
    pub fps: f64,
    /// Sleep to the frame rate (off for tests and benchmarks).
    pub paced: bool,
    family: kornia_apriltag::family::TagFamily,
    frame: u64,
    start: Option<Instant>,
}

impl DemoCamera {
    pub fn new(width: u32, height: u32, fps: f64, paced: bool) -> Result<DemoCamera, SourceError> {
        let family =
            apriltag::family("tag36h11").map_err(|e| SourceError::Unsupported(e.to_string()))?;
        Ok(DemoCamera {
            intrinsics: Intrinsics::from_fov(width, height, 60.0),
            fps,
            paced,
            family,
            frame: 0,
            start: None,
        })
    }

    /// The frame at index `i` and its true marker pose.
    pub fn render(&self, i: u64) -> Result<(crate::frame::Frame, DMat3, DVec3), SourceError> {
        let t = i as f64 / self.fps;
        let (r, tr) = camera_pose(t);
        let k = &self.intrinsics;
        let mut frame = crate::demo::scene(k.width, k.height, i as f32, 1);
        let corners = marker_corners(MARKER_SIZE).map(|p| k.project(r * p + tr));
        synth::warp_tag(&mut frame, &self.family, MARKER_ID, &corners, 1.0)
            .map_err(|e| SourceError::Unsupported(e.to_string()))?;
        let mut rng = Rng::new(i.wrapping_mul(7919) + 3);
        synth::webcam_artefacts(&mut frame, &mut rng);
        Ok((frame, r, tr))
    }
}

impl LiveSource for DemoCamera {
    fn name(&self) -> String {
        "demo camera".into()
    }
    fn open(&mut self) -> Result<(), SourceError> {
        self.start.get_or_insert_with(Instant::now);
        Ok(())
    }
    fn next(&mut self) -> Result<CapturedFrame, SourceError> {
        if self.paced {
            let due = self
                .start
                .get_or_insert_with(Instant::now)
                .checked_add(Duration::from_secs_f64(self.frame as f64 / self.fps));
            if let Some(due) = due {
                let now = Instant::now();
                if due > now {
                    std::thread::sleep(due - now);
                }
            }
        }
        let (frame, _, _) = self.render(self.frame)?;
        self.frame += 1;
        Ok(CapturedFrame {
            frame,
            captured: Instant::now(),
            sequence: self.frame,
        })
    }
}
