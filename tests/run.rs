//! `teleop run` through real processes: equality with the reference, clean-up, parallel runs,
//! Ctrl-C, the latency log.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use teleop_record::trace::read_csv;
use teleop_transport::service::run_files;

use crate::common;
use common::{assert_cleaned_up, children_of, hlog_counts, processes_of, run_id, summary, teleop};
use teleop_record::outcome::OutcomeKind;
use teleop_scenario::{Channel, Process};

/// `teleop sim` and `teleop run --mode lockstep` on the same arguments; returns both folders.
fn sim_and_run(dir: &Path, args: &[&str]) -> (PathBuf, PathBuf, i32) {
    let (sim, run) = (dir.join("sim"), dir.join("run"));
    let status = teleop()
        .arg("sim")
        .args(args)
        .arg("--no-plots")
        .arg("--out")
        .arg(&sim)
        .status()
        .unwrap();
    assert!(status.code().is_some());
    let status = teleop()
        .args(["run", "--mode", "lockstep"])
        .args(args)
        .arg("--out")
        .arg(&run)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    (sim, run, status.code().unwrap_or(-1))
}

#[test]
fn lockstep_run_equals_the_reference_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, run, code) = sim_and_run(dir.path(), &["--set", "run.duration_s=3"]);
    assert_eq!(code, 0);
    let (a, b) = (
        std::fs::read(sim.join("trace.csv")).unwrap(),
        std::fs::read(run.join("trace.csv")).unwrap(),
    );
    assert!(a == b, "trace.csv of teleop run differs from teleop sim's");
    let s = summary(&run);
    assert_eq!(s.outcome, OutcomeKind::Completed);
    assert_eq!(s.ticks, 3000);
    assert!(s.reference().unwrap().equal);
    for channel in common::between_roles() {
        let c = &s.channels[&channel];
        assert_eq!(c.latency.count, 3000, "{}: {c:?}", channel.name());
        assert_eq!(c.received, Some(3000), "{}: {c:?}", channel.name());
        assert_eq!(c.lost, Some(0), "{}: {c:?}", channel.name());
    }
    for process in Process::ALL {
        let p = &s.processes[process];
        assert_eq!(
            p.exit.as_deref(),
            Some("exit status 0"),
            "{process:?}: {p:?}"
        );
        assert!(p.cpu_s.unwrap() > 0.0);
        assert!(p.max_rss_kib.unwrap() > 0);
    }
    // Each role's own peak since exec, not the supervisor's image at fork (once the same
    // figure for all four): a robot maps five channels, the operator two.
    let rss = |p: Process| s.processes[p].max_rss_kib.unwrap();
    let processes = &s.processes;
    assert!(
        rss(Process::Operator) < rss(Process::Master),
        "{processes:?}"
    );
    assert!(
        rss(Process::Environment) < rss(Process::Slave),
        "{processes:?}"
    );
    assert!(run.join("plots/latency.png").exists());
    assert!(run.join("plots/position-x1.png").exists());
    assert_cleaned_up(&s);
}

/// Two 7-DOF Pandas from their URDF, the slave against a wall, as four processes: the channels
/// carry the task's six coordinates and the joints, and the run equals the reference.
#[test]
fn two_pandas_at_a_wall_through_processes_equal_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, run, code) = sim_and_run(
        dir.path(),
        &["scenarios/panda-wall.toml", "--set", "run.duration_s=1.5"],
    );
    assert_eq!(code, 0);
    let trace = std::fs::read_to_string(run.join("trace.csv")).unwrap();
    assert!(
        trace == std::fs::read_to_string(sim.join("trace.csv")).unwrap(),
        "trace.csv of teleop run differs from teleop sim's"
    );
    let header = trace.lines().next().unwrap();
    assert!(
        header.contains(",x_s_3,") && header.ends_with(",mass_s_7"),
        "{header}"
    );
    let rows = read_csv(&trace).unwrap();
    assert_eq!(rows.len(), 1500);
    // The slave reaches the wall and presses on it: the wall pushes back along its normal, +x.
    let pressed = rows.iter().filter(|r| r.f_e[0] > 0.0).count();
    assert!(pressed > 500, "{pressed} rows in contact");
    let s = summary(&run);
    assert_eq!(s.outcome, OutcomeKind::Completed);
    assert!(s.reference().unwrap().equal);
    for channel in common::between_roles() {
        let c = &s.channels[&channel];
        assert_eq!(c.received, Some(1500), "{}: {c:?}", channel.name());
        assert_eq!(c.rejected, Some(0), "{}: {c:?}", channel.name());
    }
    assert_cleaned_up(&s);
}

/// The Pandas behind 50 ms of delay from the slave with the passivity layer on, per task axis:
/// the delayed channel and the layer run in the processes as in the reference. (Delayed the
/// other way too, the slave passes a joint limit within a quarter of a second, in both drivers
/// alike: docs/results.md.)
#[test]
fn two_pandas_behind_a_delay_with_tdpa_through_processes_equal_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, run, code) = sim_and_run(
        dir.path(),
        &[
            "scenarios/panda-wall.toml",
            "--set",
            "run.duration_s=1.5",
            "--set",
            "controller.passivity=\"tdpa\"",
            // No reserve: in 1.5 s the deficits stay within the default one, and this run is
            // here to put the passivity controllers themselves through the processes.
            "--set",
            "controller.passivity_reserve_j=0",
            "--fault",
            "kind=delay,channel=slave/to-master,ticks=50,jitter_ticks=5",
        ],
    );
    assert_eq!(code, 0);
    assert_eq!(
        std::fs::read(run.join("trace.csv")).unwrap(),
        std::fs::read(sim.join("trace.csv")).unwrap(),
        "trace.csv of teleop run differs from teleop sim's"
    );
    let s = summary(&run);
    assert_eq!(s.outcome, OutcomeKind::Completed);
    assert!(s.reference().unwrap().equal);
    let dissipated = s
        .metrics
        .delay
        .dissipated_energy
        .expect("TDPA reports its energy");
    assert!(dissipated > 0.0, "{dissipated}");
    assert_cleaned_up(&s);
}

/// Model-mediated teleoperation behind 50 ms each way against the wall: the slave's estimate
/// crosses `slave/contact` with `slave/to-master`'s delay, and the master renders it, in the
/// processes as in the reference.
#[test]
fn mediation_behind_a_delay_through_processes_equals_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, run, code) = sim_and_run(
        dir.path(),
        &[
            "scenarios/hard-wall.toml",
            "--set",
            "run.duration_s=4",
            "--set",
            "controller.mediation=\"model\"",
            "--fault",
            "kind=delay,channel=master/to-slave,ticks=50",
            "--fault",
            "kind=delay,channel=slave/to-master,ticks=50",
        ],
    );
    assert_eq!(code, 0);
    let trace = std::fs::read_to_string(run.join("trace.csv")).unwrap();
    assert_eq!(
        trace,
        std::fs::read_to_string(sim.join("trace.csv")).unwrap(),
        "trace.csv of teleop run differs from teleop sim's"
    );
    let s = summary(&run);
    assert_eq!(s.outcome, OutcomeKind::Completed);
    assert!(s.reference().unwrap().equal);
    let contact = &s.channels[&Channel::SlaveContact];
    assert_eq!(contact.received, Some(4000), "{contact:?}");
    assert_eq!(contact.rejected, Some(0), "{contact:?}");
    // The recorder's figures of the estimate are the reference's, and it found the wall.
    let estimate = s
        .metrics
        .estimate
        .expect("a mediated run reports its estimate");
    assert_eq!(Some(estimate), summary(&sim).metrics.estimate);
    assert!(estimate.stiffness_error.unwrap() < 1e-3, "{estimate:?}");
    assert!(estimate.surface_error.unwrap() < 1e-6, "{estimate:?}");
    // The second press is rendered: the master pushes the hand back while the slave, 50 ms
    // later, presses the wall.
    let rows = read_csv(&trace).unwrap();
    let rendered = rows
        .iter()
        .zip(rows.iter().skip(50))
        .filter(|(now, later)| now.tick > 3000 && now.f_m[0] < -5.0 && later.f_e[0] > 5.0)
        .count();
    assert!(rendered > 100, "{rendered} rendered ticks in contact");
    assert_cleaned_up(&s);
}

#[test]
fn a_safe_stop_through_processes_equals_the_reference() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, run, code) =
        sim_and_run(dir.path(), &["--set", "controller.theta0=[5.06,2.53,5.06]"]);
    assert_eq!(code, 1);
    let s = summary(&run);
    assert_eq!(s.outcome, OutcomeKind::SafeStop);
    assert_eq!(s.reason, summary(&sim).reason);
    assert_eq!(
        std::fs::read(sim.join("trace.csv")).unwrap(),
        std::fs::read(run.join("trace.csv")).unwrap()
    );
    assert_cleaned_up(&s);
}

#[test]
fn two_runs_at_once_do_not_interfere() {
    let dir = tempfile::tempdir().unwrap();
    let start = |name: &str, scenario: &str| {
        let out = dir.path().join(name);
        let child = teleop()
            .args([
                "run",
                scenario,
                "--mode",
                "lockstep",
                "--no-plots",
                "--set",
                "run.duration_s=2",
                "--out",
            ])
            .arg(&out)
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        (out, child)
    };
    let scenarios = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios");
    let (a, mut pa) = start("a", &format!("{scenarios}/paper-fig4.toml"));
    let (b, mut pb) = start("b", &format!("{scenarios}/heavier-slave.toml"));
    assert!(pa.wait().unwrap().success());
    assert!(pb.wait().unwrap().success());
    let (sa, sb) = (summary(&a), summary(&b));
    assert_ne!(run_id(&sa), run_id(&sb));
    for s in [&sa, &sb] {
        assert!(s.reference().unwrap().equal, "{:?}", s.scenario);
        assert_cleaned_up(s);
    }
    assert_ne!(
        std::fs::read(a.join("trace.csv")).unwrap(),
        std::fs::read(b.join("trace.csv")).unwrap()
    );
}

#[test]
fn ctrl_c_leaves_a_complete_readable_run_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut child = teleop()
        // A 100-tick watchdog: a stall of this shared VM must not end the run before Ctrl-C.
        .args([
            "run",
            "--no-plots",
            "--set",
            "safety.watchdog_ticks=100",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    // Interrupt once the trace holds a few hundred rows (realtime: well under a second).
    let deadline = Instant::now() + Duration::from_secs(30);
    while std::fs::metadata(out.join("trace.csv")).map_or(0, |m| m.len()) < 100_000 {
        assert!(Instant::now() < deadline, "the run never got going");
        std::thread::sleep(Duration::from_millis(20));
    }
    teleop_transport::sys::send_signal(child.id() as i32, libc::SIGINT).unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(1));
    let s = summary(&out);
    assert_eq!(s.outcome, OutcomeKind::Interrupted);
    let rows = read_csv(&std::fs::read_to_string(out.join("trace.csv")).unwrap()).unwrap();
    let ticks = s.ticks;
    assert!(ticks > 0 && ticks < 20_000, "{ticks} ticks");
    assert_eq!(rows.len() as u64, ticks);
    assert!(
        rows.iter().enumerate().all(|(i, r)| r.tick == i as u64),
        "rows not contiguous"
    );
    assert_cleaned_up(&s);
}

#[test]
fn the_latency_log_reads_back_with_its_tags_and_counts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let status = teleop()
        .args([
            "run",
            "--mode",
            "lockstep",
            "--no-plots",
            "--set",
            "run.duration_s=2",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let counts = hlog_counts(&out);
    let expected: std::collections::BTreeMap<String, u64> = common::between_roles()
        .map(|c| (c.name().to_string(), 2000))
        .collect();
    assert_eq!(counts, expected);
}

#[test]
fn a_bad_scenario_starts_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let output = teleop()
        .args(["run", "--set", "master.m1=-1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("`master.m1`"));
    assert!(!out.exists());
}

#[test]
fn killing_the_supervisor_takes_its_roles_along_and_the_next_run_cleans_up() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut supervisor = teleop()
        .args(["run", "--no-plots", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    while std::fs::metadata(out.join("trace.csv")).map_or(0, |m| m.len()) < 10_000 {
        assert!(Instant::now() < deadline, "the run never got going");
        std::thread::sleep(Duration::from_millis(10));
    }
    let roles = children_of(supervisor.id());
    assert_eq!(roles.len(), 4, "{roles:?}");
    let id = roles[0]
        .1
        .split("--run-id ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .to_string();
    supervisor.kill().unwrap();
    supervisor.wait().unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    while !processes_of(&id).is_empty() {
        assert!(
            Instant::now() < deadline,
            "roles of run {id} outlived their supervisor"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // Its files stay until the next supervisor finds no live node of that run.
    let run_id = u64::from_str_radix(&id, 16).unwrap();
    assert!(!run_files(run_id).is_empty());
    let status = teleop()
        .args([
            "run",
            "--mode",
            "lockstep",
            "--no-plots",
            "--set",
            "run.duration_s=0.1",
            "--out",
        ])
        .arg(dir.path().join("next"))
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    assert_eq!(run_files(run_id), Vec::<PathBuf>::new());
}
