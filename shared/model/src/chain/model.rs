//! The immutable model of a serial arm (docs/model.md §8): its joints from root to tip, each with
//! its placement, axis, limits and the inertia of the body it moves, and the tip's placement.
//!
//! A `Chain` is built from plain data and checked once; the algorithms then take it by reference
//! with a `ChainData` workspace (`data.rs`), as Pinocchio's `Model` and `Data`.

use std::fmt;

use nalgebra::Vector3;

use super::spatial::{Force, Inertia, Motion, Pose, axis_rotation};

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
    /// The link whose frame is this joint's body frame (the URDF joint's child), as a viewer
    /// names it: run.mcap's link poses are published under it.
    pub link: String,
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
        joint_pose(&self.placement, self.kind, Axis::of(&self.axis), q)
    }
}

/// A joint's axis as the algorithms use it. Most URDF joints turn about, or slide along, an axis
/// of their own frame (every joint of the Panda, the UR5 and planar2 does): then `placement ·
/// Rot(a, q)` is two columns of the placement mixed by `cos q` and `sin q` (12 products instead
/// of Rodrigues' 54), and `S_iᵀ f` is one entry of `f`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Axis {
    /// `sign · e_k`, exactly (as `<axis xyz="0 0 1"/>` or `"0 -1 0"` reads).
    Frame {
        /// 0, 1 or 2: x, y or z.
        k: usize,
        /// 1 or −1.
        sign: f64,
    },
    /// Any other unit vector.
    Other(Vector3<f64>),
}

impl Axis {
    /// The kind of the unit vector `axis`.
    pub(crate) fn of(axis: &Vector3<f64>) -> Axis {
        for k in 0..3 {
            let (i, j) = ((k + 1) % 3, (k + 2) % 3);
            if axis[i] == 0.0 && axis[j] == 0.0 && axis[k].abs() == 1.0 {
                return Axis::Frame { k, sign: axis[k] };
            }
        }
        Axis::Other(*axis)
    }

    /// `S_iᵀ f` for a joint of `kind` about or along this axis: the moment (revolute) or the
    /// force (prismatic) along it.
    pub(crate) fn share(&self, kind: JointKind, f: &Force) -> f64 {
        let along = match kind {
            JointKind::Revolute => &f.angular,
            JointKind::Prismatic => &f.linear,
        };
        match self {
            Axis::Frame { k, sign } => sign * along[*k],
            Axis::Other(a) => a.dot(along),
        }
    }
}

/// `placement · J(q)` for a joint of `kind` about or along `axis` (`Joint::local_pose`).
#[inline]
pub(crate) fn joint_pose(placement: &Pose, kind: JointKind, axis: Axis, q: f64) -> Pose {
    let (r, p) = (&placement.rotation, &placement.translation);
    match (kind, axis) {
        (JointKind::Revolute, Axis::Frame { k, sign }) => {
            // Rot(e_k, θ) takes e_i to c e_i + s e_j and e_j to −s e_i + c e_j ((i, j, k)
            // cyclic), so R Rot has columns c R_i + s R_j, c R_j − s R_i and R_k. sin is odd,
            // so sign · sin q is sin(sign · q) exactly.
            let (s, c) = q.sin_cos();
            let s = sign * s;
            // Constant column indices, so that each arm compiles to straight-line code.
            let (i, j) = match k {
                0 => (1, 2),
                1 => (2, 0),
                _ => (0, 1),
            };
            let (ri, rj) = (r.column(i), r.column(j));
            let mut rotation = *r;
            rotation.set_column(i, &(ri * c + rj * s));
            rotation.set_column(j, &(rj * c - ri * s));
            Pose::new(rotation, *p)
        }
        (JointKind::Revolute, Axis::Other(a)) => Pose::new(r * axis_rotation(&a, q), *p),
        (JointKind::Prismatic, Axis::Frame { k, sign }) => {
            Pose::new(*r, p + r.column(k) * (sign * q))
        }
        (JointKind::Prismatic, Axis::Other(a)) => Pose::new(*r, placement.act_point(&(a * q))),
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
    /// Each joint's axis, sorted once into the frame axes and the others.
    axes: Vec<Axis>,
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
            axes: joints.iter().map(|j| Axis::of(&j.axis)).collect(),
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

    /// Each joint's axis, as the algorithms use it.
    pub(crate) fn axes(&self) -> &[Axis] {
        &self.axes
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

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix3;

    /// The frame-axis shortcut gives what Rodrigues' formula gives, for every signed frame axis,
    /// both kinds and a placement that mixes all three axes.
    #[test]
    fn a_frame_axis_joint_pose_is_the_general_one() {
        let placement = Pose::from_xyz_rpy([0.3, -0.2, 0.7], [0.4, -1.1, 2.5]);
        for k in 0..3 {
            for sign in [1.0, -1.0] {
                let mut a = Vector3::zeros();
                a[k] = sign;
                assert_eq!(Axis::of(&a), Axis::Frame { k, sign });
                for kind in [JointKind::Revolute, JointKind::Prismatic] {
                    for q in [-2.7, -0.3, 0.0, 0.9, 3.1] {
                        let fast = joint_pose(&placement, kind, Axis::of(&a), q);
                        let general = joint_pose(&placement, kind, Axis::Other(a), q);
                        let dr: Matrix3<f64> = fast.rotation - general.rotation;
                        let dp = fast.translation - general.translation;
                        assert!(
                            dr.amax() < 1e-15 && dp.amax() < 1e-15,
                            "{k} {sign} {kind:?} {q}"
                        );
                    }
                }
                let f = Force {
                    linear: Vector3::new(1.0, 2.0, 3.0),
                    angular: Vector3::new(-4.0, 5.0, -6.0),
                };
                for kind in [JointKind::Revolute, JointKind::Prismatic] {
                    assert_eq!(Axis::of(&a).share(kind, &f), Axis::Other(a).share(kind, &f));
                }
            }
        }
        let tilted = Vector3::new(0.0, 1.0, 1.0).normalize();
        assert_eq!(Axis::of(&tilted), Axis::Other(tilted));
    }
}
