//! Running the stack: `run` (the launcher), its supervisor and fault injection, and the role
//! subcommands the launcher (or a user) starts.

mod faults;
pub mod role;
pub mod run;
mod supervisor;
