//! docs/clients.md's payload tables against the Rust structs: every field's offset
//! (`offset_of!`), its type, each struct's size and `type_name`, and that the fields listed tile
//! the struct, so that a field added, moved or retyped fails here until the doc says so.

use std::collections::BTreeMap;

use teleop_transport::payload::{
    BilateralSample, ForceSample, Header, KinematicsSample, LinkSample, ReadySample,
    RecordedSample, StartSample, TelemetrySample, type_name_of,
};

/// One struct as Rust has it: `type_name`, size, and per field (name, offset, size, type).
struct Layout {
    type_name: &'static str,
    size: usize,
    fields: Vec<(&'static str, usize, usize, String)>,
}

/// The field's type as the doc writes it: Rust's name with paths dropped (`Header`, `[f64; 2]`).
fn short(type_name: &str) -> String {
    type_name
        .split(['[', ']', ';', ' '])
        .fold(type_name.to_string(), |name, part| match part.rsplit_once("::") {
            Some((path, _)) => name.replace(&format!("{path}::"), ""),
            None => name,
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

fn rust_layouts() -> Vec<Layout> {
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
            drift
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
            last_heard_ns
        }),
    ]
}

/// A documented struct: its size and per field (offset, name, type).
type Documented = (usize, Vec<(usize, String, String)>);

/// docs/clients.md's tables: a heading "`teleop::Name` (N bytes)", then rows
/// "| offset | `field` | `type` | unit | meaning |".
fn documented() -> BTreeMap<String, Documented> {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/clients.md"))
        .unwrap();
    let mut out: BTreeMap<String, Documented> = BTreeMap::new();
    let mut current: Option<String> = None;
    let unquote = |s: &str| s.trim().trim_matches('`').to_string();
    for line in doc.lines() {
        if line.starts_with('#') {
            current = None;
            let Some((name, rest)) = line.trim_start_matches('#').trim().split_once(" (") else {
                continue;
            };
            let Some(bytes) = rest.split_once(" bytes)") else {
                continue;
            };
            let name = unquote(name);
            out.insert(name.clone(), (bytes.0.parse().unwrap(), Vec::new()));
            current = Some(name);
        } else if let Some(name) = &current {
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            if let [_, offset, field, ty, ..] = cells[..]
                && let Ok(offset) = offset.parse::<usize>()
            {
                let entry = out.get_mut(name).unwrap();
                entry.1.push((offset, unquote(field), unquote(ty)));
            }
        }
    }
    out
}

#[test]
fn every_payload_is_documented_as_the_compiler_lays_it_out() {
    let doc = documented();
    let layouts = rust_layouts();
    assert_eq!(
        doc.keys().collect::<Vec<_>>(),
        {
            let mut names: Vec<&str> = layouts.iter().map(|l| l.type_name).collect();
            names.sort();
            names
        },
        "documented structs"
    );
    for layout in &layouts {
        let (size, fields) = &doc[layout.type_name];
        assert_eq!(*size, layout.size, "{} size", layout.type_name);
        // The fields listed tile the struct: none is left out.
        let mut end = 0;
        for (name, offset, size, _) in &layout.fields {
            assert_eq!(*offset, end, "{}.{name} follows the field before it", layout.type_name);
            end = offset + size;
        }
        assert_eq!(end, layout.size, "{}: fields listed", layout.type_name);
        let rust: Vec<(usize, String, String)> = layout
            .fields
            .iter()
            .map(|(name, offset, _, ty)| (*offset, name.to_string(), ty.clone()))
            .collect();
        assert_eq!(fields, &rust, "{} in docs/clients.md", layout.type_name);
    }
}

#[test]
fn field_types_read_as_the_doc_writes_them() {
    assert_eq!(short("[[u64; 2]; 8]"), "[[u64; 2]; 8]");
    assert_eq!(short("teleop_transport::payload::Header"), "Header");
    assert_eq!(short("[f64; 3]"), "[f64; 3]");
}
