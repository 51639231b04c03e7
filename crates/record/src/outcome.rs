//! How a run ended: the one outcome that `summary.json`, the exit code, the sweep and the
//! recovery of a cut run all report.

use teleop_model::signals::Trip;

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
    /// The word of `summary.json`'s `outcome`.
    pub fn word(&self) -> &'static str {
        match self {
            Outcome::Completed => "completed",
            Outcome::SafeStop { .. } => "safe-stop",
            Outcome::Interrupted { .. } => "interrupted",
            Outcome::Failed { .. } => "failed",
        }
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
