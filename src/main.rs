//! `teleop`: the one command a user types. Parses, validates the scenario, dispatches.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use std::io::IsTerminal;
use teleop_record::metrics::RunAccumulator;
use teleop_record::summary::{self, Summary};
use teleop_record::table;
use teleop_record::thinned::ThinnedRows;
use teleop_reference::{Outcome, Simulation};
use teleop_rundir::mcap_file::{Clock, McapFile};
use teleop_supervisor as supervisor;

mod role;
use teleop_scenario::{Mode, Process, Scenario, ScenarioError};

#[derive(Parser)]
#[command(
    name = "teleop",
    version,
    about = "Bilateral teleoperation: Liu & Tavakoli's adaptive 4-channel controller"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in one process: the reference simulation.
    Sim(ScenarioArgs),
    /// Run a scenario on four processes (operator, master, slave, environment) over iceoryx2.
    Run {
        #[command(flatten)]
        args: ScenarioArgs,
        /// Pacing: as fast as the data allow, or at 1/T from a shared t0 (default: the scenario's).
        #[arg(long, value_enum)]
        mode: Option<ModeArg>,
        /// Pin the four roles to one CPU (`off`: let the scheduler place them). One CPU is
        /// faster on small VMs, where waking an idle vCPU costs tens of µs.
        #[arg(long, default_value = "0")]
        pin: String,
        /// Realtime: SCHED_FIFO at PRIO (1-99) for the roles, PRIO-1 for the supervisor,
        /// every process's memory locked. Not permitted, the run goes on as without it and says
        /// so in one line; summary.json `processes.*.sched` says what each process got.
        #[arg(long, value_name = "PRIO", allow_negative_numbers = true,
            value_parser = clap::value_parser!(i32).range(1..=99))]
        rt: Option<i32>,
    },
    /// Run one site of a run on two hosts joined by zenoh: `master` (operator and master) or
    /// `slave` (slave and environment), each with its own supervisor and a link process. Build
    /// with `cargo build --release --features net`.
    #[command(after_long_help = site_help())]
    Site {
        /// Which site this host is.
        #[arg(value_enum)]
        site: SiteArg,
        #[command(flatten)]
        args: ScenarioArgs,
        /// Pacing: as fast as the data allow, or at 1/T from the master site's t0.
        #[arg(long, value_enum)]
        mode: Option<ModeArg>,
        /// Wait for the other site at this zenoh endpoint, e.g. `tcp/10.0.0.1:7447`.
        #[arg(
            long,
            value_name = "ENDPOINT",
            required_unless_present = "connect",
            conflicts_with = "connect"
        )]
        listen: Option<String>,
        /// Reach the other site at this zenoh endpoint, retrying until it answers.
        #[arg(long, value_name = "ENDPOINT")]
        connect: Option<String>,
        /// How long to wait for the other site, s (then exit 1).
        #[arg(long, default_value_t = 30.0)]
        wait_s: f64,
        /// TLS credentials for a `tls/` endpoint: DIR/ca.pem, DIR/<site>.pem, DIR/<site>.key.
        #[arg(long, value_name = "DIR")]
        credentials: Option<PathBuf>,
        /// Realtime: SCHED_FIFO at PRIO (1-99) for the roles and the link, PRIO-1 for the supervisor,
        /// every process's memory locked. Not permitted, the run goes on as without it and says
        /// so in one line; summary.json `processes.*.sched` says what each process got.
        #[arg(long, value_name = "PRIO", allow_negative_numbers = true,
            value_parser = clap::value_parser!(i32).range(1..=99))]
        rt: Option<i32>,
    },
    /// Removes what a run whose supervisor was killed left on this host, once none of its
    /// processes is alive (started by a site's link that outlived its supervisor).
    #[command(hide = true)]
    CleanRun {
        /// The run id (hex).
        #[arg(value_parser = parse_hex)]
        run_id: u64,
    },
    /// A site's link process (started by `teleop site`).
    #[command(hide = true)]
    Link {
        /// The site it serves.
        #[arg(long, value_enum)]
        site: SiteArg,
        /// The run id (hex).
        #[arg(long, value_parser = parse_hex)]
        run_id: u64,
        /// The run's resolved scenario.
        #[arg(long)]
        scenario: PathBuf,
        /// The scenario's hash (hex), which the peer must share.
        #[arg(long, value_parser = parse_hex)]
        hash: u64,
        #[arg(long)]
        listen: Option<String>,
        #[arg(long)]
        connect: Option<String>,
        #[arg(long)]
        wait_s: f64,
        #[arg(long)]
        credentials: Option<PathBuf>,
        /// Lock its memory (`--rt`).
        #[arg(long)]
        lock_memory: bool,
    },
    /// Write the summary of a run whose supervisor was killed (`outcome = "interrupted"`), from
    /// its trace.csv and latency.hlog. `teleop run` does this for every such run it finds.
    Recover {
        /// The run folder (holds scenario.toml and trace.csv, but no summary.json).
        run_dir: PathBuf,
    },
    /// Watch a running set live: per channel its rate and latency, per robot its health and
    /// tracking error, the faults so far (q quits). Exit 3: no running set (or none matches
    /// --run).
    Top {
        /// The run to watch: its run id in hex (a unique prefix will do) or its run folder;
        /// default: the only running set, or a list to choose from.
        #[arg(long, value_name = "ID")]
        run: Option<String>,
    },
    /// Delay studies on the in-process reference: a grid of set-ups on all cores, or one
    /// series' stability boundary by bisection.
    Sweep(teleop_sweep::SweepArgs),
    /// Latency of the iceoryx2 transport against UDP, a Unix socket, a pipe and threads, side
    /// by side in one run.
    Bench(teleop_bench::BenchArgs),
    /// The ponger of `teleop bench` (started by it).
    #[command(hide = true)]
    BenchPeer(teleop_bench::PeerArgs),
    /// One role process of a run (started by `teleop run`).
    #[command(hide = true)]
    Role {
        /// operator, master, slave or environment.
        #[arg(value_enum)]
        process: ProcessArg,
        /// The run id (hex), handed out by the supervisor.
        #[arg(long, value_parser = parse_hex)]
        run_id: u64,
        /// The run's resolved scenario.
        #[arg(long)]
        scenario: PathBuf,
        /// A restarted process: the first tick it runs.
        #[arg(long)]
        resume_tick: Option<u64>,
        /// A restarted robot: `x1,x2,v1,v2,θ1,θ2,θ3` as the run recorded them.
        #[arg(long, allow_hyphen_values = true)]
        resume_state: Option<String>,
        /// Lock its memory (`--rt`): locks end at exec, so the role takes them itself.
        #[arg(long)]
        lock_memory: bool,
    },
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ModeArg {
    Lockstep,
    Realtime,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum SiteArg {
    Master,
    Slave,
}

impl SiteArg {
    fn site(self) -> summary::Site {
        match self {
            SiteArg::Master => summary::Site::Master,
            SiteArg::Slave => summary::Site::Slave,
        }
    }

    fn name(self) -> &'static str {
        self.site().name()
    }
}

const SITE_HELP: &str = "\
The master site runs the operator and the master, the slave site the slave and the environment;
both record the whole run (each site's link republishes the other site's channels), and the
master site's run folder holds trace.csv, summary.json (with `link`: clock offset, round trip,
samples sent, received, lost, reordered, rejected) and latency.hlog (with the network hop it
received as link/slave-to-master; the slave site's has link/master-to-slave). Either site may
listen; both must run the same scenario (a hash of the resolved scenario is compared in the
handshake: exit 2 on both sides if they differ). No peer within --wait-s: exit 1.

Example, one host per site:
  robot$    teleop site slave  --listen  tcp/0.0.0.0:7447
  operator$ teleop site master --connect tcp/ROBOT:7447

Encrypted, both peers authenticated: tls/ endpoints and --credentials DIR on both sites, DIR
holding ca.pem and the site's own master.pem + master.key or slave.pem + slave.key. To make
them:
";

/// `teleop site --help`'s closing text.
fn site_help() -> String {
    #[cfg(feature = "net")]
    let recipe = teleop_link::credentials::HOW_TO_MAKE;
    #[cfg(not(feature = "net"))]
    let recipe = "(build with --features net to see the openssl commands)\n";
    format!("{SITE_HELP}{recipe}")
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ProcessArg {
    Operator,
    Master,
    Slave,
    Environment,
}

fn parse_state(s: &str) -> Result<Vec<f64>, String> {
    let values: Vec<f64> = s
        .split(',')
        .map(|v| v.trim().parse::<f64>().map_err(|e| format!("`{v}`: {e}")))
        .collect::<Result<_, _>>()?;
    if values.len() == 7 {
        Ok(values)
    } else {
        Err(format!(
            "expected 7 values x1,x2,v1,v2,θ1,θ2,θ3, got {}",
            values.len()
        ))
    }
}

fn parse_hex(s: &str) -> Result<u64, String> {
    u64::from_str_radix(s, 16).map_err(|e| e.to_string())
}

#[derive(Args)]
struct ScenarioArgs {
    /// Scenario file (TOML); default: the paper's Fig. 4 set-up.
    scenario: Option<PathBuf>,
    /// Output folder; default `runs/<timestamp>-<scenario>/`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Override a scenario key, e.g. `--set controller.kind=baseline` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Inject a fault, e.g. `--fault kind=kill,process=slave,at_s=1` (repeatable; the keys of
    /// a `[[fault]]` entry).
    #[arg(long = "fault", value_name = "KEY=VALUE,..")]
    faults: Vec<String>,
    /// Skip the figures.
    #[arg(long)]
    no_plots: bool,
    /// Do not write run.mcap (the Foxglove/Lichtblick recording).
    #[arg(long)]
    no_mcap: bool,
}

impl ScenarioArgs {
    fn load(&self) -> Result<Scenario, ScenarioError> {
        let mut overrides = self.overrides.clone();
        overrides.extend(self.faults.iter().map(|spec| fault_override(spec)));
        match &self.scenario {
            Some(path) => Scenario::load(path, &overrides),
            None => Scenario::parse(
                teleop_scenario::PAPER_FIG4,
                "<embedded paper-fig4>",
                std::path::Path::new("."),
                &overrides,
            ),
        }
    }
}

impl ScenarioArgs {
    /// The run's name and folder, created with the resolved scenario in it.
    fn run_dir(&self, scenario: &Scenario) -> Result<(String, PathBuf)> {
        let name = Scenario::name_of(self.scenario.as_deref());
        let dir = self
            .out
            .clone()
            .unwrap_or_else(|| summary::default_run_dir(&name));
        summary::create_run_dir(&dir, scenario)?;
        Ok((name, dir))
    }
}

/// `kind=kill,process=slave,at_s=1` → `fault+={kind="kill",process="slave",at_s=1}`.
fn fault_override(spec: &str) -> String {
    let fields: Vec<String> = spec
        .split(',')
        .map(|item| match item.split_once('=') {
            Some((k, v)) => format!("{}={}", k.trim(), teleop_scenario::parse_value(v.trim())),
            None => item.trim().to_string(),
        })
        .collect();
    format!("fault+={{{}}}", fields.join(","))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sim(args) => sim(args),
        Command::Run {
            args,
            mode,
            pin,
            rt,
        } => run(args, mode, pin, rt),
        Command::Site {
            site,
            args,
            mode,
            listen,
            connect,
            wait_s,
            credentials,
            rt,
        } => run_site(site, args, mode, listen, connect, wait_s, credentials, rt),
        Command::Link {
            site,
            run_id,
            scenario,
            hash,
            listen,
            connect,
            wait_s,
            credentials,
            lock_memory,
        } => link(
            lock_memory,
            site,
            run_id,
            scenario,
            hash,
            listen,
            connect,
            wait_s,
            credentials,
        ),
        Command::Recover { run_dir } => recover(&run_dir),
        Command::CleanRun { run_id } => {
            // The link that started this goes first: a process that held the run's nodes
            // keeps some of iceoryx2's files until it exits.
            let link = std::os::unix::process::parent_id();
            let until = std::time::Instant::now() + std::time::Duration::from_secs(10);
            while std::os::unix::process::parent_id() == link && std::time::Instant::now() < until {
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            loop {
                if teleop_rundir::recover::recover_stale_run(run_id) {
                    break;
                }
                // Every node already gone (cleaned by a survivor): only the files are left.
                if !teleop_transport::stale::has_live_nodes(run_id) {
                    teleop_transport::service::remove_run_files(run_id);
                    break;
                }
                if std::time::Instant::now() > until {
                    eprintln!("teleop: run {run_id:016x} still has live processes: left as it is");
                    return ExitCode::from(1);
                }
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Top { run } => teleop_top::main(run.as_deref()),
        Command::Sweep(args) => teleop_sweep::main(args),
        Command::Bench(args) => teleop_bench::run(&args),
        Command::BenchPeer(args) => teleop_bench::peer::main(&args).map(|()| ExitCode::SUCCESS),
        Command::Role {
            process,
            run_id,
            scenario,
            resume_tick,
            resume_state,
            lock_memory,
        } => role(
            process,
            run_id,
            &scenario,
            resume_tick,
            resume_state,
            lock_memory,
        ),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            if let Some(se) = e.downcast_ref::<ScenarioError>() {
                eprintln!("error: {se}");
                return ExitCode::from(2);
            }
            if let Some(refused) = e.downcast_ref::<supervisor::SiteRefused>() {
                eprintln!("error: {refused}");
                return ExitCode::from(refused.code);
            }
            if let Some(refused) = e.downcast_ref::<teleop_rundir::recover::Refused>() {
                eprintln!("error: {refused}");
                return ExitCode::from(2);
            }
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn sim(args: ScenarioArgs) -> Result<ExitCode> {
    let scenario = args.load()?;
    let (name, dir) = args.run_dir(&scenario)?;
    // Written and summarised as it goes: a run of any length keeps no trace in memory.
    let mut trace = summary::TraceFile::create(&dir)?;
    let mut figure_rows = ThinnedRows::for_ticks(scenario.run.ticks());
    let mut metrics = RunAccumulator::for_scenario(&scenario);
    let mut mcap = match args.no_mcap {
        false => Some(McapFile::create(&dir, &scenario, "sim", Clock::Simulated)?),
        true => None,
    };
    let mut simulation = Simulation::new(&scenario);
    while let Some(tick) = simulation.step() {
        trace.write(&tick.row)?;
        if let Some(file) = &mut mcap {
            file.tick(&tick)?;
        }
        figure_rows.push(&tick.row);
        metrics.push(&tick.row, &tick.master.passivity, &tick.slave.passivity);
    }
    trace.finish()?;
    if let Some(file) = mcap {
        file.finish()?;
    }
    let outcome = simulation.finish();
    let summary = Summary::new(
        &scenario,
        &name,
        summary::Driver::Sim,
        metrics.rows(),
        &outcome,
        metrics.finish(),
    );
    summary::write_summary(&dir, &summary)?;
    if !args.no_plots {
        teleop_plots::write_plots(&dir, &scenario, figure_rows.rows())?;
    }
    println!("{}", table::metrics_table(&summary.metrics));
    println!(
        "{} ticks, outcome: {}{}",
        summary.ticks,
        summary.outcome,
        summary
            .reason
            .as_deref()
            .map(|r| format!(" ({r})"))
            .unwrap_or_default()
    );
    println!("run folder: {}", dir.display());
    Ok(exit_code(&outcome))
}

fn run(
    args: ScenarioArgs,
    mode: Option<ModeArg>,
    pin: String,
    rt: Option<i32>,
) -> Result<ExitCode> {
    let scenario = load_with_mode(&args, mode)?;
    let (name, dir) = args.run_dir(&scenario)?;
    let options = supervisor::RunOptions {
        progress: std::io::stderr().is_terminal(),
        role_cpu: teleop_transport::sys::parse_pin(&pin).map_err(|reason| ScenarioError {
            origin: "--pin".into(),
            key: None,
            reason,
        })?,
        site: None,
        rt,
        mcap: !args.no_mcap,
    };
    supervise_and_report(&scenario, &name, &dir, &options, args.no_plots)
}

fn load_with_mode(args: &ScenarioArgs, mode: Option<ModeArg>) -> Result<Scenario> {
    let mut scenario = args.load()?;
    if let Some(mode) = mode {
        scenario.run.mode = match mode {
            ModeArg::Lockstep => Mode::Lockstep,
            ModeArg::Realtime => Mode::Realtime,
        };
    }
    Ok(scenario)
}

/// `teleop site`: one site's supervisor, with the link's arguments checked before anything
/// starts.
#[allow(clippy::too_many_arguments)] // the command's flags
fn run_site(
    site: SiteArg,
    args: ScenarioArgs,
    mode: Option<ModeArg>,
    listen: Option<String>,
    connect: Option<String>,
    wait_s: f64,
    credentials: Option<PathBuf>,
    rt: Option<i32>,
) -> Result<ExitCode> {
    let scenario = load_with_mode(&args, mode)?;
    let (flag, endpoint) = match (&listen, &connect) {
        (Some(l), _) => ("--listen", l.clone()),
        (None, Some(c)) => ("--connect", c.clone()),
        (None, None) => unreachable!("clap requires one"),
    };
    let refused = |origin: &str, reason: String| ScenarioError {
        origin: origin.into(),
        key: None,
        reason,
    };
    check_endpoint(&endpoint).map_err(|r| refused(flag, r))?;
    if scenario.run.mode == Mode::Lockstep && endpoint.starts_with("udp/") {
        let reason = format!(
            "`{endpoint}`: lockstep waits for every sample, which UDP may lose: use tcp/ or tls/"
        );
        return Err(refused(flag, reason).into());
    }
    if !(wait_s > 0.0 && wait_s.is_finite()) {
        return Err(refused(
            "--wait-s",
            format!("{wait_s}: must be a positive number of seconds"),
        )
        .into());
    }
    match (endpoint.starts_with("tls/"), &credentials) {
        (true, None) => {
            return Err(refused(
                flag,
                format!("`{endpoint}` is a tls/ endpoint: give --credentials DIR (see --help)"),
            )
            .into());
        }
        (false, Some(_)) => {
            return Err(refused(
                "--credentials",
                format!("given for `{endpoint}`, which is not a tls/ endpoint"),
            )
            .into());
        }
        _ => {}
    }
    if let Some(dir) = &credentials {
        check_credentials(dir, site.name()).map_err(|r| refused("--credentials", r))?;
    }
    let (name, dir) = args.run_dir(&scenario)?;
    let scenario_path = dir.join("scenario.toml");
    let mut link_args = vec![
        "--site".to_string(),
        site.name().to_string(),
        "--scenario".to_string(),
        scenario_path.to_string_lossy().into_owned(),
        "--hash".to_string(),
        format!("{:016x}", scenario_hash(&scenario)),
        flag.to_string(),
        endpoint,
        "--wait-s".to_string(),
        wait_s.to_string(),
    ];
    if let Some(c) = &credentials {
        link_args.push("--credentials".into());
        link_args.push(c.canonicalize()?.to_string_lossy().into_owned());
    }
    let (local, remote) = match site {
        SiteArg::Master => (
            [Process::Operator, Process::Master],
            [Process::Slave, Process::Environment],
        ),
        SiteArg::Slave => (
            [Process::Slave, Process::Environment],
            [Process::Operator, Process::Master],
        ),
    };
    let options = supervisor::RunOptions {
        progress: std::io::stderr().is_terminal(),
        role_cpu: None,
        site: Some(supervisor::SiteRun {
            name: site.site(),
            local,
            remote,
            link_args,
            wait_s,
            given_t0: site == SiteArg::Slave,
        }),
        rt,
        mcap: !args.no_mcap,
    };
    supervise_and_report(&scenario, &name, &dir, &options, args.no_plots)
}

/// The hash both sites compare: FNV-1a over the resolved scenario as written to the run folder.
fn scenario_hash(scenario: &Scenario) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in scenario.to_toml().bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

#[cfg(feature = "net")]
fn check_endpoint(endpoint: &str) -> Result<(), String> {
    teleop_link::config::parse_locator(endpoint).map(|_| ())
}

#[cfg(not(feature = "net"))]
fn check_endpoint(_: &str) -> Result<(), String> {
    Err(NO_NET.into())
}

#[cfg(not(feature = "net"))]
const NO_NET: &str =
    "this teleop was built without two sites: build it with `cargo build --release --features net`";

#[cfg(feature = "net")]
fn check_credentials(dir: &std::path::Path, site: &str) -> Result<(), String> {
    teleop_link::credentials::Credentials::from_dir(dir, site)
        .map(|_| ())
        .map_err(|e| format!("{e:#}"))
}

#[cfg(not(feature = "net"))]
fn check_credentials(_: &std::path::Path, _: &str) -> Result<(), String> {
    Err(NO_NET.into())
}

#[cfg(feature = "net")]
#[allow(clippy::too_many_arguments)] // the command's flags
fn link(
    lock_memory: bool,
    site: SiteArg,
    run_id: u64,
    scenario: PathBuf,
    hash: u64,
    listen: Option<String>,
    connect: Option<String>,
    wait_s: f64,
    credentials: Option<PathBuf>,
) -> Result<ExitCode> {
    use teleop_link::config::{Credentials, Endpoint, use_one_worker};
    use teleop_link::{Site, link};
    // First: it may execute the process again, which would undo the memory lock.
    use_one_worker()?;
    if lock_memory {
        // Its failure shows in the summary (`memory_locked`, read from the link's VmLck).
        let _ = teleop_transport::sys::lock_memory();
    }
    // A refused TLS handshake (a peer with the wrong certificate) is seen only by the listening
    // site's zenoh, which logs it: that line reaches the user, and zenoh's errors; its other
    // warnings (one per connect retry) do not. RUST_LOG overrides.
    teleop_link::init_log();
    let endpoint = match (listen, connect) {
        (Some(l), _) => Endpoint::Listen(l),
        (None, Some(c)) => Endpoint::Connect(c),
        (None, None) => anyhow::bail!("the link needs --listen or --connect"),
    };
    let credentials = credentials
        .map(|dir| Credentials::from_dir(&dir, site.name()))
        .transpose()?;
    let args = link::LinkArgs {
        site: match site {
            SiteArg::Master => Site::Master,
            SiteArg::Slave => Site::Slave,
        },
        run_id,
        scenario_hash: hash,
        endpoint,
        wait_s,
        credentials,
        scenario,
    };
    let parent = std::os::unix::process::parent_id();
    let code = link::run(&args)?;
    if std::os::unix::process::parent_id() != parent {
        // The site's supervisor died (its SIGTERM reached us through PR_SET_PDEATHSIG) and took
        // the roles with it. A fresh process removes what the run left on this host once this
        // one is gone too (a process that held the run's nodes keeps some of iceoryx2's files).
        let exe = std::env::current_exe()?;
        std::process::Command::new(exe)
            .args(["clean-run", &format!("{run_id:016x}")])
            .stdin(std::process::Stdio::null())
            .spawn()?;
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::from(code as u8))
}

#[cfg(not(feature = "net"))]
#[allow(clippy::too_many_arguments)]
fn link(
    _: bool,
    _: SiteArg,
    _: u64,
    _: PathBuf,
    _: u64,
    _: Option<String>,
    _: Option<String>,
    _: f64,
    _: Option<PathBuf>,
) -> Result<ExitCode> {
    anyhow::bail!(NO_NET)
}

fn supervise_and_report(
    scenario: &Scenario,
    name: &str,
    dir: &std::path::Path,
    options: &supervisor::RunOptions,
    no_plots: bool,
) -> Result<ExitCode> {
    let result = supervisor::run(scenario, name, dir, options)?;
    teleop_plots::write_latency_figure(dir, result.latency_curves.clone())?;
    if !no_plots {
        teleop_plots::write_plots(dir, scenario, result.figure_rows.rows())?;
    }
    println!("{}", table::metrics_table(&result.summary.metrics));
    println!("{}", table::latency_table(&result.channels));
    let happened: Vec<&summary::FaultEntry> = result
        .summary
        .faults
        .iter()
        .filter(|f| !f.is_scenario())
        .collect();
    if !happened.is_empty() {
        println!("{}", table::faults_table(&happened));
    }
    let equal = result.summary.reference().is_some_and(|r| r.equal);
    println!(
        "{} ticks, outcome: {}{}; trace equals the reference: {}",
        result.summary.ticks,
        result.summary.outcome,
        result
            .summary
            .reason
            .as_deref()
            .map(|r| format!(" ({r})"))
            .unwrap_or_default(),
        equal
    );
    println!("run folder: {}", dir.display());
    Ok(exit_code(&result.outcome))
}

fn recover(dir: &std::path::Path) -> Result<ExitCode> {
    let recovered = teleop_rundir::recover::recover(dir, None)?;
    println!("{}", recovered.announcement());
    Ok(ExitCode::SUCCESS)
}

fn role(
    process: ProcessArg,
    run_id: u64,
    scenario: &std::path::Path,
    resume_tick: Option<u64>,
    resume_state: Option<String>,
    lock_memory: bool,
) -> Result<ExitCode> {
    let resume_state = resume_state
        .map(|s| parse_state(&s))
        .transpose()
        .map_err(anyhow::Error::msg)?;
    let process = match process {
        ProcessArg::Operator => Process::Operator,
        ProcessArg::Master => Process::Master,
        ProcessArg::Slave => Process::Slave,
        ProcessArg::Environment => Process::Environment,
    };
    let resume = resume_tick.map(|tick| {
        let s = resume_state.unwrap_or_default();
        let at = |i: usize| s.get(i).copied().unwrap_or(0.0);
        crate::role::Resume {
            tick,
            state: teleop_model::robot::ResumeState {
                x: [at(0), at(1)],
                v: [at(2), at(3)],
                theta: [at(4), at(5), at(6)],
            },
        }
    });
    if lock_memory {
        // Its failure shows in the summary (`memory_locked`, read from the role's VmLck).
        let _ = teleop_transport::sys::lock_memory();
    }
    crate::role::run(process, run_id, scenario, resume)?;
    Ok(ExitCode::SUCCESS)
}

fn exit_code(outcome: &Outcome) -> ExitCode {
    match outcome {
        Outcome::Completed => ExitCode::SUCCESS,
        _ => ExitCode::from(1),
    }
}
