//! From the mission file's world sections ([`crate::world_spec`]) to the one
//! [`crate::world::World`] in the local frame: the datum chosen, degrees converted, the
//! seafloor grid read (and resampled onto a local grid for a geographic mission), the
//! field derived where the file gives none.

use std::path::Path;
use std::sync::Arc;

use crate::error::{FieldError, MissionError};
use crate::esri_grid::Grid;
use crate::geo::{Datum, LatLon};
use crate::mission::{Field, Mission, Place, WaypointEntry};
use crate::obstacle::{ObstacleKind, ObstacleSpec};
use crate::scenario::Waypoint;
use crate::world::{KeepOut, Seafloor, WORLD_OBSTACLE_ID_BASE, World};
use crate::world_spec::is_geographic;

/// Most cells of the local grid a geographic seafloor is resampled onto.
const MAX_LOCAL_CELLS: usize = 4_000_000;

fn scenario_error(mission: &Mission, field: &str, message: String) -> MissionError {
    let mut errors = vec![FieldError {
        field: field.into(),
        message,
        line: None,
        column: None,
    }];
    mission.provenance.locate(&mut errors);
    MissionError::Scenario {
        origin: mission.provenance.origin.clone(),
        errors,
    }
}

/// A file position in the local frame.
fn local(datum: Option<&Datum>, p: Place) -> [f64; 2] {
    match (p, datum) {
        (Place::Local(xy), _) => xy,
        (Place::Geo(g), Some(d)) => d.to_local(g),
        // Validation refuses degrees in a mission without a datum.
        (Place::Geo(_), None) => [f64::NAN, f64::NAN],
    }
}

/// The datum of a geographic mission: as given, else its start waypoint.
fn datum_of(mission: &Mission) -> Option<Datum> {
    if let Some(d) = &mission.datum {
        return Some(Datum::new(LatLon::new(d.lat_deg, d.lon_deg)));
    }
    if !is_geographic(mission) {
        return None;
    }
    let list = mission.graph.waypoints.listed()?;
    let start = list.iter().find(|w| w.id == mission.graph.start)?;
    match start.coords().place().ok()? {
        Place::Geo(g) => Some(Datum::new(g)),
        Place::Local(_) => None,
    }
}

/// The world of a mission whose waypoints are listed: the waypoints in the local frame, the
/// world, and the field (given or derived).
pub(crate) fn listed(
    mission: &Mission,
    list: &[WaypointEntry],
) -> Result<(Vec<Waypoint>, World, Field), MissionError> {
    let datum = datum_of(mission);
    let mut waypoints: Vec<Waypoint> = list
        .iter()
        .map(|w| {
            // Validated: every waypoint has a position.
            let xy = w
                .coords()
                .place()
                .map_or([f64::NAN; 2], |p| local(datum.as_ref(), p));
            Waypoint {
                id: w.id,
                x: xy[0],
                y: xy[1],
                z: w.depth_m,
            }
        })
        .collect();
    waypoints.sort_by_key(|w| w.id);
    let world = charted(mission, datum)?;
    let field = match &mission.field {
        Some(f) => f.clone(),
        None => derived_field(&waypoints, &world),
    };
    Ok((waypoints, world, field))
}

/// The charted obstacles, zones and seafloor of `mission` in the frame of `datum`.
pub(crate) fn charted(mission: &Mission, datum: Option<Datum>) -> Result<World, MissionError> {
    let datum = datum.or_else(|| datum_of(mission));
    let cfg = &mission.obstacles;
    let obstacles = cfg
        .list
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let xy = o
                .coords()
                .place()
                .map_or([f64::NAN; 2], |p| local(datum.as_ref(), p));
            let sigma = match o.kind {
                ObstacleKind::Static => 0.0,
                ObstacleKind::Uncertain => o.radius_sigma_m.unwrap_or(0.0),
                ObstacleKind::Moving => o.radius_sigma_m.unwrap_or(cfg.moving_radius_sigma_m),
            };
            let bound = match o.kind {
                ObstacleKind::Static => o.radius_m,
                ObstacleKind::Uncertain => o.radius_m + cfg.bound_sigmas * sigma,
                // As for generated moving obstacles: the recursion is kept within the bound
                // of an uncertain obstacle's radius.
                ObstacleKind::Moving => {
                    o.radius_m + cfg.bound_sigmas * cfg.uncertain_radius_sigma_m
                }
            };
            let v = o.velocity_mps.clone().unwrap_or_default();
            ObstacleSpec {
                id: WORLD_OBSTACLE_ID_BASE + i as u32,
                kind: o.kind,
                center: [xy[0], xy[1], o.depth_m],
                radius: o.radius_m,
                radius_bound: bound,
                radius_sigma: sigma,
                velocity: [
                    v.first().copied().unwrap_or(0.0),
                    v.get(1).copied().unwrap_or(0.0),
                    v.get(2).copied().unwrap_or(0.0),
                ],
            }
        })
        .collect();
    let keep_out = mission
        .keep_out
        .iter()
        .enumerate()
        .map(|(i, k)| {
            let name = k
                .name
                .clone()
                .unwrap_or_else(|| format!("keep-out {}", i + 1));
            let points = match (&k.points_m, &k.lon_lat_deg, &datum) {
                (Some(p), _, _) => p.clone(),
                (None, Some(p), Some(d)) => p
                    .iter()
                    .map(|ll| d.to_local(LatLon::new(ll[1], ll[0])))
                    .collect(),
                _ => Vec::new(),
            };
            KeepOut::new(name, points)
        })
        .collect();
    let seafloor = match &mission.seafloor {
        None => None,
        Some(s) => {
            let path = Path::new(&s.grid);
            let grid = Grid::read(path)
                .map_err(|e| scenario_error(mission, "seafloor.grid", e.to_string()))?;
            let grid = match &datum {
                Some(d) => resample(&grid, d).map_err(|e| {
                    scenario_error(mission, "seafloor.grid", format!("{}: {e}", s.grid))
                })?,
                None => grid,
            };
            Some(Arc::new(Seafloor {
                grid,
                min_altitude_m: s.min_altitude_m,
                source: s.grid.clone(),
            }))
        }
    };
    Ok(World {
        datum,
        obstacles,
        keep_out,
        seafloor,
        edge_obstacles: cfg.generates(),
        ..World::default()
    })
}

/// A grid in degrees (x = longitude, y = latitude) onto a regular grid in the local frame of
/// `datum`, as fine as the source's cells, each node the source's bilinear value at the
/// node's geodetic position.
fn resample(src: &Grid, datum: &Datum) -> Result<Grid, String> {
    let e = src.extent();
    if e[0] < -180.0 || e[2] > 180.0 || e[1] < -90.0 || e[3] > 90.0 {
        return Err(format!(
            "cells in degrees expected for a geographic mission, but the grid spans x {:.3}..{:.3}, y {:.3}..{:.3}",
            e[0], e[2], e[1], e[3]
        ));
    }
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for k in 0..=8 {
        for j in 0..=8 {
            let lon = e[0] + (e[2] - e[0]) * f64::from(k) / 8.0;
            let lat = e[1] + (e[3] - e[1]) * f64::from(j) / 8.0;
            let p = datum.to_local(LatLon::new(lat, lon));
            lo = [lo[0].min(p[0]), lo[1].min(p[1])];
            hi = [hi[0].max(p[0]), hi[1].max(p[1])];
        }
    }
    let mid_lat = 0.5 * (e[1] + e[3]);
    let m_per_deg = crate::geo::WGS84_A * std::f64::consts::PI / 180.0;
    let cell_x = src.dx * m_per_deg * mid_lat.to_radians().cos();
    let cell_y = src.dy * m_per_deg;
    let mut cell = cell_x.min(cell_y).max(0.5);
    let cells =
        |c: f64| ((hi[0] - lo[0]) / c).ceil() as usize * ((hi[1] - lo[1]) / c).ceil() as usize;
    while cells(cell) > MAX_LOCAL_CELLS {
        cell *= 1.25;
    }
    let ncols = ((hi[0] - lo[0]) / cell).ceil() as usize + 1;
    let nrows = ((hi[1] - lo[1]) / cell).ceil() as usize + 1;
    let mut values = Vec::with_capacity(ncols * nrows);
    for r in 0..nrows {
        for c in 0..ncols {
            let p = [lo[0] + c as f64 * cell, lo[1] + r as f64 * cell];
            let g = datum.to_geodetic(p);
            values.push(src.sample(g.lon_deg, g.lat_deg));
        }
    }
    Ok(Grid {
        ncols,
        nrows,
        x0: lo[0],
        y0: lo[1],
        dx: cell,
        dy: cell,
        values,
    })
}

/// The field of a listed world: the box around its waypoints, charted obstacles and zones
/// with room for the path planner's widest window, as deep as its deepest waypoint, obstacle
/// or seafloor allows.
fn derived_field(waypoints: &[Waypoint], world: &World) -> Field {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let mut deepest: f64 = 0.0;
    let mut grow = |x: f64, y: f64| {
        lo = [lo[0].min(x), lo[1].min(y)];
        hi = [hi[0].max(x), hi[1].max(y)];
    };
    for w in waypoints {
        grow(w.x, w.y);
        deepest = deepest.max(w.z);
    }
    for o in &world.obstacles {
        grow(o.center[0], o.center[1]);
        deepest = deepest.max(o.center[2]);
    }
    for k in &world.keep_out {
        grow(k.bbox[0], k.bbox[1]);
        grow(k.bbox[2], k.bbox[3]);
    }
    if let Some(s) = &world.seafloor {
        let g = &s.grid;
        deepest = deepest.max(g.values.iter().flatten().fold(0.0_f64, |d, e| d.max(-e)));
    }
    let pad = 0.1 * (hi[0] - lo[0]).max(hi[1] - lo[1]) + 500.0;
    Field {
        x_m: hi[0] - lo[0] + 2.0 * pad,
        y_m: hi[1] - lo[1] + 2.0 * pad,
        depth_m: (deepest * 1.1).max(deepest + 10.0),
        x_min_m: lo[0] - pad,
        y_min_m: lo[1] - pad,
    }
}
