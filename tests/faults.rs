//! Faults through real processes (docs/runtime.md §5): killed, stopped and crashing roles, corrupt,
//! delayed and dropped channels. Each test checks what the run recorded and that nothing of it
//! is left behind.

use std::path::Path;
use std::process::Stdio;

use teleop_record::outcome::OutcomeKind;
use teleop_record::summary::{Detected, Summary};
use teleop_record::trace::read_csv;
use teleop_scenario::{Channel, Process};

use crate::common;
use common::{assert_cleaned_up, ended, first_safe_tick, intrusions, summary, teleop};

/// The default watchdog, as the lockstep tests use it.
const WATCHDOG_TICKS: u64 = 20;
/// Realtime tests run with a 100-tick watchdog: this shared VM stalls for 20–60 ms now and then,
/// which a 20-tick watchdog rightly takes for a silent peer.
const RT_WATCHDOG_TICKS: u64 = 100;
const RT_WATCHDOG: &str = "safety.watchdog_ticks=100";
/// Ticks a survivor may reach its safe state past the watchdog in realtime: inputs held late on a
/// loaded machine delay the news by a few ticks, never by a watchdog's worth.
const LATE_SLACK_TICKS: u64 = 20;

/// Runs `teleop <args> --out dir`; returns its exit code and summary.
fn run(dir: &Path, args: &[&str]) -> (i32, Summary) {
    let status = teleop()
        .args(args)
        .args(["--no-plots", "--out"])
        .arg(dir)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    (status.code().unwrap_or(-1), summary(dir))
}

/// Runs a realtime fault scenario whose fault acts at `fault_tick`, again (at most three times
/// in all) when a robot went safe before that tick: the VM stalled for longer than the
/// watchdog, so the run shows nothing about the fault, neither right nor wrong.
fn run_past(args: &[&str], fault_tick: u64) -> (tempfile::TempDir, i32, Summary) {
    let mut attempt = 0;
    loop {
        attempt += 1;
        let dir = tempfile::tempdir().unwrap();
        let (code, s) = run(dir.path(), args);
        let spoiled = [Process::Master, Process::Slave]
            .into_iter()
            .any(|robot| first_safe_tick(&s, robot).is_some_and(|t| t < fault_tick));
        if !spoiled || attempt == 3 {
            return (dir, code, s);
        }
        eprintln!("a robot went safe before tick {fault_tick} (machine stall): run again");
    }
}

fn trace_rows(dir: &Path) -> usize {
    let rows = read_csv(&std::fs::read_to_string(dir.join("trace.csv")).unwrap()).unwrap();
    assert!(
        rows.iter().enumerate().all(|(i, r)| r.tick == i as u64),
        "trace rows not contiguous"
    );
    rows.len()
}

#[test]
fn killing_each_process_is_detected_and_the_survivors_go_safe() {
    // Which robots must reach their safe state when each process dies.
    use Process::{Environment, Master, Operator, Slave};
    let cases = [
        (Operator, &[Master, Slave][..]),
        (Master, &[Slave][..]),
        (Slave, &[Master][..]),
        (Environment, &[Slave, Master][..]),
    ];
    for (victim, survivors) in cases {
        let fault = format!("kind=kill,process={},at_s=0.5", victim.name());
        let (dir, code, s) = run_past(
            &[
                "run",
                "--set",
                RT_WATCHDOG,
                "--set",
                "run.duration_s=3",
                "--fault",
                &fault,
            ],
            500,
        );
        assert_eq!(code, 1, "{victim:?}: {s}");
        assert_eq!(s.outcome, OutcomeKind::Failed, "{victim:?}");
        let death = ended(&s);
        assert_eq!(death.len(), 1, "{victim:?}: {death:?}");
        assert_eq!(death[0].process, victim);
        assert_eq!(death[0].how, "killed by signal 9");
        assert!(
            death[0].detection_latency_ms.is_some(),
            "{victim:?}: no detection latency"
        );
        let fault_tick = death[0].tick;
        assert!(
            fault_tick >= 500,
            "{victim:?}: died at tick {fault_tick}, before the fault"
        );
        for &robot in survivors {
            let safe = first_safe_tick(&s, robot)
                .unwrap_or_else(|| panic!("{victim:?} killed: {robot:?} never safe"));
            // Within the watchdog of the death, give or take the ticks a loaded machine holds
            // an input late (the partner's safe flag rides the next sample that arrives in
            // time): a full suite on two cores has made that 6 ticks past a bound of 2.
            assert!(
                safe < fault_tick + RT_WATCHDOG_TICKS + LATE_SLACK_TICKS,
                "{victim:?} killed at tick {fault_tick}: {robot:?} safe only at {safe}"
            );
        }
        // Every tick up to the fault is in the trace.
        let rows = trace_rows(dir.path());
        assert!(
            rows as u64 >= 500 && rows as u64 <= fault_tick,
            "{victim:?}: {rows} rows, fault at {fault_tick}"
        );
        assert_eq!(s.ticks, rows as u64);
        assert_cleaned_up(&s);
    }
}

#[test]
fn a_stopped_slave_puts_the_master_in_its_safe_state_then_the_policy_decides() {
    let stop = "kind=stop,process=slave,at_s=0.5,duration_s=0.2";
    // Without recovery the run ends in a safe stop at the master's safe-state tick.
    let (_dir, code, s) = run_past(
        &[
            "run",
            "--set",
            RT_WATCHDOG,
            "--set",
            "run.duration_s=2",
            "--fault",
            stop,
        ],
        500,
    );
    assert_eq!(code, 1);
    assert_eq!(s.outcome, OutcomeKind::SafeStop);
    let reason = s.reason.as_deref().unwrap();
    assert!(reason.contains("watchdog"), "{reason}");
    let safe = first_safe_tick(&s, Process::Master).expect("the master went safe");
    assert!(
        (500..500 + RT_WATCHDOG_TICKS + 2 + LATE_SLACK_TICKS).contains(&safe),
        "master safe at {safe}"
    );
    assert!(
        s.detected().any(|d| matches!(d, Detected::Silent { .. })),
        "the stop was not detected"
    );
    assert_cleaned_up(&s);

    // With recovery the run goes on to the end. (With the paper's 100 N operator the damped
    // master is pushed out of its workspace while the slave is stopped: a gentler hand.)
    let (dir, code, s) = run_past(
        &[
            "run",
            "--set",
            "run.duration_s=2",
            "--set",
            "safety.recover=true",
            "--set",
            RT_WATCHDOG,
            "--set",
            "operator.force={kind=\"sine\",amplitude=[30.0,0.0],omega=2.0}",
            "--fault",
            stop,
        ],
        500,
    );
    assert_eq!(s.outcome, OutcomeKind::Completed, "{:?}", s.reason);
    assert_eq!(code, 0);
    assert!(
        first_safe_tick(&s, Process::Master).is_some(),
        "the master never went safe"
    );
    assert_eq!(trace_rows(dir.path()), 2000);
    assert_cleaned_up(&s);
}

#[test]
fn a_crashing_role_is_reported() {
    let (dir, code, s) = run_past(
        &[
            "run",
            "--set",
            RT_WATCHDOG,
            "--set",
            "run.duration_s=2",
            "--fault",
            "kind=crash,process=environment,at_s=0.3",
        ],
        300,
    );
    assert_eq!(code, 1);
    assert_eq!(s.outcome, OutcomeKind::Failed);
    let death = ended(&s);
    assert_eq!(death[0].process, Process::Environment);
    assert_eq!(death[0].how, "killed by signal 6");
    assert_eq!(death[0].tick, 300);
    assert_eq!(trace_rows(dir.path()), 300);
    assert_cleaned_up(&s);
}

/// `teleop sim` and `teleop run --mode lockstep` with the same faults: identical traces.
fn assert_lockstep_equals_sim(faults: &[&str]) -> Summary {
    assert_lockstep_equals_sim_of(&[], faults)
}

/// As `assert_lockstep_equals_sim`, with `extra` arguments (a scenario file, `--set`s) too.
fn assert_lockstep_equals_sim_of(extra: &[&str], faults: &[&str]) -> Summary {
    let dir = tempfile::tempdir().unwrap();
    let mut args = vec!["--set", "run.duration_s=2"];
    args.extend(extra);
    for f in faults {
        args.extend(["--fault", f]);
    }
    let (sim, proc_) = (dir.path().join("sim"), dir.path().join("run"));
    let (_, sim_summary) = run(&sim, &[&["sim"][..], &args].concat());
    let (_, s) = run(
        &proc_,
        &[&["run", "--mode", "lockstep"][..], &args].concat(),
    );
    assert_eq!(s.outcome, sim_summary.outcome, "{faults:?}");
    let (a, b) = (
        std::fs::read(sim.join("trace.csv")).unwrap(),
        std::fs::read(proc_.join("trace.csv")).unwrap(),
    );
    assert!(a == b, "{faults:?}: the traces differ");
    assert!(s.reference().unwrap().equal);
    // The delay metrics come from the recorder's rows and telemetry: the same as the reference's.
    assert_eq!(s.metrics, sim_summary.metrics, "{faults:?}");
    assert_cleaned_up(&s);
    s
}

#[test]
fn delays_and_drops_on_the_bilateral_channels_equal_the_reference() {
    for ticks in [5, 50] {
        let a = format!("kind=delay,channel=master/to-slave,ticks={ticks}");
        let b = format!("kind=delay,channel=slave/to-master,ticks={ticks}");
        let s = assert_lockstep_equals_sim(&[&a, &b]);
        assert_eq!(s.metrics.delay.position_delay_ticks, ticks);
        assert_eq!(s.metrics.delay.force_delay_ticks, ticks);
    }
    assert_lockstep_equals_sim(&[
        "kind=drop,channel=master/to-slave,probability=0.2",
        "kind=drop,channel=slave/to-master,probability=0.2",
    ]);
}

/// The link of docs/delay.md §1: jittered delays delivered in order, burst losses, a delay window
/// whose delayed samples a later one overtakes; both drivers compute the same.
#[test]
fn jitter_bursts_and_delay_windows_equal_the_reference() {
    assert_lockstep_equals_sim(&[
        "kind=delay,channel=master/to-slave,ticks=20,jitter_ticks=15",
        "kind=delay,channel=slave/to-master,ticks=20,jitter_ticks=15",
        "kind=drop,channel=master/to-slave,probability=0.05,burst_ticks=8",
        "kind=drop,channel=slave/to-master,probability=0.05,burst_ticks=8",
        "kind=delay,channel=operator/force,ticks=30,at_s=0.5,duration_s=0.4",
        "kind=delay,channel=slave/tool,ticks=3,jitter_ticks=4",
    ]);
}

/// The passivity layer's energies travel in the bilateral samples between the processes: with
/// 100 ms, jitter and loss (scenarios/delay-100ms.toml) both drivers compute the same.
#[test]
fn the_passivity_layer_across_processes_equals_the_reference() {
    let s = assert_lockstep_equals_sim_of(&["scenarios/delay-100ms.toml"], &[]);
    assert_eq!(s.outcome, OutcomeKind::Completed);
    let m = &s.metrics.delay;
    assert!(m.min_observed_energy.unwrap() >= -1e-9, "{m:?}");
    assert!(m.dissipated_energy.unwrap() > 0.0, "{m:?}");
}

#[test]
fn corrupt_samples_on_every_channel_are_rejected_and_counted() {
    let channels = [
        Channel::MasterHandle,
        Channel::SlaveTool,
        Channel::OperatorForce,
        Channel::EnvironmentForce,
        Channel::MasterToSlave,
        Channel::SlaveToMaster,
    ];
    for (i, value) in ["nan", "inf", "huge"].iter().enumerate() {
        // A short burst (below the watchdog) on every channel: counted, and the run completes.
        let short: Vec<String> = channels
            .iter()
            .map(|c| {
                format!(
                    "kind=corrupt,channel={},at_s=0.{},duration_s=0.005,value={value}",
                    c.name(),
                    i + 2
                )
            })
            .collect();
        let short: Vec<&str> = short.iter().map(String::as_str).collect();
        let s = assert_lockstep_equals_sim(&short);
        assert_eq!(s.outcome, OutcomeKind::Completed, "{value}");
        for c in channels {
            assert_eq!(s.channels[&c].rejected, Some(5), "{value} on {c:?}");
        }
    }
    // A long one: the watchdog puts the slave in its safe state and the run stops there.
    let s = assert_lockstep_equals_sim(&[
        "kind=corrupt,channel=master/to-slave,at_s=0.5,duration_s=0.5,value=nan",
    ]);
    assert_eq!(s.outcome, OutcomeKind::SafeStop);
    assert_eq!(s.ticks, 500 + WATCHDOG_TICKS);
}

/// A restart-on-failure scenario with a hand gentle enough for the damped master (see above).
const RESTARTS: [&str; 10] = [
    "--set",
    RT_WATCHDOG,
    "--set",
    "supervisor.restart=on-failure",
    "--set",
    "safety.recover=true",
    "--set",
    "operator.force={kind=\"sine\",amplitude=[30.0,0.0],omega=2.0}",
    "--set",
    "run.duration_s=3",
];

#[test]
fn a_slave_killed_once_is_restarted_and_the_run_completes() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        &["run"][..],
        &RESTARTS,
        &["--fault", "kind=kill,process=slave,at_s=1"],
    ]
    .concat();
    let (code, s) = run(dir.path(), &args);
    assert_eq!(s.outcome, OutcomeKind::Completed, "{:?}", s.reason);
    assert_eq!(code, 0);
    let death = ended(&s);
    assert_eq!(death.len(), 1, "{death:?}");
    let reaction = death[0].reaction.as_str();
    assert!(
        reaction.starts_with("restarted; resumes at tick"),
        "{reaction}"
    );
    let resumed: u64 = reaction.rsplit(' ').next().unwrap().parse().unwrap();
    // The ticks the slave was down are left out, every other tick is there.
    let rows = read_csv(&std::fs::read_to_string(dir.path().join("trace.csv")).unwrap()).unwrap();
    let fault = death[0].tick;
    assert_eq!(rows.len() as u64, 3000 - (resumed - fault));
    assert!(rows.iter().all(|r| r.tick < fault || r.tick >= resumed));
    // The restarted slave resumes where it was: no jump to where the master went.
    let before = rows.iter().rfind(|r| r.tick < fault).unwrap();
    let after = rows.iter().find(|r| r.tick >= resumed).unwrap();
    let jump =
        ((after.x_s[0] - before.x_s[0]).powi(2) + (after.x_s[1] - before.x_s[1]).powi(2)).sqrt();
    assert!(jump < 0.005, "the slave jumped {jump} m across its restart");
    // Its new publishers were announced and taken: not one of its samples counted as foreign.
    for (channel, c) in &s.channels {
        assert_eq!(c.foreign, Some(0), "{channel:?}: {c:?}");
    }
    assert!(intrusions(&s).is_empty(), "{:?}", s.faults);
    assert_cleaned_up(&s);
}

#[test]
fn more_failures_than_the_policy_allows_stop_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        &["run"][..],
        &RESTARTS,
        &[
            "--set",
            "supervisor.max_restarts=1",
            "--fault",
            "kind=kill,process=slave,at_s=0.5",
            "--fault",
            "kind=kill,process=slave,at_s=1.5",
        ],
    ]
    .concat();
    let (code, s) = run(dir.path(), &args);
    assert_eq!(code, 1);
    assert_eq!(s.outcome, OutcomeKind::Failed);
    let reason = s.reason.as_deref().unwrap();
    assert!(reason.contains("supervisor.max_restarts = 1"), "{reason}");
    assert_eq!(ended(&s).len(), 2);
    assert_cleaned_up(&s);
}

/// Five stalls of the link, each five watchdogs long, in one run with recovery: each time both
/// robots go to their safe state and come back, and the master's re-indexing offset returns to
/// zero between stalls, so that the offsets do not add up (docs/faults.md, "Recovery"). Without
/// the return the robots ended this run 77 mm apart; with it, 6 mm.
#[test]
fn five_stalls_with_recovery_leave_the_robots_together() {
    use teleop_model::signals::Health;
    let mut overrides = vec!["safety.recover=true".to_string()];
    let stalls = [2.0, 5.0, 8.0, 11.0, 14.0];
    for at in stalls {
        for channel in ["master/to-slave", "slave/to-master"] {
            overrides.push(format!(
                "fault+={{kind=\"drop\",channel=\"{channel}\",probability=1.0,at_s={at},duration_s=0.1}}"
            ));
        }
    }
    let overrides: Vec<&str> = overrides.iter().map(String::as_str).collect();
    let scenario = common::reference::shipped("paper-fig4", &overrides);
    assert_eq!(scenario.safety.watchdog_ticks, 20);
    let mut rows = Vec::new();
    // Per robot, the ticks it entered its safe state and left it.
    let mut entered = [Vec::new(), Vec::new()];
    let mut left = [Vec::new(), Vec::new()];
    let mut was_safe = [false; 2];
    let outcome = teleop_reference::simulate_ticks(&scenario, |row, master, slave| {
        rows.push(*row);
        for (i, t) in [master, slave].into_iter().enumerate() {
            let safe = t.health == Health::SafeState;
            if safe && !was_safe[i] {
                entered[i].push(row.tick);
            }
            if !safe && was_safe[i] {
                left[i].push(row.tick);
            }
            was_safe[i] = safe;
        }
    });
    assert_eq!(outcome, teleop_reference::Outcome::Completed);
    assert_eq!(rows.len(), 20_000);
    for i in 0..2 {
        // Into the safe state a watchdog into each stall, out of it a watchdog after its end.
        assert_eq!(entered[i].len(), 5, "robot {i}: {:?}", entered[i]);
        assert_eq!(left[i].len(), 5, "robot {i}: {:?}", left[i]);
        for (j, at) in stalls.iter().enumerate() {
            let k = (at * 1000.0) as u64;
            assert!(
                (k..k + 100).contains(&entered[i][j]),
                "robot {i}: {entered:?}"
            );
            assert!(
                (k + 100..k + 200).contains(&left[i][j]),
                "robot {i}: {left:?}"
            );
        }
    }
    let gap = |r: &teleop_record::trace::TraceRow| (r.x_m[0] - r.x_s[0]).hypot(r.x_m[1] - r.x_s[1]);
    // The last second, six seconds after the last recovery: together within 20 mm.
    let worst = rows[19_000..].iter().map(gap).fold(0.0, f64::max);
    assert!(
        worst < 0.02,
        "|x_m - x_s| up to {worst} m in the last second"
    );
}
