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

/// `(n, m)` of a law for `chain` under `config`, checked: a task no larger than the arm, a posture
/// for every joint and, for an adaptive law, a rate per parameter.
fn dims(chain: &Chain, config: &ChainControllerConfig, adaptive: bool) -> (usize, usize) {
    let (n, m) = (chain.dof(), config.task.dim());
    assert!(m <= n, "a task of {m} coordinates for {n} joints");
    assert_eq!(config.posture.q0.len(), n, "q_0 for {n} joints");
    if adaptive {
        assert_eq!(config.rates.len(), 10 * n, "a rate per parameter");
    }
    (n, m)
}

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

/// Which parameters `factor_inertia` factored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Factored {
    /// The ones asked for.
    Asked,
    /// `M(π̂)` did not factor at this `q` (the guard checked `π̂` at the previous one only);
    /// `π̂(0)`'s did, and stands in for this tick.
    Initial,
    /// Not even `π̂(0)`'s: the state itself is not finite.
    Neither,
}

/// `M(pi, q)` into `mass`, Cholesky-factored in place, or `M(initial, q)` where `M(pi, q)` is not
/// positive definite.
fn factor_inertia(
    chain: &Chain,
    data: &mut crate::chain::ChainData,
    mass: &mut nalgebra::DMatrix<f64>,
    pi: &[f64],
    initial: &[f64],
    q: &[f64],
) -> Factored {
    mass.copy_from(chain.crba_with(data, pi, q));
    if linalg::cholesky_in_place(mass) {
        return Factored::Asked;
    }
    mass.copy_from(chain.crba_with(data, initial, q));
    if linalg::cholesky_in_place(mass) {
        Factored::Initial
    } else {
        Factored::Neither
    }
}
