//! Latency histograms: one HdrHistogram per channel (and per process figure), written once a
//! second to an interval log (`latency.hlog`, one tag per channel) that standard HdrHistogram
//! tools read, and summarised as percentiles.

use std::fs::File;
use std::io::Write;
use std::time::Duration;

use anyhow::{Context, Result, anyhow};
use hdrhistogram::Histogram;
use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Highest recordable value: 60 s in ns; larger values saturate.
const MAX_NS: u64 = 60_000_000_000;

/// A fresh histogram of nanoseconds with 3 significant digits.
pub fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, MAX_NS, 3).expect("valid histogram bounds")
}

/// Records `ns` (clamped into the histogram's range).
pub fn record(h: &mut Histogram<u64>, ns: u64) {
    h.saturating_record(ns.clamp(1, MAX_NS));
}

/// The percentiles of a histogram, as `summary.json` (and run.mcap's `/latency`) gives them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
pub struct Percentiles {
    /// Samples recorded.
    pub count: u64,
    /// Median, ns.
    pub p50_ns: u64,
    /// 90th percentile, ns.
    pub p90_ns: u64,
    /// 99th percentile, ns.
    pub p99_ns: u64,
    /// 99.9th percentile, ns.
    pub p999_ns: u64,
    /// Maximum, ns.
    pub max_ns: u64,
}

impl Percentiles {
    /// The percentiles of `h`.
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Percentiles::default();
        }
        Percentiles {
            count: h.len(),
            p50_ns: h.value_at_quantile(0.5),
            p90_ns: h.value_at_quantile(0.9),
            p99_ns: h.value_at_quantile(0.99),
            p999_ns: h.value_at_quantile(0.999),
            max_ns: h.max(),
        }
    }
}

/// `(percentile, latency µs)` points of a histogram, for a percentile plot (x = 1/(1-q)).
pub fn percentile_curve(h: &Histogram<u64>) -> Vec<(f64, f64)> {
    if h.is_empty() {
        return Vec::new();
    }
    h.iter_quantiles(2)
        .map(|v| (v.quantile_iterated_to(), v.value_iterated_to() as f64 / 1e3))
        .filter(|(q, _)| *q < 1.0)
        .map(|(q, us)| (1.0 / (1.0 - q), us))
        .collect()
}

/// A set of tagged histograms written to an interval log every second.
pub struct IntervalLog {
    file: File,
    tags: Vec<String>,
    interval: Vec<Histogram<u64>>,
    total: Vec<Histogram<u64>>,
    serializer: V2DeflateSerializer,
    /// One interval's lines, reused.
    lines: Vec<u8>,
    interval_start: Duration,
    created: std::time::Instant,
}

impl IntervalLog {
    /// Creates `path` with one tag per name.
    pub fn create(path: &std::path::Path, tags: &[&str]) -> Result<Self> {
        let mut file =
            File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut serializer = V2DeflateSerializer::new();
        IntervalLogWriterBuilder::new()
            .add_comment("teleop latency log: one tag per channel, values in ns")
            .with_start_time(std::time::SystemTime::now())
            .begin_log_with(&mut file, &mut serializer)
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(IntervalLog {
            file,
            tags: tags.iter().map(|t| t.to_string()).collect(),
            interval: tags.iter().map(|_| histogram()).collect(),
            total: tags.iter().map(|_| histogram()).collect(),
            serializer,
            lines: Vec::new(),
            interval_start: Duration::ZERO,
            created: std::time::Instant::now(),
        })
    }

    /// Time since the log was created.
    pub fn elapsed(&self) -> Duration {
        self.created.elapsed()
    }

    /// How many tags the log has.
    pub fn tags(&self) -> usize {
        self.tags.len()
    }

    /// Records `ns` under tag `i`.
    pub fn record(&mut self, i: usize, ns: u64) {
        record(&mut self.interval[i], ns);
    }

    /// Tag `i`'s histogram of the interval still open.
    pub fn open_interval(&self, i: usize) -> &Histogram<u64> {
        &self.interval[i]
    }

    /// When the open interval started (time since the log was created).
    pub fn interval_start(&self) -> Duration {
        self.interval_start
    }

    /// The whole run's histogram of tag `i` so far (without the open interval).
    pub fn total(&self, i: usize) -> Histogram<u64> {
        let mut h = self.total[i].clone();
        let _ = h.add(&self.interval[i]);
        h
    }

    /// Writes the interval that ends at `now` (time since the run started) and opens the next.
    /// The interval's lines go to the file in one write, straight from memory, so what was
    /// written survives a crash of the supervisor and ends on a whole line.
    pub fn close_interval(&mut self, now: Duration) -> Result<()> {
        let duration = now.saturating_sub(self.interval_start);
        self.lines.clear();
        // A fresh writer per interval: the header was written once by `create`.
        let mut writer = IntervalLogWriterBuilder::new()
            .begin_log_with(&mut self.lines, &mut self.serializer)
            .context("writing latency.hlog")?;
        for (i, tag) in self.tags.iter().enumerate() {
            let h = &self.interval[i];
            if h.is_empty() {
                continue;
            }
            writer
                .write_histogram(h, self.interval_start, duration, Tag::new(tag))
                .map_err(|e| anyhow!("writing latency.hlog: {e:?}"))?;
        }
        self.file
            .write_all(&self.lines)
            .context("writing latency.hlog")?;
        for (total, h) in self.total.iter_mut().zip(self.interval.iter_mut()) {
            let _ = total.add(&*h);
            h.reset();
        }
        self.interval_start = now;
        self.file.flush().context("flushing latency.hlog")
    }
}
