//! What the binary shows once a run has ended: its figures in the run folder, its tables and
//! its outcome on stdout, and the exit code of the outcome.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;
use teleop_record::summary::{FaultEntry, Summary};
use teleop_record::table;
use teleop_reference::Outcome;
use teleop_rundir::sim::SimResult;
use teleop_scenario::Scenario;
use teleop_supervisor::RunResult;

/// After `teleop sim`.
pub fn sim(result: &SimResult, scenario: &Scenario, dir: &Path, plots: bool) -> Result<ExitCode> {
    if plots {
        teleop_plots::write_plots(dir, scenario, result.figure_rows.rows())?;
    }
    let summary = &result.summary;
    println!("{}", table::metrics_table(&summary.metrics));
    println!(
        "{} ticks, outcome: {}{}",
        summary.ticks,
        summary.outcome,
        reason(summary)
    );
    println!("run folder: {}", dir.display());
    Ok(exit_code(&result.outcome))
}

/// After `teleop run` and `teleop site`.
pub fn run(result: RunResult, scenario: &Scenario, dir: &Path, plots: bool) -> Result<ExitCode> {
    teleop_plots::write_latency_figure(dir, result.latency_curves)?;
    if plots {
        teleop_plots::write_plots(dir, scenario, result.figure_rows.rows())?;
    }
    let summary = &result.summary;
    println!("{}", table::metrics_table(&summary.metrics));
    println!("{}", table::latency_table(&result.channels));
    let happened: Vec<&FaultEntry> = summary.faults.iter().filter(|f| !f.is_scenario()).collect();
    if !happened.is_empty() {
        println!("{}", table::faults_table(&happened));
    }
    let equal = summary.reference().is_some_and(|r| r.equal);
    println!(
        "{} ticks, outcome: {}{}; trace equals the reference: {}",
        summary.ticks,
        summary.outcome,
        reason(summary),
        equal
    );
    println!("run folder: {}", dir.display());
    Ok(exit_code(&result.outcome))
}

/// ` (the reason)`, or nothing for a run that completed.
fn reason(summary: &Summary) -> String {
    summary
        .reason
        .as_deref()
        .map(|r| format!(" ({r})"))
        .unwrap_or_default()
}

/// 0 for a run that completed, 1 for any other outcome.
fn exit_code(outcome: &Outcome) -> ExitCode {
    match outcome {
        Outcome::Completed => ExitCode::SUCCESS,
        _ => ExitCode::from(1),
    }
}
