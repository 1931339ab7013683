//! `bench path`: the path planner over many random edges with their generated obstacles,
//! every plan checked by the independent dense checker. `wall_ms` is a call as the process
//! makes it: gathering the edge's a-priori obstacles (the chart's through its spatial index),
//! then planning.

use clap::Args;

use crate::args::MissionArgs;
use crate::exit::{CmdResult, SUCCESS};
use crate::observe::stats::{mean, percentile};
use crate::tools::plan_path::{Checked, check_plan, edge_request};

/// Path planner over many random edges with their generated obstacles.
/// (`--seed S`: the first scenario seed, default 1; 50 edges per scenario.)
#[derive(Debug, Args, Clone)]
pub struct PathArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Number of edges.
    #[arg(long, default_value_t = 1000)]
    pub edges: usize,
    #[arg(long)]
    pub json: bool,
}

impl PathArgs {
    pub fn run(&self) -> CmdResult {
        bench_path(
            &self.mission,
            self.edges,
            self.mission.seed.unwrap_or(1),
            self.json,
        )
    }
}

/// The slowest calls listed (what the tail of `wall_ms` is made of).
const SLOWEST_LISTED: usize = 12;

fn bench_path(args: &MissionArgs, edges: usize, seed: u64, json: bool) -> CmdResult {
    use rand::RngExt;
    let base = args.load()?;
    let mut rng = shared_types::rng::stream(seed, shared_types::rng::Stream::Bench, &[2]);
    let mut cpu = Vec::new();
    let mut wall = Vec::new();
    let mut threads = 1;
    let mut ratios = Vec::new();
    let mut clear_ratios = Vec::new();
    let mut violations = Vec::new();
    let mut free = 0usize;
    let mut feasible = 0usize;
    let mut failures = Vec::new();
    let mut tail = Tail::default();
    let per_scenario = 50;
    let mut scenario = None;
    for k in 0..edges {
        if k % per_scenario == 0 {
            let m = base
                .clone()
                .with_seed(Some(seed + (k / per_scenario) as u64));
            let s = shared_types::Scenario::generate(&m)?;
            scenario = Some((m, s));
        }
        // Set on the first iteration (k = 0) and every `per_scenario` after.
        let Some((m, s)) = scenario.as_ref() else {
            continue;
        };
        let e = s.edges[rng.random_range(0..s.edges.len())];
        let (a, b) = if rng.random::<bool>() {
            (e.from, e.to)
        } else {
            (e.to, e.from)
        };
        let planner = path_planner::PathPlanner::new(m).in_world(s);
        // The call as the path planner's process makes it: gather the edge's a-priori
        // obstacles (generated ones, the chart's that can reach its corridor), then plan.
        let started = std::time::Instant::now();
        let req = edge_request(m, s, a, b, [k as u64, 0, 0])?;
        let out = planner.plan(&req);
        let wall_ms = started.elapsed().as_secs_f64() * 1e3;
        wall.push(wall_ms);
        threads = planner.threads();
        tail.add(serde_json::json!({
            "wall_ms": wall_ms, "seed": s.seed, "from": a, "to": b,
            "attempts": out.attempts, "evaluations": out.evaluations, "hold_s": out.plan.hold_s,
        }));
        let Checked {
            out,
            check,
            planned,
        } = check_plan(&planner, &req, out);
        let straight_clear = straight_is_clear(&req, &planned, planner.speed(), planner.current());
        cpu.push(out.plan.cpu_ms);
        let ratio = out.plan.t_path_s / out.t_straight;
        ratios.push(ratio);
        if straight_clear {
            clear_ratios.push(ratio);
        }
        violations.push(out.plan.violation);
        if out.plan.feasible {
            feasible += 1;
        }
        if check.collision_free {
            free += 1;
        } else {
            failures.push(serde_json::json!({
                "seed": s.seed, "from": a, "to": b,
                "min_clearance_m": check.min_clearance_m,
                "violation": out.plan.violation,
                "obstacle": check.worst_obstacle,
            }));
        }
    }
    let n = edges.max(1);
    let worst = |v: &[f64]| v.iter().copied().fold(0.0f64, f64::max);
    let out = serde_json::json!({
        "edges": edges,
        "seed": seed,
        "threads": threads,
        "wall_ms_p50": percentile(&wall, 0.5),
        "wall_ms_p99": percentile(&wall, 0.99),
        "cpu_ms_p50": percentile(&cpu, 0.5),
        "cpu_ms_p99": percentile(&cpu, 0.99),
        "collision_free_rate": free as f64 / n as f64,
        "mean_time_ratio": mean(&ratios),
        "worst_time_ratio": worst(&ratios),
        "clear_edges": clear_ratios.len(),
        "clear_mean_time_ratio": mean(&clear_ratios),
        "clear_worst_time_ratio": worst(&clear_ratios),
        "mean_violation": mean(&violations),
        "planner_feasible_rate": feasible as f64 / n as f64,
        "failures": failures,
        "calls_by_attempts": tail.by_attempts(),
        "slowest": tail.slowest(),
    });
    if json {
        crate::exit::print_json(&out)?;
    } else {
        print_text(&out, per_scenario);
    }
    Ok(SUCCESS)
}

/// What the tail of `wall_ms` is made of: calls counted by attempts, the slowest listed.
#[derive(Default)]
struct Tail {
    calls: Vec<serde_json::Value>,
}

impl Tail {
    fn add(&mut self, call: serde_json::Value) {
        self.calls.push(call);
    }

    fn by_attempts(&self) -> serde_json::Value {
        let mut counts = std::collections::BTreeMap::<String, usize>::new();
        for c in &self.calls {
            *counts.entry(c["attempts"].to_string()).or_default() += 1;
        }
        serde_json::json!(counts)
    }

    fn slowest(&self) -> Vec<serde_json::Value> {
        let wall = |c: &serde_json::Value| c["wall_ms"].as_f64().unwrap_or(0.0);
        let mut v: Vec<&serde_json::Value> = self.calls.iter().collect();
        v.sort_by(|x, y| wall(y).total_cmp(&wall(x)));
        v.into_iter().take(SLOWEST_LISTED).cloned().collect()
    }
}

/// The summary for a terminal, from the JSON result.
fn print_text(out: &serde_json::Value, per_scenario: usize) {
    let f = |k: &str| out[k].as_f64().unwrap_or(f64::NAN);
    let u = |k: &str| out[k].as_u64().unwrap_or(0);
    let edges = u("edges");
    println!(
        "bench path over {edges} random edges (scenario seeds from {}, {per_scenario} edges each)",
        u("seed")
    );
    println!(
        "  per call on {} thread(s): wall p50 {:.2} ms, p99 {:.2} ms; CPU (all threads) p50 {:.2} ms, p99 {:.2} ms",
        u("threads"),
        f("wall_ms_p50"),
        f("wall_ms_p99"),
        f("cpu_ms_p50"),
        f("cpu_ms_p99")
    );
    println!(
        "  collision-free (independent dense check): {:.2} % of {edges}",
        100.0 * f("collision_free_rate")
    );
    println!(
        "  T_path / T_straight: mean {:.4}, worst {:.4}; on the {} edges whose straight segment is clear: mean {:.4}, worst {:.4}",
        f("mean_time_ratio"),
        f("worst_time_ratio"),
        u("clear_edges"),
        f("clear_mean_time_ratio"),
        f("clear_worst_time_ratio")
    );
    println!(
        "  mean violation {:.6}; planner reports {:.2} % of the paths clear of its own margins",
        f("mean_violation"),
        100.0 * f("planner_feasible_rate")
    );
    for failure in out["failures"].as_array().into_iter().flatten() {
        println!("  failure: {failure}");
    }
}

/// The straight segment, checked densely against the same obstacle model.
fn straight_is_clear(
    req: &path_planner::PathRequest,
    obstacles: &[path_planner::model::PlannedObstacle],
    speed: f64,
    current: [f64; 3],
) -> bool {
    let (a, b) = (req.start, req.end);
    let ctrl: Vec<[f64; 3]> = (0..4)
        .map(|i| {
            let f = i as f64 / 3.0;
            [
                a[0] + f * (b[0] - a[0]),
                a[1] + f * (b[1] - a[1]),
                a[2] + f * (b[2] - a[2]),
            ]
        })
        .collect();
    let line = path_planner::bspline::BSpline::clamped(4, ctrl);
    path_planner::checker::dense_check(&line, req.depart_time_s, speed, current, obstacles)
        .collision_free
}
