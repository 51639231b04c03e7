//! `teleop sim`: the in-process reference run, recorded into its run folder as it goes
//! (`trace.csv`, `run.mcap`, `summary.json`), so that a run of any length keeps no trace in
//! memory. The figures are the caller's to draw, from the rows handed back, as after a
//! supervised run.

use std::path::Path;

use anyhow::Result;
use teleop_record::metrics::RunAccumulator;
use teleop_record::outcome::Outcome;
use teleop_record::summary::{self, Summary, TraceFile};
use teleop_record::thinned::ThinnedRows;
use teleop_record::trace::TraceShape;
use teleop_reference::Simulation;
use teleop_scenario::Scenario;

use crate::mcap_file::{Clock, McapFile};

/// What a finished simulation hands back to the command line.
pub struct SimResult {
    /// The rows the figures are drawn from (every row of a short run).
    pub figure_rows: ThinnedRows,
    /// How it ended.
    pub outcome: Outcome,
    /// What was written to `summary.json`.
    pub summary: Summary,
}

/// Runs `scenario` (named `name`) in this process, recording into `dir`, which holds its
/// `scenario.toml`; `mcap`: whether to write `run.mcap` too.
pub fn run(scenario: &Scenario, name: &str, dir: &Path, mcap: bool) -> Result<SimResult> {
    tracing::info!(dir = %dir.display(), ticks = scenario.run.ticks(), "simulating");
    let mut trace = TraceFile::create(dir, TraceShape::of(scenario))?;
    let mut figure_rows = ThinnedRows::for_ticks(scenario.run.ticks());
    let mut metrics = RunAccumulator::for_scenario(scenario);
    let mut mcap = match mcap {
        true => Some(McapFile::create(dir, scenario, "sim", Clock::Simulated)?),
        false => None,
    };
    let mut simulation = Simulation::new(scenario);
    while let Some(tick) = simulation.step() {
        trace.write(&tick.row)?;
        if let Some(file) = &mut mcap {
            file.tick(&tick)?;
        }
        figure_rows.push(&tick.row);
        metrics.push(&tick.row, &tick.master.passivity, &tick.slave.passivity);
        metrics.push_contact(&tick.contact);
    }
    trace.finish()?;
    if let Some(file) = mcap {
        file.finish()?;
    }
    let outcome = simulation.finish();
    let ticks = metrics.rows();
    let summary = Summary::new(
        scenario,
        name,
        summary::Driver::Sim,
        ticks,
        &outcome,
        metrics.finish(),
    );
    summary::write_summary(dir, &summary)?;
    let reason = outcome.reason();
    tracing::info!(ticks, outcome = outcome.word(), reason, "simulation ended");
    Ok(SimResult {
        figure_rows,
        outcome,
        summary,
    })
}
