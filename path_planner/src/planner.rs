//! The path planner's API: PSO over B-spline control points (paper §3.1, Fig. 2).
//!
//! Each particle holds the n interior control points as (along, cross, depth) triples in
//! the edge's frame, initialised uniformly in the eq. 8 window; the curve's end points are
//! the edge's start and end. Particle 0 starts on the straight segment (a clear straight line
//! is then found at once). When the best path still collides or breaks the vehicle limits,
//! the call is repeated (at most [`MAX_ATTEMPTS`] times) with a fresh stream: in a window
//! 2.25× wider, then 1.5× wider. When the best path is still blocked by a moving obstacle
//! (only timing can help), holds of [`HOLD_LAPS`] loiter laps before the curve are tried,
//! each screened briefly, the best flown on (not in the paper, see docs/ARCHITECTURE.md);
//! an edge too steep for the pitch limit gets a climbing or diving helix over its start
//! first. A path that is still infeasible is returned flagged, so the route planner can drop
//! the edge. A re-plan of an edge planned before starts from the earlier curve
//! ([`PathRequest::warm_start`]), and keeps it without a search while it is clear and within
//! the stall rule's bound.

use shared_types::domain::{ObstacleEstimate, PathPlan};
use shared_types::limits::MAX_PATH_SAMPLES;
use shared_types::mission::{BestSoFar, PsoConfig, StopRule};
use shared_types::obstacle::drift_sigma_growth;
use shared_types::pso::Swarm;
use shared_types::rng::{Stream, stream};
use shared_types::{Mission, Scenario};

use crate::bspline::{BSpline, P3};
use crate::cost::{Breakdown, CostParams, PathCost, Scratch};
use shared_types::motion::{ground_speed, straight_time};

use crate::limits::WorldLimits;
use crate::loiter::{LOITER_RADIUS_M, Loiter, helix, is_clear as loiter_is_clear, loiter};
use crate::model::{EdgeFrame, PlannedObstacle, norm, sub};
use crate::parallel::SwarmCost;
use shared_types::clock::thread_cpu_ns;
use shared_types::obstacle::ObstacleKind;
use shared_types::rng::Rng;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// Widening steps of the eq. 8 window (1.5× each); each step has its own random stream.
const WINDOW_STEPS: u32 = 3;
/// The steps the attempts of a call use, in order, while the best path still collides or
/// breaks the vehicle limits: the paper's window, the widest (where a hold or a helix
/// starts), then the middle one. Of the 25 calls of `bench path --edges 3000` whose first
/// attempt failed, the widest cleared 3 and the middle one 1 (the other 21 held); the middle
/// one last still clears edges both others leave blocked (batch seed 326, whose mission
/// failed without it). docs/ARCHITECTURE.md, "Planner speed".
const ATTEMPT_STEPS: [u32; 3] = [0, WINDOW_STEPS - 1, 1];
pub const MAX_ATTEMPTS: u32 = ATTEMPT_STEPS.len() as u32;
/// Holds tried, in loiter laps, when every path found conflicts with a moving obstacle: the
/// first hold after which a clear curve exists is flown ([`crate::loiter`]). A lap of the
/// 50 m circle takes ≈ 105 s at 3 m/s, so the longest hold is ≈ 14 min.
pub const HOLD_LAPS: [u32; 5] = [1, 2, 3, 5, 8];
/// Arrival times screened per hold, over one to two straight-line times.
const ARRIVAL_SCREEN_STEPS: usize = 32;
/// Share of the pitch limit a helix and the curve after it are planned to use.
const HELIX_PITCH_SHARE: f64 = 0.5;
/// Samples kept for the curve after a loiter (≤ 20 m apart up to 1.3 km of curve).
const MIN_CURVE_SAMPLES: usize = 64;
/// Whether a loiter leaves room in the message for the curve's samples after it.
fn leaves_room(l: &Loiter) -> bool {
    MAX_PATH_SAMPLES.saturating_sub(l.samples.len()) >= MIN_CURVE_SAMPLES
}

/// Spacing of the published time-stamped samples (coarser only on very long edges, to fit
/// the message capacity).
pub const SAMPLE_SPACING_M: f64 = 20.0;

/// One planning call's inputs.
#[derive(Debug, Clone)]
pub struct PathRequest {
    pub from: u32,
    pub to: u32,
    pub start: P3,
    pub end: P3,
    /// Simulation time at which the vehicle leaves `start`.
    pub depart_time_s: f64,
    pub obstacles: Vec<ObstacleEstimate>,
    /// Stream keys: (route version, edge index, path id) make a call reproducible.
    pub keys: [u64; 3],
    /// Longest path time (s) a plan with a hold may take: holding past what the mission can
    /// afford only trades a predicted collision for a certain failure. `f64::INFINITY` =
    /// no limit.
    pub hold_budget_s: f64,
    /// An earlier curve of this edge (all its control points, `start` to `end`). Kept as it
    /// is when, flown from this departure, it is still clear and a swarm would stop on it at
    /// once (within the stall rule's bound); otherwise every swarm of the call gets it as one
    /// particle, so a re-plan starts from what was planned before (and ends no worse while
    /// that curve is clear). `None`: a cold start.
    pub warm_start: Option<Vec<P3>>,
}

/// A request names a waypoint the scenario does not have, or an edge from a waypoint to itself.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EdgeError {
    #[error("waypoint {0} does not exist")]
    UnknownWaypoint(u32),
    #[error("an edge needs two different waypoints, got {0} twice")]
    SameWaypoint(u32),
}

impl PathRequest {
    /// The one way to ask for edge `from` → `to` (the path planner's process, `plan-path` and
    /// `bench path`): leaving `start` (the waypoint `from` when `None`, a mid-edge position
    /// otherwise) at `depart_time_s`, among `obstacles`. A hold may use what is left of the
    /// budget once the vehicle could still fly home straight from `to` (as expected, with the
    /// allowance): the router then drops tasks to make room, and losing tasks beats a collision.
    #[allow(clippy::too_many_arguments)]
    pub fn for_edge(
        mission: &Mission,
        scenario: &Scenario,
        from: u32,
        to: u32,
        start: Option<P3>,
        depart_time_s: f64,
        obstacles: Vec<ObstacleEstimate>,
        keys: [u64; 3],
    ) -> Result<PathRequest, EdgeError> {
        if from == to {
            return Err(EdgeError::SameWaypoint(from));
        }
        let wp = |id: u32| {
            scenario
                .waypoint(id)
                .map(|w| w.pos())
                .ok_or(EdgeError::UnknownWaypoint(id))
        };
        let start = match start {
            Some(p) => p,
            None => wp(from)?,
        };
        let end = wp(to)?;
        let home = wp(scenario.destination)?;
        let home_s = straight_time(
            mission.vehicle.speed_mps,
            mission.current.mean_mps,
            end,
            home,
        ) * (1.0 + mission.replan.path_time_allowance);
        Ok(PathRequest {
            from,
            to,
            start,
            end,
            depart_time_s,
            obstacles,
            keys,
            hold_budget_s: scenario.t_available_s - depart_time_s - home_s,
            warm_start: None,
        })
    }

    /// What the map says of edge `a`–`b`'s obstacles (no sonar yet): its generated ones,
    /// predicted from `t0` (they appear when the vehicle sets off along it), and the charted
    /// ones that can reach its corridor (in the water since t = 0).
    pub fn apriori_obstacles(
        mission: &Mission,
        scenario: &Scenario,
        a: u32,
        b: u32,
        t0: f64,
    ) -> Vec<ObstacleEstimate> {
        let growth = drift_sigma_growth(mission.current.sigma_mps, mission.simulation.dt_s);
        let mut out: Vec<ObstacleEstimate> = scenario
            .edge_obstacles(mission, a, b)
            .iter()
            .map(|s| ObstacleEstimate::from_spec(s, t0, growth))
            .collect();
        out.extend(Self::charted_obstacles(mission, scenario, a, b));
        out
    }

    /// The charted obstacles that can reach edge `a`–`b`'s widest window during the mission:
    /// static and uncertain ones within the window's reach of the segment, every moving one
    /// that could drift there within the mission's time.
    pub fn charted_obstacles(
        mission: &Mission,
        scenario: &Scenario,
        a: u32,
        b: u32,
    ) -> Vec<ObstacleEstimate> {
        let world = &scenario.world.obstacles;
        let (Some(pa), Some(pb)) = (scenario.waypoint(a), scenario.waypoint(b)) else {
            return Vec::new();
        };
        if world.is_empty() {
            return Vec::new();
        }
        let growth = drift_sigma_growth(mission.current.sigma_mps, mission.simulation.dt_s);
        let reach = mission.path_planner.window_half_width_m * 1.5f64.powi(WINDOW_STEPS as i32 - 1)
            + mission.path_planner.safety_margin_m;
        let horizon = scenario.t_available_s;
        let (pa, pb) = (pa.pos(), pb.pos());
        // The index returns every fixed obstacle within the reach plus its bound of the
        // edge's box (and every moving one): the exact test below decides, in chart order.
        let fixed_drift = crate::model::SIGMA_FACTOR * growth * horizon.sqrt();
        scenario
            .world
            .chart_index()
            .near_box(&[pa, pb], reach + fixed_drift)
            .into_iter()
            .map(|i| &world[i])
            .filter(|o| {
                let drift = norm(o.velocity) * horizon
                    + crate::model::SIGMA_FACTOR * growth * horizon.sqrt();
                let (d, _) = crate::model::point_segment(o.center, pa, pb);
                d <= reach + o.radius_bound + drift
            })
            .map(|o| ObstacleEstimate::from_spec(o, 0.0, growth))
            .collect()
    }
}

/// Best candidate after each PSO iteration (paper Fig. 7–9 b–d).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct IterationRecord {
    pub cost: f64,
    pub violation: f64,
    pub t_path: f64,
}

impl IterationRecord {
    /// What the stop rule looks at.
    fn best(&self) -> BestSoFar {
        BestSoFar {
            cost: self.cost,
            violation: self.violation,
        }
    }
}

#[derive(Debug, Clone)]
pub struct PathOutcome {
    pub plan: PathPlan,
    pub spline: BSpline,
    pub t_straight: f64,
    pub history: Vec<IterationRecord>,
    pub dynamics_excess: f64,
    /// (obstacle id, penetration) the returned path still violates.
    pub conflicts: Vec<(u32, f64)>,
    pub attempts: u32,
    pub evaluations: u64,
}

/// What one [`PathPlanner::optimise`] found.
#[derive(Debug, Clone)]
struct Optimised {
    control: Vec<P3>,
    breakdown: Breakdown,
    history: Vec<IterationRecord>,
    conflicts: Vec<(u32, f64)>,
    attempts: u32,
    evaluations: u64,
}

impl Optimised {
    fn feasible(&self) -> bool {
        self.breakdown.violation == 0.0 && self.breakdown.dynamics_excess == 0.0
    }
}

/// Swarm evaluations and attempts spent on one call, alternatives included.
#[derive(Debug, Clone, Copy)]
struct Effort {
    evaluations: u64,
    attempts: u32,
}

impl Effort {
    fn add(&mut self, run: &Optimised) {
        self.evaluations += run.evaluations;
        self.attempts += run.attempts;
    }
}

/// Settings of the inner layer for one mission.
#[derive(Debug, Clone)]
pub struct PathPlanner {
    pso: PsoConfig,
    stop: StopRule,
    control_points: usize,
    half_width: f64,
    safety_margin: f64,
    speed: f64,
    current: P3,
    depth_max: f64,
    max_curvature: f64,
    max_pitch: f64,
    seed: u64,
    /// Iterations a hold's swarm is screened with (all of them when the mission says 0).
    hold_screen_iterations: u32,
    hold_finalists: usize,
    /// Threads that score the swarm (1 = the calling thread only).
    threads: usize,
    /// The world's keep-out zones and seafloor.
    limits: Arc<WorldLimits>,
    /// CPU time of the swarm's helper threads so far (ns).
    helper_cpu_ns: Arc<AtomicU64>,
}

impl PathPlanner {
    pub fn new(m: &Mission) -> PathPlanner {
        PathPlanner {
            pso: m.path_planner.pso(),
            stop: m.path_planner.stop_rule(),
            control_points: m.path_planner.control_points as usize,
            half_width: m.path_planner.window_half_width_m,
            safety_margin: m.path_planner.safety_margin_m,
            speed: m.vehicle.speed_mps,
            current: m.current.mean_mps,
            depth_max: m.field.as_ref().map_or(f64::INFINITY, |f| f.depth_m),
            max_curvature: 1.0 / m.vehicle.min_turn_radius_m,
            max_pitch: m.vehicle.max_pitch_deg.to_radians(),
            seed: m.simulation.seed,
            hold_screen_iterations: match m.path_planner.hold_screen_iterations {
                0 => m.path_planner.iterations,
                n => n,
            },
            hold_finalists: (m.path_planner.hold_finalists as usize).max(1),
            threads: m.path_planner.thread_count(),
            helper_cpu_ns: Arc::new(AtomicU64::new(0)),
            limits: Arc::new(WorldLimits::default()),
        }
    }

    /// The same planner in the scenario's world: its depth limit, keep-out zones and seafloor.
    pub fn in_world(mut self, s: &Scenario) -> PathPlanner {
        self.depth_max = s.field.depth_m;
        self.limits = Arc::new(WorldLimits::of(&s.world, self.safety_margin));
        self
    }

    /// Whether timed samples (a loiter or a helix) keep out of the zones and above the floor.
    fn keeps_limits(&self, samples: &[(f64, P3)]) -> bool {
        if self.limits.is_empty() {
            return true;
        }
        let axis = |a: usize| samples.iter().map(|s| s.1[a]).collect::<Vec<f64>>();
        self.limits.violation(&axis(0), &axis(1), &axis(2), 0.0) == 0.0
    }

    /// The keep-out zones and seafloor this planner keeps out of.
    pub fn limits(&self) -> &WorldLimits {
        &self.limits
    }

    /// The same planner, scoring its swarms on `threads` threads (the same plans).
    pub fn on_threads(mut self, threads: usize) -> PathPlanner {
        self.threads = threads.max(1);
        self
    }

    /// The threads the swarm is scored on.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// CPU time used so far by the calling thread and the swarm's helpers (ns): the
    /// difference of two readings is what a call cost on all its threads.
    fn cpu_ns(&self) -> u64 {
        thread_cpu_ns() + self.helper_cpu_ns.load(Ordering::Relaxed)
    }

    pub fn speed(&self) -> f64 {
        self.speed
    }
    pub fn current(&self) -> P3 {
        self.current
    }
    pub fn safety_margin(&self) -> f64 {
        self.safety_margin
    }

    /// Radius of the loiter circle: [`LOITER_RADIUS_M`], or twice the minimum turn radius
    /// if that is larger.
    fn loiter_radius(&self) -> f64 {
        LOITER_RADIUS_M.max(2.0 / self.max_curvature)
    }

    /// Obstacles as the optimiser sees them.
    pub fn planned_obstacles(&self, obs: &[ObstacleEstimate]) -> Vec<PlannedObstacle> {
        obs.iter()
            .map(|o| PlannedObstacle::from_estimate(o, self.safety_margin))
            .collect()
    }

    /// The edge frame and the cost `req`'s first swarm is scored with (benchmarks of the cost).
    pub fn first_cost(&self, req: &PathRequest) -> (EdgeFrame, PathCost) {
        let t_straight = straight_time(self.speed, self.current, req.start, req.end).max(1e-6);
        let frame = EdgeFrame::new(req.start, req.end, self.depth_max);
        let cost = self.edge_cost(&frame, req, req.depart_time_s, t_straight);
        (frame, cost)
    }

    pub fn plan(&self, req: &PathRequest) -> PathOutcome {
        let cpu_start = self.cpu_ns();
        let mut out = self.plan_here(req);
        // On every thread the call used.
        out.plan.cpu_ms = self.cpu_ns().saturating_sub(cpu_start) as f64 / 1e6;
        out
    }

    fn plan_here(&self, req: &PathRequest) -> PathOutcome {
        let t_straight = straight_time(self.speed, self.current, req.start, req.end).max(1e-6);
        let frame = EdgeFrame::new(req.start, req.end, self.depth_max);
        let mut run = match self.kept_warm_start(&frame, req, t_straight) {
            Some(kept) => kept,
            None => self.optimise(&frame, req, req.depart_time_s, t_straight, 0),
        };
        let mut effort = Effort {
            evaluations: run.evaluations,
            attempts: run.attempts,
        };
        let blocked_by_moving = run.conflicts.iter().any(|(id, _)| {
            req.obstacles
                .iter()
                .any(|o| o.id == *id && o.kind == ObstacleKind::Moving)
        });
        let alternative = if run.feasible() {
            None
        } else if run.breakdown.dynamics_excess > 0.0 {
            self.climb_first(&frame, req, &mut effort)
        } else if blocked_by_moving {
            self.hold_first(&frame, req, t_straight, &mut effort)
        } else {
            None
        };
        // No way into the edge is clear yet: wait on a clear loiter rather than fly into a
        // moving obstacle (a re-plan during the wait takes the first clear path).
        let alternative = match alternative {
            None if run.breakdown.violation > 0.0 && blocked_by_moving => {
                self.wait_first(&frame, req, t_straight, &run)
            }
            found => found,
        };
        let mut hold: Option<Loiter> = None;
        if let Some((l, held)) = alternative {
            run = held;
            hold = Some(l);
        }
        let b = run.breakdown;
        let spline = BSpline::clamped(4, run.control);
        let hold_s = hold.as_ref().map_or(0.0, |l| l.duration_s);
        let mut samples = hold.map_or_else(Vec::new, |l| l.samples);
        let room = MAX_PATH_SAMPLES - samples.len();
        let (curve, flight) = sample_by_arc_length(
            &spline,
            req.depart_time_s + hold_s,
            self.speed,
            self.current,
            room,
        );
        // The loiter ends where the curve starts.
        let skip = usize::from(!samples.is_empty());
        samples.extend(curve.into_iter().skip(skip));
        let plan = PathPlan {
            from: req.from,
            to: req.to,
            control_points: spline.control.clone(),
            samples,
            depart_time_s: req.depart_time_s,
            t_path_s: hold_s + flight,
            violation: b.violation,
            // The cost is normalised time (eq. 12) plus penalties: the hold is time too.
            cost: b.cost + hold_s / t_straight,
            cpu_ms: 0.0,
            feasible: b.violation == 0.0 && b.dynamics_excess == 0.0,
            hold_s,
        };
        PathOutcome {
            plan,
            spline,
            t_straight,
            history: run.history,
            dynamics_excess: b.dynamics_excess,
            conflicts: run.conflicts,
            attempts: effort.attempts,
            evaluations: effort.evaluations,
        }
    }

    /// The warm start as it is, when a swarm would stop on it at once: flown from this
    /// departure it is clear, feasible and within the stall rule's bound
    /// ([`StopRule::stall_below`]), so a search could gain at most what the rule gives away.
    /// `None` without a warm start of this edge, or without the stall rule (the paper).
    fn kept_warm_start(
        &self,
        frame: &EdgeFrame,
        req: &PathRequest,
        t_straight: f64,
    ) -> Option<Optimised> {
        let control = req.warm_start.as_ref()?;
        let n = self.control_points;
        if self.stop.stall_iterations == 0 || frame.interior(control)?.len() != 3 * n {
            return None;
        }
        let cost = self.edge_cost(frame, req, req.depart_time_s, t_straight);
        let b = cost.evaluate(control, f64::INFINITY, &mut Scratch::default());
        let within = self.stop.stall_below == 0.0 || b.cost <= self.stop.stall_below;
        (b.violation == 0.0 && b.dynamics_excess == 0.0 && within).then(|| Optimised {
            control: control.clone(),
            breakdown: b,
            history: vec![IterationRecord {
                cost: b.cost,
                violation: b.violation,
                t_path: b.t_path,
            }],
            conflicts: Vec::new(),
            attempts: 0,
            evaluations: 1,
        })
    }

    /// `laps` laps of the hold circle through `req`'s start, from its departure.
    fn hold_loiter(&self, frame: &EdgeFrame, req: &PathRequest, laps: u32) -> Loiter {
        loiter(
            req.start,
            frame.along,
            self.loiter_radius(),
            laps,
            req.depart_time_s,
            self.speed,
            self.current,
        )
    }

    /// The hold of [`HOLD_LAPS`] after which a clear curve exists, with the least total time
    /// within `req.hold_budget_s`; `None` if no hold gives one.
    ///
    /// Each hold's swarm is screened with a short flight (`hold_screen_iterations`),
    /// and only the `hold_finalists` best are flown to the end (ranked by total time, a still
    /// blocked one after every clear one by its cost): the winner is usually clear within a
    /// few iterations, and a longer flight only shortens a clear curve.
    fn hold_first(
        &self,
        frame: &EdgeFrame,
        req: &PathRequest,
        t_straight: f64,
        effort: &mut Effort,
    ) -> Option<(Loiter, Optimised)> {
        let all = self.planned_obstacles(&req.obstacles);
        let blocked = |p: P3, t: f64| {
            all.iter()
                .any(|o| o.distance_to_point(p, t) < o.radius_at(t))
        };
        // Shortest total time wins; a hold alone longer than the best total screened so far
        // (minus the straight-line time, a lower bound on any curve) cannot win.
        let mut screened: Vec<ScreenedHold> = Vec::new();
        let mut best_total = f64::INFINITY;
        for (i, &laps) in HOLD_LAPS.iter().enumerate() {
            let l = self.hold_loiter(frame, req, laps);
            // Longer holds cannot win, or would not leave room in the message for the
            // curve's samples.
            if l.duration_s + t_straight >= best_total.min(req.hold_budget_s) || !leaves_room(&l) {
                break;
            }
            let depart = req.depart_time_s + l.duration_s;
            // Cheap screens before a swarm: the loiter is clear, the start is outside every
            // obstacle at departure, and the goal is outside them at some time a curve up to
            // twice the straight line's time could arrive.
            let mut arrivals = (0..=ARRIVAL_SCREEN_STEPS)
                .map(|k| depart + t_straight * (1.0 + k as f64 / ARRIVAL_SCREEN_STEPS as f64));
            if blocked(req.start, depart)
                || arrivals.all(|t| blocked(req.end, t))
                || !loiter_is_clear(&l.samples, &all)
                || !self.keeps_limits(&l.samples)
            {
                continue;
            }
            let cost = self.edge_cost(frame, req, depart, t_straight);
            let mut held = self.held_flight(frame, req, cost, i as u32 + 1);
            self.fly(
                frame,
                &held.cost,
                &mut held.flight,
                self.hold_screen_iterations,
            );
            effort.attempts += 1;
            effort.evaluations += held.flight.evaluations;
            let hold = ScreenedHold { loiter: l, held };
            if let Some(total) = hold.clear_total() {
                best_total = best_total.min(total);
            }
            screened.push(hold);
        }
        // A hold that cannot beat the best screened total is not flown on; the one that set
        // it is kept even if its curve beats the straight-line time's bound by rounding.
        screened.retain(|h| {
            h.loiter.duration_s + t_straight <= best_total || h.clear_total() == Some(best_total)
        });
        // Stable: equal ranks keep the shorter hold first.
        screened.sort_by(|a, b| {
            let (ra, rb) = (a.rank(), b.rank());
            ra.0.cmp(&rb.0).then(ra.1.total_cmp(&rb.1))
        });
        screened.truncate(self.hold_finalists);
        let mut best: Option<(f64, ScreenedHold)> = None;
        for mut hold in screened {
            let before = hold.held.flight.evaluations;
            let f = &mut hold.held;
            self.fly(frame, &f.cost, &mut f.flight, self.pso.iterations);
            effort.evaluations += hold.held.flight.evaluations - before;
            let Some(total) = hold.clear_total() else {
                continue;
            };
            let wins = best.as_ref().is_none_or(|(t, _)| total < *t);
            if total <= req.hold_budget_s && wins {
                best = Some((total, hold));
            }
        }
        let (_, ScreenedHold { loiter: l, held }) = best?;
        let (control, breakdown, history, _) = held.flight.result(frame);
        let mut scratch = Scratch::default();
        held.cost.evaluate(&control, f64::INFINITY, &mut scratch);
        Some((
            l,
            Optimised {
                control,
                breakdown,
                history,
                conflicts: scratch.conflicts,
                attempts: 1,
                evaluations: 0,
            },
        ))
    }

    /// A loiter to wait on when no hold leads to a clear curve (the obstacle stays on the
    /// goal longer than the longest hold, say): the longest of [`HOLD_LAPS`] that keeps clear
    /// of every obstacle and fits `req.hold_budget_s` with the straight line after it, else
    /// the shortest clear one (the budget is then overrun, which the vehicle answers with a
    /// route from where it is). The curve after it is `best`, scored at its later departure:
    /// usually still blocked, so the plan stays flagged infeasible and is re-planned while
    /// the vehicle waits. `None` if no loiter is clear (then `best` is flown as it is).
    fn wait_first(
        &self,
        frame: &EdgeFrame,
        req: &PathRequest,
        t_straight: f64,
        best: &Optimised,
    ) -> Option<(Loiter, Optimised)> {
        let all = self.planned_obstacles(&req.obstacles);
        let clear: Vec<Loiter> = HOLD_LAPS
            .iter()
            .map(|&laps| self.hold_loiter(frame, req, laps))
            .take_while(leaves_room)
            .filter(|l| loiter_is_clear(&l.samples, &all) && self.keeps_limits(&l.samples))
            .collect();
        let fits = |l: &&Loiter| l.duration_s + t_straight <= req.hold_budget_s;
        let l = clear.iter().rev().find(fits).or(clear.first())?.clone();
        let cost = self.edge_cost(frame, req, req.depart_time_s + l.duration_s, t_straight);
        let mut scratch = Scratch::default();
        let breakdown = cost.evaluate(&best.control, f64::INFINITY, &mut scratch);
        Some((
            l,
            Optimised {
                control: best.control.clone(),
                breakdown,
                history: best.history.clone(),
                conflicts: scratch.conflicts,
                attempts: best.attempts,
                evaluations: 1,
            },
        ))
    }

    /// The swarm of hold `hold_index`'s curve, scored with `cost` (in the widest window), not
    /// yet flown.
    fn held_flight(
        &self,
        frame: &EdgeFrame,
        req: &PathRequest,
        cost: PathCost,
        hold_index: u32,
    ) -> HeldFlight {
        let step = WINDOW_STEPS - 1;
        let width = self.window_half_width(step);
        let key = hold_index * WINDOW_STEPS + step;
        let flight = self.take_off(frame, req, width, key);
        HeldFlight { cost, flight }
    }

    /// For an edge too steep for the pitch limit: a [`helix`] over the start to a depth from
    /// which the curve needs at most [`HELIX_PITCH_SHARE`] of the limit, then the curve.
    /// `None` when the edge is not steep, or no clear and feasible curve follows the helix.
    fn climb_first(
        &self,
        frame: &EdgeFrame,
        req: &PathRequest,
        effort: &mut Effort,
    ) -> Option<(Loiter, Optimised)> {
        let tan_max = self.max_pitch.tan();
        let dz = req.end[2] - req.start[2];
        let curve_dz = HELIX_PITCH_SHARE * frame.length_h * tan_max;
        if dz.abs() <= curve_dz {
            return None;
        }
        let end_depth = req.end[2] - dz.signum() * curve_dz;
        let radius = self.loiter_radius();
        let per_lap = HELIX_PITCH_SHARE * std::f64::consts::TAU * radius * tan_max;
        let laps = ((end_depth - req.start[2]).abs() / per_lap).ceil().max(1.0) as u32;
        let l = helix(
            req.start,
            frame.along,
            radius,
            laps,
            end_depth,
            req.depart_time_s,
            self.speed,
            self.current,
        );
        let room = MAX_PATH_SAMPLES.saturating_sub(l.samples.len());
        let all = self.planned_obstacles(&req.obstacles);
        if room < MIN_CURVE_SAMPLES
            || !loiter_is_clear(&l.samples, &all)
            || !self.keeps_limits(&l.samples)
        {
            return None;
        }
        let top = PathRequest {
            start: [req.start[0], req.start[1], end_depth],
            ..req.clone()
        };
        let frame = EdgeFrame::new(top.start, top.end, self.depth_max);
        let t_straight = straight_time(self.speed, self.current, top.start, top.end).max(1e-6);
        let depart = req.depart_time_s + l.duration_s;
        let key = HOLD_LAPS.len() as u32 + 1;
        let run = self.optimise(&frame, &top, depart, t_straight, key);
        effort.add(&run);
        let total = l.duration_s + run.breakdown.t_path;
        (run.feasible() && total <= req.hold_budget_s).then_some((l, run))
    }

    /// The swarm, repeated with wider windows until the best path is clear, for the curve
    /// leaving `req.start` at `depart`. `hold_index` keys the random streams of each hold
    /// (0 = no hold).
    fn optimise(
        &self,
        frame: &EdgeFrame,
        req: &PathRequest,
        depart: f64,
        t_straight: f64,
        hold_index: u32,
    ) -> Optimised {
        let cost = self.edge_cost(frame, req, depart, t_straight);
        let mut best: Option<(Vec<P3>, Breakdown, Vec<IterationRecord>)> = None;
        let mut evaluations = 0;
        let mut attempts = 0;
        // A hold is only tried once the widening attempts failed without one: a held curve
        // gets the widest window at once.
        let steps = if hold_index == 0 {
            &ATTEMPT_STEPS[..]
        } else {
            &[WINDOW_STEPS - 1][..]
        };
        for &step in steps {
            attempts += 1;
            let width = self.window_half_width(step);
            let key = hold_index * WINDOW_STEPS + step;
            let (ctrl, b, hist, evals) = self.run_swarm(frame, &cost, req, width, key);
            evaluations += evals;
            let better = best.as_ref().is_none_or(|(_, bb, _)| b.cost < bb.cost);
            if better {
                best = Some((ctrl, b, hist));
            }
            let clear = best
                .as_ref()
                .is_some_and(|(_, bb, _)| bb.violation == 0.0 && bb.dynamics_excess == 0.0);
            if clear {
                break;
            }
        }
        // ATTEMPT_STEPS is not empty, so the loop ran and `best` is set.
        let (control, breakdown, history) = best.expect("at least one attempt");
        let mut scratch = Scratch::default();
        cost.evaluate(&control, f64::INFINITY, &mut scratch);
        Optimised {
            control,
            breakdown,
            history,
            conflicts: scratch.conflicts,
            attempts,
            evaluations,
        }
    }

    /// The eq. 8 window's half width at widening `step` (0 = the paper's): 1.5× wider per step.
    fn window_half_width(&self, step: u32) -> f64 {
        self.half_width * 1.5f64.powi(step as i32)
    }

    /// What a curve of `frame` leaving at `depart` is scored with.
    fn edge_cost(
        &self,
        frame: &EdgeFrame,
        req: &PathRequest,
        depart: f64,
        t_straight: f64,
    ) -> PathCost {
        let obstacles = self.relevant_obstacles(frame, req, depart);
        PathCost::new(
            self.control_points + 2,
            obstacles,
            CostParams {
                speed: self.speed,
                current: self.current,
                depart_time: depart,
                t_straight,
                max_curvature: self.max_curvature,
                sin_max_pitch: self.max_pitch.sin(),
            },
        )
        .with_limits(Arc::clone(&self.limits))
    }

    /// Obstacles that could matter: within reach of the widest window during the flight.
    fn relevant_obstacles(
        &self,
        frame: &EdgeFrame,
        req: &PathRequest,
        depart: f64,
    ) -> Vec<PlannedObstacle> {
        let reach = self.window_half_width(WINDOW_STEPS - 1);
        let horizon = depart + 4.0 * (frame.length_h + 2.0 * reach) / self.speed;
        self.planned_obstacles(&req.obstacles)
            .into_iter()
            .filter(|o| {
                let r = o.radius_at(horizon) + o.speed() * (horizon - o.t0).max(0.0);
                let (s, q) = frame.local(o.center0);
                s > -reach - r && s < frame.length_h + reach + r && q.abs() < reach + r
            })
            .collect()
    }

    fn run_swarm(
        &self,
        frame: &EdgeFrame,
        cost: &PathCost,
        req: &PathRequest,
        half_width: f64,
        stream_key: u32,
    ) -> (Vec<P3>, Breakdown, Vec<IterationRecord>, u64) {
        let mut flight = self.take_off(frame, req, half_width, stream_key);
        self.fly(frame, cost, &mut flight, self.pso.iterations);
        flight.result(frame)
    }

    /// A swarm for the curves of `frame` within `half_width`, not yet scored (particle 0 on
    /// the straight line).
    fn take_off(
        &self,
        frame: &EdgeFrame,
        req: &PathRequest,
        half_width: f64,
        stream_key: u32,
    ) -> Flight {
        let n = self.control_points;
        let mut rng = stream(
            self.seed,
            Stream::PathPlanner,
            &[req.keys[0], req.keys[1], req.keys[2], u64::from(stream_key)],
        );
        let (lo, hi) = frame.window(n, half_width);
        let mut swarm = Swarm::new(&self.pso, lo, hi, 0.2, &mut rng);
        swarm.set_position(0, &frame.straight(n));
        if let Some(x) = req.warm_start.as_deref().and_then(|c| frame.interior(c))
            && x.len() == 3 * n
            && swarm.particles() > 1
        {
            swarm.set_position(1, &x);
        }
        Flight {
            swarm,
            rng,
            history: Vec::with_capacity(self.pso.iterations as usize + 1),
            last: None,
            iteration: 0,
            evaluations: 0,
            landed: false,
            control: vec![[0.0; 3]; n + 2],
            scratch: Scratch::default(),
        }
    }

    /// Fly `flight` until iteration `until`, or until it lands: the last iteration, or the
    /// stop rule (stalled, or given up without a feasible path).
    fn fly(&self, frame: &EdgeFrame, cost: &PathCost, flight: &mut Flight, until: u32) {
        let until = until.min(self.pso.iterations);
        if flight.landed || (flight.iteration >= until && !flight.history.is_empty()) {
            return;
        }
        let particles = self.pso.particles as usize;
        let (evaluations, helper_cpu_ns) =
            SwarmCost::with(frame, cost, particles, self.threads, |f| {
                if flight.history.is_empty() {
                    flight.swarm.evaluate_batch(f);
                    flight.record(frame, cost);
                }
                while !flight.landed && flight.iteration < until {
                    flight
                        .swarm
                        .step_batch(&self.pso, flight.iteration, &mut flight.rng, f);
                    flight.iteration += 1;
                    let b = flight.record(frame, cost);
                    let feasible = b.violation == 0.0 && b.dynamics_excess == 0.0;
                    flight.landed = flight.iteration >= self.pso.iterations
                        || self.stop.should_stop_over(
                            &flight.history,
                            IterationRecord::best,
                            feasible,
                        );
                }
                f.evaluations
            });
        flight.evaluations += evaluations;
        self.helper_cpu_ns
            .fetch_add(helper_cpu_ns, Ordering::Relaxed);
    }
}

/// A hold's swarm and what it is scored with.
struct HeldFlight {
    cost: PathCost,
    flight: Flight,
}

/// A hold and its swarm, flown for the screen (or further).
struct ScreenedHold {
    loiter: Loiter,
    held: HeldFlight,
}

impl ScreenedHold {
    /// Hold plus curve time when the best curve so far is clear and feasible (a feasible
    /// cost is its time).
    fn clear_total(&self) -> Option<f64> {
        let b = self.held.flight.best();
        (b.violation == 0.0 && b.dynamics_excess == 0.0)
            .then_some(self.loiter.duration_s + b.t_path)
    }

    /// Smaller is better: every clear hold before a blocked one; a clear one by its total
    /// time, a blocked one by its cost (penalties included).
    fn rank(&self) -> (bool, f64) {
        match self.clear_total() {
            Some(total) => (false, total),
            None => (true, self.held.flight.best().cost),
        }
    }
}

/// A swarm between phases of its flight (a hold is screened with a short flight and only the
/// best flown on).
struct Flight {
    swarm: Swarm,
    rng: Rng,
    history: Vec<IterationRecord>,
    /// The global best's cost and breakdown when last recorded.
    last: Option<(f64, Breakdown)>,
    iteration: u32,
    evaluations: u64,
    landed: bool,
    control: Vec<P3>,
    scratch: Scratch,
}

impl Flight {
    /// Record the global best (scored again only when it changed: while its cost stays the
    /// same, so do its position and breakdown).
    fn record(&mut self, frame: &EdgeFrame, cost: &PathCost) -> Breakdown {
        let (x, c) = self.swarm.best();
        let b = match self.last {
            Some((lc, lb)) if lc.to_bits() == c.to_bits() => lb,
            _ => {
                control_points(frame, x, &mut self.control);
                cost.evaluate(&self.control, f64::INFINITY, &mut self.scratch)
            }
        };
        self.last = Some((c, b));
        self.history.push(IterationRecord {
            cost: b.cost,
            violation: b.violation,
            t_path: b.t_path,
        });
        b
    }

    /// The best breakdown so far (default before the first scoring).
    fn best(&self) -> Breakdown {
        self.last.map(|(_, b)| b).unwrap_or_default()
    }

    fn result(self, frame: &EdgeFrame) -> (Vec<P3>, Breakdown, Vec<IterationRecord>, u64) {
        let b = self.best();
        let mut control = self.control;
        control_points(frame, self.swarm.best().0, &mut control);
        (control, b, self.history, self.evaluations)
    }
}

/// All control points of a particle: start, the interior ones, end.
pub fn control_points(frame: &EdgeFrame, x: &[f64], out: &mut [P3]) {
    let n = x.len() / 3;
    out[0] = frame.start;
    for i in 0..n {
        out[i + 1] = frame.world(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
    }
    out[n + 1] = frame.end;
}

/// Time-stamped samples at (about) [`SAMPLE_SPACING_M`] along the curve, at most
/// `max_samples` (≥ 2) of them, and the flight time of the whole curve (speed over ground in
/// `current`).
pub fn sample_by_arc_length(
    c: &BSpline,
    depart: f64,
    speed: f64,
    current: P3,
    max_samples: usize,
) -> (Vec<(f64, P3)>, f64) {
    let dense = 256 * c.spans();
    let mut pts = Vec::with_capacity(dense + 1);
    let mut cum = Vec::with_capacity(dense + 1);
    let mut times = Vec::with_capacity(dense + 1);
    let mut len = 0.0;
    let mut time = 0.0;
    for k in 0..=dense {
        let (p, _, _) = c.eval(k as f64 / dense as f64);
        if let Some(&q) = pts.last() {
            let d = sub(p, q);
            let l = norm(d);
            if l > 0.0 {
                time += l / ground_speed(speed, current, [d[0] / l, d[1] / l, d[2] / l]);
            }
            len += l;
        }
        pts.push(p);
        cum.push(len);
        times.push(time);
    }
    let count = ((len / SAMPLE_SPACING_M).ceil() as usize + 1).clamp(2, max_samples.max(2));
    let mut out = Vec::with_capacity(count);
    let mut j = 0;
    for i in 0..count {
        let s = len * i as f64 / (count - 1) as f64;
        while j + 1 < cum.len() - 1 && cum[j + 1] < s {
            j += 1;
        }
        let seg = cum[j + 1] - cum[j];
        let f = if seg > 0.0 {
            ((s - cum[j]) / seg).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (a, b) = (pts[j], pts[j + 1]);
        let p = [
            a[0] + f * (b[0] - a[0]),
            a[1] + f * (b[1] - a[1]),
            a[2] + f * (b[2] - a[2]),
        ];
        out.push((depart + times[j] + f * (times[j + 1] - times[j]), p));
    }
    (out, time)
}
