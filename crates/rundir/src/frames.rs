//! Each URDF arm's link poses for a viewer's 3-D panel: Foxglove's well-known
//! `foxglove.FrameTransforms` message (JSON encoding) on `/master/links` and `/slave/links`,
//! computed by forward kinematics from the joints a robot's telemetry carries.
//!
//! Frames are the URDF's link names behind a prefix per robot (`master/panda_link3`), so that a
//! 3-D panel's URDF layer with that frame prefix draws each arm where its telemetry puts it. The
//! two robots stand side by side in `world`: they are two arms at two sites, not one.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use schemars::JsonSchema;
use serde::Serialize;

use teleop_model::chain::{Chain, ChainData, Pose};
use teleop_scenario::Scenario;

/// The topics, master then slave.
pub const LINKS_TOPICS: [&str; 2] = ["/master/links", "/slave/links"];

/// The schema name a Foxglove viewer recognises the message by.
pub const SCHEMA_NAME: &str = "foxglove.FrameTransforms";

/// The frame both robots' roots are placed in.
pub const WORLD: &str = "world";

/// Ticks between two poses of an arm: 50 Hz at 1 kHz, smooth to the eye at a fraction of the
/// samples' bytes.
pub const EVERY_TICKS: u64 = 20;

/// Where each robot's root stands in `world`, m: the master at `y = −0.5`, the slave at `+0.5`.
const ROOT_Y: [f64; 2] = [-0.5, 0.5];

/// `foxglove.Time`.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
pub struct Timestamp {
    /// Whole seconds.
    pub sec: u32,
    /// Nanoseconds past `sec`.
    pub nsec: u32,
}

/// `foxglove.Vector3`.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
pub struct Vector {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// z, m.
    pub z: f64,
}

/// `foxglove.Quaternion`.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// `foxglove.FrameTransform`: the child frame's pose in the parent's (the frames' names
/// borrowed from the arm that holds them).
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct FrameTransform<'a> {
    /// When the pose held.
    pub timestamp: Timestamp,
    /// The frame the pose is given in.
    pub parent_frame_id: &'a str,
    /// The frame it places.
    pub child_frame_id: &'a str,
    /// The child's origin in the parent frame, m.
    pub translation: Vector,
    /// The child's orientation in the parent frame.
    pub rotation: Quaternion,
}

/// `foxglove.FrameTransforms`.
#[derive(Debug, Clone, Serialize, JsonSchema)]
#[schemars(rename = "FrameTransforms")]
pub struct FrameTransforms<'a> {
    /// One a frame.
    pub transforms: Vec<FrameTransform<'a>>,
}

/// One URDF arm's frames and the workspace to place them.
struct Arm {
    chain: Chain,
    data: ChainData,
    /// `<side>/<root link>`.
    root: String,
    /// `<side>/<link>` of each joint's body, root first.
    links: Vec<String>,
    /// `<side>/<tip link>`.
    tip: String,
    root_y: f64,
}

/// The link poses of a run's URDF arms.
pub struct ArmFrames {
    arms: [Arm; 2],
}

impl ArmFrames {
    /// The frames of `scenario`'s arms; `None` for the planar arm (its viewer is the plots).
    pub fn of(scenario: &Scenario) -> Option<ArmFrames> {
        let arm = |i: usize, side: &str, config: &teleop_scenario::ArmConfig| -> Option<Arm> {
            let chain = config.chain.clone()?;
            let named = |link: &str| format!("{side}/{link}");
            Some(Arm {
                data: ChainData::new(&chain),
                root: named(config.root_link.as_deref()?),
                links: chain.joints().iter().map(|j| named(&j.link)).collect(),
                tip: named(config.tip.as_deref()?),
                root_y: ROOT_Y[i],
                chain,
            })
        };
        Some(ArmFrames {
            arms: [
                arm(0, "master", &scenario.master)?,
                arm(1, "slave", &scenario.slave)?,
            ],
        })
    }

    /// Robot `robot`'s (0 master, 1 slave) frames at joint positions `q`, stamped `time_ns`:
    /// its root in `world`, each body and the tip in its root.
    pub fn at(&mut self, robot: usize, q: &[f64], time_ns: u64) -> FrameTransforms<'_> {
        let arm = &mut self.arms[robot];
        let timestamp = Timestamp {
            sec: (time_ns / 1_000_000_000) as u32,
            nsec: (time_ns % 1_000_000_000) as u32,
        };
        let n = arm.chain.dof();
        let tip = *arm.chain.forward_kinematics(&mut arm.data, &q[..n]);
        let place = Pose::from_translation(Vector3::new(0.0, arm.root_y, 0.0));
        let arm = &*arm;
        let root = arm.root.as_str();
        let mut transforms = vec![frame(timestamp, WORLD, root, &place)];
        for (link, pose) in arm.links.iter().zip(arm.data.joint_poses()) {
            transforms.push(frame(timestamp, root, link, pose));
        }
        transforms.push(frame(timestamp, root, &arm.tip, &tip));
        FrameTransforms { transforms }
    }
}

/// `child`'s `pose` in `parent`, at `timestamp`.
fn frame<'a>(
    timestamp: Timestamp,
    parent: &'a str,
    child: &'a str,
    pose: &Pose,
) -> FrameTransform<'a> {
    FrameTransform {
        timestamp,
        parent_frame_id: parent,
        child_frame_id: child,
        translation: Vector {
            x: pose.translation.x,
            y: pose.translation.y,
            z: pose.translation.z,
        },
        rotation: quaternion(&pose.rotation),
    }
}

/// A rotation matrix as a unit quaternion.
fn quaternion(r: &Matrix3<f64>) -> Quaternion {
    let rotation = nalgebra::Rotation3::from_matrix_unchecked(*r);
    let q = UnitQuaternion::from_rotation_matrix(&rotation);
    Quaternion {
        x: q.i,
        y: q.j,
        z: q.k,
        w: q.w,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quarter_turn_about_z_is_its_quaternion() {
        let r = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let q = quaternion(&r);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((q.z - h).abs() < 1e-12 && (q.w - h).abs() < 1e-12, "{q:?}");
        assert!(q.x.abs() < 1e-12 && q.y.abs() < 1e-12, "{q:?}");
    }

    #[test]
    fn the_planar_arm_has_no_frames() {
        assert!(ArmFrames::of(&Scenario::paper()).is_none());
    }
}
