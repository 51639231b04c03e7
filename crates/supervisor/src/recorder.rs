//! The supervisor's recorder: subscribes to every channel of the topology, assembles one trace
//! row a tick from the samples as they were published, writes rows in order while the run goes,
//! and feeds the latency histograms (and run.mcap, every sample as it came). A role that dies
//! loses nothing it had already published.

use std::path::Path;
use std::time::Duration;

use anyhow::Result;
use hdrhistogram::Histogram;
use teleop_model::signals::{ContactEstimate, Health, PassivityReport, Trip};
use teleop_scenario::topology::{CHANNELS, Carries, ChannelSpec, LINK_HOPS};
use teleop_scenario::{Channel, Process, Scenario};
use teleop_transport::clock::monotonic_ns;
use teleop_transport::payload::PublisherId;
use teleop_transport::payload::{
    BilateralSample, ContactSample, ForceSample, Header, HopSample, JointCommandSample,
    JointStateSample, KinematicsSample, Payload, TelemetrySample,
};
use teleop_transport::port::{Foreign, Inbox};
use teleop_transport::service::{RECORDER_BUFFER, Session};
use tracing::warn;

use teleop_record::latency::{self, IntervalLog, Percentiles};
use teleop_record::metrics::RunAccumulator;
use teleop_record::summary::TraceFile;
use teleop_record::thinned::ThinnedRows;
use teleop_record::trace::{TraceRow, TraceShape, estimates};
use teleop_reference::{Outcome, Simulation, stop_reason};
use teleop_rundir::mcap_file::{ChannelLatency, LatencySecond, McapFile};

/// The part of a row that `channel`'s sample fills: one bit per channel that feeds the trace.
const fn part(channel: Channel) -> u16 {
    1 << channel as u16
}

/// Whether a channel's samples fill a part of the trace's rows: the bilateral channels'
/// contents are in the robots' own rows already; the contact estimate and a driver's channels
/// are not in the trace (the telemetry has the joints and torques).
const fn feeds_trace(carries: Carries) -> bool {
    !matches!(
        carries,
        Carries::Bilateral | Carries::Contact | Carries::JointState | Carries::JointCommand
    )
}

/// Every part: a row is complete once each channel that feeds the trace has given its sample.
const COMPLETE: u16 = {
    let mut all = 0;
    let mut i = 0;
    while i < CHANNELS.len() {
        if feeds_trace(CHANNELS[i].carries) {
            all |= part(CHANNELS[i].channel);
        }
        i += 1;
    }
    all
};

/// Runs `$body` for every (spec, inbox) of the subscriptions, whatever their payload type.
macro_rules! each_inbox {
    ($subs:expr, $iter:ident, |$spec:ident, $inbox:ident| $body:expr) => {
        for ($spec, $inbox) in $subs.kinematics.$iter() {
            $body;
        }
        for ($spec, $inbox) in $subs.forces.$iter() {
            $body;
        }
        for ($spec, $inbox) in $subs.bilateral.$iter() {
            $body;
        }
        for ($spec, $inbox) in $subs.telemetry.$iter() {
            $body;
        }
        for ($spec, $inbox) in $subs.contact.$iter() {
            $body;
        }
        for ($spec, $inbox) in $subs.joints.$iter() {
            $body;
        }
        for ($spec, $inbox) in $subs.torque.$iter() {
            $body;
        }
    };
}

/// The recorder's subscriber on every channel of the topology, by payload type.
#[derive(Default)]
struct Subscriptions {
    kinematics: Vec<(&'static ChannelSpec, Inbox<KinematicsSample>)>,
    forces: Vec<(&'static ChannelSpec, Inbox<ForceSample>)>,
    bilateral: Vec<(&'static ChannelSpec, Inbox<BilateralSample>)>,
    telemetry: Vec<(&'static ChannelSpec, Inbox<TelemetrySample>)>,
    contact: Vec<(&'static ChannelSpec, Inbox<ContactSample>)>,
    joints: Vec<(&'static ChannelSpec, Inbox<JointStateSample>)>,
    torque: Vec<(&'static ChannelSpec, Inbox<JointCommandSample>)>,
    /// `LINK_HOPS`, on a site: the hops of its own bilateral samples, as the other site's link
    /// reported them.
    hops: Option<Inbox<HopSample>>,
}

impl Subscriptions {
    fn open(session: &Session, scenario: &Scenario) -> Result<Self> {
        let mut subs = Subscriptions::default();
        for spec in CHANNELS.iter().filter(|s| s.channel.active_in(scenario)) {
            let c = spec.channel;
            match spec.carries {
                Carries::Kinematics => subs.kinematics.push((spec, quiet(session, c)?)),
                Carries::Force => subs.forces.push((spec, quiet(session, c)?)),
                Carries::Bilateral => subs.bilateral.push((spec, quiet(session, c)?)),
                Carries::Telemetry => subs.telemetry.push((spec, quiet(session, c)?)),
                Carries::Contact => subs.contact.push((spec, quiet(session, c)?)),
                Carries::JointState => subs.joints.push((spec, quiet(session, c)?)),
                Carries::JointCommand => subs.torque.push((spec, quiet(session, c)?)),
            }
        }
        Ok(subs)
    }

    /// Pins `channel`'s subscriber to `publisher`.
    fn pin(&mut self, channel: Channel, publisher: PublisherId) {
        each_inbox!(self, iter_mut, |spec, inbox| if spec.channel == channel {
            inbox.pin(publisher)
        });
    }

    /// Per channel: samples rejected as foreign, and the latest of them.
    fn foreign(&self) -> [(u64, Option<Foreign>); CHANNELS.len()] {
        let mut out = [(0, None); CHANNELS.len()];
        each_inbox!(self, iter, |spec, inbox| out[spec.channel.index()] =
            (inbox.foreign, inbox.last_foreign));
        out
    }
}

/// A quiet subscriber on `channel`: nothing wakes the recorder per sample, it drains on the
/// supervisor's clock. Pinned to nobody until the channel's producer announces its publisher
/// (no role publishes before then).
fn quiet<T: Payload>(session: &Session, channel: Channel) -> Result<Inbox<T>> {
    let mut inbox = session
        .open_channel(channel)?
        .quiet_subscriber(RECORDER_BUFFER)?;
    inbox.pin([0, 0]);
    Ok(inbox)
}

/// A row being assembled.
#[derive(Debug, Clone, Copy, Default)]
struct Partial {
    row: TraceRow,
    parts: u16,
    master: Health,
    slave: Health,
    /// The robots' passivity reports (master, slave), for the delay metrics.
    passivity: [PassivityReport; 2],
    /// The slave's contact estimate (`slave/contact`), for the estimate's metrics.
    contact: ContactEstimate,
}

/// The timing figures of one process.
pub struct ProcessFigures {
    /// Wake-up lateness against the tick deadline, ns (robots in realtime).
    pub wake_late: Histogram<u64>,
    /// Compute time per tick, ns.
    pub compute: Histogram<u64>,
    /// Whole-tick time, ns (robots).
    pub tick: Histogram<u64>,
    /// Inputs held because they were late, so far.
    pub late_inputs: u64,
    /// Ticks that ended after the next deadline, so far.
    pub deadline_misses: u64,
}

impl ProcessFigures {
    fn new() -> Self {
        ProcessFigures {
            wake_late: latency::histogram(),
            compute: latency::histogram(),
            tick: latency::histogram(),
            late_inputs: 0,
            deadline_misses: 0,
        }
    }
}

/// Per channel: samples seen and samples lost (sequence gaps at the recorder).
#[derive(Debug, Clone, Copy, Default)]
pub struct ChannelCount {
    /// Samples the recorder received.
    pub received: u64,
    /// Samples missing from the sequence.
    pub lost: u64,
    next_seq: u64,
}

impl ChannelCount {
    fn saw(&mut self, seq: u64) {
        self.received += 1;
        self.lost += seq.saturating_sub(self.next_seq);
        self.next_seq = seq + 1;
    }
}

/// What stopped the trace early.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeStop {
    /// The tick whose row is the last.
    pub tick: u64,
    /// `master` or `slave`.
    pub robot: &'static str,
    /// What tripped.
    pub trip: Trip,
}

/// The recorder.
pub struct Recorder {
    subs: Subscriptions,
    /// The rows being assembled, tick `k` in slot `k % WINDOW`: ticks `written..written + WINDOW`.
    window: Vec<Partial>,
    /// The run's ticks.
    ticks: u64,
    /// Ticks `..written` are in `trace.csv` or skipped.
    written: u64,
    /// Rows in `trace.csv`.
    rows_written: u64,
    trace: TraceFile,
    period_s: f64,
    /// Latency per channel, tagged in `Channel::ALL` order.
    pub latency: IntervalLog,
    /// Per channel counts, in `Channel::ALL` order.
    pub counts: [ChannelCount; CHANNELS.len()],
    /// Figures per process: operator, master, slave, environment.
    pub processes: [ProcessFigures; 4],
    /// Inputs held late, per channel, in `Channel::ALL` order.
    pub late: [u64; CHANNELS.len()],
    /// The first row whose robot tripped, once it is complete.
    pub safe_stop: Option<SafeStop>,
    /// Per process: when the recorder last heard from it (CLOCK_MONOTONIC ns, 0: never).
    pub last_heard: [u64; 4],
    /// Per robot (master, slave): the first tick it reported its safe state.
    pub first_safe: [Option<u64>; 2],
    /// Per robot, its health at `first_safe` (safe state, or what tripped).
    pub first_unhealthy: [Option<Health>; 2],
    /// Samples rejected by validation at their consumer, per channel in `Channel::ALL` order.
    pub rejected: [u64; CHANNELS.len()],
    /// Samples rejected as foreign at their consumer, per channel in `Channel::ALL` order.
    pub foreign: [u64; CHANNELS.len()],
    /// `safety.recover`: whether a safe state ends the trace.
    pub recover: bool,
    /// One site of two (`teleop site`): rows a link's lost samples leave incomplete are given up
    /// as soon as they cannot complete.
    site: bool,
    /// Per channel in `Channel::ALL` order: the last tick received.
    channel_tick: [Option<u64>; CHANNELS.len()],
    /// Per robot (master, slave): the last tip (x, v), estimates and joints recorded.
    pub last_robot: [teleop_model::robot::ResumeState; 2],
    /// Ticks whose rows can never complete (a process was down): skipped in the trace.
    skip: Vec<(u64, u64)>,
    /// Rows skipped so far.
    pub skipped: u64,
    /// The metrics of the rows written so far, in tick order.
    pub metrics: RunAccumulator,
    /// The rows the figures are drawn from.
    pub figure_rows: ThinnedRows,
    /// The in-process reference, advanced a row for each row written.
    reference: Simulation,
    /// Whether every row written so far equals the reference's.
    pub equal: bool,
    /// Ticks given up because a sample for a tick `WINDOW` ahead of them arrived first.
    pub overrun: u64,
    /// Per robot, its latest telemetry's `health` and `trip` codes (for `status`).
    pub health: [(u32, u32); 2],
    /// The latest row written (for `status`).
    pub last_row: TraceRow,
    /// The trace's columns: the planar arm's, or the URDF arms' task and joints.
    pub shape: TraceShape,
    /// run.mcap, unless the run was asked not to write it.
    mcap: Option<McapFile>,
    /// What the log has been told.
    told: Told,
}

/// What the recorder has said in the log: each give-up and refusal once, when it first happens
/// (rows given up again at most once a second), never per sample.
#[derive(Debug, Clone, Copy, Default)]
struct Told {
    /// `overrun` when last said.
    given_up: u64,
    /// When that was (CLOCK_MONOTONIC ns).
    given_up_at: u64,
    /// Per channel in `Channel::ALL` order: its consumer's validation rejections were said.
    rejected: [bool; CHANNELS.len()],
    /// Per channel: its foreign samples were said.
    foreign: [bool; CHANNELS.len()],
}

/// Rows given up again are said at most this often, ns.
const GIVEN_UP_EVERY_NS: u64 = 1_000_000_000;

/// `latency.hlog`'s tags of the network hop on a site (after the channels').
pub const LINK_TAGS: [&str; 2] = ["link/master-to-slave", "link/slave-to-master"];

/// The `latency.hlog` tag of the network hop of `channel` (`LINK_TAGS`, after the channels'
/// tags): the master's bilateral channel, then the slave's; `None` for a channel that is not
/// bilateral.
pub fn hop_tag(channel: Channel) -> Option<usize> {
    let spec = channel.spec();
    (spec.carries == Carries::Bilateral)
        .then(|| Channel::ALL.len() + usize::from(spec.producer != Process::Master))
}

/// Ticks of rows the recorder assembles at once. In lockstep the robots stay within
/// `LOCKSTEP_LEAD` of the recorder; in realtime a row completes within the watchdog unless a
/// process is stopped, and a process that falls this far behind has its rows given up (counted
/// in `overrun`) rather than the recorder's memory growing with the run.
pub const WINDOW: u64 = 16_384;

impl Recorder {
    /// Subscribes to every channel of `session` for `scenario`'s run, writing into `dir`.
    pub fn new(session: &Session, scenario: &Scenario, dir: &Path, site: bool) -> Result<Self> {
        let (ticks, period_s) = (scenario.run.ticks(), scenario.run.period_s());
        let recover = scenario.safety.recover;
        let shape = TraceShape::of(scenario);
        let trace = TraceFile::create(dir, shape)?;
        let mut tags: Vec<&str> = Channel::ALL.iter().map(|c| c.name()).collect();
        if site {
            // The network hop of each bilateral direction, as the receiving link measured it.
            tags.extend(LINK_TAGS);
        }
        let mut subs = Subscriptions::open(session, scenario)?;
        if site {
            subs.hops = Some(
                session
                    .open::<HopSample>(LINK_HOPS)?
                    .quiet_subscriber(RECORDER_BUFFER)?,
            );
        }
        Ok(Recorder {
            subs,
            window: vec![Partial::default(); WINDOW.min(ticks) as usize],
            ticks,
            written: 0,
            rows_written: 0,
            trace,
            shape,
            period_s,
            latency: IntervalLog::create(&dir.join("latency.hlog"), &tags)?,
            counts: Default::default(),
            processes: [(); 4].map(|_| ProcessFigures::new()),
            late: [0; CHANNELS.len()],
            safe_stop: None,
            last_heard: [0; 4],
            first_safe: [None; 2],
            first_unhealthy: [None; 2],
            rejected: [0; CHANNELS.len()],
            foreign: [0; CHANNELS.len()],
            recover,
            site,
            channel_tick: [None; CHANNELS.len()],
            last_robot: Default::default(),
            skip: Vec::new(),
            skipped: 0,
            metrics: RunAccumulator::for_scenario(scenario),
            figure_rows: ThinnedRows::for_ticks(ticks),
            reference: Simulation::new(scenario),
            equal: true,
            overrun: 0,
            health: [(0, 0); 2],
            last_row: TraceRow::default(),
            mcap: None,
            told: Told::default(),
        })
    }

    /// Writes every sample, row and second of latency to `file` as well, from now on.
    pub fn write_mcap(&mut self, file: McapFile) {
        self.mcap = Some(file);
    }

    /// The first tick `process` has not completed: the one after the last it published on the
    /// channel it publishes last in a tick (once that has tick `k`, so has the rest).
    pub fn first_missing_tick(&self, process: Process) -> u64 {
        // A robot publishes its telemetry last, a reactive role its force (its only output).
        let last = process
            .output(Carries::Telemetry)
            .or(process.output(Carries::Force));
        last.and_then(|c| self.channel_tick[c.index()])
            .map_or(0, |t| t + 1)
    }

    /// Ticks done with, in order, so far: written to the trace or skipped.
    pub fn complete_rows(&self) -> usize {
        self.written as usize
    }

    /// Rows in `trace.csv`.
    pub fn rows_written(&self) -> u64 {
        self.rows_written
    }

    /// Runs the reference to its end (without keeping its rows) and says how it ended.
    pub fn reference_outcome(&mut self) -> Outcome {
        self.reference.finish()
    }

    /// Takes in everything that has arrived and writes the rows it completes.
    pub fn drain(&mut self) -> Result<()> {
        // Taken out while it is read, so that the rest of the recorder can be written to.
        let mut subs = std::mem::take(&mut self.subs);
        let read = self.take_in(&mut subs);
        self.subs = subs;
        read?;
        self.write_complete_rows()?;
        self.tell();
        Ok(())
    }

    /// Says in the log what has newly gone wrong since the last drain: rows given up (at most
    /// once a second), a channel's first samples rejected by its consumer, or foreign.
    fn tell(&mut self) {
        if self.overrun > self.told.given_up {
            let now = monotonic_ns();
            if self.told.given_up == 0 || now >= self.told.given_up_at + GIVEN_UP_EVERY_NS {
                warn!(
                    rows = self.overrun - self.told.given_up,
                    total = self.overrun,
                    "rows given up, missing from the trace: their samples never came (a process stopped past the recorder's window, or the link lost them)"
                );
                (self.told.given_up, self.told.given_up_at) = (self.overrun, now);
            }
        }
        let foreign = self.foreign_samples();
        for (i, c) in Channel::ALL.into_iter().enumerate() {
            if self.rejected[i] > 0 && !self.told.rejected[i] {
                self.told.rejected[i] = true;
                warn!(
                    channel = c.name(),
                    rejected = self.rejected[i],
                    "samples on {} rejected by its consumer's validation",
                    c.name()
                );
            }
            if foreign[i].0 > 0 && !self.told.foreign[i] {
                self.told.foreign[i] = true;
                warn!(
                    channel = c.name(),
                    rejected = foreign[i].0,
                    "samples on {} from a publisher other than its producer's, rejected",
                    c.name()
                );
            }
        }
    }

    fn take_in(&mut self, subs: &mut Subscriptions) -> Result<()> {
        let now = monotonic_ns();
        for (spec, inbox) in &mut subs.kinematics {
            while let Some((s, _)) = inbox.try_receive()? {
                self.log(spec.channel, &s)?;
                let Some(i) = self.book(spec, s.header(), now) else {
                    continue;
                };
                let row = &mut self.window[i].row;
                let Some(r) = spec.producer.robot_index() else {
                    continue;
                };
                if r == 0 {
                    (row.x_m, row.v_m) = (s.x, s.v);
                } else {
                    (row.x_s, row.v_s) = (s.x, s.v);
                }
                // What a restarted planar arm resumes from (a URDF arm, from its `q` below).
                (self.last_robot[r].x, self.last_robot[r].v) = ([s.x[0], s.x[1]], [s.v[0], s.v[1]]);
            }
        }
        for (spec, inbox) in &mut subs.forces {
            while let Some((s, _)) = inbox.try_receive()? {
                self.log(spec.channel, &s)?;
                let Some(i) = self.book(spec, s.header(), now) else {
                    continue;
                };
                let row = &mut self.window[i].row;
                match spec.producer {
                    Process::Operator => row.f_h = s.f,
                    _ => row.f_e = s.f,
                }
                // What the role reacted to: its tip input's latency and rejections.
                if let Some(input) = spec.producer.input(Carries::Kinematics) {
                    self.rejected[input.index()] = s.input_rejected;
                    self.foreign[input.index()] = self.foreign[input.index()].max(s.input_foreign);
                    self.latency.record(input.index(), s.input_latency_ns);
                }
                let figures = &mut self.processes[spec.producer.index()];
                latency::record(&mut figures.compute, s.compute_ns);
            }
        }
        for (spec, inbox) in &mut subs.bilateral {
            while let Some((s, _)) = inbox.try_receive()? {
                self.log(spec.channel, &s)?;
                self.book(spec, s.header(), now);
                self.log_hop(spec.channel.index() as u32, s.header().hop_ns);
            }
        }
        for (spec, inbox) in &mut subs.telemetry {
            while let Some((s, latency)) = inbox.try_receive()? {
                self.log(spec.channel, &s)?;
                // The inbox takes no sample whose health codes are unknown (it counts them,
                // below): this never skips one.
                let Some(telemetry) = s.telemetry() else {
                    continue;
                };
                let Some(i) = self.book(spec, s.header(), now) else {
                    continue;
                };
                let Some(r) = spec.producer.robot_index() else {
                    continue;
                };
                let partial = &mut self.window[i];
                let estimates = estimates(&telemetry);
                if r == 0 {
                    (partial.row.f_m, partial.row.theta_m) = (s.command, estimates);
                    partial.master = telemetry.health;
                } else {
                    (partial.row.f_s, partial.row.theta_s) = (s.command, estimates);
                    partial.slave = telemetry.health;
                }
                partial.passivity[r] = telemetry.passivity;
                self.last_robot[r].theta = s.theta;
                // What a restarted URDF arm resumes from (a valid sample holds at most 7).
                let joints = (s.joints as usize).min(s.q.len());
                self.last_robot[r].joints = joints;
                self.last_robot[r].q[..joints].copy_from_slice(&s.q[..joints]);
                self.health[r] = (s.health, s.trip);
                let (Some(local), Some(remote)) = (
                    spec.producer.input(Carries::Force),
                    spec.producer.input(Carries::Bilateral),
                ) else {
                    continue;
                };
                for (c, n) in [(local, s.local_foreign), (remote, s.remote_foreign)] {
                    self.foreign[c.index()] = self.foreign[c.index()].max(n);
                }
                Self::consumer_counts(
                    &mut self.rejected,
                    (&mut self.first_safe[r], &mut self.first_unhealthy[r]),
                    &s,
                    [local, remote],
                );
                Self::robot_figures(
                    &mut self.latency,
                    &mut self.processes[spec.producer.index()],
                    &mut self.late,
                    &s,
                    latency,
                    [local, remote, spec.channel],
                );
            }
            // The recorder is the telemetry channels' consumer: what its inbox rejected (health
            // codes this build does not know, another run's samples) is the channel's count.
            self.rejected[spec.channel.index()] = inbox.rejected();
        }
        for (spec, inbox) in &mut subs.contact {
            // Consumed by the master, which reports no latency of it: the channel's histogram
            // is the recorder's receipt, as for the telemetry channels.
            while let Some((s, latency)) = inbox.try_receive()? {
                self.log(spec.channel, &s)?;
                if let Some(i) = self.book(spec, s.header(), now) {
                    self.window[i].contact = s.estimate();
                }
                self.latency.record(spec.channel.index(), latency);
            }
        }
        // A driver's state and a robot's command: counted, logged, their receipt's latency
        // histogrammed, as for the contact estimate.
        for (spec, inbox) in &mut subs.joints {
            while let Some((s, latency)) = inbox.try_receive()? {
                self.log(spec.channel, &s)?;
                self.book(spec, s.header(), now);
                self.latency.record(spec.channel.index(), latency);
            }
        }
        for (spec, inbox) in &mut subs.torque {
            while let Some((s, latency)) = inbox.try_receive()? {
                self.log(spec.channel, &s)?;
                self.book(spec, s.header(), now);
                self.latency.record(spec.channel.index(), latency);
            }
        }
        // Last: the other site reports a hop before this site's link republishes the sample that
        // answers it, so a row completed in this pass has its hop in by now.
        if let Some(hops) = &mut subs.hops {
            while let Some((h, _)) = hops.try_receive()? {
                self.log_hop(h.channel, h.hop_ns);
            }
        }
        Ok(())
    }

    /// Logs one network hop of the bilateral channel of index `channel` under its `link/...`
    /// tag (a report of another index is ignored: no tag is its).
    fn log_hop(&mut self, channel: u32, hop_ns: u32) {
        let tag = Channel::ALL.get(channel as usize).and_then(|&c| hop_tag(c));
        if let Some(tag) = tag
            && hop_ns != 0
            && self.site
        {
            self.latency.record(tag, u64::from(hop_ns));
        }
    }

    /// Writes a sample to run.mcap as it was received, whether or not its row completes. Its
    /// own receipt time, not the drain's: a sample published during the drain is taken in it.
    fn log<T: Payload + serde::Serialize>(&mut self, channel: Channel, s: &T) -> Result<()> {
        match &mut self.mcap {
            Some(file) => file.sample(channel, s, monotonic_ns()),
            None => Ok(()),
        }
    }

    /// Books a sample of `spec`'s channel (counts, last tick, when its producer was heard) and
    /// returns the window slot of its row, with its part marked; `None` past the run's last tick
    /// or for a row already written or skipped.
    fn book(&mut self, spec: &ChannelSpec, h: &Header, now: u64) -> Option<usize> {
        let c = spec.channel.index();
        self.counts[c].saw(h.seq);
        self.channel_tick[c] = Some(h.tick);
        if spec.producer.is_role() {
            self.last_heard[spec.producer.index()] = now;
        }
        if h.tick >= self.ticks || h.tick < self.written {
            return None;
        }
        if h.tick >= self.written + WINDOW {
            self.give_up_to(h.tick + 1 - WINDOW);
        }
        let i = (h.tick % WINDOW) as usize;
        let p = &mut self.window[i];
        p.row.tick = h.tick;
        p.row.t = h.tick as f64 * self.period_s;
        if feeds_trace(spec.carries) {
            p.parts |= part(spec.channel);
        }
        Some(i)
    }

    /// Gives up the rows of ticks `written..to`: a sample `WINDOW` ticks ahead of them came.
    /// Whether the row of `tick`, holding `parts`, can no longer complete: each channel it lacks
    /// has delivered a later tick already. On a site a link carries each stream in order, so a
    /// sample it skipped (lost on the network, or while the other site's link restarted) never
    /// comes.
    fn never_completes(&self, tick: u64, parts: u16) -> bool {
        Channel::ALL
            .into_iter()
            .filter(|&c| COMPLETE & part(c) != 0 && parts & part(c) == 0)
            .all(|c| self.channel_tick[c.index()].is_some_and(|t| t > tick))
    }

    /// At the end of a site's run: the rows still incomplete (the other site's samples that a
    /// lossy link lost) are given up, and counted in `overrun`.
    pub fn give_up_the_rest(&mut self) {
        let before = self.overrun;
        self.give_up_to(self.ticks);
        if self.overrun > before {
            warn!(
                rows = self.overrun - before,
                total = self.overrun,
                "rows given up at the end: the other site's samples for them never came"
            );
        }
    }

    fn give_up_to(&mut self, to: u64) {
        while self.written < to {
            self.window[(self.written % WINDOW) as usize] = Partial::default();
            self.written += 1;
            self.overrun += 1;
        }
    }

    fn robot_figures(
        log: &mut IntervalLog,
        figures: &mut ProcessFigures,
        late: &mut [u64; CHANNELS.len()],
        s: &TelemetrySample,
        own_latency: u64,
        [local, remote, telemetry]: [Channel; 3],
    ) {
        // A held input has no latency: it is counted late instead.
        for (channel, ns) in [(local, s.local_latency_ns), (remote, s.remote_latency_ns)] {
            if ns > 0 {
                log.record(channel.index(), ns);
            } else {
                late[channel.index()] += 1;
            }
        }
        log.record(telemetry.index(), own_latency);
        latency::record(&mut figures.wake_late, s.wake_late_ns);
        latency::record(&mut figures.compute, s.compute_ns);
        latency::record(&mut figures.tick, s.tick_ns);
        figures.late_inputs = figures.late_inputs.max(s.late_inputs);
        figures.deadline_misses = figures.deadline_misses.max(s.deadline_misses);
    }

    fn consumer_counts(
        rejected: &mut [u64; CHANNELS.len()],
        (first_safe, first_unhealthy): (&mut Option<u64>, &mut Option<Health>),
        s: &TelemetrySample,
        [local, remote]: [Channel; 2],
    ) {
        rejected[local.index()] = rejected[local.index()].max(s.local_rejected);
        rejected[remote.index()] = rejected[remote.index()].max(s.remote_rejected);
        if s.health != 0 && first_safe.is_none_or(|t| s.header.tick < t) {
            *first_safe = Some(s.header.tick);
            *first_unhealthy = s.health();
        }
    }

    /// Takes `channel`'s samples from `publisher` only (the one its producer announced).
    pub fn pin(&mut self, channel: Channel, publisher: PublisherId) {
        self.subs.pin(channel, publisher);
    }

    /// Per channel in `Channel::ALL` order: foreign samples rejected, the most any subscriber
    /// did (the consumer's count, or the recorder's own), and the latest the recorder saw.
    pub fn foreign_samples(&self) -> [(u64, Option<Foreign>); CHANNELS.len()] {
        let mut out = self.subs.foreign();
        for (c, (n, _)) in out.iter_mut().enumerate() {
            *n = (*n).max(self.foreign[c]);
        }
        out
    }

    /// Declares ticks `from..to` lost (a process was down and restarted): their rows are
    /// left out of the trace instead of holding it up.
    pub fn skip(&mut self, from: u64, to: u64) {
        self.skip.push((from, to));
    }

    fn skipped(&self, tick: u64) -> bool {
        self.skip.iter().any(|&(a, b)| (a..b).contains(&tick))
    }

    fn write_complete_rows(&mut self) -> Result<()> {
        while self.safe_stop.is_none() && self.written < self.ticks {
            let slot = (self.written % WINDOW) as usize;
            if self.skipped(self.written) {
                self.window[slot] = Partial::default();
                self.written += 1;
                self.skipped += 1;
                continue;
            }
            if self.window[slot].parts != COMPLETE {
                if self.site && self.never_completes(self.written, self.window[slot].parts) {
                    self.window[slot] = Partial::default();
                    self.written += 1;
                    self.overrun += 1;
                    continue;
                }
                break;
            }
            let p = std::mem::take(&mut self.window[slot]);
            self.write_row(&p)?;
            self.written += 1;
            // The same rule as the reference: this row is the last.
            if let Some((robot, trip)) = stop_reason(p.master, p.slave, self.recover) {
                self.safe_stop = Some(SafeStop {
                    tick: p.row.tick,
                    robot,
                    trip,
                });
            }
        }
        Ok(())
    }

    /// Writes a complete row to the trace, the running figures and the comparison with the
    /// reference's next row.
    fn write_row(&mut self, p: &Partial) -> Result<()> {
        self.trace.write(&p.row)?;
        if let Some(file) = &mut self.mcap {
            file.row(&p.row, monotonic_ns())?;
        }
        self.rows_written += 1;
        self.metrics.push(&p.row, &p.passivity[0], &p.passivity[1]);
        self.metrics.push_contact(&p.contact);
        self.figure_rows.push(&p.row);
        self.last_row = p.row;
        // Compared as the rows come, so that no trace has to be kept for it. A skipped tick is
        // not compared: the reference's rows are matched against the trace's, in order.
        let reference = self.reference.step().map(|t| t.row);
        self.equal &= reference == Some(p.row);
        Ok(())
    }

    /// Flushes the trace and ends run.mcap's chunk (once a second, and at the end).
    pub fn flush(&mut self) -> Result<()> {
        if let Some(file) = &mut self.mcap {
            file.flush()?;
        }
        self.trace.flush()
    }

    /// Closes the latency interval that ends at `now` (since the recorder started): written to
    /// latency.hlog and, as percentiles per channel, to run.mcap's `/latency`.
    pub fn close_interval(&mut self, now: Duration) -> Result<()> {
        if let Some(file) = &mut self.mcap {
            let second = LatencySecond {
                from_s: self.latency.interval_start().as_secs_f64(),
                to_s: now.as_secs_f64(),
                channels: CHANNELS
                    .iter()
                    .map(|spec| ChannelLatency {
                        channel: spec.name,
                        latency: Percentiles::of(self.latency.open_interval(spec.channel.index())),
                    })
                    .collect(),
            };
            file.latency(&second, monotonic_ns())?;
        }
        self.latency.close_interval(now)
    }

    /// Completes run.mcap (its summary and footer), at the end of the run.
    pub fn finish_mcap(&mut self) -> Result<()> {
        match self.mcap.take() {
            Some(file) => file.finish(),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_bilateral_channel_has_the_hop_tag_named_after_it() {
        let mut tagged = Vec::new();
        for c in Channel::ALL {
            let Some(tag) = hop_tag(c) else {
                assert_ne!(c.spec().carries, Carries::Bilateral, "{}", c.name());
                continue;
            };
            let name = LINK_TAGS[tag - Channel::ALL.len()];
            assert_eq!(name, format!("link/{}", c.name().replace('/', "-")));
            tagged.push(name);
        }
        assert_eq!(tagged.len(), LINK_TAGS.len());
    }
}
