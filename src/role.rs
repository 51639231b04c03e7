//! `teleop role NAME`: one role process of a run, started by the supervisor. It drives the
//! role crate's step function through the run's channels; it never calls another role.

use std::path::Path;

use anyhow::{Context, Result};
use teleop_environment::Environment;
use teleop_master::Master;
use teleop_model::robot::ResumeState;
use teleop_operator::Operator;
use teleop_scenario::{Process, Scenario};
use teleop_slave::Slave;
use teleop_tick::{RobotChannels, RoleExit};
use teleop_transport::clock::tighten_timer_slack;
use teleop_transport::service::Session;
use teleop_transport::shutdown;

/// Where a restarted role process picks up.
#[derive(Debug, Clone, Copy, Default)]
pub struct Resume {
    /// The first tick it runs.
    pub tick: u64,
    /// A robot's state as the run recorded it.
    pub state: ResumeState,
}

/// Runs `process` of run `run_id` with the resolved scenario at `scenario`, from the start or,
/// for a restarted process, from `resume`.
pub fn run(
    process: Process,
    run_id: u64,
    scenario: &Path,
    resume: Option<Resume>,
) -> Result<RoleExit> {
    shutdown::install();
    tighten_timer_slack();
    let scenario = Scenario::load(scenario, &[]).context("reading the run's scenario")?;
    let session = Session::new(run_id, process.name())?;
    let first = resume.map_or(0, |r| r.tick);
    let master = || match &resume {
        Some(r) => Master::resume(&scenario, &r.state),
        None => Master::new(&scenario),
    };
    let slave = || match &resume {
        Some(r) => Slave::resume(&scenario, &r.state),
        None => Slave::new(&scenario),
    };
    let exit = match process {
        Process::Operator => teleop_tick::run_reactive(
            &mut Operator::new(&scenario),
            process,
            &session,
            &scenario,
            first,
        ),
        Process::Environment => teleop_tick::run_reactive(
            &mut Environment::new(&scenario),
            process,
            &session,
            &scenario,
            first,
        ),
        Process::Master | Process::Slave => {
            let channels = RobotChannels::of(process).context("a robot's channels")?;
            match process {
                Process::Master => {
                    teleop_tick::run_robot(&mut master(), &session, &channels, &scenario, first)
                }
                _ => teleop_tick::run_robot(&mut slave(), &session, &channels, &scenario, first),
            }
        }
    };
    Ok(exit?)
}
