//! The process side of a tick: each role's step function driven through its channels in the
//! order of docs/runtime.md §2, paced by `lockstep` or `realtime` (§3).
//!
//! The role crates implement `RobotTick` or `ReactiveTick` (teleop-model) with the same step
//! functions the reference simulation calls; the loops here are the thin adapters around them,
//! wired by the topology.

mod backpressure;
mod driver;
mod reactive;
mod robot;

pub use driver::{Arm, run_driver};
pub use reactive::run_reactive;
pub use robot::{RobotChannels, run_robot};

pub use teleop_model::step::{ReactiveTick, RobotTick};
use teleop_scenario::topology::{READY, START};
use teleop_scenario::{FaultKind, Mode, Process, Scenario};
use teleop_transport::ChannelError;
use teleop_transport::clock::{monotonic_ns, sleep_until};
use teleop_transport::payload::{Pins, ReadySample, StartSample};
use teleop_transport::pin::{Announcements, Board};
use teleop_transport::port::WaitError;
use teleop_transport::service::Session;

/// Share of the tick by which the local force must have arrived (realtime).
pub const LOCAL_BUDGET: f64 = 0.4;
/// Share of the tick by which the remote sample must have arrived (realtime).
pub const REMOTE_BUDGET: f64 = 0.8;
/// How long a role waits for the supervisor's start signal.
pub const START_WAIT_NS: u64 = 60_000_000_000;

/// How a role process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RoleExit {
    /// All ticks ran.
    Completed,
    /// SIGINT or SIGTERM.
    Stopped(i32),
}

/// Why a role process failed.
#[derive(Debug)]
pub enum RoleError {
    /// A channel operation failed.
    Channel(ChannelError),
    /// A peer fell silent.
    Silent(&'static str),
    /// The process has no tip-in, force-out channels in the topology.
    NotReactive(&'static str),
}

impl std::fmt::Display for RoleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RoleError::Channel(e) => write!(f, "{e}"),
            RoleError::NotReactive(process) => {
                write!(
                    f,
                    "{process} has no tip input and force output to react with"
                )
            }
            RoleError::Silent(channel) => write!(
                f,
                "nothing on {channel} for {} s",
                START_WAIT_NS / 1_000_000_000
            ),
        }
    }
}

impl std::error::Error for RoleError {}

impl From<ChannelError> for RoleError {
    fn from(e: ChannelError) -> Self {
        RoleError::Channel(e)
    }
}

/// Maps a wait's failure: a stop request ends the loop, a transport error fails it.
pub(crate) fn on_wait_error(e: WaitError) -> Result<RoleExit, RoleError> {
    match e {
        WaitError::Stopped(signal) => Ok(RoleExit::Stopped(signal)),
        WaitError::Transport(e) => Err(RoleError::Channel(e)),
    }
}

/// Tick deadlines: absolute from `t0` in realtime, none in lockstep.
#[derive(Debug, Clone, Copy)]
pub struct Pacing {
    mode: Mode,
    t0_ns: u64,
    period_ns: u64,
}

impl Pacing {
    /// The pacing of a run that starts at `t0_ns`.
    pub fn new(mode: Mode, t0_ns: u64, period_us: u64) -> Self {
        Pacing {
            mode,
            t0_ns,
            period_ns: period_us * 1000,
        }
    }

    /// `t0 + k T`.
    pub fn start_of(&self, k: u64) -> u64 {
        self.t0_ns + k * self.period_ns
    }

    /// Begins tick `k`: in realtime sleeps until its deadline. Returns (start, lateness) in ns.
    pub fn begin(&self, k: u64) -> (u64, u64) {
        match self.mode {
            Mode::Lockstep => (monotonic_ns(), 0),
            Mode::Realtime => {
                let deadline = self.start_of(k);
                sleep_until(deadline);
                let now = monotonic_ns();
                (now, now.saturating_sub(deadline))
            }
        }
    }

    /// The deadline of an input due `share` of the way through tick `k` (realtime only).
    pub fn deadline(&self, k: u64, share: f64) -> Option<u64> {
        match self.mode {
            Mode::Lockstep => None,
            Mode::Realtime => Some(self.start_of(k) + (self.period_ns as f64 * share) as u64),
        }
    }

    /// Whether a tick that ended at `end_ns` missed its deadline (the start of tick `k+1`).
    pub fn missed(&self, k: u64, end_ns: u64) -> bool {
        self.mode == Mode::Realtime && end_ns > self.start_of(k + 1)
    }
}

/// The tick at which `process` must abort itself (an injected `crash`), if any.
pub(crate) fn crash_tick(scenario: &Scenario, process: Process) -> Option<u64> {
    let period_s = scenario.run.period_s();
    scenario
        .faults
        .iter()
        .filter(|f| f.kind == FaultKind::Crash && f.process == Some(process))
        .map(|f| f.tick_window(period_s).0)
        .min()
}

/// When a role starts: its start sample.
pub(crate) struct Start {
    /// CLOCK_MONOTONIC of tick 0's deadline, ns.
    pub t0_ns: u64,
    /// The first tick to run.
    pub first_tick: u64,
    /// The announced publishers, kept up to date: the role's inputs are pinned to it.
    pub board: Board,
}

/// Says `process` is ready (call it once every port is open), announcing the ids of its
/// publishers (`outputs`, by channel), and waits for the supervisor's start signal addressed to
/// this process.
pub(crate) fn wait_start(
    session: &Session,
    process: Process,
    outputs: Pins,
) -> Result<Result<Start, RoleExit>, RoleError> {
    // Subscribed before saying ready: the answer cannot pass us by.
    let mut inbox = session.open::<StartSample>(START)?.subscriber(4)?;
    // Kept until the answer: a sample whose publisher has gone may never be delivered.
    let mut ready = session.open::<ReadySample>(READY)?.publisher()?;
    let pid = std::process::id();
    let word = ReadySample {
        pid,
        process: process.index() as u32,
        outputs,
        ..ReadySample::default()
    };
    ready.publish(0, word, 0)?;
    let until = monotonic_ns() + START_WAIT_NS;
    loop {
        match inbox.wait_for(0, Some(until)) {
            Ok(Some((start, _))) if start.to_pid == 0 || start.to_pid == pid => {
                return Ok(Ok(Start {
                    t0_ns: start.t0_ns,
                    first_tick: start.first_tick,
                    // Kept: later start samples (a restarted peer's) bring its new publishers.
                    board: Announcements::board(inbox, start.pins),
                }));
            }
            // Another restarted role's answer (the table of ours will be newer still).
            Ok(Some(_)) => {}
            Ok(None) => return Err(RoleError::Silent(START)),
            Err(e) => return on_wait_error(e).map(Err),
        }
    }
}
