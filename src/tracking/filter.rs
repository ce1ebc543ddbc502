//! Temporal pose filtering: the One-Euro filter (Casiez et al. 2012) on
//! translation and on rotation, the latter in the tangent space of the
//! last filtered rotation so that it stays a rotation.
#![forbid(unsafe_code)]

use super::pose::MarkerPose;
use glam::{DMat3, DQuat, DVec3};

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct OneEuroConfig {
    /// Cut-off frequency at rest (Hz): lower removes more jitter.
    pub min_cutoff: f64,
    /// How fast the cut-off rises with speed: higher lags less when moving.
    pub beta: f64,
    /// Cut-off for the speed estimate (Hz).
    pub d_cutoff: f64,
}

impl Default for OneEuroConfig {
    fn default() -> Self {
        // Translation in metres, rotation in radians.
        OneEuroConfig {
            min_cutoff: 1.0,
            beta: 4.0,
            d_cutoff: 1.0,
        }
    }
}

fn alpha(cutoff: f64, dt: f64) -> f64 {
    let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff);
    1.0 / (1.0 + tau / dt)
}

/// One-Euro over a vector quantity given as a displacement from the last
/// filtered value (so it serves translations and rotation vectors alike).
#[derive(Clone, Debug, Default)]
struct Euro {
    speed: f64,
    started: bool,
}

impl Euro {
    /// Returns the fraction of `delta` (new minus filtered) to apply.
    fn step(&mut self, cfg: &OneEuroConfig, delta_len: f64, dt: f64) -> f64 {
        if !self.started {
            self.started = true;
            return 1.0;
        }
        let a_d = alpha(cfg.d_cutoff, dt);
        self.speed += a_d * (delta_len / dt - self.speed);
        alpha(cfg.min_cutoff + cfg.beta * self.speed.abs(), dt)
    }
}

/// Filters one marker's pose over time.
#[derive(Clone, Debug)]
pub struct PoseFilter {
    pub config: OneEuroConfig,
    pub enabled: bool,
    t: Euro,
    r: Euro,
    state: Option<(DQuat, DVec3)>,
}

impl PoseFilter {
    pub fn new(config: OneEuroConfig, enabled: bool) -> PoseFilter {
        PoseFilter {
            config,
            enabled,
            t: Euro::default(),
            r: Euro::default(),
            state: None,
        }
    }

    /// Forgets the history (after the marker was lost).
    pub fn reset(&mut self) {
        self.t = Euro::default();
        self.r = Euro::default();
        self.state = None;
    }

    /// The filtered pose for a new measurement `dt` seconds after the last.
    pub fn update(&mut self, pose: &MarkerPose, dt: f64) -> MarkerPose {
        if !self.enabled {
            return *pose;
        }
        let dt = dt.max(1e-4);
        let q_new = DQuat::from_mat3(&pose.rotation).normalize();
        let (q, t) = match self.state {
            None => (q_new, pose.translation),
            Some((q_f, t_f)) => {
                let dtr = pose.translation - t_f;
                let at = self.t.step(&self.config, dtr.length(), dt);
                let t = t_f + dtr * at;
                // Rotation from the filtered one to the new one, as a rotation vector.
                let mut d = q_f.inverse() * q_new;
                if d.w < 0.0 {
                    d = -d;
                }
                let (axis, angle) = d.to_axis_angle();
                let ar = self.r.step(&self.config, angle, dt);
                let q = (q_f * DQuat::from_axis_angle(axis, angle * ar)).normalize();
                (q, t)
            }
        };
        if self.state.is_none() {
            self.t.step(&self.config, 0.0, dt);
            self.r.step(&self.config, 0.0, dt);
        }
        self.state = Some((q, t));
        MarkerPose {
            rotation: DMat3::from_quat(q),
            translation: t,
            reprojection_error_px: pose.reprojection_error_px,
        }
    }
}
