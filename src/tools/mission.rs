//! `mission`, `validate`, `scenario`: the mission file and the instance it generates.

use std::path::PathBuf;

use clap::{Args, Subcommand};
use shared_types::{Mission, Scenario};

use crate::args::MissionArgs;
use crate::exit::{CmdResult, SUCCESS};

/// Show the embedded default mission (the paper's scenario), or convert missions and runs
/// from and to the field's tools.
#[derive(Debug, Args, Clone)]
pub struct MissionShowArgs {
    /// Print the mission file to stdout.
    #[arg(long)]
    pub print: bool,
    #[command(subcommand)]
    pub action: Option<MissionAction>,
}

#[derive(Debug, Subcommand, Clone)]
pub enum MissionAction {
    /// A GeoJSON mission, or with --start/--destination a Nav2 route graph, as a TOML mission.
    Import(super::mission_io::ImportArgs),
    /// A geographic run's route and trajectory as GeoJSON, KML or a QGroundControl plan.
    Export(super::mission_io::ExportArgs),
}

impl MissionShowArgs {
    pub fn run(&self) -> CmdResult {
        match &self.action {
            Some(MissionAction::Import(a)) => return a.run(),
            Some(MissionAction::Export(a)) => return a.run(),
            None => {}
        }
        if self.print {
            print!("{}", shared_types::mission::PAPER_MISSION_TOML);
            return Ok(SUCCESS);
        }
        let m = Mission::paper()?;
        println!(
            "embedded mission {:?}: {} waypoints, start {} -> destination {}, T_available {} s (use --print for the file)",
            m.name,
            m.graph.waypoints.count(),
            m.graph.start,
            m.graph.destination,
            m.budget.t_available_s
        );
        Ok(SUCCESS)
    }
}

/// Check a mission file: exit 0 when valid, 2 with the field and line otherwise.
#[derive(Debug, Args, Clone)]
pub struct ValidateArgs {
    /// Mission file; the embedded default when omitted.
    pub file: Option<PathBuf>,
    /// Override `simulation.seed` for the scenario-level checks.
    #[arg(long)]
    pub seed: Option<u64>,
}

impl ValidateArgs {
    pub fn run(&self) -> CmdResult {
        let args = MissionArgs {
            mission: self.file.clone(),
            seed: self.seed,
            path_threads: None,
        };
        let (mission, scenario) = args.load_scenario()?;
        println!(
            "{}: valid ({} waypoints, {} edges, {} tasks, seed {})",
            self.file
                .as_ref()
                .map_or("<embedded missions/paper.toml>".to_string(), |p| p
                    .display()
                    .to_string()),
            scenario.waypoints.len(),
            scenario.edges.len(),
            scenario.tasks.len(),
            mission.simulation.seed
        );
        Ok(SUCCESS)
    }
}

/// Generate the scenario (waypoints, edges, tasks) of a mission and seed.
#[derive(Debug, Args, Clone)]
pub struct ScenarioArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Print as JSON.
    #[arg(long)]
    pub json: bool,
    /// Include each edge's a-priori obstacles (JSON only).
    #[arg(long)]
    pub obstacles: bool,
}

impl ScenarioArgs {
    pub fn run(&self) -> CmdResult {
        let (m, s) = self.mission.load_scenario()?;
        if !self.json {
            print_scenario(&s);
            return Ok(SUCCESS);
        }
        let mut v = s.to_json();
        if self.obstacles {
            let per_edge: Vec<serde_json::Value> = s
                .edges
                .iter()
                .map(|e| {
                    serde_json::json!({
                        "from": e.from,
                        "to": e.to,
                        "obstacles": s.edge_obstacles(&m, e.from, e.to),
                    })
                })
                .collect();
            v["edge_obstacles"] = serde_json::Value::Array(per_edge);
        }
        crate::exit::print_json(&v)?;
        Ok(SUCCESS)
    }
}

fn print_scenario(s: &Scenario) {
    println!(
        "scenario {:?} seed {}: {} waypoints, {} edges, start {} -> destination {}, T_available {} s, V {} m/s",
        s.name,
        s.seed,
        s.waypoints.len(),
        s.edges.len(),
        s.start,
        s.destination,
        s.t_available_s,
        s.speed_mps
    );
    println!("tasks:");
    for t in &s.tasks {
        let e = s.edge(t.from, t.to);
        println!(
            "  {:>2}-{:<2} weight {:>4}  length {:>7.1} m  time {:>6.1} s",
            t.from,
            t.to,
            t.weight,
            e.map_or(f64::NAN, |e| e.length_m),
            e.map_or(f64::NAN, |e| e.time_s)
        );
    }
}
