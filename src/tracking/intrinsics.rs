//! Pinhole camera intrinsics with OpenCV's radial/tangential distortion,
//! loaded from OpenCV calibration files (YAML or JSON) or defaulted from a
//! field of view.
#![forbid(unsafe_code)]

use super::TrackingError;
use glam::{DMat4, DVec3, DVec4};

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    /// k1, k2, p1, p2, k3 (OpenCV order).
    pub distortion: [f64; 5],
}

/// Horizontal field of view assumed when no calibration is given (a
/// typical webcam).
pub const DEFAULT_HFOV_DEG: f64 = 60.0;

impl Intrinsics {
    /// No distortion, principal point at the centre, the given horizontal FOV.
    pub fn from_fov(width: u32, height: u32, hfov_deg: f64) -> Intrinsics {
        let f = (width as f64 / 2.0) / (hfov_deg.to_radians() / 2.0).tan();
        Intrinsics {
            width,
            height,
            fx: f,
            fy: f,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            distortion: [0.0; 5],
        }
    }

    /// Distorts normalized coordinates (x/z, y/z).
    pub fn distort_normalized(&self, x: f64, y: f64) -> (f64, f64) {
        let [k1, k2, p1, p2, k3] = self.distortion;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        (
            x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
            y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
        )
    }

    /// Pixel of a camera-frame point.
    pub fn project(&self, p: DVec3) -> [f64; 2] {
        let (x, y) = self.distort_normalized(p.x / p.z, p.y / p.z);
        [self.fx * x + self.cx, self.fy * y + self.cy]
    }

    /// Normalized undistorted coordinates of a pixel (fixed-point iteration,
    /// as OpenCV's undistortPoints).
    pub fn undistort_pixel(&self, u: f64, v: f64) -> (f64, f64) {
        let (xd, yd) = ((u - self.cx) / self.fx, (v - self.cy) / self.fy);
        if self.distortion.iter().all(|d| *d == 0.0) {
            return (xd, yd);
        }
        let [k1, k2, p1, p2, k3] = self.distortion;
        let (mut x, mut y) = (xd, yd);
        for _ in 0..30 {
            let r2 = x * x + y * y;
            let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
            let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
            let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
            x = (xd - dx) / radial;
            y = (yd - dy) / radial;
        }
        (x, y)
    }

    /// Undistorted pixel (same camera matrix, no distortion).
    pub fn undistort_to_pixel(&self, u: f64, v: f64) -> [f64; 2] {
        let (x, y) = self.undistort_pixel(u, v);
        [self.fx * x + self.cx, self.fy * y + self.cy]
    }

    /// The renderer's projection for this camera: eye space (GL: looking
    /// down -z, y up) to Vulkan clip space (y down, depth 0..1), so that a
    /// marker-space point lands on the pixel the camera saw it at.
    pub fn projection(&self, near: f64, far: f64) -> DMat4 {
        let (w, h) = (self.width as f64, self.height as f64);
        // Pixel centres at integers: framebuffer x = u + 0.5.
        let ax = 2.0 * (self.cx + 0.5) / w - 1.0;
        let ay = 2.0 * (self.cy + 0.5) / h - 1.0;
        DMat4::from_cols(
            DVec4::new(2.0 * self.fx / w, 0.0, 0.0, 0.0),
            DVec4::new(0.0, -2.0 * self.fy / h, 0.0, 0.0),
            DVec4::new(-ax, -ay, far / (near - far), -1.0),
            DVec4::new(0.0, 0.0, near * far / (near - far), 0.0),
        )
    }

    /// Loads an OpenCV calibration file: YAML as written by cv::FileStorage
    /// (`camera_matrix: !!opencv-matrix` with `data: [...]`) or JSON
    /// (`camera_matrix` as 3x3 rows, 9 numbers or `{data: [...]}`;
    /// `distortion_coefficients` likewise; `image_width`/`image_height`
    /// optional, else `width`/`height`).
    pub fn load(
        path: &std::path::Path,
        width: u32,
        height: u32,
    ) -> Result<Intrinsics, TrackingError> {
        let name = path.display().to_string();
        let text = crate::limits::read_text_capped(path, "a calibration file")
            .map_err(|e| TrackingError::Invalid(format!("cannot read {name}: {e}")))?;
        Intrinsics::parse(&text, &name, width, height)
    }

    /// [`Intrinsics::load`] from the file's text; `name` names it in errors.
    pub fn parse(
        text: &str,
        name: &str,
        width: u32,
        height: u32,
    ) -> Result<Intrinsics, TrackingError> {
        let bad = |m: &str| TrackingError::Invalid(format!("{name}: {m}"));
        let (k, d, size) = if text.trim_start().starts_with('{') {
            parse_json(text).map_err(|m| bad(&m))?
        } else {
            parse_yaml(text).map_err(|m| bad(&m))?
        };
        if k.len() != 9 {
            return Err(bad(&format!(
                "camera_matrix has {} values, expected 9",
                k.len()
            )));
        }
        if !(k[0] > 0.0 && k[4] > 0.0) || k.iter().any(|v| !v.is_finite()) {
            return Err(bad("camera_matrix needs positive, finite fx and fy"));
        }
        if !matches!(d.len(), 0 | 4 | 5 | 8 | 12 | 14) || d.iter().any(|v| !v.is_finite()) {
            return Err(bad(&format!(
                "distortion_coefficients has {} values, expected 4, 5, 8, 12 or 14",
                d.len()
            )));
        }
        if d.len() > 5 && d[5..].iter().any(|v| *v != 0.0) {
            return Err(bad("only k1, k2, p1, p2, k3 are supported (the rational/thin-prism terms are not zero)"));
        }
        let mut dist = [0.0; 5];
        for (i, v) in d.iter().take(5).enumerate() {
            dist[i] = *v;
        }
        let mut intr = Intrinsics {
            width,
            height,
            fx: k[0],
            fy: k[4],
            cx: k[2],
            cy: k[5],
            distortion: dist,
        };
        if let Some((w, h)) = size {
            if (w, h) != (width, height) && w > 0 && h > 0 {
                // Calibrated at another resolution: scale (same aspect assumed).
                let (sx, sy) = (width as f64 / w as f64, height as f64 / h as f64);
                intr.fx *= sx;
                intr.fy *= sy;
                intr.cx = (intr.cx + 0.5) * sx - 0.5;
                intr.cy = (intr.cy + 0.5) * sy - 0.5;
            }
        }
        Ok(intr)
    }
}

type Parsed = (Vec<f64>, Vec<f64>, Option<(u32, u32)>);

fn numbers(v: &serde_json::Value) -> Option<Vec<f64>> {
    match v {
        serde_json::Value::Array(a) => {
            let mut out = Vec::new();
            for x in a {
                match x {
                    serde_json::Value::Array(_) => out.extend(numbers(x)?),
                    _ => out.push(x.as_f64()?),
                }
            }
            Some(out)
        }
        serde_json::Value::Object(o) => numbers(o.get("data")?),
        _ => None,
    }
}

fn parse_json(text: &str) -> Result<Parsed, String> {
    let v: serde_json::Value =
        serde_json::from_str(text).map_err(|e| format!("invalid JSON ({e})"))?;
    let k = numbers(v.get("camera_matrix").ok_or("no camera_matrix")?)
        .ok_or("camera_matrix is not numbers")?;
    let d = match v
        .get("distortion_coefficients")
        .or_else(|| v.get("dist_coeffs"))
    {
        Some(d) => numbers(d).ok_or("distortion_coefficients is not numbers")?,
        None => Vec::new(),
    };
    let size = match (
        v.get("image_width")
            .or_else(|| v.get("width"))
            .and_then(|x| x.as_u64()),
        v.get("image_height")
            .or_else(|| v.get("height"))
            .and_then(|x| x.as_u64()),
    ) {
        (Some(w), Some(h)) => Some((
            u32::try_from(w).map_err(|_| "image_width is out of range")?,
            u32::try_from(h).map_err(|_| "image_height is out of range")?,
        )),
        _ => None,
    };
    Ok((k, d, size))
}

/// The subset of OpenCV's FileStorage YAML that calibration files use.
fn parse_yaml(text: &str) -> Result<Parsed, String> {
    let matrix = |key: &str| -> Option<Result<Vec<f64>, String>> {
        let start = text.find(&format!("{key}:"))?;
        let rest = &text[start..];
        let data = rest.find("data:")?;
        let open = rest[data..].find('[')? + data;
        let close = rest[open..].find(']')? + open;
        Some(
            rest[open + 1..close]
                .split(',')
                .map(|s| s.trim())
                .filter(|s| !s.is_empty())
                .map(|s| {
                    s.parse::<f64>().map_err(|_| {
                        format!("{key}: '{}' is not a number", crate::limits::excerpt(s))
                    })
                })
                .collect(),
        )
    };
    let scalar = |key: &str| -> Option<u32> {
        let start = text.find(&format!("{key}:"))?;
        text[start + key.len() + 1..]
            .lines()
            .next()?
            .trim()
            .parse()
            .ok()
    };
    if !text.contains("camera_matrix") {
        return Err("no camera_matrix (expected an OpenCV calibration YAML or JSON file)".into());
    }
    let k = matrix("camera_matrix").ok_or("camera_matrix has no data: [...]")??;
    let d = match matrix("distortion_coefficients") {
        Some(r) => r?,
        None => Vec::new(),
    };
    let size = scalar("image_width").zip(scalar("image_height"));
    Ok((k, d, size))
}
