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
            match out.proven {
                Some(true) => ", proven optimal",
                Some(false) => ", NOT proven optimal",
                None => "",
            }
        );
    }
    Ok(SUCCESS)
}

/// The a-priori obstacle estimates of edge a–b at departure time 0, and the request.
pub fn edge_request(
    mission: &shared_types::Mission,
    scenario: &shared_types::Scenario,
    a: u32,
    b: u32,
    keys: [u64; 3],
) -> Result<path_planner::PathRequest, Failure> {
    let wp = |id: u32| {
        scenario
            .waypoint(id)
            .map(|w| w.pos())
            .ok_or_else(|| Failure::bad_input(anyhow::anyhow!("waypoint {id} does not exist")))
    };
    let (start, end) = (wp(a)?, wp(b)?);
    if a == b {
        return Err(Failure::bad_input(anyhow::anyhow!(
            "--from and --to must differ"
        )));
    }
    let growth = shared_types::obstacle::drift_sigma_growth(
        mission.current.sigma_mps,
        mission.simulation.dt_s,
    );
    let obstacles = scenario
        .edge_obstacles(mission, a, b)
        .iter()
        .map(|s| shared_types::domain::ObstacleEstimate::from_spec(s, 0.0, growth))
        .collect();
    Ok(path_planner::PathRequest {
        from: a,
        to: b,
        start,
        end,
        depart_time_s: 0.0,
        obstacles,
        keys,
        hold_budget_s: f64::INFINITY,
    })
}

pub fn plan_path(args: &MissionArgs, from: Option<u32>, to: Option<u32>, json: bool) -> CmdResult {
    let (mission, scenario) = args.load_scenario()?;
    let from = from.unwrap_or(scenario.start);
    let to = to.unwrap_or(scenario.destination);
    let req = edge_request(&mission, &scenario, from, to, [1, 0, 0])?;
    let planner = path_planner::PathPlanner::new(&mission);
    let out = planner.plan(&req);
    let planned = planner.planned_obstacles(&req.obstacles);
    let check = path_planner::checker::dense_check_plan(
        &out.plan,
        &out.spline,
        planner.speed(),
        planner.current(),
        &planned,
    );
    let p = &out.plan;
    if json {
        let samples: Vec<serde_json::Value> = p
            .samples
            .iter()
            .map(|(t, q)| serde_json::json!({"t": t, "x": q[0], "y": q[1], "z": q[2]}))
            .collect();
        let obstacles: Vec<serde_json::Value> = req
            .obstacles
            .iter()
            .map(|o| {
                serde_json::json!({
                    "id": o.id, "kind": o.kind.as_str(),
                    "x": o.position[0], "y": o.position[1], "z": o.position[2],
                    "radius": o.radius,
                    "vx": o.velocity[0], "vy": o.velocity[1], "vz": o.velocity[2],
                    "sigma_growth": o.sigma_growth,
                })
            })
            .collect();
        let v = serde_json::json!({
            "from": from,
            "to": to,
            "seed": scenario.seed,
            "t_path_s": p.t_path_s,
            "hold_s": p.hold_s,
            "t_straight_s": out.t_straight,
            "violation": p.violation,
            "dynamics_excess": out.dynamics_excess,
            "feasible": p.feasible,
            "collision_free": check.collision_free,
            "min_clearance_m": check.min_clearance_m,
            "cost": p.cost,
            "cpu_ms": p.cpu_ms,
            "attempts": out.attempts,
            "evaluations": out.evaluations,
            "control_points": p.control_points,
            "samples": samples,
            "obstacles": obstacles,
            "history": out.history,
        });
        crate::exit::print_json(&v)?;
    } else {
        println!(
            "path {from}->{to}: T_path {:.1} s (hold {:.1} s; straight {:.1} s, x{:.4}), violation {:.5}, {} (dense check: min clearance {:.1} m), {} obstacles, CPU {:.2} ms, {} attempt(s)",
            p.t_path_s,
            p.hold_s,
            out.t_straight,
            p.t_path_s / out.t_straight,
            p.violation,
            if check.collision_free {
                "collision-free"
            } else {
                "COLLIDES"
            },
            check.min_clearance_m,
            req.obstacles.len(),
            p.cpu_ms,
            out.attempts
        );
    }
    Ok(SUCCESS)
}
