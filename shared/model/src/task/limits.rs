//! The limits a URDF gives each joint, held on a chain robot: a position or a speed beyond them
//! is a reason to stop safely, and a torque beyond the effort limit is clamped and counted, never
//! sent to the plant or a driver (docs/model.md §9.4).
//!
//! The check runs once a tick on the measured state and allocates nothing. A position limit gets
//! a small margin: a plant integrated at 1 kHz crosses its stop by a few µrad before a controller
//! could have reacted, and that alone must not end a run.

use std::fmt;

use crate::chain::{Chain, JointKind, Limits};

/// How far past a position limit a joint may go before it trips, rad for a revolute joint
/// (about 0.06°) and m for a prismatic one (1 mm).
pub const POSITION_MARGIN_RAD: f64 = 1e-3;
/// See `POSITION_MARGIN_RAD`.
pub const POSITION_MARGIN_M: f64 = 1e-3;

/// The first limit a state broke.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LimitTrip {
    /// Joint `joint` at `value`, outside `[lower, upper]` by more than the margin.
    Position {
        /// Index from the root, 0-based.
        joint: usize,
        /// Its position, rad or m.
        value: f64,
        /// The URDF's lower limit.
        lower: f64,
        /// The URDF's upper limit.
        upper: f64,
    },
    /// Joint `joint` moving at `value`, faster than `limit`.
    Velocity {
        /// Index from the root, 0-based.
        joint: usize,
        /// Its speed, rad/s or m/s (signed).
        value: f64,
        /// The URDF's velocity limit.
        limit: f64,
    },
    /// Joint `joint`'s position or speed is not a number.
    NonFinite {
        /// Index from the root, 0-based.
        joint: usize,
    },
}

impl fmt::Display for LimitTrip {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            LimitTrip::Position {
                joint,
                value,
                lower,
                upper,
            } => write!(
                f,
                "joint {} at {value:.4}, outside its limits [{lower:.4}, {upper:.4}]",
                joint + 1
            ),
            LimitTrip::Velocity {
                joint,
                value,
                limit,
            } => write!(
                f,
                "joint {} moving at {value:.3}, beyond its velocity limit {limit:.3}",
                joint + 1
            ),
            LimitTrip::NonFinite { joint } => {
                write!(f, "joint {}'s state is not finite", joint + 1)
            }
        }
    }
}

/// Each joint's limits, as the chain's URDF gave them, and the count of torques clamped.
#[derive(Debug, Clone)]
pub struct JointLimits {
    limits: Vec<(JointKind, Limits)>,
    clamped: u64,
}

impl JointLimits {
    /// The limits of `chain`'s joints, root to tip.
    pub fn of(chain: &Chain) -> Self {
        JointLimits {
            limits: chain.joints().iter().map(|j| (j.kind, j.limits)).collect(),
            clamped: 0,
        }
    }

    /// The first limit `q`, `qd` break, root first; `None` within all of them.
    pub fn check(&self, q: &[f64], qd: &[f64]) -> Option<LimitTrip> {
        assert_eq!(q.len(), self.limits.len(), "one position per joint");
        assert_eq!(qd.len(), self.limits.len(), "one speed per joint");
        for (joint, ((kind, l), (&value, &speed))) in
            self.limits.iter().zip(q.iter().zip(qd)).enumerate()
        {
            if !value.is_finite() || !speed.is_finite() {
                return Some(LimitTrip::NonFinite { joint });
            }
            let margin = match kind {
                JointKind::Revolute => POSITION_MARGIN_RAD,
                JointKind::Prismatic => POSITION_MARGIN_M,
            };
            if value < l.lower - margin || value > l.upper + margin {
                return Some(LimitTrip::Position {
                    joint,
                    value,
                    lower: l.lower,
                    upper: l.upper,
                });
            }
            if speed.abs() > l.velocity {
                return Some(LimitTrip::Velocity {
                    joint,
                    value: speed,
                    limit: l.velocity,
                });
            }
        }
        None
    }

    /// Clamps each torque into `±effort` in place and counts the entries it changed; a torque
    /// that is not a number becomes 0 (what a plant may safely be sent) and is counted too.
    /// Returns how many entries this call changed.
    pub fn clamp_effort(&mut self, tau: &mut [f64]) -> usize {
        assert_eq!(tau.len(), self.limits.len(), "one torque per joint");
        let mut changed = 0;
        for (t, (_, l)) in tau.iter_mut().zip(&self.limits) {
            let limited = if t.is_nan() {
                0.0
            } else {
                t.clamp(-l.effort, l.effort)
            };
            // A NaN compares unequal to everything, so it is counted here too.
            if limited != *t {
                *t = limited;
                changed += 1;
            }
        }
        self.clamped += changed as u64;
        changed
    }

    /// Torque entries clamped (or zeroed) since the start.
    pub fn clamped(&self) -> u64 {
        self.clamped
    }
}
