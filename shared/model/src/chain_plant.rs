//! A simulated chain arm (docs/model.md §9.8): forward dynamics `q̈ = M⁻¹ (τ + Jᵀ w − c)` by CRBA
//! and a Cholesky factorisation, integrated by RK4 with the torque and the tip wrench held over
//! the tick, and the sampled sensing of docs/model.md §3 for joints and tip.
//!
//! The crate's `integrator::rk4_step` works on fixed-size vectors that it returns by value; a
//! chain's state has `2 n` entries known only at run time, so this plant has its own RK4 on
//! preallocated stages, the same scheme.

use nalgebra::{DMatrix, DVector, DVectorView, Vector6};

use crate::chain::{Chain, ChainData};
use crate::task::TaskMotion;
use crate::task::linalg::{cholesky_in_place, cholesky_solve};

/// One chain robot's plant: the true arm and its joint state.
#[derive(Debug, Clone)]
pub struct ChainPlant {
    chain: Chain,
    data: ChainData,
    /// `(q, q̇)`, 2 n.
    state: DVector<f64>,
    /// `q̈(k) = (q̇(k) − q̇(k−1)) / T`, zero at tick 0.
    qdd: DVector<f64>,
    sensed: TaskMotion,
    period_s: f64,
    substeps: u32,
    stage: DVector<f64>,
    k: [DVector<f64>; 4],
    mass: DMatrix<f64>,
}

impl ChainPlant {
    /// A plant at rest at `q0`.
    pub fn new(chain: Chain, q0: &[f64], period_s: f64, substeps: u32) -> ChainPlant {
        let n = chain.dof();
        assert_eq!(q0.len(), n, "q(0) for {n} joints");
        assert!(substeps > 0, "at least one RK4 step a tick");
        let mut state = DVector::zeros(2 * n);
        state.rows_mut(0, n).copy_from_slice(q0);
        let zero = DVector::zeros(2 * n);
        let mut plant = ChainPlant {
            data: ChainData::new(&chain),
            chain,
            state,
            qdd: DVector::zeros(n),
            sensed: TaskMotion::at_rest(crate::chain::Pose::IDENTITY),
            period_s,
            substeps,
            stage: zero.clone(),
            k: [zero.clone(), zero.clone(), zero.clone(), zero],
            mass: DMatrix::zeros(n, n),
        };
        plant.measure();
        plant
    }

    /// Puts the arm at `q`, at rest, as a plant just made there (a restarted process resumes
    /// so).
    pub fn reset_to(&mut self, q: &[f64]) {
        let n = self.chain.dof();
        assert_eq!(q.len(), n, "q for {n} joints");
        self.state.fill(0.0);
        self.state.rows_mut(0, n).copy_from_slice(q);
        self.qdd.fill(0.0);
        self.measure();
    }

    /// The true arm.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// `q(k)`.
    pub fn q(&self) -> &[f64] {
        &self.state.as_slice()[..self.chain.dof()]
    }

    /// `q̇(k)`.
    pub fn qd(&self) -> &[f64] {
        &self.state.as_slice()[self.chain.dof()..]
    }

    /// `q̈(k)` as measured: the backward difference of `q̇` over the last tick.
    pub fn qdd(&self) -> &[f64] {
        self.qdd.as_slice()
    }

    /// The tip as sensed at this tick: pose, `v = J q̇`, `a = J q̈ + J̇ q̇` with the measured `q̈`.
    pub fn sense(&self) -> &TaskMotion {
        &self.sensed
    }

    /// Kinetic energy `½ q̇ᵀ M q̇`, J.
    pub fn kinetic_energy(&mut self) -> f64 {
        let n = self.chain.dof();
        let (q, qd) = self.state.as_slice().split_at(n);
        let m = self.chain.crba(&mut self.data, q);
        let qd = DVectorView::from_slice(qd, n);
        0.5 * qd.dot(&(m * qd))
    }

    fn measure(&mut self) {
        let n = self.chain.dof();
        let (q, qd) = self.state.as_slice().split_at(n);
        self.sensed = TaskMotion::of_chain(&self.chain, &mut self.data, q, qd, self.qdd.as_slice());
    }

    /// Integrates `[t_k, t_k+1]` under the joint torque `tau` and the tip wrench `wrench`
    /// (`(force, moment)` at the tip, root-frame axes), both held; `Jᵀ` is evaluated at every
    /// stage, as the closed-form plant does. Allocates nothing.
    pub fn advance(&mut self, tau: &DVector<f64>, wrench: &Vector6<f64>) {
        let n = self.chain.dof();
        assert_eq!(tau.len(), n, "a torque per joint");
        let h = self.period_s / f64::from(self.substeps);
        // qdd holds q̇(k) until the difference at the end.
        self.qdd.copy_from(&self.state.rows(n, n));
        for _ in 0..self.substeps {
            for s in 0..4 {
                self.stage.copy_from(&self.state);
                if s > 0 {
                    let c = if s == 3 { h } else { h / 2.0 };
                    let (before, _) = self.k.split_at(s);
                    self.stage.axpy(c, &before[s - 1], 1.0);
                }
                let (q, qd) = self.stage.as_slice().split_at(n);
                let out = &mut self.k[s];
                derivative(
                    &self.chain,
                    &mut self.data,
                    &mut self.mass,
                    q,
                    qd,
                    tau,
                    wrench,
                    out,
                );
            }
            let [k1, k2, k3, k4] = &self.k;
            self.state.axpy(h / 6.0, k1, 1.0);
            self.state.axpy(h / 3.0, k2, 1.0);
            self.state.axpy(h / 3.0, k3, 1.0);
            self.state.axpy(h / 6.0, k4, 1.0);
        }
        for i in 0..n {
            self.qdd[i] = (self.state[n + i] - self.qdd[i]) / self.period_s;
        }
        self.measure();
    }
}

/// `ẏ = (q̇, M⁻¹ (τ + Jᵀ w − c(q, q̇)))` into `out`.
#[allow(clippy::too_many_arguments)]
fn derivative(
    chain: &Chain,
    data: &mut ChainData,
    mass: &mut DMatrix<f64>,
    q: &[f64],
    qd: &[f64],
    tau: &DVector<f64>,
    wrench: &Vector6<f64>,
    out: &mut DVector<f64>,
) {
    let n = chain.dof();
    mass.copy_from(chain.crba(data, q));
    let (velocity, acceleration) = out.as_mut_slice().split_at_mut(n);
    velocity.copy_from_slice(qd);
    if !cholesky_in_place(mass) {
        // A real arm's inertia always factors; it fails only at a state that is no longer finite
        // (a simulated plant can blow up), which then stays so rather than panicking.
        acceleration.fill(f64::NAN);
        return;
    }
    {
        let mut qdd = nalgebra::DVectorViewMut::from_slice(acceleration, n);
        qdd.copy_from(tau);
        // Out of contact the wrench is zero: no `Jᵀ w` to add, and no Jacobian to compute.
        if *wrench != Vector6::zeros() {
            qdd.gemv_tr(1.0, chain.jacobian(data, q), wrench, 1.0);
        }
        qdd -= chain.nonlinear_effects(data, q, qd);
    }
    cholesky_solve(mass, acceleration);
}
