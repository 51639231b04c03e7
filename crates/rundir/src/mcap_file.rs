//! `run.mcap`: a run for Foxglove and Lichtblick. One topic per channel of the topology, one JSON
//! message per sample with a JSON Schema derived from its payload type, a `/tracking` topic of the
//! trace's errors, a `/latency` topic once a second and the resolved scenario as metadata; both
//! drivers (the supervisor's recorder and `teleop sim`) write it through this one module.
//!
//! The recorder writes 9 000 messages a second, so a message is kept short, its sample's JSON
//! less the header fields the message record or the metadata already holds (`KeptHeader`), the
//! numbers at single precision (`MessageFormatter`), and messages are written in batches
//! (`BATCH`).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Seek, SeekFrom};
use std::path::Path;

use anyhow::{Context, Result};
use bytemuck::{Pod, Zeroable};
use mcap::io::MessageReader;
use mcap::records::{MessageHeader, Metadata, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::{Compression, WriteOptions, Writer};
use schemars::generate::SchemaSettings;
use schemars::{JsonSchema, Schema};
use serde::Serialize;
use serde_json::Value;
use serde_json::ser::{CharEscape, CompactFormatter, Formatter};
use teleop_scenario::topology::{CHANNELS, Carries};
use teleop_scenario::{Channel, Process, Scenario};
use teleop_transport::payload::{
    BilateralSample, ContactSample, ForceSample, Header, JointCommandSample, JointStateSample,
    KinematicsSample, Payload, TelemetrySample, carried,
};

use crate::frames::{self, ArmFrames};
use teleop_record::latency::Percentiles;
use teleop_record::trace::TraceRow;
use teleop_reference::Tick;

/// The file's name in the run folder.
pub const FILE: &str = "run.mcap";

/// A chunk ends once it holds this much JSON (about a tenth of a second at 1 kHz), and at every
/// `flush` (once a second): a writer killed mid-run loses at most what came after its last
/// flush (the chunk it had open, the batch it held).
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
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable, Serialize, JsonSchema)]
pub struct TrackingSample {
    /// Tick `k`.
    pub tick: u64,
    /// Run time `k T`, s.
    pub t: f64,
    /// Position error `x_m − x_s` along x, y, z, m.
    pub position_error: [f64; 3],
    /// Force error `f_h − f_e` along x, y, z, N.
    pub force_error: [f64; 3],
}

impl From<&TraceRow> for TrackingSample {
    fn from(r: &TraceRow) -> Self {
        TrackingSample {
            tick: r.tick,
            t: r.t,
            position_error: std::array::from_fn(|i| r.x_m[i] - r.x_s[i]),
            force_error: std::array::from_fn(|i| r.f_h[i] - r.f_e[i]),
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

/// What a message keeps of its sample's `Header`: the fields a plot may want. The rest is in
/// the file once: `run_id` in metadata `run` (it is the same in every sample), `seq` and
/// `publish_ns` as the message record's own `sequence` and `publish_time`. Left out, they were
/// a quarter of the JSON's bytes (a 20-digit `run_id` in every message).
#[derive(Debug, Default, Serialize)]
struct KeptHeader {
    tick: u64,
    flags: u32,
    hop_ns: u32,
}

impl From<&Header> for KeptHeader {
    fn from(h: &Header) -> Self {
        // Every field named: a field added to `Header` is kept or left out here, not by default.
        let Header {
            run_id: _,
            tick,
            seq: _,
            publish_ns: _,
            flags,
            hop_ns,
        } = *h;
        KeptHeader {
            tick,
            flags,
            hop_ns,
        }
    }
}

/// serde_json's compact JSON of a sample, made a message: its header object is replaced by
/// the `KeptHeader`'s JSON (the sample's own is serialised into nothing, so the payload types'
/// `Serialize` stays the only writer of messages), and its `f64`s are written at single
/// precision, 7 to 9 significant digits where a double takes 17: digits are most of a message
/// and its least compressible part. A plot cannot show the difference, and `trace.csv` has the
/// exact values; a value a single cannot hold (beyond its range, or subnormal) stays a double.
struct MessageFormatter<'a> {
    /// Objects open: 1 inside the sample, 2 inside its header (the payloads' one nested object).
    depth: u32,
    /// The kept header's JSON, `{"tick":…}`.
    header: &'a [u8],
}

/// `Formatter` methods that write nothing inside the sample's header and serde_json's compact
/// output elsewhere.
macro_rules! quiet_in_header {
    ($($name:ident($($arg:ident: $ty:ty),*);)*) => {$(
        fn $name<W: ?Sized + io::Write>(&mut self, w: &mut W $(, $arg: $ty)*) -> io::Result<()> {
            match self.depth > 1 {
                true => Ok(()),
                false => CompactFormatter.$name(w $(, $arg)*),
            }
        }
    )*};
}

impl Formatter for MessageFormatter<'_> {
    quiet_in_header! {
        begin_object_key(first: bool);
        end_object_key();
        begin_object_value();
        end_object_value();
        begin_string();
        end_string();
        write_string_fragment(fragment: &str);
        write_char_escape(escape: CharEscape);
        write_u32(value: u32);
        write_u64(value: u64);
        begin_array();
        end_array();
        begin_array_value(first: bool);
        end_array_value();
    }

    fn begin_object<W: ?Sized + io::Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.depth += 1;
        match self.depth {
            1 => CompactFormatter.begin_object(w),
            2 => w.write_all(self.header),
            _ => Ok(()),
        }
    }

    fn end_object<W: ?Sized + io::Write>(&mut self, w: &mut W) -> io::Result<()> {
        self.depth -= 1;
        match self.depth {
            0 => CompactFormatter.end_object(w),
            _ => Ok(()),
        }
    }

    fn write_f64<W: ?Sized + io::Write>(&mut self, w: &mut W, value: f64) -> io::Result<()> {
        let single = value as f32;
        match (self.depth > 1, single.is_normal() || value == 0.0) {
            (true, _) => Ok(()),
            (false, true) => CompactFormatter.write_f32(w, single),
            (false, false) => CompactFormatter.write_f64(w, value),
        }
    }
}

/// Messages held before they are serialised and written, as a batch: the recorder receives a
/// few at a time between its sleeps, and written so, each found serde_json's and LZ4's code and
/// tables gone cold (a message cost the supervisor twice what it costs `teleop sim`). About 55 ms
/// of a run at 1 kHz; every `flush` writes what is held, so a killed writer still loses at most
/// what came after its last flush.
const BATCH: usize = 512;

/// The largest sample a message is made from, bytes.
const QUEUED_BYTES: usize = {
    let sizes = [
        size_of::<KinematicsSample>(),
        size_of::<ForceSample>(),
        size_of::<BilateralSample>(),
        size_of::<TelemetrySample>(),
        size_of::<TrackingSample>(),
    ];
    let (mut i, mut max) = (0, 0);
    while i < sizes.len() {
        if sizes[i] > max {
            max = sizes[i];
        }
        i += 1;
    }
    max
};

/// A message held for the next batch: a channel's sample or (`channel` `None`) a trace row's
/// tracking errors, as their bytes (both are `Pod`; the channel names the payload type).
#[derive(Clone, Copy)]
struct Queued {
    channel: Option<Channel>,
    log_time: u64,
    bytes: [u8; QUEUED_BYTES],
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
    /// Its kept header's JSON, reused.
    kept: Vec<u8>,
    /// Metadata `run` (the samples' `run_id`) is written with the first sample.
    run_written: bool,
    /// Messages held for the next batch, in the order they came.
    queue: Vec<Queued>,
    /// URDF arms' link poses, with their topics' channel ids and sequence numbers (master,
    /// slave); `None` for the planar arm.
    links: Option<(ArmFrames, [u16; 2], [u32; 2])>,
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

/// The schema of the messages of a channel: its payload's, with only the header fields a
/// message keeps (their descriptions still the payload's).
fn payload_schema(carries: Carries) -> (String, Schema) {
    let (name, mut schema) = match carries {
        Carries::Kinematics => schema_of::<KinematicsSample>(),
        Carries::Force => schema_of::<ForceSample>(),
        Carries::Bilateral => schema_of::<BilateralSample>(),
        Carries::Telemetry => schema_of::<TelemetrySample>(),
        Carries::Contact => schema_of::<ContactSample>(),
        Carries::JointState => schema_of::<JointStateSample>(),
        Carries::JointCommand => schema_of::<JointCommandSample>(),
    };
    let kept = serde_json::to_value(KeptHeader::default()).expect("integers serialise");
    let kept = kept.as_object().expect("a struct is an object");
    let header = schema
        .get_mut("properties")
        .and_then(|p| p.get_mut("header"))
        .and_then(Value::as_object_mut)
        .expect("every payload has a header");
    if let Some(Value::Object(fields)) = header.get_mut("properties") {
        fields.retain(|k, _| kept.contains_key(k));
    }
    if let Some(Value::Array(required)) = header.get_mut("required") {
        required.retain(|k| k.as_str().is_some_and(|k| kept.contains_key(k)));
    }
    (name, schema)
}

impl McapFile {
    /// Creates `dir/run.mcap` for `scenario`, run by `driver` (`run`, `sim`, `site master`, ..).
    /// A run of URDF arms gets its Foxglove layout beside it (`layout::FILE`).
    pub fn create(dir: &Path, scenario: &Scenario, driver: &str, clock: Clock) -> Result<Self> {
        crate::layout::write(dir, scenario)?;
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
        // A topic per channel the run uses: a driver's only where a robot's plant is external.
        let mut topics = [0; CHANNELS.len()];
        for spec in CHANNELS.iter().filter(|s| s.channel.active_in(scenario)) {
            let topic = format!("/{}", spec.name);
            topics[spec.channel.index()] = add(&topic, payload_schema(spec.carries))?;
        }
        let tracking = add(TRACKING_TOPIC, schema_of::<TrackingSample>())?;
        let latency = add(LATENCY_TOPIC, schema_of::<LatencySecond>())?;
        let links = match ArmFrames::of(scenario) {
            Some(frames) => {
                let (_, schema) = schema_of::<frames::FrameTransforms>();
                let name = frames::SCHEMA_NAME.to_string();
                let ids = [
                    add(frames::LINKS_TOPICS[0], (name.clone(), schema.clone()))?,
                    add(frames::LINKS_TOPICS[1], (name, schema))?,
                ];
                Some((frames, ids, [0; 2]))
            }
            None => None,
        };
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
            kept: Vec::with_capacity(64),
            run_written: false,
            queue: Vec::with_capacity(BATCH),
            links,
        })
    }

    /// One sample of `channel`, received at `log_time` (ns), held for the next batch.
    pub fn sample<T: Payload>(
        &mut self,
        channel: Channel,
        sample: &T,
        log_time: u64,
    ) -> Result<()> {
        debug_assert_eq!(size_of::<T>(), carried(channel.spec().carries).1);
        self.enqueue(Some(channel), bytemuck::bytes_of(sample), log_time)
    }

    fn enqueue(&mut self, channel: Option<Channel>, bytes: &[u8], log_time: u64) -> Result<()> {
        let mut queued = Queued {
            channel,
            log_time,
            bytes: [0; QUEUED_BYTES],
        };
        queued.bytes[..bytes.len()].copy_from_slice(bytes);
        self.queue.push(queued);
        match self.queue.len() >= BATCH {
            true => self.write_queued(),
            false => Ok(()),
        }
    }

    /// Writes the messages held, in the order they came.
    fn write_queued(&mut self) -> Result<()> {
        fn read<T: Pod>(bytes: &[u8]) -> T {
            bytemuck::pod_read_unaligned(&bytes[..size_of::<T>()])
        }
        let mut queue = std::mem::take(&mut self.queue);
        for q in &queue {
            let (Some(channel), b) = (q.channel, &q.bytes) else {
                let header = self.own_header(0, q.log_time);
                self.write(header, &read::<TrackingSample>(&q.bytes))?;
                continue;
            };
            match channel.spec().carries {
                Carries::Kinematics => {
                    self.write_sample(channel, &read::<KinematicsSample>(b), q.log_time)?
                }
                Carries::Force => {
                    self.write_sample(channel, &read::<ForceSample>(b), q.log_time)?
                }
                Carries::Bilateral => {
                    self.write_sample(channel, &read::<BilateralSample>(b), q.log_time)?
                }
                Carries::Telemetry => {
                    let sample = read::<TelemetrySample>(b);
                    self.write_sample(channel, &sample, q.log_time)?;
                    self.write_links(channel, &sample, q.log_time)?;
                }
                Carries::Contact => {
                    self.write_sample(channel, &read::<ContactSample>(b), q.log_time)?
                }
                Carries::JointState => {
                    self.write_sample(channel, &read::<JointStateSample>(b), q.log_time)?
                }
                Carries::JointCommand => {
                    self.write_sample(channel, &read::<JointCommandSample>(b), q.log_time)?
                }
            }
        }
        queue.clear();
        self.queue = queue;
        Ok(())
    }

    fn write_sample<T: Payload + Serialize>(
        &mut self,
        channel: Channel,
        sample: &T,
        log_time: u64,
    ) -> Result<()> {
        let h = sample.header();
        if !self.run_written {
            // Every sample of a run carries its run's id (the publishing port stamps it; `teleop
            // sim`'s are 0): once in the file is enough.
            self.run_written = true;
            self.writer.write_metadata(&run_metadata(h.run_id))?;
        }
        let header = MessageHeader {
            channel_id: self.topics[channel.index()],
            // The sender's own sequence number (it starts again when a role is restarted).
            sequence: h.seq as u32,
            log_time,
            publish_time: h.publish_ns,
        };
        self.kept.clear();
        serde_json::to_writer(&mut self.kept, &KeptHeader::from(h))?;
        self.json.clear();
        let formatter = MessageFormatter {
            depth: 0,
            header: &self.kept,
        };
        sample.serialize(&mut serde_json::Serializer::with_formatter(
            &mut self.json,
            formatter,
        ))?;
        self.writer
            .write_to_known_channel(&header, &self.json)
            .context("writing run.mcap")
    }

    /// A URDF arm's link poses from the joints of its telemetry `sample`, every
    /// `frames::EVERY_TICKS` ticks.
    fn write_links(
        &mut self,
        channel: Channel,
        sample: &TelemetrySample,
        log_time: u64,
    ) -> Result<()> {
        let (Some((frames, ids, sequence)), Some(robot)) =
            (&mut self.links, channel.spec().producer.robot_index())
        else {
            return Ok(());
        };
        if sample.joints == 0 || !sample.header.tick.is_multiple_of(frames::EVERY_TICKS) {
            return Ok(());
        }
        let message = frames.at(robot, &sample.q, log_time);
        let header = MessageHeader {
            channel_id: ids[robot],
            sequence: sequence[robot],
            log_time,
            publish_time: sample.header.publish_ns,
        };
        sequence[robot] = sequence[robot].wrapping_add(1);
        // The message borrows its frames' names from `self.links`: written by the fields.
        write_json(&mut self.writer, &mut self.json, header, &message)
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
                        f: ForceSample::field(&f),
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
                Carries::Contact => {
                    let (mut s, flags) = ContactSample::of(&tick.contact);
                    s.header = header(flags);
                    self.sample(c, &s, ns)?;
                }
                // `teleop sim` moves every arm by the built-in simulation: no driver speaks.
                Carries::JointState | Carries::JointCommand => {}
            }
        }
        self.row(&tick.row, ns)
    }

    /// The tracking errors of a trace row written at `log_time` (ns), held for the next batch.
    pub fn row(&mut self, row: &TraceRow, log_time: u64) -> Result<()> {
        let tracking = TrackingSample::from(row);
        self.enqueue(None, bytemuck::bytes_of(&tracking), log_time)
    }

    /// A second of latency percentiles, closed at `log_time` (ns), after the messages held.
    pub fn latency(&mut self, second: &LatencySecond, log_time: u64) -> Result<()> {
        self.write_queued()?;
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
        write_json(&mut self.writer, &mut self.json, header, message)
    }

    /// Writes the messages held, ends the open chunk and writes it out: what a killed writer
    /// leaves is readable up to here.
    pub fn flush(&mut self) -> Result<()> {
        self.write_queued()?;
        self.writer.flush().context("flushing run.mcap")
    }

    /// Writes the messages held, then the summary and footer: the file is complete (and indexed
    /// for seeking).
    pub fn finish(mut self) -> Result<()> {
        self.write_queued()?;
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
            (None, topic) if frames::LINKS_TOPICS.contains(&topic) => self
                .links
                .as_ref()
                .map(|(_, ids, _)| ids[usize::from(topic == frames::LINKS_TOPICS[1])]),
            (None, _) => None,
        }
    }
}

/// Metadata `run`: the run's id as its run folder's files spell it (`summary.json`,
/// `run.json`).
/// `message`'s JSON, made in `json` (reused), as one message of `header`'s channel.
fn write_json(
    writer: &mut Writer<BufWriter<File>>,
    json: &mut Vec<u8>,
    header: MessageHeader,
    message: &impl Serialize,
) -> Result<()> {
    json.clear();
    serde_json::to_writer(&mut *json, message)?;
    writer
        .write_to_known_channel(&header, json)
        .context("writing run.mcap")
}

fn run_metadata(run_id: u64) -> Metadata {
    Metadata {
        name: "run".to_string(),
        metadata: BTreeMap::from([("run_id".to_string(), format!("{run_id:016x}"))]),
    }
}

/// Metadata `run` of a file a killed writer left, if it has one (written with the first
/// sample). The chunks are skipped whole, not decompressed.
fn run_metadata_of(path: &Path) -> Option<Metadata> {
    let mut file = BufReader::new(File::open(path).ok()?);
    let options = LinearReaderOptions::default()
        .with_skip_end_magic(true)
        .with_emit_chunks(true);
    let mut reader = LinearReader::new_with_options(options);
    while let Some(event) = reader.next_event() {
        match event.ok()? {
            LinearReadEvent::ReadRequest(need) => {
                let read = file.read(reader.insert(need)).ok()?;
                reader.notify_read(read);
            }
            LinearReadEvent::Record { opcode, data } => {
                if let Ok(Record::Metadata(m)) = mcap::parse_record(opcode, data)
                    && m.name == "run"
                {
                    return Some(m);
                }
            }
        }
    }
    None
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
    if let Some(run) = run_metadata_of(&path) {
        out.writer.write_metadata(&run)?;
        out.run_written = true;
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_message_keeps_tick_and_flags_and_the_run_id_is_metadata_also_after_recovery() {
        let scenario =
            Scenario::parse(teleop_scenario::PAPER_FIG4, "<test>", Path::new("."), &[]).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let mut file = McapFile::create(dir.path(), &scenario, "run", Clock::Monotonic).unwrap();
        let spec = CHANNELS
            .iter()
            .find(|s| s.carries == Carries::Kinematics)
            .unwrap();
        let mut sample = KinematicsSample {
            x: [0.1, 1e-300, 0.0, 0.0, 0.0, 0.0],
            v: [-0.04994992175572388, 0.0, 0.0, 0.0, 0.0, 0.0],
            ..KinematicsSample::default()
        };
        sample.header = Header {
            run_id: 0xabc,
            tick: 7,
            seq: 8,
            publish_ns: 123,
            flags: 2,
            hop_ns: 9,
        };
        file.sample(spec.channel, &sample, 456).unwrap();
        file.flush().unwrap();
        // What a killed writer leaves: no summary, no footer.
        let torn = tempfile::tempdir().unwrap();
        std::fs::copy(dir.path().join(FILE), torn.path().join(FILE)).unwrap();
        drop(file);
        let kept = finish_torn(torn.path(), &scenario, "run", Clock::Monotonic).unwrap();
        assert_eq!(kept, Some(1));

        let path = torn.path().join(FILE);
        let run = run_metadata_of(&path).unwrap();
        assert_eq!(run.metadata["run_id"], "0000000000000abc");
        let bytes = std::fs::read(&path).unwrap();
        let message = mcap::MessageStream::new(&bytes)
            .unwrap()
            .next()
            .unwrap()
            .unwrap();
        assert_eq!(message.channel.topic, format!("/{}", spec.name));
        assert_eq!(
            (message.sequence, message.publish_time, message.log_time),
            (8, 123, 456)
        );
        // Single precision, but for a value a single cannot hold.
        assert_eq!(
            std::str::from_utf8(&message.data).unwrap(),
            r#"{"header":{"tick":7,"flags":2,"hop_ns":9},"x":[0.1,1e-300,0.0,0.0,0.0,0.0],"v":[-0.04994992,0.0,0.0,0.0,0.0,0.0],"a":[0.0,0.0,0.0,0.0,0.0,0.0]}"#
        );
    }
}
