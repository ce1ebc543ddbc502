//! The built-in sample input: a procedurally made, natural-looking scene
//! (no third-party media). A lit wall and a wooden table, a few shaded
//! objects, soft shadows, vignetting and sensor noise, slowly moving over
//! time so sequences look like a hand-held camera.
#![forbid(unsafe_code)]

use crate::frame::Frame;

/// Frames `stylize demo` produces.
pub const DEMO_FRAMES: u32 = 30;
pub const DEMO_SIZE: (u32, u32) = (640, 480);

/// Small deterministic PRNG (xorshift64*), so scenes are reproducible.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
    /// Roughly normal (sum of uniforms), mean 0, sd 1.
    pub fn normal(&mut self) -> f32 {
        (0..4).map(|_| self.unit()).sum::<f32>() * 1.732 - 3.464
    }
}

fn smooth_noise(x: f32, y: f32, seed: u32) -> f32 {
    let hash = |ix: i32, iy: i32| -> f32 {
        let mut h = (ix as u32).wrapping_mul(374_761_393)
            ^ (iy as u32).wrapping_mul(668_265_263)
            ^ seed.wrapping_mul(2_654_435_761);
        h = (h ^ (h >> 13)).wrapping_mul(1_274_126_177);
        (h ^ (h >> 16)) as f32 / u32::MAX as f32
    };
    let (ix, iy) = (x.floor() as i32, y.floor() as i32);
    let (fx, fy) = (x - x.floor(), y - y.floor());
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let a = hash(ix, iy) + (hash(ix + 1, iy) - hash(ix, iy)) * sx;
    let b = hash(ix, iy + 1) + (hash(ix + 1, iy + 1) - hash(ix, iy + 1)) * sx;
    a + (b - a) * sy
}

fn fbm(x: f32, y: f32, seed: u32) -> f32 {
    let mut sum = 0.0;
    let mut amp = 0.5;
    let mut f = 1.0;
    for o in 0..4 {
        sum += amp * smooth_noise(x * f, y * f, seed + o);
        amp *= 0.5;
        f *= 2.0;
    }
    sum
}

/// One frame of the demo scene at time `t` (frames), `seed` varying the
/// arrangement. Works at any size, 1x1 included.
pub fn scene(width: u32, height: u32, t: f32, seed: u64) -> Frame {
    scene_frame(width, height, t, t as u64, seed)
}

/// The scene at time `t` with the sensor noise of frame `index`: a still
/// camera is a fixed `t` while the index counts on.
pub fn scene_frame(width: u32, height: u32, t: f32, index: u64, seed: u64) -> Frame {
    let mut frame = Frame::new(width, height);
    let mut rng = Rng::new(seed ^ 0x5eed);
    let (w, h) = (width as f32, height as f32);
    let s = w.min(h);
    // Camera drift: a slow pan, as if hand-held.
    let (dx, dy) = ((t * 0.07).sin() * 0.03 * w, (t * 0.05).cos() * 0.02 * h);
    let horizon = 0.45 * h + dy;
    let wall = [0.62 + 0.1 * rng.unit(), 0.58, 0.50 + 0.1 * rng.unit()];
    let wood = [0.55, 0.36 + 0.05 * rng.unit(), 0.20];
    // Objects: (cx, cy, radius, colour) spheres resting on the table, and boxes.
    let mut spheres = Vec::new();
    for i in 0..3 {
        let cx = (0.2 + 0.3 * i as f32 + 0.05 * rng.unit()) * w;
        let r = (0.08 + 0.05 * rng.unit()) * s;
        let cy = horizon + (0.15 + 0.2 * rng.unit()) * h;
        let c = [
            0.3 + 0.7 * rng.unit(),
            0.2 + 0.6 * rng.unit(),
            0.2 + 0.7 * rng.unit(),
        ];
        spheres.push((cx, cy - r * 0.6, r, c));
    }
    let boxes: Vec<(f32, f32, f32, f32, [f32; 3])> = (0..2)
        .map(|i| {
            let x0 = (0.05 + 0.55 * i as f32 + 0.1 * rng.unit()) * w;
            let bw = (0.15 + 0.1 * rng.unit()) * w;
            let bh = (0.12 + 0.1 * rng.unit()) * h;
            let y1 = horizon + (0.05 + 0.05 * rng.unit()) * h;
            (
                x0,
                y1 - bh,
                x0 + bw,
                y1,
                [
                    0.15 + 0.3 * rng.unit(),
                    0.3 + 0.4 * rng.unit(),
                    0.5 + 0.4 * rng.unit(),
                ],
            )
        })
        .collect();
    let light = [-0.5f32, -0.6, 0.62];
    let mut noise = Rng::new(seed.wrapping_add(index.wrapping_mul(7919) + 1));
    let exposure = 1.0 + 0.05 * (t * 0.11).sin();
    for y in 0..height {
        for x in 0..width {
            let (fx, fy) = (x as f32 + 0.5 - dx, y as f32 + 0.5);
            let mut c = if fy < horizon {
                let g = 0.85 + 0.15 * (1.0 - fy / horizon.max(1.0));
                let n = 0.9 + 0.1 * fbm(fx / s * 6.0, fy / s * 6.0, 1);
                [wall[0] * g * n, wall[1] * g * n, wall[2] * g * n]
            } else {
                let grain = fbm(fx / s * 2.0, fy / s * 40.0, 2);
                let k = 0.75 + 0.35 * grain;
                [wood[0] * k, wood[1] * k, wood[2] * k]
            };
            for &(x0, y0, x1, y1, bc) in &boxes {
                // Shadow to the right of each box.
                if fx > x1 && fx < x1 + 0.06 * w && fy > y0 + 0.03 * h && fy < y1 {
                    c = c.map(|v| v * 0.7);
                }
                if fx >= x0 && fx < x1 && fy >= y0 && fy < y1 {
                    let side = if fx > x1 - 0.25 * (x1 - x0) { 0.7 } else { 1.0 };
                    let stripe = if ((fy - y0) / (y1 - y0) * 5.0) as i32 % 2 == 0 {
                        1.0
                    } else {
                        0.85
                    };
                    c = bc.map(|v| v * side * stripe);
                }
            }
            for &(cx, cy, r, sc) in &spheres {
                let (ux, uy) = ((fx - cx) / r, (fy - cy) / r);
                // Contact shadow on the table.
                let (sx, sy) = (
                    (fx - cx - 0.3 * r) / (1.2 * r),
                    (fy - cy - 0.8 * r) / (0.35 * r),
                );
                if sx * sx + sy * sy < 1.0 && fy > horizon {
                    c = c.map(|v| v * (0.55 + 0.45 * (sx * sx + sy * sy)));
                }
                let d2 = ux * ux + uy * uy;
                if d2 < 1.0 {
                    let nz = (1.0 - d2).sqrt();
                    let lambert = (ux * light[0] + uy * light[1] + nz * light[2]).max(0.0);
                    let spec = (ux * light[0] + uy * light[1] + nz * light[2])
                        .max(0.0)
                        .powi(24);
                    c = [0, 1, 2].map(|k| sc[k] * (0.15 + 0.85 * lambert) + 0.6 * spec);
                }
            }
            // Vignetting, exposure drift and sensor noise.
            let (vx, vy) = (fx / w - 0.5, fy / h - 0.5);
            let vig = 1.0 - 0.35 * (vx * vx + vy * vy);
            let n = noise.normal() * 0.012;
            let px = c.map(|v| (((v * vig * exposure) + n).clamp(0.0, 1.0) * 255.0).round() as u8);
            frame.set_pixel(x, y, [px[0], px[1], px[2], 255]);
        }
    }
    frame
}
