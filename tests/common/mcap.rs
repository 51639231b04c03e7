//! run.mcap read by Python's `mcap` reader (tests/python/read_mcap.py): the interpreter to use,
//! its report of a file, and what every complete file must hold.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

use super::summary;

/// The Python to read with (`common::python_with`); a test that only checks run.mcap in passing
/// asks `has_python()` first.
pub fn python() -> PathBuf {
    super::python_with("mcap, jsonschema")
}

/// Whether build.rs found a Python that reads MCAP (always so under CI, where a missing one then
/// fails in `python()`).
pub const fn has_python() -> bool {
    cfg!(not(teleop_no_python_mcap))
}

/// tests/python/read_mcap.py's report of `file` (`--stream`: read from the start, no summary).
pub fn read(python: &Path, file: &Path, stream: bool) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_mcap.py");
    let mut command = Command::new(python);
    command.arg(script);
    if stream {
        command.arg("--stream");
    }
    let out = command.arg(file).output().unwrap();
    assert!(
        out.status.success(),
        "read_mcap.py {}: {}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Every topic a run.mcap has: one per channel of the topology between roles (no scenario
/// these tests run has a driver's), then the recorder's own two.
pub fn topics() -> Vec<String> {
    let mut topics: Vec<String> = super::between_roles()
        .map(|c| format!("/{}", c.name()))
        .collect();
    topics.extend(["/tracking".to_string(), "/latency".to_string()]);
    topics
}

/// What both drivers' files share: every topic with a message per tick (`/latency` aside),
/// each message valid against its schema, the resolved scenario as metadata.
pub fn assert_complete(report: &Value, dir: &Path, driver: &str) -> u64 {
    let summary = summary(dir);
    let ticks = summary.ticks;
    assert!(ticks > 0);
    let found = report["topics"].as_object().unwrap();
    let mut names: Vec<&String> = found.keys().collect();
    names.sort();
    let mut expected = topics();
    expected.sort();
    assert_eq!(names, expected.iter().collect::<Vec<_>>());
    for topic in topics().iter().filter(|t| *t != "/latency") {
        assert_eq!(found[topic]["count"].as_u64(), Some(ticks), "{topic}");
        assert_eq!(report["messages"][topic].as_u64(), Some(ticks), "{topic}");
    }
    let total: u64 = found.values().map(|t| t["count"].as_u64().unwrap()).sum();
    assert_eq!(report["validated"].as_u64(), Some(total));
    assert!(report["stopped_by"].is_null(), "{}", report["stopped_by"]);
    assert_eq!(report["compression"], serde_json::json!(["lz4"]));
    let scenario = std::fs::read_to_string(dir.join("scenario.toml")).unwrap();
    assert_eq!(
        report["metadata"]["scenario"]["toml"].as_str(),
        Some(&*scenario)
    );
    assert_eq!(
        report["metadata"]["scenario"]["driver"].as_str(),
        Some(driver)
    );
    assert!(report["metadata"]["clock"]["log_time"].is_string());
    // The run's id, once (no message repeats it); `teleop sim` has none, and writes 0.
    let run_id = summary.run_id().unwrap_or("0000000000000000").to_string();
    assert_eq!(report["metadata"]["run"]["run_id"].as_str(), Some(&*run_id));
    ticks
}
