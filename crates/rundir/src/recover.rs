//! Runs cut short: a supervisor killed with SIGKILL writes no `summary.json`, but its run folder
//! keeps `scenario.toml`, the rows of `trace.csv` up to the last flush and the intervals of
//! `latency.hlog` (and `run.mcap` up to its last whole chunk). `recover` writes the summary
//! afterwards from those files, and completes `run.mcap`; the next
//! `teleop run` does it for every stale run it cleans up (`recover_stale_runs`), and
//! `teleop recover RUN_DIR` for one folder.
//!
//! What the files do not hold stays null in the summary (the roles' figures, channel counts,
//! the passivity energies, the comparison with the reference, the pace): the typed `Summary`
//! has an `Option` for each, and recovery leaves it `None`; nothing is made up.

use std::collections::BTreeMap;
use std::fmt;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use base64::Engine;
use base64::engine::general_purpose::STANDARD;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::Deserializer;
use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
use teleop_model::signals::PassivityReport;
use teleop_scenario::{Channel, Scenario};
use teleop_transport::service::remove_run_files;
use teleop_transport::stale;

use crate::mcap_file::{self, Clock};
use teleop_record::latency::{self, Percentiles};
use teleop_record::metrics::RunAccumulator;
use teleop_record::outcome::Outcome;
use teleop_record::summary::{ChannelFigures, Driver, RunFacts, Summary};
use teleop_record::trace::{HEADER, TraceReader};

/// A folder `recover` will not touch, and why (`teleop recover` exits 2 on it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refused {
    /// The folder.
    pub dir: PathBuf,
    /// Why.
    pub reason: String,
}

impl fmt::Display for Refused {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.dir.display(), self.reason)
    }
}

impl std::error::Error for Refused {}

/// What `recover` found and wrote.
#[derive(Debug)]
pub struct Recovered {
    /// The run folder.
    pub dir: PathBuf,
    /// Complete rows of `trace.csv`: the summary's `ticks`.
    pub ticks: u64,
    /// Bytes of a torn last row cut off `trace.csv` (0: none).
    pub torn_bytes: u64,
    /// The messages kept in `run.mcap`, rewritten complete (`None`: no file, or whole already).
    pub mcap_messages: Option<u64>,
    /// What was written to `summary.json`.
    pub summary: Summary,
}

impl Recovered {
    /// The line the next `teleop run` prints for a folder it recovered.
    pub fn announcement(&self) -> String {
        let torn = match self.torn_bytes {
            0 => String::new(),
            b => format!("; cut a torn last row ({b} bytes) off its trace.csv"),
        };
        let mcap = match self.mcap_messages {
            None => String::new(),
            Some(n) => format!("; finished its run.mcap ({n} messages)"),
        };
        format!(
            "teleop: an earlier run was interrupted: {} ({} ticks); wrote its summary.json{torn}{mcap}",
            self.dir.display(),
            self.ticks
        )
    }
}

/// Leaves the run folder in run `run_id`'s iceoryx2 root (once the run's session exists), so
/// that whoever finds the run stale after a crash can write its summary.
pub fn register(run_id: u64, dir: &Path) -> Result<()> {
    stale::record_run_folder(run_id, dir)
        .with_context(|| format!("recording the run folder of run {run_id:016x}"))
}

/// `recover_stale_runs` for run `id` alone, if no node of it is alive: its folder gets its
/// summary, its iceoryx2 files go. Whether it was stale.
pub fn recover_stale_run(id: u64) -> bool {
    if !stale::stale_runs().contains(&id) {
        return false;
    }
    if let Some(dir) = stale::claim_run_folder(id)
        && dir.exists()
    {
        match recover(&dir, Some(id)) {
            Ok(r) => eprintln!("{}", r.announcement()),
            Err(e) => eprintln!(
                "teleop: the run in {} was interrupted; could not write its summary: {e:#}",
                dir.display()
            ),
        }
    }
    remove_run_files(id);
    true
}

/// For every run all of whose processes are dead: writes its folder's summary if it has none
/// (naming the folder on stderr), then removes the run's iceoryx2 files. Called at the start of
/// `teleop run`; returns the folders recovered.
pub fn recover_stale_runs() -> Vec<Recovered> {
    let mut recovered = Vec::new();
    for id in stale::stale_runs() {
        // Claimed first: another supervisor starting now may have found the same run.
        if let Some(dir) = stale::claim_run_folder(id) {
            if !dir.exists() {
                eprintln!(
                    "teleop: an earlier run was interrupted; its folder {} is gone",
                    dir.display()
                );
                remove_run_files(id);
                continue;
            }
            match recover(&dir, Some(id)) {
                Ok(r) => {
                    eprintln!("{}", r.announcement());
                    recovered.push(r);
                }
                // A supervisor killed after its summary was written: nothing was lost.
                Err(e) if e.downcast_ref::<Refused>().is_some() && dir.join(SUMMARY).exists() => {}
                Err(e) => eprintln!(
                    "teleop: an earlier run was interrupted: {}; could not write its summary: {e:#}",
                    dir.display()
                ),
            }
        }
        remove_run_files(id);
    }
    recovered
}

const SUMMARY: &str = "summary.json";

/// Writes `summary.json` for the run folder `dir` of a run whose supervisor died, from its
/// files: `outcome = "interrupted"`, `ticks` the complete rows of `trace.csv`. `run_id`: the
/// run's id, when known (the stale run it was found through). Refuses (`Refused`) a folder that
/// is not a run's, that has a summary, or that a live run is writing to.
pub fn recover(dir: &Path, run_id: Option<u64>) -> Result<Recovered> {
    let refuse = |reason: String| {
        anyhow::Error::new(Refused {
            dir: dir.to_path_buf(),
            reason,
        })
    };
    for file in ["scenario.toml", "trace.csv"] {
        if !dir.join(file).is_file() {
            return Err(refuse(format!("not a run folder (no {file})")));
        }
    }
    if dir.join(SUMMARY).exists() {
        return Err(refuse(format!(
            "already has a {SUMMARY}: the run was not cut short, or was recovered"
        )));
    }
    if let Some(id) = live_run_writing(dir) {
        return Err(refuse(format!(
            "run {id:016x} is still going and writing to it"
        )));
    }
    let scenario = Scenario::load(&dir.join("scenario.toml"), &[]).map_err(|e| {
        refuse(format!(
            "not a run folder: its scenario.toml does not load: {e}"
        ))
    })?;
    let trace_path = dir.join("trace.csv");
    let cut = cut_trace(&trace_path).map_err(|e| match e {
        CutError::NotATrace => refuse("not a run folder: trace.csv is not a teleop trace".into()),
        CutError::Io(e) => anyhow!(e).context(format!("reading {}", trace_path.display())),
    })?;
    let metrics = stream_trace(&trace_path, &scenario)
        .with_context(|| format!("reading {}", trace_path.display()))?;
    let hlog = dir.join("latency.hlog");
    let channels = if hlog.exists() {
        read_latency(&hlog).with_context(|| format!("reading {}", hlog.display()))?
    } else {
        BTreeMap::new()
    };
    let ticks = metrics.rows();
    let mut reason = format!(
        "the supervisor was killed before it wrote its summary (no summary.json); this one was \
         written afterwards from trace.csv ({ticks} complete rows) and latency.hlog, so only \
         what those files hold is filled in"
    );
    if cut.torn_bytes > 0 {
        reason.push_str(&format!(
            "; a torn last row ({} bytes) was cut off trace.csv",
            cut.torn_bytes
        ));
    }
    // Only `teleop run`'s recorder writes a latency log; `teleop sim` writes none.
    let driver = if hlog.exists() {
        Driver::Run
    } else {
        Driver::Sim
    };
    let mut metrics = metrics.finish();
    // Reported by the robots' passivity layers in telemetry, never written to a file.
    metrics.delay.min_observed_energy = None;
    metrics.delay.dissipated_energy = None;
    metrics.delay.drift_at_end = None;
    let outcome = Outcome::Interrupted { ticks };
    let mut summary = Summary::new(&scenario, "", driver, ticks, &outcome, metrics);
    summary.scenario = scenario_name(dir);
    summary.reason = Some(reason);
    // The latency figures are in the log; the counts were kept by the recorder and the roles in
    // memory only.
    summary.channels = channels
        .iter()
        .map(|(&channel, h)| {
            let figures = ChannelFigures {
                latency: Percentiles::of(h),
                received: None,
                lost: None,
                late: None,
                rejected: None,
                foreign: None,
            };
            (channel, figures)
        })
        .collect();
    // The supervisor compares with the reference and measures the pace at the end.
    summary.run = (driver == Driver::Run).then(|| RunFacts {
        run_id: run_id.map(|id| format!("{id:016x}")),
        mode: scenario.run.mode,
        reference: None,
        elapsed_s: None,
        ticks_per_s: None,
    });
    // Before the summary: a folder with a summary is never recovered again.
    let clock = match driver {
        Driver::Sim => Clock::Simulated,
        Driver::Run => Clock::Monotonic,
    };
    let mcap_messages = mcap_file::finish_torn(dir, &scenario, driver.name(), clock)
        .with_context(|| format!("finishing {}", dir.join(mcap_file::FILE).display()))?;
    write_new_summary(dir, &summary)?;
    // A client watching run.json learns that the run is over.
    crate::run_info::conclude(dir, summary.outcome.name())?;
    Ok(Recovered {
        dir: dir.to_path_buf(),
        ticks,
        torn_bytes: cut.torn_bytes,
        mcap_messages,
        summary,
    })
}

/// Writes `summary.json` whole or not at all, and only if no other process has meanwhile (two
/// supervisors, or `teleop recover`, may recover one folder at once): written aside, then
/// linked in, which fails if the name exists.
fn write_new_summary(dir: &Path, summary: &Summary) -> Result<()> {
    let aside = dir.join(format!("{SUMMARY}.{}", std::process::id()));
    std::fs::write(&aside, serde_json::to_string_pretty(summary)?)
        .with_context(|| format!("writing {}", aside.display()))?;
    let linked = std::fs::hard_link(&aside, dir.join(SUMMARY));
    let _ = std::fs::remove_file(&aside);
    match linked {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            Err(anyhow::Error::new(Refused {
                dir: dir.to_path_buf(),
                reason: format!("a {SUMMARY} was written meanwhile by another process"),
            }))
        }
        Err(e) => Err(anyhow!(e).context(format!("writing {}", dir.join(SUMMARY).display()))),
    }
}

/// The run that recorded `dir` as its folder and still has a live node, if any.
fn live_run_writing(dir: &Path) -> Option<u64> {
    let dir = std::fs::canonicalize(dir).ok()?;
    stale::runs_on_disk().into_iter().find(|&id| {
        stale::run_folder(id).and_then(|f| std::fs::canonicalize(f).ok()) == Some(dir.clone())
            && !stale::is_over(id)
    })
}

/// The scenario's name, from a default run folder's name (`<UTC stamp>-<name>`); unknown for a
/// folder named with `--out`.
fn scenario_name(dir: &Path) -> Option<String> {
    let name = dir.file_name()?.to_str()?;
    let (stamp, rest) = (name.get(..16)?, name.get(16..)?);
    let digits = |s: &str| s.bytes().all(|b| b.is_ascii_digit());
    let is_stamp = digits(&stamp[..8]) && &stamp[8..9] == "T" && digits(&stamp[9..15]);
    let is_stamp = is_stamp && &stamp[15..] == "Z";
    let name = rest.strip_prefix('-')?;
    (is_stamp && !name.is_empty()).then(|| name.to_string())
}

/// What `cut_trace` did.
struct Cut {
    torn_bytes: u64,
}

enum CutError {
    NotATrace,
    Io(std::io::Error),
}

impl From<std::io::Error> for CutError {
    fn from(e: std::io::Error) -> Self {
        CutError::Io(e)
    }
}

/// Cuts a torn last row (one without its `'\n'`: the writer was killed within a write) off the
/// trace, so that it holds complete rows only. A trace killed before its header reached the
/// file is given the header: it then reads as a trace of no rows. Changes nothing in a file
/// whose first line is not the trace header.
fn cut_trace(path: &Path) -> Result<Cut, CutError> {
    let mut file = OpenOptions::new().read(true).write(true).open(path)?;
    let len = file.metadata()?.len();
    let complete = end_of_last_line(&mut file, len)?;
    let mut first = Vec::new();
    file.seek(SeekFrom::Start(0))?;
    BufReader::new(&file)
        .take(HEADER.len() as u64 + 1)
        .read_to_end(&mut first)?;
    let header = format!("{HEADER}\n");
    if complete == 0 {
        // All there is is part of a line: it must be the start of the header.
        if !header.as_bytes().starts_with(&first) {
            return Err(CutError::NotATrace);
        }
        file.set_len(0)?;
        file.seek(SeekFrom::Start(0))?;
        file.write_all(header.as_bytes())?;
    } else if !first.starts_with(header.as_bytes()) {
        return Err(CutError::NotATrace);
    } else if complete < len {
        file.set_len(complete)?;
    }
    file.sync_all()?;
    Ok(Cut {
        torn_bytes: len - complete,
    })
}

/// The length of `file`'s first `len` bytes up to and with its last `'\n'` (0: none), read
/// backwards a block at a time: a torn row is short, the file may be gigabytes.
fn end_of_last_line(file: &mut File, len: u64) -> std::io::Result<u64> {
    const BLOCK: u64 = 64 * 1024;
    let mut buf = vec![0; BLOCK as usize];
    let mut end = len;
    while end > 0 {
        let start = end.saturating_sub(BLOCK);
        let block = &mut buf[..(end - start) as usize];
        file.seek(SeekFrom::Start(start))?;
        file.read_exact(block)?;
        if let Some(i) = block.iter().rposition(|&b| b == b'\n') {
            return Ok(start + i as u64 + 1);
        }
        end = start;
    }
    Ok(0)
}

/// The tracking and delay figures of the trace's rows, one row at a time (an hour's trace is
/// 3.6 M rows: it is never held). The passivity reports are not in the trace: the delay figures
/// that come from them are left unknown by `recover`.
fn stream_trace(path: &Path, scenario: &Scenario) -> Result<RunAccumulator> {
    let mut trace = TraceReader::new(BufReader::new(File::open(path)?)).map_err(|e| anyhow!(e))?;
    let mut metrics = RunAccumulator::for_scenario(scenario);
    let none = PassivityReport::default();
    while let Some(row) = trace.next_row() {
        metrics.push(&row.map_err(|e| anyhow!(e))?, &none, &none);
    }
    Ok(metrics)
}

/// Per channel, the sum of its intervals in the interval log, read a line at a time. A last
/// line without its `'\n'` is one the supervisor was killed while writing: left out.
fn read_latency(path: &Path) -> Result<BTreeMap<Channel, Histogram<u64>>> {
    let mut reader = BufReader::new(File::open(path)?);
    let mut deserializer = Deserializer::new();
    let mut channels = BTreeMap::new();
    let mut line = Vec::new();
    let mut line_no = 0;
    loop {
        line.clear();
        if reader.read_until(b'\n', &mut line)? == 0 || line.last() != Some(&b'\n') {
            break;
        }
        line_no += 1;
        let bad = |what: &str| anyhow!("line {line_no}: {what}");
        let Some(entry) = IntervalLogIterator::new(&line).next() else {
            continue; // a comment or the legend
        };
        let LogEntry::Interval(interval) = entry.map_err(|_| bad("not an interval log line"))?
        else {
            continue;
        };
        // Tags are the channels' names; a log of another program's tags is none of ours.
        let Some(channel) = interval.tag().and_then(|t| Channel::from_name(t.as_str())) else {
            return Err(bad("an interval without a channel's tag"));
        };
        let bytes = STANDARD
            .decode(interval.encoded_histogram())
            .map_err(|_| bad("a histogram that is not base64"))?;
        let h: Histogram<u64> = deserializer
            .deserialize(&mut bytes.as_slice())
            .map_err(|e| bad(&format!("a histogram that does not decode: {e:?}")))?;
        channels
            .entry(channel)
            .or_insert_with(latency::histogram)
            .add(&h)
            .map_err(|e| bad(&format!("a histogram out of range: {e:?}")))?;
    }
    Ok(channels)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenario_names_come_from_default_folder_names_only() {
        let name = |s: &str| scenario_name(Path::new(s));
        assert_eq!(
            name("runs/20261216T100249Z-paper-fig4").as_deref(),
            Some("paper-fig4")
        );
        assert_eq!(name("/tmp/run"), None);
        assert_eq!(name("20261216T100249Z-"), None);
        assert_eq!(name("2026121xT100249Z-a"), None);
    }
}
