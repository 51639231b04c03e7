//! Model-mediated teleoperation's two halves (docs/mediation.md): the slave's estimate of the
//! contact it touches (`estimate`) and the master's local rendering of that estimate with
//! energy-bounded switching between models (`render`). Both are plain step functions; what
//! carries the estimate from slave to master is the runtime's business, not theirs.

pub mod estimate;
pub mod render;

use nalgebra::Vector3;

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

    /// The energy its spring holds with the tip at `x`, `½ K δ²` inside, J.
    pub fn potential(&self, x: &Vector3<f64>) -> f64 {
        let depth = self.depth(x).max(0.0);
        0.5 * self.stiffness.max(0.0) * depth * depth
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
