//! Commands that work without a running stack: planners called once (`plan-route`,
//! `plan-path`), benchmarks, Monte-Carlo batches, the mission file and scenario, and looking
//! at a finished run (`plot`, `check-log`).

pub mod batch;
pub mod bench;
pub mod fleet;
pub mod inspect;
pub mod mission;
pub mod mission_io;
pub mod plan_path;
pub mod plan_route;
