//! What a run leaves behind and how it is measured: the report (Table 1), batch summaries,
//! the MCAP log and the live Foxglove view, plots, the monitors (local, and the shore view over zenoh) and the statistics
//! helpers they share. Nothing here starts a process.

pub mod fleet_scene;
pub mod live;
pub mod mcap_log;
pub mod mission_view;
pub mod monitor;
pub mod plots;
pub mod raw_schema;
pub mod report;
pub mod scene;
pub mod shore;
pub mod stats;
pub mod summary;
