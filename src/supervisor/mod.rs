//! The supervisor of `teleop run`: creates the run's services, starts the four role processes,
//! hands out the start time, records every channel while the run goes, and stops everything
//! cleanly at the end, on a safe stop, on a failed child or on Ctrl-C.
//!
//! It talks to the roles only through channels and process control. What it decides is in
//! `decide` (pure); `watch` carries it out.

mod decide;
pub mod latency;
mod launch;
mod reaper;
mod recorder;
mod watch;

use std::path::Path;
use std::time::Duration;

use anyhow::{Context, Result};
use teleop_scenario::topology::{READY, RECORDED, START};
use teleop_scenario::{Channel, Mode, Process, Scenario};
use teleop_transport::clock::monotonic_ns;
use teleop_transport::payload::{ReadySample, RecordedSample, StartSample};
use teleop_transport::service::{ChannelService, Service, Session, remove_run_files};
use teleop_transport::shutdown;

use crate::record::{
    self, ChannelFigures, Detected, FaultEntry, Reference, RoleFigures, RunFacts, Summary, Usage,
};
use crate::sim::Outcome;
use crate::thinned::ThinnedRows;
use latency::Percentiles;
use launch::{RoleProcess, spawn, stop_all};
use recorder::Recorder;

/// What a finished run hands back to the command line.
pub struct RunResult {
    /// The rows the figures are drawn from (every row of a short run).
    pub figure_rows: ThinnedRows,
    /// How it ended.
    pub outcome: Outcome,
    /// What was written to `summary.json`.
    pub summary: Summary,
    /// Per channel percentiles, for the terminal table.
    pub channels: Vec<(&'static str, Percentiles)>,
}

/// How `teleop run` runs, beyond the scenario.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Show a progress bar.
    pub progress: bool,
    /// Pin the four roles to this CPU. On the 2-vCPU machines measured here a hand-off between
    /// processes on one CPU costs far less than waking an idle one (see the README).
    pub role_cpu: Option<usize>,
}

/// The services of a run, created by the supervisor (with the settings every opener repeats)
/// and kept alive by it for the whole run: one per channel of the topology, and the control
/// services of the start.
#[allow(dead_code)] // held (the channels also looked at): dropping them would remove the services
struct Services {
    channels: Vec<ChannelService>,
    start: Service<StartSample>,
    ready: Service<ReadySample>,
    recorded: Service<RecordedSample>,
}

impl Services {
    fn create(session: &Session) -> Result<Self> {
        Ok(Services {
            channels: Channel::ALL
                .into_iter()
                .map(|c| session.create_channel(c))
                .collect::<Result<_, _>>()?,
            start: session.create(START)?,
            ready: session.create(READY)?,
            recorded: session.create(RECORDED)?,
        })
    }
}

/// A fresh run id: no two runs on this machine share one.
fn new_run_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(monotonic_ns());
    h.write_u32(std::process::id());
    h.finish()
}

/// Runs `scenario` on four processes, recording into `dir` (which holds `scenario.toml`).
pub fn run(scenario: &Scenario, name: &str, dir: &Path, options: &RunOptions) -> Result<RunResult> {
    shutdown::install();
    // What earlier runs left when their supervisor was killed (no node of theirs alive): their
    // folders get the summary they never wrote, their iceoryx2 files go.
    crate::interrupted::recover_stale_runs();
    let run_id = new_run_id();
    let result = supervise(scenario, name, dir, options, run_id);
    // Whatever happened, the run's iceoryx2 files go (every child has been reaped by now).
    remove_run_files(run_id);
    result
}

fn supervise(
    scenario: &Scenario,
    name: &str,
    dir: &Path,
    options: &RunOptions,
    run_id: u64,
) -> Result<RunResult> {
    let session = Session::new(run_id, "supervisor")?;
    // Where a later run finds this run's folder if this supervisor is killed.
    crate::interrupted::register(run_id, dir)?;
    let services = Services::create(&session)?;
    let mut recorder = Recorder::new(&session, scenario, dir)?;
    let mut control = watch::Control {
        start: services.start.publisher()?,
        // Its listener is the supervisor inbox's: ready words and the reaper wake the watch.
        ready: services.ready.subscriber(16)?,
        recorded: services.recorded.publisher()?,
        pins: Default::default(),
    };
    let scenario_path = dir.join("scenario.toml");
    let mut children = Vec::new();
    for process in Process::ALL {
        match spawn(process, run_id, &scenario_path, options.role_cpu, &[]) {
            Ok(child) => children.push(child),
            Err(e) => {
                stop_all(&mut children, Duration::from_secs(2));
                return Err(e);
            }
        }
    }
    // Dropped after `stop_all`, once every child is reaped.
    let _reaper = match reaper::start(run_id) {
        Ok(r) => r,
        Err(e) => {
            stop_all(&mut children, Duration::from_secs(2));
            return Err(e);
        }
    };
    let respawn = watch::Respawn {
        run_id,
        scenario: scenario_path.clone(),
        cpu: options.role_cpu,
    };
    let watched = watch::watch(
        scenario,
        &session,
        &mut recorder,
        &mut children,
        &respawn,
        &mut control,
        &services.channels,
        options.progress,
    );
    let ended = monotonic_ns();
    stop_all(&mut children, Duration::from_secs(2));
    let watched = watched?;
    let elapsed_s = watched
        .t0_ns
        .map_or(0.0, |t0| ended.saturating_sub(t0) as f64 / 1e9);
    recorder.drain()?;
    recorder.flush()?;
    // The final drain may complete the row of a safe stop the watch did not see.
    let outcome = match (watched.outcome, recorder.safe_stop) {
        (Outcome::Completed, Some(s)) | (Outcome::Interrupted { .. }, Some(s)) => {
            Outcome::SafeStop {
                tick: s.tick,
                robot: s.robot,
                trip: s.trip,
            }
        }
        (o, _) => o,
    };
    recorder
        .latency
        .close_interval(recorder.latency.elapsed())?;
    let reference = reference(&mut recorder);
    let mut summary = summarise(scenario, name, &outcome, &recorder, &children);
    summary.faults.extend(watched.log);
    if recorder.overrun > 0 {
        let given_up = Detected::RowsGivenUp {
            ticks: recorder.overrun,
        };
        summary.faults.push(FaultEntry::Detected(given_up));
    }
    // From tick 0's start to the last row recorded: the run's own pace.
    let rate = recorder.rows_written() as f64 / elapsed_s.max(1e-9);
    summary.run = Some(RunFacts {
        run_id: format!("{run_id:016x}"),
        mode: match scenario.run.mode {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        },
        reference,
        elapsed_s,
        ticks_per_s: rate.round(),
    });
    let channels = Channel::ALL
        .iter()
        .enumerate()
        .map(|(i, c)| (c.name(), Percentiles::of(&recorder.latency.total(i))))
        .collect();
    record::write_summary(dir, &summary)?;
    latency_plot(dir, &recorder)?;
    Ok(RunResult {
        figure_rows: recorder.figure_rows,
        outcome,
        summary,
        channels,
    })
}

fn summarise(
    scenario: &Scenario,
    name: &str,
    outcome: &Outcome,
    recorder: &Recorder,
    children: &[RoleProcess],
) -> Summary {
    let metrics = recorder.metrics.finish();
    let ticks = recorder.rows_written();
    let mut summary = Summary::new(scenario, name, "run", ticks, outcome, metrics);
    for (i, channel) in Channel::ALL.iter().enumerate() {
        let figures = ChannelFigures {
            latency: Percentiles::of(&recorder.latency.total(i)),
            received: recorder.counts[i].received,
            lost: recorder.counts[i].lost,
            late: recorder.late[i],
            rejected: recorder.rejected[i],
            foreign: recorder.foreign_samples()[i].0,
        };
        summary.channels.insert(channel.name(), figures);
    }
    for (i, process) in Process::ALL.iter().enumerate() {
        let f = &recorder.processes[i];
        let child = children.iter().find(|c| c.process == *process);
        let end = child.and_then(|c| c.exit);
        let figures = RoleFigures {
            cpu_s: end.map(|e| e.cpu_s),
            max_rss_kib: child.and_then(|c| c.peak_rss_kib),
            exit: end.map(|e| e.describe()),
            deadline_misses: f.deadline_misses,
            late_inputs: f.late_inputs,
            wake_late: Percentiles::of(&f.wake_late),
            compute: Percentiles::of(&f.compute),
            tick: Percentiles::of(&f.tick),
        };
        summary.processes.roles.insert(process.name(), figures);
    }
    summary.processes.supervisor = Some(self_usage());
    summary
}

/// The run's rows against the in-process reference's first as many, compared as they came.
fn reference(recorder: &mut Recorder) -> Reference {
    Reference {
        equal: recorder.equal,
        compared_ticks: recorder.rows_written() as usize,
        reference_outcome: recorder.reference_outcome().word(),
        late_inputs: recorder.processes.iter().map(|p| p.late_inputs).sum(),
    }
}

fn self_usage() -> Usage {
    let (cpu_s, max_rss_kib) = teleop_transport::sys::self_usage();
    Usage { cpu_s, max_rss_kib }
}

fn latency_plot(dir: &Path, recorder: &Recorder) -> Result<()> {
    let series: Vec<crate::plots::Series> = Channel::ALL
        .iter()
        .enumerate()
        .map(|(i, c)| crate::plots::Series {
            label: c.name().to_string(),
            points: latency::percentile_curve(&recorder.latency.total(i)),
        })
        .filter(|s| !s.points.is_empty())
        .collect();
    if series.is_empty() {
        return Ok(());
    }
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("creating {}", plots.display()))?;
    // Log on both axes: the median and the millisecond tail on one picture.
    crate::plots::chart_png_scaled(
        &plots.join("latency.png"),
        "percentile (x = 1/(1-q): 10 = p90, 100 = p99, 1000 = p99.9)",
        &[("Channel latency at the subscriber", "latency (µs)", series)],
        true,
        true,
    )
}
