//! The fleet as the shore sees it, for Foxglove: one scene with every vehicle, written by the
//! fleet's allocator to `fleet.mcap` and served by its live view (`fleet run --live`).
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/fleet/graph` | `foxglove.SceneUpdate` | waypoints, and each task edge in the colour of the vehicle whose share it is (thick once flown, grey if nobody's), at the start and whenever a share or a collection changes |
//! | `/fleet/vehicles` | `foxglove.SceneUpdate` | every vehicle (sphere of the separation's diameter, its name, the path it plans as a thin line), at each sonar period answered |
//! | `/fleet/tracks` | `foxglove.SceneUpdate` | every vehicle's track so far (20 s spacing), every 250 s and at the end |
//! | `/fleet/state` | `auv.FleetVehicle` (JSON) | each vehicle's report as the allocator took it, with its share |
//! | `/log` | `foxglove.Log` | the allocator's lines: losses, hand-overs, kills |
//!
//! Everything comes from what the vehicles report over the link (their `fleet_state` fixes),
//! not from their own logs: it is what a shore operator has.

use foxglove::messages::{SceneUpdate, TextPrimitive, line_primitive, log};
use serde::Serialize;
use shared_types::Scenario;
use shared_types::scenario::same_edge;

use super::scene::{
    EncodeError, Frame, Scene, Topic, color, entity, line, period, point, pose, sphere, time,
    waypoint_spheres,
};

/// One vehicle as the shore knows it at one time.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FleetVehicle {
    pub vehicle: String,
    /// `expected` (not heard of yet), `flying`, `silent` (its link is down), `ended`, `lost`.
    pub member: String,
    /// Its mission's status: `running`, `succeeded`, `failed`.
    pub status: String,
    /// Its last fix (its start while it waits on deck).
    pub position: [f64; 3],
    pub waypoint: u32,
    pub heading_to: u32,
    pub edges_done: u32,
    pub t_available_s: f64,
    pub collected_weight: f64,
    pub task_set: u32,
    /// Its share of the tasks.
    pub tasks: Vec<[u32; 2]>,
    pub collected_tasks: Vec<[u32; 2]>,
    pub collisions_vehicle: u32,
    /// The time of its report (none: not heard of yet).
    pub report_s: Option<f64>,
    /// The path it plans from its last fix, as it told the others: `[t, x, y, z]`.
    pub plan: Vec<[f64; 4]>,
    #[serde(skip)]
    pub number: u32,
    /// Fixes since its last report, oldest first: (time, position).
    #[serde(skip)]
    pub fixes: Vec<(f64, [f64; 3])>,
}

/// What the graph shows of one vehicle: (name, share, collected, member).
type Shown = (String, Vec<[u32; 2]>, Vec<[u32; 2]>, String);

/// Spacing of a track's points.
const TRACK_SPACING_S: f64 = 20.0;
/// The tracks are re-sent in every period of this much simulation time.
const TRACK_PERIOD_S: f64 = 250.0;

/// Turns the fleet's reports into [`Frame`]s.
#[derive(Debug)]
pub struct FleetScene {
    scenario: Scenario,
    separation_m: f64,
    tracks: std::collections::BTreeMap<String, Vec<[f64; 3]>>,
    track_last: std::collections::BTreeMap<String, f64>,
    track_period: u64,
    /// What the graph last showed: (vehicle, share, collected, member) per vehicle.
    shown: Vec<Shown>,
    /// The report time of each vehicle's last `/fleet/state` frame.
    stated: std::collections::BTreeMap<String, Option<f64>>,
    last_t: f64,
}

/// A vehicle's colour: hues spaced by the golden angle, so neighbours in number differ.
fn vehicle_color(number: u32, alpha: f64) -> Option<foxglove::messages::Color> {
    let h = (f64::from(number.saturating_sub(1)) * 0.618_034).fract() * 6.0;
    let x = 1.0 - (h % 2.0 - 1.0).abs();
    let (r, g, b) = match h as u32 {
        0 => (1.0, x, 0.0),
        1 => (x, 1.0, 0.0),
        2 => (0.0, 1.0, x),
        3 => (0.0, x, 1.0),
        4 => (x, 0.0, 1.0),
        _ => (1.0, 0.0, x),
    };
    color(0.15 + 0.8 * r, 0.15 + 0.8 * g, 0.15 + 0.8 * b, alpha)
}

fn grey(alpha: f64) -> Option<foxglove::messages::Color> {
    color(0.55, 0.55, 0.55, alpha)
}

impl FleetScene {
    pub fn new(scenario: &Scenario, separation_m: f64) -> FleetScene {
        FleetScene {
            scenario: scenario.clone(),
            separation_m,
            tracks: Default::default(),
            track_last: Default::default(),
            track_period: 0,
            shown: Vec::new(),
            stated: Default::default(),
            last_t: 0.0,
        }
    }

    /// The vehicles at time `t` (every vehicle of the fleet, in its order): their frames,
    /// and the graph's when a share, a collection or a member changed.
    pub fn vehicles(&mut self, t: f64, fleet: &[FleetVehicle]) -> Result<Vec<Frame>, EncodeError> {
        self.last_t = self.last_t.max(t);
        let mut frames = Vec::new();
        let shown: Vec<Shown> = (fleet.iter())
            .map(|v| {
                let c = v.collected_tasks.clone();
                (v.vehicle.clone(), v.tasks.clone(), c, v.member.clone())
            })
            .collect();
        if shown != self.shown {
            self.shown = shown;
            frames.push(self.graph(t, fleet)?);
        }
        for v in fleet {
            let last = self.track_last.get(&v.vehicle).copied();
            let track = self.tracks.entry(v.vehicle.clone()).or_default();
            let mut last = last;
            for (ft, p) in &v.fixes {
                if last.is_none_or(|l| ft - l >= TRACK_SPACING_S) {
                    track.push(*p);
                    last = Some(*ft);
                }
            }
            if let Some(l) = last {
                self.track_last.insert(v.vehicle.clone(), l);
            }
            if self.stated.insert(v.vehicle.clone(), v.report_s) != Some(v.report_s) {
                frames.push(Scene::json(Topic::FleetState, t, v)?);
            }
        }
        let mut update = SceneUpdate::default();
        for v in fleet {
            let lost = v.member == "lost";
            let alpha = if v.member == "flying" { 0.9 } else { 0.4 };
            let c = if lost {
                grey(alpha)
            } else {
                vehicle_color(v.number, alpha)
            };
            let mut e = entity(t, &format!("vehicle/{}", v.vehicle));
            e.spheres = vec![sphere(v.position, self.separation_m.max(10.0), c)];
            let mut above = v.position;
            above[2] -= self.separation_m.max(10.0);
            e.texts = vec![TextPrimitive {
                pose: pose(above, 0.0),
                billboard: true,
                font_size: 14.0,
                scale_invariant: true,
                color: c,
                text: if v.member == "flying" {
                    v.vehicle.clone()
                } else {
                    format!("{} ({})", v.vehicle, v.member)
                },
            }];
            if v.plan.len() >= 2 && !lost {
                let points = v.plan.iter().map(|p| point([p[1], p[2], p[3]])).collect();
                e.lines = vec![line(points, 1.0, vehicle_color(v.number, 0.5))];
            }
            update.entities.push(e);
        }
        if !update.entities.is_empty() {
            frames.push(Scene::sdk(Topic::FleetVehicles, t, &update)?);
        }
        if period(t, TRACK_PERIOD_S) > self.track_period {
            self.track_period = period(t, TRACK_PERIOD_S);
            frames.extend(self.tracks_frame(t, fleet)?);
        }
        Ok(frames)
    }

    /// Every track as it stands (the last frame of a log).
    pub fn tracks_frame(
        &self,
        t: f64,
        fleet: &[FleetVehicle],
    ) -> Result<Option<Frame>, EncodeError> {
        let mut update = SceneUpdate::default();
        for v in fleet {
            let Some(track) = self.tracks.get(&v.vehicle).filter(|tr| tr.len() >= 2) else {
                continue;
            };
            let mut e = entity(t, &format!("track/{}", v.vehicle));
            e.lines = vec![line(
                track.iter().map(|p| point(*p)).collect(),
                2.0,
                vehicle_color(v.number, 0.8),
            )];
            update.entities.push(e);
        }
        if update.entities.is_empty() {
            return Ok(None);
        }
        Ok(Some(Scene::sdk(Topic::FleetTracks, t, &update)?))
    }

    /// The waypoints, and every task edge coloured by the vehicle whose share it is.
    fn graph(&self, t: f64, fleet: &[FleetVehicle]) -> Result<Frame, EncodeError> {
        let s = &self.scenario;
        let mut update = SceneUpdate::default();
        let mut wp = entity(t, "waypoints");
        wp.spheres = waypoint_spheres(s, 60.0);
        update.entities.push(wp);
        let edge = |t: &shared_types::scenario::Task| {
            Some([
                point(s.waypoint(t.from)?.pos()),
                point(s.waypoint(t.to)?.pos()),
            ])
        };
        let list = |points: Vec<foxglove::messages::Point3>, thickness, c| {
            let mut l = line(points, thickness, c);
            l.r#type = line_primitive::Type::LineList as i32;
            l
        };
        let mut nobody = Vec::new();
        let mut by_vehicle: Vec<(usize, Vec<_>, Vec<_>)> = (0..fleet.len())
            .map(|i| (i, Vec::new(), Vec::new()))
            .collect();
        for task in &s.tasks {
            let Some(points) = edge(task) else { continue };
            let id = [task.from, task.to];
            let flown_by = fleet
                .iter()
                .position(|v| v.collected_tasks.iter().any(|c| same_edge(c, &id)));
            let owner = fleet
                .iter()
                .position(|v| v.member != "lost" && v.tasks.iter().any(|c| same_edge(c, &id)));
            match (flown_by, owner) {
                (Some(i), _) => by_vehicle[i].2.extend(points),
                (None, Some(i)) => by_vehicle[i].1.extend(points),
                (None, None) => nobody.extend(points),
            }
        }
        for (i, share, flown) in by_vehicle {
            let v = &fleet[i];
            let mut e = entity(t, &format!("tasks/{}", v.vehicle));
            if !share.is_empty() {
                e.lines.push(list(share, 3.0, vehicle_color(v.number, 0.7)));
            }
            if !flown.is_empty() {
                e.lines.push(list(flown, 8.0, vehicle_color(v.number, 1.0)));
            }
            update.entities.push(e);
        }
        let mut e = entity(t, "tasks/nobody");
        if !nobody.is_empty() {
            e.lines.push(list(nobody, 3.0, grey(0.7)));
        }
        update.entities.push(e);
        Scene::sdk(Topic::FleetGraph, t, &update)
    }

    /// A line of the allocator's, at the newest time seen.
    pub fn log(&self, line: &str) -> Result<Frame, EncodeError> {
        let level = if line.contains("lost") || line.contains("kill") {
            log::Level::Warning
        } else {
            log::Level::Info
        };
        let m = foxglove::messages::Log {
            timestamp: time(self.last_t),
            level: level as i32,
            message: line.to_string(),
            name: "fleet-allocator".into(),
            ..Default::default()
        };
        Scene::sdk(Topic::Log, self.last_t, &m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::Decode;

    fn vehicle(name: &str, number: u32, tasks: &[[u32; 2]], flown: &[[u32; 2]]) -> FleetVehicle {
        FleetVehicle {
            vehicle: name.into(),
            member: "flying".into(),
            status: "running".into(),
            position: [100.0 * f64::from(number), 0.0, 20.0],
            waypoint: 1,
            heading_to: 2,
            edges_done: 0,
            t_available_s: 1000.0,
            collected_weight: 0.0,
            task_set: 0,
            tasks: tasks.to_vec(),
            collected_tasks: flown.to_vec(),
            collisions_vehicle: 0,
            report_s: Some(0.0),
            plan: Vec::new(),
            number,
            fixes: vec![(0.0, [0.0; 3]), (30.0, [1.0, 0.0, 0.0])],
        }
    }

    fn decode(f: &Frame) -> SceneUpdate {
        SceneUpdate::decode(f.data.as_slice()).unwrap()
    }

    #[test]
    fn each_task_is_drawn_once_in_its_owners_colour_and_thick_once_flown() {
        let m = shared_types::Mission::paper().unwrap();
        let s = Scenario::generate(&m).unwrap();
        let t: Vec<[u32; 2]> = s.tasks.iter().map(|t| [t.from, t.to]).collect();
        let mut scene = FleetScene::new(&s, 20.0);
        // v1 owns tasks 0 and 1 and flew 0 (named the other way round); v2 owns 2, lost: its
        // task is nobody's; the rest are nobody's too.
        let mut v2 = vehicle("v2", 2, &t[2..3], &[]);
        v2.member = "lost".into();
        let fleet = vec![vehicle("v1", 1, &t[0..2], &[[t[0][1], t[0][0]]]), v2];
        let frames = scene.vehicles(5.0, &fleet).unwrap();
        let graph = frames
            .iter()
            .find(|f| f.topic == Topic::FleetGraph)
            .unwrap();
        let g = decode(graph);
        let lines = |id: &str| -> Vec<(f64, usize)> {
            let e = g.entities.iter().find(|e| e.id == id).unwrap();
            e.lines
                .iter()
                .map(|l| (l.thickness, l.points.len() / 2))
                .collect()
        };
        assert_eq!(lines("tasks/v1"), vec![(3.0, 1), (8.0, 1)]);
        assert_eq!(lines("tasks/v2"), vec![]);
        assert_eq!(lines("tasks/nobody"), vec![(3.0, t.len() - 2)]);
        // Every vehicle in the vehicles frame.
        let v = frames
            .iter()
            .find(|f| f.topic == Topic::FleetVehicles)
            .unwrap();
        let ids: Vec<String> = decode(v).entities.into_iter().map(|e| e.id).collect();
        assert_eq!(ids, ["vehicle/v1", "vehicle/v2"]);
        // A second call with the same reports: no graph and no state again.
        let again = scene.vehicles(10.0, &fleet).unwrap();
        assert!(again.iter().all(|f| f.topic != Topic::FleetGraph));
        assert!(again.iter().all(|f| f.topic != Topic::FleetState));
        assert!(again.iter().any(|f| f.topic == Topic::FleetVehicles));
    }

    #[test]
    fn a_vehicle_is_drawn_with_the_path_it_plans_unless_it_is_lost() {
        let s = Scenario::generate(&shared_types::mission::Mission::paper().unwrap()).unwrap();
        let mut scene = FleetScene::new(&s, 30.0);
        let mut v1 = vehicle("v1", 1, &[[1, 2]], &[]);
        v1.plan = vec![
            [30.0, 1.0, 0.0, 20.0],
            [90.0, 120.0, 0.0, 20.0],
            [200.0, 120.0, 300.0, 25.0],
        ];
        let mut v2 = vehicle("v2", 2, &[[3, 4]], &[]);
        v2.plan = v1.plan.clone();
        v2.member = "lost".into();
        let frames = scene.vehicles(30.0, &[v1, v2]).unwrap();
        let update = decode(
            frames
                .iter()
                .find(|f| f.topic == Topic::FleetVehicles)
                .unwrap(),
        );
        let lines = |id: &str| {
            let e = update.entities.iter().find(|e| e.id == id).unwrap();
            e.lines.iter().map(|l| l.points.len()).collect::<Vec<_>>()
        };
        assert_eq!(lines("vehicle/v1"), vec![3]);
        assert!(lines("vehicle/v2").is_empty());
        let e = update
            .entities
            .iter()
            .find(|e| e.id == "vehicle/v1")
            .unwrap();
        let far = &e.lines[0].points[2];
        assert_eq!(
            (far.x, far.y, far.z),
            (120.0, 300.0, -25.0),
            "depth down, as the vehicles"
        );
    }

    #[test]
    fn vehicles_get_distinct_colours() {
        let cs: Vec<_> = (1..=10).map(|n| vehicle_color(n, 1.0).unwrap()).collect();
        for i in 0..cs.len() {
            for j in 0..i {
                let d = (cs[i].r - cs[j].r).abs()
                    + (cs[i].g - cs[j].g).abs()
                    + (cs[i].b - cs[j].b).abs();
                assert!(d > 0.05, "v{} and v{} look alike", i + 1, j + 1);
            }
        }
    }
}
