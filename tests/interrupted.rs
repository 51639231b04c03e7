//! Nothing lost on a crash: a supervisor killed with SIGKILL leaves a folder whose trace and
//! latency log read back, and whose summary the next `teleop run` (or `teleop recover`) writes
//! afterwards with `outcome = "interrupted"`.
//!
//! Other tests start runs at the same time, and any `teleop run` recovers any stale folder: the
//! tests check the folder's resulting summary whoever wrote it, and the naming in the output
//! only where the process under test is the one that can have written it.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use teleop_record::outcome::OutcomeKind;
use teleop_record::summary::{Driver, Summary};
use teleop_record::trace::{HEADER, read_csv};
use teleop_scenario::{Channel, Mode};
use teleop_transport::service::run_files;

use crate::common;
use common::{
    long_run, processes_of, run_writing, summary, summary_json, teleop, wait_for_intervals,
    wait_until,
};

/// The bytes of `path` up to and with the last `'\n'`: what a killed writer had completed.
fn complete_lines(path: &Path) -> Vec<u8> {
    let mut bytes = std::fs::read(path).unwrap();
    let end = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    bytes.truncate(end);
    bytes
}

/// Per tag, the samples of the complete lines of an interval log.
fn hlog_counts_of(log: &[u8]) -> std::collections::BTreeMap<String, u64> {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("latency.hlog"), log).unwrap();
    common::hlog_counts(dir.path())
}

/// Checks a recovered summary against the trace it was written from.
fn assert_interrupted(dir: &Path) -> u64 {
    let s = summary(dir);
    let rows = read_csv(&std::fs::read_to_string(dir.join("trace.csv")).unwrap())
        .expect("after recovery the trace holds complete rows only");
    assert_eq!(s.outcome, OutcomeKind::Interrupted);
    assert_eq!(s.ticks, rows.len() as u64);
    let reason = s.reason.as_deref().unwrap();
    assert!(reason.contains("supervisor was killed"), "{reason}");
    // A run's folder (not a sim's) tells outside clients that the run is over.
    if let Ok(bytes) = std::fs::read(dir.join("run.json")) {
        let info: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(info["state"], "interrupted");
    }
    rows.len() as u64
}

#[test]
fn a_killed_supervisor_leaves_a_folder_the_next_run_completes() {
    let dir = tempfile::tempdir().unwrap();
    let out = std::path::absolute(dir.path().join("run")).unwrap();
    // Realtime, long enough that it is still going when killed; a one-second watchdog so that a
    // stall of the loaded shared machine does not end it first.
    let mut supervisor = long_run(&out, 1000, 120);
    // Killed once the latency log holds a second of every channel and two intervals more, so
    // that its rows were flushed at least once and there is a complete interval line besides
    // the one the test tears.
    let hlog = out.join("latency.hlog");
    wait_for_intervals(&mut supervisor, &out, 2 + common::between_roles().count());
    let id = run_writing(&out).expect("the run records its folder in its iceoryx2 root");
    supervisor.0.kill().unwrap();
    supervisor.0.wait().unwrap();
    let hex = format!("{id:016x}");
    wait_until(
        "the roles to follow their supervisor",
        Duration::from_secs(30),
        || processes_of(&hex).is_empty(),
    );

    // What the crash left: the recorder hands the files whole rows and whole intervals, each
    // batch in one write. A SIGKILL can still cut that write short where it crosses a page of
    // the file (Linux checks for a fatal signal between pages), so a torn last line is possible
    // and is what recovery leaves out; everything before it reads.
    let trace = complete_lines(&out.join("trace.csv"));
    let rows = read_csv(std::str::from_utf8(&trace).unwrap()).unwrap();
    assert!(!rows.is_empty(), "nothing flushed before the kill");
    let log = complete_lines(&hlog);
    let counts = hlog_counts_of(&log);
    assert_eq!(counts.len(), common::between_roles().count(), "{counts:?}");

    // `teleop recover` on a copy no run knows of: deterministic. Its latency log gets a torn
    // last line, the half of a complete interval, which recovery leaves out.
    let copy = dir.path().join("copy");
    std::fs::create_dir(&copy).unwrap();
    std::fs::copy(out.join("scenario.toml"), copy.join("scenario.toml")).unwrap();
    let torn_row = b"7,0.007,0.1";
    std::fs::write(
        copy.join("trace.csv"),
        [trace.as_slice(), torn_row].concat(),
    )
    .unwrap();
    let last = log[..log.len() - 1]
        .iter()
        .rposition(|&b| b == b'\n')
        .unwrap()
        + 1;
    let mut torn_log = log.clone();
    torn_log.truncate(last + (log.len() - last) / 2);
    std::fs::write(copy.join("latency.hlog"), &torn_log).unwrap();
    let recovered = teleop().arg("recover").arg(&copy).output().unwrap();
    assert!(recovered.status.success(), "{recovered:?}");
    let line = format!(
        "teleop: an earlier run was interrupted: {} ({} ticks); wrote its summary.json; cut a \
         torn last row ({} bytes) off its trace.csv",
        copy.display(),
        rows.len(),
        torn_row.len()
    );
    assert_eq!(String::from_utf8_lossy(&recovered.stdout).trim_end(), line);
    assert_eq!(assert_interrupted(&copy), rows.len() as u64);
    let s = summary(&copy);
    for (tag, count) in hlog_counts_of(&torn_log[..last]) {
        let c = &s.channels[&Channel::from_name(&tag).unwrap()];
        assert_eq!(c.latency.count, count, "{tag}");
        assert_eq!(c.received, None, "{tag}");
    }
    assert_eq!(
        (s.driver, s.run.as_ref().map(|r| r.mode)),
        (Driver::Run, Some(Mode::Realtime))
    );
    assert_eq!(s.metrics.delay.dissipated_energy, None);
    // Unknown is null in the file, not a zero that would read as a measurement.
    let json = summary_json(&copy);
    let first = s
        .channels
        .keys()
        .next()
        .expect("a channel in the latency log");
    assert!(
        json["channels"][first.name()]["received"].is_null(),
        "{json}"
    );
    assert!(json["metrics"]["dissipated_energy"].is_null(), "{json}");
    assert!(json["reference"].is_null(), "{json}");
    let again = teleop().arg("recover").arg(&copy).output().unwrap();
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("already has a summary.json"));

    // The automatic path: the next run recovers the killed run's folder, unless a run of
    // another test got there first; either way the folder ends up summarised and the run's
    // files gone.
    let next = teleop()
        .args(["run", "--mode", "lockstep", "--no-plots"])
        .args(["--set", "run.duration_s=0.1", "--out"])
        .arg(dir.path().join("next"))
        .stdout(Stdio::null())
        .output()
        .unwrap();
    assert!(next.status.success(), "{next:?}");
    wait_until("the folder's summary", Duration::from_secs(120), || {
        out.join("summary.json").exists()
    });
    let ticks = assert_interrupted(&out);
    assert_eq!(ticks, rows.len() as u64);
    let stderr = String::from_utf8_lossy(&next.stderr);
    let named = format!(
        "teleop: an earlier run was interrupted: {} (",
        out.display()
    );
    if let Some(at) = stderr.find(&named) {
        let line = stderr[at..].lines().next().unwrap();
        assert!(
            line.starts_with(&format!("{named}{ticks} ticks); wrote its summary.json")),
            "{line}"
        );
    }
    wait_until(
        "the killed run's files to go",
        Duration::from_secs(120),
        || run_files(id).is_empty(),
    );
}

/// A `teleop sim` folder whose summary is taken away: the recovered figures are the sim's own.
fn sim_folder(dir: &Path) -> (PathBuf, Summary) {
    let out = dir.join("sim");
    let status = teleop()
        .args(["sim", "--no-plots", "--set", "run.duration_s=0.2", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let s = summary(&out);
    std::fs::remove_file(out.join("summary.json")).unwrap();
    (out, s)
}

#[test]
fn recovery_streams_the_trace_to_the_same_figures_and_cuts_a_torn_row() {
    let dir = tempfile::tempdir().unwrap();
    let (out, sim) = sim_folder(dir.path());
    let trace = out.join("trace.csv");
    let whole = std::fs::read(&trace).unwrap();
    std::fs::write(&trace, [whole.as_slice(), b"200,0.2,0.0"].concat()).unwrap();
    let recovered = teleop().arg("recover").arg(&out).output().unwrap();
    assert!(recovered.status.success(), "{recovered:?}");
    assert_eq!(
        std::fs::read(&trace).unwrap(),
        whole,
        "the torn row is cut off"
    );
    assert_eq!(assert_interrupted(&out), sim.ticks);
    let s = summary(&out);
    assert_eq!(s.driver, Driver::Sim);
    // Streamed in tick order, as the sim summed them: bit for bit.
    assert_eq!(s.metrics.tracking, sim.metrics.tracking);
    let (d, sim_d) = (&s.metrics.delay, &sim.metrics.delay);
    assert_eq!(
        d.position_error_rms_aligned,
        sim_d.position_error_rms_aligned
    );
    assert_eq!(d.force_error_rms_aligned, sim_d.force_error_rms_aligned);
    assert_eq!(d.peak_contact_force, sim_d.peak_contact_force);
    // The passivity energies are not in the trace.
    assert_eq!(d.min_observed_energy, None);
}

#[test]
fn a_trace_killed_before_its_header_reads_as_no_rows() {
    let dir = tempfile::tempdir().unwrap();
    let (out, _) = sim_folder(dir.path());
    std::fs::write(out.join("trace.csv"), &HEADER.as_bytes()[..10]).unwrap();
    let recovered = teleop().arg("recover").arg(&out).output().unwrap();
    assert!(recovered.status.success(), "{recovered:?}");
    assert_eq!(
        std::fs::read_to_string(out.join("trace.csv")).unwrap(),
        format!("{HEADER}\n")
    );
    assert_eq!(assert_interrupted(&out), 0);
}

#[test]
fn recover_refuses_what_is_not_an_interrupted_run_folder() {
    let dir = tempfile::tempdir().unwrap();
    let refused = |folder: &Path, why: &str| {
        let output = teleop().arg("recover").arg(folder).output().unwrap();
        assert_eq!(output.status.code(), Some(2), "{output:?}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(stderr.contains(why), "{stderr}");
    };
    refused(dir.path(), "not a run folder (no scenario.toml)");
    let (out, _) = sim_folder(dir.path());
    let trace = std::fs::read(out.join("trace.csv")).unwrap();
    std::fs::write(out.join("trace.csv"), "not,a,trace\n1,2,3\n").unwrap();
    refused(&out, "trace.csv is not a teleop trace");
    // Left as it was.
    assert_eq!(
        std::fs::read_to_string(out.join("trace.csv")).unwrap(),
        "not,a,trace\n1,2,3\n"
    );
    std::fs::write(out.join("trace.csv"), trace).unwrap();
    std::fs::write(out.join("summary.json"), "{}").unwrap();
    refused(&out, "already has a summary.json");
}
