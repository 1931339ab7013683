//! `auv-stack keygen FILE`: a run key for roles started by hand (`--key-file FILE`).

use std::path::PathBuf;

use clap::Args;
use shared_types::ipc::RunKey;

use crate::exit::{CmdResult, Failure, SUCCESS};

/// Write a fresh run key to FILE (mode 0600; an existing file is never overwritten).
#[derive(Debug, Args, Clone)]
pub struct KeygenArgs {
    /// Where to write the key.
    pub file: PathBuf,
}

impl KeygenArgs {
    pub fn run(&self) -> CmdResult {
        let key = RunKey::generate().map_err(Failure::internal)?;
        key.write_new_file(&self.file).map_err(Failure::bad_input)?;
        println!(
            "wrote a run key to {} (owner-only); give it to every process of the run with --key-file",
            self.file.display()
        );
        Ok(SUCCESS)
    }
}
