//! The supervisor's recorder: subscribes to every channel, assembles one trace row a tick from
//! the samples as they were published, writes rows in order while the run goes, and feeds the
//! latency histograms. A role that dies loses nothing it had already published.

use std::fs::File;
use std::path::Path;

use anyhow::{Context, Result};
use hdrhistogram::Histogram;
use teleop_model::signals::{Health, Trip};
use teleop_scenario::{Channel, Process, Scenario};
use teleop_transport::clock::monotonic_ns;
use teleop_transport::payload::{
    BilateralSample, ForceSample, KinematicsSample, Payload, TelemetrySample,
};
use teleop_transport::port::Inbox;
use teleop_transport::service::{RECORDER_BUFFER, Session};

use super::latency::{self, IntervalLog};
use crate::sim::stop_reason;
use crate::trace::{TraceRow, TraceWriter};

/// Parts of a row, one bit each.
const HANDLE: u8 = 1;
const TOOL: u8 = 2;
const OPERATOR_FORCE: u8 = 4;
const ENVIRONMENT_FORCE: u8 = 8;
const MASTER_TELEMETRY: u8 = 16;
const SLAVE_TELEMETRY: u8 = 32;
const COMPLETE: u8 = 63;

/// A row being assembled.
#[derive(Debug, Clone, Copy, Default)]
struct Partial {
    row: TraceRow,
    parts: u8,
    master: Health,
    slave: Health,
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
    handle: Inbox<KinematicsSample>,
    tool: Inbox<KinematicsSample>,
    operator_force: Inbox<ForceSample>,
    environment_force: Inbox<ForceSample>,
    to_slave: Inbox<BilateralSample>,
    to_master: Inbox<BilateralSample>,
    master_telemetry: Inbox<TelemetrySample>,
    slave_telemetry: Inbox<TelemetrySample>,
    rows: Vec<Partial>,
    /// Rows `..written` are in `trace.csv`.
    written: usize,
    trace: TraceWriter<File>,
    period_s: f64,
    /// Latency per channel, tagged in `Channel::ALL` order.
    pub latency: IntervalLog,
    /// Per channel counts, in `Channel::ALL` order.
    pub counts: [ChannelCount; 8],
    /// Figures per process: operator, master, slave, environment.
    pub processes: [ProcessFigures; 4],
    /// Inputs held late, per channel, in `Channel::ALL` order.
    pub late: [u64; 8],
    /// The first row whose robot tripped, once it is complete.
    pub safe_stop: Option<SafeStop>,
    /// Per process: when the recorder last heard from it (CLOCK_MONOTONIC ns, 0: never).
    pub last_heard: [u64; 4],
    /// Per robot (master, slave): the first tick it reported its safe state.
    pub first_safe: [Option<u64>; 2],
    /// Samples rejected by validation at their consumer, per channel in `Channel::ALL` order.
    pub rejected: [u64; 8],
    /// `safety.recover`: whether a safe state ends the trace.
    recover: bool,
    /// Per channel in `Channel::ALL` order: the last tick received.
    channel_tick: [Option<u64>; 8],
    /// Per robot (master, slave): the last tip (x, v) and estimates recorded.
    pub last_robot: [teleop_model::robot::ResumeState; 2],
    /// Ticks whose rows can never complete (a process was down): skipped in the trace.
    skip: Vec<(u64, u64)>,
    /// Rows skipped so far.
    pub skipped: u64,
}

fn index(channel: Channel) -> usize {
    Channel::ALL.iter().position(|&c| c == channel).unwrap_or(0)
}

impl Recorder {
    /// Subscribes to every channel of `session` for `scenario`'s run, writing into `dir`.
    pub fn new(session: &Session, scenario: &Scenario, dir: &Path) -> Result<Self> {
        let (ticks, period_s) = (scenario.run.ticks(), scenario.run.period_s());
        let recover = scenario.safety.recover;
        let quiet = |c: Channel| -> Result<Inbox<KinematicsSample>> {
            Ok(session.open_channel(c)?.quiet_subscriber(RECORDER_BUFFER)?)
        };
        let trace_path = dir.join("trace.csv");
        let trace = TraceWriter::new(
            File::create(&trace_path)
                .with_context(|| format!("creating {}", trace_path.display()))?,
        )?;
        let tags: Vec<&str> = Channel::ALL.iter().map(|c| c.name()).collect();
        Ok(Recorder {
            handle: quiet(Channel::MasterHandle)?,
            tool: quiet(Channel::SlaveTool)?,
            operator_force: session
                .open_channel(Channel::OperatorForce)?
                .quiet_subscriber(RECORDER_BUFFER)?,
            environment_force: session
                .open_channel(Channel::EnvironmentForce)?
                .quiet_subscriber(RECORDER_BUFFER)?,
            to_slave: session
                .open_channel(Channel::MasterToSlave)?
                .quiet_subscriber(RECORDER_BUFFER)?,
            to_master: session
                .open_channel(Channel::SlaveToMaster)?
                .quiet_subscriber(RECORDER_BUFFER)?,
            master_telemetry: session
                .open_channel(Channel::MasterTelemetry)?
                .quiet_subscriber(RECORDER_BUFFER)?,
            slave_telemetry: session
                .open_channel(Channel::SlaveTelemetry)?
                .quiet_subscriber(RECORDER_BUFFER)?,
            rows: vec![Partial::default(); ticks as usize],
            written: 0,
            trace,
            period_s,
            latency: IntervalLog::create(&dir.join("latency.hlog"), &tags)?,
            counts: Default::default(),
            processes: [(); 4].map(|_| ProcessFigures::new()),
            late: [0; 8],
            safe_stop: None,
            last_heard: [0; 4],
            first_safe: [None; 2],
            rejected: [0; 8],
            recover,
            channel_tick: [None; 8],
            last_robot: Default::default(),
            skip: Vec::new(),
            skipped: 0,
        })
    }

    /// The first tick `process` has not completed: the one after the last it published on the
    /// channel it publishes last in a tick (once that has tick `k`, so has the rest).
    pub fn first_missing_tick(&self, process: Process) -> u64 {
        let last = match process {
            Process::Operator => Channel::OperatorForce,
            Process::Master => Channel::MasterTelemetry,
            Process::Slave => Channel::SlaveTelemetry,
            Process::Environment => Channel::EnvironmentForce,
        };
        self.channel_tick[index(last)].map_or(0, |t| t + 1)
    }

    /// Complete rows, in order, so far.
    pub fn complete_rows(&self) -> usize {
        self.written
    }

    /// Takes in everything that has arrived and writes the rows it completes.
    pub fn drain(&mut self) -> Result<()> {
        let ticks = self.rows.len() as u64;
        let period_s = self.period_s;
        let now = monotonic_ns();
        macro_rules! each {
            ($inbox:expr, $channel:expr, $process:expr, |$s:ident, $lat:ident, $p:ident| $body:block) => {
                while let Some(($s, $lat)) = $inbox.try_receive()? {
                    let h = *$s.header();
                    self.counts[index($channel)].saw(h.seq);
                    self.channel_tick[index($channel)] = Some(h.tick);
                    self.last_heard[$process] = now;
                    if h.tick >= ticks {
                        continue;
                    }
                    let $p = &mut self.rows[h.tick as usize];
                    $p.row.tick = h.tick;
                    $p.row.t = h.tick as f64 * period_s;
                    let _ = $lat;
                    $body
                }
            };
        }
        each!(self.handle, Channel::MasterHandle, 1, |s, lat, p| {
            p.row.x_m = s.x;
            p.row.v_m = s.v;
            (self.last_robot[0].x, self.last_robot[0].v) = (s.x, s.v);
            p.parts |= HANDLE;
        });
        each!(self.tool, Channel::SlaveTool, 2, |s, lat, p| {
            p.row.x_s = s.x;
            p.row.v_s = s.v;
            (self.last_robot[1].x, self.last_robot[1].v) = (s.x, s.v);
            p.parts |= TOOL;
        });
        each!(
            self.operator_force,
            Channel::OperatorForce,
            0,
            |s, lat, p| {
                p.row.f_h = s.f;
                p.parts |= OPERATOR_FORCE;
                self.rejected[index(Channel::MasterHandle)] = s.input_rejected;
                self.latency
                    .record(index(Channel::MasterHandle), s.input_latency_ns);
                latency::record(&mut self.processes[0].compute, s.compute_ns);
            }
        );
        each!(
            self.environment_force,
            Channel::EnvironmentForce,
            3,
            |s, lat, p| {
                p.row.f_e = s.f;
                p.parts |= ENVIRONMENT_FORCE;
                self.rejected[index(Channel::SlaveTool)] = s.input_rejected;
                self.latency
                    .record(index(Channel::SlaveTool), s.input_latency_ns);
                latency::record(&mut self.processes[3].compute, s.compute_ns);
            }
        );
        each!(self.to_slave, Channel::MasterToSlave, 1, |s, lat, p| {
            let _ = (s, p);
        });
        each!(self.to_master, Channel::SlaveToMaster, 2, |s, lat, p| {
            let _ = (s, p);
        });
        each!(
            self.master_telemetry,
            Channel::MasterTelemetry,
            1,
            |s, lat, p| {
                p.row.f_m = s.command;
                p.row.theta_m = s.theta;
                self.last_robot[0].theta = s.theta;
                p.master = s.telemetry().health;
                p.parts |= MASTER_TELEMETRY;
                Self::consumer_counts(
                    &mut self.rejected,
                    &mut self.first_safe[0],
                    &s,
                    [Channel::OperatorForce, Channel::SlaveToMaster],
                );
                Self::robot_figures(
                    &mut self.latency,
                    &mut self.processes[1],
                    &mut self.late,
                    &s,
                    lat,
                    [
                        Channel::OperatorForce,
                        Channel::SlaveToMaster,
                        Channel::MasterTelemetry,
                    ],
                );
            }
        );
        each!(
            self.slave_telemetry,
            Channel::SlaveTelemetry,
            2,
            |s, lat, p| {
                p.row.f_s = s.command;
                p.row.theta_s = s.theta;
                self.last_robot[1].theta = s.theta;
                p.slave = s.telemetry().health;
                p.parts |= SLAVE_TELEMETRY;
                Self::consumer_counts(
                    &mut self.rejected,
                    &mut self.first_safe[1],
                    &s,
                    [Channel::EnvironmentForce, Channel::MasterToSlave],
                );
                Self::robot_figures(
                    &mut self.latency,
                    &mut self.processes[2],
                    &mut self.late,
                    &s,
                    lat,
                    [
                        Channel::EnvironmentForce,
                        Channel::MasterToSlave,
                        Channel::SlaveTelemetry,
                    ],
                );
            }
        );
        self.write_complete_rows()
    }

    fn robot_figures(
        log: &mut IntervalLog,
        figures: &mut ProcessFigures,
        late: &mut [u64; 8],
        s: &TelemetrySample,
        own_latency: u64,
        [local, remote, telemetry]: [Channel; 3],
    ) {
        // A held input has no latency: it is counted late instead.
        for (channel, ns) in [(local, s.local_latency_ns), (remote, s.remote_latency_ns)] {
            if ns > 0 {
                log.record(index(channel), ns);
            } else {
                late[index(channel)] += 1;
            }
        }
        log.record(index(telemetry), own_latency);
        latency::record(&mut figures.wake_late, s.wake_late_ns);
        latency::record(&mut figures.compute, s.compute_ns);
        latency::record(&mut figures.tick, s.tick_ns);
        figures.late_inputs = figures.late_inputs.max(s.late_inputs);
        figures.deadline_misses = figures.deadline_misses.max(s.deadline_misses);
    }

    fn consumer_counts(
        rejected: &mut [u64; 8],
        first_safe: &mut Option<u64>,
        s: &TelemetrySample,
        [local, remote]: [Channel; 2],
    ) {
        rejected[index(local)] = rejected[index(local)].max(s.local_rejected);
        rejected[index(remote)] = rejected[index(remote)].max(s.remote_rejected);
        if s.health != 0 && first_safe.is_none_or(|t| s.header.tick < t) {
            *first_safe = Some(s.header.tick);
        }
    }

    /// Declares ticks `from..to` lost (a process was down and restarted): their rows are
    /// left out of the trace instead of holding it up.
    pub fn skip(&mut self, from: u64, to: u64) {
        self.skip.push((from, to));
    }

    fn skipped(&self, tick: usize) -> bool {
        self.skip
            .iter()
            .any(|&(a, b)| (a..b).contains(&(tick as u64)))
    }

    fn write_complete_rows(&mut self) -> Result<()> {
        while self.safe_stop.is_none() && self.written < self.rows.len() {
            if self.skipped(self.written) {
                self.rows[self.written].parts = 0;
                self.written += 1;
                self.skipped += 1;
                continue;
            }
            if self.rows[self.written].parts != COMPLETE {
                break;
            }
            let p = self.rows[self.written];
            self.trace.write(&p.row)?;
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

    /// Flushes the trace (once a second, and at the end).
    pub fn flush(&mut self) -> Result<()> {
        self.trace.flush().context("writing trace.csv")
    }

    /// The complete rows, in order (skipped ticks left out).
    pub fn rows(&self) -> Vec<TraceRow> {
        self.rows[..self.written]
            .iter()
            .filter(|p| p.parts == COMPLETE)
            .map(|p| p.row)
            .collect()
    }
}
