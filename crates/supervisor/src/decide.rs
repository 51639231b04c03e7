//! The supervisor's decisions as a pure state machine, after Erlang/OTP's supervisors: what
//! happens when a role says it is ready, exits, falls silent or is heard again, when a process
//! fault is due, and when and how the run ends (docs/runtime.md §5). Time and everything observed
//! come in as events and every effect goes out as an action, so the rules are tested without a
//! process.

use teleop_model::signals::Trip;
use teleop_scenario::{FaultKind, Mode, Process, RestartPolicy, Scenario};

use super::launch::RoleEnd;
use teleop_record::outcome::Outcome;
use teleop_record::summary::{Detected, FaultEntry, Injected, InjectedKind, ProcessEnded};

/// CLOCK_MONOTONIC, ns: the clock of `t0` and of the roles' deadlines.
pub type Nanos = u64;

const MS: Nanos = 1_000_000;
/// A live process silent this long is reported (not a failure: the robots' watchdogs act on it).
pub const SILENT_AFTER: Nanos = 100 * MS;
/// Tick 0 is this far ahead of the last role's ready word, so that every role is asleep before it.
const START_LEAD: Nanos = 20 * MS;
/// A restarted role resumes this far ahead of its ready word: time for the start sample to
/// reach it, not for starting a process (it has started by then).
const RESUME_LEAD: Nanos = 5 * MS;
/// How long a site whose own roles have ended waits on a silent other site.
pub const OTHER_SITE_GRACE: Nanos = 2_000 * MS;
/// A (re)started role that has not said it is ready by then has failed.
pub const READY_TIMEOUT: Nanos = 20_000 * MS;

/// The rules of one run, from its scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Rules {
    /// Ticks in the run.
    pub ticks: u64,
    /// The tick period, ns.
    pub period_ns: Nanos,
    /// Whether a failed process is restarted (`on-failure`, and only in realtime: a lockstep
    /// run is compared with the reference tick for tick, which a gap in the trace breaks).
    pub restart: bool,
    /// At most this many restarts of one process within `restart_window_s`.
    pub max_restarts: u32,
    /// The restart window, s.
    pub restart_window_s: f64,
    /// After a failure at tick `k`, a surviving robot is to be safe by tick `k + reaction_ticks`
    /// (its watchdog's ticks and a margin): the run goes on until each robot is safe, gone, or
    /// has run past that tick, for their reaction to be in the record.
    pub reaction_ticks: u64,
    /// How long after the failure the run waits at most for a robot that makes no progress
    /// (descheduled, or stuck), ns.
    pub reaction_ns: Nanos,
    /// The scenario's process faults.
    pub faults: Vec<PlannedFault>,
    /// Tick 0 is this far ahead of the last ready word.
    pub start_lead_ns: Nanos,
    /// The other site's roles (`teleop site`), which a link speaks for: once this site's own
    /// have all ended, a silence of theirs past `OTHER_SITE_GRACE` ends the run.
    pub remote: Vec<Process>,
    /// Whether tick 0's time comes from elsewhere (`Event::StartAt`: the slave site of
    /// `teleop site` starts at the master site's `t0`) instead of being chosen here.
    pub given_t0: bool,
    /// Whether the run is in lockstep, where a robot whose driver has ended would wait for it
    /// forever (in realtime its watchdog takes it to its safe state).
    pub lockstep: bool,
}

/// A process fault of the scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedFault {
    /// Kill, stop or crash.
    pub kind: FaultKind,
    /// Its target.
    pub process: Process,
    /// Injected once this many rows are recorded.
    pub at_tick: u64,
    /// For a stop: how long until SIGCONT, ns.
    pub duration_ns: Option<Nanos>,
}

impl Rules {
    /// The rules of `scenario`.
    pub fn of(scenario: &Scenario) -> Self {
        let run = &scenario.run;
        let policy = &scenario.supervisor;
        let period_ns = run.period_us * 1000;
        let reaction_ticks = u64::from(scenario.safety.watchdog_ticks) + 30;
        Rules {
            ticks: run.ticks(),
            period_ns,
            restart: policy.restart == RestartPolicy::OnFailure && run.mode == Mode::Realtime,
            max_restarts: policy.max_restarts,
            restart_window_s: policy.restart_window_s,
            reaction_ticks,
            // The reaction ticks' time and 2 s more. The verdict on a robot that runs is its
            // own ticks'; this wall-clock cap is for one that does not, and on a loaded machine
            // (a test binary's runs in parallel on two cores) a robot may not run for a while.
            reaction_ns: period_ns * reaction_ticks + 2_000 * MS,
            faults: scenario
                .faults
                .iter()
                .filter(|f| !f.kind.is_channel_fault())
                .filter_map(|f| {
                    Some(PlannedFault {
                        kind: f.kind,
                        process: f.process?,
                        at_tick: f.tick_window(run.period_s()).0,
                        duration_ns: f.duration_s.map(|d| (d * 1e9) as Nanos),
                    })
                })
                .collect(),
            start_lead_ns: START_LEAD,
            given_t0: false,
            lockstep: run.mode == Mode::Lockstep,
            remote: Vec::new(),
        }
    }

    fn window_ns(&self) -> Nanos {
        (self.restart_window_s * 1e9) as Nanos
    }
}

/// What the recorder has seen, at one moment.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Progress {
    /// When.
    pub at: Nanos,
    /// Rows done (written or skipped), in order.
    pub recorded: u64,
    /// Per process in `Process::ALL` order: when its last sample arrived (0: never).
    pub last_heard: [Nanos; 4],
    /// Per process: the first tick it has not completed.
    pub next_tick: [u64; 4],
}

/// Something that happened.
#[derive(Debug, Clone)]
pub enum Event {
    /// A role has opened its ports and waits for its start.
    Ready {
        /// Which.
        process: Process,
        /// Its pid (an earlier incarnation's word is ignored).
        pid: u32,
        /// When it was read.
        at: Nanos,
    },
    /// A `Restart` was carried out.
    Spawned {
        /// Which.
        process: Process,
        /// The new pid.
        pid: u32,
        /// When.
        at: Nanos,
    },
    /// A `Restart` could not be carried out.
    SpawnFailed {
        /// Which.
        process: Process,
        /// Why.
        error: String,
    },
    /// The clock and the recorder, once a wake-up.
    Progress(Progress),
    /// A robot reported its safe state (the earliest tick recorded so far).
    RobotSafe {
        /// Master or slave.
        robot: Process,
        /// The tick.
        tick: u64,
    },
    /// The trace ended at a safe stop, the reference's rule (the row of `tick` is its last).
    SafeStop {
        /// `master` or `slave`.
        robot: &'static str,
        /// The tick.
        tick: u64,
        /// What tripped.
        trip: Trip,
    },
    /// A role process was reaped.
    ChildExited {
        /// Which.
        process: Process,
        /// Its pid.
        pid: u32,
        /// When.
        at: Nanos,
        /// How it ended.
        status: RoleEnd,
    },
    /// What an unclean `ChildExited` left in iceoryx2 was removed (off the watch loop: it takes
    /// tens of ms). Every such exit is answered once, after it: a restart of the role waits for
    /// this, since the new process's ports would meet the dead one's.
    DeadNodesCleaned {
        /// Which.
        process: Process,
        /// The dead process's pid.
        pid: u32,
        /// Dead iceoryx2 nodes removed.
        cleaned: usize,
    },
    /// A robot's driver was reaped (docs/drivers.md): it ends only when asked to.
    DriverEnded {
        /// `MasterDriver` or `SlaveDriver`.
        driver: Process,
        /// How it ended.
        status: RoleEnd,
    },
    /// SIGINT or SIGTERM reached the supervisor.
    Interrupted,
    /// Tick 0's time, handed out from elsewhere (`Rules::given_t0`).
    StartAt {
        /// CLOCK_MONOTONIC of tick 0.
        t0: Nanos,
    },
}

/// A signal to send to a role process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// SIGKILL.
    Kill,
    /// SIGSTOP.
    Stop,
    /// SIGCONT.
    Continue,
}

/// What the supervisor must do.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Send every waiting role the start: tick 0's deadline is `t0_ns`.
    Start {
        /// CLOCK_MONOTONIC of tick 0.
        t0_ns: Nanos,
    },
    /// Send `signal` to `process`.
    Signal {
        /// Which.
        process: Process,
        /// What.
        signal: Signal,
    },
    /// Start `process` again; it lost the ticks from `from_tick` (answer with `Spawned`).
    Restart {
        /// Which.
        process: Process,
        /// Its first tick not completed.
        from_tick: u64,
    },
    /// Start the restarted `process` (pid `pid`) at tick `tick`; the ticks `from_tick..tick`
    /// are lost and left out of the trace.
    Resume {
        /// Which.
        process: Process,
        /// Its pid.
        pid: u32,
        /// The first tick lost.
        from_tick: u64,
        /// The tick it resumes at.
        tick: u64,
    },
    /// Add an entry to the fault report.
    Log(FaultEntry),
    /// End the run: stop every process and write the record.
    Stop(Outcome),
}

/// Where the run is.
#[derive(Debug, Clone, PartialEq)]
enum Phase {
    /// Waiting for every role's ready word.
    Starting,
    /// Tick 0 was at `t0`.
    Running { t0: Nanos },
    /// A failure decided the outcome; the run goes on until each robot is safe, gone, or past
    /// tick `react_by`, or until `until`, for their reaction to be recorded.
    Ending {
        t0: Nanos,
        outcome: Outcome,
        react_by: u64,
        until: Nanos,
    },
    /// The run is to end with `outcome` once the dead nodes being removed are (their counts go
    /// in the report); nothing else is taken in.
    Stopping { outcome: Outcome },
    /// `Stop` was given: nothing more happens.
    Done,
}

/// Where one role process is.
#[derive(Debug, Clone, PartialEq)]
enum State {
    /// Started, not yet ready (`pid` is `None` between `Restart` and `Spawned`).
    Waiting { pid: Option<u32>, since: Nanos },
    /// Running.
    Up { pid: u32 },
    /// Gone for good.
    Down,
}

/// A restart waiting for the restarted process's ready word: its report entry is written then,
/// with the tick it resumes at.
#[derive(Debug, Clone, PartialEq)]
struct Pending {
    entry: ProcessEnded,
    from_tick: u64,
    /// `Restart` was given (it waits for the dead nodes to be removed).
    restarted: bool,
}

/// A dead incarnation whose iceoryx2 nodes are being removed (`Event::DeadNodesCleaned`).
#[derive(Debug, Clone, PartialEq)]
struct Cleaning {
    pid: u32,
    /// The entry of a death that stops the run, reported with the count; `None`: a restart waits
    /// (its entry is in `Child::pending`).
    report: Option<ProcessEnded>,
}

#[derive(Debug, Clone, PartialEq)]
struct Child {
    state: State,
    /// Silence counts from the later of this and its last sample (its start, its resumption).
    heard_from: Nanos,
    /// Reported silent and not heard since.
    silent: bool,
    pending: Option<Pending>,
    /// When it was restarted, within the window.
    restarts: Vec<Nanos>,
    /// Its last death's nodes being removed, which its restart or report entry waits for.
    cleaning: Option<Cleaning>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct FaultState {
    injected: Option<Nanos>,
    /// A stop's SIGCONT was sent.
    continued: bool,
    /// A kill's or crash's death was reported (its detection latency measured).
    seen_dead: bool,
}

/// The supervisor's state machine.
#[derive(Debug, Clone)]
pub struct Supervision {
    rules: Rules,
    phase: Phase,
    children: [Child; 4],
    faults: Vec<FaultState>,
    seen: Progress,
    first_safe: [Option<u64>; 2],
    /// `Event::StartAt`'s time, once it came.
    given_t0: Option<Nanos>,
    /// A survivor's safe stop that came while a kill or crash this machine injected had not yet
    /// shown as a death, and the time by which the death is to show (else it ends the run).
    held: Option<(Outcome, Nanos)>,
}

impl Supervision {
    /// The machine of a run whose four roles (pids in `Process::ALL` order) were started at `at`.
    pub fn new(rules: Rules, pids: [u32; 4], at: Nanos) -> Self {
        let faults = vec![
            FaultState {
                injected: None,
                continued: false,
                seen_dead: false,
            };
            rules.faults.len()
        ];
        Supervision {
            rules,
            phase: Phase::Starting,
            children: pids.map(|pid| Child {
                state: State::Waiting {
                    pid: Some(pid),
                    since: at,
                },
                heard_from: at,
                silent: false,
                pending: None,
                restarts: Vec::new(),
                cleaning: None,
            }),
            faults,
            seen: Progress {
                at,
                ..Progress::default()
            },
            first_safe: [None; 2],
            given_t0: None,
            held: None,
        }
    }

    /// Whether `Stop` has been given.
    pub fn is_done(&self) -> bool {
        self.phase == Phase::Done
    }

    /// Takes in `event`; appends what to do to `out`, in order.
    pub fn on(&mut self, event: Event, out: &mut Vec<Action>) {
        if self.is_done() {
            // Whatever a process does once the run has ended (a role exiting as it is stopped,
            // or as it finishes) is not a failure.
            return;
        }
        if matches!(self.phase, Phase::Stopping { .. })
            && !matches!(event, Event::DeadNodesCleaned { .. })
        {
            // The outcome is decided: only the report's counts are awaited.
            return;
        }
        match event {
            Event::Ready { process, pid, at } => self.ready(process, pid, at, out),
            Event::StartAt { t0 } => {
                self.given_t0.get_or_insert(t0);
                if self.phase == Phase::Starting {
                    self.try_start(t0, out);
                }
            }
            Event::Spawned { process, pid, at } => {
                let child = &mut self.children[process.index()];
                if let State::Waiting { pid: None, .. } = child.state {
                    child.state = State::Waiting {
                        pid: Some(pid),
                        since: at,
                    };
                }
            }
            Event::SpawnFailed { process, error } => {
                let child = &mut self.children[process.index()];
                child.state = State::Down;
                if let Some(p) = child.pending.take() {
                    let entry = ProcessEnded {
                        reaction: format!("restart failed: {error}"),
                        ..p.entry
                    };
                    out.push(Action::Log(detected(Detected::ProcessEnded(entry))));
                }
                let reason = format!("restarting the {}: {error}", process.name());
                self.stop(Outcome::Failed { reason }, out);
            }
            Event::Progress(p) => self.progress(p, out),
            Event::RobotSafe { robot, tick } => {
                if let Some(r) = robot.robot_index() {
                    self.first_safe[r] = Some(self.first_safe[r].map_or(tick, |t| t.min(tick)));
                }
                self.check_ending(out);
            }
            Event::SafeStop { robot, tick, trip } => {
                // Only a running run ends as a safe stop: in one that is ending, a death decided
                // the outcome, and a survivor's safe stop is its reaction to it. One that comes
                // before the death of a process this machine killed (a starved supervisor reaps
                // late) waits for the death, as long as a reaction may take.
                if matches!(self.phase, Phase::Running { .. }) {
                    let outcome = Outcome::SafeStop { tick, robot, trip };
                    if self.dying() {
                        self.held = Some((outcome, self.seen.at + self.rules.reaction_ns));
                    } else {
                        self.stop(outcome, out);
                    }
                }
            }
            Event::ChildExited {
                process,
                pid,
                at,
                status,
            } => self.exited(process, pid, at, status, out),
            Event::DeadNodesCleaned {
                process,
                pid,
                cleaned,
            } => self.cleaned(process, pid, cleaned, out),
            Event::DriverEnded { driver, status } => self.driver_ended(driver, status, out),
            Event::Interrupted => {
                let outcome = match &self.phase {
                    Phase::Starting => Outcome::Failed {
                        reason: "interrupted before the start".into(),
                    },
                    Phase::Running { .. } => Outcome::Interrupted {
                        ticks: self.seen.recorded,
                    },
                    // The failure that was already ending the run is what happened.
                    Phase::Ending { outcome, .. } => outcome.clone(),
                    Phase::Stopping { .. } | Phase::Done => return,
                };
                self.stop(outcome, out);
            }
        }
    }

    /// Starts the run once every role is up (and, if it is given, tick 0's time has come).
    fn try_start(&mut self, at: Nanos, out: &mut Vec<Action>) {
        if !self
            .children
            .iter()
            .all(|c| matches!(c.state, State::Up { .. }))
        {
            return;
        }
        let t0 = match (self.rules.given_t0, self.given_t0) {
            (false, _) => at + self.rules.start_lead_ns,
            (true, Some(t0)) => t0,
            (true, None) => return,
        };
        for c in &mut self.children {
            c.heard_from = t0;
        }
        self.phase = Phase::Running { t0 };
        out.push(Action::Start { t0_ns: t0 });
    }

    fn ready(&mut self, process: Process, pid: u32, at: Nanos, out: &mut Vec<Action>) {
        let i = process.index();
        let child = &mut self.children[i];
        if !matches!(child.state, State::Waiting { pid: Some(p), .. } if p == pid) {
            return; // an earlier incarnation's word, or a repeat
        }
        child.state = State::Up { pid };
        let t0 = match self.phase {
            Phase::Starting => {
                self.try_start(at, out);
                return;
            }
            Phase::Running { t0 } | Phase::Ending { t0, .. } => t0,
            Phase::Stopping { .. } | Phase::Done => return,
        };
        let Some(p) = self.children[i].pending.take() else {
            return;
        };
        let period = self.rules.period_ns;
        let now_tick = at.saturating_sub(t0) / period;
        let tick = (now_tick + RESUME_LEAD.div_ceil(period))
            .max(p.from_tick)
            .min(self.rules.ticks);
        let child = &mut self.children[i];
        child.heard_from = t0 + tick * period;
        child.silent = false;
        let entry = ProcessEnded {
            reaction: format!("restarted; resumes at tick {tick}"),
            restart: Some(child.restarts.len()),
            ..p.entry
        };
        out.push(Action::Resume {
            process,
            pid,
            from_tick: p.from_tick,
            tick,
        });
        out.push(Action::Log(detected(Detected::ProcessEnded(entry))));
    }

    fn progress(&mut self, p: Progress, out: &mut Vec<Action>) {
        self.seen = p;
        let at = p.at;
        for (i, c) in self.children.iter().enumerate() {
            if let State::Waiting { since, .. } = c.state
                && at.saturating_sub(since) > READY_TIMEOUT
            {
                let process = Process::ALL[i];
                let reason = match self.phase {
                    Phase::Starting => format!(
                        "the {} process did not report ready within {} s",
                        process.name(),
                        READY_TIMEOUT / 1_000_000_000
                    ),
                    _ => format!(
                        "the restarted {} process did not report ready within {} s",
                        process.name(),
                        READY_TIMEOUT / 1_000_000_000
                    ),
                };
                self.stop(Outcome::Failed { reason }, out);
                return;
            }
        }
        if self.phase == Phase::Starting {
            return;
        }
        self.inject(out);
        if let Some((_, by)) = self.held
            && at >= by
            && let Some((outcome, _)) = self.held.take()
        {
            self.stop(outcome, out);
            return;
        }
        if p.recorded >= self.rules.ticks {
            self.stop(Outcome::Completed, out);
            return;
        }
        for (i, c) in self.children.iter_mut().enumerate() {
            if !matches!(c.state, State::Up { .. }) {
                continue;
            }
            let last = p.last_heard[i].max(c.heard_from);
            let silent = at.saturating_sub(last) > SILENT_AFTER;
            let process = Process::ALL[i];
            if silent && !c.silent {
                out.push(Action::Log(detected(Detected::Silent {
                    process,
                    tick: p.next_tick[i],
                    silent_ms: SILENT_AFTER / MS,
                })));
            } else if !silent && c.silent {
                out.push(Action::Log(detected(Detected::HeardAgain {
                    process,
                    tick: p.next_tick[i].checked_sub(1),
                })));
            }
            c.silent = silent;
        }
        self.check_other_site(out);
        self.check_ending(out);
    }

    /// A site whose own roles have all ended waits for the other site's last rows, while they
    /// come: the other site may have stopped early (a safe stop there leaves rows here that never
    /// complete).
    fn check_other_site(&mut self, out: &mut Vec<Action>) {
        if self.rules.remote.is_empty() || !matches!(self.phase, Phase::Running { .. }) {
            return;
        }
        let own_done = Process::ALL
            .iter()
            .filter(|p| !self.rules.remote.contains(p))
            .all(|p| self.children[p.index()].state == State::Down);
        let last = self
            .rules
            .remote
            .iter()
            .map(|p| self.seen.last_heard[p.index()].max(self.children[p.index()].heard_from))
            .max()
            .unwrap_or(0);
        if own_done && self.seen.at.saturating_sub(last) > OTHER_SITE_GRACE {
            // This site's roles ran every tick: what is missing are the other site's samples
            // a lossy link lost (their rows are given up and counted); or they stopped early.
            let ran_all = Process::ALL
                .iter()
                .filter(|p| !self.rules.remote.contains(p))
                .all(|p| self.seen.next_tick[p.index()] >= self.rules.ticks);
            let outcome = if ran_all {
                Outcome::Completed
            } else {
                Outcome::Failed {
                    reason: format!(
                        "this site's roles ended, but the other site fell silent after {} of {} ticks",
                        self.seen.recorded, self.rules.ticks
                    ),
                }
            };
            self.stop(outcome, out);
        }
    }

    /// Fires the process faults that are due, and continues stopped processes whose time is up.
    fn inject(&mut self, out: &mut Vec<Action>) {
        let (at, recorded) = (self.seen.at, self.seen.recorded);
        for (plan, state) in self.rules.faults.iter().zip(&mut self.faults) {
            if state.injected.is_none() && recorded >= plan.at_tick {
                state.injected = Some(at);
                let (signal, kind) = match plan.kind {
                    FaultKind::Kill => (Some(Signal::Kill), InjectedKind::Kill),
                    FaultKind::Stop => (Some(Signal::Stop), InjectedKind::Stop),
                    // The role aborts itself at its tick; nothing to send.
                    _ => (None, InjectedKind::Crash),
                };
                if let Some(signal) = signal {
                    out.push(Action::Signal {
                        process: plan.process,
                        signal,
                    });
                }
                out.push(Action::Log(FaultEntry::Injected(Injected {
                    kind,
                    process: plan.process,
                    tick: Some(plan.at_tick),
                    recorded_tick: recorded,
                })));
            }
            if plan.kind == FaultKind::Stop
                && !state.continued
                && let (Some(injected), Some(d)) = (state.injected, plan.duration_ns)
                && at >= injected + d
            {
                state.continued = true;
                out.push(Action::Signal {
                    process: plan.process,
                    signal: Signal::Continue,
                });
                out.push(Action::Log(FaultEntry::Injected(Injected {
                    kind: InjectedKind::Continue,
                    process: plan.process,
                    tick: None,
                    recorded_tick: recorded,
                })));
            }
        }
    }

    /// A robot's driver ended. A driver runs until it is stopped, after the roles: an end before
    /// leaves its robot without an arm, however clean. In lockstep the robot would wait for it
    /// forever, so the run stops as failed; in realtime the robot's own watchdog takes it to its
    /// safe state, and the run goes on there, the driver's end in the report.
    fn driver_ended(&mut self, driver: Process, status: RoleEnd, out: &mut Vec<Action>) {
        if matches!(self.phase, Phase::Ending { .. }) {
            return;
        }
        let robot = driver.driven().map_or("a robot", Process::name);
        let tick = self.seen.recorded;
        let reaction = match self.rules.lockstep {
            true => "stop the run: in lockstep its robot would wait for it forever".to_string(),
            false => format!("none: the {robot}'s driver watchdog takes it to its safe state"),
        };
        let entry = ProcessEnded {
            process: driver,
            how: status.describe(),
            tick,
            detection_latency_ms: None,
            dead_nodes_cleaned: 0,
            reaction,
            restart: None,
        };
        out.push(Action::Log(detected(Detected::ProcessEnded(entry))));
        if self.rules.lockstep || self.phase == Phase::Starting {
            let reason = format!(
                "the {robot}'s driver ended ({}) after {tick} ticks",
                status.describe()
            );
            self.stop(Outcome::Failed { reason }, out);
        }
    }

    fn exited(
        &mut self,
        process: Process,
        pid: u32,
        at: Nanos,
        status: RoleEnd,
        out: &mut Vec<Action>,
    ) {
        let i = process.index();
        let current = match self.children[i].state {
            State::Waiting { pid: p, .. } => p,
            State::Up { pid: p } => Some(p),
            State::Down => None,
        };
        if current != Some(pid) {
            return; // an incarnation already accounted for
        }
        let was_waiting = matches!(self.children[i].state, State::Waiting { .. });
        let child = &mut self.children[i];
        child.state = State::Down;
        child.silent = false;
        if self.phase == Phase::Starting {
            let reason = format!(
                "the {} process ended before the start ({})",
                process.name(),
                status.describe()
            );
            self.stop(Outcome::Failed { reason }, out);
            return;
        }
        if status.clean() {
            self.check_all_down(out);
            return;
        }
        // A restart that ends before it said it was ready: its first death is reported as such.
        if let Some(p) = self.children[i].pending.take() {
            let entry = ProcessEnded {
                reaction: "restarted; ended before it resumed".into(),
                restart: Some(self.children[i].restarts.len()),
                ..p.entry
            };
            out.push(Action::Log(detected(Detected::ProcessEnded(entry))));
        }
        let fault_tick = self.seen.next_tick[i];
        let mut entry = ProcessEnded {
            process,
            how: status.describe(),
            tick: fault_tick,
            detection_latency_ms: self.detection_latency(process, at),
            // Known once `DeadNodesCleaned` answers.
            dead_nodes_cleaned: 0,
            reaction: String::new(),
            restart: None,
        };
        let window = self.rules.window_ns();
        let max = self.rules.max_restarts as usize;
        let child = &mut self.children[i];
        child.restarts.retain(|&t| at.saturating_sub(t) < window);
        let running = matches!(self.phase, Phase::Running { .. });
        if self.rules.restart && running && child.restarts.len() < max {
            child.restarts.push(at);
            child.state = State::Waiting {
                pid: None,
                since: at,
            };
            child.pending = Some(Pending {
                entry,
                from_tick: fault_tick,
                restarted: false,
            });
            // `Restart` once the dead nodes are removed (`cleaned`).
            child.cleaning = Some(Cleaning { pid, report: None });
            // A survivor that safe-stopped meanwhile ends the run all the same: it does not
            // resume.
            if let Some((outcome, _)) = self.held.take() {
                self.stop(outcome, out);
            }
            return;
        }
        let how = status.describe();
        let reason = if self.rules.restart && child.restarts.len() >= max {
            format!(
                "the {} process ended ({how}) at tick {fault_tick}, more than supervisor.max_restarts = {} times within {} s",
                process.name(),
                self.rules.max_restarts,
                self.rules.restart_window_s
            )
        } else if was_waiting {
            format!(
                "the restarted {} process ended ({how}) before it resumed",
                process.name()
            )
        } else {
            format!(
                "the {} process ended ({how}) at tick {fault_tick}",
                process.name()
            )
        };
        entry.reaction = "stop the run".into();
        // Reported with its count once the dead nodes are removed (`cleaned`); the run is
        // decided now, before any later telemetry (a survivor's safe stop) is taken in.
        child.cleaning = Some(Cleaning {
            pid,
            report: Some(entry),
        });
        if let Phase::Running { t0 } = self.phase {
            self.phase = Phase::Ending {
                t0,
                outcome: Outcome::Failed { reason },
                react_by: fault_tick + self.rules.reaction_ticks,
                until: at + self.rules.reaction_ns,
            };
        }
        // The death decided the run: a survivor's safe stop held for it was its reaction.
        self.held = None;
        self.check_all_down(out);
        self.check_ending(out);
    }

    /// Whether a kill or crash this machine injected has not yet shown as a death.
    fn dying(&self) -> bool {
        self.rules.faults.iter().zip(&self.faults).any(|(p, s)| {
            matches!(p.kind, FaultKind::Kill | FaultKind::Crash)
                && s.injected.is_some()
                && !s.seen_dead
        })
    }

    /// The dead nodes of `process`'s incarnation `pid` are removed: its report entry goes out with
    /// the count, or its restart is given; an ending run waiting for the last of them ends.
    fn cleaned(&mut self, process: Process, pid: u32, cleaned: usize, out: &mut Vec<Action>) {
        let child = &mut self.children[process.index()];
        let Some(cleaning) = child.cleaning.take_if(|c| c.pid == pid) else {
            return; // not a death this machine waits on (before the start, or already ended)
        };
        match cleaning.report {
            Some(entry) => {
                let entry = ProcessEnded {
                    dead_nodes_cleaned: cleaned,
                    ..entry
                };
                out.push(Action::Log(detected(Detected::ProcessEnded(entry))));
            }
            None => {
                if let Some(p) = &mut child.pending {
                    p.entry.dead_nodes_cleaned = cleaned;
                    let waiting = matches!(child.state, State::Waiting { pid: None, .. });
                    if waiting && !matches!(self.phase, Phase::Stopping { .. }) {
                        p.restarted = true;
                        out.push(Action::Restart {
                            process,
                            from_tick: p.from_tick,
                        });
                    }
                }
            }
        }
        if let Phase::Stopping { outcome } = &self.phase {
            let outcome = outcome.clone();
            self.stop(outcome, out);
        }
    }

    /// From the injection of the kill or crash this death answers to, ms.
    fn detection_latency(&mut self, process: Process, at: Nanos) -> Option<f64> {
        let (_, state) = self
            .rules
            .faults
            .iter()
            .zip(&mut self.faults)
            .filter(|(p, s)| {
                p.process == process
                    && matches!(p.kind, FaultKind::Kill | FaultKind::Crash)
                    && s.injected.is_some()
                    && !s.seen_dead
            })
            .min_by_key(|(_, s)| s.injected)?;
        state.seen_dead = true;
        let injected = state.injected?;
        Some(at.saturating_sub(injected) as f64 / MS as f64)
    }

    /// Every process gone: the run is over, however far it got.
    fn check_all_down(&mut self, out: &mut Vec<Action>) {
        if !self.children.iter().all(|c| c.state == State::Down) {
            return;
        }
        let outcome = match &self.phase {
            Phase::Ending { outcome, .. } => outcome.clone(),
            _ => Outcome::Failed {
                reason: format!(
                    "every process ended, but only {} of {} ticks were recorded",
                    self.seen.recorded, self.rules.ticks
                ),
            },
        };
        self.stop(outcome, out);
    }

    /// An ending run stops once each robot is safe, gone, or has run past its reaction tick
    /// unsafe (its telemetry comes in order: it was not safe in time), or the wait is up.
    fn check_ending(&mut self, out: &mut Vec<Action>) {
        let Phase::Ending {
            outcome,
            react_by,
            until,
            ..
        } = &self.phase
        else {
            return;
        };
        let reacted = [Process::Master, Process::Slave].iter().all(|&p| {
            self.children[p.index()].state == State::Down
                || p.robot_index()
                    .is_some_and(|r| self.first_safe[r].is_some())
                || self.seen.next_tick[p.index()] > *react_by
        });
        if reacted || self.seen.at >= *until {
            let outcome = outcome.clone();
            self.stop(outcome, out);
        }
    }

    /// Ends the run with `outcome`, once no dead node is still being removed (the report holds
    /// each death's count).
    fn stop(&mut self, outcome: Outcome, out: &mut Vec<Action>) {
        if self.children.iter().any(|c| c.cleaning.is_some()) {
            self.phase = Phase::Stopping { outcome };
            return;
        }
        self.phase = Phase::Done;
        for (i, c) in self.children.iter_mut().enumerate() {
            if let Some(p) = c.pending.take() {
                let reaction = if p.restarted {
                    "restarted; the run ended before it resumed"
                } else {
                    "to be restarted; the run ended first"
                };
                let entry = ProcessEnded {
                    reaction: reaction.into(),
                    restart: Some(c.restarts.len()),
                    ..p.entry
                };
                out.push(Action::Log(detected(Detected::ProcessEnded(entry))));
            }
            // A stopped process could not act on the SIGTERM that ends the run.
            let stopped = self.rules.faults.iter().zip(&self.faults).any(|(p, s)| {
                p.process == Process::ALL[i]
                    && p.kind == FaultKind::Stop
                    && s.injected.is_some()
                    && !s.continued
            });
            if stopped && c.state != State::Down {
                out.push(Action::Signal {
                    process: Process::ALL[i],
                    signal: Signal::Continue,
                });
            }
        }
        for (robot, first) in [Process::Master, Process::Slave]
            .iter()
            .zip(self.first_safe)
        {
            if let Some(tick) = first {
                out.push(Action::Log(detected(Detected::FirstSafe {
                    process: *robot,
                    tick,
                })));
            }
        }
        out.push(Action::Stop(outcome));
    }
}

fn detected(d: Detected) -> FaultEntry {
    FaultEntry::Detected(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    const PIDS: [u32; 4] = [10, 11, 12, 13];
    const SLAVE: u32 = 12;
    /// The last role's ready word.
    const READY_AT: Nanos = 5 * MS;
    const T0: Nanos = READY_AT + START_LEAD;

    fn rules() -> Rules {
        Rules {
            ticks: 3000,
            period_ns: MS,
            restart: true,
            max_restarts: 2,
            restart_window_s: 10.0,
            reaction_ticks: 130,
            reaction_ns: 230 * MS,
            faults: Vec::new(),
            start_lead_ns: START_LEAD,
            given_t0: false,
            lockstep: false,
            remote: Vec::new(),
        }
    }

    #[test]
    fn a_site_whose_roles_ended_gives_up_on_a_silent_other_site() {
        // Its own roles ran `own_ticks`: all of them (the rest lost on the link) or fewer.
        let ended = |own_ticks: u64| {
            let rules = Rules {
                remote: vec![Process::Slave, Process::Environment],
                ..rules()
            };
            // The link (pid 9) speaks for the other site's two roles.
            let mut m = Supervision::new(rules, [1, 2, 9, 9], 0);
            for (p, pid) in Process::ALL.into_iter().zip([1, 2, 9, 9]) {
                feed(
                    &mut m,
                    Event::Ready {
                        process: p,
                        pid,
                        at: MS,
                    },
                );
            }
            let heard = |at, last| {
                Event::Progress(Progress {
                    at,
                    recorded: 2000,
                    last_heard: [at, at, last, last],
                    next_tick: [own_ticks, own_ticks, 2001, 2001],
                })
            };
            for (p, pid) in [(Process::Operator, 1), (Process::Master, 2)] {
                let status = RoleEnd {
                    code: Some(0),
                    signal: None,
                    cpu_s: 0.0,
                };
                let at = 3000 * MS;
                feed(
                    &mut m,
                    Event::ChildExited {
                        process: p,
                        pid,
                        at,
                        status,
                    },
                );
            }
            // Heard lately: it waits.
            let waiting = feed(&mut m, heard(3000 * MS, 2900 * MS));
            assert!(!waiting.iter().any(|a| matches!(a, Action::Stop(_))));
            feed(&mut m, heard(5000 * MS, 2900 * MS))
        };
        assert!(ended(3000).contains(&Action::Stop(Outcome::Completed)));
        let out = ended(2500);
        assert!(
            out.iter()
                .any(|a| matches!(a, Action::Stop(Outcome::Failed { reason })
                if reason.contains("2000 of 3000"))),
            "{out:?}"
        );
    }

    #[test]
    fn a_site_that_is_given_t0_waits_for_it_and_for_every_role() {
        let given = || Rules {
            given_t0: true,
            ..rules()
        };
        let mut m = Supervision::new(given(), [1, 2, 3, 4], 0);
        for (i, p) in Process::ALL.into_iter().enumerate() {
            let out = feed(
                &mut m,
                Event::Ready {
                    process: p,
                    pid: i as u32 + 1,
                    at: MS,
                },
            );
            assert!(out.is_empty(), "{out:?}");
        }
        let out = feed(&mut m, Event::StartAt { t0: 700 * MS });
        assert_eq!(out, vec![Action::Start { t0_ns: 700 * MS }]);
        // Given before the last word: the start follows that word, at the given time.
        let mut m = Supervision::new(given(), [1, 2, 3, 4], 0);
        assert!(feed(&mut m, Event::StartAt { t0: 900 * MS }).is_empty());
        let mut last = Vec::new();
        for (i, p) in Process::ALL.into_iter().enumerate() {
            last = feed(
                &mut m,
                Event::Ready {
                    process: p,
                    pid: i as u32 + 1,
                    at: 2 * MS,
                },
            );
        }
        assert_eq!(last, vec![Action::Start { t0_ns: 900 * MS }]);
    }

    fn feed(m: &mut Supervision, event: Event) -> Vec<Action> {
        let mut out = Vec::new();
        m.on(event, &mut out);
        out
    }

    /// A machine whose roles have all said they are ready: the run started at `T0`.
    fn started(rules: Rules) -> Supervision {
        let mut m = Supervision::new(rules, PIDS, 0);
        for (i, process) in Process::ALL.into_iter().enumerate() {
            let out = feed(
                &mut m,
                Event::Ready {
                    process,
                    pid: PIDS[i],
                    at: READY_AT - 3 * MS + i as Nanos * MS,
                },
            );
            assert_eq!(out.is_empty(), i < 3, "{out:?}");
        }
        m
    }

    /// The clock at `at` with `recorded` rows, every process heard just now.
    fn progress(at: Nanos, recorded: u64) -> Event {
        Event::Progress(Progress {
            at,
            recorded,
            last_heard: [at; 4],
            next_tick: [recorded; 4],
        })
    }

    fn killed() -> RoleEnd {
        RoleEnd {
            code: None,
            signal: Some(9),
            cpu_s: 0.0,
        }
    }

    fn exit_status(code: i32) -> RoleEnd {
        RoleEnd {
            code: Some(code),
            signal: None,
            cpu_s: 0.0,
        }
    }

    fn exited(process: Process, pid: u32, at: Nanos, status: RoleEnd) -> Event {
        Event::ChildExited {
            process,
            pid,
            at,
            status,
        }
    }

    /// The answer to an unclean exit of `pid`: `cleaned` dead nodes removed.
    fn cleaned(process: Process, pid: u32, cleaned: usize) -> Event {
        Event::DeadNodesCleaned {
            process,
            pid,
            cleaned,
        }
    }

    /// `process` (`pid`) killed at `at`, and its one dead node removed: what both gave.
    fn died(m: &mut Supervision, process: Process, pid: u32, at: Nanos) -> Vec<Action> {
        let mut out = feed(m, exited(process, pid, at, killed()));
        out.extend(feed(m, cleaned(process, pid, 1)));
        out
    }

    /// A driver that ends stops a lockstep run as failed, naming it; in realtime it is reported
    /// and its robot's watchdog decides.
    #[test]
    fn a_drivers_end_stops_a_lockstep_run_and_is_reported_in_realtime() {
        let killed = RoleEnd {
            code: None,
            signal: Some(9),
            cpu_s: 0.1,
        };
        for lockstep in [true, false] {
            let mut m = started(Rules {
                lockstep,
                ..rules()
            });
            let end = Event::DriverEnded {
                driver: Process::SlaveDriver,
                status: killed,
            };
            let out = feed(&mut m, end);
            let entries = ended(&out);
            assert_eq!(entries.len(), 1, "{out:?}");
            assert_eq!(entries[0].process, Process::SlaveDriver);
            assert_eq!(entries[0].how, "killed by signal 9");
            match stopped(&out) {
                Some(Outcome::Failed { reason }) => {
                    assert!(lockstep, "{reason}");
                    assert!(reason.starts_with("the slave's driver ended (killed by signal 9)"));
                }
                other => assert!(!lockstep && other.is_none(), "{other:?}"),
            }
        }
    }

    fn stopped(out: &[Action]) -> Option<&Outcome> {
        out.iter().find_map(|a| match a {
            Action::Stop(o) => Some(o),
            _ => None,
        })
    }

    fn ended(out: &[Action]) -> Vec<&ProcessEnded> {
        out.iter()
            .filter_map(|a| match a {
                Action::Log(FaultEntry::Detected(Detected::ProcessEnded(e))) => Some(e),
                _ => None,
            })
            .collect()
    }

    fn reason(out: &[Action]) -> String {
        stopped(out).and_then(Outcome::reason).unwrap_or_default()
    }

    #[test]
    fn the_run_starts_once_every_role_is_ready_and_not_before() {
        let mut m = Supervision::new(rules(), PIDS, 0);
        for (i, process) in Process::ALL.into_iter().enumerate().take(3) {
            let out = feed(
                &mut m,
                Event::Ready {
                    process,
                    pid: PIDS[i],
                    at: MS,
                },
            );
            assert!(out.is_empty());
        }
        // A word from another pid (an earlier incarnation) does not count.
        let stale = Event::Ready {
            process: Process::Environment,
            pid: 99,
            at: 2 * MS,
        };
        assert!(feed(&mut m, stale).is_empty());
        let out = feed(
            &mut m,
            Event::Ready {
                process: Process::Environment,
                pid: PIDS[3],
                at: 3 * MS,
            },
        );
        assert_eq!(
            out,
            vec![Action::Start {
                t0_ns: 3 * MS + START_LEAD
            }]
        );
        // Nobody is silent before tick 0 nor right after it.
        assert!(feed(&mut m, progress(3 * MS + START_LEAD + 50 * MS, 0)).is_empty());
    }

    #[test]
    fn a_role_that_ends_or_never_says_ready_fails_the_start() {
        let mut m = Supervision::new(rules(), PIDS, 0);
        let out = feed(&mut m, exited(Process::Master, PIDS[1], MS, exit_status(2)));
        assert_eq!(
            reason(&out),
            "the master process ended before the start (exit status 2)"
        );
        let mut m = Supervision::new(rules(), PIDS, 0);
        assert!(feed(&mut m, progress(READY_TIMEOUT, 0)).is_empty());
        let out = feed(&mut m, progress(READY_TIMEOUT + MS, 0));
        assert!(reason(&out).contains("did not report ready"), "{out:?}");
    }

    #[test]
    fn a_restart_within_the_budget_resumes_the_process_once_it_is_ready() {
        let mut r = rules();
        r.faults = vec![PlannedFault {
            kind: FaultKind::Kill,
            process: Process::Slave,
            at_tick: 1000,
            duration_ns: None,
        }];
        let mut m = started(r);
        let kill_at = T0 + 1000 * MS;
        let out = feed(&mut m, progress(kill_at, 1000));
        assert_eq!(
            out[0],
            Action::Signal {
                process: Process::Slave,
                signal: Signal::Kill
            }
        );
        let out = died(&mut m, Process::Slave, SLAVE, kill_at + 2 * MS);
        assert_eq!(
            out,
            vec![Action::Restart {
                process: Process::Slave,
                from_tick: 1000
            }]
        );
        // Nothing is reported until the new process has said where it resumes.
        assert!(feed(&mut m, progress(kill_at + 50 * MS, 1000)).is_empty());
        feed(
            &mut m,
            Event::Spawned {
                process: Process::Slave,
                pid: 99,
                at: kill_at + 3 * MS,
            },
        );
        // However long the restart took (here 300 ms), it resumes just ahead of the clock.
        let ready_at = kill_at + 300 * MS;
        let out = feed(
            &mut m,
            Event::Ready {
                process: Process::Slave,
                pid: 99,
                at: ready_at,
            },
        );
        let tick = 1300 + RESUME_LEAD / MS;
        assert_eq!(
            out[0],
            Action::Resume {
                process: Process::Slave,
                pid: 99,
                from_tick: 1000,
                tick
            }
        );
        let entry = ended(&out)[0];
        assert_eq!(entry.reaction, format!("restarted; resumes at tick {tick}"));
        assert_eq!(entry.restart, Some(1));
        assert_eq!(entry.tick, 1000);
        assert_eq!(entry.how, "killed by signal 9");
        assert_eq!(entry.detection_latency_ms, Some(2.0));
        assert_eq!(entry.dead_nodes_cleaned, 1);
        // The new process is watched from its resumption; the old pid's news is stale.
        assert!(feed(&mut m, exited(Process::Slave, SLAVE, ready_at, killed())).is_empty());
        let out = feed(&mut m, progress(T0 + 3000 * MS, 3000));
        assert_eq!(stopped(&out), Some(&Outcome::Completed));
    }

    #[test]
    fn a_restart_is_given_only_once_the_dead_nodes_are_removed() {
        let mut m = started(rules());
        let at = T0 + 500 * MS;
        feed(&mut m, progress(at, 500));
        // The death is taken in at once, its restart held: the new slave's ports would meet the
        // dead one's.
        assert!(feed(&mut m, exited(Process::Slave, SLAVE, at, killed())).is_empty());
        // While the removal goes on the run is still watched: the master falls silent, and it
        // is reported.
        let mut p = Progress {
            at: at + 150 * MS,
            recorded: 500,
            last_heard: [at + 150 * MS; 4],
            next_tick: [500; 4],
        };
        p.last_heard[1] = at;
        let out = feed(&mut m, Event::Progress(p));
        assert!(
            matches!(
                out[..],
                [Action::Log(FaultEntry::Detected(Detected::Silent {
                    process: Process::Master,
                    ..
                }))]
            ),
            "{out:?}"
        );
        // Another incarnation's answer, or another role's, is not this death's.
        assert!(feed(&mut m, cleaned(Process::Slave, 77, 5)).is_empty());
        assert!(feed(&mut m, cleaned(Process::Master, SLAVE, 5)).is_empty());
        let out = feed(&mut m, cleaned(Process::Slave, SLAVE, 3));
        assert_eq!(
            out,
            vec![Action::Restart {
                process: Process::Slave,
                from_tick: 500
            }]
        );
        // Answered once: a repeat gives nothing more.
        assert!(feed(&mut m, cleaned(Process::Slave, SLAVE, 3)).is_empty());
        feed(
            &mut m,
            Event::Spawned {
                process: Process::Slave,
                pid: 99,
                at: at + 160 * MS,
            },
        );
        let out = feed(
            &mut m,
            Event::Ready {
                process: Process::Slave,
                pid: 99,
                at: at + 300 * MS,
            },
        );
        assert!(matches!(out[0], Action::Resume { pid: 99, .. }), "{out:?}");
        assert_eq!(ended(&out)[0].dead_nodes_cleaned, 3);
    }

    #[test]
    fn a_run_that_ends_while_dead_nodes_are_removed_stops_once_their_count_is_reported() {
        let mut r = rules();
        r.restart = false;
        let mut m = started(r);
        let at = T0 + 700 * MS;
        feed(&mut m, progress(at, 700));
        // The operator's death decides the run's end; its entry waits for the count.
        assert!(feed(&mut m, exited(Process::Operator, PIDS[0], at, killed())).is_empty());
        let safe = |robot, tick| Event::RobotSafe { robot, tick };
        assert!(feed(&mut m, safe(Process::Master, 710)).is_empty());
        // Both robots safe: the run is over, but stops only once the count is in the report,
        // taking nothing else in meanwhile.
        assert!(feed(&mut m, safe(Process::Slave, 712)).is_empty());
        assert!(!m.is_done());
        assert!(feed(&mut m, Event::Interrupted).is_empty());
        let out = feed(&mut m, cleaned(Process::Operator, PIDS[0], 2));
        assert!(m.is_done());
        let entry = ended(&out);
        assert_eq!(entry.len(), 1, "{out:?}");
        assert_eq!(entry[0].dead_nodes_cleaned, 2);
        assert_eq!(entry[0].reaction, "stop the run");
        assert_eq!(
            reason(&out),
            "the operator process ended (killed by signal 9) at tick 700"
        );
        // In the report's order: the death, then the safe states, then the end.
        assert!(
            matches!(
                out[..],
                [
                    Action::Log(FaultEntry::Detected(Detected::ProcessEnded(_))),
                    Action::Log(FaultEntry::Detected(Detected::FirstSafe { .. })),
                    Action::Log(FaultEntry::Detected(Detected::FirstSafe { .. })),
                    Action::Stop(_)
                ]
            ),
            "{out:?}"
        );

        // A restart still held when the run ends is never given, and is reported as such.
        let mut m = started(rules());
        feed(&mut m, progress(at, 700));
        assert!(feed(&mut m, exited(Process::Slave, SLAVE, at, killed())).is_empty());
        let stop = Event::SafeStop {
            robot: "master",
            tick: 720,
            trip: Trip::Watchdog,
        };
        assert!(feed(&mut m, stop).is_empty());
        let out = feed(&mut m, cleaned(Process::Slave, SLAVE, 1));
        assert!(!out.iter().any(|a| matches!(a, Action::Restart { .. })));
        assert_eq!(
            ended(&out)[0].reaction,
            "to be restarted; the run ended first"
        );
        assert_eq!(ended(&out)[0].dead_nodes_cleaned, 1);
        assert!(matches!(stopped(&out), Some(Outcome::SafeStop { .. })));
    }

    #[test]
    fn more_restarts_than_the_budget_stop_the_run_as_failed() {
        let mut r = rules();
        r.max_restarts = 1;
        let mut m = started(r);
        let first = T0 + 500 * MS;
        feed(&mut m, progress(first, 500));
        died(&mut m, Process::Slave, SLAVE, first);
        feed(
            &mut m,
            Event::Spawned {
                process: Process::Slave,
                pid: 99,
                at: first,
            },
        );
        feed(
            &mut m,
            Event::Ready {
                process: Process::Slave,
                pid: 99,
                at: first + 100 * MS,
            },
        );
        let second = T0 + 1500 * MS;
        feed(&mut m, progress(second, 1500));
        let out = died(&mut m, Process::Slave, 99, second);
        assert!(!out.iter().any(|a| matches!(a, Action::Restart { .. })));
        assert_eq!(ended(&out)[0].reaction, "stop the run");
        // The run goes on for the master's watchdog to show, and ends once it is safe.
        assert_eq!(stopped(&out), None);
        let out = feed(
            &mut m,
            Event::RobotSafe {
                robot: Process::Master,
                tick: 1600,
            },
        );
        assert!(matches!(stopped(&out), Some(Outcome::Failed { .. })));
        assert!(
            reason(&out).contains("more than supervisor.max_restarts = 1 times within 10 s"),
            "{}",
            reason(&out)
        );
        assert!(out.contains(&Action::Log(detected(Detected::FirstSafe {
            process: Process::Master,
            tick: 1600
        }))));
    }

    #[test]
    fn restarts_older_than_the_window_do_not_count() {
        let mut r = rules();
        r.max_restarts = 1;
        r.restart_window_s = 1.0;
        r.ticks = 10_000;
        let mut m = started(r);
        let mut pid = SLAVE;
        for (n, k) in [1000u64, 2500, 4000].into_iter().enumerate() {
            let at = T0 + k * MS;
            feed(&mut m, progress(at, k));
            let out = died(&mut m, Process::Slave, pid, at);
            assert!(
                matches!(out[..], [Action::Restart { .. }]),
                "restart {n}: {out:?}"
            );
            pid = 100 + n as u32;
            feed(
                &mut m,
                Event::Spawned {
                    process: Process::Slave,
                    pid,
                    at,
                },
            );
            feed(
                &mut m,
                Event::Ready {
                    process: Process::Slave,
                    pid,
                    at: at + 50 * MS,
                },
            );
        }
    }

    /// A run without restarts whose operator is killed at tick 700: the machine, the time of
    /// the death and what the death gave.
    fn operator_killed_at_700() -> (Supervision, Nanos, Vec<Action>) {
        let (mut m, at, _) = no_restart_at_700(Vec::new());
        let out = died(&mut m, Process::Operator, PIDS[0], at);
        (m, at, out)
    }

    /// A run without restarts, with `faults` planned, at tick 700: the machine, the time, and
    /// what it did then.
    fn no_restart_at_700(faults: Vec<PlannedFault>) -> (Supervision, Nanos, Vec<Action>) {
        let mut r = rules();
        r.restart = false;
        r.faults = faults;
        let mut m = started(r);
        let at = T0 + 700 * MS;
        let out = feed(&mut m, progress(at, 700));
        (m, at, out)
    }

    #[test]
    fn with_restart_never_a_death_stops_the_run_after_the_reaction_time() {
        let (mut m, at, out) = operator_killed_at_700();
        assert_eq!(ended(&out)[0].reaction, "stop the run");
        assert_eq!(ended(&out)[0].detection_latency_ms, None);
        assert_eq!(stopped(&out), None);
        // Neither robot says it is safe: the reaction time ends it.
        assert_eq!(stopped(&feed(&mut m, progress(at + 229 * MS, 700))), None);
        let out = feed(&mut m, progress(at + 230 * MS, 700));
        assert_eq!(
            reason(&out),
            "the operator process ended (killed by signal 9) at tick 700"
        );
        // Ctrl-C or more deaths after the decision change nothing.
        assert!(feed(&mut m, Event::Interrupted).is_empty());
    }

    #[test]
    fn a_survivors_safe_stop_after_a_death_leaves_the_run_failed() {
        let (mut m, at, _) = operator_killed_at_700();
        // The slave's watchdog, tripped by the silence the death left, in the same wake-up or
        // later: the death has decided the run.
        let out = feed(
            &mut m,
            Event::SafeStop {
                robot: "slave",
                tick: 760,
                trip: Trip::Watchdog,
            },
        );
        assert_eq!(stopped(&out), None);
        let out = feed(&mut m, progress(at + 230 * MS, 700));
        assert_eq!(
            reason(&out),
            "the operator process ended (killed by signal 9) at tick 700"
        );
    }

    /// A run without restarts whose operator is killed at tick 700: the machine, the time the
    /// kill was sent.
    fn operator_kill_sent_at_700() -> (Supervision, Nanos) {
        let (m, at, out) = no_restart_at_700(vec![PlannedFault {
            kind: FaultKind::Kill,
            process: Process::Operator,
            at_tick: 700,
            duration_ns: None,
        }]);
        assert!(matches!(out[0], Action::Signal { .. }), "{out:?}");
        (m, at)
    }

    #[test]
    fn a_safe_stop_before_the_death_of_a_killed_process_waits_for_it() {
        let stop = Event::SafeStop {
            robot: "slave",
            tick: 760,
            trip: Trip::Watchdog,
        };
        // The starved supervisor drains the slave's watchdog before it reaps the operator.
        let (mut m, at) = operator_kill_sent_at_700();
        assert_eq!(stopped(&feed(&mut m, stop.clone())), None);
        let out = died(&mut m, Process::Operator, PIDS[0], at + 60 * MS);
        assert_eq!(ended(&out)[0].reaction, "stop the run");
        assert_eq!(stopped(&out), None);
        // Past the reaction time from the death, the death's outcome, not the safe stop's.
        let out = feed(&mut m, progress(at + 290 * MS, 700));
        assert_eq!(
            reason(&out),
            "the operator process ended (killed by signal 9) at tick 700"
        );
        // No death shows: the safe stop ends the run once a reaction's time has passed.
        let (mut m, at) = operator_kill_sent_at_700();
        assert_eq!(stopped(&feed(&mut m, stop)), None);
        assert_eq!(stopped(&feed(&mut m, progress(at + 229 * MS, 700))), None);
        let out = feed(&mut m, progress(at + 230 * MS, 700));
        assert_eq!(stopped(&out).map(Outcome::word), Some("safe-stop"));
    }

    #[test]
    fn a_robot_that_runs_past_its_reaction_tick_unsafe_ends_the_run_at_once() {
        let (mut m, at, _) = operator_killed_at_700();
        // Killed at tick 700: the robots are to be safe by tick 830. The master is safe; the
        // slave ran to tick 830 (its next is 831) without saying so, long before the cap.
        feed(
            &mut m,
            Event::RobotSafe {
                robot: Process::Master,
                tick: 790,
            },
        );
        let ran_to = |next: u64| {
            Event::Progress(Progress {
                at: at + 50 * MS,
                recorded: 700,
                last_heard: [at + 50 * MS; 4],
                next_tick: [700, 800, next, 800],
            })
        };
        assert_eq!(stopped(&feed(&mut m, ran_to(830))), None);
        let out = feed(&mut m, ran_to(831));
        assert_eq!(
            reason(&out),
            "the operator process ended (killed by signal 9) at tick 700"
        );
    }

    #[test]
    fn silence_is_reported_once_and_so_is_hearing_again() {
        let mut m = started(rules());
        let at = T0 + 401 * MS;
        let quiet = |at: Nanos, heard: Nanos| {
            let mut p = Progress {
                at,
                recorded: 300,
                last_heard: [at; 4],
                next_tick: [300; 4],
            };
            p.last_heard[1] = heard;
            Event::Progress(p)
        };
        let last = T0 + 300 * MS;
        assert!(feed(&mut m, quiet(last + SILENT_AFTER, last)).is_empty());
        let out = feed(&mut m, quiet(at, last));
        assert_eq!(
            out,
            vec![Action::Log(detected(Detected::Silent {
                process: Process::Master,
                tick: 300,
                silent_ms: 100
            }))]
        );
        assert!(feed(&mut m, quiet(at + 50 * MS, last)).is_empty());
        let out = feed(&mut m, progress(at + 60 * MS, 300));
        assert_eq!(
            out,
            vec![Action::Log(detected(Detected::HeardAgain {
                process: Process::Master,
                tick: Some(299)
            }))]
        );
    }

    #[test]
    fn a_stopped_process_is_silent_but_not_failed_and_is_continued() {
        let mut r = rules();
        r.faults = vec![PlannedFault {
            kind: FaultKind::Stop,
            process: Process::Slave,
            at_tick: 500,
            duration_ns: Some(200 * MS),
        }];
        let mut m = started(r.clone());
        let at = T0 + 500 * MS;
        let out = feed(&mut m, progress(at, 500));
        assert_eq!(
            out[0],
            Action::Signal {
                process: Process::Slave,
                signal: Signal::Stop
            }
        );
        let mut p = Progress {
            at: at + 150 * MS,
            recorded: 500,
            last_heard: [at + 150 * MS; 4],
            next_tick: [500; 4],
        };
        p.last_heard[2] = at;
        let out = feed(&mut m, Event::Progress(p));
        assert!(matches!(
            out[..],
            [Action::Log(FaultEntry::Detected(Detected::Silent { .. }))]
        ));
        p.at = at + 200 * MS;
        let out = feed(&mut m, Event::Progress(p));
        assert_eq!(
            out[0],
            Action::Signal {
                process: Process::Slave,
                signal: Signal::Continue
            }
        );
        assert!(stopped(&out).is_none());
        let out = feed(&mut m, progress(T0 + 3000 * MS, 3000));
        assert_eq!(stopped(&out), Some(&Outcome::Completed));

        // A run that ends while the process is stopped continues it, for it to take the SIGTERM.
        let mut m = started(r);
        feed(&mut m, progress(at, 500));
        let out = feed(
            &mut m,
            Event::SafeStop {
                robot: "master",
                tick: 600,
                trip: Trip::Watchdog,
            },
        );
        let cont = out.iter().position(|a| {
            *a == Action::Signal {
                process: Process::Slave,
                signal: Signal::Continue,
            }
        });
        let stop = out.iter().position(|a| matches!(a, Action::Stop(_)));
        assert!(cont.is_some() && cont < stop, "{out:?}");
    }

    #[test]
    fn a_safe_stop_ends_the_run_with_its_robot_tick_and_reason() {
        let mut m = started(rules());
        feed(
            &mut m,
            Event::RobotSafe {
                robot: Process::Master,
                tick: 640,
            },
        );
        let out = feed(
            &mut m,
            Event::SafeStop {
                robot: "master",
                tick: 640,
                trip: Trip::Watchdog,
            },
        );
        let outcome = stopped(&out).unwrap();
        assert_eq!(
            *outcome,
            Outcome::SafeStop {
                tick: 640,
                robot: "master",
                trip: Trip::Watchdog
            }
        );
        assert!(
            outcome
                .reason()
                .unwrap()
                .starts_with("master watchdog at tick 640")
        );
        assert_eq!(outcome.word(), "safe-stop");
    }

    #[test]
    fn exits_after_the_run_completed_or_clean_ones_are_no_failure() {
        let mut m = started(rules());
        // A role that finished its ticks (exit status 0) before the others is fine.
        assert!(
            feed(
                &mut m,
                exited(Process::Operator, PIDS[0], T0, exit_status(0))
            )
            .is_empty()
        );
        let out = feed(&mut m, progress(T0 + 3000 * MS, 3000));
        assert_eq!(stopped(&out), Some(&Outcome::Completed));
        for (i, process) in Process::ALL.into_iter().enumerate() {
            assert!(feed(&mut m, exited(process, PIDS[i], T0 + 3001 * MS, killed())).is_empty());
        }

        // Every process gone cleanly with ticks missing: the run failed.
        let mut m = started(rules());
        feed(&mut m, progress(T0 + 100 * MS, 100));
        let mut out = Vec::new();
        for (i, process) in Process::ALL.into_iter().enumerate() {
            out = feed(
                &mut m,
                exited(process, PIDS[i], T0 + 100 * MS, exit_status(0)),
            );
        }
        assert_eq!(
            reason(&out),
            "every process ended, but only 100 of 3000 ticks were recorded"
        );
    }

    #[test]
    fn ctrl_c_interrupts_the_run_or_its_start() {
        let mut m = started(rules());
        feed(&mut m, progress(T0 + 800 * MS, 800));
        let out = feed(&mut m, Event::Interrupted);
        assert_eq!(stopped(&out), Some(&Outcome::Interrupted { ticks: 800 }));
        assert!(feed(&mut m, progress(T0 + 900 * MS, 900)).is_empty());

        let mut m = Supervision::new(rules(), PIDS, 0);
        let out = feed(&mut m, Event::Interrupted);
        assert_eq!(reason(&out), "interrupted before the start");
    }

    #[test]
    fn a_failed_respawn_or_a_restart_that_never_says_ready_fails_the_run() {
        let mut m = started(rules());
        let at = T0 + 500 * MS;
        feed(&mut m, progress(at, 500));
        died(&mut m, Process::Slave, SLAVE, at);
        let out = feed(
            &mut m,
            Event::SpawnFailed {
                process: Process::Slave,
                error: "no such file".into(),
            },
        );
        assert_eq!(reason(&out), "restarting the slave: no such file");
        assert_eq!(ended(&out)[0].reaction, "restart failed: no such file");

        let mut m = started(rules());
        feed(&mut m, progress(at, 500));
        died(&mut m, Process::Slave, SLAVE, at);
        feed(
            &mut m,
            Event::Spawned {
                process: Process::Slave,
                pid: 99,
                at,
            },
        );
        let out = feed(&mut m, progress(at + READY_TIMEOUT + MS, 500));
        assert!(reason(&out).contains("restarted slave process did not report ready"));
        assert!(ended(&out)[0].reaction.contains("before it resumed"));
    }

    #[test]
    fn rules_come_from_the_scenario() {
        let scenario = Scenario::parse(
            teleop_scenario::PAPER_FIG4,
            "<test>",
            std::path::Path::new("."),
            &[
                "supervisor.restart=\"on-failure\"".into(),
                "run.mode=\"lockstep\"".into(),
            ],
        )
        .unwrap();
        let r = Rules::of(&scenario);
        // No restart in lockstep: its trace is compared with the reference tick for tick.
        assert!(!r.restart);
        assert_eq!(r.period_ns, scenario.run.period_us * 1000);
    }
}
