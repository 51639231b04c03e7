//! A robot process (master or slave): publish the tip, take the local force, exchange the
//! bilateral sample, step, publish telemetry, once a tick.

use super::backpressure::Backpressure;
use super::{
    LOCAL_BUDGET, Pacing, REMOTE_BUDGET, RobotTick, RoleError, RoleExit, crash_tick, on_wait_error,
    wait_start,
};
use teleop_model::signals::{Health, JointState};
use teleop_transport::clock::monotonic_ns;
use teleop_transport::payload::{
    BilateralSample, ContactSample, FLAG_LATE_INPUT, FLAG_SAFE, ForceSample, JointCommandSample,
    JointStateSample, KinematicsSample, Pins, TelemetrySample,
};
use teleop_transport::service::{ROLE_BUFFER, Session};

use teleop_scenario::topology::Carries;
use teleop_scenario::{Channel, Process, Scenario};

/// The channels of one robot, as the topology declares them.
#[derive(Debug, Clone, Copy)]
pub struct RobotChannels {
    /// Which process this is.
    pub process: Process,
    /// Its tip, to the local partner (operator or environment).
    pub sense: Channel,
    /// The local partner's force.
    pub local_in: Channel,
    /// To the other robot.
    pub remote_out: Channel,
    /// From the other robot.
    pub remote_in: Channel,
    /// Its telemetry.
    pub telemetry: Channel,
    /// The contact estimate it publishes (the slave) or takes in (the master).
    pub contact_out: Option<Channel>,
    /// See `contact_out`.
    pub contact_in: Option<Channel>,
    /// Its driver's joint state, when its arm is external (docs/drivers.md).
    pub joints_in: Channel,
    /// Its torques, to its driver.
    pub torque_out: Channel,
}

impl RobotChannels {
    /// The channels of robot `process` (master or slave); `None` for a process that is no robot.
    pub fn of(process: Process) -> Option<Self> {
        Some(RobotChannels {
            process,
            sense: process.output(Carries::Kinematics)?,
            local_in: process.input(Carries::Force)?,
            remote_out: process.output(Carries::Bilateral)?,
            remote_in: process.input(Carries::Bilateral)?,
            telemetry: process.output(Carries::Telemetry)?,
            contact_out: process.output(Carries::Contact),
            contact_in: process.input(Carries::Contact),
            joints_in: process.input(Carries::JointState)?,
            torque_out: process.output(Carries::JointCommand)?,
        })
    }
}

/// Runs `robot` through the ticks of `scenario` on its channels, from the tick its start
/// sample names (never before `first_tick`, which is 0 but for a restarted process).
pub fn run_robot(
    robot: &mut impl RobotTick,
    session: &Session,
    channels: &RobotChannels,
    scenario: &Scenario,
    first_tick: u64,
) -> Result<RoleExit, RoleError> {
    let mut sense_out = session
        .open_channel::<KinematicsSample>(channels.sense)?
        .publisher()?;
    let mut remote_out = session
        .open_channel::<BilateralSample>(channels.remote_out)?
        .publisher()?;
    let mut telemetry_out = session
        .open_channel::<TelemetrySample>(channels.telemetry)?
        .publisher()?;
    let mut local_in = session
        .open_channel::<ForceSample>(channels.local_in)?
        .subscriber(ROLE_BUFFER)?;
    let mut remote_in = session
        .open_channel::<BilateralSample>(channels.remote_in)?
        .subscriber(ROLE_BUFFER)?;
    let mut contact_out = match channels.contact_out {
        Some(c) => Some(session.open_channel::<ContactSample>(c)?.publisher()?),
        None => None,
    };
    let mut contact_in = match channels.contact_in {
        Some(c) => Some((
            session
                .open_channel::<ContactSample>(c)?
                .subscriber(ROLE_BUFFER)?,
            scenario.link(c),
        )),
        None => None,
    };
    // A driven arm: its driver's state in, its torques out (docs/drivers.md §4).
    let mut driver = match scenario.driver_of(channels.process) {
        Some(_) => Some((
            session
                .open_channel::<JointStateSample>(channels.joints_in)?
                .subscriber(ROLE_BUFFER)?,
            scenario.link::<JointState>(channels.joints_in),
            session
                .open_channel::<JointCommandSample>(channels.torque_out)?
                .publisher()?,
        )),
        None => None,
    };
    let run = &scenario.run;
    let mut backpressure = Backpressure::open(session, run.mode)?;
    let mut local_link = scenario.link(channels.local_in);
    let mut remote_link = scenario.link(channels.remote_in);
    let mut outputs = Pins::default();
    outputs[channels.sense.index()] = sense_out.id();
    outputs[channels.remote_out.index()] = remote_out.id();
    outputs[channels.telemetry.index()] = telemetry_out.id();
    if let (Some(c), Some(out)) = (channels.contact_out, &contact_out) {
        outputs[c.index()] = out.id();
    }
    if let Some((_, _, out)) = &driver {
        outputs[channels.torque_out.index()] = out.id();
    }
    let start = match wait_start(session, channels.process, outputs)? {
        Ok(start) => start,
        Err(exit) => return Ok(exit),
    };
    local_in.pin_to(start.board.clone(), channels.local_in.index());
    remote_in.pin_to(start.board.clone(), channels.remote_in.index());
    if let (Some(c), Some((inbox, _))) = (channels.contact_in, &mut contact_in) {
        inbox.pin_to(start.board.clone(), c.index());
    }
    if let Some((inbox, _, _)) = &mut driver {
        inbox.pin_to(start.board.clone(), channels.joints_in.index());
    }
    let pacing = Pacing::new(run.mode, start.t0_ns, run.period_us);
    let (mut late_inputs, mut deadline_misses) = (0u64, 0u64);
    let crash = crash_tick(scenario, channels.process);

    for k in start.first_tick.max(first_tick)..run.ticks() {
        if crash == Some(k) {
            std::process::abort(); // an injected crash
        }
        if let Err(e) = backpressure.wait(k) {
            return on_wait_error(e);
        }
        let (start, wake_late_ns) = pacing.begin(k);
        let mut flags = 0;
        if let Some((inbox, link, _)) = &mut driver {
            // Step 0: where the arm is at t_k, by the local force's deadline; late, the last
            // state is held and counted, and the driver's watchdog counts the tick.
            let arrival = match inbox.wait_for(k, pacing.deadline(k, LOCAL_BUDGET)) {
                Ok(Some((s, _))) => link.deliver(k, s.state()),
                Ok(None) => {
                    late_inputs += 1;
                    flags |= FLAG_LATE_INPUT;
                    link.take(k)
                }
                Err(e) => return on_wait_error(e),
            };
            robot.read_plant(arrival);
        }
        sense_out.publish(k, robot.sense().into(), 0)?;

        let (local_force, local_latency_ns) =
            match local_in.wait_for(k, pacing.deadline(k, LOCAL_BUDGET)) {
                Ok(Some((s, latency))) => (local_link.deliver(k, s.force()), latency),
                // Late: held, counted, flagged; the link still serves the tick (with a delay
                // it is due an older sample that did arrive).
                Ok(None) => {
                    late_inputs += 1;
                    flags |= FLAG_LATE_INPUT;
                    (local_link.take(k), 0)
                }
                Err(e) => return on_wait_error(e),
            };
        let outgoing = robot.measure(local_force);
        // Before the bilateral sample, which wakes the partner: it then finds this one there
        // and does not sleep a second time for it.
        if let Some(out) = &mut contact_out {
            let (sample, estimate) = ContactSample::of(&robot.contact());
            out.publish(k, sample, flags | estimate)?;
        }
        remote_out.publish(
            k,
            outgoing.into(),
            flags | BilateralSample::flags_of(&outgoing),
        )?;

        let (remote, remote_latency_ns) =
            match remote_in.wait_for_newest(k, pacing.deadline(k, REMOTE_BUDGET)) {
                Ok(Some((s, latency))) if s.header.tick == k => {
                    (remote_link.deliver(k, s.bilateral()), latency)
                }
                // Tick k's sample is late, an older one arrived: the newest that arrived is
                // used (a network between two sites; counted late all the same).
                Ok(Some((s, latency))) => {
                    late_inputs += 1;
                    flags |= FLAG_LATE_INPUT;
                    let arrival = remote_link.deliver_late(k, s.header.tick, s.bilateral());
                    (arrival, latency)
                }
                Ok(None) => {
                    late_inputs += 1;
                    flags |= FLAG_LATE_INPUT;
                    (remote_link.take(k), 0)
                }
                Err(e) => return on_wait_error(e),
            };
        if let Some((inbox, link)) = &mut contact_in {
            // Published just before the remote sample, so there by now but for a network; late,
            // the link serves the tick from what did arrive, as for the remote sample.
            let arrival = match inbox.wait_for_newest(k, pacing.deadline(k, REMOTE_BUDGET)) {
                Ok(Some((s, _))) if s.header.tick == k => link.deliver(k, s.estimate()),
                Ok(Some((s, _))) => link.deliver_late(k, s.header.tick, s.estimate()),
                Ok(None) => link.take(k),
                Err(e) => return on_wait_error(e),
            };
            robot.take_contact(arrival);
        }
        let compute_start = monotonic_ns();
        let telemetry = robot.step(remote);
        if let (Some((_, _, out)), Some((tau, wrench, clamped))) =
            (&mut driver, robot.plant_command())
        {
            let safe = match telemetry.health {
                Health::SafeState => FLAG_SAFE,
                _ => 0,
            };
            let command = JointCommandSample::of(tau, clamped as u32, &wrench);
            out.publish(k, command, flags | safe)?;
        }
        let end = monotonic_ns();
        if pacing.missed(k, end) {
            deadline_misses += 1;
        }
        let sample = TelemetrySample {
            local_latency_ns,
            remote_latency_ns,
            wake_late_ns,
            compute_ns: end - compute_start,
            tick_ns: end - start,
            late_inputs,
            deadline_misses,
            // The driver's refusals are the robot's own side's, as the local force's are.
            local_rejected: local_link.invalid
                + local_in.rejected()
                + driver.as_ref().map_or(0, |(inbox, link, _)| {
                    link.invalid + inbox.rejected() + robot.plant_refused()
                }),
            // The contact channel comes from the same partner: its refusals count as remote.
            remote_rejected: remote_link.invalid
                + remote_in.rejected()
                + contact_in
                    .as_ref()
                    .map_or(0, |(inbox, link)| link.invalid + inbox.rejected()),
            local_foreign: local_in.foreign
                + driver.as_ref().map_or(0, |(inbox, _, _)| inbox.foreign),
            remote_foreign: remote_in.foreign
                + contact_in.as_ref().map_or(0, |(inbox, _)| inbox.foreign),
            ..TelemetrySample::from_telemetry(&telemetry)
        };
        telemetry_out.publish(k, sample, flags)?;
    }
    Ok(RoleExit::Completed)
}
