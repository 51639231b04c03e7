//! `teleop`: the one command a user types. Parses, validates the scenario, dispatches.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use teleop::record::{self, Summary};
use teleop::sim::{Outcome, simulate};
use teleop::table;
use teleop_shared::scenario::{Scenario, ScenarioError};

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
    /// Skip the figures.
    #[arg(long)]
    no_plots: bool,
}

impl ScenarioArgs {
    fn load(&self) -> Result<Scenario, ScenarioError> {
        match &self.scenario {
            Some(path) => Scenario::load(path, &self.overrides),
            None => Scenario::parse(
                teleop_shared::scenario::PAPER_FIG4,
                "<embedded paper-fig4>",
                std::path::Path::new("."),
                &self.overrides,
            ),
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Sim(args) => sim(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            if let Some(se) = e.downcast_ref::<ScenarioError>() {
                eprintln!("error: {se}");
                return ExitCode::from(2);
            }
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

fn sim(args: ScenarioArgs) -> Result<ExitCode> {
    let scenario = args.load()?;
    let name = Scenario::name_of(args.scenario.as_deref());
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| record::default_run_dir(&name));
    record::create_run_dir(&dir, &scenario)?;
    let mut rows = Vec::with_capacity(scenario.run.ticks() as usize);
    let outcome = simulate(&scenario, |row| rows.push(*row));
    record::write_trace(&dir, &rows)?;
    let summary = Summary::new(&scenario, &name, "sim", &rows, &outcome);
    record::write_summary(&dir, &summary)?;
    if !args.no_plots {
        record::write_plots(&dir, &scenario, &rows)?;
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

fn exit_code(outcome: &Outcome) -> ExitCode {
    match outcome {
        Outcome::Completed => ExitCode::SUCCESS,
        _ => ExitCode::from(1),
    }
}
