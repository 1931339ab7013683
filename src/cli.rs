//! The command line: every subcommand and where it lives. The only module that knows them
//! all; each command owns its arguments and its `run`.

use clap::{Parser, Subcommand};
use shared_types::messages::Role;

use crate::exit::CmdResult;
use crate::launch::allocator::AllocatorArgs;
use crate::launch::fleet::FleetRunArgs;
use crate::launch::{bridge::BridgeArgs, keygen::KeygenArgs, role::RoleArgs, run::RunArgs};
use crate::observe::monitor::MonitorArgs;
use crate::tools::batch::BatchArgs;
use crate::tools::bench::{BenchCommand, IpcPeerArgs};
use crate::tools::fleet::FleetPlanArgs;
use crate::tools::inspect::{CheckLogArgs, PlotArgs};
use crate::tools::mission::{MissionShowArgs, ScenarioArgs, ValidateArgs};
use crate::tools::plan_path::PlanPathArgs;
use crate::tools::plan_route::PlanRouteArgs;

#[derive(Debug, Parser)]
#[command(
    name = "auv-stack",
    version,
    about = "Onboard AUV task assignment (route planner) and motion planning (path planner) over iceoryx2"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Many missions over a seed range, J at a time; summary.json, summary.md and figures.
    Batch(BatchArgs),
    /// Write a run directory's plots (SVG and PNG): map, depth, path calls, time budget.
    Plot(PlotArgs),
    /// Read a run's mission.mcap back and check every message (SDK types, JSON schemas).
    CheckLog(CheckLogArgs),
    /// Show the embedded default mission (the paper's scenario).
    Mission(MissionShowArgs),
    /// Check a mission file: exit 0 when valid, 2 with the field and line otherwise.
    Validate(ValidateArgs),
    /// Run a full mission: start the three processes, supervise them, report (Table 1).
    Run(RunArgs),
    /// The outer layer's process (started by `run`, or by hand).
    RoutePlanner(RoleArgs),
    /// The inner layer's process (started by `run`, or by hand).
    PathPlanner(RoleArgs),
    /// The vehicle and ocean emulator's process (started by `run`, or by hand).
    VehicleEmulator(RoleArgs),
    /// Plan one route with the outer layer (PSO or the exact solver).
    PlanRoute(PlanRouteArgs),
    /// Plan one local path with the inner layer for an edge, against its a-priori obstacles.
    PlanPath(PlanPathArgs),
    /// The peer process of `bench ipc` (started by it).
    #[command(hide = true)]
    BenchIpcPeer(IpcPeerArgs),
    /// Benchmarks (use --release).
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
    /// Several vehicles on one mission: the allocation of its tasks (`fleet plan`), flown
    /// (`fleet run`).
    Fleet {
        #[command(subcommand)]
        what: FleetCommand,
    },
    /// Generate the scenario (waypoints, edges, tasks) of a mission and seed.
    Scenario(ScenarioArgs),
    /// Mirror a run's topics to zenoh and back (front seat, back seat or shore).
    Bridge(BridgeArgs),
    /// Write a fresh run key to FILE (owner-only), for roles started by hand.
    Keygen(KeygenArgs),
    /// Watch a run on this host (read-only): its route calls and waypoints as `run` prints them.
    Monitor(MonitorArgs),
}

#[derive(Debug, Subcommand)]
pub enum FleetCommand {
    /// Split the mission's tasks among N vehicles (each task collected once, each route
    /// within its vehicle's budget); every vehicle starts and ends where the mission does.
    Plan(FleetPlanArgs),
    /// Fly the mission with N vehicles at once, each a complete stack collecting its share of
    /// the tasks, all joined to the fleet's allocator over zenoh and keeping clear of each
    /// other; DIR/fleet-report.json adds them up.
    Run(FleetRunArgs),
    /// The fleet's shore-side process (`fleet run` starts it): hears every vehicle's state,
    /// tells each the others', holds the fleet's clock in lockstep, sees a vehicle lost.
    Allocator(AllocatorArgs),
}

pub fn dispatch(cli: Cli) -> CmdResult {
    match cli.command {
        Command::Run(a) => a.run(),
        Command::Batch(a) => a.run(),
        Command::Monitor(a) => a.run(),
        Command::Plot(a) => a.run(),
        Command::CheckLog(a) => a.run(),
        Command::Mission(a) => a.run(),
        Command::Validate(a) => a.run(),
        Command::Scenario(a) => a.run(),
        Command::RoutePlanner(a) => a.run(Role::RoutePlanner),
        Command::PathPlanner(a) => a.run(Role::PathPlanner),
        Command::VehicleEmulator(a) => a.run(Role::VehicleEmulator),
        Command::PlanRoute(a) => a.run(),
        Command::PlanPath(a) => a.run(),
        Command::BenchIpcPeer(a) => a.run(),
        Command::Bench { what } => what.run(),
        Command::Fleet { what } => match what {
            FleetCommand::Plan(a) => a.run(),
            FleetCommand::Run(a) => a.run(),
            FleetCommand::Allocator(a) => a.run(),
        },
        Command::Keygen(a) => a.run(),
        Command::Bridge(a) => a.run(),
    }
}
