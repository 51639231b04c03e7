//! Helpers the process tests share: start `teleop` (a long realtime run in the background too),
//! read a run's summary (typed, and checked to read back as it was written), wait for its
//! latency log, check that a run left no process and no iceoryx2 file behind.
// Each test binary uses its own subset of these.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use base64::Engine;
use base64::engine::general_purpose::STANDARD;
use hdrhistogram::serialization::Deserializer;
use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
use teleop_record::summary::{Detected, Intrusion, ProcessEnded, Summary};
use teleop_scenario::Process;
use teleop_transport::service::run_files;

pub mod chain_states;
pub mod layouts;
pub mod mcap;
pub mod netns;
pub mod reference;

/// The Python the tests check teleop's files and services with: `TELEOP_PYTHON`, else `python3`.
/// It must import `modules` (e.g. `"mcap, jsonschema"`): the tests that call this are ignored
/// where build.rs found no such Python (never under CI, where a missing module fails here).
pub fn python_with(modules: &str) -> std::path::PathBuf {
    let python = std::env::var_os("TELEOP_PYTHON")
        .map_or_else(|| "python3".into(), std::path::PathBuf::from);
    let check = Command::new(&python)
        .args(["-c", &format!("import {modules}")])
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}", python.display()));
    assert!(
        check.status.success(),
        "{} cannot import {modules} (.ci/python-requirements.txt): {}",
        python.display(),
        String::from_utf8_lossy(&check.stderr)
    );
    python
}

/// The channels every run has, between its roles: a driver's are there only where a robot's
/// plant is external (docs/drivers.md), which no scenario these tests run has.
pub fn between_roles() -> impl Iterator<Item = teleop_scenario::Channel> {
    teleop_scenario::Channel::ALL
        .into_iter()
        .filter(|c| c.driven_robot().is_none())
}

/// The `teleop` binary under test.
pub fn teleop() -> Command {
    Command::new(env!("CARGO_BIN_EXE_teleop"))
}

/// A supervisor under test: killed (and reaped) however the test ends, so that a failing test
/// leaves no run going. Its roles follow it (PDEATHSIG).
pub struct Supervisor(pub Child);

impl Drop for Supervisor {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `teleop run` in the background: realtime for `duration_s`, into `out`, without plots,
/// with a watchdog of `watchdog_ticks` so that a stall of the shared machine does not end it
/// first. Its output goes to `out` + `.log` beside the folder, so that a run that ended early
/// can say why ([`wait_for_intervals`] shows it).
pub fn long_run(out: &Path, watchdog_ticks: u32, duration_s: u32) -> Supervisor {
    let log = std::fs::File::create(run_log(out)).unwrap();
    Supervisor(
        teleop()
            .args(["run", "--no-plots", "--mode", "realtime"])
            .arg("--set")
            .arg(format!("safety.watchdog_ticks={watchdog_ticks}"))
            .arg("--set")
            .arg(format!("run.duration_s={duration_s}"))
            .arg("--out")
            .arg(out)
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .spawn()
            .unwrap(),
    )
}

/// Where [`long_run`] keeps the output of the run into `out`.
fn run_log(out: &Path) -> std::path::PathBuf {
    out.with_extension("log")
}

/// The run whose iceoryx2 root records `folder` as its run folder.
pub fn run_writing(folder: &Path) -> Option<u64> {
    teleop_transport::stale::runs_on_disk()
        .into_iter()
        .find(|&id| teleop_transport::stale::run_folder(id).as_deref() == Some(folder))
}

/// Waits (up to 120 s, a hang guard) until the interval log of the [`long_run`] into `out` holds
/// `n` intervals (lines `Tag=…`, one a channel a second). A run that ends first fails the wait at
/// once, with its exit status and its output.
pub fn wait_for_intervals(run: &mut Supervisor, out: &Path, n: usize) {
    let hlog = out.join("latency.hlog");
    wait_until(
        &format!("{n} latency intervals"),
        Duration::from_secs(120),
        || {
            if let Some(status) = run.0.try_wait().unwrap() {
                let said = std::fs::read_to_string(run_log(out)).unwrap_or_default();
                panic!("the run ended ({status}) before {n} latency intervals:\n{said}");
            }
            std::fs::read(&hlog).is_ok_and(|log| {
                let intervals = log
                    .split(|&b| b == b'\n')
                    .filter(|l| l.starts_with(b"Tag="));
                intervals.count() >= n
            })
        },
    );
}

/// A run folder's `summary.json`, typed. Every summary a test reads is checked on the way: it
/// reads into `Summary` and writes back to the same JSON, value for value.
pub fn summary(dir: &Path) -> Summary {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let typed: Summary = serde_json::from_str(&text)
        .unwrap_or_else(|e| panic!("{}/summary.json: {e}\n{text}", dir.display()));
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(
        serde_json::to_value(&typed).unwrap(),
        value,
        "{}/summary.json does not read back as it was written",
        dir.display()
    );
    typed
}

/// A run folder's `summary.json` as JSON, for what a test checks of the text itself (a key's
/// name, a null).
pub fn summary_json(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap()
}

/// The run id a summary names.
pub fn run_id(summary: &Summary) -> String {
    summary.run_id().expect("a run id").to_string()
}

/// The summary's `process ended` entries, in order.
pub fn ended(summary: &Summary) -> Vec<&ProcessEnded> {
    summary
        .detected()
        .filter_map(|d| match d {
            Detected::ProcessEnded(e) => Some(e),
            _ => None,
        })
        .collect()
}

/// The summary's `intrusion` entries, in order.
pub fn intrusions(summary: &Summary) -> Vec<&Intrusion> {
    summary
        .detected()
        .filter_map(|d| match d {
            Detected::Intrusion(i) => Some(i),
            _ => None,
        })
        .collect()
}

/// The tick `robot` first reported its safe state at, if it did.
pub fn first_safe_tick(summary: &Summary, robot: Process) -> Option<u64> {
    summary.detected().find_map(|d| match d {
        Detected::FirstSafe { process, tick } if *process == robot => Some(*tick),
        _ => None,
    })
}

/// Pids of live processes whose command line names run `run_id`, or whose environment does
/// (a driver learns its run from `TELEOP_RUN_ID`).
pub fn processes_of(run_id: &str) -> Vec<u32> {
    let driver = format!("TELEOP_RUN_ID={run_id}");
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            let names = |file: &str, what: &str| {
                std::fs::read(format!("/proc/{pid}/{file}"))
                    .is_ok_and(|c| String::from_utf8_lossy(&c).contains(what))
            };
            names("cmdline", run_id) || names("environ", &driver)
        })
        .collect()
}

/// The processes whose parent is `pid`, with their command lines (arguments joined by spaces).
pub fn children_of(pid: u32) -> Vec<(u32, String)> {
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter_map(|p| {
            let stat = std::fs::read_to_string(format!("/proc/{p}/stat")).ok()?;
            // The parent pid is the second field after the parenthesised command name.
            let ppid: u32 = stat
                .rsplit(')')
                .next()?
                .split_whitespace()
                .nth(1)?
                .parse()
                .ok()?;
            let cmdline = std::fs::read(format!("/proc/{p}/cmdline")).ok()?;
            (ppid == pid).then(|| (p, String::from_utf8_lossy(&cmdline).replace('\0', " ")))
        })
        .collect()
}

/// Waits for `what` to hold, panicking after `limit` (a hang guard, not a timing check).
pub fn wait_until(what: &str, limit: Duration, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + limit;
    while !done() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// No process and no iceoryx2 file of the summary's run is left.
pub fn assert_cleaned_up(summary: &Summary) {
    assert_run_cleaned_up(&run_id(summary));
}

/// No process and no iceoryx2 file of run `id` (16 hex digits) is left.
pub fn assert_run_cleaned_up(id: &str) {
    assert_eq!(
        processes_of(id),
        Vec::<u32>::new(),
        "processes of run {id} left"
    );
    let files = run_files(u64::from_str_radix(id, 16).unwrap());
    assert!(
        files.is_empty(),
        "iceoryx2 files of run {id} left: {files:?}"
    );
}

/// Per tag, the samples in the interval log.
pub fn hlog_counts(dir: &Path) -> BTreeMap<String, u64> {
    let log = std::fs::read(dir.join("latency.hlog")).unwrap();
    let mut deserializer = Deserializer::new();
    let mut counts = BTreeMap::new();
    for entry in IntervalLogIterator::new(&log) {
        if let LogEntry::Interval(h) = entry.unwrap() {
            let tag = h
                .tag()
                .expect("every interval is tagged")
                .as_str()
                .to_string();
            let bytes = STANDARD
                .decode(h.encoded_histogram())
                .expect("the interval log encodes histograms in standard base64");
            let hist: hdrhistogram::Histogram<u64> =
                deserializer.deserialize(&mut bytes.as_slice()).unwrap();
            *counts.entry(tag).or_default() += hist.len();
        }
    }
    counts
}
