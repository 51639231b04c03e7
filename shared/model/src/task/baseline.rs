//! The baseline for any chain and an `m`-dimensional task (docs/model.md §9.5): the Slotine–Li
//! adaptive law of `baseline.rs` in joint space, with the task's reference carried to the joints
//! and the Christoffel `C(q, q̇) q̇_r` from the chain's split-velocity regressor.
//!
//! ```text
//! e = Δx,   v_r = −λ e,   a_r = −λ Δv,   ε = v + λ e                        (baseline.rs)
//! q̇_0r = −(K_0p/K_0v)(q − q_0),   q̈_0r = −(K_0p/K_0v) q̇
//! q̇_r = J⁺ v_r + N q̇_0r,   q̈_r = J⁺ (a_r − J̇ q̇_r) + N q̈_0r,   s = q̇ − q̇_r   (J s = ε)
//! τ   = Y(q, q̇, q̇_r, q̈_r) π̂ − Jᵀ K_d W ε − K_0v N M̂ N s
//! π̂(k+1) = proj(π̂(k) − T Γ Yᵀ s)
//! ```
//!
//! `J⁺` is the Moore–Penrose inverse and `N = I − J⁺J` its (symmetric) null-space projector: a
//! reference velocity should not move when the estimates do, so it is not weighted by `M̂`. `W`
//! weighs a `Pose` task's orientation rows by `ℓ²` (`TaskGains`).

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

/// One side of the baseline on a chain, with its estimates and workspaces.
#[derive(Debug, Clone)]
pub struct ChainBaseline {
    /// The arm's kinematics; its inertias are `π̂(0)` and are not used.
    chain: Chain,
    data: ChainData,
    task: TaskKind,
    lambda: f64,
    kd: f64,
    /// `w_i`: 1 for translation rows, `ℓ²` for orientation rows.
    weights: [f64; 6],
    period_s: f64,
    q0: DVector<f64>,
    /// `λ_0 = K_0p / K_0v`, 1/s.
    lambda0: f64,
    k0v: f64,
    rates: DVector<f64>,
    estimates: Estimates,
    inverse: TaskInverse,
    mass: DMatrix<f64>,
    dx: DVector<f64>,
    dv: DVector<f64>,
    /// `ε`.
    epsilon: DVector<f64>,
    /// Task scratch: `v_r − J q̇_0r`, then `a_r − J̇ q̇_r − J q̈_0r`.
    task_vec: DVector<f64>,
    qd_r: DVector<f64>,
    qdd_r: DVector<f64>,
    /// `s = q̇ − q̇_r`.
    sliding: DVector<f64>,
    scratch: DVector<f64>,
    scratch2: DVector<f64>,
    tau: DVector<f64>,
    step: DVector<f64>,
    fallbacks: u64,
    singular: u64,
}

impl ChainBaseline {
    /// The baseline for an arm with `chain`'s kinematics and the gains and estimates of
    /// `config`; both sides run the same law, mirrored by the swap of local and remote.
    pub fn new(chain: &Chain, config: &ChainControllerConfig, _side: Side, period_s: f64) -> Self {
        let (n, m) = super::dims(chain, config, true);
        let posture = &config.posture;
        let chain = super::kinematic_model(chain, &config.estimates);
        ChainBaseline {
            data: ChainData::new(&chain),
            chain,
            task: config.task,
            lambda: config.gains.lambda,
            kd: config.gains.kd,
            weights: std::array::from_fn(|i| config.gains.row_weight(i)),
            period_s,
            q0: DVector::from_column_slice(&posture.q0),
            lambda0: if posture.kv > 0.0 {
                posture.kp / posture.kv
            } else {
                0.0
            },
            k0v: posture.kv,
            rates: DVector::from_column_slice(&config.rates),
            estimates: Estimates::new(&config.estimates, config.bounds.clone()),
            inverse: TaskInverse::new(n, m),
            mass: DMatrix::zeros(n, n),
            dx: DVector::zeros(m),
            dv: DVector::zeros(m),
            epsilon: DVector::zeros(m),
            task_vec: DVector::zeros(m),
            qd_r: DVector::zeros(n),
            qdd_r: DVector::zeros(n),
            sliding: DVector::zeros(n),
            scratch: DVector::zeros(n),
            scratch2: DVector::zeros(n),
            tau: DVector::zeros(n),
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

    /// Ticks whose `M̂(π̂, q)` did not factor, so that `M(π̂(0))` damped the null space.
    pub fn inertia_fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// Ticks at a task singularity, where `J Jᵀ` had to be damped.
    pub fn singular_ticks(&self) -> u64 {
        self.singular
    }

    /// The task.
    pub fn task(&self) -> TaskKind {
        self.task
    }

    /// `out = J⁺ᵀ τ` with the Moore–Penrose `J⁺` of the last `command` (`tau` n, `out` m): the tip wrench that
    /// joint torques amount to, blind to the null space this law's posture acts in.
    pub fn tip_wrench(&self, tau: &DVector<f64>, out: &mut DVector<f64>) {
        self.inverse.task_force(tau, out);
    }

    /// `τ(k)`, then `π̂(k+1)`. Allocates nothing.
    pub fn command(&mut self, s: &ChainInputs) -> &DVector<f64> {
        let (n, m) = (self.chain.dof(), self.task.dim());
        assert!(s.q.len() == n && s.qd.len() == n && s.qdd.len() == n);
        match factor_inertia(
            &self.chain,
            &mut self.data,
            &mut self.mass,
            self.estimates.current(),
            self.estimates.initial(),
            s.q,
        ) {
            Factored::Asked => {}
            Factored::Initial => self.fallbacks += 1,
            Factored::Neither => {
                // Not even π̂(0)'s inertia factors: the state itself is not finite. Command NaN,
                // which the robot around a controller treats as a fault, and keep π̂.
                self.fallbacks += 1;
                self.tau.fill(f64::NAN);
                return &self.tau;
            }
        }
        let jacobian = self.chain.jacobian(&mut self.data, s.q);
        self.inverse.factor(jacobian, None);
        if self.inverse.damped() {
            self.singular += 1;
        }

        // e = Δx, ε = v + λ e, v_r = −λ e, a_r = −λ Δv (baseline.rs).
        self.task
            .errors(&s.local, &s.remote, &mut self.dx, &mut self.dv);
        for i in 0..m {
            self.epsilon[i] = s.local.velocity[i] + self.lambda * self.dx[i];
        }

        // q̇_r = q̇_0r + J⁺ (v_r − J q̇_0r), s = q̇ − q̇_r.
        for i in 0..n {
            self.scratch[i] = -self.lambda0 * (s.q[i] - self.q0[i]);
        }
        for i in 0..m {
            self.task_vec[i] = -self.lambda * self.dx[i];
        }
        self.inverse
            .resolve(&mut self.task_vec, &self.scratch, &mut self.qd_r);
        for i in 0..n {
            self.sliding[i] = s.qd[i] - self.qd_r[i];
        }

        // q̈_r = q̈_0r + J⁺ (a_r − J̇ q̇_r − J q̈_0r).
        let jdot_qdr = self
            .chain
            .jdot_times(&mut self.data, s.q, s.qd, self.qd_r.as_slice());
        for i in 0..n {
            self.scratch[i] = -self.lambda0 * s.qd[i];
        }
        for i in 0..m {
            self.task_vec[i] = -self.lambda * self.dv[i] - jdot_qdr[i];
        }
        self.inverse
            .resolve(&mut self.task_vec, &self.scratch, &mut self.qdd_r);

        // τ = Y(q, q̇, q̇_r, q̈_r) π̂ − Jᵀ K_d W ε − K_0v N M̂ N s.
        let y = self.chain.regressor_split(
            &mut self.data,
            s.q,
            s.qd,
            self.qd_r.as_slice(),
            self.qdd_r.as_slice(),
        );
        let pi = nalgebra::DVectorView::from_slice(self.estimates.current(), 10 * n);
        self.tau.gemv(1.0, y, &pi, 0.0);
        for i in 0..m {
            self.task_vec[i] = self.kd * self.weights[i] * self.epsilon[i];
        }
        self.tau
            .gemv_tr(-1.0, self.inverse.jacobian(), &self.task_vec, 1.0);
        self.scratch.copy_from(&self.sliding);
        self.inverse.project_null(&mut self.scratch);
        cholesky_mul(
            &self.mass,
            self.scratch.as_slice(),
            self.scratch2.as_mut_slice(),
        );
        self.inverse.project_null(&mut self.scratch2);
        self.tau.axpy(-self.k0v, &self.scratch2, 1.0);

        // π̂(k+1) = proj(π̂(k) − T Γ Yᵀ s)
        self.step
            .gemv_tr(self.period_s, self.data.regressor(), &self.sliding, 0.0);
        self.step.component_mul_assign(&self.rates);
        self.estimates
            .advance(&self.chain, &mut self.data, s.q, &self.step);
        &self.tau
    }
}
