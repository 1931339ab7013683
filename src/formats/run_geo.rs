//! What a run of a geographic mission leaves, in WGS84: the waypoints (with the file's own
//! labels and degrees), the route flown and every route version, the trajectory, the zones.
//! The writers ([`super::geojson_out`], [`super::kml`], [`super::qgc`]) all start from this.

use std::path::Path;

use shared_types::geo::{Datum, LatLon};
use shared_types::mission::Place;
use shared_types::{Mission, Scenario};

/// A waypoint as the field's tools know it.
#[derive(Debug, Clone, PartialEq)]
pub struct GeoWaypoint {
    /// The stack's id (1..=n).
    pub id: u32,
    /// The file's own id.
    pub label: String,
    pub at: LatLon,
    pub depth_m: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct RunGeo {
    pub name: String,
    pub waypoints: Vec<GeoWaypoint>,
    /// Waypoints visited, in order (the stack's ids).
    pub flown: Vec<u32>,
    /// Every route version the planner published: (version, waypoints; 0 = "here").
    pub routes: Vec<(u32, Vec<u32>)>,
    /// Flown positions: (sim time s, position, depth m).
    pub trajectory: Vec<(f64, LatLon, f64)>,
    pub keep_out: Vec<(String, Vec<LatLon>)>,
    pub start: u32,
    pub total_weight: f64,
}

impl RunGeo {
    pub fn waypoint(&self, id: u32) -> Option<&GeoWaypoint> {
        self.waypoints.iter().find(|w| w.id == id)
    }

    /// The file's id as JSON: a number where it is one.
    pub fn label_json(&self, id: u32) -> serde_json::Value {
        let label = self
            .waypoint(id)
            .map_or(id.to_string(), |w| w.label.clone());
        match label.parse::<u64>() {
            Ok(n) => serde_json::Value::from(n),
            Err(_) => serde_json::Value::String(label),
        }
    }
}

/// The run in `dir` (its `mission.toml`, `report.json` and `trajectory.csv`) in degrees;
/// `None` for a mission without a datum (local metres only).
pub fn read_run(dir: &Path) -> anyhow::Result<Option<RunGeo>> {
    let mission = Mission::load(Some(&dir.join("mission.toml")))?;
    let scenario = Scenario::generate(&mission)?;
    let report: serde_json::Value = serde_json::from_slice(
        &std::fs::read(dir.join("report.json"))
            .map_err(|e| anyhow::anyhow!("{}: {e}", dir.join("report.json").display()))?,
    )?;
    let trajectory = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap_or_default();
    let rows: Vec<[f64; 4]> = trajectory
        .lines()
        .skip(1)
        .filter_map(|l| {
            let v: Vec<f64> = l.split(',').filter_map(|x| x.parse().ok()).collect();
            (v.len() == 4).then(|| [v[0], v[1], v[2], v[3]])
        })
        .collect();
    Ok(from_parts(&mission, &scenario, &report, &rows))
}

/// [`read_run`] from what the launcher has in hand.
pub fn from_parts(
    mission: &Mission,
    scenario: &Scenario,
    report: &serde_json::Value,
    trajectory: &[[f64; 4]],
) -> Option<RunGeo> {
    let datum: Datum = scenario.world.datum?;
    let listed = mission.graph.waypoints.listed().unwrap_or(&[]);
    let waypoints = scenario
        .waypoints
        .iter()
        .map(|w| {
            let entry = listed.iter().find(|e| e.id == w.id);
            // The file's own degrees where it gave them: exactly what it said.
            let at = match entry.and_then(|e| e.coords().place().ok()) {
                Some(Place::Geo(g)) => g,
                _ => datum.to_geodetic([w.x, w.y]),
            };
            GeoWaypoint {
                id: w.id,
                label: entry
                    .and_then(|e| e.label.clone())
                    .unwrap_or_else(|| w.id.to_string()),
                at,
                depth_m: w.z,
            }
        })
        .collect();
    let ids = |v: &serde_json::Value| -> Vec<u32> {
        v.as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|x| x.as_u64().map(|n| n as u32))
                    .collect()
            })
            .unwrap_or_default()
    };
    let mut routes: Vec<(u32, Vec<u32>)> = Vec::new();
    for c in report["route_calls"].as_array().into_iter().flatten() {
        let version = c["version"].as_u64().unwrap_or(0) as u32;
        let seq = ids(&c["sequence"]);
        if !seq.is_empty() && !routes.iter().any(|r| r.0 == version) {
            routes.push((version, seq));
        }
    }
    let keep_out = scenario
        .world
        .keep_out
        .iter()
        .map(|k| {
            let mut ring: Vec<LatLon> = k.points.iter().map(|p| datum.to_geodetic(*p)).collect();
            if let Some(first) = ring.first().copied() {
                ring.push(first);
            }
            (k.name.clone(), ring)
        })
        .collect();
    Some(RunGeo {
        name: mission.name.clone(),
        waypoints,
        flown: ids(&report["final_route"]),
        routes,
        trajectory: trajectory
            .iter()
            .map(|p| (p[0], datum.to_geodetic([p[1], p[2]]), p[3]))
            .collect(),
        keep_out,
        start: scenario.start,
        total_weight: report["total_weight"].as_f64().unwrap_or(0.0),
    })
}
