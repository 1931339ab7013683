//! What a run leaves behind and how it is measured: the report (Table 1), batch summaries,
//! the MCAP log, plots, the monitors (local, and the shore view over zenoh) and the statistics
//! helpers they share. Nothing here starts a process.

pub mod mcap_log;
pub mod monitor;
pub mod plots;
pub mod report;
pub mod shore;
pub mod stats;
pub mod summary;
