//! `bench route|path|emulator|ipc`: measurements (use `--release`). Speed targets live here,
//! never in timed tests.

mod emulator;
mod ipc;
mod ipc_bare;
mod ipc_messages;
mod ipc_zenoh;
mod path;
mod route;

use clap::Subcommand;

use crate::exit::CmdResult;

pub use ipc::PeerArgs as IpcPeerArgs;

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Path planner over many random edges with their generated obstacles.
    /// (`--seed S`: the first scenario seed, default 1; 50 edges per scenario.)
    Path(path::PathArgs),
    /// IPC latency between two processes, like for like: iceoryx2 (the stack's wait
    /// strategies), a Unix socket (raw bytes, serde), zenoh over loopback TCP and the memcpy
    /// floor; or the stack's own messages (`--message`).
    Ipc(ipc::IpcArgs),
    /// The emulator alone: simulated seconds per wall second, wall time per step.
    Emulator(emulator::EmulatorArgs),
    /// PSO vs exact route planner over many seeds.
    Route(route::RouteArgs),
}

impl BenchCommand {
    pub fn run(&self) -> CmdResult {
        match self {
            BenchCommand::Path(a) => a.run(),
            BenchCommand::Ipc(a) => a.run(),
            BenchCommand::Emulator(a) => a.run(),
            BenchCommand::Route(a) => a.run(),
        }
    }
}
