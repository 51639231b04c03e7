//! Runs whose supervisor was killed cannot remove their own files; the next supervisor does.
//! A run is stale when none of its iceoryx2 nodes is alive any more.

use iceoryx2::prelude::*;

use super::kind::Runtime;
use super::service::{remove_run_files, run_config};

/// The run ids that have a root folder under `/tmp/iceoryx2`.
fn runs_on_disk() -> Vec<u64> {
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

/// Whether any node of run `run_id` is still alive.
fn has_live_node(run_id: u64) -> bool {
    let Ok(config) = run_config(run_id) else {
        return true;
    };
    let mut alive = false;
    let listed = Node::<Runtime>::list(&config, |state| {
        if let NodeState::Alive(_) = state {
            alive = true;
        }
        CallbackProgression::Continue
    });
    // When in doubt, leave it alone.
    alive || listed.is_err()
}

/// Removes the files of every run none of whose processes is alive. Returns the run ids removed.
pub fn remove_stale_runs() -> Vec<u64> {
    runs_on_disk()
        .into_iter()
        .filter(|&id| !has_live_node(id))
        .inspect(|&id| remove_run_files(id))
        .collect()
}
