//! What `teleop top` shows, decoded from the supervisor's `StatusSample`: plain owned values,
//! so that the drawing is a function of this alone (and is tested without a run).

use teleop_model::signals::Health;
use teleop_scenario::Channel;
use teleop_transport::payload::{
    ChannelStatus, NEVER, STATE_ENDED, STATE_RUNNING, StatusSample, field_text, health_of_codes,
};

/// Where the run is.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    /// The supervisor waits for its roles.
    Starting,
    /// Ticking.
    Running,
    /// Over; how, as the supervisor (or the run's summary) said, if it did.
    Ended {
        /// `completed`, `safe-stop: ...`, or `None` when nothing said.
        outcome: Option<String>,
    },
}

/// One channel's line.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelLine {
    /// Its name in the topology.
    pub name: &'static str,
    /// The supervisor's figures.
    pub figures: ChannelStatus,
}

/// One robot's line.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotLine {
    /// `master` or `slave`.
    pub name: &'static str,
    /// `nominal`, `safe state`, `tripped: workspace`.
    pub health: String,
    /// The first tick it reported its safe state.
    pub first_safe_tick: Option<u64>,
    /// A URDF arm's joints; 0 for the planar arm.
    pub joints: u32,
    /// The planar arm's `θ̂` (three), or a URDF arm's mass estimate per body, kg.
    pub estimates: [f64; 7],
    /// What it drives to zero, along x, y, z: the master's force error (N), the slave's
    /// position error (m).
    pub tracking_error: [f64; 3],
    /// Ticks ended after the next deadline.
    pub deadline_misses: u64,
    /// Inputs held because late.
    pub late_inputs: u64,
}

/// The whole screen's data.
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// The run id.
    pub run_id: u64,
    /// The scenario's name.
    pub scenario: String,
    /// `lockstep` or `realtime`.
    pub mode: &'static str,
    /// Where the run is.
    pub phase: Phase,
    /// Rows the recorder is done with.
    pub tick: u64,
    /// The run's ticks.
    pub ticks: u64,
    /// Since tick 0, s.
    pub elapsed_s: f64,
    /// Per channel, in the topology's order.
    pub channels: Vec<ChannelLine>,
    /// Master, slave.
    pub robots: Vec<RobotLine>,
    /// Faults injected or detected so far.
    pub faults: u64,
    /// The latest of them, newest first.
    pub last_faults: Vec<String>,
    /// The supervisor's CPU time for this status so far, s.
    pub cost_s: f64,
}

/// A robot's health in words, decoded as the recorder decodes telemetry (codes it does not know
/// are shown as such, never as nominal).
fn health_words(health: u32, trip: u32) -> String {
    match health_of_codes(health, trip) {
        Some(Health::Nominal) => "nominal".into(),
        Some(Health::SafeState) => "safe state".into(),
        Some(Health::Tripped(t)) => format!("tripped: {}", format!("{t:?}").to_lowercase()),
        None => format!("unknown code {health}/{trip}"),
    }
}

impl View {
    /// The view of run `run_id`'s status `s`.
    pub fn of(run_id: u64, s: &StatusSample) -> View {
        let phase = match s.state {
            STATE_RUNNING => Phase::Running,
            STATE_ENDED => Phase::Ended {
                outcome: Some(field_text(&s.outcome)).filter(|o| !o.is_empty()),
            },
            _ => Phase::Starting,
        };
        let robots = ["master", "slave"]
            .into_iter()
            .zip(&s.robots)
            .map(|(name, r)| RobotLine {
                name,
                health: health_words(r.health, r.trip),
                first_safe_tick: (r.first_safe_tick != NEVER).then_some(r.first_safe_tick),
                joints: r.joints,
                estimates: r.estimates,
                tracking_error: r.tracking_error,
                deadline_misses: r.deadline_misses,
                late_inputs: r.late_inputs,
            })
            .collect();
        View {
            run_id,
            scenario: field_text(&s.scenario),
            mode: if s.mode == 0 { "lockstep" } else { "realtime" },
            phase,
            tick: s.header.tick,
            ticks: s.ticks,
            elapsed_s: s.elapsed_ns as f64 / 1e9,
            // A driver's channels only once they carry something: a run without an external
            // plant has none, and the status does not say which runs have.
            channels: Channel::ALL
                .into_iter()
                .zip(&s.channels)
                .filter(|(c, figures)| c.driven_robot().is_none() || figures.received > 0)
                .map(|(c, figures)| ChannelLine {
                    name: c.name(),
                    figures: *figures,
                })
                .collect(),
            robots,
            faults: s.faults,
            last_faults: s
                .last_faults
                .iter()
                .map(|f| field_text(f))
                .filter(|f| !f.is_empty())
                .collect(),
            cost_s: s.cost_ns as f64 / 1e9,
        }
    }

    /// The run is over: keeps the last figures, says how it ended if known.
    pub fn ended(&mut self, outcome: Option<String>) {
        if !matches!(self.phase, Phase::Ended { outcome: Some(_) }) {
            self.phase = Phase::Ended { outcome };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_transport::payload::{RobotStatus, text_field};

    #[test]
    fn a_status_decodes_names_health_and_faults() {
        let mut s = StatusSample {
            ticks: 20_000,
            mode: 1,
            state: STATE_RUNNING,
            scenario: text_field("paper-fig4"),
            faults: 1,
            ..StatusSample::default()
        };
        s.header.tick = 1234;
        s.robots[1] = RobotStatus {
            health: 2,
            trip: 3,
            first_safe_tick: 1200,
            ..RobotStatus::default()
        };
        s.robots[0].first_safe_tick = NEVER;
        s.last_faults[0] = text_field("kill slave at row 998");
        let v = View::of(7, &s);
        assert_eq!(v.scenario, "paper-fig4");
        assert_eq!((v.mode, v.tick, v.ticks), ("realtime", 1234, 20_000));
        assert_eq!(v.phase, Phase::Running);
        let names: Vec<&str> = v.channels.iter().map(|c| c.name).collect();
        let between_roles: Vec<&str> = Channel::ALL
            .into_iter()
            .filter(|c| c.driven_robot().is_none())
            .map(|c| c.name())
            .collect();
        assert_eq!(names, between_roles);
        assert_eq!(v.robots[0].health, "nominal");
        assert_eq!(v.robots[0].first_safe_tick, None);
        assert_eq!(v.robots[1].health, "tripped: workspace");
        assert_eq!(v.robots[1].first_safe_tick, Some(1200));
        assert_eq!(v.last_faults, vec!["kill slave at row 998".to_string()]);
    }

    #[test]
    fn the_supervisor_s_outcome_is_kept_over_a_later_guess() {
        let s = StatusSample {
            state: STATE_ENDED,
            outcome: text_field("completed"),
            ..StatusSample::default()
        };
        let mut v = View::of(7, &s);
        v.ended(None);
        assert_eq!(
            v.phase,
            Phase::Ended {
                outcome: Some("completed".into())
            }
        );
    }
}
