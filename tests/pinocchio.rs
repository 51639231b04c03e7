//! teleop-model's chain checked by an implementation nobody here wrote: Pinocchio recomputes, on
//! the Panda (tip `panda_hand`), the UR5 (tip `tool0`) and planar2 (tip `tip`) of
//! assets/robots/, what the Rust chain gives for 300 seeded random states within the joint
//! limits: forward kinematics of every joint frame and the tip, the tip Jacobian, J̇q̇, RNEA,
//! C q̇ + g, g, CRBA, the joint-torque regressor and the inertial parameters, each entry to 1e-9
//! (tests/python/pinocchio_check.py says how near-zero entries are compared; docs/model.md §8.6).
//!
//! The Panda's tip is its hand (`panda_hand`), the frame a gripper or tool is mounted at, so the
//! hand's own placement is checked too; the fingers are off the chain and locked at zero. The
//! UR5's is `tool0`, the flange frame of the ROS-Industrial convention (`ee_link` is its older,
//! differently turned twin).

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::{Value, json};
use teleop_model::chain::{Chain, ChainData, Pose};
use teleop_urdf::chain_from_file;

use crate::common;

/// States per robot.
const STATES: usize = 300;

/// The robots: file under assets/robots/, tip link, and a name for messages.
const ROBOTS: [(&str, &str, &str); 3] = [
    ("panda", "panda.urdf", "panda_hand"),
    ("ur5", "ur5_robot.urdf", "tool0"),
    ("planar2", "planar2.urdf", "tip"),
];

/// SplitMix64: seeded, so that a failure names a state that the next run draws again.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        lo + (hi - lo) * (((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// Within `[-bound, bound]`, or `[-fallback, fallback]` where there is no bound.
    fn within(&mut self, bound: f64, fallback: f64) -> f64 {
        let b = if bound.is_finite() { bound } else { fallback };
        self.uniform(-b, b)
    }
}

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

/// One state: positions within the limits (±π where there are none), speeds within the velocity
/// limits (±3 where none), accelerations within ±10 (URDF 1.0 gives none); and every quantity.
fn state(chain: &Chain, data: &mut ChainData, rng: &mut Rng) -> Value {
    let joints = chain.joints();
    let q: Vec<f64> = joints
        .iter()
        .map(|j| match (j.limits.lower, j.limits.upper) {
            (lo, hi) if lo.is_finite() && hi.is_finite() => rng.uniform(lo, hi),
            _ => rng.within(f64::INFINITY, std::f64::consts::PI),
        })
        .collect();
    let v: Vec<f64> = joints
        .iter()
        .map(|j| rng.within(j.limits.velocity, 3.0))
        .collect();
    let a: Vec<f64> = joints.iter().map(|_| rng.within(10.0, 10.0)).collect();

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

fn robots_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/robots")
}

#[test]
#[cfg_attr(
    teleop_no_python_pinocchio,
    ignore = "no Python with pinocchio and numpy (set TELEOP_PYTHON)"
)]
fn the_chain_matches_pinocchio_on_the_panda_the_ur5_and_planar2() {
    let python = common::python_with("pinocchio, numpy");
    let mut rng = Rng(20_260_511);
    let robots: Vec<Value> = ROBOTS
        .iter()
        .map(|(name, file, tip)| {
            let urdf = robots_dir().join(file);
            let chain = chain_from_file(&urdf, tip).unwrap_or_else(|e| panic!("{file}: {e}"));
            let mut data = ChainData::new(&chain);
            let states: Vec<Value> = (0..STATES)
                .map(|_| state(&chain, &mut data, &mut rng))
                .collect();
            json!({
                "name": name,
                "urdf": urdf,
                "tip": tip,
                "gravity": chain.gravity(),
                "joints": chain.joints().iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
                "parameters": chain.parameters(),
                "states": states,
            })
        })
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let cases = dir.path().join("cases.json");
    std::fs::write(
        &cases,
        serde_json::to_vec(&json!({ "robots": robots })).unwrap(),
    )
    .unwrap();

    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/pinocchio_check.py");
    let out = Command::new(&python)
        .arg(script)
        .arg(&cases)
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&out.stdout);
    // The worst error of each robot and quantity, for the log (`--nocapture`).
    println!("{report}");
    assert!(
        out.status.success(),
        "Pinocchio disagrees: {}\n{report}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: Value = serde_json::from_str(&report).unwrap();
    for (name, _, _) in ROBOTS {
        assert_eq!(report["states"][name], json!(STATES), "{report}");
        // Every quantity was compared, for every robot.
        let compared = report["worst"][name].as_object().unwrap();
        assert_eq!(compared.len(), 12, "{name}: {compared:?}");
    }
}
