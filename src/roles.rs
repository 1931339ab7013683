//! The role subcommands: each runs one process of the stack.

use std::path::PathBuf;

use clap::Args;
use shared_types::ipc::RunId;
use shared_types::messages::Role;
use shared_types::mission::ClockMode;
use shared_types::node::RoleContext;

use crate::cli::MissionArgs;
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
    /// Run directory for checkpoints and statistics (none when omitted).
    #[arg(long, value_name = "DIR")]
    pub run_dir: Option<PathBuf>,
    /// Vehicle emulator: continue from the checkpoint in the run directory (a restart).
    #[arg(long, requires = "run_dir")]
    pub resume: bool,
}

/// Clock mode overrides.
#[derive(Debug, Args, Clone, Default)]
pub struct ClockArgs {
    /// Deterministic, as fast as possible (overrides `simulation.mode`).
    #[arg(long, conflicts_with = "realtime")]
    pub lockstep: bool,
    /// Real time × K (overrides `simulation.mode` and `simulation.realtime_factor`).
    #[arg(long, value_name = "K")]
    pub realtime: Option<f64>,
}

impl ClockArgs {
    pub fn apply(&self, m: &mut shared_types::Mission) -> Result<(), Failure> {
        if self.lockstep {
            m.simulation.mode = ClockMode::Lockstep;
        }
        if let Some(k) = self.realtime {
            if !(k.is_finite() && k > 0.0) {
                return Err(Failure::bad_input(anyhow::anyhow!(
                    "--realtime: the factor must be a positive number, got {k}"
                )));
            }
            m.simulation.mode = ClockMode::Realtime;
            m.simulation.realtime_factor = k;
        }
        Ok(())
    }
}

pub fn run_role(role: Role, args: &RoleArgs) -> CmdResult {
    let run = RunId::new(&args.run_id).map_err(Failure::bad_input)?;
    let (mut mission, _) = args.mission.load_scenario()?;
    args.clock.apply(&mut mission)?;
    let scenario = shared_types::Scenario::generate(&mission)?;
    if let Some(dir) = &args.run_dir {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::bad_input(anyhow::anyhow!("--run-dir {}: {e}", dir.display())))?;
    }
    let mut ctx = RoleContext::new(role, run, mission, scenario, args.run_dir.clone());
    ctx.resume = args.resume;
    let result = match role {
        Role::RoutePlanner => route_planner::node::run(ctx)
            .map(|_| ())
            .map_err(anyhow::Error::from),
        Role::PathPlanner => path_planner::node::run(ctx)
            .map(|_| ())
            .map_err(anyhow::Error::from),
        Role::VehicleEmulator => vehicle_emulator::node::run(ctx)
            .map(|_| ())
            .map_err(anyhow::Error::from),
    };
    result.map_err(Failure::internal)?;
    Ok(SUCCESS)
}
