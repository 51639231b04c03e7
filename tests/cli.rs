//! `teleop sim` through its command line: the run folder it writes, and the bad input it refuses
//! (exit status 2, file, key and reason in the message, nothing written).

use assert_cmd::Command;
use predicates::prelude::*;
use std::path::Path;
use teleop_record::outcome::OutcomeKind;
use teleop_record::trace::{HEADER, read_csv};

use crate::common::summary;

fn teleop() -> Command {
    Command::cargo_bin("teleop").unwrap()
}

#[test]
fn sim_writes_a_complete_run_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    teleop()
        .args(["sim", "--out"])
        .arg(&out)
        .assert()
        .success()
        .stdout(
            predicate::str::contains("force error RMS").and(predicate::str::contains("completed")),
        );
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    assert_eq!(trace.lines().next(), Some(HEADER));
    let rows = read_csv(&trace).unwrap();
    assert_eq!(rows.len(), 20_000);
    assert_eq!(rows[19_999].tick, 19_999);
    // Floats round-trip: writing the parsed rows again gives the same text.
    let mut again = Vec::new();
    teleop_record::trace::write_csv(&rows, &mut again).unwrap();
    assert_eq!(String::from_utf8(again).unwrap(), trace);

    // Typed: the per-axis figures read as two numbers each.
    let summary = summary(&out);
    assert_eq!(summary.ticks, 20_000);
    assert_eq!(summary.outcome, OutcomeKind::Completed);
    let m = &summary.metrics.tracking;
    assert!(
        m.position_error_rms
            .as_slice()
            .iter()
            .all(|e| e.is_finite()),
        "{m:?}"
    );
    let resolved = std::fs::read_to_string(out.join("scenario.toml")).unwrap();
    assert!(resolved.contains("kind = \"proposed\""));
    for plot in [
        "position-x1.png",
        "force-x1.png",
        "errors.png",
        "estimates.png",
    ] {
        let bytes = std::fs::read(out.join("plots").join(plot)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{plot} is not a PNG");
        assert!(bytes.len() > 10_000, "{plot} is nearly empty");
    }
}

#[test]
fn the_resolved_scenario_reproduces_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/recorded-force.toml");
    teleop()
        .args([
            "sim",
            scenario,
            "--no-plots",
            "--set",
            "run.duration_s=2",
            "--out",
        ])
        .arg(&a)
        .assert()
        .success();
    teleop()
        .arg("sim")
        .arg(a.join("scenario.toml"))
        .args(["--no-plots", "--out"])
        .arg(&b)
        .assert()
        .success();
    assert_eq!(
        std::fs::read(a.join("trace.csv")).unwrap(),
        std::fs::read(b.join("trace.csv")).unwrap()
    );
}

#[test]
fn a_safe_stop_exits_1_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    teleop()
        .args([
            "sim",
            "--no-plots",
            "--set",
            "controller.theta0=[5.06,2.53,5.06]",
            "--out",
        ])
        .arg(dir.path())
        .assert()
        .code(1)
        .stdout(
            predicate::str::contains("safe-stop").and(predicate::str::contains("safety guard")),
        );
    let summary = summary(dir.path());
    assert_eq!(summary.outcome, OutcomeKind::SafeStop);
    assert!(summary.reason.unwrap().contains("tick"));
}

/// Each bad scenario: its text, the key the message must name, a phrase of the reason.
const BAD: &[(&str, &str, &str)] = &[
    ("[master]\nmass = 2.0\n", "master.mass", "unknown field"),
    (
        "[run]\nduration_s = \"long\"\n",
        "run.duration_s",
        "invalid type",
    ),
    ("[slave]\nm2 = -4.6\n", "slave.m2", "must be positive"),
    (
        "[master]\nq0_deg = [30.0, 180.0]\n",
        "master.q0_deg",
        "singularity",
    ),
    ("[run]\nperiod_us = 0\n", "run.period_us", "at least 50 µs"),
    (
        "[run]\nduration_s = 1e300\n",
        "run.duration_s",
        "at most 24 h",
    ),
    ("[run]\nsubsteps = 0\n", "run.substeps", "within"),
    (
        "[[fault]]\nkind = \"kill\"\nprocess = \"robot\"\n",
        "fault[0].process",
        "unknown variant",
    ),
    (
        "[[fault]]\nkind = \"delay\"\nchannel = \"slave/to-master\"\n",
        "fault[0].ticks",
        "required",
    ),
    (
        "[[fault]]\nkind = \"drop\"\nchannel = \"master/to-slave\"\nprobability = 1.5\n",
        "fault[0].probability",
        "within [0, 1]",
    ),
    (
        "[[fault]]\nkind = \"kill\"\nprocess = \"slave\"\nat_s = 25.0\n",
        "fault[0].at_s",
        "not before the end",
    ),
    (
        "[controller]\ntheta0 = [1.0, -1.0, 1.0]\n",
        "controller.theta0",
        "must be positive",
    ),
    (
        "[controller]\ntheta_min = 2.0\n",
        "controller.theta0",
        "outside",
    ),
    (
        "[controller]\nkind = \"pid\"\n",
        "controller.kind",
        "unknown variant",
    ),
    (
        "[environment]\nkind = \"wall\"\nnormal = [0.0, 0.0]\nstiffness = 1.0\n",
        "environment.normal",
        "zero vector",
    ),
    (
        "[operator]\nforce = { kind = \"file\", path = \"missing.csv\" }\n",
        "operator.force.path",
        "cannot read",
    ),
    (
        "[safety]\nwatchdog_ticks = 0\n",
        "safety.watchdog_ticks",
        "at least 1",
    ),
];

#[test]
fn bad_scenarios_are_refused_with_file_key_and_reason() {
    let dir = tempfile::tempdir().unwrap();
    for (i, (text, key, reason)) in BAD.iter().enumerate() {
        let file = dir.path().join(format!("bad-{i}.toml"));
        std::fs::write(&file, text).unwrap();
        let out = dir.path().join(format!("out-{i}"));
        teleop()
            .arg("sim")
            .arg(&file)
            .arg("--out")
            .arg(&out)
            .assert()
            .code(2)
            .stderr(
                predicate::str::contains(file.display().to_string())
                    .and(predicate::str::contains(format!("`{key}`")))
                    .and(predicate::str::contains(*reason)),
            );
        assert!(
            !out.exists(),
            "case {i}: a run folder was created for a bad scenario"
        );
    }
}

#[test]
fn bad_overrides_and_files_are_refused() {
    teleop()
        .args(["sim", "--set", "master.m1"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("key=value"));
    teleop()
        .args(["sim", "--set", "run.nonsense=1"])
        .assert()
        .code(2)
        .stderr(predicate::str::contains("`run.nonsense`"));
    teleop()
        .args(["sim", "no/such/file.toml"])
        .assert()
        .code(2)
        .stderr(
            predicate::str::contains("no/such/file.toml")
                .and(predicate::str::contains("cannot read")),
        );
    teleop().args(["sim", "--bogus"]).assert().code(2);
    assert!(!Path::new("runs").join("x").exists());
}

#[test]
fn syntax_errors_show_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("broken.toml");
    std::fs::write(&file, "[run]\nduration_s = = 3\n").unwrap();
    teleop()
        .arg("sim")
        .arg(&file)
        .assert()
        .code(2)
        .stderr(predicate::str::contains("broken.toml").and(predicate::str::contains("line 2")));
}

#[test]
fn a_cpu_this_process_may_not_use_is_refused_by_run_and_bench() {
    // The highest CPU number the kernel's affinity mask can hold is never one a VM has online.
    for args in [&["run"][..], &["bench", "--seconds", "0.1"][..]] {
        let dir = tempfile::tempdir().unwrap();
        teleop()
            .args(args)
            .args(["--pin", "1023", "--out"])
            .arg(dir.path().join("run"))
            .assert()
            .code(2)
            .stderr(
                predicate::str::contains("--pin").and(predicate::str::contains(
                    "CPU 1023 is not one this process may run on",
                )),
            );
        assert!(!dir.path().join("run").join("summary.json").exists());
    }
}

/// `teleop [FLAGS] sim` of 0.1 s into `dir/out`, with `RUST_LOG` as given (unset: `None`).
fn quick_sim(
    dir: &Path,
    out: &str,
    flags: &[&str],
    rust_log: Option<&str>,
) -> std::process::Output {
    let mut command = teleop();
    command.env_remove("RUST_LOG");
    if let Some(filter) = rust_log {
        command.env("RUST_LOG", filter);
    }
    command
        .args(flags)
        .args([
            "sim",
            "--set",
            "run.duration_s=0.1",
            "--no-plots",
            "--no-mcap",
            "--out",
        ])
        .arg(dir.join(out))
        .output()
        .unwrap()
}

#[test]
fn v_logs_at_info_on_stderr_and_without_it_nothing_is_logged() {
    let dir = tempfile::tempdir().unwrap();
    let loud = quick_sim(dir.path(), "loud", &["-v"], None);
    let stderr = String::from_utf8_lossy(&loud.stderr);
    assert!(loud.status.success(), "{stderr}");
    assert!(
        stderr
            .lines()
            .any(|l| l.contains(" INFO ") && l.contains("simulation ended")),
        "{stderr}"
    );
    assert!(!stderr.contains("DEBUG"), "{stderr}");
    // The log is on stderr only: stdout keeps the tables.
    let stdout = String::from_utf8_lossy(&loud.stdout);
    assert!(
        !stdout.contains("INFO") && stdout.contains("completed"),
        "{stdout}"
    );

    let quiet = quick_sim(dir.path(), "quiet", &[], None);
    assert!(quiet.status.success());
    assert_eq!(String::from_utf8_lossy(&quiet.stderr), "");

    // RUST_LOG decides, whatever -v says.
    let filtered = quick_sim(dir.path(), "filtered", &["-v"], Some("warn"));
    assert_eq!(String::from_utf8_lossy(&filtered.stderr), "");
    let opened = quick_sim(dir.path(), "opened", &[], Some("teleop_rundir=info"));
    assert!(String::from_utf8_lossy(&opened.stderr).contains("simulation ended"));
}

#[test]
fn v_reaches_the_processes_a_run_starts() {
    let dir = tempfile::tempdir().unwrap();
    let out = teleop()
        .env_remove("RUST_LOG")
        .args([
            "-vv",
            "run",
            "--mode",
            "lockstep",
            "--set",
            "run.duration_s=0.1",
        ])
        .args(["--no-plots", "--no-mcap", "--out"])
        .arg(dir.path().join("run"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let said = |level: &str, target: &str, what: &str| {
        stderr
            .lines()
            .any(|l| l.contains(level) && l.contains(target) && l.contains(what))
    };
    assert!(
        said(" INFO ", "teleop_supervisor", "the run starts"),
        "{stderr}"
    );
    assert!(said(" INFO ", "teleop_supervisor", "run ended"), "{stderr}");
    // Each role is a process of its own, started with the supervisor's filter.
    for role in ["operator", "master", "slave", "environment"] {
        let named = format!("process=\"{role}\"");
        assert!(said("DEBUG", "role ended", &named), "{role}: {stderr}");
    }
}

/// A build without `net` refuses a site before any folder exists, and says how to get one.
#[cfg(not(feature = "net"))]
#[test]
fn site_without_the_feature_says_how_to_get_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = teleop()
        .args(["site", "master", "scenarios/paper-fig4.toml", "--connect"])
        .arg("tcp/127.0.0.1:7447")
        .arg("--out")
        .arg(dir.path().join("run"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("--features net"), "{stderr}");
    assert!(!dir.path().join("run").exists());
}

/// A URDF arm's scenario that cannot run is refused by `teleop sim` and `teleop run` before any
/// folder exists, naming the file, the key and the reason; one that can runs in `teleop sim`
/// (tests/run.rs runs it as the four processes).
#[test]
fn urdf_scenarios_run_in_sim_and_bad_ones_are_refused_with_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    let panda = std::path::absolute("assets/robots/panda.urdf").unwrap();
    let arm = |side: &str| {
        format!(
            "[{side}]\nurdf = \"{}\"\ntip = \"panda_hand\"\nq0 = [0.0, 0.0]\n",
            panda.display()
        )
    };
    std::fs::write(
        &bad,
        format!(
            "{}{}[task]\nkind = \"translation\"\n",
            arm("master"),
            arm("slave")
        ),
    )
    .unwrap();
    for (command, file, key, reason) in [
        (
            "sim",
            bad.as_path(),
            "master.q0",
            "2 values for the 7 joints",
        ),
        (
            "run",
            bad.as_path(),
            "master.q0",
            "2 values for the 7 joints",
        ),
    ] {
        let out = dir.path().join(format!("{command}-out"));
        let result = teleop()
            .arg(command)
            .arg(file)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(
            result.status.code(),
            Some(2),
            "{command} {}",
            file.display()
        );
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(
            stderr.contains(&file.display().to_string())
                && stderr.contains(key)
                && stderr.contains(reason),
            "{command}: {stderr}"
        );
        assert!(!out.exists(), "{command} made its folder");
    }

    // A second of the Pandas in `teleop sim`: the trace has the task's three axes and a mass
    // estimate per body, the summary three axes, and the figures are drawn.
    let out = dir.path().join("panda");
    teleop()
        .args([
            "sim",
            "scenarios/panda-free.toml",
            "--set",
            "run.duration_s=1",
        ])
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap();
    let header = trace.lines().next().unwrap();
    assert!(
        header.starts_with("tick,t,x_m_1,x_m_2,x_m_3,x_s_1,"),
        "{header}"
    );
    assert!(header.ends_with(",mass_s_7"), "{header}");
    let rows = read_csv(&trace).unwrap();
    assert_eq!(rows.len(), 1000);
    assert!(
        rows.iter().any(|r| r.x_m[2] != rows[0].x_m[2]),
        "no motion along z"
    );
    let s = summary(&out);
    assert_eq!(s.metrics.tracking.position_error_rms.as_slice().len(), 3);
    for figure in ["position-x1.png", "errors.png", "estimates.png"] {
        assert!(out.join("plots").join(figure).exists(), "{figure}");
    }
}
