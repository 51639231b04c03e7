//! The tracking metrics of a run (docs/runtime.md §6): per-axis RMS and maximum of the position
//! error `x_m - x_s` and the force error `f_h - f_e`; `delay` adds the figures of a delayed run.

pub mod delay;
pub mod estimate;
pub mod feel;
mod ring;

use serde::{Deserialize, Serialize};
use teleop_model::signals::{ContactEstimate, PassivityReport};
use teleop_scenario::Scenario;

use crate::trace::{TASK, TraceRow, TraceShape};
pub use delay::{DelayAccumulator, DelayMetrics};
pub use estimate::{EstimateAccumulator, EstimateMetrics};
pub use feel::{Feel, FeelAccumulator};

/// One figure per task coordinate of the trace (two for the planar arm, three or six for a URDF
/// arm's task), written as a JSON array of that length; `PerAxis<Option<f64>>` where an axis may
/// lack its figure (a ratio over a motion that did not happen, an error over a contact never
/// made), `null` there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(
    try_from = "Vec<T>",
    into = "Vec<T>",
    bound = "T: Copy + Default + Serialize + serde::de::DeserializeOwned"
)]
pub struct PerAxis<T: Copy + Default> {
    values: [T; TASK],
    len: usize,
}

/// The figures every axis has.
pub type Axes = PerAxis<f64>;

impl<T: Copy + Default> PerAxis<T> {
    /// `len` axes, each `T::default()`.
    pub fn of_default(len: usize) -> Self {
        assert!(len <= TASK, "at most {TASK} axes");
        PerAxis {
            values: [T::default(); TASK],
            len,
        }
    }

    /// The figures, one per axis.
    pub fn as_slice(&self) -> &[T] {
        &self.values[..self.len]
    }

    /// Each figure mapped by `f`.
    pub fn map(&self, f: impl Fn(T) -> T) -> Self {
        let mut out = *self;
        out.values[..self.len].iter_mut().for_each(|v| *v = f(*v));
        out
    }
}

impl Axes {
    /// `len` zeros.
    pub fn zeros(len: usize) -> Axes {
        Axes::of_default(len)
    }
}

/// The planar arm's two.
impl<T: Copy + Default> Default for PerAxis<T> {
    fn default() -> Self {
        PerAxis::of_default(2)
    }
}

impl<T: Copy + Default + PartialEq, const N: usize> PartialEq<[T; N]> for PerAxis<T> {
    fn eq(&self, other: &[T; N]) -> bool {
        self.as_slice() == other
    }
}

impl<T: Copy + Default> std::ops::Index<usize> for PerAxis<T> {
    type Output = T;
    fn index(&self, i: usize) -> &T {
        &self.as_slice()[i]
    }
}

impl<T: Copy + Default> std::ops::IndexMut<usize> for PerAxis<T> {
    fn index_mut(&mut self, i: usize) -> &mut T {
        &mut self.values[..self.len][i]
    }
}

impl<T: Copy + Default> TryFrom<Vec<T>> for PerAxis<T> {
    type Error = String;
    fn try_from(v: Vec<T>) -> Result<Self, String> {
        if v.is_empty() || v.len() > TASK {
            return Err(format!("1 to {TASK} axes, got {}", v.len()));
        }
        let mut axes = PerAxis::of_default(v.len());
        axes.values[..v.len()].copy_from_slice(&v);
        Ok(axes)
    }
}

impl<T: Copy + Default> From<PerAxis<T>> for Vec<T> {
    fn from(a: PerAxis<T>) -> Vec<T> {
        a.as_slice().to_vec()
    }
}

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
    /// With mediation: the slave's last contact estimate against the wall.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimate: Option<EstimateMetrics>,
}

/// Everything `metrics` holds, gathered a row at a time: what the recorder, `teleop sim` and a
/// recovered folder each feed their rows to.
#[derive(Debug, Clone)]
pub struct RunAccumulator {
    tracking: TrackingAccumulator,
    delay: DelayAccumulator,
    estimate: Option<EstimateAccumulator>,
}

impl RunAccumulator {
    /// For a run of `scenario`.
    pub fn for_scenario(scenario: &Scenario) -> Self {
        RunAccumulator {
            tracking: TrackingAccumulator::new(TraceShape::of(scenario)),
            delay: DelayAccumulator::for_scenario(scenario),
            estimate: EstimateAccumulator::for_scenario(scenario),
        }
    }

    /// Takes in the slave's contact estimate of the row pushed last (ignored without
    /// mediation).
    pub fn push_contact(&mut self, estimate: &ContactEstimate) {
        if let Some(e) = &mut self.estimate {
            e.push(estimate);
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
            estimate: self.estimate.as_ref().map(EstimateAccumulator::finish),
        }
    }
}

/// Per-axis figures, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Metrics {
    /// RMS of `x_m - x_s`, m.
    pub position_error_rms: Axes,
    /// Max of `|x_m - x_s|`, m.
    pub position_error_max: Axes,
    /// RMS of `f_h - f_e`, N.
    pub force_error_rms: Axes,
    /// Max of `|f_h - f_e|`, N.
    pub force_error_max: Axes,
    /// RMS of `f_h`, N (how hard the operator pushed).
    pub f_h_rms: Axes,
}

impl Metrics {
    /// The metrics of the planar arm's `rows` (zero for an empty trace).
    pub fn of(rows: &[TraceRow]) -> Metrics {
        Metrics::of_shape(rows, TraceShape::PLANAR)
    }

    /// The metrics of `rows` of `shape`.
    pub fn of_shape(rows: &[TraceRow], shape: TraceShape) -> Metrics {
        let mut acc = TrackingAccumulator::new(shape);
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
    position_sq: Axes,
    position_max: Axes,
    force_sq: Axes,
    force_max: Axes,
    f_h_sq: Axes,
}

impl TrackingAccumulator {
    /// For rows of `shape`: one figure per task coordinate.
    pub fn new(shape: TraceShape) -> Self {
        let zeros = Axes::zeros(shape.task);
        TrackingAccumulator {
            rows: 0,
            position_sq: zeros,
            position_max: zeros,
            force_sq: zeros,
            force_max: zeros,
            f_h_sq: zeros,
        }
    }

    /// Takes in the next row.
    pub fn push(&mut self, r: &TraceRow) {
        self.rows += 1;
        for i in 0..self.position_sq.as_slice().len() {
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
            let zeros = self.position_sq.map(|_| 0.0);
            return Metrics {
                position_error_rms: zeros,
                position_error_max: zeros,
                force_error_rms: zeros,
                force_error_max: zeros,
                f_h_rms: zeros,
            };
        }
        let n = self.rows as f64;
        let rms = |sq: Axes| sq.map(|s| (s / n).sqrt());
        Metrics {
            position_error_rms: rms(self.position_sq),
            position_error_max: self.position_max,
            force_error_rms: rms(self.force_sq),
            force_error_max: self.force_max,
            f_h_rms: rms(self.f_h_sq),
        }
    }
}
