//! teleop-model's chain checked by an implementation nobody here wrote: Pinocchio recomputes, on
//! the Panda (tip `panda_hand`), the UR5 (tip `tool0`) and planar2 (tip `tip`) of
//! assets/robots/, what the Rust chain gives for 300 seeded random states within the joint
//! limits: forward kinematics of every joint frame and the tip, the tip Jacobian, J̇q̇, RNEA,
//! C q̇ + g, g, CRBA, the joint-torque regressor and the inertial parameters, each entry to 1e-9
//! (tests/python/pinocchio_check.py says how near-zero entries are compared; docs/model.md §8.6).
//!
//! The robots' tips are those of `chain_states::ROBOTS`; the Panda's hand's own placement is
//! checked too, its fingers locked at zero.

use serde_json::{Value, json};
use teleop_model::chain::{Chain, ChainData, Pose};

use crate::common;
use crate::common::chain_states::{ROBOTS, Rng, cases, check_with, draw};

/// States per robot.
const STATES: usize = 300;

/// A pose as Pinocchio's side writes it: the rotation row by row, then the translation.
fn pose(p: &Pose) -> Vec<f64> {
    let r = &p.rotation;
    let mut out: Vec<f64> = (0..3)
        .flat_map(|i| (0..3).map(move |j| r[(i, j)]))
        .collect();
    out.extend(p.translation.iter());
    out
}

/// A matrix (`nrows` × `ncols`, entry `at(i, j)`) as a list of rows.
fn rows(nrows: usize, ncols: usize, at: impl Fn(usize, usize) -> f64) -> Vec<Vec<f64>> {
    (0..nrows)
        .map(|i| (0..ncols).map(|j| at(i, j)).collect())
        .collect()
}

/// One state (`chain_states::draw`) and every quantity at it.
fn state(chain: &Chain, data: &mut ChainData, rng: &mut Rng) -> Value {
    let (q, v, a) = draw(chain, rng);
    let tip = pose(chain.forward_kinematics(data, &q));
    let joint_poses: Vec<Vec<f64>> = data.joint_poses().iter().map(pose).collect();
    let n = chain.dof();
    let j = chain.jacobian(data, &q);
    let jacobian = rows(6, n, |r, c| j[(r, c)]);
    let jdot_qdot: Vec<f64> = chain.jdot_qdot(data, &q, &v).iter().copied().collect();
    let rnea: Vec<f64> = chain.rnea(data, &q, &v, &a).iter().copied().collect();
    let nle: Vec<f64> = chain
        .nonlinear_effects(data, &q, &v)
        .iter()
        .copied()
        .collect();
    let gravity: Vec<f64> = chain.gravity_torques(data, &q).iter().copied().collect();
    let m = chain.crba(data, &q);
    let crba = rows(n, n, |r, c| m[(r, c)]);
    let y = chain.regressor(data, &q, &v, &a);
    let regressor = rows(n, 10 * n, |r, c| y[(r, c)]);
    json!({
        "q": q, "v": v, "a": a,
        "joint_poses": joint_poses, "tip": tip, "jacobian": jacobian, "jdot_qdot": jdot_qdot,
        "rnea": rnea, "nonlinear_effects": nle, "gravity": gravity, "crba": crba,
        "regressor": regressor,
    })
}

#[test]
#[cfg_attr(
    teleop_no_python_pinocchio,
    ignore = "no Python with pinocchio and numpy (set TELEOP_PYTHON)"
)]
fn the_chain_matches_pinocchio_on_the_panda_the_ur5_and_planar2() {
    let python = common::python_with("pinocchio, numpy");
    let cases = cases(20_260_511, STATES, state);
    let report = check_with(&python, "pinocchio_check.py", &cases, "Pinocchio");
    for (name, _, _) in ROBOTS {
        assert_eq!(report["states"][name], json!(STATES), "{report}");
        // Every quantity was compared, for every robot.
        let compared = report["worst"][name].as_object().unwrap();
        assert_eq!(compared.len(), 12, "{name}: {compared:?}");
    }
}
