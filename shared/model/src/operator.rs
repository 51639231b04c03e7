//! The human operator of docs/model.md §3.1: an intended force `f*(t)` applied through the
//! impedance of the hand that holds the master handle.

use std::path::PathBuf;

use nalgebra::{Vector2, Vector3};

use crate::signals::{Kinematics, TaskVector, translational};
use crate::task::rotation_error;
use crate::xyz::Xyz;

/// The hand's impedance: `f_h = f* - M_h a_m - B_h v_m - K_h (x_m - x_m(0))`, and where it holds
/// the handle's orientation too (a pose task), the moment
/// `n_h = −K_hr e_o − B_hr ω_m` with `e_o` the rotation from the start orientation to the
/// handle's (`task::rotation_error`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hand {
    /// `M_h`, kg.
    pub mass: f64,
    /// `B_h`, N·s/m.
    pub damping: f64,
    /// `K_h`, N/m.
    pub stiffness: f64,
    /// `K_hr`, N·m/rad (0: the hand leaves the orientation free).
    pub rotational_stiffness: f64,
    /// `B_hr`, N·m·s/rad.
    pub rotational_damping: f64,
}

impl Hand {
    /// The force the hand applies to the handle (docs/model.md §3.1); `x0` is the handle's start.
    pub fn force(&self, f_star: &TaskVector, handle: &Kinematics, x0: &TaskVector) -> TaskVector {
        // (Term by term, in the order of the planar arm's law, which its traces are pinned to.)
        let f = f_star
            - translational(handle.a) * self.mass
            - translational(handle.v) * self.damping
            - translational(handle.x - x0) * self.stiffness;
        if self.rotational_stiffness == 0.0 && self.rotational_damping == 0.0 {
            return f;
        }
        let (now, start) = (crate::body::pose(&handle.x), crate::body::pose(x0));
        let e = rotation_error(&now.rotation, &start.rotation);
        let w = Vector3::new(handle.v[3], handle.v[4], handle.v[5]);
        let n = -e * self.rotational_stiffness - w * self.rotational_damping;
        TaskVector::new(f[0], f[1], f[2], n.x, n.y, n.z)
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
    /// `f* = amplitude · sin(omega t)`, or with `phase`, `f*_i = amplitude_i sin(omega t + phase_i)`
    /// (an ellipse rather than a line, for a hand in three dimensions).
    Sine {
        /// Per-axis amplitude, N.
        amplitude: Xyz,
        /// Angular frequency, rad/s.
        omega: f64,
        /// Per-axis phase, rad.
        #[cfg_attr(
            feature = "serde",
            serde(default, skip_serializing_if = "Option::is_none")
        )]
        phase: Option<Xyz>,
    },
    /// `f* = amplitude` from `at_s` on, zero before.
    Step {
        /// Per-axis amplitude, N.
        amplitude: Xyz,
        /// Time of the step, s.
        #[cfg_attr(feature = "serde", serde(default))]
        at_s: f64,
    },
    /// A linear sweep from `f0_hz` to `f1_hz` over `duration_s`, then a sine at `f1_hz`.
    Chirp {
        /// Per-axis amplitude, N.
        amplitude: Xyz,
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
            amplitude: Xyz::planar(100.0, 0.0),
            omega: 2.0,
            phase: None,
        }
    }
}

impl ForceProfile {
    /// `f*(t)`.
    pub fn at(&self, t: f64) -> TaskVector {
        let xyz = match self {
            ForceProfile::Sine {
                amplitude,
                omega,
                phase: None,
            } => amplitude.vector() * (omega * t).sin(),
            ForceProfile::Sine {
                amplitude,
                omega,
                phase: Some(phase),
            } => {
                let (a, p) = (amplitude.vector(), phase.vector());
                Vector3::from_fn(|i, _| a[i] * (omega * t + p[i]).sin())
            }
            ForceProfile::Step { amplitude, at_s } => {
                if t >= *at_s {
                    amplitude.vector()
                } else {
                    Vector3::zeros()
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
                amplitude.vector() * phase.sin()
            }
            ForceProfile::File { rows, .. } => {
                let f = interpolate(rows, t);
                Vector3::new(f[0], f[1], 0.0)
            }
        };
        TaskVector::new(xyz[0], xyz[1], xyz[2], 0.0, 0.0, 0.0)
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
