//! Any serial arm as a rigid-body chain (docs/model.md §8): the model (`Chain`, built from plain
//! data such as a URDF reader gives) apart from its workspace (`ChainData`), as in Pinocchio,
//! so that the per-tick algorithms allocate nothing.
//!
//! Conventions, the same as Pinocchio's so that the two compare entry by entry:
//! - spatial vectors are `(linear, angular)`, a body's velocity and acceleration in its own joint
//!   frame (`spatial.rs`);
//! - gravity is `g` m/s² along `−z` of the root frame (9.81 by default);
//! - the tip Jacobian is Pinocchio's `LOCAL_WORLD_ALIGNED`: `J q̇ = (ṗ_tip, ω_tip)`, the tip
//!   origin's velocity and the tip's angular velocity, both in root-frame axes; `J̇ q̇` is the
//!   tip's classical acceleration `(p̈, ω̇)` at `q̈ = 0`;
//! - inertial parameters are `[m, m c_x, m c_y, m c_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]` per body,
//!   in its joint frame, the rotational inertia about the joint frame's origin.

mod data;
mod dynamics;
mod kinematics;
mod model;
mod regressor;
pub mod spatial;

pub use data::ChainData;
pub use model::{Chain, ChainError, Joint, JointKind, Limits, STANDARD_GRAVITY};
pub use regressor::{BodyRegressor, body_regressor, body_regressor_split};
pub use spatial::{Force, Inertia, Motion, Pose};

/// Panics unless `data` was made for `chain` and every vector has one entry per joint: a
/// mismatch is a programming error, not a state to recover from.
fn check(chain: &Chain, data: &ChainData, vectors: &[&[f64]]) {
    let n = chain.dof();
    assert_eq!(data.dof(), n, "ChainData made for another chain");
    for v in vectors {
        assert_eq!(
            v.len(),
            n,
            "a joint vector of {} entries for {n} joints",
            v.len()
        );
    }
}
