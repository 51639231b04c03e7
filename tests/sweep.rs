//! `teleop sweep` through its command line: the files a small grid writes, a set-up's row against
//! `teleop sim` of the same set-up, refusals (a bad grid: exit 2, nothing written; a set-up the
//! scenario refuses: a `refused` row), and the boundary search.

use std::collections::HashMap;
use std::path::Path;

use assert_cmd::Command;
use predicates::prelude::*;
use teleop_record::summary::Summary;

fn teleop() -> Command {
    Command::cargo_bin("teleop").unwrap()
}

/// A 3 s paper run: long enough for the 10 kN/m wall's safe stop at 2.4 s (see below).
const SHORT: [&str; 2] = ["--set", "run.duration_s=3"];

/// `sweep.csv` as one map a row.
fn read_rows(dir: &Path) -> (Vec<String>, Vec<HashMap<String, String>>) {
    let mut reader = csv::Reader::from_path(dir.join("sweep.csv")).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let rows = reader
        .records()
        .map(|r| {
            header
                .iter()
                .cloned()
                .zip(r.unwrap().iter().map(String::from))
                .collect()
        })
        .collect();
    (header, rows)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// The small grid of these tests: 2 controllers × 2 delays × 2 environments.
fn small_grid(out: &Path, jobs: &str, plots: bool) {
    let mut cmd = teleop();
    cmd.args(["sweep", "delay"])
        .args(SHORT)
        .args([
            "--grid",
            "controller=proposed,baseline",
            "--grid",
            "passivity=off",
            "--grid",
            "delay_ms=5,0",
            "--grid",
            "loss=0",
            "--grid",
            "stiffness=own,10000",
            "--jobs",
            jobs,
            "--out",
        ])
        .arg(out);
    if !plots {
        cmd.arg("--no-plots");
    }
    cmd.assert()
        .success()
        .stdout(predicate::str::contains("8 set-ups"));
}

#[test]
fn a_small_grid_writes_its_rows_summary_and_figures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    small_grid(&out, "2", true);
    let (header, rows) = read_rows(&out);
    for column in [
        "controller",
        "passivity",
        "delay_ms",
        "jitter_ms",
        "loss",
        "stiffness",
        "outcome",
        "position_error_rms",
        "force_error_rms",
        "peak_force",
        "min_energy",
        "stop_tick",
        "stop_trip",
        "dissipated_energy",
        "drift_master",
        "drift_slave",
        "follow_ratio",
        "felt_force_error",
        "felt_force_shift_ticks",
        "sim_args",
    ] {
        assert!(header.iter().any(|h| h == column), "no column {column}");
    }
    // The grid's order: controller, environment, then delay ascending (as given: 5,0).
    let key = |r: &HashMap<String, String>| {
        format!("{} {} {}", r["controller"], r["environment"], r["delay_ms"])
    };
    let order: Vec<String> = rows.iter().map(key).collect();
    assert_eq!(
        order,
        [
            "proposed own 0.0",
            "proposed own 5.0",
            "proposed wall-10000 0.0",
            "proposed wall-10000 5.0",
            "baseline own 0.0",
            "baseline own 5.0",
            "baseline wall-10000 0.0",
            "baseline wall-10000 5.0",
        ]
    );
    assert_eq!(rows[1]["delay_ticks"], "5");
    assert_eq!(rows[2]["stiffness"], "10000.0");
    assert_eq!(rows[0]["stiffness"], "1000.0");
    // The paper's set-up completes, its errors figured; the unilateral wall lets the paper's
    // 100 N pull drive the proposed master out of its workspace on the first negative half-wave.
    assert_eq!(rows[0]["outcome"], "completed");
    assert!(rows[0]["force_error_rms"].parse::<f64>().unwrap() > 0.0);
    // At 0 ms the proposed controller is transparent: the slave follows the hand's motion whole
    // and the master renders the contact force (the shift window is 0 ms wide, so s = 0).
    let follow: f64 = rows[0]["follow_ratio"].parse().unwrap();
    assert!((follow - 1.0).abs() < 1e-3, "{follow}");
    let felt: f64 = rows[0]["felt_force_error"].parse().unwrap();
    assert!(felt < 0.1, "{felt}");
    assert_eq!(rows[0]["felt_force_shift_ticks"], "0");
    assert_eq!(rows[2]["outcome"], "safe-stop");
    assert_eq!(rows[2]["stop_trip"], "workspace");
    assert!(!rows[2]["stop_tick"].is_empty());

    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["setups"], 8);
    let counts = &summary["counts"];
    let total: u64 = ["completed", "safe-stop", "refused", "failed"]
        .iter()
        .map(|k| counts[k].as_u64().unwrap())
        .sum();
    assert_eq!(total, 8);
    assert_eq!(summary["grid"]["delay_ms"], serde_json::json!([0.0, 5.0]));
    assert_eq!(
        summary["grid"]["environment"],
        serde_json::json!(["own", "wall-10000"])
    );
    assert_eq!(summary["boundaries"].as_array().unwrap().len(), 4);
    assert!(summary["wall_time_s"].is_f64(), "{summary}");

    for stem in [
        "tracking-own-loss0",
        "tracking-wall-10000-loss0",
        "stability-loss0",
    ] {
        let png = std::fs::read(out.join("plots").join(format!("{stem}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG"), "{stem}.png is not a PNG");
        let svg = std::fs::read_to_string(out.join("plots").join(format!("{stem}.svg"))).unwrap();
        assert!(svg.contains("<svg"), "{stem}.svg is not an SVG");
    }
}

#[test]
fn the_rows_do_not_depend_on_the_number_of_workers() {
    let dir = tempfile::tempdir().unwrap();
    let (one, two) = (dir.path().join("one"), dir.path().join("two"));
    small_grid(&one, "1", false);
    small_grid(&two, "2", false);
    assert_eq!(
        std::fs::read(one.join("sweep.csv")).unwrap(),
        std::fs::read(two.join("sweep.csv")).unwrap()
    );
}

/// `row`'s `sim_args` rerun by `teleop sim` into `run`: how it exited, its summary, and the
/// command (for messages).
fn rerun(row: &HashMap<String, String>, run: &Path) -> (std::process::ExitStatus, Summary, String) {
    let command = format!(
        "{} sim {} --no-plots --no-mcap --out {}",
        env!("CARGO_BIN_EXE_teleop"),
        row["sim_args"],
        run.display()
    );
    let status = std::process::Command::new("sh")
        .args(["-c", &command])
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    (status, crate::common::summary(run), command)
}

/// Each row's `sim_args` rerun by `teleop sim`: the same outcome, stop and aligned figures.
#[test]
fn a_row_equals_teleop_sim_of_its_set_up() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    small_grid(&out, "2", false);
    let (_, rows) = read_rows(&out);
    // At 0 ms: one completing row and one safe stop.
    for row in rows.iter().filter(|r| r["delay_ms"] == "0.0").take(3) {
        let run = dir
            .path()
            .join(format!("sim-{}-{}", row["controller"], row["environment"]));
        let (status, s, command) = rerun(row, &run);
        assert_eq!(s.outcome.name(), row["outcome"], "{command}");
        assert_eq!(
            status.code(),
            Some(if row["outcome"] == "completed" { 0 } else { 1 })
        );
        assert_eq!(s.ticks.to_string(), row["ticks"], "{command}");
        let m = &s.metrics.delay;
        for (column, sim) in [
            ("position_error_rms", m.position_error_rms_aligned[0]),
            ("force_error_rms", m.force_error_rms_aligned[0]),
        ] {
            let csv: f64 = row[column].parse().unwrap();
            assert!(
                (csv - sim).abs() <= 1e-12 * sim.abs().max(1.0),
                "{column}: {csv} vs {sim}"
            );
        }
        let peak: f64 = row["peak_force"].parse().unwrap();
        assert!((peak - m.peak_contact_force).abs() < 1e-9);
    }
}

/// A sweep of two Pandas (a URDF scenario): its rows are the chain runs `teleop sim` gives, on
/// x1, the wall's normal, and its figures are drawn.
#[test]
fn a_sweep_of_the_pandas_rows_equal_teleop_sim() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    teleop()
        .args(["sweep", "delay", "scenarios/panda-wall.toml"])
        .args(["--set", "run.duration_s=0.5"])
        // No reserve, so that the passivity controllers act within the half second.
        .args(["--set", "controller.passivity_reserve_j=0"])
        .args(["--grid", "controller=proposed"])
        .args(["--grid", "passivity=off,tdpa"])
        .args(["--grid", "delay_ms=0,10"])
        .args(["--grid", "loss=0"])
        .args(["--grid", "environment=own"])
        .arg("--out")
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("4 set-ups"));
    let (_, rows) = read_rows(&out);
    assert_eq!(rows.len(), 4);
    assert!(rows.iter().all(|r| r["outcome"] == "completed"), "{rows:?}");
    assert!(out.join("plots").join("tracking-own-loss0.png").exists());
    let row = rows
        .iter()
        .find(|r| r["passivity"] == "tdpa" && r["delay_ms"] == "10.0");
    let row = row.expect("the TDPA row at 10 ms");
    let (status, s, command) = rerun(row, &dir.path().join("sim"));
    assert!(status.success(), "{command}");
    let m = s.metrics.delay;
    let csv: f64 = row["position_error_rms"].parse().unwrap();
    assert_eq!(csv, m.position_error_rms_aligned[0], "{command}");
    let dissipated: f64 = row["dissipated_energy"].parse().unwrap();
    assert!(dissipated > 0.0, "{row:?}");
}

#[test]
fn a_set_up_the_scenario_refuses_is_a_row_not_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sweep");
    teleop()
        .args([
            "sweep",
            "delay",
            "--set",
            "run.duration_s=0.5",
            // Too little damping for 100 ms each way: the P+d condition refuses it.
            "--set",
            "controller.pd_damping=10",
            "--no-plots",
        ])
        .args([
            "--grid",
            "controller=proposed,pd",
            "--grid",
            "passivity=off",
            "--grid",
            "delay_ms=100",
            "--grid",
            "loss=0",
            "--grid",
            "stiffness=own",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success()
        .stdout(predicate::str::contains("refused: "));
    let (_, rows) = read_rows(&out);
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["outcome"], "completed");
    assert_eq!(rows[1]["outcome"], "refused");
    assert!(
        rows[1]["reason"].contains("controller.pd_damping"),
        "{:?}",
        rows[1]
    );
    assert!(rows[1]["position_error_rms"].is_empty());
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["counts"]["refused"], 1);
}

#[test]
fn a_bad_grid_exits_2_naming_the_key_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never");
    for (grid, key) in [
        ("delay=0,5", "delay"),
        ("delay_ms=0,-5", "delay_ms"),
        ("loss=0,150%", "loss"),
        ("burst_ticks=0", "burst_ticks"),
        ("stiffness=hard", "stiffness"),
        ("delay_ms=0.2", "delay_ms"),
    ] {
        teleop()
            .args(["sweep", "delay", "--grid", grid, "--out"])
            .arg(&out)
            .assert()
            .code(2)
            .stderr(predicate::str::contains(format!("--grid: key `{key}`")));
        assert!(!out.exists(), "{grid}: {} was created", out.display());
    }
    // A bad base scenario too.
    teleop()
        .args(["sweep", "delay", "--set", "slave.m2=-1", "--out"])
        .arg(&out)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("slave.m2"));
    assert!(!out.exists());
}

#[test]
fn the_boundary_is_a_bracket_one_tick_wide() {
    let dir = tempfile::tempdir().unwrap();
    let assert = teleop()
        .args([
            "sweep",
            "boundary",
            "--set",
            "run.duration_s=5",
            "--around",
            "2",
        ])
        .arg("--out")
        .arg(dir.path())
        .assert()
        .success()
        .stdout(predicate::str::contains("boundary: completes at D ="));
    let text = String::from_utf8_lossy(&assert.get_output().stdout).to_string();
    let b = json(&dir.path().join("boundary.json"));
    assert_eq!(b["bracket"]["found"], "boundary", "{text}");
    let (completes, fails) = (
        b["bracket"]["completes"].as_u64().unwrap(),
        b["bracket"]["fails"].as_u64().unwrap(),
    );
    assert_eq!(fails, completes + 1);
    let probe = |t: u64| {
        b["probes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["delay_ticks"] == t)
            .cloned()
            .unwrap()
    };
    assert_eq!(probe(completes)["outcome"], "completed");
    assert_ne!(probe(fails)["outcome"], "completed");
    assert!(probe(fails)["stop_tick"].is_u64(), "{text}");
    // The points around the bracket were run.
    assert!(b["probes"].as_array().unwrap().len() >= 5);
}
