//! `auv-stack batch`: many missions (Monte-Carlo over seeds), J at a time, each an ordinary
//! `auv-stack run` with its own run id and directory; then `summary.json` and `summary.md`.
//! `--shard K/N` runs every N-th seed from the K-th (an array job on any scheduler);
//! `batch merge` ([`merge`]) joins the shards' summaries into one.

mod merge;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;

use crate::args::{MissionArgs, SeedRange};
use crate::exit::{CmdResult, Failure, SUCCESS};
use crate::observe::report::Report;
use crate::observe::stats::mean;
use crate::observe::summary::{RunRow, Summary};

#[derive(Debug, Args, Clone)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct BatchArgs {
    #[command(subcommand)]
    pub command: Option<BatchCommand>,
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Inclusive seed range A..B.
    #[arg(long, required = true)]
    pub seeds: Option<SeedRange>,
    /// Only every N-th seed of the range, from the K-th (K in 1..=N).
    #[arg(long, value_name = "K/N")]
    pub shard: Option<Shard>,
    /// Missions run at the same time.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Output directory (one sub-directory per seed, plus the summaries).
    #[arg(long, value_name = "DIR", required = true)]
    pub out: Option<PathBuf>,
    /// Keep every run's mission.mcap (off by default: a few MB per run).
    #[arg(long)]
    pub keep_logs: bool,
    /// No plots.
    #[arg(long)]
    pub no_plots: bool,
}

#[derive(Debug, clap::Subcommand, Clone)]
pub enum BatchCommand {
    /// Join the summaries of shard directories into one summary.json, summary.md and plots.
    Merge(merge::MergeArgs),
}

/// `K/N`: the K-th of N shards.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shard {
    pub k: u64,
    pub n: u64,
}

impl Shard {
    /// Seeds of `range` at positions K − 1, K − 1 + N, ...
    pub fn seeds(self, range: SeedRange) -> Vec<u64> {
        range
            .seeds()
            .enumerate()
            .filter(|(i, _)| *i as u64 % self.n == self.k - 1)
            .map(|(_, s)| s)
            .collect()
    }
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("invalid shard {s:?}: expected K/N with 1 <= K <= N");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (k, n) = (
            k.trim().parse::<u64>().map_err(|_| bad())?,
            n.trim().parse::<u64>().map_err(|_| bad())?,
        );
        if k == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

/// BLAKE3 of the mission with its seed cleared, as hex: shards of one study share it.
pub fn mission_digest(mission: &shared_types::Mission) -> Result<String, Failure> {
    let text = mission
        .clone()
        .with_seed(Some(0))
        .to_toml_string()
        .map_err(Failure::internal)?;
    Ok(blake3::hash(text.as_bytes()).to_hex().to_string())
}

/// Progress on stderr: a bar with the ETA on a terminal, one plain line per mission otherwise
/// (a log file or a scheduler's output).
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    total: usize,
}

impl Progress {
    fn new(total: usize) -> Progress {
        use std::io::IsTerminal;
        let bar = std::io::stderr().is_terminal().then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            if let Ok(style) = indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} missions, {elapsed} elapsed, ETA {eta} {msg}",
            ) {
                bar.set_style(style);
            }
            bar
        });
        Progress { bar, total }
    }

    fn finished(&self, n: usize, seed: u64, status: std::process::ExitStatus, started: Instant) {
        match &self.bar {
            Some(bar) => {
                bar.set_position(n as u64);
                bar.set_message(format!("(seed {seed}: {status})"));
            }
            None => eprintln!(
                "[{n:>3}/{}] seed {seed} finished ({status}) after {:.0} s",
                self.total,
                started.elapsed().as_secs_f64()
            ),
        }
    }

    fn clear(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

struct Running {
    seed: u64,
    child: Child,
}

impl Drop for Running {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

fn start(
    exe: &Path,
    args: &BatchArgs,
    out: &Path,
    path_threads: Option<usize>,
    seed: u64,
) -> anyhow::Result<Running> {
    let dir = out.join(format!("seed-{seed}"));
    std::fs::create_dir_all(&dir)?;
    let log = std::fs::File::create(dir.join("launcher.log"))?;
    let log2 = log.try_clone()?;
    let mut cmd = Command::new(exe);
    cmd.args([
        "run",
        "--quiet",
        "--lockstep",
        "--seed",
        &seed.to_string(),
        "--out",
    ])
    .arg(&dir)
    .stdin(Stdio::null())
    .stdout(Stdio::from(log))
    .stderr(Stdio::from(log2));
    if let Some(m) = &args.mission.mission {
        cmd.arg("--mission").arg(m);
    }
    if !args.keep_logs {
        cmd.arg("--no-mcap");
    }
    cmd.arg("--no-plots");
    if let Some(n) = path_threads {
        cmd.arg("--path-threads").arg(n.to_string());
    }
    Ok(Running {
        seed,
        child: cmd.spawn().context("cannot start a mission")?,
    })
}

fn row(args: &BatchArgs, out: &Path, seed: u64, code: Option<i32>) -> Result<RunRow, Failure> {
    let dir = out.join(format!("seed-{seed}"));
    let report: Report = std::fs::read(dir.join("report.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or_default();
    let mission = args.mission.load()?.with_seed(Some(seed));
    let scenario = shared_types::Scenario::generate(&mission)?;
    let planner = route_planner::RoutePlanner::new(&mission, &scenario);
    let req = route_planner::RouteRequest::mission_start(&scenario);
    let initial_optimum = planner
        .plan(&req, shared_types::mission::RouteSolver::Exact)
        .map(|o| o.plan.weight)
        .unwrap_or(0.0);
    let costs: Vec<f64> = report.route_calls.iter().map(|c| c.cost).collect();
    let reaction = report
        .latency
        .get("replan_reaction")
        .cloned()
        .unwrap_or_default();
    Ok(RunRow {
        seed,
        exit_code: code,
        success: report.success,
        // The same spelling as report.json's "status".
        status: report
            .status
            .and_then(|s| serde_json::to_value(s).ok())
            .and_then(|v| v.as_str().map(str::to_owned))
            .unwrap_or_else(|| "no report".into()),
        collisions: report.collisions,
        total_weight: report.total_weight,
        initial_optimum,
        mission_time_s: report.mission_time_s,
        t_available_s: report.t_available_s,
        t_remaining_s: report.t_remaining_s,
        replans: report.replans,
        route_calls: report.route_calls.len(),
        path_calls: report.path_calls.len(),
        loiter_plans: report.path_calls.iter().filter(|c| c.hold_s > 0.0).count(),
        restarts: report.restarts.values().sum(),
        wall_s: report.wall_s,
        mean_route_cost: mean(&costs),
        final_route_cost: costs.last().copied().unwrap_or(0.0),
        prediction: [
            report.prediction.pairs,
            report.prediction.in_bound,
            report.prediction.within_3_sigma,
        ],
        route_cpu_ms: report.route_calls.iter().map(|c| c.cpu_ms).collect(),
        path_cpu_ms: report.path_calls.iter().map(|c| c.cpu_ms).collect(),
        replan_reactions: reaction.count,
        replan_reaction_ms_p50: reaction.p50_us / 1e3,
        replan_reaction_ms_max: reaction.max_us / 1e3,
    })
}

impl BatchArgs {
    pub fn run(&self) -> CmdResult {
        if let Some(BatchCommand::Merge(m)) = &self.command {
            return m.run();
        }
        // clap requires both without a subcommand.
        let (Some(seeds), Some(out)) = (self.seeds, self.out.as_deref()) else {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "batch needs --seeds A..B and --out DIR"
            )));
        };
        let seeds = match self.shard {
            Some(shard) => shard.seeds(seeds),
            None => seeds.seeds().collect(),
        };
        batch(self, &seeds, out)
    }
}

fn batch(args: &BatchArgs, seeds: &[u64], out: &Path) -> CmdResult {
    if args.jobs == 0 {
        return Err(Failure::bad_input(anyhow::anyhow!(
            "--jobs must be at least 1"
        )));
    }
    let (mission, _) = args.mission.load_scenario()?;
    let digest = mission_digest(&mission)?;
    // The swarm's helper threads spin while a swarm runs: with several missions at once,
    // share the cores between them instead of oversubscribing (the plans are the same); a
    // mission that fits its share keeps its own thread counts.
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let share = (cores / args.jobs).max(1);
    let wanted = mission
        .path_planner
        .thread_count()
        .max(mission.path_planner.urgent_thread_count());
    let path_threads = (wanted > share).then_some(share);
    std::fs::create_dir_all(out)
        .with_context(|| format!("cannot create {}", out.display()))
        .map_err(Failure::bad_input)?;
    let exe = std::env::current_exe().map_err(Failure::internal)?;
    let started = Instant::now();
    let mut pending: Vec<u64> = seeds.iter().rev().copied().collect();
    let mut running: Vec<Running> = Vec::new();
    let mut done: Vec<(u64, Option<i32>)> = Vec::new();
    let total = pending.len();
    let progress = Progress::new(total);
    while !pending.is_empty() || !running.is_empty() {
        while running.len() < args.jobs {
            let Some(seed) = pending.pop() else { break };
            running.push(start(&exe, args, out, path_threads, seed).map_err(Failure::internal)?);
        }
        let mut i = 0;
        while i < running.len() {
            if let Ok(Some(status)) = running[i].child.try_wait() {
                let r = running.swap_remove(i);
                done.push((r.seed, status.code()));
                progress.finished(done.len(), r.seed, status, started);
            } else {
                i += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    progress.clear();
    done.sort();
    let rows: Vec<RunRow> = done
        .iter()
        .map(|(seed, code)| row(args, out, *seed, *code))
        .collect::<Result<_, _>>()?;
    let summary = Summary::from_rows(digest, rows, started.elapsed().as_secs_f64());
    write_summary(&summary, out, !args.no_plots)
}

/// summary.json, summary.md and (with `plots`) Fig. 10–12 in `out`, and the headline.
fn write_summary(summary: &Summary, out: &Path, plots: bool) -> CmdResult {
    let json = serde_json::to_string_pretty(summary).map_err(Failure::internal)?;
    std::fs::write(out.join("summary.json"), json).map_err(Failure::internal)?;
    std::fs::write(out.join("summary.md"), summary.markdown()).map_err(Failure::internal)?;
    if plots {
        crate::observe::plots::batch_plots(summary, out).map_err(Failure::internal)?;
    }
    println!("{}", summary.headline());
    println!("summaries in {}", out.display());
    Ok(SUCCESS)
}
