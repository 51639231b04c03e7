//! `--rt PRIO`: every role granted SCHED_FIFO at PRIO and the supervisor one below, read back
//! from the kernel into summary.json; a user without the capability runs on as before and is
//! told in one line; bad priorities start nothing.

use crate::common;

use std::path::Path;
use std::process::{Command, Output};

use common::{assert_cleaned_up, summary, summary_json, teleop};
use teleop_record::outcome::OutcomeKind;
use teleop_scenario::Process;
use teleop_transport::sys::{self, ChildSetup, Scheduling};

/// Whether this test process may hand out SCHED_FIFO at all (root here; not on every CI box).
fn fifo_permitted() -> bool {
    let mut c = Command::new("sleep");
    c.arg("5");
    let setup = ChildSetup {
        fifo_priority: Some(10),
        ..ChildSetup::default()
    };
    #[allow(clippy::zombie_processes)] // reaped below
    let pid = sys::spawn(&mut c, &setup).unwrap().id() as i32;
    let granted = sys::scheduling_of(pid).unwrap();
    sys::send_signal(pid, libc::SIGKILL).unwrap();
    sys::reap(pid, true).unwrap();
    granted == Scheduling::Fifo(10)
}

fn short_run(command: &mut Command, out: &Path, rt: &str) -> Output {
    command
        .args(["run", "--rt", rt, "--no-plots", "--out"])
        .arg(out)
        .args([
            "--set",
            "run.duration_s=1",
            "--set",
            "safety.watchdog_ticks=500",
        ])
        .output()
        .unwrap()
}

#[test]
#[cfg_attr(teleop_no_fifo, ignore = "this user may not use SCHED_FIFO")]
fn every_role_is_granted_fifo_at_the_priority_and_the_supervisor_one_below() {
    assert!(fifo_permitted(), "this user may not use SCHED_FIFO");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rt");
    let output = short_run(&mut teleop(), &out, "10");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    assert!(
        !stderr.contains("--rt"),
        "nothing refused, nothing said: {stderr}"
    );
    let s = summary(&out);
    assert_eq!(s.outcome, OutcomeKind::Completed);
    let json = summary_json(&out);
    for role in Process::ALL {
        let p = s.processes[role]
            .scheduled
            .as_ref()
            .expect("its scheduling");
        assert_eq!(p.sched, "fifo:10", "{role:?}: {p:?}");
        assert_eq!(p.sched_reason, None, "{role:?}: {p:?}");
        // Nothing refused, nothing said: not even a null.
        let entry = &json["processes"][role.name()];
        assert!(entry.get("sched_reason").is_none(), "{entry}");
        assert!(p.memory_locked, "{role:?}: {p:?}");
    }
    let supervisor = s.processes.supervisor.as_ref().unwrap().scheduled.as_ref();
    let supervisor = supervisor.expect("the supervisor's scheduling");
    assert_eq!(supervisor.sched, "fifo:9", "{supervisor:?}");
    assert!(supervisor.memory_locked, "{supervisor:?}");
    assert_cleaned_up(&s);
}

#[test]
#[cfg_attr(
    any(teleop_no_setpriv, teleop_no_fifo),
    ignore = "no setpriv, or no capability to drop"
)]
fn without_the_capability_the_run_goes_on_and_says_so_once() {
    // Root without CAP_SYS_NICE and CAP_IPC_LOCK, with RLIMIT_RTPRIO 0: what an ordinary user
    // has. setpriv (util-linux) drops them for the run and every process it starts.
    let setpriv = Command::new("setpriv").arg("--version").output();
    assert!(
        setpriv.is_ok_and(|o| o.status.success()) && fifo_permitted(),
        "no setpriv, or no capability to drop"
    );
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("refused");
    let mut command = Command::new("prlimit");
    command.args([
        "--rtprio=0",
        "--",
        "setpriv",
        "--bounding-set",
        "-sys_nice,-ipc_lock",
        "--inh-caps",
        "-sys_nice,-ipc_lock",
        env!("CARGO_BIN_EXE_teleop"),
    ]);
    let output = short_run(&mut command, &out, "10");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    let said: Vec<&str> = stderr.lines().filter(|l| l.contains("--rt 10")).collect();
    assert_eq!(said.len(), 1, "{stderr}");
    assert!(said[0].contains("EPERM"), "{}", said[0]);
    assert!(said[0].contains("no CAP_IPC_LOCK"), "{}", said[0]);
    let s = summary(&out);
    assert_eq!(s.outcome, OutcomeKind::Completed);
    assert_eq!(s.ticks, 1000);
    let supervisor = s.processes.supervisor.as_ref().unwrap();
    let scheduled = Process::ALL
        .map(|p| (p.name(), s.processes[p].scheduled.as_ref()))
        .into_iter()
        .chain([("supervisor", supervisor.scheduled.as_ref())]);
    for (process, p) in scheduled {
        let p = p.unwrap_or_else(|| panic!("{process}: no scheduling"));
        assert_eq!(p.sched, "other", "{process}: {p:?}");
        assert_eq!(
            p.sched_reason.as_deref(),
            Some("EPERM: Operation not permitted"),
            "{process}"
        );
        assert!(!p.memory_locked, "{process}: {p:?}");
    }
    assert_cleaned_up(&s);
}

#[test]
fn a_priority_outside_1_to_99_starts_nothing() {
    let dir = tempfile::tempdir().unwrap();
    for bad in ["0", "100", "-1", "fifty"] {
        let out = dir.path().join(format!("bad{bad}"));
        let output = teleop()
            .args(["run", "--rt", bad, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "--rt {bad}: {stderr}");
        assert!(stderr.contains("--rt"), "--rt {bad}: {stderr}");
        assert!(!out.exists(), "--rt {bad} created the run folder");
    }
}
