//! The files of a run folder that carry the transport's payloads: `run.mcap` (every sample as it
//! came, for Foxglove and Lichtblick), `run.json` (for outside clients), and the recovery of a
//! run whose supervisor was killed, from what its files hold.

pub mod mcap_file;
pub mod recover;
pub mod run_info;
