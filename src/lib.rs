//! teleop: the supervisor, the in-process reference simulation and the run records of a
//! bilateral teleoperation system (Liu & Tavakoli's adaptive inverse-dynamics controller in
//! Lawrence's 4-channel architecture).
//!
//! The roles' tick logic lives in the role crates; this package drives them and records runs.

pub mod bench;
pub mod interrupted;
pub mod mcap_file;
pub mod metrics;
#[cfg(feature = "net")]
pub mod net;
pub mod plots;
pub mod record;
pub mod role;
pub mod sim;
pub mod supervisor;
pub mod sweep;
pub mod table;
pub mod thinned;
pub mod top;
pub mod trace;
