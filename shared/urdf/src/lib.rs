//! URDF text to teleop-model's `Chain` (docs/model.md §8.5): the joints from the root link to a
//! chosen tip link, with every link that does not move on its own welded into the body that
//! carries it, as Pinocchio's URDF reader and `buildReducedModel` do.
//!
//! The model crate knows nothing of files or XML; this crate is where a robot description
//! becomes plain data. XML is read by `urdf-rs`; everything after that is here.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use nalgebra::{Matrix3, Vector3};
use teleop_model::chain::{
    Chain, ChainError, Inertia, Joint, JointKind, Limits, Pose, STANDARD_GRAVITY,
};
use urdf_rs::{JointLimit, JointType};

/// Why a URDF does not give a chain; each names the element at fault.
#[derive(Debug, thiserror::Error)]
pub enum UrdfError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    File {
        /// The file.
        path: PathBuf,
        /// What reading it said.
        source: std::io::Error,
    },
    /// The text is not URDF that `urdf-rs` reads (bad XML, a missing attribute, a bad number).
    #[error("unparseable URDF: {0}")]
    Xml(String),
    /// Two links, or two joints, share a name.
    #[error("{element} `{name}` is defined twice")]
    Duplicate {
        /// `"link"` or `"joint"`.
        element: &'static str,
        /// The name.
        name: String,
    },
    /// A joint names a link that is not defined.
    #[error("joint `{joint}`: its {role} link `{link}` is not defined")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// `"parent"` or `"child"`.
        role: &'static str,
        /// The missing link.
        link: String,
    },
    /// A link is the child of two joints: not a tree.
    #[error("link `{link}` is the child of two joints, `{first}` and `{second}`")]
    TwoParents {
        /// The link.
        link: String,
        /// One joint.
        first: String,
        /// The other.
        second: String,
    },
    /// Not exactly one link is nobody's child.
    #[error("a robot has one root link (a link that is no joint's child); this one has {roots:?}")]
    Roots {
        /// The links that are no joint's child.
        roots: Vec<String>,
    },
    /// A link cannot be reached from the root: the joints make a loop.
    #[error("link `{link}` is not connected to the root link `{root}` (the joints make a loop)")]
    Loop {
        /// The link.
        link: String,
        /// The root.
        root: String,
    },
    /// The requested tip link is not in the file.
    #[error("no link named `{0}` (the tip)")]
    NoSuchTip(String),
    /// Nothing moves between the root and the tip.
    #[error(
        "no revolute, continuous or prismatic joint between the root `{root}` and the tip `{tip}`"
    )]
    NoMovableJoint {
        /// The root link.
        root: String,
        /// The tip link.
        tip: String,
    },
    /// A joint on the chain is of a kind a serial chain of 1-DoF joints cannot hold.
    #[error(
        "joint `{joint}`: a {kind} joint cannot be on the chain (revolute, continuous, prismatic and fixed only)"
    )]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// `"floating"`, `"planar"` or `"spherical"`.
        kind: &'static str,
    },
    /// A joint on the chain follows another (`<mimic>`): it is not a degree of freedom.
    #[error(
        "joint `{joint}`: a mimic joint cannot be on the chain (it would not be a degree of freedom)"
    )]
    Mimic {
        /// The joint.
        joint: String,
    },
    /// A revolute or prismatic joint without `<limit>` (URDF requires one; `continuous` is the
    /// revolute joint without position limits).
    #[error(
        "joint `{joint}`: a {kind} joint needs a <limit> (use `continuous` for a revolute joint without limits)"
    )]
    NoLimit {
        /// The joint.
        joint: String,
        /// `"revolute"` or `"prismatic"`.
        kind: &'static str,
    },
    /// The link a joint moves has no inertial, and nothing with mass is welded to it.
    #[error(
        "link `{link}`, moved by joint `{joint}`, has no <inertial> (or a zero mass) and nothing with mass is fixed to it"
    )]
    NoInertial {
        /// The joint's child link.
        link: String,
        /// The joint.
        joint: String,
    },
    /// The joints read, but not as a chain (a zero axis, a negative mass, inverted limits).
    #[error(transparent)]
    Chain(#[from] ChainError),
}

/// A chain as read from a URDF, with what the reader did to the file's links to get it: which
/// links each body is made of, which are fixed in space, which joints it locked. The chain alone
/// is what the runtime needs; the rest is for a person checking the reading (`teleop model`).
#[derive(Debug, Clone)]
pub struct Reading {
    /// The chain, root to tip.
    pub chain: Chain,
    /// The root link (the one link that is no joint's child).
    pub root: String,
    /// The tip link.
    pub tip: String,
    /// For each joint of the chain, the links welded into the body it moves: its child link
    /// first, then the others in the file's order.
    pub bodies: Vec<Vec<String>>,
    /// The links welded to the root (the root included), in the file's order: fixed in space,
    /// so out of the dynamics.
    pub fixed_in_space: Vec<String>,
    /// Their mass, kg.
    pub fixed_mass: f64,
    /// The joints that are not the chain's and not fixed (the Panda's fingers, joints past the
    /// tip), in the file's order: locked at zero, their child links welded to their parents.
    pub locked: Vec<String>,
}

/// The chain from the root link to link `tip` of the URDF `text`, with standard gravity
/// (9.81 m/s² along `−z` of the root link's frame).
pub fn chain_from_str(text: &str, tip: &str) -> Result<Chain, UrdfError> {
    chain_from_str_with_gravity(text, tip, STANDARD_GRAVITY)
}

/// As `chain_from_str`, with `gravity` m/s² along `−z` of the root link's frame.
pub fn chain_from_str_with_gravity(
    text: &str,
    tip: &str,
    gravity: f64,
) -> Result<Chain, UrdfError> {
    Ok(read_str_with_gravity(text, tip, gravity)?.chain)
}

/// The chain to link `tip` of the URDF file at `path`, with standard gravity. Meshes are not
/// read: dynamics do not need them.
pub fn chain_from_file(path: impl AsRef<Path>, tip: &str) -> Result<Chain, UrdfError> {
    Ok(read_file(path, tip)?.chain)
}

/// As `chain_from_str`, with what was welded and locked on the way.
pub fn read_str(text: &str, tip: &str) -> Result<Reading, UrdfError> {
    read_str_with_gravity(text, tip, STANDARD_GRAVITY)
}

/// As `chain_from_str_with_gravity`, with what was welded and locked on the way.
pub fn read_str_with_gravity(text: &str, tip: &str, gravity: f64) -> Result<Reading, UrdfError> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Xml(e.to_string()))?;
    build(&robot, tip, gravity)
}

/// As `chain_from_file`, with what was welded and locked on the way.
pub fn read_file(path: impl AsRef<Path>, tip: &str) -> Result<Reading, UrdfError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|source| UrdfError::File {
        path: path.to_path_buf(),
        source,
    })?;
    read_str(&text, tip)
}

/// Where a link sits: in which body (`None`: welded to the root, so fixed in space) and where in
/// that body's joint frame.
#[derive(Clone, Copy)]
struct Placed {
    body: Option<usize>,
    pose: Pose,
}

/// `<origin xyz rpy>` as a placement.
fn pose(origin: &urdf_rs::Pose) -> Pose {
    Pose::from_xyz_rpy(*origin.xyz, *origin.rpy)
}

/// A link's `<inertial>` in the link frame: the centre of mass at `origin.xyz`, the inertia
/// tensor given in axes turned by `origin.rpy`, so `I_link = R I Rᵀ`.
fn link_inertia(inertial: &urdf_rs::Inertial) -> Inertia {
    let i = &inertial.inertia;
    let tensor = Matrix3::new(
        i.ixx, i.ixy, i.ixz, //
        i.ixy, i.iyy, i.iyz, //
        i.ixz, i.iyz, i.izz,
    );
    let frame = pose(&inertial.origin);
    let r = frame.rotation;
    Inertia::new(
        inertial.mass.value,
        frame.translation,
        r * tensor * r.transpose(),
    )
}

fn build(robot: &urdf_rs::Robot, tip: &str, gravity: f64) -> Result<Reading, UrdfError> {
    // Names, and each link's parent joint.
    let mut links: HashMap<&str, usize> = HashMap::new();
    for (k, link) in robot.links.iter().enumerate() {
        if links.insert(&link.name, k).is_some() {
            return Err(UrdfError::Duplicate {
                element: "link",
                name: link.name.clone(),
            });
        }
    }
    let mut joint_names: HashMap<&str, usize> = HashMap::new();
    let mut parent_joint: HashMap<&str, usize> = HashMap::new();
    let mut children: HashMap<&str, Vec<usize>> = HashMap::new();
    for (k, joint) in robot.joints.iter().enumerate() {
        if joint_names.insert(&joint.name, k).is_some() {
            return Err(UrdfError::Duplicate {
                element: "joint",
                name: joint.name.clone(),
            });
        }
        for (role, link) in [("parent", &joint.parent.link), ("child", &joint.child.link)] {
            if !links.contains_key(link.as_str()) {
                return Err(UrdfError::UnknownLink {
                    joint: joint.name.clone(),
                    role,
                    link: link.clone(),
                });
            }
        }
        if let Some(&first) = parent_joint.get(joint.child.link.as_str()) {
            return Err(UrdfError::TwoParents {
                link: joint.child.link.clone(),
                first: robot.joints[first].name.clone(),
                second: joint.name.clone(),
            });
        }
        parent_joint.insert(&joint.child.link, k);
        children.entry(&joint.parent.link).or_default().push(k);
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|l| !parent_joint.contains_key(l))
        .collect();
    let [root] = roots[..] else {
        return Err(UrdfError::Roots {
            roots: roots.iter().map(|r| r.to_string()).collect(),
        });
    };
    if !links.contains_key(tip) {
        return Err(UrdfError::NoSuchTip(tip.to_string()));
    }

    // The path root → tip: the joints whose child is the tip or one of its ancestors.
    let mut path = Vec::new();
    let mut link = tip;
    while let Some(&k) = parent_joint.get(link) {
        path.push(k);
        link = &robot.joints[k].parent.link;
        if path.len() > robot.joints.len() {
            return Err(UrdfError::Loop {
                link: tip.to_string(),
                root: root.to_string(),
            });
        }
    }
    path.reverse();

    // The joints of the chain: the movable ones on the path, checked.
    let mut movable = Vec::new();
    for &k in &path {
        let joint = &robot.joints[k];
        let kind = match joint.joint_type {
            JointType::Fixed => continue,
            JointType::Revolute | JointType::Continuous | JointType::Prismatic => joint,
            JointType::Floating => return unsupported(joint, "floating"),
            JointType::Planar => return unsupported(joint, "planar"),
            JointType::Spherical => return unsupported(joint, "spherical"),
        };
        if kind.mimic.is_some() {
            return Err(UrdfError::Mimic {
                joint: joint.name.clone(),
            });
        }
        movable.push(k);
    }
    if movable.is_empty() {
        return Err(UrdfError::NoMovableJoint {
            root: root.to_string(),
            tip: tip.to_string(),
        });
    }

    // Every link's body and its pose in that body's joint frame, from the root down. A movable
    // joint on the path starts a body whose frame is its child link's; any other joint (fixed,
    // or off the path, taken at its zero position) welds its child to its parent's body.
    let mut placed: Vec<Option<Placed>> = vec![None; robot.links.len()];
    let mut placements = vec![Pose::IDENTITY; movable.len()];
    placed[links[root]] = Some(Placed {
        body: None,
        pose: Pose::IDENTITY,
    });
    let mut todo = vec![root];
    while let Some(parent) = todo.pop() {
        let at = placed[links[parent]].expect("placed before its children");
        for &k in children.get(parent).map(Vec::as_slice).unwrap_or_default() {
            let joint = &robot.joints[k];
            let origin = at.pose.compose(&pose(&joint.origin));
            let child = match movable.iter().position(|&m| m == k) {
                Some(body) => {
                    placements[body] = origin;
                    Placed {
                        body: Some(body),
                        pose: Pose::IDENTITY,
                    }
                }
                None => Placed {
                    body: at.body,
                    pose: origin,
                },
            };
            placed[links[joint.child.link.as_str()]] = Some(child);
            todo.push(&joint.child.link);
        }
    }

    // Each body's inertia: its links' inertias carried into its frame and added (parallel
    // axes, `Inertia::transformed`). Links welded to the root are fixed in space and drop out.
    let mut inertias = vec![Inertia::ZERO; movable.len()];
    let mut bodies: Vec<Vec<String>> = movable
        .iter()
        .map(|&k| vec![robot.joints[k].child.link.clone()])
        .collect();
    let (mut fixed_in_space, mut fixed_mass) = (Vec::new(), 0.0);
    for (link, at) in robot.links.iter().zip(&placed) {
        let Some(at) = at else {
            return Err(UrdfError::Loop {
                link: link.name.clone(),
                root: root.to_string(),
            });
        };
        match at.body {
            Some(body) => {
                let carried = link_inertia(&link.inertial).transformed(&at.pose);
                inertias[body] = inertias[body].add(&carried);
                if link.name != bodies[body][0] {
                    bodies[body].push(link.name.clone());
                }
            }
            None => {
                fixed_in_space.push(link.name.clone());
                fixed_mass += link.inertial.mass.value;
            }
        }
    }
    let locked = robot
        .joints
        .iter()
        .enumerate()
        .filter(|(k, j)| j.joint_type != JointType::Fixed && !movable.contains(k))
        .map(|(_, j)| j.name.clone())
        .collect();

    let mut joints = Vec::with_capacity(movable.len());
    for (body, &k) in movable.iter().enumerate() {
        let joint = &robot.joints[k];
        if inertias[body].mass() == 0.0 {
            return Err(UrdfError::NoInertial {
                link: joint.child.link.clone(),
                joint: joint.name.clone(),
            });
        }
        joints.push(Joint {
            name: joint.name.clone(),
            link: joint.child.link.clone(),
            kind: match joint.joint_type {
                JointType::Prismatic => JointKind::Prismatic,
                _ => JointKind::Revolute,
            },
            axis: Vector3::from(*joint.axis.xyz),
            placement: placements[body],
            limits: limits(joint)?,
            inertia: inertias[body],
        });
    }
    let tip_pose = placed[links[tip]].expect("every link is placed").pose;
    Ok(Reading {
        chain: Chain::with_gravity(joints, tip_pose, gravity)?,
        root: root.to_string(),
        tip: tip.to_string(),
        bodies,
        fixed_in_space,
        fixed_mass,
        locked,
    })
}

fn unsupported<T>(joint: &urdf_rs::Joint, kind: &'static str) -> Result<T, UrdfError> {
    Err(UrdfError::UnsupportedJoint {
        joint: joint.name.clone(),
        kind,
    })
}

/// `<limit>` as `Limits`. urdf-rs reads a missing `<limit>` as all zeros, so that is "none":
/// refused for revolute and prismatic joints (URDF requires it), no limit at all for a
/// continuous one. A continuous joint's `lower` and `upper` are ignored, as URDF says.
fn limits(joint: &urdf_rs::Joint) -> Result<Limits, UrdfError> {
    let given = joint.limit != JointLimit::default();
    let l = &joint.limit;
    match joint.joint_type {
        JointType::Continuous if given => Ok(Limits {
            velocity: l.velocity,
            effort: l.effort,
            ..Limits::NONE
        }),
        JointType::Continuous => Ok(Limits::NONE),
        _ if !given => Err(UrdfError::NoLimit {
            joint: joint.name.clone(),
            kind: if joint.joint_type == JointType::Prismatic {
                "prismatic"
            } else {
                "revolute"
            },
        }),
        _ => Ok(Limits {
            lower: l.lower,
            upper: l.upper,
            velocity: l.velocity,
            effort: l.effort,
        }),
    }
}
