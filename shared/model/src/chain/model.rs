//! The immutable model of a serial arm (docs/model.md §8): its joints from root to tip, each with
//! its placement, axis, limits and the inertia of the body it moves, and the tip's placement.
//!
//! A `Chain` is built from plain data and checked once; the algorithms then take it by reference
//! with a `ChainData` workspace (`data.rs`), as Pinocchio's `Model` and `Data`.

use std::fmt;

use nalgebra::Vector3;

use super::spatial::{Inertia, Motion, Pose, axis_rotation};

/// Standard gravity, m/s²: what a `Chain` pulls with unless told otherwise.
pub const STANDARD_GRAVITY: f64 = 9.81;

/// How a joint moves its body relative to its joint frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointKind {
    /// A rotation by `q` rad about the axis (a URDF `revolute` or `continuous` joint).
    Revolute,
    /// A translation by `q` m along the axis (a URDF `prismatic` joint).
    Prismatic,
}

/// What the joint may do. A `continuous` joint has infinite position limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Lowest position, rad or m (`-∞` for none).
    pub lower: f64,
    /// Highest position, rad or m (`+∞` for none).
    pub upper: f64,
    /// Largest speed, rad/s or m/s (`+∞` for none).
    pub velocity: f64,
    /// Largest torque or force, N·m or N (`+∞` for none).
    pub effort: f64,
}

impl Limits {
    /// No limit at all.
    pub const NONE: Limits = Limits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        velocity: f64::INFINITY,
        effort: f64::INFINITY,
    };
}

/// One joint and the body it moves, as plain data.
///
/// Frames: joint `i`'s frame is fixed in body `i` and coincides, at `q_i = 0`, with the frame
/// `placement` puts in the parent's (body `i − 1`'s joint frame, or the root frame for the first
/// joint). This is URDF's convention: a link's frame is its parent joint's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    /// The joint's name (the URDF joint's), for messages and look-ups.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// The axis in the joint frame (normalised by `Chain::new`).
    pub axis: Vector3<f64>,
    /// `ᵖM_i`: the joint frame in its parent's frame at `q_i = 0`.
    pub placement: Pose,
    /// Position, velocity and effort limits.
    pub limits: Limits,
    /// The inertia of the body the joint moves (with everything welded to it), in the joint
    /// frame.
    pub inertia: Inertia,
}

impl Joint {
    /// `S_i`, the joint's motion subspace in its own frame: `(0, a)` revolute, `(a, 0)`
    /// prismatic.
    pub fn subspace(&self) -> Motion {
        match self.kind {
            JointKind::Revolute => Motion {
                linear: Vector3::zeros(),
                angular: self.axis,
            },
            JointKind::Prismatic => Motion {
                linear: self.axis,
                angular: Vector3::zeros(),
            },
        }
    }

    /// `ᵖM_i(q) = placement · J(q)`, with `J(q) = (Rot(a, q), 0)` revolute or `(I, a q)`
    /// prismatic.
    pub fn local_pose(&self, q: f64) -> Pose {
        match self.kind {
            JointKind::Revolute => Pose::new(
                self.placement.rotation * axis_rotation(&self.axis, q),
                self.placement.translation,
            ),
            JointKind::Prismatic => Pose::new(
                self.placement.rotation,
                self.placement.act_point(&(self.axis * q)),
            ),
        }
    }
}

/// Why a chain cannot be built.
#[derive(Debug, Clone, PartialEq)]
pub enum ChainError {
    /// A chain needs at least one joint.
    NoJoints,
    /// A joint's axis is zero or not finite.
    BadAxis {
        /// The joint.
        joint: String,
    },
    /// A placement is not finite or its rotation not orthonormal with determinant 1.
    BadPlacement {
        /// The joint, or `"tip"`.
        joint: String,
    },
    /// A body's mass is negative or not finite, or its inertia not finite.
    BadInertia {
        /// The joint whose body it is.
        joint: String,
    },
    /// `lower > upper`, a NaN, or a negative velocity or effort limit.
    BadLimits {
        /// The joint.
        joint: String,
    },
    /// Gravity is not finite.
    BadGravity,
}

impl fmt::Display for ChainError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ChainError::NoJoints => write!(f, "a chain needs at least one joint"),
            ChainError::BadAxis { joint } => {
                write!(f, "joint `{joint}`: its axis is zero or not finite")
            }
            ChainError::BadPlacement { joint } => write!(
                f,
                "joint `{joint}`: its placement is not finite or not a proper rotation"
            ),
            ChainError::BadInertia { joint } => write!(
                f,
                "joint `{joint}`: its body's mass is negative, or its inertia not finite"
            ),
            ChainError::BadLimits { joint } => write!(
                f,
                "joint `{joint}`: its limits have lower > upper, a NaN, or a negative speed or effort"
            ),
            ChainError::BadGravity => write!(f, "gravity must be finite"),
        }
    }
}

impl std::error::Error for ChainError {}

/// A serial arm: joints from root to tip, a tip frame fixed in the last body, and gravity along
/// `−z` of the root frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    joints: Vec<Joint>,
    tip: Pose,
    gravity: f64,
}

impl Chain {
    /// Checks and builds a chain with standard gravity (9.81 m/s² along `−z` of the root frame).
    /// Axes are normalised.
    pub fn new(joints: Vec<Joint>, tip: Pose) -> Result<Chain, ChainError> {
        Chain::with_gravity(joints, tip, STANDARD_GRAVITY)
    }

    /// As `new`, with `gravity` m/s² along `−z` of the root frame (0 for none).
    pub fn with_gravity(
        mut joints: Vec<Joint>,
        tip: Pose,
        gravity: f64,
    ) -> Result<Chain, ChainError> {
        if joints.is_empty() {
            return Err(ChainError::NoJoints);
        }
        if !gravity.is_finite() {
            return Err(ChainError::BadGravity);
        }
        for joint in &mut joints {
            let name = || joint.name.clone();
            let norm = joint.axis.norm();
            if !(norm.is_finite() && norm > 0.0) {
                return Err(ChainError::BadAxis { joint: name() });
            }
            joint.axis /= norm;
            if !proper(&joint.placement) {
                return Err(ChainError::BadPlacement { joint: name() });
            }
            let pi = joint.inertia.parameters();
            if !(pi.iter().all(|x| x.is_finite()) && pi[0] >= 0.0) {
                return Err(ChainError::BadInertia { joint: name() });
            }
            let l = &joint.limits;
            let ok = l.lower <= l.upper && l.velocity >= 0.0 && l.effort >= 0.0;
            if !ok {
                return Err(ChainError::BadLimits { joint: name() });
            }
        }
        if !proper(&tip) {
            return Err(ChainError::BadPlacement {
                joint: "tip".into(),
            });
        }
        Ok(Chain {
            joints,
            tip,
            gravity,
        })
    }

    /// The number of joints `n` (= degrees of freedom).
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The joints, root to tip.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// `ⁿM_tip`: the tip frame in the last joint's frame.
    pub fn tip(&self) -> &Pose {
        &self.tip
    }

    /// Gravity's magnitude along `−z` of the root frame, m/s².
    pub fn gravity(&self) -> f64 {
        self.gravity
    }

    /// The inertial parameters `π` (10 n) in Pinocchio's order, joint by joint: `Y π = τ`.
    /// Allocates: call it once, not per tick.
    pub fn parameters(&self) -> Vec<f64> {
        self.joints
            .iter()
            .flat_map(|j| j.inertia.parameters())
            .collect()
    }
}

/// Finite, and a rotation: `RᵀR = I` and `det R = 1` to round-off.
fn proper(pose: &Pose) -> bool {
    let finite = pose
        .rotation
        .iter()
        .chain(pose.translation.iter())
        .all(|x| x.is_finite());
    let r = &pose.rotation;
    finite
        && (r.transpose() * r - nalgebra::Matrix3::identity()).amax() < 1e-9
        && (r.determinant() - 1.0).abs() < 1e-9
}
