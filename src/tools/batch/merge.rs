//! `auv-stack batch merge DIR... --out DIR`: one study from its shards. Each shard directory
//! holds the `summary.json` of a `batch --shard K/N`; the merged summary is computed from the
//! union of their per-run rows, exactly as one batch over all the seeds would compute it.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use crate::exit::{CmdResult, Failure};
use crate::observe::summary::{RunRow, Summary};

#[derive(Debug, Args, Clone)]
pub struct MergeArgs {
    /// Shard output directories (each with a summary.json).
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Where the merged summary.json, summary.md and plots go.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// No plots.
    #[arg(long)]
    pub no_plots: bool,
}

impl MergeArgs {
    pub fn run(&self) -> CmdResult {
        let mut digest: Option<(String, &PathBuf)> = None;
        let mut rows: Vec<(RunRow, &PathBuf)> = Vec::new();
        // The study took as long as its slowest shard (they run side by side).
        let mut wall_s: f64 = 0.0;
        for dir in &self.dirs {
            let s = read_summary(dir)?;
            match &digest {
                None => digest = Some((s.mission_digest.clone(), dir)),
                Some((d, first)) if *d != s.mission_digest => {
                    return Err(Failure::bad_input(anyhow::anyhow!(
                        "{}: summary.json mission_digest differs from {}'s: the shards ran different missions",
                        dir.display(),
                        first.display()
                    )));
                }
                Some(_) => {}
            }
            wall_s = wall_s.max(s.wall_s);
            rows.extend(s.per_run.into_iter().map(|r| (r, dir)));
        }
        rows.sort_by_key(|(r, _)| r.seed);
        if let Some(w) = rows.windows(2).find(|w| w[0].0.seed == w[1].0.seed) {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "seed {} is in both {} and {}: shards must not overlap",
                w[0].0.seed,
                w[0].1.display(),
                w[1].1.display()
            )));
        }
        std::fs::create_dir_all(&self.out)
            .with_context(|| format!("cannot create {}", self.out.display()))
            .map_err(Failure::bad_input)?;
        let digest = digest.map(|(d, _)| d).unwrap_or_default();
        let rows = rows.into_iter().map(|(r, _)| r).collect();
        let summary = Summary::from_rows(digest, rows, wall_s);
        super::write_summary(&summary, &self.out, !self.no_plots)
    }
}

fn read_summary(dir: &std::path::Path) -> Result<Summary, Failure> {
    let path = dir.join("summary.json");
    let bytes = std::fs::read(&path)
        .with_context(|| format!("cannot read {}", path.display()))
        .map_err(Failure::bad_input)?;
    serde_json::from_slice(&bytes)
        .with_context(|| format!("{}: not a batch summary", path.display()))
        .map_err(Failure::bad_input)
}
