//! The safety guard of docs/runtime.md §5: stop before the arm reaches the singularity, leaves its
//! workspace, diverges from its partner or produces a non-finite value.
//!
//! The continuous-time stability proof does not hold for the sampled loop (docs/model.md §6), so a
//! run must watch for divergence rather than assume it away.

use nalgebra::Vector2;

use crate::signals::{Kinematics, Trip};

/// `[safety]`: the guard of docs/runtime.md §5 and the safe states.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct SafetyConfig {
    /// Silent or invalid remote ticks before the safe state.
    pub watchdog_ticks: u32,
    /// Smallest allowed `|sin q2|` (distance to the singularity).
    pub min_abs_sin_q2: f64,
    /// Largest allowed `|x_m - x_s|`, m.
    pub max_position_error: f64,
    /// Largest allowed distance of a tip from its start, m.
    pub workspace_radius: f64,
    /// Damping of the safe states, N·s/m.
    pub safe_damping: f64,
    /// Stiffness with which the slave holds its position in its safe state, N/m.
    pub hold_stiffness: f64,
    /// Whether a robot may leave the watchdog's safe state once its inputs are back.
    pub recover: bool,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            watchdog_ticks: 20,
            min_abs_sin_q2: 0.05,
            max_position_error: 0.5,
            workspace_radius: 0.6,
            safe_damping: 20.0,
            hold_stiffness: 200.0,
            recover: false,
        }
    }
}

/// The guard of one robot.
#[derive(Debug, Clone, Copy)]
pub struct Guard {
    min_abs_sin_q2: f64,
    max_position_error: f64,
    workspace_radius: f64,
    start: Vector2<f64>,
    /// Whether this robot checks the divergence from its partner.
    divergence: bool,
}

impl Guard {
    /// The guard for a robot whose tip starts at `start`.
    pub fn new(config: &SafetyConfig, start: Vector2<f64>) -> Self {
        Guard {
            min_abs_sin_q2: config.min_abs_sin_q2,
            max_position_error: config.max_position_error,
            workspace_radius: config.workspace_radius,
            start,
            divergence: true,
        }
    }

    /// The same guard without the divergence check: for the master under a delay-tolerant
    /// layer, whose hand is legitimately ahead of the old slave sample it holds; the slave
    /// still checks itself against the master sample it holds (docs/passivity.md §1).
    pub fn without_divergence(self) -> Self {
        Guard {
            divergence: false,
            ..self
        }
    }

    /// The first violated limit for the robot's state at this tick, if any.
    pub fn check(
        &self,
        q: &Vector2<f64>,
        local: &Kinematics,
        remote_x: &Vector2<f64>,
    ) -> Option<Trip> {
        let finite = q
            .iter()
            .chain(local.x.iter())
            .chain(local.v.iter())
            .chain(local.a.iter());
        if !finite.into_iter().all(|v| v.is_finite()) {
            return Some(Trip::NonFinite);
        }
        if q[1].sin().abs() < self.min_abs_sin_q2 {
            return Some(Trip::Singularity);
        }
        if (local.x - self.start).norm() > self.workspace_radius {
            return Some(Trip::Workspace);
        }
        // A NaN distance (a non-finite remote sample) counts as divergence too.
        let distance = (local.x - remote_x).norm();
        if self.divergence && (distance.is_nan() || distance > self.max_position_error) {
            return Some(Trip::Divergence);
        }
        None
    }
}
