//! The shipped URDFs as MuJoCo builds them are the arms the built-in plant integrates: for 100
//! seeded states of the Panda (tip `panda_hand`), the UR5 (`tool0`) and planar2 (`tip`), MuJoCo's
//! joint-space inertia and bias force `C q̇ + g` equal the chain's CRBA and `C q̇ + g` to 1e-9
//! (tests/python/mujoco_check.py). What a MuJoCo driver will be the plant of is then the same
//! arm, from the same file, as the simulation it stands in for.

use std::path::Path;
use std::process::Command;

use serde_json::{Value, json};
use teleop_model::chain::{Chain, ChainData};
use teleop_urdf::chain_from_file;

use crate::common;

/// States per robot.
const STATES: usize = 100;

const ROBOTS: [(&str, &str, &str); 3] = [
    ("panda", "panda.urdf", "panda_hand"),
    ("ur5", "ur5_robot.urdf", "tool0"),
    ("planar2", "planar2.urdf", "tip"),
];

/// SplitMix64, seeded.
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        lo + (hi - lo) * (((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64)
    }
}

/// Positions within the limits (±π where there are none), speeds within ±3.
fn state(chain: &Chain, data: &mut ChainData, rng: &mut Rng) -> Value {
    let q: Vec<f64> = chain
        .joints()
        .iter()
        .map(|j| match (j.limits.lower, j.limits.upper) {
            (lo, hi) if lo.is_finite() && hi.is_finite() => rng.uniform(lo, hi),
            _ => rng.uniform(-std::f64::consts::PI, std::f64::consts::PI),
        })
        .collect();
    let v: Vec<f64> = chain
        .joints()
        .iter()
        .map(|_| rng.uniform(-3.0, 3.0))
        .collect();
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
    let robots_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/robots");
    let mut rng = Rng(20_261_225);
    let robots: Vec<Value> = ROBOTS
        .iter()
        .map(|(name, file, tip)| {
            let urdf = robots_dir.join(file);
            let chain = chain_from_file(&urdf, tip).unwrap_or_else(|e| panic!("{file}: {e}"));
            let mut data = ChainData::new(&chain);
            let states: Vec<Value> = (0..STATES)
                .map(|_| state(&chain, &mut data, &mut rng))
                .collect();
            json!({
                "name": name,
                "urdf": urdf,
                "gravity": chain.gravity(),
                "joints": chain.joints().iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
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
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/mujoco_check.py");
    let out = Command::new(&python)
        .arg(script)
        .arg(&cases)
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&out.stdout);
    println!("{report}");
    assert!(
        out.status.success(),
        "MuJoCo disagrees: {}\n{report}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: Value = serde_json::from_str(&report).unwrap();
    for (name, _, _) in ROBOTS {
        assert_eq!(report["states"][name], json!(STATES), "{report}");
        let compared = report["worst"][name].as_object().unwrap();
        assert_eq!(compared.len(), 2, "{name}: {compared:?}");
    }
}
