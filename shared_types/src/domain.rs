//! Rich Rust types the algorithms work with, and their conversions to and from the
//! fixed-capacity IPC payloads of [`crate::messages`].
//!
//! Writing into a payload fails with [`MessageError::OverCapacity`] rather than truncating;
//! reading from a payload first runs `validate()`.

use serde::{Deserialize, Serialize};

use crate::error::MessageError;
use crate::messages::{
    IdRange, LocalPath, Message, MissionProgress, ObstacleObs, ObstacleSnapshot, PathSample, Route,
};
use crate::mission::RouteSolver;
use crate::obstacle::{ObstacleKind, ObstacleSpec};

/// A route plan from the outer layer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RoutePlan {
    pub solver: RouteSolver,
    /// Waypoint ids, current waypoint first, destination last.
    pub waypoints: Vec<u32>,
    /// T_expected of each edge.
    pub edge_expected_s: Vec<f64>,
    pub weight: f64,
    pub t_route_s: f64,
    pub t_available_s: f64,
    pub cost: f64,
    pub cpu_ms: f64,
    pub feasible: bool,
    /// Tasks (not yet collected) the route traverses.
    pub task_count: u32,
    /// An upper bound on the weight any route could collect here (a relaxation); `None`
    /// where the solver computed none.
    pub upper_bound: Option<f64>,
    /// The weight is proven the most any route can collect.
    pub proven: bool,
}

impl RoutePlan {
    /// 1 − weight / upper bound: how far the route may be from the optimum (0 when proven).
    pub fn gap(&self) -> Option<f64> {
        self.upper_bound.map(|ub| {
            if self.proven || ub <= 0.0 {
                0.0
            } else {
                (1.0 - self.weight / ub).max(0.0)
            }
        })
    }
}

impl Route {
    /// Fill the payload's plan fields from `plan` (header, version and reason stay as set).
    pub fn write_plan(&mut self, plan: &RoutePlan) -> Result<(), MessageError> {
        self.waypoints
            .set(&plan.waypoints, Route::NAME, "waypoints")?;
        self.edge_expected_s
            .set(&plan.edge_expected_s, Route::NAME, "edge_expected_s")?;
        self.solver = match plan.solver {
            RouteSolver::Pso => 1,
            RouteSolver::Exact => 2,
        };
        self.feasible = u32::from(plan.feasible);
        self.task_count = plan.task_count;
        self.weight = plan.weight;
        self.t_route_s = plan.t_route_s;
        self.t_available_s = plan.t_available_s;
        self.cost = plan.cost;
        self.cpu_ms = plan.cpu_ms;
        self.upper_bound = plan.upper_bound.unwrap_or(-1.0);
        self.proven = u32::from(plan.proven);
        Ok(())
    }

    /// Validate and convert.
    pub fn to_plan(&self, ids: &IdRange) -> Result<RoutePlan, MessageError> {
        self.validate(ids)?;
        Ok(RoutePlan {
            solver: if self.solver == 2 {
                RouteSolver::Exact
            } else {
                RouteSolver::Pso
            },
            waypoints: self.waypoints.as_slice().to_vec(),
            edge_expected_s: self.edge_expected_s.as_slice().to_vec(),
            weight: self.weight,
            t_route_s: self.t_route_s,
            t_available_s: self.t_available_s,
            cost: self.cost,
            cpu_ms: self.cpu_ms,
            feasible: self.feasible == 1,
            task_count: self.task_count,
            upper_bound: (self.upper_bound >= 0.0).then_some(self.upper_bound),
            proven: self.proven == 1,
        })
    }
}

/// A local path from the inner layer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathPlan {
    pub from: u32,
    pub to: u32,
    /// All B-spline control points, end points included.
    pub control_points: Vec<[f64; 3]>,
    /// (absolute sim time, position).
    pub samples: Vec<(f64, [f64; 3])>,
    pub depart_time_s: f64,
    pub t_path_s: f64,
    pub violation: f64,
    pub cost: f64,
    pub cpu_ms: f64,
    pub feasible: bool,
    /// Loiter before the curve (s), part of `t_path_s` and of `samples`.
    #[serde(default)]
    pub hold_s: f64,
}

impl PathPlan {
    /// The samples of the loiter that precedes the curve, its last one (where the curve
    /// starts) included; empty without a hold.
    pub fn loiter_samples(&self) -> &[(f64, [f64; 3])] {
        if self.hold_s <= 0.0 {
            return &[];
        }
        let leave = self.depart_time_s + self.hold_s + 1e-9;
        let n = self.samples.iter().take_while(|s| s.0 <= leave).count();
        &self.samples[..n]
    }
}

impl LocalPath {
    pub fn write_plan(&mut self, plan: &PathPlan) -> Result<(), MessageError> {
        self.control_points
            .set(&plan.control_points, LocalPath::NAME, "control_points")?;
        let samples: Vec<PathSample> = plan
            .samples
            .iter()
            .map(|(t, p)| PathSample { t: *t, pos: *p })
            .collect();
        self.samples.set(&samples, LocalPath::NAME, "samples")?;
        self.from = plan.from;
        self.to = plan.to;
        self.depart_time_s = plan.depart_time_s;
        self.t_path_s = plan.t_path_s;
        self.violation = plan.violation;
        self.cost = plan.cost;
        self.cpu_ms = plan.cpu_ms;
        self.feasible = u32::from(plan.feasible);
        self.hold_s = plan.hold_s;
        Ok(())
    }

    pub fn to_plan(&self, ids: &IdRange) -> Result<PathPlan, MessageError> {
        self.validate(ids)?;
        Ok(PathPlan {
            from: self.from,
            to: self.to,
            control_points: self.control_points.as_slice().to_vec(),
            samples: self
                .samples
                .as_slice()
                .iter()
                .map(|s| (s.t, s.pos))
                .collect(),
            depart_time_s: self.depart_time_s,
            t_path_s: self.t_path_s,
            violation: self.violation,
            cost: self.cost,
            cpu_ms: self.cpu_ms,
            feasible: self.feasible == 1,
            hold_s: self.hold_s,
        })
    }
}

/// What the vehicle knows about one obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObstacleEstimate {
    pub id: u32,
    pub kind: ObstacleKind,
    /// True when the estimate comes from a sonar measurement rather than the map.
    pub sensed: bool,
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    /// Radius to plan against (bound for uncertain obstacles).
    pub radius: f64,
    /// Position σ at `observed_at_s`.
    pub sigma_m: f64,
    /// σ growth per √s of prediction horizon (random-walk drift).
    pub sigma_growth: f64,
    pub observed_at_s: f64,
    /// From when until when it is there: [`ALWAYS`] for an obstacle of the sea; one stretch
    /// of a vehicle's planned path, flown at constant velocity from `position` at
    /// `observed_at_s`, is there only while that vehicle flies it.
    pub window_s: [f64; 2],
}

/// The window of an obstacle there at any time.
pub const ALWAYS: [f64; 2] = [f64::MIN, f64::MAX];

impl ObstacleEstimate {
    /// Whether it is there at `t` (see [`ObstacleEstimate::window_s`]).
    pub fn present_at(&self, t: f64) -> bool {
        self.window_s[0] <= t && t <= self.window_s[1]
    }

    /// The a-priori estimate of a scenario obstacle whose edge became active at `t0`;
    /// `sigma_growth` from [`crate::obstacle::drift_sigma_growth`].
    pub fn from_spec(spec: &ObstacleSpec, t0: f64, sigma_growth: f64) -> ObstacleEstimate {
        ObstacleEstimate {
            id: spec.id,
            kind: spec.kind,
            sensed: false,
            position: spec.center,
            velocity: spec.velocity,
            radius: spec.radius_bound,
            sigma_m: 0.0,
            sigma_growth: if spec.kind == ObstacleKind::Moving {
                sigma_growth
            } else {
                0.0
            },
            observed_at_s: t0,
            window_s: ALWAYS,
        }
    }

    fn to_obs(self) -> ObstacleObs {
        ObstacleObs {
            id: self.id,
            kind: u32::from(self.kind.code()),
            source: u32::from(self.sensed),
            _pad: 0,
            position: self.position,
            velocity: self.velocity,
            radius: self.radius,
            sigma_m: self.sigma_m,
            sigma_growth: self.sigma_growth,
            observed_at_s: self.observed_at_s,
            window_s: self.window_s,
        }
    }

    fn from_obs(o: &ObstacleObs) -> Option<ObstacleEstimate> {
        Some(ObstacleEstimate {
            id: o.id,
            kind: o.obstacle_kind()?,
            sensed: o.source == 1,
            position: o.position,
            velocity: o.velocity,
            radius: o.radius,
            sigma_m: o.sigma_m,
            sigma_growth: o.sigma_growth,
            observed_at_s: o.observed_at_s,
            window_s: o.window_s,
        })
    }
}

impl ObstacleSnapshot {
    pub fn write_estimates(&mut self, obs: &[ObstacleEstimate]) -> Result<(), MessageError> {
        let v: Vec<ObstacleObs> = obs.iter().map(|o| o.to_obs()).collect();
        self.obstacles.set(&v, ObstacleSnapshot::NAME, "obstacles")
    }

    pub fn to_estimates(&self, ids: &IdRange) -> Result<Vec<ObstacleEstimate>, MessageError> {
        self.validate(ids)?;
        // validate() checked every kind code, so from_obs cannot fail here; filter anyway.
        Ok(self
            .obstacles
            .as_slice()
            .iter()
            .filter_map(ObstacleEstimate::from_obs)
            .collect())
    }
}

/// Mission progress as the planners use it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProgressReport {
    pub current_waypoint: u32,
    pub previous_waypoint: Option<u32>,
    pub visited: Vec<u32>,
    pub collected_tasks: Vec<(u32, u32)>,
    pub t_available_s: f64,
    pub elapsed_s: f64,
    pub edge_actual_s: f64,
    pub edge_t_path_s: f64,
    pub edge_t_expected_s: f64,
    pub collected_weight: f64,
    /// 0 at a waypoint; k ≥ 1: the k-th mid-edge re-route request on the edge being flown.
    pub mid_edge: u32,
    /// The vehicle's position.
    pub position: [f64; 3],
}

impl MissionProgress {
    pub fn write_report(&mut self, r: &ProgressReport) -> Result<(), MessageError> {
        self.visited
            .set(&r.visited, MissionProgress::NAME, "visited")?;
        let tasks: Vec<[u32; 2]> = r.collected_tasks.iter().map(|&(a, b)| [a, b]).collect();
        self.collected_tasks
            .set(&tasks, MissionProgress::NAME, "collected_tasks")?;
        self.current_waypoint = r.current_waypoint;
        self.previous_waypoint = r.previous_waypoint.unwrap_or(0);
        self.t_available_s = r.t_available_s;
        self.elapsed_s = r.elapsed_s;
        self.edge_actual_s = r.edge_actual_s;
        self.edge_t_path_s = r.edge_t_path_s;
        self.edge_t_expected_s = r.edge_t_expected_s;
        self.collected_weight = r.collected_weight;
        self.mid_edge = r.mid_edge;
        self.position = r.position;
        Ok(())
    }

    pub fn to_report(&self, ids: &IdRange) -> Result<ProgressReport, MessageError> {
        self.validate(ids)?;
        Ok(ProgressReport {
            current_waypoint: self.current_waypoint,
            previous_waypoint: (self.previous_waypoint != 0).then_some(self.previous_waypoint),
            visited: self.visited.as_slice().to_vec(),
            collected_tasks: self
                .collected_tasks
                .as_slice()
                .iter()
                .map(|[a, b]| (*a, *b))
                .collect(),
            t_available_s: self.t_available_s,
            elapsed_s: self.elapsed_s,
            edge_actual_s: self.edge_actual_s,
            edge_t_path_s: self.edge_t_path_s,
            edge_t_expected_s: self.edge_t_expected_s,
            collected_weight: self.collected_weight,
            mid_edge: self.mid_edge,
            position: self.position,
        })
    }
}
