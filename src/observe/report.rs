//! The mission report: paper Table 1 (A: route-planner calls, B: path-planner calls), the
//! outcome, latency per topic, and `report.json`.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use shared_types::ipc::LatencySummary;
use shared_types::messages::{
    LocalPath, MissionProgress, MissionStatus, PathReason, Route, RouteReason,
};

/// One route-planner call (Table 1 A).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RouteCall {
    pub call_no: u32,
    pub version: u32,
    pub reason: RouteReason,
    pub wp_s: u32,
    pub wp_d: u32,
    pub task_count: u32,
    pub weight: f64,
    pub cost: f64,
    pub cpu_ms: f64,
    pub t_available_s: f64,
    pub t_route_s: f64,
    pub valid: bool,
    pub sequence: Vec<u32>,
    pub sim_time_s: f64,
    /// An upper bound on the weight any route could collect then (a relaxation), when the
    /// solver computed one; the weight is proven optimal, and its gap 1 − weight / bound.
    #[serde(default)]
    pub upper_bound: Option<f64>,
    #[serde(default)]
    pub proven: bool,
    #[serde(default)]
    pub gap: Option<f64>,
}

/// One path-planner call (Table 1 B).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathCall {
    pub call_no: u32,
    /// Route version ("Route-k").
    pub route_id: u32,
    /// Call number within that route.
    pub call_in_route: u32,
    pub edge: String,
    pub edge_index: u32,
    pub path_id: u32,
    pub reason: PathReason,
    pub violation: f64,
    pub cost: f64,
    pub cpu_ms: f64,
    pub t_path_s: f64,
    /// Loiter before the curve (part of `t_path_s`); 0 = none.
    #[serde(default)]
    pub hold_s: f64,
    pub t_expected_s: f64,
    /// Mission time left when the path was planned.
    pub t_available_s: f64,
    /// Mission time left after the edge, as the paper's Table 1 B prints T_available: the
    /// budget less the planned departure and T_path (9000 − 1476 = 7524 after edge 1-23).
    #[serde(default)]
    pub t_available_after_s: f64,
    /// T_path > T_expected (the paper's re-plan flag).
    pub replan_flag: bool,
    /// The paper's PP flag: T_path fits T_expected, so the edge is flown without re-planning.
    #[serde(default)]
    pub pp_flag: bool,
    pub feasible: bool,
    pub sim_time_s: f64,
}

/// One waypoint reached.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WaypointEvent {
    pub waypoint: u32,
    pub sim_time_s: f64,
    pub edge_actual_s: f64,
    pub edge_t_path_s: f64,
    pub edge_t_expected_s: f64,
    pub t_available_s: f64,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Report {
    pub run_id: String,
    pub seed: u64,
    pub mission: String,
    pub mode: String,
    pub success: bool,
    pub status: Option<MissionStatus>,
    pub collisions: u32,
    /// `collisions` by what was hit: "obstacle", "seafloor" (grounding), "keep_out".
    #[serde(default)]
    pub collisions_by_kind: BTreeMap<String, u32>,
    pub route_calls: Vec<RouteCall>,
    pub path_calls: Vec<PathCall>,
    pub waypoints: Vec<WaypointEvent>,
    pub final_route: Vec<u32>,
    pub total_weight: f64,
    pub collected_tasks: Vec<(u32, u32)>,
    pub mission_time_s: f64,
    pub t_available_s: f64,
    pub t_remaining_s: f64,
    pub replans: u32,
    pub replan_reasons: BTreeMap<String, u32>,
    pub latency: BTreeMap<String, LatencySummary>,
    /// Rejected messages, merged over every subscriber: message type → kind → count.
    pub rejected: BTreeMap<String, BTreeMap<String, u64>>,
    pub restarts: BTreeMap<String, u32>,
    pub faults: Vec<serde_json::Value>,
    pub wall_s: f64,
    /// Where `wall_s` went, seconds, in order: `setup` (the launcher's own, until the roles
    /// are spawned), `start` (until the emulator's first progress), `mission` (until the
    /// mission is over), `stop` (until every role has exited), `report` (writing the results).
    #[serde(default)]
    pub wall_phases_s: BTreeMap<String, f64>,
    /// CPU time (user + system) per process, seconds: the launcher and every role (summed
    /// over a role's restarts).
    #[serde(default)]
    pub cpu_s: BTreeMap<String, f64>,
    /// CPU of all planning calls (route and path), seconds: what `wall_s` is judged against.
    #[serde(default)]
    pub planning_cpu_s: f64,
    /// How the moving obstacles' predicted bounds covered their truth (`vehicle_emulator::
    /// world::Coverage`).
    #[serde(default)]
    pub prediction: Prediction,
    /// The live Foxglove view (`run --live`): where it served, what it sent and dropped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub live: Option<crate::observe::live::LiveSummary>,
}

/// Moving-obstacle prediction against the truth, over every (obstacle, sonar period).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    pub pairs: u64,
    /// The true obstacle lay inside the bound the planner plans against.
    pub in_bound: u64,
    /// Its centre lay within 3σ of the prediction on each horizontal axis.
    pub within_3_sigma: u64,
}

/// Builds the report from the messages the launcher sees.
#[derive(Debug, Default)]
pub struct Recorder {
    pub report: Report,
    last_version: u32,
    calls_per_route: BTreeMap<u32, u32>,
    seen_paths: std::collections::BTreeSet<(u32, u32, u32)>,
    pub last_progress: Option<MissionProgress>,
    pub route_len: usize,
    budget: f64,
}

pub fn reason_name(r: RouteReason) -> &'static str {
    match r {
        RouteReason::Initial => "initial",
        RouteReason::Continue => "continue",
        RouteReason::SlowPath => "slow_path",
        RouteReason::EdgeOverrun => "edge_overrun",
        RouteReason::EdgeInfeasible => "edge_infeasible",
        RouteReason::Finished => "finished",
        RouteReason::BestEffort => "best_effort",
        RouteReason::MidEdge => "mid_edge",
        RouteReason::Reassigned => "reassigned",
    }
}

impl Recorder {
    pub fn new(run_id: &str, seed: u64, mission: &str, mode: &str, budget: f64) -> Recorder {
        Recorder {
            report: Report {
                run_id: run_id.into(),
                seed,
                mission: mission.into(),
                mode: mode.into(),
                t_available_s: budget,
                ..Default::default()
            },
            budget,
            ..Default::default()
        }
    }

    /// The progress line of the last route call (as `run` and `monitor` print it).
    pub fn route_line(&self) -> Option<String> {
        let c = self.report.route_calls.last()?;
        Some(format!(
            "[t={:>7.1} s] route v{} ({:?}): {} tasks, weight {}, T_route {:.0} of {:.0} s: {}",
            c.sim_time_s,
            c.version,
            c.reason,
            c.task_count,
            c.weight,
            c.t_route_s,
            c.t_available_s,
            c.sequence
                .iter()
                .map(|w| w.to_string())
                .collect::<Vec<_>>()
                .join("-")
        ))
    }

    /// The progress line of a waypoint reached.
    pub fn waypoint_line(&self, p: &MissionProgress) -> String {
        format!(
            "[t={:>7.1} s] waypoint {} reached ({} edges flown), T_available left {:.1} s, weight {}, re-plans {}",
            p.elapsed_s,
            p.current_waypoint,
            p.edges_done,
            p.t_available_s,
            p.collected_weight,
            self.report.replans
        )
    }

    /// A Route message; returns true when it is a new route-planner call.
    pub fn on_route(&mut self, r: &Route) -> bool {
        if r.version <= self.last_version {
            return false;
        }
        self.last_version = r.version;
        let reason = r.route_reason().unwrap_or(RouteReason::Initial);
        let seq = r.waypoints.as_slice().to_vec();
        self.route_len = seq.len();
        if reason.is_replan() {
            self.report.replans += 1;
            *self
                .report
                .replan_reasons
                .entry(reason_name(reason).into())
                .or_insert(0) += 1;
        }
        self.report.route_calls.push(RouteCall {
            call_no: r.call_no,
            version: r.version,
            reason,
            wp_s: seq.first().copied().unwrap_or(0),
            wp_d: seq.last().copied().unwrap_or(0),
            task_count: r.task_count,
            weight: r.weight,
            cost: r.cost,
            cpu_ms: r.cpu_ms,
            t_available_s: r.t_available_s,
            t_route_s: r.t_route_s,
            valid: r.feasible == 1,
            sequence: seq,
            sim_time_s: r.header.sim_time_s,
            upper_bound: (r.upper_bound >= 0.0).then_some(r.upper_bound),
            proven: r.proven == 1,
            gap: (r.upper_bound >= 0.0).then(|| {
                if r.proven == 1 || r.upper_bound <= 0.0 {
                    0.0
                } else {
                    (1.0 - r.weight / r.upper_bound).max(0.0)
                }
            }),
        });
        true
    }

    /// A LocalPath message; returns true when it is a new path-planner call (a restarted
    /// path planner sends its paths again).
    pub fn on_path(&mut self, p: &LocalPath) -> bool {
        let key = (p.route_version, p.edge_index, p.path_id);
        if !self.seen_paths.insert(key) {
            return false;
        }
        let n = self.calls_per_route.entry(p.route_version).or_insert(0);
        *n += 1;
        let sim = p.header.sim_time_s;
        self.report.path_calls.push(PathCall {
            call_no: p.call_no,
            route_id: p.route_version,
            call_in_route: *n,
            edge: format!("{}-{}", p.from, p.to),
            edge_index: p.edge_index,
            path_id: p.path_id,
            reason: if p.reason == 1 {
                PathReason::ObstacleChange
            } else {
                PathReason::Initial
            },
            violation: p.violation,
            cost: p.cost,
            cpu_ms: p.cpu_ms,
            t_path_s: p.t_path_s,
            hold_s: p.hold_s,
            t_expected_s: p.t_expected_s,
            t_available_s: self.budget - sim,
            t_available_after_s: self.budget - p.depart_time_s - p.t_path_s,
            replan_flag: p.t_path_s > p.t_expected_s,
            pp_flag: p.t_path_s <= p.t_expected_s,
            feasible: p.feasible == 1,
            sim_time_s: sim,
        });
        true
    }

    pub fn on_progress(&mut self, p: &MissionProgress) {
        if p.edges_done > 0
            && self
                .report
                .waypoints
                .last()
                .is_none_or(|w| w.sim_time_s < p.elapsed_s || w.waypoint != p.current_waypoint)
            && self.report.waypoints.len() < p.edges_done as usize
        {
            self.report.waypoints.push(WaypointEvent {
                waypoint: p.current_waypoint,
                sim_time_s: p.elapsed_s,
                edge_actual_s: p.edge_actual_s,
                edge_t_path_s: p.edge_t_path_s,
                edge_t_expected_s: p.edge_t_expected_s,
                t_available_s: p.t_available_s,
            });
        }
        self.last_progress = Some(*p);
        let r = &mut self.report;
        r.final_route = p.visited.as_slice().to_vec();
        r.total_weight = p.collected_weight;
        r.collected_tasks = p
            .collected_tasks
            .as_slice()
            .iter()
            .map(|[a, b]| (*a, *b))
            .collect();
        r.mission_time_s = p.elapsed_s;
        r.t_remaining_s = p.t_available_s;
        r.collisions = p.collisions;
        let (floor, zones, others) = (
            p.collisions_seafloor,
            p.collisions_keep_out,
            p.collisions_vehicle,
        );
        r.collisions_by_kind = [
            (
                "obstacle",
                p.collisions.saturating_sub(floor + zones + others),
            ),
            ("seafloor", floor),
            ("keep_out", zones),
            ("vehicle", others),
        ]
        .into_iter()
        .map(|(k, n)| (k.to_string(), n))
        .collect();
        r.status = p.mission_status();
        r.success = r.status == Some(MissionStatus::Succeeded);
    }

    pub fn is_over(&self) -> bool {
        self.report.status.is_some_and(|s| s.is_final())
    }
}

impl Report {
    /// Paper Table 1 as text.
    pub fn table(&self) -> String {
        let mut s = String::new();
        s.push_str("Table 1 (A): global route planner\n");
        s.push_str(&format!(
            "{:>4} {:>5} {:>5} {:>5} {:>7} {:>9} {:>9} {:>9} {:>9} {:>6} {:>6}  {:<15} sequence\n",
            "call",
            "WP_S",
            "WP_D",
            "tasks",
            "weight",
            "cost",
            "CPU ms",
            "T_avail",
            "T_route",
            "valid",
            "gap",
            "reason"
        ));
        for c in &self.route_calls {
            s.push_str(&format!(
                "{:>4} {:>5} {:>5} {:>5} {:>7.1} {:>9.4} {:>9.2} {:>9.1} {:>9.1} {:>6} {:>6}  {:<15} {}\n",
                c.call_no,
                c.wp_s,
                c.wp_d,
                c.task_count,
                c.weight,
                c.cost,
                c.cpu_ms,
                c.t_available_s,
                c.t_route_s,
                if c.valid { "yes" } else { "NO" },
                c.gap.map_or("-".to_string(), |g| format!("{:.1}%", 100.0 * g)),
                reason_name(c.reason),
                c.sequence.iter().map(|w| w.to_string()).collect::<Vec<_>>().join("-"),
            ));
        }
        s.push_str("\nTable 1 (B): local path planner\n");
        s.push_str(&format!(
            "{:>8} {:>4} {:>7} {:>4} {:>10} {:>8} {:>8} {:>8} {:>6} {:>10} {:>9} {:>9} {:>3} {:>7}  {}\n",
            "route",
            "call",
            "edge",
            "id",
            "violation",
            "cost",
            "CPU ms",
            "T_path",
            "hold",
            "T_expected",
            "T_avail",
            "T_after",
            "PP",
            "replan",
            "reason"
        ));
        for c in &self.path_calls {
            s.push_str(&format!(
                "{:>8} {:>4} {:>7} {:>4} {:>10.5} {:>8.4} {:>8.2} {:>8.1} {:>6.0} {:>10.1} {:>9.1} {:>9.1} {:>3} {:>7}  {}\n",
                format!("Route-{}", c.route_id),
                c.call_in_route,
                c.edge,
                c.path_id,
                c.violation,
                c.cost,
                c.cpu_ms,
                c.t_path_s,
                c.hold_s,
                c.t_expected_s,
                c.t_available_s,
                c.t_available_after_s,
                u8::from(c.pp_flag),
                u8::from(c.replan_flag),
                match c.reason {
                    PathReason::Initial => "initial",
                    PathReason::ObstacleChange => "obstacle change",
                },
            ));
        }
        s.push_str(&format!(
            "\nfinal route {}\ntotal weight {}, mission time {:.1} s of {:.1} s, remaining {:.1} s, {} re-plans, {} collisions: {}\n",
            self.final_route.iter().map(|w| w.to_string()).collect::<Vec<_>>().join("-"),
            self.total_weight,
            self.mission_time_s,
            self.t_available_s,
            self.t_remaining_s,
            self.replans,
            self.collisions,
            match self.status {
                Some(MissionStatus::Succeeded) => "SUCCESS",
                Some(MissionStatus::FailedTime) => "FAILED (ran out of time)",
                Some(MissionStatus::FailedCollision) => "FAILED (collision)",
                Some(MissionStatus::Aborted) => "ABORTED",
                Some(MissionStatus::Lost) => "LOST (vehicle lost)",
                Some(MissionStatus::Running) | None => "INCOMPLETE",
            }
        ));
        s
    }
}
