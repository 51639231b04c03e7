//! The design's walls, checked from the manifests and the sources: the model and the roles
//! know nothing of the transport, the model nothing of files or URDF, role crates meet only
//! through channels, the record, the reference and the sweep know nothing of processes, the
//! supervisor nothing of the network, the terminal or figures, nothing reaches back up to the
//! binary, and every channel name is written in one source file, the topology.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use teleop_scenario::topology::{CHANNELS, START, STATUS, SUPERVISOR_INBOX};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The workspace crates: package name → folder.
fn members() -> Vec<(String, PathBuf)> {
    let root: toml::Table = read_toml(&Path::new(ROOT).join("Cargo.toml"));
    let members = root["workspace"]["members"].as_array().unwrap();
    let mut all: Vec<(String, PathBuf)> = members
        .iter()
        .map(|m| {
            let dir = Path::new(ROOT).join(m.as_str().unwrap());
            let manifest: toml::Table = read_toml(&dir.join("Cargo.toml"));
            (
                manifest["package"]["name"].as_str().unwrap().to_string(),
                dir,
            )
        })
        .collect();
    all.push(("teleop".into(), PathBuf::from(ROOT)));
    all
}

fn read_toml(path: &Path) -> toml::Table {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The normal (not dev, not optional) dependencies of the crate in `dir`.
fn dependencies(dir: &Path) -> BTreeSet<String> {
    let manifest = read_toml(&dir.join("Cargo.toml"));
    let Some(deps) = manifest.get("dependencies").and_then(|d| d.as_table()) else {
        return BTreeSet::new();
    };
    deps.iter()
        .filter(|(_, spec)| {
            !spec
                .get("optional")
                .and_then(|o| o.as_bool())
                .unwrap_or(false)
        })
        .map(|(name, _)| name.clone())
        .collect()
}

/// Every crate reachable from `name` through normal dependencies, itself excluded.
fn reachable(name: &str) -> BTreeSet<String> {
    let members = members();
    let dir_of = |n: &str| members.iter().find(|(m, _)| m == n).map(|(_, d)| d.clone());
    let mut seen = BTreeSet::new();
    let mut todo = vec![name.to_string()];
    while let Some(n) = todo.pop() {
        let Some(dir) = dir_of(&n) else { continue };
        for dep in dependencies(&dir) {
            if seen.insert(dep.clone()) {
                todo.push(dep);
            }
        }
    }
    seen
}

const ROLES: [&str; 4] = [
    "teleop-master",
    "teleop-slave",
    "teleop-operator",
    "teleop-environment",
];

#[test]
fn the_model_depends_on_nalgebra_alone() {
    let dir = Path::new(ROOT).join("shared/model");
    assert_eq!(dependencies(&dir), BTreeSet::from(["nalgebra".to_string()]));
}

#[test]
fn the_model_never_reads_urdf() {
    // The model knows nothing of files: a robot description becomes a `Chain` in teleop-urdf,
    // the one crate that depends on urdf-rs (and its XML readers).
    let reach = reachable("teleop-model");
    for forbidden in ["urdf-rs", "teleop-urdf"] {
        assert!(
            !reach.contains(forbidden),
            "teleop-model reaches {forbidden}: {reach:?}"
        );
    }
    for (krate, dir) in members() {
        let urdf = dependencies(&dir).contains("urdf-rs");
        assert!(
            !urdf || krate == "teleop-urdf",
            "{krate} depends on urdf-rs"
        );
    }
}

#[test]
fn roles_and_the_scenario_never_reach_the_transport() {
    for krate in ROLES.iter().chain(&["teleop-model", "teleop-scenario"]) {
        let reach = reachable(krate);
        for forbidden in ["iceoryx2", "teleop-transport", "teleop-tick", "libc", "nix"] {
            assert!(
                !reach.contains(forbidden),
                "{krate} reaches {forbidden}: {reach:?}"
            );
        }
    }
}

#[test]
fn the_wire_format_stays_pure() {
    // Frames, sequences and clocks are tested alone; the link process brings the I/O.
    let reach = reachable("teleop-wire");
    for forbidden in ["iceoryx2", "teleop-transport", "libc", "nix"] {
        assert!(
            !reach.contains(forbidden),
            "teleop-wire reaches {forbidden}: {reach:?}"
        );
    }
}

#[test]
fn role_crates_do_not_import_each_other() {
    for krate in ROLES {
        let reach = reachable(krate);
        for other in ROLES.iter().filter(|&&o| o != krate) {
            assert!(!reach.contains(*other), "{krate} reaches {other}");
        }
    }
}

#[test]
fn the_record_the_reference_and_the_sweep_never_reach_the_transport() {
    // They run inside a supervisor and inside `teleop sim` and `teleop sweep` alike: pure.
    for krate in [
        "teleop-record",
        "teleop-reference",
        "teleop-plots",
        "teleop-sweep",
    ] {
        let reach = reachable(krate);
        for forbidden in [
            "iceoryx2",
            "teleop-transport",
            "teleop-tick",
            "teleop-rundir",
            "teleop-supervisor",
            "zenoh",
            "libc",
            "nix",
        ] {
            assert!(
                !reach.contains(forbidden),
                "{krate} reaches {forbidden}: {reach:?}"
            );
        }
    }
}

#[test]
fn the_supervisor_never_reaches_the_network_the_terminal_or_figures() {
    // A site's link is its own process and `teleop top` a viewer; figures are drawn after a run.
    let reach = reachable("teleop-supervisor");
    for forbidden in [
        "zenoh",
        "teleop-link",
        "ratatui",
        "teleop-top",
        "plotters",
        "teleop-plots",
        "teleop-sweep",
        "teleop-bench",
        "clap",
    ] {
        assert!(
            !reach.contains(forbidden),
            "teleop-supervisor reaches {forbidden}: {reach:?}"
        );
    }
}

#[test]
fn nothing_reaches_back_up_to_the_binary_or_a_command() {
    // Commands sit on the libraries, never the other way: the binary is `teleop` alone, and no
    // library reaches a command crate other than through the binary.
    let commands = ["teleop-sweep", "teleop-bench", "teleop-top"];
    for (krate, _) in members().iter().filter(|(n, _)| n != "teleop") {
        let reach = reachable(krate);
        assert!(!reach.contains("teleop"), "{krate} reaches the binary");
        for command in commands.iter().filter(|&&c| c != krate) {
            assert!(!reach.contains(*command), "{krate} reaches {command}");
        }
    }
}

#[test]
fn zenoh_comes_in_through_the_link_alone() {
    // One optional dependency of the binary (feature `net`) instead of cfg sites everywhere.
    for (krate, dir) in members() {
        let manifest = read_toml(&dir.join("Cargo.toml"));
        let Some(deps) = manifest.get("dependencies").and_then(|d| d.as_table()) else {
            continue;
        };
        let has_zenoh = deps.contains_key("zenoh");
        let allowed = ["teleop-link", "teleop-bench"].contains(&krate.as_str());
        assert!(!has_zenoh || allowed, "{krate} depends on zenoh");
        if has_zenoh && krate != "teleop-link" {
            let optional = deps["zenoh"].get("optional").and_then(|o| o.as_bool());
            assert_eq!(optional, Some(true), "{krate}: zenoh must be optional");
        }
    }
}

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let path = entry.path();
        if path.is_dir() {
            sources(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn every_channel_name_is_written_once_in_the_topology() {
    let mut files = Vec::new();
    for (_, dir) in members() {
        sources(&dir.join("src"), &mut files);
    }
    let names = CHANNELS
        .iter()
        .map(|c| c.name)
        .chain([START, SUPERVISOR_INBOX, STATUS]);
    for name in names {
        let quoted = format!("\"{name}\"");
        let holders: Vec<&PathBuf> = files
            .iter()
            .filter(|f| std::fs::read_to_string(f).unwrap().contains(&quoted))
            .collect();
        assert_eq!(holders.len(), 1, "{name} is written in {holders:?}");
        assert!(
            holders[0].ends_with("shared/scenario/src/topology.rs"),
            "{name} is written in {holders:?}"
        );
    }
}
