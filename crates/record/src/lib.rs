//! The record of a run, in the form every driver shares: the trace's rows, the metrics kept as
//! running sums, the summary (`summary.json`), latency percentiles and the terminal tables, and the run's outcome. Nothing here knows iceoryx2 or a process.

pub mod decimal;
pub mod latency;
pub mod metrics;
pub mod outcome;
pub mod summary;
pub mod table;
pub mod thinned;
pub mod trace;
