//! Helpers the process tests share: start `teleop`, read a run's summary, check that a run left
//! no process and no iceoryx2 file behind.
// Each test binary uses its own subset of these.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use base64::Engine;
use base64::engine::general_purpose::STANDARD;
use hdrhistogram::serialization::Deserializer;
use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
use teleop_transport::service::run_files;

pub mod layouts;
pub mod netns;
pub mod reference;

/// The `teleop` binary under test.
pub fn teleop() -> Command {
    Command::new(env!("CARGO_BIN_EXE_teleop"))
}

/// A run folder's `summary.json`.
pub fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap()
}

/// The run id a summary names.
pub fn run_id(summary: &serde_json::Value) -> String {
    summary["run_id"].as_str().unwrap().to_string()
}

/// Pids of live processes whose command line names run `run_id`.
pub fn processes_of(run_id: &str) -> Vec<u32> {
    std::fs::read_dir("/proc")
        .unwrap()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|c| String::from_utf8_lossy(&c).contains(run_id))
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
pub fn assert_cleaned_up(summary: &serde_json::Value) {
    let id = run_id(summary);
    assert_eq!(
        processes_of(&id),
        Vec::<u32>::new(),
        "processes of run {id} left"
    );
    let files = run_files(u64::from_str_radix(&id, 16).unwrap());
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
