//! An operator or environment process: wait for the tip of tick `k`, answer with a force.

use super::{ReactiveTick, RoleError, RoleExit, crash_tick, on_wait_error, wait_start};
use teleop_transport::clock::monotonic_ns;
use teleop_transport::payload::{ForceSample, KinematicsSample, Pins};
use teleop_transport::service::{ROLE_BUFFER, Session};

use teleop_scenario::topology::Carries;
use teleop_scenario::{Process, Scenario};

/// Runs `role`, the operator or environment `process`, from the tick its start sample names
/// (never before `first_tick`): its tip channel in, its force channel out, as the topology
/// declares them.
pub fn run_reactive(
    role: &mut impl ReactiveTick,
    process: Process,
    session: &Session,
    scenario: &Scenario,
    first_tick: u64,
) -> Result<RoleExit, RoleError> {
    let (Some(input), Some(output)) = (
        process.input(Carries::Kinematics),
        process.output(Carries::Force),
    ) else {
        return Err(RoleError::NotReactive(process.name()));
    };
    let mut tip_in = session
        .open_channel::<KinematicsSample>(input)?
        .subscriber(ROLE_BUFFER)?;
    let mut force_out = session.open_channel::<ForceSample>(output)?.publisher()?;
    let run = &scenario.run;
    let mut link = scenario.link(input);
    let mut outputs = Pins::default();
    outputs[output.index()] = force_out.id();
    let start = match wait_start(session, process, outputs)? {
        Ok(start) => start,
        Err(exit) => return Ok(exit),
    };
    tip_in.pin_to(start.board.clone(), input.index());
    let crash = crash_tick(scenario, process);
    for k in start.first_tick.max(first_tick)..run.ticks() {
        if crash == Some(k) {
            std::process::abort(); // an injected crash
        }
        // The robots never skip a tick, so a reactive role waits for each one.
        let (tip, input_latency_ns) = match tip_in.wait_for(k, None) {
            Ok(Some((s, latency))) => (link.deliver(k, s.kinematics()), latency),
            Ok(None) => (link.take(k), 0),
            Err(e) => return on_wait_error(e),
        };
        let start = monotonic_ns();
        let f = role.step(k, tip.sample);
        let sample = ForceSample {
            f: ForceSample::field(&f),
            input_latency_ns,
            compute_ns: monotonic_ns() - start,
            input_rejected: link.invalid + tip_in.rejected(),
            input_foreign: tip_in.foreign,
            ..ForceSample::default()
        };
        force_out.publish(k, sample, 0)?;
    }
    Ok(RoleExit::Completed)
}
