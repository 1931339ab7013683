//! `plan-route`: one call of the outer layer from the command line.

use clap::Args;
use route_planner::{RoutePlanner, RouteRequest};
use shared_types::mission::RouteSolver;
use shared_types::{Mission, Scenario};

use crate::args::MissionArgs;
use crate::exit::{CmdResult, Failure, SUCCESS};

/// Plan one route with the outer layer (PSO or the exact solver).
#[derive(Debug, Args, Clone)]
pub struct PlanRouteArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Solver; the mission's `route_planner.solver` when omitted.
    #[arg(long, value_enum)]
    pub solver: Option<SolverArg>,
    /// Start waypoint (re-planning from WP); the mission's start when omitted.
    #[arg(long, value_name = "WP")]
    pub from: Option<u32>,
    /// Time budget in seconds; the mission's T_available when omitted.
    #[arg(long, value_name = "S")]
    pub t_available: Option<f64>,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum SolverArg {
    Pso,
    Exact,
}

impl From<SolverArg> for RouteSolver {
    fn from(s: SolverArg) -> RouteSolver {
        match s {
            SolverArg::Pso => RouteSolver::Pso,
            SolverArg::Exact => RouteSolver::Exact,
        }
    }
}

impl PlanRouteArgs {
    pub fn run(&self) -> CmdResult {
        let (mission, scenario) = self.mission.load_scenario()?;
        let solver = self.solver.map_or(mission.route_planner.solver, Into::into);
        plan_route(
            &mission,
            &scenario,
            solver,
            self.from,
            self.t_available,
            self.json,
        )
    }
}

fn plan_route(
    mission: &Mission,
    scenario: &Scenario,
    solver: RouteSolver,
    from: Option<u32>,
    t_available: Option<f64>,
    json: bool,
) -> CmdResult {
    let planner = RoutePlanner::new(mission, scenario);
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
            v["gap"] = serde_json::json!(p.gap());
        }
        crate::exit::print_json(&v)?;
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
            match (out.proven, p.upper_bound) {
                (Some(true), _) => ", proven optimal".to_string(),
                (Some(false), Some(ub)) => format!(
                    ", not proven optimal: upper bound {ub:.2}, gap {:.1} %",
                    100.0 * p.gap().unwrap_or(0.0)
                ),
                _ => String::new(),
            }
        );
    }
    Ok(SUCCESS)
}
