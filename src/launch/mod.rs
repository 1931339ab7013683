//! Running the stack: `run` (the launcher), its supervisor and fault injection, and the role
//! subcommands the launcher (or a user) starts, and the run key they share.

pub mod allocator;
pub mod bridge;
mod faults;
pub mod fleet;
mod fleet_clock;
pub mod keygen;
mod link_cut;
pub mod role;
pub mod run;
mod supervisor;
