//! Running set-ups: each one is the base scenario text with its overrides, parsed (a refusal is
//! recorded, not fatal) and run by the in-process reference, keeping only the running metrics.
//! `run_all` spreads them over rayon's workers and returns them in the set-ups' order.

use std::path::PathBuf;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use teleop_model::signals::Trip;
use teleop_scenario::Scenario;

use super::grid::SetUp;
use teleop_record::metrics::{
    DelayAccumulator, DelayMetrics, EstimateAccumulator, EstimateMetrics,
};
use teleop_reference::{Outcome, Simulation};

/// The scenario every set-up starts from: its text (so that each set-up is parsed and validated
/// as `teleop sim` would), where it came from, and the user's `--set` overrides.
#[derive(Debug, Clone)]
pub struct Base {
    /// The scenario's name (`paper-fig4`, a file stem).
    pub name: String,
    /// The TOML text.
    pub text: String,
    /// The file, or `<embedded paper-fig4>`, for messages.
    pub origin: String,
    /// What relative paths in it are relative to.
    pub dir: PathBuf,
    /// `--set` overrides applied to every set-up, before the set-up's own.
    pub overrides: Vec<String>,
    /// The base scenario with the overrides, as parsed.
    pub scenario: Scenario,
}

/// How one set-up ended.
#[derive(Debug, Clone, PartialEq)]
#[expect(
    clippy::large_enum_variant,
    reason = "one a set-up, a few hundred bytes each: a box would buy nothing"
)]
pub enum Ran {
    /// The scenario refused the set-up (a key it does not know, a condition it fails).
    Refused(String),
    /// It ran: to the end or to a safe stop.
    Ran {
        /// How.
        outcome: Outcome,
        /// Rows it produced.
        ticks: u64,
        /// Its delay metrics.
        metrics: DelayMetrics,
        /// With mediation: the slave's last contact estimate against the wall.
        estimate: Option<EstimateMetrics>,
    },
    /// The simulation panicked (a bug, recorded so that the other set-ups still run).
    Failed(String),
}

impl Ran {
    /// `completed`, `safe-stop`, `refused` or `failed`.
    pub fn word(&self) -> &'static str {
        match self {
            Ran::Refused(_) => "refused",
            Ran::Ran { outcome, .. } => outcome.word(),
            Ran::Failed(_) => "failed",
        }
    }

    /// Whether the run went to its end.
    pub fn completed(&self) -> bool {
        matches!(
            self,
            Ran::Ran {
                outcome: Outcome::Completed,
                ..
            }
        )
    }

    /// The tick of a safe stop.
    pub fn stop_tick(&self) -> Option<u64> {
        match self {
            Ran::Ran {
                outcome: Outcome::SafeStop { tick, .. },
                ..
            } => Some(*tick),
            _ => None,
        }
    }

    /// Why it did not complete, as a sentence.
    pub fn reason(&self) -> Option<String> {
        match self {
            Ran::Refused(r) | Ran::Failed(r) => Some(r.clone()),
            Ran::Ran { outcome, .. } => outcome.reason(),
        }
    }
}

/// The word of a safe stop's trip, for the csv.
pub fn trip_word(trip: Trip) -> &'static str {
    match trip {
        Trip::Singularity => "singularity",
        Trip::Divergence => "divergence",
        Trip::Workspace => "workspace",
        Trip::NonFinite => "non-finite",
        Trip::Watchdog => "watchdog",
        Trip::JointLimit => "joint-limit",
    }
}

impl Base {
    /// The scenario of `setup`, or the scenario's refusal as a sentence.
    pub fn scenario_of(&self, setup: &SetUp) -> Result<Scenario, String> {
        let overrides: Vec<String> = self
            .overrides
            .iter()
            .cloned()
            .chain(setup.overrides())
            .collect();
        // On one line: serde's messages may hold a newline, which a csv field and a printed
        // list of refusals are better without.
        Scenario::parse(&self.text, &self.origin, &self.dir, &overrides).map_err(|e| {
            e.to_string()
                .split_whitespace()
                .collect::<Vec<_>>()
                .join(" ")
        })
    }
}

/// Runs one set-up to its end or its safe stop.
pub fn run_one(base: &Base, setup: &SetUp) -> Ran {
    let scenario = match base.scenario_of(setup) {
        Ok(s) => s,
        Err(reason) => return Ran::Refused(reason),
    };
    // A panic in one set-up must not take the study down (nor poison a worker): catch it and
    // say so in its row.
    let run = std::panic::catch_unwind(|| {
        let mut metrics = DelayAccumulator::for_scenario(&scenario);
        let mut estimate = EstimateAccumulator::for_scenario(&scenario);
        let mut ticks = 0;
        let mut simulation = Simulation::new(&scenario);
        while let Some(tick) = simulation.step() {
            metrics.push(&tick.row, &tick.master.passivity, &tick.slave.passivity);
            if let Some(e) = &mut estimate {
                e.push(&tick.contact);
            }
            ticks += 1;
        }
        Ran::Ran {
            outcome: simulation.finish(),
            ticks,
            metrics: metrics.finish(),
            estimate: estimate.as_ref().map(EstimateAccumulator::finish),
        }
    });
    run.unwrap_or_else(|panic| {
        let what = panic
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "unknown panic".into());
        Ran::Failed(format!("the simulation panicked: {what}"))
    })
}

/// Runs every set-up on rayon's workers (all cores unless `threads` says otherwise), with a
/// progress bar if `progress`; the results come back in the order of `setups`, however the
/// workers were scheduled.
pub fn run_all(
    base: &Base,
    setups: &[SetUp],
    threads: Option<usize>,
    progress: bool,
) -> anyhow::Result<(Vec<Ran>, usize)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()?;
    let bar = progress_bar(progress, setups.len() as u64);
    let results = pool.install(|| {
        setups
            .par_iter()
            .map(|setup| {
                let ran = run_one(base, setup);
                bar.inc(1);
                ran
            })
            .collect()
    });
    bar.finish_and_clear();
    Ok((results, pool.current_num_threads()))
}

fn progress_bar(progress: bool, setups: u64) -> ProgressBar {
    if !progress {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(setups);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} set-ups {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar.enable_steady_tick(Duration::from_millis(200));
    bar
}
