//! `npr-ar calibrate --live`: views of the board taken from the live
//! camera with a key, and a coverage map of where the board's corners
//! have been seen, in the overlay.
#![forbid(unsafe_code)]

use crate::frame::Frame;
use crate::tracking::apriltag::AprilTagDetector;
use crate::tracking::board::Board;
use crate::tracking::calib::{View, MIN_POINTS, MIN_VIEWS};
use crate::tracking::{Gray, MarkerDetector};

/// Coverage map cells across and down the frame.
const COLS: usize = 16;
const ROWS: usize = 9;

/// What a session ends with.
pub struct Taken {
    /// Enter (or the frame limit) ended it, not Esc.
    pub done: bool,
    pub views: Vec<View>,
    /// The frames' size, if any view was tried.
    pub size: Option<(u32, u32)>,
}

pub struct Session {
    board: Board,
    detector: AprilTagDetector,
    pub views: Vec<View>,
    /// Corners seen per cell of the frame.
    coverage: [[u32; COLS]; ROWS],
    /// Space was pressed: the next frame is a view.
    pub want: bool,
    /// Enter was pressed: calibrate with the views taken.
    pub finished: bool,
    message: String,
    /// The frames' size (the camera's, as negotiated).
    size: Option<(u32, u32)>,
}

impl Session {
    pub fn new(board: Board) -> anyhow::Result<Session> {
        Ok(Session {
            detector: AprilTagDetector::new(&[board.family.as_str()])?,
            board,
            views: Vec::new(),
            coverage: [[0; COLS]; ROWS],
            want: false,
            finished: false,
            message: "hold the board in view and press Space".into(),
            size: None,
        })
    }

    /// Takes `frame` as a view if enough of the board is in it.
    pub fn take(&mut self, frame: &Frame, name: String) {
        if self.size.is_some_and(|s| s != (frame.width, frame.height)) {
            // The camera changed mode: the views so far are another camera.
            self.views.clear();
            self.coverage = [[0; COLS]; ROWS];
        }
        self.size = Some((frame.width, frame.height));
        let g = Gray::from_rgba(frame.width as usize, frame.height as usize, &frame.rgba);
        let found = match self.detector.detect(&g) {
            Ok(f) => f,
            Err(e) => {
                self.message = format!("detection failed: {e}");
                return;
            }
        };
        let (object, image) = self.board.points(&found);
        if object.len() < MIN_POINTS {
            self.message = format!(
                "board not found ({} of its tags seen): hold it still and sharp",
                object.len() / 4
            );
            return;
        }
        for p in &image {
            let cx = (p[0] / frame.width as f64 * COLS as f64).clamp(0.0, COLS as f64 - 1.0);
            let cy = (p[1] / frame.height as f64 * ROWS as f64).clamp(0.0, ROWS as f64 - 1.0);
            self.coverage[cy as usize][cx as usize] += 1;
        }
        self.message = format!(
            "view {} taken ({} tags)",
            self.views.len() + 1,
            object.len() / 4
        );
        self.views.push(View {
            name,
            object,
            image,
        });
    }

    /// The views, `done` unless Esc ended the session.
    pub fn end(self, limit_reached: bool) -> Taken {
        Taken {
            done: self.finished || limit_reached,
            views: self.views,
            size: self.size,
        }
    }

    /// Share of the coverage map's cells with a corner in them.
    pub fn covered(&self) -> f64 {
        let n = self.coverage.iter().flatten().filter(|c| **c > 0).count();
        n as f64 / (COLS * ROWS) as f64
    }

    /// The overlay's lines: state, keys and the coverage map ('.' none,
    /// '+' a few corners, '#' many).
    pub fn lines(&self) -> Vec<String> {
        // Short lines: 80 columns fit a 640 px wide frame.
        let next = if self.views.len() < MIN_VIEWS {
            format!("at least {MIN_VIEWS} needed")
        } else {
            "Enter: calibrate".into()
        };
        let mut v = vec![
            format!(
                "calibration: {} views, {:.0}% covered, {next}",
                self.views.len(),
                100.0 * self.covered()
            ),
            "Space: take a view  Esc: cancel".into(),
            self.message.clone(),
            "tilt the board 20-45 degrees about several axes; fill the map:".into(),
        ];
        for row in &self.coverage {
            v.push(
                // Two characters a cell: the map keeps the frame's shape.
                row.iter()
                    .map(|c| match c {
                        0 => "..",
                        1..=7 => "++",
                        _ => "##",
                    })
                    .collect(),
            );
        }
        v
    }
}
