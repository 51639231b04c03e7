//! `run.mcap`: a run for Foxglove and Lichtblick. One topic per channel of the topology, one JSON
//! message per sample with a JSON Schema derived from its payload type, a `/tracking` topic of the
//! trace's errors, a `/latency` topic once a second and the resolved scenario as metadata; both
//! drivers (the supervisor's recorder and `teleop sim`) write it through this one module.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom};
use std::path::Path;

use anyhow::{Context, Result};
use mcap::io::MessageReader;
use mcap::records::{MessageHeader, Metadata};
use mcap::sans_io::LinearReaderOptions;
use mcap::{Compression, WriteOptions, Writer};
use schemars::generate::SchemaSettings;
use schemars::{JsonSchema, Schema};
use serde::Serialize;
use teleop_scenario::topology::{CHANNELS, Carries};
use teleop_scenario::{Channel, Process, Scenario};
use teleop_transport::payload::{
    BilateralSample, ForceSample, Header, KinematicsSample, Payload, TelemetrySample,
};

use crate::sim::Tick;
use crate::supervisor::latency::Percentiles;
use crate::trace::TraceRow;

/// The file's name in the run folder.
pub const FILE: &str = "run.mcap";

/// A chunk ends once it holds this much JSON (about a quarter of a second at 1 kHz), and at every
/// `flush` (once a second): a writer killed mid-run loses at most the chunk it had open.
const CHUNK_BYTES: u64 = 256 * 1024;

/// The topic of the trace's tracking errors.
pub const TRACKING_TOPIC: &str = "/tracking";
/// The topic of the channels' latency percentiles, once a second.
pub const LATENCY_TOPIC: &str = "/latency";

/// What `log_time` and `publish_time` mean in a file: stored as metadata `clock`.
#[derive(Debug, Clone, Copy)]
pub enum Clock {
    /// `teleop run`/`site`: CLOCK_MONOTONIC ns, receipt at the recorder and the sender's stamp.
    Monotonic,
    /// `teleop sim`: the simulated time `tick × period` for both.
    Simulated,
}

/// The position and force tracking errors of one trace row (`x_m − x_s`, `f_h − f_e`): the
/// paper's error figures, which a plot panel cannot subtract across topics by itself.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
pub struct TrackingSample {
    /// Tick `k`.
    pub tick: u64,
    /// Run time `k T`, s.
    pub t: f64,
    /// Position error `x_m − x_s`, m.
    pub position_error: [f64; 2],
    /// Force error `f_h − f_e`, N.
    pub force_error: [f64; 2],
}

impl From<&TraceRow> for TrackingSample {
    fn from(r: &TraceRow) -> Self {
        TrackingSample {
            tick: r.tick,
            t: r.t,
            position_error: [r.x_m[0] - r.x_s[0], r.x_m[1] - r.x_s[1]],
            force_error: [r.f_h[0] - r.f_e[0], r.f_h[1] - r.f_e[1]],
        }
    }
}

/// Each channel's latency at its subscriber over one second of the run.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct LatencySecond {
    /// Start of the second, s since the recorder started.
    pub from_s: f64,
    /// End of the second, s since the recorder started.
    pub to_s: f64,
    /// Per channel, in the topology's order.
    pub channels: Vec<ChannelLatency>,
}

/// One channel's latency percentiles over a second.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct ChannelLatency {
    /// The channel, e.g. `master/to-slave`.
    pub channel: &'static str,
    /// Its percentiles, ns.
    #[serde(flatten)]
    pub latency: Percentiles,
}

/// An open `run.mcap`.
pub struct McapFile {
    writer: Writer<BufWriter<File>>,
    /// The MCAP channel id of each channel, in `Channel::ALL` order.
    topics: [u16; CHANNELS.len()],
    tracking: u16,
    latency: u16,
    /// Message sequence numbers of `/tracking` and `/latency`.
    sequence: [u32; 2],
    /// One message's JSON, reused.
    json: Vec<u8>,
}

/// `T`'s JSON Schema, subschemas inlined (a plot panel resolves no `$ref`), and its name:
/// `teleop::` and the type's, as the payloads' iceoryx2 `type_name`s are.
fn schema_of<T: JsonSchema>() -> (String, Schema) {
    let schema = SchemaSettings::draft2020_12()
        .with(|s| s.inline_subschemas = true)
        .into_generator()
        .into_root_schema_for::<T>();
    (format!("teleop::{}", T::schema_name()), schema)
}

/// The schema of the payload a channel carries.
fn payload_schema(carries: Carries) -> (String, Schema) {
    match carries {
        Carries::Kinematics => schema_of::<KinematicsSample>(),
        Carries::Force => schema_of::<ForceSample>(),
        Carries::Bilateral => schema_of::<BilateralSample>(),
        Carries::Telemetry => schema_of::<TelemetrySample>(),
    }
}

impl McapFile {
    /// Creates `dir/run.mcap` for `scenario`, run by `driver` (`run`, `sim`, `site master`, ..).
    pub fn create(dir: &Path, scenario: &Scenario, driver: &str, clock: Clock) -> Result<Self> {
        Self::create_at(&dir.join(FILE), scenario, driver, clock)
    }

    fn create_at(path: &Path, scenario: &Scenario, driver: &str, clock: Clock) -> Result<Self> {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let options = WriteOptions::new()
            .compression(Some(Compression::Lz4))
            .chunk_size(Some(CHUNK_BYTES));
        let mut writer = options
            .create(BufWriter::new(file))
            .with_context(|| format!("writing {}", path.display()))?;
        let mut add = |topic: &str, (name, schema): (String, Schema)| -> Result<u16> {
            let bytes = serde_json::to_vec(&schema)?;
            let id = writer.add_schema(&name, "jsonschema", &bytes)?;
            Ok(writer.add_channel(id, topic, "json", &BTreeMap::new())?)
        };
        let mut topics = [0; CHANNELS.len()];
        for spec in &CHANNELS {
            let topic = format!("/{}", spec.name);
            topics[spec.channel.index()] = add(&topic, payload_schema(spec.carries))?;
        }
        let tracking = add(TRACKING_TOPIC, schema_of::<TrackingSample>())?;
        let latency = add(LATENCY_TOPIC, schema_of::<LatencySecond>())?;
        let (log_time, publish_time) = match clock {
            Clock::Monotonic => (
                "CLOCK_MONOTONIC ns: the sample's receipt at the supervisor's recorder",
                "CLOCK_MONOTONIC ns: the sender's stamp (header.publish_ns)",
            ),
            Clock::Simulated => (
                "simulated time, ns: tick × period (teleop sim has no transport)",
                "simulated time, ns: tick × period (teleop sim has no transport)",
            ),
        };
        let metadata = [
            (
                "scenario",
                vec![("toml", scenario.to_toml()), ("driver", driver.to_string())],
            ),
            (
                "clock",
                vec![
                    ("log_time", log_time.to_string()),
                    ("publish_time", publish_time.to_string()),
                ],
            ),
        ];
        for (name, entries) in metadata {
            let metadata = entries
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect();
            writer.write_metadata(&Metadata {
                name: name.to_string(),
                metadata,
            })?;
        }
        Ok(McapFile {
            writer,
            topics,
            tracking,
            latency,
            sequence: [0; 2],
            json: Vec::with_capacity(1024),
        })
    }

    /// One sample of `channel`, received at `log_time` (ns).
    pub fn sample<T: Payload + Serialize>(
        &mut self,
        channel: Channel,
        sample: &T,
        log_time: u64,
    ) -> Result<()> {
        let header = MessageHeader {
            channel_id: self.topics[channel.index()],
            // The sender's own sequence number (it starts again when a role is restarted).
            sequence: sample.header().seq as u32,
            log_time,
            publish_time: sample.header().publish_ns,
        };
        self.write(header, sample)
    }

    /// One tick of `teleop sim`: each channel's sample as its role published it (before any
    /// link's delay or loss), stamped with the simulated time, and the row's tracking errors.
    pub fn tick(&mut self, tick: &Tick) -> Result<()> {
        let k = tick.row.tick;
        let ns = (tick.row.t * 1e9).round() as u64;
        let header = |flags| Header {
            tick: k,
            seq: k,
            publish_ns: ns,
            flags,
            ..Header::default()
        };
        for spec in &CHANNELS {
            let (c, robot) = (spec.channel, spec.producer.robot_index().unwrap_or(0));
            match spec.carries {
                Carries::Kinematics => {
                    let mut s = KinematicsSample::from(tick.tips[robot]);
                    s.header = header(0);
                    self.sample(c, &s, ns)?;
                }
                Carries::Force => {
                    let f = match spec.producer {
                        Process::Operator => tick.forces[0],
                        _ => tick.forces[1],
                    };
                    let s = ForceSample {
                        header: header(0),
                        f: f.into(),
                        ..ForceSample::default()
                    };
                    self.sample(c, &s, ns)?;
                }
                Carries::Bilateral => {
                    let b = &tick.bilateral[robot];
                    let mut s = BilateralSample::from(*b);
                    s.header = header(BilateralSample::flags_of(b));
                    self.sample(c, &s, ns)?;
                }
                Carries::Telemetry => {
                    let t = [&tick.master, &tick.slave][robot];
                    let mut s = TelemetrySample::from_telemetry(t);
                    s.header = header(0);
                    self.sample(c, &s, ns)?;
                }
            }
        }
        self.row(&tick.row, ns)
    }

    /// The tracking errors of a trace row written at `log_time` (ns).
    pub fn row(&mut self, row: &TraceRow, log_time: u64) -> Result<()> {
        let header = self.own_header(0, log_time);
        self.write(header, &TrackingSample::from(row))
    }

    /// A second of latency percentiles, closed at `log_time` (ns).
    pub fn latency(&mut self, second: &LatencySecond, log_time: u64) -> Result<()> {
        let header = self.own_header(1, log_time);
        self.write(header, second)
    }

    fn own_header(&mut self, i: usize, log_time: u64) -> MessageHeader {
        let sequence = self.sequence[i];
        self.sequence[i] = sequence.wrapping_add(1);
        MessageHeader {
            channel_id: [self.tracking, self.latency][i],
            sequence,
            log_time,
            publish_time: log_time,
        }
    }

    fn write(&mut self, header: MessageHeader, message: &impl Serialize) -> Result<()> {
        self.json.clear();
        serde_json::to_writer(&mut self.json, message)?;
        self.writer
            .write_to_known_channel(&header, &self.json)
            .context("writing run.mcap")
    }

    /// Ends the open chunk and writes it out: what a killed writer leaves is readable up to here.
    pub fn flush(&mut self) -> Result<()> {
        self.writer.flush().context("flushing run.mcap")
    }

    /// Writes the summary and footer: the file is complete (and indexed for seeking).
    pub fn finish(mut self) -> Result<()> {
        self.writer.finish().context("finishing run.mcap")?;
        Ok(())
    }

    /// The MCAP channel id of `topic`.
    fn topic_id(&self, topic: &str) -> Option<u16> {
        let channel = CHANNELS
            .iter()
            .find(|s| topic.strip_prefix('/') == Some(s.name));
        match (channel, topic) {
            (Some(spec), _) => Some(self.topics[spec.channel.index()]),
            (None, TRACKING_TOPIC) => Some(self.tracking),
            (None, LATENCY_TOPIC) => Some(self.latency),
            (None, _) => None,
        }
    }
}

/// Completes the `run.mcap` in `dir` that a killed supervisor left (no summary section, no
/// footer, perhaps a torn last chunk): rewritten with every message of its whole chunks, the
/// schemas, topics and metadata of a fresh file for `scenario`. `None`: no file, or a complete
/// one; otherwise the messages kept.
pub fn finish_torn(
    dir: &Path,
    scenario: &Scenario,
    driver: &str,
    clock: Clock,
) -> Result<Option<u64>> {
    let path = dir.join(FILE);
    let Ok(mut torn) = File::open(&path) else {
        return Ok(None);
    };
    let mut tail = [0u8; 8];
    let len = torn.metadata()?.len();
    if len >= tail.len() as u64 {
        torn.seek(SeekFrom::End(-(tail.len() as i64)))?;
        torn.read_exact(&mut tail)?;
        if tail == mcap::MAGIC {
            return Ok(None);
        }
    }
    torn.seek(SeekFrom::Start(0))?;
    let partial = dir.join(format!("{FILE}.finishing"));
    let mut out = McapFile::create_at(&partial, scenario, driver, clock)?;
    let options = LinearReaderOptions::default().with_skip_end_magic(true);
    let mut kept = 0;
    // The reader stops at the first record it cannot parse: the torn chunk, or the end.
    for message in MessageReader::new_with_options(BufReader::new(torn), options) {
        let Ok(message) = message else { break };
        let Some(channel_id) = out.topic_id(&message.channel.topic) else {
            continue;
        };
        let header = MessageHeader {
            channel_id,
            sequence: message.sequence,
            log_time: message.log_time,
            publish_time: message.publish_time,
        };
        out.writer
            .write_to_known_channel(&header, &message.data)
            .context("writing run.mcap")?;
        kept += 1;
    }
    out.finish()?;
    std::fs::rename(&partial, &path).with_context(|| format!("replacing {}", path.display()))?;
    Ok(Some(kept))
}
