//! The run folder of RUNTIME.md §6: `scenario.toml`, `trace.csv`, `summary.json`, `plots/`.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use serde::Serialize;
use teleop_scenario::Scenario;

use crate::metrics::Metrics;
use crate::plots;
use crate::sim::Outcome;
use crate::trace::{self, TraceRow};

/// `summary.json`.
#[derive(Debug, Serialize)]
pub struct Summary {
    /// The scenario's name.
    pub scenario: String,
    /// `sim` (in-process reference) or `run` (four processes).
    pub driver: &'static str,
    /// Rows in the trace.
    pub ticks: u64,
    /// `completed`, `safe-stop`, `failed` or `interrupted`.
    pub outcome: &'static str,
    /// Why the run ended other than `completed`.
    pub reason: Option<String>,
    /// Tracking figures.
    pub metrics: Metrics,
    /// Per channel latency figures (filled by the process runtime).
    pub channels: serde_json::Map<String, serde_json::Value>,
    /// Per process figures (filled by the process runtime).
    pub processes: serde_json::Map<String, serde_json::Value>,
    /// Injected and detected faults.
    pub faults: Vec<serde_json::Value>,
    /// Driver-specific fields (`run_id`, `mode`, `reference`).
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

impl Summary {
    /// The summary of a finished trace.
    pub fn new(
        scenario: &Scenario,
        name: &str,
        driver: &'static str,
        rows: &[TraceRow],
        outcome: &Outcome,
    ) -> Self {
        let period_s = scenario.run.period_s();
        let faults = scenario
            .faults
            .iter()
            .map(|f| {
                let (start, end) = f.tick_window(period_s);
                let mut v = serde_json::to_value(f).unwrap_or_default();
                v["source"] = "scenario".into();
                v["start_tick"] = start.into();
                if end != u64::MAX {
                    v["end_tick"] = end.into();
                }
                v
            })
            .collect();
        Summary {
            scenario: name.to_string(),
            driver,
            ticks: rows.len() as u64,
            outcome: outcome.word(),
            reason: outcome.reason(),
            metrics: Metrics::of(rows),
            channels: Default::default(),
            processes: Default::default(),
            faults,
            extra: Default::default(),
        }
    }
}

/// `runs/<UTC timestamp>-<name>` under the current directory.
pub fn default_run_dir(name: &str) -> PathBuf {
    PathBuf::from("runs").join(format!("{}-{name}", utc_stamp(SystemTime::now())))
}

/// `YYYYMMDDTHHMMSSZ` (civil date from days since the epoch, Howard Hinnant's algorithm).
fn utc_stamp(now: SystemTime) -> String {
    let secs = now.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}{month:02}{day:02}T{:02}{:02}{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// Creates the run folder and writes the resolved scenario into it.
pub fn create_run_dir(dir: &Path, scenario: &Scenario) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    write_file(&dir.join("scenario.toml"), scenario.to_toml().as_bytes())
}

/// Writes `trace.csv`.
pub fn write_trace(dir: &Path, rows: &[TraceRow]) -> Result<()> {
    let path = dir.join("trace.csv");
    let mut w = BufWriter::new(
        File::create(&path).with_context(|| format!("creating {}", path.display()))?,
    );
    trace::write_csv(rows, &mut w)
        .and_then(|_| w.flush())
        .with_context(|| format!("writing {}", path.display()))
}

/// Writes `summary.json`.
pub fn write_summary(dir: &Path, summary: &Summary) -> Result<()> {
    let text = serde_json::to_string_pretty(summary)?;
    write_file(&dir.join("summary.json"), text.as_bytes())
}

/// Draws the tracking figures into `plots/`.
pub fn write_plots(dir: &Path, scenario: &Scenario, rows: &[TraceRow]) -> Result<()> {
    let truth = |a: &teleop_scenario::ArmConfig| a.model().theta().into();
    plots::tracking_figures(
        &dir.join("plots"),
        rows,
        truth(&scenario.master),
        truth(&scenario.slave),
    )
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn utc_stamp_matches_known_dates() {
        assert_eq!(utc_stamp(UNIX_EPOCH), "19700101T000000Z");
        let t = UNIX_EPOCH + Duration::from_secs(1_796_900_000); // 2026-12-10T10:53:20Z
        assert_eq!(utc_stamp(t), "20261210T105320Z");
        let leap = UNIX_EPOCH + Duration::from_secs(951_782_400); // 2000-02-29
        assert_eq!(utc_stamp(leap), "20000229T000000Z");
    }
}
