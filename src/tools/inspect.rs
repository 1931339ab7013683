//! `plot`, `check-log`: look at what a run left in its directory.

use std::path::PathBuf;

use clap::Args;

use crate::exit::{CmdResult, Failure, SUCCESS};

/// Write a run directory's plots (SVG and PNG): map, depth, path calls, time budget.
#[derive(Debug, Args, Clone)]
pub struct PlotArgs {
    /// The run directory.
    pub run_dir: PathBuf,
}

impl PlotArgs {
    pub fn run(&self) -> CmdResult {
        let written =
            crate::observe::plots::run_plots(&self.run_dir).map_err(Failure::bad_input)?;
        println!(
            "wrote {} (SVG and PNG) in {}",
            written.join(", "),
            self.run_dir.display()
        );
        Ok(SUCCESS)
    }
}

/// Read a run's mission.mcap back and check every message: Foxglove's (protobuf) decoded with
/// the SDK's types, the stack's own (JSON) against their schemas.
#[derive(Debug, Args, Clone)]
pub struct CheckLogArgs {
    /// The MCAP file (or a run directory holding mission.mcap).
    pub path: PathBuf,
}

impl CheckLogArgs {
    pub fn run(&self) -> CmdResult {
        let file = if self.path.is_dir() {
            self.path.join("mission.mcap")
        } else {
            self.path.clone()
        };
        let counts = crate::observe::mcap_log::check(&file)
            .map_err(|e| Failure::bad_input(anyhow::anyhow!(e)))?;
        let total: u64 = counts.values().map(|c| c.messages).sum();
        for (topic, c) in &counts {
            println!(
                "{topic:<20} {:>7} messages  {} ({})",
                c.messages, c.schema, c.encoding
            );
        }
        println!(
            "{}: {total} messages, all valid against their schemas",
            file.display()
        );
        Ok(SUCCESS)
    }
}
