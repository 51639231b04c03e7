//! A run folder's files: `run.mcap` (every sample as it came, for Foxglove and Lichtblick),
//! `run.json` (for outside clients), the recovery of a run whose supervisor was killed, from what
//! its files hold, and `teleop sim`'s in-process run recorded into its folder.

pub mod frames;
pub mod layout;
pub mod mcap_file;
pub mod recover;
pub mod run_info;
pub mod sim;
