//! Frames as they cross between I/O and the GPU: 8-bit RGBA, rows top-down.
#![forbid(unsafe_code)]

use crate::limits::{MAX_PIXELS, MAX_SIDE};

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    pub width: u32,
    pub height: u32,
    /// `width * height * 4` bytes, RGBA, row 0 at the top.
    pub rgba: Vec<u8>,
}

impl Frame {
    pub fn new(width: u32, height: u32) -> Frame {
        Frame {
            width,
            height,
            rgba: vec![0; width as usize * height as usize * 4],
        }
    }

    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = (y as usize * self.width as usize + x as usize) * 4;
        [
            self.rgba[i],
            self.rgba[i + 1],
            self.rgba[i + 2],
            self.rgba[i + 3],
        ]
    }

    pub fn set_pixel(&mut self, x: u32, y: u32, v: [u8; 4]) {
        let i = (y as usize * self.width as usize + x as usize) * 4;
        self.rgba[i..i + 4].copy_from_slice(&v);
    }
}

/// Checks a size read from a file header before anything is allocated.
pub fn check_size(width: u64, height: u64) -> Result<(), String> {
    if width == 0 || height == 0 {
        return Err(format!("frame size {width}x{height} is empty"));
    }
    if width > MAX_SIDE as u64 || height > MAX_SIDE as u64 {
        return Err(format!(
            "frame size {width}x{height} is larger than the supported {MAX_SIDE}x{MAX_SIDE}"
        ));
    }
    if width * height > MAX_PIXELS {
        return Err(format!(
            "frame size {width}x{height} has more pixels than the supported {MAX_PIXELS} (8192x8192)"
        ));
    }
    Ok(())
}

/// Parses a `WxH` size such as `640x480` and checks it.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("size {s}: expected WxH, such as 640x480");
    let (w, h) = s.split_once('x').ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    check_size(w as u64, h as u64)?;
    Ok((w, h))
}
