//! The proposed adaptive inverse-dynamics 4-channel controller of Liu & Tavakoli (paper eqs.
//! 5–8; docs/model.md §4).
//!
//! Each side cancels its own dynamics with the estimated model, imposes the remote side's
//! acceleration plus position, velocity and force coupling, and adapts `θ̂` so that the
//! estimated model explains its own measured motion. With `Δx_m = x_m − x_s = −Δx_s`,
//! `Δv_m = v_m − v_s = −Δv_s` and `Δf = f_h − f_e`, base frame, SI units:
//!
//! ```text
//! f_m = M̂m (a_s − K_mv Δv_m − K_mp Δx_m + C2 Δf) + Ĉm v_m − f_h                  (5)
//! f_s = M̂s (a_m − K_sv Δv_s − K_sp Δx_s + C3 Δf) + Ĉs v_s + f_e                  (6)
//!
//! M̂ = M0(θ̂, q),  Ĉ = C0(θ̂, q, q̇)                 (task_space.rs; docs/model.md §2)
//! ```
//!
//! The bracket is the acceleration the side should have: the other side's measured acceleration
//! (the 4-channel's acceleration feed-through), corrected by PD terms on the position and
//! velocity error and by the force error. `M̂` turns it into a force and `Ĉ v` cancels the
//! estimated Coriolis force; `−f_h` and `+f_e` cancel what the plant feels from the hand and the
//! environment anyway. Put into the plants, (5) and (6) give
//!
//! ```text
//! Δẍ_m + K_mv Δẋ_m + K_mp Δx_m − M̂m⁻¹ Y_m Δθ_m = C2 Δf                            (13)
//! Δẍ_s + K_sv Δẋ_s + K_sp Δx_s − M̂s⁻¹ Y_s Δθ_s = C3 Δf                            (14)
//! ```
//!
//! with `Δθ = θ̂ − θ`, and (14) × `C2/C3` subtracted from (13) removes `Δf`: the unified error
//! dynamics (16), `Δẍ_m + K_v Δẋ_m + K_p Δx_m = Φ_m Δθ_m − Φ_s Δθ_s`. The update laws are chosen
//! to cancel the parameter terms of the Lyapunov function (17):
//!
//! ```text
//! Φ_m = 1 / (1 + C2/C3)       · M̂m⁻¹ Y(q_m, q̇_m, a_m, v_m)
//! Φ_s = (C2/C3) / (1 + C2/C3) · M̂s⁻¹ Y(q_s, q̇_s, a_s, v_s)
//! θ̂(k+1) = clamp( θ̂(k) − T L Φᵀ (Δv + α Δx),  theta_min, theta_max )             (7), (8)
//! ```
//!
//! one forward-Euler step a tick of the paper's `dθ̂/dt = −L Φᵀ (Δẋ + α Δx)`, with `Y` at this
//! side's own measured `a` and `v` and `L` diagonal. The clamp is the projection, which keeps `M̂`
//! invertible. Remark 2's variant (`InertiaMode::APriori`) fixes `M̂ = M0(θ̂(0), q)`, in (5)–(6)
//! and in `Φ`, while `Ĉ` still adapts. One `Proposed` is one side: the side picks `K_mv` or
//! `K_sv`, `C2` or `C3`, the scale of `Φ`, and the signs of the force terms.
//!
//! The paper's proof (`V̇ = −(K_v − α)|Δẋ|² − α K_p |Δx|² ≤ 0` for `α < K_v`) is in continuous
//! time and without delay. Sampled, the feed-through loop is stable only while `M̂/M` stays
//! below about 1 (docs/model.md §6), and under delay it needs the passivity layer
//! (docs/passivity.md), so the robot around this law carries a safety guard.

use nalgebra::{Vector2, Vector3};

use crate::controller::{ControlInputs, Projection, Side};
use crate::gains::{ControllerConfig, InertiaMode};
use crate::task_space::{
    regressor, task_space_coriolis, task_space_inertia, task_space_inertia_inverse,
};

/// One side of the proposed controller with its estimates.
#[derive(Debug, Clone)]
pub struct Proposed {
    side: Side,
    /// `K_mv` or `K_sv`.
    kv: f64,
    /// `K_mp` or `K_sp`.
    kp: f64,
    /// `C2` at the master, `C3` at the slave: the force-error gain in (5) or (6).
    c_force: f64,
    /// `1 / (1 + C2/C3)` at the master, `(C2/C3) / (1 + C2/C3)` at the slave.
    phi_scale: f64,
    /// Diagonal of `L_md` or `L_sd`.
    l_d: Vector3<f64>,
    alpha: f64,
    inertia: InertiaMode,
    period_s: f64,
    projection: Projection,
    theta0: Vector3<f64>,
    theta: Vector3<f64>,
}

impl Proposed {
    /// The controller for `side` with the gains of `config`.
    pub fn new(config: &ControllerConfig, side: Side, period_s: f64) -> Self {
        let ratio = config.c2 / config.c3;
        let (kv, kp, c_force, phi_scale, l_d) = match side {
            Side::Master => (
                config.kmv,
                config.kmp,
                config.c2,
                1.0 / (1.0 + ratio),
                config.l_md,
            ),
            Side::Slave => (
                config.ksv,
                config.ksp,
                config.c3,
                ratio / (1.0 + ratio),
                config.l_sd,
            ),
        };
        let theta0 = Vector3::from(config.theta0);
        Proposed {
            side,
            kv,
            kp,
            c_force,
            phi_scale,
            l_d: l_d.vector(),
            alpha: config.alpha,
            inertia: config.inertia,
            period_s,
            projection: Projection::new(config),
            theta0,
            theta: theta0,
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

    /// `f_m(k)` by (5) or `f_s(k)` by (6); then `θ̂(k+1)` by (7) or (8).
    pub fn command(&mut self, s: &ControlInputs) -> Vector2<f64> {
        let theta_m = match self.inertia {
            InertiaMode::Adaptive => self.theta,
            InertiaMode::APriori => self.theta0, // Remark 2
        };
        let m_hat = task_space_inertia(&theta_m, &s.q);
        let c_hat = task_space_coriolis(&self.theta, &s.q, &s.qd);
        let dx = s.local.x - s.remote.x; // Δx_m = x_m - x_s, Δx_s = -Δx_m
        let dv = s.local.v - s.remote.v;
        let (df, external) = match self.side {
            // Δf = f_h - f_e; the master compensates -f_h, the slave +f_e.
            Side::Master => (s.local_force - s.remote_force, -s.local_force),
            Side::Slave => (s.remote_force - s.local_force, s.local_force),
        };
        // (5) / (6)
        let f = m_hat * (s.remote.a - dv * self.kv - dx * self.kp + df * self.c_force)
            + c_hat * s.local.v
            + external;

        // Φ = scale · M̂⁻¹ Y(q, q̇, a, v)
        let phi = task_space_inertia_inverse(&theta_m, &s.q)
            * regressor(&s.q, &s.qd, &s.local.a, &s.local.v)
            * self.phi_scale;
        // (7) / (8), then the projection
        let step = (phi.transpose() * (dv + dx * self.alpha)).component_mul(&self.l_d);
        self.theta = self.projection.apply(self.theta - step * self.period_s);
        f
    }
}
