//! The fixed-size `#[repr(C)]` payloads of the channels (docs/runtime.md §1): a header, then plain
//! `f64` arrays, converted to and from the model's types at this edge only. Each is `Pod`, so the
//! compiler checks that it has no padding and every bit pattern is a valid value. The channels'
//! payloads also derive `Serialize` and `JsonSchema`: run.mcap's JSON messages and their schemas
//! come from these types, with the doc comments (and their units) as the fields' descriptions.

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;
use nalgebra::Vector3;
use schemars::JsonSchema;
use serde::Serialize;

use teleop_model::mediation::PlaneModel;
use teleop_model::signals::{
    ArmReport, Bilateral, ContactEstimate, Health, JointState, JointVector, Kinematics, MAX_JOINTS,
    PassivityReport, SentEnergy, TaskVector, Telemetry, Trip,
};
use teleop_scenario::topology::{CHANNELS, Carries};

/// Task coordinates a payload carries: translation (x, y, z), then rotation (about x, y, z), in
/// the robot's base frame. The planar arm fills the first two; the rest stay zero.
pub const TASK: usize = 6;

/// A task vector's fields in a payload.
pub type Task = [f64; TASK];

/// A payload's task field as the model's vector.
fn task(v: Task) -> TaskVector {
    TaskVector::from(v)
}

/// The model's vector as a payload's task field.
fn field(v: &TaskVector) -> Task {
    (*v).into()
}

/// Pins a payload's size and alignment at compile time: outside readers (Python `ctypes`, the
/// benchmark's byte transports) lay the same bytes out by hand. `Pod` already rules out padding.
macro_rules! layout {
    ($ty:ty, $bytes:literal) => {
        const _: () = assert!(
            core::mem::size_of::<$ty>() == $bytes && core::mem::align_of::<$ty>() == 8,
            concat!(stringify!($ty), " is not ", $bytes, " bytes aligned to 8")
        );
    };
}

/// Every sample starts with this.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend, Serialize, JsonSchema,
)]
#[type_name("teleop::Header")]
pub struct Header {
    /// The run this sample belongs to.
    pub run_id: u64,
    /// Tick `k`.
    pub tick: u64,
    /// Per-publisher sequence number, from 0.
    pub seq: u64,
    /// CLOCK_MONOTONIC at publication, ns.
    pub publish_ns: u64,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// A sample a site's `link` republished: how long the network hop took, ns (the peer's send
    /// to this link's receipt, offset-corrected; saturated at `u32::MAX`). 0 for a local sample.
    pub hop_ns: u32,
}
layout!(Header, 40);

/// An input of this tick was late (realtime) and the last value was held.
pub const FLAG_LATE_INPUT: u32 = 1;
/// The sender of a bilateral sample is in its safe state.
pub const FLAG_SAFE: u32 = 2;
/// A `slave/contact` sample holds an estimate.
pub const FLAG_ESTIMATE: u32 = 4;
/// The sender of a bilateral sample, a mediated master, renders a contact model to the hand.
pub const FLAG_RENDERING: u32 = 8;

/// A payload: a header and a body, plain bytes (`Pod`), so that it may be written where it lies
/// in shared memory over whatever an earlier sample left there (`Outbox::publish_in_place`).
pub trait Payload: Pod + Default + core::fmt::Debug + ZeroCopySend {
    /// The header.
    fn header(&self) -> &Header;
    /// The header, to fill in.
    fn header_mut(&mut self) -> &mut Header;
    /// Whether a received sample can be read at all: false when a field holds a code this build
    /// does not know. `Inbox` rejects such a sample and counts it (`Inbox::invalid`); it never
    /// reaches a reader, who would have to guess what it meant. Any bytes are a `Pod` value, so a
    /// payload without codes is always readable.
    fn is_valid(&self) -> bool {
        true
    }
}

macro_rules! payload {
    ($ty:ty, $bytes:literal $(, valid: |$s:ident| $valid:expr)?) => {
        impl Payload for $ty {
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
            $(
                fn is_valid(&self) -> bool {
                    let $s = self;
                    $valid
                }
            )?
        }
        layout!($ty, $bytes);
    };
}

/// `master/handle`, `slave/tool`: a tip's x, v, a.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend, Serialize, JsonSchema,
)]
#[type_name("teleop::KinematicsSample")]
pub struct KinematicsSample {
    /// Header.
    pub header: Header,
    /// Position, m (rotation vector, rad).
    pub x: Task,
    /// Velocity, m/s (rad/s).
    pub v: Task,
    /// Measured acceleration, m/s² (rad/s²).
    pub a: Task,
}
payload!(KinematicsSample, 184);

/// `operator/force`, `environment/force`.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend, Serialize, JsonSchema,
)]
#[type_name("teleop::ForceSample")]
pub struct ForceSample {
    /// Header.
    pub header: Header,
    /// Force, N (torque, N·m).
    pub f: Task,
    /// Latency of the input this force was computed from, at its subscriber, ns.
    pub input_latency_ns: u64,
    /// Time spent computing this sample, ns.
    pub compute_ns: u64,
    /// Input samples rejected by validation so far.
    pub input_rejected: u64,
    /// Input samples rejected so far because their publisher was not the announced one.
    pub input_foreign: u64,
}
payload!(ForceSample, 120);

/// `master/to-slave`, `slave/to-master`: one direction of the four channels.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend, Serialize, JsonSchema,
)]
#[type_name("teleop::BilateralSample")]
pub struct BilateralSample {
    /// Header.
    pub header: Header,
    /// Position, m (rotation vector, rad).
    pub x: Task,
    /// Velocity, m/s (rad/s).
    pub v: Task,
    /// Measured acceleration, m/s² (rad/s²).
    pub a: Task,
    /// `f_h` (master → slave) or `f_e` (slave → master), N (N·m).
    pub f: Task,
    /// The master's re-indexing offset, m (rad).
    pub index: Task,
    /// The sender's passivity layer's input energy `E_in` (zero when it is off), J.
    pub energy: f64,
}
payload!(BilateralSample, 288);

/// `slave/contact`: the slave's estimate of the contact it touches (docs/mediation.md), a plane
/// `f_e = max(0, K δ + B n·v) n` while `δ = n·x − d > 0`, in the slave's base frame.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend, Serialize, JsonSchema,
)]
#[type_name("teleop::ContactSample")]
pub struct ContactSample {
    /// Header; `FLAG_ESTIMATE` set when the sample holds an estimate (none before the first
    /// contact, or with mediation off: the fields below are zero then).
    pub header: Header,
    /// `n`, the unit normal into the obstacle, translation (x, y, z).
    pub normal: [f64; 3],
    /// `d`, the surface's position along `n`, m.
    pub offset: f64,
    /// `K`, N/m.
    pub stiffness: f64,
    /// `B`, N·s/m.
    pub damping: f64,
    /// In `[0, 1]`: how well the model predicted the forces it was fitted to.
    pub confidence: f64,
}
payload!(ContactSample, 96);

impl ContactSample {
    /// The sample of `estimate` and its header flag.
    pub fn of(estimate: &ContactEstimate) -> (Self, u32) {
        match estimate {
            None => (ContactSample::default(), 0),
            Some(m) => (
                ContactSample {
                    header: Header::default(),
                    normal: m.normal.into(),
                    offset: m.offset,
                    stiffness: m.stiffness,
                    damping: m.damping,
                    confidence: m.confidence,
                },
                FLAG_ESTIMATE,
            ),
        }
    }

    /// The model's view.
    pub fn estimate(&self) -> ContactEstimate {
        (self.header.flags & FLAG_ESTIMATE != 0).then(|| PlaneModel {
            normal: Vector3::from(self.normal),
            offset: self.offset,
            stiffness: self.stiffness,
            damping: self.damping,
            confidence: self.confidence,
        })
    }
}

/// `master/telemetry`, `slave/telemetry`: a robot's internal state and timing for one tick.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend, Serialize, JsonSchema,
)]
#[type_name("teleop::TelemetrySample")]
pub struct TelemetrySample {
    /// Header.
    pub header: Header,
    /// `f_m(k)` or `f_s(k)`, N (N·m).
    pub command: Task,
    /// The planar arm's `θ̂(k)` (zero for a URDF arm, whose estimates are `masses`).
    pub theta: [f64; 3],
    /// 0 nominal, 1 safe state, 2 tripped (any other code: the sample is rejected).
    pub health: u32,
    /// The `Trip` when tripped (1 singularity, 2 divergence, 3 workspace, 4 non-finite,
    /// 5 watchdog, 6 joint limit: `trip_code`); 0 otherwise (any other code: the sample is rejected).
    pub trip: u32,
    /// Latency of the local force input (`operator/force` or `environment/force`), ns.
    pub local_latency_ns: u64,
    /// Latency of the remote input (`slave/to-master` or `master/to-slave`), ns.
    pub remote_latency_ns: u64,
    /// How late the tick started against its deadline (realtime), ns.
    pub wake_late_ns: u64,
    /// Control and integration time, ns.
    pub compute_ns: u64,
    /// From the start of the tick to this publication, ns.
    pub tick_ns: u64,
    /// Inputs held because they were late, so far.
    pub late_inputs: u64,
    /// Ticks that ended after the next tick's deadline, so far.
    pub deadline_misses: u64,
    /// Local force samples rejected by validation so far.
    pub local_rejected: u64,
    /// Remote samples rejected by validation so far.
    pub remote_rejected: u64,
    /// Local force samples rejected so far because their publisher was not the announced one.
    pub local_foreign: u64,
    /// Remote samples rejected so far because their publisher was not the announced one.
    pub remote_foreign: u64,
    /// The passivity layer's observed energy at this port, J.
    pub energy_observed: f64,
    /// Energy the passivity layer has dissipated at this port so far, J.
    pub energy_dissipated: f64,
    /// Position drift against the partner sample held, m.
    pub drift: f64,
    /// A URDF arm's joints: how many entries of `q`, `torque` and `masses` hold one (0 for the
    /// planar arm; more than 7: the sample is rejected).
    pub joints: u32,
    /// Keeps the layout free of implicit padding.
    pub reserved: u32,
    /// `q(k)`, rad (m for a prismatic joint), root first.
    pub q: [f64; MAX_JOINTS],
    /// The joint torques `τ(k)` after the clamp to the URDF's efforts, N·m (N).
    pub torque: [f64; MAX_JOINTS],
    /// Each body's estimated mass `m̂_i(k)`, kg.
    pub masses: [f64; MAX_JOINTS],
    /// Torque entries clamped to the URDF's efforts so far.
    pub clamped: u64,
}
// A health or trip code this build does not know says nothing it could act on: not nominal, and
// not which guard tripped. Such a sample is rejected like any other unusable one; so is one that
// claims more joints than a payload holds.
payload!(TelemetrySample, 416, valid: |s| s.health().is_some() && s.joints as usize <= MAX_JOINTS);

/// `JointStateSample::measured`: `wrench` holds a tip wrench the device measured.
pub const MEASURED_WRENCH: u32 = 1;

/// A driver's joint state of tick `k` (docs/drivers.md): where its arm is at the tick's start.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend, Serialize, JsonSchema,
)]
#[type_name("teleop::JointStateSample")]
pub struct JointStateSample {
    /// Header.
    pub header: Header,
    /// How many entries of `q` and `qd` hold a joint, root first (more than 7: the sample is
    /// rejected).
    pub joints: u32,
    /// `MEASURED_*` bits.
    pub measured: u32,
    /// `q(k)`, rad (m for a prismatic joint), in the URDF chain's order from the root.
    pub q: [f64; MAX_JOINTS],
    /// `q̇(k)`, rad/s (m/s).
    pub qd: [f64; MAX_JOINTS],
    /// The wrench the world applies at the tip (force N, then moment N·m; the chain root's
    /// frame), when `measured` has `MEASURED_WRENCH`; zero otherwise.
    pub wrench: Task,
}
payload!(JointStateSample, 208, valid: |s| s.joints as usize <= MAX_JOINTS);

impl JointStateSample {
    /// The model's joint state. Validity (finite, plausible, this arm's joint count) is the
    /// robot's check (`Validate`, `DrivenPlant::take`), as for every channel.
    pub fn state(&self) -> JointState {
        JointState {
            joints: self.joints as usize,
            q: JointVector::from(self.q),
            qd: JointVector::from(self.qd),
            wrench: (self.measured & MEASURED_WRENCH != 0).then(|| task(self.wrench)),
        }
    }

    /// The sample of a joint state, its header left to the publisher.
    pub fn of(state: &JointState) -> Self {
        JointStateSample {
            joints: state.joints as u32,
            measured: if state.wrench.is_some() {
                MEASURED_WRENCH
            } else {
                0
            },
            q: state.q.into(),
            qd: state.qd.into(),
            wrench: state.wrench.as_ref().map(field).unwrap_or_default(),
            ..JointStateSample::default()
        }
    }
}

/// A robot's torque command of tick `k` to its driver (docs/drivers.md): what to apply over
/// `[t_k, t_k+1]`.
#[repr(C)]
#[derive(
    Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend, Serialize, JsonSchema,
)]
#[type_name("teleop::JointCommandSample")]
pub struct JointCommandSample {
    /// Header; `FLAG_SAFE` when the robot is in its safe state.
    pub header: Header,
    /// How many entries of `tau` hold a joint (more than 7: the sample is rejected).
    pub joints: u32,
    /// Torque entries the URDF's effort limits have clamped so far in the run.
    pub clamped: u32,
    /// `τ(k)`, N·m (N for a prismatic joint), within the URDF's efforts, root first.
    pub tau: [f64; MAX_JOINTS],
    /// The contact force the runtime's own environment put on the tip this tick (force N, then
    /// moment N·m; the chain root's frame): for a driver with no contact of its own (a plain
    /// simulation) to apply. A device, or an engine with its own contact, ignores it.
    pub wrench: Task,
}
payload!(JointCommandSample, 152, valid: |s| s.joints as usize <= MAX_JOINTS);

impl JointCommandSample {
    /// The command of `tau` (at most `MAX_JOINTS` entries), `clamped` of them clamped, with the
    /// runtime's contact `wrench`; its header left to the publisher.
    pub fn of(tau: &[f64], clamped: u32, wrench: &TaskVector) -> Self {
        let mut sample = JointCommandSample {
            joints: tau.len() as u32,
            clamped,
            wrench: field(wrench),
            ..JointCommandSample::default()
        };
        sample.tau[..tau.len()].copy_from_slice(tau);
        sample
    }
}

/// An iceoryx2 publisher id (`UniquePublisherId::value()`, a `u128`) as two words, low word
/// first: a `u128` field would give the payloads 16-byte alignment and padding. `[0, 0]`: none
/// (iceoryx2's ids hold a creation time and a pid, never both zero).
pub type PublisherId = [u64; 2];

/// The words of a publisher id.
pub const fn publisher_id(value: u128) -> PublisherId {
    [value as u64, (value >> 64) as u64]
}

/// The `u128` of a publisher id's words.
pub const fn publisher_id_value(id: PublisherId) -> u128 {
    (id[1] as u128) << 64 | id[0] as u128
}

/// Per channel in `Channel::ALL` order, the publisher announced for it (`[0, 0]`: none yet).
pub type Pins = [PublisherId; CHANNELS.len()];

/// The supervisor's go signal on `supervisor/start`: to every role at the start of the run, to
/// one restarted role once it has said it is ready. Every one carries the whole table of
/// announced publishers, so the roles already running take a restarted role's new ids from the
/// same sample that starts it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("teleop::StartSample")]
pub struct StartSample {
    /// Header.
    pub header: Header,
    /// CLOCK_MONOTONIC of tick 0's deadline, ns.
    pub t0_ns: u64,
    /// The first tick the addressee runs (0 at the start of the run).
    pub first_tick: u64,
    /// The pid of the role it is for; 0: every role waiting.
    pub to_pid: u32,
    /// Keeps the layout free of implicit padding.
    pub reserved: u32,
    /// The only publisher each channel's subscribers accept.
    pub pins: Pins,
}
payload!(StartSample, 272);

/// The recorder's progress on `supervisor/recorded`: ticks done with, `0..ticks`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("teleop::RecordedSample")]
pub struct RecordedSample {
    /// Header.
    pub header: Header,
    /// Ticks the recorder has written to the trace or skipped.
    pub ticks: u64,
}
payload!(RecordedSample, 48);

/// A (re)started role's word on `supervisor/ready`: its ports are open and it waits for its start.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("teleop::ReadySample")]
pub struct ReadySample {
    /// Header.
    pub header: Header,
    /// The role's pid: tells this start of it from an earlier one.
    pub pid: u32,
    /// The role, as its index in `Process::ALL`.
    pub process: u32,
    /// The ids of the role's publishers, at its output channels (`[0, 0]` elsewhere).
    pub outputs: Pins,
    /// A site's `link` speaking for the other site's roles: tick 0's time the master site
    /// handed out, in this host's clock (0: none; the supervisor chooses `t0`).
    pub t0_ns: u64,
}
payload!(ReadySample, 264);

/// `ReadySample::process` of a `link`'s first word: the peer answered and runs the same
/// scenario (its words for the other site's roles follow). Past every role's and driver's
/// index (`Process::index`).
pub const READY_LINK: u32 = 100;

/// `link/figures`: what a site's `link` has seen of the network, once a second and at its end.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("teleop::LinkSample")]
pub struct LinkSample {
    /// Header.
    pub header: Header,
    /// The peer's clock minus this host's, ns (four-timestamp estimate).
    pub offset_ns: i64,
    /// Its uncertainty: the true offset lies within `offset_ns ±` this, ns.
    pub uncertainty_ns: u64,
    /// Round trip of the pings in the estimator's window, p50 and p99, ns.
    pub round_trip_p50_ns: u64,
    /// See `round_trip_p50_ns`.
    pub round_trip_p99_ns: u64,
    /// Pings answered.
    pub pings: u64,
    /// Samples this link sent to the peer.
    pub sent: u64,
    /// Samples that arrived from the peer (delivered, stale and rejected).
    pub received: u64,
    /// Sequence numbers the peer's samples skipped.
    pub lost: u64,
    /// Samples that arrived after a newer one of their stream (dropped).
    pub reordered: u64,
    /// Messages refused: not a frame of this build's format, layout or streams.
    pub rejected: u64,
    /// CLOCK_MONOTONIC when the peer was last heard, ns.
    pub last_heard_ns: u64,
    /// Samples of this site's channels that the link's own subscriber buffer dropped before it
    /// could send them (gaps in their sequence numbers): loss on this side of the network, which
    /// the peer's `lost` cannot see (the wire numbers only what the link sent). Last, so the
    /// fields before it keep their offsets.
    pub dropped_local: u64,
}
payload!(LinkSample, 136);

/// `link/hops`: the network hop of one bilateral sample this site sent, as the other site's link
/// measured it on receipt and reported it back (the header's tick is the sample's), so that each
/// site's `latency.hlog` holds both directions' hops.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("teleop::HopSample")]
pub struct HopSample {
    /// Header.
    pub header: Header,
    /// The bilateral channel's `Channel::index`.
    pub channel: u32,
    /// The hop, ns (offset-corrected by the measuring link; saturated at `u32::MAX`).
    pub hop_ns: u32,
}
payload!(HopSample, 48);

/// The iceoryx2 type name of payload `T` (its `#[type_name]`): what an outside client's payload
/// type must be called to open a channel carrying it.
pub fn type_name_of<T: ZeroCopySend>() -> &'static str {
    // SAFETY: `type_name` is unsafe to *implement* (the name must stand for one memory layout
    // in every language); calling it only reads the `&'static str` the derive wrote.
    unsafe { <T as ZeroCopySend>::type_name() }
}

/// The payload type a topology channel carries: its iceoryx2 type name and size, bytes.
pub fn carried(carries: Carries) -> (&'static str, usize) {
    fn of<T: Payload>() -> (&'static str, usize) {
        (type_name_of::<T>(), core::mem::size_of::<T>())
    }
    match carries {
        Carries::Kinematics => of::<KinematicsSample>(),
        Carries::Force => of::<ForceSample>(),
        Carries::Bilateral => of::<BilateralSample>(),
        Carries::Telemetry => of::<TelemetrySample>(),
        Carries::Contact => of::<ContactSample>(),
        Carries::JointState => of::<JointStateSample>(),
        Carries::JointCommand => of::<JointCommandSample>(),
    }
}

/// `supervisor/status`, one channel's line: what the recorder saw of it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("teleop::ChannelStatus")]
pub struct ChannelStatus {
    /// Samples received in the last whole second, i.e. the rate, Hz.
    pub rate_hz: u64,
    /// Latency at the subscriber in the last whole second, p50, ns (0: no sample).
    pub p50_ns: u64,
    /// See `p50_ns`, p99.
    pub p99_ns: u64,
    /// See `p50_ns`, the maximum.
    pub max_ns: u64,
    /// Samples the recorder received so far.
    pub received: u64,
    /// Samples missing from the publisher's sequence so far.
    pub lost: u64,
    /// Inputs held because they were late, so far.
    pub late: u64,
    /// Samples rejected by validation at the consumer, so far.
    pub rejected: u64,
    /// Samples rejected because their publisher was not the announced one, so far.
    pub foreign: u64,
}
layout!(ChannelStatus, 72);

/// `supervisor/status`, one robot's line.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("teleop::RobotStatus")]
pub struct RobotStatus {
    /// Its latest telemetry's: 0 nominal, 1 safe state, 2 tripped (as `TelemetrySample`).
    pub health: u32,
    /// What tripped, when tripped (`TelemetrySample::trip`).
    pub trip: u32,
    /// The first tick it reported its safe state; `u64::MAX`: never.
    pub first_safe_tick: u64,
    /// A URDF arm's joints; 0 for the planar arm.
    pub joints: u32,
    /// Keeps the layout free of implicit padding.
    pub reserved: u32,
    /// Of the latest row recorded: the planar arm's `θ̂` (three entries), or a URDF arm's mass
    /// estimate per body (`joints` entries), kg.
    pub estimates: [f64; MAX_JOINTS],
    /// Of the latest row recorded, along the translation (x, y, z): the master's force error
    /// `f_h - f_e`, N; the slave's position error `x_m - x_s`, m (what each side of the four
    /// channels is to drive to 0).
    pub tracking_error: [f64; 3],
    /// Ticks that ended after the next tick's deadline, so far.
    pub deadline_misses: u64,
    /// Inputs held because they were late, so far.
    pub late_inputs: u64,
}
layout!(RobotStatus, 120);

/// `RobotStatus::first_safe_tick` of a robot that never reported its safe state.
pub const NEVER: u64 = u64::MAX;

/// Faults `StatusSample` names (the latest).
pub const STATUS_FAULTS: usize = 4;
/// Bytes of a text field of `StatusSample` (UTF-8, zero-padded, cut at a character boundary).
pub const STATUS_TEXT: usize = 48;

/// `StatusSample::state`: the supervisor waits for the roles' ready words.
pub const STATE_STARTING: u32 = 0;
/// `StatusSample::state`: tick 0 has been handed out.
pub const STATE_RUNNING: u32 = 1;
/// `StatusSample::state`: the run is over (`outcome` says how); the supervisor's last word.
pub const STATE_ENDED: u32 = 2;

/// `supervisor/status`: what the supervisor has seen of the run, a few times a second, for
/// viewers (`teleop top`) that must cost the run nothing: they read this and no channel.
/// `header.tick`: the rows the recorder is done with.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("teleop::StatusSample")]
pub struct StatusSample {
    /// Header.
    pub header: Header,
    /// The run's ticks.
    pub ticks: u64,
    /// Since tick 0's deadline, ns (0 before it).
    pub elapsed_ns: u64,
    /// 0 lockstep, 1 realtime.
    pub mode: u32,
    /// `STATE_*`.
    pub state: u32,
    /// The scenario's name (text).
    pub scenario: [u8; 32],
    /// Per channel, in `Channel::ALL` order.
    pub channels: [ChannelStatus; CHANNELS.len()],
    /// Master, slave.
    pub robots: [RobotStatus; 2],
    /// Faults injected or detected so far (the scenario's plan not counted).
    pub faults: u64,
    /// The latest of them, newest first, each one line of text (empty: none).
    pub last_faults: [[u8; STATUS_TEXT]; STATUS_FAULTS],
    /// Once `STATE_ENDED`: the outcome, and its reason (text).
    pub outcome: [u8; STATUS_TEXT],
    /// CPU time the supervisor has spent assembling and publishing this status so far, ns:
    /// what the status costs the run.
    pub cost_ns: u64,
}
payload!(StatusSample, 1528);

impl Default for StatusSample {
    fn default() -> Self {
        Zeroable::zeroed()
    }
}

/// `text` in a fixed-size field, cut at a character boundary to fit.
pub fn text_field<const N: usize>(text: &str) -> [u8; N] {
    let mut end = text.len().min(N);
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let mut field = [0; N];
    field[..end].copy_from_slice(&text.as_bytes()[..end]);
    field
}

/// The text of a fixed-size field (up to its first zero byte; invalid UTF-8 replaced).
pub fn field_text(field: &[u8]) -> String {
    let end = field.iter().position(|&b| b == 0).unwrap_or(field.len());
    String::from_utf8_lossy(&field[..end]).into_owned()
}

impl From<Kinematics> for KinematicsSample {
    fn from(k: Kinematics) -> Self {
        KinematicsSample {
            header: Header::default(),
            x: field(&k.x),
            v: field(&k.v),
            a: field(&k.a),
        }
    }
}

impl KinematicsSample {
    /// The model's view.
    pub fn kinematics(&self) -> Kinematics {
        Kinematics {
            x: task(self.x),
            v: task(self.v),
            a: task(self.a),
        }
    }
}

impl ForceSample {
    /// The force field of a sample carrying `f`.
    pub fn field(f: &TaskVector) -> Task {
        field(f)
    }

    /// The model's view of the force.
    pub fn force(&self) -> TaskVector {
        task(self.f)
    }
}

impl From<Bilateral> for BilateralSample {
    fn from(b: Bilateral) -> Self {
        BilateralSample {
            header: Header::default(),
            x: field(&b.kinematics.x),
            v: field(&b.kinematics.v),
            a: field(&b.kinematics.a),
            f: field(&b.force),
            index: field(&b.index),
            energy: b.energy.input,
        }
    }
}

impl BilateralSample {
    /// The header flags that carry the sample's own state.
    pub fn flags_of(b: &Bilateral) -> u32 {
        let safe = if b.safe { FLAG_SAFE } else { 0 };
        let rendering = if b.rendering { FLAG_RENDERING } else { 0 };
        safe | rendering
    }
}

impl BilateralSample {
    /// The model's view.
    pub fn bilateral(&self) -> Bilateral {
        Bilateral {
            kinematics: Kinematics {
                x: task(self.x),
                v: task(self.v),
                a: task(self.a),
            },
            force: task(self.f),
            safe: self.header.flags & FLAG_SAFE != 0,
            index: task(self.index),
            rendering: self.header.flags & FLAG_RENDERING != 0,
            energy: SentEnergy { input: self.energy },
        }
    }
}

/// The wire codes of one enum, both directions from one list: the encoding match is exhaustive,
/// so a new variant does not compile until it has a code here, and then it decodes too (a code
/// listed twice is an unreachable pattern, which `-D warnings` rejects).
macro_rules! wire_codes {
    ($ty:ident, $encode:ident, $decode:ident { $($variant:ident = $code:literal),+ $(,)? }) => {
        const fn $encode(v: $ty) -> u32 {
            match v {
                $($ty::$variant => $code,)+
            }
        }
        const fn $decode(code: u32) -> Option<$ty> {
            match code {
                $($code => Some($ty::$variant),)+
                _ => None,
            }
        }
    };
}

// `TelemetrySample::trip`; 0 is "not tripped".
wire_codes!(Trip, trip_code, trip_of_code {
    Singularity = 1,
    Divergence = 2,
    Workspace = 3,
    NonFinite = 4,
    Watchdog = 5,
    JointLimit = 6,
});

impl TelemetrySample {
    /// The model's telemetry in a sample (timing fields zero).
    pub fn from_telemetry(t: &Telemetry) -> Self {
        let (health, trip) = match t.health {
            Health::Nominal => (0, 0),
            Health::SafeState => (1, 0),
            Health::Tripped(trip) => (2, trip_code(trip)),
        };
        TelemetrySample {
            command: field(&t.command),
            theta: t.theta.into(),
            health,
            trip,
            energy_observed: t.passivity.observed,
            energy_dissipated: t.passivity.dissipated,
            drift: t.passivity.drift,
            joints: t.arm.joints,
            q: t.arm.q.into(),
            torque: t.arm.torque.into(),
            masses: t.arm.masses.into(),
            clamped: t.arm.clamped,
            ..TelemetrySample::default()
        }
    }

    /// The health its codes stand for; `None` for codes this build does not know (the sample
    /// is then invalid: `Payload::is_valid`).
    pub fn health(&self) -> Option<Health> {
        health_of_codes(self.health, self.trip)
    }

    /// The model's telemetry; `None` when its health codes are unknown (see `health`).
    pub fn telemetry(&self) -> Option<Telemetry> {
        Some(Telemetry {
            command: task(self.command),
            theta: Vector3::from(self.theta),
            health: self.health()?,
            passivity: PassivityReport {
                observed: self.energy_observed,
                dissipated: self.energy_dissipated,
                drift: self.drift,
            },
            arm: ArmReport {
                joints: self.joints,
                q: JointVector::from(self.q),
                torque: JointVector::from(self.torque),
                masses: JointVector::from(self.masses),
                clamped: self.clamped,
            },
        })
    }
}

/// The `Health` of a `health` and `trip` code pair as `TelemetrySample::from_telemetry` writes
/// them (also `RobotStatus`'s); `None` for any other pair: an unknown health, an unknown trip,
/// or a trip code on a robot that is not tripped. Never a guess: an unknown code read as
/// nominal would hide a stop, and read as some trip would name the wrong guard.
pub const fn health_of_codes(health: u32, trip: u32) -> Option<Health> {
    match (health, trip) {
        (0, 0) => Some(Health::Nominal),
        (1, 0) => Some(Health::SafeState),
        (2, code) => match trip_of_code(code) {
            Some(trip) => Some(Health::Tripped(trip)),
            None => None,
        },
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every `Health`, each `Trip` among them.
    fn every_health() -> Vec<Health> {
        // Stops compiling when `Trip` gains a variant, so that the list below gains it too.
        let _listed = |t: Trip| match t {
            Trip::Singularity
            | Trip::Divergence
            | Trip::Workspace
            | Trip::NonFinite
            | Trip::Watchdog
            | Trip::JointLimit => {}
        };
        let trips = [
            Trip::Singularity,
            Trip::Divergence,
            Trip::Workspace,
            Trip::NonFinite,
            Trip::Watchdog,
            Trip::JointLimit,
        ];
        [Health::Nominal, Health::SafeState]
            .into_iter()
            .chain(trips.map(Health::Tripped))
            .collect()
    }

    #[test]
    fn a_text_field_is_cut_at_a_character_boundary_and_read_back() {
        let field: [u8; 8] = text_field("slave/tö");
        // "slave/t" is 7 bytes, "ö" 2: it does not fit, and goes whole.
        assert_eq!(field_text(&field), "slave/t");
        let field: [u8; 32] = text_field("paper-fig4");
        assert_eq!(field_text(&field), "paper-fig4");
        assert_eq!(field_text(&[0u8; 4]), "");
    }

    #[test]
    fn every_health_and_trip_round_trips_through_a_telemetry_sample() {
        for health in every_health() {
            let t = Telemetry {
                command: TaskVector::new(1.5, -2.0, 0.0, 0.0, 0.0, 0.0),
                theta: Vector3::new(3.22, 1.61, 3.22),
                health,
                passivity: PassivityReport {
                    observed: -0.5,
                    dissipated: 2.0,
                    drift: 0.01,
                },
                arm: Default::default(),
            };
            let s = TelemetrySample::from_telemetry(&t);
            assert!(s.is_valid(), "{health:?}");
            assert_eq!(s.telemetry(), Some(t), "{health:?}");
        }
    }

    #[test]
    fn a_urdf_arms_joints_round_trip_and_more_than_seven_are_refused() {
        let mut arm = ArmReport {
            joints: 7,
            clamped: 3,
            ..ArmReport::default()
        };
        for j in 0..MAX_JOINTS {
            (arm.q[j], arm.torque[j], arm.masses[j]) = (0.1 * j as f64, -2.0, 1.5 + j as f64);
        }
        let t = Telemetry {
            command: TaskVector::new(1.0, 2.0, 3.0, 0.1, 0.2, 0.3),
            theta: Vector3::zeros(),
            health: Health::Nominal,
            passivity: PassivityReport::default(),
            arm,
        };
        let s = TelemetrySample::from_telemetry(&t);
        assert!(s.is_valid());
        assert_eq!(s.telemetry(), Some(t));
        let too_many = TelemetrySample { joints: 8, ..s };
        assert!(!too_many.is_valid());
        // A task vector crosses whole: rotation included.
        let k = Kinematics {
            x: TaskVector::new(0.3, 0.0, 0.6, 3.1, -0.2, 0.0),
            v: TaskVector::repeat(0.5),
            a: TaskVector::repeat(-1.0),
        };
        assert_eq!(KinematicsSample::from(k).kinematics(), k);
    }

    #[test]
    fn an_unknown_health_or_trip_code_is_no_health_at_all() {
        // What `from_telemetry` writes for every `Health`: these and no other pairs decode.
        let written: Vec<(u32, u32)> = every_health()
            .into_iter()
            .map(|h| {
                let s = TelemetrySample::from_telemetry(&Telemetry {
                    command: TaskVector::zeros(),
                    theta: Vector3::zeros(),
                    health: h,
                    passivity: PassivityReport::default(),
                    arm: Default::default(),
                });
                (s.health, s.trip)
            })
            .collect();
        for health in [0, 1, 2, 3, 4, 255, u32::MAX] {
            for trip in [0, 1, 5, 6, 7, u32::MAX] {
                let s = TelemetrySample {
                    health,
                    trip,
                    ..TelemetrySample::default()
                };
                let known = written.contains(&(health, trip));
                assert_eq!(s.is_valid(), known, "({health}, {trip})");
                assert_eq!(s.health().is_some(), known, "({health}, {trip})");
                assert_eq!(s.telemetry().is_some(), known, "({health}, {trip})");
            }
        }
        // The defect this pins: health 3 read as nominal.
        let three = TelemetrySample {
            health: 3,
            ..TelemetrySample::default()
        };
        assert_eq!(three.telemetry(), None);
    }

    #[test]
    fn a_joint_state_and_a_command_cross_as_they_were() {
        let mut state = JointState {
            joints: 6,
            wrench: Some(TaskVector::new(1.0, -2.0, 3.0, 0.1, 0.2, -0.3)),
            ..JointState::default()
        };
        for j in 0..6 {
            state.q[j] = 0.1 * j as f64 - 0.2;
            state.qd[j] = -0.5 * j as f64;
        }
        let sample = JointStateSample::of(&state);
        assert!(sample.is_valid());
        assert_eq!(sample.measured, MEASURED_WRENCH);
        assert_eq!(sample.state(), state);
        let unmeasured = JointState {
            wrench: None,
            ..state
        };
        assert_eq!(JointStateSample::of(&unmeasured).state(), unmeasured);

        let tau = [1.5, -2.5, 87.0];
        let command = JointCommandSample::of(&tau, 1, &TaskVector::zeros());
        assert_eq!((command.joints, command.clamped), (3, 1));
        assert_eq!(&command.tau[..3], &tau);
        assert!(command.tau[3..].iter().all(|&t| t == 0.0));
    }

    #[test]
    fn a_driver_sample_claiming_more_joints_than_it_holds_is_rejected() {
        let state = JointStateSample {
            joints: 8,
            ..JointStateSample::default()
        };
        let command = JointCommandSample {
            joints: 8,
            ..JointCommandSample::default()
        };
        assert!(!state.is_valid() && !command.is_valid());
    }
}
