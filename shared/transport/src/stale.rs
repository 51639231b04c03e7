//! Runs whose supervisor was killed cannot remove their own files; the next supervisor does.
//! A run is stale when it has iceoryx2 nodes and all of them are dead.
//!
//! Before a stale run's files go, the next supervisor may want to finish its run folder (a
//! killed supervisor wrote no `summary.json`): each supervisor leaves the folder's path in its
//! run's root (`run-folder`), so `stale_runs`, `claim_run_folder`, then `remove_run_files`.

use std::io::Write;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

use iceoryx2::prelude::*;

use super::kind::Runtime;
use super::service::{remove_run_files, root_dir, run_config};

/// The file in a run's root that holds its run folder's absolute path.
pub const RUN_FOLDER: &str = "run-folder";

/// The run ids that have a root folder under `/tmp/iceoryx2`.
pub fn runs_on_disk() -> Vec<u64> {
    std::fs::read_dir("/tmp/iceoryx2")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            u64::from_str_radix(name.strip_prefix("teleop-")?, 16).ok()
        })
        .collect()
}

/// Whether run `run_id` is certainly over: it has nodes and every one of them is dead. A run
/// without a node, or with one that is not plainly dead, may be one starting right now (its
/// folder appears before its nodes are complete): removing its files would break it, so it is
/// left alone, as is any doubt.
pub fn is_over(run_id: u64) -> bool {
    node_states(run_id).is_some_and(|(dead, other)| dead > 0 && other == 0)
}

/// Run `run_id`'s nodes: how many are dead, how many are not; `None` if they cannot be listed.
fn node_states(run_id: u64) -> Option<(usize, usize)> {
    let config = run_config(run_id).ok()?;
    let (mut dead, mut other) = (0, 0);
    Node::<Runtime>::list(&config, |state| {
        match state {
            NodeState::Dead(_) => dead += 1,
            _ => other += 1,
        }
        CallbackProgression::Continue
    })
    .ok()?;
    Some((dead, other))
}

/// Whether any process of run `run_id` is alive (a node not dead); false for a run without
/// nodes, or whose nodes cannot be listed.
pub fn has_live_nodes(run_id: u64) -> bool {
    node_states(run_id).is_some_and(|(_, live)| live > 0)
}

/// The runs all of whose processes are dead: their files may go (`remove_run_files`).
pub fn stale_runs() -> Vec<u64> {
    runs_on_disk()
        .into_iter()
        .filter(|&id| is_over(id))
        .collect()
}

/// Removes the files of every run all of whose processes are dead. Returns the run ids removed.
pub fn remove_stale_runs() -> Vec<u64> {
    stale_runs()
        .into_iter()
        .inspect(|&id| remove_run_files(id))
        .collect()
}

/// Leaves `folder` (made absolute here) in run `run_id`'s root, for whoever finds the run
/// stale. Call once the run's session exists (it creates the root); the file goes with the
/// root. Written aside and renamed, so that a reader never sees half a path.
pub fn record_run_folder(run_id: u64, folder: &Path) -> std::io::Result<()> {
    let folder = std::path::absolute(folder)?;
    let root = root_dir(run_id);
    let aside = root.join(format!("{RUN_FOLDER}.{}", std::process::id()));
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(&aside)?;
    file.write_all(folder.as_os_str().as_bytes())?;
    drop(file);
    std::fs::rename(&aside, root.join(RUN_FOLDER))
}

/// The run folder recorded for run `run_id`, if any.
pub fn run_folder(run_id: u64) -> Option<PathBuf> {
    let bytes = std::fs::read(root_dir(run_id).join(RUN_FOLDER)).ok()?;
    Some(PathBuf::from(std::ffi::OsStr::from_bytes(&bytes)))
}

/// The run folder of stale run `run_id`, to this process alone: several supervisors may find
/// the same stale run at once, and only the one whose rename takes the file away gets it. A
/// claim whose claimer died before removing the run's files (killed while it recovered the
/// folder) is taken over the same way. `None`: no folder recorded, or a live process has it.
pub fn claim_run_folder(run_id: u64) -> Option<PathBuf> {
    let root = root_dir(run_id);
    let mine = root.join(claim_name(std::process::id()));
    let candidates = std::iter::once(root.join(RUN_FOLDER)).chain(abandoned_claims(&root));
    for file in candidates {
        let Ok(bytes) = std::fs::read(&file) else {
            continue;
        };
        if std::fs::rename(&file, &mine).is_ok() {
            return Some(PathBuf::from(std::ffi::OsStr::from_bytes(&bytes)));
        }
    }
    None
}

fn claim_name(pid: u32) -> String {
    format!("{RUN_FOLDER}.claimed-{pid}")
}

/// The claims in `root` whose claimer is gone.
fn abandoned_claims(root: &Path) -> Vec<PathBuf> {
    let prefix = claim_name(0);
    let prefix = prefix.trim_end_matches('0');
    std::fs::read_dir(root)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| {
            let name = e.file_name();
            let pid = name
                .to_str()
                .and_then(|n| n.strip_prefix(prefix)?.parse().ok());
            // No process by that id any more (a recycled id only delays the takeover).
            pid.is_some_and(|pid: u32| !Path::new(&format!("/proc/{pid}")).exists())
        })
        .map(|e| e.path())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_is_claimed_once_and_a_dead_claimer_s_claim_taken_over() {
        // A root of no run (no nodes): no supervisor takes it for stale meanwhile.
        let id = u64::from(std::process::id()) << 32 | 0x5eed;
        let root = root_dir(id);
        std::fs::create_dir_all(&root).unwrap();
        // Removed however the test ends.
        struct Remove(PathBuf);
        impl Drop for Remove {
            fn drop(&mut self) {
                let _ = std::fs::remove_dir_all(&self.0);
            }
        }
        let _remove = Remove(root.clone());
        record_run_folder(id, Path::new("/some/run")).unwrap();
        assert_eq!(run_folder(id).as_deref(), Some(Path::new("/some/run")));
        assert_eq!(
            claim_run_folder(id).as_deref(),
            Some(Path::new("/some/run"))
        );
        // Held by this live process: nobody else gets it.
        assert_eq!(claim_run_folder(id), None);
        // Left by a process that is gone.
        let mut dead = std::process::Command::new("true").spawn().unwrap();
        dead.wait().unwrap();
        let mine = root.join(claim_name(std::process::id()));
        std::fs::rename(&mine, root.join(claim_name(dead.id()))).unwrap();
        assert_eq!(
            claim_run_folder(id).as_deref(),
            Some(Path::new("/some/run"))
        );
        assert!(mine.exists());
    }
}
