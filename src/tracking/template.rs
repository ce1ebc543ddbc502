//! ARToolKit template markers: a black square whose inner half carries a
//! picture, matched by normalised correlation against a trained `.patt`
//! (the format of ARToolKit and AR.js: 4 orientations x 3 colour matrices
//! B, G, R of 16x16 values 0..255; file block k is the pattern turned k
//! quarter turns counter-clockwise, as ARToolKit's arPattSave and AR.js's
//! trainer write it; checked against ARToolKit 5 itself by
//! scripts/compare-artoolkit-patt.py). In memory, orientation k is the
//! pattern turned k quarter turns clockwise: file block k is orientation
//! (4 - k) % 4.
//!
//! Squares are found here, not by the AprilTag decoder: adaptive threshold,
//! dark connected components, a quadrilateral from each component's convex
//! hull, and sub-pixel corners from lines fitted to the intensity edges.
#![forbid(unsafe_code)]

use super::{Detection, TrackingError};
use crate::frame::Frame;

pub const PATT_SIZE: usize = 16;
const N: usize = PATT_SIZE * PATT_SIZE * 3;

/// A trained pattern in its 4 orientations, each 16x16 RGB (row-major).
#[derive(Clone, Debug, PartialEq)]
pub struct Pattern {
    pub name: String,
    pub orientations: [Vec<f32>; 4],
}

fn rotate_cw(p: &[f32]) -> Vec<f32> {
    let s = PATT_SIZE;
    let mut out = vec![0.0; N];
    for y in 0..s {
        for x in 0..s {
            // (x, y) of the rotated image comes from (y, s-1-x) of the source.
            for c in 0..3 {
                out[(y * s + x) * 3 + c] = p[((s - 1 - x) * s + y) * 3 + c];
            }
        }
    }
    out
}

impl Pattern {
    /// From one 16x16 RGB sample (orientation 0).
    pub fn from_sample(name: &str, rgb: Vec<f32>) -> Pattern {
        let r1 = rotate_cw(&rgb);
        let r2 = rotate_cw(&r1);
        let r3 = rotate_cw(&r2);
        Pattern {
            name: name.into(),
            orientations: [rgb, r1, r2, r3],
        }
    }

    pub fn parse(text: &str, name: &str) -> Result<Pattern, TrackingError> {
        let bad = |m: String| TrackingError::Invalid(format!("{name}: {m}"));
        let mut values = Vec::with_capacity(4 * N);
        for (line_no, line) in text.lines().enumerate() {
            for tok in line.split_whitespace() {
                let v: i64 = tok.parse().map_err(|_| {
                    bad(format!(
                        "line {}: '{}' is not an integer",
                        line_no + 1,
                        crate::limits::excerpt(tok)
                    ))
                })?;
                if !(0..=255).contains(&v) {
                    return Err(bad(format!("line {}: {v} is outside 0..255", line_no + 1)));
                }
                values.push(v as f32);
            }
        }
        if values.len() != 4 * N {
            return Err(bad(format!(
                "has {} values; a .patt holds 4 orientations x 3 colours x 16 x 16 = {}",
                values.len(),
                4 * N
            )));
        }
        let mut orientations: [Vec<f32>; 4] = Default::default();
        for (k, o) in orientations.iter_mut().enumerate() {
            let b = (4 - k) % 4;
            let block = &values[b * N..(b + 1) * N];
            *o = vec![0.0; N];
            // File order: B, G, R matrices; ours: interleaved R, G, B.
            for c in 0..3 {
                for i in 0..PATT_SIZE * PATT_SIZE {
                    o[i * 3 + (2 - c)] = block[c * PATT_SIZE * PATT_SIZE + i];
                }
            }
        }
        Ok(Pattern {
            name: name.into(),
            orientations,
        })
    }

    pub fn load(path: &std::path::Path) -> Result<Pattern, TrackingError> {
        let name = path.display().to_string();
        let text = crate::limits::read_text_capped(path, "a .patt pattern")
            .map_err(|e| TrackingError::Invalid(format!("cannot read {name}: {e}")))?;
        let stem = path
            .file_stem()
            .map_or("patt".into(), |s| s.to_string_lossy().into_owned());
        let mut p = Pattern::parse(&text, &name)?;
        p.name = stem;
        Ok(p)
    }

    pub fn to_patt(&self) -> String {
        let mut s = String::new();
        for b in 0..4 {
            let o = &self.orientations[(4 - b) % 4];
            for c in [2, 1, 0] {
                for y in 0..PATT_SIZE {
                    let row: Vec<String> = (0..PATT_SIZE)
                        .map(|x| format!("{:3}", o[(y * PATT_SIZE + x) * 3 + c].round() as i32))
                        .collect();
                    s += &row.join(" ");
                    s.push('\n');
                }
            }
            s.push('\n');
        }
        s
    }
}

/// How the camera sees a pattern whose cells span about a pixel: the
/// marker (pattern, its black border, a white margin) blurred by a Gaussian
/// of `sigma` cells, then the pattern's 16x16 cells cut out again. The
/// border bleeds into the outer cells, which is what made small markers
/// anti-correlate with the sharp pattern.
fn seen_pattern(p: &[f32], sigma: f32) -> Vec<f32> {
    // 8 cells of white, 8 of black border, the 16 pattern cells, 8, 8.
    const G: usize = 48;
    let mut grid = vec![255.0f32; G * G * 3];
    for y in 8..40 {
        for x in 8..40 {
            for c in 0..3 {
                grid[(y * G + x) * 3 + c] = if (16..32).contains(&x) && (16..32).contains(&y) {
                    p[((y - 16) * PATT_SIZE + x - 16) * 3 + c]
                } else {
                    0.0
                };
            }
        }
    }
    let r = (3.0 * sigma).ceil() as i32;
    let kernel: Vec<f32> = (-r..=r)
        .map(|d| (-(d * d) as f32 / (2.0 * sigma * sigma)).exp())
        .collect();
    let total: f32 = kernel.iter().sum();
    for (dx, dy) in [(1, 0), (0, 1)] {
        let src = grid.clone();
        for y in 0..G as i32 {
            for x in 0..G as i32 {
                for c in 0..3 {
                    let mut v = 0.0;
                    for (k, w) in kernel.iter().enumerate() {
                        let d = k as i32 - r;
                        let (xx, yy) = (
                            (x + d * dx).clamp(0, G as i32 - 1),
                            (y + d * dy).clamp(0, G as i32 - 1),
                        );
                        v += w * src[(yy as usize * G + xx as usize) * 3 + c];
                    }
                    grid[(y as usize * G + x as usize) * 3 + c] = v / total;
                }
            }
        }
    }
    let mut out = vec![0.0; N];
    for y in 0..PATT_SIZE {
        for x in 0..PATT_SIZE {
            for c in 0..3 {
                out[(y * PATT_SIZE + x) * 3 + c] = grid[((y + 16) * G + x + 16) * 3 + c];
            }
        }
    }
    out
}

/// Normalised correlation of two samples (mean removed), and the gain of
/// `a` over `b` (how much of b's contrast a has: cov / var b).
fn correlation(a: &[f32], b: &[f32]) -> (f32, f32) {
    let (ma, mb) = (
        a.iter().sum::<f32>() / N as f32,
        b.iter().sum::<f32>() / N as f32,
    );
    let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        let (x, y) = (x - ma, y - mb);
        ab += x * y;
        aa += x * x;
        bb += y * y;
    }
    if aa <= 1e-6 || bb <= 1e-6 {
        return (0.0, 0.0);
    }
    (ab / (aa * bb).sqrt(), ab / bb)
}

/// A square found in the frame: corners clockwise from an arbitrary one.
#[derive(Clone, Debug)]
pub struct Square {
    pub corners: [[f64; 2]; 4],
}

impl Square {
    /// Mean side, pixels.
    pub fn side(&self) -> f64 {
        let c = &self.corners;
        (0..4)
            .map(|i| (c[i][0] - c[(i + 1) % 4][0]).hypot(c[i][1] - c[(i + 1) % 4][1]))
            .sum::<f64>()
            / 4.0
    }
}

struct GrayF {
    w: usize,
    h: usize,
    v: Vec<f32>,
}

impl GrayF {
    fn at(&self, x: f64, y: f64) -> f32 {
        let x = x.clamp(0.0, self.w as f64 - 1.001);
        let y = y.clamp(0.0, self.h as f64 - 1.001);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let i = y0 * self.w + x0;
        let a = self.v[i] + (self.v[i + 1] - self.v[i]) * fx;
        let b = self.v[i + self.w] + (self.v[i + self.w + 1] - self.v[i + self.w]) * fx;
        a + (b - a) * fy
    }
}

fn luma(f: &Frame) -> GrayF {
    let v = f
        .rgba
        .chunks_exact(4)
        .map(|p| 0.299 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32)
        .collect();
    GrayF {
        w: f.width as usize,
        h: f.height as usize,
        v,
    }
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        parent[i as usize] = parent[parent[i as usize] as usize];
        i = parent[i as usize];
    }
    i
}

fn convex_hull(mut pts: Vec<(i32, i32)>) -> Vec<(i32, i32)> {
    pts.sort();
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: (i32, i32), a: (i32, i32), b: (i32, i32)| -> i64 {
        (a.0 - o.0) as i64 * (b.1 - o.1) as i64 - (a.1 - o.1) as i64 * (b.0 - o.0) as i64
    };
    let mut hull: Vec<(i32, i32)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(i32, i32)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Finds dark square outlines (the black border of template markers).
pub fn find_squares(frame: &Frame) -> Vec<Square> {
    find_squares_in(&luma(frame))
}

fn find_squares_in(g: &GrayF) -> Vec<Square> {
    let (w, h) = (g.w, g.h);
    if w < 16 || h < 16 {
        return Vec::new();
    }
    // Adaptive threshold against the local mean (integral image).
    let mut integral = vec![0f64; (w + 1) * (h + 1)];
    for y in 0..h {
        let mut row = 0.0;
        for x in 0..w {
            row += g.v[y * w + x] as f64;
            integral[(y + 1) * (w + 1) + x + 1] = integral[y * (w + 1) + x + 1] + row;
        }
    }
    let r = (w.max(h) / 24).max(4);
    let mut dark = vec![false; w * h];
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r + 1).min(h));
        for x in 0..w {
            let (x0, x1) = (x.saturating_sub(r), (x + r + 1).min(w));
            let s = integral[y1 * (w + 1) + x1]
                - integral[y0 * (w + 1) + x1]
                - integral[y1 * (w + 1) + x0]
                + integral[y0 * (w + 1) + x0];
            let mean = s / ((y1 - y0) * (x1 - x0)) as f64;
            dark[y * w + x] = (g.v[y * w + x] as f64) < mean * 0.8 - 4.0;
        }
    }
    squares_in(g, &dark)
}

/// Quadrilaterals from the connected components of a binarized frame.
fn squares_in(g: &GrayF, dark: &[bool]) -> Vec<Square> {
    let (w, h) = (g.w, g.h);
    // Connected components (4-connectivity) of dark pixels.
    let mut parent: Vec<u32> = (0..(w * h) as u32).collect();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if !dark[i] {
                continue;
            }
            for j in [(x > 0).then(|| i - 1), (y > 0).then(|| i - w)]
                .into_iter()
                .flatten()
            {
                if dark[j] {
                    let (a, b) = (find(&mut parent, i as u32), find(&mut parent, j as u32));
                    if a != b {
                        parent[a.max(b) as usize] = a.min(b);
                    }
                }
            }
        }
    }
    let mut comps: std::collections::HashMap<u32, Vec<(i32, i32)>> = Default::default();
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if !dark[i] {
                continue;
            }
            // Boundary pixels only: enough for the hull, far fewer points.
            let edge = x == 0
                || y == 0
                || x == w - 1
                || y == h - 1
                || !dark[i - 1]
                || !dark[i + 1]
                || !dark[i - w]
                || !dark[i + w];
            if edge {
                let root = find(&mut parent, i as u32);
                comps.entry(root).or_default().push((x as i32, y as i32));
            }
        }
    }
    let mut squares = Vec::new();
    for pts in comps.into_values() {
        if pts.len() < 40 {
            continue;
        }
        let (minx, maxx) = (
            pts.iter().map(|p| p.0).min().unwrap(),
            pts.iter().map(|p| p.0).max().unwrap(),
        );
        let (miny, maxy) = (
            pts.iter().map(|p| p.1).min().unwrap(),
            pts.iter().map(|p| p.1).max().unwrap(),
        );
        if maxx - minx < 14
            || maxy - miny < 14
            || minx <= 1
            || miny <= 1
            || maxx >= w as i32 - 2
            || maxy >= h as i32 - 2
        {
            continue;
        }
        let hull = convex_hull(pts);
        if hull.len() < 4 {
            continue;
        }
        let Some(quad) = quad_from_hull(&hull) else {
            continue;
        };
        if let Some(corners) = refine_quad(g, &quad) {
            squares.push(Square { corners });
        }
    }
    squares
}

fn quad_from_hull(hull: &[(i32, i32)]) -> Option<[[f64; 2]; 4]> {
    let p: Vec<[f64; 2]> = hull.iter().map(|&(x, y)| [x as f64, y as f64]).collect();
    let d2 = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    // The largest quadrilateral on the hull's vertices: for each diagonal
    // (i, k), the farthest vertex on either side. (The farthest pair of
    // points is not always a diagonal: a steeply tilted marker's long side
    // may outreach both diagonals.) Long hulls are thinned to 96 vertices,
    // enough for the corners.
    let step = p.len().div_ceil(96);
    let q: Vec<[f64; 2]> = p.iter().step_by(step).copied().collect();
    let n = q.len();
    let cross = |a: [f64; 2], b: [f64; 2], c: [f64; 2]| {
        (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    };
    let mut best = (0.0, [0usize; 4]);
    for i in 0..n {
        for k in i + 2..n {
            let (mut j, mut jd) = (i + 1, 0.0);
            for (t, v) in q.iter().enumerate().take(k).skip(i + 1) {
                let d = cross(q[i], q[k], *v).abs();
                if d > jd {
                    (j, jd) = (t, d);
                }
            }
            let (mut l, mut ld) = (usize::MAX, 0.0);
            for t in (k + 1..n).chain(0..i) {
                let d = cross(q[i], q[k], q[t]).abs();
                if d > ld {
                    (l, ld) = (t, d);
                }
            }
            if l != usize::MAX && jd + ld > best.0 {
                best = (jd + ld, [i, j, k, l]);
            }
        }
    }
    if best.0 <= 0.0 {
        return None;
    }
    let [i0, i1, i2, i3] = best.1;
    let p = q;
    let quad = [p[i0], p[i1], p[i2], p[i3]];
    // Area of the quad against the hull: a square's hull is the quad.
    let area = |poly: &[[f64; 2]]| {
        (0..poly.len())
            .map(|i| {
                poly[i][0] * poly[(i + 1) % poly.len()][1]
                    - poly[(i + 1) % poly.len()][0] * poly[i][1]
            })
            .sum::<f64>()
            .abs()
            / 2.0
    };
    let (aq, ah) = (area(&quad), area(&p));
    // Blur rounds the corners: the quad then misses a sliver at each, more
    // of a small square (a 21 px marker under a 5 px blur keeps 0.86).
    if ah < 150.0 || aq < (0.9 - 2.0 / ah.sqrt()) * ah {
        return None;
    }
    // Sides of comparable length (not a sliver).
    let sides: Vec<f64> = (0..4)
        .map(|i| d2(quad[i], quad[(i + 1) % 4]).sqrt())
        .collect();
    let (smin, smax) = (
        sides.iter().cloned().fold(f64::MAX, f64::min),
        sides.iter().cloned().fold(0.0, f64::max),
    );
    if smin < 0.15 * smax {
        return None;
    }
    // Clockwise in image coordinates (y down) from quad[0].
    let signed = (0..4)
        .map(|i| quad[i][0] * quad[(i + 1) % 4][1] - quad[(i + 1) % 4][0] * quad[i][1])
        .sum::<f64>();
    Some(if signed > 0.0 {
        quad
    } else {
        [quad[0], quad[3], quad[2], quad[1]]
    })
}

/// Sub-pixel corners: fit a line to the strongest edge along each side,
/// intersect neighbours. Hull points lie on dark pixel centres, half a
/// pixel inside the true edge, so each side is searched across a few pixels.
fn refine_quad(g: &GrayF, q: &[[f64; 2]; 4]) -> Option<[[f64; 2]; 4]> {
    let mut lines = Vec::new();
    let (cx, cy) = ((q[0][0] + q[2][0]) / 2.0, (q[0][1] + q[2][1]) / 2.0);
    for i in 0..4 {
        let (a, b) = (q[i], q[(i + 1) % 4]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = (dx * dx + dy * dy).sqrt();
        let (mut nx, mut ny) = (-dy / len, dx / len);
        // Outward normal.
        let mid = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
        if (mid[0] - cx) * nx + (mid[1] - cy) * ny < 0.0 {
            nx = -nx;
            ny = -ny;
        }
        let mut pts = Vec::new();
        let samples = (len / 2.0).clamp(6.0, 40.0) as usize;
        for k in 0..samples {
            let t = 0.12 + 0.76 * k as f64 / (samples - 1) as f64;
            let p = [a[0] + dx * t, a[1] + dy * t];
            // Edge = steepest rise from dark (inside) to bright (outside).
            let (mut best, mut best_s) = (0.0f32, None);
            let mut s = -2.5;
            while s <= 3.0 {
                let lo = g.at(p[0] + (s - 0.5) * nx, p[1] + (s - 0.5) * ny);
                let hi = g.at(p[0] + (s + 0.5) * nx, p[1] + (s + 0.5) * ny);
                if hi - lo > best {
                    best = hi - lo;
                    best_s = Some(s);
                }
                s += 0.25;
            }
            if let (Some(s), true) = (best_s, best > 12.0) {
                pts.push([p[0] + s * nx, p[1] + s * ny]);
            }
        }
        if pts.len() < 4 {
            return None;
        }
        // Total least squares line through the points.
        let n = pts.len() as f64;
        let (mx, my) = (
            pts.iter().map(|p| p[0]).sum::<f64>() / n,
            pts.iter().map(|p| p[1]).sum::<f64>() / n,
        );
        let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
        for p in &pts {
            sxx += (p[0] - mx).powi(2);
            sxy += (p[0] - mx) * (p[1] - my);
            syy += (p[1] - my).powi(2);
        }
        let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
        lines.push(([mx, my], [angle.cos(), angle.sin()]));
    }
    // A blurred acute corner is rounded off far inside the true one (5 px
    // on a 140 px marker at 57 degrees tilt), so the hull's vertex may
    // sit a few pixels more from it on a large square.
    let diagonal = (q[0][0] - q[2][0])
        .hypot(q[0][1] - q[2][1])
        .max((q[1][0] - q[3][0]).hypot(q[1][1] - q[3][1]));
    let tolerance = 4.0 + 0.035 * diagonal;
    let mut out = [[0.0; 2]; 4];
    for i in 0..4 {
        // Corner i is where side i-1 meets side i.
        let (p1, d1) = lines[(i + 3) % 4];
        let (p2, d2) = lines[i];
        let den = d1[0] * d2[1] - d1[1] * d2[0];
        if den.abs() < 1e-6 {
            return None;
        }
        let t = ((p2[0] - p1[0]) * d2[1] - (p2[1] - p1[1]) * d2[0]) / den;
        out[i] = [p1[0] + t * d1[0], p1[1] + t * d1[1]];
        if (out[i][0] - q[i][0]).abs() > tolerance || (out[i][1] - q[i][1]).abs() > tolerance {
            return None;
        }
    }
    Some(out)
}

/// The inner half of a square (ARToolKit: 25% border each side) sampled as
/// 16x16 RGB, row 0 along `corners[0]` -> `corners[1]`.
pub fn sample_pattern(frame: &Frame, corners: &[[f64; 2]; 4]) -> Vec<f32> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    // Bilinear, so a cell smaller than a few pixels is averaged over its
    // area rather than over a few picked pixels.
    let px = |x: f64, y: f64| -> [f32; 3] {
        let x = x.clamp(0.0, w as f64 - 1.001);
        let y = y.clamp(0.0, h as f64 - 1.001);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let at = |xx: usize, yy: usize, c: usize| frame.rgba[(yy * w + xx) * 4 + c] as f32;
        std::array::from_fn(|c| {
            let a = at(x0, y0, c) + (at(x0 + 1, y0, c) - at(x0, y0, c)) * fx;
            let b = at(x0, y0 + 1, c) + (at(x0 + 1, y0 + 1, c) - at(x0, y0 + 1, c)) * fx;
            a + (b - a) * fy
        })
    };
    let hmat = super_square(corners);
    let mut out = vec![0.0; N];
    const SUB: usize = 4;
    for y in 0..PATT_SIZE {
        for x in 0..PATT_SIZE {
            let mut acc = [0.0f32; 3];
            for sy in 0..SUB {
                for sx in 0..SUB {
                    let u =
                        0.25 + 0.5 * (x as f64 + (sx as f64 + 0.5) / SUB as f64) / PATT_SIZE as f64;
                    let v =
                        0.25 + 0.5 * (y as f64 + (sy as f64 + 0.5) / SUB as f64) / PATT_SIZE as f64;
                    let (ix, iy) = hmat(u, v);
                    let c = px(ix, iy);
                    for k in 0..3 {
                        acc[k] += c[k];
                    }
                }
            }
            for c in 0..3 {
                out[(y * PATT_SIZE + x) * 3 + c] = acc[c] / (SUB * SUB) as f32;
            }
        }
    }
    out
}

/// How much lighter the margin just outside a square is than its black
/// border, in luma levels: the ink contrast the pattern inside must show.
fn ring_contrast(g: &GrayF, corners: &[[f64; 2]; 4]) -> f32 {
    let map = super_square(corners);
    // Mean luma along a square ring at unit-square offset `d` (0 = the
    // square's edge, negative outside).
    let ring = |d: f64| {
        let mut acc = 0.0;
        const STEPS: usize = 12;
        for side in 0..4 {
            for i in 0..STEPS {
                let t = 0.1 + 0.8 * i as f64 / (STEPS - 1) as f64;
                let (u, v) = match side {
                    0 => (t, d),
                    1 => (1.0 - d, t),
                    2 => (t, 1.0 - d),
                    _ => (d, t),
                };
                let (x, y) = map(u, v);
                acc += g.at(x, y);
            }
        }
        acc / (4 * STEPS) as f32
    };
    ring(-0.1) - ring(0.125)
}

/// Maps the unit square to the quad (the projective map of its corners).
fn super_square(q: &[[f64; 2]; 4]) -> impl Fn(f64, f64) -> (f64, f64) {
    let h = super::synth::square_to_quad(q);
    move |u, v| {
        let z = h[2][0] * u + h[2][1] * v + h[2][2];
        (
            (h[0][0] * u + h[0][1] * v + h[0][2]) / z,
            (h[1][0] * u + h[1][1] * v + h[1][2]) / z,
        )
    }
}

/// The correlation a match needs: ARToolKit's own cut-off. Measured by
/// `bench --templates --frames 600` (1200 marker-free frames with
/// distractors): no marker-free square with contrast passed 0.26; true
/// markers under 75 px, blurred or steeply tilted, read 0.5-0.8.
pub const DEFAULT_THRESHOLD: f32 = 0.5;

/// How much more a match against the seen (blurred) patterns needs (a bar
/// of 0.62): they match marker-free squares better too, at most 0.562 on
/// the same 1200 frames, 0.06 under the bar.
pub const BLURRED_MARGIN: f32 = 0.12;

/// The least contrast a match's picture must have, as a fraction of the
/// border-to-margin contrast: on 600 marker-free frames a solid 15 px
/// checker square matched at 0.64 with 0.084 of it; true markers, sharp
/// or blurred, showed 0.18 and more.
pub const MIN_GAIN: f32 = 0.12;

/// The most: a pattern printed inside the border cannot show more contrast
/// than the border against the paper around it. True markers showed up to
/// 1.18 of it; marker-free squares that matched a mostly white pattern's
/// blurred picture (a white blob in a black frame on grey) 2.9 and more.
pub const MAX_GAIN: f32 = 1.8;

/// Blur levels of the seen patterns, sigma in cells. Blurrier ones (2.4
/// and 3.4 cells were tried) are blobs: on 600 marker-free frames they
/// matched squares of 14-23 px at up to 0.76 and found no more markers.
const SEEN_SIGMAS: [f32; 4] = [0.6, 0.85, 1.2, 1.7];

/// The camera blur a square is compared under, sigma in pixels: the
/// webcam and print range (sharp to a 5-pixel box blur) plus the
/// sampling's own.
const SEEN_PX: (f32, f32) = (0.35, 1.9);

/// A sample's best match: correlation, pattern, quarter turns clockwise,
/// and the gain (the sample's contrast over the pattern's, 1 = ink as
/// dark as the pattern's black on white as light as its white).
#[derive(Clone, Copy, Debug, Default)]
pub struct Match {
    pub correlation: f32,
    pub pattern: usize,
    pub turn: usize,
    pub gain: f32,
}

impl Match {
    fn keep(&mut self, sample: &[f32], pattern: &[f32], index: usize, turn: usize) {
        let (c, gain) = correlation(sample, pattern);
        if c > self.correlation {
            *self = Match {
                correlation: c,
                pattern: index,
                turn,
                gain,
            };
        }
    }
}

/// A square and how its picture matched.
#[derive(Clone, Debug)]
pub struct Candidate {
    pub square: Square,
    /// Best against the sharp patterns.
    pub sharp: Match,
    /// Best against the patterns as seen at the square's size (only
    /// where `sharp` is below the threshold; else the default, 0).
    pub seen: Match,
    /// Margin-to-border contrast, luma levels (ring_contrast).
    pub contrast: f32,
}

impl Candidate {
    /// Whether a match's picture has the contrast of ink on the paper
    /// around the square (MIN_GAIN..MAX_GAIN of the border's contrast).
    pub fn contrast_fits(&self, m: &Match) -> bool {
        let g = m.gain * 255.0;
        g >= MIN_GAIN * self.contrast && g <= MAX_GAIN * self.contrast
    }
}

/// Template-marker detector over a set of trained patterns.
pub struct TemplateDetector {
    pub patterns: Vec<Pattern>,
    /// Minimum correlation for a match (DEFAULT_THRESHOLD).
    pub threshold: f32,
    /// Each pattern's orientations as seen at each of SEEN_SIGMAS.
    seen: Vec<[[Vec<f32>; 4]; SEEN_SIGMAS.len()]>,
}

impl TemplateDetector {
    pub fn new(patterns: Vec<Pattern>) -> TemplateDetector {
        let seen = patterns
            .iter()
            .map(|p| {
                std::array::from_fn(|l| {
                    std::array::from_fn(|k| seen_pattern(&p.orientations[k], SEEN_SIGMAS[l]))
                })
            })
            .collect();
        TemplateDetector {
            patterns,
            threshold: DEFAULT_THRESHOLD,
            seen,
        }
    }

    /// The best match for a sample against the sharp patterns.
    pub fn best_match(&self, sample: &[f32]) -> Match {
        let mut best = Match::default();
        for (pi, p) in self.patterns.iter().enumerate() {
            for (turn, o) in p.orientations.iter().enumerate() {
                best.keep(sample, o, pi, turn);
            }
        }
        best
    }

    /// As best_match, against the patterns as a camera sees a square of
    /// `side` pixels: blurred by SEEN_PX pixels, in cells of side/32
    /// pixels. Under about 80 pixels that is a cell or more.
    pub fn best_match_blurred(&self, sample: &[f32], side: f64) -> Match {
        let cell = side as f32 / 32.0;
        let mut best = Match::default();
        for (pi, p) in self.seen.iter().enumerate() {
            for (l, levels) in p.iter().enumerate() {
                let px = SEEN_SIGMAS[l] * cell;
                if px < SEEN_PX.0 || px > SEEN_PX.1 {
                    continue;
                }
                for (turn, o) in levels.iter().enumerate() {
                    best.keep(sample, o, pi, turn);
                }
            }
        }
        best
    }

    /// Every square of a frame with its best matches, sharp and seen.
    pub fn candidates(&self, frame: &Frame) -> Vec<Candidate> {
        let g = luma(frame);
        find_squares_in(&g)
            .into_iter()
            .map(|square| {
                let sample = sample_pattern(frame, &square.corners);
                let sharp = self.best_match(&sample);
                // The seen patterns decide only where the sharp ones fail.
                let seen = if sharp.correlation < self.threshold {
                    self.best_match_blurred(&sample, square.side())
                } else {
                    Match::default()
                };
                Candidate {
                    sharp,
                    seen,
                    contrast: ring_contrast(&g, &square.corners),
                    square,
                }
            })
            .collect()
    }

    /// The match a candidate is accepted as, if any.
    pub fn accept(&self, c: &Candidate) -> Option<Match> {
        // Small cells are blurred by the camera and the sampling, the
        // border bleeding in: the seen patterns compare like with like,
        // at a higher bar.
        let best = if c.sharp.correlation >= self.threshold {
            c.sharp
        } else if c.seen.correlation >= self.threshold + BLURRED_MARGIN {
            c.seen
        } else {
            return None;
        };
        // Correlation ignores contrast: a solid black square's noise can
        // correlate, and so can a brighter picture of another shape. The
        // picture's contrast must be that of ink on the paper around it.
        c.contrast_fits(&best).then_some(best)
    }

    pub fn detect(&self, frame: &Frame) -> Vec<Detection> {
        let mut out = Vec::new();
        for c in self.candidates(frame) {
            let Some(best) = self.accept(&c) else {
                continue;
            };
            // Sampled = canonical turned k quarter turns clockwise, so the
            // canonical top-left is at sampled corner k.
            let corners = std::array::from_fn(|i| c.square.corners[(i + best.turn) % 4]);
            out.push(Detection {
                id: best.pattern as u32,
                family: format!("patt:{}", self.patterns[best.pattern].name),
                corners,
                margin: best.correlation,
            });
        }
        // One detection per pattern: the best.
        out.sort_by(|a, b| b.margin.total_cmp(&a.margin));
        let mut seen = std::collections::HashSet::new();
        out.retain(|d| seen.insert(d.id));
        out
    }
}

/// Trains a pattern from an image showing the marker (the largest square).
/// The image may end at the black border (a marker file without a white
/// margin): it is framed in white first, so the border still reads as a
/// square and not as the background.
pub fn train(frame: &Frame, name: &str) -> Result<Pattern, TrackingError> {
    let pad = (frame.width.max(frame.height) / 8).max(4);
    let mut framed = Frame::new(frame.width + 2 * pad, frame.height + 2 * pad);
    framed.rgba.fill(255);
    for y in 0..frame.height {
        let src = &frame.rgba[(y * frame.width * 4) as usize..((y + 1) * frame.width * 4) as usize];
        let at = (((y + pad) * framed.width + pad) * 4) as usize;
        framed.rgba[at..at + src.len()].copy_from_slice(src);
    }
    let frame = &framed;
    let squares = find_squares(frame);
    let area = |s: &Square| {
        let c = &s.corners;
        ((c[2][0] - c[0][0]) * (c[3][1] - c[1][1]) - (c[3][0] - c[1][0]) * (c[2][1] - c[0][1]))
            .abs()
    };
    let sq = squares.iter().max_by(|a, b| area(a).total_cmp(&area(b))).ok_or_else(|| {
        TrackingError::Invalid(format!("{name}: no black square found (the marker needs a dark border of 25% of its side; for the inner picture alone use --inner)"))
    })?;
    // Start from the corner nearest the image's top-left, so an upright
    // marker picture trains as orientation 0.
    let k = (0..4)
        .min_by(|&a, &b| {
            (sq.corners[a][0] + sq.corners[a][1]).total_cmp(&(sq.corners[b][0] + sq.corners[b][1]))
        })
        .unwrap();
    let corners = std::array::from_fn(|i| sq.corners[(i + k) % 4]);
    Ok(Pattern::from_sample(name, sample_pattern(frame, &corners)))
}

/// Trains a pattern from the marker's inner picture alone (as AR.js's
/// trainer takes it): the whole image, area-averaged to 16x16.
pub fn train_inner(frame: &Frame, name: &str) -> Result<Pattern, TrackingError> {
    let (w, h) = (frame.width as usize, frame.height as usize);
    if w < PATT_SIZE || h < PATT_SIZE {
        return Err(TrackingError::Invalid(format!(
            "{name}: {w}x{h} is smaller than the pattern's {PATT_SIZE}x{PATT_SIZE} cells"
        )));
    }
    let mut rgb = vec![0.0f32; N];
    for cy in 0..PATT_SIZE {
        let (y0, y1) = (cy * h / PATT_SIZE, (cy + 1) * h / PATT_SIZE);
        for cx in 0..PATT_SIZE {
            let (x0, x1) = (cx * w / PATT_SIZE, (cx + 1) * w / PATT_SIZE);
            let mut acc = [0.0f64; 3];
            for y in y0..y1 {
                for x in x0..x1 {
                    for (c, a) in acc.iter_mut().enumerate() {
                        *a += frame.rgba[(y * w + x) * 4 + c] as f64;
                    }
                }
            }
            let n = ((y1 - y0) * (x1 - x0)) as f64;
            for c in 0..3 {
                rgb[(cy * PATT_SIZE + cx) * 3 + c] = (acc[c] / n) as f32;
            }
        }
    }
    Ok(Pattern::from_sample(name, rgb))
}

/// A hiro-style pattern made here: black letters "NP" and a bar on white,
/// asymmetric under every quarter turn.
pub fn letters_pattern() -> Pattern {
    const ROWS: [&str; PATT_SIZE] = [
        "................",
        "................",
        "..#...#..####...",
        "..##..#..#...#..",
        "..#.#.#..#...#..",
        "..#..##..####...",
        "..#...#..#......",
        "..#...#..#......",
        "................",
        "................",
        "..###########...",
        "..###########...",
        "................",
        "...........##...",
        "...........##...",
        "................",
    ];
    let mut rgb = Vec::with_capacity(PATT_SIZE * PATT_SIZE * 3);
    for row in ROWS {
        for c in row.bytes() {
            let v = if c == b'#' { 0.0 } else { 255.0 };
            rgb.extend([v, v, v]);
        }
    }
    Pattern::from_sample("letters", rgb)
}

/// An ARToolKit-style marker image: black border (25% each side) around the
/// pattern, on a white quiet zone; `side` pixels for the black square.
pub fn marker_image(p: &Pattern, side: u32, quiet: u32) -> Frame {
    let total = side + 2 * quiet;
    let mut f = Frame::new(total, total);
    f.rgba.fill(255);
    for y in 0..side {
        for x in 0..side {
            let (u, v) = (x as f64 / side as f64, y as f64 / side as f64);
            let px = if (0.25..0.75).contains(&u) && (0.25..0.75).contains(&v) {
                let (ix, iy) = (
                    ((u - 0.25) * 2.0 * PATT_SIZE as f64) as usize,
                    ((v - 0.25) * 2.0 * PATT_SIZE as f64) as usize,
                );
                let o = &p.orientations[0][(iy * PATT_SIZE + ix) * 3..];
                [o[0] as u8, o[1] as u8, o[2] as u8, 255]
            } else {
                [0, 0, 0, 255]
            };
            f.set_pixel(x + quiet, y + quiet, px);
        }
    }
    f
}

/// The marker as print cells: a 4-cell white margin, an 8-cell black
/// border and the 16x16 pattern (orientation 0), 40 x 40 cells.
pub fn print_cells(p: &Pattern) -> (Vec<[u8; 3]>, usize, usize) {
    let n = 40;
    let mut cells = vec![[255u8; 3]; n * n];
    for y in 4..36 {
        for x in 4..36 {
            cells[y * n + x] = [0, 0, 0];
        }
    }
    for y in 0..PATT_SIZE {
        for x in 0..PATT_SIZE {
            let o = &p.orientations[0][(y * PATT_SIZE + x) * 3..];
            cells[(y + 12) * n + x + 12] =
                [o[0].round() as u8, o[1].round() as u8, o[2].round() as u8];
        }
    }
    (cells, n, 32)
}
