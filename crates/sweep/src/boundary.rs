//! The stability boundary of one series to the tick: the largest one-way delay (both bilateral
//! channels) at which the run completes, bracketed by doubling from 1 tick until a run fails, then
//! bisected. The outcome need not be monotone in the delay, so the points around the bracket are
//! run too and any that disagree with it are reported.

use std::collections::BTreeMap;

use rayon::prelude::*;
use serde::Serialize;

use super::grid::{Environment, SetUp};
use super::run::{Base, run_one};

/// One delay tried.
#[derive(Debug, Clone, Serialize)]
pub struct Probe {
    /// One-way delay, ticks.
    pub delay_ticks: u64,
    /// The same, ms.
    pub delay_ms: f64,
    /// `completed`, `safe-stop`, `refused`, `failed`.
    pub outcome: &'static str,
    /// The safe stop's tick.
    pub stop_tick: Option<u64>,
    /// Why it did not complete.
    pub reason: Option<String>,
}

impl Probe {
    /// Whether the run went to its end.
    pub fn completed(&self) -> bool {
        self.outcome == "completed"
    }
}

/// What the search found.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "found", rename_all = "kebab-case")]
pub enum Bracket {
    /// `completes` ticks completes, `completes + 1` does not.
    Boundary {
        /// The largest delay of the bracket that completes, ticks.
        completes: u64,
        /// The smallest that does not (`completes + 1`), ticks.
        fails: u64,
    },
    /// Not even the undelayed run completes.
    FailsWithoutDelay,
    /// Every delay tried up to this many ticks (the run's length, or 600 000) completes.
    CompletesUpTo {
        /// Ticks.
        ticks: u64,
    },
}

/// The boundary of one series, with every probe the search ran (`boundary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct Boundary {
    /// The base scenario's name.
    pub scenario: String,
    /// The series: the set-up with its delay left out.
    pub series: SetUp,
    /// Tick period, µs.
    pub period_us: u64,
    /// What was found.
    pub bracket: Bracket,
    /// Every delay run, ascending.
    pub probes: Vec<Probe>,
    /// Delays run whose outcome disagrees with the bracket: below it and failing, or above it
    /// and completing (the outcome is not monotone there).
    pub disagreeing_ticks: Vec<u64>,
}

impl Boundary {
    /// The probe at `ticks`, if it was run.
    pub fn probe(&self, ticks: u64) -> Option<&Probe> {
        self.probes.iter().find(|p| p.delay_ticks == ticks)
    }
}

/// The series to search: `controller` with `passivity` on `environment` with `loss`, no jitter.
pub fn series(
    controller: &str,
    passivity: &str,
    environment: Environment,
    loss: f64,
    burst_ticks: u32,
) -> SetUp {
    SetUp {
        controller: controller.into(),
        passivity: passivity.into(),
        environment,
        loss,
        burst_ticks,
        delay_ms: 0.0,
        delay_ticks: 0,
        jitter_ms: 0.0,
        jitter_ticks: 0,
    }
}

struct Search<'a> {
    base: &'a Base,
    series: &'a SetUp,
    probes: BTreeMap<u64, Probe>,
}

impl Search<'_> {
    fn setup(&self, ticks: u64) -> SetUp {
        SetUp {
            delay_ticks: ticks,
            delay_ms: ticks as f64 * self.base.scenario.run.period_us as f64 / 1e3,
            ..self.series.clone()
        }
    }

    fn probe_of(&self, ticks: u64) -> Probe {
        let setup = self.setup(ticks);
        let ran = run_one(self.base, &setup);
        Probe {
            delay_ticks: ticks,
            delay_ms: setup.delay_ms,
            outcome: ran.word(),
            stop_tick: ran.stop_tick(),
            reason: ran.reason(),
        }
    }

    fn completes(&mut self, ticks: u64) -> bool {
        if !self.probes.contains_key(&ticks) {
            let p = self.probe_of(ticks);
            self.probes.insert(ticks, p);
        }
        self.probes[&ticks].completed()
    }

    /// A completing and a failing delay: 0, then 1, 2, 4, … ticks up to `most` until one fails.
    fn double(&mut self, most: u64) -> Result<(u64, u64), Bracket> {
        if !self.completes(0) {
            return Err(Bracket::FailsWithoutDelay);
        }
        let (mut lo, mut d) = (0, 1);
        while d <= most {
            if !self.completes(d) {
                return Ok((lo, d));
            }
            lo = d;
            if d == most {
                break;
            }
            d = (d * 2).min(most);
        }
        Err(Bracket::CompletesUpTo { ticks: lo })
    }

    /// Runs the delays not yet run, in parallel.
    fn run_many(&mut self, ticks: impl IntoIterator<Item = u64>) {
        let todo: Vec<u64> = ticks
            .into_iter()
            .filter(|t| !self.probes.contains_key(t))
            .collect();
        let found: Vec<Probe> = todo.par_iter().map(|&t| self.probe_of(t)).collect();
        self.probes
            .extend(found.into_iter().map(|p| (p.delay_ticks, p)));
    }
}

/// Locates the boundary of `series` on `base`, trying delays up to `most` ticks and checking
/// `around` ticks on each side of the bracket.
pub fn locate(base: &Base, series: &SetUp, most: u64, around: u64) -> Boundary {
    search(base, series, None, most, around)
}

/// As `locate`, starting from a bracket already known (a sweep's grid gives one: a delay that
/// completes, a larger one that does not); the search doubles from 1 tick if it does not hold.
pub fn refine(base: &Base, series: &SetUp, known: (u64, u64), most: u64, around: u64) -> Boundary {
    search(base, series, Some(known), most, around)
}

fn search(
    base: &Base,
    series: &SetUp,
    known: Option<(u64, u64)>,
    most: u64,
    around: u64,
) -> Boundary {
    let mut search = Search {
        base,
        series,
        probes: BTreeMap::new(),
    };
    let start = match known {
        Some((lo, hi)) if lo < hi && search.completes(lo) && !search.completes(hi) => Ok((lo, hi)),
        _ => search.double(most),
    };
    let bracket = match start {
        Err(bracket) => bracket,
        Ok((mut lo, mut hi)) => {
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if search.completes(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            Bracket::Boundary {
                completes: lo,
                fails: hi,
            }
        }
    };
    if let Bracket::Boundary { completes, fails } = bracket {
        // A few points each side, and two further out: a window of instability below the
        // bracket, or a delay above it that completes again, shows here.
        let near = completes.saturating_sub(around)..=(fails + around).min(most);
        let far = [fails + fails / 2, 2 * fails].map(|t| t.min(most));
        search.run_many(near.chain(far));
    }
    let disagreeing_ticks = match bracket {
        Bracket::Boundary { completes, fails } => search
            .probes
            .values()
            .filter(|p| {
                (p.delay_ticks <= completes && !p.completed())
                    || (p.delay_ticks >= fails && p.completed())
            })
            .map(|p| p.delay_ticks)
            .collect(),
        _ => Vec::new(),
    };
    Boundary {
        scenario: base.name.clone(),
        series: series.clone(),
        period_us: base.scenario.run.period_us,
        bracket,
        probes: search.probes.into_values().collect(),
        disagreeing_ticks,
    }
}
