//! `mission import` and `mission export`: missions in from the field's tools (GeoJSON from a
//! GIS, a Nav2 route graph) as TOML missions, and a geographic run's route out to them
//! (GeoJSON, KML for Google Earth, a QGroundControl plan).

use std::path::{Path, PathBuf};

use clap::{Args, ValueEnum};
use shared_types::Mission;

use crate::exit::{CmdResult, Failure, SUCCESS};
use crate::formats::{geojson_mission, geojson_out, kml, nav2, qgc, run_geo};

#[derive(Debug, Args, Clone)]
pub struct ImportArgs {
    /// The GeoJSON mission (or Nav2 route graph) to convert.
    pub file: PathBuf,
    /// The TOML mission to write.
    #[arg(long, value_name = "FILE.toml")]
    pub out: PathBuf,
    /// Nav2 route graph: the start node's id (the graph's own, from 0).
    #[arg(long, value_name = "ID", requires = "destination")]
    pub start: Option<u64>,
    /// Nav2 route graph: the destination node's id.
    #[arg(long, value_name = "ID", requires = "start")]
    pub destination: Option<u64>,
    /// Nav2 route graph: the depth of nodes without `metadata.depth_m`.
    #[arg(long, value_name = "M", default_value_t = 10.0)]
    pub depth_m: f64,
    /// Nav2 route graph: the time budget (default: room for every task, at least 9000 s).
    #[arg(long, value_name = "S")]
    pub t_available: Option<f64>,
}

impl ImportArgs {
    pub fn run(&self) -> CmdResult {
        let origin = self.file.display().to_string();
        let text = std::fs::read_to_string(&self.file)
            .map_err(|e| Failure::bad_input(anyhow::anyhow!("cannot read {origin}: {e}")))?;
        let mut mission = match (self.start, self.destination) {
            (Some(start), Some(destination)) => {
                if !(self.depth_m.is_finite() && self.depth_m >= 0.0) {
                    return Err(Failure::bad_input(anyhow::anyhow!(
                        "--depth-m {}: must be >= 0",
                        self.depth_m
                    )));
                }
                let opts = nav2::Nav2Options {
                    start,
                    destination,
                    depth_m: self.depth_m,
                    t_available_s: self.t_available,
                };
                let m = nav2::parse(&text, &origin, &opts).map_err(Failure::bad_input)?;
                shared_types::Scenario::generate(&m)?;
                m
            }
            _ => {
                let base = self.file.parent().unwrap_or(Path::new("."));
                geojson_mission::parse(&text, &origin, base)
                    .map_err(|e| {
                        if text.contains("\"startid\"") {
                            Failure::bad_input(anyhow::anyhow!(
                                "{e} (this looks like a Nav2 route graph: give --start ID and --destination ID)"
                            ))
                        } else {
                            Failure::bad_input(e)
                        }
                    })?
                    .0
            }
        };
        relative_grid(&mut mission, &self.out);
        let toml = mission.to_toml_string()?;
        write_new(&self.out, toml.as_bytes())?;
        println!(
            "{}: {} waypoints, {} tasks, {} charted obstacles, {} keep-out zones{} -> {}",
            origin,
            mission.graph.waypoints.count(),
            match &mission.tasks {
                shared_types::mission::TaskSpec::List { list } => list.len(),
                shared_types::mission::TaskSpec::Random { count, .. } => *count as usize,
            },
            mission.obstacles.list.len(),
            mission.keep_out.len(),
            mission
                .seafloor
                .as_ref()
                .map_or(String::new(), |s| format!(", seafloor {}", s.grid)),
            self.out.display()
        );
        Ok(SUCCESS)
    }
}

/// The grid as a path relative to the TOML file's folder where it lies beneath it (the
/// mission then moves with its folder), absolute otherwise.
fn relative_grid(m: &mut Mission, out: &Path) {
    let Some(s) = &mut m.seafloor else { return };
    let dir = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let (Ok(dir), Ok(grid)) = (std::fs::canonicalize(dir), std::fs::canonicalize(&s.grid)) else {
        return;
    };
    if let Ok(rel) = grid.strip_prefix(&dir) {
        s.grid = rel.display().to_string();
    }
}

/// Write `bytes` to `path` whole or not at all (a temporary file renamed into place).
fn write_new(path: &Path, bytes: &[u8]) -> Result<(), Failure> {
    let tmp = path.with_extension("tmp-auv-stack");
    std::fs::write(&tmp, bytes)
        .and_then(|()| std::fs::rename(&tmp, path))
        .map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            Failure::bad_input(anyhow::anyhow!("--out {}: {e}", path.display()))
        })
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ExportFormat {
    Geojson,
    Kml,
    QgcPlan,
}

#[derive(Debug, Args, Clone)]
pub struct ExportArgs {
    /// A run directory of a geographic mission (`runs/<timestamp>-<seed>/`).
    pub run_dir: PathBuf,
    #[arg(long, value_enum)]
    pub format: ExportFormat,
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

impl ExportArgs {
    pub fn run(&self) -> CmdResult {
        let dir = &self.run_dir;
        if !dir.join("report.json").is_file() {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "{}: not a run directory (no report.json)",
                dir.display()
            )));
        }
        let run = run_geo::read_run(dir)
            .map_err(Failure::bad_input)?
            .ok_or_else(|| {
                Failure::bad_input(anyhow::anyhow!(
                    "{}: the mission is in local metres (no datum); only a geographic mission can be exported",
                    dir.display()
                ))
            })?;
        let speed = Mission::load(Some(&dir.join("mission.toml")))?
            .vehicle
            .speed_mps;
        let bytes = match self.format {
            ExportFormat::Geojson => geojson_out::route(&run).to_string().into_bytes(),
            ExportFormat::Kml => kml::document(&run).into_bytes(),
            ExportFormat::QgcPlan => {
                serde_json::to_vec_pretty(&qgc::plan(&run, speed)).map_err(Failure::internal)?
            }
        };
        write_new(&self.out, &bytes)?;
        println!(
            "{}: {} waypoints flown -> {}",
            dir.display(),
            run.flown.len(),
            self.out.display()
        );
        Ok(SUCCESS)
    }
}
