//! The role subcommands (`route-planner`, `path-planner`, `vehicle-emulator`): each runs one
//! process of the stack, started by `run` or by hand.

use std::path::PathBuf;

use clap::Args;
use shared_types::ipc::RunId;
use shared_types::messages::Role;
use shared_types::node::RoleContext;

use crate::args::{ClockArgs, MissionArgs};
use crate::exit::{CmdResult, Failure, SUCCESS};

/// Arguments every role takes.
#[derive(Debug, Args, Clone)]
pub struct RoleArgs {
    /// The run to join (names its services and isolates its shared memory).
    #[arg(long)]
    pub run_id: String,
    #[command(flatten)]
    pub mission: MissionArgs,
    #[command(flatten)]
    pub clock: ClockArgs,
    /// Run directory for saved state and statistics (none when omitted).
    #[arg(long, value_name = "DIR")]
    pub run_dir: Option<PathBuf>,
    /// Continue from this role's saved state in the run directory (a restart).
    #[arg(long, requires = "run_dir")]
    pub resume: bool,
}

impl RoleArgs {
    pub fn run(&self, role: Role) -> CmdResult {
        let run = RunId::new(&self.run_id).map_err(Failure::bad_input)?;
        let mut mission = self.mission.load()?;
        self.clock.apply(&mut mission)?;
        let scenario = shared_types::Scenario::generate(&mission)?;
        if let Some(dir) = &self.run_dir {
            std::fs::create_dir_all(dir).map_err(|e| {
                Failure::bad_input(anyhow::anyhow!("--run-dir {}: {e}", dir.display()))
            })?;
        }
        let mut ctx = RoleContext::new(role, run, mission, scenario, self.run_dir.clone());
        ctx.resume = self.resume;
        let result = match role {
            Role::RoutePlanner => route_planner::node::run(ctx).map_err(anyhow::Error::from),
            Role::PathPlanner => path_planner::node::run(ctx).map_err(anyhow::Error::from),
            Role::VehicleEmulator => vehicle_emulator::node::run(ctx).map_err(anyhow::Error::from),
        };
        result.map_err(Failure::internal)?;
        Ok(SUCCESS)
    }
}
