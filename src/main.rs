//! `teleop`: the one command a user types. Parses, validates the scenario, dispatches.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use std::io::IsTerminal;
use teleop::metrics::RunAccumulator;
use teleop::record::{self, Summary};
use teleop::sim::{Outcome, Simulation};
use teleop::thinned::ThinnedRows;
use teleop::{supervisor, table};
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
    },
    /// Write the summary of a run whose supervisor was killed (`outcome = "interrupted"`), from
    /// its trace.csv and latency.hlog. `teleop run` does this for every such run it finds.
    Recover {
        /// The run folder (holds scenario.toml and trace.csv, but no summary.json).
        run_dir: PathBuf,
    },
    /// Delay studies on the in-process reference: a grid of set-ups on all cores, or one
    /// series' stability boundary by bisection.
    Sweep(teleop::sweep::SweepArgs),
    /// Latency of the iceoryx2 transport against UDP, a Unix socket, a pipe and threads, side
    /// by side in one run.
    Bench(teleop::bench::BenchArgs),
    /// The ponger of `teleop bench` (started by it).
    #[command(hide = true)]
    BenchPeer(teleop::bench::PeerArgs),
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
    },
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ModeArg {
    Lockstep,
    Realtime,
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
            .unwrap_or_else(|| record::default_run_dir(&name));
        record::create_run_dir(&dir, scenario)?;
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
        Command::Run { args, mode, pin } => run(args, mode, pin),
        Command::Recover { run_dir } => recover(&run_dir),
        Command::Sweep(args) => teleop::sweep::main(args),
        Command::Bench(args) => teleop::bench::run(&args),
        Command::BenchPeer(args) => teleop::bench::peer::main(&args).map(|()| ExitCode::SUCCESS),
        Command::Role {
            process,
            run_id,
            scenario,
            resume_tick,
            resume_state,
        } => role(process, run_id, &scenario, resume_tick, resume_state),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            if let Some(se) = e.downcast_ref::<ScenarioError>() {
                eprintln!("error: {se}");
                return ExitCode::from(2);
            }
            if let Some(refused) = e.downcast_ref::<teleop::interrupted::Refused>() {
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
    let mut trace = record::TraceFile::create(&dir)?;
    let mut figure_rows = ThinnedRows::for_ticks(scenario.run.ticks());
    let mut metrics = RunAccumulator::for_scenario(&scenario);
    let mut simulation = Simulation::new(&scenario);
    while let Some(tick) = simulation.step() {
        trace.write(&tick.row)?;
        figure_rows.push(&tick.row);
        metrics.push(&tick.row, &tick.master.passivity, &tick.slave.passivity);
    }
    trace.finish()?;
    let outcome = simulation.finish();
    let summary = Summary::new(
        &scenario,
        &name,
        "sim",
        metrics.rows(),
        &outcome,
        metrics.finish(),
    );
    record::write_summary(&dir, &summary)?;
    if !args.no_plots {
        record::write_plots(&dir, &scenario, figure_rows.rows())?;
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

fn run(args: ScenarioArgs, mode: Option<ModeArg>, pin: String) -> Result<ExitCode> {
    let mut scenario = args.load()?;
    if let Some(mode) = mode {
        scenario.run.mode = match mode {
            ModeArg::Lockstep => Mode::Lockstep,
            ModeArg::Realtime => Mode::Realtime,
        };
    }
    let (name, dir) = args.run_dir(&scenario)?;
    let options = supervisor::RunOptions {
        progress: std::io::stderr().is_terminal(),
        role_cpu: teleop_transport::sys::parse_pin(&pin).map_err(|reason| ScenarioError {
            origin: "--pin".into(),
            key: None,
            reason,
        })?,
    };
    let result = supervisor::run(&scenario, &name, &dir, &options)?;
    if !args.no_plots {
        record::write_plots(&dir, &scenario, result.figure_rows.rows())?;
    }
    println!("{}", table::metrics_table(&result.summary.metrics));
    println!("{}", table::latency_table(&result.channels));
    let happened: Vec<&record::FaultEntry> = result
        .summary
        .faults
        .iter()
        .filter(|f| !f.is_scenario())
        .collect();
    if !happened.is_empty() {
        println!("{}", table::faults_table(&happened));
    }
    let equal = result
        .summary
        .run
        .as_ref()
        .is_some_and(|r| r.reference.equal);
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
    let recovered = teleop::interrupted::recover(dir, None)?;
    println!("{}", recovered.announcement());
    Ok(ExitCode::SUCCESS)
}

fn role(
    process: ProcessArg,
    run_id: u64,
    scenario: &std::path::Path,
    resume_tick: Option<u64>,
    resume_state: Option<String>,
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
        teleop::role::Resume {
            tick,
            state: teleop_model::robot::ResumeState {
                x: [at(0), at(1)],
                v: [at(2), at(3)],
                theta: [at(4), at(5), at(6)],
            },
        }
    });
    teleop::role::run(process, run_id, scenario, resume)?;
    Ok(ExitCode::SUCCESS)
}

fn exit_code(outcome: &Outcome) -> ExitCode {
    match outcome {
        Outcome::Completed => ExitCode::SUCCESS,
        _ => ExitCode::from(1),
    }
}
