//! The payload structs as the compiler lays them out (`offset_of!`, `size_of`, `type_name`),
//! for the tests that hold docs/clients.md, docs/drivers.md and tap.py's ctypes structures against them.

use teleop_transport::payload::{
    BilateralSample, ChannelStatus, ContactSample, ForceSample, Header, HopSample,
    JointCommandSample, JointStateSample, KinematicsSample, LinkSample, ReadySample,
    RecordedSample, RobotStatus, StartSample, StatusSample, TelemetrySample, type_name_of,
};

/// One struct as Rust has it: `type_name`, size, and per field (name, offset, size, type).
pub struct Layout {
    pub type_name: &'static str,
    pub size: usize,
    pub fields: Vec<(&'static str, usize, usize, String)>,
}

/// The field's type as the doc writes it: Rust's name with paths dropped (`Header`, `[f64; 2]`).
pub fn short(type_name: &str) -> String {
    type_name
        .split(['[', ']', ';', ' '])
        .fold(type_name.to_string(), |name, part| {
            match part.rsplit_once("::") {
                Some((path, _)) => name.replace(&format!("{path}::"), ""),
                None => name,
            }
        })
}

fn size_and_type<T, F>(_: fn(&T) -> &F) -> (usize, String) {
    (size_of::<F>(), short(std::any::type_name::<F>()))
}

macro_rules! layout {
    ($ty:ty { $($field:ident),+ $(,)? }) => {{
        Layout {
            type_name: type_name_of::<$ty>(),
            size: size_of::<$ty>(),
            fields: vec![$({
                let (size, ty) = size_and_type(|s: &$ty| &s.$field);
                (stringify!($field), core::mem::offset_of!($ty, $field), size, ty)
            }),+],
        }
    }};
}

pub fn rust_layouts() -> Vec<Layout> {
    vec![
        layout!(Header {
            run_id,
            tick,
            seq,
            publish_ns,
            flags,
            hop_ns
        }),
        layout!(KinematicsSample { header, x, v, a }),
        layout!(ForceSample {
            header,
            f,
            input_latency_ns,
            compute_ns,
            input_rejected,
            input_foreign
        }),
        layout!(BilateralSample {
            header,
            x,
            v,
            a,
            f,
            index,
            energy
        }),
        layout!(ContactSample {
            header,
            normal,
            offset,
            stiffness,
            damping,
            confidence
        }),
        layout!(TelemetrySample {
            header,
            command,
            theta,
            health,
            trip,
            local_latency_ns,
            remote_latency_ns,
            wake_late_ns,
            compute_ns,
            tick_ns,
            late_inputs,
            deadline_misses,
            local_rejected,
            remote_rejected,
            local_foreign,
            remote_foreign,
            energy_observed,
            energy_dissipated,
            drift,
            joints,
            reserved,
            q,
            torque,
            masses,
            clamped
        }),
        layout!(JointStateSample {
            header,
            joints,
            measured,
            q,
            qd,
            wrench
        }),
        layout!(JointCommandSample {
            header,
            joints,
            clamped,
            tau,
            wrench
        }),
        layout!(StartSample {
            header,
            t0_ns,
            first_tick,
            to_pid,
            reserved,
            pins
        }),
        layout!(ReadySample {
            header,
            pid,
            process,
            outputs,
            t0_ns
        }),
        layout!(RecordedSample { header, ticks }),
        layout!(LinkSample {
            header,
            offset_ns,
            uncertainty_ns,
            round_trip_p50_ns,
            round_trip_p99_ns,
            pings,
            sent,
            received,
            lost,
            reordered,
            rejected,
            last_heard_ns,
            dropped_local
        }),
        layout!(HopSample {
            header,
            channel,
            hop_ns
        }),
        layout!(StatusSample {
            header,
            ticks,
            elapsed_ns,
            mode,
            state,
            scenario,
            channels,
            robots,
            faults,
            last_faults,
            outcome,
            cost_ns
        }),
        layout!(ChannelStatus {
            rate_hz,
            p50_ns,
            p99_ns,
            max_ns,
            received,
            lost,
            late,
            rejected,
            foreign
        }),
        layout!(RobotStatus {
            health,
            trip,
            first_safe_tick,
            joints,
            reserved,
            estimates,
            tracking_error,
            deadline_misses,
            late_inputs
        }),
    ]
}
