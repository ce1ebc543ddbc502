//! Camera calibration from views of a planar board: Zhang's closed form
//! from the views' homographies, then Levenberg-Marquardt over the
//! intrinsics, the distortion (k1, k2, p1, p2, k3, OpenCV's model and
//! order) and every view's pose, on the pixel reprojection error. What
//! OpenCV's `calibrateCamera` does with its default flags.
#![forbid(unsafe_code)]

use super::intrinsics::Intrinsics;
use super::linalg;
use super::TrackingError;
use glam::{DMat3, DVec2, DVec3};

/// One view: board points (board frame, z = 0) and where they were seen.
#[derive(Clone, Debug)]
pub struct View {
    pub name: String,
    pub object: Vec<DVec3>,
    pub image: Vec<[f64; 2]>,
}

#[derive(Clone, Debug)]
pub struct Calibration {
    pub intrinsics: Intrinsics,
    /// sqrt(mean squared point distance) over all points, pixels
    /// (`calibrateCamera`'s return value).
    pub rms_px: f64,
    pub per_view_rms_px: Vec<f64>,
    /// Standard deviations of fx, fy, cx, cy, k1, k2, p1, p2, k3.
    pub std_dev: [f64; 9],
    /// Board to camera per view.
    pub poses: Vec<(DMat3, DVec3)>,
    pub iterations: usize,
}

/// Fewest views accepted (Zhang needs three for five unknowns; more make it
/// well conditioned).
pub const MIN_VIEWS: usize = 3;
/// Fewest points in a view (two tags).
pub const MIN_POINTS: usize = 8;
/// Views at the most (the normal equations are dense in the poses).
pub const MAX_VIEWS: usize = 200;
/// Tilt below which a view adds nothing about the focal length.
const FRONTAL_DEG: f64 = 10.0;

fn invalid(m: String) -> TrackingError {
    TrackingError::Invalid(m)
}

/// Calibrates a `width` x `height` camera from the views.
pub fn calibrate(views: &[View], width: u32, height: u32) -> Result<Calibration, TrackingError> {
    let usable: Vec<&View> = views
        .iter()
        .filter(|v| v.object.len() >= MIN_POINTS)
        .collect();
    if usable.len() < MIN_VIEWS {
        let few: Vec<String> = views
            .iter()
            .filter(|v| v.object.len() < MIN_POINTS)
            .take(8)
            .map(|v| format!("{} ({} points)", v.name, v.object.len()))
            .collect();
        return Err(invalid(format!(
            "too few views: the board was found in {} of {} (at least {MIN_VIEWS} views of two or more tags are needed; more, at several tilts, give a better calibration){}",
            usable.len(),
            views.len(),
            if few.is_empty() {
                String::new()
            } else {
                format!("; not enough of the board in {}", few.join(", "))
            }
        )));
    }
    if usable.len() > MAX_VIEWS {
        return Err(invalid(format!(
            "{} views: at most {MAX_VIEWS} (pick fewer, varied ones)",
            usable.len()
        )));
    }
    let homographies = usable
        .iter()
        .map(|v| {
            let src: Vec<DVec2> = v.object.iter().map(|p| p.truncate()).collect();
            let dst: Vec<DVec2> = v.image.iter().map(|p| DVec2::from(*p)).collect();
            linalg::homography(&src, &dst)
                .ok_or_else(|| invalid(format!("{}: the board's points are degenerate", v.name)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut k = zhang(&homographies, width, height)
        .unwrap_or_else(|| centred_focal(&homographies, width, height));
    let mut poses: Vec<(DMat3, DVec3)> = homographies.iter().map(|h| extrinsics(&k, h)).collect();
    let tilts: Vec<f64> = poses
        .iter()
        .map(|(r, t)| {
            r.z_axis
                .dot(-t.normalize())
                .clamp(-1.0, 1.0)
                .acos()
                .to_degrees()
        })
        .collect();
    let max_tilt = tilts.iter().copied().fold(0.0, f64::max);
    if max_tilt < FRONTAL_DEG {
        return Err(invalid(format!(
            "all {} views face the camera square-on (largest tilt {max_tilt:.1} degrees): the focal length cannot be told from the distance; tilt the board 20 to 45 degrees, about different axes, in several views",
            usable.len()
        )));
    }
    let (iterations, cost, jtj) = levenberg_marquardt(&usable, &mut k, &mut poses);
    let n_points: usize = usable.iter().map(|v| v.object.len()).sum();
    let per_view_rms_px: Vec<f64> = usable
        .iter()
        .zip(&poses)
        .map(|(v, p)| (view_cost(&k, p, v) / v.object.len() as f64).sqrt())
        .collect();
    let dof = (2 * n_points).saturating_sub(9 + 6 * usable.len()).max(1);
    let sigma2 = cost / dof as f64;
    let std_dev = covariance_diag(&jtj, 9 + 6 * usable.len())
        .map(|d| std::array::from_fn(|i| (d[i] * sigma2).max(0.0).sqrt()))
        .unwrap_or([f64::INFINITY; 9]);
    if !(k.fx > 0.0 && k.fy > 0.0 && k.fx.is_finite() && k.fy.is_finite()) {
        return Err(invalid(
            "the optimisation did not converge to a camera (negative or infinite focal length); take views that show the board larger and tilted".into(),
        ));
    }
    if std_dev[0] > 0.05 * k.fx || std_dev[1] > 0.05 * k.fy {
        return Err(invalid(format!(
            "the views do not pin the focal length down (fx {:.1} +- {:.1} px); take more views, tilted about different axes, the board filling more of the frame",
            k.fx, std_dev[0]
        )));
    }
    Ok(Calibration {
        intrinsics: k,
        rms_px: (cost / n_points as f64).sqrt(),
        per_view_rms_px,
        std_dev,
        poses,
        iterations,
    })
}

/// Zhang's closed form for fx, fy, cx, cy (skew fixed at zero); None where
/// the views leave it undetermined or give no camera.
fn zhang(hs: &[DMat3], width: u32, height: u32) -> Option<Intrinsics> {
    if hs.len() < 3 {
        return None;
    }
    let v = |h: &DMat3, i: usize, j: usize| -> [f64; 6] {
        let (a, b) = (h.col(i), h.col(j));
        [
            a.x * b.x,
            a.x * b.y + a.y * b.x,
            a.y * b.y,
            a.z * b.x + a.x * b.z,
            a.z * b.y + a.y * b.z,
            a.z * b.z,
        ]
    };
    let mut m = vec![0.0; 36];
    let add = |m: &mut [f64], r: [f64; 6], w: f64| {
        for i in 0..6 {
            for j in 0..6 {
                m[i * 6 + j] += w * r[i] * r[j];
            }
        }
    };
    // Pixels scaled to about [-1, 1] around the centre, so that the six
    // entries of B have similar magnitudes.
    let (sc, ox, oy) = (
        width.max(height) as f64 / 2.0,
        width as f64 / 2.0,
        height as f64 / 2.0,
    );
    let norm = DMat3::from_cols(
        DVec3::new(1.0 / sc, 0.0, 0.0),
        DVec3::new(0.0, 1.0 / sc, 0.0),
        DVec3::new(-ox / sc, -oy / sc, 1.0),
    );
    for h in hs {
        // Condition each homography to unit scale so no view dominates.
        let h = norm * *h;
        let h = h * (1.0 / h.col(0).length().max(1e-300));
        add(&mut m, v(&h, 0, 1), 1.0);
        let (a, b) = (v(&h, 0, 0), v(&h, 1, 1));
        add(&mut m, std::array::from_fn(|i| a[i] - b[i]), 1.0);
    }
    // Zero skew as a strong extra equation (B12 = 0).
    let scale = m.iter().map(|x| x.abs()).fold(0.0, f64::max);
    add(&mut m, [0.0, 1.0, 0.0, 0.0, 0.0, 0.0], scale * 10.0);
    let b = linalg::smallest_eigenvector(m, 6);
    let (b11, b12, b22, b13, b23, b33) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    let den = b11 * b22 - b12 * b12;
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / den).sqrt();
    let u0 = -b13 * alpha * alpha / lambda;
    let (fx, fy, cx, cy) = (alpha * sc, beta * sc, u0 * sc + ox, v0 * sc + oy);
    let ok = [fx, fy, cx, cy].iter().all(|x| x.is_finite())
        && fx > 0.0
        && fy > 0.0
        && (0.0..width as f64).contains(&cx)
        && (0.0..height as f64).contains(&cy)
        && (fx / fy).max(fy / fx) < 3.0;
    ok.then_some(Intrinsics {
        width,
        height,
        fx,
        fy,
        cx,
        cy,
        distortion: [0.0; 5],
    })
}

/// OpenCV's fallback start: principal point at the centre, fx and fy from
/// the orthogonality constraints in least squares.
fn centred_focal(hs: &[DMat3], width: u32, height: u32) -> Intrinsics {
    let (cx, cy) = ((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0);
    let t = DMat3::from_cols(DVec3::X, DVec3::Y, DVec3::new(-cx, -cy, 1.0));
    let (mut a, mut rhs) = ([[0.0f64; 2]; 2], [0.0f64; 2]);
    for h in hs {
        let h = t * *h;
        let (h1, h2) = (h.col(0), h.col(1));
        for (row, r) in [
            ([h1.x * h2.x, h1.y * h2.y], -h1.z * h2.z),
            (
                [h1.x * h1.x - h2.x * h2.x, h1.y * h1.y - h2.y * h2.y],
                -(h1.z * h1.z - h2.z * h2.z),
            ),
        ] {
            for i in 0..2 {
                for j in 0..2 {
                    a[i][j] += row[i] * row[j];
                }
                rhs[i] += row[i] * r;
            }
        }
    }
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let (ia, ib) = (
        (a[1][1] * rhs[0] - a[0][1] * rhs[1]) / det,
        (a[0][0] * rhs[1] - a[1][0] * rhs[0]) / det,
    );
    // ia = 1/fx^2, ib = 1/fy^2; a guess of 60 degrees where they make none.
    let guess = Intrinsics::from_fov(width, height, super::intrinsics::DEFAULT_HFOV_DEG);
    let f = |x: f64| if x > 0.0 { 1.0 / x.sqrt() } else { guess.fx };
    Intrinsics {
        fx: f(ia),
        fy: f(ib),
        ..guess
    }
}

/// A view's pose from its homography and the camera matrix.
fn extrinsics(k: &Intrinsics, h: &DMat3) -> (DMat3, DVec3) {
    let ki = DMat3::from_cols(
        DVec3::new(k.fx, 0.0, 0.0),
        DVec3::new(0.0, k.fy, 0.0),
        DVec3::new(k.cx, k.cy, 1.0),
    )
    .inverse();
    linalg::pose_from_homography(&(ki * *h))
}

fn camera_of(p: &[f64], width: u32, height: u32) -> Intrinsics {
    Intrinsics {
        width,
        height,
        fx: p[0],
        fy: p[1],
        cx: p[2],
        cy: p[3],
        distortion: [p[4], p[5], p[6], p[7], p[8]],
    }
}

fn view_residuals(k: &Intrinsics, pose: &(DMat3, DVec3), v: &View, out: &mut Vec<f64>) {
    out.clear();
    for (x, u) in v.object.iter().zip(&v.image) {
        let p = pose.0 * *x + pose.1;
        let q = k.project(p);
        out.push(q[0] - u[0]);
        out.push(q[1] - u[1]);
    }
}

fn view_cost(k: &Intrinsics, pose: &(DMat3, DVec3), v: &View) -> f64 {
    let mut r = Vec::new();
    view_residuals(k, pose, v, &mut r);
    r.iter().map(|x| x * x).sum()
}

/// Minimises the total squared reprojection error; returns the iterations,
/// the final cost and J^T J at the optimum (for the covariance).
fn levenberg_marquardt(
    views: &[&View],
    k: &mut Intrinsics,
    poses: &mut [(DMat3, DVec3)],
) -> (usize, f64, Vec<f64>) {
    let (w, h) = (k.width, k.height);
    let n = 9 + 6 * views.len();
    let mut p = vec![0.0; n];
    p[..4].copy_from_slice(&[k.fx, k.fy, k.cx, k.cy]);
    for (i, (r, t)) in poses.iter().enumerate() {
        let rv = linalg::rotation_to_vector(r);
        p[9 + 6 * i..15 + 6 * i].copy_from_slice(&[rv.x, rv.y, rv.z, t.x, t.y, t.z]);
    }
    let pose_of = |p: &[f64], i: usize| {
        let q = &p[9 + 6 * i..15 + 6 * i];
        (
            linalg::rotation_from_vector(DVec3::new(q[0], q[1], q[2])),
            DVec3::new(q[3], q[4], q[5]),
        )
    };
    let cost_of = |p: &[f64]| -> f64 {
        let k = camera_of(p, w, h);
        views
            .iter()
            .enumerate()
            .map(|(i, v)| view_cost(&k, &pose_of(p, i), v))
            .sum()
    };
    let mut cost = cost_of(&p);
    let mut lambda = 1e-3;
    let mut jtj = vec![0.0; n * n];
    let mut iterations = 0;
    for it in 0..200 {
        iterations = it + 1;
        // Normal equations; each residual depends on the 9 camera
        // parameters and its own view's 6.
        jtj.iter_mut().for_each(|x| *x = 0.0);
        let mut jtr = vec![0.0; n];
        let k0 = camera_of(&p, w, h);
        let (mut r0, mut r1) = (Vec::new(), Vec::new());
        for (vi, v) in views.iter().enumerate() {
            let pose = pose_of(&p, vi);
            view_residuals(&k0, &pose, v, &mut r0);
            let cols: Vec<usize> = (0..9).chain(9 + 6 * vi..15 + 6 * vi).collect();
            let mut jac = vec![vec![0.0; r0.len()]; cols.len()];
            for (ci, &c) in cols.iter().enumerate() {
                // Distortion and rotation vectors are O(1) and unitless;
                // focal lengths, centres and translations scale.
                let step = if c < 4 {
                    1e-6 * p[c].abs().max(1.0)
                } else if c < 9 || (c - 9) % 6 < 3 {
                    1e-7
                } else {
                    1e-7 * p[c].abs().max(1e-3)
                };
                let mut q = p.clone();
                q[c] += step;
                view_residuals(&camera_of(&q, w, h), &pose_of(&q, vi), v, &mut r1);
                for (j, (a, b)) in r1.iter().zip(&r0).enumerate() {
                    jac[ci][j] = (a - b) / step;
                }
            }
            for (ai, &a) in cols.iter().enumerate() {
                jtr[a] += jac[ai].iter().zip(&r0).map(|(x, y)| x * y).sum::<f64>();
                for (bi, &b) in cols.iter().enumerate().skip(ai) {
                    let s: f64 = jac[ai].iter().zip(&jac[bi]).map(|(x, y)| x * y).sum();
                    jtj[a * n + b] += s;
                    if a != b {
                        jtj[b * n + a] += s;
                    }
                }
            }
        }
        let mut improved = false;
        while lambda < 1e10 {
            let mut m = jtj.clone();
            for i in 0..n {
                m[i * n + i] += lambda * jtj[i * n + i].max(1e-12);
            }
            let Some(l) = linalg::cholesky(&m, n) else {
                lambda *= 10.0;
                continue;
            };
            let d = linalg::cholesky_solve(&l, n, &jtr);
            let q: Vec<f64> = p.iter().zip(&d).map(|(a, b)| a - b).collect();
            let c = cost_of(&q);
            if c.is_finite() && c < cost {
                let small = cost - c < 1e-12 * cost.max(1e-12);
                p = q;
                cost = c;
                lambda = (lambda * 0.3).max(1e-12);
                improved = !small;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    *k = camera_of(&p, w, h);
    for (i, pose) in poses.iter_mut().enumerate() {
        *pose = pose_of(&p, i);
    }
    (iterations, cost, jtj)
}

/// The first nine diagonal entries of `(J^T J)^-1`.
fn covariance_diag(jtj: &[f64], n: usize) -> Option<[f64; 9]> {
    let l = linalg::cholesky(jtj, n)?;
    let mut out = [0.0; 9];
    for (i, o) in out.iter_mut().enumerate() {
        let mut e = vec![0.0; n];
        e[i] = 1.0;
        *o = linalg::cholesky_solve(&l, n, &e)[i];
    }
    Some(out)
}

impl Calibration {
    /// OpenCV FileStorage YAML, as `calibrateCamera` samples write it:
    /// read back by [`Intrinsics::load`], `track --intrinsics` and
    /// `cv::FileStorage`.
    pub fn to_opencv_yaml(&self, note: &str) -> String {
        let k = &self.intrinsics;
        let d = k.distortion;
        let m = |rows: usize, cols: usize, data: &[f64]| {
            let vals: Vec<String> = data.iter().map(|v| format!("{v:.10e}")).collect();
            format!(
                "!!opencv-matrix\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [ {} ]\n",
                vals.join(", ")
            )
        };
        format!(
            "%YAML:1.0\n---\n# {note}\nimage_width: {}\nimage_height: {}\nnr_of_frames: {}\ncamera_matrix: {}distortion_coefficients: {}avg_reprojection_error: {:.6e}\nper_view_reprojection_errors: {}std_deviations_intrinsics: {}",
            k.width,
            k.height,
            self.poses.len(),
            m(3, 3, &[k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0]),
            m(1, 5, &d),
            self.rms_px,
            m(self.per_view_rms_px.len(), 1, &self.per_view_rms_px),
            m(9, 1, &self.std_dev),
        )
    }
}
