//! The running sets on this host, for `teleop top`: every run keeps its iceoryx2 files under
//! its own root (`/tmp/iceoryx2/teleop-<id>`), with its run folder's path beside them; a run
//! is running while a node of it is alive.

use std::path::{Path, PathBuf};

use teleop_transport::stale::{has_live_nodes, run_folder, runs_on_disk};

/// A run with a live process.
#[derive(Debug, Clone, PartialEq)]
pub struct RunningSet {
    /// Its run id.
    pub id: u64,
    /// Its run folder, as its supervisor recorded it.
    pub folder: Option<PathBuf>,
}

impl RunningSet {
    /// The run folder's last component (its timestamp and scenario, by default), or `?`.
    pub fn label(&self) -> String {
        self.folder
            .as_deref()
            .and_then(Path::file_name)
            .map_or_else(|| "?".into(), |n| n.to_string_lossy().into_owned())
    }
}

/// The runs on this host with a live process, by run id.
pub fn running_sets() -> Vec<RunningSet> {
    let mut sets: Vec<RunningSet> = runs_on_disk()
        .into_iter()
        .filter(|&id| has_live_nodes(id))
        .map(|id| RunningSet {
            id,
            folder: run_folder(id),
        })
        .collect();
    sets.sort_by_key(|s| s.id);
    sets
}

/// The set `arg` names: its run id in hex (a unique prefix will do) or its run folder.
pub fn find<'a>(sets: &'a [RunningSet], arg: &str) -> Option<&'a RunningSet> {
    if let Ok(dir) = std::path::absolute(arg)
        && let Some(set) = sets
            .iter()
            .find(|s| s.folder.as_deref() == Some(dir.as_path()))
    {
        return Some(set);
    }
    let arg = arg.to_ascii_lowercase();
    let mut by_id = sets
        .iter()
        .filter(|s| format!("{:016x}", s.id).starts_with(&arg));
    match (by_id.next(), by_id.next()) {
        (Some(set), None) if !arg.is_empty() => Some(set),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_is_found_by_its_id_a_unique_prefix_or_its_folder() {
        let folder = std::path::absolute("runs/a").unwrap();
        let sets = [
            RunningSet {
                id: 0x00ab_0000_0000_0001,
                folder: Some(folder.clone()),
            },
            RunningSet {
                id: 0x00ac_0000_0000_0002,
                folder: None,
            },
        ];
        assert_eq!(find(&sets, "00ab000000000001"), Some(&sets[0]));
        assert_eq!(find(&sets, "00AC"), Some(&sets[1]));
        // Both start with 00a: not one set.
        assert_eq!(find(&sets, "00a"), None);
        assert_eq!(find(&sets, "runs/a"), Some(&sets[0]));
        assert_eq!(find(&sets, "ff"), None);
        assert_eq!(sets[0].label(), "a");
        assert_eq!(sets[1].label(), "?");
    }
}
