//! The run's status for viewers (`teleop top`): assembled from what the recorder and the watch
//! already hold and published on `supervisor/status` a few times a second, and once at the end.
//! A viewer reads only this, so watching a run costs its roles nothing.

use anyhow::Result;
use teleop_scenario::topology::CHANNELS;
use teleop_scenario::{Mode, Process, Scenario};
use teleop_transport::payload::{
    ChannelStatus, NEVER, RobotStatus, STATE_ENDED, STATE_RUNNING, STATE_STARTING, STATUS_FAULTS,
    StatusSample, text_field,
};
use teleop_transport::port::Outbox;
use teleop_transport::service::Service;
use teleop_transport::sys::thread_cpu_ns;

use super::recorder::Recorder;
use teleop_record::latency::Percentiles;
use teleop_record::summary::{Detected, FaultEntry, InjectedKind};
use teleop_record::trace::TraceRow;

/// Between two publications, ns: 4 Hz, a viewer's refresh, far below the run's rate.
pub const PERIOD_NS: u64 = 250_000_000;

/// The supervisor's end of `supervisor/status`.
pub struct Status {
    outbox: Outbox<StatusSample>,
    /// The next sample, kept between publications: the per-second figures change only once a
    /// second, the fault lines only when a fault comes.
    sample: StatusSample,
    /// CLOCK_MONOTONIC of the next publication, ns.
    next_ns: u64,
    /// Per channel, samples received at the last close of a second, and when that was.
    received_at_second: [u64; CHANNELS.len()],
    second_ns: u64,
    /// Entries of the fault log already turned into lines.
    faults_seen: usize,
}

impl Status {
    /// The publisher for `scenario`'s run, named `name`, first publishing at `now`.
    pub fn new(
        service: &Service<StatusSample>,
        scenario: &Scenario,
        name: &str,
        now: u64,
    ) -> Result<Self> {
        let sample = StatusSample {
            ticks: scenario.run.ticks(),
            mode: match scenario.run.mode {
                Mode::Lockstep => 0,
                Mode::Realtime => 1,
            },
            state: STATE_STARTING,
            scenario: text_field(name),
            robots: [RobotStatus {
                first_safe_tick: NEVER,
                ..RobotStatus::default()
            }; 2],
            ..StatusSample::default()
        };
        Ok(Status {
            outbox: service.publisher()?,
            sample,
            next_ns: now,
            received_at_second: [0; CHANNELS.len()],
            second_ns: now,
            faults_seen: 0,
        })
    }

    /// At the close of a second, before the recorder's latency interval is closed (it holds the
    /// second's samples until then): each channel's rate and percentiles over that second.
    pub fn close_second(&mut self, recorder: &Recorder, now: u64) {
        let cpu = thread_cpu_ns();
        let seconds = now.saturating_sub(self.second_ns) as f64 / 1e9;
        for (i, line) in self.sample.channels.iter_mut().enumerate() {
            let received = recorder.counts[i].received;
            let new = received - self.received_at_second[i];
            line.rate_hz = if seconds > 0.0 {
                (new as f64 / seconds).round() as u64
            } else {
                0
            };
            let p = Percentiles::of(recorder.latency.open_interval(i));
            (line.p50_ns, line.p99_ns, line.max_ns) = (p.p50_ns, p.p99_ns, p.max_ns);
            self.received_at_second[i] = received;
        }
        self.second_ns = now;
        self.sample.cost_ns += thread_cpu_ns().saturating_sub(cpu);
    }

    /// Publishes the status as it is at `now`, if a period has passed since the last one.
    /// `t0_ns`: tick 0's deadline once handed out; `log`: the fault report so far.
    pub fn publish_due(
        &mut self,
        now: u64,
        recorder: &Recorder,
        t0_ns: Option<u64>,
        log: &[FaultEntry],
    ) -> Result<()> {
        if now < self.next_ns {
            return Ok(());
        }
        self.next_ns = now + PERIOD_NS;
        if let Some(t0) = t0_ns {
            self.sample.state = STATE_RUNNING;
            self.sample.elapsed_ns = now.saturating_sub(t0);
        }
        self.publish(recorder, log)
    }

    /// The supervisor's last word: the run is over, how and why (`summary.json`'s outcome and
    /// reason).
    pub fn publish_end(
        &mut self,
        recorder: &Recorder,
        log: &[FaultEntry],
        outcome: &str,
        reason: Option<&str>,
    ) -> Result<()> {
        self.sample.state = STATE_ENDED;
        let text = match reason {
            Some(r) => format!("{outcome}: {r}"),
            None => outcome.to_string(),
        };
        self.sample.outcome = text_field(&text);
        self.publish(recorder, log)
    }

    fn publish(&mut self, recorder: &Recorder, log: &[FaultEntry]) -> Result<()> {
        let cpu = thread_cpu_ns();
        assemble(&mut self.sample, recorder);
        let happened = || log.iter().filter(|f| !f.is_scenario());
        // Only entries new since the last publication are formatted (a fault is rare).
        for entry in happened().skip(self.faults_seen) {
            self.sample.last_faults.copy_within(0..STATUS_FAULTS - 1, 1);
            self.sample.last_faults[0] = text_field(&fault_line(entry));
        }
        self.faults_seen = happened().count();
        self.sample.faults = self.faults_seen as u64;
        let tick = recorder.complete_rows() as u64;
        self.outbox.publish(tick, self.sample, 0)?;
        // This publication's cost shows in the next.
        self.sample.cost_ns += thread_cpu_ns().saturating_sub(cpu);
        Ok(())
    }
}

/// The counts and robot lines of `sample`, from the recorder as it is.
fn assemble(sample: &mut StatusSample, recorder: &Recorder) {
    let foreign = recorder.foreign_samples();
    for (i, line) in sample.channels.iter_mut().enumerate() {
        *line = ChannelStatus {
            received: recorder.counts[i].received,
            lost: recorder.counts[i].lost,
            late: recorder.late[i],
            rejected: recorder.rejected[i],
            foreign: foreign[i].0,
            ..*line
        };
    }
    for robot in [Process::Master, Process::Slave] {
        let r = robot.robot_index().expect("a robot");
        let figures = &recorder.processes[robot.index()];
        let (health, trip) = recorder.health[r];
        sample.robots[r] = RobotStatus {
            health,
            trip,
            first_safe_tick: recorder.first_safe[r].unwrap_or(NEVER),
            joints: recorder.shape.joints as u32,
            reserved: 0,
            estimates: match r {
                0 => recorder.last_row.theta_m,
                _ => recorder.last_row.theta_s,
            },
            tracking_error: tracking_error(robot, &recorder.last_row),
            deadline_misses: figures.deadline_misses,
            late_inputs: figures.late_inputs,
        };
    }
}

/// What `robot` is to drive to zero, in `row`: the master the force error `f_h - f_e` (it
/// feels the environment), the slave the position error `x_m - x_s` (it follows the master).
fn tracking_error(robot: Process, row: &TraceRow) -> [f64; 3] {
    let (a, b) = match robot {
        Process::Master => (row.f_h, row.f_e),
        _ => (row.x_m, row.x_s),
    };
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// One line of text for an entry of the fault report.
pub fn fault_line(entry: &FaultEntry) -> String {
    match entry {
        FaultEntry::Scenario(f) => format!("planned at tick {}", f.start_tick),
        FaultEntry::Injected(i) => {
            let kind = match i.kind {
                InjectedKind::Kill => "kill",
                InjectedKind::Stop => "stop",
                InjectedKind::Crash => "crash",
                InjectedKind::Continue => "continue",
            };
            format!("{kind} {} at row {}", i.process.name(), i.recorded_tick)
        }
        FaultEntry::Detected(d) => match d {
            Detected::ProcessEnded(e) => {
                format!("{} ended ({}) at tick {}", e.process.name(), e.how, e.tick)
            }
            Detected::Silent {
                process,
                tick,
                silent_ms,
            } => format!("{} silent {silent_ms} ms at tick {tick}", process.name()),
            Detected::HeardAgain { process, .. } => format!("{} heard again", process.name()),
            Detected::RowsGivenUp { ticks } => format!("{ticks} rows given up"),
            Detected::FirstSafe { process, tick } => {
                format!("{} safe state at tick {tick}", process.name())
            }
            Detected::Intrusion(i) => format!("intrusion on {} by pid {}", i.channel, i.pid),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_record::summary::Injected;
    use teleop_record::trace::padded;

    #[test]
    fn the_master_tracks_force_and_the_slave_position() {
        let row = TraceRow {
            x_m: padded(&[0.5, 0.25]),
            x_s: padded(&[0.25, 0.25]),
            f_h: padded(&[10.0, -2.0]),
            f_e: padded(&[7.0, -2.0]),
            ..TraceRow::default()
        };
        assert_eq!(tracking_error(Process::Master, &row), [3.0, 0.0, 0.0]);
        assert_eq!(tracking_error(Process::Slave, &row), [0.25, 0.0, 0.0]);
    }

    #[test]
    fn fault_lines_name_the_process_and_the_tick() {
        let kill = FaultEntry::Injected(Injected {
            kind: InjectedKind::Kill,
            process: Process::Slave,
            tick: Some(1000),
            recorded_tick: 998,
        });
        assert_eq!(fault_line(&kill), "kill slave at row 998");
        let given_up = FaultEntry::Detected(Detected::RowsGivenUp { ticks: 12 });
        assert_eq!(fault_line(&given_up), "12 rows given up");
    }
}
