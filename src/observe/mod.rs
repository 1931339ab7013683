//! What a run leaves behind and how it is measured: the report (Table 1), batch summaries,
//! the MCAP log, plots, and the statistics helpers they share. Nothing here starts a process.

pub mod mcap_log;
pub mod monitor;
pub mod plots;
pub mod report;
pub mod stats;
pub mod summary;
