//! Marker tracking, plain CPU code (no Vulkan): square fiducial markers are
//! found in a grey frame, their corners refined, and the camera pose
//! recovered and filtered.
//!
//! Conventions (OpenCV's, pinned by tests):
//! - pixel centres at integer coordinates (the AprilTag library puts them
//!   at +0.5; the detector converts);
//! - corners in the order top-left, top-right, bottom-right, bottom-left of
//!   the marker image as printed;
//! - marker frame: origin at the centre, x right, y up, z towards the viewer
//!   (the scene's marker space: objects stand on z = 0, z up);
//! - camera frame: x right, y down, looking down +z; a pose maps marker to
//!   camera: `X_cam = R X_marker + t`.
#![forbid(unsafe_code)]

pub mod apriltag;
pub mod board;
pub mod calib;
pub mod filter;
pub mod intrinsics;
pub mod linalg;
pub mod pose;
pub mod print;
pub mod synth;
pub mod template;

/// A marker found in a frame.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Detection {
    pub id: u32,
    pub family: String,
    /// TL, TR, BR, BL in pixels (OpenCV convention).
    pub corners: [[f64; 2]; 4],
    /// How clearly the code was read (AprilTag's decision margin).
    pub margin: f32,
}

/// Grey image, row-major, 8 bits.
#[derive(Clone, Debug)]
pub struct Gray {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl Gray {
    /// Rec. 601 luma of an RGBA frame.
    pub fn from_rgba(width: usize, height: usize, rgba: &[u8]) -> Gray {
        let data = rgba
            .chunks_exact(4)
            .map(|p| ((77 * p[0] as u32 + 150 * p[1] as u32 + 29 * p[2] as u32 + 128) >> 8) as u8)
            .collect();
        Gray {
            width,
            height,
            data,
        }
    }
}

/// Anything that finds markers in grey frames.
pub trait MarkerDetector {
    fn detect(&mut self, frame: &Gray) -> Result<Vec<Detection>, TrackingError>;
}

#[derive(Debug, thiserror::Error)]
pub enum TrackingError {
    #[error("{0}")]
    Invalid(String),
    #[error("marker detector: {0}")]
    Detector(String),
}
