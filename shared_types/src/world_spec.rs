//! The mission file's own world: listed waypoints, charted obstacles, keep-out zones, the
//! seafloor grid and the datum — in local metres (`x_m` east, `y_m` north) or WGS84
//! degrees (`lat_deg`, `lon_deg`), depth always in metres below the surface.
//!
//! These are the file's sections; [`crate::scenario::Scenario::generate`] turns them into
//! the one [`crate::world::World`] (local frame, grid loaded) that every process uses.

use serde::de::{self, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};

use crate::geo::LatLon;
use crate::obstacle::ObstacleKind;

/// `graph.waypoints`: how many to draw (the paper's generated field), or the list itself.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum WaypointsSpec {
    Count(u32),
    List(Vec<WaypointEntry>),
}

impl WaypointsSpec {
    pub fn count(&self) -> u32 {
        match self {
            WaypointsSpec::Count(n) => *n,
            WaypointsSpec::List(l) => l.len() as u32,
        }
    }
    pub fn listed(&self) -> Option<&[WaypointEntry]> {
        match self {
            WaypointsSpec::Count(_) => None,
            WaypointsSpec::List(l) => Some(l),
        }
    }
}

impl<'de> Deserialize<'de> for WaypointsSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<WaypointsSpec, D::Error> {
        struct Either;
        impl<'de> Visitor<'de> for Either {
            type Value = WaypointsSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "a number of waypoints to draw, or a list of { id, x_m, y_m | lat_deg, lon_deg, depth_m }",
                )
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<WaypointsSpec, E> {
                u32::try_from(v)
                    .map(WaypointsSpec::Count)
                    .map_err(|_| E::invalid_value(de::Unexpected::Signed(v), &self))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<WaypointsSpec, E> {
                u32::try_from(v)
                    .map(WaypointsSpec::Count)
                    .map_err(|_| E::invalid_value(de::Unexpected::Unsigned(v), &self))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<WaypointsSpec, A::Error> {
                let mut list = Vec::new();
                while let Some(w) = seq.next_element::<WaypointEntry>()? {
                    list.push(w);
                }
                Ok(WaypointsSpec::List(list))
            }
        }
        d.deserialize_any(Either)
    }
}

/// A horizontal position as the file gives it: local metres or degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Place {
    Local([f64; 2]),
    Geo(LatLon),
}

/// The four optional coordinate keys every positioned entry has; exactly one pair is given.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Coords {
    pub x_m: Option<f64>,
    pub y_m: Option<f64>,
    pub lat_deg: Option<f64>,
    pub lon_deg: Option<f64>,
}

impl Coords {
    pub fn local(x: f64, y: f64) -> Coords {
        Coords {
            x_m: Some(x),
            y_m: Some(y),
            ..Coords::default()
        }
    }
    pub fn geo(p: LatLon) -> Coords {
        Coords {
            lat_deg: Some(p.lat_deg),
            lon_deg: Some(p.lon_deg),
            ..Coords::default()
        }
    }
    /// The position, or what is wrong with the keys.
    pub fn place(&self) -> Result<Place, String> {
        match (self.x_m, self.y_m, self.lat_deg, self.lon_deg) {
            (Some(x), Some(y), None, None) => {
                if x.is_finite() && y.is_finite() {
                    Ok(Place::Local([x, y]))
                } else {
                    Err("x_m and y_m must be finite".into())
                }
            }
            (None, None, Some(lat), Some(lon)) => {
                let p = LatLon::new(lat, lon);
                if p.is_valid() {
                    Ok(Place::Geo(p))
                } else {
                    Err(format!(
                        "lat_deg {lat} / lon_deg {lon} out of range (latitude in [-90, 90], longitude in [-180, 180])"
                    ))
                }
            }
            _ => Err("give either x_m and y_m (local metres) or lat_deg and lon_deg".into()),
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WaypointEntry {
    pub id: u32,
    /// The waypoint's name in the file it came from (a GeoJSON feature's or a Nav2 node's
    /// own id), used in what a run writes back for the field's tools.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lat_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lon_deg: Option<f64>,
    pub depth_m: f64,
}

macro_rules! positioned {
    ($t:ty) => {
        impl $t {
            pub fn coords(&self) -> Coords {
                Coords {
                    x_m: self.x_m,
                    y_m: self.y_m,
                    lat_deg: self.lat_deg,
                    lon_deg: self.lon_deg,
                }
            }
            pub fn set_coords(&mut self, c: Coords) {
                (self.x_m, self.y_m, self.lat_deg, self.lon_deg) =
                    (c.x_m, c.y_m, c.lat_deg, c.lon_deg);
            }
        }
    };
}
positioned!(WaypointEntry);
positioned!(ObstacleEntry);

/// A charted obstacle: in the water for the whole mission.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleEntry {
    pub kind: ObstacleKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lat_deg: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lon_deg: Option<f64>,
    pub depth_m: f64,
    pub radius_m: f64,
    /// Uncertain: σ of the radius (eq. 5; the planner plans against r + bound_sigmas·σ).
    /// Moving: σ of the radius recursion (eq. 6); `obstacles.moving_radius_sigma_m` if not
    /// given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius_sigma_m: Option<f64>,
    /// Moving: its mean velocity [east, north] or [east, north, down] (m/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity_mps: Option<Vec<f64>>,
}

/// A keep-out polygon over the whole water column: vertices in local metres [x, y] or
/// degrees [lon, lat] (GeoJSON's order); the ring may repeat its first vertex at the end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeepOutEntry {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points_m: Option<Vec<[f64; 2]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lon_lat_deg: Option<Vec<[f64; 2]>>,
}

/// The seafloor: an ESRI ASCII grid of elevations (negative below the surface; cells in
/// degrees for a geographic mission, metres for a local one), and the altitude the vehicle
/// keeps above it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SeafloorSpec {
    /// The grid file, relative to the mission file.
    pub grid: String,
    pub min_altitude_m: f64,
}

/// The origin of a geographic mission's local frame (default: its start waypoint).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatumSpec {
    pub lat_deg: f64,
    pub lon_deg: f64,
}

/// Most charted obstacles a mission may list.
pub const MAX_WORLD_OBSTACLES: usize = 100_000;

/// Whether the file places anything in degrees (then it is a geographic mission).
pub fn is_geographic(m: &crate::Mission) -> bool {
    m.datum.is_some()
        || m.graph
            .waypoints
            .listed()
            .is_some_and(|l| l.iter().any(|w| w.lat_deg.is_some() || w.lon_deg.is_some()))
}

/// The listed waypoints: ids 1..=n each once, a position each, depth ≥ 0, all in the same
/// kind of coordinates.
pub(crate) fn validate_waypoints(m: &crate::Mission, v: &mut crate::mission::Validator) {
    let Some(list) = m.graph.waypoints.listed() else {
        return;
    };
    let n = list.len() as u32;
    let mut seen = std::collections::BTreeSet::new();
    let mut kinds = std::collections::BTreeSet::new();
    for (i, w) in list.iter().enumerate() {
        let path = format!("graph.waypoints[{i}]");
        v.check(
            &format!("{path}.id"),
            (1..=n).contains(&w.id),
            format!("listed waypoints are numbered 1..={n}, got {}", w.id),
        );
        v.check(
            &format!("{path}.id"),
            seen.insert(w.id),
            format!("waypoint id {} is listed twice", w.id),
        );
        match w.coords().place() {
            Ok(Place::Local(_)) => {
                kinds.insert("local");
            }
            Ok(Place::Geo(_)) => {
                kinds.insert("geo");
            }
            Err(e) => v.check(&path, false, e),
        }
        v.check(
            &format!("{path}.depth_m"),
            w.depth_m.is_finite() && w.depth_m >= 0.0,
            "must be a finite depth >= 0 (metres below the surface)".into(),
        );
    }
    v.check(
        "graph.waypoints",
        kinds.len() <= 1,
        "give every waypoint in the same coordinates (all x_m/y_m or all lat_deg/lon_deg)".into(),
    );
}

/// Charted obstacles, keep-out zones, the seafloor and the datum.
pub(crate) fn validate_world(m: &crate::Mission, v: &mut crate::mission::Validator) {
    let geo = is_geographic(m);
    let placed = |v: &mut crate::mission::Validator, path: &str, c: Coords| {
        match c.place() {
        Ok(Place::Geo(_)) if !geo => v.check(
            path,
            false,
            "is in degrees, but the mission is local (its waypoints are in metres and it has no [datum])".into(),
        ),
        Ok(_) => {}
        Err(e) => v.check(path, false, e),
    }
    };
    let list = &m.obstacles.list;
    v.check(
        "obstacles.list",
        list.len() <= MAX_WORLD_OBSTACLES,
        format!("at most {MAX_WORLD_OBSTACLES} charted obstacles"),
    );
    for (i, o) in list.iter().enumerate() {
        let path = format!("obstacles.list[{i}]");
        placed(v, &path, o.coords());
        v.positive(&format!("{path}.radius_m"), o.radius_m);
        v.check(
            &format!("{path}.depth_m"),
            o.depth_m.is_finite() && o.depth_m >= 0.0,
            "must be a finite depth >= 0".into(),
        );
        if let Some(s) = o.radius_sigma_m {
            v.non_negative(&format!("{path}.radius_sigma_m"), s);
        }
        match o.kind {
            ObstacleKind::Uncertain => v.check(
                &format!("{path}.radius_sigma_m"),
                o.radius_sigma_m.is_some(),
                "an uncertain obstacle needs radius_sigma_m (σ of its radius)".into(),
            ),
            ObstacleKind::Moving => {
                let ok = o.velocity_mps.as_ref().is_some_and(|vel| {
                    (2..=3).contains(&vel.len()) && vel.iter().all(|x| x.is_finite())
                });
                v.check(
                    &format!("{path}.velocity_mps"),
                    ok,
                    "a moving obstacle needs velocity_mps = [east, north] or [east, north, down] (m/s)".into(),
                );
            }
            ObstacleKind::Static => {}
        }
        if o.kind != ObstacleKind::Moving {
            v.check(
                &format!("{path}.velocity_mps"),
                o.velocity_mps.is_none(),
                format!("a {} obstacle does not move", o.kind.as_str()),
            );
        }
    }
    for (i, k) in m.keep_out.iter().enumerate() {
        let path = format!("keep_out[{i}]");
        let ring = match (&k.points_m, &k.lon_lat_deg) {
            (Some(p), None) => p,
            (None, Some(p)) => {
                v.check(
                    &format!("{path}.lon_lat_deg"),
                    geo,
                    "is in degrees, but the mission is local (no [datum], waypoints in metres)"
                        .into(),
                );
                p
            }
            _ => {
                v.check(&path, false, "give either points_m or lon_lat_deg".into());
                continue;
            }
        };
        let mut distinct = ring.clone();
        if distinct.len() > 1 && distinct.first() == distinct.last() {
            distinct.pop();
        }
        v.check(
            &path,
            distinct.len() >= 3,
            "a polygon needs at least three vertices".into(),
        );
        for (j, p) in ring.iter().enumerate() {
            let ok = p.iter().all(|x| x.is_finite())
                && (k.lon_lat_deg.is_none() || (p[0].abs() <= 180.0 && p[1].abs() <= 90.0));
            v.check(
                &format!("{path}[{j}]"),
                ok,
                "vertex out of range (finite metres, or longitude in [-180, 180] and latitude in [-90, 90])".into(),
            );
        }
    }
    if let Some(s) = &m.seafloor {
        v.check(
            "seafloor.grid",
            !s.grid.trim().is_empty(),
            "names the ESRI ASCII grid file (.asc)".into(),
        );
        v.non_negative("seafloor.min_altitude_m", s.min_altitude_m);
    }
    if let Some(d) = &m.datum {
        v.check(
            "datum",
            LatLon::new(d.lat_deg, d.lon_deg).is_valid(),
            "latitude in [-90, 90] and longitude in [-180, 180]".into(),
        );
    }
}
