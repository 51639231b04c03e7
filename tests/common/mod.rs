//! Helpers the process tests share: start `teleop`, read a run's summary, check that a run left
//! no process and no iceoryx2 file behind.
// Each test binary uses its own subset of these.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use hdrhistogram::serialization::Deserializer;
use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
use teleop_transport::service::run_files;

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

/// Standard base64 (the interval log's encoding of each histogram).
pub fn base64_decode(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        _ => 63,
    };
    let bytes: Vec<u8> = text.bytes().filter(|&c| c != b'=').collect();
    let mut out = Vec::with_capacity(bytes.len() * 3 / 4);
    for chunk in bytes.chunks(4) {
        let v: Vec<u32> = chunk.iter().map(|&c| u32::from(value(c))).collect();
        let n = v.iter().fold(0u32, |acc, &x| acc << 6 | x) << (6 * (4 - v.len()));
        out.extend_from_slice(&n.to_be_bytes()[1..v.len()]);
    }
    out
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
            let bytes = base64_decode(h.encoded_histogram());
            let hist: hdrhistogram::Histogram<u64> =
                deserializer.deserialize(&mut bytes.as_slice()).unwrap();
            *counts.entry(tag).or_default() += hist.len();
        }
    }
    counts
}
