//! `teleop bench`: what a hop costs here, for the runtime's iceoryx2 path and the alternatives,
//! measured side by side in one run.
//!
//! A pinger (this process) and a ponger (`teleop bench-peer`, or a thread for the in-process
//! transport) exchange messages stamped with CLOCK_MONOTONIC. The transports, payload sizes and
//! the machine's own floor (the wake-up lateness of a bare 1 kHz absolute-deadline loop) take
//! turns in short rounds, so that whatever else the machine does hits them all alike.
//!
//! `transport` holds the transports, `net` the zenoh ones (feature `net`), `peer` the ponger,
//! `report` the table, `summary.json`, the plots; this file plans and runs the rounds.

#[cfg(feature = "net")]
pub mod net;
pub mod payload;
pub mod peer;
pub mod report;
pub mod transport;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Result, bail};
use hdrhistogram::Histogram;
use indicatif::{ProgressBar, ProgressStyle};
use teleop_scenario::{PAPER_FIG4, Process, Scenario, ScenarioError};
use teleop_transport::clock::{monotonic_ns, sleep_until, tighten_timer_slack};
use teleop_transport::service::remove_run_files;
use teleop_transport::{shutdown, sys};

use payload::Size;
pub use peer::PeerArgs;
use peer::{PeerProcess, Ponger, PongerThread, SILENCE_NS};
use teleop_record::latency::IntervalLog;
use teleop_supervisor as supervisor;
use transport::{
    FLAG_LAST, FLAG_WARMUP, FdPairs, IoxSessions, Stamp, Transport, Which, iox_end, thread_pair,
};

/// `teleop bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// Measuring time per transport and payload, s (the run takes this times their number).
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// Ping rate, Hz, paced with absolute deadlines (clock_nanosleep TIMER_ABSTIME).
    #[arg(long, default_value_t = 1000.0, conflicts_with = "unpaced")]
    pub rate: f64,
    /// Ping back to back instead (every wait still blocks, or spins a bounded time).
    #[arg(long)]
    pub unpaced: bool,
    /// Message sizes: 120 (4ch, the real 4-channel sample), 1024, 4096, 16384, 65536, or 4k, 64k...
    #[arg(long, num_args = 1.., value_delimiter = ',', value_parser = Size::parse,
          default_values = ["4ch", "4k", "64k"])]
    pub payload: Vec<Size>,
    /// Transports (default: all but zenoh's): iceoryx2, iceoryx2-socket, iceoryx2-spin,
    /// iceoryx2-zc, udp, unix, pipe, threads; with `--features net` also zenoh-tcp, zenoh-udp
    /// (their runtime: one worker, unless `ZENOH_RUNTIME` says otherwise).
    #[arg(long, num_args = 1.., value_delimiter = ',', value_parser = Which::parse)]
    pub transport: Vec<Which>,
    /// Output folder; default `runs/<timestamp>-bench/`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Pin pinger and ponger to one CPU (`off`: let the scheduler place them).
    #[arg(long, default_value = "0")]
    pub pin: String,
    /// How long `iceoryx2-spin` polls before it blocks, µs.
    #[arg(long, default_value_t = 20)]
    pub spin_us: u64,
    /// Length of a round, ms: every transport and payload gets one round in turn.
    #[arg(long, default_value_t = 100)]
    pub round_ms: u64,
    /// Also run the four-process set (the paper scenario, realtime, --seconds long).
    #[arg(long)]
    pub pipeline: bool,
    /// Skip the plots.
    #[arg(long)]
    pub no_plots: bool,
}

/// How to pace pings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// At a fixed period, ns, from absolute deadlines.
    Period(u64),
    /// Back to back.
    Unpaced,
}

/// What `measure` runs.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Transports, in report order.
    pub transports: Vec<Which>,
    /// Payload sizes, smallest first.
    pub sizes: Vec<Size>,
    /// Measuring time per transport and payload, ns.
    pub per_cell_ns: u64,
    /// Round length, ns.
    pub round_ns: u64,
    /// Pacing.
    pub pace: Pace,
    /// Period of the floor loop, ns (the ping period, or 1 ms unpaced).
    pub floor_period_ns: u64,
    /// CPU of both sides, or none.
    pub cpu: Option<usize>,
    /// Spin budget of `iceoryx2-spin`, ns.
    pub spin_ns: u64,
    /// Show a progress bar.
    pub progress: bool,
}

impl Plan {
    /// Rounds every cell gets.
    pub fn passes(&self) -> u64 {
        self.per_cell_ns.div_ceil(self.round_ns).max(1)
    }

    /// Samples in one paced round of the given period.
    fn round_samples(&self, period_ns: u64) -> u64 {
        (self.round_ns / period_ns).max(1)
    }
}

/// One measured cell: a transport at a size, or (`which == None`) the floor.
pub struct Cell {
    /// The transport; `None`: the bare 1 kHz loop.
    pub which: Option<Which>,
    /// The size (the floor has none).
    pub size: Option<Size>,
    /// Recorded pings sent (warm-ups not counted); the floor: deadlines.
    pub sent: u64,
    /// Recorded pings the ponger reports it answered.
    pub answered: u64,
    /// Pongs whose four stamps were not in order (ping sent, ping in, pong sent, pong in).
    pub disorder: u64,
    /// CPU of the pinger's thread in this cell's rounds, ns.
    pub cpu_pinger_ns: u64,
    /// CPU of the ponger's thread in this cell's rounds, ns.
    pub cpu_ponger_ns: u64,
    /// Tag of the one-way (or wake-up lateness) histogram in the interval log.
    pub one_way_tag: usize,
    /// Tag of the round-trip histogram.
    pub round_trip_tag: Option<usize>,
}

impl Cell {
    /// The interval log tag of this cell's figure.
    pub fn tag(&self, figure: &str) -> String {
        match (self.which, self.size) {
            (Some(w), Some(s)) => format!("{}/{}/{figure}", w.name(), s.name()),
            _ => "floor/wake-late".into(),
        }
    }
}

/// Everything one benchmark run measured.
pub struct Measured {
    /// The plan it ran.
    pub plan: Plan,
    /// The cells, transports × sizes, then the floor.
    pub cells: Vec<Cell>,
    /// The whole run's histogram of every tag.
    pub histograms: Vec<Histogram<u64>>,
    /// The run id of the iceoryx2 services.
    pub run_id: u64,
    /// Wall time, s.
    pub elapsed_s: f64,
    /// CPU of the whole peer process, set-up included, s.
    pub peer_cpu_s: Option<f64>,
    /// /proc/loadavg before and after.
    pub loadavg: [[f64; 3]; 2],
}

pub use teleop_transport::sys::thread_cpu_ns;

/// The 1, 5 and 15 minute load averages.
pub fn loadavg() -> [f64; 3] {
    let text = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    let mut v = text
        .split_whitespace()
        .map(|w| w.parse().unwrap_or(f64::NAN));
    [(); 3].map(|_| v.next().unwrap_or(f64::NAN))
}

fn new_run_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(monotonic_ns());
    h.write_u32(std::process::id());
    h.finish()
}

/// The pongers of a run; stopped however the run ends.
#[derive(Default)]
struct Pongers {
    peer: Option<PeerProcess>,
    thread: Option<PongerThread>,
}

impl Pongers {
    fn of(&mut self, which: Which) -> Result<&mut dyn Ponger> {
        let p: Option<&mut dyn Ponger> = if which.is_ipc() {
            self.peer.as_mut().map(|p| p as &mut dyn Ponger)
        } else {
            self.thread.as_mut().map(|p| p as &mut dyn Ponger)
        };
        p.ok_or_else(|| anyhow::anyhow!("no ponger for {}", which.name()))
    }

    fn stop(&mut self) -> Option<f64> {
        if let Some(t) = &mut self.thread {
            t.stop();
        }
        self.thread = None;
        let mut cpu = None;
        if let Some(mut p) = self.peer.take() {
            p.stop();
            cpu = p.cpu_s;
        }
        cpu
    }
}

impl Drop for Pongers {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Runs `plan`, writing `latency.hlog` into `dir`. Every process and iceoryx2 file it starts is
/// gone when it returns.
pub fn measure(plan: &Plan, dir: &Path) -> Result<Measured> {
    shutdown::install();
    tighten_timer_slack();
    let run_id = new_run_id();
    let result = {
        let _pinned = sys::pin_thread(plan.cpu)?;
        measure_run(plan, dir, run_id)
    };
    remove_run_files(run_id);
    result
}

fn measure_run(plan: &Plan, dir: &Path, run_id: u64) -> Result<Measured> {
    let loadavg_before = loadavg();
    let started = monotonic_ns();
    // Cells and their tags.
    let mut cells = Vec::new();
    let mut tags = Vec::new();
    for &which in &plan.transports {
        for &size in &plan.sizes {
            let cell = Cell {
                which: Some(which),
                size: Some(size),
                sent: 0,
                answered: 0,
                disorder: 0,
                cpu_pinger_ns: 0,
                cpu_ponger_ns: 0,
                one_way_tag: tags.len(),
                round_trip_tag: Some(tags.len() + 1),
            };
            tags.push(cell.tag("one-way"));
            tags.push(cell.tag("round-trip"));
            cells.push(cell);
        }
    }
    cells.push(Cell {
        which: None,
        size: None,
        sent: 0,
        answered: 0,
        disorder: 0,
        cpu_pinger_ns: 0,
        cpu_ponger_ns: 0,
        one_way_tag: tags.len(),
        round_trip_tag: None,
    });
    tags.push("floor/wake-late".into());
    let tag_refs: Vec<&str> = tags.iter().map(String::as_str).collect();
    let mut log = IntervalLog::create(&dir.join("latency.hlog"), &tag_refs)?;

    // The pinger's ends, then the pongers (they open what the pinger created).
    let sessions = IoxSessions::join(run_id, "bench-pinger")?;
    let fds = FdPairs::create()?;
    // Declared before the ends, so dropped after them (and after the peer has quit).
    #[cfg(feature = "net")]
    let (zenoh, locators) = net::ZenohSessions::listen(&plan.transports)?;
    #[cfg(not(feature = "net"))]
    let locators = Vec::new();
    let mut ends: HashMap<(Which, Size), Box<dyn Transport>> = HashMap::new();
    let mut thread_ends = Vec::new();
    for &which in &plan.transports {
        for &size in &plan.sizes {
            let end: Box<dyn Transport> = match which {
                Which::Iceoryx2
                | Which::Iceoryx2Socket
                | Which::Iceoryx2Spin
                | Which::Iceoryx2Zc => iox_end(&sessions, which, size, true, plan.spin_ns)?,
                Which::Udp | Which::Unix | Which::Pipe => {
                    Box::new(fds.pinger_end(which, size.bytes())?)
                }
                Which::Threads => {
                    let (a, b) = thread_pair(size.bytes());
                    thread_ends.push((size, b));
                    Box::new(a)
                }
                #[cfg(feature = "net")]
                Which::ZenohTcp | Which::ZenohUdp => Box::new(zenoh.end(which, size, true)?),
            };
            ends.insert((which, size), end);
        }
    }
    let mut pongers = Pongers::default();
    let ipc: Vec<Which> = plan
        .transports
        .iter()
        .copied()
        .filter(|w| w.is_ipc())
        .collect();
    if !ipc.is_empty() {
        pongers.peer = Some(PeerProcess::spawn(
            run_id,
            fds.ponger_fds(),
            &plan.sizes,
            &ipc,
            &locators,
            plan.spin_ns,
            plan.cpu,
        )?);
    }
    // The peer has its subscribers; a zenoh end waits until its own session has heard of them
    // (10 s: as long as the peer's session retries its connection, `net::WAIT_S`).
    let until = monotonic_ns() + 10_000_000_000;
    for end in ends.values_mut() {
        end.ready(until)?;
    }
    if !thread_ends.is_empty() {
        pongers.thread = Some(PongerThread::spawn(thread_ends));
    }

    let passes = plan.passes();
    let bar = if plan.progress {
        let bar = ProgressBar::new(passes * cells.len() as u64);
        bar.set_style(
            ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} rounds {msg}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        bar
    } else {
        ProgressBar::hidden()
    };
    let mut seq = 0u64;
    let mut order: Vec<usize> = (0..cells.len()).collect();
    let mut rng = run_id | 1;
    for _ in 0..passes {
        // A fresh order every pass: no cell always follows the same one (after the floor's
        // idle round, or another transport's 64 KiB copies, the first hops run cold).
        shuffle(&mut order, &mut rng);
        for &i in &order {
            let cell = &mut cells[i];
            match (cell.which, cell.size) {
                (Some(which), Some(size)) => {
                    bar.set_message(format!("{} {}", which.name(), size.name()));
                    let end = ends.get_mut(&(which, size)).expect("an end per cell");
                    let ponger = pongers.of(which)?;
                    ponger.start(which, size, seq)?;
                    let cpu = thread_cpu_ns();
                    let round = ping_round(end.as_mut(), &mut log, cell, seq, plan)?;
                    cell.cpu_pinger_ns += thread_cpu_ns().saturating_sub(cpu);
                    let served = ponger.finish()?;
                    cell.answered += served.answered;
                    cell.cpu_ponger_ns += served.cpu_ns;
                    seq = round;
                }
                _ => floor_round(&mut log, cell, plan),
            }
            bar.inc(1);
            if let Some(signal) = shutdown::requested() {
                bail!("stopped by signal {signal}");
            }
        }
        log.close_interval(log.elapsed())?;
    }
    bar.finish_and_clear();
    let peer_cpu_s = pongers.stop();
    drop(ends);
    #[cfg(feature = "net")]
    drop(zenoh);
    let histograms = (0..tags.len()).map(|i| log.total(i)).collect();
    Ok(Measured {
        plan: plan.clone(),
        cells,
        histograms,
        run_id,
        elapsed_s: monotonic_ns().saturating_sub(started) as f64 / 1e9,
        peer_cpu_s,
        loadavg: [loadavg_before, loadavg()],
    })
}

/// Pings that open every round, answered and not recorded: they follow another cell's round.
pub const WARMUP_PINGS: u64 = 3;

/// Fisher–Yates with xorshift64: a different order every pass, the same for the same run id.
fn shuffle(v: &mut [usize], state: &mut u64) {
    for i in (1..v.len()).rev() {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        v.swap(i, (*state % (i as u64 + 1)) as usize);
    }
}

/// One round of pings on `end`, from sequence number `first`; returns the next free one.
fn ping_round(
    end: &mut dyn Transport,
    log: &mut IntervalLog,
    cell: &mut Cell,
    first: u64,
    plan: &Plan,
) -> Result<u64> {
    let start = monotonic_ns() + 1_000_000;
    let (period, samples) = match plan.pace {
        Pace::Period(p) => (Some(p), plan.round_samples(p)),
        Pace::Unpaced => (None, u64::MAX),
    };
    let mut seq = first;
    for k in 0.. {
        let warmup = k < WARMUP_PINGS;
        let last = !warmup
            && (k + 1 == WARMUP_PINGS + samples
                || period.is_none() && monotonic_ns() >= start + plan.round_ns
                || shutdown::requested().is_some());
        if let Some(p) = period {
            sleep_until(start + k * p);
        }
        let flags = if warmup { FLAG_WARMUP } else { 0 } | if last { FLAG_LAST } else { 0 };
        end.send(&Stamp {
            seq,
            flags,
            ..Stamp::default()
        })?;
        let Some((pong, at)) = end.recv(seq, SILENCE_NS)? else {
            bail!("no answer to ping {seq}");
        };
        let [ping_sent, ping_in] = pong.echo;
        if !(ping_sent <= ping_in && ping_in <= pong.sent_ns && pong.sent_ns <= at) {
            cell.disorder += 1;
        }
        if !warmup {
            cell.sent += 1;
            log.record(cell.one_way_tag, ping_in.saturating_sub(ping_sent));
            if let Some(t) = cell.round_trip_tag {
                log.record(t, at.saturating_sub(ping_sent));
            }
        }
        seq += 1;
        if last {
            break;
        }
    }
    Ok(seq)
}

/// One round of the bare loop: sleep to each absolute deadline, record how late it woke.
fn floor_round(log: &mut IntervalLog, cell: &mut Cell, plan: &Plan) {
    let period = plan.floor_period_ns;
    let start = monotonic_ns() + period;
    for k in 0..plan.round_samples(period) {
        let deadline = start + k * period;
        sleep_until(deadline);
        log.record(cell.one_way_tag, monotonic_ns().saturating_sub(deadline));
        cell.sent += 1;
    }
}

/// The four-process set in realtime, `seconds` long, in `dir`: its per-channel and whole-tick
/// latency rows and its summary.
pub fn pipeline(
    seconds: f64,
    cpu: Option<usize>,
    dir: &Path,
) -> Result<(
    Vec<(String, teleop_record::latency::Percentiles)>,
    report::Pipeline,
)> {
    let scenario = Scenario::parse(
        PAPER_FIG4,
        "<embedded paper-fig4>",
        Path::new("."),
        &[
            format!("run.duration_s={seconds:?}"),
            "run.mode=\"realtime\"".into(),
        ],
    )?;
    teleop_record::summary::create_run_dir(dir, &scenario)?;
    let options = supervisor::RunOptions {
        progress: false,
        role_cpu: cpu,
        ..Default::default()
    };
    let result = supervisor::run(&scenario, "paper-fig4", dir, &options)?;
    let mut rows: Vec<(String, teleop_record::latency::Percentiles)> = result
        .channels
        .iter()
        .map(|(name, p)| (name.to_string(), *p))
        .collect();
    let processes = &result.summary.processes;
    for process in [Process::Master, Process::Slave] {
        let p = &processes[process];
        let name = process.name();
        rows.push((format!("{name} whole tick"), p.tick));
        rows.push((format!("{name} wake-up lateness"), p.wake_late));
    }
    let summary = report::Pipeline {
        folder: dir.to_path_buf(),
        outcome: result.summary.outcome,
        ticks: result.summary.ticks,
        channels: result.summary.channels,
        processes: result.summary.processes,
    };
    Ok((rows, summary))
}

fn plan_of(args: &BenchArgs) -> Result<Plan, ScenarioError> {
    let bad = |origin: &str, reason: String| ScenarioError {
        origin: origin.into(),
        key: None,
        reason,
    };
    if !(args.seconds > 0.0 && args.seconds.is_finite()) {
        return Err(bad(
            "--seconds",
            format!("expected a positive number, got {}", args.seconds),
        ));
    }
    if !args.unpaced && !(1.0..=100_000.0).contains(&args.rate) {
        return Err(bad(
            "--rate",
            format!("expected 1 to 100000 Hz, got {}", args.rate),
        ));
    }
    if args.round_ms == 0 {
        return Err(bad("--round-ms", "expected at least 1 ms".into()));
    }
    let cpu = sys::parse_pin(&args.pin).map_err(|reason| bad("--pin", reason))?;
    let mut sizes = args.payload.clone();
    sizes.sort();
    sizes.dedup();
    let mut transports: Vec<Which> = if args.transport.is_empty() {
        Which::ALL.to_vec()
    } else {
        args.transport.clone()
    };
    transports.sort();
    transports.dedup();
    let period = (1e9 / args.rate).round() as u64;
    Ok(Plan {
        transports,
        sizes,
        per_cell_ns: (args.seconds * 1e9) as u64,
        round_ns: args.round_ms * 1_000_000,
        pace: if args.unpaced {
            Pace::Unpaced
        } else {
            Pace::Period(period)
        },
        floor_period_ns: if args.unpaced { 1_000_000 } else { period },
        cpu,
        spin_ns: args.spin_us * 1000,
        progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
    })
}

/// `teleop bench`: measures, prints the table, writes the folder.
pub fn run(args: &BenchArgs) -> Result<ExitCode> {
    let plan = plan_of(args)?;
    // Before the first zenoh session of the process, and before any other thread that might
    // read the environment: zenoh reads `ZENOH_RUNTIME` once, at its first session.
    #[cfg(feature = "net")]
    if plan.transports.iter().any(|w| w.is_zenoh()) {
        teleop_link::config::use_one_worker()?;
    }
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| teleop_record::summary::default_run_dir("bench"));
    std::fs::create_dir_all(&dir)?;
    let cells = plan.transports.len() * plan.sizes.len() + 1;
    eprintln!(
        "teleop bench: {} transports × {} payloads + the floor, {} rounds of {} ms each: about {:.0} s",
        plan.transports.len(),
        plan.sizes.len(),
        plan.passes(),
        plan.round_ns / 1_000_000,
        (plan.passes() * cells as u64 * plan.round_ns) as f64 / 1e9
    );
    let measured = measure(&plan, &dir)?;
    let figures = report::Figures::of(&measured);
    let mut summary = figures.summary(&measured);
    println!("{}", figures.table());
    println!("{}", figures.floor_line());
    if args.pipeline {
        eprintln!(
            "teleop bench: the four-process set, realtime, {} s",
            args.seconds
        );
        let (rows, pipeline) = pipeline(args.seconds, plan.cpu, &dir.join("pipeline"))?;
        let refs: Vec<(&str, teleop_record::latency::Percentiles)> =
            rows.iter().map(|(n, p)| (n.as_str(), *p)).collect();
        println!("{}", teleop_record::table::latency_table(&refs));
        summary.pipeline = Some(pipeline);
    }
    report::write_summary(&dir, &summary)?;
    if !args.no_plots {
        report::write_plots(&dir, &measured)?;
    }
    println!("bench folder: {}", dir.display());
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_pass_runs_every_cell_once_in_a_new_order() {
        let mut order: Vec<usize> = (0..25).collect();
        let mut rng = 0x1234_5678_9abc_def1;
        let mut seen = std::collections::HashSet::new();
        for _ in 0..50 {
            shuffle(&mut order, &mut rng);
            let mut sorted = order.clone();
            sorted.sort();
            assert_eq!(sorted, (0..25).collect::<Vec<_>>());
            seen.insert(order.clone());
        }
        assert!(seen.len() > 45, "orders repeat: {}", seen.len());
    }

    #[test]
    fn a_plan_gives_every_cell_its_rounds() {
        let args = BenchArgs {
            seconds: 0.25,
            rate: 1000.0,
            unpaced: false,
            payload: vec![Size::Bilateral],
            transport: vec![],
            out: None,
            pin: "off".into(),
            spin_us: 20,
            round_ms: 100,
            pipeline: false,
            no_plots: true,
        };
        let plan = plan_of(&args).unwrap();
        assert_eq!(plan.passes(), 3);
        assert_eq!(plan.round_samples(1_000_000), 100);
        assert_eq!(plan.transports, Which::ALL.to_vec());
        assert_eq!(plan.cpu, None);
        let bad = BenchArgs {
            pin: "x".into(),
            ..args
        };
        assert!(plan_of(&bad).is_err());
    }
}
