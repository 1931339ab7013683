//! The mission file: one TOML document describing a whole mission.
//!
//! Reading is the first of two validation tiers: syntax and types (serde with
//! `deny_unknown_fields`, errors carry line and column) and then static cross-field checks
//! ([`Mission::validate`]), each naming the field path and the line it was written on.
//! The second tier runs on the generated [`crate::scenario::Scenario`] (things that need the
//! drawn geometry, e.g. that the destination is reachable within the time budget).

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};

use crate::error::{FieldError, MissionError};
use crate::limits;
pub use crate::world_spec::{
    Coords, DatumSpec, KeepOutEntry, ObstacleEntry, Place, SeafloorSpec, WaypointEntry,
    WaypointsSpec,
};

/// The paper's scenario, compiled in so every command works without a file.
pub const PAPER_MISSION_TOML: &str = include_str!("../../missions/paper.toml");

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mission {
    pub name: String,
    /// The operating volume; derived from the listed waypoints, obstacles, zones and grid
    /// when the file lists its waypoints and gives none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub field: Option<Field>,
    pub graph: GraphSpec,
    pub tasks: TaskSpec,
    pub budget: Budget,
    pub vehicle: VehicleSpec,
    pub obstacles: ObstacleConfig,
    pub current: CurrentConfig,
    pub sonar: SonarConfig,
    pub route_planner: RoutePlannerConfig,
    pub path_planner: PathPlannerConfig,
    pub simulation: SimulationConfig,
    pub replan: ReplanConfig,
    /// How the launcher supervises the role processes (optional; defaults below).
    #[serde(default)]
    pub supervision: SupervisionConfig,
    /// Polygons no path may enter (the whole water column).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub keep_out: Vec<KeepOutEntry>,
    /// The seafloor grid and the altitude kept above it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seafloor: Option<SeafloorSpec>,
    /// The local frame's origin of a geographic mission (default: its start waypoint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub datum: Option<DatumSpec>,
    /// One vehicle's share of a fleet's tasks (`fleet run` writes it); absent: all of them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fleet: Option<FleetShare>,
    /// The vehicles of a fleet (`fleet plan`, `fleet run`), one entry each: where it starts
    /// and ends and its budget. Absent: every vehicle from `graph.start` to
    /// `graph.destination` with `budget.t_available_s`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub team: Vec<TeamMember>,
    /// Where the mission was read from, to point later (scenario-level) errors at lines.
    #[serde(skip)]
    pub provenance: Provenance,
}

/// The tasks one vehicle of a fleet collects: the mission's tasks not listed are edges like
/// any other to it (another vehicle flies them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FleetShare {
    /// The vehicle's name in the fleet (`v1`, `v2`, ...).
    pub vehicle: String,
    /// Its tasks, as `[from, to]` waypoint pairs of the mission's task edges.
    pub tasks: Vec<[u32; 2]>,
    /// Simulation time it is put in the water (s): until then it waits at the start, at the
    /// surface, and its clock (and budget) runs. Vehicles are launched one at a time.
    #[serde(default)]
    pub launch_s: f64,
    /// Closest it may come to another vehicle under way (m); 0: no other vehicle counts.
    #[serde(default)]
    pub separation_m: f64,
    /// The vehicles of the fleet it gives way to, as they fly: in the water for the whole
    /// of their tracks, sensed through the fleet's state messages, avoided like moving
    /// obstacles; an approach closer than `separation_m` is a collision (kind `vehicle`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub others: Vec<FleetTrack>,
    /// When the vehicle is lost (`fleet run --kill-vehicle`): it stops where it is and its
    /// stack ends, its tasks not yet flown left to the fleet.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lost_at: Option<LossTrigger>,
    /// Flies with the fleet as it happens (`run --join-fleet` sets it, starting the bridge
    /// that carries `fleet_state` out and `fleet_tick` in): its state goes to the fleet's
    /// allocator at every sonar period, the others' come back, and in lockstep it waits for
    /// them there. Its name must then be `v<number>`.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub live: bool,
    /// In real time, the wall time (s since the UNIX epoch) at which the fleet's simulation
    /// time is 0, the same for every vehicle (`fleet run` sets it a moment ahead, so every
    /// stack has started): vehicles started at different moments share one clock, as real
    /// ones share UTC. None: the vehicle's clock starts with its emulator.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clock_epoch_unix_s: Option<f64>,
}

impl FleetShare {
    /// Its number in the fleet ([`vehicle_number`]).
    pub fn number(&self) -> Option<u32> {
        vehicle_number(&self.vehicle)
    }
}

/// A fleet vehicle's number: `v3` is 3 (1..=64); `None` for another name.
pub fn vehicle_number(name: &str) -> Option<u32> {
    let k: u32 = name.strip_prefix('v')?.parse().ok()?;
    (1..=crate::limits::MAX_FLEET_VEHICLES as u32)
        .contains(&k)
        .then_some(k)
}

/// When a vehicle of a fleet is lost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum LossTrigger {
    /// At this simulation time (s).
    SimTime(f64),
    /// On reaching its n-th waypoint after the start (that edge's task collected).
    Waypoint(u32),
}

/// One vehicle of a fleet: its start and destination waypoints and its budget (default:
/// the mission's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeamMember {
    pub start: u32,
    pub destination: u32,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_available_s: Option<f64>,
}

/// Another vehicle's track while under way: `[t, x, y, z]` rows, times increasing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FleetTrack {
    pub vehicle: String,
    pub track: Vec<[f64; 4]>,
}

/// The origin and text a mission was parsed from.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Provenance {
    pub origin: String,
    pub text: std::sync::Arc<str>,
}

impl Provenance {
    /// Attach line and column to each error from this mission's text.
    pub fn locate(&self, errors: &mut [FieldError]) {
        for e in errors {
            if let Some((l, c)) = locate(&self.text, &e.field) {
                e.line = Some(l);
                e.column = Some(c);
            }
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Field {
    pub x_m: f64,
    pub y_m: f64,
    pub depth_m: f64,
    /// South-west corner of the field (default 0, 0): the field spans
    /// [x_min_m, x_min_m + x_m] × [y_min_m, y_min_m + y_m].
    #[serde(default, skip_serializing_if = "is_zero")]
    pub x_min_m: f64,
    #[serde(default, skip_serializing_if = "is_zero")]
    pub y_min_m: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraphSpec {
    /// How many waypoints to draw, or the waypoints themselves.
    pub waypoints: WaypointsSpec,
    pub start: u32,
    pub destination: u32,
    pub edges: EdgeSpec,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EdgeSpec {
    /// Every pair of waypoints is connected.
    Complete,
    /// Each undirected pair exists with probability `density` (task edges always exist).
    Random { density: f64 },
    /// Exactly these undirected pairs (1-based waypoint ids).
    List { pairs: Vec<[u32; 2]> },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TaskSpec {
    /// `count` distinct edges drawn from the edge set, integer weights in [min, max].
    Random {
        count: u32,
        weight_min: u32,
        weight_max: u32,
    },
    /// Exactly these task edges.
    List { list: Vec<TaskEntry> },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskEntry {
    pub from: u32,
    pub to: u32,
    pub weight: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Budget {
    pub t_available_s: f64,
    /// Time the route planner keeps in hand for surprises (late obstacles, detours): routes
    /// are planned to fit T_available − reserve_s when any does. 0 = the paper's behaviour.
    #[serde(default)]
    pub reserve_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VehicleModelKind {
    Kinematic,
    Remus100,
}

impl VehicleModelKind {
    pub fn as_str(self) -> &'static str {
        match self {
            VehicleModelKind::Kinematic => "kinematic",
            VehicleModelKind::Remus100 => "remus100",
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    pub model: VehicleModelKind,
    pub speed_mps: f64,
    pub min_turn_radius_m: f64,
    pub max_pitch_deg: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObstacleConfig {
    pub static_per_edge: u32,
    pub uncertain_per_edge: u32,
    pub moving_per_edge: u32,
    pub radius_min_m: f64,
    pub radius_max_m: f64,
    pub endpoint_clearance_m: f64,
    pub uncertain_radius_sigma_m: f64,
    pub bound_sigmas: f64,
    pub moving_radius_sigma_m: f64,
    /// Charted obstacles, in the water for the whole mission.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub list: Vec<ObstacleEntry>,
    /// Whether each route edge also gets the paper's random obstacles when the vehicle sets
    /// off along it (default: yes unless obstacles are listed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generate: Option<bool>,
}

impl ObstacleConfig {
    pub fn per_edge(&self) -> u32 {
        self.static_per_edge + self.uncertain_per_edge + self.moving_per_edge
    }
    /// Whether route edges get generated obstacles.
    pub fn generates(&self) -> bool {
        self.generate.unwrap_or(self.list.is_empty())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CurrentConfig {
    pub mean_mps: [f64; 3],
    pub sigma_mps: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SonarConfig {
    pub range_m: f64,
    pub fov_deg: f64,
    pub noise_sigma_m: f64,
    pub period_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RouteSolver {
    Pso,
    Exact,
}

impl RouteSolver {
    pub fn as_str(self) -> &'static str {
        match self {
            RouteSolver::Pso => "pso",
            RouteSolver::Exact => "exact",
        }
    }
}

/// PSO settings of either planner (eq. 10).
#[derive(Debug, Clone, PartialEq)]
pub struct PsoConfig {
    pub particles: u32,
    pub iterations: u32,
    pub c1: f64,
    pub c2: f64,
    /// Inertia weight ω, decreased linearly from `inertia_start` to `inertia_end`.
    pub inertia_start: f64,
    pub inertia_end: f64,
}

impl PsoConfig {
    /// Inertia weight at iteration `it` of `iterations`.
    pub fn inertia(&self, it: u32) -> f64 {
        let span = self.iterations.max(2) - 1;
        let f = f64::from(it.min(span)) / f64::from(span);
        self.inertia_start + (self.inertia_end - self.inertia_start) * f
    }
}

// The PSO fields are spelled out in both planner sections (rather than `#[serde(flatten)]`)
// so that a type error names the exact field and line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoutePlannerConfig {
    pub solver: RouteSolver,
    pub particles: u32,
    pub iterations: u32,
    pub c1: f64,
    pub c2: f64,
    pub inertia_start: f64,
    pub inertia_end: f64,
    pub priority_bound: f64,
    /// Memetic step (local search on the task sequence, Lamarckian write-back, time fill);
    /// false runs the paper's PSO verbatim.
    pub memetic: bool,
    /// Perturbation restarts per global-best improvement in the memetic step.
    pub kicks: u32,
    /// The swarm stops after this many iterations without a better route; 0 = always run
    /// `iterations` (the paper).
    #[serde(default = "default_route_stall_iterations")]
    pub stall_iterations: u32,
    /// Perturbation rounds of the task-tour search, which plans missions the subset DP does
    /// not take (more than 16 tasks, more than 64 waypoints). Not in the paper.
    #[serde(default = "default_tour_kicks")]
    pub tour_kicks: u32,
    /// ... and no further round once it has looked at this many candidate moves (counted,
    /// so the same on every host): small missions get more rounds for the same work.
    #[serde(default = "default_tour_work")]
    pub tour_work: u64,
}

fn default_route_stall_iterations() -> u32 {
    50
}

fn default_tour_kicks() -> u32 {
    1000
}

fn default_tour_work() -> u64 {
    8_000_000
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathPlannerConfig {
    pub particles: u32,
    pub iterations: u32,
    pub c1: f64,
    pub c2: f64,
    pub inertia_start: f64,
    pub inertia_end: f64,
    pub control_points: u32,
    pub window_half_width_m: f64,
    pub safety_margin_m: f64,
    /// Threads that evaluate the swarm of a call planned ahead, while the vehicle flies (the
    /// emulator needs its core): 0 = one per core. The plans do not depend on it.
    #[serde(default = "one_thread")]
    pub threads: u32,
    /// Threads for a call the vehicle waits for (the edge it is at, a replacement of the path
    /// it flies; in lockstep the other roles are idle then): 0 = one per core.
    #[serde(default)]
    pub urgent_threads: u32,
    /// A swarm stops once its best path's cost fell by at most `stall_tolerance` (relative)
    /// over the last `stall_iterations` iterations (within `stall_below`); 0 = always run
    /// `iterations` (the paper).
    #[serde(default = "default_stall_iterations")]
    pub stall_iterations: u32,
    #[serde(default = "default_stall_tolerance")]
    pub stall_tolerance: f64,
    /// The stall rule stops only a swarm whose best cost is at most this (a clear path's cost
    /// is T_path / T_straight ≥ 1, so a stop can then lose at most `stall_below − 1` of the
    /// straight-line time); 0 = at any cost.
    #[serde(default = "default_stall_below")]
    pub stall_below: f64,
    /// A swarm that has no clear and feasible path after this many iterations is given up
    /// (the next, wider attempt or hold is tried); 0 = never.
    #[serde(default = "default_feasible_within")]
    pub feasible_within: u32,
    /// A swarm whose best path still collides stops once that path's violation fell by at
    /// most this (relative) over the last `stall_iterations` iterations: it has settled on a
    /// blocked path (the next, wider attempt or a hold is tried); 0 = never. On the violation,
    /// not the whole cost: the collision step makes a small violation a tiny share of the
    /// cost, and a relative stop on the cost ended swarms still closing one.
    #[serde(default = "default_blocked_stall_tolerance")]
    pub blocked_stall_tolerance: f64,
    /// A hold's swarm is first flown this many iterations (0 = all of them); only the
    /// `hold_finalists` best holds then are flown to the end.
    #[serde(default = "default_hold_screen_iterations")]
    pub hold_screen_iterations: u32,
    /// How many screened holds are flown to the end: the clear ones by total time first, then
    /// still blocked ones by their cost (penalties included).
    #[serde(default = "default_hold_finalists")]
    pub hold_finalists: u32,
    /// A re-plan of an edge starts from the latest clear curve planned for it, and keeps that
    /// curve while a swarm would stop on it at once ([`StopRule::stall_below`]); false = every
    /// call from scratch (the paper).
    #[serde(default = "yes")]
    pub warm_start: bool,
}

fn yes() -> bool {
    true
}

fn default_blocked_stall_tolerance() -> f64 {
    0.03
}

fn default_hold_screen_iterations() -> u32 {
    20
}

fn default_hold_finalists() -> u32 {
    2
}

fn default_stall_iterations() -> u32 {
    20
}

fn default_stall_tolerance() -> f64 {
    1e-3
}

fn default_stall_below() -> f64 {
    1.02
}

fn default_feasible_within() -> u32 {
    0
}

/// When a path swarm stops before its last iteration ([`PathPlannerConfig::stall_iterations`],
/// [`PathPlannerConfig::feasible_within`], [`PathPlannerConfig::blocked_stall_tolerance`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopRule {
    pub stall_iterations: u32,
    pub stall_tolerance: f64,
    /// 0 = no limit.
    pub stall_below: f64,
    pub feasible_within: u32,
    /// 0 = a blocked swarm never stalls.
    pub blocked_stall_tolerance: f64,
}

/// The swarm's best after one iteration, as far as a [`StopRule`] looks at it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BestSoFar {
    pub cost: f64,
    /// Collision penalty of the best path (0 = clear of every obstacle).
    pub violation: f64,
}

impl StopRule {
    /// Stop after this history of best costs (the initial swarm's, then one per iteration),
    /// the last of which is `feasible` or not? For swarms without obstacles (the route
    /// planner): no violation.
    pub fn should_stop(&self, best_costs: &[f64], feasible: bool) -> bool {
        self.should_stop_over(
            best_costs,
            |&cost| BestSoFar {
                cost,
                violation: 0.0,
            },
            feasible,
        )
    }

    /// [`StopRule::should_stop`] over any per-iteration record of the best.
    pub fn should_stop_over<T>(
        &self,
        history: &[T],
        best: impl Fn(&T) -> BestSoFar,
        feasible: bool,
    ) -> bool {
        let iterations = history.len().saturating_sub(1);
        if !feasible && self.feasible_within > 0 && iterations >= self.feasible_within as usize {
            return true;
        }
        let w = self.stall_iterations as usize;
        if w == 0 || iterations < w {
            return false;
        }
        let (now, then) = (best(&history[iterations]), best(&history[iterations - w]));
        if feasible {
            if self.stall_below > 0.0 && now.cost > self.stall_below {
                return false;
            }
            then.cost - now.cost <= self.stall_tolerance * now.cost
        } else if self.blocked_stall_tolerance > 0.0 && now.violation > 0.0 {
            then.violation - now.violation <= self.blocked_stall_tolerance * now.violation
        } else {
            false
        }
    }
}

impl RoutePlannerConfig {
    /// Any better route counts: route costs are sums of task weights and times, and the
    /// swarm often holds one route for dozens of iterations before a better one.
    pub fn stop_rule(&self) -> StopRule {
        StopRule {
            stall_iterations: self.stall_iterations,
            stall_tolerance: 0.0,
            stall_below: 0.0,
            feasible_within: 0,
            blocked_stall_tolerance: 0.0,
        }
    }

    pub fn pso(&self) -> PsoConfig {
        PsoConfig {
            particles: self.particles,
            iterations: self.iterations,
            c1: self.c1,
            c2: self.c2,
            inertia_start: self.inertia_start,
            inertia_end: self.inertia_end,
        }
    }
}

fn one_thread() -> u32 {
    1
}

fn per_core_if_zero(threads: u32) -> usize {
    match threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t as usize,
    }
}

/// More swarm threads than this only add overhead (80 particles per iteration).
pub const MAX_PATH_THREADS: u32 = 64;

impl PathPlannerConfig {
    /// The threads to use ahead: `threads`, or one per core when 0.
    pub fn thread_count(&self) -> usize {
        per_core_if_zero(self.threads)
    }

    /// The threads to use when the vehicle waits: `urgent_threads`, or one per core when 0.
    pub fn urgent_thread_count(&self) -> usize {
        per_core_if_zero(self.urgent_threads)
    }

    pub fn pso(&self) -> PsoConfig {
        PsoConfig {
            particles: self.particles,
            iterations: self.iterations,
            c1: self.c1,
            c2: self.c2,
            inertia_start: self.inertia_start,
            inertia_end: self.inertia_end,
        }
    }

    pub fn stop_rule(&self) -> StopRule {
        StopRule {
            stall_iterations: self.stall_iterations,
            stall_tolerance: self.stall_tolerance,
            stall_below: self.stall_below,
            feasible_within: self.feasible_within,
            blocked_stall_tolerance: self.blocked_stall_tolerance,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ClockMode {
    Lockstep,
    Realtime,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationConfig {
    pub seed: u64,
    pub dt_s: f64,
    pub mode: ClockMode,
    pub realtime_factor: f64,
    pub state_rate_hz: f64,
    pub acceptance_radius_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplanConfig {
    pub path_time_allowance: f64,
    pub on_slow_path: bool,
    pub on_edge_overrun: bool,
}

/// When the launcher restarts a role.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// Never restart.
    Never,
    /// Restart when the process died, was killed, or exited with an error.
    OnFailure,
    /// Restart whenever it ends before the mission is over.
    Always,
}

/// Restart policy of one role (dora-rs / ROS 2 launch respawn style).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoleRestart {
    pub policy: RestartPolicy,
    /// At most this many restarts within `window_s`; one more ends the run (exit code 3).
    pub max_restarts: u32,
    pub window_s: f64,
    /// Delay before the n-th restart in the window: initial · 2^(n−1), capped.
    pub backoff_initial_ms: u64,
    pub backoff_max_ms: u64,
}

impl Default for RoleRestart {
    fn default() -> Self {
        RoleRestart {
            policy: RestartPolicy::OnFailure,
            max_restarts: 5,
            window_s: 60.0,
            backoff_initial_ms: 20,
            backoff_max_ms: 2000,
        }
    }
}

impl RoleRestart {
    /// Back-off before the n-th restart (n ≥ 1) in the window.
    pub fn backoff(&self, n: u32) -> std::time::Duration {
        let shift = n.saturating_sub(1).min(30);
        let ms = self.backoff_initial_ms.saturating_mul(1u64 << shift);
        std::time::Duration::from_millis(ms.min(self.backoff_max_ms))
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SupervisionConfig {
    /// A started role must beat its first heartbeat within this time.
    pub startup_deadline_s: f64,
    /// A running role that misses heartbeats for this long is declared hung, killed and
    /// restarted (it must exceed the longest planning call).
    pub liveness_deadline_s: f64,
    pub route_planner: RoleRestart,
    pub path_planner: RoleRestart,
    pub vehicle_emulator: RoleRestart,
    /// The zenoh bridges of `run --split` (both sides).
    pub bridge: RoleRestart,
}

impl Default for SupervisionConfig {
    fn default() -> Self {
        SupervisionConfig {
            startup_deadline_s: 10.0,
            liveness_deadline_s: 0.25,
            route_planner: RoleRestart::default(),
            path_planner: RoleRestart::default(),
            vehicle_emulator: RoleRestart::default(),
            bridge: RoleRestart::default(),
        }
    }
}

/// Where a mission came from, for error messages.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MissionSource {
    Embedded,
    File(String),
}

impl std::fmt::Display for MissionSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MissionSource::Embedded => write!(f, "<embedded missions/paper.toml>"),
            MissionSource::File(p) => write!(f, "{p}"),
        }
    }
}

impl Mission {
    /// The embedded paper mission. It is validated by the test suite, so parsing cannot fail
    /// at run time unless the binary was built from a broken tree.
    pub fn paper() -> Result<Mission, MissionError> {
        Mission::from_toml_str(PAPER_MISSION_TOML, &MissionSource::Embedded)
    }

    /// Read and statically validate a mission file; `None` gives the embedded default.
    pub fn load(path: Option<&std::path::Path>) -> Result<Mission, MissionError> {
        match path {
            None => Mission::paper(),
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(|source| MissionError::Io {
                    path: p.display().to_string(),
                    source,
                })?;
                let mut m =
                    Mission::from_toml_str(&text, &MissionSource::File(p.display().to_string()))?;
                m.resolve_paths(p.parent().unwrap_or(std::path::Path::new(".")));
                Ok(m)
            }
        }
    }

    /// Files the mission names (the seafloor grid) relative to `base` (the mission file's
    /// folder) made absolute, so the mission means the same wherever it is written next (the
    /// launcher copies it into the run directory for the roles).
    pub fn resolve_paths(&mut self, base: &std::path::Path) {
        if let Some(s) = &mut self.seafloor {
            let grid = std::path::Path::new(&s.grid);
            if grid.is_relative() {
                let joined = base.join(grid);
                let absolute = std::path::absolute(&joined).unwrap_or(joined);
                s.grid = absolute.display().to_string();
            }
        }
    }

    /// Parse (tier 1a: syntax, types, unknown fields) and validate (tier 1b: static checks).
    pub fn from_toml_str(text: &str, source: &MissionSource) -> Result<Mission, MissionError> {
        let deserializer = toml::de::Deserializer::parse(text)
            .map_err(|e| MissionError::from_toml(&e, text, source, None))?;
        let mut mission: Mission = serde_path_to_error::deserialize(deserializer).map_err(|e| {
            let path = e.path().to_string();
            MissionError::from_toml(e.inner(), text, source, Some(path))
        })?;
        mission.provenance = Provenance {
            origin: source.to_string(),
            text: text.into(),
        };
        let errors = mission.validate();
        if errors.is_empty() {
            Ok(mission)
        } else {
            Err(MissionError::invalid(errors, text, source))
        }
    }

    /// The check that needs the vehicle model (its tightest turn is what the model computes,
    /// `vehicle_emulator::remus100::min_turn_radius_m`): a mission must not plan turns tighter
    /// than `model_min_turn_radius_m`. Names the field and its line.
    pub fn check_turn_radius(&self, model_min_turn_radius_m: f64) -> Result<(), MissionError> {
        let r = self.vehicle.min_turn_radius_m;
        if r >= model_min_turn_radius_m || r.is_nan() {
            return Ok(());
        }
        let error = FieldError {
            field: "vehicle.min_turn_radius_m".into(),
            message: format!(
                "the {} model cannot turn tighter than a {model_min_turn_radius_m:.2} m radius (full rudder, as the model computes it); paths planned for {r} m could not be flown",
                self.vehicle.model.as_str()
            ),
            line: None,
            column: None,
        };
        let source = MissionSource::File(self.provenance.origin.clone());
        Err(MissionError::invalid(
            vec![error],
            &self.provenance.text,
            &source,
        ))
    }

    pub fn to_toml_string(&self) -> Result<String, MissionError> {
        toml::to_string(self).map_err(|e| MissionError::Serialize(e.to_string()))
    }

    /// Static cross-field checks. Returns every problem found, each naming its field path, in
    /// file order (one function per section).
    pub fn validate(&self) -> Vec<FieldError> {
        let mut v = Validator::default();
        self.validate_field(&mut v);
        let listed_edges = self.validate_graph(&mut v);
        self.validate_tasks(&mut v, listed_edges.as_ref());
        self.validate_budget(&mut v);
        self.validate_vehicle(&mut v);
        self.validate_obstacles(&mut v);
        self.validate_current(&mut v);
        self.validate_sonar_and_planners(&mut v);
        self.validate_simulation(&mut v);
        self.validate_supervision(&mut v);
        self.validate_replan(&mut v);
        v.errors
    }

    fn validate_field(&self, v: &mut Validator) {
        match &self.field {
            Some(f) => {
                v.positive("field.x_m", f.x_m);
                v.positive("field.y_m", f.y_m);
                v.positive("field.depth_m", f.depth_m);
                v.check("field.x_min_m", f.x_min_m.is_finite(), "must be finite".into());
                v.check("field.y_min_m", f.y_min_m.is_finite(), "must be finite".into());
            }
            None => v.check(
                "field",
                self.graph.waypoints.listed().is_some(),
                "is needed to draw the waypoints (graph.waypoints is a count); give [field] x_m, y_m, depth_m".into(),
            ),
        }
    }

    /// The graph section; returns the listed edges when the file lists them.
    fn validate_graph(&self, v: &mut Validator) -> Option<BTreeSet<(u32, u32)>> {
        let g = &self.graph;
        let n = g.waypoints.count();
        v.check(
            "graph.waypoints",
            (2..=limits::MAX_WAYPOINTS as u32).contains(&n),
            format!(
                "must be in 2..={} (message capacity)",
                limits::MAX_WAYPOINTS
            ),
        );
        crate::world_spec::validate_waypoints(self, v);
        v.waypoint_id("graph.start", g.start, n);
        v.waypoint_id("graph.destination", g.destination, n);
        for (i, m) in self.team.iter().enumerate() {
            v.waypoint_id(&format!("team[{i}].start"), m.start, n);
            v.waypoint_id(&format!("team[{i}].destination"), m.destination, n);
            v.check(
                &format!("team[{i}].destination"),
                m.start != m.destination,
                "must differ from its start".into(),
            );
            if let Some(t) = m.t_available_s {
                v.positive(&format!("team[{i}].t_available_s"), t);
            }
        }
        v.check(
            "graph.destination",
            g.start != g.destination,
            "must differ from graph.start".into(),
        );
        let mut listed_edges: Option<std::collections::BTreeSet<(u32, u32)>> = None;
        match &g.edges {
            EdgeSpec::Complete => {}
            EdgeSpec::Random { density } => v.check(
                "graph.edges.density",
                density.is_finite() && *density > 0.0 && *density <= 1.0,
                "must be in (0, 1]".into(),
            ),
            EdgeSpec::List { pairs } => {
                let mut set = std::collections::BTreeSet::new();
                for (i, [a, b]) in pairs.iter().enumerate() {
                    let path = format!("graph.edges.pairs[{i}]");
                    v.waypoint_id(&path, *a, n);
                    v.waypoint_id(&path, *b, n);
                    v.check(
                        &path,
                        a != b,
                        "an edge must join two different waypoints".into(),
                    );
                    let key = ((*a).min(*b), (*a).max(*b));
                    v.check(&path, set.insert(key), format!("duplicate edge {a}-{b}"));
                }
                v.check(
                    "graph.edges.pairs",
                    !pairs.is_empty(),
                    "needs at least one edge".into(),
                );
                listed_edges = Some(set);
            }
        }
        listed_edges
    }

    fn validate_tasks(&self, v: &mut Validator, listed_edges: Option<&BTreeSet<(u32, u32)>>) {
        let n = self.graph.waypoints.count();
        match &self.tasks {
            TaskSpec::Random {
                count,
                weight_min,
                weight_max,
            } => {
                v.check(
                    "tasks.count",
                    *count as usize <= limits::MAX_TASKS,
                    format!("must be at most {} (message capacity)", limits::MAX_TASKS),
                );
                let max_edges = match listed_edges {
                    Some(set) => set.len() as u64,
                    None => u64::from(n) * u64::from(n.saturating_sub(1)) / 2,
                };
                v.check(
                    "tasks.count",
                    u64::from(*count) <= max_edges,
                    format!("cannot exceed the number of edges ({max_edges})"),
                );
                v.check(
                    "tasks.weight_min",
                    *weight_min >= 1,
                    "must be at least 1".into(),
                );
                v.check(
                    "tasks.weight_max",
                    weight_max >= weight_min,
                    "must be at least tasks.weight_min".into(),
                );
            }
            TaskSpec::List { list } => {
                v.check(
                    "tasks.list",
                    list.len() <= limits::MAX_TASKS,
                    format!("at most {} tasks (message capacity)", limits::MAX_TASKS),
                );
                let mut seen = std::collections::BTreeSet::new();
                for (i, t) in list.iter().enumerate() {
                    let path = format!("tasks.list[{i}]");
                    v.waypoint_id(&format!("{path}.from"), t.from, n);
                    v.waypoint_id(&format!("{path}.to"), t.to, n);
                    v.check(
                        &format!("{path}.to"),
                        t.from != t.to,
                        "a task edge must join two different waypoints".into(),
                    );
                    v.check(
                        &format!("{path}.weight"),
                        t.weight.is_finite() && t.weight > 0.0,
                        "must be a positive finite number".into(),
                    );
                    let key = (t.from.min(t.to), t.from.max(t.to));
                    v.check(
                        &path,
                        seen.insert(key),
                        format!("edge {}-{} carries two tasks", t.from, t.to),
                    );
                    if let Some(set) = listed_edges {
                        v.check(
                            &path,
                            set.contains(&key),
                            format!("task edge {}-{} is not in graph.edges.pairs", t.from, t.to),
                        );
                    }
                }
            }
        }
    }

    fn validate_budget(&self, v: &mut Validator) {
        v.positive("budget.t_available_s", self.budget.t_available_s);
        v.non_negative("budget.reserve_s", self.budget.reserve_s);
        v.check(
            "budget.reserve_s",
            self.budget.reserve_s < self.budget.t_available_s || self.budget.reserve_s.is_nan(),
            "must be less than budget.t_available_s".to_string(),
        );
    }

    fn validate_vehicle(&self, v: &mut Validator) {
        let veh = &self.vehicle;
        v.check(
            "vehicle.speed_mps",
            veh.speed_mps.is_finite() && veh.speed_mps > 0.0 && veh.speed_mps <= 10.0,
            "must be in (0, 10] m/s".into(),
        );
        if veh.model == VehicleModelKind::Remus100 {
            v.check(
                "vehicle.speed_mps",
                veh.speed_mps <= limits::REMUS100_MAX_SPEED_MPS,
                format!(
                    "the remus100 model cannot reach {} m/s (its top speed is {} m/s at full propeller rpm); use model = \"kinematic\" or a lower speed",
                    veh.speed_mps,
                    limits::REMUS100_MAX_SPEED_MPS
                ),
            );
        }
        v.positive("vehicle.min_turn_radius_m", veh.min_turn_radius_m);
        v.check(
            "vehicle.max_pitch_deg",
            veh.max_pitch_deg.is_finite() && veh.max_pitch_deg > 0.0 && veh.max_pitch_deg < 90.0,
            "must be in (0, 90) degrees".into(),
        );
    }

    fn validate_obstacles(&self, v: &mut Validator) {
        let o = &self.obstacles;
        v.check(
            "obstacles",
            o.per_edge() as usize <= limits::MAX_OBSTACLES_PER_EDGE,
            format!(
                "static_per_edge + uncertain_per_edge + moving_per_edge must be at most {}",
                limits::MAX_OBSTACLES_PER_EDGE
            ),
        );
        v.positive("obstacles.radius_min_m", o.radius_min_m);
        v.check(
            "obstacles.radius_max_m",
            o.radius_max_m.is_finite() && o.radius_max_m >= o.radius_min_m,
            "must be at least obstacles.radius_min_m".into(),
        );
        v.non_negative("obstacles.endpoint_clearance_m", o.endpoint_clearance_m);
        v.non_negative(
            "obstacles.uncertain_radius_sigma_m",
            o.uncertain_radius_sigma_m,
        );
        v.non_negative("obstacles.bound_sigmas", o.bound_sigmas);
        v.non_negative("obstacles.moving_radius_sigma_m", o.moving_radius_sigma_m);
        crate::world_spec::validate_world(self, v);
    }

    fn validate_current(&self, v: &mut Validator) {
        for (i, c) in self.current.mean_mps.iter().enumerate() {
            v.check(
                &format!("current.mean_mps[{i}]"),
                c.is_finite(),
                "must be finite".into(),
            );
        }
        let c = self.current.mean_mps;
        let c_norm = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        v.check(
            "current.mean_mps",
            !c_norm.is_finite() || c_norm < 0.5 * self.vehicle.speed_mps,
            format!(
                "a {c_norm:.2} m/s current is too strong for a {} m/s vehicle (at most half its speed)",
                self.vehicle.speed_mps
            ),
        );
        v.non_negative("current.sigma_mps", self.current.sigma_mps);
    }

    fn validate_sonar_and_planners(&self, v: &mut Validator) {
        let s = &self.sonar;
        v.positive("sonar.range_m", s.range_m);
        v.check(
            "sonar.fov_deg",
            s.fov_deg.is_finite() && s.fov_deg > 0.0 && s.fov_deg <= 360.0,
            "must be in (0, 360]".into(),
        );
        v.non_negative("sonar.noise_sigma_m", s.noise_sigma_m);
        v.positive("sonar.period_s", s.period_s);

        v.pso("route_planner", &self.route_planner.pso());
        v.positive(
            "route_planner.priority_bound",
            self.route_planner.priority_bound,
        );
        v.check(
            "route_planner.stall_iterations",
            self.route_planner.stall_iterations <= self.route_planner.iterations,
            "must be at most route_planner.iterations (0 = never stop early)".into(),
        );
        v.pso("path_planner", &self.path_planner.pso());
        let pp = &self.path_planner;
        v.check(
            "path_planner.control_points",
            (1..=limits::MAX_CONTROL_POINTS as u32 - 2).contains(&pp.control_points),
            format!(
                "must be in 1..={} (message capacity, plus the two end points)",
                limits::MAX_CONTROL_POINTS - 2
            ),
        );
        v.positive("path_planner.window_half_width_m", pp.window_half_width_m);
        v.non_negative("path_planner.safety_margin_m", pp.safety_margin_m);
        v.check(
            "path_planner.threads",
            pp.threads <= MAX_PATH_THREADS,
            format!("must be in 0..={MAX_PATH_THREADS} (0 = one per core)"),
        );
        v.check(
            "path_planner.urgent_threads",
            pp.urgent_threads <= MAX_PATH_THREADS,
            format!("must be in 0..={MAX_PATH_THREADS} (0 = one per core)"),
        );
        v.check(
            "path_planner.stall_iterations",
            pp.stall_iterations <= pp.iterations,
            "must be at most path_planner.iterations (0 = never stop early)".into(),
        );
        v.check(
            "path_planner.stall_tolerance",
            pp.stall_tolerance.is_finite() && (0.0..1.0).contains(&pp.stall_tolerance),
            "must be in [0, 1)".into(),
        );
        v.check(
            "path_planner.stall_below",
            pp.stall_below == 0.0 || (pp.stall_below.is_finite() && pp.stall_below > 1.0),
            "must be 0 (no limit) or a cost above 1 (the straight line's)".into(),
        );
        v.check(
            "path_planner.feasible_within",
            pp.feasible_within <= pp.iterations,
            "must be at most path_planner.iterations (0 = never give up early)".into(),
        );
        v.check(
            "path_planner.blocked_stall_tolerance",
            pp.blocked_stall_tolerance.is_finite()
                && (0.0..1.0).contains(&pp.blocked_stall_tolerance),
            "must be in [0, 1) (0 = a blocked swarm never stops early)".into(),
        );
        v.check(
            "path_planner.hold_screen_iterations",
            pp.hold_screen_iterations <= pp.iterations,
            "must be at most path_planner.iterations (0 = screen holds with every iteration)"
                .into(),
        );
        v.check(
            "path_planner.hold_finalists",
            pp.hold_finalists >= 1,
            "must be at least 1 (the holds flown to the end after the screen)".into(),
        );
    }

    fn validate_simulation(&self, v: &mut Validator) {
        let sim = &self.simulation;
        v.check(
            "simulation.dt_s",
            sim.dt_s.is_finite() && sim.dt_s > 0.0 && sim.dt_s <= 5.0,
            "must be in (0, 5] s".into(),
        );
        v.positive("simulation.realtime_factor", sim.realtime_factor);
        v.check(
            "simulation.state_rate_hz",
            sim.state_rate_hz.is_finite()
                && sim.state_rate_hz > 0.0
                && sim.state_rate_hz * sim.dt_s <= 1.0 + 1e-9,
            "must be positive and at most 1 / simulation.dt_s".into(),
        );
        v.positive("simulation.acceptance_radius_m", sim.acceptance_radius_m);
        if let Some(f) = &self.fleet {
            v.check(
                "fleet.launch_s",
                f.launch_s.is_finite()
                    && f.launch_s >= 0.0
                    && f.launch_s < self.budget.t_available_s,
                "must be a finite number >= 0 and below budget.t_available_s".into(),
            );
            v.non_negative("fleet.separation_m", f.separation_m);
            if let Some(e) = f.clock_epoch_unix_s {
                v.positive("fleet.clock_epoch_unix_s", e);
            }
            v.check(
                "fleet.vehicle",
                !f.live || f.number().is_some(),
                "a vehicle flying with its fleet is named v1 .. v64".into(),
            );
            for (i, o) in f.others.iter().enumerate() {
                let ok = o.track.iter().all(|r| r.iter().all(|x| x.is_finite()))
                    && o.track.windows(2).all(|w| w[1][0] > w[0][0]);
                v.check(
                    &format!("fleet.others[{i}].track"),
                    ok,
                    "rows must be finite [t, x, y, z] with increasing t".into(),
                );
            }
        }
        v.check(
            "sonar.period_s",
            self.sonar.period_s >= sim.dt_s,
            "must be at least simulation.dt_s".into(),
        );
    }

    fn validate_supervision(&self, v: &mut Validator) {
        let sup = &self.supervision;
        v.positive("supervision.startup_deadline_s", sup.startup_deadline_s);
        v.positive("supervision.liveness_deadline_s", sup.liveness_deadline_s);
        for (name, r) in [
            ("route_planner", &sup.route_planner),
            ("path_planner", &sup.path_planner),
            ("vehicle_emulator", &sup.vehicle_emulator),
            ("bridge", &sup.bridge),
        ] {
            v.positive(&format!("supervision.{name}.window_s"), r.window_s);
            v.check(
                &format!("supervision.{name}.max_restarts"),
                r.max_restarts <= 1000,
                "must be at most 1000".into(),
            );
            v.check(
                &format!("supervision.{name}.backoff_max_ms"),
                r.backoff_max_ms >= r.backoff_initial_ms,
                "must be at least backoff_initial_ms".into(),
            );
        }
    }

    fn validate_replan(&self, v: &mut Validator) {
        let r = &self.replan;
        v.check(
            "replan.path_time_allowance",
            r.path_time_allowance.is_finite() && (0.0..=1.0).contains(&r.path_time_allowance),
            "must be in [0, 1]".into(),
        );
    }

    /// The seed, with an optional command-line override.
    pub fn with_seed(mut self, seed: Option<u64>) -> Mission {
        if let Some(s) = seed {
            self.simulation.seed = s;
        }
        self
    }
}

#[derive(Default)]
pub(crate) struct Validator {
    errors: Vec<FieldError>,
}

impl Validator {
    pub(crate) fn check(&mut self, field: &str, ok: bool, message: String) {
        if !ok {
            self.errors.push(FieldError {
                field: field.to_string(),
                message,
                line: None,
                column: None,
            });
        }
    }
    pub(crate) fn positive(&mut self, field: &str, x: f64) {
        self.check(
            field,
            x.is_finite() && x > 0.0,
            "must be a positive finite number".into(),
        );
    }
    pub(crate) fn non_negative(&mut self, field: &str, x: f64) {
        self.check(
            field,
            x.is_finite() && x >= 0.0,
            "must be a finite number >= 0".into(),
        );
    }
    pub(crate) fn waypoint_id(&mut self, field: &str, id: u32, n: u32) {
        self.check(
            field,
            (1..=n).contains(&id),
            format!("waypoint id {id} does not exist (ids are 1..={n})"),
        );
    }
    fn pso(&mut self, section: &str, p: &PsoConfig) {
        self.check(
            &format!("{section}.particles"),
            (2..=10_000).contains(&p.particles),
            "must be in 2..=10000".into(),
        );
        self.check(
            &format!("{section}.iterations"),
            (1..=100_000).contains(&p.iterations),
            "must be in 1..=100000".into(),
        );
        self.non_negative(&format!("{section}.c1"), p.c1);
        self.non_negative(&format!("{section}.c2"), p.c2);
        for (name, w) in [
            ("inertia_start", p.inertia_start),
            ("inertia_end", p.inertia_end),
        ] {
            self.check(
                &format!("{section}.{name}"),
                w.is_finite() && (0.0..=1.5).contains(&w),
                "must be in [0, 1.5]".into(),
            );
        }
    }
}

/// Find the byte span of a dotted field path (`a.b[2].c`) in a TOML document.
pub(crate) fn span_of_path(text: &str, path: &str) -> Option<std::ops::Range<usize>> {
    let root = toml::de::DeTable::parse(text).ok()?;
    let mut best = root.span();
    let mut table = root.get_ref();
    let mut value: Option<&toml::de::DeValue> = None;
    for part in path.split('.') {
        let (key, indices) = split_indices(part);
        let entry = match value {
            None => table.get(key)?,
            Some(v) => v.as_table()?.get(key)?,
        };
        best = entry.span();
        let mut cur = entry;
        for idx in indices {
            match cur.get_ref().as_array().and_then(|a| a.get(idx)) {
                Some(next) => {
                    best = next.span();
                    cur = next;
                }
                None => return Some(best),
            }
        }
        value = Some(cur.get_ref());
        if let Some(t) = cur.get_ref().as_table() {
            table = t;
        }
    }
    Some(best)
}

fn split_indices(part: &str) -> (&str, Vec<usize>) {
    let mut it = part.split('[');
    let key = it.next().unwrap_or(part);
    let idx = it
        .filter_map(|s| s.trim_end_matches(']').parse().ok())
        .collect();
    (key, idx)
}

/// Longest prefix of `path` that exists in the document, with its span.
pub(crate) fn locate(text: &str, path: &str) -> Option<(usize, usize)> {
    let mut p = path.to_string();
    loop {
        if let Some(span) = span_of_path(text, &p) {
            return Some(line_col(text, span.start));
        }
        match p.rfind(['.', '[']) {
            Some(i) => p.truncate(i),
            None => return None,
        }
    }
}

/// 1-based line and column of a byte offset.
pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rfind('\n').map_or(offset, |i| offset - i - 1) + 1;
    (line, col)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_mission_parses_and_is_valid() {
        let m = Mission::paper().expect("embedded mission must be valid");
        assert_eq!(m.graph.waypoints, WaypointsSpec::Count(30));
        assert_eq!(m.budget.t_available_s, 9000.0);
        assert_eq!(m.route_planner.particles, 80);
        assert_eq!(m.path_planner.control_points, 6);
        assert!(m.validate().is_empty());
    }

    #[test]
    fn span_lookup_finds_nested_fields() {
        let text = PAPER_MISSION_TOML;
        let (line, _) = locate(text, "graph.start").unwrap();
        assert!(
            text.lines()
                .nth(line - 1)
                .unwrap()
                .trim_start()
                .starts_with("start")
        );
        let (line, _) = locate(text, "current.mean_mps[1]").unwrap();
        assert!(text.lines().nth(line - 1).unwrap().contains("mean_mps"));
    }

    #[test]
    fn inertia_decreases_linearly() {
        let m = Mission::paper().unwrap();
        let p = &m.route_planner.pso();
        assert_eq!(p.inertia(0), p.inertia_start);
        assert!((p.inertia(p.iterations - 1) - p.inertia_end).abs() < 1e-12);
    }

    #[test]
    fn a_swarm_stops_when_its_best_stalls_or_stays_infeasible() {
        let rule = StopRule {
            stall_iterations: 3,
            stall_tolerance: 1e-3,
            stall_below: 0.0,
            feasible_within: 4,
            blocked_stall_tolerance: 0.0,
        };
        // Three iterations after 1.5 the best is 1.2: a 25 % gain, keep going; three
        // iterations after the first 1.2 it is still 1.2 (or 0.05 % lower): stop.
        assert!(!rule.should_stop(&[2.0, 1.5, 1.2, 1.2, 1.2], true));
        assert!(rule.should_stop(&[2.0, 1.5, 1.2, 1.2, 1.2, 1.2], true));
        assert!(rule.should_stop(&[2.0, 1.5, 1.2, 1.2, 1.2, 1.1994], true));
        assert!(!rule.should_stop(&[2.0, 1.5, 1.2, 1.2, 1.2, 1.198], true));
        // Not feasible after 4 iterations: give up, however it improves.
        assert!(!rule.should_stop(&[9.0, 8.0, 7.0, 6.0], false));
        assert!(rule.should_stop(&[9.0, 8.0, 7.0, 6.0, 5.0], false));
        // Only below 1.1: a stalled 1.2 runs on, a stalled 1.05 stops.
        let near_straight = StopRule {
            stall_below: 1.1,
            ..rule
        };
        assert!(!near_straight.should_stop(&[2.0, 1.5, 1.2, 1.2, 1.2, 1.2], true));
        assert!(near_straight.should_stop(&[2.0, 1.5, 1.05, 1.05, 1.05, 1.05], true));
        let paper = StopRule {
            stall_iterations: 0,
            stall_tolerance: 1e-3,
            stall_below: 0.0,
            feasible_within: 0,
            blocked_stall_tolerance: 1e-2,
        };
        assert!(!paper.should_stop(&[1.2; 100], true));
        assert!(!paper.should_stop(&[9.0; 100], false));
    }

    #[test]
    fn a_blocked_swarm_stops_once_its_violation_has_settled() {
        let rule = StopRule {
            stall_iterations: 3,
            stall_tolerance: 1e-3,
            stall_below: 1.02,
            feasible_within: 0,
            blocked_stall_tolerance: 0.03,
        };
        let best = |&(cost, violation): &(f64, f64)| BestSoFar { cost, violation };
        let stops =
            |r: &StopRule, h: &[(f64, f64)], feasible| r.should_stop_over(h, best, feasible);
        // The violation fell 10 % over three iterations: closing, keep going; 1 %: settled.
        let closing = [
            (3.0, 0.2),
            (2.6, 0.15),
            (2.6, 0.15),
            (2.6, 0.15),
            (2.55, 0.135),
        ];
        assert!(!stops(&rule, &closing, false));
        let settled = [
            (3.0, 0.2),
            (2.6, 0.15),
            (2.6, 0.15),
            (2.6, 0.15),
            (2.599, 0.1485),
        ];
        assert!(stops(&rule, &settled, false));
        // A small violation being closed is a tiny share of the cost (the collision step
        // alone is 1): 0.4 % of the cost, but a quarter of the violation. Keep going.
        let small = [(2.1, 0.004), (2.1, 0.004), (2.095, 0.0035), (2.09, 0.003)];
        assert!(!stops(&rule, &small, false));
        // Not before the window is full; a path that only breaks a vehicle limit (violation
        // 0) is not blocked; a tolerance of 0 never stops.
        assert!(!stops(&rule, &settled[..3], false));
        assert!(!stops(&rule, &[(1.6, 0.0); 10], false));
        let never = StopRule {
            blocked_stall_tolerance: 0.0,
            ..rule
        };
        assert!(!stops(&never, &[(2.5, 0.1); 100], false));
        // The clear swarm's rule is unchanged: 0.7 % on a clear path below 1.02 runs on (its
        // tolerance is 0.1 %).
        assert!(!rule.should_stop(&[1.019, 1.019, 1.0185, 1.0183, 1.015, 1.0119], true));
    }

    #[test]
    fn thread_counts_are_bounded_and_zero_means_one_per_core() {
        let mut m = Mission::paper().unwrap();
        assert_eq!(m.path_planner.thread_count(), 1);
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        assert_eq!(m.path_planner.urgent_thread_count(), cores);
        m.path_planner.threads = MAX_PATH_THREADS + 1;
        m.path_planner.urgent_threads = MAX_PATH_THREADS + 1;
        let err = format!("{:?}", m.validate());
        for field in ["path_planner.threads", "path_planner.urgent_threads"] {
            assert!(err.contains(field), "{field} not named in: {err}");
        }
    }

    #[test]
    fn stop_rule_fields_are_validated_against_the_iterations() {
        let mut m = Mission::paper().unwrap();
        m.path_planner.stall_iterations = m.path_planner.iterations + 1;
        m.path_planner.stall_tolerance = -0.1;
        m.path_planner.stall_below = 0.9;
        m.path_planner.feasible_within = m.path_planner.iterations + 1;
        m.path_planner.blocked_stall_tolerance = f64::NAN;
        m.path_planner.hold_screen_iterations = m.path_planner.iterations + 1;
        m.path_planner.hold_finalists = 0;
        let err = format!("{:?}", m.validate());
        for field in [
            "path_planner.stall_iterations",
            "path_planner.stall_tolerance",
            "path_planner.stall_below",
            "path_planner.feasible_within",
            "path_planner.blocked_stall_tolerance",
            "path_planner.hold_screen_iterations",
            "path_planner.hold_finalists",
        ] {
            assert!(err.contains(field), "{field} not named in: {err}");
        }
    }
}
