//! The supervisor's watch over a run, from the roles' ready words to the end: a thin loop that
//! gathers what happened (reaped children, the recorder's samples, ready words, the clock,
//! signals), feeds it to the state machine of `decide` and carries out what it decides.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use teleop_scenario::topology::READY;
use teleop_scenario::{Channel, Process, Scenario};
use teleop_transport::clock::monotonic_ns;
use teleop_transport::payload::{
    LinkSample, Pins, PublisherId, ReadySample, RecordedSample, StartSample, publisher_id_value,
};
use teleop_transport::pin::publisher_pid;
use teleop_transport::port::{Inbox, Outbox};
use teleop_transport::service::{ChannelService, Session};
use teleop_transport::shutdown;
use tracing::{debug, error, info, warn};

use super::cleaner::{Cleaner, Death};
use super::decide::{Action, Event, Progress, Rules, Signal, Supervision};
use super::launch::{RoleProcess, spawn, spawn_link};
use super::recorder::Recorder;
use super::status::{Status, fault_line};
use teleop_record::outcome::Outcome;
use teleop_record::summary::{Detected, FaultEntry, Intrusion, Seen};

/// How often the loop drains the recorder when nothing wakes it sooner: no channel wakes the
/// supervisor per sample (a robot's publish would wake another CPU for the record), so this is
/// the recorder's pace, and the grain of the clock's events (silence, a stop's end, the
/// reaction time). 2 ms holds far less than a subscriber's buffer even in lockstep.
const DRAIN_EVERY_NS: u64 = 2_000_000;

/// What a restart needs to start a role again.
pub struct Respawn {
    /// The run id.
    pub run_id: u64,
    /// The run's resolved scenario.
    pub scenario: std::path::PathBuf,
    /// Where the roles are pinned, at what realtime priority.
    pub placement: super::launch::Placement,
    /// A site's link: its `teleop link` arguments and the roles it speaks for.
    pub link: Option<(Vec<String>, [Process; 2])>,
}

/// The supervisor's ends of the control services.
pub struct Control {
    /// `START`: the supervisor's answer.
    pub start: Outbox<StartSample>,
    /// `READY`: the roles' word; its listener is the supervisor inbox's.
    pub ready: Inbox<ReadySample>,
    /// `RECORDED`: how far the recorder is, which holds lockstep's robots back.
    pub recorded: Outbox<RecordedSample>,
    /// Per channel, the publisher its producer announced: every start sample carries it.
    pub pins: Pins,
    /// Ready words read before the watch began (a site's link's, read while waiting for its
    /// handshake).
    pub early: Vec<(ReadySample, PublisherId)>,
    /// `LINK_FIGURES`, on a site.
    pub link: Option<Inbox<LinkSample>>,
    /// `SITE_READY`, on a site: said once this site's own roles are ready.
    pub site_ready: Option<Outbox<ReadySample>>,
    /// `STATUS`: what viewers see of the run.
    pub status: Status,
}

/// How the run went.
pub struct Watched {
    /// How it ended.
    pub outcome: Outcome,
    /// The fault report: injected and detected, in order.
    pub log: Vec<FaultEntry>,
    /// CLOCK_MONOTONIC of tick 0, if the run started.
    pub t0_ns: Option<u64>,
    /// The site's link's latest figures.
    pub link: Option<LinkSample>,
}

/// Watches the run from the four freshly spawned `children` until it ends; `channels` are the
/// run's channel services, in `Channel::ALL` order, looked at for foreign publishers; `cleaner`
/// removes what each unclean death left in iceoryx2.
#[allow(clippy::too_many_arguments)] // one call, from `supervise`
pub fn watch(
    scenario: &Scenario,
    rules: Rules,
    session: &Session,
    cleaner: &mut Cleaner,
    recorder: &mut Recorder,
    children: &mut [RoleProcess],
    respawn: &Respawn,
    control: &mut Control,
    channels: &[ChannelService],
    progress: bool,
) -> Result<Watched> {
    let pids = Process::ALL.map(|p| child(children, p).pid() as u32);
    let mut machine = Supervision::new(rules, pids, monotonic_ns());
    let mut events: VecDeque<Event> = VecDeque::new();
    let mut actions: Vec<Action> = Vec::new();
    let mut watched = Watched {
        outcome: Outcome::Completed,
        log: Vec::new(),
        t0_ns: None,
        link: None,
    };
    let mut told_safe = [None; 2];
    let mut told_safe_stop = false;
    let mut told_recorded = 0;
    // This site's own roles whose ready word was taken (a site says so once all are).
    let mut own_ready: Vec<Process> = Vec::new();
    // Foreign publishers already in the report: service, publisher, how seen.
    let mut intruders: Vec<Intruder> = Vec::new();
    let bar = progress_bar(progress, scenario.run.ticks());
    let started = Instant::now();
    let mut next_interval = Duration::from_secs(1);
    while !machine.is_done() {
        // Woken by a ready word, the reaper or the cleaner (all notify the inbox event), a
        // signal, or the recorder's pace.
        control.ready.wait_wakeup(Some(DRAIN_EVERY_NS));
        let now = monotonic_ns();
        // Reaped before the drain: whatever a dead child published is read below.
        let mut exited = Vec::new();
        for c in children.iter_mut() {
            if c.is_driver() {
                if c.exit.is_none() && c.poll() {
                    let status = c.exit.expect("reaped");
                    events.push_back(Event::DriverEnded {
                        driver: c.process,
                        status,
                    });
                }
                continue;
            }
            if c.exit.is_none() && c.poll() {
                // A link's end is the end, here, of the roles it speaks for.
                let ended = if c.is_link() {
                    c.speaks_for.clone()
                } else {
                    vec![c.process]
                };
                for p in ended {
                    exited.push((p, c.pid() as u32, c.exit));
                }
            }
        }
        recorder.drain()?;
        let mut words = std::mem::take(&mut control.early);
        while let Some((word, _)) = control.ready.try_receive()? {
            words.push((word, control.ready.last_origin));
        }
        if let Some(link) = &mut control.link {
            while let Some((figures, _)) = link.try_receive()? {
                watched.link = Some(figures);
            }
        }
        for (word, origin) in words {
            // A link's own word (its handshake) names no role.
            let Some(&process) = Process::ALL.get(word.process as usize) else {
                continue;
            };
            let said = announce(scenario, process, &word, origin, children, recorder);
            if said == Said::Forged && !intruders.contains(&(READY, origin, READY_WORD)) {
                intruders.push((READY, origin, READY_WORD));
                let recorded = recorder.complete_rows() as u64;
                let entry = intrusion(READY, recorded, origin, READY_WORD);
                report(&mut watched.log, entry);
            }
            if said == Said::Taken {
                let own = respawn
                    .link
                    .as_ref()
                    .is_none_or(|(_, r)| !r.contains(&process));
                if own && !own_ready.contains(&process) {
                    own_ready.push(process);
                    if own_ready.len() == 2
                        && let Some(site_ready) = &mut control.site_ready
                    {
                        let word = ReadySample {
                            pid: std::process::id(),
                            ..ReadySample::default()
                        };
                        site_ready.publish(0, word, 0)?;
                    }
                }
                for c in outputs(scenario, process) {
                    control.pins[c.index()] = word.outputs[c.index()];
                }
                debug!(process = process.name(), pid = word.pid, "ready");
                events.push_back(Event::Ready {
                    process,
                    pid: word.pid,
                    at: now,
                });
                if word.t0_ns != 0 {
                    events.push_back(Event::StartAt { t0: word.t0_ns });
                }
            }
        }
        let done = recorder.complete_rows() as u64;
        if done != told_recorded {
            told_recorded = done;
            let word = RecordedSample {
                ticks: done,
                ..RecordedSample::default()
            };
            control.recorded.publish(done, word, 0)?;
        }
        bar.set_position(done);
        foreign_samples(recorder, &mut intruders, &mut watched.log);
        let second = started.elapsed() >= next_interval;
        if second || exited.iter().any(|(_, _, e)| e.is_some_and(|e| !e.clean())) {
            // A process holding a channel's only publisher slot before its producer (which
            // then fails to start) is found here, while the slot is still taken.
            foreign_publishers(
                channels,
                &control.pins,
                children,
                done,
                &mut intruders,
                &mut watched.log,
            );
        }
        for c in children.iter_mut() {
            // Once the roles tick (their set-up done), then once a second.
            if second || (c.peak_rss_kib.is_none() && done > 0) {
                c.sample_memory();
            }
        }
        if second {
            control.status.close_second(recorder, now);
            recorder.close_interval(next_interval)?;
            recorder.flush()?;
            next_interval += Duration::from_secs(1);
        }
        let (t0, log) = (watched.t0_ns, &watched.log);
        control.status.publish_due(now, recorder, t0, log)?;
        // A robot's safe state before the progress of the same drain: a survivor that went safe
        // and then ran on past its reaction tick, both in one batch of telemetry, is judged safe
        // (the progress alone would end the run without it: a loaded test run saw "master never
        // safe" in faults::killing_each_process_is_detected_and_the_survivors_go_safe).
        for (r, robot) in [Process::Master, Process::Slave].into_iter().enumerate() {
            if let Some(tick) = recorder.first_safe[r]
                && told_safe[r] != Some(tick)
            {
                if told_safe[r].is_none() {
                    warn!(
                        robot = robot.name(),
                        tick,
                        "the {} reported its safe state",
                        robot.name()
                    );
                }
                told_safe[r] = Some(tick);
                events.push_back(Event::RobotSafe { robot, tick });
            }
        }
        events.push_back(Event::Progress(Progress {
            at: now,
            recorded: done,
            last_heard: recorder.last_heard,
            next_tick: Process::ALL.map(|p| recorder.first_missing_tick(p)),
        }));
        // Taken before this wake-up's deaths are handed over: each answer follows its exit.
        for (death, cleaned) in cleaner.answers() {
            let cleaned = cleaned.unwrap_or_else(|| {
                // A restart must still not meet the dead node's ports.
                warn!(
                    process = death.process.name(),
                    "the cleaner thread has ended: removing the dead nodes on the watch"
                );
                session.clean_dead_nodes()
            });
            events.push_back(Event::DeadNodesCleaned {
                process: death.process,
                pid: death.pid,
                cleaned,
            });
        }
        // A death decides the run before a safe stop seen in the same wake-up (below); clean
        // exits do not: roles that ended on their own after a safe stop, reaped in the wake-up
        // whose drain completed its row, end the run as that safe stop (a loaded test run saw
        // such a run end as failed, "every process ended, but only 520 of 2000 ticks").
        let deaths = exited
            .iter()
            .any(|(_, _, end)| end.is_some_and(|e| !e.clean()));
        if !deaths {
            push_safe_stop(respawn, recorder, now, &mut told_safe_stop, &mut events);
        }
        for (process, pid, end) in exited {
            let Some(status) = end else { continue };
            // What a killed process left stays until someone removes it: tens of ms, which
            // this loop does not wait for (the machine holds a restart until the answer).
            if !status.clean() {
                cleaner.hand(Death { process, pid });
            }
            events.push_back(Event::ChildExited {
                process,
                pid,
                at: now,
                status,
            });
        }
        if deaths {
            push_safe_stop(respawn, recorder, now, &mut told_safe_stop, &mut events);
        }
        if shutdown::requested().is_some() {
            events.push_back(Event::Interrupted);
        }
        while let Some(event) = events.pop_front() {
            machine.on(event, &mut actions);
            for action in actions.drain(..) {
                if let Some(next) =
                    carry_out(action, children, recorder, respawn, control, &mut watched)?
                {
                    events.push_back(next);
                }
            }
        }
    }
    bar.finish_and_clear();
    Ok(watched)
}

/// A safe stop the recorder's rows (or a partition) show, once.
fn push_safe_stop(
    respawn: &Respawn,
    recorder: &Recorder,
    now: u64,
    told_safe_stop: &mut bool,
    events: &mut VecDeque<Event>,
) {
    // Where a wake-up reaped a death, after it (the deaths were reaped before the drain): a
    // survivor's safe stop that a death caused is taken in after the death has decided the run
    // (a loaded test run saw a killed environment's run end as the slave's watchdog, not as
    // failed).
    //
    // A site whose link is silent completes no row, so the reference's rule above never
    // sees its robot's safe state: the robot's own word and the other site's silence do.
    if recorder.safe_stop.is_none()
        && !*told_safe_stop
        && let Some((robot, tick, trip)) = partitioned(respawn, recorder, now)
    {
        *told_safe_stop = true;
        events.push_back(Event::SafeStop { robot, tick, trip });
    }
    if let Some(s) = recorder.safe_stop
        && !*told_safe_stop
    {
        *told_safe_stop = true;
        events.push_back(Event::SafeStop {
            robot: s.robot,
            tick: s.tick,
            trip: s.trip,
        });
    }
}

/// Does what the machine decided; returns what came of a restart.
fn carry_out(
    action: Action,
    children: &mut [RoleProcess],
    recorder: &mut Recorder,
    respawn: &Respawn,
    control: &mut Control,
    watched: &mut Watched,
) -> Result<Option<Event>> {
    match action {
        Action::Start { t0_ns } => {
            info!(t0_ns, "every role is ready: the run starts");
            watched.t0_ns = Some(t0_ns);
            let sample = StartSample {
                t0_ns,
                pins: control.pins,
                ..StartSample::default()
            };
            control.start.publish(0, sample, 0)?;
        }
        Action::Signal { process, signal } => {
            debug!(process = process.name(), ?signal, "signalling");
            child(children, process).signal(match signal {
                Signal::Kill => libc::SIGKILL,
                Signal::Stop => libc::SIGSTOP,
                Signal::Continue => libc::SIGCONT,
            })
        }
        Action::Restart { process, from_tick } => {
            warn!(
                process = process.name(),
                from_tick,
                "restarting the {}",
                process.name()
            );
            let slot = children
                .iter()
                .position(|c| c.is(process))
                .expect("every role has a child");
            if children[slot].is_link() && children[slot].exit.is_none() {
                // Restarted already, for the other role it speaks for.
                return Ok(Some(Event::Spawned {
                    process,
                    pid: children[slot].pid() as u32,
                    at: monotonic_ns(),
                }));
            }
            let spawned = match &respawn.link {
                Some((args, remote)) if children[slot].is_link() => {
                    spawn_link(args, *remote, respawn.run_id, &respawn.placement)
                }
                _ => {
                    let args = resume_args(process, from_tick, recorder);
                    spawn(
                        process,
                        respawn.run_id,
                        &respawn.scenario,
                        &respawn.placement,
                        &args,
                    )
                }
            };
            let event = match spawned {
                Ok(new) => {
                    let pid = new.pid() as u32;
                    debug!(process = process.name(), pid, "restarted");
                    children[slot] = new;
                    Event::Spawned {
                        process,
                        pid,
                        at: monotonic_ns(),
                    }
                }
                Err(e) => {
                    let e = format!("{e:#}");
                    error!(
                        process = process.name(),
                        "restarting the {}: {e}",
                        process.name()
                    );
                    Event::SpawnFailed { process, error: e }
                }
            };
            return Ok(Some(event));
        }
        Action::Resume {
            process,
            pid,
            from_tick,
            tick,
        } => {
            info!(
                process = process.name(),
                pid,
                lost = tick - from_tick,
                "the restarted {} resumes at tick {tick}",
                process.name()
            );
            recorder.skip(from_tick, tick);
            // The roles already running take the restarted one's new publishers from it too.
            let sample = StartSample {
                t0_ns: watched.t0_ns.unwrap_or_default(),
                first_tick: tick,
                to_pid: pid,
                pins: control.pins,
                ..StartSample::default()
            };
            control.start.publish(0, sample, 0)?;
        }
        Action::Log(entry) => report(&mut watched.log, entry),
        Action::Stop(outcome) => {
            match outcome.reason() {
                None => info!(
                    outcome = outcome.word(),
                    "ending the run: every tick is recorded"
                ),
                Some(reason) => warn!(outcome = outcome.word(), "ending the run: {reason}"),
            }
            watched.outcome = outcome;
        }
    }
    Ok(None)
}

/// Adds `entry` to the fault report `log`, and says it: what the supervisor saw as a warning
/// (a robot's safe state was said when it came), what it did as information.
fn report(log: &mut Vec<FaultEntry>, entry: FaultEntry) {
    let line = fault_line(&entry);
    match &entry {
        FaultEntry::Scenario(_) | FaultEntry::Detected(Detected::FirstSafe { .. }) => {
            debug!("fault report: {line}")
        }
        FaultEntry::Injected(_) => info!("injected: {line}"),
        FaultEntry::Detected(Detected::HeardAgain { .. }) => info!("detected: {line}"),
        FaultEntry::Detected(Detected::ProcessEnded(e)) => warn!(
            detection_latency_ms = e.detection_latency_ms,
            reaction = e.reaction.as_str(),
            "detected: {line}"
        ),
        FaultEntry::Detected(Detected::Intrusion(i)) => warn!(
            seen = i.seen.name(),
            publisher = i.publisher.as_str(),
            "detected: {line}"
        ),
        FaultEntry::Detected(_) => warn!("detected: {line}"),
    }
    log.push(entry);
}

/// A foreign publisher in the report: the service, the publisher, how it was seen (each is
/// reported once).
type Intruder = (&'static str, PublisherId, Seen);
/// `seen` of an intrusion: a sample reached the recorder.
const SAMPLE: Seen = Seen::Sample;
/// `seen`: found on the service.
const PUBLISHER: Seen = Seen::Publisher;
/// `seen`: a ready word spoke for a role.
const READY_WORD: Seen = Seen::ReadyWord;

/// On a site: its robot, safe (or tripped) as it reported, while every process of the other site
/// has been silent past `SILENT_AFTER`: the link is down, and the run ends as the robot's
/// safety rule says (a safe state ends it unless `safety.recover`).
fn partitioned(
    respawn: &Respawn,
    recorder: &Recorder,
    now: u64,
) -> Option<(&'static str, u64, teleop_model::signals::Trip)> {
    let (_, remote) = respawn.link.as_ref()?;
    let robot = [Process::Master, Process::Slave]
        .into_iter()
        .find(|p| !remote.contains(p))?;
    let r = robot.robot_index()?;
    let tick = recorder.first_safe[r]?;
    let health = recorder.first_unhealthy[r]?;
    let silent = remote
        .iter()
        .all(|p| now.saturating_sub(recorder.last_heard[p.index()]) > super::decide::SILENT_AFTER);
    if !silent {
        return None;
    }
    let healthy = teleop_model::signals::Health::Nominal;
    let (master, slave) = match robot {
        Process::Master => (health, healthy),
        _ => (healthy, health),
    };
    let (robot, trip) = teleop_reference::stop_reason(master, slave, recorder.recover)?;
    Some((robot, tick, trip))
}

/// The child that is `process`: the role, or on a site the link that speaks for it.
fn child(children: &[RoleProcess], process: Process) -> &RoleProcess {
    children
        .iter()
        .find(|c| c.is(process))
        .expect("every role has a child")
}

/// The channels `process` publishes in `scenario`'s run (a robot's torques only to a driver).
pub(crate) fn outputs(scenario: &Scenario, process: Process) -> impl Iterator<Item = Channel> + '_ {
    Channel::ALL
        .into_iter()
        .filter(move |c| c.spec().producer == process && c.active_in(scenario))
}

/// What a ready word turned out to be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Said {
    /// The word of the role's current child: its publishers are announced.
    Taken,
    /// An earlier incarnation's word: nothing to do.
    Stale,
    /// Published by a process other than the one it names, or announcing publishers that are
    /// not that process's own (the ready service has room for several publishers).
    Forged,
}

/// Whether a ready word is the word of the process it names: published by the pid it gives, every
/// publisher it announces on the role's output channels that process's own, and that process the
/// role's current child. If so, the recorder's subscribers are pinned to those publishers (before
/// any start sample lets the role publish).
fn announce(
    scenario: &Scenario,
    process: Process,
    word: &ReadySample,
    origin: PublisherId,
    children: &[RoleProcess],
    recorder: &mut Recorder,
) -> Said {
    let own = |id: PublisherId| publisher_id_value(id) != 0 && publisher_pid(id) == word.pid;
    if !own(origin) || !outputs(scenario, process).all(|c| own(word.outputs[c.index()])) {
        return Said::Forged;
    }
    if word.pid != child(children, process).pid() as u32 {
        return Said::Stale;
    }
    for c in outputs(scenario, process) {
        recorder.pin(c, word.outputs[c.index()]);
    }
    Said::Taken
}

/// Reports, once per foreign publisher and channel, the first sample of it that reached the
/// recorder (which rejected it, as the channel's consumer did).
fn foreign_samples(recorder: &Recorder, intruders: &mut Vec<Intruder>, log: &mut Vec<FaultEntry>) {
    for (c, (_, last)) in Channel::ALL.into_iter().zip(recorder.foreign_samples()) {
        let Some(f) = last else { continue };
        if intruders.contains(&(c.name(), f.publisher, SAMPLE)) {
            continue;
        }
        intruders.push((c.name(), f.publisher, SAMPLE));
        report(log, intrusion(c.name(), f.tick, f.publisher, SAMPLE));
    }
}

/// Reports, once each, live publishers on a channel's service other than the one its producer
/// announced or is about to (the producer's own process). Allocates and walks shared memory:
/// once a second, outside any 1 kHz path.
fn foreign_publishers(
    channels: &[ChannelService],
    pins: &Pins,
    children: &[RoleProcess],
    recorded: u64,
    intruders: &mut Vec<Intruder>,
    log: &mut Vec<FaultEntry>,
) {
    for (c, service) in Channel::ALL.into_iter().zip(channels) {
        // A driver's channel in a run without that driver has no producer to tell from others.
        let Some(producer) = children.iter().find(|r| r.is(c.spec().producer)) else {
            continue;
        };
        let producer = producer.pid() as u32;
        for id in service.publishers() {
            let pid = publisher_pid(id);
            // A dead process's publisher stays until its node is cleaned: no threat.
            let alive = std::path::Path::new(&format!("/proc/{pid}")).exists();
            let known = intruders.contains(&(c.name(), id, PUBLISHER));
            if id == pins[c.index()] || pid == producer || !alive || known {
                continue;
            }
            intruders.push((c.name(), id, PUBLISHER));
            report(log, intrusion(c.name(), recorded, id, PUBLISHER));
        }
    }
}

/// An intrusion entry: `publisher` on the service `channel` (a channel's name, or `READY`).
fn intrusion(channel: &'static str, tick: u64, publisher: PublisherId, seen: Seen) -> FaultEntry {
    FaultEntry::Detected(Detected::Intrusion(Intrusion {
        channel: channel.to_string(),
        tick,
        pid: publisher_pid(publisher),
        publisher: format!("{:032x}", publisher_id_value(publisher)),
        seen,
    }))
}

/// The `teleop role` arguments of a restarted process: the earliest tick it may run (its start
/// sample names the one it does) and, for a robot, its state as last recorded.
fn resume_args(process: Process, from_tick: u64, recorder: &Recorder) -> Vec<String> {
    let mut args = vec!["--resume-tick".to_string(), from_tick.to_string()];
    let robot = match process {
        Process::Master => Some(0),
        Process::Slave => Some(1),
        _ => None,
    };
    if let Some(r) = robot {
        let s = recorder.last_robot[r];
        let values: Vec<String> =
            s.x.iter()
                .chain(&s.v)
                .chain(&s.theta)
                .chain(&s.q[..s.joints])
                .map(|v| v.to_string())
                .collect();
        // One argument with `=`: a negative first value must not read as a flag.
        args.push(format!("--resume-state={}", values.join(",")));
    }
    args
}

fn progress_bar(progress: bool, ticks: u64) -> ProgressBar {
    if !progress {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(ticks);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} ticks {msg}")
            .expect("a valid template")
            .progress_chars("=> "),
    );
    bar
}
