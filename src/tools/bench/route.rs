//! `bench route`: the PSO router against the exact solver over many seeds.

use clap::Args;
use route_planner::feasibility::violations;
use route_planner::{RoutePlanner, RouteRequest};
use shared_types::mission::RouteSolver;

use crate::args::{MissionArgs, SeedRange};
use crate::exit::{CmdResult, Failure, SUCCESS};
use crate::observe::stats::{mean, percentile};

/// PSO vs exact route planner over many seeds.
#[derive(Debug, Args, Clone)]
pub struct RouteArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Inclusive seed range A..B.
    #[arg(long, default_value = "1..100")]
    pub seeds: SeedRange,
    #[arg(long)]
    pub json: bool,
}

impl RouteArgs {
    pub fn run(&self) -> CmdResult {
        bench_route(&self.mission, self.seeds, self.json)
    }
}

fn bench_route(args: &MissionArgs, seeds: SeedRange, json: bool) -> CmdResult {
    let base = args.load()?;
    let mut pso_ms = Vec::new();
    let mut exact_ms = Vec::new();
    let mut pso_w = Vec::new();
    let mut exact_w = Vec::new();
    let mut ratios = Vec::new();
    let mut proven = 0u64;
    let mut feasible = 0u64;
    let mut checked = 0u64;
    let mut worst: Option<(u64, f64)> = None;
    let mut solver_ratios = Vec::new();
    let mut gaps = Vec::new();
    let mut solver_worst: Option<(u64, f64)> = None;
    for seed in seeds.seeds() {
        let mission = base.clone().with_seed(Some(seed));
        let scenario = shared_types::Scenario::generate(&mission)?;
        let planner = RoutePlanner::new(&mission, &scenario);
        let req = RouteRequest::mission_start(&scenario);
        let p = planner
            .plan(&req, RouteSolver::Pso)
            .map_err(Failure::internal)?;
        let e = planner
            .plan(&req, RouteSolver::Exact)
            .map_err(Failure::internal)?;
        for plan in [&p.plan, &e.plan] {
            checked += 1;
            let v = violations(
                &scenario,
                &plan.waypoints,
                scenario.start,
                scenario.destination,
                scenario.t_available_s,
                planner.time_factor(),
                planner.current(),
                &planner.forbidden(&req),
            );
            if v.is_empty() && plan.feasible {
                feasible += 1;
            } else {
                eprintln!("seed {seed}: {:?} route infeasible: {v:?}", plan.solver);
            }
        }
        if e.proven == Some(true) {
            proven += 1;
        }
        gaps.push(e.plan.gap().unwrap_or(0.0));
        pso_ms.push(p.plan.cpu_ms);
        exact_ms.push(e.plan.cpu_ms);
        pso_w.push(p.plan.weight);
        exact_w.push(e.plan.weight);
        let ratio = if e.plan.weight > 0.0 {
            p.plan.weight / e.plan.weight
        } else {
            1.0
        };
        if worst.is_none_or(|(_, r)| ratio < r) {
            worst = Some((seed, ratio));
        }
        ratios.push(ratio);
        // The mission's solver against the best route either solver found for the seed.
        let best = p.plan.weight.max(e.plan.weight);
        let own = match base.route_planner.solver {
            RouteSolver::Pso => p.plan.weight,
            RouteSolver::Exact => e.plan.weight,
        };
        let r = if best > 0.0 { own / best } else { 1.0 };
        if solver_worst.is_none_or(|(_, w)| r < w) {
            solver_worst = Some((seed, r));
        }
        solver_ratios.push(r);
    }
    let n = ratios.len();
    let pso_worst = worst.map_or(1.0, |w| w.1);
    // The route planner's own quality is that of the mission's solver, against the best
    // route either solver found for each seed.
    let solver = base.route_planner.solver;
    let (mean_ratio, worst_ratio) = (mean(&solver_ratios), solver_worst.map_or(1.0, |w| w.1));
    let worst_seed = solver_worst.filter(|w| w.1 < 1.0).map(|w| w.0);
    let out = serde_json::json!({
        "seeds": n,
        "seed_range": [seeds.first, seeds.last],
        "solver": solver.as_str(),
        "pso": {
            "cpu_ms_p50": percentile(&pso_ms, 0.5),
            "cpu_ms_p99": percentile(&pso_ms, 0.99),
            "mean_weight": mean(&pso_w),
            "mean_ratio": mean(&ratios),
            "worst_ratio": pso_worst,
            "worst_seed": worst.map(|w| w.0),
        },
        "exact": {
            "cpu_ms_p50": percentile(&exact_ms, 0.5),
            "cpu_ms_p99": percentile(&exact_ms, 0.99),
            "mean_weight": mean(&exact_w),
            "proven": proven,
            "gap_mean": mean(&gaps),
            "gap_max": gaps.iter().copied().fold(0.0, f64::max),
        },
        "mean_ratio": mean_ratio,
        "worst_ratio": worst_ratio,
        "worst_seed": worst_seed,
        "feasible_rate": feasible as f64 / checked.max(1) as f64,
    });
    if json {
        crate::exit::print_json(&out)?;
    } else {
        print_table(&out, checked);
    }
    Ok(SUCCESS)
}

/// The benchmark's JSON as the table it prints without `--json`.
fn print_table(out: &serde_json::Value, checked: u64) {
    let f = |a: &str, b: &str| out[a][b].as_f64().unwrap_or(f64::NAN);
    println!(
        "bench route over seeds {}..{} ({} seeds)",
        out["seed_range"][0], out["seed_range"][1], out["seeds"]
    );
    println!("            cpu p50 ms  cpu p99 ms  mean weight");
    for solver in ["pso", "exact"] {
        print!(
            "  {solver:<9} {:>10.3}  {:>10.3}  {:>11.3}",
            f(solver, "cpu_ms_p50"),
            f(solver, "cpu_ms_p99"),
            f(solver, "mean_weight")
        );
        if solver == "exact" {
            print!(
                "   proven optimal: {}/{}",
                out["exact"]["proven"], out["seeds"]
            );
        }
        println!();
    }
    println!(
        "  PSO/exact weight ratio: mean {:.4}, worst {:.4} (seed {}); the mission's solver is {}",
        f("pso", "mean_ratio"),
        f("pso", "worst_ratio"),
        out["pso"]["worst_seed"],
        out["solver"].as_str().unwrap_or("?")
    );
    let feasible = (out["feasible_rate"].as_f64().unwrap_or(0.0) * checked as f64).round();
    println!("  feasible (independent five-criteria check): {feasible}/{checked}");
}
