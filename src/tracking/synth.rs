//! Synthetic marker frames with exact ground truth, for tests and the
//! tracking bench: a tag warped into a natural-looking background by a
//! known pose, then webcam artefacts (blur, noise, lighting, JPEG).
#![forbid(unsafe_code)]

use super::intrinsics::Intrinsics;
use super::pose::marker_corners;
use crate::demo::Rng;
use crate::frame::Frame;
use glam::{DMat3, DVec2, DVec3};
use kornia_apriltag::family::TagFamily;

/// Homography (as rows) mapping the unit square corners (0,0),(1,0),(1,1),(0,1)
/// to `q` (TL, TR, BR, BL).
pub(crate) fn square_to_quad(q: &[[f64; 2]; 4]) -> [[f64; 3]; 3] {
    // Heckbert's closed form.
    let (x0, y0, x1, y1, x2, y2, x3, y3) = (
        q[0][0], q[0][1], q[1][0], q[1][1], q[2][0], q[2][1], q[3][0], q[3][1],
    );
    let (dx1, dx2, dx3) = (x1 - x2, x3 - x2, x0 - x1 + x2 - x3);
    let (dy1, dy2, dy3) = (y1 - y2, y3 - y2, y0 - y1 + y2 - y3);
    let den = dx1 * dy2 - dx2 * dy1;
    let g = (dx3 * dy2 - dx2 * dy3) / den;
    let h = (dx1 * dy3 - dx3 * dy1) / den;
    [
        [x1 - x0 + g * x1, x3 - x0 + h * x3, x0],
        [y1 - y0 + g * y1, y3 - y0 + h * y3, y0],
        [g, h, 1.0],
    ]
}

fn invert3(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let a = DMat3::from_cols(
        DVec3::new(m[0][0], m[1][0], m[2][0]),
        DVec3::new(m[0][1], m[1][1], m[2][1]),
        DVec3::new(m[0][2], m[1][2], m[2][2]),
    )
    .inverse();
    [
        [a.x_axis.x, a.y_axis.x, a.z_axis.x],
        [a.x_axis.y, a.y_axis.y, a.z_axis.y],
        [a.x_axis.z, a.y_axis.z, a.z_axis.z],
    ]
}

/// Warps tag `id` of `fam` into `frame` so that the outer corners of its
/// black border land on `corners` (TL, TR, BR, BL, pixel centres at
/// integers), with `quiet` white modules around it.
pub fn warp_tag(
    frame: &mut Frame,
    fam: &TagFamily,
    id: usize,
    corners: &[[f64; 2]; 4],
    quiet: f64,
) -> Result<(), super::TrackingError> {
    let modules = super::apriltag::tag_modules(fam, id)?;
    let tw = fam.total_width;
    // One pixel per module, white quiet zone around.
    let q = quiet.ceil() as usize;
    let n = tw + 2 * q;
    let mut img = Frame::new(n as u32, n as u32);
    img.rgba.fill(255);
    for y in 0..tw {
        for x in 0..tw {
            if !modules[y * tw + x] {
                img.set_pixel((x + q) as u32, (y + q) as u32, [0, 0, 0, 255]);
            }
        }
    }
    let start = ((tw - fam.width_at_border) / 2 + q) as f64;
    let end = start + fam.width_at_border as f64;
    warp_image(frame, &img, [start, end], corners);
    Ok(())
}

/// Warps `src` (a marker picture, sampled nearest, as printed on paper:
/// white 235, black 20) into `frame`, mapping the square `[lo, hi]^2` of
/// `src` pixel edges onto `corners`; 4x4 supersampling gives the edges
/// their anti-aliasing.
pub fn warp_image(frame: &mut Frame, src: &Frame, square: [f64; 2], corners: &[[f64; 2]; 4]) {
    let h = square_to_quad(corners);
    let hi = invert3(&h);
    let side = square[1] - square[0];
    let (lo_u, hi_u) = (-square[0] / side, (src.width as f64 - square[0]) / side);
    let map = |u: f64, v: f64| {
        let w = h[2][0] * u + h[2][1] * v + h[2][2];
        [
            (h[0][0] * u + h[0][1] * v + h[0][2]) / w,
            (h[1][0] * u + h[1][1] * v + h[1][2]) / w,
        ]
    };
    let ext = [
        map(lo_u, lo_u),
        map(hi_u, lo_u),
        map(hi_u, hi_u),
        map(lo_u, hi_u),
    ];
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in ext {
        x0 = x0.min(p[0]);
        y0 = y0.min(p[1]);
        x1 = x1.max(p[0]);
        y1 = y1.max(p[1]);
    }
    let (w, ht) = (frame.width as i64, frame.height as i64);
    let xs = (x0.floor() as i64 - 1).max(0)..=(x1.ceil() as i64 + 1).min(w - 1);
    let ys = (y0.floor() as i64 - 1).max(0)..=(y1.ceil() as i64 + 1).min(ht - 1);
    const S: usize = 4;
    for y in ys {
        for x in xs.clone() {
            let (mut cover, mut acc) = (0.0, [0.0f64; 3]);
            for sy in 0..S {
                for sx in 0..S {
                    let px = x as f64 + (sx as f64 + 0.5) / S as f64 - 0.5;
                    let py = y as f64 + (sy as f64 + 0.5) / S as f64 - 0.5;
                    let wz = hi[2][0] * px + hi[2][1] * py + hi[2][2];
                    let u = (hi[0][0] * px + hi[0][1] * py + hi[0][2]) / wz;
                    let v = (hi[1][0] * px + hi[1][1] * py + hi[1][2]) / wz;
                    let (mx, my) = (square[0] + u * side, square[0] + v * side);
                    if mx < 0.0 || my < 0.0 || mx >= src.width as f64 || my >= src.height as f64 {
                        continue;
                    }
                    cover += 1.0;
                    let p = src.pixel(mx as u32, my as u32);
                    for k in 0..3 {
                        // Printed paper is not pure white nor the ink pure black.
                        acc[k] += 20.0 + p[k] as f64 * (215.0 / 255.0);
                    }
                }
            }
            if cover == 0.0 {
                continue;
            }
            let n = (S * S) as f64;
            let keep = 1.0 - cover / n;
            let i = (y as usize * frame.width as usize + x as usize) * 4;
            for (dst, a) in frame.rgba[i..i + 3].iter_mut().zip(acc) {
                *dst = (*dst as f64 * keep + a / n).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// Corners of a random pose for a square of side `size` with its image side
/// within `side_px` and tilt up to `max_tilt_deg`, fully inside the frame.
pub fn random_pose(
    k: &Intrinsics,
    size: f64,
    side_px: (f64, f64),
    max_tilt_deg: f64,
    rng: &mut Rng,
) -> Option<(DMat3, DVec3, [[f64; 2]; 4], f64)> {
    for _ in 0..200 {
        let side = side_px.0 + (side_px.1 - side_px.0) * rng.unit() as f64;
        let z = k.fx * size / side;
        let tilt = (max_tilt_deg * rng.unit() as f64).to_radians();
        let tilt_axis = rng.unit() as f64 * std::f64::consts::TAU;
        let spin = rng.unit() as f64 * std::f64::consts::TAU;
        // Facing the camera: marker z towards the camera (camera -z).
        let facing = DMat3::from_rotation_x(std::f64::consts::PI);
        let r = DMat3::from_axis_angle(DVec3::new(tilt_axis.cos(), tilt_axis.sin(), 0.0), tilt)
            * facing
            * DMat3::from_rotation_z(spin);
        let margin = 0.6 * side + 4.0;
        if k.width as f64 <= 2.0 * margin || k.height as f64 <= 2.0 * margin {
            continue;
        }
        let u = margin + (k.width as f64 - 2.0 * margin) * rng.unit() as f64;
        let v = margin + (k.height as f64 - 2.0 * margin) * rng.unit() as f64;
        let t = DVec3::new((u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z);
        let pts = marker_corners(size).map(|p| r * p + t);
        if pts.iter().any(|p| p.z <= 0.1 * z) {
            continue;
        }
        let corners = pts.map(|p| k.project(p));
        let fits = corners.iter().all(|c| {
            c[0] > 2.0 && c[1] > 2.0 && c[0] < k.width as f64 - 3.0 && c[1] < k.height as f64 - 3.0
        });
        if fits {
            return Some((r, t, corners, tilt.to_degrees()));
        }
    }
    None
}

/// Blur, noise, lighting and JPEG as a webcam would add them.
pub fn webcam_artefacts(frame: &mut Frame, rng: &mut Rng) {
    let blur_r = [0, 0, 0, 1, 1, 2][(rng.unit() * 6.0) as usize % 6];
    blur(frame, blur_r);
    noise_and_light(frame, 2.0 + 4.0 * rng.unit(), 0.3 * rng.unit(), rng);
    jpeg(frame, 60 + (rng.unit() * 35.0) as u8);
}

/// Separable box blur of `radius` pixels (0 = none), a motion/defocus stand-in.
pub fn blur(frame: &mut Frame, radius: usize) {
    if radius == 0 {
        return;
    }
    let (w, h) = (frame.width as usize, frame.height as usize);
    let mut tmp = frame.rgba.clone();
    for pass in 0..2 {
        let src = if pass == 0 {
            frame.rgba.clone()
        } else {
            tmp.clone()
        };
        let dst = if pass == 0 { &mut tmp } else { &mut frame.rgba };
        for y in 0..h {
            for x in 0..w {
                for k in 0..3 {
                    let mut s = 0u32;
                    let mut n = 0u32;
                    for d in -(radius as i64)..=radius as i64 {
                        let (xx, yy) = if pass == 0 {
                            (x as i64 + d, y as i64)
                        } else {
                            (x as i64, y as i64 + d)
                        };
                        if xx >= 0 && yy >= 0 && (xx as usize) < w && (yy as usize) < h {
                            s += src[(yy as usize * w + xx as usize) * 4 + k] as u32;
                            n += 1;
                        }
                    }
                    dst[(y * w + x) * 4 + k] = (s / n) as u8;
                }
            }
        }
    }
}

/// Sensor noise (sd in 8-bit steps) and a lighting gradient across the frame.
pub fn noise_and_light(frame: &mut Frame, sd: f32, gradient: f32, rng: &mut Rng) {
    let (w, h) = (frame.width as f32, frame.height as f32);
    let angle = rng.unit() * std::f32::consts::TAU;
    let (ca, sa) = (angle.cos(), angle.sin());
    for y in 0..frame.height {
        for x in 0..frame.width {
            let g =
                1.0 + gradient * (((x as f32 / w - 0.5) * ca + (y as f32 / h - 0.5) * sa) * 2.0);
            let n = rng.normal() * sd;
            let i = (y as usize * frame.width as usize + x as usize) * 4;
            for k in 0..3 {
                frame.rgba[i + k] =
                    (frame.rgba[i + k] as f32 * g + n).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
}

/// JPEG round trip at `quality` (1..100).
pub fn jpeg(frame: &mut Frame, quality: u8) {
    let rgb: Vec<u8> = frame
        .rgba
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    let mut bytes = Vec::new();
    let enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, quality);
    if image::ImageEncoder::write_image(
        enc,
        &rgb,
        frame.width,
        frame.height,
        image::ExtendedColorType::Rgb8,
    )
    .is_err()
    {
        return;
    }
    if let Ok(img) = image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg) {
        frame.rgba = img.to_rgba8().into_raw();
    }
}

/// One synthetic frame and its truth.
pub struct SynthFrame {
    pub frame: Frame,
    /// Ground-truth corners (TL, TR, BR, BL), or None for a marker-free frame.
    pub corners: Option<[[f64; 2]; 4]>,
    pub rotation: DMat3,
    pub translation: DVec3,
    pub side_px: f64,
    pub tilt_deg: f64,
}

/// A random frame: tag `id` of side `size` (metres) at a random pose with
/// its image side within `side_px`, tilt up to `max_tilt_deg`, over the demo
/// scene, with random blur, noise, lighting and JPEG quality.
pub fn random_frame(
    k: &Intrinsics,
    fam: &TagFamily,
    id: usize,
    size: f64,
    side_px: (f64, f64),
    max_tilt_deg: f64,
    seed: u64,
) -> Result<SynthFrame, super::TrackingError> {
    let mut rng = Rng::new(seed);
    let mut frame = crate::demo::scene(k.width, k.height, seed as f32 * 0.37, seed);
    if let Some((r, t, corners, tilt)) = random_pose(k, size, side_px, max_tilt_deg, &mut rng) {
        warp_tag(&mut frame, fam, id, &corners, 1.0)?;
        webcam_artefacts(&mut frame, &mut rng);
        let avg_side = (0..4)
            .map(|i| DVec2::from(corners[i]).distance(DVec2::from(corners[(i + 1) % 4])))
            .sum::<f64>()
            / 4.0;
        return Ok(SynthFrame {
            frame,
            corners: Some(corners),
            rotation: r,
            translation: t,
            side_px: avg_side,
            tilt_deg: tilt,
        });
    }
    Err(super::TrackingError::Invalid(
        "could not place the marker in the frame".into(),
    ))
}

/// A marker-free frame with distractors: dark squares, a checkerboard and
/// text-like strokes, same artefacts.
pub fn distractor_frame(width: u32, height: u32, seed: u64) -> Frame {
    let mut rng = Rng::new(seed ^ 0xd15);
    let mut f = crate::demo::scene(width, height, seed as f32, seed);
    let (w, h) = (width as f32, height as f32);
    let rect = |f: &mut Frame, x0: f32, y0: f32, x1: f32, y1: f32, v: u8| {
        for y in (y0.max(0.0) as u32)..(y1.min(h) as u32) {
            for x in (x0.max(0.0) as u32)..(x1.min(w) as u32) {
                f.set_pixel(x, y, [v, v, v, 255]);
            }
        }
    };
    for _ in 0..4 {
        let s = 20.0 + 60.0 * rng.unit();
        let (x, y) = (rng.unit() * (w - s), rng.unit() * (h - s));
        rect(&mut f, x, y, x + s, y + s, 25);
        rect(
            &mut f,
            x + s * 0.3,
            y + s * 0.3,
            x + s * 0.6,
            y + s * 0.55,
            230,
        );
    }
    let (cx, cy, cs) = (rng.unit() * (w - 120.0), rng.unit() * (h - 120.0), 15.0);
    for j in 0..8 {
        for i in 0..8 {
            let v = if (i + j) % 2 == 0 { 20 } else { 235 };
            rect(
                &mut f,
                cx + i as f32 * cs,
                cy + j as f32 * cs,
                cx + (i + 1) as f32 * cs,
                cy + (j + 1) as f32 * cs,
                v,
            );
        }
    }
    for line in 0..5 {
        let y = rng.unit() * (h - 20.0);
        let mut x = rng.unit() * w * 0.5;
        for _ in 0..12 {
            let cw = 4.0 + 6.0 * rng.unit();
            rect(&mut f, x, y + line as f32, x + 2.0, y + 12.0, 30);
            rect(&mut f, x, y + 5.0, x + cw, y + 7.0, 30);
            x += cw + 3.0;
        }
    }
    blur(&mut f, 1);
    noise_and_light(&mut f, 4.0, 0.2, &mut rng);
    jpeg(&mut f, 75);
    f
}

/// A template-marker test frame: `marker` (its black square at pixels
/// [40, 200], as `template::marker_image(p, 160, 40)` makes it) at a random
/// pose of 20-200 px side and up to 65 degrees tilt over the demo scene,
/// with random blur, noise, lighting gradient and JPEG quality. Seeded.
pub fn template_frame(k: &Intrinsics, marker: &Frame, seed: u64) -> Option<SynthFrame> {
    let mut rng = Rng::new(seed);
    let mut f = crate::demo::scene(k.width, k.height, (seed % 1000) as f32 * 0.37, seed);
    let (r, t, corners, tilt) = random_pose(k, 0.08, (20.0, 200.0), 65.0, &mut rng)?;
    warp_image(&mut f, marker, [40.0, 200.0], &corners);
    webcam_artefacts(&mut f, &mut rng);
    let side = (0..4)
        .map(|i| DVec2::from(corners[i]).distance(DVec2::from(corners[(i + 1) % 4])))
        .sum::<f64>()
        / 4.0;
    Some(SynthFrame {
        frame: f,
        corners: Some(corners),
        rotation: r,
        translation: t,
        side_px: side,
        tilt_deg: tilt,
    })
}

/// Grey level of the printed board at board point (x, y) (metres, board
/// frame), white paper around the tags.
fn board_ink(
    board: &super::board::Board,
    modules: &[Vec<bool>],
    fam: &TagFamily,
    x: f64,
    y: f64,
) -> f64 {
    let (w, h) = board.extent();
    let (gx, gy) = (
        x + w / 2.0 + board.spacing / 2.0,
        h / 2.0 + board.spacing / 2.0 - y,
    );
    let (c, r) = ((gx / board.pitch()).floor(), (gy / board.pitch()).floor());
    if c < 0.0 || r < 0.0 || c >= board.columns as f64 || r >= board.rows as f64 {
        return 1.0;
    }
    let module = board.tag_size / fam.width_at_border as f64;
    let start = (fam.total_width - fam.width_at_border) / 2;
    let mx = (gx - c * board.pitch() - board.spacing / 2.0) / module + start as f64;
    let my = (gy - r * board.pitch() - board.spacing / 2.0) / module + start as f64;
    let tw = fam.total_width as f64;
    if mx < 0.0 || my < 0.0 || mx >= tw || my >= tw {
        return 1.0;
    }
    let m = &modules[r as usize * board.columns + c as usize];
    if m[my as usize * fam.total_width + mx as usize] {
        1.0
    } else {
        0.0
    }
}

/// Draws `board` seen by camera `k` (lens distortion included) at board
/// to camera pose (`r`, `t`) into `frame`: every pixel is traced back
/// through the distortion to the board plane, 3x3 samples a pixel.
pub fn draw_board(
    frame: &mut Frame,
    k: &Intrinsics,
    board: &super::board::Board,
    r: DMat3,
    t: DVec3,
) -> Result<(), super::TrackingError> {
    let fam = super::apriltag::family(&board.family)?;
    let modules = board
        .ids()
        .map(|id| super::apriltag::tag_modules(&fam, id))
        .collect::<Result<Vec<_>, _>>()?;
    // Paper: one pitch beyond the tags.
    let (w, h) = board.extent();
    let pad = board.pitch();
    let (pw, ph) = (w / 2.0 + pad, h / 2.0 + pad);
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for i in 0..=16 {
        for (bx, by) in [
            (-pw + 2.0 * pw * i as f64 / 16.0, ph),
            (-pw + 2.0 * pw * i as f64 / 16.0, -ph),
            (pw, -ph + 2.0 * ph * i as f64 / 16.0),
            (-pw, -ph + 2.0 * ph * i as f64 / 16.0),
        ] {
            let p = r * DVec3::new(bx, by, 0.0) + t;
            if p.z <= 0.0 {
                continue;
            }
            let q = k.project(p);
            x0 = x0.min(q[0]);
            y0 = y0.min(q[1]);
            x1 = x1.max(q[0]);
            y1 = y1.max(q[1]);
        }
    }
    let rt = r.transpose();
    let origin = rt * -t; // camera centre in the board frame
    const S: usize = 3;
    let xs =
        (x0.floor().max(0.0) as u32)..(x1.ceil().min(frame.width as f64 - 1.0).max(0.0) as u32 + 1);
    let ys = (y0.floor().max(0.0) as u32)
        ..(y1.ceil().min(frame.height as f64 - 1.0).max(0.0) as u32 + 1);
    for py in ys {
        for px in xs.clone() {
            let (mut cover, mut acc) = (0usize, 0.0);
            for sy in 0..S {
                for sx in 0..S {
                    let u = px as f64 + (sx as f64 + 0.5) / S as f64 - 0.5;
                    let v = py as f64 + (sy as f64 + 0.5) / S as f64 - 0.5;
                    let (nx, ny) = k.undistort_pixel(u, v);
                    let d = rt * DVec3::new(nx, ny, 1.0);
                    if d.z.abs() < 1e-12 {
                        continue;
                    }
                    let lambda = -origin.z / d.z;
                    if lambda <= 0.0 {
                        continue;
                    }
                    let b = origin + d * lambda;
                    if b.x.abs() > pw || b.y.abs() > ph {
                        continue;
                    }
                    cover += 1;
                    acc += 20.0 + 215.0 * board_ink(board, &modules, &fam, b.x, b.y);
                }
            }
            if cover == 0 {
                continue;
            }
            let n = (S * S) as f64;
            let keep = 1.0 - cover as f64 / n;
            let i = (py as usize * frame.width as usize + px as usize) * 4;
            for dst in &mut frame.rgba[i..i + 3] {
                *dst = (*dst as f64 * keep + acc / n).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    Ok(())
}

/// A random calibration view's pose: the board spanning 40-70% of the
/// frame's width, tilted 10-45 degrees about a random axis, turned up to
/// 30 degrees, wholly inside the frame (distortion included).
pub fn random_board_pose(
    k: &Intrinsics,
    board: &super::board::Board,
    rng: &mut Rng,
) -> Option<(DMat3, DVec3)> {
    let (w, h) = board.extent();
    for _ in 0..500 {
        let frac = 0.4 + 0.3 * rng.unit() as f64;
        let z = k.fx * w / (frac * k.width as f64);
        let tilt = (10.0 + 35.0 * rng.unit() as f64).to_radians();
        let axis = rng.unit() as f64 * std::f64::consts::TAU;
        let spin = ((rng.unit() as f64 - 0.5) * 60.0).to_radians();
        let facing = DMat3::from_rotation_x(std::f64::consts::PI);
        let r = DMat3::from_axis_angle(DVec3::new(axis.cos(), axis.sin(), 0.0), tilt)
            * facing
            * DMat3::from_rotation_z(spin);
        let (sx, sy) = (rng.unit() as f64 - 0.5, rng.unit() as f64 - 0.5);
        let t = DVec3::new(
            sx * 0.5 * z * k.width as f64 / k.fx,
            sy * 0.5 * z * k.height as f64 / k.fy,
            z,
        );
        let margin = board.pitch();
        let inside = [(-1.0, 1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)]
            .iter()
            .all(|(a, b)| {
                let p = r * DVec3::new(a * (w / 2.0 + margin), b * (h / 2.0 + margin), 0.0) + t;
                let q = k.project(p);
                p.z > 0.0
                    && q[0] > 4.0
                    && q[1] > 4.0
                    && q[0] < k.width as f64 - 5.0
                    && q[1] < k.height as f64 - 5.0
            });
        if inside {
            return Some((r, t));
        }
    }
    None
}

/// A calibration view of `board` through camera `k` (with its
/// distortion) over the demo scene, with sensor noise of
/// `noise_sd` steps. Seeded.
pub fn board_view(
    k: &Intrinsics,
    board: &super::board::Board,
    noise_sd: f32,
    seed: u64,
) -> Result<(Frame, DMat3, DVec3), super::TrackingError> {
    let mut rng = Rng::new(seed);
    let (r, t) = random_board_pose(k, board, &mut rng).ok_or_else(|| {
        super::TrackingError::Invalid("the board does not fit in the frame".into())
    })?;
    let mut f = crate::demo::scene(k.width, k.height, (seed % 1000) as f32 * 0.37, seed);
    draw_board(&mut f, k, board, r, t)?;
    noise_and_light(&mut f, noise_sd, 0.1 * rng.unit(), &mut rng);
    Ok((f, r, t))
}
