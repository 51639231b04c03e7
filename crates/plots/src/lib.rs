//! Figures of a run, in the manner of the paper's Figs. 4–5: master and slave on one plot.
//!
//! Text is drawn with an embedded DejaVu Sans, so figures render on machines without fonts.

use std::path::Path;
use std::sync::Once;

use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;

use teleop_record::trace::{ESTIMATES, TraceRow, TraceShape};
use teleop_scenario::Scenario;

const FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");
const SIZE: (u32, u32) = (1000, 520);
/// The line colours, in order (matplotlib's tab10).
pub const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// One line of a chart.
pub struct Series {
    /// Legend text.
    pub label: String,
    /// `(x, y)` points.
    pub points: Vec<(f64, f64)>,
}

impl Series {
    /// A series of `y(row)` against time.
    pub fn over_time(
        label: impl Into<String>,
        rows: &[TraceRow],
        y: impl Fn(&TraceRow) -> f64,
    ) -> Self {
        Series {
            label: label.into(),
            points: rows.iter().map(|r| (r.t, y(r))).collect(),
        }
    }
}

/// Makes the embedded font plotters' `sans-serif` (once).
pub fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is a valid TTF: registration cannot fail at run time.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Draws one chart into `area`.
fn draw<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_x: bool,
    log_y: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let pts = series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let (y0, y1) = if log_y {
        // A log axis needs positive bounds: a margin of a factor instead of a difference.
        let low = series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .filter(|&y| y > 0.0)
            .fold(f64::MAX, f64::min);
        let low = if low == f64::MAX { 1e-3 } else { low };
        (low / 1.3, y1.max(low * 2.0) * 1.3)
    } else {
        let pad = ((y1 - y0) * 0.08).max(1e-9 * y1.abs().max(1.0));
        (y0 - pad, y1 + pad)
    };
    let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
    let err = |e| anyhow!("drawing {title}: {e:?}");
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70);
    macro_rules! finish {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(err)?;
            for (i, s) in series.iter().enumerate() {
                let color = COLORS[i % COLORS.len()];
                chart
                    .draw_series(LineSeries::new(
                        s.points.iter().copied(),
                        color.stroke_width(2),
                    ))
                    .map_err(err)?
                    .label(s.label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .position(SeriesLabelPosition::UpperLeft)
                .draw()
                .map_err(err)?;
        }};
    }
    match (log_x, log_y) {
        (true, false) => finish!(
            builder
                .build_cartesian_2d((x0.max(1e-9)..x1).log_scale(), y0..y1)
                .map_err(err)?
        ),
        (true, true) => finish!(
            builder
                .build_cartesian_2d((x0.max(1e-9)..x1).log_scale(), (y0..y1).log_scale())
                .map_err(err)?
        ),
        (false, true) => finish!(
            builder
                .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
                .map_err(err)?
        ),
        (false, false) => finish!(builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err)?),
    }
    Ok(())
}

/// Writes a PNG with one or more stacked charts: `(title, y label, series)` each.
pub fn chart_png(
    path: &Path,
    x_label: &str,
    panels: &[(&str, &str, Vec<Series>)],
    log_x: bool,
) -> Result<()> {
    chart_png_scaled(path, x_label, panels, log_x, false)
}

/// As `chart_png`, with a logarithmic y axis if `log_y`.
pub fn chart_png_scaled(
    path: &Path,
    x_label: &str,
    panels: &[(&str, &str, Vec<Series>)],
    log_x: bool,
    log_y: bool,
) -> Result<()> {
    register_font();
    let height = SIZE.1 * panels.len() as u32;
    let root = BitMapBackend::new(path, (SIZE.0, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow!("{e:?}"))?;
    for (area, (title, y_label, series)) in root.split_evenly((panels.len(), 1)).iter().zip(panels)
    {
        draw(area, title, x_label, y_label, series, log_x, log_y)?;
    }
    root.present()
        .map_err(|e| anyhow!("{e:?}"))
        .with_context(|| format!("writing {}", path.display()))
}

/// The tracking figures of a run: position and force on x1, errors on each translation axis of
/// the task, estimates against their truths (the planar arm's three `θ`, or a chain's mass per
/// body: `truth_m.len()` of them).
pub fn tracking_figures(
    dir: &Path,
    rows: &[TraceRow],
    shape: TraceShape,
    truth_m: &[f64],
    truth_s: &[f64],
) -> Result<()> {
    let axes = shape.task.min(3);
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    chart_png(
        &dir.join("position-x1.png"),
        "t (s)",
        &[(
            "Position tracking, x1",
            "x1 (m)",
            vec![
                Series::over_time("master x_m", rows, |r| r.x_m[0]),
                Series::over_time("slave x_s", rows, |r| r.x_s[0]),
            ],
        )],
        false,
    )?;
    chart_png(
        &dir.join("force-x1.png"),
        "t (s)",
        &[(
            "Force tracking, x1",
            "force (N)",
            vec![
                Series::over_time("operator f_h", rows, |r| r.f_h[0]),
                Series::over_time("environment f_e", rows, |r| r.f_e[0]),
            ],
        )],
        false,
    )?;
    chart_png(
        &dir.join("errors.png"),
        "t (s)",
        &[
            (
                "Position error x_m - x_s",
                "error (mm)",
                (0..axes)
                    .map(|i| {
                        Series::over_time(format!("x{}", i + 1), rows, move |r| {
                            1e3 * (r.x_m[i] - r.x_s[i])
                        })
                    })
                    .collect(),
            ),
            (
                "Force error f_h - f_e",
                "error (N)",
                (0..axes)
                    .map(|i| {
                        Series::over_time(format!("x{}", i + 1), rows, move |r| r.f_h[i] - r.f_e[i])
                    })
                    .collect(),
            ),
        ],
        false,
    )?;
    let symbol = if shape.joints == 0 { "θ" } else { "m" };
    let estimate = |side: &str, get: fn(&TraceRow) -> [f64; ESTIMATES], truth: &[f64]| {
        let mut series: Vec<Series> = (0..truth.len())
            .map(|j| {
                Series::over_time(
                    format!("{side} estimate {symbol}{}", j + 1),
                    rows,
                    move |r| get(r)[j],
                )
            })
            .collect();
        let (t0, t1) = (
            rows.first().map_or(0.0, |r| r.t),
            rows.last().map_or(1.0, |r| r.t),
        );
        series.extend(truth.iter().enumerate().map(|(j, &value)| Series {
            label: format!("true {symbol}{}", j + 1),
            points: vec![(t0, value), (t1, value)],
        }));
        series
    };
    chart_png(
        &dir.join("estimates.png"),
        "t (s)",
        &[
            (
                "Master parameter estimates",
                if shape.joints == 0 { "θ" } else { "mass (kg)" },
                estimate("master", |r| r.theta_m, truth_m),
            ),
            (
                "Slave parameter estimates",
                if shape.joints == 0 { "θ" } else { "mass (kg)" },
                estimate("slave", |r| r.theta_s, truth_s),
            ),
        ],
        false,
    )
}

/// Draws the tracking figures into `plots/`.
pub fn write_plots(dir: &Path, scenario: &Scenario, rows: &[TraceRow]) -> Result<()> {
    tracking_figures(
        &dir.join("plots"),
        rows,
        TraceShape::of(scenario),
        &scenario.master.true_estimates(),
        &scenario.slave.true_estimates(),
    )
}

/// Draws `plots/latency.png`: each channel's latency at the subscriber against the percentile,
/// log on both axes so that the median and the millisecond tail share one picture.
pub fn write_latency_figure(dir: &Path, curves: Vec<(String, Vec<(f64, f64)>)>) -> Result<()> {
    let series: Vec<Series> = curves
        .into_iter()
        .filter(|(_, points)| !points.is_empty())
        .map(|(label, points)| Series { label, points })
        .collect();
    if series.is_empty() {
        return Ok(());
    }
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("creating {}", plots.display()))?;
    chart_png_scaled(
        &plots.join("latency.png"),
        "percentile (x = 1/(1-q): 10 = p90, 100 = p99, 1000 = p99.9)",
        &[("Channel latency at the subscriber", "latency (µs)", series)],
        true,
        true,
    )
}
