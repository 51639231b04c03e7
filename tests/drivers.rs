//! A robot's arm behind a driver process (docs/drivers.md): the built-in simulation as a driver
//! changes nothing, byte for byte; a driver that does not start, never answers or dies is one
//! clear error, naming it, with nothing left running.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use crate::common;
use common::{assert_cleaned_up, children_of, summary, teleop, wait_until};
use teleop_record::outcome::OutcomeKind;
use teleop_record::summary::ProcessName;
use teleop_scenario::Channel;

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

/// `panda-wall-driven.toml` with its `[slave.driver]` table replaced by `driver` (TOML lines),
/// written beside the tests' other files; the URDF paths are made absolute.
fn driven_with(dir: &Path, driver: &str) -> PathBuf {
    let text = std::fs::read_to_string(scenarios().join("panda-wall-driven.toml")).unwrap();
    let urdf = scenarios().join("../assets/robots/panda.urdf");
    let text = text.replace("../assets/robots/panda.urdf", urdf.to_str().unwrap());
    let (head, tail) = text.split_once("[slave.driver]").unwrap();
    let rest = &tail[tail.find("\n[").unwrap()..];
    let path = dir.join("driven.toml");
    std::fs::write(&path, format!("{head}[slave.driver]\n{driver}\n{rest}")).unwrap();
    path
}

#[test]
fn a_slave_on_the_built_in_driver_equals_the_built_in_plant_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, run) = (dir.path().join("sim"), dir.path().join("run"));
    let short = [
        "--set",
        "run.duration_s=1.5",
        "--no-plots",
        "--no-mcap",
        "--out",
    ];
    let status = teleop()
        .arg("sim")
        .arg(scenarios().join("panda-wall.toml"))
        .args(short)
        .arg(&sim)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let output = teleop()
        .arg("run")
        .arg(scenarios().join("panda-wall-driven.toml"))
        .args(["--mode", "lockstep"])
        .args(short)
        .arg(&run)
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        std::fs::read(sim.join("trace.csv")).unwrap()
            == std::fs::read(run.join("trace.csv")).unwrap(),
        "the driven slave's trace differs from the built-in plant's"
    );
    let s = summary(&run);
    assert_eq!(s.outcome, OutcomeKind::Completed);
    assert!(s.reference().unwrap().equal);
    // The driver's channels carried every tick; the master's driver's are not in this run.
    for c in [Channel::SlaveJoints, Channel::SlaveTorque] {
        let figures = &s.channels[&c];
        assert_eq!(figures.received, Some(1500), "{}: {figures:?}", c.name());
        assert_eq!(figures.latency.count, 1500, "{}", c.name());
        assert_eq!(figures.rejected, Some(0), "{}", c.name());
    }
    for c in [Channel::MasterJoints, Channel::MasterTorque] {
        assert!(!s.channels.contains_key(&c), "{}", c.name());
    }
    let driver = &s.processes[ProcessName::SlaveDriver];
    assert_eq!(driver.exit.as_deref(), Some("exit status 0"));
    assert!(driver.cpu_s.is_some_and(|t| t > 0.0));
    assert!(!s.processes.roles.contains_key(&ProcessName::MasterDriver));
    assert_cleaned_up(&s);
}

/// `teleop run` of `scenario` in lockstep: its exit code and stderr.
fn run_of(scenario: &Path, out: &Path) -> (Option<i32>, String) {
    let output = teleop()
        .arg("run")
        .arg(scenario)
        .args(["--mode", "lockstep", "--no-plots", "--out"])
        .arg(out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    (output.status.code(), stderr)
}

/// The error lines of a stderr (the logs aside).
fn errors(stderr: &str) -> Vec<&str> {
    stderr.lines().filter(|l| l.starts_with("error:")).collect()
}

#[test]
fn a_driver_that_does_not_start_or_never_answers_is_one_error_and_nothing_runs() {
    let dir = tempfile::tempdir().unwrap();
    // No such program.
    let missing = driven_with(
        dir.path(),
        r#"command = ["/nonexistent/teleop-arm-driver"]"#,
    );
    let (code, stderr) = run_of(&missing, &dir.path().join("missing"));
    assert_eq!(code, Some(1), "{stderr}");
    let lines = errors(&stderr);
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(lines[0].contains("slave.driver.command"), "{stderr}");
    assert!(lines[0].contains("starting the slave's driver"), "{stderr}");
    // A program that never says it is ready: refused after its bound, and stopped.
    let mute = driven_with(
        dir.path(),
        "command = [\"sleep\", \"37.25\"]\nready_within_s = 0.5",
    );
    let (code, stderr) = run_of(&mute, &dir.path().join("mute"));
    assert_eq!(code, Some(1), "{stderr}");
    let lines = errors(&stderr);
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].contains("did not say it was ready within 0.5 s"),
        "{stderr}"
    );
    let sleeping = std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter(|e| {
            std::fs::read(e.path().join("cmdline"))
                .is_ok_and(|c| String::from_utf8_lossy(&c).contains("37.25"))
        })
        .count();
    assert_eq!(sleeping, 0, "the mute driver was left running");
    // A driver that ends before it is ready.
    let quits = driven_with(dir.path(), r#"command = ["false"]"#);
    let (code, stderr) = run_of(&quits, &dir.path().join("quits"));
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        errors(&stderr)[0].contains("ended before it said it was ready (exit status 1)"),
        "{stderr}"
    );
}

/// Starts `scenario` with `args`, kills its slave's driver once the trace has `bytes`, and
/// returns the run's folder and the supervisor's exit code.
fn kill_the_driver(dir: &Path, args: &[&str], bytes: u64) -> (PathBuf, Option<i32>) {
    let out = dir.join("run");
    let mut supervisor = teleop()
        .arg("run")
        .arg(scenarios().join("panda-wall-driven.toml"))
        .args(args)
        .args(["--no-plots", "--no-mcap", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    wait_until("the run to tick", Duration::from_secs(30), || {
        std::fs::metadata(out.join("trace.csv")).map_or(0, |m| m.len()) > bytes
    });
    let driver = children_of(supervisor.id())
        .into_iter()
        .find(|(_, cmd)| cmd.trim_end().ends_with(" driver"))
        .expect("the driver is the supervisor's child");
    let _ = std::process::Command::new("kill")
        .args(["-9", &driver.0.to_string()])
        .status();
    let status = supervisor.wait().unwrap();
    (out, status.code())
}

/// The faults report's entry of the slave's driver's end.
fn driver_end(s: &teleop_record::summary::Summary) -> &teleop_record::summary::ProcessEnded {
    common::ended(s)
        .into_iter()
        .find(|e| e.process == teleop_scenario::Process::SlaveDriver)
        .expect("the driver's end is in the faults report")
}

#[test]
fn a_driver_killed_in_realtime_puts_its_slave_in_its_safe_state_within_the_watchdog() {
    let dir = tempfile::tempdir().unwrap();
    let (out, code) = kill_the_driver(
        dir.path(),
        &[
            "--set",
            "run.duration_s=3",
            "--set",
            "safety.watchdog_ticks=500",
        ],
        20_000,
    );
    let s = summary(&out);
    // The slave's watchdog, not the driver's end, decides: a safe state without recovery is a
    // safe stop, as for a silent partner.
    assert_eq!(s.outcome, OutcomeKind::SafeStop, "{:?}", s.reason);
    assert_eq!(code, Some(1), "{:?}", s.reason);
    let end = driver_end(&s);
    assert_eq!(end.how, "killed by signal 9");
    assert!(end.reaction.contains("watchdog"), "{}", end.reaction);
    assert_eq!(
        s.processes[ProcessName::SlaveDriver].exit.as_deref(),
        Some("killed by signal 9")
    );
    // The last state came at tick `received - 1`: the driver's watchdog (20 ticks) ran out no
    // later than 20 ticks after it.
    let received = s.channels[&Channel::SlaveJoints].received.unwrap();
    assert!(received > 50 && received < 3000, "{received} states");
    let safe = common::first_safe_tick(&s, teleop_scenario::Process::Slave)
        .expect("the slave went to its safe state");
    assert!(
        (received..=received - 1 + 20).contains(&safe),
        "safe at {safe}, the last state at {}",
        received - 1
    );
    assert_cleaned_up(&s);
}

#[test]
fn a_driver_killed_in_lockstep_ends_the_run_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let (out, code) = kill_the_driver(
        dir.path(),
        &["--mode", "lockstep", "--set", "run.duration_s=60"],
        200_000,
    );
    assert_eq!(code, Some(1));
    let s = summary(&out);
    assert_eq!(s.outcome, OutcomeKind::Failed);
    let reason = s.reason.as_deref().unwrap_or_default();
    assert!(
        reason.contains("the slave's driver ended (killed by signal 9)"),
        "{reason}"
    );
    assert!(driver_end(&s).reaction.starts_with("stop the run"));
    assert_cleaned_up(&s);
}

#[test]
fn an_external_plant_is_refused_without_its_driver_or_its_urdf() {
    let dir = tempfile::tempdir().unwrap();
    let driver = r#"slave.driver={command=["teleop","driver"]}"#;
    let mute = r#"slave.driver={command=["teleop","driver"],watchdog_ticks=0}"#;
    let wall = scenarios().join("panda-wall.toml");
    let external = r#"slave.plant="external""#;
    // (scenario, --set values, the key the error names)
    let cases: [(Option<&Path>, &[&str], &str); 5] = [
        // The planar arm has no joints for a driver to speak.
        (None, &[external], "`slave.plant`"),
        (Some(&wall), &[external], "`slave.driver`"),
        (Some(&wall), &[driver], "`slave.driver`"),
        (
            Some(&wall),
            &[external, mute],
            "`slave.driver.watchdog_ticks`",
        ),
        (
            Some(&wall),
            &[external, r#"slave.driver={command=[""]}"#],
            "`slave.driver.command`",
        ),
    ];
    for (scenario, sets, key) in cases {
        let out = dir.path().join("refused");
        let mut command = teleop();
        command.arg("run");
        if let Some(path) = scenario {
            command.arg(path);
        }
        for set in sets {
            command.args(["--set", set]);
        }
        let output = command.arg("--out").arg(&out).output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{sets:?}: {stderr}");
        assert!(stderr.contains(key), "{sets:?}: {stderr}");
        assert!(!out.exists(), "{sets:?}");
    }
}
