//! `teleop role NAME`: one role process of a run, started by the supervisor. It drives the
//! role crate's step function through the run's channels; it never calls another role.

use std::path::Path;
use std::process::ExitCode;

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

use crate::args::RoleArgs;

/// `teleop role`: the role process `args` name, from the start or from where the run recorded
/// it, with its memory locked if asked.
pub fn main(args: RoleArgs) -> Result<ExitCode> {
    let resume_state = args
        .resume_state
        .map(|s| parse_state(&s))
        .transpose()
        .map_err(anyhow::Error::msg)?;
    let resume = args.resume_tick.map(|tick| {
        let s = resume_state.unwrap_or_default();
        let at = |i: usize| s.get(i).copied().unwrap_or(0.0);
        Resume {
            tick,
            state: ResumeState {
                x: [at(0), at(1)],
                v: [at(2), at(3)],
                theta: [at(4), at(5), at(6)],
                joints: s.len().saturating_sub(PLANAR_STATE),
                q: std::array::from_fn(|i| at(PLANAR_STATE + i)),
            },
        }
    });
    if args.lock_memory {
        // Its failure shows in the summary (`memory_locked`, read from the role's VmLck).
        let _ = teleop_transport::sys::lock_memory();
    }
    let process: Process = args.process.into();
    tracing::debug!(
        process = process.name(),
        run_id = format!("{:016x}", args.run_id),
        from_tick = resume.map_or(0, |r| r.tick),
        "role starting"
    );
    let exit = run(process, args.run_id, &args.scenario, resume)?;
    tracing::debug!(process = process.name(), ?exit, "role ended");
    Ok(ExitCode::SUCCESS)
}

/// The values of `x1,x2,v1,v2,θ1,θ2,θ3`, before a URDF arm's joints.
const PLANAR_STATE: usize = 7;

/// `x1,x2,v1,v2,θ1,θ2,θ3`, then a URDF arm's `q1,…,qn` (n up to 7).
fn parse_state(s: &str) -> Result<Vec<f64>, String> {
    let values: Vec<f64> = s
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|e| format!("`{v}`: {e}")))
        .collect::<Result<_, _>>()?;
    let most = PLANAR_STATE + teleop_model::signals::MAX_JOINTS;
    if (PLANAR_STATE..=most).contains(&values.len()) {
        Ok(values)
    } else {
        Err(format!(
            "expected x1,x2,v1,v2,θ1,θ2,θ3 and up to {} joints, {PLANAR_STATE} to {most} values, got {}",
            teleop_model::signals::MAX_JOINTS,
            values.len()
        ))
    }
}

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
        Process::MasterDriver | Process::SlaveDriver => {
            anyhow::bail!(
                "{} is a driver, not a role: `teleop driver`",
                process.name()
            )
        }
    };
    Ok(exit?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_resume_state_is_the_planar_seven_values_then_up_to_seven_joints() {
        assert_eq!(parse_state("1,2,3,4,5,6,7").unwrap().len(), 7);
        assert_eq!(parse_state("-1,2,3,4,5,6,7,0.1,0.2").unwrap().len(), 9);
        assert_eq!(parse_state(&["0"; 14].join(",")).unwrap().len(), 14);
        for bad in ["1,2,3,4,5,6", &["0"; 15].join(","), "1,2,3,4,5,6,x"] {
            assert!(parse_state(bad).is_err(), "{bad}");
        }
    }
}
