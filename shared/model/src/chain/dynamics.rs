//! Dynamics of a `Chain` (docs/model.md §8.3): inverse dynamics by the recursive Newton–Euler
//! algorithm, `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)`, its special cases `C q̇ + g` and `g`, and the
//! joint-space inertia `M(q)` by the composite-rigid-body algorithm.
//!
//! Both are Featherstone's (RBDA, §5.3 and §6.2) in body coordinates, as Pinocchio computes them.
//! The `_with` variants run the same arithmetic on other inertial parameters than the chain's own
//! (an adaptive controller's estimates `π̂`, docs/model.md §9), so that `M̂` and `ĉ` need no
//! second `Chain`.

use nalgebra::{DMatrix, DVector, Vector3};

use super::data::ChainData;
use super::model::Chain;
use super::spatial::{Inertia, Motion};

/// Where RNEA's torques go.
#[derive(Clone, Copy)]
enum Out {
    Tau,
    Gravity,
}

/// Whose inertias an algorithm uses: the chain's own, or a parameter vector in
/// `Chain::parameters()`'s order (10 per body).
#[derive(Clone, Copy)]
enum Bodies<'p> {
    Own,
    Parameters(&'p [f64]),
}

impl Bodies<'_> {
    /// Body `i`'s inertia.
    fn inertia(&self, chain: &Chain, i: usize) -> Inertia {
        match self {
            Bodies::Own => chain.joints()[i].inertia,
            Bodies::Parameters(pi) => {
                let body: &[f64; 10] = pi[10 * i..10 * i + 10]
                    .try_into()
                    .expect("ten parameters per body");
                Inertia::from_parameters(body)
            }
        }
    }
}

/// Panics unless `pi` has ten parameters per joint of `chain`: a programming error.
fn check_parameters(chain: &Chain, pi: &[f64]) {
    assert_eq!(
        pi.len(),
        10 * chain.dof(),
        "{} inertial parameters for {} joints",
        pi.len(),
        chain.dof()
    );
}

impl Chain {
    /// `a₀ = (0, 0, g; 0)`: gravity as an upward acceleration of the root (Featherstone §5.3),
    /// so that every body's acceleration includes it and no separate gravity force is needed.
    pub(crate) fn root_acceleration(&self) -> Motion {
        Motion {
            linear: Vector3::new(0.0, 0.0, self.gravity()),
            angular: Vector3::zeros(),
        }
    }

    /// The forward pass (velocities and accelerations, gravity included, in body frames) after
    /// `local_poses`; a missing `qd` or `qdd` counts as zero and costs nothing.
    ///
    /// `v_i = ⁱX_{i−1} v_{i−1} + S_i q̇_i`,
    /// `a_i = ⁱX_{i−1} a_{i−1} + S_i q̈_i + v_i × S_i q̇_i`  (RBDA eq. 5.7).
    pub(crate) fn motions(&self, data: &mut ChainData, qd: Option<&[f64]>, qdd: Option<&[f64]>) {
        let (mut v, mut a) = (Motion::ZERO, self.root_acceleration());
        for (i, joint) in self.joints().iter().enumerate() {
            let local = &data.local[i];
            let s = joint.subspace();
            a = local.inv_act_motion(&a);
            if let Some(qd) = qd {
                let vj = s.scaled(qd[i]);
                v = local.inv_act_motion(&v).add(&vj);
                a = a.add(&v.cross_motion(&vj));
            }
            if let Some(qdd) = qdd {
                a = a.add(&s.scaled(qdd[i]));
            }
            data.velocity[i] = v;
            data.acceleration[i] = a;
        }
    }

    /// RNEA: the forward pass, each body's force `f_i = I_i a_i + v_i ×* I_i v_i`, then
    /// backwards `τ_i = S_iᵀ f_i` and `f_{i−1} += ⁱ⁻¹X*_i f_i` (RBDA eq. 5.9–5.10).
    fn newton_euler(
        &self,
        data: &mut ChainData,
        q: &[f64],
        qd: Option<&[f64]>,
        qdd: Option<&[f64]>,
        out: Out,
        bodies: Bodies,
    ) {
        self.local_poses(data, q);
        self.motions(data, qd, qdd);
        for i in 0..self.dof() {
            let inertia = &bodies.inertia(self, i);
            let (v, a) = (&data.velocity[i], &data.acceleration[i]);
            let f = inertia.mul_motion(a);
            data.force[i] = match qd {
                Some(_) => f.add(&v.cross_force(&inertia.mul_motion(v))),
                None => f,
            };
        }
        let tau = match out {
            Out::Tau => &mut data.tau,
            Out::Gravity => &mut data.gravity,
        };
        for (i, (joint, axis)) in self.joints().iter().zip(self.axes()).enumerate().rev() {
            tau[i] = axis.share(joint.kind, &data.force[i]);
            if i > 0 {
                let to_parent = data.local[i].act_force(&data.force[i]);
                data.force[i - 1] = data.force[i - 1].add(&to_parent);
            }
        }
    }

    /// Inverse dynamics: `τ = M(q) q̈ + C(q, q̇) q̇ + g(q)`, N·m or N per joint.
    pub fn rnea<'d>(
        &self,
        data: &'d mut ChainData,
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
    ) -> &'d DVector<f64> {
        super::check(self, data, &[q, qd, qdd]);
        self.newton_euler(data, q, Some(qd), Some(qdd), Out::Tau, Bodies::Own);
        &data.tau
    }

    /// `C(q, q̇) q̇ + g(q)`: RNEA at `q̈ = 0` (Pinocchio's `nonLinearEffects`), into `tau()`.
    pub fn nonlinear_effects<'d>(
        &self,
        data: &'d mut ChainData,
        q: &[f64],
        qd: &[f64],
    ) -> &'d DVector<f64> {
        super::check(self, data, &[q, qd]);
        self.newton_euler(data, q, Some(qd), None, Out::Tau, Bodies::Own);
        &data.tau
    }

    /// `g(q)`: RNEA at `q̇ = q̈ = 0` (Pinocchio's `computeGeneralizedGravity`).
    pub fn gravity_torques<'d>(&self, data: &'d mut ChainData, q: &[f64]) -> &'d DVector<f64> {
        super::check(self, data, &[q]);
        self.newton_euler(data, q, None, None, Out::Gravity, Bodies::Own);
        &data.gravity
    }

    /// CRBA: the joint-space inertia `M(q)` (symmetric, both triangles filled). Composite
    /// inertias `I^c_i = I_i + Σ_children ⁱX*_c I^c_c ᶜX_i` from the tip down; then
    /// `F = I^c_i S_i`, `M_ii = S_iᵀ F`, and for each ancestor `j` of `i`,
    /// `F ← ʲ⁻¹X*_j F`, `M_ij = M_ji = S_jᵀ F` (RBDA eq. 6.17–6.20).
    pub fn crba<'d>(&self, data: &'d mut ChainData, q: &[f64]) -> &'d DMatrix<f64> {
        super::check(self, data, &[q]);
        self.composite_rigid_body(data, q, Bodies::Own);
        &data.mass
    }

    /// `τ = M̂ q̈ + Ĉ q̇ + ĝ` by RNEA with the inertial parameters `pi` (10 per body, in
    /// `parameters()`'s order) in place of the chain's own, into `tau()`. `pi` need not be
    /// physically consistent: the arithmetic is linear in it (`= Y(q, q̇, q̈) pi`).
    pub fn rnea_with<'d>(
        &self,
        data: &'d mut ChainData,
        pi: &[f64],
        q: &[f64],
        qd: &[f64],
        qdd: &[f64],
    ) -> &'d DVector<f64> {
        super::check(self, data, &[q, qd, qdd]);
        check_parameters(self, pi);
        self.newton_euler(
            data,
            q,
            Some(qd),
            Some(qdd),
            Out::Tau,
            Bodies::Parameters(pi),
        );
        &data.tau
    }

    /// `Ĉ q̇ + ĝ` with the parameters `pi`, into `tau()`.
    pub fn nonlinear_effects_with<'d>(
        &self,
        data: &'d mut ChainData,
        pi: &[f64],
        q: &[f64],
        qd: &[f64],
    ) -> &'d DVector<f64> {
        super::check(self, data, &[q, qd]);
        check_parameters(self, pi);
        self.newton_euler(data, q, Some(qd), None, Out::Tau, Bodies::Parameters(pi));
        &data.tau
    }

    /// `ĝ(q)` with the parameters `pi`, into `gravity()`.
    pub fn gravity_torques_with<'d>(
        &self,
        data: &'d mut ChainData,
        pi: &[f64],
        q: &[f64],
    ) -> &'d DVector<f64> {
        super::check(self, data, &[q]);
        check_parameters(self, pi);
        self.newton_euler(data, q, None, None, Out::Gravity, Bodies::Parameters(pi));
        &data.gravity
    }

    /// `M̂(q)` by CRBA with the parameters `pi` in place of the chain's own, into
    /// `mass_matrix()`. Symmetric; positive definite only if `pi` is physically plausible enough
    /// (a controller checks with a Cholesky factorisation).
    pub fn crba_with<'d>(
        &self,
        data: &'d mut ChainData,
        pi: &[f64],
        q: &[f64],
    ) -> &'d DMatrix<f64> {
        super::check(self, data, &[q]);
        check_parameters(self, pi);
        self.composite_rigid_body(data, q, Bodies::Parameters(pi));
        &data.mass
    }

    /// CRBA's two passes into `data.mass`, with the inertias of `bodies`.
    fn composite_rigid_body(&self, data: &mut ChainData, q: &[f64], bodies: Bodies) {
        self.local_poses(data, q);
        let joints = self.joints();
        for (i, composite) in data.composite.iter_mut().enumerate() {
            *composite = bodies.inertia(self, i);
        }
        let axes = self.axes();
        for i in (0..joints.len()).rev() {
            let mut f = data.composite[i].mul_motion(&joints[i].subspace());
            data.mass[(i, i)] = axes[i].share(joints[i].kind, &f);
            for j in (0..i).rev() {
                f = data.local[j + 1].act_force(&f);
                let m = axes[j].share(joints[j].kind, &f);
                data.mass[(i, j)] = m;
                data.mass[(j, i)] = m;
            }
            if i > 0 {
                let carried = data.composite[i].transformed(&data.local[i]);
                data.composite[i - 1] = data.composite[i - 1].add(&carried);
            }
        }
    }
}
