//! The role subcommands (`route-planner`, `path-planner`, `vehicle-emulator`): each runs one
//! process of the stack, started by `run` or by hand.

use std::path::PathBuf;

use clap::Args;
use shared_types::ipc::{RunId, RunKey, keep_key_private};
use shared_types::messages::Role;
use shared_types::node::RoleContext;

use crate::args::{ClockArgs, MissionArgs};
use crate::exit::{CmdResult, FOREIGN_WRITER, Failure, SUCCESS};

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
    #[command(flatten)]
    pub key: KeyArgs,
    /// This process's iceoryx2 domain within the run (`run --split` puts the emulator in
    /// seat `front`, the planners in `back`); by hand on one host, give every process of a
    /// seat the same name. Omitted: the run's one domain.
    #[arg(long, value_name = "NAME")]
    pub seat: Option<String>,
}

/// Where a process gets the run key from.
#[derive(Debug, Args, Clone, Default)]
pub struct KeyArgs {
    /// The run key (from `auv-stack keygen FILE`; must be owner-only). Every process of a
    /// run started by hand needs the same one.
    #[arg(long, value_name = "FILE", conflicts_with = "key_fd")]
    pub key_file: Option<PathBuf>,
    /// Read the run key from this inherited pipe (how `run` hands it to its children).
    #[arg(long, value_name = "FD", hide = true)]
    pub key_fd: Option<i32>,
}

impl KeyArgs {
    /// The key, from the pipe or the file; a role never runs without one.
    pub fn load(&self) -> Result<RunKey, Failure> {
        keep_key_private();
        match (&self.key_file, self.key_fd) {
            (_, Some(fd)) => RunKey::from_fd(fd).map_err(Failure::bad_input),
            (Some(path), None) => RunKey::from_file(path).map_err(Failure::bad_input),
            (None, None) => Err(Failure::bad_input(anyhow::anyhow!(
                "no run key: pass --key-file FILE (write one with `auv-stack keygen FILE`, and give every process of the run the same file)"
            ))),
        }
    }
}

impl RoleArgs {
    /// Everything the process of `role` starts with: key, run (and seat), mission, scenario,
    /// run directory.
    pub fn context(&self, role: Role) -> Result<RoleContext, Failure> {
        let key = self.key.load()?;
        let mut run = RunId::new(&self.run_id).map_err(Failure::bad_input)?;
        if let Some(seat) = &self.seat {
            run = run.in_seat(seat).map_err(Failure::bad_input)?;
        }
        let mut mission = self.mission.load()?;
        self.clock.apply(&mut mission)?;
        let scenario = shared_types::Scenario::generate(&mission)?;
        if let Some(dir) = &self.run_dir {
            std::fs::create_dir_all(dir).map_err(|e| {
                Failure::bad_input(anyhow::anyhow!("--run-dir {}: {e}", dir.display()))
            })?;
        }
        let mut ctx = RoleContext::new(role, run, key, mission, scenario, self.run_dir.clone());
        ctx.resume = self.resume;
        Ok(ctx)
    }

    pub fn run(&self, role: Role) -> CmdResult {
        let ctx = self.context(role)?;
        let started = std::time::Instant::now();
        let outcome = match role {
            Role::RoutePlanner => split(route_planner::node::run(ctx), |e| e.as_ipc()),
            Role::PathPlanner => split(path_planner::node::run(ctx), |e| e.as_ipc()),
            Role::VehicleEmulator => split(vehicle_emulator::node::run(ctx), |e| e.as_ipc()),
            bridge => {
                return Err(Failure::bad_input(anyhow::anyhow!(
                    "{} is started with `auv-stack bridge`",
                    bridge.as_str()
                )));
            }
        };
        // Started by hand (not handed the key by `run`): say what it did and where its state is.
        if self.key.key_fd.is_none() {
            eprintln!(
                "{}: {} after {:.1} s wall, {:.2} s CPU; state {}",
                role.as_str(),
                if outcome.0.is_ok() {
                    "stopped, the mission is over"
                } else {
                    "failed"
                },
                started.elapsed().as_secs_f64(),
                shared_types::clock::process_cpu_s(),
                self.run_dir
                    .as_ref()
                    .map_or("not kept (no --run-dir)".to_string(), |d| format!(
                        "in {}",
                        d.display()
                    ))
            );
        }
        exit_code(outcome)
    }
}

/// The exit code of a role's outcome (from [`split`]).
pub fn exit_code((result, foreign): (anyhow::Result<()>, bool)) -> CmdResult {
    match result {
        Ok(()) => Ok(SUCCESS),
        Err(e) if foreign => {
            // The supervisor reads this last line of the role's log into its verdict.
            eprintln!("error: {e:#}");
            Ok(FOREIGN_WRITER)
        }
        Err(e) => Err(Failure::internal(e)),
    }
}

/// A role's outcome, and whether it failed because a foreign process holds or shaped one of
/// its topics.
pub fn split<T, E: std::error::Error + Send + Sync + 'static>(
    r: Result<T, E>,
    ipc: impl Fn(&E) -> Option<&shared_types::ipc::IpcError>,
) -> (anyhow::Result<()>, bool) {
    match r {
        Ok(_) => (Ok(()), false),
        Err(e) => {
            let foreign = ipc(&e).is_some_and(|i| i.is_foreign_writer());
            (Err(anyhow::Error::from(e)), foreign)
        }
    }
}
