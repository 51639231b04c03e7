//! `teleop sweep`: delay studies on the in-process reference. `delay` runs a grid of set-ups
//! (controller × passivity × delay × loss × environment …) on all cores and writes a csv, a
//! summary and figures; `boundary` bisects one series' stability boundary to the tick.
//!
//! `grid` defines and parses the axes, `run` runs set-ups, `output` writes the files, `figures`
//! draws, `boundary` searches.

pub mod boundary;
pub mod figures;
pub mod grid;
pub mod output;
pub mod run;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use teleop_scenario::{PAPER_FIG4, Scenario, ScenarioError};

use boundary::{Boundary, Bracket};
use grid::Grid;
use output::{Bisected, Counts, Row, SweepSummary};
use rayon::prelude::*;
use run::Base;

/// `teleop sweep`.
#[derive(Debug, clap::Args)]
pub struct SweepArgs {
    #[command(subcommand)]
    study: Study,
}

#[derive(Debug, clap::Subcommand)]
enum Study {
    /// Run a grid of set-ups on all cores; write sweep.csv, summary.json and figures into DIR.
    ///
    /// Default grid: controller {proposed, baseline, pd} × passivity {off, tdpa, model} (`model`:
    /// model-mediated, no layer, proposed only) × one-way delay
    /// {0, 5, 10, 25, 50, 100, 250, 500} ms on both bilateral channels × loss {0, 5 %} on both ×
    /// environment {the scenario's own, a 10 kN/m wall}; `--grid` replaces an axis. Each set-up
    /// is the scenario with `--set` overrides (its `sim_args` column reruns it with `teleop sim`).
    /// One the scenario refuses (an unknown controller, a failed condition) is a `refused` row;
    /// a bad grid is refused (exit 2) before anything runs. The csv's error figures are on x1,
    /// delay-aligned: x_m(k−D) − x_s(k) and f_h(k) − f_e(k−D), D the constant delay (jitter
    /// excluded). Exit 0 once the files are written, whatever the set-ups' outcomes.
    Delay(DelayArgs),
    /// Locate, to the tick, the largest one-way delay at which one series still completes.
    ///
    /// Both bilateral channels are delayed by D ticks. D = 0, 1, 2, 4, … until a run fails, then
    /// bisection down to one tick, then the delays `--around` each side of the bracket and two
    /// further out (1.5× and 2× the failing delay) are run: the outcome need not be monotone in
    /// the delay, and any delay that disagrees with the bracket is listed. Prints the delay in
    /// ticks and ms and the safe-stop tick at the first failing delay. Exit 0 when a bracket is
    /// found, 1 when the undelayed run fails or every delay tried completes.
    Boundary(BoundaryArgs),
}

/// What every study starts from.
#[derive(Debug, clap::Args)]
struct BaseArgs {
    /// Scenario file (TOML); default: the paper's Fig. 4 set-up.
    scenario: Option<PathBuf>,
    /// Override a scenario key in every set-up, e.g. `--set run.duration_s=10` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
    /// Worker threads (default: one a core).
    #[arg(long)]
    jobs: Option<usize>,
}

#[derive(Debug, clap::Args)]
struct DelayArgs {
    #[command(flatten)]
    base: BaseArgs,
    /// Output folder (created; sweep.csv, summary.json, plots/).
    #[arg(long)]
    out: PathBuf,
    /// Replace one axis of the grid, e.g. `--grid delay_ms=0,10,50` (repeatable, one key
    /// each). Keys: controller, passivity (names, checked per set-up by the scenario, or `model`
    /// for mediation);
    /// delay_ms, jitter_ms (ms, ≥ 0, rounded to ticks); loss (fraction or percentage: 0.05,
    /// 5%); burst_ticks (≥ 1); stiffness or environment (`own`, or a wall's stiffness in N/m:
    /// 10000 or wall-10000, with scenarios/hard-wall.toml's geometry and damping).
    #[arg(long = "grid", value_name = "KEY=V1,V2,..")]
    grid: Vec<String>,
    /// Skip the figures.
    #[arg(long)]
    no_plots: bool,
    /// Also narrow each series' grid boundary (the last completing and first stopping grid
    /// delays) to one tick by bisection, checking 3 ticks on each side (in summary.json).
    #[arg(long)]
    bisect: bool,
}

#[derive(Debug, clap::Args)]
struct BoundaryArgs {
    #[command(flatten)]
    base: BaseArgs,
    /// The controller (`controller.kind`).
    #[arg(long, default_value = "proposed")]
    controller: String,
    /// The passivity layer (`controller.passivity`).
    #[arg(long, default_value = "off")]
    passivity: String,
    /// The environment: `own`, or a wall's stiffness in N/m.
    #[arg(long, default_value = "own")]
    environment: String,
    /// Fraction of bilateral samples lost (or a percentage, 5%).
    #[arg(long, default_value = "0")]
    loss: String,
    /// Samples one loss takes.
    #[arg(long, default_value = "1")]
    burst_ticks: String,
    /// Delays checked on each side of the bracket, ticks.
    #[arg(long, default_value_t = 5)]
    around: u64,
    /// Also write DIR/boundary.json with every delay tried.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs `teleop sweep …`.
pub fn main(args: SweepArgs) -> Result<ExitCode> {
    match args.study {
        Study::Delay(a) => delay(a),
        Study::Boundary(a) => boundary(a),
    }
}

impl BaseArgs {
    /// The base scenario, refused (exit 2) if it does not parse with the overrides.
    fn load(&self) -> Result<Base, ScenarioError> {
        let (text, origin, dir) = match &self.scenario {
            Some(path) => {
                let text = Scenario::read(path)?;
                let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
                (text, path.display().to_string(), dir)
            }
            None => (
                PAPER_FIG4.to_string(),
                "<embedded paper-fig4>".to_string(),
                PathBuf::from("."),
            ),
        };
        let scenario = Scenario::parse(&text, &origin, &dir, &self.overrides)?;
        Ok(Base {
            name: Scenario::name_of(self.scenario.as_deref()),
            text,
            origin,
            dir,
            overrides: self.overrides.clone(),
            scenario,
        })
    }
}

fn delay(args: DelayArgs) -> Result<ExitCode> {
    // Everything that can be refused is, before the folder exists.
    let grid = Grid::from_specs(&args.grid)?;
    let base = args.base.load()?;
    grid.check(&base.scenario)?;
    let setups = grid.setups(base.scenario.run.period_us);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;

    let started = Instant::now();
    let progress = std::io::stderr().is_terminal();
    let (results, threads) = run::run_all(&base, &setups, args.base.jobs, progress)?;
    let wall_time_s = started.elapsed().as_secs_f64();

    let rows: Vec<Row> = setups
        .iter()
        .zip(&results)
        .map(|(s, r)| Row::new(&base, s, r))
        .collect();
    output::write_csv(&args.out.join("sweep.csv"), &rows)?;
    let drawing = Instant::now();
    if !args.no_plots {
        figures::draw_all(&args.out.join("plots"), &base, &grid, &setups, &results)?;
    }
    let plot_time_s = if args.no_plots {
        0.0
    } else {
        drawing.elapsed().as_secs_f64()
    };
    let counts = Counts::of(&results);
    let mut boundaries = output::grid_boundaries(&setups, &results);
    let bisecting = Instant::now();
    if args.bisect {
        let period_us = base.scenario.run.period_us;
        let most = base.scenario.run.ticks().min(600_000);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(args.base.jobs.unwrap_or(0))
            .build()?;
        pool.install(|| {
            boundaries.par_iter_mut().for_each(|b| {
                if let Some(known) = b.bracket_ticks(period_us) {
                    let found = boundary::refine(&base, &b.series(period_us), known, most, 3);
                    b.bisected = Bisected::of(&found);
                }
            })
        });
    }
    let bisect_time_s = if args.bisect {
        bisecting.elapsed().as_secs_f64()
    } else {
        0.0
    };
    let refusals = output::refusals(&results);
    let summary = SweepSummary {
        scenario: base.name.clone(),
        period_us: base.scenario.run.period_us,
        duration_s: base.scenario.run.duration_s,
        overrides: base.overrides.clone(),
        setups: setups.len(),
        counts,
        boundaries,
        refusals,
        threads,
        wall_time_s,
        plot_time_s,
        bisect_time_s,
        grid,
    };
    output::write_summary(&args.out.join("summary.json"), &summary)?;
    print_summary(&summary, &args.out);
    Ok(ExitCode::SUCCESS)
}

fn print_summary(s: &SweepSummary, out: &Path) {
    let c = &s.counts;
    println!(
        "{} set-ups on {} threads in {:.1} s: {} completed, {} safe-stop, {} refused, {} failed",
        s.setups, s.threads, s.wall_time_s, c.completed, c.safe_stop, c.refused, c.failed
    );
    for b in &s.boundaries {
        let up_to = b
            .completes_up_to_ms
            .map_or("completes at no grid delay".into(), |d| {
                format!("completes up to {d} ms")
            });
        let fails = match (b.first_failing_ms, b.first_failing_outcome) {
            (Some(d), Some(word)) => format!("; {word} at {d} ms"),
            _ => String::new(),
        };
        let again = if b.completes_again_ms.is_empty() {
            String::new()
        } else {
            format!("; completes again at {:?} ms", b.completes_again_ms)
        };
        let bisected = b
            .bisected
            .as_ref()
            .map(|n| {
                format!(
                    "; to the tick: completes at {}, {} at {}{}",
                    n.completes_ticks,
                    n.fails_outcome,
                    n.fails_ticks,
                    n.fails_stop_tick
                        .map(|t| format!(" (stop tick {t})"))
                        .unwrap_or_default()
                )
            })
            .unwrap_or_default();
        println!(
            "  {:<22} {:<14} loss {:<5} {up_to}{fails}{again}{bisected}",
            if b.passivity == "off" {
                b.controller.clone()
            } else {
                format!("{} + {}", b.controller, b.passivity)
            },
            b.environment.label(),
            b.loss,
        );
    }
    for r in &s.refusals {
        println!("refused: {r}");
    }
    println!("sweep folder: {}", out.display());
}

fn boundary(args: BoundaryArgs) -> Result<ExitCode> {
    // The series' values through the grid's parser: the same words, the same refusals.
    let grid = Grid::from_specs(&[
        format!("controller={}", args.controller),
        format!("passivity={}", args.passivity),
        format!("stiffness={}", args.environment),
        format!("loss={}", args.loss),
        format!("burst_ticks={}", args.burst_ticks),
    ])?;
    let base = args.base.load()?;
    let most = base.scenario.run.ticks().min(600_000);
    let series = boundary::series(
        &grid.controller[0],
        &grid.passivity[0],
        grid.environment[0],
        grid.loss[0],
        grid.burst_ticks[0],
    );
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.base.jobs.unwrap_or(0))
        .build()?;
    let found = pool.install(|| boundary::locate(&base, &series, most, args.around));
    if let Some(dir) = &args.out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        let path = dir.join("boundary.json");
        std::fs::write(&path, serde_json::to_string_pretty(&found)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    print_boundary(&found, &base);
    Ok(match found.bracket {
        Bracket::Boundary { .. } => ExitCode::SUCCESS,
        _ => ExitCode::from(1),
    })
}

fn print_boundary(b: &Boundary, base: &Base) {
    let ms = |ticks: u64| ticks as f64 * b.period_us as f64 / 1e3;
    let env = b.series.environment.describe(&base.scenario.environment);
    println!(
        "{}: {} (passivity {}), {env}, loss {}; both bilateral channels delayed by D",
        b.scenario, b.series.controller, b.series.passivity, b.series.loss
    );
    match b.bracket {
        Bracket::Boundary { completes, fails } => {
            println!(
                "boundary: completes at D = {completes} ticks ({} ms)",
                ms(completes)
            );
            let p = b.probe(fails).expect("the failing delay was run");
            println!(
                "          {} at D = {fails} ticks ({} ms){}",
                p.outcome,
                ms(fails),
                p.stop_tick
                    .map(|t| format!(", safe-stop tick {t}"))
                    .unwrap_or_default()
            );
            if let Some(r) = &p.reason {
                println!("          ({r})");
            }
        }
        Bracket::FailsWithoutDelay => println!("no boundary: the undelayed run does not complete"),
        Bracket::CompletesUpTo { ticks } => {
            println!("no boundary: every delay tried up to {ticks} ticks completes")
        }
    }
    let tried: Vec<String> = b
        .probes
        .iter()
        .map(|p| {
            let mark = match p.outcome {
                "completed" => "ok".to_string(),
                "safe-stop" => format!("stop@{}", p.stop_tick.unwrap_or(0)),
                word => word.to_string(),
            };
            format!("{}:{mark}", p.delay_ticks)
        })
        .collect();
    println!("delays tried (ticks:outcome): {}", tried.join(" "));
    if b.disagreeing_ticks.is_empty() {
        println!(
            "monotone around the bracket: every delay tried below completes, every one above fails"
        );
    } else {
        println!(
            "not monotone: these delays disagree with the bracket: {:?} ticks",
            b.disagreeing_ticks
        );
    }
}
