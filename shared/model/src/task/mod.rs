//! Bilateral controllers for any serial chain and an `m`-dimensional task (docs/model.md §9):
//! the proposed law, the baseline and P+d of the closed-form 2-link controllers, written for `n`
//! joints with the chain's kinematics and the estimated parameters `π̂`, each with workspaces
//! sized at construction so that a tick allocates nothing.
//!
//! The closed-form controllers (`proposed.rs`, `baseline.rs`, `pd.rs` at the crate root) stay as
//! they are; on the planar arm these laws give the same task forces (`tests/task.rs`).

mod baseline;
mod config;
mod estimates;
mod inputs;
mod inverse;
mod limits;
pub mod linalg;
mod motion;
mod pd;
mod proposed;

pub use baseline::ChainBaseline;
pub use config::{ChainControllerConfig, Posture, TaskGains, rates_per_kind};
pub use estimates::{Estimates, ParameterBounds};
pub use inputs::ChainInputs;
pub use inverse::TaskInverse;
pub use limits::{JointLimits, LimitTrip, POSITION_MARGIN_M, POSITION_MARGIN_RAD};
pub use motion::{TaskKind, TaskMotion, rotation_error};
pub use pd::ChainPd;
pub use proposed::ChainProposed;

use crate::chain::{Chain, Inertia, Joint};

/// `chain`'s kinematics with the bodies' inertias replaced by `pi` (10 per body): what a
/// controller may know of its arm, so that no code path of it can reach the true masses.
fn kinematic_model(chain: &Chain, pi: &[f64]) -> Chain {
    assert_eq!(pi.len(), 10 * chain.dof(), "ten parameters per body");
    let joints: Vec<Joint> = chain
        .joints()
        .iter()
        .zip(pi.chunks_exact(10))
        .map(|(joint, body)| Joint {
            inertia: Inertia::from_parameters(body.try_into().expect("ten parameters")),
            ..joint.clone()
        })
        .collect();
    // π̂(0) may hold a negative mass only if the caller's box allows it; the chain refuses that,
    // and so does a controller.
    Chain::with_gravity(joints, *chain.tip(), chain.gravity()).expect("π̂(0) with masses ≥ 0")
}
