//! An outside client: examples/python/tap.py, on iceoryx2's Python bindings, attaches to a live
//! realtime run through its run.json, and prints the slave's positions, which must be the
//! trace's; the run completes untouched (nothing rejected or foreign). Python comes from
//! `TELEOP_PYTHON` or `python3`; where neither has `iceoryx2` the tests are ignored (build.rs),
//! and under CI they fail.

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::Duration;

use common::layouts::rust_layouts;
use common::{assert_cleaned_up, summary, teleop, wait_until};
use teleop_record::outcome::OutcomeKind;

const TAP: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/python/tap.py");

/// The Python to run tap.py with: one with iceoryx2's bindings (`common::python_with`).
fn python() -> PathBuf {
    common::python_with("iceoryx2")
}

/// A child that is stopped when the test ends, passed or failed: SIGINT (a supervisor then
/// stops its roles and removes the run's files), SIGKILL if it does not end. Its output goes to
/// files, so that no pipe fills while it runs.
struct Stopped {
    child: Child,
    out: PathBuf,
    err: PathBuf,
}

impl Stopped {
    fn start(command: &mut Command, dir: &Path, name: &str) -> Stopped {
        let (out, err) = (
            dir.join(format!("{name}.out")),
            dir.join(format!("{name}.err")),
        );
        let child = command
            .stdout(std::fs::File::create(&out).unwrap())
            .stderr(std::fs::File::create(&err).unwrap())
            .spawn()
            .unwrap();
        Stopped { child, out, err }
    }

    /// Waits for it to end (a hang guard, not a timing check): whether it succeeded, its
    /// stdout and stderr.
    fn finish(&mut self, what: &str) -> (bool, String, String) {
        let mut status = None;
        wait_until(what, Duration::from_secs(120), || {
            status = self.child.try_wait().unwrap();
            status.is_some()
        });
        let read = |p: &Path| std::fs::read_to_string(p).unwrap();
        (status.unwrap().success(), read(&self.out), read(&self.err))
    }
}

impl Drop for Stopped {
    fn drop(&mut self) {
        if self.child.try_wait().ok().flatten().is_some() {
            return;
        }
        let _ = teleop_transport::sys::send_signal(self.child.id() as i32, libc::SIGINT);
        for _ in 0..500 {
            if self.child.try_wait().ok().flatten().is_some() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// trace.csv's `x_s_1, x_s_2` by tick.
fn slave_positions(dir: &Path) -> BTreeMap<u64, (f64, f64)> {
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    let mut lines = trace.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (tick, x1, x2) = (col("tick"), col("x_s_1"), col("x_s_2"));
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            let f = |i: usize| cells[i].parse::<f64>().unwrap();
            (cells[tick].parse().unwrap(), (f(x1), f(x2)))
        })
        .collect()
}

#[test]
#[cfg_attr(
    teleop_no_python_iceoryx2,
    ignore = "no Python with iceoryx2 (set TELEOP_PYTHON)"
)]
fn tap_reads_a_live_runs_slave_positions_as_the_trace_records_them() {
    let python = python();
    let dir = tempfile::tempdir().unwrap();
    let out: PathBuf = dir.path().join("live");
    // A long watchdog: a stall of this shared VM must not end the run while the tap reads.
    let mut run = Stopped::start(
        teleop()
            .args(["run", "--mode", "realtime", "--no-plots", "--out"])
            .arg(&out)
            .args([
                "--set",
                "run.duration_s=3",
                "--set",
                "safety.watchdog_ticks=500",
            ]),
        dir.path(),
        "run",
    );
    wait_until("run.json", Duration::from_secs(30), || {
        out.join("run.json").exists()
    });
    let mut tap = Stopped::start(
        Command::new(&python)
            .arg(TAP)
            .arg(&out)
            .args(["--samples", "1000"]),
        dir.path(),
        "tap",
    );
    let (tapped, printed, tap_err) = tap.finish("tap.py");
    assert!(tapped, "tap.py failed: {tap_err}");
    let (completed, _, run_err) = run.finish("the run");
    assert!(completed, "the run failed: {run_err}");

    let trace = slave_positions(&out);
    let lines: Vec<&str> = printed.lines().collect();
    assert_eq!(lines.len(), 1000, "{printed}");
    let mut last = None;
    for line in lines {
        let v: Vec<&str> = line.split(' ').collect();
        // The task's six coordinates, of which the planar arm fills two.
        assert_eq!(v.len(), 7, "`{line}`: tick x1 .. x6");
        assert!(v[3..].iter().all(|e| *e == "0.0"), "`{line}`");
        let tick: u64 = v[0].parse().unwrap();
        let x = (v[1].parse::<f64>().unwrap(), v[2].parse::<f64>().unwrap());
        assert_eq!(trace.get(&tick), Some(&x), "tick {tick}");
        // One sample a tick, in order: a slow reader may lose the oldest, never reorder.
        assert!(last < Some(tick), "tick {tick} after {last:?}");
        last = Some(tick);
    }

    let s = summary(&out);
    assert_eq!(s.outcome, OutcomeKind::Completed);
    for (name, channel) in &s.channels {
        assert_eq!(channel.foreign, Some(0), "{name:?}: {channel:?}");
        assert_eq!(channel.rejected, Some(0), "{name:?}: {channel:?}");
        assert_eq!(channel.lost, Some(0), "{name:?}: {channel:?}");
    }
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(info["state"], "completed");
    assert_eq!(info["run_id"].as_str(), s.run_id());
    assert_cleaned_up(&s);
}

#[test]
#[cfg_attr(
    teleop_no_python_iceoryx2,
    ignore = "no Python with iceoryx2 (set TELEOP_PYTHON)"
)]
fn taps_ctypes_structures_are_the_rust_layouts() {
    let python = python();
    let output = Command::new(&python)
        .args([TAP, "--layouts"])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let python: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    let mut checked = 0;
    for layout in rust_layouts() {
        // tap.py knows the header and the channels' payloads, not the supervisor's own.
        let Some(py) = python.get(layout.type_name) else {
            continue;
        };
        assert_eq!(py["size"], layout.size, "{}", layout.type_name);
        let fields: Vec<(String, usize, usize)> =
            serde_json::from_value(py["fields"].clone()).unwrap();
        let rust: Vec<(String, usize, usize)> = layout
            .fields
            .iter()
            .map(|(name, offset, size, _)| (name.to_string(), *offset, *size))
            .collect();
        assert_eq!(fields, rust, "{}", layout.type_name);
        checked += 1;
    }
    assert_eq!(checked, 6, "the header and the five channel payloads");
}
