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

/// Where markers and labels go on the pages (millimetres from a page's
/// top-left); what the SVG, PDF and board PNG writers draw.
pub struct Sheet {
    pub page_mm: (f64, f64),
    pub pages: usize,
    pub module_mm: f64,
    /// (marker index, page, x, y): top-left of the marker's module grid.
    pub items: Vec<(usize, usize, f64, f64)>,
    /// (page, x, baseline y, text).
    pub labels: Vec<(usize, f64, f64, String)>,
}

fn layout(markers: &[PrintMarker], size_mm: f64) -> Result<Sheet, TrackingError> {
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
    let mut sheet = Sheet {
        page_mm: A4,
        pages: markers.len().div_ceil(cols * rows).max(1),
        module_mm: module,
        items: Vec::new(),
        labels: Vec::new(),
    };
    for (i, m) in markers.iter().enumerate() {
        let (page, slot) = (i / (cols * rows), i % (cols * rows));
        let (c, r) = (slot % cols, slot / cols);
        let (x, y) = (
            MARGIN_MM + c as f64 * cell_w + module,
            MARGIN_MM + r as f64 * cell_h + module,
        );
        sheet.items.push((i, page, x, y));
        sheet.labels.push((
            page,
            x,
            y + (m.n as f64 + 1.0) * module + 4.0,
            format!("{} ({size_mm} mm)", m.label),
        ));
    }
    Ok(sheet)
}

/// One page with the board's tags at their pitch and its description
/// below: A4 (portrait or landscape) where it fits, else a page of the
/// board's own size (for a plotter or a print shop).
pub fn board_sheet(
    board: &super::board::Board,
    markers: &[PrintMarker],
) -> Result<Sheet, TrackingError> {
    let module = board.tag_size * 1e3 / markers[0].black_modules as f64;
    let (w, h) = board.extent();
    let (w, h) = (w * 1e3, h * 1e3);
    let need = (w + 2.0 * MARGIN_MM, h + 2.0 * MARGIN_MM + 10.0);
    let page = if need.0 <= A4.0 && need.1 <= A4.1 {
        A4
    } else if need.0 <= A4.1 && need.1 <= A4.0 {
        (A4.1, A4.0)
    } else {
        need
    };
    let (ox, oy) = ((page.0 - w) / 2.0, (page.1 - h - 10.0) / 2.0);
    let start = (markers[0].n - markers[0].black_modules) as f64 / 2.0;
    let pitch = board.pitch() * 1e3;
    let items = (0..markers.len())
        .map(|i| {
            let (c, r) = (i % board.columns, i / board.columns);
            (
                i,
                0,
                ox + c as f64 * pitch - start * module,
                oy + r as f64 * pitch - start * module,
            )
        })
        .collect();
    let label = format!(
        "npr-ar board: {} {}x{}, ids {}-{}, tag {} mm, spacing {} mm - print at 100%",
        board.family,
        board.columns,
        board.rows,
        board.first_id,
        board.ids().end - 1,
        board.tag_size * 1e3,
        board.spacing * 1e3
    );
    Ok(Sheet {
        page_mm: page,
        pages: 1,
        module_mm: module,
        items,
        labels: vec![(0, ox, oy + h + 8.0, label)],
    })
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
    Ok(svg_sheet(markers, &layout(markers, size_mm)?))
}

/// The sheet's pages one below the other in one SVG (millimetres).
pub fn svg_sheet(markers: &[PrintMarker], sheet: &Sheet) -> String {
    let (pw, ph) = sheet.page_mm;
    let module = sheet.module_mm;
    let height = ph * sheet.pages as f64;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{pw}mm\" height=\"{height}mm\" viewBox=\"0 0 {pw} {height}\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    for &(i, page, x_mm, y_mm) in &sheet.items {
        let oy = y_mm + page as f64 * ph;
        for (x, y, w, c) in runs(&markers[i]) {
            s += &format!(
                "<rect x=\"{:.4}\" y=\"{:.4}\" width=\"{:.4}\" height=\"{:.4}\" fill=\"#{:02x}{:02x}{:02x}\"/>\n",
                x_mm + x as f64 * module,
                oy + y as f64 * module,
                w as f64 * module,
                module,
                c[0],
                c[1],
                c[2]
            );
        }
    }
    for (page, x, y, text) in &sheet.labels {
        let text = text.replace('&', "&amp;").replace('<', "&lt;");
        s += &format!(
            "<text x=\"{x:.3}\" y=\"{:.3}\" font-family=\"Helvetica, Arial, sans-serif\" font-size=\"3.5\">{text}</text>\n",
            y + *page as f64 * ph
        );
    }
    s += "</svg>\n";
    s
}

pub fn pdf(markers: &[PrintMarker], size_mm: f64) -> Result<Vec<u8>, TrackingError> {
    Ok(pdf_sheet(markers, &layout(markers, size_mm)?))
}

/// The sheet as a PDF, one page per sheet page, at exact size.
pub fn pdf_sheet(markers: &[PrintMarker], sheet: &Sheet) -> Vec<u8> {
    let (page_w, page_h) = sheet.page_mm;
    let module = sheet.module_mm;
    let pages = sheet.pages;
    let pt = 72.0 / 25.4;
    let mut contents = vec![String::new(); pages];
    for &(i, page, x_mm, y_mm) in &sheet.items {
        let c = &mut contents[page];
        // PDF's origin is the bottom-left.
        for (x, y, w, col) in runs(&markers[i]) {
            let x0 = (x_mm + x as f64 * module) * pt;
            let y0 = (page_h - (y_mm + (y + 1) as f64 * module)) * pt;
            let [r, g, b] = col.map(|v| v as f64 / 255.0);
            c.push_str(&format!(
                "{r:.3} {g:.3} {b:.3} rg {x0:.3} {y0:.3} {:.3} {:.3} re f\n",
                w as f64 * module * pt,
                module * pt
            ));
        }
    }
    for (page, x, y, text) in &sheet.labels {
        let c = &mut contents[*page];
        c.push_str("0 0 0 rg\n");
        let label = text
            .replace('\\', "\\\\")
            .replace('(', "\\(")
            .replace(')', "\\)");
        c.push_str(&format!(
            "BT /F1 10 Tf {:.3} {:.3} Td ({label}) Tj ET\n",
            x * pt,
            (page_h - y) * pt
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
            page_w * pt,
            page_h * pt,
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
    out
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

/// The size in pixels of a sheet's PNG (its pages one below the other), to
/// check before [`png_sheet`] allocates.
pub fn png_sheet_size(sheet: &Sheet, dpi: f64) -> (u64, u64) {
    let px = |mm: f64| (mm / 25.4 * dpi).round() as u64;
    (
        px(sheet.page_mm.0),
        px(sheet.page_mm.1) * sheet.pages as u64,
    )
}

/// A sheet rasterised at `dpi` (modules snapped to whole pixels at their
/// exact positions), labels in an 8x8 bitmap font.
pub fn png_sheet(markers: &[PrintMarker], sheet: &Sheet, dpi: f64) -> (u32, u32, Vec<u8>) {
    let (w, h) = png_sheet_size(sheet, dpi);
    let (w, h) = (w as usize, h as usize);
    let px = |mm: f64| (mm / 25.4 * dpi).round() as i64;
    let page_px = px(sheet.page_mm.1);
    let mut rgba = vec![255u8; w * h * 4];
    let mut fill = |x0: i64, y0: i64, x1: i64, y1: i64, c: [u8; 3]| {
        for y in y0.max(0)..y1.min(h as i64) {
            for x in x0.max(0)..x1.min(w as i64) {
                let o = (y as usize * w + x as usize) * 4;
                rgba[o..o + 3].copy_from_slice(&c);
            }
        }
    };
    let module = sheet.module_mm;
    for &(i, page, x_mm, y_mm) in &sheet.items {
        let oy = page as i64 * page_px;
        for (x, y, run, c) in runs(&markers[i]) {
            let (a, b) = (x_mm + x as f64 * module, y_mm + y as f64 * module);
            fill(
                px(a),
                oy + px(b),
                px(a + run as f64 * module),
                oy + px(b + module),
                c,
            );
        }
    }
    for (page, x, y, text) in &sheet.labels {
        // 2.4 mm glyph cells: the square bitmap font runs wider than
        // Helvetica, so the label fits the page as in the PDF.
        let s = ((2.4 / 25.4 * dpi) / 8.0).round().max(1.0) as i64;
        let (x0, base) = (px(*x), *page as i64 * page_px + px(*y));
        for (k, ch) in text.chars().enumerate() {
            let g = font8x8::legacy::BASIC_LEGACY
                .get(ch as usize)
                .copied()
                .unwrap_or([0; 8]);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        let gx = x0 + (k as i64 * 8 + col) * s;
                        let gy = base - (8 - row as i64) * s;
                        fill(gx, gy, gx + s, gy + s, [0, 0, 0]);
                    }
                }
            }
        }
    }
    (w as u32, h as u32, rgba)
}
