//! Argument types several commands share. A leaf: it imports no other module of the binary
//! but `exit` and `formats` (another leaf).

use std::path::PathBuf;

use clap::Args;
use shared_types::mission::ClockMode;
use shared_types::{Mission, Scenario};

use crate::exit::Failure;

/// Which mission and seed a command works on.
#[derive(Debug, Args, Clone, Default)]
pub struct MissionArgs {
    /// Mission file: TOML, or GeoJSON (`.geojson`); the embedded paper mission when omitted.
    #[arg(long, value_name = "FILE")]
    pub mission: Option<PathBuf>,
    /// Override `simulation.seed`.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override `path_planner.threads` and `path_planner.urgent_threads` (0 = one per core;
    /// the plans do not depend on it).
    #[arg(long, value_name = "N",
        value_parser = clap::value_parser!(u32).range(0..=shared_types::mission::MAX_PATH_THREADS as i64))]
    pub path_threads: Option<u32>,
}

impl MissionArgs {
    /// Read and validate the mission: the static tier, then what needs the vehicle model.
    pub fn load(&self) -> Result<Mission, Failure> {
        let mut m = crate::formats::load_mission(self.mission.as_deref())?.with_seed(self.seed);
        if let Some(t) = self.path_threads {
            m.path_planner.threads = t;
            m.path_planner.urgent_threads = t;
        }
        vehicle_emulator::remus100::check_mission(&m)?;
        Ok(m)
    }
    pub fn load_scenario(&self) -> Result<(Mission, Scenario), Failure> {
        let mission = self.load()?;
        let scenario = Scenario::generate(&mission)?;
        Ok((mission, scenario))
    }
}

/// Clock mode overrides.
#[derive(Debug, Args, Clone, Default)]
pub struct ClockArgs {
    /// Deterministic, as fast as possible (overrides `simulation.mode`).
    #[arg(long, conflicts_with = "realtime")]
    pub lockstep: bool,
    /// Real time × K (overrides `simulation.mode` and `simulation.realtime_factor`).
    #[arg(long, value_name = "K")]
    pub realtime: Option<f64>,
}

impl ClockArgs {
    pub fn apply(&self, m: &mut Mission) -> Result<(), Failure> {
        if self.lockstep {
            m.simulation.mode = ClockMode::Lockstep;
        }
        if let Some(k) = self.realtime {
            if !(k.is_finite() && k > 0.0) {
                return Err(Failure::bad_input(anyhow::anyhow!(
                    "--realtime: the factor must be a positive number, got {k}"
                )));
            }
            m.simulation.mode = ClockMode::Realtime;
            m.simulation.realtime_factor = k;
        }
        Ok(())
    }
}

/// How a mission's clock mode is printed and reported ("lockstep", "realtime x100").
pub fn mode_name(m: &Mission) -> String {
    match m.simulation.mode {
        ClockMode::Lockstep => "lockstep".to_string(),
        ClockMode::Realtime => format!("realtime x{}", m.simulation.realtime_factor),
    }
}

/// An inclusive seed range: `A..B`, `A..=B` or a single seed `A`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SeedRange {
    pub first: u64,
    pub last: u64,
}

impl SeedRange {
    pub fn seeds(self) -> std::ops::RangeInclusive<u64> {
        self.first..=self.last
    }
}

impl std::str::FromStr for SeedRange {
    type Err = String;
    fn from_str(s: &str) -> Result<SeedRange, String> {
        let parse = |x: &str| {
            x.trim()
                .parse::<u64>()
                .map_err(|_| format!("invalid seed {x:?} in range {s:?}"))
        };
        let (first, last) = match s.split_once("..") {
            Some((a, b)) => (parse(a)?, parse(b.trim_start_matches('='))?),
            None => {
                let a = parse(s)?;
                (a, a)
            }
        };
        if first > last {
            return Err(format!("empty seed range {s:?}"));
        }
        Ok(SeedRange { first, last })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_ranges_parse_inclusively() {
        let r: SeedRange = "3..7".parse().unwrap();
        assert_eq!(r.seeds().collect::<Vec<_>>(), vec![3, 4, 5, 6, 7]);
        assert_eq!("3..=7".parse::<SeedRange>().unwrap(), r);
        assert_eq!("9".parse::<SeedRange>().unwrap().seeds().count(), 1);
        for bad in ["7..3", "a..3", "", "1..x"] {
            assert!(bad.parse::<SeedRange>().is_err(), "{bad}");
        }
    }
}
