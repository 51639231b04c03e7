//! Terminal tables: the metric table every run prints.

use comfy_table::{Table, presets};

use crate::metrics::Metrics;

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
pub fn faults_table(faults: &[&serde_json::Value]) -> Table {
    let mut t = Table::new();
    t.load_style(presets::UTF8_FULL);
    t.set_header(vec!["", "what", "process", "tick", "detail"]);
    let text = |v: &serde_json::Value| match v {
        serde_json::Value::Null => String::new(),
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    for f in faults {
        let what = if f["what"].is_null() {
            &f["kind"]
        } else {
            &f["what"]
        };
        let mut detail: Vec<String> = Vec::new();
        if !f["how"].is_null() {
            detail.push(text(&f["how"]));
        }
        if let Some(ms) = f["detection_latency_ms"].as_f64() {
            detail.push(format!("detected after {ms:.1} ms"));
        }
        if !f["reaction"].is_null() {
            detail.push(text(&f["reaction"]));
        }
        t.add_row(vec![
            text(&f["source"]),
            text(what),
            text(&f["process"]),
            text(&f["tick"]),
            detail.join("; "),
        ]);
    }
    t
}
