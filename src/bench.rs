//! `bench route|path|emulator|ipc`: measurements over many seeds. Use `--release`.

use route_planner::feasibility::violations;
use route_planner::{RoutePlanner, RouteRequest};
use shared_types::mission::RouteSolver;

use crate::cli::MissionArgs;
use crate::exit::{CmdResult, Failure, SUCCESS};
use crate::stats::{mean, percentile};

/// Parse `A..B` (inclusive) or a single seed.
pub fn parse_seed_range(s: &str) -> Result<(u64, u64), String> {
    let parse = |x: &str| {
        x.trim()
            .parse::<u64>()
            .map_err(|_| format!("invalid seed {x:?} in range {s:?}"))
    };
    match s.split_once("..") {
        Some((a, b)) => {
            let (a, b) = (parse(a)?, parse(b.trim_start_matches('='))?);
            if a > b {
                Err(format!("empty seed range {s:?}"))
            } else {
                Ok((a, b))
            }
        }
        None => parse(s).map(|a| (a, a)),
    }
}

pub fn bench_route(args: &MissionArgs, seeds: (u64, u64), json: bool) -> CmdResult {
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
    for seed in seeds.0..=seeds.1 {
        let mission = base.clone().with_seed(Some(seed));
        let scenario = shared_types::Scenario::generate(&mission)?;
        let planner = RoutePlanner::new(&mission, &scenario);
        let req = RouteRequest {
            from: scenario.start,
            t_available_s: scenario.t_available_s,
            visited: vec![scenario.start],
            route_version: 1,
            ..Default::default()
        };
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
    }
    let n = ratios.len();
    let worst_ratio = worst.map_or(1.0, |w| w.1);
    let out = serde_json::json!({
        "seeds": n,
        "seed_range": [seeds.0, seeds.1],
        "pso": {
            "cpu_ms_p50": percentile(&pso_ms, 0.5),
            "cpu_ms_p99": percentile(&pso_ms, 0.99),
            "mean_weight": mean(&pso_w),
        },
        "exact": {
            "cpu_ms_p50": percentile(&exact_ms, 0.5),
            "cpu_ms_p99": percentile(&exact_ms, 0.99),
            "mean_weight": mean(&exact_w),
            "proven": proven,
        },
        "mean_ratio": mean(&ratios),
        "worst_ratio": worst_ratio,
        "worst_seed": worst.map(|w| w.0),
        "feasible_rate": feasible as f64 / checked.max(1) as f64,
    });
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&out).map_err(Failure::internal)?
        );
    } else {
        println!(
            "bench route over seeds {}..{} ({n} seeds)",
            seeds.0, seeds.1
        );
        println!("            cpu p50 ms  cpu p99 ms  mean weight");
        println!(
            "  pso       {:>10.3}  {:>10.3}  {:>11.3}",
            percentile(&pso_ms, 0.5),
            percentile(&pso_ms, 0.99),
            mean(&pso_w)
        );
        println!(
            "  exact     {:>10.3}  {:>10.3}  {:>11.3}   proven optimal: {proven}/{n}",
            percentile(&exact_ms, 0.5),
            percentile(&exact_ms, 0.99),
            mean(&exact_w)
        );
        println!(
            "  PSO/exact weight ratio: mean {:.4}, worst {:.4} (seed {})",
            mean(&ratios),
            worst_ratio,
            worst.map_or(0, |w| w.0)
        );
        println!("  feasible (independent five-criteria check): {feasible}/{checked}");
    }
    Ok(SUCCESS)
}
