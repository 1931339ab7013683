//! `allocation.json`: the fleet's first shares of the tasks, as `fleet run` hands them to its
//! allocator (and a shore monitor reads them to know who owns what before any hand-over).

use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use crate::exit::Failure;

/// The vehicles and their tasks: `{"vehicles": [{"name": "v1", "start": 1, "destination":
/// 30, "launch_s": 0.0, "tasks": [[1, 2]]}]}`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AllocationFile {
    pub vehicles: Vec<AllocatedVehicle>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AllocatedVehicle {
    pub name: String,
    pub start: u32,
    pub destination: u32,
    /// When it is put in the water (s).
    pub launch_s: f64,
    pub tasks: Vec<[u32; 2]>,
}

impl AllocationFile {
    /// Read `path`; a bad file names itself and the field.
    pub fn read(path: &Path) -> Result<AllocationFile, Failure> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("--allocation {}", path.display()))
            .map_err(Failure::bad_input)?;
        serde_json::from_str(&text)
            .with_context(|| format!("--allocation {}", path.display()))
            .map_err(Failure::bad_input)
    }
}
