//! `auv-stack batch`: many missions (Monte-Carlo over seeds), J at a time, each an ordinary
//! `auv-stack run` with its own run id and directory; then `summary.json` and `summary.md`.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use serde::Serialize;

use crate::cli::MissionArgs;
use crate::exit::{CmdResult, Failure, SUCCESS};
use crate::report::Report;
use crate::stats::{mean, percentile};

#[derive(Debug, Args, Clone)]
pub struct BatchArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Inclusive seed range A..B.
    #[arg(long)]
    pub seeds: String,
    /// Missions run at the same time.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Output directory (one sub-directory per seed, plus the summaries).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Keep every run's mission.mcap (off by default: a few MB per run).
    #[arg(long)]
    pub keep_logs: bool,
    /// No plots.
    #[arg(long)]
    pub no_plots: bool,
}

/// One mission of the batch, as summarised.
#[derive(Debug, Clone, Serialize)]
pub struct RunRow {
    pub seed: u64,
    pub exit_code: Option<i32>,
    pub success: bool,
    pub status: String,
    pub collisions: u32,
    pub total_weight: f64,
    /// The exact solver's optimum for the mission's initial plan (same expected times).
    pub initial_optimum: f64,
    pub mission_time_s: f64,
    pub t_available_s: f64,
    pub t_remaining_s: f64,
    pub replans: u32,
    pub route_calls: usize,
    pub path_calls: usize,
    /// Path calls whose plan starts with a loiter (a hold or a helix; flown or not).
    pub loiter_plans: usize,
    pub restarts: u32,
    pub wall_s: f64,
    /// Mean route-planner cost over the mission's calls (paper Fig. 11).
    pub mean_route_cost: f64,
    pub final_route_cost: f64,
    #[serde(skip)]
    pub route_cpu_ms: Vec<f64>,
    #[serde(skip)]
    pub path_cpu_ms: Vec<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub runs: usize,
    pub succeeded: usize,
    pub success_rate: f64,
    pub collisions: u32,
    pub failed_seeds: Vec<u64>,
    pub mean_mission_time_ratio: f64,
    pub mean_t_remaining_ratio: f64,
    pub max_t_remaining_ratio: f64,
    pub mean_total_weight: f64,
    pub mean_weight_ratio_to_initial_optimum: f64,
    pub min_weight_ratio_to_initial_optimum: f64,
    pub mean_replans: f64,
    pub route_cpu_ms_p50: f64,
    pub route_cpu_ms_p99: f64,
    pub path_cpu_ms_p50: f64,
    pub path_cpu_ms_p99: f64,
    /// Missions with at least one loiter plan.
    pub missions_with_loiter_plans: usize,
    pub restarts: u32,
    pub wall_s: f64,
    pub per_run: Vec<RunRow>,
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

fn start(exe: &Path, args: &BatchArgs, seed: u64) -> anyhow::Result<Running> {
    let dir = args.out.join(format!("seed-{seed}"));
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
    Ok(Running {
        seed,
        child: cmd.spawn().context("cannot start a mission")?,
    })
}

fn row(args: &BatchArgs, seed: u64, code: Option<i32>) -> Result<RunRow, Failure> {
    let dir = args.out.join(format!("seed-{seed}"));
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
        route_cpu_ms: report.route_calls.iter().map(|c| c.cpu_ms).collect(),
        path_cpu_ms: report.path_calls.iter().map(|c| c.cpu_ms).collect(),
    })
}

pub fn batch(args: &BatchArgs) -> CmdResult {
    let (a, b) = crate::bench::parse_seed_range(&args.seeds)
        .map_err(|e| Failure::bad_input(anyhow::anyhow!("--seeds: {e}")))?;
    if args.jobs == 0 {
        return Err(Failure::bad_input(anyhow::anyhow!(
            "--jobs must be at least 1"
        )));
    }
    args.mission.load_scenario()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))
        .map_err(Failure::bad_input)?;
    let exe = std::env::current_exe().map_err(Failure::internal)?;
    let started = Instant::now();
    let mut pending: Vec<u64> = (a..=b).rev().collect();
    let mut running: Vec<Running> = Vec::new();
    let mut done: Vec<(u64, Option<i32>)> = Vec::new();
    let total = pending.len();
    while !pending.is_empty() || !running.is_empty() {
        while running.len() < args.jobs {
            let Some(seed) = pending.pop() else { break };
            running.push(start(&exe, args, seed).map_err(Failure::internal)?);
        }
        let mut i = 0;
        while i < running.len() {
            if let Ok(Some(status)) = running[i].child.try_wait() {
                let r = running.swap_remove(i);
                done.push((r.seed, status.code()));
                eprintln!(
                    "[{:>3}/{total}] seed {} finished ({status}) after {:.0} s",
                    done.len(),
                    r.seed,
                    started.elapsed().as_secs_f64()
                );
            } else {
                i += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    done.sort();
    let rows: Vec<RunRow> = done
        .iter()
        .map(|(seed, code)| row(args, *seed, *code))
        .collect::<Result<_, _>>()?;
    let ratios: Vec<f64> = rows
        .iter()
        .map(|r| {
            if r.initial_optimum > 0.0 {
                r.total_weight / r.initial_optimum
            } else {
                1.0
            }
        })
        .collect();
    let rem: Vec<f64> = rows
        .iter()
        .map(|r| r.t_remaining_s / r.t_available_s.max(1e-9))
        .collect();
    let route_cpu: Vec<f64> = rows.iter().flat_map(|r| r.route_cpu_ms.clone()).collect();
    let path_cpu: Vec<f64> = rows.iter().flat_map(|r| r.path_cpu_ms.clone()).collect();
    let succeeded = rows.iter().filter(|r| r.success).count();
    let summary = Summary {
        runs: rows.len(),
        succeeded,
        success_rate: succeeded as f64 / rows.len().max(1) as f64,
        collisions: rows.iter().map(|r| r.collisions).sum(),
        failed_seeds: rows.iter().filter(|r| !r.success).map(|r| r.seed).collect(),
        mean_mission_time_ratio: mean(
            &rows
                .iter()
                .map(|r| r.mission_time_s / r.t_available_s.max(1e-9))
                .collect::<Vec<_>>(),
        ),
        mean_t_remaining_ratio: mean(&rem),
        max_t_remaining_ratio: rem.iter().copied().fold(0.0, f64::max),
        mean_total_weight: mean(&rows.iter().map(|r| r.total_weight).collect::<Vec<_>>()),
        mean_weight_ratio_to_initial_optimum: mean(&ratios),
        min_weight_ratio_to_initial_optimum: ratios.iter().copied().fold(f64::INFINITY, f64::min),
        mean_replans: mean(
            &rows
                .iter()
                .map(|r| f64::from(r.replans))
                .collect::<Vec<_>>(),
        ),
        route_cpu_ms_p50: percentile(&route_cpu, 0.5),
        route_cpu_ms_p99: percentile(&route_cpu, 0.99),
        path_cpu_ms_p50: percentile(&path_cpu, 0.5),
        path_cpu_ms_p99: percentile(&path_cpu, 0.99),
        missions_with_loiter_plans: rows.iter().filter(|r| r.loiter_plans > 0).count(),
        restarts: rows.iter().map(|r| r.restarts).sum(),
        wall_s: started.elapsed().as_secs_f64(),
        per_run: rows,
    };
    let json = serde_json::to_string_pretty(&summary).map_err(Failure::internal)?;
    std::fs::write(args.out.join("summary.json"), json).map_err(Failure::internal)?;
    std::fs::write(args.out.join("summary.md"), markdown(&summary)).map_err(Failure::internal)?;
    if !args.no_plots {
        crate::plots::batch_plots(&summary, &args.out).map_err(Failure::internal)?;
    }
    println!("{}", markdown_head(&summary));
    println!("summaries in {}", args.out.display());
    Ok(SUCCESS)
}

fn markdown_head(s: &Summary) -> String {
    format!(
        "{} missions: {} succeeded ({:.1} %), {} collisions; mission time / T_available {:.3} (T_remaining {:.1} % on average, at most {:.1} %); total weight {:.2} on average, {:.3} of the initial plan's optimum (worst {:.3}); {:.2} re-plans per mission; route-planner CPU p50 {:.2} ms / p99 {:.2} ms, path-planner CPU p50 {:.2} ms / p99 {:.2} ms; {} missions planned a loiter; {} restarts; {:.0} s wall",
        s.runs,
        s.succeeded,
        100.0 * s.success_rate,
        s.collisions,
        s.mean_mission_time_ratio,
        100.0 * s.mean_t_remaining_ratio,
        100.0 * s.max_t_remaining_ratio,
        s.mean_total_weight,
        s.mean_weight_ratio_to_initial_optimum,
        s.min_weight_ratio_to_initial_optimum,
        s.mean_replans,
        s.route_cpu_ms_p50,
        s.route_cpu_ms_p99,
        s.path_cpu_ms_p50,
        s.path_cpu_ms_p99,
        s.missions_with_loiter_plans,
        s.restarts,
        s.wall_s
    )
}

fn markdown(s: &Summary) -> String {
    let mut m = String::from("# Batch summary\n\n");
    m.push_str(&markdown_head(s));
    m.push_str("\n\n| seed | status | collisions | weight | optimum (initial plan) | mission time s | T_remaining s | re-plans | route calls | path calls | loiter plans | restarts |\n|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in &s.per_run {
        m.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.1} | {:.1} | {} | {} | {} | {} | {} |\n",
            r.seed,
            r.status,
            r.collisions,
            r.total_weight,
            r.initial_optimum,
            r.mission_time_s,
            r.t_remaining_s,
            r.replans,
            r.route_calls,
            r.path_calls,
            r.loiter_plans,
            r.restarts
        ));
    }
    m
}
