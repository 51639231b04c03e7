//! Terminal tables: the metric table every run prints.

use comfy_table::{Table, presets};

use crate::metrics::Metrics;
use crate::record::{Detected, FaultEntry};

/// The metric table: one row a metric, one column an axis.
pub fn metrics_table(m: &Metrics) -> Table {
    let mut t = Table::new();
    t.load_style(presets::UTF8_FULL);
    t.set_header(vec!["metric", "x1", "x2"]);
    let mut row = |name: &str, v: [f64; 2], scale: f64, unit: &str| {
        t.add_row(vec![
            format!("{name} ({unit})"),
            format!("{:.4}", v[0] * scale),
            format!("{:.4}", v[1] * scale),
        ]);
    };
    row("position error RMS", m.position_error_rms, 1e3, "mm");
    row("position error max", m.position_error_max, 1e3, "mm");
    row("force error RMS", m.force_error_rms, 1.0, "N");
    row("force error max", m.force_error_max, 1.0, "N");
    row("operator force f_h RMS", m.f_h_rms, 1.0, "N");
    t
}

/// The latency table: one row a channel, percentiles in µs.
pub fn latency_table(rows: &[(&str, crate::supervisor::latency::Percentiles)]) -> Table {
    let mut t = Table::new();
    t.load_style(presets::UTF8_FULL);
    t.set_header(vec![
        "channel",
        "count",
        "p50 µs",
        "p99 µs",
        "p99.9 µs",
        "max µs",
    ]);
    let us = |ns: u64| format!("{:.1}", ns as f64 / 1e3);
    for (name, p) in rows {
        t.add_row(vec![
            name.to_string(),
            p.count.to_string(),
            us(p.p50_ns),
            us(p.p99_ns),
            us(p.p999_ns),
            us(p.max_ns),
        ]);
    }
    t
}

/// What was injected and detected during a run, in order: one row a fault.
pub fn faults_table(faults: &[&FaultEntry]) -> Table {
    let mut t = Table::new();
    t.load_style(presets::UTF8_FULL);
    t.set_header(vec!["", "what", "process", "tick", "detail"]);
    let tick = |k: Option<u64>| k.map(|k| k.to_string()).unwrap_or_default();
    for f in faults {
        let row: [String; 5] = match f {
            FaultEntry::Scenario(s) => [
                "scenario".into(),
                kebab(&s.fault.kind),
                s.fault
                    .process
                    .map(|p| p.name().to_string())
                    .unwrap_or_default(),
                s.start_tick.to_string(),
                String::new(),
            ],
            FaultEntry::Injected(i) => [
                "injected".into(),
                kebab(&i.kind),
                i.process.name().into(),
                tick(i.tick),
                String::new(),
            ],
            FaultEntry::Detected(d) => {
                let (what, process, k, detail) = match d {
                    Detected::ProcessEnded(e) => {
                        let mut detail = vec![e.how.clone()];
                        if let Some(ms) = e.detection_latency_ms {
                            detail.push(format!("detected after {ms:.1} ms"));
                        }
                        detail.push(e.reaction.clone());
                        ("process ended", e.process, Some(e.tick), detail.join("; "))
                    }
                    Detected::Silent { process, tick, .. } => {
                        ("process silent", *process, Some(*tick), String::new())
                    }
                    Detected::HeardAgain { process, tick } => {
                        ("process heard again", *process, *tick, String::new())
                    }
                    Detected::FirstSafe { process, tick } => (
                        "first safe-state tick",
                        *process,
                        Some(*tick),
                        String::new(),
                    ),
                };
                [
                    "detected".into(),
                    what.into(),
                    process.name().into(),
                    tick(k),
                    detail,
                ]
            }
        };
        t.add_row(row.to_vec());
    }
    t
}

/// A unit enum's `summary.json` word (`kill`, `continue`).
fn kebab(v: &impl serde::Serialize) -> String {
    match serde_json::to_value(v) {
        Ok(serde_json::Value::String(s)) => s,
        _ => String::new(),
    }
}
