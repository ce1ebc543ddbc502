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
    if g >= threshold - 0.5 / 25500.0 {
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
fn hash(qx: u32, qy: u32) -> u32 {
    let mut h = qx
        .wrapping_mul(374_761_393)
        .wrapping_add(qy.wrapping_mul(668_265_263));
    h = (h ^ (h >> 13)).wrapping_mul(1_274_126_177);
    h ^ (h >> 16)
}

pub fn paper(x: i32, y: i32) -> [f32; 3] {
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

/// sRGB <-> CIELab (D65), as glsl/include/color.glsl, in f32.
pub mod color {
    // The polynomials and Newton root of color.glsl (scripts/fit-color.py).
    pub fn srgb_to_linear(c: f32) -> f32 {
        if c <= 0.04045 {
            c * (1.0 / 12.92)
        } else {
            ((((((1.350_947_9e-1 * c - 5.200_314_5e-1) * c + 8.602_699e-1) * c - 8.680_654e-1)
                * c
                + 8.739_000_6e-1)
                * c
                + 4.824_475_3e-1)
                * c
                + 3.556_036e-2)
                * c
                + 8.475_552e-4
        }
    }
    pub fn linear_to_srgb(c: f32) -> f32 {
        if c <= 0.0031308 {
            12.92 * c
        } else {
            let t = c.sqrt().sqrt();
            let p = (((((6.149_13e-2 * t - 2.900_824_5e-1) * t + 6.054_687e-1) * t
                - 7.952_278e-1)
                * t
                + 1.289_313_3)
                * t
                + 1.334_377_1e-1)
                * t
                - 4.399_763e-3;
            1.055 * p - 0.055
        }
    }
    pub fn cbrt(t: f32) -> f32 {
        let mut r = f32::from_bits(0x54a2_fa8c - t.to_bits() / 3);
        for _ in 0..3 {
            r = r * (4.0 - t * r * r * r) * (1.0 / 3.0);
        }
        t * r * r
    }
    fn f(t: f32) -> f32 {
        if t > 0.008856452 {
            cbrt(t)
        } else {
            t * 7.787037 + 4.0 / 29.0
        }
    }
    fn finv(t: f32) -> f32 {
        if t > 6.0 / 29.0 {
            t * t * t
        } else {
            (t - 4.0 / 29.0) * (1.0 / 7.787037)
        }
    }
    pub fn lightness(c: [f32; 3]) -> f32 {
        let y = 0.2126729 * srgb_to_linear(c[0])
            + 0.7151522 * srgb_to_linear(c[1])
            + 0.0721750 * srgb_to_linear(c[2]);
        116.0 * f(y) - 16.0
    }
    pub fn rgb_to_lab(c: [f32; 3]) -> [f32; 3] {
        let l = c.map(srgb_to_linear);
        let x = (0.4124564 * l[0] + 0.3575761 * l[1] + 0.1804375 * l[2]) * (1.0 / 0.95047);
        let y = 0.2126729 * l[0] + 0.7151522 * l[1] + 0.0721750 * l[2];
        let z = (0.0193339 * l[0] + 0.119192 * l[1] + 0.9503041 * l[2]) * (1.0 / 1.08883);
        let (fx, fy, fz) = (f(x), f(y), f(z));
        [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
    }
    pub fn lab_to_rgb(lab: [f32; 3]) -> [f32; 3] {
        let fy = (lab[0] + 16.0) * (1.0 / 116.0);
        let x = 0.95047 * finv(fy + lab[1] * (1.0 / 500.0));
        let y = finv(fy);
        let z = 1.08883 * finv(fy - lab[2] * (1.0 / 200.0));
        let l = [
            3.2404542 * x - 1.5371385 * y - 0.4985314 * z,
            -0.969266 * x + 1.8760108 * y + 0.0415560 * z,
            0.0556434 * x - 0.2040259 * y + 1.0572252 * z,
        ];
        l.map(|v| linear_to_srgb(v.clamp(0.0, 1.0)))
    }
}

fn at(px: &[Px], w: u32, h: u32, x: i32, y: i32) -> Px {
    let xx = x.clamp(0, w as i32 - 1) as usize;
    let yy = y.clamp(0, h as i32 - 1) as usize;
    px[yy * w as usize + xx]
}

fn encode16(v: f32) -> [f32; 2] {
    let q = (v.clamp(0.0, 1.0) * 65535.0 + 0.5).floor();
    let hi = (q * (1.0 / 256.0)).floor();
    [hi / 255.0, (q - hi * 256.0) / 255.0]
}

fn decode16(e: [f32; 2]) -> f32 {
    let b = e.map(|v| (v * 255.0 + 0.5).floor());
    (b[0] * 256.0 + b[1]) * (1.0 / 65535.0)
}

/// Lab kept in an 8-bit intermediate, as npr_lab_encode/decode.
fn lab_encode(lab: [f32; 3]) -> Px {
    let l = encode16(lab[0] * 0.01);
    let ab = |v: f32| (v + 128.5).floor().clamp(0.0, 255.0) / 255.0;
    [l[0], l[1], ab(lab[1]), ab(lab[2])]
}

fn lab_decode(e: Px) -> [f32; 3] {
    [
        decode16([e[0], e[1]]) * 100.0,
        (e[2] * 255.0 + 0.5).floor() - 128.0,
        (e[3] * 255.0 + 0.5).floor() - 128.0,
    ]
}

/// One bilateral pass over encoded Lab along x (`horizontal`) or y, as
/// bilateral.glsl: encoded Lab out, or (`to_rgb`) RGB with `orig`'s alpha.
#[allow(clippy::too_many_arguments)]
fn bilateral(
    px: &[Px],
    orig: &[Px],
    w: u32,
    h: u32,
    sd: f32,
    sr: f32,
    horizontal: bool,
    to_rgb: bool,
) -> Vec<Px> {
    let r = ((2.0 * sd).ceil() as i32).min(12);
    let (kd, kr) = (-0.5 / (sd * sd), -0.5 / (sr * sr));
    let mut out = Vec::with_capacity(px.len());
    let dist = |d: [f32; 3]| d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    for y in 0..h as i32 {
        for x in 0..w as i32 {
            let tap = |i: i32| {
                lab_decode(if horizontal {
                    at(px, w, h, x + i, y)
                } else {
                    at(px, w, h, x, y + i)
                })
            };
            let lc = tap(0);
            let (mut sum, mut wsum) = (lc, 1.0f32);
            let (mut g, mut step, grow) = (1.0f32, kd.exp(), (2.0 * kd).exp());
            for i in 1..=r {
                g *= step;
                step *= grow;
                let (a, b) = (tap(-i), tap(i));
                let wa = g * (kr * dist([a[0] - lc[0], a[1] - lc[1], a[2] - lc[2]])).exp();
                let wb = g * (kr * dist([b[0] - lc[0], b[1] - lc[1], b[2] - lc[2]])).exp();
                for k in 0..3 {
                    sum[k] += wa * a[k] + wb * b[k];
                }
                wsum += wa + wb;
            }
            let lab = sum.map(|v| v / wsum);
            out.push(if !to_rgb {
                lab_encode(lab)
            } else {
                let rgb = color::lab_to_rgb(lab);
                [rgb[0], rgb[1], rgb[2], at(orig, w, h, x, y)[3]]
            });
        }
    }
    out
}

fn dog_radius(sigma: f32, k: f32) -> i32 {
    ((3.0 * k * sigma).ceil() as i32).min(16)
}

/// A DoG blur pass at sigma and k sigma along x (over the lightness,
/// 16 bits in r, g) or y (over the two x blurs), as xdog.glsl.
fn dog_blur(px: &[Px], w: u32, h: u32, sigma: f32, k: f32, horizontal: bool) -> Vec<[f32; 2]> {
    let r = dog_radius(sigma, k);
    let kk = [-0.5 / (sigma * sigma), -0.5 / (k * k * sigma * sigma)];
    let mut out = Vec::with_capacity(px.len());
    for y in 0..h as i32 {
        for x in 0..w as i32 {
            let pair = |i: i32| {
                if horizontal {
                    let e = at(px, w, h, x + i, y);
                    let l = decode16([e[0], e[1]]);
                    [l, l]
                } else {
                    let e = at(px, w, h, x, y + i);
                    [decode16([e[0], e[1]]), decode16([e[2], e[3]])]
                }
            };
            let mut sum = pair(0);
            let mut wsum = [1.0f32; 2];
            let mut g = [1.0f32; 2];
            let mut step = kk.map(f32::exp);
            let grow = kk.map(|v| (2.0 * v).exp());
            for i in 1..=r {
                let (a, b) = (pair(-i), pair(i));
                for j in 0..2 {
                    g[j] *= step[j];
                    step[j] *= grow[j];
                    sum[j] += g[j] * (a[j] + b[j]);
                    wsum[j] += 2.0 * g[j];
                }
            }
            out.push([sum[0] / wsum[0], sum[1] / wsum[1]]);
        }
    }
    out
}

/// The DoG filters' response S from the two blurs.
fn dog_response([g1, g2]: [f32; 2], tau: f32, extended: bool) -> f32 {
    if extended {
        (1.0 + tau) * g1 - tau * g2
    } else {
        g1 - tau * g2
    }
}

/// The DoG filters' ink for response `s` over pixel `c` at (x, y).
fn dog_ink_px(s: f32, c: Px, x: i32, y: i32, p: &[f32]) -> Px {
    let (eps, phi, background) = (p[3], p[4], p[5] as u32);
    let ink = if s >= eps {
        1.0
    } else {
        1.0 + (phi * (s - eps)).tanh()
    };
    let bg = match background {
        0 => [c[0], c[1], c[2]],
        1 => [1.0; 3],
        _ => paper(x, y),
    };
    [bg[0] * ink, bg[1] * ink, bg[2] * ink, c[3]]
}

/// The DoG filters' ink from the two blurs, over `orig`.
fn dog_ink(blur: &[[f32; 2]], orig: &[Px], w: u32, h: u32, p: &[f32], extended: bool) -> Vec<Px> {
    let mut out = Vec::with_capacity(blur.len());
    for y in 0..h as i32 {
        for x in 0..w as i32 {
            let s = dog_response(blur[(y * w as i32 + x) as usize], p[2], extended);
            out.push(dog_ink_px(s, at(orig, w, h, x, y), x, y, p));
        }
    }
    out
}

fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// The flow-guided DoG of xdog.glsl (`flow = "tensor"`): the tensor's
/// edge direction and the lightness, both Gaussians across the edges,
/// line integral convolution along them, then the ink.
mod flow_dog {
    use super::{at, color, decode16, dog_ink_px, dog_radius, dog_response, encode16, tensor, Px};

    /// The bilinear zw value of packed pixels at x (pixel centres on
    /// integers) and the nearest pixel's phi.
    fn sample(px: &[Px], w: u32, h: u32, x: [f32; 2]) -> (f32, f32) {
        let f0 = [x[0].floor(), x[1].floor()];
        let (i, j) = (f0[0] as i32, f0[1] as i32);
        let f = [x[0] - f0[0], x[1] - f0[1]];
        let a = at(px, w, h, i, j);
        let b = at(px, w, h, i + 1, j);
        let c = at(px, w, h, i, j + 1);
        let d = at(px, w, h, i + 1, j + 1);
        let near = match (f[0] < 0.5, f[1] < 0.5) {
            (true, true) => a,
            (false, true) => b,
            (true, false) => c,
            (false, false) => d,
        };
        let z = |p: Px| decode16([p[2], p[3]]);
        let top = z(a) + (z(b) - z(a)) * f[0];
        let bottom = z(c) + (z(d) - z(c)) * f[0];
        (
            top + (bottom - top) * f[1],
            tensor::phi_decode([near[0], near[1]]),
        )
    }

    fn tangent(e: Px) -> [f32; 2] {
        let (s, c) = tensor::phi_decode([e[0], e[1]]).sin_cos();
        [c, s]
    }

    pub fn run(px: &[Px], w: u32, h: u32, p: &[f32], extended: bool) -> Vec<Px> {
        let (sigma, k, tau, sigma_t, sigma_m) = (p[0], p[1], p[2], p[7], p[8]);
        let sy = tensor::smoothed(px, w, h, sigma_t);
        let flow: Vec<Px> = sy
            .iter()
            .zip(px)
            .map(|(g, c)| {
                let e = tensor::phi_encode(tensor::flow(*g)[0]);
                let l = encode16(color::lightness([c[0], c[1], c[2]]) * 0.01);
                [e[0], e[1], l[0], l[1]]
            })
            .collect();
        let r = dog_radius(sigma, k);
        let kk = [-0.5 / (sigma * sigma), -0.5 / (k * k * sigma * sigma)];
        let mut across = Vec::with_capacity(px.len());
        for y in 0..h as i32 {
            for x in 0..w as i32 {
                let here = at(&flow, w, h, x, y);
                let t = tangent(here);
                let n = [-t[1], t[0]];
                let l0 = decode16([here[2], here[3]]);
                let (mut sum, mut wsum) = ([l0; 2], [1.0f32; 2]);
                let (fx, fy) = (x as f32, y as f32);
                for i in 1..=r {
                    let fi = i as f32;
                    let l = sample(&flow, w, h, [fx - n[0] * fi, fy - n[1] * fi]).0
                        + sample(&flow, w, h, [fx + n[0] * fi, fy + n[1] * fi]).0;
                    for j in 0..2 {
                        let wt = (kk[j] * (i * i) as f32).exp();
                        sum[j] += wt * l;
                        wsum[j] += 2.0 * wt;
                    }
                }
                let s = dog_response([sum[0] / wsum[0], sum[1] / wsum[1]], tau, extended);
                let e = encode16((s + 4.0) * 0.125);
                across.push([here[0], here[1], e[0], e[1]]);
            }
        }
        let steps = ((2.0 * sigma_m).ceil() as i32).min(12);
        let km = -0.5 / (sigma_m * sigma_m);
        let last = [(w - 1) as f32, (h - 1) as f32];
        let mut out = Vec::with_capacity(px.len());
        for y in 0..h as i32 {
            for x in 0..w as i32 {
                let here = at(&across, w, h, x, y);
                let t = tangent(here);
                let mut sum = decode16([here[2], here[3]]);
                let mut wsum = 1.0;
                for side in 0..2 {
                    let mut v = if side == 0 { t } else { [-t[0], -t[1]] };
                    let mut pos = [x as f32, y as f32];
                    for i in 1..=steps {
                        pos = [pos[0] + v[0], pos[1] + v[1]];
                        if pos[0] < 0.0 || pos[1] < 0.0 || pos[0] > last[0] || pos[1] > last[1] {
                            break;
                        }
                        let wt = (km * (i * i) as f32).exp();
                        let (sv, phi) = sample(&across, w, h, pos);
                        sum += wt * sv;
                        wsum += wt;
                        let (sn, cs) = phi.sin_cos();
                        v = if cs * v[0] + sn * v[1] < 0.0 {
                            [-cs, -sn]
                        } else {
                            [cs, sn]
                        };
                    }
                }
                let s = (sum / wsum) * 8.0 - 4.0;
                out.push(dog_ink_px(s, at(px, w, h, x, y), x, y, p));
            }
        }
        out
    }
}

/// Soft luminance quantization, as quantize.glsl.
pub fn quantize(c: Px, bins: f32, phi: f32) -> Px {
    let mut lab = color::rgb_to_lab([c[0], c[1], c[2]]);
    let dq = 100.0 / bins;
    let nearest = (lab[0] / dq + 0.5).floor() * dq;
    lab[0] = nearest + 0.5 * dq * (phi * (lab[0] - nearest)).tanh();
    let rgb = color::lab_to_rgb(lab);
    [rgb[0], rgb[1], rgb[2], c[3]]
}

/// Halftone screens, written from the registry's description: each cell of
/// a screen turned by `deg` carries a dot of the ink read around its centre.
mod halftone {
    use super::Px;

    /// The cell's colour (five taps) and p's distance to its centre.
    fn cell_colour(
        px: &[Px],
        w: u32,
        h: u32,
        x: i32,
        y: i32,
        cell: f32,
        deg: f32,
    ) -> ([f32; 3], f32) {
        let (s, c) = deg.to_radians().sin_cos();
        let (fx, fy) = (x as f32 + 0.5, y as f32 + 0.5);
        let u = [c * fx + s * fy, -s * fx + c * fy];
        let centre = u.map(|v| ((v / cell).floor() + 0.5) * cell);
        let dist = (u[0] - centre[0]).hypot(u[1] - centre[1]);
        let mut sum = [0.0f32; 3];
        for o in [[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]] {
            let cc = [
                centre[0] + o[0] * 0.25 * cell,
                centre[1] + o[1] * 0.25 * cell,
            ];
            let q = [c * cc[0] - s * cc[1], s * cc[0] + c * cc[1]];
            let p = super::at(px, w, h, q[0].floor() as i32, q[1].floor() as i32);
            for k in 0..3 {
                sum[k] += p[k];
            }
        }
        (sum.map(|v| v * 0.2), dist)
    }

    fn dot_ink(ink: f32, dist: f32, cell: f32) -> f32 {
        let r = cell * (ink.clamp(0.0, 1.0) / std::f32::consts::PI).sqrt();
        (r - dist + 0.5).clamp(0.0, 1.0)
    }

    fn bayer8(x: i32, y: i32) -> f32 {
        // Recursive definition M(2n) = [4M, 4M+2; 4M+3, 4M+1]: the quadrant
        // at the coarsest level is the least significant digit.
        let mut v = 0;
        for level in 0..3 {
            v = v * 4 + [[0, 2], [3, 1]][((y >> level) & 1) as usize][((x >> level) & 1) as usize];
        }
        (v as f32 + 0.5) / 64.0
    }

    pub fn pixel(px: &[Px], w: u32, h: u32, x: i32, y: i32, p: &[f32]) -> Px {
        let (cell, mode, angle) = (p[0], p[1] as u32, p[2]);
        let c = super::at(px, w, h, x, y);
        match mode {
            3 => {
                let n = (cell as i32).max(1);
                let t = bayer8(x / n, y / n);
                [0, 1, 2]
                    .map(|k| if c[k] >= t { 1.0 } else { 0.0 })
                    .into_iter()
                    .chain([c[3]])
                    .collect::<Vec<_>>()
                    .try_into()
                    .unwrap()
            }
            0 => {
                let screen = |deg: f32, k: usize| {
                    let (cc, d) = cell_colour(px, w, h, x, y, cell, deg);
                    let black = 1.0 - cc[0].max(cc[1]).max(cc[2]);
                    let ink = match k {
                        3 => black,
                        _ if black < 1.0 => (1.0 - cc[k] - black) / (1.0 - black),
                        _ => 0.0,
                    };
                    dot_ink(ink, d, cell)
                };
                let kk = screen(45.0, 3);
                let cmy = [screen(15.0, 0), screen(75.0, 1), screen(0.0, 2)];
                [
                    (1.0 - cmy[0]) * (1.0 - kk),
                    (1.0 - cmy[1]) * (1.0 - kk),
                    (1.0 - cmy[2]) * (1.0 - kk),
                    c[3],
                ]
            }
            _ => {
                let (cc, d) = cell_colour(px, w, h, x, y, cell, angle);
                let dark = 1.0 - (super::color::lightness(cc) * 0.01).clamp(0.0, 1.0);
                if mode == 1 {
                    let v = 1.0 - dot_ink(dark, d, cell);
                    [v, v, v, c[3]]
                } else {
                    let k = 1.0 - dot_ink((dark - 0.5).max(0.0) * 2.0, d, cell);
                    [c[0] * k, c[1] * k, c[2] * k, c[3]]
                }
            }
        }
    }
}

/// Hatching from the tonal art map, written from the registry's
/// description and `glsl/filters/hatching.glsl`'s header: the light left
/// by the first `level` layers of strokes along `angle` at (x, y).
fn hatch_light(x: i32, y: i32, level: f32, angle: f32, spacing: f32) -> f32 {
    let rnd = |a: i32, b: i32, seed: u32| {
        (hash(
            (a as u32).wrapping_add(seed.wrapping_mul(1013)),
            (b as u32).wrapping_add(seed.wrapping_mul(7919)),
        ) >> 8) as f32
            / 16_777_215.0
    };
    let layer = |k: i32| -> f32 {
        let turn = if k % 2 == 1 { 90.0 } else { 0.0 } + if k >= 4 { 45.0 } else { 0.0 };
        let a = (angle + turn).to_radians();
        let (sn, cs) = a.sin_cos();
        let (fx, fy) = (x as f32 + 0.5, y as f32 + 0.5);
        let u = cs * fx + sn * fy;
        let v = -sn * fx + cs * fy;
        let s = spacing;
        let shift = if k == 2 || k == 3 { 0.5 * spacing } else { 0.0 };
        let line = ((v - shift) / s).floor();
        let len = 6.0 * spacing;
        let j = line as i32;
        let start = rnd(j, k, 1) * len;
        let seg = ((u + start) / len).floor();
        let n = seg as i32;
        let along = (u + start) - seg * len;
        let gap = len * (0.1 + 0.25 * rnd(j, n + 31 * k, 2));
        if along > len - gap {
            return 0.0;
        }
        let t = along / (len - gap);
        let wobble = (rnd(j, n, 3 + k as u32) - 0.5) * 0.3 * s * (t - 0.5);
        let centre = (line + 0.5) * s + shift + wobble;
        let width = 0.9 + 0.6 * rnd(j, n, 4 + k as u32);
        let pressure = 0.55 + 0.45 * (std::f32::consts::PI * t).sin();
        pressure * (width * 0.5 + 0.5 - (v - centre).abs()).clamp(0.0, 1.0)
    };
    let mut light = 1.0;
    for k in 0..8 {
        let show = (level - k as f32).clamp(0.0, 1.0);
        if show <= 0.0 {
            break;
        }
        light *= 1.0 - 0.8 * show * layer(k);
    }
    light
}

/// Hatching over the whole frame; with `flow = "tensor"` (p[4]) the
/// strokes turn with the smoothed structure tensor (sigma_t = p[5]).
fn hatching(px: &[Px], w: u32, h: u32, p: &[f32]) -> Vec<Px> {
    let (angle, spacing, tones, background) = (p[0], p[1], p[2], p[3] as u32);
    let follow: Option<Vec<Px>> = (p[4] != 0.0).then(|| {
        tensor::smoothed(px, w, h, p[5])
            .into_iter()
            .map(|g| {
                let [phi, an, d] = tensor::flow(g);
                let e = tensor::phi_encode(phi);
                let wt = encode16(smoothstep(0.3, 0.6, an) * smoothstep(1e-4, 5e-4, d));
                [e[0], e[1], wt[0], wt[1]]
            })
            .collect()
    });
    let mut out = Vec::with_capacity(px.len());
    for y in 0..h as i32 {
        for x in 0..w as i32 {
            let c = at(px, w, h, x, y);
            let dark = 1.0 - (color::lightness([c[0], c[1], c[2]]) * 0.01).clamp(0.0, 1.0);
            let level = dark.powf(1.5) * tones;
            let light = match &follow {
                None => hatch_light(x, y, level, angle, spacing),
                Some(f) => {
                    let e = at(f, w, h, x, y);
                    let phi = tensor::phi_decode([e[0], e[1]]);
                    let wt = decode16([e[2], e[3]]);
                    let a2 = (2.0 * angle).to_radians();
                    let mix = |a: f32, b: f32| a * (1.0 - wt) + b * wt;
                    let d = [
                        mix(a2.cos(), (2.0 * phi).cos()),
                        mix(a2.sin(), (2.0 * phi).sin()),
                    ];
                    let dir = (0.5 * d[1].atan2(d[0])).to_degrees() / 15.0;
                    let b0 = dir.floor();
                    let blend = smoothstep(0.35, 0.65, dir - b0);
                    let mut light = if blend < 1.0 {
                        hatch_light(x, y, level, 15.0 * b0, spacing)
                    } else {
                        1.0
                    };
                    if blend > 0.0 {
                        let l1 = hatch_light(x, y, level, 15.0 * (b0 + 1.0), spacing);
                        light = light * (1.0 - blend) + l1 * blend;
                    }
                    light
                }
            };
            let base = match background {
                0 => [c[0], c[1], c[2]],
                1 => [1.0; 3],
                _ => paper(x, y),
            };
            out.push([base[0] * light, base[1] * light, base[2] * light, c[3]]);
        }
    }
    out
}

/// The smoothed structure tensor of glsl/include/tensor.glsl, with its
/// 32-bit packing between passes mirrored so the intermediates agree.
mod tensor {
    use super::{at, Px};

    /// The tensor as the packed 11/11/10 bits carry it.
    fn quantize(egf: [f32; 3]) -> [f32; 3] {
        let e = ((egf[0] / 3.0).clamp(0.0, 1.0).sqrt() * 2047.0).round() / 2047.0;
        let g = ((egf[1] / 3.0).clamp(0.0, 1.0).sqrt() * 2047.0).round() / 2047.0;
        let f = egf[2].signum() * (egf[2].abs() / 3.0).clamp(0.0, 1.0).sqrt();
        let f = ((f * 0.5 + 0.5) * 1023.0).round() / 1023.0 * 2.0 - 1.0;
        [3.0 * e * e, 3.0 * g * g, 3.0 * f.signum() * f * f]
    }

    fn smooth(t: &[[f32; 3]], w: u32, h: u32, sigma: f32, horizontal: bool) -> Vec<[f32; 3]> {
        let r = ((2.0 * sigma).ceil() as i32).min(10);
        let k = -0.5 / (sigma * sigma);
        let at3 = |x: i32, y: i32| {
            let xx = x.clamp(0, w as i32 - 1) as usize;
            let yy = y.clamp(0, h as i32 - 1) as usize;
            t[yy * w as usize + xx]
        };
        let mut out = Vec::with_capacity(t.len());
        for y in 0..h as i32 {
            for x in 0..w as i32 {
                let mut sum = at3(x, y);
                let mut wsum = 1.0;
                for i in 1..=r {
                    let wt = (k * (i * i) as f32).exp();
                    let (a, b) = if horizontal {
                        (at3(x - i, y), at3(x + i, y))
                    } else {
                        (at3(x, y - i), at3(x, y + i))
                    };
                    for c in 0..3 {
                        sum[c] += wt * (a[c] + b[c]);
                    }
                    wsum += 2.0 * wt;
                }
                out.push(sum.map(|v| v / wsum));
            }
        }
        out
    }

    /// The tensor of the RGB Sobel derivatives, smoothed x then y.
    pub fn smoothed(px: &[Px], w: u32, h: u32, sigma_t: f32) -> Vec<[f32; 3]> {
        let mut tensor = Vec::with_capacity(px.len());
        for y in 0..h as i32 {
            for x in 0..w as i32 {
                let c = |dx: i32, dy: i32| at(px, w, h, x + dx, y + dy);
                let (mut e, mut g, mut f) = (0.0, 0.0, 0.0);
                for k in 0..3 {
                    let u = ((c(1, -1)[k] + 2.0 * c(1, 0)[k] + c(1, 1)[k])
                        - (c(-1, -1)[k] + 2.0 * c(-1, 0)[k] + c(-1, 1)[k]))
                        * 0.25;
                    let v = ((c(-1, 1)[k] + 2.0 * c(0, 1)[k] + c(1, 1)[k])
                        - (c(-1, -1)[k] + 2.0 * c(0, -1)[k] + c(1, -1)[k]))
                        * 0.25;
                    e += u * u;
                    g += v * v;
                    f += u * v;
                }
                tensor.push(quantize([e, g, f]));
            }
        }
        let sx: Vec<[f32; 3]> = smooth(&tensor, w, h, sigma_t, true)
            .into_iter()
            .map(quantize)
            .collect();
        smooth(&sx, w, h, sigma_t, false)
    }

    /// (phi along the edges, anisotropy A, l1 - l2) of a smoothed tensor.
    pub fn flow([e, g, f]: [f32; 3]) -> [f32; 3] {
        let root = ((g - e) * (g - e) + 4.0 * f * f).sqrt();
        let (l1, l2) = (0.5 * (e + g + root), 0.5 * (e + g - root));
        let t = [l1 - e, -f];
        let phi = if t[0] * t[0] + t[1] * t[1] > 0.0 {
            t[1].atan2(t[0])
        } else {
            std::f32::consts::FRAC_PI_2
        };
        let an = if l1 + l2 > 0.0 {
            (l1 - l2) / (l1 + l2)
        } else {
            0.0
        };
        [phi, an, l1 - l2]
    }

    /// phi through its 16-bit encoding.
    pub fn phi_encode(phi: f32) -> [f32; 2] {
        super::encode16(phi * (0.5 / std::f32::consts::PI) + 0.5)
    }

    pub fn phi_decode(e: [f32; 2]) -> f32 {
        (super::decode16(e) - 0.5) * 2.0 * std::f32::consts::PI
    }
}

/// The anisotropic Kuwahara filter, written from the 2009 and 2010 papers
/// as glsl/filters/kuwahara.glsl's header states them.
mod kuwahara {
    use super::{at, decode16, encode16, tensor, Px};

    /// The 8 sector weights of the tap at v (|v|^2 = rr), each times the
    /// radial Gaussian over their sum.
    fn weights(v: [f32; 2], rr: f32, zeta: f32, eta: f32) -> [f32; 8] {
        let sector = |v: [f32; 2]| {
            let vxx = zeta - eta * v[0] * v[0];
            let vyy = zeta - eta * v[1] * v[1];
            [
                (v[1] + vxx).max(0.0),
                (-v[0] + vyy).max(0.0),
                (-v[1] + vxx).max(0.0),
                (v[0] + vyy).max(0.0),
            ]
        };
        let even = sector(v);
        let h2 = std::f32::consts::FRAC_1_SQRT_2;
        let odd = sector([h2 * (v[0] - v[1]), h2 * (v[0] + v[1])]);
        let mut wt = [0.0f32; 8];
        for k in 0..4 {
            wt[2 * k] = even[k] * even[k];
            wt[2 * k + 1] = odd[k] * odd[k];
        }
        let sum: f32 = wt.iter().sum();
        let g = (-0.78125 * rr).exp() / sum;
        wt.map(|x| x * g)
    }

    pub fn run(px: &[Px], w: u32, h: u32, p: &[f32]) -> Vec<Px> {
        let (radius, q, alpha, sigma_t) = (p[0], p[1], p[2], p[3]);
        let sy = tensor::smoothed(px, w, h, sigma_t);
        let pi = std::f32::consts::PI;
        let zeta = 2.0 / radius;
        let eta = (zeta + (pi / 8.0).cos()) / (pi / 8.0).sin().powi(2);
        let mut out = Vec::with_capacity(px.len());
        for y in 0..h as i32 {
            for x in 0..w as i32 {
                let [phi, an, _] = tensor::flow(sy[y as usize * w as usize + x as usize]);
                // Through the 16-bit encoding of the third pass.
                let phi = tensor::phi_decode(tensor::phi_encode(phi));
                let an = decode16(encode16(an));
                let a = radius * ((alpha + an) / alpha).clamp(0.1, 2.0);
                let b = radius * (alpha / (alpha + an)).clamp(0.1, 2.0);
                let (sp, cp) = phi.sin_cos();
                let mx = (a * a * cp * cp + b * b * sp * sp).sqrt() as i32;
                let my = (a * a * sp * sp + b * b * cp * cp).sqrt() as i32;
                // The centre, then the taps at d and -d together (sector k
                // of -v is sector k + 4 of v), in the shader's order.
                let c0 = at(px, w, h, x, y);
                let w0 = weights([0.0, 0.0], 0.0, zeta, eta);
                let mut m = [[0.0f32; 4]; 8];
                let mut s = [[0.0f32; 3]; 8];
                for k in 0..8 {
                    for ch in 0..3 {
                        m[k][ch] = c0[ch] * w0[k];
                        s[k][ch] = c0[ch] * c0[ch] * w0[k];
                    }
                    m[k][3] = w0[k];
                }
                for j in 0..=my {
                    for i in (if j == 0 { 1 } else { -mx })..=mx {
                        let (dx, dy) = (i as f32, j as f32);
                        let v = [(cp * dx + sp * dy) / a, (-sp * dx + cp * dy) / b];
                        let rr = v[0] * v[0] + v[1] * v[1];
                        if rr > 1.0 {
                            continue;
                        }
                        let ca = at(px, w, h, x + i, y + j);
                        let cb = at(px, w, h, x - i, y - j);
                        let wt = weights(v, rr, zeta, eta);
                        for k in 0..4 {
                            let (wa, wb) = (wt[k], wt[k + 4]);
                            for ch in 0..3 {
                                let (a2, b2) = (ca[ch] * ca[ch], cb[ch] * cb[ch]);
                                m[k][ch] += ca[ch] * wa + cb[ch] * wb;
                                s[k][ch] += a2 * wa + b2 * wb;
                                m[k + 4][ch] += ca[ch] * wb + cb[ch] * wa;
                                s[k + 4][ch] += a2 * wb + b2 * wa;
                            }
                            m[k][3] += wa + wb;
                            m[k + 4][3] += wa + wb;
                        }
                    }
                }
                let mut o = [0.0f32; 4];
                for k in 0..8 {
                    let mean = [0, 1, 2].map(|ch| m[k][ch] / m[k][3]);
                    let var: f32 = (0..3)
                        .map(|ch| (s[k][ch] / m[k][3] - mean[ch] * mean[ch]).abs())
                        .sum();
                    let wk = 1.0 / (1.0 + (255.0 * var).powf(0.5 * q));
                    for ch in 0..3 {
                        o[ch] += mean[ch] * wk;
                    }
                    o[3] += wk;
                }
                let c = at(px, w, h, x, y);
                out.push([o[0] / o[3], o[1] / o[3], o[2] / o[3], c[3]]);
            }
        }
        out
    }
}

/// 8-bit rounding of an intermediate, as an rgba8 target stores it.
fn round8(px: Vec<Px>) -> Vec<Px> {
    px.into_iter()
        .map(|p| p.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() / 255.0))
        .collect()
}

/// One iteration of a sampling filter (all its passes), or None.
fn sampling_pass(frame: &Frame, step: &Step) -> Option<Frame> {
    let (w, h) = (frame.width, frame.height);
    let px = load(frame);
    let p = &step.params;
    let out = match step.filter.name {
        "bilateral" => {
            // Every iteration in Lab (8-bit encoded between passes), back
            // to RGB once at the end.
            let mut lab: Vec<Px> = px
                .iter()
                .map(|c| lab_encode(color::rgb_to_lab([c[0], c[1], c[2]])))
                .collect();
            for it in 0..step.iterations {
                let x = round8(bilateral(&lab, &px, w, h, p[0], p[1], true, false));
                let last = it + 1 == step.iterations;
                lab = bilateral(&x, &px, w, h, p[0], p[1], false, last);
                if !last {
                    lab = round8(lab);
                }
            }
            lab
        }
        "dog" | "xdog" if p[6] != 0.0 => flow_dog::run(&px, w, h, p, step.filter.name == "xdog"),
        "dog" | "xdog" => {
            let light: Vec<Px> = px
                .iter()
                .map(|c| {
                    let e = encode16(color::lightness([c[0], c[1], c[2]]) * 0.01);
                    [e[0], e[1], 0.0, 0.0]
                })
                .collect();
            let x: Vec<Px> = dog_blur(&light, w, h, p[0], p[1], true)
                .into_iter()
                .map(|[a, b]| {
                    let (ea, eb) = (encode16(a), encode16(b));
                    [ea[0], ea[1], eb[0], eb[1]]
                })
                .collect();
            let blur = dog_blur(&x, w, h, p[0], p[1], false);
            dog_ink(&blur, &px, w, h, p, step.filter.name == "xdog")
        }
        "kuwahara" => kuwahara::run(&px, w, h, p),
        "hatching" => hatching(&px, w, h, p),
        "halftone" => (0..h as i32)
            .flat_map(|y| (0..w as i32).map(move |x| (x, y)))
            .map(|(x, y)| halftone::pixel(&px, w, h, x, y, p))
            .collect(),
        _ => return None,
    };
    Some(store(w, h, &out))
}

/// All of `step`'s iterations.
pub fn iterate(frame: &Frame, step: &Step) -> Frame {
    if step.filter.encodes_once {
        // `pass` runs every iteration at once (they share the encoding).
        return pass(frame, step);
    }
    let mut f = frame.clone();
    for _ in 0..step.iterations {
        f = pass(&f, step);
    }
    f
}

/// One pass of `step`'s filter (one iteration, every subpass; all of
/// them for an `encodes_once` filter).
pub fn pass(frame: &Frame, step: &Step) -> Frame {
    if step.filter.name == "temporal" {
        // A single frame has no history: the picture passes unchanged
        // (sequences: `run_sequence`).
        return frame.clone();
    }
    if let Some(f) = sampling_pass(frame, step) {
        return f;
    }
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
                "quantize" => quantize(n[4], p[0], p[1]),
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

/// Every step with its iterations, in order; consecutive steps at the same
/// scale below 1 as one pyramid block (down, the steps, joint bilateral up).
pub fn run(frame: &Frame, steps: &[Step]) -> Frame {
    let mut f = frame.clone();
    let mut i = 0;
    while i < steps.len() {
        let s = &steps[i];
        if s.scale < 1.0 {
            let mut end = i + 1;
            while end < steps.len() && steps[end].scale == s.scale {
                end += 1;
            }
            let inner = npr_ar::filters::at_full_resolution(&steps[i..end]);
            let factor = (1.0 / s.scale).round() as u32;
            let guide = pyramid_down(&f, factor);
            let small = run(&guide, &inner);
            f = pyramid_up(&f, &guide, &small, factor);
            i = end;
            continue;
        }
        f = iterate(&f, s);
        i += 1;
    }
    f
}

/// Rounds to the nearest unorm16 (values in [0, 1]), as the history
/// buffers store them (glsl/history/temporal.comp's pack16 and unpack16).
fn unorm16(x: f32) -> f32 {
    (x * 65535.0 + 0.5) as i32 as f32 * (1.0 / 65535.0)
}

/// The `temporal` step's state across frames (written from its
/// description in the registry and `glsl/history/temporal.comp`'s header).
#[derive(Default)]
pub struct Temporal {
    input: Vec<[f32; 3]>,
    output: Vec<Px>,
}

impl Temporal {
    /// One frame: `input` is the chain's input, `styled` the picture at the
    /// step; returns the step's output.
    pub fn step(&mut self, input: &Frame, styled: &Frame, strength: f32, threshold: f32) -> Frame {
        let (w, h) = (input.width, input.height);
        let seen: Vec<[f32; 3]> = load(input).iter().map(|p| [p[0], p[1], p[2]]).collect();
        let now = load(styled);
        if self.output.is_empty() {
            self.input = seen.iter().map(|c| c.map(unorm16)).collect();
            self.output = now.iter().map(|c| c.map(unorm16)).collect();
            return styled.clone();
        }
        let mut out = Vec::with_capacity(now.len());
        let mut next_input = Vec::with_capacity(now.len());
        let smoothstep = |a: f32, b: f32, x: f32| {
            let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
            t * t * (3.0 - 2.0 * t)
        };
        for y in 0..h as i32 {
            for x in 0..w as i32 {
                // Column sums over dy first, then the three along x (the
                // shader's order).
                let mut d = [0.0f32; 3];
                for dx in -1..=1 {
                    let qx = (x + dx).clamp(0, w as i32 - 1) as usize;
                    let mut column = [0.0f32; 3];
                    for dy in -1..=1 {
                        let qy = (y + dy).clamp(0, h as i32 - 1) as usize;
                        let q = qy * w as usize + qx;
                        for k in 0..3 {
                            column[k] += seen[q][k] - self.input[q][k];
                        }
                    }
                    for k in 0..3 {
                        d[k] += column[k];
                    }
                }
                let change = d.iter().fold(0.0f32, |m, v| m.max(v.abs() / 9.0));
                let wt = strength * (1.0 - smoothstep(0.5 * threshold, threshold, change));
                let i = y as usize * w as usize + x as usize;
                let mix = |a: f32, b: f32| a + (b - a) * wt;
                let o = [
                    mix(now[i][0], self.output[i][0]),
                    mix(now[i][1], self.output[i][1]),
                    mix(now[i][2], self.output[i][2]),
                    now[i][3],
                ];
                out.push(o);
                next_input.push([0, 1, 2].map(|k| unorm16(mix(seen[i][k], self.input[i][k]))));
            }
        }
        self.output = out.iter().map(|c| c.map(unorm16)).collect();
        self.input = next_input;
        store(w, h, &out)
    }
}

/// A sequence through `steps`, temporal steps included (one state each).
pub fn run_sequence(frames: &[Frame], steps: &[Step]) -> Vec<Frame> {
    let mut states: Vec<Temporal> = steps.iter().map(|_| Temporal::default()).collect();
    frames
        .iter()
        .map(|input| {
            let mut f = input.clone();
            for (s, state) in steps.iter().zip(&mut states) {
                if s.filter.name == "temporal" {
                    f = state.step(input, &f, s.params[0], s.params[1]);
                    continue;
                }
                f = iterate(&f, s);
            }
            f
        })
        .collect()
}

/// The pyramid's way down: box mean of each f x f block (clamped), rounded
/// half up in integers, as glsl/pyramid/down.comp.
pub fn pyramid_down(f: &Frame, factor: u32) -> Frame {
    let (sw, sh) = (f.width.div_ceil(factor), f.height.div_ceil(factor));
    let mut out = Frame::new(sw, sh);
    let n = factor * factor;
    for y in 0..sh {
        for x in 0..sw {
            let mut sum = [0u32; 4];
            for dy in 0..factor {
                for dx in 0..factor {
                    let p = f.pixel(
                        (x * factor + dx).min(f.width - 1),
                        (y * factor + dy).min(f.height - 1),
                    );
                    for k in 0..4 {
                        sum[k] += p[k] as u32;
                    }
                }
            }
            out.set_pixel(x, y, sum.map(|s| ((s + n / 2) / n) as u8));
        }
    }
    out
}

/// The way up: joint bilateral upsampling, as glsl/pyramid/up.comp's
/// header states it.
pub fn pyramid_up(guide_full: &Frame, guide: &Frame, small: &Frame, factor: u32) -> Frame {
    let (w, h) = (guide_full.width, guide_full.height);
    let mut out = Frame::new(w, h);
    let unit = |p: [u8; 4]| p.map(|v| v as f32 / 255.0);
    for y in 0..h {
        for x in 0..w {
            let g = unit(guide_full.pixel(x, y));
            let u = [
                (x as f32 + 0.5) / factor as f32 - 0.5,
                (y as f32 + 0.5) / factor as f32 - 0.5,
            ];
            let c = [u[0].floor(), u[1].floor()];
            let f = [u[0] - c[0], u[1] - c[1]];
            let (mut sum, mut wsum) = ([0.0f32; 3], 0.0f32);
            for (ox, oy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let q = (
                    (c[0] as i32 + ox).clamp(0, small.width as i32 - 1) as u32,
                    (c[1] as i32 + oy).clamp(0, small.height as i32 - 1) as u32,
                );
                let bx = if ox == 1 { f[0] } else { 1.0 - f[0] };
                let by = if oy == 1 { f[1] } else { 1.0 - f[1] };
                let e = unit(guide.pixel(q.0, q.1));
                let e2: f32 = (0..3).map(|k| (e[k] - g[k]).powi(2)).sum();
                let wr = (-e2 / (2.0 * 0.08 * 0.08)).exp() + 1e-4;
                let s = unit(small.pixel(q.0, q.1));
                for k in 0..3 {
                    sum[k] += bx * by * wr * s[k];
                }
                wsum += bx * by * wr;
            }
            let px = [0, 1, 2].map(|k| ((sum[k] / wsum).clamp(0.0, 1.0) * 255.0).round() as u8);
            out.set_pixel(x, y, [px[0], px[1], px[2], guide_full.pixel(x, y)[3]]);
        }
    }
    out
}
