//! The run folder of docs/runtime.md §6: `scenario.toml`, `trace.csv`, `summary.json`, `plots/`.
//! `summary.json` is typed here, every field of it, so that what the tests and the README read
//! is written in one place.

use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::ops::Index;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use teleop_scenario::{Channel, Fault, Mode, Process, Scenario};

use crate::latency::Percentiles;
use crate::metrics::RunMetrics;
use crate::outcome::{Outcome, OutcomeKind};
use crate::trace::{self, TraceRow};

/// `summary.json` (docs/runtime.md §6). Its field names are read by the tests and the README;
/// it reads back as it was written (`teleop recover` writes one too, with null where the files
/// of a cut run do not hold a figure: the `Option`s below that a finished run always fills).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The scenario's name (null when recovered from a folder named with `--out`).
    pub scenario: Option<String>,
    /// `sim` (in-process reference) or `run` (four processes).
    pub driver: Driver,
    /// Rows in the trace.
    pub ticks: u64,
    /// `completed`, `safe-stop`, `failed` or `interrupted`.
    pub outcome: OutcomeKind,
    /// Why the run ended other than `completed`.
    pub reason: Option<String>,
    /// Tracking figures, and the delay figures beside them.
    pub metrics: RunMetrics,
    /// Per channel latency figures, by channel name (filled by the process runtime).
    pub channels: BTreeMap<Channel, ChannelFigures>,
    /// Per process figures (filled by the process runtime).
    pub processes: Processes,
    /// The scenario's faults, then what was injected and detected, in order.
    pub faults: Vec<FaultEntry>,
    /// What only a run through processes has (`run_id`, `mode`, `reference`, pace).
    #[serde(flatten)]
    pub run: Option<RunFacts>,
    /// `teleop site`: which site this record is of.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub site: Option<Site>,
    /// `teleop site`: what the site's link saw of the network.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link: Option<LinkFigures>,
}

/// `driver`: what ran the scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Driver {
    /// `teleop sim`: the in-process reference.
    Sim,
    /// `teleop run` or `teleop site`: the role processes.
    Run,
}

impl Driver {
    /// Its word in `summary.json` (and run.mcap's `driver`).
    pub fn name(self) -> &'static str {
        match self {
            Driver::Sim => "sim",
            Driver::Run => "run",
        }
    }
}

/// `site`: which of the two sites of `teleop site`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Site {
    /// The operator and the master.
    Master,
    /// The slave and the environment.
    Slave,
}

impl Site {
    /// Its name on the command line and in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Site::Master => "master",
            Site::Slave => "slave",
        }
    }
}

/// `summary.json` `link`: the network between the two sites, as this site's link saw it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkFigures {
    /// The peer's clock minus this host's, µs (four-timestamp estimate, docs/sites.md §4).
    pub offset_us: f64,
    /// Its uncertainty: the true offset lies within `offset_us ±` this (half the width of the
    /// pings' intersection, `teleop_wire::clock`), µs.
    pub offset_uncertainty_us: f64,
    /// Round trip of the pings, p50 and p99, µs.
    pub round_trip_p50_us: f64,
    /// See `round_trip_p50_us`.
    pub round_trip_p99_us: f64,
    /// Pings answered.
    pub pings: u64,
    /// Samples sent to the peer.
    pub sent: u64,
    /// Samples that arrived from the peer.
    pub received: u64,
    /// Sequence numbers the peer's samples skipped.
    pub lost: u64,
    /// Samples that arrived after a newer one of their stream (dropped).
    pub reordered: u64,
    /// Messages refused (another format, layout or stream).
    pub rejected: u64,
    /// Samples of this site's channels that the link's own subscriber buffers dropped before it
    /// could send them (gaps in their sequence numbers): lost before the network, so the peer's
    /// `lost` does not count them. 0 in a summary written before the link counted them.
    #[serde(default)]
    pub dropped_local: u64,
    /// The network hop of the bilateral sample this site received (the peer link's send to
    /// this link's receipt, offset-corrected): `latency.hlog`'s `link/...` tag.
    pub hop: Percentiles,
}

/// A channel's figures in `summary.json`. The counts are kept in memory only: null in the
/// summary of a cut run, whose latency figures come from `latency.hlog`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ChannelFigures {
    /// Latency at the subscriber.
    #[serde(flatten)]
    pub latency: Percentiles,
    /// Samples the recorder received.
    pub received: Option<u64>,
    /// Samples missing from the recorder's sequence.
    pub lost: Option<u64>,
    /// Inputs its consumer held as late (realtime).
    pub late: Option<u64>,
    /// Samples its consumer rejected by validation.
    pub rejected: Option<u64>,
    /// Samples rejected because their publisher was not the one announced for the channel (the
    /// most any subscriber of it rejected: its consumer's count, or the recorder's).
    pub foreign: Option<u64>,
}

/// `processes`: one entry per role by name (and a site's link), and the supervisor's own usage.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Processes {
    /// The role processes (and a site's link), by name.
    #[serde(flatten)]
    pub roles: BTreeMap<ProcessName, RoleFigures>,
    /// The supervisor.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub supervisor: Option<Usage>,
}

/// The figures of a role process; panics if there are none (a `teleop sim` or recovered
/// summary has none).
impl Index<Process> for Processes {
    type Output = RoleFigures;

    fn index(&self, process: Process) -> &RoleFigures {
        &self[ProcessName::from(process)]
    }
}

/// The figures of a process by its key; panics if there are none.
impl Index<ProcessName> for Processes {
    type Output = RoleFigures;

    fn index(&self, name: ProcessName) -> &RoleFigures {
        self.roles
            .get(&name)
            .unwrap_or_else(|| panic!("no figures of the {} process", name.name()))
    }
}

/// A key of `processes`: a role, or a site's link. In name order, the order `summary.json`
/// lists them in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProcessName {
    /// The environment role.
    Environment,
    /// A site's link to the other site (`teleop site`).
    Link,
    /// The master role.
    Master,
    /// The driver of the master's arm (an external plant).
    MasterDriver,
    /// The operator role.
    Operator,
    /// The slave role.
    Slave,
    /// The driver of the slave's arm (an external plant).
    SlaveDriver,
}

impl ProcessName {
    /// The key as `summary.json` spells it.
    pub fn name(self) -> &'static str {
        match self {
            ProcessName::Link => "link",
            ProcessName::Environment => Process::Environment.name(),
            ProcessName::Master => Process::Master.name(),
            ProcessName::Operator => Process::Operator.name(),
            ProcessName::Slave => Process::Slave.name(),
            ProcessName::MasterDriver => Process::MasterDriver.name(),
            ProcessName::SlaveDriver => Process::SlaveDriver.name(),
        }
    }
}

impl From<Process> for ProcessName {
    fn from(p: Process) -> Self {
        match p {
            Process::Operator => ProcessName::Operator,
            Process::Master => ProcessName::Master,
            Process::Slave => ProcessName::Slave,
            Process::Environment => ProcessName::Environment,
            Process::MasterDriver => ProcessName::MasterDriver,
            Process::SlaveDriver => ProcessName::SlaveDriver,
        }
    }
}

/// A role process's figures (`cpu_s`, `max_rss_kib` and `exit` are null if it never ended).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoleFigures {
    /// User + system CPU time, s.
    pub cpu_s: Option<f64>,
    /// Peak resident set, KiB.
    pub max_rss_kib: Option<u64>,
    /// "exit status 0", "killed by signal 9".
    pub exit: Option<String>,
    /// Ticks that ended after the next deadline.
    pub deadline_misses: u64,
    /// Inputs held because they were late.
    pub late_inputs: u64,
    /// Wake-up lateness against the tick deadline.
    pub wake_late: Percentiles,
    /// Compute time per tick.
    pub compute: Percentiles,
    /// Whole-tick time.
    pub tick: Percentiles,
    /// Its scheduling and locked memory (a run through processes).
    #[serde(flatten)]
    pub scheduled: Option<Scheduled>,
}

/// A process's scheduling in `summary.json`, as the kernel reported it, not as `--rt` asked.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Scheduled {
    /// `fifo:PRIO` or `other` (`sched_getscheduler`, `sched_getparam`).
    pub sched: String,
    /// Why the priority `--rt` asked was not granted: the kernel's error, e.g.
    /// `EPERM: Operation not permitted`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sched_reason: Option<String>,
    /// Whether its memory was locked (`mlockall`): `VmLck` was above zero.
    pub memory_locked: bool,
}

/// A process's resource usage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Usage {
    /// User + system CPU time, s.
    pub cpu_s: f64,
    /// Peak resident set, KiB.
    pub max_rss_kib: u64,
    /// Its scheduling and locked memory.
    #[serde(flatten)]
    pub scheduled: Option<Scheduled>,
}

/// The top-level fields of a run through processes. Only `mode` is always known: the rest is
/// null in the summary of a cut run (the supervisor compares and measures at the end, and the
/// run id is known only when the run was found stale).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunFacts {
    /// The run id, 16 hex digits (names its iceoryx2 files).
    pub run_id: Option<String>,
    /// `lockstep` or `realtime`.
    pub mode: Mode,
    /// The comparison with the in-process reference.
    pub reference: Option<Reference>,
    /// From tick 0's start to the last row recorded, s.
    pub elapsed_s: Option<f64>,
    /// Rows per second of `elapsed_s`, rounded.
    pub ticks_per_s: Option<f64>,
}

/// The trace of a run against the reference's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reference {
    /// Whether the rows are bit-for-bit the reference's.
    pub equal: bool,
    /// Rows compared (the run's).
    pub compared_ticks: usize,
    /// How the reference ended.
    pub reference_outcome: OutcomeKind,
    /// Inputs the robots held as late (a realtime run differs from the reference where any were).
    pub late_inputs: u64,
}

/// One entry of `faults`, tagged by `source`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "source", rename_all = "kebab-case")]
pub enum FaultEntry {
    /// A `[[fault]]` of the scenario.
    Scenario(ScenarioFault),
    /// What the supervisor did to a process.
    Injected(Injected),
    /// What the supervisor saw.
    Detected(Detected),
}

impl FaultEntry {
    /// Whether the entry is the scenario's plan rather than something that happened.
    pub fn is_scenario(&self) -> bool {
        matches!(self, FaultEntry::Scenario(_))
    }
}

/// A scenario fault as written, with its tick window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioFault {
    /// The `[[fault]]` entry.
    #[serde(flatten)]
    pub fault: Fault,
    /// Its first tick.
    pub start_tick: u64,
    /// The tick it ends at, if it ends.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub end_tick: Option<u64>,
}

/// A signal the supervisor sent (or, for `crash`, the tick it saw the role abort itself at).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Injected {
    /// What was done.
    pub kind: InjectedKind,
    /// To which process.
    pub process: Process,
    /// The fault's tick (none for `continue`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tick: Option<u64>,
    /// Complete rows when it was done.
    pub recorded_tick: u64,
}

/// `kind` of an injected entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum InjectedKind {
    /// SIGKILL.
    Kill,
    /// SIGSTOP.
    Stop,
    /// The role aborts itself.
    Crash,
    /// SIGCONT after a stop.
    Continue,
}

/// Something the supervisor detected, tagged by `what`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "what")]
pub enum Detected {
    /// A role process ended other than cleanly.
    #[serde(rename = "process ended")]
    ProcessEnded(ProcessEnded),
    /// A live process published nothing for `silent_ms`.
    #[serde(rename = "process silent")]
    Silent {
        /// Which.
        process: Process,
        /// The first tick it has not completed.
        tick: u64,
        /// The silence that counts, ms.
        silent_ms: u64,
    },
    /// A silent process published again.
    #[serde(rename = "process heard again")]
    HeardAgain {
        /// Which.
        process: Process,
        /// The last tick it completed, if any.
        tick: Option<u64>,
    },
    /// Rows the recorder gave up because samples `WINDOW` ticks newer came first (a process
    /// stopped that long in realtime): they are missing from the trace.
    #[serde(rename = "rows given up")]
    RowsGivenUp {
        /// How many.
        ticks: u64,
    },
    /// The first tick a robot reported its safe state.
    #[serde(rename = "first safe-state tick")]
    FirstSafe {
        /// `master` or `slave`.
        process: Process,
        /// The tick.
        tick: u64,
    },
    /// A publisher other than the one announced for a channel: its first sample, or the
    /// publisher itself found on the channel's service.
    #[serde(rename = "intrusion")]
    Intrusion(Intrusion),
}

/// A foreign publisher on a channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Intrusion {
    /// The channel's service, or `supervisor/ready` for a forged ready word.
    pub channel: String,
    /// A sample's: the tick it claims; a publisher's: complete rows when it was found.
    pub tick: u64,
    /// The process that created the publisher (iceoryx2's publisher ids hold its pid).
    pub pid: u32,
    /// Its iceoryx2 publisher id, hex.
    pub publisher: String,
    /// `sample` (one reached the recorder and was rejected), `publisher` (the supervisor found
    /// it on the service) or `ready word` (it spoke for a role on `supervisor/ready`; not taken).
    pub seen: Seen,
}

/// `seen` of an intrusion: how the foreign publisher showed itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Seen {
    /// One of its samples reached the recorder and was rejected.
    #[serde(rename = "sample")]
    Sample,
    /// The supervisor found it on the channel's service.
    #[serde(rename = "publisher")]
    Publisher,
    /// It spoke for a role on `supervisor/ready` (not taken).
    #[serde(rename = "ready word")]
    ReadyWord,
}

impl Seen {
    /// Its word in `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            Seen::Sample => "sample",
            Seen::Publisher => "publisher",
            Seen::ReadyWord => "ready word",
        }
    }
}

/// A role process that ended other than cleanly, and what the supervisor did about it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessEnded {
    /// Which.
    pub process: Process,
    /// "killed by signal 9", "exit status 1".
    pub how: String,
    /// The first tick it had not completed.
    pub tick: u64,
    /// From the injected kill or crash to the supervisor reaping the process, ms.
    pub detection_latency_ms: Option<f64>,
    /// iceoryx2 nodes of dead processes removed then.
    pub dead_nodes_cleaned: usize,
    /// "restarted; resumes at tick N" or "stop the run".
    pub reaction: String,
    /// Restarts of this process within the window, this one included.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub restart: Option<usize>,
}

impl Summary {
    /// The summary of a finished run of `ticks` rows, with the figures gathered while it ran.
    pub fn new(
        scenario: &Scenario,
        name: &str,
        driver: Driver,
        ticks: u64,
        outcome: &Outcome,
        metrics: RunMetrics,
    ) -> Self {
        let period_s = scenario.run.period_s();
        let faults = scenario
            .faults
            .iter()
            .map(|f| {
                let (start, end) = f.tick_window(period_s);
                FaultEntry::Scenario(ScenarioFault {
                    fault: f.clone(),
                    start_tick: start,
                    end_tick: (end != u64::MAX).then_some(end),
                })
            })
            .collect();
        Summary {
            scenario: Some(name.to_string()),
            driver,
            ticks,
            outcome: outcome.kind(),
            reason: outcome.reason(),
            metrics,
            channels: BTreeMap::new(),
            processes: Processes::default(),
            faults,
            run: None,
            site: None,
            link: None,
        }
    }

    /// Reads `dir/summary.json`.
    pub fn read(dir: &Path) -> Result<Summary> {
        let path = dir.join("summary.json");
        let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
        serde_json::from_slice(&bytes).with_context(|| format!("reading {}", path.display()))
    }

    /// The run id (a run through processes whose id is known).
    pub fn run_id(&self) -> Option<&str> {
        self.run.as_ref()?.run_id.as_deref()
    }

    /// The comparison with the reference (a run through processes that ended).
    pub fn reference(&self) -> Option<&Reference> {
        self.run.as_ref()?.reference.as_ref()
    }

    /// What was injected, in order.
    pub fn injected(&self) -> impl Iterator<Item = &Injected> {
        self.faults.iter().filter_map(|f| match f {
            FaultEntry::Injected(i) => Some(i),
            _ => None,
        })
    }

    /// What was detected, in order.
    pub fn detected(&self) -> impl Iterator<Item = &Detected> {
        self.faults.iter().filter_map(|f| match f {
            FaultEntry::Detected(d) => Some(d),
            _ => None,
        })
    }
}

/// The JSON of `summary.json`, on one line.
impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = serde_json::to_string(self).map_err(|_| fmt::Error)?;
        f.write_str(&text)
    }
}

/// `runs/<UTC timestamp>-<name>` under the current directory.
pub fn default_run_dir(name: &str) -> PathBuf {
    PathBuf::from("runs").join(format!("{}-{name}", utc_stamp(SystemTime::now())))
}

/// `YYYYMMDDTHHMMSSZ`, in UTC.
fn utc_stamp(now: SystemTime) -> String {
    // Only a clock outside the years -9999..=9999 fails to convert.
    let now = jiff::Timestamp::try_from(now).unwrap_or(jiff::Timestamp::UNIX_EPOCH);
    now.strftime("%Y%m%dT%H%M%SZ").to_string()
}

/// Creates the run folder and writes the resolved scenario into it.
pub fn create_run_dir(dir: &Path, scenario: &Scenario) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    write_file(&dir.join("scenario.toml"), scenario.to_toml().as_bytes())
}

/// `trace.csv`, written a row at a time.
pub struct TraceFile {
    path: PathBuf,
    writer: trace::TraceWriter<File>,
}

impl TraceFile {
    /// Creates `dir/trace.csv` with `shape`'s columns and writes its header.
    pub fn create(dir: &Path, shape: trace::TraceShape) -> Result<Self> {
        let path = dir.join("trace.csv");
        let file = File::create(&path).with_context(|| format!("creating {}", path.display()))?;
        let writer = trace::TraceWriter::with_shape(file, shape)
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(TraceFile { path, writer })
    }

    /// Writes the next row.
    pub fn write(&mut self, row: &TraceRow) -> Result<()> {
        self.writer
            .write(row)
            .with_context(|| format!("writing {}", self.path.display()))
    }

    /// Hands everything written to the file.
    pub fn flush(&mut self) -> Result<()> {
        self.writer
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))
    }

    /// Flushes and closes the file.
    pub fn finish(mut self) -> Result<()> {
        self.flush()
    }
}

/// Writes `summary.json`.
pub fn write_summary(dir: &Path, summary: &Summary) -> Result<()> {
    let text = serde_json::to_string_pretty(summary)?;
    write_file(&dir.join("summary.json"), text.as_bytes())
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, UNIX_EPOCH};

    use crate::metrics::delay::PerRobot;

    fn percentiles(base: u64) -> Percentiles {
        Percentiles {
            count: 1000 + base,
            p50_ns: base,
            p90_ns: 2 * base,
            p99_ns: 3 * base,
            p999_ns: 4 * base,
            max_ns: 5 * base,
        }
    }

    fn role(base: u64, scheduled: Option<Scheduled>) -> RoleFigures {
        RoleFigures {
            cpu_s: Some(0.25 + base as f64 / 7.0),
            max_rss_kib: Some(4000 + base),
            exit: Some("exit status 0".into()),
            deadline_misses: base,
            late_inputs: base / 2,
            wake_late: percentiles(base),
            compute: percentiles(base + 1),
            tick: percentiles(base + 2),
            scheduled,
        }
    }

    /// The summary of one site of a run through processes with a fault of each kind in its log,
    /// every figure filled in, as the supervisor writes it.
    fn site_run() -> Summary {
        let scenario = Scenario::parse(
            "[[fault]]\nkind = \"kill\"\nprocess = \"slave\"\nat_s = 0.5\n\
             [[fault]]\nkind = \"delay\"\nchannel = \"master/to-slave\"\nticks = 5\n\
             duration_s = 0.25\n",
            "t.toml",
            Path::new("."),
            &[],
        )
        .unwrap();
        let metrics = RunMetrics {
            tracking: crate::metrics::Metrics {
                position_error_rms: vec![1.8734047210403289e-16, 0.1].try_into().unwrap(),
                f_h_rms: vec![59.04639376232293, 1.0 / 3.0].try_into().unwrap(),
                ..Default::default()
            },
            delay: crate::metrics::DelayMetrics {
                position_delay_ticks: 5,
                min_observed_energy: Some(-1e-12),
                dissipated_energy: Some(0.7),
                drift_at_end: Some(PerRobot {
                    master: 1e-3,
                    slave: -2e-3,
                }),
                ..Default::default()
            },
            estimate: None,
        };
        let outcome = Outcome::Failed {
            reason: "slave: killed by signal 9".into(),
        };
        let mut s = Summary::new(
            &scenario,
            "paper-fig4",
            Driver::Run,
            1234,
            &outcome,
            metrics,
        );
        for (i, c) in Channel::ALL.into_iter().enumerate() {
            let n = i as u64;
            let figures = ChannelFigures {
                latency: percentiles(100 + n),
                received: Some(1234 - n),
                lost: Some(n),
                late: Some(n * 2),
                rejected: Some(n % 2),
                foreign: Some(0),
            };
            s.channels.insert(c, figures);
        }
        let fifo = Scheduled {
            sched: "fifo:10".into(),
            sched_reason: None,
            memory_locked: true,
        };
        let refused = Scheduled {
            sched: "other".into(),
            sched_reason: Some("EPERM: Operation not permitted".into()),
            memory_locked: false,
        };
        s.processes
            .roles
            .insert(ProcessName::Operator, role(1, Some(fifo.clone())));
        s.processes
            .roles
            .insert(ProcessName::Master, role(2, Some(refused)));
        // The other site's roles: no child here.
        let mut remote = role(3, None);
        (remote.cpu_s, remote.max_rss_kib, remote.exit) = (None, None, None);
        s.processes.roles.insert(ProcessName::Slave, remote.clone());
        s.processes.roles.insert(ProcessName::Environment, remote);
        s.processes
            .roles
            .insert(ProcessName::Link, role(4, Some(fifo.clone())));
        s.processes.supervisor = Some(Usage {
            cpu_s: 1.5,
            max_rss_kib: 9000,
            scheduled: Some(fifo),
        });
        s.faults.extend([
            FaultEntry::Injected(Injected {
                kind: InjectedKind::Stop,
                process: Process::Operator,
                tick: Some(500),
                recorded_tick: 499,
            }),
            FaultEntry::Injected(Injected {
                kind: InjectedKind::Continue,
                process: Process::Operator,
                tick: None,
                recorded_tick: 700,
            }),
            FaultEntry::Detected(Detected::ProcessEnded(ProcessEnded {
                process: Process::Slave,
                how: "killed by signal 9".into(),
                tick: 500,
                detection_latency_ms: Some(1.25),
                dead_nodes_cleaned: 1,
                reaction: "restarted; resumes at tick 612".into(),
                restart: Some(1),
            })),
            FaultEntry::Detected(Detected::ProcessEnded(ProcessEnded {
                process: Process::Slave,
                how: "exit status 1".into(),
                tick: 900,
                detection_latency_ms: None,
                dead_nodes_cleaned: 0,
                reaction: "stop the run".into(),
                restart: None,
            })),
            FaultEntry::Detected(Detected::Silent {
                process: Process::Master,
                tick: 510,
                silent_ms: 20,
            }),
            FaultEntry::Detected(Detected::HeardAgain {
                process: Process::Master,
                tick: None,
            }),
            FaultEntry::Detected(Detected::RowsGivenUp { ticks: 3 }),
            FaultEntry::Detected(Detected::FirstSafe {
                process: Process::Master,
                tick: 530,
            }),
            FaultEntry::Detected(Detected::Intrusion(Intrusion {
                channel: teleop_scenario::topology::READY.into(),
                tick: 12,
                pid: 4242,
                publisher: format!("{:032x}", 0xabcdu128),
                seen: Seen::ReadyWord,
            })),
        ]);
        s.run = Some(RunFacts {
            run_id: Some("0123456789abcdef".into()),
            mode: Mode::Realtime,
            reference: Some(Reference {
                equal: false,
                compared_ticks: 1234,
                reference_outcome: OutcomeKind::Completed,
                late_inputs: 17,
            }),
            elapsed_s: Some(1.2345678901234567),
            ticks_per_s: Some(1000.0),
        });
        s.site = Some(Site::Slave);
        s.link = Some(LinkFigures {
            offset_us: -0.1,
            offset_uncertainty_us: 12.5,
            round_trip_p50_us: 80.0,
            round_trip_p99_us: 160.0,
            pings: 10,
            sent: 4000,
            received: 3999,
            lost: 1,
            reordered: 0,
            rejected: 0,
            dropped_local: 2,
            hop: percentiles(40),
        });
        assert_eq!(s.faults.len(), 2 + 9, "the scenario's two, then the log");
        s
    }

    /// `summary.json` as `write_summary` writes it: read back, it is the summary it was written
    /// from, and written again the same JSON, value for value and byte for byte.
    fn assert_round_trips(summary: &Summary, name: &str) {
        let dir =
            std::env::temp_dir().join(format!("teleop-summary-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        write_summary(&dir, summary).unwrap();
        let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
        let read = Summary::read(&dir).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(&read, summary, "{name}");
        let value: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(serde_json::to_value(&read).unwrap(), value, "{name}");
        assert_eq!(serde_json::to_string_pretty(&read).unwrap(), text, "{name}");
    }

    #[test]
    fn a_summary_reads_back_as_it_was_written() {
        let run = site_run();
        assert_round_trips(&run, "site");
        // `teleop run`: no site, no link, nothing scheduled, the faults the scenario's only.
        let mut plain = run.clone();
        (plain.site, plain.link) = (None, None);
        plain.processes.roles.remove(&ProcessName::Link);
        plain.processes.supervisor = None;
        for figures in plain.processes.roles.values_mut() {
            figures.scheduled = None;
        }
        plain.faults.retain(FaultEntry::is_scenario);
        plain.outcome = OutcomeKind::Completed;
        plain.reason = None;
        assert_round_trips(&plain, "run");
        // `teleop sim`: none of what only processes have.
        let mut sim = plain.clone();
        sim.driver = Driver::Sim;
        sim.channels.clear();
        sim.processes = Processes::default();
        sim.run = None;
        assert_round_trips(&sim, "sim");
        // A cut run, recovered: null wherever the files do not hold the figure.
        let mut cut = run;
        (cut.site, cut.link, cut.scenario) = (None, None, None);
        cut.processes = Processes::default();
        cut.outcome = OutcomeKind::Interrupted;
        cut.metrics.delay.min_observed_energy = None;
        cut.metrics.delay.dissipated_energy = None;
        cut.metrics.delay.drift_at_end = None;
        for figures in cut.channels.values_mut() {
            (figures.received, figures.lost, figures.late) = (None, None, None);
            (figures.rejected, figures.foreign) = (None, None);
        }
        cut.run = Some(RunFacts {
            run_id: None,
            mode: Mode::Lockstep,
            reference: None,
            elapsed_s: None,
            ticks_per_s: None,
        });
        assert_round_trips(&cut, "recovered");
        let value = serde_json::to_value(&cut).unwrap();
        for key in [
            "scenario",
            "run_id",
            "reference",
            "elapsed_s",
            "ticks_per_s",
        ] {
            assert!(value[key].is_null(), "{key}: {value}");
        }
        let channel = Channel::MasterToSlave.name();
        assert!(value["channels"][channel]["received"].is_null());
        assert!(value["metrics"]["drift_at_end"].is_null());
    }

    #[test]
    fn the_keys_keep_their_names_and_order() {
        let value = serde_json::to_value(site_run()).unwrap();
        let keys = |v: &serde_json::Value| -> Vec<String> {
            v.as_object().unwrap().keys().cloned().collect()
        };
        // serde_json's map is sorted without `preserve_order`: the text's order is checked
        // through the text.
        let text = serde_json::to_string(&site_run()).unwrap();
        let at = |key: &str| text.find(&format!("\"{key}\":")).unwrap();
        let channels: Vec<usize> = [
            Channel::EnvironmentForce,
            Channel::MasterHandle,
            Channel::SlaveTool,
        ]
        .map(|c| at(c.name()))
        .to_vec();
        assert!(channels.is_sorted(), "channels by name");
        let processes: Vec<usize> = ["environment", "link", "master", "operator", "slave"]
            .map(|p| text.find(&format!("\"{p}\":{{\"cpu_s\"")).unwrap())
            .to_vec();
        assert!(processes.is_sorted(), "processes by name");
        assert_eq!(
            keys(&value["processes"]),
            [
                "environment",
                "link",
                "master",
                "operator",
                "slave",
                "supervisor"
            ]
        );
        assert_eq!(value["outcome"], "failed");
        assert_eq!(value["driver"], "run");
        assert_eq!(value["site"], "slave");
        assert_eq!(value["mode"], "realtime");
        assert_eq!(value["reference"]["reference_outcome"], "completed");
        assert_eq!(
            value["processes"]["master"]["sched_reason"],
            "EPERM: Operation not permitted"
        );
        assert!(value["processes"]["slave"].get("sched").is_none());
        let seen: Vec<&serde_json::Value> = value["faults"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| &f["seen"])
            .filter(|s| !s.is_null())
            .collect();
        assert_eq!(seen, ["ready word"]);
    }

    #[test]
    fn utc_stamp_matches_known_dates() {
        assert_eq!(utc_stamp(UNIX_EPOCH), "19700101T000000Z");
        let t = UNIX_EPOCH + Duration::from_secs(1_796_900_000); // 2026-12-10T10:53:20Z
        assert_eq!(utc_stamp(t), "20261210T105320Z");
        let leap = UNIX_EPOCH + Duration::from_secs(951_782_400); // 2000-02-29
        assert_eq!(utc_stamp(leap), "20000229T000000Z");
    }
}
