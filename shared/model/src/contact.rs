//! The environment the slave touches (docs/model.md §3.2). `f_e` is the force the slave applies
//! to the environment, so it points into the obstacle; the slave feels `-f_e`.

use crate::mediation::PlaneModel;
use crate::signals::{Kinematics, TaskVector, translation, translational};
use crate::xyz::Xyz;

/// A contact model, as written in the scenario's `[environment]` table.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)
)]
pub enum ContactModel {
    /// Soft tissue anchored at the slave's start: `f_e = K_e (x_s - x_s(0)) + B_e v_s`.
    SpringDamper {
        /// `K_e`, N/m.
        #[cfg_attr(feature = "serde", serde(default = "default_tissue_stiffness"))]
        stiffness: f64,
        /// `B_e`, N·s/m.
        #[cfg_attr(feature = "serde", serde(default = "default_tissue_damping"))]
        damping: f64,
    },
    /// No contact: `f_e = 0`.
    Free {},
    /// A unilateral wall: `f_e = max(0, K δ + B n·v_s) n` while `δ = n·x_s - offset > 0`.
    Wall {
        /// Outward normal into the wall (normalised where the force is computed).
        normal: Xyz,
        /// Surface position along `n`, m; default `n·x_s(0)`.
        offset: Option<f64>,
        /// `K`, N/m.
        stiffness: f64,
        /// `B`, N·s/m.
        #[cfg_attr(feature = "serde", serde(default))]
        damping: f64,
    },
    /// Hunt–Crossley: `f_e = max(0, K δ^p + B δ^p n·v_s) n` while `δ > 0`.
    HuntCrossley {
        /// Normal into the obstacle (normalised where the force is computed).
        normal: Xyz,
        /// Surface position along `n`, m; default `n·x_s(0)`.
        offset: Option<f64>,
        /// `K`, N/m^p.
        stiffness: f64,
        /// `B`, N·s/m^(p+1).
        #[cfg_attr(feature = "serde", serde(default))]
        damping: f64,
        /// `p`.
        #[cfg_attr(feature = "serde", serde(default = "default_exponent"))]
        exponent: f64,
    },
}

fn default_tissue_stiffness() -> f64 {
    1000.0
}
fn default_tissue_damping() -> f64 {
    10.0
}
#[cfg(feature = "serde")]
fn default_exponent() -> f64 {
    1.5
}

impl Default for ContactModel {
    fn default() -> Self {
        ContactModel::SpringDamper {
            stiffness: default_tissue_stiffness(),
            damping: default_tissue_damping(),
        }
    }
}

/// A contact model bound to the slave's start: anchor and surface offsets resolved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    model: ContactModel,
    anchor: TaskVector,
}

impl Contact {
    /// Binds `model` to the slave's start position `x_s(0)`.
    pub fn new(model: ContactModel, x_s0: TaskVector) -> Self {
        Contact {
            model,
            anchor: x_s0,
        }
    }

    /// A wall's or Hunt–Crossley surface: its unit normal `n` and its position along `n`, as
    /// given or through the slave's start.
    fn plane(&self, normal: Xyz, offset: Option<f64>) -> (TaskVector, f64) {
        let n = normal.task().normalize();
        let surface = offset.unwrap_or_else(|| n.dot(&self.anchor));
        (n, surface)
    }

    /// A one-sided surface's force on `tool`: along its normal, `law(δ, n·v)` of the depth `δ`
    /// and the inward speed while `δ > 0`, never pulling.
    fn pressed(
        &self,
        normal: Xyz,
        offset: Option<f64>,
        tool: &Kinematics,
        law: impl Fn(f64, f64) -> f64,
    ) -> TaskVector {
        let (n, surface) = self.plane(normal, offset);
        let delta = n.dot(&tool.x) - surface;
        if delta > 0.0 {
            n * law(delta, n.dot(&tool.v)).max(0.0)
        } else {
            TaskVector::zeros()
        }
    }

    /// A wall as the plane a contact estimate models (docs/mediation.md §1), its surface where
    /// `force` puts it, confidence 1: what an estimate is judged against. `None` for any other
    /// environment.
    pub fn wall_plane(&self) -> Option<PlaneModel> {
        match self.model {
            ContactModel::Wall {
                normal,
                offset,
                stiffness,
                damping,
            } => {
                let (n, surface) = self.plane(normal, offset);
                Some(PlaneModel {
                    normal: translation(&n),
                    offset: surface,
                    stiffness,
                    damping,
                    confidence: 1.0,
                })
            }
            _ => None,
        }
    }

    /// `f_e(k)` for the slave's tip at tick `k`.
    pub fn force(&self, tool: &Kinematics) -> TaskVector {
        match self.model {
            ContactModel::SpringDamper { stiffness, damping } => {
                translational((tool.x - self.anchor) * stiffness + tool.v * damping)
            }
            ContactModel::Free {} => TaskVector::zeros(),
            ContactModel::Wall {
                normal,
                offset,
                stiffness,
                damping,
            } => self.pressed(normal, offset, tool, |delta, speed| {
                stiffness * delta + damping * speed
            }),
            ContactModel::HuntCrossley {
                normal,
                offset,
                stiffness,
                damping,
                exponent,
            } => self.pressed(normal, offset, tool, |delta, speed| {
                let dp = delta.powf(exponent);
                stiffness * dp + damping * dp * speed
            }),
        }
    }
}
