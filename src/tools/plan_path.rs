//! `plan-path`: one call of the inner layer from the command line, for an edge against its
//! a-priori obstacles.

use clap::Args;
use path_planner::checker::{DenseCheck, dense_check_plan};
use path_planner::model::PlannedObstacle;
use path_planner::{PathOutcome, PathPlanner, PathRequest};
use shared_types::{Mission, Scenario};

use crate::args::MissionArgs;
use crate::exit::{CmdResult, Failure, SUCCESS};

/// Plan one local path with the inner layer for an edge, against its a-priori obstacles.
#[derive(Debug, Args, Clone)]
pub struct PlanPathArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Edge start waypoint; the mission's start when omitted.
    #[arg(long, value_name = "WP")]
    pub from: Option<u32>,
    /// Edge end waypoint; the mission's destination when omitted.
    #[arg(long, value_name = "WP")]
    pub to: Option<u32>,
    #[arg(long)]
    pub json: bool,
}

impl PlanPathArgs {
    pub fn run(&self) -> CmdResult {
        let (mission, scenario) = self.mission.load_scenario()?;
        let from = self.from.unwrap_or(scenario.start);
        let to = self.to.unwrap_or(scenario.destination);
        let req = edge_request(&mission, &scenario, from, to, [1, 0, 0])?;
        plan_path(&mission, &scenario, &req, self.json)
    }
}

/// The request of edge `a` → `b` leaving its waypoint at t = 0 among its a-priori obstacles,
/// as the path planner's process would make it (hold budget included).
pub fn edge_request(
    mission: &Mission,
    scenario: &Scenario,
    a: u32,
    b: u32,
    keys: [u64; 3],
) -> Result<PathRequest, Failure> {
    let obstacles = PathRequest::apriori_obstacles(mission, scenario, a, b, 0.0);
    PathRequest::for_edge(mission, scenario, a, b, None, 0.0, obstacles, keys)
        .map_err(|e| Failure::bad_input(anyhow::anyhow!("--from {a} --to {b}: {e}")))
}

/// One planning call, and its plan checked by the independent dense checker against the
/// obstacles as the planner predicts them.
pub struct Checked {
    pub out: PathOutcome,
    pub check: DenseCheck,
    pub planned: Vec<PlannedObstacle>,
}

pub fn plan_and_check(planner: &PathPlanner, req: &PathRequest) -> Checked {
    check_plan(planner, req, planner.plan(req))
}

/// The dense check of a plan `out` made for `req`.
pub fn check_plan(planner: &PathPlanner, req: &PathRequest, out: PathOutcome) -> Checked {
    let planned = planner.planned_obstacles(&req.obstacles);
    let check = dense_check_plan(
        &out.plan,
        &out.spline,
        planner.speed(),
        planner.current(),
        &planned,
    );
    Checked {
        out,
        check,
        planned,
    }
}

fn plan_path(mission: &Mission, scenario: &Scenario, req: &PathRequest, json: bool) -> CmdResult {
    let (from, to) = (req.from, req.to);
    let Checked { out, check, .. } =
        plan_and_check(&PathPlanner::new(mission).in_world(scenario), req);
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
