//! Terminal tables: the metric table every run prints.

use comfy_table::{Table, presets};

use crate::metrics::{Axes, RunMetrics};
use crate::summary::{Detected, FaultEntry};

/// The metric table: one row a metric, one column an axis of the task (x1, x2 for the planar
/// arm); a figure of the whole run (a norm, a total, a minimum) stands under x1 with the other
/// axes left empty, one of a robot is named in its row.
pub fn metrics_table(metrics: &RunMetrics) -> Table {
    let (m, d) = (&metrics.tracking, &metrics.delay);
    let n = m.position_error_rms.as_slice().len();
    let mut t = Table::new();
    t.load_style(presets::UTF8_FULL);
    let mut header = vec!["metric".to_string()];
    header.extend((1..=n).map(|i| format!("x{i}")));
    t.set_header(header);
    let mut row = |name: String, v: Vec<Option<f64>>, scale: f64, unit: &str| {
        let cell = |v: &Option<f64>| v.map(|v| format!("{:.4}", v * scale)).unwrap_or_default();
        let mut cells = vec![format!("{name} ({unit})")];
        cells.extend(v.iter().map(cell));
        t.add_row(cells);
    };
    let axes = |v: Axes| v.as_slice().iter().copied().map(Some).collect::<Vec<_>>();
    let whole = |v: Option<f64>| {
        let mut cells = vec![None; n];
        cells[0] = v;
        cells
    };
    // Unknown (a cut run's passivity figures): an empty row.
    let known = whole;
    let whole = |v: f64| whole(Some(v));
    row(
        "position error RMS".into(),
        axes(m.position_error_rms),
        1e3,
        "mm",
    );
    row(
        "position error max".into(),
        axes(m.position_error_max),
        1e3,
        "mm",
    );
    row("force error RMS".into(), axes(m.force_error_rms), 1.0, "N");
    row("force error max".into(), axes(m.force_error_max), 1.0, "N");
    row("operator force f_h RMS".into(), axes(m.f_h_rms), 1.0, "N");
    row(
        format!(
            "position error RMS, x_m(k−{}) − x_s(k)",
            d.position_delay_ticks
        ),
        axes(d.position_error_rms_aligned),
        1e3,
        "mm",
    );
    row(
        format!("force error RMS, f_h(k) − f_e(k−{})", d.force_delay_ticks),
        axes(d.force_error_rms_aligned),
        1.0,
        "N",
    );
    row(
        "peak contact force max |f_e|".into(),
        whole(d.peak_contact_force),
        1.0,
        "N",
    );
    row(
        "passivity: min observed energy".into(),
        known(d.min_observed_energy),
        1.0,
        "J",
    );
    row(
        "passivity: dissipated energy, both robots".into(),
        known(d.dissipated_energy),
        1.0,
        "J",
    );
    row(
        "drift at end, master".into(),
        known(d.drift_at_end.map(|d| d.master)),
        1e3,
        "mm",
    );
    row(
        "drift at end, slave".into(),
        known(d.drift_at_end.map(|d| d.slave)),
        1e3,
        "mm",
    );
    if let Some(e) = &metrics.estimate {
        row(
            "contact estimate, stiffness K̂".into(),
            known(e.stiffness),
            1.0,
            "N/m",
        );
        row(
            "contact estimate, |K̂ − K| / K".into(),
            known(e.stiffness_error),
            1.0,
            "1",
        );
        row(
            "contact estimate, surface error |d̂ − d|".into(),
            known(e.surface_error),
            1e3,
            "mm",
        );
    }
    let feel = &d.feel;
    row(
        "follow ratio, span of x_s / span of x_m".into(),
        feel.follow_ratio.as_slice().to_vec(),
        1.0,
        "1",
    );
    row(
        "felt-force error, −f_m(k) against f_e(k+s)".into(),
        feel.felt_force_error.as_slice().to_vec(),
        1.0,
        "1",
    );
    let mut cells = vec!["felt-force error's shift s (ticks)".to_string()];
    cells.extend(
        feel.felt_force_shift_ticks
            .as_slice()
            .iter()
            .map(|s| s.map(|s| s.to_string()).unwrap_or_default()),
    );
    t.add_row(cells);
    t
}

/// The latency table: one row a channel, percentiles in µs.
pub fn latency_table(rows: &[(&str, crate::latency::Percentiles)]) -> Table {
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
                // `who`: the process, or what else the entry is about.
                let (what, who, k, detail) = match d {
                    Detected::ProcessEnded(e) => {
                        let mut detail = vec![e.how.clone()];
                        if let Some(ms) = e.detection_latency_ms {
                            detail.push(format!("detected after {ms:.1} ms"));
                        }
                        detail.push(e.reaction.clone());
                        let who = e.process.name().to_string();
                        ("process ended", who, Some(e.tick), detail.join("; "))
                    }
                    Detected::Silent { process, tick, .. } => (
                        "process silent",
                        process.name().into(),
                        Some(*tick),
                        String::new(),
                    ),
                    Detected::HeardAgain { process, tick } => (
                        "process heard again",
                        process.name().into(),
                        *tick,
                        String::new(),
                    ),
                    Detected::FirstSafe { process, tick } => (
                        "first safe-state tick",
                        process.name().into(),
                        Some(*tick),
                        String::new(),
                    ),
                    Detected::RowsGivenUp { ticks } => (
                        "rows given up",
                        "recorder".into(),
                        None,
                        format!("{ticks} ticks missing from the trace"),
                    ),
                    // Not one of the run's processes: the pid its publisher id names.
                    Detected::Intrusion(i) => (
                        "intrusion",
                        format!("pid {}", i.pid),
                        Some(i.tick),
                        format!(
                            "{}: a {} of publisher {}",
                            i.channel,
                            i.seen.name(),
                            i.publisher
                        ),
                    ),
                };
                ["detected".into(), what.into(), who, tick(k), detail]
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
