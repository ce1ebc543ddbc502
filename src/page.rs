//! The thesis' "AR comic book" as a page: captures (`live` screenshots,
//! `stylize` frames) laid out as comic panels in reading order, with black
//! borders, white gutters and caption boxes. CPU only.
#![forbid(unsafe_code)]

use crate::frame::Frame;
use crate::live::overlay::draw_text_in;

/// At most this many panels on a page (eight rows of eight).
pub const MAX_PANELS: usize = 64;

/// How a page is laid out; sizes in pixels.
#[derive(Clone, Debug)]
pub struct Layout {
    pub width: u32,
    pub columns: u32,
    /// A title line above the panels (empty: none).
    pub title: String,
    /// Panel i's caption box (missing or empty: none).
    pub captions: Vec<String>,
    pub bubbles: Vec<Bubble>,
}

/// A speech bubble: its text, and the point its tail points at (the
/// speaker), as fractions of the panel's width and height.
#[derive(Clone, Debug)]
pub struct Bubble {
    /// 0-based panel.
    pub panel: usize,
    pub at: (f32, f32),
    pub text: String,
}

impl Bubble {
    /// `PANEL:X,Y:TEXT` (PANEL from 1; X and Y from 0 to 1).
    pub fn parse(s: &str, panels: usize) -> Result<Bubble, String> {
        let bad = |why: &str| {
            format!("--bubble {s:?}: {why} (expected PANEL:X,Y:TEXT, e.g. 2:0.5,0.6:Hello!)")
        };
        let mut parts = s.splitn(3, ':');
        let (Some(p), Some(xy), Some(text)) = (parts.next(), parts.next(), parts.next()) else {
            return Err(bad("three parts"));
        };
        let panel: usize = p
            .trim()
            .parse()
            .map_err(|_| bad("the panel is a number from 1"))?;
        if panel == 0 || panel > panels {
            return Err(bad(&format!("panel {panel} of {panels}")));
        }
        let v: Vec<f32> = xy
            .split(',')
            .filter_map(|v| v.trim().parse().ok())
            .collect();
        let [x, y] = v[..] else {
            return Err(bad("X,Y are two numbers"));
        };
        if !(0.0..=1.0).contains(&x) || !(0.0..=1.0).contains(&y) {
            return Err(bad("X and Y are fractions of the panel, 0 to 1"));
        }
        if text.trim().is_empty() {
            return Err(bad("no text"));
        }
        Ok(Bubble {
            panel: panel - 1,
            at: (x, y),
            text: text.to_string(),
        })
    }
}

/// Caption boxes: pale yellow, as printed comics have them.
const CAPTION: [u8; 3] = [255, 244, 196];
const INK: [u8; 3] = [0, 0, 0];
/// Glyph scale of captions (16 pixels a letter) and of the title (32).
const CAPTION_SCALE: u32 = 2;
const TITLE_SCALE: u32 = 4;

/// The page's margin, gutter and border widths for a page `width` wide.
pub fn spacing(width: u32) -> (u32, u32, u32) {
    (width / 30, width / 50, (width / 240).max(3))
}

/// The page: panels `columns` to a row, all as high as the first panel's
/// shape gives the first row's cells; a last row with fewer panels shares
/// the whole width. Each picture fills its cell, cropped at the centre.
/// A page beyond `limits::MAX_SIDE` or `limits::MAX_PIXELS` is refused
/// before it is allocated.
pub fn compose(panels: &[Frame], layout: &Layout) -> Result<Frame, String> {
    let w = layout.width;
    // Narrower, eight cells would not hold their borders.
    if !(300..=8000).contains(&w) {
        return Err(format!("a page is 300 to 8000 pixels wide, not {w}"));
    }
    let (margin, gutter, border) = spacing(w);
    let cols = layout.columns.clamp(1, 8).min(panels.len().max(1) as u32);
    let inner = w - 2 * margin;
    let cell_w = |k: u32| (inner - (k - 1) * gutter) / k;
    let first = panels
        .first()
        .map_or((4, 3), |f| (f.width.max(1), f.height));
    let cell_h = ((cell_w(cols) as u64 * first.1 as u64 / first.0 as u64) as u32)
        .clamp(cell_w(cols) / 4, cell_w(cols) * 4)
        .max(2 * border + 2);
    let rows = (panels.len() as u32).div_ceil(cols);
    let title_h = if layout.title.is_empty() {
        0
    } else {
        8 * TITLE_SCALE + gutter
    };
    let h = 2 * margin as u64
        + title_h as u64
        + rows as u64 * cell_h as u64
        + rows.saturating_sub(1) as u64 * gutter as u64;
    if h > crate::limits::MAX_SIDE as u64 || h * w as u64 > crate::limits::MAX_PIXELS {
        return Err(format!(
            "the page would be {w}x{h} pixels, over the limit of {} on a side and {} in all; \
             put more panels in a row or make --width smaller",
            crate::limits::MAX_SIDE,
            crate::limits::MAX_PIXELS
        ));
    }
    let mut page = Frame::new(w, (h as u32).max(2 * margin + 1));
    page.rgba.fill(255);
    if !layout.title.is_empty() {
        let fits = (inner / (8 * TITLE_SCALE)) as usize;
        let title: String = layout.title.chars().take(fits).collect();
        draw_text_in(&mut page, margin, margin, TITLE_SCALE, &title, INK);
    }
    for (i, panel) in panels.iter().enumerate() {
        let (row, col) = (i as u32 / cols, i as u32 % cols);
        let in_row = (panels.len() as u32 - row * cols).min(cols);
        let cw = cell_w(in_row);
        let (x0, y0) = (
            margin + col * (cw + gutter),
            margin + title_h + row * (cell_h + gutter),
        );
        fill(&mut page, x0, y0, cw, cell_h, INK);
        let (pw, ph) = (cw - 2 * border, cell_h - 2 * border);
        blit(&mut page, x0 + border, y0 + border, &cover(panel, pw, ph));
        if let Some(text) = layout.captions.get(i).filter(|t| !t.is_empty()) {
            caption(&mut page, x0 + border, y0 + border, pw, text);
        }
        for b in layout.bubbles.iter().filter(|b| b.panel == i) {
            bubble(&mut page, (x0 + border, y0 + border, pw, ph), b);
        }
    }
    Ok(page)
}

/// `f` scaled to cover `w`x`h` and cropped at the centre.
fn cover(f: &Frame, w: u32, h: u32) -> Frame {
    let k = (w as f64 / f.width as f64).max(h as f64 / f.height as f64);
    let (sw, sh) = (
        ((f.width as f64 * k).ceil() as u32).max(w),
        ((f.height as f64 * k).ceil() as u32).max(h),
    );
    let img = image::RgbaImage::from_raw(f.width, f.height, f.rgba.clone()).expect("frame size");
    let scaled = image::imageops::resize(&img, sw, sh, image::imageops::FilterType::Triangle);
    let (cx, cy) = ((sw - w) / 2, (sh - h) / 2);
    let cropped = image::imageops::crop_imm(&scaled, cx, cy, w, h).to_image();
    Frame {
        width: w,
        height: h,
        rgba: cropped.into_raw(),
    }
}

fn fill(page: &mut Frame, x0: u32, y0: u32, w: u32, h: u32, rgb: [u8; 3]) {
    for y in y0..(y0 + h).min(page.height) {
        for x in x0..(x0 + w).min(page.width) {
            page.set_pixel(x, y, [rgb[0], rgb[1], rgb[2], 255]);
        }
    }
}

fn blit(page: &mut Frame, x0: u32, y0: u32, f: &Frame) {
    for y in 0..f.height {
        for x in 0..f.width {
            let p = f.pixel(x, y);
            page.set_pixel(x0 + x, y0 + y, [p[0], p[1], p[2], 255]);
        }
    }
}

/// A caption box in the panel's top left corner: the text wrapped at
/// spaces to the panel's width, at most four lines, outlined in ink.
fn caption(page: &mut Frame, x0: u32, y0: u32, panel_w: u32, text: &str) {
    let (pad, glyph) = (6, 8 * CAPTION_SCALE);
    let per_line = ((panel_w.saturating_sub(2 * pad + 4)) / glyph).max(1) as usize;
    let lines = wrap(text, per_line, 4);
    let longest = lines.iter().map(|l| l.chars().count()).max().unwrap_or(0) as u32;
    let (bw, bh) = (
        longest * glyph + 2 * pad,
        lines.len() as u32 * (glyph + 4) + 2 * pad,
    );
    fill(page, x0, y0, bw + 4, bh + 4, INK);
    fill(page, x0, y0, bw + 2, bh + 2, CAPTION);
    for (n, line) in lines.iter().enumerate() {
        let y = y0 + pad + n as u32 * (glyph + 4);
        draw_text_in(page, x0 + pad, y, CAPTION_SCALE, line, INK);
    }
}

/// A white speech bubble outlined in ink, above the point it points at
/// (below where there is no room above), inside the panel `(x, y, w, h)`.
fn bubble(page: &mut Frame, (x0, y0, pw, ph): (u32, u32, u32, u32), b: &Bubble) {
    let glyph = 8 * CAPTION_SCALE;
    let per_line = ((pw as f32 * 0.6) as u32 / glyph).clamp(1, 18) as usize;
    let lines = wrap(&b.text, per_line, 4);
    let longest = lines.iter().map(|l| l.chars().count()).max().unwrap_or(1) as f32;
    let (hw, hh) = (
        longest * glyph as f32 / 2.0,
        lines.len() as f32 * (glyph + 4) as f32 / 2.0,
    );
    // The ellipse round the text's box, and the outline's width.
    let (a, e, t) = (hw * 1.42 + 6.0, hh * 1.42 + 6.0, 3.0);
    let (pwf, phf) = (pw as f32, ph as f32);
    let (px, py) = (b.at.0 * pwf, b.at.1 * phf);
    let tail = (phf / 8.0).max(16.0);
    let cx = px.clamp(a + t + 1.0, (pwf - a - t - 1.0).max(a + t + 1.0));
    let above = py - e - tail;
    let cy = if above - e - t >= 1.0 {
        above
    } else {
        py + e + tail
    };
    let cy = cy.clamp(e + t + 1.0, (phf - e - t - 1.0).max(e + t + 1.0));
    let base = (a * 0.28).max(6.0);
    // The pixels of the panel within `(x0, y0, x1, y1)` that `inside` holds.
    let region = |page: &mut Frame,
                  (bx0, by0, bx1, by1): (f32, f32, f32, f32),
                  inside: &dyn Fn(f32, f32) -> bool,
                  rgb: [u8; 3]| {
        let span = |lo: f32, hi: f32, n: u32| {
            (lo.max(0.0) as u32).min(n)..(hi.max(0.0).ceil() as u32).min(n)
        };
        for y in span(by0, by1, ph) {
            for x in span(bx0, bx1, pw) {
                if inside(x as f32 + 0.5, y as f32 + 0.5) {
                    page.set_pixel(x0 + x, y0 + y, [rgb[0], rgb[1], rgb[2], 255]);
                }
            }
        }
    };
    let ellipse = |grow: f32| {
        move |x: f32, y: f32| {
            let (u, v) = ((x - cx) / (a + grow), (y - cy) / (e + grow));
            u * u + v * v <= 1.0
        }
    };
    // The tail: from the ellipse's middle to the point, its tip kept in ink.
    let triangle = |inset: f32| {
        let tip = (px, py + if py > cy { -inset * 2.0 } else { inset * 2.0 });
        let (l, r) = ((cx - base + inset, cy), (cx + base - inset, cy));
        move |x: f32, y: f32| {
            let side =
                |p: (f32, f32), q: (f32, f32)| (q.0 - p.0) * (y - p.1) - (q.1 - p.1) * (x - p.0);
            let (d1, d2, d3) = (side(l, r), side(r, tip), side(tip, l));
            (d1 >= 0.0 && d2 >= 0.0 && d3 >= 0.0) || (d1 <= 0.0 && d2 <= 0.0 && d3 <= 0.0)
        }
    };
    // Bounds of the ellipse and of the tail, with room for the outline.
    let oval = (cx - a - t, cy - e - t, cx + a + t, cy + e + t);
    let (ty0, ty1) = (cy.min(py) - 3.0 * t, cy.max(py) + 3.0 * t);
    let spike = (cx.min(px) - base - t, ty0, cx.max(px) + base + t, ty1);
    region(page, spike, &triangle(-t), INK);
    region(page, oval, &ellipse(t), INK);
    region(page, oval, &ellipse(0.0), [255, 255, 255]);
    region(page, spike, &triangle(t * 0.5), [255, 255, 255]);
    for (n, line) in lines.iter().enumerate() {
        let w = line.chars().count() as f32 * glyph as f32;
        let x = (cx - w / 2.0).max(0.0) as u32;
        let y = (cy - hh + n as f32 * (glyph + 4) as f32 + 2.0).max(0.0) as u32;
        draw_text_in(page, x0 + x, y0 + y, CAPTION_SCALE, line, INK);
    }
}

/// `text` in lines of at most `width` characters, broken at spaces where
/// it can be, at most `max_lines` (the last one cut).
pub fn wrap(text: &str, width: usize, max_lines: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let mut word: Vec<char> = word.chars().collect();
        loop {
            let used = line.chars().count();
            let room = if used == 0 {
                width
            } else {
                width.saturating_sub(used + 1)
            };
            if word.len() <= room {
                if used > 0 {
                    line.push(' ');
                }
                line.extend(word.iter());
                break;
            }
            if used == 0 {
                // A word longer than a line: cut it.
                line.extend(word.drain(..width));
            }
            lines.push(std::mem::take(&mut line));
            if lines.len() == max_lines {
                return lines;
            }
        }
    }
    if !line.is_empty() && lines.len() < max_lines {
        lines.push(line);
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::{compose, wrap, Layout};

    #[test]
    fn a_page_too_narrow_for_its_borders_is_refused() {
        let layout = |width| Layout {
            width,
            columns: 8,
            title: String::new(),
            captions: Vec::new(),
            bubbles: Vec::new(),
        };
        let panels = vec![crate::frame::Frame::new(4, 3); 8];
        assert!(compose(&panels, &layout(10))
            .unwrap_err()
            .contains("not 10"));
        // The narrowest page: eight cells of 29 pixels, borders of 3.
        assert_eq!(compose(&panels, &layout(300)).unwrap().width, 300);
    }

    #[test]
    fn captions_wrap_at_spaces_and_cut_long_words() {
        assert_eq!(
            wrap("meanwhile, at the lab", 10, 4),
            ["meanwhile,", "at the lab"]
        );
        assert_eq!(wrap("abcdefghijkl", 5, 4), ["abcde", "fghij", "kl"]);
        assert_eq!(wrap("a b c d e f", 1, 3), ["a", "b", "c"]);
        assert!(wrap("   ", 5, 4).is_empty());
    }
}
