//! CPU reference implementations of the thesis' filters, written from
//! thesis-notes independently of the GLSL: f32 arithmetic on the 8-bit values,
//! each pass rounded back to 8 bits (the rgba8 precision).

use npr_ar::frame::Frame;
use npr_ar::style::Step;

type Px = [f32; 4];

fn load(f: &Frame) -> Vec<Px> {
    f.rgba
        .chunks_exact(4)
        .map(|p| {
            [
                p[0] as f32 / 255.0,
                p[1] as f32 / 255.0,
                p[2] as f32 / 255.0,
                p[3] as f32 / 255.0,
            ]
        })
        .collect()
}

fn store(w: u32, h: u32, px: &[Px]) -> Frame {
    let mut f = Frame::new(w, h);
    for (o, p) in f.rgba.chunks_exact_mut(4).zip(px) {
        for k in 0..4 {
            o[k] = (p[k].clamp(0.0, 1.0) * 255.0).round() as u8;
        }
    }
    f
}

/// The 3x3 neighbourhood as seen on screen: [tl, t, tr, l, c, r, bl, b, br].
fn neighbourhood(px: &[Px], w: u32, h: u32, x: u32, y: u32) -> [Px; 9] {
    let at = |dx: i32, dy: i32| {
        let xx = (x as i32 + dx).clamp(0, w as i32 - 1) as usize;
        let yy = (y as i32 + dy).clamp(0, h as i32 - 1) as usize;
        px[yy * w as usize + xx]
    };
    [
        at(-1, -1),
        at(0, -1),
        at(1, -1),
        at(-1, 0),
        at(0, 0),
        at(1, 0),
        at(-1, 1),
        at(0, 1),
        at(1, 1),
    ]
}

/// Rounded-half-up average of 8-bit values, as `npr_average` in the GLSL.
fn average(sum: [f32; 3], n: f32) -> Px {
    let a = |s: f32| ((s * 255.0).round() / n + 0.5).floor() / 255.0;
    [a(sum[0]), a(sum[1]), a(sum[2]), 0.0]
}

pub fn mean(n: &[Px; 9]) -> Px {
    let mut s = [0.0f32; 3];
    for p in n {
        for k in 0..3 {
            s[k] += p[k];
        }
    }
    let mut o = average(s, 9.0);
    o[3] = n[4][3];
    o
}

pub fn snn(n: &[Px; 9]) -> Px {
    let [tl, t, tr, l, c, r, bl, b, br] = *n;
    let pick = |a: Px, b: Px| {
        // Half an 8-bit step decides ties, as in glsl/filters/snn.glsl.
        let closer = (0..3).all(|k| (c[k] - a[k]).abs() + 0.5 / 255.0 < (c[k] - b[k]).abs());
        if closer {
            a
        } else {
            b
        }
    };
    let picks = [pick(l, r), pick(t, b), pick(bl, tr), pick(br, tl)];
    let mut s = [0.0f32; 3];
    for p in picks {
        for k in 0..3 {
            s[k] += p[k];
        }
    }
    let mut o = average(s, 4.0);
    o[3] = c[3];
    o
}

pub fn sobel(n: &[Px; 9], x: u32, y: u32, threshold: f32, background: u32) -> Px {
    let [tl, t, tr, l, c, r, bl, b, br] = *n;
    let mut s = [0.0f32; 3];
    for k in 0..3 {
        let gx = 2.0 * (l[k] - r[k]) + tl[k] + bl[k] - tr[k] - br[k];
        let gy = 2.0 * (t[k] - b[k]) + tl[k] + tr[k] - bl[k] - br[k];
        s[k] = gx.abs() + gy.abs();
    }
    let g = 0.3 * s[0] + 0.59 * s[1] + 0.11 * s[2];
    if g >= threshold {
        return [0.0, 0.0, 0.0, c[3]];
    }
    match background {
        1 => [1.0, 1.0, 1.0, c[3]],
        2 => {
            let p = paper(x as i32, y as i32);
            [p[0], p[1], p[2], c[3]]
        }
        _ => c,
    }
}

pub fn thicken(n: &[Px; 9]) -> Px {
    let black = n
        .iter()
        .enumerate()
        .filter(|(i, p)| *i != 4 && p[0] + p[1] + p[2] == 0.0)
        .count();
    if black > 1 {
        [0.0, 0.0, 0.0, n[4][3]]
    } else {
        n[4]
    }
}

pub fn toon(c: Px, color1: [f32; 3], color2: [f32; 3]) -> Px {
    let i = (c[0] + c[1] + c[2]) / 3.0;
    let col = if i > 0.98 {
        [0.8; 3]
    } else if i > 0.5 {
        color1
    } else if i > 0.25 {
        color2
    } else {
        [0.0; 3]
    };
    [col[0], col[1], col[2], c[3]]
}

pub fn gooch(c: Px, surface: [f32; 3], warm: [f32; 3], cool: [f32; 3], dw: f32, dc: f32) -> Px {
    let i = (c[0] + c[1] + c[2]) / 3.0;
    let mut o = [0.0f32; 4];
    for k in 0..3 {
        let cl = (cool[k] + dc * surface[k]).min(1.0);
        let wm = (warm[k] + dw * surface[k]).min(1.0);
        o[k] = cl + (wm - cl) * i;
    }
    o[3] = c[3];
    o
}

/// The project's paper texture, mirrored from glsl/include/filter_api.glsl.
pub fn paper(x: i32, y: i32) -> [f32; 3] {
    fn hash(qx: u32, qy: u32) -> u32 {
        let mut h = qx
            .wrapping_mul(374_761_393)
            .wrapping_add(qy.wrapping_mul(668_265_263));
        h = (h ^ (h >> 13)).wrapping_mul(1_274_126_177);
        h ^ (h >> 16)
    }
    fn lattice(cx: i32, cy: i32, seed: u32) -> f32 {
        (hash(
            (cx as u32).wrapping_add(seed),
            (cy as u32).wrapping_add(seed.wrapping_mul(7)),
        ) >> 8) as f32
            / 16_777_215.0
    }
    fn noise(x: i32, y: i32, cell: i32, seed: u32) -> f32 {
        let (cx, cy) = (x / cell, y / cell);
        let fx = (x - cx * cell) as f32 / cell as f32;
        let fy = (y - cy * cell) as f32 / cell as f32;
        let a = lattice(cx, cy, seed);
        let b = lattice(cx + 1, cy, seed);
        let d = lattice(cx, cy + 1, seed);
        let e = lattice(cx + 1, cy + 1, seed);
        let top = a + (b - a) * fx;
        let bottom = d + (e - d) * fx;
        top + (bottom - top) * fy
    }
    let n = 0.5 * noise(x, y, 32, 1) + 0.3 * noise(x, y, 8, 2) + 0.2 * noise(x, y, 2, 3);
    let shade = 0.86 + 0.14 * n;
    [0.98 * shade, 0.95 * shade, 0.88 * shade]
}

fn p3(params: &[f32], i: usize) -> [f32; 3] {
    [params[i], params[i + 1], params[i + 2]]
}

/// One pass of `step`'s filter.
pub fn pass(frame: &Frame, step: &Step) -> Frame {
    let (w, h) = (frame.width, frame.height);
    let px = load(frame);
    let p = &step.params;
    let mut out = Vec::with_capacity(px.len());
    for y in 0..h {
        for x in 0..w {
            let n = neighbourhood(&px, w, h, x, y);
            out.push(match step.filter.name {
                "mean" => mean(&n),
                "snn" => snn(&n),
                "sobel" => sobel(&n, x, y, p[0], p[1] as u32),
                "thicken" => thicken(&n),
                "toon" => toon(n[4], p3(p, 0), p3(p, 3)),
                "gooch" => gooch(n[4], p3(p, 0), p3(p, 3), p3(p, 6), p[9], p[10]),
                other => panic!("no CPU reference for filter {other}"),
            });
        }
    }
    store(w, h, &out)
}

/// One pass in f32 without rounding between passes (rgba16f reference);
/// the 8-bit averaging is replaced by the plain mean.
fn pass_float(px: &[Px], w: u32, h: u32, step: &Step) -> Vec<Px> {
    let mut out = Vec::with_capacity(px.len());
    for y in 0..h {
        for x in 0..w {
            let n = neighbourhood(px, w, h, x, y);
            out.push(match step.filter.name {
                "mean" => {
                    let mut s = [0.0f32; 4];
                    for p in &n {
                        for k in 0..3 {
                            s[k] += p[k];
                        }
                    }
                    [s[0] / 9.0, s[1] / 9.0, s[2] / 9.0, n[4][3]]
                }
                other => panic!("no float reference for filter {other}"),
            });
        }
    }
    out
}

pub fn run_float(frame: &Frame, steps: &[Step]) -> Frame {
    let mut px = load(frame);
    for s in steps {
        for _ in 0..s.iterations {
            px = pass_float(&px, frame.width, frame.height, s);
        }
    }
    store(frame.width, frame.height, &px)
}

/// Every step with its iterations, in order.
pub fn run(frame: &Frame, steps: &[Step]) -> Frame {
    let mut f = frame.clone();
    for s in steps {
        for _ in 0..s.iterations {
            f = pass(&f, s);
        }
    }
    f
}
