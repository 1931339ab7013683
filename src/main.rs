//! `auv-stack`: the launcher and every role of the onboard stack in one binary.
//!
//! Exit codes: 0 success, 1 mission failure, 2 bad input, 3 internal or IPC failure.

mod bench;
mod cli;
mod exit;
mod launcher;
mod plan;
mod report;
mod roles;
mod stats;

use clap::Parser;

fn main() {
    let args = cli::Cli::parse();
    let code = match cli::dispatch(args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {:#}", e.error);
            e.code
        }
    };
    std::process::exit(code);
}
