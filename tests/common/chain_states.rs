//! What the checks of the chain by outside tools share (tests/pinocchio.rs, tests/mujoco.rs):
//! the robots, seeded random states within their limits, the cases written from them, and the
//! Python side run on those cases, whose report is returned.

use std::path::Path;
use std::process::Command;

use serde_json::{Value, json};
use teleop_model::chain::{Chain, ChainData};
use teleop_urdf::chain_from_file;

/// The robots the checks run on: name, file under assets/robots/, tip link. The Panda's tip is
/// its hand (`panda_hand`), the frame a gripper or tool is mounted at; the fingers are off the
/// chain. The UR5's is `tool0`, the flange frame of the ROS-Industrial convention (`ee_link` is
/// its older, differently turned twin).
pub const ROBOTS: [(&str, &str, &str); 3] = [
    ("panda", "panda.urdf", "panda_hand"),
    ("ur5", "ur5_robot.urdf", "tool0"),
    ("planar2", "planar2.urdf", "tip"),
];

/// SplitMix64: seeded, so that a failure names a state that the next run draws again.
pub struct Rng(pub u64);

impl Rng {
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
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

/// One state `(q, q̇, q̈)`: positions within the limits (±π where there are none), speeds within
/// the velocity limits (±3 where none), accelerations within ±10 (URDF 1.0 gives none).
pub fn draw(chain: &Chain, rng: &mut Rng) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let joints = chain.joints();
    let q = joints
        .iter()
        .map(|j| match (j.limits.lower, j.limits.upper) {
            (lo, hi) if lo.is_finite() && hi.is_finite() => rng.uniform(lo, hi),
            _ => rng.within(f64::INFINITY, std::f64::consts::PI),
        })
        .collect();
    let v = joints
        .iter()
        .map(|j| rng.within(j.limits.velocity, 3.0))
        .collect();
    let a = joints.iter().map(|_| rng.within(10.0, 10.0)).collect();
    (q, v, a)
}

/// A robot of `ROBOTS` (`file` under assets/robots/, tip link `tip`): its chain and what an
/// outside check needs to build the same arm (its URDF, tip, gravity, joints, parameters).
pub fn robot(name: &str, file: &str, tip: &str) -> (Chain, Value) {
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/robots")
        .join(file);
    let chain = chain_from_file(&urdf, tip).unwrap_or_else(|e| panic!("{file}: {e}"));
    let description = json!({
        "name": name,
        "urdf": urdf,
        "tip": tip,
        "gravity": chain.gravity(),
        "joints": chain.joints().iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
        "parameters": chain.parameters(),
    });
    (chain, description)
}

/// The cases of every robot of `ROBOTS`, in order, with `states` states each, seeded by `seed`:
/// what the robot is (`robot`) and what `state` computes.
pub fn cases(
    seed: u64,
    states: usize,
    mut state: impl FnMut(&Chain, &mut ChainData, &mut Rng) -> Value,
) -> Value {
    let mut rng = Rng(seed);
    let robots: Vec<Value> = ROBOTS
        .iter()
        .map(|(name, file, tip)| {
            let (chain, mut description) = robot(name, file, tip);
            let mut data = ChainData::new(&chain);
            let states: Vec<Value> = (0..states)
                .map(|_| state(&chain, &mut data, &mut rng))
                .collect();
            description["states"] = json!(states);
            description
        })
        .collect();
    json!({ "robots": robots })
}

/// Runs `tests/python/<script>` with `python` on `cases` (written to a temporary file) and
/// returns its JSON report, failing with what it printed if it disagreed (`what`: who).
pub fn check_with(python: &Path, script: &str, cases: &Value, what: &str) -> Value {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cases.json");
    std::fs::write(&path, serde_json::to_vec(cases).unwrap()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/python")
        .join(script);
    // In the temporary folder: MuJoCo writes its warnings (an unstable simulation) to
    // MUJOCO_LOG.TXT in the working directory, which is then shown here, not left in the checkout.
    let out = Command::new(python)
        .arg(script)
        .arg(&path)
        .current_dir(dir.path())
        .output()
        .unwrap();
    let report = String::from_utf8_lossy(&out.stdout);
    // The worst error of each robot and quantity, for the log (`--nocapture`).
    println!("{report}");
    let log = std::fs::read_to_string(dir.path().join("MUJOCO_LOG.TXT")).unwrap_or_default();
    assert!(
        out.status.success(),
        "{what} disagrees: {}\n{report}{log}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&report).unwrap()
}
