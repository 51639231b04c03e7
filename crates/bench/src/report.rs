//! What `teleop bench` shows and writes: the terminal table, `summary.json` and the percentile
//! plots (`latency.hlog` is written while the rounds run).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use comfy_table::{Table, presets};
use serde::{Deserialize, Serialize};
use teleop_record::outcome::OutcomeKind;
use teleop_record::summary::{ChannelFigures, Processes};
use teleop_scenario::Channel;

use super::Measured;
use super::payload::Size;
use super::transport::Which;
use teleop_plots::{Series, chart_png_scaled};
use teleop_record::latency::{Percentiles, percentile_curve};

/// One transport at one size.
#[derive(Debug, Clone)]
pub struct Row {
    /// The transport.
    pub which: Which,
    /// The size.
    pub size: Size,
    /// Ping sent → ping arrived.
    pub one_way: Percentiles,
    /// Ping sent → pong arrived.
    pub round_trip: Percentiles,
    /// Pings sent (recorded ones).
    pub sent: u64,
    /// Pings the ponger answered (recorded ones).
    pub answered: u64,
    /// Pongs with stamps out of order.
    pub disorder: u64,
    /// CPU of the pinger's thread, s.
    pub cpu_pinger_s: f64,
    /// CPU of the ponger's thread, s.
    pub cpu_ponger_s: f64,
}

impl Row {
    fn cpu_us_per_sample(&self, cpu_s: f64) -> f64 {
        cpu_s * 1e6 / self.sent.max(1) as f64
    }
}

/// The figures of a run.
pub struct Figures {
    /// Transports × sizes, in report order.
    pub rows: Vec<Row>,
    /// The bare 1 kHz loop's wake-up lateness.
    pub floor: Percentiles,
}

/// A figure of a row, ns.
type Figure = fn(&Row) -> u64;

/// The four figures compared against the best socket baseline.
const RATIOS: [(&str, Figure); 4] = [
    ("one_way_p50", |r| r.one_way.p50_ns),
    ("one_way_p99", |r| r.one_way.p99_ns),
    ("round_trip_p50", |r| r.round_trip.p50_ns),
    ("round_trip_p99", |r| r.round_trip.p99_ns),
];

impl Figures {
    /// The figures of `m`.
    pub fn of(m: &Measured) -> Figures {
        let mut rows = Vec::new();
        let mut floor = Percentiles::default();
        for cell in &m.cells {
            match (cell.which, cell.size) {
                (Some(which), Some(size)) => rows.push(Row {
                    which,
                    size,
                    one_way: Percentiles::of(&m.histograms[cell.one_way_tag]),
                    round_trip: cell
                        .round_trip_tag
                        .map(|t| Percentiles::of(&m.histograms[t]))
                        .unwrap_or_default(),
                    sent: cell.sent,
                    answered: cell.answered,
                    disorder: cell.disorder,
                    cpu_pinger_s: cell.cpu_pinger_ns as f64 / 1e9,
                    cpu_ponger_s: cell.cpu_ponger_ns as f64 / 1e9,
                }),
                _ => floor = Percentiles::of(&m.histograms[cell.one_way_tag]),
            }
        }
        rows.sort_by_key(|r| (r.size, r.which));
        Figures { rows, floor }
    }

    /// The best socket baseline of `figure` at `size`: (value, transport).
    pub fn best_socket(&self, size: Size, figure: Figure) -> Option<(u64, Which)> {
        self.rows
            .iter()
            .filter(|r| r.size == size && r.which.is_socket() && r.sent > 0)
            .map(|r| (figure(r), r.which))
            .min()
    }

    /// `figure` of `row` over the best socket baseline's.
    pub fn ratio(&self, row: &Row, figure: Figure) -> Option<f64> {
        self.best_socket(row.size, figure)
            .filter(|(best, _)| *best > 0)
            .map(|(best, _)| figure(row) as f64 / best as f64)
    }

    /// The terminal table: one row per transport and size, µs.
    pub fn table(&self) -> Table {
        let mut t = Table::new();
        t.load_style(presets::UTF8_FULL_CONDENSED);
        t.set_header(vec![
            "payload",
            "transport",
            "count",
            "one-way p50",
            "p90",
            "p99",
            "p99.9",
            "max",
            "round trip p50",
            "p99",
            "CPU µs/ping pinger",
            "ponger",
            "÷ best socket p50 / p99",
        ]);
        let us = |ns: u64| format!("{:.1}", ns as f64 / 1e3);
        for r in &self.rows {
            let ratio = match (self.ratio(r, RATIOS[0].1), self.ratio(r, RATIOS[1].1)) {
                (Some(a), Some(b)) => format!("{a:.2} / {b:.2}"),
                _ => "-".into(),
            };
            t.add_row(vec![
                r.size.name().to_string(),
                r.which.name().to_string(),
                r.one_way.count.to_string(),
                us(r.one_way.p50_ns),
                us(r.one_way.p90_ns),
                us(r.one_way.p99_ns),
                us(r.one_way.p999_ns),
                us(r.one_way.max_ns),
                us(r.round_trip.p50_ns),
                us(r.round_trip.p99_ns),
                format!("{:.1}", r.cpu_us_per_sample(r.cpu_pinger_s)),
                format!("{:.1}", r.cpu_us_per_sample(r.cpu_ponger_s)),
                ratio,
            ]);
        }
        t
    }

    /// The floor, in one line.
    pub fn floor_line(&self) -> String {
        let us = |ns: u64| format!("{:.1}", ns as f64 / 1e3);
        format!(
            "floor: a bare absolute-deadline loop wakes late by p50 {} / p90 {} / p99 {} / p99.9 {} / max {} µs ({} wake-ups); latencies in µs, one way = ping sent → ping received",
            us(self.floor.p50_ns),
            us(self.floor.p90_ns),
            us(self.floor.p99_ns),
            us(self.floor.p999_ns),
            us(self.floor.max_ns),
            self.floor.count
        )
    }

    /// `summary.json`: `transports` → name → payload → `one_way` / `round_trip` → `p50_ns` …;
    /// `cpu_s`; the ratios; and the run's settings, machine load and floor.
    pub fn summary(&self, m: &Measured) -> Summary {
        let mut transports: BTreeMap<String, BTreeMap<String, TransportEntry>> = BTreeMap::new();
        for r in &self.rows {
            let vs_best_socket = RATIOS
                .iter()
                .map(|&(name, figure)| (name.to_string(), self.ratio(r, figure)))
                .collect();
            let entry = TransportEntry {
                one_way: r.one_way,
                round_trip: r.round_trip,
                cpu_s: PingerPonger {
                    pinger: r.cpu_pinger_s,
                    ponger: r.cpu_ponger_s,
                },
                cpu_us_per_ping: PingerPonger {
                    pinger: r.cpu_us_per_sample(r.cpu_pinger_s),
                    ponger: r.cpu_us_per_sample(r.cpu_ponger_s),
                },
                sent: r.sent,
                answered: r.answered,
                clock_disorder: r.disorder,
                best_socket: self
                    .best_socket(r.size, RATIOS[0].1)
                    .map(|(_, w)| w.name().to_string()),
                vs_best_socket,
                bytes: r.size.bytes(),
            };
            transports
                .entry(r.which.name().to_string())
                .or_default()
                .insert(r.size.name().to_string(), entry);
        }
        let plan = &m.plan;
        Summary {
            run_id: format!("{:016x}", m.run_id),
            settings: Settings {
                seconds_per_cell: plan.per_cell_ns as f64 / 1e9,
                round_ms: plan.round_ns as f64 / 1e6,
                rounds_per_cell: plan.passes(),
                round_order: "shuffled every pass".into(),
                warmup_pings_per_round: super::WARMUP_PINGS,
                rate_hz: match plan.pace {
                    super::Pace::Period(p) => Some(1e9 / p as f64),
                    super::Pace::Unpaced => None,
                },
                pin: plan.cpu,
                spin_us: plan.spin_ns as f64 / 1e3,
                payloads: plan.sizes.iter().map(|s| s.name().to_string()).collect(),
                transports: plan
                    .transports
                    .iter()
                    .map(|w| w.name().to_string())
                    .collect(),
            },
            machine: Machine {
                cpus: std::thread::available_parallelism().map_or(0, |n| n.get()),
                loadavg_before: m.loadavg[0].map(known),
                loadavg_after: m.loadavg[1].map(known),
            },
            elapsed_s: m.elapsed_s,
            peer_process_cpu_s: m.peer_cpu_s,
            floor: Floor {
                wake_late: self.floor,
            },
            transports,
            pipeline: None,
        }
    }
}

/// A figure that is not NaN (what `/proc/loadavg` did not give).
fn known(v: f64) -> Option<f64> {
    (!v.is_nan()).then_some(v)
}

/// `summary.json` of `teleop bench`; it reads back as it was written.
#[derive(Debug, Serialize, Deserialize)]
pub struct Summary {
    /// The run id of the iceoryx2 services, 16 hex digits.
    pub run_id: String,
    /// How the run was planned.
    pub settings: Settings,
    /// The machine and its load around the run.
    pub machine: Machine,
    /// Wall time of the whole run, s.
    pub elapsed_s: f64,
    /// CPU of the whole peer process, set-up included, s (null without a peer process).
    pub peer_process_cpu_s: Option<f64>,
    /// The machine's own floor.
    pub floor: Floor,
    /// Figures by transport name, then by payload name.
    pub transports: BTreeMap<String, BTreeMap<String, TransportEntry>>,
    /// The four-process set's figures (`--pipeline` only; absent otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pipeline: Option<Pipeline>,
}

/// `pipeline`: what `summary.json` says of the four-process run beside the benchmark, from that
/// run's own summary (`pipeline/summary.json`).
#[derive(Debug, Serialize, Deserialize)]
pub struct Pipeline {
    /// The run's folder.
    pub folder: PathBuf,
    /// How it ended.
    pub outcome: OutcomeKind,
    /// Ticks recorded.
    pub ticks: u64,
    /// Per channel latency and counts, as in the run's own summary.
    pub channels: BTreeMap<Channel, ChannelFigures>,
    /// Per process figures, as in the run's own summary.
    pub processes: Processes,
}

/// `settings`: what the run was asked to do.
#[derive(Debug, Serialize, Deserialize)]
pub struct Settings {
    /// Measuring time per transport and payload, s.
    pub seconds_per_cell: f64,
    /// Length of a round, ms.
    pub round_ms: f64,
    /// Rounds every transport and payload gets, count.
    pub rounds_per_cell: u64,
    /// How the rounds are ordered within a pass (text).
    pub round_order: String,
    /// Unrecorded pings at the start of every round, count.
    pub warmup_pings_per_round: u64,
    /// Ping rate, Hz (null when unpaced).
    pub rate_hz: Option<f64>,
    /// CPU both sides are pinned to, index (null when not pinned).
    pub pin: Option<usize>,
    /// How long `iceoryx2-spin` polls before it blocks, µs.
    pub spin_us: f64,
    /// Payload names, smallest first.
    pub payloads: Vec<String>,
    /// Transport names, in report order.
    pub transports: Vec<String>,
}

/// `machine`: where the run ran.
#[derive(Debug, Serialize, Deserialize)]
pub struct Machine {
    /// CPUs available to this process, count (0 if unknown).
    pub cpus: usize,
    /// 1, 5 and 15 minute load averages before the run (null if unreadable).
    pub loadavg_before: [Option<f64>; 3],
    /// 1, 5 and 15 minute load averages after the run (null if unreadable).
    pub loadavg_after: [Option<f64>; 3],
}

/// `floor`: the bare 1 kHz absolute-deadline loop.
#[derive(Debug, Serialize, Deserialize)]
pub struct Floor {
    /// How late it woke, ns.
    pub wake_late: Percentiles,
}

/// One transport at one payload in `summary.json`.
#[derive(Debug, Serialize, Deserialize)]
pub struct TransportEntry {
    /// Ping sent → ping arrived, ns.
    pub one_way: Percentiles,
    /// Ping sent → pong arrived, ns.
    pub round_trip: Percentiles,
    /// CPU of the pinger's and the ponger's thread, s.
    pub cpu_s: PingerPonger,
    /// CPU of the pinger's and the ponger's thread per ping sent, µs.
    pub cpu_us_per_ping: PingerPonger,
    /// Pings sent (recorded ones), count.
    pub sent: u64,
    /// Pings the ponger answered (recorded ones), count.
    pub answered: u64,
    /// Pongs with stamps out of order, count.
    pub clock_disorder: u64,
    /// The socket transport with the lowest one-way p50 at this payload (null if none ran).
    pub best_socket: Option<String>,
    /// Figure over the best socket baseline's, by figure name, ratio (null without a baseline).
    pub vs_best_socket: BTreeMap<String, Option<f64>>,
    /// Message size, bytes.
    pub bytes: usize,
}

/// A figure for each side of a transport, in the unit of the field holding it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct PingerPonger {
    /// The pinger's (this process's) thread.
    pub pinger: f64,
    /// The ponger's thread.
    pub ponger: f64,
}

/// Writes `summary.json`.
pub fn write_summary(dir: &Path, summary: &Summary) -> Result<()> {
    let path = dir.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(summary)?)
        .with_context(|| format!("writing {}", path.display()))
}

/// `plots/latency.png` (one-way) and `plots/round-trip.png`: latency (log) against percentile
/// (log, x = 1/(1-q)), one panel per payload, one line per transport, the floor in each.
pub fn write_plots(dir: &Path, m: &Measured) -> Result<()> {
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots).with_context(|| format!("creating {}", plots.display()))?;
    let floor = m.cells.iter().find(|c| c.which.is_none()).map(|c| Series {
        label: "floor: 1 kHz wake-up lateness".into(),
        points: percentile_curve(&m.histograms[c.one_way_tag]),
    });
    for (file, title, round_trip) in [
        ("latency.png", "one way", false),
        ("round-trip.png", "round trip", true),
    ] {
        let (titles, sets): (Vec<String>, Vec<Vec<Series>>) = m
            .plan
            .sizes
            .iter()
            .map(|&size| {
                let mut series: Vec<Series> = m
                    .cells
                    .iter()
                    .filter(|c| c.size == Some(size))
                    .filter_map(|c| {
                        let tag = if round_trip {
                            c.round_trip_tag?
                        } else {
                            c.one_way_tag
                        };
                        Some(Series {
                            label: c.which?.name().into(),
                            points: percentile_curve(&m.histograms[tag]),
                        })
                    })
                    .filter(|s| !s.points.is_empty())
                    .collect();
                if let Some(f) = &floor {
                    series.push(Series {
                        label: f.label.clone(),
                        points: f.points.clone(),
                    });
                }
                (
                    format!("{title}, {} ({} bytes)", size.name(), size.bytes()),
                    series,
                )
            })
            .unzip();
        let panels: Vec<(&str, &str, Vec<Series>)> = titles
            .iter()
            .zip(sets)
            .map(|(t, s)| (t.as_str(), "latency (µs, log)", s))
            .collect();
        chart_png_scaled(
            &plots.join(file),
            "percentile (x = 1/(1-q): 10 = p90, 100 = p99, 1000 = p99.9)",
            &panels,
            true,
            true,
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use teleop_record::latency::{histogram, record};

    /// 1..=1000 µs, once each.
    fn known() -> hdrhistogram::Histogram<u64> {
        let mut h = histogram();
        for us in 1..=1000u64 {
            record(&mut h, us * 1000);
        }
        h
    }

    fn row(which: Which, p: Percentiles) -> Row {
        Row {
            which,
            size: Size::Bilateral,
            one_way: p,
            round_trip: p,
            sent: p.count,
            answered: p.count,
            disorder: 0,
            cpu_pinger_s: 0.001,
            cpu_ponger_s: 0.002,
        }
    }

    #[test]
    fn the_percentiles_of_a_known_histogram() {
        let p = Percentiles::of(&known());
        // Three significant digits: every value within 0.1 %.
        let near = |got: u64, want: u64| got.abs_diff(want) * 1000 <= want;
        assert_eq!(p.count, 1000);
        assert!(near(p.p50_ns, 500_000), "{p:?}");
        assert!(near(p.p90_ns, 900_000), "{p:?}");
        assert!(near(p.p99_ns, 990_000), "{p:?}");
        assert!(near(p.p999_ns, 999_000), "{p:?}");
        assert!(near(p.max_ns, 1_000_000), "{p:?}");
    }

    #[test]
    fn the_table_reproduces_the_histogram_and_the_ratio() {
        let p = Percentiles::of(&known());
        let half = Percentiles {
            p50_ns: p.p50_ns / 2,
            p99_ns: p.p99_ns / 2,
            ..p
        };
        let figures = Figures {
            rows: vec![
                row(Which::Iceoryx2, half),
                row(Which::Udp, p),
                row(Which::Unix, p),
            ],
            floor: p,
        };
        let text = figures.table().to_string();
        let lines: Vec<&str> = text.lines().filter(|l| l.contains(" udp ")).collect();
        assert_eq!(lines.len(), 1, "{text}");
        let cells: Vec<&str> = lines[0]
            .split(['│', '┆'])
            .map(str::trim)
            .filter(|c| !c.is_empty())
            .collect();
        let us = |ns: u64| format!("{:.1}", ns as f64 / 1e3);
        assert_eq!(
            cells,
            vec![
                "4ch-288B".to_string(),
                "udp".into(),
                "1000".into(),
                us(p.p50_ns),
                us(p.p90_ns),
                us(p.p99_ns),
                us(p.p999_ns),
                us(p.max_ns),
                us(p.p50_ns),
                us(p.p99_ns),
                "1.0".into(),
                "2.0".into(),
                "1.00 / 1.00".into(),
            ]
        );
        assert!(text.contains("0.50 / 0.50"), "{text}");
        let summary_ratio = figures.ratio(&figures.rows[0], RATIOS[0].1).unwrap();
        assert!((summary_ratio - 0.5).abs() < 0.01);
        assert!(
            figures
                .floor_line()
                .contains(&format!("p50 {}", us(p.p50_ns)))
        );
    }

    #[test]
    fn percentiles_read_back_from_json() {
        let p = Percentiles::of(&known());
        let text = serde_json::to_string(&p).unwrap();
        assert_eq!(serde_json::from_str::<Percentiles>(&text).unwrap(), p);
    }
}
