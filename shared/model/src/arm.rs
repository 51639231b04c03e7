//! The two-link planar arm of docs/model.md §1: the truth that each plant integrates.
//!
//! `ArmModel` holds the constant facts of one robot (masses, lengths); states are passed in, so
//! the same model serves the plant, the tests and the safety guard.

use nalgebra::{Matrix2, Vector2, Vector3};

/// True physical parameters of one arm: point masses at the elbow and the tip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmModel {
    /// Mass at the end of link 1, kg.
    pub m1: f64,
    /// Mass at the tip, kg.
    pub m2: f64,
    /// Length of link 1, m.
    pub l1: f64,
    /// Length of link 2, m.
    pub l2: f64,
}

impl ArmModel {
    /// The paper's arm: `m1 = 2.3 kg, m2 = 4.6 kg, l1 = l2 = 0.5 m`.
    pub const PAPER: ArmModel = ArmModel {
        m1: 2.3,
        m2: 4.6,
        l1: 0.5,
        l2: 0.5,
    };

    /// The paper's parameter vector `θ = [m2, m1, m2 l2 / l1]` for this arm (docs/model.md §2.1).
    pub fn theta(&self) -> Vector3<f64> {
        Vector3::new(self.m2, self.m1, self.m2 * self.l2 / self.l1)
    }

    /// Tip position `x = [l1 c1 + l2 c12, l1 s1 + l2 s12]`, base frame, m.
    pub fn forward_kinematics(&self, q: &Vector2<f64>) -> Vector2<f64> {
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        Vector2::new(self.l1 * c1 + self.l2 * c12, self.l1 * s1 + self.l2 * s12)
    }

    /// Joint angles that put the tip at `x`, on the elbow side of `elbow` (the sign of `q2`);
    /// `None` outside the reachable annulus.
    pub fn inverse_kinematics(&self, x: &Vector2<f64>, elbow: f64) -> Option<Vector2<f64>> {
        let (l1, l2) = (self.l1, self.l2);
        let c2 = (x.norm_squared() - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        if !(-1.0..=1.0).contains(&c2) {
            return None;
        }
        let q2 = c2.acos().copysign(elbow);
        let q1 = x[1].atan2(x[0]) - (l2 * q2.sin()).atan2(l1 + l2 * q2.cos());
        Some(Vector2::new(q1, q2))
    }

    /// Jacobian `J = ∂x/∂q`, so that `v = J q̇`.
    pub fn jacobian(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        Matrix2::new(
            -self.l1 * s1 - self.l2 * s12,
            -self.l2 * s12,
            self.l1 * c1 + self.l2 * c12,
            self.l2 * c12,
        )
    }

    /// The velocity-product term of the tip acceleration, `J̇ q̇`.
    pub fn jdot_qdot(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Vector2<f64> {
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        let w = qd[0] + qd[1];
        Vector2::new(
            -self.l1 * c1 * qd[0] * qd[0] - self.l2 * c12 * w * w,
            -self.l1 * s1 * qd[0] * qd[0] - self.l2 * s12 * w * w,
        )
    }

    /// Joint-space inertia `M(q)`.
    pub fn joint_inertia(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        let (m1, m2, l1, l2) = (self.m1, self.m2, self.l1, self.l2);
        let c2 = q[1].cos();
        let m12 = m2 * l2 * (l2 + l1 * c2);
        Matrix2::new(
            l1 * l1 * (m1 + m2) + m2 * l2 * l2 + 2.0 * m2 * l1 * l2 * c2,
            m12,
            m12,
            m2 * l2 * l2,
        )
    }

    /// Coriolis and centrifugal torques `V(q, q̇)`.
    pub fn joint_bias(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Vector2<f64> {
        let h = self.m2 * self.l1 * self.l2 * q[1].sin();
        Vector2::new(-h * qd[1] * (2.0 * qd[0] + qd[1]), h * qd[0] * qd[0])
    }

    /// Joint acceleration under a Cartesian tip force: `q̈ = M⁻¹ (Jᵀ f - V)`.
    pub fn forward_dynamics(
        &self,
        q: &Vector2<f64>,
        qd: &Vector2<f64>,
        f: &Vector2<f64>,
    ) -> Vector2<f64> {
        let tau = self.jacobian(q).transpose() * f - self.joint_bias(q, qd);
        solve_spd(&self.joint_inertia(q), &tau)
    }

    /// Kinetic energy `½ q̇ᵀ M q̇`, J (the arm moves in a horizontal plane: no potential).
    pub fn kinetic_energy(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> f64 {
        0.5 * qd.dot(&(self.joint_inertia(q) * qd))
    }
}

/// Solves `M x = b` for a 2×2 symmetric positive definite `M` by Cramer's rule: no failure path,
/// since the joint inertia of a real arm is never singular.
fn solve_spd(m: &Matrix2<f64>, b: &Vector2<f64>) -> Vector2<f64> {
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    Vector2::new(
        (m[(1, 1)] * b[0] - m[(0, 1)] * b[1]) / det,
        (m[(0, 0)] * b[1] - m[(1, 0)] * b[0]) / det,
    )
}
