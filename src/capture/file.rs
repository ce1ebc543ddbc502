//! An image, a sequence or a Y4M file as a live source: looped, and paced
//! at its frame rate (30 fps for stills and sequences).
#![forbid(unsafe_code)]

use super::source::{CapturedFrame, LiveSource, Pixels, SourceError};
use crate::io::{self, FrameSource};
use std::time::{Duration, Instant};

pub struct FileLoop {
    spec: String,
    source: Option<Box<dyn FrameSource>>,
    /// A single still is decoded once and repeated.
    still: Option<crate::frame::Frame>,
    period: Duration,
    next_due: Option<Instant>,
    sequence: u64,
}

impl FileLoop {
    pub fn new(spec: &str) -> FileLoop {
        FileLoop {
            spec: spec.into(),
            source: None,
            still: None,
            period: Duration::from_secs_f64(1.0 / 30.0),
            next_due: None,
            sequence: 0,
        }
    }

    fn bad(&self, e: impl std::fmt::Display) -> SourceError {
        SourceError::Unavailable(self.spec.clone(), e.to_string())
    }

    fn read(&mut self) -> Result<crate::frame::Frame, SourceError> {
        if let Some(f) = &self.still {
            return Ok(f.clone());
        }
        for attempt in 0..2 {
            if self.source.is_none() {
                let s = io::open_input(&self.spec, false).map_err(|e| self.bad(e))?;
                let (n, d) = s.fps();
                if n > 0 && d > 0 {
                    self.period = Duration::from_secs_f64(d as f64 / n as f64);
                }
                self.source = Some(s);
            }
            let src = self.source.as_mut().unwrap();
            let single = src.len_hint() == Some(1);
            match src.next_frame() {
                Ok(Some(f)) => {
                    if single {
                        self.still = Some(f.clone());
                    }
                    return Ok(f);
                }
                // End of the file: start again (once per call, so an empty
                // input is an error, not a busy loop).
                Ok(None) if attempt == 0 => self.source = None,
                Ok(None) => break,
                Err(e) => return Err(self.bad(e)),
            }
        }
        Err(self.bad("no frames"))
    }
}

impl LiveSource for FileLoop {
    fn name(&self) -> String {
        self.spec.clone()
    }

    fn open(&mut self) -> Result<(), SourceError> {
        if self.still.is_none() && self.source.is_none() {
            // Fail early (bad path, corrupt header) rather than mid-run; a
            // still is kept, anything else starts over at its first frame.
            self.read()?;
            self.source = None;
        }
        Ok(())
    }

    fn next(&mut self) -> Result<CapturedFrame, SourceError> {
        let now = Instant::now();
        let due = *self.next_due.get_or_insert(now);
        if due > now {
            std::thread::sleep(due - now);
        }
        // Late frames are not made up for: pace from the later of the two.
        self.next_due = Some(due.max(now) + self.period);
        let started = Instant::now();
        let frame = self.read()?;
        self.sequence += 1;
        Ok(CapturedFrame {
            pixels: std::sync::Arc::new(Pixels::Rgba(frame)),
            captured: Instant::now(),
            sequence: self.sequence,
            making: (started, Instant::now()),
        })
    }
}
