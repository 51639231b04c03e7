//! The metrics of a delayed run (docs/passivity.md §1): tracking errors aligned by the configured
//! delay, the peak contact force, and what the passivity layer observed, dissipated and let drift.
//! Running aggregates over a ring of the last `D + 1` ticks: no trace has to be kept for them.
//! An aligned RMS has a term for every row, the first `D` against the tick-0 sample, and divides
//! by all of them (docs/passivity.md §3, Settled (h)).

use serde::{Deserialize, Serialize};
use teleop_model::signals::PassivityReport;
use teleop_scenario::{Channel, Scenario};

use super::Axes;
use super::feel::{Feel, FeelAccumulator};
use super::ring::Ring;
use crate::trace::{TASK, TraceRow, TraceShape};

/// The configured delay of one channel, tick by tick: the sum of the `ticks` of the delay faults
/// whose window holds the tick, exactly as the link adds them up. Jitter is left out (`D` is the
/// constant part): a jittered sample comes later than `D` by `0..=jitter_ticks`, drawn per tick,
/// and aligning by a draw nobody on the other side knows would flatter the figures.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConfiguredDelay {
    /// `(start, end, ticks)` per delay fault on the channel.
    windows: Vec<(u64, u64, u64)>,
}

impl ConfiguredDelay {
    /// The delay faults of `scenario` on `channel`.
    pub fn of(scenario: &Scenario, channel: Channel) -> Self {
        let period_s = scenario.run.period_s();
        let windows = scenario
            .delay_faults(channel)
            .map(|(_, f)| {
                let (start, end) = f.tick_window(period_s);
                (start, end, u64::from(f.ticks.unwrap_or(0)))
            })
            .collect();
        ConfiguredDelay { windows }
    }

    /// A delay of `ticks` for the whole run.
    pub fn constant(ticks: u64) -> Self {
        ConfiguredDelay {
            windows: vec![(0, u64::MAX, ticks)],
        }
    }

    /// `D(k)`: the delay in force at consumer tick `k`.
    pub fn at(&self, k: u64) -> u64 {
        self.windows
            .iter()
            .filter(|&&(start, end, _)| (start..end).contains(&k))
            .map(|&(_, _, ticks)| ticks)
            .sum()
    }

    /// The largest `D(k)` can be: every window's ticks summed (the constant delay when the
    /// faults span the whole run, as a sweep's do).
    pub fn total(&self) -> u64 {
        self.windows.iter().map(|&(_, _, ticks)| ticks).sum()
    }
}

/// A per-axis signal's last values by tick, to read `s(k - D)` back.
#[derive(Debug, Clone)]
struct Lagged {
    /// The tick-0 value: what a consumer holds while `k < D` (the link hands it the first
    /// sample then), so the alignment before the first delayed sample matches what it tracks.
    first: Option<[f64; TASK]>,
    ring: Ring,
}

impl Lagged {
    fn new(most: u64) -> Self {
        Lagged {
            first: None,
            ring: Ring::new(most),
        }
    }

    fn push(&mut self, k: u64, v: [f64; TASK]) {
        self.ring.push(k, v);
        self.first.get_or_insert(v);
    }

    /// `s(k - d)`, `None` if that tick was never pushed (a trace with skipped rows).
    fn at(&self, k: u64, d: u64) -> Option<[f64; TASK]> {
        if d > k {
            return self.first;
        }
        self.ring.back(k, d).copied()
    }
}

/// Per-axis sum of squares, for an RMS: one axis per task coordinate.
#[derive(Debug, Clone, Copy)]
struct SquareSum {
    sum: Axes,
    n: u64,
}

impl SquareSum {
    fn new(task: usize) -> Self {
        SquareSum {
            sum: Axes::zeros(task),
            n: 0,
        }
    }

    fn add(&mut self, a: [f64; TASK], b: [f64; TASK]) {
        for i in 0..self.sum.as_slice().len() {
            let e = a[i] - b[i];
            self.sum[i] += e * e;
        }
        self.n += 1;
    }

    fn rms(&self) -> Axes {
        if self.n == 0 {
            return self.sum.map(|_| 0.0);
        }
        self.sum.map(|s| (s / self.n as f64).sqrt())
    }
}

/// A figure of each robot.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PerRobot {
    /// The master's.
    pub master: f64,
    /// The slave's.
    pub slave: f64,
}

/// The delay metrics of `summary.json` (`metrics`, next to the tracking figures), SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct DelayMetrics {
    /// `D` of positions: the delay faults' `ticks` on `master/to-slave`, summed.
    pub position_delay_ticks: u64,
    /// `D` of forces: the delay faults' `ticks` on `slave/to-master`, summed.
    pub force_delay_ticks: u64,
    /// Per-axis RMS of `x_m(k - D) - x_s(k)`, m.
    pub position_error_rms_aligned: Axes,
    /// Per-axis RMS of `f_h(k) - f_e(k - D)`, N.
    pub force_error_rms_aligned: Axes,
    /// `max |f_e|` (Euclidean norm), N.
    pub peak_contact_force: f64,
    /// The passivity layer's lowest observed energy `E_obs`, over ticks and both robots, J.
    /// The passivity figures come from the robots' reports, which no file keeps: null in the
    /// summary of a cut run (`teleop recover`).
    pub min_observed_energy: Option<f64>,
    /// Energy both passivity controllers dissipated over the run, J.
    pub dissipated_energy: Option<f64>,
    /// Each robot's position drift at the last tick, m.
    pub drift_at_end: Option<PerRobot>,
    /// What the operator feels: follow ratio and felt-force error per axis (absent from a
    /// summary written before they were).
    #[serde(flatten, default)]
    pub feel: Feel,
}

/// Builds `DelayMetrics` tick by tick, from rows in tick order.
#[derive(Debug, Clone)]
pub struct DelayAccumulator {
    position_delay: ConfiguredDelay,
    force_delay: ConfiguredDelay,
    x_m: Lagged,
    f_e: Lagged,
    position: SquareSum,
    force: SquareSum,
    peak_force: f64,
    min_observed: Option<f64>,
    feel: FeelAccumulator,
    /// The last tick's reports, master and slave.
    last: [PassivityReport; 2],
}

impl DelayAccumulator {
    /// For a run of `scenario`: `D` from its delay faults on the two bilateral channels.
    pub fn for_scenario(scenario: &Scenario) -> Self {
        DelayAccumulator::with_shape(
            ConfiguredDelay::of(scenario, Channel::MasterToSlave),
            ConfiguredDelay::of(scenario, Channel::SlaveToMaster),
            TraceShape::of(scenario),
        )
    }

    /// Positions aligned by `position_delay`, forces by `force_delay`, in the planar arm's rows.
    pub fn new(position_delay: ConfiguredDelay, force_delay: ConfiguredDelay) -> Self {
        DelayAccumulator::with_shape(position_delay, force_delay, TraceShape::PLANAR)
    }

    /// `new`, for rows of `shape`.
    pub fn with_shape(
        position_delay: ConfiguredDelay,
        force_delay: ConfiguredDelay,
        shape: TraceShape,
    ) -> Self {
        DelayAccumulator {
            feel: FeelAccumulator::new(shape, force_delay.total(), position_delay.total()),
            x_m: Lagged::new(position_delay.total()),
            f_e: Lagged::new(force_delay.total()),
            position_delay,
            force_delay,
            position: SquareSum::new(shape.task),
            force: SquareSum::new(shape.task),
            peak_force: 0.0,
            min_observed: None,
            last: Default::default(),
        }
    }

    /// Takes in the row of tick `row.tick` with the two robots' passivity reports.
    pub fn push(&mut self, row: &TraceRow, master: &PassivityReport, slave: &PassivityReport) {
        let k = row.tick;
        self.x_m.push(k, row.x_m);
        self.f_e.push(k, row.f_e);
        if let Some(x_m) = self.x_m.at(k, self.position_delay.at(k)) {
            self.position.add(x_m, row.x_s);
        }
        if let Some(f_e) = self.f_e.at(k, self.force_delay.at(k)) {
            self.force.add(row.f_h, f_e);
        }
        // |f_e| of the translation (f_e[2] is 0 for the planar arm, and x.hypot(0) is |x|).
        let f = row.f_e;
        self.peak_force = self.peak_force.max(f[0].hypot(f[1]).hypot(f[2]));
        let lowest = master.observed.min(slave.observed);
        self.min_observed = Some(self.min_observed.map_or(lowest, |m| m.min(lowest)));
        self.feel.push(row);
        self.last = [*master, *slave];
    }

    /// The figures so far (zeros before the first row).
    pub fn finish(&self) -> DelayMetrics {
        let [master, slave] = self.last;
        DelayMetrics {
            position_delay_ticks: self.position_delay.total(),
            force_delay_ticks: self.force_delay.total(),
            position_error_rms_aligned: self.position.rms(),
            force_error_rms_aligned: self.force.rms(),
            peak_contact_force: self.peak_force,
            min_observed_energy: Some(self.min_observed.unwrap_or(0.0)),
            dissipated_energy: Some(master.dissipated + slave.dissipated),
            drift_at_end: Some(PerRobot {
                master: master.drift,
                slave: slave.drift,
            }),
            feel: self.feel.finish(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wave(k: u64) -> [f64; TASK] {
        let t = k as f64 * 1e-3;
        crate::trace::padded(&[0.1 * (2.0 * t).sin(), 0.02 * t])
    }

    /// Rows where the slave is the master `dx` ticks late and the environment's force reaches
    /// the operator `df` ticks late (the tick-0 value before that, as the link delivers it).
    fn delayed_rows(n: u64, dx: u64, df: u64) -> Vec<TraceRow> {
        (0..n)
            .map(|k| TraceRow {
                tick: k,
                x_m: wave(k),
                x_s: wave(k.saturating_sub(dx)),
                f_e: wave(k).map(|v| 100.0 * v),
                f_h: wave(k.saturating_sub(df)).map(|v| 100.0 * v),
                ..TraceRow::default()
            })
            .collect()
    }

    fn metrics(rows: &[TraceRow], dx: u64, df: u64) -> DelayMetrics {
        let mut acc =
            DelayAccumulator::new(ConfiguredDelay::constant(dx), ConfiguredDelay::constant(df));
        let quiet = PassivityReport::default();
        rows.iter().for_each(|r| acc.push(r, &quiet, &quiet));
        acc.finish()
    }

    #[test]
    fn a_pure_delay_gives_zero_aligned_error() {
        let rows = delayed_rows(3000, 25, 40);
        let m = metrics(&rows, 25, 40);
        assert_eq!(m.position_error_rms_aligned, [0.0, 0.0]);
        assert_eq!(m.force_error_rms_aligned, [0.0, 0.0]);
        assert_eq!((m.position_delay_ticks, m.force_delay_ticks), (25, 40));
        // Unaligned, the same rows show the lag as error.
        let unaligned = metrics(&rows, 0, 0);
        assert!(
            unaligned.position_error_rms_aligned[0] > 1e-3,
            "{unaligned:?}"
        );
        assert!(unaligned.force_error_rms_aligned[0] > 0.1, "{unaligned:?}");
    }

    #[test]
    fn a_wrong_alignment_shows_as_error() {
        let rows = delayed_rows(3000, 25, 25);
        let m = metrics(&rows, 24, 26);
        assert!(m.position_error_rms_aligned[0] > 0.0);
        assert!(m.force_error_rms_aligned[0] > 0.0);
    }

    #[test]
    fn the_delay_follows_the_fault_windows() {
        let d = ConfiguredDelay {
            windows: vec![(0, u64::MAX, 5), (100, 200, 3)],
        };
        assert_eq!(
            (d.at(0), d.at(99), d.at(100), d.at(199), d.at(200)),
            (5, 5, 8, 8, 5)
        );
        assert_eq!(d.total(), 8);
        let scenario = Scenario::parse(
            "[[fault]]\nkind = \"delay\"\nchannel = \"master/to-slave\"\nticks = 7\njitter_ticks = 3\n\
             [[fault]]\nkind = \"delay\"\nchannel = \"master/to-slave\"\nticks = 2\n\
             [[fault]]\nkind = \"delay\"\nchannel = \"slave/to-master\"\nticks = 4\n",
            "t.toml",
            std::path::Path::new("."),
            &[],
        )
        .unwrap();
        // Jitter is not part of D; several faults add up.
        assert_eq!(
            ConfiguredDelay::of(&scenario, Channel::MasterToSlave).total(),
            9
        );
        assert_eq!(
            ConfiguredDelay::of(&scenario, Channel::SlaveToMaster).total(),
            4
        );
    }

    #[test]
    fn peak_force_energy_and_drift_are_running_aggregates() {
        let mut acc = DelayAccumulator::new(ConfiguredDelay::default(), ConfiguredDelay::default());
        let report = |observed, dissipated, drift| PassivityReport {
            observed,
            dissipated,
            drift,
        };
        let row = |k, f_e: [f64; 2]| TraceRow {
            tick: k,
            f_e: crate::trace::padded(&f_e),
            ..TraceRow::default()
        };
        acc.push(
            &row(0, [3.0, 4.0]),
            &report(0.5, 0.1, 0.01),
            &report(-0.2, 0.0, 0.0),
        );
        acc.push(
            &row(1, [1.0, 0.0]),
            &report(-0.7, 0.3, 0.02),
            &report(0.1, 0.2, -0.03),
        );
        acc.push(
            &row(2, [0.0, -2.0]),
            &report(0.0, 0.4, 0.05),
            &report(0.2, 0.25, -0.04),
        );
        let m = acc.finish();
        assert_eq!(m.peak_contact_force, 5.0);
        assert_eq!(m.min_observed_energy, Some(-0.7));
        assert_eq!(m.dissipated_energy, Some(0.4 + 0.25));
        assert_eq!(
            m.drift_at_end,
            Some(PerRobot {
                master: 0.05,
                slave: -0.04
            })
        );
    }

    #[test]
    fn a_skipped_row_leaves_its_aligned_sample_out() {
        let rows: Vec<TraceRow> = delayed_rows(100, 3, 0)
            .into_iter()
            .filter(|r| r.tick != 50)
            .collect();
        let m = metrics(&rows, 3, 0);
        assert_eq!(m.position_error_rms_aligned, [0.0, 0.0]);
        assert_eq!(
            metrics(&[], 3, 0),
            DelayMetrics {
                position_delay_ticks: 3,
                min_observed_energy: Some(0.0),
                dissipated_energy: Some(0.0),
                drift_at_end: Some(PerRobot::default()),
                ..DelayMetrics::default()
            }
        );
    }
}
