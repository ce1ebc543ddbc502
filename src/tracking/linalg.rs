//! The little dense linear algebra calibration and board poses need:
//! symmetric eigenvectors (Jacobi), Cholesky solves, and the normalized DLT
//! homography. Small matrices, row-major `Vec<f64>`.
#![forbid(unsafe_code)]

use glam::{DMat3, DVec2, DVec3};

/// Eigenvector of the smallest eigenvalue of the symmetric `n` x `n`
/// matrix `a` (cyclic Jacobi; exact enough for n <= 9).
pub fn smallest_eigenvector(mut a: Vec<f64>, n: usize) -> Vec<f64> {
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j] * a[i * n + j])
            .sum();
        let diag: f64 = (0..n).map(|i| a[i * n + i] * a[i * n + i]).sum();
        if off <= 1e-30 * diag.max(1e-300) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq.abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let min = (0..n)
        .min_by(|&i, &j| a[i * n + i].total_cmp(&a[j * n + j]))
        .unwrap_or(0);
    (0..n).map(|k| v[k * n + min]).collect()
}

/// Cholesky factor (lower, row-major) of a symmetric positive definite
/// matrix, or None where it is not.
pub fn cholesky(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut l = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..=i {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            if i == j {
                if s <= 0.0 || !s.is_finite() {
                    return None;
                }
                l[i * n + i] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    Some(l)
}

/// Solves `L L^T x = b` for the factor from [`cholesky`].
pub fn cholesky_solve(l: &[f64], n: usize, b: &[f64]) -> Vec<f64> {
    let mut y = b.to_vec();
    for i in 0..n {
        for k in 0..i {
            y[i] -= l[i * n + k] * y[k];
        }
        y[i] /= l[i * n + i];
    }
    for i in (0..n).rev() {
        for k in i + 1..n {
            y[i] -= l[k * n + i] * y[k];
        }
        y[i] /= l[i * n + i];
    }
    y
}

/// Homography taking `src` to `dst` (least squares over all points),
/// by the DLT on Hartley-normalized points; None for fewer than four
/// points or a degenerate set.
pub fn homography(src: &[DVec2], dst: &[DVec2]) -> Option<DMat3> {
    if src.len() < 4 || src.len() != dst.len() {
        return None;
    }
    let norm = |p: &[DVec2]| {
        let c = p.iter().copied().sum::<DVec2>() / p.len() as f64;
        let d = p.iter().map(|q| q.distance(c)).sum::<f64>() / p.len() as f64;
        let s = if d > 0.0 {
            std::f64::consts::SQRT_2 / d
        } else {
            1.0
        };
        DMat3::from_cols(
            DVec3::new(s, 0.0, 0.0),
            DVec3::new(0.0, s, 0.0),
            DVec3::new(-s * c.x, -s * c.y, 1.0),
        )
    };
    let (ts, td) = (norm(src), norm(dst));
    let mut ata = vec![0.0; 81];
    for (a, b) in src.iter().zip(dst) {
        let p = ts * a.extend(1.0);
        let q = td * b.extend(1.0);
        let rows = [
            [-p.x, -p.y, -1.0, 0.0, 0.0, 0.0, q.x * p.x, q.x * p.y, q.x],
            [0.0, 0.0, 0.0, -p.x, -p.y, -1.0, q.y * p.x, q.y * p.y, q.y],
        ];
        for r in rows {
            for i in 0..9 {
                for j in 0..9 {
                    ata[i * 9 + j] += r[i] * r[j];
                }
            }
        }
    }
    let h = smallest_eigenvector(ata, 9);
    let hn = DMat3::from_cols(
        DVec3::new(h[0], h[3], h[6]),
        DVec3::new(h[1], h[4], h[7]),
        DVec3::new(h[2], h[5], h[8]),
    );
    let m = td.inverse() * hn * ts;
    let s = m.z_axis.z;
    if !m.is_finite() || s.abs() < 1e-300 {
        return None;
    }
    Some(m * (1.0 / s))
}

/// The rotation nearest to `m` (its orthonormal polar factor, by Newton's
/// iteration `(M + M^-T) / 2`).
pub fn nearest_rotation(m: DMat3) -> DMat3 {
    let mut r = m;
    for _ in 0..30 {
        let next = (r + r.inverse().transpose()) * 0.5;
        let done = (next - r)
            .to_cols_array()
            .iter()
            .map(|x| x.abs())
            .sum::<f64>()
            < 1e-15;
        r = next;
        if done {
            break;
        }
    }
    if r.determinant() < 0.0 {
        r = -r;
    }
    r
}

/// The plane-to-camera pose of a homography from plane coordinates to
/// normalized image coordinates (K = I): its columns are r1, r2 and t up to
/// one scale, the sign putting the plane in front of the camera.
pub fn pose_from_homography(h: &DMat3) -> (DMat3, DVec3) {
    let (a, b, c) = (h.x_axis, h.y_axis, h.z_axis);
    let mut s = 2.0 / (a.length() + b.length());
    if c.z * s < 0.0 {
        s = -s;
    }
    let (r1, r2) = (a * s, b * s);
    (
        nearest_rotation(DMat3::from_cols(r1, r2, r1.cross(r2))),
        c * s,
    )
}

/// Rotation of the axis-angle vector `w` (Rodrigues).
pub fn rotation_from_vector(w: DVec3) -> DMat3 {
    let a = w.length();
    if a < 1e-15 {
        return DMat3::IDENTITY;
    }
    DMat3::from_axis_angle(w / a, a)
}

/// Axis-angle vector of a rotation.
pub fn rotation_to_vector(r: &DMat3) -> DVec3 {
    let q = glam::DQuat::from_mat3(r).normalize();
    let (axis, angle) = q.to_axis_angle();
    axis * angle
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_cholesky_and_homography() {
        // diag(3, 1, 2) rotated: smallest eigenvector is the rotated y axis.
        let r = DMat3::from_euler(glam::EulerRot::XYZ, 0.3, -0.7, 1.1);
        let m = r * DMat3::from_diagonal(DVec3::new(3.0, 1.0, 2.0)) * r.transpose();
        let a: Vec<f64> = (0..9).map(|i| m.col(i % 3)[i / 3]).collect();
        let v = smallest_eigenvector(a.clone(), 3);
        let want = r.y_axis;
        assert!((DVec3::new(v[0], v[1], v[2]).dot(want).abs() - 1.0).abs() < 1e-12);
        let l = cholesky(&a, 3).unwrap();
        let x = cholesky_solve(&l, 3, &[1.0, 2.0, 3.0]);
        let back = m * DVec3::new(x[0], x[1], x[2]);
        assert!((back - DVec3::new(1.0, 2.0, 3.0)).length() < 1e-12);
        assert!(cholesky(&[1.0, 2.0, 2.0, 1.0], 2).is_none());
        let h = DMat3::from_cols(
            DVec3::new(1.2, 0.1, 1e-3),
            DVec3::new(-0.2, 0.9, 2e-3),
            DVec3::new(30.0, -4.0, 1.0),
        );
        let src: Vec<DVec2> = (0..12)
            .map(|i| DVec2::new((i % 4) as f64 * 10.0, (i / 4) as f64 * 7.0))
            .collect();
        let dst: Vec<DVec2> = src
            .iter()
            .map(|p| {
                let q = h * p.extend(1.0);
                q.truncate() / q.z
            })
            .collect();
        let e = homography(&src, &dst).unwrap();
        assert!(
            (e - h).to_cols_array().iter().all(|d| d.abs() < 1e-9),
            "{e}"
        );
        let w = DVec3::new(0.2, -0.4, 0.9);
        assert!((rotation_to_vector(&rotation_from_vector(w)) - w).length() < 1e-12);
        let noisy = r + DMat3::from_diagonal(DVec3::splat(1e-3));
        assert!(super::super::pose::rotation_angle(&nearest_rotation(noisy), &r) < 2e-3);
    }
}
