//! Model-mediated teleoperation's two halves (docs/mediation.md): the slave's estimate of the
//! contact it touches (`estimate`) and the master's local rendering of that estimate with
//! energy-bounded switching between models (`render`). Both are plain step functions; what
//! carries the estimate from slave to master is the runtime's business, not theirs.

pub mod estimate;
pub mod render;

use nalgebra::Vector3;

use crate::signals::{Kinematics, TaskVector, translation};

pub use estimate::ContactEstimator;
pub use render::ModelRenderer;

/// A contact as a plane: `f_e = max(0, K δ + B n·v) n` while `δ = n·x − d > 0`, the scenario's
/// wall in form (`contact.rs`), with the estimator's confidence in it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaneModel {
    /// `n`, unit, into the obstacle.
    pub normal: Vector3<f64>,
    /// `d`: the surface's position along `n`, m.
    pub offset: f64,
    /// `K`, N/m.
    pub stiffness: f64,
    /// `B`, N·s/m.
    pub damping: f64,
    /// In `[0, 1]`: how well the model predicted the forces it was fitted to.
    pub confidence: f64,
}

impl PlaneModel {
    /// `δ = n·x − d`, m: how deep `x` is in the obstacle (negative outside).
    pub fn depth(&self, x: &Vector3<f64>) -> f64 {
        self.normal.dot(x) - self.offset
    }

    /// The force a tip at `x` moving at `v` applies to the modelled obstacle, as `f_e` is
    /// measured: into it, zero outside it and never pulling.
    pub fn force(&self, x: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        let depth = self.depth(x);
        if depth <= 0.0 || self.stiffness <= 0.0 {
            return Vector3::zeros();
        }
        let push = self.stiffness * depth + self.damping.max(0.0) * self.normal.dot(v);
        self.normal * push.max(0.0)
    }

    /// Whether it may be rendered: confident enough (`threshold`), stiff, and finite. Both halves
    /// ask it, the renderer of what it offers the hand, the slave of what it holds back from.
    pub fn renderable(&self, threshold: f64) -> bool {
        self.confidence >= threshold
            && self.stiffness > 0.0
            && self.stiffness.is_finite()
            && self.offset.is_finite()
            && self.normal.iter().all(|c| c.is_finite())
    }

    /// The energy its spring holds with the tip at `x`, `½ K δ²` inside, J.
    pub fn potential(&self, x: &Vector3<f64>) -> f64 {
        let depth = self.depth(x).max(0.0);
        0.5 * self.stiffness.max(0.0) * depth * depth
    }
}

/// The slave's reference held back from a contact the hand does not feel (docs/mediation.md
/// §4): no deeper in `model` than the operator's push `f_h` would hold a tip against it,
/// `δ ≤ (n·f_h)⁺ / K̂`, and not moving in any further. `index` maps the reference into the
/// slave's frame, where the model is. Without it a slave behind a long delay follows an
/// unresisted master into the wall: 1.1 kN against a 40 N hand at 500 ms (2026-12-25).
pub fn hold_back(
    model: &PlaneModel,
    reference: &mut Kinematics,
    index: TaskVector,
    push: &TaskVector,
) {
    let n = model.normal;
    let allowed = n.dot(&translation(push)).max(0.0) / model.stiffness;
    let excess = model.depth(&translation(&(reference.x + index))) - allowed;
    if excess <= 0.0 {
        return;
    }
    let inward_v = n.dot(&translation(&reference.v)).max(0.0);
    let inward_a = n.dot(&translation(&reference.a)).max(0.0);
    for i in 0..3 {
        reference.x[i] -= excess * n[i];
        reference.v[i] -= inward_v * n[i];
        reference.a[i] -= inward_a * n[i];
    }
}

/// The estimator's and the renderer's settings, the scenario's `[mediation]`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct MediationConfig {
    /// `λ` in `(0, 1]`: the weight of the past in the fit, per tick (1: never forget).
    pub forgetting: f64,
    /// In `[0, 1]`: a model below this confidence is not rendered.
    pub confidence_threshold: f64,
    /// The contact is on while `|f_e|` exceeds this, N.
    pub contact_force: f64,
    /// The energy the renderer may put into the hand by switching models, J: its reserve.
    pub switching_reserve_j: f64,
    /// The slave's position gain `K_sp` while it tracks the delayed master, 1/s² (in place of
    /// `controller.ksp`: no force error pulls the slave along then).
    pub tracking_kp: f64,
    /// The slave's velocity gain `K_sv` while it tracks the delayed master, 1/s.
    pub tracking_kv: f64,
}

impl Default for MediationConfig {
    fn default() -> Self {
        MediationConfig {
            forgetting: 0.999,
            confidence_threshold: 0.5,
            contact_force: 1.0,
            switching_reserve_j: 0.1,
            tracking_kp: 400.0,
            tracking_kv: 40.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall() -> PlaneModel {
        PlaneModel {
            normal: Vector3::x(),
            offset: 0.1,
            stiffness: 10_000.0,
            damping: 50.0,
            confidence: 0.99,
        }
    }

    fn moving(x: f64, v: f64, a: f64) -> Kinematics {
        Kinematics {
            x: TaskVector::new(x, 0.2, 0.0, 0.0, 0.0, 0.0),
            v: TaskVector::new(v, 0.3, 0.0, 0.0, 0.0, 0.0),
            a: TaskVector::new(a, -0.4, 0.0, 0.0, 0.0, 0.0),
        }
    }

    #[test]
    fn a_reference_deep_in_an_unfelt_wall_is_held_where_the_hand_would_hold_it() {
        // 5 cm in, pushed with 20 N: held 2 mm in (10 kN/m), no longer moving in; the motion
        // along the wall is kept.
        let push = TaskVector::new(20.0, 7.0, 0.0, 0.0, 0.0, 0.0);
        let mut r = moving(0.15, 0.5, 3.0);
        hold_back(&wall(), &mut r, TaskVector::zeros(), &push);
        assert!((r.x[0] - 0.102).abs() < 1e-12, "{}", r.x);
        assert_eq!((r.v[0], r.a[0]), (0.0, 0.0));
        assert_eq!((r.x[1], r.v[1], r.a[1]), (0.2, 0.3, -0.4));
        // In the partner's frame: the index maps it into the slave's, where the wall is.
        let mut r = moving(0.15, 0.5, 3.0);
        let index = TaskVector::new(-0.01, 0.0, 0.0, 0.0, 0.0, 0.0);
        hold_back(&wall(), &mut r, index, &push);
        assert!((r.x[0] + index[0] - 0.102).abs() < 1e-12, "{}", r.x);
        // Withdrawing, it keeps its outward motion.
        let mut r = moving(0.15, -0.5, -3.0);
        hold_back(&wall(), &mut r, TaskVector::zeros(), &push);
        assert_eq!((r.v[0], r.a[0]), (-0.5, -3.0));
    }

    #[test]
    fn a_reference_the_hand_would_hold_there_or_outside_is_left_alone() {
        let push = TaskVector::new(20.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        for x in [0.05, 0.1, 0.101, 0.102] {
            let mut r = moving(x, 0.5, 3.0);
            hold_back(&wall(), &mut r, TaskVector::zeros(), &push);
            assert_eq!(r, moving(x, 0.5, 3.0), "at {x}");
        }
        // A hand pulling back holds nothing inside: the reference goes to the surface.
        let mut r = moving(0.102, 0.5, 3.0);
        hold_back(&wall(), &mut r, TaskVector::zeros(), &(-push));
        assert!((r.x[0] - 0.1).abs() < 1e-12, "{}", r.x);
    }
}
