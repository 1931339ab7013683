//! The simulated world: vehicle, ocean, obstacles, sonar, sim clock and mission bookkeeping,
//! as one deterministic state machine with no IPC inside.
//!
//! The node feeds it routes, paths and acknowledgements and publishes what it emits. The sim
//! clock is an integer step count × dt. In lockstep mode [`World::advance`] stops whenever it
//! needs an answer (a route decision at a waypoint, the path for the next edge, the path
//! planner's verdict on a snapshot); in real-time mode it never stops: while it has no path
//! the vehicle holds station and the time is spent.
//!
//! The whole state is serialisable ([`WorldState`]): a checkpoint restored into a new world
//! continues bit for bit as the original would have.

use std::collections::{BTreeMap, BTreeSet};

use serde::{Deserialize, Serialize};
use shared_types::domain::{ObstacleEstimate, PathPlan, ProgressReport};
use shared_types::limits::MAX_SNAPSHOT_OBSTACLES;
use shared_types::messages::{MissionStatus, RouteReason};
use shared_types::mission::{ClockMode, LossTrigger, Mission};
use shared_types::obstacle::{ObstacleKind, PREDICTION_SIGMAS, drift_sigma_growth};
use shared_types::rng::{Rng, Stream, stream};
use shared_types::scenario::{Scenario, Task};
use shared_types::world::WORLD_OBSTACLE_ID_BASE;

use crate::P3;
use crate::fleet::{
    FLEET_ID_BASE, Fix, FleetLink, OtherVehicle, PLAN_TOLERANCE, TickIn, peer_estimates, peer_id,
    peer_of, thin_plan, up_to_sphere,
};
use crate::guidance::PathFollower;
use crate::kinematic::Command;
use crate::obstacles::{TrueObstacle, uncertain_radius};
use crate::ocean::Ocean;
use crate::sonar::Sonar;
use crate::vehicle::Vehicle;

/// Vehicle half-length: a collision is the vehicle's centre closer than this to an
/// obstacle's surface (REMUS-100 is 1.6 m long).
pub const VEHICLE_RADIUS_M: f64 = 0.8;
/// LOS look-ahead distance along the path.
pub const LOOKAHEAD_M: f64 = 30.0;
/// Contact ids of the world's other limits (obstacle ids never reach them).
const SEAFLOOR_CONTACT: u32 = u32::MAX;
const KEEP_OUT_CONTACT: u32 = u32::MAX - 1;

/// What the vehicle ran into.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CollisionKind {
    Obstacle,
    /// Grounding: the vehicle's centre closer to the seafloor than its half-length.
    Seafloor,
    /// Inside a keep-out zone.
    KeepOut,
    /// Closer to another vehicle of the fleet than the separation.
    Vehicle,
}

/// Whether verdict `a` on the snapshot awaited lets the vehicle fly on, the path in force
/// being `active_path_id`: the path is still valid, or already replaced by the one `a` names.
pub fn verdict_keeps_path(a: &AckIn, active_path_id: u32) -> bool {
    a.still_valid || active_path_id >= a.path_id
}

fn distance(a: P3, b: P3) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn point_segment_distance(c: P3, a: P3, b: P3) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    let t = if len2 > 0.0 {
        (((c[0] - a[0]) * ab[0] + (c[1] - a[1]) * ab[1] + (c[2] - a[2]) * ab[2]) / len2)
            .clamp(0.0, 1.0)
    } else {
        0.0
    };
    distance(c, [a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]])
}

/// Legs `k` and `k + 1` of `waypoints` as segments. The first leg of a mid-edge route starts
/// at waypoint 0, which the scenario does not have: it is covered from `here` (without it, the
/// snapshots of that leg would carry only the next leg's obstacles, and the vehicle would fly
/// it blind).
fn legs_to_cover(scenario: &Scenario, waypoints: &[u32], k: usize, here: P3) -> Vec<(P3, P3)> {
    let position = |id: u32| match id {
        0 => Some(here),
        id => scenario.waypoint(id).map(|w| w.pos()),
    };
    (k..k + 2)
        .filter_map(|i| {
            let (a, b) = (*waypoints.get(i)?, *waypoints.get(i + 1)?);
            Some((position(a)?, position(b)?))
        })
        .collect()
}

/// A route decision as the world uses it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RouteIn {
    pub version: u32,
    pub reason: RouteReason,
    pub decision_for: u32,
    pub decision_seq: u32,
    pub waypoints: Vec<u32>,
    pub edge_expected_s: Vec<f64>,
}

/// A local path as the world uses it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathIn {
    pub route_version: u32,
    pub edge_index: u32,
    pub path_id: u32,
    pub t_expected_s: f64,
    /// Shared: kept among the pending paths, which the world's state holds (see
    /// `PathFollower`'s points).
    pub plan: std::sync::Arc<PathPlan>,
}

/// The path planner's verdict on a snapshot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AckIn {
    pub snapshot_no: u64,
    pub route_version: u32,
    pub edge_index: u32,
    pub path_id: u32,
    pub still_valid: bool,
}

/// Mission progress to publish.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProgressOut {
    pub report: ProgressReport,
    /// The share of tasks in force (a fleet's reallocation; 0: the mission's) and its tasks.
    pub task_set: u32,
    pub tasks: Vec<[u32; 2]>,
    pub status: MissionStatus,
    pub edges_done: u32,
    pub collisions: u32,
    /// Of `collisions`: groundings, keep-out entries and approaches to other vehicles.
    pub groundings: u32,
    pub keep_out_entries: u32,
    pub vehicle_approaches: u32,
    pub route_version: u32,
    pub sim_time_s: f64,
}

/// An obstacle snapshot to publish.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SnapshotOut {
    pub snapshot_no: u64,
    pub sim_time_s: f64,
    pub route_version: u32,
    pub edge_index: u32,
    pub path_id: u32,
    pub depart_time_s: f64,
    pub vehicle_position: P3,
    pub obstacles: Vec<ObstacleEstimate>,
}

/// Vehicle state to publish.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateOut {
    pub sim_time_s: f64,
    pub position: P3,
    pub attitude: P3,
    pub velocity: P3,
    pub cross_track_m: f64,
    pub route_version: u32,
    pub edge_index: u32,
    pub from: u32,
    pub to: u32,
    pub path_id: u32,
    pub following: bool,
}

/// A report to the fleet (`fleet.live`): at every sonar period and once at the end.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FleetOut {
    pub sim_time_s: f64,
    pub status: MissionStatus,
    pub under_way: bool,
    pub edges_done: u32,
    pub waypoint: u32,
    pub heading_to: u32,
    pub task_set: u32,
    pub collisions_vehicle: u32,
    pub t_available_s: f64,
    pub collected_weight: f64,
    pub fixes: Vec<Fix>,
    pub collected: Vec<(u32, u32)>,
    /// The path ahead as the others are told it ([`thin_plan`]; empty off a path).
    pub plan: Vec<(f64, P3)>,
    /// The plan ends where the mission does: at the destination's acceptance sphere.
    pub plan_ends: bool,
    /// It lost the fleet's link and dropped its share ([`World::lose_link`]).
    pub adrift: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Output {
    Progress(ProgressOut),
    Fleet(FleetOut),
    Snapshot(SnapshotOut),
    State(StateOut),
    Collision {
        kind: CollisionKind,
        /// The obstacle's id (0 for the seafloor and zones).
        obstacle: u32,
        sim_time_s: f64,
        position: P3,
    },
}

/// What the world waits for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// At the start, at the surface, until the fleet's launch time (`fleet.launch_s`); the
    /// clock runs and the vehicle holds station.
    Launching,
    /// A route decision for the waypoint just reached (MissionProgress.edges_done).
    AwaitDecision,
    /// The path of this edge.
    AwaitPath {
        version: u32,
        edge_index: u32,
    },
    Driving,
    /// The path planner's verdict on this snapshot.
    AwaitAck {
        snapshot_no: u64,
    },
    Done,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct ActiveEdge {
    edge_index: u32,
    from: u32,
    to: u32,
    path_id: u32,
    depart_time: f64,
    t_expected: f64,
    t_path: f64,
    follower: PathFollower,
    cross_track: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct LiveEdge {
    key: (u32, u32),
    obstacles: Vec<TrueObstacle>,
}

/// Everything that changes during a mission (the checkpoint).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldState {
    pub step: u64,
    pub phase: Phase,
    pub status: MissionStatus,
    vehicle: Vehicle,
    rng_ocean: Rng,
    rng_sonar: Rng,
    live: Vec<LiveEdge>,
    /// The vehicle's knowledge of live obstacles (a-priori map refined by the sonar).
    knowledge: BTreeMap<u32, ObstacleEstimate>,
    route: Option<RouteIn>,
    /// Index in the route of the waypoint the vehicle is at (or left last).
    route_pos: u32,
    edge: Option<ActiveEdge>,
    /// Paths received for the current route, by (version, edge, path id).
    pending: Vec<PathIn>,
    last_decision_seq: u32,
    /// After an infeasible path: fly it only once the route planner says so.
    accept_infeasible: bool,
    /// A replacement path the last acknowledgement announced.
    needed_path_id: Option<u32>,
    snapshot_no: u64,
    edges_done: u32,
    visited: Vec<u32>,
    collected: Vec<(u32, u32)>,
    collected_weight: f64,
    collisions: u32,
    /// Of `collisions`: groundings and keep-out entries.
    #[serde(default)]
    groundings: u32,
    #[serde(default)]
    keep_out_entries: u32,
    #[serde(default)]
    vehicle_approaches: u32,
    in_contact: BTreeSet<u32>,
    last_edge_actual: f64,
    last_edge_t_path: f64,
    last_edge_t_expected: f64,
    pub distance_m: f64,
    pub max_cross_track_m: f64,
    /// How well the prediction covered the truth, over every (moving obstacle, sonar period).
    #[serde(default)]
    pub coverage: Coverage,
    /// Mid-edge re-route requests on the edge being flown (0 = none).
    #[serde(default)]
    mid_edge: u32,
    /// A mid-edge request to announce at the next `advance`.
    #[serde(default)]
    announce: bool,
    /// Its side of a live fleet.
    #[serde(default)]
    pub fleet: FleetLink,
    /// The share of tasks the fleet last handed it (version, tasks); none: its mission's.
    #[serde(default)]
    share: Option<(u32, Vec<Task>)>,
}

/// At every sonar period, for every moving obstacle in the water: did its truth lie inside
/// what the vehicle's knowledge (the a-priori map, or the last sonar fix) predicted for now?
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Coverage {
    pub pairs: u64,
    /// The true sphere lies inside the bound the path planner plans against
    /// (radius bound + safety margin + 3σ(t) about the predicted centre).
    pub in_bound: u64,
    /// The true centre lies within 3σ(t) of the predicted centre on each horizontal axis
    /// (the model's own calibration: 0.9973² ≈ 0.995 if it is right).
    pub within_3_sigma: u64,
}

/// Fixed per mission (not part of the checkpoint).
#[derive(Debug, Clone)]
pub struct WorldConfig {
    pub scenario: Scenario,
    pub mission: Mission,
    pub dt: f64,
    pub lockstep: bool,
    state_every: u64,
    snapshot_every: u64,
    ocean: Ocean,
    sonar: Sonar,
    sigma_growth: f64,
    /// A snapshot covers what lies within this of the edges it covers: the path planner's
    /// widest window (2.25 × the paper's half width) and the safety margin.
    snapshot_reach_m: f64,
    /// The fleet's vehicles this one gives way to, and how far it keeps from them.
    others: Vec<OtherVehicle>,
    separation_m: f64,
    /// Flies with its fleet as it happens (`fleet.live`).
    pub live: bool,
    /// When it is put in the water (a fleet's later vehicles wait; 0 alone), and when it
    /// is lost (`fleet run --kill-vehicle`).
    launch_s: f64,
    lost_at: Option<LossTrigger>,
}

impl WorldConfig {
    pub fn new(mission: &Mission, scenario: &Scenario) -> WorldConfig {
        let sim = &mission.simulation;
        WorldConfig {
            scenario: scenario.clone(),
            mission: mission.clone(),
            dt: sim.dt_s,
            lockstep: sim.mode == ClockMode::Lockstep,
            state_every: ((1.0 / sim.state_rate_hz) / sim.dt_s).round().max(1.0) as u64,
            snapshot_every: (mission.sonar.period_s / sim.dt_s).round().max(1.0) as u64,
            ocean: Ocean {
                mean: mission.current.mean_mps,
                sigma: mission.current.sigma_mps,
            },
            sonar: Sonar {
                range: mission.sonar.range_m,
                half_fov: 0.5 * mission.sonar.fov_deg.to_radians(),
                noise_sigma: mission.sonar.noise_sigma_m,
            },
            sigma_growth: drift_sigma_growth(mission.current.sigma_mps, sim.dt_s),
            snapshot_reach_m: 2.25 * mission.path_planner.window_half_width_m
                + mission.path_planner.safety_margin_m,
            others: crate::fleet::others(mission),
            separation_m: mission.fleet.as_ref().map_or(0.0, |f| f.separation_m),
            live: mission.fleet.as_ref().is_some_and(|f| f.live),
            launch_s: mission.fleet.as_ref().map_or(0.0, |f| f.launch_s),
            lost_at: mission.fleet.as_ref().and_then(|f| f.lost_at),
        }
    }
}

pub struct World {
    pub cfg: WorldConfig,
    pub st: WorldState,
}

impl World {
    pub fn new(cfg: WorldConfig) -> World {
        let s = &cfg.scenario;
        let start = s.waypoint(s.start).map_or([0.0; 3], |w| w.pos());
        let seed = cfg.mission.simulation.seed;
        let v = &cfg.mission.vehicle;
        let st = WorldState {
            step: 0,
            phase: if cfg.launch_s > 0.0 {
                Phase::Launching
            } else {
                Phase::AwaitDecision
            },
            status: MissionStatus::Running,
            vehicle: Vehicle::new(v, start, 0.0),
            rng_ocean: stream(seed, Stream::Ocean, &[]),
            rng_sonar: stream(seed, Stream::Sonar, &[]),
            live: Vec::new(),
            knowledge: BTreeMap::new(),
            route: None,
            route_pos: 0,
            edge: None,
            pending: Vec::new(),
            last_decision_seq: 0,
            accept_infeasible: false,
            needed_path_id: None,
            snapshot_no: 0,
            edges_done: 0,
            visited: vec![s.start],
            collected: Vec::new(),
            collected_weight: 0.0,
            collisions: 0,
            groundings: 0,
            keep_out_entries: 0,
            vehicle_approaches: 0,
            in_contact: BTreeSet::new(),
            last_edge_actual: 0.0,
            last_edge_t_path: 0.0,
            last_edge_t_expected: 0.0,
            distance_m: 0.0,
            max_cross_track_m: 0.0,
            coverage: Coverage::default(),
            mid_edge: 0,
            announce: false,
            fleet: FleetLink::default(),
            share: None,
        };
        let mut world = World { cfg, st };
        world.chart_obstacles();
        world
    }

    /// The charted obstacles are in the water for the whole mission. The moving ones live
    /// with the edges' (stepped every step, tracked by the vehicle's knowledge); the fixed
    /// ones stay in the chart's spatial index and are looked at only near the vehicle
    /// ([`World::chart_contacts`]), so a chart of 10 000 costs what lies near the track.
    /// The planners read the fixed ones from the chart they share.
    fn chart_obstacles(&mut self) {
        let charted = &self.cfg.scenario.world.obstacles;
        let moving: Vec<TrueObstacle> = charted
            .iter()
            .filter(|s| s.kind == ObstacleKind::Moving)
            .copied()
            .map(TrueObstacle::spawn)
            .collect();
        if moving.is_empty() {
            return;
        }
        for o in &moving {
            self.st.knowledge.insert(
                o.spec.id,
                ObstacleEstimate::from_spec(&o.spec, 0.0, self.cfg.sigma_growth),
            );
        }
        self.st.live.push(LiveEdge {
            key: (0, 0),
            obstacles: moving,
        });
    }

    /// Ground-truth contacts with the chart's fixed obstacles at `p`: those the index puts
    /// near, and those still in contact from the last step (so an episode always ends).
    /// An uncertain one's radius is its eq. 5 draw for this step, from a stream of its own
    /// (obstacle id, step): the same wherever and whenever it is looked at.
    fn chart_contacts(&mut self, p: P3, now: f64, out: &mut Vec<Output>) {
        let w = &self.cfg.scenario.world;
        if w.obstacles.is_empty() {
            return;
        }
        let mut near = w.chart_index().near_point(p, VEHICLE_RADIUS_M);
        near.extend(
            self.st
                .in_contact
                .range(WORLD_OBSTACLE_ID_BASE..KEEP_OUT_CONTACT)
                .map(|id| (id - WORLD_OBSTACLE_ID_BASE) as usize),
        );
        near.sort_unstable();
        near.dedup();
        let seed = self.cfg.mission.simulation.seed;
        let k = self.cfg.mission.obstacles.bound_sigmas;
        for i in near {
            let Some(o) = w
                .obstacles
                .get(i)
                .filter(|o| o.kind != ObstacleKind::Moving)
            else {
                continue;
            };
            let radius = match o.kind {
                ObstacleKind::Uncertain => {
                    let mut rng = stream(seed, Stream::Ocean, &[u64::from(o.id), self.st.step]);
                    uncertain_radius(o.radius, o.radius_sigma, k, &mut rng)
                }
                _ => o.radius,
            };
            let clearance = distance(p, o.center) - radius;
            if clearance < VEHICLE_RADIUS_M {
                if self.st.in_contact.insert(o.id) {
                    self.st.collisions += 1;
                    out.push(Output::Collision {
                        kind: CollisionKind::Obstacle,
                        obstacle: o.id,
                        sim_time_s: now,
                        position: p,
                    });
                }
            } else {
                self.st.in_contact.remove(&o.id);
            }
        }
    }

    /// Continue from a checkpoint.
    pub fn restore(cfg: WorldConfig, st: WorldState) -> World {
        World { cfg, st }
    }

    pub fn now(&self) -> f64 {
        self.st.step as f64 * self.cfg.dt
    }

    pub fn phase(&self) -> Phase {
        self.st.phase
    }

    /// A fleet's fault injection: lost on reaching this waypoint count...
    fn lost_at_waypoint(&self) -> bool {
        matches!(self.cfg.lost_at, Some(LossTrigger::Waypoint(n)) if self.st.edges_done >= n)
    }

    /// ... or at this simulation time.
    fn lost_at_time(&self, now: f64) -> bool {
        matches!(self.cfg.lost_at, Some(LossTrigger::SimTime(t)) if now >= t)
    }

    /// Whether time runs without an answer from the planners (in lockstep too).
    pub fn can_run(&self) -> bool {
        matches!(self.st.phase, Phase::Driving | Phase::Launching)
            && self.st.fleet.awaiting.is_none()
    }

    pub fn t_available_left(&self) -> f64 {
        self.cfg.scenario.t_available_s - self.now()
    }

    pub fn current_waypoint(&self) -> u32 {
        self.st
            .visited
            .last()
            .copied()
            .unwrap_or(self.cfg.scenario.start)
    }

    pub fn position(&self) -> P3 {
        self.st.vehicle.position()
    }

    /// The progress report for the current state (what the last waypoint published).
    pub fn progress(&self) -> ProgressOut {
        let st = &self.st;
        ProgressOut {
            report: ProgressReport {
                current_waypoint: self.current_waypoint(),
                previous_waypoint: if st.visited.len() >= 2 {
                    Some(st.visited[st.visited.len() - 2])
                } else {
                    None
                },
                visited: st.visited.clone(),
                collected_tasks: st.collected.clone(),
                t_available_s: self.t_available_left(),
                elapsed_s: self.now(),
                edge_actual_s: st.last_edge_actual,
                edge_t_path_s: st.last_edge_t_path,
                edge_t_expected_s: st.last_edge_t_expected,
                collected_weight: st.collected_weight,
                mid_edge: st.mid_edge,
                position: st.vehicle.position(),
            },
            task_set: st.share.as_ref().map_or(0, |s| s.0),
            tasks: (st.share.iter())
                .flat_map(|(_, ts)| ts.iter().map(|t| [t.from, t.to]))
                .collect(),
            status: st.status,
            edges_done: st.edges_done,
            collisions: st.collisions,
            groundings: st.groundings,
            keep_out_entries: st.keep_out_entries,
            vehicle_approaches: st.vehicle_approaches,
            route_version: st.route.as_ref().map_or(0, |r| r.version),
            sim_time_s: self.now(),
        }
    }

    /// The mission's first output: progress at the start waypoint (at the launch, for a
    /// vehicle of a fleet launched later).
    pub fn start(&mut self) -> Vec<Output> {
        if self.st.phase == Phase::Launching {
            return Vec::new();
        }
        vec![Output::Progress(self.progress())]
    }

    /// A route decision. Returns whether it was applied.
    pub fn on_route(&mut self, r: RouteIn) -> bool {
        let st = &mut self.st;
        if st.phase == Phase::Done
            || r.decision_for != st.edges_done
            || r.decision_seq <= st.last_decision_seq
        {
            return false;
        }
        if r.reason == RouteReason::MidEdge {
            // Only what was asked for: a route from here, for the request in force.
            if st.mid_edge == 0
                || st.phase != Phase::AwaitDecision
                || r.waypoints.first() != Some(&0)
            {
                return false;
            }
            st.last_decision_seq = r.decision_seq;
            // The edge is abandoned where the vehicle is; its obstacles stay in the water.
            st.edge = None;
            st.route_pos = 0;
            // Its first leg is flown as planned, whatever it costs: there is no better choice.
            st.accept_infeasible = true;
            st.phase = Phase::AwaitPath {
                version: r.version,
                edge_index: 0,
            };
            st.route = Some(r);
            self.try_start_edge();
            return true;
        }
        let waiting = matches!(st.phase, Phase::AwaitDecision | Phase::AwaitPath { .. });
        let same_version = st
            .route
            .as_ref()
            .is_some_and(|cur| cur.version == r.version);
        let here = st.visited.last().copied();
        let starts_here = r.waypoints.first().copied() == here;
        if !waiting || (!same_version && !starts_here && r.reason != RouteReason::Finished) {
            return false;
        }
        st.last_decision_seq = r.decision_seq;
        match r.reason {
            RouteReason::Finished => return true,
            RouteReason::BestEffort if same_version => {
                st.accept_infeasible = true;
            }
            _ if same_version => {
                st.phase = Phase::AwaitPath {
                    version: r.version,
                    edge_index: st.route_pos,
                };
            }
            _ => {
                st.route_pos = 0;
                st.accept_infeasible = r.reason == RouteReason::BestEffort;
                st.phase = Phase::AwaitPath {
                    version: r.version,
                    edge_index: 0,
                };
                st.route = Some(r);
            }
        }
        self.try_start_edge();
        true
    }

    /// A local path: an edge's first plan (possibly pipelined) or a replacement for the edge
    /// being flown. Every path is kept by (route version, edge, path id). A replacement takes
    /// over when the verdict on a snapshot names it (lockstep: at the snapshot's instant, so a
    /// replayed edge switches exactly when the original did), or at once in real-time mode.
    pub fn on_path(&mut self, p: PathIn) {
        if self.st.phase == Phase::Done {
            return;
        }
        let key = (p.route_version, p.edge_index, p.path_id);
        if self
            .st
            .pending
            .iter()
            .any(|q| (q.route_version, q.edge_index, q.path_id) == key)
        {
            return;
        }
        self.st.pending.push(p.clone());
        let for_active = self.active_key() == Some((p.route_version, p.edge_index));
        if for_active {
            let active_id = self.st.edge.as_ref().map_or(0, |e| e.path_id);
            let wanted = self.st.needed_path_id == Some(p.path_id);
            if wanted || (!self.cfg.lockstep && p.path_id > active_id) {
                self.switch_path(&p);
            }
        }
        self.try_start_edge();
    }

    /// The path in force on the edge being flown (0 without one).
    fn active_path_id(&self) -> u32 {
        self.st.edge.as_ref().map_or(0, |e| e.path_id)
    }

    /// In lockstep, the snapshot whose verdict the world waits for and the path in force
    /// ([`crate::lookahead`]).
    pub fn awaited_verdict(&self) -> Option<(u64, u32)> {
        match self.st.phase {
            Phase::AwaitAck { snapshot_no } if self.cfg.lockstep => {
                Some((snapshot_no, self.active_path_id()))
            }
            _ => None,
        }
    }

    /// Drive on as after a verdict that keeps the path.
    pub fn drive_on(&mut self) {
        if matches!(self.st.phase, Phase::AwaitAck { .. }) {
            self.st.phase = Phase::Driving;
        }
    }

    /// (route version, edge index) being flown.
    fn active_key(&self) -> Option<(u32, u32)> {
        let e = self.st.edge.as_ref()?;
        Some((self.st.route.as_ref()?.version, e.edge_index))
    }

    /// Fly `p` from where the vehicle is.
    fn switch_path(&mut self, p: &PathIn) {
        let now = self.now();
        if let Some(e) = self.st.edge.as_mut() {
            e.path_id = p.path_id;
            e.t_path = (now - e.depart_time) + p.plan.t_path_s;
            e.follower = follower_for(&p.plan, &self.cfg);
        }
        if self.st.needed_path_id == Some(p.path_id) {
            self.st.needed_path_id = None;
            if matches!(self.st.phase, Phase::AwaitAck { .. }) {
                self.st.phase = Phase::Driving;
            }
        }
        if self.edge_is_hopeless(p) {
            // Stop and ask for a route from here (announced by the next `advance`).
            self.st.mid_edge += 1;
            self.st.announce = true;
            self.st.phase = Phase::AwaitDecision;
        }
    }

    /// Whether flying replacement path `p` to the end of its edge leaves too little time for
    /// any route home: even straight home from the edge's end (a lower bound on every route)
    /// would overrun the budget. Then the edge is abandoned mid-way (`RouteReason::MidEdge`).
    fn edge_is_hopeless(&self, p: &PathIn) -> bool {
        let s = &self.cfg.scenario;
        let m = &self.cfg.mission;
        let (Some(end), Some(home)) = (s.waypoint(p.plan.to), s.waypoint(s.destination)) else {
            return false;
        };
        let home_s = shared_types::motion::straight_time(
            m.vehicle.speed_mps,
            m.current.mean_mps,
            end.pos(),
            home.pos(),
        );
        let arrival = self.now() + p.plan.t_path_s;
        p.path_id > 0 && p.plan.to != s.destination && arrival + home_s > s.t_available_s
    }

    /// The path planner's verdict on a snapshot.
    pub fn on_ack(&mut self, a: AckIn) {
        let Phase::AwaitAck { snapshot_no } = self.st.phase else {
            return;
        };
        if a.snapshot_no != snapshot_no {
            return;
        }
        if verdict_keeps_path(&a, self.active_path_id()) {
            self.st.phase = Phase::Driving;
            return;
        }
        self.st.needed_path_id = Some(a.path_id);
        let key = self.active_key();
        let ready = self
            .st
            .pending
            .iter()
            .find(|q| Some((q.route_version, q.edge_index)) == key && q.path_id == a.path_id)
            .cloned();
        if let Some(p) = ready {
            self.switch_path(&p);
        }
    }

    fn try_start_edge(&mut self) {
        let Phase::AwaitPath {
            version,
            edge_index,
        } = self.st.phase
        else {
            return;
        };
        // An edge starts on its first plan; replacements only come with snapshot verdicts.
        let Some(p) = self
            .st
            .pending
            .iter()
            .find(|q| q.route_version == version && q.edge_index == edge_index && q.path_id == 0)
            .cloned()
        else {
            return;
        };
        if !p.plan.feasible && !self.st.accept_infeasible {
            // Wait: the route planner sees the same report and decides (re-plan or fly it).
            return;
        }
        let Some(route) = self.st.route.clone() else {
            return;
        };
        let k = edge_index as usize;
        let (Some(&from), Some(&to)) = (route.waypoints.get(k), route.waypoints.get(k + 1)) else {
            return;
        };
        // From 0: the first leg of a mid-edge route starts where the vehicle is.
        let here = from == 0 || from == self.current_waypoint();
        if !here || p.plan.from != from || p.plan.to != to {
            return;
        }
        let now = self.now();
        self.activate_edge_obstacles(from, to, now);
        // The path may have been planned for a predicted departure time: re-time it.
        let mut plan = PathPlan::clone(&p.plan);
        let shift = now - plan.depart_time_s;
        for s in &mut plan.samples {
            s.0 += shift;
        }
        plan.depart_time_s = now;
        self.st.edge = Some(ActiveEdge {
            edge_index,
            from,
            to,
            path_id: p.path_id,
            depart_time: now,
            t_expected: route
                .edge_expected_s
                .get(k)
                .copied()
                .unwrap_or(p.t_expected_s),
            t_path: plan.t_path_s,
            follower: follower_for(&plan, &self.cfg),
            cross_track: 0.0,
        });
        self.st.accept_infeasible = false;
        self.st.needed_path_id = None;
        self.st.phase = Phase::Driving;
    }

    fn activate_edge_obstacles(&mut self, a: u32, b: u32, now: f64) {
        let key = (a.min(b), a.max(b));
        if self.st.live.iter().any(|e| e.key == key) {
            return;
        }
        let specs = self.cfg.scenario.edge_obstacles(&self.cfg.mission, a, b);
        for s in &specs {
            self.st.knowledge.insert(
                s.id,
                ObstacleEstimate::from_spec(s, now, self.cfg.sigma_growth),
            );
        }
        // Once in the water, obstacles stay for the rest of the mission.
        self.st.live.push(LiveEdge {
            key,
            obstacles: specs.into_iter().map(TrueObstacle::spawn).collect(),
        });
    }

    /// Groundings and keep-out entries at `p` (each contact episode counted once).
    fn world_contacts(&mut self, p: P3, now: f64, out: &mut Vec<Output>) {
        let w = &self.cfg.scenario.world;
        let grounded = w
            .seafloor
            .as_ref()
            .and_then(|f| f.floor_depth(p[0], p[1]))
            .is_some_and(|floor| p[2] > floor - VEHICLE_RADIUS_M);
        let inside = w.keep_out.iter().any(|k| k.contains([p[0], p[1]]));
        for (touching, contact, kind) in [
            (grounded, SEAFLOOR_CONTACT, CollisionKind::Seafloor),
            (inside, KEEP_OUT_CONTACT, CollisionKind::KeepOut),
        ] {
            if !touching {
                self.st.in_contact.remove(&contact);
                continue;
            }
            if self.st.in_contact.insert(contact) {
                self.st.collisions += 1;
                match kind {
                    CollisionKind::Seafloor => self.st.groundings += 1,
                    _ => self.st.keep_out_entries += 1,
                }
                out.push(Output::Collision {
                    kind,
                    obstacle: 0,
                    sim_time_s: now,
                    position: p,
                });
            }
        }
    }

    /// Approaches closer than the separation to another vehicle under way, each episode
    /// counted once (none before this vehicle's own launch: it waits at the surface).
    fn fleet_contacts(&mut self, p: P3, now: f64, out: &mut Vec<Output>) {
        if self.st.phase == Phase::Launching {
            return;
        }
        for o in &self.cfg.others {
            let near = o
                .position_at(now)
                .is_some_and(|q| distance(p, q) < self.cfg.separation_m);
            if !near {
                self.st.in_contact.remove(&o.id);
            } else if self.st.in_contact.insert(o.id) {
                self.st.collisions += 1;
                self.st.vehicle_approaches += 1;
                out.push(Output::Collision {
                    kind: CollisionKind::Vehicle,
                    obstacle: o.id,
                    sim_time_s: now,
                    position: p,
                });
            }
        }
    }

    /// The recorded vehicles' state messages: each one under way is known along its track
    /// ahead.
    fn hear_fleet(&mut self, now: f64) {
        let (sep, sigma) = (self.cfg.separation_m, self.cfg.sonar.noise_sigma);
        let heard: Vec<(u32, Vec<ObstacleEstimate>)> = (self.cfg.others.iter())
            .map(|o| {
                let es = o.estimates(now, sep, sigma, self.cfg.sigma_growth);
                (peer_of(o.id).unwrap_or(0), es)
            })
            .collect();
        for (number, es) in heard {
            self.forget_peer(number);
            for e in es {
                self.st.knowledge.insert(e.id, e);
            }
        }
    }

    /// The segments the snapshot must cover: the edge being flown and the next one.
    fn relevant_segments(&self) -> Vec<(P3, P3)> {
        let Some(r) = &self.st.route else {
            return Vec::new();
        };
        let k = self
            .st
            .edge
            .as_ref()
            .map_or(self.st.route_pos, |e| e.edge_index) as usize;
        legs_to_cover(
            &self.cfg.scenario,
            &r.waypoints,
            k,
            self.st.vehicle.position(),
        )
    }

    /// Run up to `max_steps` steps. Lockstep: stops early when it needs an answer.
    pub fn advance(&mut self, max_steps: u64) -> Vec<Output> {
        let mut out = Vec::new();
        if self.st.announce {
            self.st.announce = false;
            out.push(Output::Progress(self.progress()));
        }
        for _ in 0..max_steps {
            match self.st.phase {
                Phase::Done => break,
                _ if self.st.fleet.awaiting.is_some() => break,
                Phase::Driving | Phase::Launching => {}
                _ if self.cfg.lockstep => break,
                _ => {}
            }
            self.step(&mut out);
            if self.cfg.live {
                self.report_to_fleet(&mut out);
            }
            if self.st.phase == Phase::Launching && self.now() >= self.cfg.launch_s {
                self.st.phase = Phase::AwaitDecision;
                out.push(Output::Progress(self.progress()));
            }
            let stop = matches!(self.st.phase, Phase::Done)
                || (self.cfg.lockstep && !self.can_run())
                || out.iter().any(|o| matches!(o, Output::Progress(_)));
            if stop {
                break;
            }
        }
        // A mission ended by a message (a route that says finish) still leaves the fleet.
        if self.cfg.live && self.st.phase == Phase::Done {
            self.report_to_fleet(&mut out);
        }
        out
    }

    /// The weight of task edge {a, b} in the share in force (0: no task of this vehicle's).
    fn task_weight(&self, a: u32, b: u32) -> f64 {
        match &self.st.share {
            None => self.cfg.scenario.task_weight(a, b),
            Some((_, tasks)) => (tasks.iter())
                .find(|t| (t.from, t.to) == (a.min(b), a.max(b)))
                .map_or(0.0, |t| t.weight),
        }
    }

    /// A newer share of the tasks from the fleet (a share naming a task the mission does not
    /// have is not taken). Flying an edge that is no task of it still to collect, the
    /// vehicle stops and asks for a route from where it is, over the new share
    /// (`RouteReason::MidEdge`): the edge may lead where the share no longer goes. On a task
    /// edge of it, or at a waypoint, the route planner hears of it at the next decision.
    fn take_share(&mut self, tick: &TickIn) {
        let newer = tick.task_set > self.st.share.as_ref().map_or(0, |s| s.0);
        let Some(tasks) = newer
            .then(|| self.cfg.scenario.share_tasks(&tick.tasks))
            .flatten()
        else {
            return;
        };
        self.st.fleet.adrift = false;
        self.fly_share(tick.task_set, tasks);
    }

    /// Fly share `tasks` (version `task_set`) from now on: from where the vehicle is when
    /// the edge it flies is no task of the share still to collect.
    fn fly_share(&mut self, task_set: u32, tasks: Vec<Task>) {
        self.st.share = Some((task_set, tasks));
        let Some(e) = self.edge_flown() else {
            return;
        };
        let key = (e.from.min(e.to), e.from.max(e.to));
        if self.task_weight(e.from, e.to) > 0.0 && !self.st.collected.contains(&key) {
            return;
        }
        self.st.mid_edge += 1;
        self.st.announce = true;
        self.st.phase = Phase::AwaitDecision;
    }

    /// Real time, the fleet's link lost (no answer to a report for
    /// [`shared_types::limits::LINK_LOST_S`]): a task counts for the fleet only once the
    /// shore has heard of it, and the shore hands on the share of a vehicle whose link is
    /// down, so the vehicle gives up the tasks it collected since the last answered report
    /// and drops the rest of its share: its share is its own reduction (a version above the
    /// last handed to it) of what the fleet heard it collect, and it heads home from where it
    /// is. A newer share from the fleet (its link back) ends this. A vehicle whose mission is
    /// over only gives up what the shore never heard of. The progress to publish.
    pub fn lose_link(&mut self) -> Vec<Output> {
        if !self.cfg.live || self.cfg.lockstep || self.st.fleet.adrift {
            return Vec::new();
        }
        self.st.fleet.give_up();
        let heard = self.st.fleet.heard_collected.min(self.st.collected.len());
        self.st.collected.truncate(heard);
        // A fold from +0: the sum of no tasks is 0, not −0.
        self.st.collected_weight = (self.st.collected.iter())
            .map(|&(a, b)| self.task_weight(a, b))
            .fold(0.0, |s, w| s + w);
        if self.st.phase == Phase::Done {
            return vec![Output::Progress(self.progress())];
        }
        let version = self.st.share.as_ref().map_or(0, |s| s.0) + 1;
        let own: Vec<[u32; 2]> = self.st.collected.iter().map(|&(a, b)| [a, b]).collect();
        let tasks = self.cfg.scenario.share_tasks(&own).unwrap_or_default();
        self.fly_share(version, tasks);
        Vec::new()
    }

    /// It has collected tasks the fleet has not heard of yet.
    pub fn unheard_tasks(&self) -> bool {
        self.st.collected.len() > self.st.fleet.heard_collected
    }

    /// The edge the vehicle is flying now (none while it waits at a waypoint, on deck or
    /// done).
    fn edge_flown(&self) -> Option<&ActiveEdge> {
        let flying = matches!(self.st.phase, Phase::Driving | Phase::AwaitAck { .. });
        self.st.edge.as_ref().filter(|_| flying)
    }

    /// After a step, flying with the fleet: record the fix at the state rate; report at
    /// every sonar period (in lockstep then wait for the fleet's answer) and when the
    /// mission is over.
    fn report_to_fleet(&mut self, out: &mut Vec<Output>) {
        if self.st.fleet.final_sent {
            return;
        }
        let step = self.st.step;
        let done = self.st.phase == Phase::Done;
        if step.is_multiple_of(self.cfg.state_every) && self.st.fleet.awaiting.is_none() {
            let k = self.st.vehicle.kinematics();
            let fix = Fix {
                t: self.now(),
                p: k.position,
                v: k.velocity,
            };
            self.st.fleet.record(fix);
        }
        let period_end = step > 0 && step.is_multiple_of(self.cfg.snapshot_every);
        if !(done || period_end) {
            return;
        }
        if !done && self.cfg.lockstep {
            self.st.fleet.awaiting = Some(self.now());
        }
        self.st.fleet.final_sent = done;
        let (plan, plan_ends) = self.plan_ahead();
        out.push(Output::Fleet(FleetOut {
            sim_time_s: self.now(),
            status: self.st.status,
            under_way: self.st.phase != Phase::Launching,
            edges_done: self.st.edges_done,
            waypoint: self.current_waypoint(),
            heading_to: self
                .st
                .edge
                .as_ref()
                .map_or(self.current_waypoint(), |e| e.to),
            task_set: self.st.share.as_ref().map_or(0, |s| s.0),
            collisions_vehicle: self.st.vehicle_approaches,
            t_available_s: self.t_available_left(),
            collected_weight: self.st.collected_weight,
            fixes: self.st.fleet.take_unsent(),
            collected: self.st.collected.clone(),
            plan,
            plan_ends,
            adrift: self.st.fleet.adrift,
        }));
        if !self.st.fleet.adrift {
            self.st.fleet.reported(self.now(), self.st.collected.len());
        }
    }

    /// The path it flies from here on, thinned for the fleet (none while it waits for a path,
    /// on deck or done), and whether it ends the mission: an edge to the destination is told
    /// up to the acceptance sphere, where the vehicle is recovered.
    fn plan_ahead(&self) -> (Vec<(f64, P3)>, bool) {
        let Some(e) = self.edge_flown() else {
            return (Vec::new(), false);
        };
        let mut path = e
            .follower
            .schedule_ahead(self.st.vehicle.position(), self.now());
        let ends = e.to == self.cfg.scenario.destination;
        if ends {
            let radius = self.cfg.mission.simulation.acceptance_radius_m;
            path = up_to_sphere(&path, e.follower.end(), radius);
        }
        let plan = thin_plan(&path, PLAN_TOLERANCE * self.cfg.separation_m);
        let ends = ends && !plan.is_empty();
        (plan, ends)
    }

    /// The fleet's answer to a report: the others under way become moving obstacles along
    /// the paths they plan (else on from their last fix), an approach closer than the
    /// separation at any of their fixes is a collision (none while this vehicle waits on
    /// deck), and the sonar period's snapshot, held for this answer, is taken.
    pub fn on_fleet(&mut self, tick: &TickIn) -> Vec<Output> {
        let mut out = Vec::new();
        if !self.cfg.live || !self.st.fleet.take(tick, self.cfg.lockstep) {
            return out;
        }
        // What the reports it answers listed is heard, even once the mission is over.
        self.st.fleet.answered(tick.sim_time_s);
        if self.st.phase == Phase::Done {
            return out;
        }
        self.take_share(tick);
        for gone in self.st.fleet.hear(tick) {
            self.forget_peer(gone);
            self.st.in_contact.remove(&peer_id(gone));
        }
        let (sep, sigma) = (self.cfg.separation_m, self.cfg.sonar.noise_sigma);
        let on_deck = self.st.phase == Phase::Launching;
        for peer in &tick.peers {
            let Some(last) = peer.fixes.last() else {
                continue;
            };
            self.forget_peer(peer.vehicle);
            let growth = self.cfg.sigma_growth;
            let plan = (peer.plan.as_slice(), peer.plan_ends);
            for e in peer_estimates(peer.vehicle, last, plan, sep, sigma, growth) {
                self.st.knowledge.insert(e.id, e);
            }
            if on_deck {
                continue;
            }
            let id = peer_id(peer.vehicle);
            // Only where this vehicle was under way (in real time a tick may tell of times
            // before its launch).
            for f in peer.fixes.iter().filter(|f| f.t >= self.cfg.launch_s) {
                let Some(own) = self.st.fleet.own_at(f.t) else {
                    continue;
                };
                if distance(own, f.p) >= sep {
                    self.st.in_contact.remove(&id);
                } else if self.st.in_contact.insert(id) {
                    self.st.collisions += 1;
                    self.st.vehicle_approaches += 1;
                    out.push(Output::Collision {
                        kind: CollisionKind::Vehicle,
                        obstacle: id,
                        sim_time_s: f.t,
                        position: own,
                    });
                }
            }
        }
        if std::mem::take(&mut self.st.fleet.snapshot_due) && self.st.phase == Phase::Driving {
            let snap = self.snapshot();
            self.st.phase = Phase::AwaitAck {
                snapshot_no: snap.snapshot_no,
            };
            out.push(Output::Snapshot(snap));
        }
        out
    }

    /// Drops what this vehicle knew of vehicle `number` of the fleet (every stretch).
    fn forget_peer(&mut self, number: u32) {
        (self.st.knowledge).retain(|&id, _| id < FLEET_ID_BASE || peer_of(id) != Some(number));
    }

    fn step(&mut self, out: &mut Vec<Output>) {
        let dt = self.cfg.dt;
        let current = self.cfg.ocean.sample(&mut self.st.rng_ocean);
        let speed = self.cfg.mission.vehicle.speed_mps;
        let driving = self.st.phase == Phase::Driving;
        let mut arrived = false;
        let before = self.st.vehicle.position();
        if driving {
            if let Some(e) = self.st.edge.as_mut() {
                let g = e
                    .follower
                    .update(self.st.vehicle.position(), speed, self.cfg.ocean.mean);
                e.cross_track = g.cross_track_m;
                self.st.max_cross_track_m = self.st.max_cross_track_m.max(g.cross_track_m);
                arrived = g.arrived;
                if !arrived {
                    self.st.vehicle.step(&g.command, current.velocity, dt);
                }
            }
        } else {
            // No path: hold station (the time is spent).
            let hold = Command {
                yaw: self.st.vehicle.yaw(),
                pitch: 0.0,
                speed: 0.0,
            };
            self.st.vehicle.step(&hold, [0.0; 3], dt);
        }
        let after = self.st.vehicle.position();
        self.st.distance_m += ((after[0] - before[0]).powi(2)
            + (after[1] - before[1]).powi(2)
            + (after[2] - before[2]).powi(2))
        .sqrt();
        let drift_sigma = self.cfg.mission.current.sigma_mps;
        let k = self.cfg.mission.obstacles.bound_sigmas;
        for edge in &mut self.st.live {
            for o in &mut edge.obstacles {
                o.step(&current, dt, drift_sigma, k, &mut self.st.rng_ocean);
            }
        }
        self.st.step += 1;
        let now = self.now();
        // Ground-truth collisions: count each contact episode once.
        for edge in &self.st.live {
            for o in &edge.obstacles {
                let id = o.spec.id;
                if o.clearance(after) < VEHICLE_RADIUS_M {
                    if self.st.in_contact.insert(id) {
                        self.st.collisions += 1;
                        out.push(Output::Collision {
                            kind: CollisionKind::Obstacle,
                            obstacle: id,
                            sim_time_s: now,
                            position: after,
                        });
                    }
                } else {
                    self.st.in_contact.remove(&id);
                }
            }
        }
        self.chart_contacts(after, now, out);
        self.world_contacts(after, now, out);
        self.fleet_contacts(after, now, out);
        if self.st.step.is_multiple_of(self.cfg.state_every) {
            out.push(Output::State(self.state_out()));
        }
        if arrived {
            self.finish_edge(out);
            return;
        }
        if self.lost_at_time(now) {
            self.st.status = MissionStatus::Lost;
            self.st.phase = Phase::Done;
            out.push(Output::Progress(self.progress()));
            return;
        }
        if now >= self.cfg.scenario.t_available_s {
            self.st.status = MissionStatus::FailedTime;
            self.st.phase = Phase::Done;
            out.push(Output::Progress(self.progress()));
            return;
        }
        if driving && self.st.step.is_multiple_of(self.cfg.snapshot_every) {
            if self.cfg.live && self.cfg.lockstep {
                // Taken once the fleet has answered: the others in it are of its time.
                self.st.fleet.snapshot_due = true;
                return;
            }
            let snap = self.snapshot();
            if self.cfg.lockstep {
                self.st.phase = Phase::AwaitAck {
                    snapshot_no: snap.snapshot_no,
                };
            }
            out.push(Output::Snapshot(snap));
        }
    }

    fn finish_edge(&mut self, out: &mut Vec<Output>) {
        let Some(e) = self.st.edge.take() else { return };
        let now = self.now();
        self.st.last_edge_actual = now - e.depart_time;
        self.st.last_edge_t_path = e.t_path;
        self.st.last_edge_t_expected = e.t_expected;
        self.st.visited.push(e.to);
        self.st.edges_done += 1;
        self.st.mid_edge = 0;
        // Decision numbers count per waypoint.
        self.st.last_decision_seq = 0;
        self.st.route_pos = e.edge_index + 1;
        let key = (e.from.min(e.to), e.from.max(e.to));
        let w = self.task_weight(e.from, e.to);
        if w > 0.0 && !self.st.collected.contains(&key) {
            self.st.collected.push(key);
            self.st.collected_weight += w;
        }
        let version = self.st.route.as_ref().map_or(0, |r| r.version);
        self.st
            .pending
            .retain(|q| q.route_version == version && q.edge_index > e.edge_index);
        if self.lost_at_waypoint() {
            self.st.status = MissionStatus::Lost;
            self.st.phase = Phase::Done;
        } else if e.to == self.cfg.scenario.destination {
            self.st.status = if self.st.collisions == 0 {
                MissionStatus::Succeeded
            } else {
                MissionStatus::FailedCollision
            };
            self.st.phase = Phase::Done;
        } else {
            self.st.phase = Phase::AwaitDecision;
        }
        out.push(Output::Progress(self.progress()));
    }

    /// Compare every moving obstacle's truth with the knowledge's prediction for `now`, before
    /// this period's sonar refines it.
    fn count_coverage(&mut self, now: f64) {
        let margin = self.cfg.mission.path_planner.safety_margin_m;
        let st = &mut self.st;
        let truth = st.live.iter().flat_map(|e| e.obstacles.iter());
        for o in truth.filter(|o| o.spec.kind == ObstacleKind::Moving) {
            let Some(k) = st.knowledge.get(&o.spec.id) else {
                continue;
            };
            let dt = (now - k.observed_at_s).max(0.0);
            let sigma = (k.sigma_m * k.sigma_m + k.sigma_growth * k.sigma_growth * dt).sqrt();
            let pred = [
                k.position[0] + k.velocity[0] * dt,
                k.position[1] + k.velocity[1] * dt,
                k.position[2] + k.velocity[2] * dt,
            ];
            let d = [
                o.center[0] - pred[0],
                o.center[1] - pred[1],
                o.center[2] - pred[2],
            ];
            let c = &mut st.coverage;
            c.pairs += 1;
            let bound = k.radius + margin + PREDICTION_SIGMAS * sigma;
            if (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() + o.radius <= bound {
                c.in_bound += 1;
            }
            if d[0].abs() <= PREDICTION_SIGMAS * sigma && d[1].abs() <= PREDICTION_SIGMAS * sigma {
                c.within_3_sigma += 1;
            }
        }
    }

    fn snapshot(&mut self) -> SnapshotOut {
        self.st.snapshot_no += 1;
        let now = self.now();
        let pos = self.st.vehicle.position();
        let yaw = self.st.vehicle.yaw();
        self.count_coverage(now);
        self.hear_fleet(now);
        let live = self.st.live.iter().flat_map(|e| e.obstacles.iter());
        let detections = self.cfg.sonar.scan(pos, yaw, live, &mut self.st.rng_sonar);
        for d in detections {
            if let Some(k) = self.st.knowledge.get_mut(&d.id)
                && k.kind == ObstacleKind::Moving
            {
                k.position = d.center;
                k.sigma_m = self.cfg.sonar.noise_sigma;
                k.observed_at_s = now;
                k.sensed = true;
            }
        }
        // What can reach the path planner's widest window about the edge being flown and the
        // next one while the vehicle flies them, nearest first.
        let segs = self.relevant_segments();
        let flight_s = segs.iter().map(|(a, b)| distance(*a, *b)).sum::<f64>()
            / self.cfg.mission.vehicle.speed_mps;
        let reach = self.cfg.snapshot_reach_m;
        // A moving obstacle may drift into the window while the vehicle flies: allow for
        // half again the straight flight time.
        let horizon = 1.5 * flight_s;
        let mut relevant: Vec<(f64, ObstacleEstimate)> = self
            .st
            .knowledge
            .values()
            // A stretch of another vehicle's plan flown already is of no more use.
            .filter(|k| k.window_s[1] >= now)
            .filter_map(|k| {
                let dt = (now - k.observed_at_s).max(0.0);
                let c = [
                    k.position[0] + k.velocity[0] * dt,
                    k.position[1] + k.velocity[1] * dt,
                    k.position[2] + k.velocity[2] * dt,
                ];
                let near = segs
                    .iter()
                    .map(|(a, b)| point_segment_distance(c, *a, *b))
                    .fold(f64::INFINITY, f64::min);
                let speed =
                    (k.velocity[0].powi(2) + k.velocity[1].powi(2) + k.velocity[2].powi(2)).sqrt();
                let drift = speed * horizon + PREDICTION_SIGMAS * k.sigma_growth * horizon.sqrt();
                (near <= reach + k.radius + drift).then(|| (distance(c, pos), *k))
            })
            .collect();
        relevant.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.id.cmp(&b.1.id)));
        relevant.truncate(MAX_SNAPSHOT_OBSTACLES);
        SnapshotOut {
            snapshot_no: self.st.snapshot_no,
            sim_time_s: now,
            route_version: self.st.route.as_ref().map_or(0, |r| r.version),
            edge_index: self.st.edge.as_ref().map_or(0, |e| e.edge_index),
            path_id: self.st.edge.as_ref().map_or(0, |e| e.path_id),
            depart_time_s: self.st.edge.as_ref().map_or(now, |e| e.depart_time),
            vehicle_position: pos,
            obstacles: relevant.into_iter().map(|(_, k)| k).collect(),
        }
    }

    pub fn state_out(&self) -> StateOut {
        let k = self.st.vehicle.kinematics();
        let e = self.st.edge.as_ref();
        StateOut {
            sim_time_s: self.now(),
            position: k.position,
            attitude: k.attitude,
            velocity: k.velocity,
            cross_track_m: e.map_or(0.0, |e| e.cross_track),
            route_version: self.st.route.as_ref().map_or(0, |r| r.version),
            edge_index: e.map_or(0, |e| e.edge_index),
            from: e.map_or(self.current_waypoint(), |e| e.from),
            to: e.map_or(self.current_waypoint(), |e| e.to),
            path_id: e.map_or(0, |e| e.path_id),
            following: self.st.phase == Phase::Driving,
        }
    }

    /// True obstacles alive now (for tests, logs and the bench).
    pub fn live_obstacles(&self) -> impl Iterator<Item = &TrueObstacle> {
        self.st.live.iter().flat_map(|e| e.obstacles.iter())
    }
}

fn follower_for(plan: &PathPlan, cfg: &WorldConfig) -> PathFollower {
    let hold_end = plan.loiter_samples().len().saturating_sub(1);
    PathFollower::new(
        plan.samples.iter().map(|s| s.1).collect(),
        LOOKAHEAD_M,
        cfg.mission.simulation.acceptance_radius_m,
    )
    .with_hold(hold_end)
    .with_times(plan.samples.iter().map(|s| s.0).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mid_edge_route_is_covered_from_where_the_vehicle_is() {
        let mission = Mission::paper().unwrap();
        let scenario = Scenario::generate(&mission).unwrap();
        let at = |id: u32| scenario.waypoint(id).unwrap().pos();
        let here = [1234.0, 567.0, 40.0];
        assert_eq!(
            legs_to_cover(&scenario, &[0, 24, 30], 0, here),
            vec![(here, at(24)), (at(24), at(30))]
        );
        // From a waypoint, the vehicle's position plays no part; the last leg has no next one.
        assert_eq!(
            legs_to_cover(&scenario, &[1, 24, 30], 0, here),
            vec![(at(1), at(24)), (at(24), at(30))]
        );
        assert_eq!(
            legs_to_cover(&scenario, &[1, 24, 30], 1, here),
            vec![(at(24), at(30))]
        );
    }
}
