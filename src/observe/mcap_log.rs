//! `mission.mcap`: the mission as Foxglove shows it, written by the launcher from the same
//! iceoryx2 topics the planners use (the planners are not slowed by logging).
//!
//! Channels (JSON message encoding, `jsonschema` schemas):
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/scene/graph` | `foxglove.SceneUpdate` | waypoints (spheres) and task edges (lines, width by weight), once |
//! | `/scene/route` | `foxglove.SceneUpdate` | the route, at every (re-)plan |
//! | `/scene/path` | `foxglove.SceneUpdate` | every local path |
//! | `/scene/obstacles` | `foxglove.SceneUpdate` | what the vehicle knows of obstacles (every 10th snapshot) |
//! | `/vehicle/pose` | `foxglove.PoseInFrame` | the vehicle, every 2 s of simulation time |
//! | `/trajectory` | `foxglove.PosesInFrame` | the trajectory so far (10 s spacing), at every waypoint |
//! | `/vehicle_state`, `/route`, `/local_path`, `/mission_progress`, `/faults` | `auv.*` | the messages themselves |
//!
//! Log time is simulation time. Foxglove's z axis points up, ours (depth) down: the scene
//! shows z = −depth in frame `world`.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use serde_json::{Value, json};
use shared_types::Scenario;
use shared_types::messages::{LocalPath, MissionProgress, ObstacleSnapshot, Route, VehicleState};

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("mission log {0}: {1}")]
    Io(String, String),
}

fn io(path: &str) -> impl Fn(mcap::McapError) -> LogError + '_ {
    move |e| LogError::Io(path.to_string(), e.to_string())
}

/// Every channel: topic, schema name, schema.
fn channels() -> Vec<(&'static str, &'static str, Value)> {
    vec![
        (
            "/scene/graph",
            "foxglove.SceneUpdate",
            scene_update_schema(),
        ),
        (
            "/scene/route",
            "foxglove.SceneUpdate",
            scene_update_schema(),
        ),
        ("/scene/path", "foxglove.SceneUpdate", scene_update_schema()),
        (
            "/scene/obstacles",
            "foxglove.SceneUpdate",
            scene_update_schema(),
        ),
        (
            "/vehicle/pose",
            "foxglove.PoseInFrame",
            pose_in_frame_schema(),
        ),
        (
            "/trajectory",
            "foxglove.PosesInFrame",
            poses_in_frame_schema(),
        ),
        ("/vehicle_state", "auv.VehicleState", vehicle_state_schema()),
        ("/route", "auv.Route", route_schema()),
        ("/local_path", "auv.LocalPath", local_path_schema()),
        (
            "/mission_progress",
            "auv.MissionProgress",
            progress_schema(),
        ),
        ("/faults", "auv.Fault", fault_schema()),
    ]
}

pub struct MissionLog {
    path: String,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    ids: BTreeMap<&'static str, u16>,
    seq: u32,
    trajectory: Vec<[f64; 4]>,
    snapshots: u64,
    last_t: f64,
    last_state: Option<f64>,
}

/// Simulation time between logged vehicle states.
pub const STATE_PERIOD_S: f64 = 2.0;

fn time(t: f64) -> Value {
    let ns = (t.max(0.0) * 1e9) as u64;
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn point(p: [f64; 3]) -> Value {
    json!({"x": p[0], "y": p[1], "z": -p[2]})
}

fn pose(p: [f64; 3], yaw: f64) -> Value {
    json!({
        "position": point(p),
        "orientation": {"x": 0.0, "y": 0.0, "z": (yaw / 2.0).sin(), "w": (yaw / 2.0).cos()}
    })
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": a})
}

/// A SceneEntity with every primitive array present (Foxglove requires them, even empty).
fn entity(t: f64, id: &str, spheres: Vec<Value>, lines: Vec<Value>) -> Value {
    json!({
        "timestamp": time(t),
        "frame_id": "world",
        "id": id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": false,
        "metadata": [],
        "arrows": [], "cubes": [], "spheres": spheres, "cylinders": [],
        "lines": lines, "triangles": [], "texts": [], "models": []
    })
}

fn line(points: Vec<Value>, thickness: f64, c: Value) -> Value {
    json!({
        "type": 0,
        "pose": pose([0.0; 3], 0.0),
        "thickness": thickness,
        "scale_invariant": true,
        "points": points,
        "color": c,
        "colors": [],
        "indices": []
    })
}

fn sphere(p: [f64; 3], diameter: f64, c: Value) -> Value {
    json!({
        "pose": pose(p, 0.0),
        "size": {"x": diameter, "y": diameter, "z": diameter},
        "color": c
    })
}

impl MissionLog {
    pub fn create(path: &Path, scenario: &Scenario) -> Result<MissionLog, LogError> {
        let p = path.display().to_string();
        let file = File::create(path).map_err(|e| LogError::Io(p.clone(), e.to_string()))?;
        let opts = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library("auv-stack");
        let mut writer = opts.create(BufWriter::new(file)).map_err(io(&p))?;
        let mut ids = BTreeMap::new();
        for (topic, name, schema) in channels() {
            let schema_bytes =
                serde_json::to_vec(&schema).map_err(|e| LogError::Io(p.clone(), e.to_string()))?;
            let sid = writer
                .add_schema(name, "jsonschema", &schema_bytes)
                .map_err(io(&p))?;
            let cid = writer
                .add_channel(sid, topic, "json", &BTreeMap::new())
                .map_err(io(&p))?;
            ids.insert(topic, cid);
        }
        let mut log = MissionLog {
            path: p,
            writer: Some(writer),
            ids,
            seq: 0,
            trajectory: Vec::new(),
            snapshots: 0,
            last_t: 0.0,
            last_state: None,
        };
        log.graph(scenario)?;
        Ok(log)
    }

    /// A log that writes nothing (`run --no-mcap`).
    pub fn off() -> MissionLog {
        MissionLog {
            path: String::new(),
            writer: None,
            ids: BTreeMap::new(),
            seq: 0,
            trajectory: Vec::new(),
            snapshots: 0,
            last_t: 0.0,
            last_state: None,
        }
    }

    fn write(&mut self, topic: &'static str, t: f64, v: &Value) -> Result<(), LogError> {
        let Some(&channel_id) = self.ids.get(topic) else {
            return Ok(());
        };
        let Some(w) = self.writer.as_mut() else {
            return Ok(());
        };
        self.seq += 1;
        let ns = (t.max(0.0) * 1e9) as u64;
        let data =
            serde_json::to_vec(v).map_err(|e| LogError::Io(self.path.clone(), e.to_string()))?;
        w.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id,
                sequence: self.seq,
                log_time: ns,
                publish_time: ns,
            },
            &data,
        )
        .map_err(io(&self.path))
    }

    fn graph(&mut self, s: &Scenario) -> Result<(), LogError> {
        let spheres = s
            .waypoints
            .iter()
            .map(|w| {
                let c = if w.id == s.start || w.id == s.destination {
                    color(0.1, 0.8, 0.2, 1.0)
                } else {
                    color(0.2, 0.4, 1.0, 1.0)
                };
                sphere(w.pos(), 80.0, c)
            })
            .collect();
        let max_w = s.tasks.iter().map(|t| t.weight).fold(1.0, f64::max);
        let mut lines = Vec::new();
        for t in &s.tasks {
            if let (Some(a), Some(b)) = (s.waypoint(t.from), s.waypoint(t.to)) {
                lines.push(line(
                    vec![point(a.pos()), point(b.pos())],
                    2.0 + 6.0 * t.weight / max_w,
                    color(1.0, 0.6, 0.0, 0.9),
                ));
            }
        }
        let v = json!({"deletions": [], "entities": [entity(0.0, "graph", spheres, lines)]});
        self.write("/scene/graph", 0.0, &v)
    }

    pub fn route(&mut self, r: &Route, s: &Scenario) -> Result<(), LogError> {
        let t = r.header.sim_time_s;
        let pts: Vec<Value> = r
            .waypoints
            .as_slice()
            .iter()
            .filter_map(|w| s.waypoint(*w).map(|w| point(w.pos())))
            .collect();
        let v = json!({"deletions": [], "entities": [entity(t, "route", vec![], vec![line(pts, 3.0, color(0.9, 0.1, 0.9, 0.8))])]});
        self.write("/scene/route", t, &v)?;
        let raw = json!({
            "version": r.version, "reason": r.reason, "decision_for": r.decision_for,
            "waypoints": r.waypoints.as_slice(), "edge_expected_s": r.edge_expected_s.as_slice(),
            "weight": r.weight, "t_route_s": r.t_route_s, "t_available_s": r.t_available_s,
            "cost": r.cost, "cpu_ms": r.cpu_ms, "feasible": r.feasible == 1,
        });
        self.write("/route", t, &raw)
    }

    pub fn path(&mut self, p: &LocalPath) -> Result<(), LogError> {
        let t = p.header.sim_time_s;
        let pts: Vec<Value> = p.samples.as_slice().iter().map(|s| point(s.pos)).collect();
        let id = format!("path-{}-{}", p.route_version, p.edge_index);
        let c = if p.feasible == 1 {
            color(0.0, 0.9, 0.9, 1.0)
        } else {
            color(1.0, 0.0, 0.0, 1.0)
        };
        let v =
            json!({"deletions": [], "entities": [entity(t, &id, vec![], vec![line(pts, 2.0, c)])]});
        self.write("/scene/path", t, &v)?;
        let samples: Vec<Value> = p
            .samples
            .as_slice()
            .iter()
            .map(|s| json!({"t": s.t, "x": s.pos[0], "y": s.pos[1], "z": s.pos[2]}))
            .collect();
        let raw = json!({
            "route_version": p.route_version, "edge_index": p.edge_index, "from": p.from, "to": p.to,
            "path_id": p.path_id, "reason": p.reason, "feasible": p.feasible == 1,
            "t_path_s": p.t_path_s, "hold_s": p.hold_s, "t_expected_s": p.t_expected_s, "violation": p.violation,
            "cost": p.cost, "cpu_ms": p.cpu_ms, "samples": samples,
        });
        self.write("/local_path", t, &raw)
    }

    /// Vehicle state, at most every [`STATE_PERIOD_S`] of simulation time.
    pub fn state(&mut self, v: &VehicleState) -> Result<(), LogError> {
        let t = v.header.sim_time_s;
        if self
            .last_state
            .is_some_and(|last| t - last < STATE_PERIOD_S)
        {
            return Ok(());
        }
        self.last_state = Some(t);
        self.last_t = self.last_t.max(t);
        let p = json!({"timestamp": time(t), "frame_id": "world", "pose": pose(v.position, v.attitude[2])});
        self.write("/vehicle/pose", t, &p)?;
        if self
            .trajectory
            .last()
            .is_none_or(|last| t - last[3] >= 10.0)
        {
            self.trajectory
                .push([v.position[0], v.position[1], v.position[2], t]);
        }
        let raw = json!({
            "position": v.position, "attitude": v.attitude, "velocity": v.velocity,
            "cross_track_m": v.cross_track_m, "route_version": v.route_version,
            "edge_index": v.edge_index, "from": v.from, "to": v.to, "following": v.following == 1,
        });
        self.write("/vehicle_state", t, &raw)
    }

    pub fn snapshot(&mut self, s: &ObstacleSnapshot) -> Result<(), LogError> {
        self.snapshots += 1;
        if self.snapshots % 10 != 1 {
            return Ok(());
        }
        let t = s.header.sim_time_s;
        let spheres: Vec<Value> = s
            .obstacles
            .as_slice()
            .iter()
            .map(|o| {
                let c = match o.kind {
                    0 => color(0.5, 0.5, 0.5, 0.6),
                    1 => color(1.0, 0.6, 0.1, 0.6),
                    _ => color(1.0, 0.1, 0.1, 0.6),
                };
                sphere(o.position, 2.0 * o.radius, c)
            })
            .collect();
        let v = json!({"deletions": [], "entities": [entity(t, "obstacles", spheres, vec![])]});
        self.write("/scene/obstacles", t, &v)
    }

    pub fn progress(&mut self, p: &MissionProgress) -> Result<(), LogError> {
        let t = p.elapsed_s;
        let raw = json!({
            "status": p.status, "current_waypoint": p.current_waypoint, "edges_done": p.edges_done,
            "t_available_s": p.t_available_s, "elapsed_s": p.elapsed_s,
            "collected_weight": p.collected_weight, "collisions": p.collisions,
            "visited": p.visited.as_slice(),
        });
        self.write("/mission_progress", t, &raw)?;
        let poses: Vec<Value> = self
            .trajectory
            .iter()
            .map(|q| pose([q[0], q[1], q[2]], 0.0))
            .collect();
        let traj = json!({"timestamp": time(t), "frame_id": "world", "poses": poses});
        self.write("/trajectory", t, &traj)
    }

    pub fn fault(&mut self, f: &Value) -> Result<(), LogError> {
        let t = f["sim_time_s"].as_f64().unwrap_or(self.last_t);
        self.write("/faults", t, f)
    }

    pub fn finish(&mut self) -> Result<(), LogError> {
        if let Some(mut w) = self.writer.take() {
            w.finish().map_err(io(&self.path))?;
        }
        Ok(())
    }
}

// ---- schemas -----------------------------------------------------------------------

fn num() -> Value {
    json!({"type": "number"})
}
fn int() -> Value {
    json!({"type": "integer"})
}
fn obj(props: Vec<(&str, Value)>) -> Value {
    let required: Vec<&str> = props.iter().map(|(k, _)| *k).collect();
    let properties: serde_json::Map<String, Value> =
        props.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    json!({"type": "object", "properties": properties, "required": required})
}
fn arr(items: Value) -> Value {
    json!({"type": "array", "items": items})
}
fn time_schema() -> Value {
    obj(vec![("sec", int()), ("nsec", int())])
}
fn vec3() -> Value {
    obj(vec![("x", num()), ("y", num()), ("z", num())])
}
fn pose_schema() -> Value {
    obj(vec![
        ("position", vec3()),
        (
            "orientation",
            obj(vec![("x", num()), ("y", num()), ("z", num()), ("w", num())]),
        ),
    ])
}
fn color_schema() -> Value {
    obj(vec![("r", num()), ("g", num()), ("b", num()), ("a", num())])
}

fn scene_update_schema() -> Value {
    let sphere = obj(vec![
        ("pose", pose_schema()),
        ("size", vec3()),
        ("color", color_schema()),
    ]);
    let line = obj(vec![
        ("type", int()),
        ("pose", pose_schema()),
        ("thickness", num()),
        ("scale_invariant", json!({"type": "boolean"})),
        ("points", arr(vec3())),
        ("color", color_schema()),
        ("colors", arr(color_schema())),
        ("indices", arr(int())),
    ]);
    let any = json!({});
    let entity = obj(vec![
        ("timestamp", time_schema()),
        ("frame_id", json!({"type": "string"})),
        ("id", json!({"type": "string"})),
        ("lifetime", time_schema()),
        ("frame_locked", json!({"type": "boolean"})),
        ("metadata", arr(any.clone())),
        ("arrows", arr(any.clone())),
        ("cubes", arr(any.clone())),
        ("spheres", arr(sphere)),
        ("cylinders", arr(any.clone())),
        ("lines", arr(line)),
        ("triangles", arr(any.clone())),
        ("texts", arr(any.clone())),
        ("models", arr(any.clone())),
    ]);
    let mut s = obj(vec![("deletions", arr(any)), ("entities", arr(entity))]);
    s["title"] = json!("foxglove.SceneUpdate");
    s
}

fn pose_in_frame_schema() -> Value {
    let mut s = obj(vec![
        ("timestamp", time_schema()),
        ("frame_id", json!({"type": "string"})),
        ("pose", pose_schema()),
    ]);
    s["title"] = json!("foxglove.PoseInFrame");
    s
}

fn poses_in_frame_schema() -> Value {
    let mut s = obj(vec![
        ("timestamp", time_schema()),
        ("frame_id", json!({"type": "string"})),
        ("poses", arr(pose_schema())),
    ]);
    s["title"] = json!("foxglove.PosesInFrame");
    s
}

fn vehicle_state_schema() -> Value {
    obj(vec![
        ("position", arr(num())),
        ("attitude", arr(num())),
        ("velocity", arr(num())),
        ("cross_track_m", num()),
        ("route_version", int()),
        ("edge_index", int()),
        ("from", int()),
        ("to", int()),
        ("following", json!({"type": "boolean"})),
    ])
}

fn route_schema() -> Value {
    obj(vec![
        ("version", int()),
        ("reason", int()),
        ("decision_for", int()),
        ("waypoints", arr(int())),
        ("edge_expected_s", arr(num())),
        ("weight", num()),
        ("t_route_s", num()),
        ("t_available_s", num()),
        ("cost", num()),
        ("cpu_ms", num()),
        ("feasible", json!({"type": "boolean"})),
    ])
}

fn local_path_schema() -> Value {
    obj(vec![
        ("route_version", int()),
        ("edge_index", int()),
        ("from", int()),
        ("to", int()),
        ("path_id", int()),
        ("reason", int()),
        ("feasible", json!({"type": "boolean"})),
        ("t_path_s", num()),
        ("hold_s", num()),
        ("t_expected_s", num()),
        ("violation", num()),
        ("cost", num()),
        ("cpu_ms", num()),
        (
            "samples",
            arr(obj(vec![
                ("t", num()),
                ("x", num()),
                ("y", num()),
                ("z", num()),
            ])),
        ),
    ])
}

fn progress_schema() -> Value {
    obj(vec![
        ("status", int()),
        ("current_waypoint", int()),
        ("edges_done", int()),
        ("t_available_s", num()),
        ("elapsed_s", num()),
        ("collected_weight", num()),
        ("collisions", int()),
        ("visited", arr(int())),
    ])
}

fn fault_schema() -> Value {
    obj(vec![
        ("role", json!({"type": "string"})),
        ("kind", json!({"type": "string"})),
        ("trigger", json!({"type": "string"})),
        ("sim_time_s", num()),
    ])
}

/// Check `v` against the JSON-schema subset used above (type, properties, required, items).
pub fn validate(schema: &Value, v: &Value, at: &str) -> Result<(), String> {
    if let Some(t) = schema.get("type").and_then(Value::as_str) {
        let ok = match t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "number" => v.is_number(),
            "integer" => v.is_i64() || v.is_u64(),
            "string" => v.is_string(),
            "boolean" => v.is_boolean(),
            _ => true,
        };
        if !ok {
            return Err(format!("{at}: expected {t}, found {v}"));
        }
    }
    if let Some(req) = schema.get("required").and_then(Value::as_array) {
        for k in req.iter().filter_map(Value::as_str) {
            if v.get(k).is_none() {
                return Err(format!("{at}: missing field {k:?}"));
            }
        }
    }
    if let Some(props) = schema.get("properties").and_then(Value::as_object) {
        for (k, s) in props {
            if let Some(x) = v.get(k) {
                validate(s, x, &format!("{at}.{k}"))?;
            }
        }
    }
    if let (Some(items), Some(xs)) = (schema.get("items"), v.as_array()) {
        for (i, x) in xs.iter().enumerate() {
            validate(items, x, &format!("{at}[{i}]"))?;
        }
    }
    Ok(())
}

/// Read an MCAP file back and validate every message against its channel's schema:
/// message count per topic, or the first problem.
pub fn check(path: &Path) -> Result<BTreeMap<String, u64>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let stream =
        mcap::MessageStream::new(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut counts = BTreeMap::new();
    for m in stream {
        let m = m.map_err(|e| format!("{}: {e}", path.display()))?;
        let ch = &m.channel;
        let schema = ch
            .schema
            .as_ref()
            .ok_or_else(|| format!("{}: channel {} has no schema", path.display(), ch.topic))?;
        if schema.encoding != "jsonschema" || ch.message_encoding != "json" {
            return Err(format!(
                "{}: channel {} is not JSON",
                path.display(),
                ch.topic
            ));
        }
        let s: Value = serde_json::from_slice(&schema.data)
            .map_err(|e| format!("schema {}: {e}", schema.name))?;
        let v: Value = serde_json::from_slice(&m.data)
            .map_err(|e| format!("{} message {}: {e}", ch.topic, m.sequence))?;
        validate(&s, &v, &format!("{} #{}", ch.topic, m.sequence))?;
        *counts.entry(ch.topic.clone()).or_insert(0) += 1;
    }
    Ok(counts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schema_check_catches_missing_and_mistyped_fields() {
        let s = scene_update_schema();
        let good = json!({"deletions": [], "entities": [entity(1.0, "x", vec![sphere([1.0, 2.0, 3.0], 4.0, color(1.0, 0.0, 0.0, 1.0))], vec![])]});
        assert!(validate(&s, &good, "m").is_ok());
        let mut no_lines = good.clone();
        no_lines["entities"][0]
            .as_object_mut()
            .unwrap()
            .remove("lines");
        assert!(validate(&s, &no_lines, "m").unwrap_err().contains("lines"));
        let mut bad_type = good.clone();
        bad_type["entities"][0]["spheres"][0]["size"]["x"] = json!("big");
        assert!(
            validate(&s, &bad_type, "m")
                .unwrap_err()
                .contains("expected number")
        );
    }

    #[test]
    fn a_written_log_reads_back_valid() {
        let m = shared_types::Mission::paper().unwrap();
        let sc = shared_types::Scenario::generate(&m).unwrap();
        let path = std::env::temp_dir().join(format!("auv-mcap-{}.mcap", std::process::id()));
        let mut log = MissionLog::create(&path, &sc).unwrap();
        let mut v = VehicleState::default();
        for t in 0..10 {
            v.header.sim_time_s = f64::from(t);
            log.state(&v).unwrap();
        }
        log.finish().unwrap();
        let counts = check(&path).unwrap();
        assert_eq!(counts["/scene/graph"], 1);
        assert_eq!(counts["/vehicle/pose"], 5, "every 2 s of 10 s");
        let _ = std::fs::remove_file(&path);
    }
}
