//! The wire layouts of the five payload types the link carries: each `#[repr(C)]` struct's
//! fields in order, checked against the struct at compile time (`layout_hash!`), so that a
//! payload changed on one site and not the other is refused, never misread.

use teleop_transport::payload::{
    BilateralSample, ContactSample, ForceSample, KinematicsSample, TelemetrySample,
};

macro_rules! with_header {
    ($ty:ty as $name:literal { $($rest:tt)* }) => {
        teleop_wire::layout_hash!($ty as $name {
            header.run_id: u64,
            header.tick: u64,
            header.seq: u64,
            header.publish_ns: u64,
            header.flags: u32,
            header.hop_ns: u32,
            $($rest)*
        })
    };
}

/// `KinematicsSample`.
pub const KINEMATICS: u64 = with_header!(KinematicsSample as "teleop::KinematicsSample" {
    x: [f64; 6],
    v: [f64; 6],
    a: [f64; 6],
});

/// `ForceSample`.
pub const FORCE: u64 = with_header!(ForceSample as "teleop::ForceSample" {
    f: [f64; 6],
    input_latency_ns: u64,
    compute_ns: u64,
    input_rejected: u64,
    input_foreign: u64,
});

/// `BilateralSample`.
pub const BILATERAL: u64 = with_header!(BilateralSample as "teleop::BilateralSample" {
    x: [f64; 6],
    v: [f64; 6],
    a: [f64; 6],
    f: [f64; 6],
    index: [f64; 6],
    energy: f64,
});

/// `ContactSample`.
pub const CONTACT: u64 = with_header!(ContactSample as "teleop::ContactSample" {
    normal: [f64; 3],
    offset: f64,
    stiffness: f64,
    damping: f64,
    confidence: f64,
});

/// `TelemetrySample`.
pub const TELEMETRY: u64 = with_header!(TelemetrySample as "teleop::TelemetrySample" {
    command: [f64; 6],
    theta: [f64; 3],
    health: u32,
    trip: u32,
    local_latency_ns: u64,
    remote_latency_ns: u64,
    wake_late_ns: u64,
    compute_ns: u64,
    tick_ns: u64,
    late_inputs: u64,
    deadline_misses: u64,
    local_rejected: u64,
    remote_rejected: u64,
    local_foreign: u64,
    remote_foreign: u64,
    energy_observed: f64,
    energy_dissipated: f64,
    drift: f64,
    joints: u32,
    reserved: u32,
    q: [f64; 7],
    torque: [f64; 7],
    masses: [f64; 7],
    clamped: u64,
});
