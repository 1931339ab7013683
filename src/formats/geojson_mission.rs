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
    index: usize,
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

/// The features and the `mission` member as a TOML mission table (the embedded default
/// beneath).
fn to_mission_table(
    doc: &Value,
    origin: &str,
    base: &Path,
) -> Result<(toml::Table, Origins), GeoJsonError> {
    let file_err = |message: String| GeoJsonError::File {
        origin: origin.into(),
        message,
    };
    let obj = doc
        .as_object()
        .ok_or_else(|| file_err("a GeoJSON FeatureCollection object is needed".into()))?;
    if obj.get("type").and_then(Value::as_str) != Some("FeatureCollection") {
        return Err(file_err(format!(
            "a FeatureCollection is needed, got type {}",
            obj.get("type")
                .map_or("none".to_string(), |t| t.to_string())
        )));
    }
    let features = obj
        .get("features")
        .and_then(Value::as_array)
        .ok_or_else(|| file_err("the FeatureCollection has no `features` array".into()))?;
    let mut origins = Origins::default();
    let mut waypoints: Vec<(u64, [f64; 2], f64, String)> = Vec::new();
    let (mut starts, mut destinations) = (Vec::new(), Vec::new());
    let mut tasks: Vec<(u64, u64, f64, String)> = Vec::new();
    let mut edges: Vec<(u64, u64, String)> = Vec::new();
    let mut obstacles: Vec<(toml::Value, String)> = Vec::new();
    let mut zones: Vec<(toml::Value, String)> = Vec::new();
    for (index, fv) in features.iter().enumerate() {
        let fo = fv.as_object().ok_or_else(|| GeoJsonError::Feature {
            origin: origin.into(),
            feature: format!("feature {index}"),
            property: None,
            message: "is not a JSON object".into(),
        })?;
        let props = match fo.get("properties") {
            Some(Value::Object(p)) => p,
            _ => {
                return Err(GeoJsonError::Feature {
                    origin: origin.into(),
                    feature: format!("feature {index}"),
                    property: Some("properties".into()),
                    message: "a properties object with a `role` is needed".into(),
                });
            }
        };
        let id_text = props
            .get("id")
            .or_else(|| fo.get("id"))
            .map(|v| v.as_str().map_or(v.to_string(), str::to_string));
        // Named by its index, and by its id, or what it is where it has none.
        let prop = |k: &str| {
            props
                .get(k)
                .map(|v| v.as_str().map_or(v.to_string(), str::to_string))
        };
        let role_text = props.get("role").and_then(Value::as_str).unwrap_or("");
        let desc = match (&id_text, role_text) {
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
        };
        let f = Feat {
            index,
            props,
            geometry: fo.get("geometry"),
            desc,
        };
        let role = match props.get("role") {
            Some(Value::String(r)) => r.as_str(),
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
        };
        match role {
            "waypoint" => {
                let geojson::GeometryValue::Point { coordinates } = f.geometry(origin, "Point")?
                else {
                    unreachable!("checked by geometry()")
                };
                let at = lon_lat(&f, origin, &coordinates)?;
                let id = f.id(origin, "id")?;
                if id == 0 {
                    return Err(f.fail(origin, Some("id"), "waypoint ids start at 1"));
                }
                if let Some(other) = waypoints.iter().find(|w| w.0 == id) {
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
                    starts.push((id, f.desc.clone()));
                }
                if f.flag(origin, "destination")? {
                    destinations.push((id, f.desc.clone()));
                }
                waypoints.push((id, at, depth, f.desc.clone()));
            }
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
                    tasks.push((a, b, w, f.desc.clone()));
                } else {
                    edges.push((a, b, f.desc.clone()));
                }
            }
            "obstacle" => obstacles.push((obstacle(&f, origin)?, f.desc.clone())),
            "keep_out" => zones.push((keep_out(&f, origin)?, f.desc.clone())),
            other => {
                return Err(f.fail(
                    origin,
                    Some("role"),
                    format!("unknown role {other:?} (waypoint, task, edge, obstacle or keep_out)"),
                ));
            }
        }
        let _ = f.index;
    }
    let one = |list: &[(u64, String)], what: &str| -> Result<u64, GeoJsonError> {
        match list {
            [(id, _)] => Ok(*id),
            [] => Err(file_err(format!(
                "no waypoint has `{what}: true` (exactly one must)"
            ))),
            [_, (_, second), ..] => Err(GeoJsonError::Feature {
                origin: origin.into(),
                feature: second.clone(),
                property: Some(what.into()),
                message: format!("a second `{what}: true` (exactly one waypoint is the {what})"),
            }),
        }
    };
    let start = one(&starts, "start")?;
    let destination = one(&destinations, "destination")?;
    // The stack numbers waypoints 1..=n: the file's ids in order (kept as labels).
    waypoints.sort_by_key(|w| w.0);
    let internal = |id: u64| {
        waypoints
            .iter()
            .position(|w| w.0 == id)
            .map(|i| i as i64 + 1)
    };
    let known = |id: u64, desc: &str, prop: &str| {
        internal(id).ok_or_else(|| GeoJsonError::Feature {
            origin: origin.into(),
            feature: desc.into(),
            property: Some(prop.into()),
            message: format!("waypoint {id} does not exist"),
        })
    };
    let mut wp_rows = Vec::new();
    for (k, (id, at, depth, desc)) in waypoints.iter().enumerate() {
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
    for (k, (a, b, w, desc)) in tasks.iter().enumerate() {
        task_rows.push(table(vec![
            ("from", toml::Value::Integer(known(*a, desc, "from")?)),
            ("to", toml::Value::Integer(known(*b, desc, "to")?)),
            ("weight", toml::Value::Float(*w)),
        ]));
        origins.add(format!("tasks.list[{k}]"), desc.clone());
    }
    let edge_spec = if edges.is_empty() {
        table(vec![("kind", toml::Value::String("complete".into()))])
    } else {
        // Exactly the listed edges and the tasks, each pair once.
        let mut pairs: Vec<(i64, i64, String)> = Vec::new();
        for (a, b, desc) in edges
            .iter()
            .map(|(a, b, d)| (a, b, d))
            .chain(tasks.iter().map(|(a, b, _, d)| (a, b, d)))
        {
            let (x, y) = (known(*a, desc, "from")?, known(*b, desc, "to")?);
            let key = (x.min(y), x.max(y));
            if !pairs.iter().any(|p| (p.0, p.1) == key) {
                pairs.push((key.0, key.1, desc.clone()));
            }
        }
        for (k, p) in pairs.iter().enumerate() {
            origins.add(format!("graph.edges.pairs[{k}]"), p.2.clone());
        }
        table(vec![
            ("kind", toml::Value::String("list".into())),
            (
                "pairs",
                toml::Value::Array(
                    pairs
                        .iter()
                        .map(|p| {
                            toml::Value::Array(vec![
                                toml::Value::Integer(p.0),
                                toml::Value::Integer(p.1),
                            ])
                        })
                        .collect(),
                ),
            ),
        ])
    };
    let mut mission: toml::Table =
        toml::from_str(PAPER_MISSION_TOML).map_err(|e| file_err(e.to_string()))?;
    // The paper's field and obstacle draws do not belong to a charted world.
    mission.remove("field");
    if let Some(member) = obj.get("mission") {
        let over =
            json_toml::to_toml(member, "mission").map_err(|m| file_err(format!("member {m}")))?;
        let toml::Value::Table(over) = over else {
            return Err(file_err(
                "member `mission` must be an object of mission keys".into(),
            ));
        };
        let asks_obstacles = over
            .get("obstacles")
            .and_then(|o| o.get("generate"))
            .and_then(toml::Value::as_bool)
            .unwrap_or(false);
        json_toml::merge(&mut mission, over);
        set(
            &mut mission,
            &["obstacles", "generate"],
            toml::Value::Boolean(asks_obstacles),
        );
    } else {
        set(
            &mut mission,
            &["obstacles", "generate"],
            toml::Value::Boolean(false),
        );
    }
    if let Some(grid) = mission.get_mut("seafloor").and_then(|s| s.get_mut("grid"))
        && let Some(g) = grid.as_str()
        && Path::new(g).is_relative()
    {
        let joined = base.join(g);
        *grid = toml::Value::String(
            std::path::absolute(&joined)
                .unwrap_or(joined)
                .display()
                .to_string(),
        );
    }
    set(
        &mut mission,
        &["graph", "waypoints"],
        toml::Value::Array(wp_rows),
    );
    let start_i = internal(start).unwrap_or(1);
    let dest_i = internal(destination).unwrap_or(1);
    set(
        &mut mission,
        &["graph", "start"],
        toml::Value::Integer(start_i),
    );
    set(
        &mut mission,
        &["graph", "destination"],
        toml::Value::Integer(dest_i),
    );
    set(&mut mission, &["graph", "edges"], edge_spec);
    mission.insert(
        "tasks".into(),
        table(vec![
            ("kind", toml::Value::String("list".into())),
            ("list", toml::Value::Array(task_rows)),
        ]),
    );
    for (k, (_, desc)) in obstacles.iter().enumerate() {
        origins.add(format!("obstacles.list[{k}]"), desc.clone());
    }
    set(
        &mut mission,
        &["obstacles", "list"],
        toml::Value::Array(obstacles.into_iter().map(|o| o.0).collect()),
    );
    for (k, (_, desc)) in zones.iter().enumerate() {
        origins.add(format!("keep_out[{k}]"), desc.clone());
    }
    if !zones.is_empty() {
        mission.insert(
            "keep_out".into(),
            toml::Value::Array(zones.into_iter().map(|z| z.0).collect()),
        );
    }
    if let Some((_, d)) = starts.first() {
        origins.add("graph.start".into(), d.clone());
    }
    if let Some((_, d)) = destinations.first() {
        origins.add("graph.destination".into(), d.clone());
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
