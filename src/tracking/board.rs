//! AprilTag grid boards: a board file (TOML) says which tags are printed
//! where, so every visible tag gives four known points of one plane (one
//! pose from all of them, and camera calibration).
//!
//! Board frame as the single marker's: origin at the board's centre, x
//! right, y up, z towards the viewer. Ids run row-major from the top-left
//! tag (as OpenCV's aruco GridBoard numbers them).
#![forbid(unsafe_code)]

use super::TrackingError;
use crate::limits::{clip, excerpt, line_column};
use glam::DVec3;
use serde::Deserialize;
use toml::Spanned;

#[derive(Clone, Debug, PartialEq)]
pub struct Board {
    pub family: String,
    pub columns: usize,
    pub rows: usize,
    pub first_id: usize,
    /// Side of each tag's black square, metres.
    pub tag_size: f64,
    /// Gap between neighbouring black squares, metres.
    pub spacing: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BoardFile {
    family: Spanned<String>,
    columns: Spanned<i64>,
    rows: Spanned<i64>,
    first_id: Option<Spanned<i64>>,
    tag_size_mm: Spanned<f64>,
    spacing_mm: Spanned<f64>,
}

/// Tags per board side at the most (a 32x32 grid is 1024 tags).
pub const MAX_SIDE: usize = 32;

impl Board {
    /// The tag with `id`, as (column, row), if it is on the board.
    pub fn cell(&self, id: usize) -> Option<(usize, usize)> {
        let i = id.checked_sub(self.first_id)?;
        (i < self.columns * self.rows).then(|| (i % self.columns, i / self.columns))
    }

    pub fn ids(&self) -> std::ops::Range<usize> {
        self.first_id..self.first_id + self.columns * self.rows
    }

    /// Distance between neighbouring tag centres, metres.
    pub fn pitch(&self) -> f64 {
        self.tag_size + self.spacing
    }

    /// Width and height of the grid of black squares, metres.
    pub fn extent(&self) -> (f64, f64) {
        (
            self.columns as f64 * self.pitch() - self.spacing,
            self.rows as f64 * self.pitch() - self.spacing,
        )
    }

    /// Centre of tag (column, row) in the board frame.
    pub fn centre(&self, column: usize, row: usize) -> DVec3 {
        DVec3::new(
            (column as f64 - (self.columns as f64 - 1.0) / 2.0) * self.pitch(),
            ((self.rows as f64 - 1.0) / 2.0 - row as f64) * self.pitch(),
            0.0,
        )
    }

    /// The black-square corners (TL, TR, BR, BL) of tag `id` in the board
    /// frame, if it is on the board.
    pub fn corners(&self, id: usize) -> Option<[DVec3; 4]> {
        let (c, r) = self.cell(id)?;
        let o = self.centre(c, r);
        Some(super::pose::marker_corners(self.tag_size).map(|p| p + o))
    }

    /// Board points and the pixels they were seen at, from every detected
    /// tag of the board's family and ids (a tag seen twice is ambiguous
    /// and left out).
    pub fn points(&self, detections: &[super::Detection]) -> (Vec<DVec3>, Vec<[f64; 2]>) {
        let ours: Vec<&super::Detection> = detections
            .iter()
            .filter(|d| d.family == self.family && self.cell(d.id as usize).is_some())
            .collect();
        let (mut object, mut image) = (Vec::new(), Vec::new());
        for d in &ours {
            if ours.iter().filter(|e| e.id == d.id).count() > 1 {
                continue;
            }
            if let Some(c) = self.corners(d.id as usize) {
                object.extend(c);
                image.extend(d.corners);
            }
        }
        (object, image)
    }

    /// Checks sizes and ids against the family (`modules` is its black
    /// square's side in modules, `ids` how many codes it has).
    pub fn check(&self, modules: usize, ids: usize) -> Result<(), String> {
        if !(1..=MAX_SIDE).contains(&self.columns) || !(1..=MAX_SIDE).contains(&self.rows) {
            return Err(format!(
                "a board has 1 to {MAX_SIDE} tags a side, not {}x{}",
                self.columns, self.rows
            ));
        }
        if self.columns * self.rows < 2 {
            return Err("a board needs at least two tags".into());
        }
        if !(self.tag_size.is_finite() && (0.001..=2.0).contains(&self.tag_size)) {
            return Err(format!(
                "tag size {} mm: expected 1 to 2000 mm",
                self.tag_size * 1e3
            ));
        }
        // Each tag keeps its white quiet ring: one module a side.
        let module = self.tag_size / modules as f64;
        if !(self.spacing.is_finite() && self.spacing >= 2.0 * module - 1e-9 && self.spacing <= 2.0)
        {
            return Err(format!(
                "spacing {} mm: expected at least two modules ({:.2} mm, a white ring around each tag) and at most 2000 mm",
                self.spacing * 1e3,
                2.0 * module * 1e3
            ));
        }
        let end = self.first_id + self.columns * self.rows;
        if end > ids {
            return Err(format!(
                "ids {}..{} do not all exist in {} (ids 0..{})",
                self.first_id,
                end - 1,
                self.family,
                ids - 1
            ));
        }
        Ok(())
    }

    /// The board file's text (mm, as printed).
    pub fn to_toml(&self) -> String {
        format!(
            "# npr-ar AprilTag board: print the sheet at 100% scale (no \"fit to page\")\n\
             # and measure one tag; if it differs, correct tag_size_mm and spacing_mm.\n\
             family = \"{}\"\ncolumns = {}\nrows = {}\nfirst_id = {}\n\
             tag_size_mm = {}   # side of each tag's black square\n\
             spacing_mm = {}    # gap between neighbouring black squares\n",
            self.family,
            self.columns,
            self.rows,
            self.first_id,
            self.tag_size * 1e3,
            self.spacing * 1e3
        )
    }

    pub fn load(path: &std::path::Path) -> Result<Board, TrackingError> {
        let name = path.display().to_string();
        let text = crate::limits::read_text_capped(path, "a board file")
            .map_err(|e| TrackingError::Invalid(format!("{name}: {e}")))?;
        Board::parse(&text, &name)
    }

    /// Parses a board file; errors name `origin`, the line and the key.
    pub fn parse(text: &str, origin: &str) -> Result<Board, TrackingError> {
        let at = |offset: usize, m: String| {
            let (line, column) = line_column(&text.as_bytes()[..offset.min(text.len())]);
            TrackingError::Invalid(format!("{origin}:{line}:{column}: {m}"))
        };
        let f: BoardFile = toml::from_str(text).map_err(|e| {
            let offset = e.span().map_or(0, |s| s.start);
            at(offset, clip(&e.message().trim().replace('\n', " "), 200))
        })?;
        let fam = super::apriltag::family(f.family.get_ref())
            .map_err(|e| at(f.family.span().start, format!("family: {e}")))?;
        let count = |key: &str, v: &Spanned<i64>, max: i64| {
            let n = *v.get_ref();
            if (0..=max).contains(&n) {
                Ok(n as usize)
            } else {
                Err(at(
                    v.span().start,
                    format!("{key}: {n} is outside 0..{max}"),
                ))
            }
        };
        let columns = count("columns", &f.columns, MAX_SIDE as i64)?;
        let rows = count("rows", &f.rows, MAX_SIDE as i64)?;
        let first_id = match &f.first_id {
            Some(v) => count("first_id", v, fam.code_data.len() as i64)?,
            None => 0,
        };
        let board = Board {
            family: super::apriltag::canonical_name(f.family.get_ref()).to_string(),
            columns,
            rows,
            first_id,
            tag_size: f.tag_size_mm.get_ref() / 1e3,
            spacing: f.spacing_mm.get_ref() / 1e3,
        };
        board
            .check(fam.width_at_border, fam.code_data.len())
            .map_err(|m| {
                // Point at the key the message is about.
                let span = if m.starts_with("spacing") {
                    f.spacing_mm.span()
                } else if m.starts_with("tag size") {
                    f.tag_size_mm.span()
                } else if m.starts_with("ids") {
                    f.first_id.as_ref().map_or(f.rows.span(), |v| v.span())
                } else {
                    f.columns.span()
                };
                let key = text[..span.start.min(text.len())]
                    .rsplit('\n')
                    .next()
                    .and_then(|l| l.split('=').next())
                    .map(|k| excerpt(k.trim()))
                    .unwrap_or_default();
                at(span.start, format!("{key}: {m}"))
            })?;
        Ok(board)
    }

    /// Parses `6x4` (columns x rows).
    pub fn parse_grid(s: &str) -> Result<(usize, usize), String> {
        let (c, r) = s
            .split_once(['x', 'X'])
            .ok_or_else(|| format!("--board '{}': expected COLUMNSxROWS, e.g. 6x4", excerpt(s)))?;
        let n = |v: &str| {
            v.trim()
                .parse::<usize>()
                .map_err(|_| format!("--board '{}': expected COLUMNSxROWS, e.g. 6x4", excerpt(s)))
        };
        Ok((n(c)?, n(r)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn board() -> Board {
        Board {
            family: "tag36h11".into(),
            columns: 6,
            rows: 4,
            first_id: 3,
            tag_size: 0.03,
            spacing: 0.0075,
        }
    }

    #[test]
    fn round_trips_and_places_tags() {
        let b = board();
        let back = Board::parse(&b.to_toml(), "b.toml").unwrap();
        assert_eq!(back, b);
        assert_eq!(b.cell(3), Some((0, 0)));
        assert_eq!(b.cell(3 + 7), Some((1, 1)));
        assert_eq!(b.cell(2), None);
        assert_eq!(b.cell(27), None);
        // Top-left tag left of and above the centre; corners TL first.
        let c = b.corners(3).unwrap();
        assert!(c[0].x < c[1].x && c[0].y > c[3].y && c[0].x < 0.0 && c[0].y > 0.0);
        let (w, h) = b.extent();
        assert!((c[0].x + w / 2.0).abs() < 1e-12 && (c[0].y - h / 2.0).abs() < 1e-12);
    }

    #[test]
    fn errors_name_the_line_and_key() {
        let t = board()
            .to_toml()
            .replace("spacing_mm = 7.5", "spacing_mm = 1");
        let e = Board::parse(&t, "b.toml").unwrap_err().to_string();
        assert!(
            e.starts_with("b.toml:8:") && e.contains("spacing_mm"),
            "{e}"
        );
        let t = board().to_toml().replace("rows = 4", "rows = -2");
        let e = Board::parse(&t, "b.toml").unwrap_err().to_string();
        assert!(e.starts_with("b.toml:5:") && e.contains("rows"), "{e}");
        let t = board().to_toml().replace("first_id = 3", "first_id = 580");
        let e = Board::parse(&t, "b.toml").unwrap_err().to_string();
        assert!(
            e.contains("b.toml:6:") && e.contains("do not all exist"),
            "{e}"
        );
        let t = board().to_toml().replace("tag36h11", "tag99");
        let e = Board::parse(&t, "b.toml").unwrap_err().to_string();
        assert!(
            e.contains("b.toml:3:") && e.contains("unknown tag family"),
            "{e}"
        );
        let e = Board::parse("columns = \"six\"\n", "b.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("b.toml:1:"), "{e}");
        assert!(Board::parse_grid("6x4") == Ok((6, 4)) && Board::parse_grid("6*4").is_err());
    }
}
