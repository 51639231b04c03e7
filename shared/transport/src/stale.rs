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
    let Ok(config) = run_config(run_id) else {
        return false;
    };
    let (mut dead, mut other) = (0, 0);
    let listed = Node::<Runtime>::list(&config, |state| {
        match state {
            NodeState::Dead(_) => dead += 1,
            _ => other += 1,
        }
        CallbackProgression::Continue
    });
    listed.is_ok() && dead > 0 && other == 0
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
/// the same stale run at once, and only the one whose rename takes the file away gets it.
/// `None`: no folder recorded, or another process has it.
pub fn claim_run_folder(run_id: u64) -> Option<PathBuf> {
    let folder = run_folder(run_id)?;
    let root = root_dir(run_id);
    let claimed = root.join(format!("{RUN_FOLDER}.claimed-{}", std::process::id()));
    std::fs::rename(root.join(RUN_FOLDER), claimed)
        .ok()
        .map(|()| folder)
}
