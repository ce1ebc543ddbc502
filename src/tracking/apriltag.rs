//! AprilTag detection through kornia-apriltag (pure Rust), with our
//! conventions: corners TL, TR, BR, BL of the tag image, pixel centres at
//! integers. Two passes as measured best on these machines: decimated by 2
//! with threshold split 0.6, then, only when that finds nothing, full
//! resolution with split 0.5 (small and far markers).
#![forbid(unsafe_code)]

use super::{Detection, Gray, MarkerDetector, TrackingError};
use kornia_apriltag::family::{TagFamily, TagFamilyKind};
use kornia_apriltag::{AprilTagDecoder, DecodeTagsConfig};
use kornia_image::{Image, ImageSize};

/// Family names accepted on the command line, with kornia's kinds.
pub const FAMILIES: &[(&str, &str)] = &[
    ("tag36h11", "tag36_h11"),
    ("tag36h10", "tag36_h10"),
    ("tag25h9", "tag25_h9"),
    ("tag16h5", "tag16_h5"),
    ("tagStandard41h12", "tagstandard41_h12"),
    ("tagStandard52h13", "tagstandard52_h13"),
    ("tagCircle21h7", "tagcircle21_h7"),
    ("tagCircle49h12", "tagcircle49_h12"),
    ("tagCustom48h12", "tagcustom48_h12"),
];

pub fn family_kind(name: &str) -> Result<TagFamilyKind, TrackingError> {
    FAMILIES
        .iter()
        .find(|(n, k)| n.eq_ignore_ascii_case(name) || k.eq_ignore_ascii_case(name))
        .and_then(|(_, k)| k.parse().ok())
        .ok_or_else(|| {
            let names: Vec<&str> = FAMILIES.iter().map(|f| f.0).collect();
            TrackingError::Invalid(format!(
                "unknown tag family '{name}' (expected one of {})",
                names.join(", ")
            ))
        })
}

/// The family's name as listed in [`FAMILIES`] (`name` itself if unknown).
pub fn canonical_name(name: &str) -> &str {
    FAMILIES
        .iter()
        .find(|(n, k)| n.eq_ignore_ascii_case(name) || k.eq_ignore_ascii_case(name))
        .map_or(name, |f| f.0)
}

pub fn family(name: &str) -> Result<TagFamily, TrackingError> {
    TagFamily::try_from(family_kind(name)?).map_err(|e| TrackingError::Detector(e.to_string()))
}

pub struct AprilTagDetector {
    families: Vec<TagFamilyKind>,
    names: Vec<String>,
    /// (decimated, full) decoders for the current frame size.
    decoders: Option<(ImageSize, AprilTagDecoder, AprilTagDecoder)>,
}

impl AprilTagDetector {
    /// The families searched, by their canonical names, each once.
    pub fn family_names(&self) -> &[String] {
        &self.names
    }

    pub fn new(families: &[&str]) -> Result<AprilTagDetector, TrackingError> {
        if families.is_empty() {
            return Err(TrackingError::Invalid("no tag family given".into()));
        }
        // A family given twice (or by two of its names) is searched once, so
        // each marker is reported once.
        let (mut kinds, mut names) = (Vec::new(), Vec::<String>::new());
        for f in families {
            let kind = family_kind(f)?;
            let name = canonical_name(f);
            if !names.iter().any(|n| n == name) {
                kinds.push(kind);
                names.push(name.to_string());
            }
        }
        Ok(AprilTagDetector {
            families: kinds,
            names,
            decoders: None,
        })
    }

    fn config(&self, downscale: usize, split: f32) -> Result<DecodeTagsConfig, TrackingError> {
        let mut c = DecodeTagsConfig::new(self.families.clone())
            .map_err(|e| TrackingError::Detector(e.to_string()))?;
        // min_tag_width depends on the downscale factor (see PLATFORM-NOTES).
        let widths: Vec<usize> = self
            .families
            .iter()
            .map(|k| {
                TagFamily::try_from(k)
                    .map(|f| f.width_at_border)
                    .unwrap_or(6)
            })
            .collect();
        c.downscale_factor = downscale;
        c.min_tag_width = (widths.iter().copied().min().unwrap_or(6) / downscale).max(3);
        c.threshold_split = split;
        c.min_white_black_difference = 20;
        Ok(c)
    }
}

fn detector_err(e: impl std::fmt::Display) -> TrackingError {
    TrackingError::Detector(e.to_string())
}

impl MarkerDetector for AprilTagDetector {
    fn detect(&mut self, frame: &Gray) -> Result<Vec<Detection>, TrackingError> {
        if frame.width < 8 || frame.height < 8 || frame.data.len() != frame.width * frame.height {
            return Err(TrackingError::Invalid(format!(
                "frame {}x{} is too small or malformed",
                frame.width, frame.height
            )));
        }
        let size = ImageSize {
            width: frame.width,
            height: frame.height,
        };
        if self.decoders.as_ref().is_none_or(|d| d.0 != size) {
            let coarse = AprilTagDecoder::new(self.config(2, 0.6)?, size).map_err(detector_err)?;
            let fine = AprilTagDecoder::new(self.config(1, 0.5)?, size).map_err(detector_err)?;
            self.decoders = Some((size, coarse, fine));
        }
        let image = Image::<u8, 1>::new(size, frame.data.clone()).map_err(detector_err)?;
        let (_, coarse, fine) = self.decoders.as_mut().unwrap();
        coarse.clear();
        let mut found = coarse.decode(&image).map_err(detector_err)?;
        if found.is_empty() {
            fine.clear();
            found = fine.decode(&image).map_err(detector_err)?;
        }
        let names = &self.names;
        let families = &self.families;
        Ok(found
            .into_iter()
            .map(|d| {
                // The homography maps tag coordinates (-1..1, y down in the
                // tag image) to pixels with centres at +0.5.
                let at = |x: f32, y: f32| {
                    let p = d.quad.homography_project(x, y);
                    [p.x as f64 - 0.5, p.y as f64 - 0.5]
                };
                let family = families
                    .iter()
                    .position(|k| *k == d.tag_family_kind)
                    .map_or("?".into(), |i| names[i].clone());
                Detection {
                    id: d.id as u32,
                    family,
                    corners: [at(-1.0, -1.0), at(1.0, -1.0), at(1.0, 1.0), at(-1.0, 1.0)],
                    margin: d.decision_margin,
                }
            })
            .collect())
    }
}

/// The tag's modules (true = white), `total_width` squared, as printed
/// (the white ring of normal-border families included).
pub fn tag_modules(fam: &TagFamily, id: usize) -> Result<Vec<bool>, TrackingError> {
    let code = *fam.code_data.get(id).ok_or_else(|| {
        TrackingError::Invalid(format!(
            "{} has ids 0..{}",
            fam.name,
            fam.code_data.len() - 1
        ))
    })?;
    let tw = fam.total_width;
    let mut m = vec![false; tw * tw];
    // As the C library's apriltag_to_image: a 1-module white ring outside the
    // black border (inside it for reversed-border families), then the data bits.
    let ring = fam.width_at_border + if fam.reversed_border { 0 } else { 2 };
    let ring_start = (tw - ring) / 2;
    for i in 0..ring - 1 {
        for (x, y) in [
            (ring_start + i, ring_start),
            (ring_start + ring - 1, ring_start + i),
            (ring_start + ring - 1 - i, ring_start + ring - 1),
            (ring_start, ring_start + ring - 1 - i),
        ] {
            m[y * tw + x] = true;
        }
    }
    let border_start = (tw - fam.width_at_border) / 2;
    for i in 0..fam.nbits {
        if code & (1usize << (fam.nbits - i - 1)) != 0 {
            let x = (fam.bit_x[i] as isize + border_start as isize) as usize;
            let y = (fam.bit_y[i] as isize + border_start as isize) as usize;
            m[y * tw + x] = true;
        }
    }
    Ok(m)
}
