//! `auv-stack`: the launcher and every role of the onboard stack in one binary.
//!
//! Exit codes: 0 success, 1 mission failure, 2 bad input, 3 internal or IPC failure.
//!
//! Where things live: `cli` (every subcommand, the only module that knows them all), `args`
//! and `exit` (leaves every command uses), `formats/` (the field's file formats in and out,
//! a leaf too), `launch/` (running the stack: launcher,
//! supervisor, faults, role entry points), `observe/` (what a run leaves: report, summaries,
//! MCAP log, plots), `tools/` (commands without a running stack: plan, bench, batch,
//! mission, inspect).

mod args;
mod cli;
mod exit;
mod formats;
mod launch;
mod link;
mod observe;
mod tools;

use clap::Parser;

/// glibc returns freed heap to the OS as soon as 128 KiB are free at its top, and maps
/// allocations over 128 KiB afresh: a role that receives a few 7–17 KiB messages per turn
/// then pays page faults on every turn (a third of the emulator's CPU in a lockstep run).
/// Keep what was freed; a role's heap is a few MiB.
fn keep_freed_heap() {
    // SAFETY: mallopt only sets allocator parameters; called before any thread exists.
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_TOP_PAD, 8 << 20);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
    }
}

fn main() {
    shared_types::clock::mark_process_start();
    keep_freed_heap();
    // Every file this process creates (run directory, reports, shared memory) is for this
    // user only; `shared_types::ipc` does the same for every process that joins a run.
    shared_types::ipc::owner_only_files();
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
