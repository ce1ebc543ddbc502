//! Camera pose from a square marker's four corners: both planar solutions
//! by IPPE (Collins and Bartoli 2014), each refined by Gauss-Newton on the
//! reprojection error, the ambiguity resolved by reprojection error and,
//! where that is close, by the previous frame's rotation.
#![forbid(unsafe_code)]

use super::intrinsics::Intrinsics;
use glam::{DMat3, DMat4, DQuat, DVec2, DVec3, DVec4};

/// Marker to camera: `X_cam = rotation * X_marker + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerPose {
    pub rotation: DMat3,
    pub translation: DVec3,
    /// RMS reprojection error of the four corners, pixels.
    pub reprojection_error_px: f64,
}

/// Corners of a marker of side `size` in the marker frame: TL, TR, BR, BL
/// (x right, y up, z towards the viewer).
pub fn marker_corners(size: f64) -> [DVec3; 4] {
    let h = size / 2.0;
    [
        DVec3::new(-h, h, 0.0),
        DVec3::new(h, h, 0.0),
        DVec3::new(h, -h, 0.0),
        DVec3::new(-h, -h, 0.0),
    ]
}

/// Solves the 8x8 system for the homography mapping `src` to `dst` (h33 = 1).
fn homography(src: &[DVec2; 4], dst: &[DVec2; 4]) -> Option<DMat3> {
    let mut a = [[0.0f64; 8]; 8];
    let mut rhs = [0.0f64; 8];
    for i in 0..4 {
        let (x, y, u, v) = (src[i].x, src[i].y, dst[i].x, dst[i].y);
        a[2 * i] = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y];
        a[2 * i + 1] = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y];
        rhs[2 * i] = u;
        rhs[2 * i + 1] = v;
    }
    let h = solve_linear(a, rhs)?;
    Some(DMat3::from_cols(
        DVec3::new(h[0], h[3], h[6]),
        DVec3::new(h[1], h[4], h[7]),
        DVec3::new(h[2], h[5], 1.0),
    ))
}

/// Gauss-Jordan elimination with partial pivoting (small dense systems).
#[allow(clippy::needless_range_loop)] // index loops read best for row operations
fn solve_linear<const N: usize>(mut a: [[f64; N]; N], mut b: [f64; N]) -> Option<[f64; N]> {
    for c in 0..N {
        let p = (c..N).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[p][c].abs() < 1e-18 {
            return None;
        }
        a.swap(c, p);
        b.swap(c, p);
        for r in 0..N {
            if r != c {
                let f = a[r][c] / a[c][c];
                for k in c..N {
                    a[r][k] -= f * a[c][k];
                }
                b[r] -= f * b[c];
            }
        }
    }
    Some(std::array::from_fn(|i| b[i] / a[i][i]))
}

/// The rotation taking +z to the unit vector `w`.
fn rotate_z_to(w: DVec3) -> DMat3 {
    let axis = DVec3::Z.cross(w);
    let s = axis.length();
    if s < 1e-12 {
        return DMat3::IDENTITY;
    }
    DMat3::from_axis_angle(axis / s, s.atan2(w.z))
}

/// Least-squares translation for a rotation (normalized image points).
fn translation_for(r: &DMat3, model: &[DVec3; 4], image: &[DVec2; 4]) -> DVec3 {
    // u (r3.X + tz) = r1.X + tx  ->  tx - u tz = u r3.X - r1.X; same for v.
    let mut ata = DMat3::ZERO;
    let mut atb = DVec3::ZERO;
    for i in 0..4 {
        let x = *r * model[i];
        for (row, rhs) in [
            (DVec3::new(1.0, 0.0, -image[i].x), image[i].x * x.z - x.x),
            (DVec3::new(0.0, 1.0, -image[i].y), image[i].y * x.z - x.y),
        ] {
            ata += DMat3::from_cols(row * row.x, row * row.y, row * row.z);
            atb += row * rhs;
        }
    }
    ata.inverse() * atb
}

/// Both IPPE solutions (rotation, translation) for the marker corners in
/// normalized image coordinates.
pub fn ippe(model: &[DVec3; 4], image: &[DVec2; 4]) -> Option<[(DMat3, DVec3); 2]> {
    let plane: [DVec2; 4] = std::array::from_fn(|i| model[i].truncate());
    let h = homography(&plane, image)?;
    // Jacobian of the homography at the model origin and the origin's image.
    let (h00, h01, h02) = (h.x_axis.x, h.y_axis.x, h.z_axis.x);
    let (h10, h11, h12) = (h.x_axis.y, h.y_axis.y, h.z_axis.y);
    let (h20, h21) = (h.x_axis.z, h.y_axis.z);
    let (p, q) = (h02, h12);
    let j = [
        [h00 - h20 * p, h01 - h21 * p],
        [h10 - h20 * q, h11 - h21 * q],
    ];
    // Rv takes +z to the ray through the origin's image.
    let rv = rotate_z_to(DVec3::new(p, q, 1.0).normalize());
    let col = |c: usize| match c {
        0 => rv.x_axis,
        1 => rv.y_axis,
        _ => rv.z_axis,
    };
    // B = ([I | -v] Rv)[:, 0..2]
    let b = [
        [col(0).x - p * col(0).z, col(1).x - p * col(1).z],
        [col(0).y - q * col(0).z, col(1).y - q * col(1).z],
    ];
    let det = b[0][0] * b[1][1] - b[0][1] * b[1][0];
    if det.abs() < 1e-15 {
        return None;
    }
    let bi = [
        [b[1][1] / det, -b[0][1] / det],
        [-b[1][0] / det, b[0][0] / det],
    ];
    let a = [
        [
            bi[0][0] * j[0][0] + bi[0][1] * j[1][0],
            bi[0][0] * j[0][1] + bi[0][1] * j[1][1],
        ],
        [
            bi[1][0] * j[0][0] + bi[1][1] * j[1][0],
            bi[1][0] * j[0][1] + bi[1][1] * j[1][1],
        ],
    ];
    // Largest singular value of A.
    let s00 = a[0][0] * a[0][0] + a[0][1] * a[0][1];
    let s01 = a[0][0] * a[1][0] + a[0][1] * a[1][1];
    let s11 = a[1][0] * a[1][0] + a[1][1] * a[1][1];
    let gamma = (0.5 * (s00 + s11 + ((s00 - s11).powi(2) + 4.0 * s01 * s01).sqrt())).sqrt();
    if gamma < 1e-12 {
        return None;
    }
    let r = [
        [a[0][0] / gamma, a[0][1] / gamma],
        [a[1][0] / gamma, a[1][1] / gamma],
    ];
    let b0 = (1.0 - r[0][0] * r[0][0] - r[1][0] * r[1][0])
        .max(0.0)
        .sqrt();
    let mut b1 = (1.0 - r[0][1] * r[0][1] - r[1][1] * r[1][1])
        .max(0.0)
        .sqrt();
    // The two columns must be orthogonal: b0 b1 = -(r00 r01 + r10 r11).
    if -(r[0][0] * r[0][1] + r[1][0] * r[1][1]) < 0.0 {
        b1 = -b1;
    }
    let solution = |sign: f64| {
        let c0 = DVec3::new(r[0][0], r[1][0], sign * b0);
        let c1 = DVec3::new(r[0][1], r[1][1], sign * b1);
        let rot = rv * DMat3::from_cols(c0, c1, c0.cross(c1));
        (rot, translation_for(&rot, model, image))
    };
    Some([solution(1.0), solution(-1.0)])
}

fn reprojection_rms(
    k: &Intrinsics,
    r: &DMat3,
    t: DVec3,
    model: &[DVec3],
    pixels: &[[f64; 2]],
) -> f64 {
    let mut s = 0.0;
    for (x, u) in model.iter().zip(pixels) {
        let p = k.project(*r * *x + t);
        s += (p[0] - u[0]).powi(2) + (p[1] - u[1]).powi(2);
    }
    (s / model.len().max(1) as f64).sqrt()
}

/// Gauss-Newton (Levenberg-Marquardt damped) refinement of a pose on the
/// pixel reprojection error, with numeric derivatives.
fn refine(
    k: &Intrinsics,
    mut r: DMat3,
    mut t: DVec3,
    model: &[DVec3],
    pixels: &[[f64; 2]],
) -> (DMat3, DVec3) {
    let residuals = |r: &DMat3, t: DVec3| -> Vec<f64> {
        let mut out = Vec::with_capacity(2 * model.len());
        for (x, u) in model.iter().zip(pixels) {
            let p = k.project(*r * *x + t);
            out.push(p[0] - u[0]);
            out.push(p[1] - u[1]);
        }
        out
    };
    let apply = |r: &DMat3, t: DVec3, d: &[f64; 6]| -> (DMat3, DVec3) {
        let w = DVec3::new(d[0], d[1], d[2]);
        let dr = if w.length() > 0.0 {
            DMat3::from_axis_angle(w.normalize(), w.length())
        } else {
            DMat3::IDENTITY
        };
        (dr * *r, t + DVec3::new(d[3], d[4], d[5]))
    };
    let mut lambda = 1e-3;
    let mut res = residuals(&r, t);
    let mut cost: f64 = res.iter().map(|x| x * x).sum();
    for _ in 0..20 {
        let mut jac = vec![[0.0f64; 6]; res.len()];
        for p in 0..6 {
            let mut d = [0.0; 6];
            let step = if p < 3 {
                1e-6
            } else {
                1e-6 * t.length().max(1e-3)
            };
            d[p] = step;
            let (r2, t2) = apply(&r, t, &d);
            let res2 = residuals(&r2, t2);
            for (row, (a, b)) in jac.iter_mut().zip(res2.iter().zip(&res)) {
                row[p] = (a - b) / step;
            }
        }
        let mut jtj = [[0.0f64; 6]; 6];
        let mut jtr = [0.0f64; 6];
        for (row, r) in jac.iter().zip(&res) {
            for a in 0..6 {
                jtr[a] += row[a] * r;
                for b in 0..6 {
                    jtj[a][b] += row[a] * row[b];
                }
            }
        }
        for (a, row) in jtj.iter_mut().enumerate() {
            row[a] *= 1.0 + lambda;
        }
        let Some(delta) = solve_linear(jtj, jtr) else {
            break;
        };
        let step: [f64; 6] = std::array::from_fn(|i| -delta[i]);
        let (r2, t2) = apply(&r, t, &step);
        let res2 = residuals(&r2, t2);
        let cost2: f64 = res2.iter().map(|x| x * x).sum();
        if cost2 < cost {
            let done = cost - cost2 < 1e-12 * cost.max(1e-12);
            (r, t, res, cost) = (r2, t2, res2, cost2);
            lambda = (lambda * 0.3).max(1e-9);
            if done {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e6 {
                break;
            }
        }
    }
    // Re-orthonormalise against drift.
    let q = DQuat::from_mat3(&r).normalize();
    (DMat3::from_quat(q), t)
}

/// Both refined solutions, best first.
pub fn solve_both(k: &Intrinsics, size: f64, pixels: &[[f64; 2]; 4]) -> Option<[MarkerPose; 2]> {
    let model = marker_corners(size);
    let image: [DVec2; 4] = std::array::from_fn(|i| {
        let (x, y) = k.undistort_pixel(pixels[i][0], pixels[i][1]);
        DVec2::new(x, y)
    });
    let sols = ippe(&model, &image)?;
    let mut out = sols.map(|(r, t)| {
        let (r, t) = refine(k, r, t, &model, pixels);
        MarkerPose {
            rotation: r,
            translation: t,
            reprojection_error_px: reprojection_rms(k, &r, t, &model, pixels),
        }
    });
    if out
        .iter()
        .any(|p| !p.translation.is_finite() || p.translation.z <= 0.0)
    {
        // A solution behind the camera is not a solution.
        out.sort_by_key(|p| (p.translation.z <= 0.0) as u8);
    } else {
        out.sort_by(|a, b| a.reprojection_error_px.total_cmp(&b.reprojection_error_px));
    }
    if out[0].translation.z <= 0.0 || !out[0].translation.is_finite() {
        return None;
    }
    Some(out)
}

/// Angle between two rotations, radians.
pub fn rotation_angle(a: &DMat3, b: &DMat3) -> f64 {
    let r = a.transpose() * *b;
    ((r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0) * 0.5)
        .clamp(-1.0, 1.0)
        .acos()
}

/// The pose for these corners. Where both solutions explain the corners
/// about equally well (a small or distant marker seen nearly head-on), the
/// one closer to `previous` wins, so the pose does not flip between frames.
pub fn solve(
    k: &Intrinsics,
    size: f64,
    pixels: &[[f64; 2]; 4],
    previous: Option<&MarkerPose>,
) -> Option<MarkerPose> {
    let [best, other] = solve_both(k, size, pixels)?;
    let ambiguous = other.translation.z > 0.0
        && other.reprojection_error_px < 1.5 * best.reprojection_error_px + 0.2;
    match previous {
        Some(prev) if ambiguous => {
            if rotation_angle(&prev.rotation, &other.rotation)
                < rotation_angle(&prev.rotation, &best.rotation)
            {
                Some(other)
            } else {
                Some(best)
            }
        }
        _ => Some(best),
    }
}

/// The renderer's view matrix (marker space to GL eye space: looking down
/// -z, y up) for a pose in OpenCV's camera frame (y down, looking down +z).
pub fn view_matrix(pose: &MarkerPose) -> DMat4 {
    let flip = DMat4::from_cols(DVec4::X, -DVec4::Y, -DVec4::Z, DVec4::W);
    let r = pose.rotation;
    let m = DMat4::from_cols(
        r.x_axis.extend(0.0),
        r.y_axis.extend(0.0),
        r.z_axis.extend(0.0),
        pose.translation.extend(1.0),
    );
    flip * m
}

/// One pose from many points of one plane (a board's visible tags: all
/// their corners in one refinement). Starts from the plane's homography
/// and from both IPPE solutions of the largest tag (`quads` indexes the
/// points four at a time), keeps the best refined one, and where two
/// explain the points about equally well, the one nearer `previous`.
pub fn solve_plane(
    k: &Intrinsics,
    model: &[DVec3],
    pixels: &[[f64; 2]],
    previous: Option<&MarkerPose>,
) -> Option<MarkerPose> {
    if model.len() < 4 || model.len() != pixels.len() || !model.len().is_multiple_of(4) {
        return None;
    }
    let image: Vec<DVec2> = pixels
        .iter()
        .map(|p| {
            let (x, y) = k.undistort_pixel(p[0], p[1]);
            DVec2::new(x, y)
        })
        .collect();
    let mut starts = Vec::new();
    let plane: Vec<DVec2> = model.iter().map(|p| p.truncate()).collect();
    if let Some(h) = super::linalg::homography(&plane, &image) {
        starts.push(super::linalg::pose_from_homography(&h));
    }
    let area = |q: usize| {
        let p = &pixels[4 * q..4 * q + 4];
        0.5 * (0..4)
            .map(|i| p[i][0] * p[(i + 1) % 4][1] - p[(i + 1) % 4][0] * p[i][1])
            .sum::<f64>()
            .abs()
    };
    if let Some(big) = (0..model.len() / 4).max_by(|&a, &b| area(a).total_cmp(&area(b))) {
        let m: [DVec3; 4] = std::array::from_fn(|i| model[4 * big + i]);
        let im: [DVec2; 4] = std::array::from_fn(|i| image[4 * big + i]);
        // IPPE wants the tag's own frame: shift to its centre.
        let o = m.iter().copied().sum::<DVec3>() / 4.0;
        let local = m.map(|p| p - o);
        if let Some(sols) = ippe(&local, &im) {
            starts.extend(sols.map(|(r, t)| (r, t - r * o)));
        }
    }
    let mut sols: Vec<MarkerPose> = starts
        .into_iter()
        .map(|(r, t)| {
            let (r, t) = refine(k, r, t, model, pixels);
            MarkerPose {
                rotation: r,
                translation: t,
                reprojection_error_px: reprojection_rms(k, &r, t, model, pixels),
            }
        })
        .filter(|p| p.translation.is_finite() && p.translation.z > 0.0)
        .collect();
    sols.sort_by(|a, b| a.reprojection_error_px.total_cmp(&b.reprojection_error_px));
    let best = *sols.first()?;
    // A different solution (not the same one reached twice) as good as the best.
    let rival = sols.iter().find(|p| {
        rotation_angle(&p.rotation, &best.rotation) > 0.05
            && p.reprojection_error_px < 1.5 * best.reprojection_error_px + 0.2
    });
    match (previous, rival) {
        (Some(prev), Some(other))
            if rotation_angle(&prev.rotation, &other.rotation)
                < rotation_angle(&prev.rotation, &best.rotation) =>
        {
            Some(*other)
        }
        _ => Some(best),
    }
}
