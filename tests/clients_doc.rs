//! docs/clients.md's and docs/drivers.md's payload tables against the Rust structs: every field's offset
//! (`offset_of!`), its type, each struct's size and `type_name`, and that the fields listed tile
//! the struct, so that a field added, moved or retyped fails here until the doc says so.

use crate::common;

use std::collections::BTreeMap;

use common::layouts::{rust_layouts, short};

/// A documented struct: its size and per field (offset, name, type).
type Documented = (usize, Vec<(usize, String, String)>);

/// The two pages' tables: a heading "`teleop::Name` (N bytes)", then rows
/// "| offset | `field` | `type` | unit | meaning |".
fn documented() -> BTreeMap<String, Documented> {
    let doc = ["clients.md", "drivers.md"]
        .map(|page| {
            let path = format!("{}/docs/{page}", env!("CARGO_MANIFEST_DIR"));
            std::fs::read_to_string(path).unwrap()
        })
        .join("\n");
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
            assert_eq!(
                *offset, end,
                "{}.{name} follows the field before it",
                layout.type_name
            );
            end = offset + size;
        }
        assert_eq!(end, layout.size, "{}: fields listed", layout.type_name);
        let rust: Vec<(usize, String, String)> = layout
            .fields
            .iter()
            .map(|(name, offset, _, ty)| (*offset, name.to_string(), ty.clone()))
            .collect();
        assert_eq!(fields, &rust, "{} in docs/", layout.type_name);
    }
}

#[test]
fn field_types_read_as_the_doc_writes_them() {
    assert_eq!(short("[[u64; 2]; 8]"), "[[u64; 2]; 8]");
    assert_eq!(short("teleop_transport::payload::Header"), "Header");
    assert_eq!(short("[f64; 3]"), "[f64; 3]");
}
