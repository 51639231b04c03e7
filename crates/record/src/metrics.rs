//! The tracking metrics of a run (docs/runtime.md §6): per-axis RMS and maximum of the position
//! error `x_m - x_s` and the force error `f_h - f_e`; `delay` adds the figures of a delayed run.

pub mod delay;

use serde::{Deserialize, Serialize};
use teleop_model::signals::PassivityReport;
use teleop_scenario::Scenario;

use crate::trace::TraceRow;
pub use delay::{DelayAccumulator, DelayMetrics};

/// `summary.json`'s `metrics`: the tracking figures of docs/runtime.md §6 and, beside them (new
/// keys, the old ones unchanged), the delay figures of docs/passivity.md §1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct RunMetrics {
    /// Unaligned tracking errors.
    #[serde(flatten)]
    pub tracking: Metrics,
    /// Delay-aligned errors, peak force, passivity energies and drift.
    #[serde(flatten)]
    pub delay: DelayMetrics,
}

/// Everything `metrics` holds, gathered a row at a time: what the recorder, `teleop sim` and a
/// recovered folder each feed their rows to.
#[derive(Debug, Clone)]
pub struct RunAccumulator {
    tracking: TrackingAccumulator,
    delay: DelayAccumulator,
}

impl RunAccumulator {
    /// For a run of `scenario`.
    pub fn for_scenario(scenario: &Scenario) -> Self {
        RunAccumulator {
            tracking: TrackingAccumulator::default(),
            delay: DelayAccumulator::for_scenario(scenario),
        }
    }

    /// Takes in the next row, with the master's and the slave's passivity reports.
    pub fn push(&mut self, row: &TraceRow, master: &PassivityReport, slave: &PassivityReport) {
        self.tracking.push(row);
        self.delay.push(row, master, slave);
    }

    /// Rows taken in.
    pub fn rows(&self) -> u64 {
        self.tracking.rows()
    }

    /// The figures of the rows taken in.
    pub fn finish(&self) -> RunMetrics {
        RunMetrics {
            tracking: self.tracking.finish(),
            delay: self.delay.finish(),
        }
    }
}

/// Per-axis figures, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Metrics {
    /// RMS of `x_m - x_s`, m.
    pub position_error_rms: [f64; 2],
    /// Max of `|x_m - x_s|`, m.
    pub position_error_max: [f64; 2],
    /// RMS of `f_h - f_e`, N.
    pub force_error_rms: [f64; 2],
    /// Max of `|f_h - f_e|`, N.
    pub force_error_max: [f64; 2],
    /// RMS of `f_h`, N (how hard the operator pushed).
    pub f_h_rms: [f64; 2],
}

impl Metrics {
    /// The metrics of `rows` (zero for an empty trace).
    pub fn of(rows: &[TraceRow]) -> Metrics {
        let mut acc = TrackingAccumulator::default();
        rows.iter().for_each(|r| acc.push(r));
        acc.finish()
    }
}

/// `Metrics` as running sums, one row at a time: a run of any length is summarised without
/// keeping its trace. The sums are taken in tick order, so the figures are bit for bit those of
/// summing the whole trace at the end.
#[derive(Debug, Clone, Copy, Default)]
pub struct TrackingAccumulator {
    rows: u64,
    position_sq: [f64; 2],
    position_max: [f64; 2],
    force_sq: [f64; 2],
    force_max: [f64; 2],
    f_h_sq: [f64; 2],
}

impl TrackingAccumulator {
    /// Takes in the next row.
    pub fn push(&mut self, r: &TraceRow) {
        self.rows += 1;
        for i in 0..2 {
            let (pos, force) = (r.x_m[i] - r.x_s[i], r.f_h[i] - r.f_e[i]);
            self.position_sq[i] += pos * pos;
            self.position_max[i] = self.position_max[i].max(pos.abs());
            self.force_sq[i] += force * force;
            self.force_max[i] = self.force_max[i].max(force.abs());
            self.f_h_sq[i] += r.f_h[i] * r.f_h[i];
        }
    }

    /// Rows taken in.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// The metrics of the rows taken in (zero for none).
    pub fn finish(&self) -> Metrics {
        if self.rows == 0 {
            return Metrics::default();
        }
        let n = self.rows as f64;
        let rms = |sq: [f64; 2]| sq.map(|s| (s / n).sqrt());
        Metrics {
            position_error_rms: rms(self.position_sq),
            position_error_max: self.position_max,
            force_error_rms: rms(self.force_sq),
            force_error_max: self.force_max,
            f_h_rms: rms(self.f_h_sq),
        }
    }
}
