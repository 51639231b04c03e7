//! The driver's side of the protocol of docs/drivers.md §4: what a process that moves a robot's
//! arm runs, whatever the arm is. The arm itself (a device's SDK, a physics engine, the built-in
//! simulation) is behind `Arm`; this loop opens the two channels, says it is ready, takes the
//! start and keeps the tick contract of lockstep and realtime.

use teleop_model::signals::JointState;
use teleop_scenario::topology::Carries;
use teleop_scenario::{Process, Scenario};
use teleop_transport::payload::{JointCommandSample, JointStateSample, Pins};
use teleop_transport::service::{ROLE_BUFFER, Session};
use teleop_transport::sys::wait_readable;

use super::{Pacing, RoleError, RoleExit, on_wait_error, wait_start};

/// What a driver moves: the arm's state now, and a command to apply over the next period.
pub trait Arm {
    /// Where the arm is now: `q`, `q̇` and, if it measures one, the wrench on its tip.
    fn state(&mut self) -> JointState;
    /// Applies `command` (torques, and the runtime's contact wrench for an arm with no contact
    /// of its own) over one period. In lockstep this is one step; in realtime the arm moves by
    /// itself and the command replaces the last.
    fn apply(&mut self, command: &JointCommandSample);
}

/// Drives `arm` as `driver`'s process of `scenario`'s run through `session`, from the start
/// to the stop request that ends every driver (a driver never ends a run by itself).
pub fn run_driver(
    arm: &mut impl Arm,
    session: &Session,
    driver: Process,
    scenario: &Scenario,
) -> Result<RoleExit, RoleError> {
    let state_channel = driver
        .output(Carries::JointState)
        .ok_or(RoleError::NotReactive(driver.name()))?;
    let command_channel = driver
        .input(Carries::JointCommand)
        .ok_or(RoleError::NotReactive(driver.name()))?;
    let mut state_out = session
        .open_channel::<JointStateSample>(state_channel)?
        .publisher()?;
    let mut command_in = session
        .open_channel::<JointCommandSample>(command_channel)?
        .subscriber(ROLE_BUFFER)?;
    let mut outputs = Pins::default();
    outputs[state_channel.index()] = state_out.id();
    let start = match wait_start(session, driver, outputs)? {
        Ok(start) => start,
        Err(exit) => return Ok(exit),
    };
    command_in.pin_to(start.board.clone(), command_channel.index());
    let run = &scenario.run;
    let pacing = Pacing::new(run.mode, start.t0_ns, run.period_us);
    let ticks = run.ticks();
    for k in start.first_tick..ticks {
        pacing.begin(k);
        state_out.publish(k, JointStateSample::of(&arm.state()), 0)?;
        // Lockstep: the command of tick k, however long it takes (the supervisor stops the run
        // if its robot is gone). Realtime: until the next tick's start; a command not there by
        // then is skipped, and the arm goes on under the last.
        let deadline = pacing.deadline(k, 1.0);
        match command_in.wait_for(k, deadline) {
            Ok(Some((command, _))) => arm.apply(&command),
            Ok(None) => {}
            Err(e) => return on_wait_error(e),
        }
    }
    // The arm is the driver's to hold until it is told to stop (after the roles).
    while teleop_transport::shutdown::requested().is_none() {
        wait_readable(&[], Some(1_000_000_000));
    }
    Ok(RoleExit::Stopped(
        teleop_transport::shutdown::requested().unwrap_or(0),
    ))
}
