//! The baseline: Slotine–Li-type adaptive bilateral control in the base frame (docs/model.md §5,
//! after Nuño, Ortega and Basañez 2010) with the skew factorisation, no acceleration
//! measurement and no force sensing.
//!
//! Each side pulls itself toward the other's position along a reference velocity, with
//! `e = x_local − x_remote`:
//!
//! ```text
//! v_r = −λ e,   a_r = −λ (v_local − v_remote),   ε = v_local − v_r = v_local + λ e
//! f   = Y_skew(q, q̇, a_r, v_r) θ̂ − K_d ε
//! θ̂(k+1) = clamp( θ̂(k) − T Γ Y_skewᵀ ε,  theta_min, theta_max )
//! ```
//!
//! `Y_skew θ̂ = M0(θ̂) a_r + C0_skew(θ̂) v_r` is the estimated force that moves the arm along the
//! reference, and `−K_d ε` damps the deviation from it. The skew factorisation (`Ṁ0 − 2 C0_skew`
//! skew-symmetric, task_space.rs) is what the Lyapunov argument of this law needs; it has no
//! `θ3` term, so `θ̂3` never moves. The same law runs on both sides, mirrored by the swap of
//! local and remote.

use nalgebra::{Vector2, Vector3};

use crate::controller::{ControlInputs, Projection, Side};
use crate::gains::ControllerConfig;
use crate::task_space::regressor_skew;

/// One side of the baseline with its estimates.
#[derive(Debug, Clone)]
pub struct Baseline {
    lambda: f64,
    kd: f64,
    gamma: Vector3<f64>,
    period_s: f64,
    projection: Projection,
    theta: Vector3<f64>,
}

impl Baseline {
    /// The baseline with the gains of `config`; both sides are the same law, mirrored.
    pub fn new(config: &ControllerConfig, _side: Side, period_s: f64) -> Self {
        Baseline {
            lambda: config.lambda,
            kd: config.kd,
            gamma: config.gamma.vector(),
            period_s,
            projection: Projection::new(config),
            theta: Vector3::from(config.theta0),
        }
    }

    /// `θ̂(k)`.
    pub fn theta(&self) -> Vector3<f64> {
        self.theta
    }

    /// Resumes from estimates `theta` (a restarted process), projected into the bounds.
    pub fn set_theta(&mut self, theta: Vector3<f64>) {
        self.theta = self.projection.apply(theta);
    }

    /// `f(k) = Y_skew(q, q̇, a_r, v_r) θ̂ - K_d ε`, then `θ̂(k+1) = θ̂(k) - T Γ Y_skewᵀ ε`.
    pub fn command(&mut self, s: &ControlInputs) -> Vector2<f64> {
        let e = s.local.x - s.remote.x; // e_m = x_m - x_s
        let epsilon = s.local.v + e * self.lambda; // ε = v + λ e
        let v_r = -e * self.lambda;
        let a_r = -(s.local.v - s.remote.v) * self.lambda;
        let y = regressor_skew(&s.q, &s.qd, &a_r, &v_r);
        let f = y * self.theta - epsilon * self.kd;
        let step = (y.transpose() * epsilon).component_mul(&self.gamma);
        self.theta = self.projection.apply(self.theta - step * self.period_s);
        f
    }
}
