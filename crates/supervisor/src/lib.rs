//! The supervisor of `teleop run`: creates the run's services, starts the four role processes,
//! hands out the start time, records every channel while the run goes, and stops everything
//! cleanly at the end, on a safe stop, on a failed child or on Ctrl-C.
//!
//! It talks to the roles only through channels and process control. What it decides is in
//! `decide` (pure); `watch` carries it out.

mod cleaner;
mod decide;
mod driver;
mod launch;
mod realtime;
mod reaper;
mod recorder;
mod status;
mod watch;

use std::path::Path;
use std::time::Duration;

use anyhow::Result;
use teleop_scenario::topology::{
    LINK_FIGURES, LINK_HOPS, READY, RECORDED, SITE_READY, START, STATUS,
};
use teleop_scenario::{Channel, Process, Scenario};
use teleop_transport::clock::monotonic_ns;
use teleop_transport::payload::{
    HopSample, LinkSample, PublisherId, READY_LINK, ReadySample, RecordedSample, StartSample,
    StatusSample,
};
use teleop_transport::service::{ChannelService, Service, Session, remove_run_files};
use teleop_transport::shutdown;
use tracing::info;

use launch::{Placement, RoleProcess, spawn, stop_all};
use recorder::Recorder;
use teleop_record::latency::{self, Percentiles};
use teleop_record::outcome::Outcome;
use teleop_record::summary::{
    self, ChannelFigures, Detected, Driver, FaultEntry, ProcessName, Reference, RoleFigures,
    RunFacts, Site, Summary, Usage,
};
use teleop_record::thinned::ThinnedRows;
use teleop_rundir::mcap_file::{Clock, McapFile};
use teleop_rundir::run_info;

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
    /// Per channel latency against the percentile (`latency::percentile_curve`), for the figure.
    pub latency_curves: Vec<(String, Vec<(f64, f64)>)>,
}

/// How `teleop run` runs, beyond the scenario.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Show a progress bar.
    pub progress: bool,
    /// Pin the four roles to this CPU. On the 2-vCPU machines measured here a hand-off between
    /// processes on one CPU costs far less than waking an idle one (docs/benchmarks.md, "Why the roles share CPU 0").
    pub role_cpu: Option<usize>,
    /// One site of a run on two (`teleop site`): only its two roles run here, and a link.
    pub site: Option<SiteRun>,
    /// `--rt PRIO`: SCHED_FIFO at PRIO for the roles (and a site's link), one below for the
    /// supervisor, every process's memory locked.
    pub rt: Option<i32>,
    /// Write run.mcap (`--no-mcap` turns it off).
    pub mcap: bool,
    /// The log filter of the processes it starts (their `RUST_LOG`): this process's, so that
    /// `-v` reaches the roles and the link too. `None`: they inherit the environment.
    pub log_filter: Option<String>,
}

/// What a site's supervisor does differently (`teleop site`, docs/sites.md).
#[derive(Debug, Clone)]
pub struct SiteRun {
    /// `master` or `slave`.
    pub name: Site,
    /// The roles that run here.
    pub local: [Process; 2],
    /// The roles of the other site, which the link speaks for.
    pub remote: [Process; 2],
    /// The `teleop link` arguments.
    pub link_args: Vec<String>,
    /// How long the link may take to find its peer, s.
    pub wait_s: f64,
    /// Whether tick 0's time comes from the other site (the slave site's).
    pub given_t0: bool,
}

/// Tick 0 of a run on two sites is this far ahead of the last ready word: the other site's roles
/// start after the handshake too, and must be asleep before it.
const SITE_START_LEAD_NS: u64 = 1_000_000_000;

/// A site's link could not join its peer: the documented exit code and the reason.
#[derive(Debug)]
pub struct SiteRefused {
    /// 2: the peer runs another scenario or build; 1: no peer, or the link failed.
    pub code: u8,
    /// One line.
    pub reason: String,
}

impl std::fmt::Display for SiteRefused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.reason)
    }
}

impl std::error::Error for SiteRefused {}

/// The services of a run, created by the supervisor (with the settings every opener repeats)
/// and kept alive by it for the whole run: one per channel of the topology, and the control
/// services of the start.
#[allow(dead_code)] // held (the channels also looked at): dropping them would remove the services
struct Services {
    channels: Vec<ChannelService>,
    start: Service<StartSample>,
    ready: Service<ReadySample>,
    recorded: Service<RecordedSample>,
    link: Service<LinkSample>,
    hops: Service<HopSample>,
    site_ready: Service<ReadySample>,
    status: Service<StatusSample>,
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
            link: session.create(LINK_FIGURES)?,
            hops: session.create(LINK_HOPS)?,
            site_ready: session.create(SITE_READY)?,
            status: session.create(STATUS)?,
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
    teleop_rundir::recover::recover_stale_runs();
    let run_id = new_run_id();
    let result = supervise(scenario, name, dir, options, run_id);
    // Whatever happened, the run's iceoryx2 files go (every child has been reaped by now).
    remove_run_files(run_id);
    let state = result
        .as_ref()
        .map_or("failed", |r| r.summary.outcome.name());
    run_info::conclude(dir, state)?;
    result
}

fn supervise(
    scenario: &Scenario,
    name: &str,
    dir: &Path,
    options: &RunOptions,
    run_id: u64,
) -> Result<RunResult> {
    info!(
        run_id = format!("{run_id:016x}"),
        dir = %dir.display(),
        site = options.site.as_ref().map(|s| s.name.name()),
        "supervising"
    );
    let session = Session::new(run_id, "supervisor")?;
    // Where a later run finds this run's folder if this supervisor is killed.
    teleop_rundir::recover::register(run_id, dir)?;
    let services = Services::create(&session)?;
    run_info::announce(dir, scenario, run_id)?;
    let mut recorder = Recorder::new(&session, scenario, dir, options.site.is_some())?;
    if options.mcap {
        let driver = options
            .site
            .as_ref()
            .map_or("run".into(), |s| format!("site {}", s.name.name()));
        let file = McapFile::create(dir, scenario, &driver, Clock::Monotonic)?;
        recorder.write_mcap(file);
    }
    let mut control = watch::Control {
        start: services.start.publisher()?,
        // Its listener is the supervisor inbox's: ready words and the reaper wake the watch.
        ready: services.ready.subscriber(16)?,
        recorded: services.recorded.publisher()?,
        pins: Default::default(),
        early: Vec::new(),
        link: match options.site {
            Some(_) => Some(services.link.subscriber(8)?),
            None => None,
        },
        site_ready: match options.site {
            Some(_) => Some(services.site_ready.publisher()?),
            None => None,
        },
        status: status::Status::new(&services.status, scenario, name, monotonic_ns())?,
    };
    let scenario_path = dir.join("scenario.toml");
    let placement = Placement {
        cpu: options.role_cpu,
        rt: options.rt,
        log_filter: options.log_filter.clone(),
    };
    if options.site.is_some()
        && Process::DRIVERS
            .iter()
            .any(|d| d.driven().and_then(|r| scenario.driver_of(r)).is_some())
    {
        anyhow::bail!(
            "an external plant on two sites is not supported yet: run its site with the built-in \
             plant, or the whole run on one host (docs/drivers.md)"
        );
    }
    // The drivers first: a robot's arm must be there before its robot starts.
    let mut children = driver::start_drivers(
        scenario,
        run_id,
        &scenario_path,
        &placement,
        &mut control,
        &mut recorder,
    )?;
    let local = match &options.site {
        Some(site) => {
            // The link first: nothing else starts until the peer has answered with the same
            // scenario.
            let link = launch::spawn_link(&site.link_args, site.remote, run_id, &placement)?;
            children.push(link);
            if let Err(e) = meet_the_peer(site, &mut children[0], &mut control) {
                stop_all(&mut children, Duration::from_secs(2));
                return Err(e);
            }
            info!("the link met its peer: starting this site's roles");
            site.local.to_vec()
        }
        None => Process::ALL.to_vec(),
    };
    for process in local {
        match spawn(process, run_id, &scenario_path, &placement, &[]) {
            Ok(child) => children.push(child),
            Err(e) => {
                stop_all(&mut children, Duration::from_secs(2));
                return Err(e);
            }
        }
    }
    // Before the supervisor takes SCHED_FIFO: a removal of dead nodes (tens of ms) must never
    // hold up the watch loop, which it could at the same FIFO priority on the same CPU.
    let mut cleaner = match cleaner::start(run_id) {
        Ok(c) => c,
        Err(e) => {
            stop_all(&mut children, Duration::from_secs(2));
            return Err(e);
        }
    };
    // Before the reaper starts, so that its thread inherits the policy.
    let own = realtime::supervisor(options.rt);
    realtime::say_if_refused(options.rt, &own, &children);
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
        placement,
        link: options
            .site
            .as_ref()
            .map(|s| (s.link_args.clone(), s.remote)),
    };
    let watched = watch::watch(
        scenario,
        rules_of(scenario, options.site.as_ref()),
        &session,
        &mut cleaner,
        &mut recorder,
        &mut children,
        &respawn,
        &mut control,
        &services.channels,
        options.progress,
    );
    let ended = monotonic_ns();
    stop_all(&mut children, Duration::from_secs(2));
    let mut watched = watched?;
    // The link's last word, sent as it stopped.
    if let Some(link) = &mut control.link {
        while let Ok(Some((figures, _))) = link.try_receive() {
            watched.link = Some(figures);
        }
    }
    let elapsed_s = watched
        .t0_ns
        .map_or(0.0, |t0| ended.saturating_sub(t0) as f64 / 1e9);
    recorder.drain()?;
    if options.site.is_some() && watched.outcome == Outcome::Completed {
        recorder.give_up_the_rest();
    }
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
    recorder.close_interval(recorder.latency.elapsed())?;
    recorder.finish_mcap()?;
    let reference = reference(&mut recorder);
    let mut summary = summarise(scenario, name, &outcome, &recorder, &children, &own);
    summary.faults.extend(watched.log);
    if let Some(site) = &options.site {
        summary.site = Some(site.name);
        let mut link = link_figures(&watched.link.unwrap_or_default());
        // The hop of the direction this site receives: the other site's robot's channel.
        let received = Channel::ALL
            .into_iter()
            .filter(|c| site.remote.contains(&c.spec().producer))
            .find_map(recorder::hop_tag)
            .expect("the other site runs a robot");
        link.hop = Percentiles::of(&recorder.latency.total(received));
        summary.link = Some(link);
    }
    if recorder.overrun > 0 {
        let given_up = Detected::RowsGivenUp {
            ticks: recorder.overrun,
        };
        summary.faults.push(FaultEntry::Detected(given_up));
    }
    // From tick 0's start to the last row recorded: the run's own pace.
    let rate = recorder.rows_written() as f64 / elapsed_s.max(1e-9);
    summary.run = Some(RunFacts {
        run_id: Some(format!("{run_id:016x}")),
        mode: scenario.run.mode,
        reference: Some(reference),
        elapsed_s: Some(elapsed_s),
        ticks_per_s: Some(rate.round()),
    });
    // Each channel's whole-run histogram, merged once for the table and the figure.
    let totals: Vec<_> = (0..Channel::ALL.len())
        .map(|i| recorder.latency.total(i))
        .collect();
    let channels = Channel::ALL
        .iter()
        .zip(&totals)
        .filter(|(c, _)| c.active_in(scenario))
        .map(|(c, h)| (c.name(), Percentiles::of(h)))
        .collect();
    summary::write_summary(dir, &summary)?;
    info!(
        ticks = summary.ticks,
        outcome = summary.outcome.name(),
        reason = summary.reason.as_deref(),
        rows_given_up = recorder.overrun,
        equal_to_the_reference = summary.reference().map(|r| r.equal),
        "run ended; summary written"
    );
    // Viewers learn the outcome here; the summary is on disk already.
    let reason = summary.reason.as_deref();
    control
        .status
        .publish_end(&recorder, &summary.faults, summary.outcome.name(), reason)?;
    let latency_curves = Channel::ALL
        .iter()
        .zip(&totals)
        .filter(|(c, _)| c.active_in(scenario))
        .map(|(c, h)| (c.name().to_string(), latency::percentile_curve(h)))
        .collect();
    Ok(RunResult {
        figure_rows: recorder.figure_rows,
        outcome,
        summary,
        channels,
        latency_curves,
    })
}

/// The rules of the run's state machine; a site's start later (the other site's roles must be
/// up too) or at the time the other site hands out, and it injects process faults into its own
/// roles only.
fn rules_of(scenario: &Scenario, site: Option<&SiteRun>) -> decide::Rules {
    let mut rules = decide::Rules::of(scenario);
    if let Some(site) = site {
        rules.start_lead_ns = SITE_START_LEAD_NS;
        rules.given_t0 = site.given_t0;
        rules.faults.retain(|f| site.local.contains(&f.process));
        rules.remote = site.remote.to_vec();
    }
    rules
}

/// Waits for the site's link to say the peer answered with the same scenario, keeping any other
/// word it reads for the watch; a link that ends first ends the run with its reason.
fn meet_the_peer(
    site: &SiteRun,
    link: &mut RoleProcess,
    control: &mut watch::Control,
) -> Result<()> {
    let pid = link.pid() as u32;
    // The link's own bound, and time to start it.
    let until = monotonic_ns() + ((site.wait_s + 10.0) * 1e9) as u64;
    loop {
        control.ready.wait_wakeup(Some(20_000_000));
        while let Some((word, _)) = control.ready.try_receive()? {
            let origin: PublisherId = control.ready.last_origin;
            if word.pid == pid && word.process == READY_LINK {
                return Ok(());
            }
            control.early.push((word, origin));
        }
        if link.poll() {
            let end = link.exit.expect("reaped");
            let (code, reason) = match end.code {
                Some(c) if c == i32::from(LINK_MISMATCH) => (
                    2,
                    "the other site runs another scenario or build (see the link's message above)"
                        .to_string(),
                ),
                Some(c) if c == i32::from(LINK_NO_PEER) => {
                    let tls = if site.link_args.iter().any(|a| a.starts_with("tls/")) {
                        "; over tls/, a peer that refuses this site's certificate (or whose own \
                         is not signed by our CA) looks the same: check both sites' --credentials"
                    } else {
                        ""
                    };
                    (
                        1,
                        format!("no peer answered within {} s (--wait-s){tls}", site.wait_s),
                    )
                }
                _ => (
                    1,
                    format!(
                        "the link process failed ({}): see its message above",
                        end.describe()
                    ),
                ),
            };
            return Err(SiteRefused { code, reason }.into());
        }
        if monotonic_ns() > until {
            return Err(SiteRefused {
                code: 1,
                reason: "the link process never said whether its peer answered".into(),
            }
            .into());
        }
        if shutdown::requested().is_some() {
            return Err(SiteRefused {
                code: 1,
                reason: "interrupted before the start".into(),
            }
            .into());
        }
    }
}

/// The link's exit code for a peer with another scenario or build (`net::link::EXIT_MISMATCH`).
pub const LINK_MISMATCH: u8 = 2;
/// The link's exit code for no peer within `--wait-s` (`net::link::EXIT_NO_PEER`).
pub const LINK_NO_PEER: u8 = 3;

fn link_figures(f: &LinkSample) -> summary::LinkFigures {
    let us = |ns: u64| ns as f64 / 1e3;
    summary::LinkFigures {
        offset_us: f.offset_ns as f64 / 1e3,
        offset_uncertainty_us: us(f.uncertainty_ns),
        round_trip_p50_us: us(f.round_trip_p50_ns),
        round_trip_p99_us: us(f.round_trip_p99_ns),
        pings: f.pings,
        sent: f.sent,
        received: f.received,
        lost: f.lost,
        reordered: f.reordered,
        rejected: f.rejected,
        dropped_local: f.dropped_local,
        hop: Percentiles::default(),
    }
}

fn summarise(
    scenario: &Scenario,
    name: &str,
    outcome: &Outcome,
    recorder: &Recorder,
    children: &[RoleProcess],
    own: &realtime::Own,
) -> Summary {
    let metrics = recorder.metrics.finish();
    let ticks = recorder.rows_written();
    let mut summary = Summary::new(scenario, name, Driver::Run, ticks, outcome, metrics);
    for (i, channel) in Channel::ALL.iter().enumerate() {
        if !channel.active_in(scenario) {
            continue;
        }
        let figures = ChannelFigures {
            latency: Percentiles::of(&recorder.latency.total(i)),
            received: Some(recorder.counts[i].received),
            lost: Some(recorder.counts[i].lost),
            late: Some(recorder.late[i]),
            rejected: Some(recorder.rejected[i]),
            foreign: Some(recorder.foreign_samples()[i].0),
        };
        summary.channels.insert(*channel, figures);
    }
    for (i, process) in Process::ALL.iter().enumerate() {
        let f = &recorder.processes[i];
        // The other site's roles have no child here (the link speaks for them).
        let child = children
            .iter()
            .find(|c| c.process == *process && !c.is_link());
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
            scheduled: child.map(realtime::of_child),
        };
        summary.processes.roles.insert((*process).into(), figures);
    }
    // A driver and a site's link: their process's figures; their ticks are not the run's.
    for other in children.iter().filter(|c| c.is_link() || c.is_driver()) {
        let (link, end) = (other, other.exit);
        let figures = RoleFigures {
            cpu_s: end.map(|e| e.cpu_s),
            max_rss_kib: link.peak_rss_kib,
            exit: end.map(|e| e.describe()),
            deadline_misses: 0,
            late_inputs: 0,
            wake_late: Percentiles::default(),
            compute: Percentiles::default(),
            tick: Percentiles::default(),
            scheduled: Some(realtime::of_child(link)),
        };
        let name = match other.is_link() {
            true => ProcessName::Link,
            false => other.process.into(),
        };
        summary.processes.roles.insert(name, figures);
    }
    summary.processes.supervisor = Some(Usage {
        scheduled: Some(own.scheduled()),
        ..self_usage()
    });
    summary
}

/// The run's rows against the in-process reference's first as many, compared as they came.
fn reference(recorder: &mut Recorder) -> Reference {
    Reference {
        equal: recorder.equal,
        compared_ticks: recorder.rows_written() as usize,
        reference_outcome: recorder.reference_outcome().kind(),
        late_inputs: recorder.processes.iter().map(|p| p.late_inputs).sum(),
    }
}

fn self_usage() -> Usage {
    let (cpu_s, max_rss_kib) = teleop_transport::sys::self_usage();
    Usage {
        cpu_s,
        max_rss_kib,
        scheduled: None,
    }
}
