//! GeoJSON missions (RFC 7946) in: a FeatureCollection whose features carry a `role`.
//!
//! | geometry | `role` | properties |
//! |---|---|---|
//! | Point | `waypoint` | `id` (integer ≥ 1, unique), `depth_m` (≥ 0), `start: true` on one, `destination: true` on one |
//! | LineString | `task` | `from`, `to` (waypoint ids), `weight` (> 0) |
//! | LineString | `edge` | `from`, `to`; if any edge is listed the graph is exactly those edges and the tasks, else complete |
//! | Point | `obstacle` | `kind` (`static`, `uncertain`, `moving`), `radius_m` (> 0), `depth_m`, `radius_sigma_m` (uncertain), `velocity_mps` ([east, north] or [east, north, down]; moving) |
//! | Polygon | `keep_out` | (`name`) |
//!
//! Coordinates are [longitude, latitude] (RFC 7946's order). The collection's foreign member
//! `mission` holds any keys of the TOML mission (`name`, `budget`, `seafloor`, …), paths
//! relative to the GeoJSON file; everything else comes from the embedded default. Unknown
//! properties are ignored, an unknown `role` is refused. A GeoJSON mission draws no random
//! obstacles per edge unless its `mission` member sets `obstacles.generate = true`: the chart
//! is the world.
//!
//! The features become the TOML mission, which is validated as any mission file; every error
//! is turned back into the feature (its index and id) and property it came from.

use std::path::Path;

use serde_json::{Map, Value};
use shared_types::mission::{MissionSource, PAPER_MISSION_TOML};
use shared_types::{Mission, MissionError, Scenario};

use super::json_toml;
use crate::exit::Failure;

/// A GeoJSON mission file that cannot be flown: one line naming what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum GeoJsonError {
    #[error("{origin}:{line}:{column}: malformed JSON: {message}")]
    Json {
        origin: String,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{origin}: {message}")]
    File { origin: String, message: String },
    #[error("{origin}: {feature}{}: {message}", property.as_ref().map(|p| format!(", property `{p}`")).unwrap_or_default())]
    Feature {
        origin: String,
        feature: String,
        property: Option<String>,
        message: String,
    },
}

/// Where each part of the generated TOML mission came from.
#[derive(Debug, Default, Clone)]
pub struct Origins {
    /// (TOML path prefix, the feature it was written from).
    parts: Vec<(String, String)>,
}

impl Origins {
    fn add(&mut self, toml_path: String, feature: String) {
        self.parts.push((toml_path, feature));
    }

    /// The feature and property a mission field path was written from.
    fn feature_of(&self, field: &str) -> Option<(String, Option<String>)> {
        self.parts
            .iter()
            .filter(|(p, _)| {
                field == p
                    || field
                        .strip_prefix(p.as_str())
                        .is_some_and(|rest| rest.starts_with('.') || rest.starts_with('['))
            })
            .max_by_key(|(p, _)| p.len())
            .map(|(p, f)| {
                let rest = field[p.len()..].trim_start_matches('.');
                let prop = match rest {
                    "" => None,
                    "x_m" | "y_m" | "lat_deg" | "lon_deg" => Some("coordinates".to_string()),
                    r if r.starts_with("points_m") || r.starts_with("lon_lat_deg") => {
                        Some("coordinates".to_string())
                    }
                    r => Some(r.to_string()),
                };
                (f.clone(), prop)
            })
    }

    /// A mission error as the one line that names the feature (or the `mission` member).
    pub fn rewrite(&self, origin: &str, e: &MissionError) -> GeoJsonError {
        let (field, message) = match e {
            MissionError::Parse { field, message, .. } => {
                (field.clone().unwrap_or_default(), message.clone())
            }
            MissionError::Invalid { errors, .. } | MissionError::Scenario { errors, .. } => {
                let first = errors.first();
                let more = match errors.len() {
                    0 | 1 => String::new(),
                    n => format!(" (and {} more)", n - 1),
                };
                (
                    first.map(|f| f.field.clone()).unwrap_or_default(),
                    format!("{}{more}", first.map_or("invalid", |f| f.message.as_str())),
                )
            }
            other => (String::new(), other.to_string()),
        };
        match self.feature_of(&field) {
            Some((feature, property)) => GeoJsonError::Feature {
                origin: origin.into(),
                feature,
                property,
                message,
            },
            None => GeoJsonError::File {
                origin: origin.into(),
                message: if field.is_empty() {
                    message
                } else {
                    format!("member `mission`, key `{field}`: {message}")
                },
            },
        }
    }
}

/// Read, check and convert a GeoJSON mission file (tier 2 included: a mission that parses
/// but whose world is unusable is refused here, naming the feature).
pub fn read(path: &Path) -> Result<Mission, Failure> {
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| {
        Failure::bad_input(anyhow::anyhow!("cannot read mission file {origin}: {e}"))
    })?;
    let base = path.parent().unwrap_or(Path::new("."));
    let (mission, _) = parse(&text, &origin, base).map_err(Failure::bad_input)?;
    Ok(mission)
}

/// The mission of a GeoJSON document read from `origin`, whose relative paths are relative
/// to `base`, and where each of its parts came from.
pub fn parse(text: &str, origin: &str, base: &Path) -> Result<(Mission, Origins), GeoJsonError> {
    let doc: Value = serde_json::from_str(text).map_err(|e| GeoJsonError::Json {
        origin: origin.into(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })?;
    let (table, origins) = to_mission_table(&doc, origin, base)?;
    let toml_text = toml::to_string(&table).map_err(|e| GeoJsonError::File {
        origin: origin.into(),
        message: format!("cannot write the mission: {e}"),
    })?;
    let mission = Mission::from_toml_str(&toml_text, &MissionSource::File(origin.into()))
        .map_err(|e| origins.rewrite(origin, &e))?;
    vehicle_emulator::remus100::check_mission(&mission).map_err(|e| origins.rewrite(origin, &e))?;
    Scenario::generate(&mission).map_err(|e| origins.rewrite(origin, &e))?;
    Ok((mission, origins))
}

/// One feature, read.
struct Feat<'a> {
    props: &'a Map<String, Value>,
    geometry: Option<&'a Value>,
    desc: String,
}

impl Feat<'_> {
    fn fail(
        &self,
        origin: &str,
        property: Option<&str>,
        message: impl Into<String>,
    ) -> GeoJsonError {
        GeoJsonError::Feature {
            origin: origin.into(),
            feature: self.desc.clone(),
            property: property.map(str::to_string),
            message: message.into(),
        }
    }

    fn number(&self, origin: &str, key: &str) -> Result<Option<f64>, GeoJsonError> {
        match self.props.get(key) {
            None => Ok(None),
            Some(Value::Number(n)) => n
                .as_f64()
                .filter(|x| x.is_finite())
                .map(Some)
                .ok_or_else(|| self.fail(origin, Some(key), "must be a finite number")),
            Some(other) => {
                Err(self.fail(origin, Some(key), format!("must be a number, got {other}")))
            }
        }
    }

    fn required(&self, origin: &str, key: &str) -> Result<f64, GeoJsonError> {
        self.number(origin, key)?
            .ok_or_else(|| self.fail(origin, Some(key), "is missing"))
    }

    /// An id property (a non-negative integer).
    fn id(&self, origin: &str, key: &str) -> Result<u64, GeoJsonError> {
        match self.props.get(key) {
            Some(Value::Number(n)) if n.as_u64().is_some() => Ok(n.as_u64().unwrap_or(0)),
            Some(other) => Err(self.fail(
                origin,
                Some(key),
                format!("must be a whole number >= 0, got {other}"),
            )),
            None => Err(self.fail(origin, Some(key), "is missing")),
        }
    }

    fn flag(&self, origin: &str, key: &str) -> Result<bool, GeoJsonError> {
        match self.props.get(key) {
            None | Some(Value::Bool(false)) => Ok(false),
            Some(Value::Bool(true)) => Ok(true),
            Some(other) => Err(self.fail(
                origin,
                Some(key),
                format!("must be true or false, got {other}"),
            )),
        }
    }

    /// The geometry's type and coordinates (RFC 7946 structure checked by the geojson crate).
    fn geometry(&self, origin: &str, want: &str) -> Result<geojson::GeometryValue, GeoJsonError> {
        let g = self
            .geometry
            .filter(|g| !g.is_null())
            .ok_or_else(|| self.fail(origin, Some("geometry"), format!("a {want} is needed")))?;
        let g: geojson::Geometry = serde_json::from_value(g.clone())
            .map_err(|e| self.fail(origin, Some("geometry"), e.to_string()))?;
        let found = geometry_name(&g.value);
        if found != want {
            return Err(self.fail(
                origin,
                Some("geometry"),
                format!("a {want} is needed, got a {found}"),
            ));
        }
        Ok(g.value)
    }
}

fn geometry_name(v: &geojson::GeometryValue) -> &'static str {
    use geojson::GeometryValue as G;
    match v {
        G::Point { .. } => "Point",
        G::MultiPoint { .. } => "MultiPoint",
        G::LineString { .. } => "LineString",
        G::MultiLineString { .. } => "MultiLineString",
        G::Polygon { .. } => "Polygon",
        G::MultiPolygon { .. } => "MultiPolygon",
        G::GeometryCollection { .. } => "GeometryCollection",
    }
}

/// [lon, lat] of a position, checked (RFC 7946: longitude first).
fn lon_lat(f: &Feat, origin: &str, p: &geojson::Position) -> Result<[f64; 2], GeoJsonError> {
    let s = p.as_slice();
    if s.len() < 2 || s.len() > 3 {
        return Err(f.fail(
            origin,
            Some("coordinates"),
            "a position is [longitude, latitude] or [longitude, latitude, altitude]",
        ));
    }
    let (lon, lat) = (s[0], s[1]);
    if !(lon.is_finite() && lat.is_finite() && lon.abs() <= 180.0 && lat.abs() <= 90.0) {
        return Err(f.fail(
            origin,
            Some("coordinates"),
            format!(
                "[{lon}, {lat}] is out of range (longitude in [-180, 180], latitude in [-90, 90])"
            ),
        ));
    }
    Ok([lon, lat])
}

fn table(pairs: Vec<(&str, toml::Value)>) -> toml::Value {
    toml::Value::Table(pairs.into_iter().map(|(k, v)| (k.to_string(), v)).collect())
}

/// The features of a collection, read and checked one by one.
#[derive(Default)]
struct Collected {
    /// (file id, [lon, lat], depth, feature).
    waypoints: Vec<(u64, [f64; 2], f64, String)>,
    starts: Vec<(u64, String)>,
    destinations: Vec<(u64, String)>,
    tasks: Vec<(u64, u64, f64, String)>,
    edges: Vec<(u64, u64, String)>,
    obstacles: Vec<(toml::Value, String)>,
    zones: Vec<(toml::Value, String)>,
}

/// Feature `index`, named by its index and by its id, or what it is where it has none.
fn describe(index: usize, fo: &Map<String, Value>, props: &Map<String, Value>) -> String {
    let prop = |k: &str| {
        props
            .get(k)
            .map(|v| v.as_str().map_or(v.to_string(), str::to_string))
    };
    let id = prop("id").or_else(|| {
        fo.get("id")
            .map(|v| v.as_str().map_or(v.to_string(), str::to_string))
    });
    match (id, props.get("role").and_then(Value::as_str).unwrap_or("")) {
        (Some(id), _) => format!("feature {index} (id {id})"),
        (None, role @ ("task" | "edge")) => format!(
            "feature {index} ({role} {}-{})",
            prop("from").unwrap_or_else(|| "?".into()),
            prop("to").unwrap_or_else(|| "?".into())
        ),
        (None, "obstacle") => format!(
            "feature {index} ({} obstacle)",
            prop("kind").unwrap_or_default()
        ),
        (None, "keep_out") => match prop("name") {
            Some(n) => format!("feature {index} (keep-out {n:?})"),
            None => format!("feature {index} (keep-out)"),
        },
        (None, _) => format!("feature {index}"),
    }
}

/// Every feature of `features`, by its role.
fn collect(features: &[Value], origin: &str) -> Result<Collected, GeoJsonError> {
    let mut c = Collected::default();
    for (index, fv) in features.iter().enumerate() {
        let bare = |property: Option<&str>, message: &str| GeoJsonError::Feature {
            origin: origin.into(),
            feature: format!("feature {index}"),
            property: property.map(str::to_string),
            message: message.into(),
        };
        let fo = fv
            .as_object()
            .ok_or_else(|| bare(None, "is not a JSON object"))?;
        let Some(Value::Object(props)) = fo.get("properties") else {
            return Err(bare(
                Some("properties"),
                "a properties object with a `role` is needed",
            ));
        };
        let f = Feat {
            props,
            geometry: fo.get("geometry"),
            desc: describe(index, fo, props),
        };
        match props.get("role") {
            Some(Value::String(r)) => c.add(&f, r, origin)?,
            Some(other) => {
                return Err(f.fail(
                    origin,
                    Some("role"),
                    format!("must be a string, got {other}"),
                ));
            }
            None => {
                return Err(f.fail(
                    origin,
                    Some("role"),
                    "is missing (waypoint, task, edge, obstacle or keep_out)",
                ));
            }
        }
    }
    Ok(c)
}

impl Collected {
    fn add(&mut self, f: &Feat, role: &str, origin: &str) -> Result<(), GeoJsonError> {
        match role {
            "waypoint" => self.waypoint(f, origin)?,
            "task" | "edge" => {
                f.geometry(origin, "LineString")?;
                let (a, b) = (f.id(origin, "from")?, f.id(origin, "to")?);
                if role == "task" {
                    let w = f.required(origin, "weight")?;
                    if w <= 0.0 {
                        return Err(f.fail(
                            origin,
                            Some("weight"),
                            format!("must be > 0, got {w}"),
                        ));
                    }
                    self.tasks.push((a, b, w, f.desc.clone()));
                } else {
                    self.edges.push((a, b, f.desc.clone()));
                }
            }
            "obstacle" => self.obstacles.push((obstacle(f, origin)?, f.desc.clone())),
            "keep_out" => self.zones.push((keep_out(f, origin)?, f.desc.clone())),
            other => {
                return Err(f.fail(
                    origin,
                    Some("role"),
                    format!("unknown role {other:?} (waypoint, task, edge, obstacle or keep_out)"),
                ));
            }
        }
        Ok(())
    }

    fn waypoint(&mut self, f: &Feat, origin: &str) -> Result<(), GeoJsonError> {
        let geojson::GeometryValue::Point { coordinates } = f.geometry(origin, "Point")? else {
            unreachable!("checked by geometry()")
        };
        let at = lon_lat(f, origin, &coordinates)?;
        let id = f.id(origin, "id")?;
        if id == 0 {
            return Err(f.fail(origin, Some("id"), "waypoint ids start at 1"));
        }
        if let Some(other) = self.waypoints.iter().find(|w| w.0 == id) {
            return Err(f.fail(
                origin,
                Some("id"),
                format!("id {id} is also the id of {}", other.3),
            ));
        }
        let depth = f.required(origin, "depth_m")?;
        if depth < 0.0 {
            return Err(f.fail(
                origin,
                Some("depth_m"),
                format!("must be >= 0 (metres below the surface), got {depth}"),
            ));
        }
        if f.flag(origin, "start")? {
            self.starts.push((id, f.desc.clone()));
        }
        if f.flag(origin, "destination")? {
            self.destinations.push((id, f.desc.clone()));
        }
        self.waypoints.push((id, at, depth, f.desc.clone()));
        Ok(())
    }

    /// The one waypoint flagged `what` (start or destination).
    fn the_one(&self, what: &str, origin: &str) -> Result<u64, GeoJsonError> {
        let list = if what == "start" {
            &self.starts
        } else {
            &self.destinations
        };
        match list.as_slice() {
            [(id, _)] => Ok(*id),
            [] => Err(GeoJsonError::File {
                origin: origin.into(),
                message: format!("no waypoint has `{what}: true` (exactly one must)"),
            }),
            [_, (_, second), ..] => Err(GeoJsonError::Feature {
                origin: origin.into(),
                feature: second.clone(),
                property: Some(what.into()),
                message: format!("a second `{what}: true` (exactly one waypoint is the {what})"),
            }),
        }
    }

    /// The stack's id (1..=n, the file's ids in order) of the file's waypoint `id`, named by
    /// the feature that refers to it.
    fn internal(&self, id: u64, desc: &str, prop: &str, origin: &str) -> Result<i64, GeoJsonError> {
        self.waypoints
            .iter()
            .position(|w| w.0 == id)
            .map(|i| i as i64 + 1)
            .ok_or_else(|| GeoJsonError::Feature {
                origin: origin.into(),
                feature: desc.into(),
                property: Some(prop.into()),
                message: format!("waypoint {id} does not exist"),
            })
    }

    /// The graph's edges: complete, or exactly the listed ones and the tasks, each pair once.
    fn edge_spec(&self, origin: &str, origins: &mut Origins) -> Result<toml::Value, GeoJsonError> {
        if self.edges.is_empty() {
            return Ok(table(vec![(
                "kind",
                toml::Value::String("complete".into()),
            )]));
        }
        let mut pairs: Vec<(i64, i64, String)> = Vec::new();
        let listed = self.edges.iter().map(|(a, b, d)| (a, b, d));
        for (a, b, desc) in listed.chain(self.tasks.iter().map(|(a, b, _, d)| (a, b, d))) {
            let (x, y) = (
                self.internal(*a, desc, "from", origin)?,
                self.internal(*b, desc, "to", origin)?,
            );
            let key = (x.min(y), x.max(y));
            if !pairs.iter().any(|p| (p.0, p.1) == key) {
                pairs.push((key.0, key.1, desc.clone()));
            }
        }
        for (k, p) in pairs.iter().enumerate() {
            origins.add(format!("graph.edges.pairs[{k}]"), p.2.clone());
        }
        let pair = |p: &(i64, i64, String)| {
            toml::Value::Array(vec![toml::Value::Integer(p.0), toml::Value::Integer(p.1)])
        };
        Ok(table(vec![
            ("kind", toml::Value::String("list".into())),
            (
                "pairs",
                toml::Value::Array(pairs.iter().map(pair).collect()),
            ),
        ]))
    }
}

/// The embedded default beneath the `mission` member: the paper's field dropped (a charted
/// world derives its own), no random obstacles unless the member asks, the grid's path
/// relative to `base` made absolute.
fn base_mission(
    obj: &Map<String, Value>,
    origin: &str,
    base: &Path,
) -> Result<toml::Table, GeoJsonError> {
    let file_err = |message: String| GeoJsonError::File {
        origin: origin.into(),
        message,
    };
    let mut mission: toml::Table =
        toml::from_str(PAPER_MISSION_TOML).map_err(|e| file_err(e.to_string()))?;
    mission.remove("field");
    let mut generate = false;
    if let Some(member) = obj.get("mission") {
        let over =
            json_toml::to_toml(member, "mission").map_err(|m| file_err(format!("member {m}")))?;
        let toml::Value::Table(over) = over else {
            return Err(file_err(
                "member `mission` must be an object of mission keys".into(),
            ));
        };
        generate = over
            .get("obstacles")
            .and_then(|o| o.get("generate"))
            .and_then(toml::Value::as_bool)
            .unwrap_or(false);
        json_toml::merge(&mut mission, over);
    }
    set(
        &mut mission,
        &["obstacles", "generate"],
        toml::Value::Boolean(generate),
    );
    if let Some(grid) = mission.get_mut("seafloor").and_then(|s| s.get_mut("grid"))
        && let Some(g) = grid.as_str()
        && Path::new(g).is_relative()
    {
        let joined = base.join(g);
        let absolute = std::path::absolute(&joined).unwrap_or(joined);
        *grid = toml::Value::String(absolute.display().to_string());
    }
    Ok(mission)
}

/// The features and the `mission` member as a TOML mission table (the embedded default
/// beneath), and where each part came from.
fn to_mission_table(
    doc: &Value,
    origin: &str,
    base: &Path,
) -> Result<(toml::Table, Origins), GeoJsonError> {
    let file_err = |message: &str| GeoJsonError::File {
        origin: origin.into(),
        message: message.into(),
    };
    let obj = doc
        .as_object()
        .filter(|o| o.get("type").and_then(Value::as_str) == Some("FeatureCollection"))
        .ok_or_else(|| file_err("a GeoJSON FeatureCollection is needed"))?;
    let features = obj
        .get("features")
        .and_then(Value::as_array)
        .ok_or_else(|| file_err("the FeatureCollection has no `features` array"))?;
    let mut c = collect(features, origin)?;
    let (start, destination) = (
        c.the_one("start", origin)?,
        c.the_one("destination", origin)?,
    );
    c.waypoints.sort_by_key(|w| w.0);
    let mut origins = Origins::default();
    let mut wp_rows = Vec::new();
    for (k, (id, at, depth, desc)) in c.waypoints.iter().enumerate() {
        wp_rows.push(table(vec![
            ("id", toml::Value::Integer(k as i64 + 1)),
            ("label", toml::Value::String(id.to_string())),
            ("lon_deg", toml::Value::Float(at[0])),
            ("lat_deg", toml::Value::Float(at[1])),
            ("depth_m", toml::Value::Float(*depth)),
        ]));
        origins.add(format!("graph.waypoints[{k}]"), desc.clone());
    }
    let mut task_rows = Vec::new();
    for (k, (a, b, w, desc)) in c.tasks.iter().enumerate() {
        task_rows.push(table(vec![
            (
                "from",
                toml::Value::Integer(c.internal(*a, desc, "from", origin)?),
            ),
            (
                "to",
                toml::Value::Integer(c.internal(*b, desc, "to", origin)?),
            ),
            ("weight", toml::Value::Float(*w)),
        ]));
        origins.add(format!("tasks.list[{k}]"), desc.clone());
    }
    let edge_spec = c.edge_spec(origin, &mut origins)?;
    let mut mission = base_mission(obj, origin, base)?;
    let (start_desc, dest_desc) = (c.starts[0].1.clone(), c.destinations[0].1.clone());
    let start = c.internal(start, &start_desc, "start", origin)?;
    let destination = c.internal(destination, &dest_desc, "destination", origin)?;
    set(
        &mut mission,
        &["graph", "waypoints"],
        toml::Value::Array(wp_rows),
    );
    set(
        &mut mission,
        &["graph", "start"],
        toml::Value::Integer(start),
    );
    set(
        &mut mission,
        &["graph", "destination"],
        toml::Value::Integer(destination),
    );
    set(&mut mission, &["graph", "edges"], edge_spec);
    origins.add("graph.start".into(), start_desc);
    origins.add("graph.destination".into(), dest_desc);
    mission.insert(
        "tasks".into(),
        table(vec![
            ("kind", toml::Value::String("list".into())),
            ("list", toml::Value::Array(task_rows)),
        ]),
    );
    for (k, (_, desc)) in c.obstacles.iter().enumerate() {
        origins.add(format!("obstacles.list[{k}]"), desc.clone());
    }
    let obstacles = c.obstacles.into_iter().map(|o| o.0).collect();
    set(
        &mut mission,
        &["obstacles", "list"],
        toml::Value::Array(obstacles),
    );
    for (k, (_, desc)) in c.zones.iter().enumerate() {
        origins.add(format!("keep_out[{k}]"), desc.clone());
    }
    if !c.zones.is_empty() {
        let zones = c.zones.into_iter().map(|z| z.0).collect();
        mission.insert("keep_out".into(), toml::Value::Array(zones));
    }
    Ok((mission, origins))
}

fn set(t: &mut toml::Table, path: &[&str], v: toml::Value) {
    let (last, parents) = path.split_last().expect("a non-empty path");
    let mut cur = t;
    for p in parents {
        let entry = cur
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if !entry.is_table() {
            *entry = toml::Value::Table(toml::Table::new());
        }
        cur = entry.as_table_mut().expect("made a table just above");
    }
    cur.insert(last.to_string(), v);
}

fn obstacle(f: &Feat, origin: &str) -> Result<toml::Value, GeoJsonError> {
    let geojson::GeometryValue::Point { coordinates } = f.geometry(origin, "Point")? else {
        unreachable!("checked by geometry()")
    };
    let at = lon_lat(f, origin, &coordinates)?;
    let kind = match f.props.get("kind").and_then(Value::as_str) {
        Some(k @ ("static" | "uncertain" | "moving")) => k,
        Some(other) => {
            return Err(f.fail(
                origin,
                Some("kind"),
                format!("unknown kind {other:?} (static, uncertain or moving)"),
            ));
        }
        None => {
            return Err(f.fail(
                origin,
                Some("kind"),
                "is missing (static, uncertain or moving)",
            ));
        }
    };
    let radius = f.required(origin, "radius_m")?;
    if radius <= 0.0 {
        return Err(f.fail(
            origin,
            Some("radius_m"),
            format!("must be > 0, got {radius}"),
        ));
    }
    let depth = f.required(origin, "depth_m")?;
    if depth < 0.0 {
        return Err(f.fail(
            origin,
            Some("depth_m"),
            format!("must be >= 0, got {depth}"),
        ));
    }
    let mut row = vec![
        ("kind", toml::Value::String(kind.into())),
        ("lon_deg", toml::Value::Float(at[0])),
        ("lat_deg", toml::Value::Float(at[1])),
        ("depth_m", toml::Value::Float(depth)),
        ("radius_m", toml::Value::Float(radius)),
    ];
    match f.number(origin, "radius_sigma_m")? {
        Some(s) if s < 0.0 => {
            return Err(f.fail(
                origin,
                Some("radius_sigma_m"),
                format!("must be >= 0, got {s}"),
            ));
        }
        Some(s) => row.push(("radius_sigma_m", toml::Value::Float(s))),
        None if kind == "uncertain" => {
            return Err(f.fail(
                origin,
                Some("radius_sigma_m"),
                "an uncertain obstacle needs radius_sigma_m (σ of its radius)",
            ));
        }
        None => {}
    }
    match f.props.get("velocity_mps") {
        None if kind == "moving" => {
            return Err(f.fail(
                origin,
                Some("velocity_mps"),
                "a moving obstacle needs velocity_mps = [east, north] or [east, north, down]",
            ));
        }
        None => {}
        Some(_) if kind != "moving" => {
            return Err(f.fail(
                origin,
                Some("velocity_mps"),
                format!("a {kind} obstacle does not move"),
            ));
        }
        Some(Value::Array(v))
            if (2..=3).contains(&v.len())
                && v.iter().all(|x| x.as_f64().is_some_and(f64::is_finite)) =>
        {
            row.push((
                "velocity_mps",
                toml::Value::Array(
                    v.iter()
                        .map(|x| toml::Value::Float(x.as_f64().unwrap_or(0.0)))
                        .collect(),
                ),
            ));
        }
        Some(other) => {
            return Err(f.fail(
                origin,
                Some("velocity_mps"),
                format!("must be [east, north] or [east, north, down] in m/s, got {other}"),
            ));
        }
    }
    Ok(table(row))
}

fn keep_out(f: &Feat, origin: &str) -> Result<toml::Value, GeoJsonError> {
    let geojson::GeometryValue::Polygon { coordinates } = f.geometry(origin, "Polygon")? else {
        unreachable!("checked by geometry()")
    };
    let Some(ring) = coordinates.first() else {
        return Err(f.fail(
            origin,
            Some("coordinates"),
            "a polygon needs its exterior ring",
        ));
    };
    if coordinates.len() > 1 {
        return Err(f.fail(
            origin,
            Some("coordinates"),
            "holes (interior rings) are not supported in a keep-out zone",
        ));
    }
    if ring.len() < 4 {
        return Err(f.fail(
            origin,
            Some("coordinates"),
            format!(
                "a ring needs at least 4 positions (3 corners and the first again), got {}",
                ring.len()
            ),
        ));
    }
    let points = ring
        .iter()
        .map(|p| lon_lat(f, origin, p))
        .collect::<Result<Vec<_>, _>>()?;
    if points.first() != points.last() {
        return Err(f.fail(
            origin,
            Some("coordinates"),
            "the ring is not closed (RFC 7946: its last position repeats the first)",
        ));
    }
    let mut row = vec![(
        "lon_lat_deg",
        toml::Value::Array(
            points
                .iter()
                .map(|p| {
                    toml::Value::Array(vec![toml::Value::Float(p[0]), toml::Value::Float(p[1])])
                })
                .collect(),
        ),
    )];
    if let Some(Value::String(name)) = f.props.get("name") {
        row.push(("name", toml::Value::String(name.clone())));
    }
    Ok(table(row))
}
