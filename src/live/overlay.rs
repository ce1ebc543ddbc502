//! Text over the frame (help, timings, camera messages), drawn on the CPU
//! into the finished picture just before it goes to the window: a few
//! hundred glyphs cost microseconds, far less than a text pipeline.
#![forbid(unsafe_code)]

use crate::frame::Frame;
use font8x8::legacy::BASIC_LEGACY;

/// Pixel scale of the 8x8 glyphs for a frame of this width.
pub fn scale_for(width: u32) -> u32 {
    (width / 480).clamp(1, 4)
}

/// Draws `lines` in a darkened box at the top-left (`bottom`: at the bottom).
pub fn draw_box(frame: &mut Frame, lines: &[String], bottom: bool) {
    if lines.is_empty() || frame.width < 8 || frame.height < 8 {
        return;
    }
    let s = scale_for(frame.width);
    let line_h = 10 * s;
    let cols = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0) as u32;
    let w = (cols * 8 * s + 8 * s).min(frame.width);
    let h = (lines.len() as u32 * line_h + 6 * s).min(frame.height);
    let y0 = if bottom { frame.height - h } else { 0 };
    // Darken, so text stays legible over any style.
    for y in y0..y0 + h {
        for x in 0..w {
            let i = ((y * frame.width + x) * 4) as usize;
            for c in &mut frame.rgba[i..i + 3] {
                *c /= 4;
            }
        }
    }
    for (n, line) in lines.iter().enumerate() {
        draw_text(frame, 4 * s, y0 + 3 * s + n as u32 * line_h, s, line);
    }
}

/// Draws one line of ASCII text in white at (`x`, `y`), glyphs scaled by `s`.
pub fn draw_text(frame: &mut Frame, x: u32, y: u32, s: u32, text: &str) {
    for (k, ch) in text.chars().enumerate() {
        let glyph = BASIC_LEGACY[if ch.is_ascii() {
            ch as usize
        } else {
            b'?' as usize
        }];
        let gx = x + k as u32 * 8 * s;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8u32 {
                // Bit 0 is the leftmost pixel.
                if bits >> col & 1 == 0 {
                    continue;
                }
                for dy in 0..s {
                    for dx in 0..s {
                        let (px, py) = (gx + col * s + dx, y + row as u32 * s + dy);
                        if px < frame.width && py < frame.height {
                            let i = ((py * frame.width + px) * 4) as usize;
                            frame.rgba[i..i + 3].copy_from_slice(&[255, 255, 255]);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_lands_in_the_box_and_nowhere_else() {
        let mut f = Frame::new(640, 480);
        f.rgba.fill(128);
        draw_box(&mut f, &["Hi".to_string()], false);
        let white: Vec<(u32, u32)> = (0..480)
            .flat_map(|y| (0..640).map(move |x| (x, y)))
            .filter(|(x, y)| f.rgba[((y * 640 + x) * 4) as usize] == 255)
            .collect();
        assert!(!white.is_empty());
        // Two glyphs of 8 px, at scale 1, from x = 4.
        assert!(white.iter().all(|(x, y)| *x >= 4 && *x < 20 && *y < 16));
        // Darkened box, untouched elsewhere.
        assert_eq!(f.rgba[((2 * 640 + 1) * 4) as usize], 32);
        assert_eq!(f.rgba[((100 * 640 + 100) * 4) as usize], 128);
    }

    #[test]
    fn tiny_frames_are_left_alone() {
        // Mid grey: darkening or text would both change it.
        for (w, h) in [(3, 3), (7, 100), (100, 7)] {
            let mut f = Frame::new(w, h);
            f.rgba.fill(128);
            draw_box(&mut f, &["text".to_string()], true);
            assert!(f.rgba.iter().all(|v| *v == 128), "{w}x{h}");
        }
        // From 8x8 on it draws, clipped to the frame.
        let mut f = Frame::new(8, 8);
        f.rgba.fill(128);
        draw_box(&mut f, &["text".to_string()], true);
        assert!(f.rgba.iter().any(|v| *v != 128));
    }
}
