//! The proposed controller for any chain and an `m`-dimensional task (docs/model.md §9.2–§9.3):
//! Liu & Tavakoli's law (5)–(8) with the task-space inverse dynamics replaced by a joint-space
//! one through the dynamically consistent inverse, and `θ̂` by the chain's ten parameters a body.
//!
//! ```text
//! a_d  = a_remote − K_v Δv − K_p Δx + C Δf                                        (5), (6)
//! q̈_0  = −K_0v q̇ − K_0p (q − q_0)
//! q̈_r  = J# (a_d − J̇q̇) + N q̈_0,   J# = M̂⁻¹Jᵀ(J M̂⁻¹ Jᵀ)⁻¹,   N = I − J# J
//! τ    = M̂ q̈_r + ĉ(q, q̇) ∓ Jᵀ f_local = Y(q, q̇, q̈_r) π̂ ∓ Jᵀ f_local                (5), (6)
//! Φ    = scale · J M̂⁻¹ Y(q, q̇, q̈)                                                  (13), (14)
//! π̂(k+1) = proj(π̂(k) − T L Φᵀ W (Δv + α Δx))                                      (7), (8)
//! ```
//!
//! `J` is the task's `m` rows of the tip Jacobian, `q̈` the measured joint acceleration; `−` at
//! the master (cancelling `f_h`), `+` at the slave (cancelling `f_e`), as (5) and (6); `scale` is
//! `1/(1 + C2/C3)` at the master and `(C2/C3)/(1 + C2/C3)` at the slave, as `proposed.rs`. `W`
//! weighs a `Pose` task's orientation rows by `ℓ²` (`W = I` otherwise), where `C` is `C/ℓ²`
//! (`TaskGains`).

use nalgebra::{DMatrix, DVector};

use super::config::ChainControllerConfig;
use super::estimates::Estimates;
use super::inputs::ChainInputs;
use super::inverse::TaskInverse;
use super::linalg::cholesky_mul;
use super::motion::TaskKind;
use super::{Factored, factor_inertia};
use crate::chain::{Chain, ChainData};
use crate::controller::Side;
use crate::gains::InertiaMode;

/// One side of the proposed controller on a chain, with its estimates and workspaces.
#[derive(Debug, Clone)]
pub struct ChainProposed {
    /// The arm's kinematics; its inertias are `π̂(0)`, never the truth, and are not used.
    chain: Chain,
    data: ChainData,
    task: TaskKind,
    side: Side,
    kv: f64,
    kp: f64,
    c_force: f64,
    phi_scale: f64,
    alpha: f64,
    /// `w_i`: 1 for translation rows, `ℓ²` for orientation rows.
    weights: [f64; 6],
    inertia: InertiaMode,
    period_s: f64,
    q0: DVector<f64>,
    k0p: f64,
    k0v: f64,
    rates: DVector<f64>,
    estimates: Estimates,
    inverse: TaskInverse,
    /// The Cholesky factor of this tick's `M̂`.
    mass: DMatrix<f64>,
    dx: DVector<f64>,
    dv: DVector<f64>,
    /// `a_d`, then `a_d − J̇q̇ − J q̈_0`, then `Δv + α Δx`.
    task_vec: DVector<f64>,
    /// `Δf`, then this side's force with its sign.
    force: DVector<f64>,
    qdd0: DVector<f64>,
    qdd_r: DVector<f64>,
    tau: DVector<f64>,
    /// `scale · X W (Δv + α Δx)`, n: what `Yᵀ` multiplies in the update.
    joint_error: DVector<f64>,
    step: DVector<f64>,
    fallbacks: u64,
    singular: u64,
}

impl ChainProposed {
    /// The controller for `side` of an arm with `chain`'s kinematics, the gains and estimates of
    /// `config`, at tick period `period_s`. The chain's own inertias are dropped (replaced by
    /// `π̂(0)`): a controller knows the kinematics, not the masses.
    pub fn new(chain: &Chain, config: &ChainControllerConfig, side: Side, period_s: f64) -> Self {
        let (n, m) = super::dims(chain, config, true);
        let g = &config.gains;
        let ratio = g.c2 / g.c3;
        let (kv, kp, c_force, phi_scale) = match side {
            Side::Master => (g.kmv, g.kmp, g.c2, 1.0 / (1.0 + ratio)),
            Side::Slave => (g.ksv, g.ksp, g.c3, ratio / (1.0 + ratio)),
        };
        let chain = super::kinematic_model(chain, &config.estimates);
        ChainProposed {
            data: ChainData::new(&chain),
            chain,
            task: config.task,
            side,
            kv,
            kp,
            c_force,
            phi_scale,
            alpha: g.alpha,
            weights: std::array::from_fn(|i| g.row_weight(i)),
            inertia: g.inertia,
            period_s,
            q0: DVector::from_column_slice(&config.posture.q0),
            k0p: config.posture.kp,
            k0v: config.posture.kv,
            rates: DVector::from_column_slice(&config.rates),
            estimates: Estimates::new(&config.estimates, config.bounds.clone()),
            inverse: TaskInverse::new(n, m),
            mass: DMatrix::zeros(n, n),
            dx: DVector::zeros(m),
            dv: DVector::zeros(m),
            task_vec: DVector::zeros(m),
            force: DVector::zeros(m),
            qdd0: DVector::zeros(n),
            qdd_r: DVector::zeros(n),
            tau: DVector::zeros(n),
            joint_error: DVector::zeros(n),
            step: DVector::zeros(10 * n),
            fallbacks: 0,
            singular: 0,
        }
    }

    /// `π̂(k)`.
    pub fn parameters(&self) -> &[f64] {
        self.estimates.current()
    }

    /// Resumes from `pi`, projected into the bounds.
    pub fn set_parameters(&mut self, pi: &[f64]) {
        self.estimates.set(pi);
    }

    /// The estimates with their bounds and the guard's count of refused steps.
    pub fn estimates(&self) -> &Estimates {
        &self.estimates
    }

    /// `Φ` (m × 10 n) at `s`, with the `J M̂⁻¹` of the last `command`, which must have been at
    /// `s`: for checks, not for the tick (it allocates, and the law never forms `Φ`).
    pub fn phi(&mut self, s: &ChainInputs) -> DMatrix<f64> {
        let y = self.chain.regressor(&mut self.data, s.q, s.qd, s.qdd);
        self.inverse.weighted_transpose().transpose() * y * self.phi_scale
    }

    /// Ticks whose `M̂(π̂, q)` did not factor, so that `π̂(0)` stood in (docs/model.md §9.4).
    pub fn inertia_fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// Ticks at a task singularity, where `J M̂⁻¹ Jᵀ` had to be damped.
    pub fn singular_ticks(&self) -> u64 {
        self.singular
    }

    /// The task.
    pub fn task(&self) -> TaskKind {
        self.task
    }

    /// `out = J#ᵀ τ` with the dynamically consistent `J#` of the last `command` (`tau` n, `out` m): the tip wrench that
    /// joint torques amount to, blind to the null space this law's posture acts in.
    pub fn tip_wrench(&self, tau: &DVector<f64>, out: &mut DVector<f64>) {
        self.inverse.task_force(tau, out);
    }

    /// `τ(k)` by (5) or (6) in joint space, then `π̂(k+1)` by (7) or (8). Allocates nothing.
    pub fn command(&mut self, s: &ChainInputs) -> &DVector<f64> {
        let n = self.chain.dof();
        assert!(s.q.len() == n && s.qd.len() == n && s.qdd.len() == n);
        // M̂ = M(π̂) (or Remark 2's M(π̂(0))), factored; π̂(0) stands in for a π̂ whose M̂ fails
        // here (the guard checked it at the previous q only).
        let mass_pi = match self.inertia {
            InertiaMode::Adaptive => self.estimates.current(),
            InertiaMode::APriori => self.estimates.initial(),
        };
        let fallback = match factor_inertia(
            &self.chain,
            &mut self.data,
            &mut self.mass,
            mass_pi,
            self.estimates.initial(),
            s.q,
        ) {
            Factored::Asked => false,
            Factored::Initial => {
                self.fallbacks += 1;
                true
            }
            Factored::Neither => {
                // Not even π̂(0)'s inertia factors: the state itself is not finite. Command NaN,
                // which the robot around a controller treats as a fault, and keep π̂.
                self.fallbacks += 1;
                self.tau.fill(f64::NAN);
                return &self.tau;
            }
        };
        let bias_pi = if fallback {
            self.estimates.initial()
        } else {
            self.estimates.current()
        };

        // J, J# (dynamically consistent with M̂), J̇q̇.
        let jacobian = self.chain.jacobian(&mut self.data, s.q);
        self.inverse.factor(jacobian, Some(&self.mass));
        if self.inverse.damped() {
            self.singular += 1;
        }
        let bias = *self.chain.jdot_qdot(&mut self.data, s.q, s.qd);

        // a_d = a_remote − K_v Δv − K_p Δx + C Δf                                     (5), (6)
        let m = self.task.dim();
        self.task
            .errors(&s.local, &s.remote, &mut self.dx, &mut self.dv);
        let sign = match self.side {
            Side::Master => 1.0, // Δf = f_h − f_e = local − remote
            Side::Slave => -1.0, // Δf = f_h − f_e = remote − local
        };
        for i in 0..m {
            self.force[i] = sign * (s.local_force[i] - s.remote_force[i]);
            self.task_vec[i] =
                s.remote.acceleration[i] - self.kv * self.dv[i] - self.kp * self.dx[i]
                    + self.c_force / self.weights[i] * self.force[i];
        }

        // q̈_r = q̈_0 + J# (a_d − J̇q̇ − J q̈_0), which is J#(a_d − J̇q̇) + N q̈_0.
        for i in 0..n {
            self.qdd0[i] = -self.k0v * s.qd[i] - self.k0p * (s.q[i] - self.q0[i]);
        }
        for i in 0..m {
            self.task_vec[i] -= bias[i];
        }
        self.inverse
            .resolve(&mut self.task_vec, &self.qdd0, &mut self.qdd_r);

        // τ = M̂ q̈_r + ĉ ∓ Jᵀ f_local: one RNEA with π̂, or Remark 2's M(π̂(0)) q̈_r + ĉ(π̂).
        match (self.inertia, fallback) {
            (InertiaMode::Adaptive, _) | (InertiaMode::APriori, true) => {
                let tau =
                    self.chain
                        .rnea_with(&mut self.data, bias_pi, s.q, s.qd, self.qdd_r.as_slice());
                self.tau.copy_from(tau);
            }
            (InertiaMode::APriori, false) => {
                cholesky_mul(&self.mass, self.qdd_r.as_slice(), self.tau.as_mut_slice());
                self.tau += self
                    .chain
                    .nonlinear_effects_with(&mut self.data, bias_pi, s.q, s.qd);
            }
        }
        // −f_h at the master, +f_e at the slave.
        for i in 0..m {
            self.force[i] = -sign * s.local_force[i];
        }
        self.tau
            .gemv_tr(1.0, self.inverse.jacobian(), &self.force, 1.0);

        // π̂(k+1) = proj(π̂(k) − T L Φᵀ W (Δv + α Δx))                             (7), (8)
        // with Φ = scale · J M̂⁻¹ Y(q, q̇, q̈) = scale · Xᵀ Y                          (13), (14)
        // taken as Φᵀ e = Yᵀ (scale · X e): an n-vector for Yᵀ, never Φ or Y themselves.
        for i in 0..m {
            self.task_vec[i] = self.weights[i] * (self.dv[i] + self.alpha * self.dx[i]);
        }
        self.joint_error.gemv(
            self.phi_scale,
            self.inverse.weighted_transpose(),
            &self.task_vec,
            0.0,
        );
        let yt_e = self.chain.regressor_transpose_mul(
            &mut self.data,
            s.q,
            s.qd,
            s.qdd,
            self.joint_error.as_slice(),
        );
        self.step.copy_from(yt_e);
        self.step *= self.period_s;
        self.step.component_mul_assign(&self.rates);
        match self.inertia {
            InertiaMode::Adaptive => {
                self.estimates
                    .advance(&self.chain, &mut self.data, s.q, &self.step);
            }
            InertiaMode::APriori => self.estimates.advance_unguarded(&self.step),
        }
        &self.tau
    }
}
