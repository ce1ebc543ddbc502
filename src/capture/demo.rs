//! The built-in "camera" for live AR without hardware: the demo tabletop
//! with a printed tag36h11 marker (id 0, 8 cm) lying on it, seen by a camera
//! moving on a smooth path, with webcam artefacts. The tracker has to find
//! the marker from pixels; the true pose is kept for tests.
#![forbid(unsafe_code)]

use super::convert::{from_rgba, PixelFormat};
use super::source::{CapturedFrame, LiveSource, Pixels, SourceError};
use crate::tracking::apriltag;
use crate::tracking::intrinsics::Intrinsics;
use glam::{DMat3, DVec3};
use std::sync::Arc;
use std::time::{Duration, Instant};

pub const MARKER_SIZE: f64 = 0.08;
pub const MARKER_ID: usize = 0;

/// Marker-to-camera pose at time `t` seconds: an orbit 0.35-0.45 m away,
/// 45-65 degrees above the table, sweeping +-35 degrees around it.
pub fn camera_pose(t: f64) -> (DMat3, DVec3) {
    let az = (35.0f64).to_radians() * (0.31 * t).sin();
    let el = (55.0f64 + 10.0 * (0.23 * t).sin()).to_radians();
    let d = 0.40 + 0.05 * (0.17 * t).sin();
    let eye = DVec3::new(el.cos() * az.sin(), -el.cos() * az.cos(), el.sin()) * d;
    // Look slightly past the marker so it drifts around the frame.
    let target = DVec3::new(0.03 * (0.5 * t).sin(), 0.02 * (0.4 * t).cos(), 0.0);
    let z = (target - eye).normalize();
    let x = z.cross(DVec3::Z).normalize();
    let y = z.cross(x);
    let r = DMat3::from_cols(x, y, z).transpose();
    (r, -(r * eye))
}

/// Half side of the table texture, metres (the table goes on beyond it,
/// procedurally, without the clutter).
const TABLE_HALF: f64 = 0.6;
/// Texels per side: 0.625 mm each (16 per marker module, so module edges
/// fall on texel edges), finer than a pixel at the path's distances.
const TABLE_TEXELS: usize = 1920;

pub struct DemoCamera {
    pub intrinsics: Intrinsics,
    pub fps: f64,
    /// Sleep to the frame rate (off for tests and benchmarks).
    pub paced: bool,
    /// The tabletop seen from above, RGB, `TABLE_TEXELS` squared; made on
    /// first use (on the capture thread, while the renderer starts up).
    table: std::sync::Arc<std::sync::OnceLock<Vec<u32>>>,
    tag: (Vec<bool>, usize, usize),
    frame: u64,
    /// Native camera format to deliver (None: RGBA).
    format: Option<PixelFormat>,
    /// The sensor clock's start and the last slot delivered (paced).
    start: Option<Instant>,
    slot: u64,
    /// Slots that passed without a frame (the renderer had not taken the last).
    skipped: u64,
    /// When the renderer is expected to take the next frame (on demand).
    take_due: Option<Instant>,
    /// Seconds to render and encode a frame, smoothed.
    render_s: Option<f64>,
    /// The camera held still: every frame at time 0, fresh sensor noise.
    still: bool,
}

/// Wood: planks along y with grain, as a function of the table point (m).
fn wood(x: f64, y: f64) -> [f32; 3] {
    let c = WoodColumn::at(x);
    c.colour(y, c.ring(y))
}

/// What the wood's colour takes from x alone (the table computes it once
/// per column, not per texel: three of its four sines).
#[derive(Clone, Copy)]
struct WoodColumn {
    plank: f64,
    wave: f64,
    tone: f32,
}

impl WoodColumn {
    fn at(x: f64) -> WoodColumn {
        let plank = (x / 0.14).floor();
        let px = x - plank * 0.14;
        let seam = if px < 0.0015 { 0.55 } else { 1.0 };
        WoodColumn {
            plank,
            wave: (x * 9.0 + plank * 1.7).sin(),
            tone: (0.85 + 0.1 * (plank * 2.3).sin()) as f32 * seam as f32,
        }
    }

    /// The plank's slow rings at y (the same along a row's plank).
    fn ring(&self, y: f64) -> f64 {
        (y * 71.0 + self.plank).sin()
    }

    fn colour(&self, y: f64, ring: f64) -> [f32; 3] {
        let g = ((y * 23.0 + 2.0 * self.wave + self.plank * 3.1).sin() * 0.5 + 0.5)
            * (ring * 0.15 + 0.85);
        let (g, tone) = (g as f32, self.tone);
        [
            (150.0 + 30.0 * g) * tone,
            (98.0 + 22.0 * g) * tone,
            (58.0 + 14.0 * g) * tone,
        ]
    }
}

/// Sine and cosine of a box's angle in degrees (for `sd_box`).
fn turn(deg: f64) -> (f64, f64) {
    deg.to_radians().sin_cos()
}

/// Signed distance to a rotated box (centre, half sizes, `turn` of its angle).
fn sd_box(p: (f64, f64), c: (f64, f64), half: (f64, f64), (s, co): (f64, f64)) -> f64 {
    let (dx, dy) = (p.0 - c.0, p.1 - c.1);
    let (lx, ly) = (co * dx + s * dy, -s * dx + co * dy);
    let (qx, qy) = (lx.abs() - half.0, ly.abs() - half.1);
    (qx.max(0.0).hypot(qy.max(0.0))) + qx.max(qy).min(0.0)
}

fn sd_circle(p: (f64, f64), c: (f64, f64), r: f64) -> f64 {
    (p.0 - c.0).hypot(p.1 - c.1) - r
}

fn sd_capsule(p: (f64, f64), a: (f64, f64), b: (f64, f64), r: f64) -> f64 {
    let (pa, ba) = ((p.0 - a.0, p.1 - a.1), (b.0 - a.0, b.1 - a.1));
    let h = ((pa.0 * ba.0 + pa.1 * ba.1) / (ba.0 * ba.0 + ba.1 * ba.1)).clamp(0.0, 1.0);
    (pa.0 - ba.0 * h).hypot(pa.1 - ba.1 * h) - r
}

/// A thing on the table: its distance function (metres, negative
/// inside), colour, and a disc that holds it (so its distance is at least
/// the distance to that disc).
struct Item {
    sd: Box<dyn Fn((f64, f64)) -> f64 + Sync>,
    colour: [f32; 3],
    centre: (f64, f64),
    radius: f64,
}

/// The tabletop texture: wood with everyday clutter seen from above (a
/// printed sheet under the marker, a notebook, a mug, a pen, coins, a
/// sticky note), each with a soft contact shadow.
/// `tag`: the marker's modules (true = white), `tw` squared, its black
/// border `border` modules wide, printed `MARKER_SIZE` across that border.
fn make_table(tag: &[bool], tw: usize, border: usize) -> Vec<u32> {
    let n = TABLE_TEXELS;
    let module = MARKER_SIZE / border as f64;
    let start = (tw - border) / 2;
    let texel = 2.0 * TABLE_HALF / n as f64;
    let boxed = |c: (f64, f64), half: (f64, f64), deg: f64, colour| {
        let t = turn(deg);
        Item {
            sd: Box::new(move |p| sd_box(p, c, half, t)),
            colour,
            centre: c,
            radius: half.0.hypot(half.1),
        }
    };
    let disc = |c: (f64, f64), r: f64, colour| Item {
        sd: Box::new(move |p| sd_circle(p, c, r)),
        colour,
        centre: c,
        radius: r,
    };
    let (pen_a, pen_b): ((f64, f64), (f64, f64)) = ((0.09, -0.13), (0.22, -0.05));
    let items = [
        // The sheet the marker is printed on.
        boxed((0.0, 0.0), (0.074, 0.074), 0.0, [236.0, 234.0, 228.0]),
        boxed((-0.24, 0.16), (0.105, 0.148), 14.0, [228.0, 226.0, 214.0]),
        boxed((0.26, -0.24), (0.085, 0.12), -9.0, [52.0, 104.0, 72.0]),
        boxed((0.19, -0.24), (0.012, 0.118), -9.0, [40.0, 80.0, 56.0]),
        disc((0.21, 0.17), 0.045, [150.0, 42.0, 40.0]),
        disc((0.21, 0.17), 0.036, [70.0, 40.0, 30.0]),
        Item {
            sd: Box::new(move |p| sd_capsule(p, pen_a, pen_b, 0.005)),
            colour: [30.0, 50.0, 160.0],
            centre: ((pen_a.0 + pen_b.0) / 2.0, (pen_a.1 + pen_b.1) / 2.0),
            radius: 0.5 * (pen_b.0 - pen_a.0).hypot(pen_b.1 - pen_a.1) + 0.005,
        },
        disc((-0.13, -0.16), 0.012, [196.0, 164.0, 84.0]),
        disc((-0.10, -0.18), 0.010, [170.0, 150.0, 120.0]),
        boxed((-0.3, -0.28), (0.038, 0.038), 24.0, [244.0, 222.0, 92.0]),
    ];
    // Beyond this distance from an item's disc neither its contact shadow
    // (0.006 from the shape, offset 0.0043) nor its anti-aliased edge
    // (half a texel) reaches a texel, and the texel is left exactly as it
    // was: skipping the distance functions there (all but a few percent of
    // the table) changes no byte and saves most of a second of start-up.
    let reach = 0.006 + 0.0043 + texel + 0.002;
    let mut out = vec![0u8; n * n * 3];
    let columns: Vec<WoodColumn> = (0..n)
        .map(|i| WoodColumn::at(-TABLE_HALF + (i as f64 + 0.5) * texel))
        .collect();
    // The loose sheet's ruled lines: its box, and a disc that holds it.
    let (sheet, sheet_half, sheet_turn) = ((-0.24, 0.16), (0.095, 0.13), turn(14.0));
    let sheet_r2 = sheet_half.0 * sheet_half.0 + sheet_half.1 * sheet_half.1;
    let paint = |j: usize, row: &mut [u8]| {
        let y = TABLE_HALF - (j as f64 + 0.5) * texel;
        // A plank's rings are the same along the row.
        let mut ring: Option<(f64, f64)> = None;
        for i in 0..n {
            let x = -TABLE_HALF + (i as f64 + 0.5) * texel;
            let col = &columns[i];
            let r = match ring {
                Some((plank, r)) if plank == col.plank => r,
                _ => {
                    let r = col.ring(y);
                    ring = Some((col.plank, r));
                    r
                }
            };
            let mut c = col.colour(y, r);
            for Item {
                sd,
                colour,
                centre,
                radius,
            } in &items
            {
                let (dx, dy) = (x - centre.0, y - centre.1);
                if dx * dx + dy * dy > (radius + reach) * (radius + reach) {
                    continue;
                }
                // Contact shadow, offset away from the light (upper left).
                let shadow = sd((x - 0.003, y + 0.003));
                if shadow < 0.006 {
                    let k = 1.0 - 0.35 * (1.0 - (shadow.max(0.0) / 0.006)) as f32;
                    c = c.map(|v| v * k);
                }
                let cover = (0.5 - sd((x, y)) / texel).clamp(0.0, 1.0) as f32;
                for k in 0..3 {
                    c[k] = c[k] * (1.0 - cover) + colour[k] * cover;
                }
            }
            // The marker, printed (paper 235, ink 20, as `synth::warp_tag`).
            let (mx, my) = (
                ((x + MARKER_SIZE / 2.0) / module + start as f64).floor(),
                ((MARKER_SIZE / 2.0 - y) / module + start as f64).floor(),
            );
            if mx >= -1.0 && my >= -1.0 && mx <= tw as f64 && my <= tw as f64 {
                let (mx, my) = (mx as i64, my as i64);
                let inside = mx >= 0 && my >= 0 && mx < tw as i64 && my < tw as i64;
                let white = !inside || tag[my as usize * tw + mx as usize];
                c = if white { [235.0; 3] } else { [20.0; 3] };
            }
            // Ruled lines on the loose sheet.
            let (sx, sy) = (x - sheet.0, y - sheet.1);
            if sx * sx + sy * sy <= sheet_r2 && sd_box((x, y), sheet, sheet_half, sheet_turn) < 0.0
            {
                let (s, co) = sheet_turn;
                let ly = -s * sx + co * sy;
                if (ly / 0.008).fract().abs() < 0.08 {
                    c = [150.0, 170.0, 210.0];
                }
            }
            for k in 0..3 {
                row[i * 3 + k] = c[k].round().clamp(0.0, 255.0) as u8;
            }
        }
    };
    // Once per run, all cores: bands of rows.
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let band = n.div_ceil(threads);
    std::thread::scope(|sc| {
        for (b, chunk) in out.chunks_mut(band * n * 3).enumerate() {
            let paint = &paint;
            sc.spawn(move || {
                for (r, row) in chunk.chunks_mut(n * 3).enumerate() {
                    paint(b * band + r, row);
                }
            });
        }
    });
    soften(&mut out, n);
    // Packed RGBA (R in the low byte) for the sampler's two-lane arithmetic.
    out.chunks_exact(3)
        .map(|p| p[0] as u32 | (p[1] as u32) << 8 | (p[2] as u32) << 16 | 0xff00_0000)
        .collect()
}

/// Bilinear blend of four packed RGBA texels with 8-bit weights, two
/// channels per 32-bit word (R,B and G,A in 16-bit lanes: 255 x 256 fits).
#[inline]
fn bilerp(t00: u32, t10: u32, t01: u32, t11: u32, wx: u32, wy: u32) -> u32 {
    const M: u32 = 0x00ff_00ff;
    let lerp = |a: u32, b: u32, w: u32| -> u32 {
        let rb = ((a & M) * (256 - w) + (b & M) * w) >> 8 & M;
        let ga = (((a >> 8) & M) * (256 - w) + ((b >> 8) & M) * w) & !M;
        rb | ga
    };
    lerp(lerp(t00, t10, wx), lerp(t01, t11, wx), wy)
}

impl DemoCamera {
    pub fn new(width: u32, height: u32, fps: f64, paced: bool) -> Result<DemoCamera, SourceError> {
        let family =
            apriltag::family("tag36h11").map_err(|e| SourceError::Unsupported(e.to_string()))?;
        let tag = apriltag::tag_modules(&family, MARKER_ID)
            .map_err(|e| SourceError::Unsupported(e.to_string()))?;
        // The table (half a second of both cores) is made in the background
        // while the caller starts up; the first frame waits for it.
        let table = std::sync::Arc::new(std::sync::OnceLock::new());
        {
            let (table, tag) = (table.clone(), tag.clone());
            let (tw, border) = (family.total_width, family.width_at_border);
            std::thread::spawn(move || {
                table.get_or_init(|| make_table(&tag, tw, border));
            });
        }
        Ok(DemoCamera {
            intrinsics: Intrinsics::from_fov(width, height, 60.0),
            fps,
            paced,
            table,
            tag: (tag, family.total_width, family.width_at_border),
            frame: 0,
            start: None,
            slot: 0,
            skipped: 0,
            take_due: None,
            render_s: None,
            format: None,
            still: false,
        })
    }

    /// Delivers frames in a camera's native format (YUYV, NV12, RGB24,
    /// BGR24) like a webcam, or RGBA (None, or MJPEG: decoded frames).
    pub fn with_format(mut self, format: Option<PixelFormat>) -> DemoCamera {
        self.format = format.filter(|f| *f != PixelFormat::Mjpeg);
        self
    }

    /// Holds the camera still (for flicker measurements): the pose and the
    /// exposure of time 0, the sensor noise of each frame.
    pub fn held_still(mut self, still: bool) -> DemoCamera {
        self.still = still;
        self
    }

    /// The frame at index `i` and its true marker pose.
    pub fn render(&self, i: u64) -> Result<(crate::frame::Frame, DMat3, DVec3), SourceError> {
        let t = if self.still { 0.0 } else { i as f64 / self.fps };
        let (r, tr) = camera_pose(t);
        let k = &self.intrinsics;
        let mut frame = crate::frame::Frame::new(k.width, k.height);
        self.draw(&mut frame, &r, tr, t, i);
        Ok((frame, r, tr))
    }

    /// One pass per pixel: its ray meets the table plane (z = 0 of the
    /// marker frame), the (pre-blurred) texture is sampled bilinearly there,
    /// then webcam realism: slowly drifting exposure with a vignette, and
    /// sensor noise (triangular, about 3 steps, plus per-channel jitter).
    fn draw(&self, frame: &mut crate::frame::Frame, r: &DMat3, t: DVec3, time: f64, i: u64) {
        let k = &self.intrinsics;
        let rt = r.transpose();
        let centre = (-(rt * t)).as_vec3();
        let n = TABLE_TEXELS;
        let scale = (n as f64 / (2.0 * TABLE_HALF)) as f32;
        let half = TABLE_HALF as f32;
        let (w, h) = (frame.width as usize, frame.height as usize);
        let tex = &self
            .table
            .get_or_init(|| make_table(&self.tag.0, self.tag.1, self.tag.2))[..];
        let exposure = 1.0 + 0.12 * (0.4 * time).sin() as f32;
        let mut state = i.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        // Vignette as a product of row and column falloffs.
        let fall = |n: usize| -> Vec<f32> {
            let c = n as f32 / 2.0;
            (0..n)
                .map(|k| 1.0 - 0.2 * ((k as f32 - c) / c).powi(2))
                .collect()
        };
        let (gx, gy) = (fall(w), fall(h));
        // The ray direction is affine in u along a row: d = d0 + u du.
        let du = (rt * DVec3::new(1.0 / k.fx, 0.0, 0.0)).as_vec3();
        for ((v, row), gyy) in frame.rgba.chunks_mut(w * 4).enumerate().zip(&gy) {
            let d0 = (rt * DVec3::new(-k.cx / k.fx, (v as f64 - k.cy) / k.fy, 1.0)).as_vec3();
            for ((u, p), gxx) in row.chunks_exact_mut(4).enumerate().zip(&gx) {
                let d = d0 + du * u as f32;
                let c = if d.z >= -1e-6 {
                    // Above the horizon: a dim wall.
                    [120.0, 118.0, 110.0]
                } else {
                    let s = -centre.z / d.z;
                    let (x, y) = (centre.x + s * d.x, centre.y + s * d.y);
                    let (fx, fy) = ((x + half) * scale - 0.5, (half - y) * scale - 0.5);
                    if fx >= 0.0 && fy >= 0.0 && fx < (n - 1) as f32 && fy < (n - 1) as f32 {
                        // 8 fractional bits of position.
                        let (qx, qy) = ((fx * 256.0) as u32, (fy * 256.0) as u32);
                        let i0 = (qy >> 8) as usize * n + (qx >> 8) as usize;
                        let (a, b) = (&tex[i0..i0 + 2], &tex[i0 + n..i0 + n + 2]);
                        let t = bilerp(a[0], a[1], b[0], b[1], qx & 0xff, qy & 0xff);
                        [
                            (t & 0xff) as f32,
                            (t >> 8 & 0xff) as f32,
                            (t >> 16 & 0xff) as f32,
                        ]
                    } else {
                        wood(x as f64, y as f64)
                    }
                };
                // xorshift: two uniform bytes make a triangular noise value,
                // the next bits give each channel its own jitter.
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                let noise = ((state & 0xff) + ((state >> 8) & 0xff)) as f32 * (4.0 / 255.0) - 4.0;
                let gain = exposure * gyy * gxx;
                for k in 0..3 {
                    let jitter = ((state >> (16 + 4 * k)) & 0x3) as f32 - 1.5;
                    p[k] = (c[k] * gain + noise + jitter).clamp(0.0, 255.0) as u8;
                }
                p[3] = 255;
            }
        }
    }
}

/// [1 2 1] both ways over an RGB texture: the lens' slight blur, applied
/// once to the table instead of to every frame.
fn soften(tex: &mut [u8], n: usize) {
    let mut tmp = vec![0u16; tex.len()];
    for (src, dst) in tex.chunks_exact(n * 3).zip(tmp.chunks_exact_mut(n * 3)) {
        for x in 0..n {
            let (l, r) = (x.saturating_sub(1), (x + 1).min(n - 1));
            for k in 0..3 {
                dst[x * 3 + k] =
                    src[l * 3 + k] as u16 + 2 * src[x * 3 + k] as u16 + src[r * 3 + k] as u16;
            }
        }
    }
    for y in 0..n {
        let (up, mid, dn) = (
            y.saturating_sub(1) * n * 3,
            y * n * 3,
            (y + 1).min(n - 1) * n * 3,
        );
        for j in 0..n * 3 {
            tex[mid + j] = ((tmp[up + j] + 2 * tmp[mid + j] + tmp[dn + j] + 8) / 16) as u8;
        }
    }
}

impl LiveSource for DemoCamera {
    fn name(&self) -> String {
        "demo camera".into()
    }
    fn open(&mut self) -> Result<(), SourceError> {
        self.table
            .get_or_init(|| make_table(&self.tag.0, self.tag.1, self.tag.2));
        self.start.get_or_insert_with(Instant::now);
        Ok(())
    }
    /// Rendering a frame costs a core 8-12 ms at 640x480; on demand the
    /// scene renders what the renderer takes, and the slots it misses show
    /// as dropped frames, as a webcam's would.
    fn on_demand(&self) -> bool {
        true
    }
    /// It stands in for a webcam, whose frames cost the host no CPU.
    fn background(&self) -> bool {
        true
    }
    fn skipped(&self) -> u64 {
        self.skipped
    }
    fn expect_take(&mut self, at: Instant) {
        self.take_due = Some(at);
    }
    fn next(&mut self) -> Result<CapturedFrame, SourceError> {
        if self.paced {
            // A sensor clock: frames on a fixed grid of periods; a slot
            // missed (a stall, a reconnect) is skipped, never made up for
            // with a burst.
            let now = Instant::now();
            let origin = *self.start.get_or_insert(now);
            let period = 1.0 / self.fps;
            let elapsed = now.duration_since(origin).as_secs_f64();
            let mut slot = (self.slot + 1).max((elapsed / period).ceil() as u64);
            if let (Some(take), Some(render)) = (self.take_due.take(), self.render_s) {
                // On demand: the latest slot whose frame is ready before the
                // renderer comes for it, so that it is as fresh as a
                // webcam's newest frame (3 ms to spare).
                let ready = take.saturating_duration_since(origin).as_secs_f64() - render - 0.003;
                slot = slot.max((ready / period).floor() as u64);
            }
            self.skipped += slot - self.slot - 1;
            self.slot = slot;
            let due = origin + Duration::from_secs_f64(self.slot as f64 * period);
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        // Frame n shows the scene at n periods, whatever slots were skipped:
        // sequence n has a known truth (tests compare tracked poses with
        // it); behind a slow renderer the scene moves slower.
        let started = Instant::now();
        let (frame, _, _) = self.render(self.frame)?;
        self.frame += 1;
        let pixels = match self.format.and_then(|f| Some((f, from_rgba(f, &frame)?))) {
            Some((format, data)) => Pixels::Native {
                format,
                width: frame.width,
                height: frame.height,
                data,
            },
            None => Pixels::Rgba(frame),
        };
        let took = started.elapsed().as_secs_f64();
        self.render_s = Some(self.render_s.map_or(took, |r| 0.8 * r + 0.2 * took));
        Ok(CapturedFrame {
            pixels: Arc::new(pixels),
            captured: Instant::now(),
            sequence: self.frame,
            making: (started, Instant::now()),
        })
    }
}

#[cfg(test)]
mod tests {
    /// The table's bytes, hashed (FNV-1a) as the texture was before its
    /// items got bounding discs and the wood its per-column terms: both
    /// skip work, never a painted texel. A deliberate change of the scene
    /// changes this number.
    #[test]
    fn the_table_is_the_one_the_tests_were_made_with() {
        let family = crate::tracking::apriltag::family("tag36h11").unwrap();
        let tag = crate::tracking::apriltag::tag_modules(&family, super::MARKER_ID).unwrap();
        let table = super::make_table(&tag, family.total_width, family.width_at_border);
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for v in &table {
            h = (h ^ *v as u64).wrapping_mul(0x100_0000_01b3);
        }
        assert_eq!(h, 0xcd24_56d5_5d93_8c3a);
    }
}
