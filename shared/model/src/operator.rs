//! The human operator of docs/model.md §3.1: an intended force `f*(t)` applied through the
//! impedance of the hand that holds the master handle.

use std::path::PathBuf;

use nalgebra::Vector2;

use crate::signals::{Kinematics, TaskVector, from_planar, translational};

/// The hand's impedance: `f_h = f* - M_h a_m - B_h v_m - K_h (x_m - x_m(0))`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hand {
    /// `M_h`, kg.
    pub mass: f64,
    /// `B_h`, N·s/m.
    pub damping: f64,
    /// `K_h`, N/m.
    pub stiffness: f64,
}

impl Hand {
    /// The force the hand applies to the handle (docs/model.md §3.1); `x0` is the handle's start.
    pub fn force(&self, f_star: &TaskVector, handle: &Kinematics, x0: &TaskVector) -> TaskVector {
        // A hand holds the handle's position; what it does to its orientation is not modelled.
        // (Term by term, in the order of the planar arm's law, which its traces are pinned to.)
        f_star
            - translational(handle.a) * self.mass
            - translational(handle.v) * self.damping
            - translational(handle.x - x0) * self.stiffness
    }
}

/// The operator's intended force `f*(t)`, N, base frame.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)
)]
pub enum ForceProfile {
    /// `f* = amplitude · sin(omega t)`.
    Sine {
        /// Per-axis amplitude, N.
        amplitude: [f64; 2],
        /// Angular frequency, rad/s.
        omega: f64,
    },
    /// `f* = amplitude` from `at_s` on, zero before.
    Step {
        /// Per-axis amplitude, N.
        amplitude: [f64; 2],
        /// Time of the step, s.
        #[cfg_attr(feature = "serde", serde(default))]
        at_s: f64,
    },
    /// A linear sweep from `f0_hz` to `f1_hz` over `duration_s`, then a sine at `f1_hz`.
    Chirp {
        /// Per-axis amplitude, N.
        amplitude: [f64; 2],
        /// Start frequency, Hz.
        f0_hz: f64,
        /// End frequency, Hz.
        f1_hz: f64,
        /// Sweep length, s.
        duration_s: f64,
    },
    /// Forces read from a CSV file of rows `t,f1,f2`, linearly interpolated, held past the ends.
    File {
        /// The CSV file; relative paths are relative to the scenario file.
        path: PathBuf,
        /// The rows, loaded when the scenario is resolved.
        #[cfg_attr(feature = "serde", serde(skip))]
        rows: Vec<[f64; 3]>,
    },
}

impl Default for ForceProfile {
    fn default() -> Self {
        ForceProfile::Sine {
            amplitude: [100.0, 0.0],
            omega: 2.0,
        }
    }
}

impl ForceProfile {
    /// `f*(t)`.
    pub fn at(&self, t: f64) -> TaskVector {
        from_planar(&self.planar_at(t))
    }

    /// `f*(t)` in the plane of the profile's two coordinates.
    fn planar_at(&self, t: f64) -> Vector2<f64> {
        match self {
            ForceProfile::Sine { amplitude, omega } => {
                Vector2::from(*amplitude) * (omega * t).sin()
            }
            ForceProfile::Step { amplitude, at_s } => {
                if t >= *at_s {
                    Vector2::from(*amplitude)
                } else {
                    Vector2::zeros()
                }
            }
            ForceProfile::Chirp {
                amplitude,
                f0_hz,
                f1_hz,
                duration_s,
            } => {
                let tau = std::f64::consts::TAU;
                let sweep = (f1_hz - f0_hz) / duration_s;
                let phase = if t <= *duration_s {
                    tau * (f0_hz * t + 0.5 * sweep * t * t)
                } else {
                    tau * (f0_hz * duration_s + 0.5 * sweep * duration_s * duration_s)
                        + tau * f1_hz * (t - duration_s)
                };
                Vector2::from(*amplitude) * phase.sin()
            }
            ForceProfile::File { rows, .. } => interpolate(rows, t),
        }
    }
}

/// Linear interpolation in rows sorted by time; `rows` is never empty once resolved.
fn interpolate(rows: &[[f64; 3]], t: f64) -> Vector2<f64> {
    let (Some(first), Some(last)) = (rows.first(), rows.last()) else {
        return Vector2::zeros();
    };
    if t <= first[0] {
        return Vector2::new(first[1], first[2]);
    }
    if t >= last[0] {
        return Vector2::new(last[1], last[2]);
    }
    let i = rows.partition_point(|r| r[0] <= t);
    let (a, b) = (rows[i - 1], rows[i]);
    let s = (t - a[0]) / (b[0] - a[0]);
    Vector2::new(a[1] + s * (b[1] - a[1]), a[2] + s * (b[2] - a[2]))
}
