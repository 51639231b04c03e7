//! A study's files: `sweep.csv` (one row a set-up, in the grid's order) and `summary.json` (the
//! grid, the counts, the boundary each series shows on the grid, the wall time). Both typed.
//!
//! The csv's error figures are delay-aligned (docs/passivity.md §1) and on x1, the axis the paper's
//! operator pushes along; SI units (m, N, J).

use std::path::Path;

use anyhow::{Context, Result};
use serde::Serialize;

use super::boundary::{self, Boundary, Bracket};
use super::grid::{Environment, Grid, SetUp, ms_to_ticks};
use super::run::{Base, Ran, trip_word};
use teleop_record::outcome::Outcome;

/// One row of `sweep.csv`.
#[derive(Debug, Serialize)]
pub struct Row {
    /// `controller.kind`.
    pub controller: String,
    /// `controller.passivity`.
    pub passivity: String,
    /// `own` or `wall-<N/m>`.
    pub environment: String,
    /// The environment's stiffness, N/m.
    pub stiffness: f64,
    /// One-way delay of each bilateral channel, ms.
    pub delay_ms: f64,
    /// The same in ticks (what ran).
    pub delay_ticks: u64,
    /// Jitter bound, ms.
    pub jitter_ms: f64,
    /// Jitter bound, ticks.
    pub jitter_ticks: u64,
    /// Fraction of bilateral samples lost.
    pub loss: f64,
    /// Samples one loss takes.
    pub burst_ticks: u32,
    /// `completed`, `safe-stop`, `refused` or `failed`.
    pub outcome: &'static str,
    /// Rows the run produced.
    pub ticks: Option<u64>,
    /// The tick of a safe stop.
    pub stop_tick: Option<u64>,
    /// `master` or `slave`.
    pub stop_robot: Option<&'static str>,
    /// `divergence`, `workspace`, `singularity`, `non-finite`, `watchdog`.
    pub stop_trip: Option<&'static str>,
    /// RMS of `x_m(k − D) − x_s(k)` on x1, m.
    pub position_error_rms: Option<f64>,
    /// RMS of `f_h(k) − f_e(k − D)` on x1, N.
    pub force_error_rms: Option<f64>,
    /// `max |f_e|`, N.
    pub peak_force: Option<f64>,
    /// Lowest observed energy of the passivity layer, J.
    pub min_energy: Option<f64>,
    /// Energy the passivity layer dissipated, both robots, J.
    pub dissipated_energy: Option<f64>,
    /// The slave's peak-to-peak motion over the master's on x1.
    pub follow_ratio: Option<f64>,
    /// The felt-force error on x1 (docs/delay.md §6): `−f_m` against the remote `f_e`.
    pub felt_force_error: Option<f64>,
    /// The shift of `f_e` that gave it, ticks.
    pub felt_force_shift_ticks: Option<i64>,
    /// With mediation: the slave's last contact estimate's `|K̂ − K| / K` against the wall.
    pub estimate_stiffness_error: Option<f64>,
    /// With mediation: its surface's distance from the wall's, m.
    pub estimate_surface_error: Option<f64>,
    /// The master's drift at the end, m.
    pub drift_master: Option<f64>,
    /// The slave's drift at the end, m.
    pub drift_slave: Option<f64>,
    /// Why it did not complete.
    pub reason: Option<String>,
    /// The `teleop sim` arguments that rerun this set-up.
    pub sim_args: String,
}

impl Row {
    /// The row of `setup`, which `ran`.
    pub fn new(base: &Base, setup: &SetUp, ran: &Ran) -> Row {
        let estimate = match ran {
            Ran::Ran { estimate, .. } => *estimate,
            _ => None,
        };
        let metrics = match ran {
            Ran::Ran { metrics, .. } => Some(metrics),
            _ => None,
        };
        let (stop_robot, stop_trip) = match ran {
            Ran::Ran {
                outcome: Outcome::SafeStop { robot, trip, .. },
                ..
            } => (Some(*robot), Some(trip_word(*trip))),
            _ => (None, None),
        };
        Row {
            controller: setup.controller.clone(),
            passivity: setup.passivity.clone(),
            environment: setup.environment.label(),
            stiffness: setup.environment.stiffness(&base.scenario.environment),
            delay_ms: setup.delay_ms,
            delay_ticks: setup.delay_ticks,
            jitter_ms: setup.jitter_ms,
            jitter_ticks: setup.jitter_ticks,
            loss: setup.loss,
            burst_ticks: setup.burst_ticks,
            outcome: ran.word(),
            ticks: match ran {
                Ran::Ran { ticks, .. } => Some(*ticks),
                _ => None,
            },
            stop_tick: ran.stop_tick(),
            stop_robot,
            stop_trip,
            position_error_rms: metrics.map(|m| m.position_error_rms_aligned[0]),
            force_error_rms: metrics.map(|m| m.force_error_rms_aligned[0]),
            peak_force: metrics.map(|m| m.peak_contact_force),
            min_energy: metrics.and_then(|m| m.min_observed_energy),
            dissipated_energy: metrics.and_then(|m| m.dissipated_energy),
            follow_ratio: metrics.and_then(|m| m.feel.follow_ratio[0]),
            felt_force_error: metrics.and_then(|m| m.feel.felt_force_error[0]),
            felt_force_shift_ticks: metrics.and_then(|m| m.feel.felt_force_shift_ticks[0]),
            estimate_stiffness_error: estimate.and_then(|e| e.stiffness_error),
            estimate_surface_error: estimate.and_then(|e| e.surface_error),
            drift_master: metrics.and_then(|m| m.drift_at_end).map(|d| d.master),
            drift_slave: metrics.and_then(|m| m.drift_at_end).map(|d| d.slave),
            reason: ran.reason(),
            sim_args: sim_args(base, setup),
        }
    }
}

/// `teleop sim [FILE] --set '…' …`: the command that reruns a set-up on its own.
fn sim_args(base: &Base, setup: &SetUp) -> String {
    let mut args = Vec::new();
    if !base.origin.starts_with('<') {
        args.push(quote(&base.origin));
    }
    for o in base.overrides.iter().cloned().chain(setup.overrides()) {
        args.push(format!("--set {}", quote(&o)));
    }
    args.join(" ")
}

/// Single-quoted for a POSIX shell.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Writes `sweep.csv`.
pub fn write_csv(path: &Path, rows: &[Row]) -> Result<()> {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_path(path)
        .with_context(|| format!("creating {}", path.display()))?;
    for row in rows {
        w.serialize(row)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))
}

/// `summary.json` of a study.
#[derive(Debug, Serialize)]
pub struct SweepSummary {
    /// The base scenario's name.
    pub scenario: String,
    /// Its tick period, µs (ms → ticks).
    pub period_us: u64,
    /// Its length, s.
    pub duration_s: f64,
    /// `--set` overrides applied to every set-up.
    pub overrides: Vec<String>,
    /// The axes.
    pub grid: Grid,
    /// Set-ups run (the product of the axes).
    pub setups: usize,
    /// Set-ups by outcome.
    pub counts: Counts,
    /// Per series (every axis but the delay), where it stops completing along the delay axis.
    pub boundaries: Vec<GridBoundary>,
    /// The refusal reasons met, each once.
    pub refusals: Vec<String>,
    /// Worker threads.
    pub threads: usize,
    /// From the first set-up started to the last finished, s.
    pub wall_time_s: f64,
    /// Drawing the figures, s (0 with `--no-plots`).
    pub plot_time_s: f64,
    /// Narrowing the boundaries to the tick, s (0 without `--bisect`).
    pub bisect_time_s: f64,
}

/// Set-ups by outcome.
#[derive(Debug, Default, Serialize)]
pub struct Counts {
    /// Ran all their ticks.
    pub completed: usize,
    /// A safety guard or the watchdog stopped them.
    #[serde(rename = "safe-stop")]
    pub safe_stop: usize,
    /// The scenario refused them.
    pub refused: usize,
    /// The simulation failed.
    pub failed: usize,
}

impl Counts {
    /// Counts `results`.
    pub fn of(results: &[Ran]) -> Counts {
        let mut c = Counts::default();
        for r in results {
            match r.word() {
                "completed" => c.completed += 1,
                "refused" => c.refused += 1,
                "failed" => c.failed += 1,
                _ => c.safe_stop += 1,
            }
        }
        c
    }
}

/// Where a series stops completing on the grid's delays.
#[derive(Debug, Serialize)]
pub struct GridBoundary {
    /// `controller.kind`.
    pub controller: String,
    /// `controller.passivity`.
    pub passivity: String,
    /// `own` or `wall-<N/m>`.
    pub environment: Environment,
    /// Fraction lost.
    pub loss: f64,
    /// Samples a loss takes.
    pub burst_ticks: u32,
    /// Jitter bound, ms.
    pub jitter_ms: f64,
    /// The largest grid delay up to which every grid delay completes, ms (none: not even the
    /// smallest).
    pub completes_up_to_ms: Option<f64>,
    /// The smallest grid delay that does not complete, ms (none: every one completes).
    pub first_failing_ms: Option<f64>,
    /// Its outcome (`safe-stop`, `refused`, `failed`).
    pub first_failing_outcome: Option<&'static str>,
    /// Its safe-stop tick.
    pub first_failing_stop_tick: Option<u64>,
    /// Grid delays above the first failing one that complete again: the outcome is not
    /// monotone in the delay there.
    pub completes_again_ms: Vec<f64>,
    /// With `--bisect`: the bracket narrowed to one tick between the two grid delays.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bisected: Option<Bisected>,
}

/// A grid boundary narrowed to the tick.
#[derive(Debug, Serialize)]
pub struct Bisected {
    /// The largest delay of the bracket that completes, ticks.
    pub completes_ticks: u64,
    /// The smallest that does not, ticks.
    pub fails_ticks: u64,
    /// Its outcome.
    pub fails_outcome: &'static str,
    /// Its safe-stop tick.
    pub fails_stop_tick: Option<u64>,
    /// Delays run whose outcome disagrees with the bracket (not monotone there).
    pub disagreeing_ticks: Vec<u64>,
    /// Runs it took.
    pub runs: usize,
}

impl Bisected {
    /// The narrowed bracket of a search, if it found one.
    pub fn of(b: &Boundary) -> Option<Bisected> {
        let Bracket::Boundary { completes, fails } = b.bracket else {
            return None;
        };
        let p = b.probe(fails)?;
        Some(Bisected {
            completes_ticks: completes,
            fails_ticks: fails,
            fails_outcome: p.outcome,
            fails_stop_tick: p.stop_tick,
            disagreeing_ticks: b.disagreeing_ticks.clone(),
            runs: b.probes.len(),
        })
    }
}

impl GridBoundary {
    /// The series, as a set-up with no delay.
    pub fn series(&self, period_us: u64) -> SetUp {
        SetUp {
            jitter_ms: self.jitter_ms,
            jitter_ticks: ms_to_ticks(self.jitter_ms, period_us),
            ..boundary::series(
                &self.controller,
                &self.passivity,
                self.environment,
                self.loss,
                self.burst_ticks,
            )
        }
    }

    /// The grid's bracket in ticks, when it has one that a stop (not a refusal) closes.
    pub fn bracket_ticks(&self, period_us: u64) -> Option<(u64, u64)> {
        match (
            self.completes_up_to_ms,
            self.first_failing_ms,
            self.first_failing_outcome,
        ) {
            (Some(lo), Some(hi), Some("safe-stop")) => {
                Some((ms_to_ticks(lo, period_us), ms_to_ticks(hi, period_us)))
            }
            _ => None,
        }
    }
}

/// The boundary of each series, in the grid's order (delay is the innermost axis).
pub fn grid_boundaries(setups: &[SetUp], results: &[Ran]) -> Vec<GridBoundary> {
    let mut out: Vec<GridBoundary> = Vec::new();
    let mut series: Option<SetUp> = None;
    for (setup, ran) in setups.iter().zip(results) {
        let key = setup.series();
        if series.as_ref() != Some(&key) {
            out.push(GridBoundary {
                controller: setup.controller.clone(),
                passivity: setup.passivity.clone(),
                environment: setup.environment,
                loss: setup.loss,
                burst_ticks: setup.burst_ticks,
                jitter_ms: setup.jitter_ms,
                completes_up_to_ms: None,
                first_failing_ms: None,
                first_failing_outcome: None,
                first_failing_stop_tick: None,
                completes_again_ms: Vec::new(),
                bisected: None,
            });
            series = Some(key);
        }
        let b = out.last_mut().expect("pushed above");
        match (ran.completed(), b.first_failing_ms) {
            (true, None) => b.completes_up_to_ms = Some(setup.delay_ms),
            (true, Some(_)) => b.completes_again_ms.push(setup.delay_ms),
            (false, None) => {
                b.first_failing_ms = Some(setup.delay_ms);
                b.first_failing_outcome = Some(ran.word());
                b.first_failing_stop_tick = ran.stop_tick();
            }
            (false, Some(_)) => {}
        }
    }
    out
}

/// The distinct refusal reasons, in order of first appearance.
pub fn refusals(results: &[Ran]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for r in results {
        if let Ran::Refused(reason) = r
            && !out.contains(reason)
        {
            out.push(reason.clone());
        }
    }
    out
}

/// Writes `summary.json`.
pub fn write_summary(path: &Path, summary: &SweepSummary) -> Result<()> {
    let text = serde_json::to_string_pretty(summary)?;
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}
