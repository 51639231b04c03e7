//! `teleop role NAME`: one role process of a run, started by the supervisor. It drives the
//! role crate's step function through the run's channels; it never calls another role.

use std::path::Path;

use anyhow::{Context, Result};
use teleop_environment::Environment;
use teleop_master::Master;
use teleop_operator::Operator;
use teleop_shared::channel::clock::tighten_timer_slack;
use teleop_shared::channel::service::Session;
use teleop_shared::channel::shutdown;
use teleop_shared::scenario::{Channel, Process, Scenario};
use teleop_shared::tick::{self, MASTER, RoleExit, SLAVE};
use teleop_slave::Slave;

/// Runs `process` of run `run_id` with the resolved scenario at `scenario`.
pub fn run(process: Process, run_id: u64, scenario: &Path) -> Result<RoleExit> {
    shutdown::install();
    tighten_timer_slack();
    let scenario = Scenario::load(scenario, &[]).context("reading the run's scenario")?;
    let session = Session::new(run_id, process.name())?;
    let exit = match process {
        Process::Operator => tick::run_reactive(
            &mut Operator::new(&scenario),
            process,
            &session,
            Channel::MasterHandle,
            Channel::OperatorForce,
            &scenario,
        ),
        Process::Environment => tick::run_reactive(
            &mut Environment::new(&scenario),
            process,
            &session,
            Channel::SlaveTool,
            Channel::EnvironmentForce,
            &scenario,
        ),
        Process::Master => {
            tick::run_robot(&mut Master::new(&scenario), &session, &MASTER, &scenario)
        }
        Process::Slave => tick::run_robot(&mut Slave::new(&scenario), &session, &SLAVE, &scenario),
    };
    Ok(exit?)
}
