//! The study's figures, each as PNG and SVG: the tracking and feel figures against the delay (one figure a
//! condition — environment, loss, jitter, burst — one line a controller and passivity layer), and
//! the stability region (delay × environment cells, completed or safe stop; one panel a controller).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::grid::{Environment, Grid, SetUp};
use super::run::{Base, Ran};
use teleop_plots::{COLORS, register_font};

/// A figure drawn on any backend, so that one drawing gives the PNG and the SVG.
trait Figure {
    /// Pixels.
    fn size(&self) -> (u32, u32);
    /// Draws onto `root` (white already).
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static;
}

/// Writes `stem.png` and `stem.svg`.
fn save(stem: &Path, figure: &impl Figure) -> Result<Vec<PathBuf>> {
    register_font();
    let (png, svg) = (stem.with_extension("png"), stem.with_extension("svg"));
    {
        let root = BitMapBackend::new(&png, figure.size()).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
        figure.draw(&root)?;
        root.present()
            .map_err(|e| anyhow!("{e:?}"))
            .with_context(|| format!("writing {}", png.display()))?;
    }
    {
        let root = SVGBackend::new(&svg, figure.size()).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
        figure.draw(&root)?;
        root.present()
            .map_err(|e| anyhow!("{e:?}"))
            .with_context(|| format!("writing {}", svg.display()))?;
    }
    Ok(vec![png, svg])
}

fn err<E: std::fmt::Debug>(what: &str) -> impl Fn(E) -> anyhow::Error + '_ {
    move |e| anyhow!("drawing {what}: {e:?}")
}

/// One controller's line: per grid delay, the five figures of a completed run (NaN where a run
/// has none: no contact, no motion), or `None`
/// (a safe stop or refusal: the line breaks there, since a stopped run's errors are over a
/// different stretch of time and would mislead).
struct Line {
    label: String,
    color: RGBColor,
    /// Solid for a controller alone; dashes (length, gap, px) for a passivity layer, short ones
    /// for mediation.
    dash: Option<(u32, u32)>,
    points: Vec<(f64, Option<[f64; 5]>)>,
}

struct TrackingFigure {
    title: String,
    /// Where 0 ms is drawn on the log axis.
    zero_at: f64,
    x_range: (f64, f64),
    lines: Vec<Line>,
}

/// Legend entries a row, and a row's height in pixels.
const LEGEND_COLUMNS: usize = 3;
const LEGEND_ROW: u32 = 26;

/// The three panels: which figure, its title, its y label.
const TRACKING_PANELS: [(&str, &str); 5] = [
    (
        "Position error RMS, x_m(k−D) − x_s(k), x1",
        "position error RMS (mm)",
    ),
    (
        "Force error RMS, f_h(k) − f_e(k−D), x1",
        "force error RMS (N)",
    ),
    ("Peak contact force max |f_e|", "peak force (N)"),
    (
        "Follow ratio, span of x_s / span of x_m, x1 (1 is best)",
        "follow ratio",
    ),
    (
        "Felt-force error, −f_m(k) against f_e(k+s), best s, x1 (0 is best)",
        "felt-force error",
    ),
];

impl Figure for TrackingFigure {
    fn size(&self) -> (u32, u32) {
        (
            1000,
            50 + self.legend_height() + 420 * TRACKING_PANELS.len() as u32,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let body = root
            .titled(&self.title, ("sans-serif", 24))
            .map_err(err("the title"))?;
        // One legend for the panels, above them: inside a panel it would hide points.
        let (legend, body) = body.split_vertically(self.legend_height());
        self.legend(&legend)?;
        let panels = body.split_evenly((TRACKING_PANELS.len(), 1));
        for (metric, (area, (title, y_label))) in panels.iter().zip(TRACKING_PANELS).enumerate() {
            self.panel(area, metric, title, y_label)?;
        }
        Ok(())
    }
}

impl TrackingFigure {
    fn legend_height(&self) -> u32 {
        8 + LEGEND_ROW * self.lines.len().div_ceil(LEGEND_COLUMNS) as u32
    }

    /// The lines' samples and labels side by side.
    fn legend<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let font = ("sans-serif", 15).into_font();
        let step = (area.dim_in_pixel().0 as i32 - 80) / LEGEND_COLUMNS as i32;
        for (i, line) in self.lines.iter().enumerate() {
            let (column, row) = ((i % LEGEND_COLUMNS) as i32, (i / LEGEND_COLUMNS) as i32);
            let (x, y) = (
                90 + column * step,
                (row * LEGEND_ROW as i32) + LEGEND_ROW as i32 / 2,
            );
            let style = line.color.stroke_width(2);
            if let Some((on, gap)) = line.dash {
                let (on, gap) = (on as i32, gap as i32);
                let mut at = 0;
                while at < 31 {
                    area.draw(&PathElement::new(
                        vec![(x + at, y), (x + (at + on).min(31), y)],
                        style,
                    ))
                    .map_err(err("the legend"))?;
                    at += on + gap;
                }
            } else {
                area.draw(&PathElement::new(vec![(x, y), (x + 31, y)], style))
                    .map_err(err("the legend"))?;
            }
            let marker = if line.dash.is_some() {
                line.color.stroke_width(2)
            } else {
                line.color.filled()
            };
            area.draw(&Circle::new((x + 15, y), 4, marker))
                .map_err(err("the legend"))?;
            area.draw(&Text::new(
                line.label.clone(),
                (x + 38, y),
                font.clone()
                    .color(&BLACK)
                    .pos(Pos::new(HPos::Left, VPos::Center)),
            ))
            .map_err(err("the legend"))?;
        }
        Ok(())
    }

    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        metric: usize,
        title: &str,
        y_label: &str,
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let y_max = self
            .lines
            .iter()
            .flat_map(|l| l.points.iter().filter_map(|(_, v)| v.map(|v| v[metric])))
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max);
        let y_max = if y_max > 0.0 { y_max * 1.1 } else { 1.0 };
        let (x0, x1) = self.x_range;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(46)
            .y_label_area_size(72)
            .build_cartesian_2d((x0..x1).log_scale(), 0.0..y_max)
            .map_err(err(title))?;
        let zero_note = format!(
            "one-way delay, both channels (ms, log scale; 0 ms drawn at {} ms)",
            self.zero_at
        );
        chart
            .configure_mesh()
            .x_desc(zero_note)
            .y_desc(y_label)
            .label_style(("sans-serif", 14))
            .x_labels(20)
            .x_label_formatter(&|x| one_two_five(*x))
            .draw()
            .map_err(err(title))?;
        for line in &self.lines {
            let style = line.color.stroke_width(2);
            for segment in segments(&line.points, metric) {
                if let Some((on, gap)) = line.dash {
                    chart
                        .draw_series(DashedLineSeries::new(segment.clone(), on, gap, style))
                        .map_err(err(title))?;
                } else {
                    chart
                        .draw_series(LineSeries::new(segment.clone(), style))
                        .map_err(err(title))?;
                }
                // Hollow markers for the passivity variants, filled for the controllers alone.
                let marker = if line.dash.is_some() {
                    line.color.stroke_width(2)
                } else {
                    line.color.filled()
                };
                chart
                    .draw_series(segment.iter().map(|&p| Circle::new(p, 4, marker)))
                    .map_err(err(title))?;
            }
        }
        Ok(())
    }
}

/// `x`'s text if it is 1, 2 or 5 times a power of ten, else nothing: the log axis gets a grid
/// line at every key point but a label only where there is room for one.
fn one_two_five(x: f64) -> String {
    let mantissa = x / 10f64.powf(x.log10().floor());
    if [1.0, 2.0, 5.0, 10.0]
        .iter()
        .any(|m| (mantissa - m).abs() < 1e-6)
    {
        format!("{x}")
    } else {
        String::new()
    }
}

/// The runs of consecutive completed points of one metric.
fn segments(points: &[(f64, Option<[f64; 5]>)], metric: usize) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for &(x, v) in points {
        match v.map(|v| v[metric]).filter(|v| v.is_finite()) {
            Some(y) => out.last_mut().expect("never empty").push((x, y)),
            None => out.push(Vec::new()),
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// One cell of the stability region.
#[derive(Clone)]
struct Cell {
    outcome: &'static str,
    /// The stop's time, s.
    stop_s: Option<f64>,
}

struct StabilityFigure {
    title: String,
    /// Column labels (delays, ms).
    delays: Vec<String>,
    /// Row labels (environments, stiffest at the top).
    environments: Vec<String>,
    /// Per controller and passivity: its title and cells `[environment][delay]`, with rows and
    /// columns of panels.
    panels: Vec<(String, Vec<Vec<Cell>>)>,
    columns: usize,
}

impl Figure for StabilityFigure {
    fn size(&self) -> (u32, u32) {
        let rows = self.panels.len().div_ceil(self.columns) as u32;
        let panel_h = 130 + 56 * self.environments.len() as u32;
        ((640 * self.columns as u32).max(760), 96 + rows * panel_h)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let body = root
            .titled(&self.title, ("sans-serif", 22))
            .map_err(err("the title"))?;
        let (key, body) = body.split_vertically(26);
        let (width, _) = key.dim_in_pixel();
        key.draw(&Text::new(
            "green: completed   red: safe stop, at the time shown   grey: refused by the scenario",
            (width as i32 / 2, 12),
            ("sans-serif", 15)
                .into_font()
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center)),
        ))
        .map_err(err("the key"))?;
        let rows = self.panels.len().div_ceil(self.columns);
        for (area, (title, cells)) in body
            .split_evenly((rows, self.columns))
            .iter()
            .zip(&self.panels)
        {
            self.panel(area, title, cells)?;
        }
        Ok(())
    }
}

impl StabilityFigure {
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        title: &str,
        cells: &[Vec<Cell>],
    ) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        let (nx, ny) = (self.delays.len() as i32, self.environments.len() as i32);
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(44)
            .y_label_area_size(175)
            .build_cartesian_2d((0..nx - 1).into_segmented(), (0..ny - 1).into_segmented())
            .map_err(err(title))?;
        let label = |labels: &[String], v: &SegmentValue<i32>| match v {
            SegmentValue::CenterOf(i) => labels.get(*i as usize).cloned().unwrap_or_default(),
            _ => String::new(),
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(self.delays.len())
            .y_labels(self.environments.len())
            .x_label_formatter(&|v| label(&self.delays, v))
            .y_label_formatter(&|v| label(&self.environments, v))
            .x_desc("one-way delay (ms)")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(err(title))?;
        for (j, row) in cells.iter().enumerate() {
            for (i, cell) in row.iter().enumerate() {
                let (i, j) = (i as i32, j as i32);
                let (fill, ink) = match cell.outcome {
                    "completed" => (RGBColor(140, 200, 130), BLACK),
                    "safe-stop" => (RGBColor(225, 100, 90), BLACK),
                    "refused" => (RGBColor(215, 215, 215), RGBColor(90, 90, 90)),
                    _ => (RGBColor(60, 60, 60), WHITE),
                };
                let corners = [
                    (SegmentValue::Exact(i), SegmentValue::Exact(j)),
                    (SegmentValue::Exact(i + 1), SegmentValue::Exact(j + 1)),
                ];
                chart
                    .draw_series([
                        Rectangle::new(corners.clone(), fill.filled()),
                        Rectangle::new(corners, WHITE.stroke_width(2)),
                    ])
                    .map_err(err(title))?;
                let text = match (cell.outcome, cell.stop_s) {
                    ("completed", _) => String::new(),
                    (_, Some(s)) => format!("{s:.1} s"),
                    (word, None) => word.to_string(),
                };
                let style = ("sans-serif", 13)
                    .into_font()
                    .color(&ink)
                    .pos(Pos::new(HPos::Center, VPos::Center));
                chart
                    .draw_series(std::iter::once(Text::new(
                        text,
                        (SegmentValue::CenterOf(i), SegmentValue::CenterOf(j)),
                        style,
                    )))
                    .map_err(err(title))?;
            }
        }
        Ok(())
    }
}

/// A loss as a percentage for titles and file names: `0`, `5`, `2.5`.
fn percent(loss: f64) -> String {
    let p = (loss * 1e6).round() / 1e4;
    format!("{p}")
}

/// The conditions of one figure: what the set-up's figure is keyed by, beyond its delay and
/// controller; `with_environment` for the tracking figures (the stability figure has the
/// environment as an axis).
fn condition(s: &SetUp, with_environment: bool) -> (Option<String>, u64, u32, u64) {
    (
        with_environment.then(|| s.environment.label()),
        (s.loss * 1e9).round() as u64,
        s.burst_ticks,
        s.jitter_ticks,
    )
}

/// The figure's name and title parts for `s`'s condition, naming only the axes the grid varies.
fn condition_words(grid: &Grid, s: &SetUp) -> (String, String) {
    let (mut name, mut title) = (
        format!("loss{}", percent(s.loss)),
        format!("loss {} %", percent(s.loss)),
    );
    if grid.burst_ticks.len() > 1 {
        name += &format!("-burst{}", s.burst_ticks);
        title += &format!(", bursts of {} ticks", s.burst_ticks);
    }
    if grid.jitter_ms.len() > 1 {
        name += &format!("-jitter{}ms", s.jitter_ms);
        title += &format!(", jitter {} ms", s.jitter_ms);
    }
    (name, title)
}

/// Draws every figure of the study into `dir`; returns the files written.
pub fn draw_all(
    dir: &Path,
    base: &Base,
    grid: &Grid,
    setups: &[SetUp],
    results: &[Ran],
) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let own = &base.scenario.environment;
    let positive = grid.delay_ms.iter().copied().filter(|&d| d > 0.0);
    let (smallest, largest) =
        positive.fold((f64::MAX, 0.0_f64), |(lo, hi), d| (lo.min(d), hi.max(d)));
    // 0 ms has no place on a log axis: draw it half the smallest delay further left.
    let zero_at = if smallest == f64::MAX {
        1.0
    } else {
        smallest / 2.0
    };
    let x_range = (zero_at / 1.5, largest.max(zero_at) * 1.5);
    let x_of = |d: f64| if d > 0.0 { d } else { zero_at };
    let label_of = |s: &SetUp| s.controller_label();

    let mut written = Vec::new();
    // Tracking figures: one a condition, in the grid's order of first appearance.
    let mut conditions: Vec<(Option<String>, u64, u32, u64)> = Vec::new();
    for s in setups {
        let c = condition(s, true);
        if !conditions.contains(&c) {
            conditions.push(c);
        }
    }
    for c in &conditions {
        let members: Vec<(&SetUp, &Ran)> = setups
            .iter()
            .zip(results)
            .filter(|(s, _)| condition(s, true) == *c)
            .collect();
        let first = members[0].0;
        let mut lines: Vec<Line> = Vec::new();
        for (s, ran) in &members {
            let label = label_of(s);
            let value = match ran {
                Ran::Ran { metrics: m, .. } if ran.completed() => Some([
                    m.position_error_rms_aligned[0] * 1e3,
                    m.force_error_rms_aligned[0],
                    m.peak_contact_force,
                    m.feel.follow_ratio[0].unwrap_or(f64::NAN),
                    m.feel.felt_force_error[0].unwrap_or(f64::NAN),
                ]),
                _ => None,
            };
            if lines.last().is_none_or(|l| l.label != label) {
                let ci = grid
                    .controller
                    .iter()
                    .position(|k| *k == s.controller)
                    .unwrap_or(0);
                lines.push(Line {
                    label: label.clone(),
                    color: COLORS[ci % COLORS.len()],
                    dash: match s.passivity.as_str() {
                        "off" => None,
                        crate::grid::MEDIATION => Some((3, 4)),
                        _ => Some((9, 5)),
                    },
                    points: Vec::new(),
                });
            }
            lines
                .last_mut()
                .expect("pushed above")
                .points
                .push((x_of(s.delay_ms), value));
        }
        // A line with no completed run at all says so in its label.
        for line in &mut lines {
            let runs: Vec<&Ran> = members
                .iter()
                .filter(|(s, _)| label_of(s) == line.label)
                .map(|(_, r)| *r)
                .collect();
            if runs.iter().all(|r| matches!(r, Ran::Refused(_))) {
                line.label += " (refused)";
            } else if line.points.iter().all(|(_, v)| v.is_none()) {
                line.label += " (none completed)";
            }
        }
        let (name, words) = condition_words(grid, first);
        let figure = TrackingFigure {
            title: format!(
                "{}: {}, {words}",
                base.name,
                first.environment.describe(own)
            ),
            zero_at,
            x_range,
            lines,
        };
        let stem = dir.join(format!("tracking-{}-{name}", first.environment.label()));
        written.extend(save(&stem, &figure)?);
    }

    // Stability regions: one a condition without the environment.
    let mut environments: Vec<Environment> = grid.environment.clone();
    environments.sort_by(|a, b| a.stiffness(own).total_cmp(&b.stiffness(own)));
    let mut conditions: Vec<(Option<String>, u64, u32, u64)> = Vec::new();
    for s in setups {
        let c = condition(s, false);
        if !conditions.contains(&c) {
            conditions.push(c);
        }
    }
    let period_s = base.scenario.run.period_s();
    for c in &conditions {
        let members: Vec<(&SetUp, &Ran)> = setups
            .iter()
            .zip(results)
            .filter(|(s, _)| condition(s, false) == *c)
            .collect();
        let first = members[0].0;
        let mut panels = Vec::new();
        for controller in &grid.controller {
            for passivity in &grid.passivity {
                let cells = environments
                    .iter()
                    .map(|env| {
                        grid.delay_ms
                            .iter()
                            .map(|&d| {
                                members
                                    .iter()
                                    .find(|(s, _)| {
                                        s.controller == *controller
                                            && s.passivity == *passivity
                                            && s.environment == *env
                                            && s.delay_ms == d
                                    })
                                    .map(|(_, ran)| Cell {
                                        outcome: ran.word(),
                                        stop_s: ran.stop_tick().map(|t| t as f64 * period_s),
                                    })
                                    .unwrap_or(Cell {
                                        outcome: "refused",
                                        stop_s: None,
                                    })
                            })
                            .collect()
                    })
                    .collect();
                let title = match passivity.as_str() {
                    crate::grid::MEDIATION => format!("{controller}, mediation (no layer)"),
                    _ => format!("{controller}, passivity {passivity}"),
                };
                panels.push((title, cells));
            }
        }
        let (name, words) = condition_words(grid, first);
        let figure = StabilityFigure {
            title: format!("{}: stability region, {words}", base.name),
            delays: grid.delay_ms.iter().map(|d| format!("{d}")).collect(),
            environments: environments.iter().map(|e| e.describe(own)).collect(),
            panels,
            columns: grid.passivity.len(),
        };
        written.extend(save(&dir.join(format!("stability-{name}")), &figure)?);
    }
    Ok(written)
}
