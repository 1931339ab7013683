//! Checkpoints of the emulator's world, written atomically
//! ([`shared_types::node::write_atomic`]) so a crash never leaves a torn file.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::world::WorldState;

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("checkpoint {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("checkpoint {path}: {reason}")]
    Format { path: PathBuf, reason: String },
    #[error("checkpoint {path} belongs to another mission (seed {found}, expected {expected})")]
    Mismatch {
        path: PathBuf,
        found: u64,
        expected: u64,
    },
}

/// A checkpoint on disk: the world state plus what identifies its mission.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    pub seed: u64,
    pub mission_name: String,
    pub state: WorldState,
}

pub const FILE_NAME: &str = "emulator.checkpoint.json";

pub fn path_in(dir: &Path) -> PathBuf {
    dir.join(FILE_NAME)
}

/// Checkpoint the world in `dir`: in place at once, durable after the turn
/// ([`shared_types::node::stage_atomic`]).
pub fn write(dir: &Path, cp: &Checkpoint) -> Result<(), CheckpointError> {
    let path = path_in(dir);
    let bytes = serde_json::to_vec(cp).map_err(|e| CheckpointError::Format {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    shared_types::node::stage_atomic(&path, &bytes)
        .map_err(|source| CheckpointError::Io { path, source })
}

/// Read the checkpoint in `dir`, if there is one.
pub fn read(dir: &Path, seed: u64) -> Result<Option<Checkpoint>, CheckpointError> {
    let path = path_in(dir);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(CheckpointError::Io { path, source }),
    };
    let cp: Checkpoint = serde_json::from_slice(&bytes).map_err(|e| CheckpointError::Format {
        path: path.clone(),
        reason: e.to_string(),
    })?;
    if cp.seed != seed {
        return Err(CheckpointError::Mismatch {
            path,
            found: cp.seed,
            expected: seed,
        });
    }
    Ok(Some(cp))
}
