//! `plan-route` (and later `plan-path`): one planner call from the command line.

use route_planner::{RoutePlanner, RouteRequest};
use shared_types::mission::RouteSolver;

use crate::cli::MissionArgs;
use crate::exit::{CmdResult, Failure, SUCCESS};

pub fn plan_route(
    args: &MissionArgs,
    solver: Option<RouteSolver>,
    from: Option<u32>,
    t_available: Option<f64>,
    json: bool,
) -> CmdResult {
    let (mission, scenario) = args.load_scenario()?;
    let solver = solver.unwrap_or(mission.route_planner.solver);
    let planner = RoutePlanner::new(&mission, &scenario);
    let from = from.unwrap_or(scenario.start);
    let req = RouteRequest {
        from,
        t_available_s: t_available.unwrap_or(scenario.t_available_s),
        visited: vec![from],
        route_version: 1,
        ..Default::default()
    };
    let out = planner.plan(&req, solver).map_err(Failure::bad_input)?;
    let p = &out.plan;
    if json {
        let mut v = serde_json::json!({
            "solver": solver.as_str(),
            "seed": scenario.seed,
            "from": from,
            "destination": scenario.destination,
            "route": p.waypoints,
            "edge_expected_s": p.edge_expected_s,
            "task_count": out.task_count,
            "weight": p.weight,
            "cost": p.cost,
            "t_route_s": p.t_route_s,
            "t_available_s": p.t_available_s,
            "feasible": p.feasible,
            "cpu_ms": p.cpu_ms,
        });
        if solver == RouteSolver::Pso {
            v["history"] = serde_json::json!(out.history);
        }
        if let Some(proven) = out.proven {
            v["proven"] = serde_json::json!(proven);
            v["upper_bound"] = serde_json::json!(out.upper_bound);
        }
        println!(
            "{}",
            serde_json::to_string_pretty(&v).map_err(Failure::internal)?
        );
    } else {
        println!(
            "{} route {}: {} tasks, weight {}, T_route {:.1} s of {:.1} s, cost {:.4}, {} , CPU {:.2} ms{}",
            solver.as_str(),
            p.waypoints
                .iter()
                .map(|w| w.to_string())
                .collect::<Vec<_>>()
                .join("-"),
            out.task_count,
            p.weight,
            p.t_route_s,
            p.t_available_s,
            p.cost,
            if p.feasible { "valid" } else { "INVALID" },
            p.cpu_ms,
            match out.proven {
                Some(true) => ", proven optimal",
                Some(false) => ", NOT proven optimal",
                None => "",
            }
        );
    }
    Ok(SUCCESS)
}
