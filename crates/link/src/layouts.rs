//! The wire layouts of the four payload types the link carries: each `#[repr(C)]` struct's
//! fields in order, checked against the struct at compile time (`layout_hash!`), so that a
//! payload changed on one site and not the other is refused, never misread.

use teleop_transport::payload::{BilateralSample, ForceSample, KinematicsSample, TelemetrySample};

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
    x: [f64; 2],
    v: [f64; 2],
    a: [f64; 2],
});

/// `ForceSample`.
pub const FORCE: u64 = with_header!(ForceSample as "teleop::ForceSample" {
    f: [f64; 2],
    input_latency_ns: u64,
    compute_ns: u64,
    input_rejected: u64,
    input_foreign: u64,
});

/// `BilateralSample`.
pub const BILATERAL: u64 = with_header!(BilateralSample as "teleop::BilateralSample" {
    x: [f64; 2],
    v: [f64; 2],
    a: [f64; 2],
    f: [f64; 2],
    index: [f64; 2],
    energy: f64,
});

/// `TelemetrySample`.
pub const TELEMETRY: u64 = with_header!(TelemetrySample as "teleop::TelemetrySample" {
    command: [f64; 2],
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
});
