//! `teleop model` through its command line: the Panda's report lists its joints with the URDF's
//! limits; the JSON is consistent with itself (`τ = Y π`, `M` symmetric positive definite) and
//! with Pinocchio (RNEA, and the kinematics and inertia beside it); bad input exits 2 with one
//! line naming the file, the element and the reason.

use std::path::{Path, PathBuf};

use assert_cmd::Command;
use serde_json::Value;

use crate::common;

fn teleop() -> Command {
    Command::cargo_bin("teleop").unwrap()
}

fn panda() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/robots/panda.urdf")
}

/// The Panda's seven joints as assets/robots/panda.urdf writes them: name, lower, upper,
/// velocity, effort.
const PANDA_LIMITS: [(&str, &str, &str, &str, &str); 7] = [
    ("panda_joint1", "-2.8973", "2.8973", "2.175", "87"),
    ("panda_joint2", "-1.7628", "1.7628", "2.175", "87"),
    ("panda_joint3", "-2.8973", "2.8973", "2.175", "87"),
    ("panda_joint4", "-3.0718", "-0.0698", "2.175", "87"),
    ("panda_joint5", "-2.8973", "2.8973", "2.61", "12"),
    ("panda_joint6", "-0.0175", "3.7525", "2.61", "12"),
    ("panda_joint7", "-2.8973", "2.8973", "2.61", "12"),
];

/// A state within the Panda's limits, away from any singularity, with every joint moving.
const Q: [f64; 7] = [0.3, -0.5, 0.2, -2.0, 0.4, 1.8, -0.6];
const QD: [f64; 7] = [0.5, -0.4, 0.3, 0.8, -1.0, 0.7, 1.2];
const QDD: [f64; 7] = [1.0, -2.0, 0.5, 3.0, -1.0, 2.0, -0.7];

fn list(v: &[f64]) -> String {
    v.iter().map(f64::to_string).collect::<Vec<_>>().join(",")
}

/// `teleop model` on the Panda with `args`, its JSON.
fn panda_json(args: &[String]) -> Value {
    let out = teleop()
        .arg("model")
        .arg(panda())
        .args(["--tip", "panda_hand", "--json"])
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn vector(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn matrix(v: &Value) -> Vec<Vec<f64>> {
    v.as_array().unwrap().iter().map(vector).collect()
}

#[test]
fn the_panda_report_lists_its_seven_joints_with_the_urdf_limits() {
    let out = teleop()
        .arg("model")
        .arg(panda())
        .args(["--tip", "panda_hand"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("7 joints from panda_link0 to panda_hand"),
        "{text}"
    );
    // The joint table's rows: name, type, axis, lower, upper, velocity, effort, units, ...
    let rows: Vec<Vec<&str>> = text
        .lines()
        .filter(|l| l.starts_with("│ panda_joint") && l.contains("revolute"))
        .map(|l| l.trim_matches('│').split('┆').map(str::trim).collect())
        .collect();
    let listed: Vec<[&str; 5]> = rows
        .iter()
        .map(|r| [r[0], r[3], r[4], r[5], r[6]])
        .collect();
    let expected: Vec<[&str; 5]> = PANDA_LIMITS
        .iter()
        .map(|&(n, lo, hi, v, e)| [n, lo, hi, v, e])
        .collect();
    assert_eq!(listed, expected, "{text}");
    assert!(rows.iter().all(|r| r[7] == "rad, rad/s, N·m"), "{rows:?}");
    // The fingers are locked and welded into the last body with the hand.
    assert!(
        text.contains("locked at 0, off the chain: panda_finger_joint1, panda_finger_joint2"),
        "{text}"
    );
    assert!(rows[6][9].contains("panda_hand, panda_hand_tcp, panda_leftfinger"));
    assert!(
        text.contains("0.629769 kg fixed in space (panda_link0)"),
        "{text}"
    );
    // The default state: zeros clamped into the limits, so joint 4 at its upper limit.
    assert!(text.contains("q: zeros clamped into the limits"), "{text}");

    // The same in the JSON, as numbers.
    let json = panda_json(&[]);
    assert_eq!(json["schema"], "teleop-model/1");
    let joints = json["joints"].as_array().unwrap();
    assert_eq!(joints.len(), 7);
    for (joint, (name, lo, hi, v, e)) in joints.iter().zip(PANDA_LIMITS) {
        assert_eq!(joint["name"], name);
        assert_eq!(joint["type"], "revolute");
        assert_eq!(vector(&joint["axis"]), [0.0, 0.0, 1.0]);
        for (key, want) in [("lower", lo), ("upper", hi), ("velocity", v), ("effort", e)] {
            assert_eq!(
                joint[key].as_f64(),
                Some(want.parse().unwrap()),
                "{name} {key}"
            );
        }
    }
    assert_eq!(
        vector(&json["state"]["q"]),
        [0.0, 0.0, 0.0, -0.0698, 0.0, 0.0, 0.0]
    );
    assert_eq!(json["state"]["q_default"], true);
    let masses: f64 = joints.iter().map(|j| j["mass"].as_f64().unwrap()).sum();
    assert_eq!(json["mass"]["moving"].as_f64(), Some(masses));
    assert_eq!(json["mass"]["fixed"].as_f64(), Some(0.629769));

    // A continuous joint has no position limits: `none` in the table, null in the JSON.
    let planar = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/robots/planar2.urdf");
    let out = teleop()
        .arg("model")
        .arg(&planar)
        .args(["--tip", "tip", "--json"])
        .output()
        .unwrap();
    let json: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["joints"][0]["lower"], Value::Null);
    assert_eq!(json["joints"][0]["upper"], Value::Null);
}

#[test]
fn the_json_torque_is_the_regressor_times_the_parameters_and_m_is_positive_definite() {
    let json = panda_json(&[
        "--q".into(),
        list(&Q),
        "--qd".into(),
        list(&QD),
        "--qdd".into(),
        list(&QDD),
    ]);
    // Repeated flags are the same state as a comma-separated list.
    let repeated: Vec<String> = Q
        .iter()
        .flat_map(|x| ["--q".to_string(), x.to_string()])
        .chain(["--qd".into(), list(&QD), "--qdd".into(), list(&QDD)])
        .collect();
    assert_eq!(panda_json(&repeated), json);
    assert_eq!(vector(&json["state"]["q"]), Q);
    assert_eq!(json["state"]["q_default"], false);

    let n = 7;
    let tau = vector(&json["tau"]);
    let y = matrix(&json["regressor"]);
    let pi = vector(&json["parameters"]);
    assert_eq!((tau.len(), y.len(), pi.len()), (n, n, 10 * n));
    assert!(tau.iter().any(|t| t.abs() > 1.0), "a loaded arm: {tau:?}");
    for (i, row) in y.iter().enumerate() {
        assert_eq!(row.len(), 10 * n);
        let y_pi: f64 = row.iter().zip(&pi).map(|(a, b)| a * b).sum();
        assert!(
            (y_pi - tau[i]).abs() <= 1e-9 * tau[i].abs().max(1.0),
            "joint {i}: Y π = {y_pi}, τ = {}",
            tau[i]
        );
    }

    // M: symmetric (CRBA fills both triangles with the same number) and positive definite
    // (Cholesky succeeds with positive pivots).
    let m = matrix(&json["mass_matrix"]);
    assert_eq!(m.len(), n);
    for (i, row) in m.iter().enumerate() {
        for (j, &mij) in row.iter().enumerate() {
            assert_eq!(mij, m[j][i], "M[{i}][{j}]");
        }
    }
    let mut l = vec![vec![0.0; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let pivot = m[i][i] - s;
                assert!(
                    pivot > 0.0,
                    "M is not positive definite: pivot {i} is {pivot}"
                );
                l[i][i] = pivot.sqrt();
            } else {
                l[i][j] = (m[i][j] - s) / l[j][j];
            }
        }
    }
    // The shapes of the rest.
    assert_eq!(matrix(&json["jacobian"]).len(), 6);
    assert!(matrix(&json["jacobian"]).iter().all(|r| r.len() == n));
    assert_eq!(vector(&json["gravity_torques"]).len(), n);
    assert_eq!(matrix(&json["tip_pose"]["rotation"]).len(), 3);
}

/// Pinocchio's side: the URDF with the joints off the chain locked at neutral (as
/// tests/python/pinocchio_check.py), at the JSON's state.
const PINOCCHIO: &str = r#"
import json, sys
import numpy as np
import pinocchio as pin
report = json.load(sys.stdin)
model = pin.buildModelFromUrdf(report["urdf"])
chain = [j["name"] for j in report["joints"]]
lock = [model.getJointId(n) for n in list(model.names)[1:] if n not in chain]
if lock:
    model = pin.buildReducedModel(model, lock, pin.neutral(model))
assert list(model.names)[1:] == chain, list(model.names)
model.gravity.linear = np.array([0.0, 0.0, -report["gravity"]])
data = model.createData()
q, v, a = (np.array(report["state"][k]) for k in ("q", "qd", "qdd"))
tip = model.getFrameId(report["tip"], pin.BODY)
out = {"tau": pin.rnea(model, data, q, v, a).tolist(),
       "gravity_torques": pin.computeGeneralizedGravity(model, data, q).tolist()}
upper = np.triu(pin.crba(model, data, q))
out["mass_matrix"] = (upper + np.triu(upper, 1).T).tolist()
out["jacobian"] = pin.computeFrameJacobian(model, data, q, tip, pin.LOCAL_WORLD_ALIGNED).tolist()
pin.framesForwardKinematics(model, data, q)
placement = data.oMf[tip]
out["position"] = placement.translation.tolist()
out["rotation"] = placement.rotation.tolist()
out["rpy"] = pin.rpy.matrixToRpy(placement.rotation).tolist()
print(json.dumps(out))
"#;

#[test]
#[cfg_attr(
    teleop_no_python_pinocchio,
    ignore = "no Python with pinocchio and numpy (set TELEOP_PYTHON)"
)]
fn the_json_rnea_is_pinocchios() {
    let python = common::python_with("pinocchio, numpy");
    let json = panda_json(&[
        "--q".into(),
        list(&Q),
        "--qd".into(),
        list(&QD),
        "--qdd".into(),
        list(&QDD),
    ]);
    let out = std::process::Command::new(python)
        .args(["-c", PINOCCHIO])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .and_then(|mut child| {
            use std::io::Write;
            child
                .stdin
                .take()
                .unwrap()
                .write_all(json.to_string().as_bytes())?;
            child.wait_with_output()
        })
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let pin: Value = serde_json::from_slice(&out.stdout).unwrap();
    // Relative to the entry, absolute below 1: the chain agrees with Pinocchio to round-off
    // (docs/model.md §8.6), far inside this.
    let same = |what: &str, ours: &[f64], theirs: &[f64]| {
        assert_eq!(ours.len(), theirs.len(), "{what}");
        for (k, (a, b)) in ours.iter().zip(theirs).enumerate() {
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                "{what}[{k}]: teleop {a}, Pinocchio {b}"
            );
        }
    };
    let flat = |v: &Value| matrix(v).concat();
    same("tau", &vector(&json["tau"]), &vector(&pin["tau"]));
    same(
        "gravity_torques",
        &vector(&json["gravity_torques"]),
        &vector(&pin["gravity_torques"]),
    );
    same(
        "mass_matrix",
        &flat(&json["mass_matrix"]),
        &flat(&pin["mass_matrix"]),
    );
    same(
        "jacobian",
        &flat(&json["jacobian"]),
        &flat(&pin["jacobian"]),
    );
    let pose = &json["tip_pose"];
    same(
        "position",
        &vector(&pose["position"]),
        &vector(&pin["position"]),
    );
    same(
        "rotation",
        &flat(&pose["rotation"]),
        &flat(&pin["rotation"]),
    );
    same("rpy", &vector(&pose["rpy"]), &vector(&pin["rpy"]));
}

/// A one-joint URDF whose joint is of `kind`.
fn one_joint(kind: &str) -> String {
    format!(
        r#"<robot name="r">
  <link name="base"/>
  <joint name="j" type="{kind}">
    <parent link="base"/><child link="l"/><axis xyz="0 0 1"/>
  </joint>
  <link name="l"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
</robot>"#
    )
}

#[test]
fn bad_input_exits_2_with_one_line_naming_the_file_the_element_and_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let broken = dir.path().join("broken.urdf");
    std::fs::write(&broken, r#"<robot name="r"><link name="a">"#).unwrap();
    let floating = dir.path().join("floating.urdf");
    std::fs::write(&floating, one_joint("floating")).unwrap();
    let missing = dir.path().join("missing.urdf");
    let panda = panda();
    let path = |p: &Path| p.to_str().unwrap().to_string();

    // Joint 4 at 0, above its upper limit of -0.0698 rad.
    let at_zero = list(&[0.3, -0.5, 0.2, 0.0, 0.4, 1.8, -0.6]);
    let cases: Vec<(Vec<String>, Vec<String>)> = vec![
        (
            vec![path(&missing), "--tip".into(), "l".into()],
            vec![path(&missing), "No such file".into()],
        ),
        (
            vec![path(&broken), "--tip".into(), "a".into()],
            vec![path(&broken), "unparseable URDF".into()],
        ),
        (
            vec![path(&panda), "--tip".into(), "panda_nose".into()],
            vec![path(&panda), "no link named `panda_nose` (the tip)".into()],
        ),
        (
            vec![path(&floating), "--tip".into(), "l".into()],
            vec![
                path(&floating),
                "joint `j`: a floating joint cannot be on the chain".into(),
            ],
        ),
        (
            vec![
                path(&panda),
                "--tip".into(),
                "panda_hand".into(),
                "--q".into(),
                list(&Q[..6]),
            ],
            vec![
                path(&panda),
                "--q: 6 values for the chain's 7 joints (panda_joint1,".into(),
            ],
        ),
        (
            vec![
                path(&panda),
                "--tip".into(),
                "panda_hand".into(),
                "--q".into(),
                at_zero,
            ],
            vec![
                path(&panda),
                "--q: joint `panda_joint4` at 0 rad is outside its limits [-3.0718, -0.0698] rad"
                    .into(),
            ],
        ),
        (
            vec![
                path(&panda),
                "--tip".into(),
                "panda_hand".into(),
                "--qd".into(),
                "nan,0,0,0,0,0,0".into(),
            ],
            vec![
                path(&panda),
                "--qd: joint `panda_joint1`: NaN is not a speed".into(),
            ],
        ),
    ];
    for (args, expected) in cases {
        let out = teleop().arg("model").args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(out.stdout.is_empty(), "{args:?} printed a report");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        let line = stderr.trim_end();
        assert!(line.starts_with("error: "), "{line}");
        for part in expected {
            assert!(
                line.contains(&part),
                "{args:?}: {line:?} should say {part:?}"
            );
        }
    }
    // Not a number at all: clap's usage error, also 2, naming the flag and the value.
    let out = teleop()
        .arg("model")
        .arg(&panda)
        .args(["--tip", "panda_hand", "--q", "0,abc"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("'abc'") && stderr.contains("--q"),
        "{stderr}"
    );
}
