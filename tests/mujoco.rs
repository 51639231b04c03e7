//! The shipped URDFs as MuJoCo builds them are the arms the built-in plant integrates: for 100
//! seeded states (within the joint and velocity limits) of the robots of
//! `chain_states::ROBOTS`, MuJoCo's joint-space inertia and bias force `C q̇ + g` equal the
//! chain's CRBA and `C q̇ + g` to 1e-9 (tests/python/mujoco_check.py). What a MuJoCo driver will
//! be the plant of is then the same arm, from the same file, as the simulation it stands in
//! for; and the driver's arm (examples/drivers/mujoco_arm.py), stepped by MuJoCo's RK4 under a
//! controller, follows the built-in plant's trajectory to rounding.

use nalgebra::{DVector, Vector6};
use serde_json::{Value, json};
use teleop_model::chain::{Chain, ChainData};
use teleop_model::chain_plant::ChainPlant;

use crate::common;
use crate::common::chain_states::{ROBOTS, Rng, cases, check_with, draw, robot};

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

/// Ticks of the trajectory compared.
const TICKS: usize = 2_000;

/// The tick, s.
const PERIOD_S: f64 = 0.001;

/// The largest |Δq| allowed between MuJoCo's trajectory and the built-in plant's, rad (m). What
/// the two gave when this was written, 2026-12-25: 4.4e-14 (Panda), 6.7e-14 (UR5) and 7.1e-15
/// (planar arm), the rounding of two RK4s of the same arm. The Panda's URDF joint damping
/// (0.003 N·m·s, which the driver's arm drops) left in gives 9.2e-4 rad.
const TOLERANCE_RAD: f64 = 1e-9;

/// The law both sides run, from their own state: PD on a sine per joint around `q0`, gravity
/// held at `q0`. Each joint's gains are its own inertia at `q0` (`M_jj`) times `ω²` and `2ω`, so
/// that a wrist of 1e-3 kg m² is as stable under a 1 ms step as the shoulder.
const OMEGA: f64 = 20.0;
const AMPLITUDE: f64 = 0.2;
const FREQUENCY: f64 = 0.7;

/// One robot's trajectory under `law()` on the built-in plant, from `q0`, one RK4 step a tick.
fn trajectory(chain: &Chain, data: &mut ChainData, rng: &mut Rng) -> Value {
    let (q0, _, _) = draw(chain, rng);
    let n = chain.dof();
    let hold = chain.gravity_torques(data, &q0).clone();
    let inertia = chain.crba(data, &q0);
    let kp: Vec<f64> = (0..n).map(|j| OMEGA * OMEGA * inertia[(j, j)]).collect();
    let kd: Vec<f64> = (0..n).map(|j| 2.0 * OMEGA * inertia[(j, j)]).collect();
    let mut plant = ChainPlant::new(chain.clone(), &q0, PERIOD_S, 1);
    let mut q = Vec::with_capacity(TICKS);
    let mut tau = DVector::zeros(n);
    for k in 0..TICKS {
        q.push(plant.q().to_vec());
        let t = k as f64 * PERIOD_S;
        for j in 0..n {
            let target =
                q0[j] + AMPLITUDE * (2.0 * std::f64::consts::PI * FREQUENCY * t + j as f64).sin();
            tau[j] = hold[j] + kp[j] * (target - plant.q()[j]) - kd[j] * plant.qd()[j];
        }
        plant.advance(&tau, &Vector6::zeros());
    }
    let moved = q
        .iter()
        .flat_map(|q| q.iter().zip(&q0).map(|(a, b)| (a - b).abs()))
        .fold(0.0, f64::max);
    assert!(moved > 0.1, "the arm moved {moved} rad at most");
    let law = json!({ "kp": kp, "kd": kd, "amplitude": AMPLITUDE, "frequency": FREQUENCY });
    json!({ "q0": q0, "gravity_torques": hold.as_slice(), "law": law, "q": q })
}

/// The MuJoCo driver's arm (examples/drivers/mujoco_arm.py) steps the arm the built-in plant
/// integrates: under the same controller, from the same start, the two trajectories of every
/// robot stay within `TOLERANCE_RAD` of each other for `TICKS` ticks.
#[test]
#[cfg_attr(
    teleop_no_python_mujoco,
    ignore = "no Python with mujoco and numpy (set TELEOP_PYTHON)"
)]
fn the_mujoco_drivers_arm_moves_as_the_built_in_plant() {
    let python = common::python_with("mujoco, numpy");
    // One "state" per robot: its trajectory.
    let mut cases = cases(20_261_226, 1, trajectory);
    cases["period_s"] = json!(PERIOD_S);
    cases["tolerance"] = json!(TOLERANCE_RAD);
    let report = check_with(&python, "mujoco_plant_check.py", &cases, "MuJoCo's arm");
    for (name, _, _) in ROBOTS {
        let worst = report["worst"][name]["error_rad"].as_f64().unwrap();
        assert!(worst <= TOLERANCE_RAD, "{name}: {report}");
    }
}

/// The Panda pushed with 20 N at its tip toward a wall 2 cm ahead of it, in MuJoCo
/// (tests/python/mujoco_wall_check.py): no force before it touches, and at rest against the
/// wall the tip wrench the driver would publish balances the push to `BALANCE_N`.
#[test]
#[cfg_attr(
    teleop_no_python_mujoco,
    ignore = "no Python with mujoco and numpy (set TELEOP_PYTHON)"
)]
fn the_mujoco_drivers_wall_pushes_back_what_the_tip_pushes() {
    let python = common::python_with("mujoco, numpy");
    let (name, file, tip) = ROBOTS[0];
    let (chain, mut case) = robot(name, file, tip);
    let mut data = ChainData::new(&chain);
    // panda-wall.toml's start; its wall's normal.
    let q0 = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785];
    let x0 = chain.forward_kinematics(&mut data, &q0).translation[0];
    for (key, value) in [
        ("period_s", json!(PERIOD_S)),
        ("q0", json!(q0)),
        ("normal", json!([1.0, 0.0, 0.0])),
        ("offset", json!(x0 + 0.02)),
        ("stiffness", json!(1e4)),
        ("damping", json!(20.0)),
        ("push", json!([20.0, 0.0, 0.0])),
        ("ticks", json!(3_000)),
        ("tolerance_n", json!(BALANCE_N)),
    ] {
        case[key] = value;
    }
    let report = check_with(&python, "mujoco_wall_check.py", &case, "MuJoCo's wall");
    assert!(
        report["first_contact_tick"].as_u64().unwrap() > 0,
        "{report}"
    );
}

/// How far the wall's force may be from the push at rest, N.
const BALANCE_N: f64 = 0.2;
