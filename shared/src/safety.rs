//! The safety guard of RUNTIME.md §5: stop before the arm reaches the singularity, leaves its
//! workspace, diverges from its partner or produces a non-finite value.
//!
//! The continuous-time stability proof does not hold for the sampled loop (MODEL.md §6), so a
//! run must watch for divergence rather than assume it away.

use nalgebra::Vector2;

use crate::scenario::SafetyConfig;
use crate::signals::{Kinematics, Trip};

/// The guard of one robot.
#[derive(Debug, Clone, Copy)]
pub struct Guard {
    min_abs_sin_q2: f64,
    max_position_error: f64,
    workspace_radius: f64,
    start: Vector2<f64>,
}

impl Guard {
    /// The guard for a robot whose tip starts at `start`.
    pub fn new(config: &SafetyConfig, start: Vector2<f64>) -> Self {
        Guard {
            min_abs_sin_q2: config.min_abs_sin_q2,
            max_position_error: config.max_position_error,
            workspace_radius: config.workspace_radius,
            start,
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
        if distance.is_nan() || distance > self.max_position_error {
            return Some(Trip::Divergence);
        }
        None
    }
}
