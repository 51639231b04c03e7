//! How a run ended: the one outcome that `summary.json`, the exit code, the sweep and the
//! recovery of a cut run all report.

use std::fmt;

use serde::{Deserialize, Serialize};
use teleop_model::signals::Trip;

/// Which way a run ended: `summary.json`'s `outcome` word.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OutcomeKind {
    /// `completed`.
    Completed,
    /// `safe-stop`.
    SafeStop,
    /// `interrupted`.
    Interrupted,
    /// `failed`.
    Failed,
}

impl OutcomeKind {
    /// The word, as `summary.json`, `run.json` and the terminal spell it.
    pub fn name(self) -> &'static str {
        match self {
            OutcomeKind::Completed => "completed",
            OutcomeKind::SafeStop => "safe-stop",
            OutcomeKind::Interrupted => "interrupted",
            OutcomeKind::Failed => "failed",
        }
    }
}

impl fmt::Display for OutcomeKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// All `N` ticks ran.
    Completed,
    /// A robot's safety guard tripped at `tick`.
    SafeStop {
        /// The tick whose checks tripped (its row is the last of the trace).
        tick: u64,
        /// `master` or `slave`.
        robot: &'static str,
        /// What tripped.
        trip: Trip,
    },
    /// The user interrupted the run.
    Interrupted {
        /// Ticks completed.
        ticks: u64,
    },
    /// The runtime failed.
    Failed {
        /// Why.
        reason: String,
    },
}

impl Outcome {
    /// Which way it ended: `summary.json`'s `outcome`.
    pub fn kind(&self) -> OutcomeKind {
        match self {
            Outcome::Completed => OutcomeKind::Completed,
            Outcome::SafeStop { .. } => OutcomeKind::SafeStop,
            Outcome::Interrupted { .. } => OutcomeKind::Interrupted,
            Outcome::Failed { .. } => OutcomeKind::Failed,
        }
    }

    /// The word of `summary.json`'s `outcome`.
    pub fn word(&self) -> &'static str {
        self.kind().name()
    }

    /// `summary.json`'s `reason`.
    pub fn reason(&self) -> Option<String> {
        match self {
            Outcome::Completed => None,
            Outcome::SafeStop { tick, robot, trip } => {
                let what = match trip {
                    Trip::Watchdog => "watchdog",
                    _ => "safety guard",
                };
                Some(format!(
                    "{robot} {what} at tick {tick}: {}",
                    trip.describe()
                ))
            }
            Outcome::Interrupted { ticks } => Some(format!("interrupted after {ticks} ticks")),
            Outcome::Failed { reason } => Some(reason.clone()),
        }
    }
}
