//! The supervisor's watch over a running set: it records, injects the scenario's process faults
//! at their ticks, detects dead, crashed and silent processes off the 1 kHz path, and decides
//! when and how the run ends (RUNTIME.md §5).

use std::time::{Duration, Instant};

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{Value, json};
use teleop_scenario::{FaultKind, Mode, Process, RestartPolicy, Scenario};
use teleop_transport::clock::monotonic_ns;
use teleop_transport::payload::StartSample;
use teleop_transport::port::Outbox;
use teleop_transport::service::Session;
use teleop_transport::shutdown;

use super::launch::{RoleProcess, spawn};
use super::recorder::Recorder;
use crate::sim::Outcome;

/// A process silent this long (while alive) is reported hung.
const SILENT_AFTER: Duration = Duration::from_millis(100);

fn process_index(p: Process) -> usize {
    Process::ALL.iter().position(|&q| q == p).unwrap_or(0)
}

/// An injected process fault and where it stands.
struct Planned {
    kind: FaultKind,
    process: Process,
    at_tick: u64,
    duration: Option<Duration>,
    injected: Option<Instant>,
    resumed: bool,
}

/// What a restart needs to start a role again.
pub struct Respawn {
    /// The run id.
    pub run_id: u64,
    /// The run's resolved scenario.
    pub scenario: std::path::PathBuf,
    /// Where the roles are pinned.
    pub cpu: Option<usize>,
    /// CLOCK_MONOTONIC of tick 0.
    pub t0_ns: u64,
}

/// What the watch decided, and how long the record may still run to show the reaction.
struct Ending {
    outcome: Outcome,
    stop_at: Instant,
}

/// Watches the run until it ends; returns how, and the fault log of `summary.json`.
pub fn watch(
    scenario: &Scenario,
    session: &Session,
    recorder: &mut Recorder,
    children: &mut [RoleProcess],
    respawn: &Respawn,
    start: &mut Outbox<StartSample>,
    progress: bool,
) -> Result<(Outcome, Vec<Value>)> {
    // iceoryx2 hands its history to a new subscriber only when the publisher sends again: after
    // a restart the start signal is repeated until the new process has had time to read it.
    let mut repeat_start_until: Option<Instant> = None;
    let policy = &scenario.supervisor;
    let can_restart =
        policy.restart == RestartPolicy::OnFailure && scenario.run.mode == Mode::Realtime;
    let window = Duration::from_secs_f64(policy.restart_window_s);
    let mut restarts: [Vec<Instant>; 4] = Default::default();
    let ticks = scenario.run.ticks();
    let period = Duration::from_micros(scenario.run.period_us);
    let mut planned: Vec<Planned> = scenario
        .faults
        .iter()
        .filter(|f| !f.kind.is_channel_fault())
        .filter_map(|f| {
            Some(Planned {
                kind: f.kind,
                process: f.process?,
                at_tick: f.tick_window(scenario.run.period_s()).0,
                duration: f.duration_s.map(Duration::from_secs_f64),
                injected: None,
                resumed: false,
            })
        })
        .collect();
    let mut log: Vec<Value> = Vec::new();
    let mut reported_dead = [false; 4];
    let mut reported_silent = [false; 4];
    let mut ending: Option<Ending> = None;
    // Time enough for the survivors' watchdogs to fire and be recorded.
    let reaction = period * (scenario.safety.watchdog_ticks + 30) + Duration::from_millis(100);

    let bar = progress_bar(progress, ticks);
    let started = Instant::now();
    let mut next_interval = Duration::from_secs(1);
    let outcome = loop {
        // Woken by telemetry (the last sample of a tick), a signal, or every 20 ms.
        recorder.wait(20_000_000);
        recorder.drain()?;
        let done = recorder.complete_rows() as u64;
        let now = Instant::now();
        bar.set_position(done);
        if started.elapsed() >= next_interval {
            recorder.latency.close_interval(next_interval)?;
            recorder.flush()?;
            next_interval += Duration::from_secs(1);
        }

        inject(&mut planned, children, done, now, &mut log);
        if repeat_start_until.is_some_and(|t| now < t) {
            let sample = StartSample {
                t0_ns: respawn.t0_ns,
                ..StartSample::default()
            };
            start.publish(0, sample, 0)?;
        }

        if let Some(e) = &ending {
            let survivors_safe =
                [(Process::Master, 0), (Process::Slave, 1)]
                    .iter()
                    .all(|&(p, r)| {
                        children[process_index(p)].exit.is_some()
                            || recorder.first_safe[r].is_some()
                    });
            if survivors_safe || now >= e.stop_at {
                break ending
                    .take()
                    .map(|e| e.outcome)
                    .unwrap_or(Outcome::Completed);
            }
        }
        if recorder.safe_stop.is_some() || done == ticks {
            break Outcome::Completed;
        }
        if shutdown::requested().is_some() {
            break Outcome::Interrupted { ticks: done };
        }

        for c in children.iter_mut() {
            c.poll();
        }
        let mut replacements: Vec<(usize, RoleProcess)> = Vec::new();
        for (i, c) in children.iter().enumerate() {
            let Some(end) = c.exit else { continue };
            if reported_dead[i] || end.clean() {
                continue;
            }
            reported_dead[i] = true;
            let injected = planned
                .iter()
                .filter(|p| {
                    p.process == c.process && matches!(p.kind, FaultKind::Kill | FaultKind::Crash)
                })
                .find_map(|p| p.injected);
            let fault_tick = recorder.first_missing_tick(c.process);
            // Taken before the cleanup, which costs tens of milliseconds and is not detection.
            let detection_ms = injected.map(|t| t.elapsed().as_secs_f64() * 1e3);
            let cleaned = session.clean_dead_nodes();
            let mut entry = json!({
                "source": "detected",
                "what": "process ended",
                "process": c.process.name(),
                "how": end.describe(),
                "tick": fault_tick,
                "detection_latency_ms": detection_ms,
                "dead_nodes_cleaned": cleaned,
            });
            restarts[i].retain(|t| now.duration_since(*t) < window);
            if can_restart && restarts[i].len() < policy.max_restarts as usize && ending.is_none() {
                restarts[i].push(now);
                let resume_tick = restart(respawn, scenario, recorder, fault_tick);
                entry["reaction"] = format!("restarted; resumes at tick {resume_tick}").into();
                entry["restart"] = restarts[i].len().into();
                log.push(entry);
                let args = resume_args(c.process, resume_tick, recorder);
                match spawn(
                    c.process,
                    respawn.run_id,
                    &respawn.scenario,
                    respawn.cpu,
                    &args,
                ) {
                    Ok(child) => {
                        replacements.push((i, child));
                        repeat_start_until = Some(now + Duration::from_secs(2));
                    }
                    Err(e) => {
                        ending = Some(Ending {
                            outcome: Outcome::Failed {
                                reason: format!("restarting the {}: {e:#}", c.process.name()),
                            },
                            stop_at: now,
                        })
                    }
                }
                continue;
            }
            let reason = if can_restart && restarts[i].len() >= policy.max_restarts as usize {
                format!(
                    "the {} process ended ({}) at tick {fault_tick}, more than supervisor.max_restarts = {} times within {} s",
                    c.process.name(),
                    end.describe(),
                    policy.max_restarts,
                    policy.restart_window_s
                )
            } else {
                format!(
                    "the {} process ended ({}) at tick {fault_tick}",
                    c.process.name(),
                    end.describe()
                )
            };
            entry["reaction"] = "stop the run".into();
            log.push(entry);
            if ending.is_none() {
                ending = Some(Ending {
                    outcome: Outcome::Failed { reason },
                    stop_at: now + reaction,
                });
            }
        }
        for (i, child) in replacements.drain(..) {
            children[i] = child;
            reported_dead[i] = false;
            recorder.last_heard[i] = now;
        }
        for (i, c) in children.iter().enumerate() {
            let silent =
                c.exit.is_none() && now.duration_since(recorder.last_heard[i]) > SILENT_AFTER;
            if silent && !reported_silent[i] {
                log.push(json!({
                    "source": "detected",
                    "what": "process silent",
                    "process": c.process.name(),
                    "tick": recorder.first_missing_tick(c.process),
                    "silent_ms": SILENT_AFTER.as_millis() as u64,
                }));
            }
            if !silent && reported_silent[i] {
                log.push(json!({
                    "source": "detected",
                    "what": "process heard again",
                    "process": c.process.name(),
                    "tick": recorder.first_missing_tick(c.process).checked_sub(1),
                }));
            }
            reported_silent[i] = silent;
        }

        if children.iter().all(|c| c.exit.is_some()) {
            recorder.drain()?;
            let done = recorder.complete_rows() as u64;
            if done == ticks || recorder.safe_stop.is_some() {
                break Outcome::Completed;
            }
            break ending.take().map(|e| e.outcome).unwrap_or(Outcome::Failed {
                reason: format!(
                    "every process ended, but only {done} of {ticks} ticks were recorded"
                ),
            });
        }
    };
    bar.finish_and_clear();
    for (robot, first) in [
        ("master", recorder.first_safe[0]),
        ("slave", recorder.first_safe[1]),
    ] {
        if let Some(tick) = first {
            log.push(json!({ "source": "detected", "what": "first safe-state tick", "process": robot, "tick": tick }));
        }
    }
    Ok((outcome, log))
}

/// Prepares a restart of `process`, dead since `fault_tick`: the tick it resumes at (a few
/// ticks ahead of the clock, for the process to start), with the ticks in between left out.
fn restart(
    respawn: &Respawn,
    scenario: &Scenario,
    recorder: &mut Recorder,
    fault_tick: u64,
) -> u64 {
    let period_ns = scenario.run.period_us * 1000;
    let now_tick = monotonic_ns().saturating_sub(respawn.t0_ns) / period_ns;
    // Starting a process takes some tens of ms here: resume 50 ticks ahead.
    let resume = (now_tick + 50).max(fault_tick).min(scenario.run.ticks());
    recorder.skip(fault_tick, resume);
    resume
}

/// The `teleop role` arguments of a restarted process.
fn resume_args(process: Process, tick: u64, recorder: &Recorder) -> Vec<String> {
    let mut args = vec!["--resume-tick".to_string(), tick.to_string()];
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
                .map(|v| v.to_string())
                .collect();
        // One argument with `=`: a negative first value must not read as a flag.
        args.push(format!("--resume-state={}", values.join(",")));
    }
    args
}

/// Fires the process faults that are due, and resumes stopped processes whose time is up.
fn inject(
    planned: &mut [Planned],
    children: &[RoleProcess],
    done: u64,
    now: Instant,
    log: &mut Vec<Value>,
) {
    for p in planned.iter_mut() {
        let child = &children[process_index(p.process)];
        if p.injected.is_none() && done >= p.at_tick {
            p.injected = Some(now);
            match p.kind {
                FaultKind::Kill => child.signal(libc::SIGKILL),
                FaultKind::Stop => child.signal(libc::SIGSTOP),
                // The role aborts itself at its tick; nothing to send.
                _ => {}
            }
            log.push(json!({
                "source": "injected",
                "kind": format!("{:?}", p.kind).to_lowercase(),
                "process": p.process.name(),
                "tick": p.at_tick,
                "recorded_tick": done,
            }));
        }
        if p.kind == FaultKind::Stop
            && !p.resumed
            && let (Some(at), Some(d)) = (p.injected, p.duration)
            && now >= at + d
        {
            child.signal(libc::SIGCONT);
            p.resumed = true;
            log.push(json!({
                "source": "injected",
                "kind": "continue",
                "process": p.process.name(),
                "recorded_tick": done,
            }));
        }
    }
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
