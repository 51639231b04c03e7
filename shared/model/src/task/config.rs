//! The constant part of a chain controller (docs/model.md §9): the scalar gains by their names
//! in §4–§5 and `pd.rs`, the posture task that holds a redundant arm's null space, and the
//! estimates' start, bounds and adaptation rates.

use super::estimates::ParameterBounds;
use super::motion::TaskKind;
use crate::gains::{ControllerConfig, InertiaMode};

/// The scalar gains, each the same as in the closed-form controllers, applied to every one of
/// the `m` task coordinates. A `Pose` task's orientation rows (rad, rad/s, N·m) weigh a radian as
/// `orientation_length` metres: the force-like gains (`K_d`, P+d's `K` and `B`) are multiplied
/// there by `ℓ²`, the force-error gains `C2`, `C3` divided by `ℓ²`, and the proposed update
/// weighs those rows by `ℓ²` (docs/model.md §9.3). The acceleration gains (`K_v`, `K_p`, `α`)
/// need no weight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskGains {
    /// `α`, 1/s.
    pub alpha: f64,
    /// `K_mv`, 1/s.
    pub kmv: f64,
    /// `K_sv`, 1/s.
    pub ksv: f64,
    /// `K_mp`, 1/s².
    pub kmp: f64,
    /// `K_sp`, 1/s².
    pub ksp: f64,
    /// `C2`, 1/kg.
    pub c2: f64,
    /// `C3`, 1/kg.
    pub c3: f64,
    /// Remark 2's variant or the adaptive `M̂`.
    pub inertia: InertiaMode,
    /// Baseline `λ`, 1/s.
    pub lambda: f64,
    /// Baseline `K_d`, N·s/m.
    pub kd: f64,
    /// P+d `K`, N/m.
    pub pd_kp: f64,
    /// P+d `B`, N·s/m.
    pub pd_damping: f64,
    /// `ℓ`, m: how many metres a radian of orientation error counts as (1 weighs them alike).
    pub orientation_length: f64,
}

impl TaskGains {
    /// The weight of task row `i`: 1 for a translation row, `ℓ²` for an orientation row.
    pub fn row_weight(&self, i: usize) -> f64 {
        if i < 3 {
            1.0
        } else {
            self.orientation_length * self.orientation_length
        }
    }

    /// The scalar gains of a closed-form configuration (its `θ` fields have no meaning here), with
    /// `ℓ = 1 m` (the planar task has no orientation rows).
    pub fn from_config(c: &ControllerConfig) -> TaskGains {
        TaskGains {
            alpha: c.alpha,
            kmv: c.kmv,
            ksv: c.ksv,
            kmp: c.kmp,
            ksp: c.ksp,
            c2: c.c2,
            c3: c.c3,
            inertia: c.inertia,
            lambda: c.lambda,
            kd: c.kd,
            pd_kp: c.pd_kp,
            pd_damping: c.pd_damping,
            orientation_length: 1.0,
        }
    }
}

/// The posture task in the null space of a redundant arm's task (docs/model.md §9.2):
/// `q̈_0 = −K_0v q̇ − K_0p (q − q_0)`. With `m = n` it has no effect.
#[derive(Debug, Clone, PartialEq)]
pub struct Posture {
    /// `q_0`, rad (or m), one per joint.
    pub q0: Vec<f64>,
    /// `K_0p`, 1/s².
    pub kp: f64,
    /// `K_0v`, 1/s.
    pub kv: f64,
}

/// One side's chain controller.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainControllerConfig {
    /// The task's coordinates.
    pub task: TaskKind,
    /// The scalar gains.
    pub gains: TaskGains,
    /// The null-space posture.
    pub posture: Posture,
    /// `π̂(0)`, 10 per body in `Chain::parameters()`'s order. P+d uses it as its (fixed) model
    /// for gravity and the null-space inertia.
    pub estimates: Vec<f64>,
    /// The projection's box.
    pub bounds: ParameterBounds,
    /// The diagonal of this side's `L_md` or `L_sd` (proposed) or `Γ` (baseline), one per
    /// parameter.
    pub rates: Vec<f64>,
}

/// Adaptation rates with one value per kind of parameter, for every body: the mass, the three
/// first moments, the six rotational inertias (their units differ by metres, so one rate for all
/// would adapt the inertias far slower than the masses).
pub fn rates_per_kind(n: usize, mass: f64, first_moment: f64, rotational: f64) -> Vec<f64> {
    let body = [
        mass,
        first_moment,
        first_moment,
        first_moment,
        rotational,
        rotational,
        rotational,
        rotational,
        rotational,
        rotational,
    ];
    body.repeat(n)
}
