//! The in-process reference simulation: the four roles' step functions called in the tick
//! order of docs/runtime.md §2, with the channel semantics of docs/model.md §3.5 (delay, drop)
//! applied by the same `Link` the processes use.

use teleop_environment::Environment;
use teleop_master::Master;
use teleop_model::link::Link;
use teleop_model::signals::{
    Bilateral, ContactEstimate, Health, Kinematics, TaskVector, Telemetry, Trip,
};
use teleop_operator::Operator;
use teleop_scenario::{Channel, Scenario};
use teleop_slave::Slave;

pub use teleop_record::outcome::Outcome;
use teleop_record::trace::{TraceRow, estimates};

/// Runs `scenario` to the end (or to a safe stop), handing every row to `record`.
pub fn simulate(scenario: &Scenario, mut record: impl FnMut(&TraceRow)) -> Outcome {
    simulate_ticks(scenario, |row, _, _| record(row))
}

/// As `simulate`, handing `record` each row with the master's and the slave's telemetry.
pub fn simulate_ticks(
    scenario: &Scenario,
    mut record: impl FnMut(&TraceRow, &Telemetry, &Telemetry),
) -> Outcome {
    let mut simulation = Simulation::new(scenario);
    while let Some(tick) = simulation.step() {
        record(&tick.row, &tick.master, &tick.slave);
    }
    simulation
        .outcome()
        .expect("a finished simulation has an outcome")
}

/// One tick of the reference: its trace row, the two robots' telemetry and what each role
/// published on its channels (before any link's delay or loss), for run.mcap.
#[derive(Debug, Clone, Copy)]
pub struct Tick {
    /// The row.
    pub row: TraceRow,
    /// The master's telemetry.
    pub master: Telemetry,
    /// The slave's telemetry.
    pub slave: Telemetry,
    /// `master/handle` and `slave/tool`.
    pub tips: [Kinematics; 2],
    /// `operator/force` (`f_h`) and `environment/force` (`f_e`).
    pub forces: [TaskVector; 2],
    /// `master/to-slave` and `slave/to-master`.
    pub bilateral: [Bilateral; 2],
    /// `slave/contact`.
    pub contact: ContactEstimate,
}

/// The reference run as a stepper: one tick per `step`, so that a caller can advance it beside
/// something else (the supervisor compares a run with it row by row) without keeping a trace.
pub struct Simulation {
    links: Links,
    master: Master,
    slave: Slave,
    operator: Operator,
    environment: Environment,
    period_s: f64,
    ticks: u64,
    recover: bool,
    k: u64,
    outcome: Option<Outcome>,
}

/// The seven links of the tick order, one per channel that carries a sample between two roles.
struct Links {
    handle: Link<Kinematics>,
    tool: Link<Kinematics>,
    operator_force: Link<TaskVector>,
    environment_force: Link<TaskVector>,
    to_slave: Link<Bilateral>,
    to_master: Link<Bilateral>,
    contact: Link<ContactEstimate>,
}

impl Simulation {
    /// The reference of `scenario`, before tick 0. An external plant is simulated as the
    /// built-in one (no driver runs in-process): what a run on a perfect driver equals.
    pub fn new(scenario: &Scenario) -> Self {
        let built_in = scenario.with_built_in_plants();
        let scenario = &built_in;
        Simulation {
            links: Links {
                handle: scenario.link(Channel::MasterHandle),
                tool: scenario.link(Channel::SlaveTool),
                operator_force: scenario.link(Channel::OperatorForce),
                environment_force: scenario.link(Channel::EnvironmentForce),
                to_slave: scenario.link(Channel::MasterToSlave),
                to_master: scenario.link(Channel::SlaveToMaster),
                contact: scenario.link(Channel::SlaveContact),
            },
            master: Master::new(scenario),
            slave: Slave::new(scenario),
            operator: Operator::new(scenario),
            environment: Environment::new(scenario),
            period_s: scenario.run.period_s(),
            ticks: scenario.run.ticks(),
            recover: scenario.safety.recover,
            k: 0,
            outcome: None,
        }
    }

    /// Runs the next tick; `None` once the run has ended (see `outcome`).
    pub fn step(&mut self) -> Option<Tick> {
        if self.outcome.is_some() {
            return None;
        }
        let k = self.k;
        if k >= self.ticks {
            self.outcome = Some(Outcome::Completed);
            return None;
        }
        let links = &mut self.links;
        // 1. robots publish their tips
        let handle = self.master.handle();
        let tool = self.slave.tool();
        // 2. operator and environment answer
        let f_h = self
            .operator
            .step(k, links.handle.deliver(k, handle).sample);
        let f_e = self.environment.step(links.tool.deliver(k, tool).sample);
        // 3. the four bilateral channels
        let to_slave = self.master.to_slave(links.operator_force.deliver(k, f_h));
        let to_master = self
            .slave
            .to_master(links.environment_force.deliver(k, f_e));
        let contact = self.slave.contact();
        // 4. control and integration
        self.master.take_contact(links.contact.deliver(k, contact));
        let tm = self.master.step(links.to_master.deliver(k, to_master));
        let ts = self.slave.step(links.to_slave.deliver(k, to_slave));

        let row = TraceRow {
            tick: k,
            t: k as f64 * self.period_s,
            x_m: handle.x.into(),
            x_s: tool.x.into(),
            v_m: handle.v.into(),
            v_s: tool.v.into(),
            f_h: f_h.into(),
            f_e: f_e.into(),
            f_m: tm.command.into(),
            f_s: ts.command.into(),
            theta_m: estimates(&tm),
            theta_s: estimates(&ts),
        };
        self.k += 1;
        if let Some((robot, trip)) = stop_reason(tm.health, ts.health, self.recover) {
            self.outcome = Some(Outcome::SafeStop {
                tick: k,
                robot,
                trip,
            });
        }
        Some(Tick {
            row,
            master: tm,
            slave: ts,
            tips: [handle, tool],
            forces: [f_h, f_e],
            bilateral: [to_slave, to_master],
            contact,
        })
    }

    /// How the run ended, once `step` has returned `None` (or the last row was a safe stop).
    pub fn outcome(&self) -> Option<Outcome> {
        self.outcome.clone()
    }

    /// Runs the rest of the reference, discarding its rows, and returns how it ends.
    pub fn finish(&mut self) -> Outcome {
        while self.step().is_some() {}
        self.outcome()
            .expect("a finished simulation has an outcome")
    }
}

/// Why a run stops at a tick, from the two robots' health: a tripped guard, or a safe state
/// that the scenario does not allow to recover from (master first). Both drivers use this rule,
/// so their traces end at the same row.
pub fn stop_reason(master: Health, slave: Health, recover: bool) -> Option<(&'static str, Trip)> {
    [("master", master), ("slave", slave)]
        .into_iter()
        .find_map(|(robot, health)| match health {
            Health::Tripped(trip) => Some((robot, trip)),
            Health::SafeState if !recover => Some((robot, Trip::Watchdog)),
            _ => None,
        })
}
