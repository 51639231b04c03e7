//! The shipped URDFs as MuJoCo builds them are the arms the built-in plant integrates: for 100
//! seeded states (within the joint and velocity limits) of the robots of
//! `chain_states::ROBOTS`, MuJoCo's joint-space inertia and bias force `C q̇ + g` equal the
//! chain's CRBA and `C q̇ + g` to 1e-9 (tests/python/mujoco_check.py). What a MuJoCo driver will
//! be the plant of is then the same arm, from the same file, as the simulation it stands in
//! for.

use serde_json::{Value, json};
use teleop_model::chain::{Chain, ChainData};

use crate::common;
use crate::common::chain_states::{ROBOTS, Rng, cases, check_with, draw};

/// States per robot.
const STATES: usize = 100;

/// One state (`chain_states::draw`, its accelerations unused) and the chain's `M` and
/// `C q̇ + g` at it.
fn state(chain: &Chain, data: &mut ChainData, rng: &mut Rng) -> Value {
    let (q, v, _) = draw(chain, rng);
    let n = chain.dof();
    let m = chain.crba(data, &q);
    let crba: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| m[(i, j)]).collect())
        .collect();
    let nle: Vec<f64> = chain
        .nonlinear_effects(data, &q, &v)
        .iter()
        .copied()
        .collect();
    json!({ "q": q, "v": v, "crba": crba, "nonlinear_effects": nle })
}

#[test]
#[cfg_attr(
    teleop_no_python_mujoco,
    ignore = "no Python with mujoco and numpy (set TELEOP_PYTHON)"
)]
fn mujoco_builds_the_same_arms_from_the_shipped_urdfs() {
    let python = common::python_with("mujoco, numpy");
    let cases = cases(20_261_225, STATES, state);
    let report = check_with(&python, "mujoco_check.py", &cases, "MuJoCo");
    for (name, _, _) in ROBOTS {
        assert_eq!(report["states"][name], json!(STATES), "{report}");
        let compared = report["worst"][name].as_object().unwrap();
        assert_eq!(compared.len(), 2, "{name}: {compared:?}");
    }
}
