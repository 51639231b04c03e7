//! `teleop`: the one command a user types. Parses, validates the scenario, dispatches; what
//! each command does is in the crates under crates/, shared/ and the role crates.

mod args;
mod driver;
mod error;
mod logging;
mod model;
mod report;
mod role;
mod site;

use std::io::IsTerminal;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use teleop_scenario::ScenarioError;
use teleop_supervisor as supervisor;

use args::{
    CleanRunArgs, LinkArgs, ModelArgs, RecoverArgs, RoleArgs, RunArgs, ScenarioArgs, SiteArgs,
    TopArgs,
};
use error::Error;

#[derive(Parser)]
#[command(
    name = "teleop",
    version,
    about = "Bilateral teleoperation: Liu & Tavakoli's adaptive 4-channel controller"
)]
struct Cli {
    /// Log more on stderr: -v what the supervisor and the link do, -vv debug (RUST_LOG, if
    /// set, decides instead).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in one process: the reference simulation.
    Sim(ScenarioArgs),
    /// Run a scenario on four processes (operator, master, slave, environment) over iceoryx2.
    Run(RunArgs),
    /// Run one site of a run on two hosts joined by zenoh: `master` (operator and master) or
    /// `slave` (slave and environment), each with its own supervisor and a link process. Build
    /// with `cargo build --release --features net`.
    #[command(after_long_help = site::help())]
    Site(SiteArgs),
    /// Removes what a run whose supervisor was killed left on this host, once none of its
    /// processes is alive (started by a site's link that outlived its supervisor).
    #[command(hide = true)]
    CleanRun(CleanRunArgs),
    /// A site's link process (started by `teleop site`).
    #[command(hide = true)]
    Link(LinkArgs),
    /// Write the summary of a run whose supervisor was killed (`outcome = "interrupted"`), from
    /// its trace.csv and latency.hlog. `teleop run` does this for every such run it finds.
    Recover(RecoverArgs),
    /// Watch a running set live: per channel its rate and latency, per robot its health and
    /// tracking error, the faults so far (q quits). Exit 3: no running set (or none matches
    /// --run).
    Top(TopArgs),
    /// Delay studies on the in-process reference: a grid of set-ups on all cores, or one
    /// series' stability boundary by bisection.
    Sweep(teleop_sweep::SweepArgs),
    /// Read an arm from its URDF as a run would, and print its chain (joints, limits, welded
    /// masses) and at one state its tip pose, Jacobian, M(q), g(q), RNEA's τ, the regressor Y
    /// and the parameters π (--json for tools).
    Model(ModelArgs),
    /// Latency of the iceoryx2 transport against UDP, a Unix socket, a pipe and threads, side
    /// by side in one run.
    Bench(teleop_bench::BenchArgs),
    /// The ponger of `teleop bench` (started by it).
    #[command(hide = true)]
    BenchPeer(teleop_bench::PeerArgs),
    /// One role process of a run (started by `teleop run`).
    #[command(hide = true)]
    Role(RoleArgs),
    /// The built-in simulation of a URDF arm as a driver (docs/drivers.md): what a scenario's
    /// `driver.command = ["teleop", "driver"]` starts. It learns its run from TELEOP_RUN_ID,
    /// TELEOP_SCENARIO and TELEOP_ROBOT, which the supervisor sets.
    Driver,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let log_filter = logging::filter(cli.verbose);
    logging::init(&log_filter);
    match run(cli.command, log_filter) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}

/// Runs `command`; `log_filter`: the filter this process logs with, for those it starts.
fn run(command: Command, log_filter: String) -> Result<ExitCode, Error> {
    match command {
        Command::Sim(args) => sim(args),
        Command::Run(args) => run_set(args, log_filter),
        Command::Site(args) => run_site(args, log_filter),
        Command::CleanRun(args) => Ok(site::clean_run(args.run_id)),
        Command::Link(args) => Ok(site::link(args)?),
        Command::Recover(args) => recover(args),
        Command::Top(args) => Ok(teleop_top::main(args.run.as_deref())?),
        Command::Sweep(args) => Ok(teleop_sweep::main(args)?),
        Command::Model(args) => model::main(&args),
        Command::Bench(args) => Ok(teleop_bench::run(&args)?),
        Command::BenchPeer(args) => {
            Ok(teleop_bench::peer::main(&args).map(|()| ExitCode::SUCCESS)?)
        }
        Command::Role(args) => Ok(role::main(args)?),
        Command::Driver => Ok(driver::main()?),
    }
}

/// `teleop sim`.
fn sim(args: ScenarioArgs) -> Result<ExitCode, Error> {
    let scenario = args.load()?;
    let (name, dir) = args.run_dir(&scenario)?;
    let result = teleop_rundir::sim::run(&scenario, &name, &dir, !args.no_mcap)?;
    Ok(report::sim(&result, &scenario, &dir, !args.no_plots)?)
}

/// `teleop run`.
fn run_set(args: RunArgs, log_filter: String) -> Result<ExitCode, Error> {
    let scenario = args.scenario.load_in(args.mode)?;
    let role_cpu = teleop_transport::sys::parse_pin(&args.pin).map_err(|reason| ScenarioError {
        origin: "--pin".into(),
        key: None,
        reason,
    })?;
    let (name, dir) = args.scenario.run_dir(&scenario)?;
    let options = supervisor::RunOptions {
        progress: std::io::stderr().is_terminal(),
        role_cpu,
        site: None,
        rt: args.rt,
        mcap: !args.scenario.no_mcap,
        log_filter: Some(log_filter),
    };
    let result = supervisor::run(&scenario, &name, &dir, &options)?;
    Ok(report::run(
        result,
        &scenario,
        &dir,
        !args.scenario.no_plots,
    )?)
}

/// `teleop site`: one site's supervisor, with the link's arguments checked before anything
/// starts.
fn run_site(args: SiteArgs, log_filter: String) -> Result<ExitCode, Error> {
    let scenario = args.scenario.load_in(args.mode)?;
    let endpoint = site::check(&args, &scenario)?;
    let (name, dir) = args.scenario.run_dir(&scenario)?;
    let options = site::options(&args, &scenario, &dir, endpoint, log_filter)?;
    let result = supervisor::run(&scenario, &name, &dir, &options)?;
    Ok(report::run(
        result,
        &scenario,
        &dir,
        !args.scenario.no_plots,
    )?)
}

/// `teleop recover`.
fn recover(args: RecoverArgs) -> Result<ExitCode, Error> {
    let recovered = teleop_rundir::recover::recover(&args.run_dir, None)?;
    println!("{}", recovered.announcement());
    Ok(ExitCode::SUCCESS)
}
