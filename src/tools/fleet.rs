//! `fleet plan`: a fleet's allocation of one mission's tasks, without running it.

use clap::{Args, Subcommand};
use route_planner::{RoutePlanner, RouteRequest};

use crate::args::MissionArgs;
use crate::exit::{CmdResult, Failure, SUCCESS};

#[derive(Debug, Subcommand)]
pub enum FleetCommand {
    /// Split the mission's tasks among N vehicles (each task collected once, each route
    /// within its vehicle's budget); every vehicle starts and ends where the mission does.
    Plan(FleetPlanArgs),
}

impl FleetCommand {
    pub fn run(&self) -> CmdResult {
        match self {
            FleetCommand::Plan(a) => a.run(),
        }
    }
}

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

impl FleetPlanArgs {
    pub fn run(&self) -> CmdResult {
        let (mission, scenario) = self.mission.load_scenario()?;
        let planner = RoutePlanner::new(&mission, &scenario);
        let one = (scenario.start, scenario.destination, scenario.t_available_s);
        let team = planner
            .plan_team(&vec![one; self.vehicles as usize])
            .map_err(Failure::bad_input)?;
        let alone = planner
            .plan(
                &RouteRequest::mission_start(&scenario),
                mission.route_planner.solver,
            )
            .map_err(Failure::bad_input)?;
        let tasks = planner.team_tasks();
        let vehicles: Vec<serde_json::Value> = team
            .routes
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let collected: Vec<[u32; 2]> = tasks
                    .iter()
                    .zip(&team.owner)
                    .filter(|(_, o)| **o == Some(k))
                    .map(|(t, _)| [t.0, t.1])
                    .collect();
                serde_json::json!({
                    "name": format!("v{}", k + 1),
                    "route": r.as_ref().map(|r| r.route.iter().map(|&w| w as u32 + 1).collect::<Vec<u32>>()),
                    "total_weight": r.as_ref().map_or(0.0, |r| r.weight),
                    "t_route_s": r.as_ref().map(|r| r.time),
                    "t_available_s": scenario.t_available_s,
                    "collected_tasks": collected,
                })
            })
            .collect();
        if self.json {
            crate::exit::print_json(&serde_json::json!({
                "seed": scenario.seed,
                "vehicles": vehicles,
                "total_weight": team.weight,
                "upper_bound": team.upper_bound,
                "single_vehicle_weight": alone.plan.weight,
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
                self.vehicles, team.weight, team.upper_bound, alone.plan.weight
            );
        }
        Ok(SUCCESS)
    }
}
