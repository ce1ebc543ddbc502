//! Printable marker sheets at exact physical size: PDF (A4 pages), SVG
//! (millimetres) or PNG (at a stated DPI). The size is the side of the
//! black square (what the tracker's `--marker-size` means); each marker
//! keeps a white quiet zone and has its family and id printed below.
#![forbid(unsafe_code)]

use super::TrackingError;

/// One marker to print: its cells (RGB), `n` x `n`, and a label.
pub struct PrintMarker {
    pub cells: Vec<[u8; 3]>,
    pub n: usize,
    /// Modules of the black square's side (where `size_mm` is measured).
    pub black_modules: usize,
    pub label: String,
}

const A4: (f64, f64) = (210.0, 297.0);
const MARGIN_MM: f64 = 12.0;

struct Placed {
    page: usize,
    x_mm: f64,
    y_mm: f64, // top-left of the marker's module grid, from the page's top-left
}

fn layout(markers: &[PrintMarker], size_mm: f64) -> Result<(Vec<Placed>, f64), TrackingError> {
    let module = size_mm / markers[0].black_modules as f64;
    let cell_w = module * (markers[0].n as f64 + 2.0); // one quiet module each side
    let cell_h = cell_w + 8.0; // room for the label
    let cols = ((A4.0 - 2.0 * MARGIN_MM) / cell_w).floor() as usize;
    let rows = ((A4.1 - 2.0 * MARGIN_MM) / cell_h).floor() as usize;
    if cols == 0 || rows == 0 {
        return Err(TrackingError::Invalid(format!(
            "a {size_mm} mm marker does not fit on an A4 page"
        )));
    }
    let placed = (0..markers.len())
        .map(|i| {
            let (page, slot) = (i / (cols * rows), i % (cols * rows));
            let (c, r) = (slot % cols, slot / cols);
            Placed {
                page,
                x_mm: MARGIN_MM + c as f64 * cell_w + module,
                y_mm: MARGIN_MM + r as f64 * cell_h + module,
            }
        })
        .collect();
    Ok((placed, module))
}

impl PrintMarker {
    /// An AprilTag from its modules (true = white).
    pub fn from_modules(
        modules: &[bool],
        n: usize,
        black_modules: usize,
        label: String,
    ) -> PrintMarker {
        let cells = modules
            .iter()
            .map(|w| if *w { [255; 3] } else { [0; 3] })
            .collect();
        PrintMarker {
            cells,
            n,
            black_modules,
            label,
        }
    }
}

const WHITE: [u8; 3] = [255; 3];

/// Non-white rectangles of one marker, merged along rows: (x, y, w, colour)
/// in cells.
fn runs(m: &PrintMarker) -> Vec<(usize, usize, usize, [u8; 3])> {
    let mut out = Vec::new();
    for y in 0..m.n {
        let mut x = 0;
        while x < m.n {
            let c = m.cells[y * m.n + x];
            let start = x;
            while x < m.n && m.cells[y * m.n + x] == c {
                x += 1;
            }
            if c != WHITE {
                out.push((start, y, x - start, c));
            }
        }
    }
    out
}

pub fn svg(markers: &[PrintMarker], size_mm: f64) -> Result<String, TrackingError> {
    let (placed, module) = layout(markers, size_mm)?;
    let pages = placed.last().map_or(1, |p| p.page + 1);
    let height = A4.1 * pages as f64;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}mm\" height=\"{height}mm\" viewBox=\"0 0 {} {height}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
        A4.0, A4.0
    );
    for (m, p) in markers.iter().zip(&placed) {
        let oy = p.y_mm + p.page as f64 * A4.1;
        for (x, y, w, c) in runs(m) {
            s += &format!(
                "<rect x=\"{:.4}\" y=\"{:.4}\" width=\"{:.4}\" height=\"{:.4}\" fill=\"#{:02x}{:02x}{:02x}\"/>\n",
                p.x_mm + x as f64 * module,
                oy + y as f64 * module,
                w as f64 * module,
                module,
                c[0],
                c[1],
                c[2]
            );
        }
        s += &format!(
            "<text x=\"{:.3}\" y=\"{:.3}\" font-family=\"Helvetica, Arial, sans-serif\" font-size=\"3.5\">{} ({size_mm} mm)</text>\n",
            p.x_mm,
            oy + (m.n as f64 + 1.0) * module + 4.0,
            m.label
        );
    }
    s += "</svg>\n";
    Ok(s)
}

pub fn pdf(markers: &[PrintMarker], size_mm: f64) -> Result<Vec<u8>, TrackingError> {
    let (placed, module) = layout(markers, size_mm)?;
    let pages = placed.last().map_or(1, |p| p.page + 1);
    let pt = 72.0 / 25.4;
    let mut contents = vec![String::new(); pages];
    for (m, p) in markers.iter().zip(&placed) {
        let c = &mut contents[p.page];
        // PDF's origin is the bottom-left.
        for (x, y, w, col) in runs(m) {
            let x0 = (p.x_mm + x as f64 * module) * pt;
            let y0 = (A4.1 - (p.y_mm + (y + 1) as f64 * module)) * pt;
            let [r, g, b] = col.map(|v| v as f64 / 255.0);
            c.push_str(&format!(
                "{r:.3} {g:.3} {b:.3} rg {x0:.3} {y0:.3} {:.3} {:.3} re f\n",
                w as f64 * module * pt,
                module * pt
            ));
        }
        c.push_str("0 0 0 rg\n");
        let ty = (A4.1 - (p.y_mm + (m.n as f64 + 1.0) * module + 4.0)) * pt;
        let label = format!("{} ({size_mm} mm)", m.label)
            .replace('\\', "\\\\")
            .replace('(', "\\(")
            .replace(')', "\\)");
        c.push_str(&format!(
            "BT /F1 10 Tf {:.3} {ty:.3} Td ({label}) Tj ET\n",
            p.x_mm * pt
        ));
    }
    // Objects: 1 catalog, 2 pages, 3 font, then (page, content) pairs.
    let mut objects: Vec<String> = Vec::new();
    objects.push("<< /Type /Catalog /Pages 2 0 R >>".into());
    let kids: Vec<String> = (0..pages).map(|i| format!("{} 0 R", 4 + 2 * i)).collect();
    objects.push(format!(
        "<< /Type /Pages /Kids [{}] /Count {pages} >>",
        kids.join(" ")
    ));
    objects.push("<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica >>".into());
    for (i, c) in contents.iter().enumerate() {
        objects.push(format!(
            "<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {:.3} {:.3}] /Resources << /Font << /F1 3 0 R >> >> /Contents {} 0 R >>",
            A4.0 * pt,
            A4.1 * pt,
            5 + 2 * i
        ));
        objects.push(format!("<< /Length {} >>\nstream\n{c}endstream", c.len()));
    }
    let mut out = b"%PDF-1.4\n".to_vec();
    let mut offsets = Vec::new();
    for (i, o) in objects.iter().enumerate() {
        offsets.push(out.len());
        out.extend_from_slice(format!("{} 0 obj\n{o}\nendobj\n", i + 1).as_bytes());
    }
    let xref = out.len();
    out.extend_from_slice(
        format!("xref\n0 {}\n0000000000 65535 f \n", objects.len() + 1).as_bytes(),
    );
    for o in offsets {
        out.extend_from_slice(format!("{o:010} 00000 n \n").as_bytes());
    }
    out.extend_from_slice(
        format!(
            "trailer\n<< /Size {} /Root 1 0 R >>\nstartxref\n{xref}\n%%EOF\n",
            objects.len() + 1
        )
        .as_bytes(),
    );
    Ok(out)
}

/// Pixels per module, the marker cell's side and the label strip's height.
fn png_layout(markers: &[PrintMarker], size_mm: f64, dpi: f64) -> (usize, usize, usize) {
    let px_per_module = (size_mm / markers[0].black_modules as f64 / 25.4 * dpi)
        .round()
        .clamp(1.0, 1e6) as usize;
    let cell = (markers[0].n + 2) * px_per_module;
    // A strip below each marker for its id in seven-segment digits.
    let strip = (2 * px_per_module).max(16);
    (px_per_module, cell, strip)
}

/// The PNG sheet's size in pixels, to check before [`png_pixels`] allocates.
pub fn png_size(markers: &[PrintMarker], size_mm: f64, dpi: f64) -> (u64, u64) {
    let (_, cell, strip) = png_layout(markers, size_mm, dpi);
    ((cell * markers.len()) as u64, (cell + strip) as u64)
}

/// A PNG sheet (one row of markers) at `dpi`; returns RGBA pixels and size.
pub fn png_pixels(markers: &[PrintMarker], size_mm: f64, dpi: f64) -> (u32, u32, Vec<u8>) {
    let (px_per_module, cell, strip) = png_layout(markers, size_mm, dpi);
    let n = markers[0].n;
    let (w, h) = (cell * markers.len(), cell + strip);
    let mut rgba = vec![255u8; w * h * 4];
    for (i, m) in markers.iter().enumerate() {
        for y in 0..n {
            for x in 0..n {
                let c = m.cells[y * n + x];
                for dy in 0..px_per_module {
                    for dx in 0..px_per_module {
                        let px = i * cell + (x + 1) * px_per_module + dx;
                        let py = (y + 1) * px_per_module + dy;
                        let o = (py * w + px) * 4;
                        rgba[o..o + 3].copy_from_slice(&c);
                    }
                }
            }
        }
        let id: String = m
            .label
            .rsplit(' ')
            .next()
            .unwrap_or("")
            .chars()
            .filter(|c| c.is_ascii_digit())
            .collect();
        draw_digits(
            &mut rgba,
            w,
            i * cell + px_per_module,
            cell,
            strip * 3 / 4,
            &id,
        );
    }
    (w as u32, h as u32, rgba)
}

/// Seven-segment digits, `height` pixels tall, top-left at (x, y).
fn draw_digits(rgba: &mut [u8], w: usize, x: usize, y: usize, height: usize, digits: &str) {
    // Segments a b c d e f g as bits 0..6.
    const MASKS: [u8; 10] = [0x3f, 0x06, 0x5b, 0x4f, 0x66, 0x6d, 0x7d, 0x07, 0x7f, 0x6f];
    let (dw, t) = (height / 2, (height / 8).max(1));
    let mut rect = |x0: usize, y0: usize, rw: usize, rh: usize| {
        for yy in y0..y0 + rh {
            for xx in x0..x0 + rw {
                let o = (yy * w + xx) * 4;
                if o + 3 < rgba.len() && xx < w {
                    rgba[o..o + 3].fill(0);
                }
            }
        }
    };
    for (k, ch) in digits.chars().enumerate() {
        let Some(d) = ch.to_digit(10) else { continue };
        let m = MASKS[d as usize];
        let ox = x + k * (dw + 2 * t);
        let half = height / 2;
        let segs = [
            (ox, y, dw, t),
            (ox + dw - t, y, t, half),
            (ox + dw - t, y + half, t, half),
            (ox, y + height - t, dw, t),
            (ox, y + half, t, half),
            (ox, y, t, half),
            (ox, y + half - t / 2, dw, t),
        ];
        for (bit, &(sx, sy, sw, sh)) in segs.iter().enumerate() {
            if m & (1 << bit) != 0 {
                rect(sx, sy, sw, sh);
            }
        }
    }
}
