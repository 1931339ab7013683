//! `fleet plan`: a fleet's allocation of one mission's tasks, without running it.

use clap::Args;
use route_planner::{RoutePlanner, RouteRequest};
use shared_types::{Mission, Scenario};

use crate::args::MissionArgs;
use crate::exit::{CmdResult, Failure, SUCCESS};

#[derive(Debug, Args, Clone)]
pub struct FleetPlanArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Vehicles in the fleet.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=64))]
    pub vehicles: u32,
    #[arg(long)]
    pub json: bool,
}

/// One vehicle's part of an [`Allocation`].
#[derive(Debug, Clone)]
pub struct VehicleShare {
    pub name: String,
    pub start: u32,
    pub destination: u32,
    /// Its planned route (waypoint ids), `None` when it has no feasible route.
    pub route: Option<Vec<u32>>,
    pub weight: f64,
    pub t_route_s: Option<f64>,
    pub t_available_s: f64,
    /// The tasks it collects, `[from, to]`.
    pub tasks: Vec<[u32; 2]>,
}

/// A fleet's split of one mission's tasks: each task to at most one vehicle, each route
/// within its vehicle's budget (`route_planner::team`).
#[derive(Debug, Clone)]
pub struct Allocation {
    pub vehicles: Vec<VehicleShare>,
    pub total_weight: f64,
    /// No allocation collects more.
    pub upper_bound: f64,
    /// What one vehicle alone plans to collect.
    pub single_vehicle_weight: f64,
    /// Every task of the mission, `(from, to, weight)`.
    pub tasks: Vec<(u32, u32, f64)>,
}

/// The fleet's `n` vehicles as `(start, destination, budget)`: the mission's `[[team]]`, else
/// `n` at its start and destination with its budget; the k-th has `k × launch_interval_s`
/// less (launched later).
pub fn team_of(
    mission: &Mission,
    scenario: &Scenario,
    n: u32,
    launch_interval_s: f64,
) -> Result<Vec<(u32, u32, f64)>, Failure> {
    let t = scenario.t_available_s;
    let team: Vec<(u32, u32, f64)> = if mission.team.is_empty() {
        vec![(scenario.start, scenario.destination, t); n as usize]
    } else if mission.team.len() == n as usize {
        (mission.team.iter())
            .map(|m| (m.start, m.destination, m.t_available_s.unwrap_or(t)))
            .collect()
    } else {
        return Err(Failure::bad_input(anyhow::anyhow!(
            "--vehicles {n}: the mission's [[team]] lists {} vehicles",
            mission.team.len()
        )));
    };
    Ok(team
        .into_iter()
        .enumerate()
        .map(|(k, (a, b, t))| (a, b, t - launch_interval_s * k as f64))
        .collect())
}

/// Split the mission's tasks among `team`'s vehicles, `(start, destination, budget)` each.
pub fn allocate(
    mission: &Mission,
    scenario: &Scenario,
    team: &[(u32, u32, f64)],
) -> Result<Allocation, Failure> {
    let planner = RoutePlanner::new(mission, scenario);
    let members = team;
    let team = planner.plan_team(team).map_err(Failure::bad_input)?;
    let alone = planner
        .plan(
            &RouteRequest::mission_start(scenario),
            mission.route_planner.solver,
        )
        .map_err(Failure::bad_input)?;
    let tasks = planner.team_tasks();
    let vehicles = team
        .routes
        .iter()
        .enumerate()
        .map(|(k, r)| VehicleShare {
            name: format!("v{}", k + 1),
            start: members[k].0,
            destination: members[k].1,
            route: r
                .as_ref()
                .map(|r| r.route.iter().map(|&w| w as u32 + 1).collect()),
            weight: r.as_ref().map_or(0.0, |r| r.weight),
            t_route_s: r.as_ref().map(|r| r.time),
            t_available_s: members[k].2,
            tasks: tasks
                .iter()
                .zip(&team.owner)
                .filter(|(_, o)| **o == Some(k))
                .map(|(t, _)| [t.0, t.1])
                .collect(),
        })
        .collect();
    Ok(Allocation {
        vehicles,
        total_weight: team.weight,
        upper_bound: team.upper_bound,
        single_vehicle_weight: alone.plan.weight,
        tasks,
    })
}

impl FleetPlanArgs {
    pub fn run(&self) -> CmdResult {
        let (mission, scenario) = self.mission.load_scenario()?;
        let team = team_of(&mission, &scenario, self.vehicles, 0.0)?;
        let plan = allocate(&mission, &scenario, &team)?;
        let vehicles: Vec<serde_json::Value> = plan
            .vehicles
            .iter()
            .map(|v| {
                serde_json::json!({
                    "name": v.name,
                    "route": v.route,
                    "total_weight": v.weight,
                    "t_route_s": v.t_route_s,
                    "t_available_s": v.t_available_s,
                    "collected_tasks": v.tasks,
                })
            })
            .collect();
        if self.json {
            crate::exit::print_json(&serde_json::json!({
                "seed": scenario.seed,
                "vehicles": vehicles,
                "total_weight": plan.total_weight,
                "upper_bound": plan.upper_bound,
                "single_vehicle_weight": plan.single_vehicle_weight,
            }))?;
        } else {
            for v in &vehicles {
                println!(
                    "{}: route {}, weight {}, tasks {}",
                    v["name"].as_str().unwrap_or("?"),
                    v["route"],
                    v["total_weight"],
                    v["collected_tasks"]
                );
            }
            println!(
                "fleet of {}: weight {} (upper bound {:.1}); one vehicle alone: {}",
                self.vehicles, plan.total_weight, plan.upper_bound, plan.single_vehicle_weight
            );
        }
        Ok(SUCCESS)
    }
}
