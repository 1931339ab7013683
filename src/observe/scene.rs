//! The mission as Foxglove shows it: what the launcher turns the stack's messages into, once,
//! for both `mission.mcap` ([`super::mcap_log`]) and the live view ([`super::live`]).
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/scene/graph` | `foxglove.SceneUpdate` | waypoints (spheres) and task edges (lines, width by weight), once |
//! | `/scene/route` | `foxglove.SceneUpdate` | the route, at every (re-)plan |
//! | `/scene/path` | `foxglove.SceneUpdate` | every local path |
//! | `/scene/obstacles` | `foxglove.SceneUpdate` | what the vehicle knows of obstacles (one snapshot per 50 s) |
//! | `/vehicle/pose` | `foxglove.PoseInFrame` | the vehicle, every 2 s of simulation time |
//! | `/trajectory` | `foxglove.PosesInFrame` | the trajectory so far (20 s spacing), every 250 s |
//! | `/log` | `foxglove.Log` | the launcher's progress lines, faults, and every line a role writes to its log |
//! | `/vehicle_state`, `/route`, `/local_path`, `/mission_progress`, `/faults` | `auv.*` (JSON) | the messages themselves |
//!
//! Foxglove's well-known messages are protobuf with the SDK's schemas; the stack's own are JSON
//! with [`super::raw_schema`]. Log time is simulation time. Foxglove's z axis points up, ours
//! (depth) down: the scene shows z = −depth in frame `world`.

use std::collections::BTreeMap;
use std::sync::Arc;

use foxglove::messages::{
    Color, Duration, LinePrimitive, Log, Point3, Pose, PoseInFrame, PosesInFrame, Quaternion,
    SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3, line_primitive, log,
};
use foxglove::{Context, Encode, RawChannel};
use serde_json::{Value, json};
use shared_types::Scenario;
use shared_types::messages::{LocalPath, MissionProgress, ObstacleSnapshot, Route, StateSample};

use super::raw_schema;

/// Every channel the scene writes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Topic {
    Graph,
    RouteScene,
    PathScene,
    Obstacles,
    Pose,
    Trajectory,
    Log,
    VehicleState,
    Route,
    LocalPath,
    Progress,
    Faults,
    FleetGraph,
    FleetVehicles,
    FleetTracks,
    FleetState,
}

impl Topic {
    /// A vehicle's mission: what `run` logs and serves.
    pub const MISSION: [Topic; 12] = [
        Topic::Graph,
        Topic::RouteScene,
        Topic::PathScene,
        Topic::Obstacles,
        Topic::Pose,
        Topic::Trajectory,
        Topic::Log,
        Topic::VehicleState,
        Topic::Route,
        Topic::LocalPath,
        Topic::Progress,
        Topic::Faults,
    ];

    /// The fleet as the shore sees it: what the fleet's allocator logs and serves
    /// ([`super::fleet_scene`]).
    pub const FLEET: [Topic; 5] = [
        Topic::FleetGraph,
        Topic::FleetVehicles,
        Topic::FleetTracks,
        Topic::FleetState,
        Topic::Log,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Topic::Graph => "/scene/graph",
            Topic::RouteScene => "/scene/route",
            Topic::PathScene => "/scene/path",
            Topic::Obstacles => "/scene/obstacles",
            Topic::Pose => "/vehicle/pose",
            Topic::Trajectory => "/trajectory",
            Topic::Log => "/log",
            Topic::VehicleState => "/vehicle_state",
            Topic::Route => "/route",
            Topic::LocalPath => "/local_path",
            Topic::Progress => "/mission_progress",
            Topic::Faults => "/faults",
            Topic::FleetGraph => "/fleet/graph",
            Topic::FleetVehicles => "/fleet/vehicles",
            Topic::FleetTracks => "/fleet/tracks",
            Topic::FleetState => "/fleet/state",
        }
    }

    /// The channel's schema and message encoding.
    pub fn schema(self) -> (foxglove::Schema, String) {
        fn sdk<T: Encode>() -> (foxglove::Schema, String) {
            let schema = T::get_schema().unwrap_or_else(|| {
                foxglove::Schema::new(std::any::type_name::<T>(), "", Vec::new())
            });
            (schema, T::get_message_encoding())
        }
        fn own(schema: Value) -> (foxglove::Schema, String) {
            let name = schema["title"].as_str().unwrap_or("auv").to_string();
            let bytes = serde_json::to_vec(&schema).unwrap_or_default();
            (
                foxglove::Schema::new(name, "jsonschema", bytes),
                "json".into(),
            )
        }
        match self {
            Topic::Graph
            | Topic::RouteScene
            | Topic::PathScene
            | Topic::Obstacles
            | Topic::FleetGraph
            | Topic::FleetVehicles
            | Topic::FleetTracks => sdk::<SceneUpdate>(),
            Topic::Pose => sdk::<PoseInFrame>(),
            Topic::Trajectory => sdk::<PosesInFrame>(),
            Topic::Log => sdk::<Log>(),
            Topic::VehicleState => own(raw_schema::vehicle_state()),
            Topic::Route => own(raw_schema::route()),
            Topic::LocalPath => own(raw_schema::local_path()),
            Topic::Progress => own(raw_schema::progress()),
            Topic::Faults => own(raw_schema::fault()),
            Topic::FleetState => own(raw_schema::fleet_vehicle()),
        }
    }
}

/// One channel per topic of `topics` in a fresh SDK context (so two sinks of one launcher, the file and
/// the live view, never see each other's channels).
pub struct Channels {
    pub context: Arc<Context>,
    channels: BTreeMap<Topic, Arc<RawChannel>>,
}

impl Channels {
    pub fn new(topics: &[Topic]) -> Result<Channels, String> {
        let context = Context::new();
        let mut channels = BTreeMap::new();
        for &topic in topics {
            let (schema, encoding) = topic.schema();
            let ch = context
                .channel_builder(topic.name())
                .message_encoding(encoding)
                .schema(schema)
                .build_raw()
                .map_err(|e| format!("channel {}: {e}", topic.name()))?;
            channels.insert(topic, ch);
        }
        Ok(Channels { context, channels })
    }

    /// The topic of this set named `name`.
    pub fn topic_named(&self, name: &str) -> Option<Topic> {
        self.channels.keys().copied().find(|t| t.name() == name)
    }

    pub fn log(&self, f: &Frame) {
        if let Some(ch) = self.channels.get(&f.topic) {
            ch.log_with_meta(
                &f.data,
                foxglove::PartialMetadata::with_log_time(f.log_time_ns),
            );
        }
    }

    /// `f` to one sink only (a viewer that just subscribed).
    pub fn log_to(&self, f: &Frame, sink: foxglove::SinkId) {
        if let Some(ch) = self.channels.get(&f.topic) {
            let meta = foxglove::PartialMetadata::with_log_time(f.log_time_ns);
            ch.log_with_meta_to_sink(&f.data, meta, Some(sink));
        }
    }
}

/// One encoded message, ready for any sink.
#[derive(Debug, Clone)]
pub struct Frame {
    pub topic: Topic,
    /// Simulation time, ns.
    pub log_time_ns: u64,
    pub data: Vec<u8>,
}

#[derive(Debug, thiserror::Error)]
#[error("cannot encode a {topic} message: {reason}")]
pub struct EncodeError {
    topic: &'static str,
    reason: String,
}

/// Simulation time between logged vehicle states.
pub const STATE_PERIOD_S: f64 = 2.0;
/// Spacing of the trajectory's poses.
const TRAJECTORY_SPACING_S: f64 = 20.0;
/// The trajectory is re-sent in every period of this much simulation time.
const TRAJECTORY_PERIOD_S: f64 = 250.0;
/// One obstacle snapshot is shown per period of this much simulation time.
const SNAPSHOT_PERIOD_S: f64 = 50.0;

/// The `/vehicle_state` JSON frame, the most frequent: written straight from a struct, not
/// built as a `Value` map first. Its fields in alphabetical order, as every other frame's
/// keys come out of `serde_json`'s map, so the bytes are what a `json!` map gives.
#[derive(serde::Serialize)]
struct StateJson {
    attitude: [f64; 3],
    cross_track_m: f64,
    edge_index: u32,
    following: bool,
    from: u32,
    position: [f64; 3],
    route_version: u32,
    to: u32,
    velocity: [f64; 3],
}

/// Which period `t` falls in. Thinning by simulation time, not by arrival, keeps the log the
/// same from run to run of one seed (the launcher reads its topics in turns of varying size).
pub(super) fn period(t: f64, every: f64) -> u64 {
    (t.max(0.0) / every) as u64
}

pub(super) fn nanos(t: f64) -> u64 {
    (t.max(0.0) * 1e9) as u64
}

pub(super) fn time(t: f64) -> Option<Timestamp> {
    Some(Timestamp::saturating_from_epoch_secs_f64(t.max(0.0)))
}

pub(super) fn point(p: [f64; 3]) -> Point3 {
    Point3 {
        x: p[0],
        y: p[1],
        z: -p[2],
    }
}

pub(super) fn pose(p: [f64; 3], yaw: f64) -> Option<Pose> {
    Some(Pose {
        position: Some(Vector3 {
            x: p[0],
            y: p[1],
            z: -p[2],
        }),
        // Flipping z keeps a level heading's direction (cos ψ, sin ψ, 0): the yaw is the same.
        orientation: Some(Quaternion {
            x: 0.0,
            y: 0.0,
            z: (yaw / 2.0).sin(),
            w: (yaw / 2.0).cos(),
        }),
    })
}

pub(super) fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

pub(super) fn entity(t: f64, id: &str) -> SceneEntity {
    SceneEntity {
        timestamp: time(t),
        frame_id: "world".into(),
        id: id.into(),
        lifetime: Some(Duration::new(0, 0)),
        ..SceneEntity::default()
    }
}

pub(super) fn line(points: Vec<Point3>, thickness: f64, c: Option<Color>) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: pose([0.0; 3], 0.0),
        thickness,
        scale_invariant: true,
        points,
        color: c,
        ..LinePrimitive::default()
    }
}

/// The waypoints, start and destination green.
pub(super) fn waypoint_spheres(s: &Scenario, diameter: f64) -> Vec<SpherePrimitive> {
    (s.waypoints.iter())
        .map(|w| {
            let c = if w.id == s.start || w.id == s.destination {
                color(0.1, 0.8, 0.2, 1.0)
            } else {
                color(0.2, 0.4, 1.0, 1.0)
            };
            sphere(w.pos(), diameter, c)
        })
        .collect()
}

pub(super) fn sphere(p: [f64; 3], diameter: f64, c: Option<Color>) -> SpherePrimitive {
    SpherePrimitive {
        pose: pose(p, 0.0),
        size: Some(Vector3 {
            x: diameter,
            y: diameter,
            z: diameter,
        }),
        color: c,
    }
}

fn scene(e: SceneEntity) -> SceneUpdate {
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![e],
    }
}

/// Turns the stack's messages into [`Frame`]s, thinning the high-rate ones.
#[derive(Debug, Default)]
pub struct Scene {
    trajectory: Vec<([f64; 3], f64, f64)>,
    snapshot_period: Option<u64>,
    last_state: Option<f64>,
    trajectory_period: u64,
    last_t: f64,
}

impl Scene {
    pub fn new() -> Scene {
        Scene::default()
    }

    pub(super) fn sdk<T: Encode>(topic: Topic, t: f64, m: &T) -> Result<Frame, EncodeError> {
        let mut data = Vec::with_capacity(m.encoded_len().unwrap_or(256));
        let done = m.encode(&mut data).map(|()| data);
        Self::frame(topic, t, done.map_err(|e| e.to_string()))
    }

    pub(super) fn json(
        topic: Topic,
        t: f64,
        v: &impl serde::Serialize,
    ) -> Result<Frame, EncodeError> {
        Self::frame(topic, t, serde_json::to_vec(v).map_err(|e| e.to_string()))
    }

    fn frame(topic: Topic, t: f64, data: Result<Vec<u8>, String>) -> Result<Frame, EncodeError> {
        let data = data.map_err(|reason| EncodeError {
            topic: topic.name(),
            reason,
        })?;
        Ok(Frame {
            topic,
            log_time_ns: nanos(t),
            data,
        })
    }

    /// The waypoint graph and its task edges (the first frame of a log).
    pub fn graph(&mut self, s: &Scenario) -> Result<Vec<Frame>, EncodeError> {
        let mut e = entity(0.0, "graph");
        e.spheres = waypoint_spheres(s, 80.0);
        let max_w = s.tasks.iter().map(|t| t.weight).fold(1.0, f64::max);
        e.lines = s
            .tasks
            .iter()
            .filter_map(|t| Some((t, s.waypoint(t.from)?, s.waypoint(t.to)?)))
            .map(|(t, a, b)| {
                line(
                    vec![point(a.pos()), point(b.pos())],
                    2.0 + 6.0 * t.weight / max_w,
                    color(1.0, 0.6, 0.0, 0.9),
                )
            })
            .collect();
        Ok(vec![Self::sdk(Topic::Graph, 0.0, &scene(e))?])
    }

    pub fn route(&mut self, r: &Route, s: &Scenario) -> Result<Vec<Frame>, EncodeError> {
        let t = r.header.sim_time_s;
        self.last_t = self.last_t.max(t);
        let pts = r
            .waypoints
            .as_slice()
            .iter()
            .filter_map(|w| s.waypoint(*w).map(|w| point(w.pos())))
            .collect();
        let mut e = entity(t, "route");
        e.lines = vec![line(pts, 3.0, color(0.9, 0.1, 0.9, 0.8))];
        let raw = json!({
            "version": r.version, "reason": r.reason, "decision_for": r.decision_for,
            "waypoints": r.waypoints.as_slice(), "edge_expected_s": r.edge_expected_s.as_slice(),
            "weight": r.weight, "t_route_s": r.t_route_s, "t_available_s": r.t_available_s,
            "cost": r.cost, "cpu_ms": r.cpu_ms, "feasible": r.feasible == 1,
        });
        Ok(vec![
            Self::sdk(Topic::RouteScene, t, &scene(e))?,
            Self::json(Topic::Route, t, &raw)?,
        ])
    }

    pub fn path(&mut self, p: &LocalPath) -> Result<Vec<Frame>, EncodeError> {
        let t = p.header.sim_time_s;
        self.last_t = self.last_t.max(t);
        let pts = p.samples.as_slice().iter().map(|s| point(s.pos)).collect();
        let c = if p.feasible == 1 {
            color(0.0, 0.9, 0.9, 1.0)
        } else {
            color(1.0, 0.0, 0.0, 1.0)
        };
        let mut e = entity(t, &format!("path-{}-{}", p.route_version, p.edge_index));
        e.lines = vec![line(pts, 2.0, c)];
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
        Ok(vec![
            Self::sdk(Topic::PathScene, t, &scene(e))?,
            Self::json(Topic::LocalPath, t, &raw)?,
        ])
    }

    /// Whether a vehicle state of simulation time `t` would be shown ([`Scene::state`]): a
    /// reader may leave the others unread.
    pub fn wants_state(&self, t: f64) -> bool {
        self.last_state
            .is_none_or(|last| t - last >= STATE_PERIOD_S)
    }

    /// The vehicle, at most every [`STATE_PERIOD_S`] of simulation time.
    pub fn state(&mut self, v: &StateSample) -> Result<Vec<Frame>, EncodeError> {
        let t = v.sim_time_s;
        if !self.wants_state(t) {
            return Ok(Vec::new());
        }
        self.last_state = Some(t);
        self.last_t = self.last_t.max(t);
        let yaw = v.attitude[2];
        if self
            .trajectory
            .last()
            .is_none_or(|last| t - last.2 >= TRAJECTORY_SPACING_S)
        {
            self.trajectory.push((v.position, yaw, t));
        }
        let p = PoseInFrame {
            timestamp: time(t),
            frame_id: "world".into(),
            pose: pose(v.position, yaw),
        };
        let raw = StateJson {
            attitude: v.attitude,
            cross_track_m: v.cross_track_m,
            edge_index: v.edge_index,
            following: v.following == 1,
            from: v.from,
            position: v.position,
            route_version: v.route_version,
            to: v.to,
            velocity: v.velocity,
        };
        let mut frames = vec![
            Self::sdk(Topic::Pose, t, &p)?,
            Self::json(Topic::VehicleState, t, &raw)?,
        ];
        if period(t, TRAJECTORY_PERIOD_S) > self.trajectory_period {
            self.trajectory_period = period(t, TRAJECTORY_PERIOD_S);
            frames.push(self.trajectory_frame(t)?);
        }
        Ok(frames)
    }

    fn trajectory_frame(&self, t: f64) -> Result<Frame, EncodeError> {
        let m = PosesInFrame {
            timestamp: time(t),
            frame_id: "world".into(),
            poses: self
                .trajectory
                .iter()
                .filter_map(|(p, yaw, _)| pose(*p, *yaw))
                .collect(),
        };
        Self::sdk(Topic::Trajectory, t, &m)
    }

    /// Whether an obstacle snapshot of simulation time `t` would be shown
    /// ([`Scene::snapshot`]): a reader may leave the others unread.
    pub fn wants_snapshot(&self, t: f64) -> bool {
        self.snapshot_period != Some(period(t, SNAPSHOT_PERIOD_S))
    }

    pub fn snapshot(&mut self, s: &ObstacleSnapshot) -> Result<Vec<Frame>, EncodeError> {
        let t = s.header.sim_time_s;
        if !self.wants_snapshot(t) {
            return Ok(Vec::new());
        }
        self.snapshot_period = Some(period(t, SNAPSHOT_PERIOD_S));
        self.last_t = self.last_t.max(t);
        let mut e = entity(t, "obstacles");
        e.spheres = s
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
        Ok(vec![Self::sdk(Topic::Obstacles, t, &scene(e))?])
    }

    pub fn progress(&mut self, p: &MissionProgress) -> Result<Vec<Frame>, EncodeError> {
        let t = p.elapsed_s;
        self.last_t = self.last_t.max(t);
        let raw = json!({
            "status": p.status, "current_waypoint": p.current_waypoint, "edges_done": p.edges_done,
            "t_available_s": p.t_available_s, "elapsed_s": p.elapsed_s,
            "collected_weight": p.collected_weight, "collisions": p.collisions,
            "visited": p.visited.as_slice(),
        });
        Ok(vec![Self::json(Topic::Progress, t, &raw)?])
    }

    /// A fault record as the report holds it (role, kind, trigger, sim_time_s, …).
    pub fn fault(&mut self, f: &Value) -> Result<Vec<Frame>, EncodeError> {
        let t = f["sim_time_s"].as_f64().unwrap_or(self.last_t);
        Ok(vec![Self::json(Topic::Faults, t, f)?])
    }

    /// One log line of `name` (a role, or `launcher`) at the latest simulation time seen; the
    /// level is read from the line's `error:`/`warning:` prefix.
    pub fn log(&mut self, name: &str, line: &str) -> Result<Vec<Frame>, EncodeError> {
        let level = if line.starts_with("error") {
            log::Level::Error
        } else if line.starts_with("warning") {
            log::Level::Warning
        } else {
            log::Level::Info
        };
        let t = self.last_t;
        let m = Log {
            timestamp: time(t),
            level: level as i32,
            message: line.to_string(),
            name: name.to_string(),
            ..Log::default()
        };
        Ok(vec![Self::sdk(Topic::Log, t, &m)?])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::Decode;

    #[test]
    fn a_pose_decodes_to_what_was_sent_with_depth_as_negative_z() {
        let mut s = Scene::new();
        let v = StateSample {
            sim_time_s: 12.5,
            position: [100.0, -40.0, 30.0],
            attitude: [0.0, 0.0, std::f64::consts::FRAC_PI_2],
            ..Default::default()
        };
        let frames = s.state(&v).unwrap();
        let f = frames.iter().find(|f| f.topic == Topic::Pose).unwrap();
        assert_eq!(f.log_time_ns, 12_500_000_000);
        let m = PoseInFrame::decode(f.data.as_slice()).unwrap();
        let p = m.pose.unwrap();
        let pos = p.position.unwrap();
        assert_eq!((pos.x, pos.y, pos.z), (100.0, -40.0, -30.0));
        // Heading +y: the quaternion turns Foxglove's x axis onto its +y axis.
        let q = p.orientation.unwrap();
        let (c, s) = (q.w * q.w - q.z * q.z, 2.0 * q.w * q.z);
        assert!(
            c.abs() < 1e-12 && (s - 1.0).abs() < 1e-12,
            "x maps to ({c}, {s})"
        );
        let ts = m.timestamp.unwrap();
        assert_eq!((ts.sec(), ts.nsec()), (12, 500_000_000));
    }

    #[test]
    fn a_state_frame_is_the_json_map_of_its_fields() {
        let mut s = Scene::new();
        let v = StateSample {
            sim_time_s: 3.0,
            position: [1.5, -2.0, 30.25],
            attitude: [0.0, 0.1, -3.0],
            velocity: [1e-9, 2.0, 0.0],
            cross_track_m: -0.75,
            route_version: 3,
            edge_index: 4,
            from: 7,
            to: 9,
            path_id: 2,
            following: 1,
        };
        let frames = s.state(&v).unwrap();
        let f = frames
            .iter()
            .find(|f| f.topic == Topic::VehicleState)
            .unwrap();
        let map = json!({
            "position": v.position, "attitude": v.attitude, "velocity": v.velocity,
            "cross_track_m": v.cross_track_m, "route_version": v.route_version,
            "edge_index": v.edge_index, "from": v.from, "to": v.to, "following": true,
        });
        assert_eq!(String::from_utf8_lossy(&f.data), map.to_string());
    }

    #[test]
    fn states_are_thinned_to_the_state_period() {
        let mut s = Scene::new();
        let mut v = StateSample::default();
        let mut poses = 0;
        for k in 0..100 {
            v.sim_time_s = f64::from(k) * 0.5;
            poses += s
                .state(&v)
                .unwrap()
                .iter()
                .filter(|f| f.topic == Topic::Pose)
                .count();
        }
        // 0 … 49.5 s of states every 0.5 s: one pose per 2 s.
        assert_eq!(poses, 25);
    }

    #[test]
    fn every_topic_has_a_named_schema() {
        for t in Topic::MISSION.into_iter().chain(Topic::FLEET) {
            let (schema, encoding) = t.schema();
            assert!(!schema.name.is_empty(), "{}", t.name());
            assert!(!schema.data.is_empty(), "{}", t.name());
            match encoding.as_str() {
                "protobuf" => assert!(schema.name.starts_with("foxglove.")),
                "json" => assert!(schema.name.starts_with("auv.")),
                other => panic!("{}: encoding {other}", t.name()),
            }
        }
    }
}
