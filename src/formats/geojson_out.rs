//! GeoJSON out (RFC 7946, through the georust `geojson` crate): `route.geojson` — the route
//! flown (`"role": "flown"`, its `"waypoints"` the visited waypoints' own ids in order) and
//! one feature per route version (`"role": "route"`, `"version"`) — and `trajectory.geojson`
//! — one LineString (`"role": "trajectory"`) of `[lon, lat, -depth]` flown positions.

use geojson::{Feature, FeatureCollection, Geometry, JsonObject, Position};
use serde_json::json;

use super::run_geo::RunGeo;

fn feature(geometry: Geometry, properties: serde_json::Value) -> Feature {
    Feature {
        bbox: None,
        geometry: Some(geometry),
        id: None,
        properties: properties
            .as_object()
            .cloned()
            .or_else(|| Some(JsonObject::new())),
        foreign_members: None,
    }
}

fn collection(features: Vec<Feature>, name: &str) -> FeatureCollection {
    let mut foreign = JsonObject::new();
    foreign.insert("name".into(), json!(name));
    FeatureCollection {
        bbox: None,
        features,
        foreign_members: Some(foreign),
    }
}

/// The waypoints `ids` as a line of [lon, lat] (the virtual "here" of a mid-edge route, 0,
/// left out).
fn line_of(run: &RunGeo, ids: &[u32]) -> (Vec<Position>, Vec<serde_json::Value>) {
    ids.iter()
        .filter_map(|id| run.waypoint(*id).map(|w| (w, *id)))
        .map(|(w, id)| {
            (
                Position::from([w.at.lon_deg, w.at.lat_deg]),
                run.label_json(id),
            )
        })
        .unzip()
}

pub fn route(run: &RunGeo) -> FeatureCollection {
    let (coords, labels) = line_of(run, &run.flown);
    let mut features = vec![feature(
        Geometry::new_line_string(coords),
        json!({"role": "flown", "waypoints": labels, "total_weight": run.total_weight}),
    )];
    for (version, seq) in &run.routes {
        let (coords, labels) = line_of(run, seq);
        if coords.len() >= 2 {
            features.push(feature(
                Geometry::new_line_string(coords),
                json!({"role": "route", "version": version, "waypoints": labels}),
            ));
        }
    }
    collection(features, &run.name)
}

pub fn trajectory(run: &RunGeo) -> FeatureCollection {
    let coords: Vec<Position> = run
        .trajectory
        .iter()
        .map(|(_, p, depth)| Position::from([p.lon_deg, p.lat_deg, -depth]))
        .collect();
    let times: Vec<f64> = run.trajectory.iter().map(|t| t.0).collect();
    collection(
        vec![feature(
            Geometry::new_line_string(coords),
            json!({"role": "trajectory", "t_s": times}),
        )],
        &run.name,
    )
}

/// Both files, written into the run directory.
pub fn write_run(dir: &std::path::Path, run: &RunGeo) -> std::io::Result<()> {
    std::fs::write(dir.join("route.geojson"), route(run).to_string())?;
    std::fs::write(dir.join("trajectory.geojson"), trajectory(run).to_string())
}
