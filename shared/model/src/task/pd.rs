//! P+d for any chain and an `m`-dimensional task (docs/model.md §9.6): the spring to the received
//! tip and the local damping of `pd.rs`, mapped to the joints by `Jᵀ`, with gravity compensated
//! by the model `π̂(0)` (the closed-form arm needs none, moving in a horizontal plane) and, on a
//! redundant arm, a posture held in the task's null space.
//!
//! ```text
//! τ = Jᵀ W (−K Δx − B v) + ĝ(q) + M̂ N q̈_0,   q̈_0 = −K_0v q̇ − K_0p (q − q_0)
//! ```
//!
//! `M̂ = M(π̂(0))` and `N = I − J# J` with the dynamically consistent `J#`: `M̂ N q̈_0 = Nᵀ M̂ q̈_0`
//! is a torque that, for the model, does not accelerate the task. `W` weighs a `Pose` task's
//! orientation rows by `ℓ²` (`TaskGains`). No estimates adapt.

use nalgebra::{DMatrix, DVector};

use super::config::ChainControllerConfig;
use super::inputs::ChainInputs;
use super::inverse::TaskInverse;
use super::linalg::{cholesky_in_place, cholesky_mul};
use super::motion::TaskKind;
use crate::chain::{Chain, ChainData};
use crate::controller::Side;

/// One side of P+d on a chain.
#[derive(Debug, Clone)]
pub struct ChainPd {
    /// The arm's kinematics with `π̂(0)` as its (fixed) model.
    chain: Chain,
    data: ChainData,
    task: TaskKind,
    kp: f64,
    damping: f64,
    /// `w_i`: 1 for translation rows, `ℓ²` for orientation rows.
    weights: [f64; 6],
    q0: DVector<f64>,
    k0p: f64,
    k0v: f64,
    model: Vec<f64>,
    inverse: TaskInverse,
    mass: DMatrix<f64>,
    dx: DVector<f64>,
    dv: DVector<f64>,
    force: DVector<f64>,
    qdd0: DVector<f64>,
    scratch: DVector<f64>,
    tau: DVector<f64>,
}

impl ChainPd {
    /// P+d for an arm with `chain`'s kinematics, its model `config.estimates` and the gains of
    /// `config`; both sides run the same law. `period_s` is not needed: the law keeps no state.
    pub fn new(chain: &Chain, config: &ChainControllerConfig, _side: Side, _period_s: f64) -> Self {
        let (n, m) = super::dims(chain, config, false);
        let chain = super::kinematic_model(chain, &config.estimates);
        ChainPd {
            data: ChainData::new(&chain),
            chain,
            task: config.task,
            kp: config.gains.pd_kp,
            damping: config.gains.pd_damping,
            weights: std::array::from_fn(|i| config.gains.row_weight(i)),
            q0: DVector::from_column_slice(&config.posture.q0),
            k0p: config.posture.kp,
            k0v: config.posture.kv,
            model: config.estimates.clone(),
            inverse: TaskInverse::new(n, m),
            mass: DMatrix::zeros(n, n),
            dx: DVector::zeros(m),
            dv: DVector::zeros(m),
            force: DVector::zeros(m),
            qdd0: DVector::zeros(n),
            scratch: DVector::zeros(n),
            tau: DVector::zeros(n),
        }
    }

    /// The fixed model `π̂(0)`: P+d has no estimates.
    pub fn parameters(&self) -> &[f64] {
        &self.model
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

    /// `τ(k)`. The remote tip is the sample as received; no force is used. Allocates nothing.
    pub fn command(&mut self, s: &ChainInputs) -> &DVector<f64> {
        let (n, m) = (self.chain.dof(), self.task.dim());
        assert!(s.q.len() == n && s.qd.len() == n);
        self.mass
            .copy_from(self.chain.crba_with(&mut self.data, &self.model, s.q));
        if !cholesky_in_place(&mut self.mass) {
            // π̂(0)'s inertia does not factor only at a state that is not finite: command NaN,
            // which the robot around a controller treats as a fault.
            self.tau.fill(f64::NAN);
            return &self.tau;
        }
        let jacobian = self.chain.jacobian(&mut self.data, s.q);
        self.inverse.factor(jacobian, Some(&self.mass));

        // Jᵀ (−K Δx − B v)
        self.task
            .errors(&s.local, &s.remote, &mut self.dx, &mut self.dv);
        for i in 0..m {
            self.force[i] =
                self.weights[i] * (-self.kp * self.dx[i] - self.damping * s.local.velocity[i]);
        }
        self.tau.copy_from(
            self.chain
                .gravity_torques_with(&mut self.data, &self.model, s.q),
        );
        self.tau
            .gemv_tr(1.0, self.inverse.jacobian(), &self.force, 1.0);

        // + M̂ N q̈_0
        for i in 0..n {
            self.qdd0[i] = -self.k0v * s.qd[i] - self.k0p * (s.q[i] - self.q0[i]);
        }
        self.inverse.project_null(&mut self.qdd0);
        cholesky_mul(
            &self.mass,
            self.qdd0.as_slice(),
            self.scratch.as_mut_slice(),
        );
        self.tau += &self.scratch;
        &self.tau
    }
}
