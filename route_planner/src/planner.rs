//! The route planner's public API: plan (and re-plan) a route from a waypoint.
//!
//! Re-planning (paper §3.2.2) starts from the vehicle's current waypoint with the updated
//! T_available; visited edges are removed from the graph, visited waypoints are excluded (so
//! the executed mission stays one simple route, criterion [3] over the whole mission), edges
//! the path planner reported infeasible are removed, and collected tasks are worth 0.

use std::collections::BTreeSet;

use shared_types::Mission;
use shared_types::Scenario;
use shared_types::clock::CpuTimer;
use shared_types::domain::RoutePlan;
use shared_types::mission::{ReplanConfig, RoutePlannerConfig, RouteSolver};
use shared_types::motion::straight_time;
use shared_types::rng::{Stream, stream};
use shared_types::scenario::Waypoint;

use crate::bound::knapsack_bound;
use crate::cost::RouteCost;
use crate::decode::TIME_EPS;
use crate::decode::{Decoded, Decoder};
use crate::exact::{ExactLimits, MAX_DP_TASKS, exact_route, exact_route_on, pad_route};
use crate::feasibility::{Forbidden, violations};
use crate::graph::{RouteGraph, ShortestTimes, Wp};
use crate::pso_router::{Memetic, pso_route};
use crate::task_tour::{TaskMetric, TourLimits, quickest_path, solve};
use crate::team::{TeamLimits, TeamPlan, TeamVehicle, allocate};

/// Graphs up to this many waypoints also get the subset DP and the PSO (bit sets in one
/// machine word, cubic all-pairs tables); larger ones the task-tour search alone.
pub const SMALL_GRAPH: usize = 64;
/// Candidate first waypoints of a mid-edge re-route on a large graph: the nearest.
const MID_EDGE_FIRSTS: usize = 8;
/// Random stream key of the tour search (beside the PSO's, which has none).
const TOUR_STREAM: u64 = 1;
/// Random stream keys of a fleet's allocation: route version 0 (never a route's), and its own.
const TEAM_STREAM: [u64; 2] = [0, 2];
/// Improvement rounds of a fleet's allocation at most (the paper missions settle in 2–3).
const TEAM_ROUNDS: u32 = 8;
/// Detour waypoints the time fill may add to a tour (each round scans route × waypoints).
const PAD_LIMIT: usize = 64;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RouteError {
    #[error("waypoint {0} does not exist")]
    UnknownWaypoint(u32),
    #[error("T_available must be a finite number >= 0, got {0}")]
    BadBudget(f64),
    #[error("waypoint {dest} cannot be reached from waypoint {from} on the remaining graph")]
    Unreachable { from: u32, dest: u32 },
}

/// One planning call's inputs.
#[derive(Debug, Clone, Default)]
pub struct RouteRequest {
    /// Current waypoint (the route's start).
    pub from: u32,
    pub t_available_s: f64,
    /// Waypoints visited so far this mission, in order (the current one last); their edges
    /// are removed and the waypoints excluded.
    pub visited: Vec<u32>,
    /// Tasks already collected (worth 0 now).
    pub collected: Vec<(u32, u32)>,
    /// Edges the path planner reported infeasible.
    pub blocked_edges: Vec<(u32, u32)>,
    /// Route version this call will produce; seeds the PSO so a call is reproducible.
    pub route_version: u32,
    /// Directed edges whose local path is already planned and slower than expected:
    /// (from, to, T_path). The route is planned with those times.
    pub known_times: Vec<(u32, u32, f64)>,
    /// Waypoints the route may not visit: ends of edges abandoned mid-way (reaching them was
    /// what cost too much). The destination is never avoided.
    pub avoid: Vec<u32>,
}

impl RouteRequest {
    /// The waypoints of [`RouteRequest::avoid`] a route must keep off: all but `destination`
    /// and the route's start.
    fn avoided(&self, destination: u32) -> impl Iterator<Item = u32> + '_ {
        self.avoid
            .iter()
            .copied()
            .filter(move |&w| w != destination && w != self.from)
    }

    /// The mission's first call: from the start, the whole budget, nothing visited yet.
    pub fn mission_start(scenario: &Scenario) -> RouteRequest {
        RouteRequest {
            from: scenario.start,
            t_available_s: scenario.t_available_s,
            visited: vec![scenario.start],
            route_version: 1,
            ..Default::default()
        }
    }
}

/// A planning call's outputs.
#[derive(Debug, Clone)]
pub struct RouteOutcome {
    pub plan: RoutePlan,
    /// Tasks (remaining, weight > 0) the route collects.
    pub task_count: usize,
    /// PSO: global-best cost per iteration (empty for the exact solver).
    pub history: Vec<f64>,
    /// Exact solver: the weight is proven optimal (None for PSO).
    pub proven: Option<bool>,
    /// Exact solver: upper bound from the relaxation.
    pub upper_bound: Option<f64>,
}

/// The outer layer, configured for one mission.
#[derive(Debug, Clone)]
pub struct RoutePlanner {
    scenario: Scenario,
    base: RouteGraph,
    current: [f64; 3],
    cfg: RoutePlannerConfig,
    replan: ReplanConfig,
    seed: u64,
    time_factor: f64,
    reserve_s: f64,
    exact_limits: ExactLimits,
}

impl RoutePlanner {
    pub fn new(mission: &Mission, scenario: &Scenario) -> RoutePlanner {
        let time_factor = 1.0 + mission.replan.path_time_allowance;
        let current = mission.current.mean_mps;
        RoutePlanner {
            base: RouteGraph::from_scenario(scenario, time_factor, current),
            current,
            scenario: scenario.clone(),
            cfg: mission.route_planner.clone(),
            replan: mission.replan.clone(),
            seed: mission.simulation.seed,
            time_factor,
            reserve_s: mission.budget.reserve_s,
            exact_limits: ExactLimits::default(),
        }
    }

    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The mission's tasks in the order of [`TeamPlan::owner`]: (from, to, weight) in
    /// waypoint ids.
    pub fn team_tasks(&self) -> Vec<(u32, u32, f64)> {
        let id = |w: Wp| w as u32 + 1;
        self.base
            .tasks()
            .iter()
            .map(|&(a, b, w)| (id(a), id(b), w))
            .collect()
    }

    /// A fleet's allocation of the mission's tasks ([`crate::team`]): one vehicle per
    /// `(start, destination, T_available)` in waypoint ids, each budget less the mission's
    /// reserve as for one route; deterministic for the mission's seed.
    pub fn plan_team(&self, vehicles: &[(u32, u32, f64)]) -> Result<TeamPlan, RouteError> {
        let n = self.base.len() as u32;
        let idx = |w: u32| {
            (1..=n)
                .contains(&w)
                .then(|| (w - 1) as usize)
                .ok_or(RouteError::UnknownWaypoint(w))
        };
        let team: Vec<TeamVehicle> = vehicles
            .iter()
            .map(|&(a, b, t)| {
                Ok(TeamVehicle {
                    start: idx(a)?,
                    dest: idx(b)?,
                    t_available: (t - self.reserve_s).max(0.0),
                })
            })
            .collect::<Result<_, RouteError>>()?;
        let limits = TeamLimits {
            tour: TourLimits {
                kicks: self.cfg.tour_kicks,
                work: self.cfg.tour_work,
            },
            rounds: TEAM_ROUNDS,
        };
        let mut rng = stream(self.seed, Stream::RoutePlanner, &TEAM_STREAM);
        Ok(allocate(&self.base, &team, limits, &mut rng))
    }
    pub fn time_factor(&self) -> f64 {
        self.time_factor
    }
    pub fn config(&self) -> &RoutePlannerConfig {
        &self.cfg
    }
    /// When the stack re-plans (the mission's `[replan]` section).
    pub fn replan_policy(&self) -> &ReplanConfig {
        &self.replan
    }
    pub fn with_config(mut self, cfg: RoutePlannerConfig) -> RoutePlanner {
        self.cfg = cfg;
        self
    }

    /// The expected time of edge a → b (T_expected), if it exists.
    pub fn expected_time(&self, a: u32, b: u32) -> Option<f64> {
        self.scenario.edge(a, b)?;
        Some(self.scenario.ground_time(a, b, self.current)? * self.time_factor)
    }

    /// The mean current the expected times assume.
    pub fn current(&self) -> [f64; 3] {
        self.current
    }

    /// What a request forbids, for the independent feasibility check.
    pub fn forbidden(&self, req: &RouteRequest) -> Forbidden {
        let mut f = Forbidden::default();
        for pair in req.visited.windows(2) {
            f.edges.insert((pair[0].min(pair[1]), pair[0].max(pair[1])));
        }
        for &(a, b) in &req.blocked_edges {
            f.edges.insert((a.min(b), a.max(b)));
        }
        f.waypoints = req
            .visited
            .iter()
            .copied()
            .filter(|w| *w != req.from)
            .chain(req.avoided(self.scenario.destination))
            .collect::<BTreeSet<_>>();
        f
    }

    /// The graph left for a request.
    pub fn graph_for(&self, req: &RouteRequest) -> Result<RouteGraph, RouteError> {
        let n = self.base.len() as u32;
        let idx = |w: u32| -> Result<usize, RouteError> {
            if (1..=n).contains(&w) {
                Ok((w - 1) as usize)
            } else {
                Err(RouteError::UnknownWaypoint(w))
            }
        };
        idx(req.from)?;
        let mut removed = Vec::new();
        for pair in req.visited.windows(2) {
            removed.push((idx(pair[0])?, idx(pair[1])?));
        }
        for &(a, b) in &req.blocked_edges {
            removed.push((idx(a)?, idx(b)?));
        }
        let mut excluded = Vec::new();
        for &w in &req.visited {
            if w != req.from {
                excluded.push(idx(w)?);
            }
        }
        for w in req.avoided(self.scenario.destination) {
            excluded.push(idx(w)?);
        }
        let mut collected = Vec::new();
        for &(a, b) in &req.collected {
            collected.push((idx(a)?, idx(b)?));
        }
        let mut slower = Vec::new();
        for &(a, b, t) in &req.known_times {
            slower.push((idx(a)?, idx(b)?, t));
        }
        let g = self
            .base
            .restricted(&removed, &excluded, &collected, &slower);
        Ok(g)
    }

    /// Plan a route from `req.from` to the destination with `solver`.
    ///
    /// Routes are planned to fit T_available − `budget.reserve_s`; when none does, to fit
    /// T_available (the reserve is kept when possible, never at the price of a route home).
    /// When no route fits T_available, returns the quickest route to the destination with
    /// `feasible = false` (the vehicle must still head home).
    pub fn plan(
        &self,
        req: &RouteRequest,
        solver: RouteSolver,
    ) -> Result<RouteOutcome, RouteError> {
        if !req.t_available_s.is_finite() || req.t_available_s < 0.0 {
            return Err(RouteError::BadBudget(req.t_available_s));
        }
        if self.reserve_s > 0.0 {
            let kept =
                self.plan_within(req, solver, (req.t_available_s - self.reserve_s).max(0.0))?;
            if kept.plan.feasible {
                return Ok(kept);
            }
        }
        self.plan_within(req, solver, req.t_available_s)
    }

    /// A mid-edge re-route: from `position` (the vehicle, between waypoints) straight to some
    /// waypoint not yet visited, then on to the destination — a virtual start node joined to
    /// the graph by straight edges. Each candidate first waypoint is planned from with the
    /// time its straight leg leaves, and the best whole route wins (fits the budget first,
    /// then by the route cost). The route's first waypoint is 0, "here". Never fails for want
    /// of time: straight home, late, is the route of last resort. On graphs of more than
    /// [`SMALL_GRAPH`] waypoints only the nearest [`MID_EDGE_FIRSTS`] are tried first.
    pub fn plan_from_position(
        &self,
        req: &RouteRequest,
        position: [f64; 3],
        solver: RouteSolver,
    ) -> Result<RouteOutcome, RouteError> {
        let started = CpuTimer::start();
        let s = &self.scenario;
        let weights: Vec<f64> = s.tasks.iter().map(|t| t.weight).collect();
        let cost = RouteCost::new(req.t_available_s, &weights);
        let leg_to = |w: &Waypoint| {
            straight_time(s.speed_mps, self.current, position, w.pos()) * self.time_factor
        };
        let home = s.waypoint(s.destination).ok_or(RouteError::Unreachable {
            from: 0,
            dest: s.destination,
        })?;
        // With nothing left to collect, home the quickest way (as `plan` does).
        let nothing_left = self.graph_for(req)?.tasks().is_empty();
        // (fits, the score to minimise: the route cost if it fits, else its time, outcome, leg)
        let score = |fits: bool, total: f64, weight: f64| {
            if fits && !nothing_left {
                cost.cost(total, weight)
            } else {
                total
            }
        };
        let home_leg = leg_to(home);
        let home_fits = home_leg <= req.t_available_s;
        let mut best = (
            home_fits,
            score(home_fits, home_leg, 0.0),
            self.stay(solver),
            home_leg,
        );
        // Every waypoint on small graphs; on large ones the nearest few (a plan each).
        let mut firsts: Vec<(f64, &Waypoint)> = s
            .waypoints
            .iter()
            .filter(|wp| {
                wp.id != s.destination
                    && !req.visited.contains(&wp.id)
                    && !req.avoid.contains(&wp.id)
            })
            .map(|wp| (leg_to(wp), wp))
            .filter(|(leg, _)| *leg <= req.t_available_s)
            .collect();
        if s.waypoints.len() > SMALL_GRAPH {
            firsts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.id.cmp(&b.1.id)));
            firsts.truncate(MID_EDGE_FIRSTS);
            firsts.sort_by_key(|(_, wp)| wp.id);
        }
        for (leg, wp) in firsts {
            let sub = RouteRequest {
                from: wp.id,
                t_available_s: req.t_available_s - leg,
                ..req.clone()
            };
            let Ok(out) = self.plan(&sub, solver) else {
                continue;
            };
            let total = leg + out.plan.t_route_s;
            let fits = out.plan.feasible && total <= req.t_available_s;
            let score = score(fits, total, out.plan.weight);
            if (fits && !best.0) || (fits == best.0 && score < best.1) {
                best = (fits, score, out, leg);
            }
        }
        let (fits, _, mut out, leg) = best;
        let p = &mut out.plan;
        p.waypoints.insert(0, 0);
        p.edge_expected_s.insert(0, leg);
        p.t_route_s += leg;
        p.t_available_s = req.t_available_s;
        p.feasible = fits;
        p.cost = cost.cost(p.t_route_s, p.weight);
        p.cpu_ms = started.elapsed_ms();
        Ok(out)
    }

    /// The route that stays at the destination (the tail of a straight leg home).
    fn stay(&self, solver: RouteSolver) -> RouteOutcome {
        RouteOutcome {
            plan: RoutePlan {
                solver,
                waypoints: vec![self.scenario.destination],
                edge_expected_s: Vec::new(),
                weight: 0.0,
                t_route_s: 0.0,
                t_available_s: 0.0,
                cost: 0.0,
                cpu_ms: 0.0,
                feasible: true,
                task_count: 0,
                upper_bound: None,
                proven: false,
            },
            task_count: 0,
            history: Vec::new(),
            proven: None,
            upper_bound: None,
        }
    }

    fn plan_within(
        &self,
        req: &RouteRequest,
        solver: RouteSolver,
        budget_s: f64,
    ) -> Result<RouteOutcome, RouteError> {
        let started = CpuTimer::start();
        let g = self.graph_for(req)?;
        let start = (req.from - 1) as usize;
        let dest = (self.scenario.destination - 1) as usize;
        let tasks = g.tasks();
        let weights: Vec<f64> = tasks.iter().map(|t| t.2).collect();
        let cost = RouteCost::new(budget_s, &weights);
        let mut keys = vec![start, dest];
        keys.extend(tasks.iter().flat_map(|&(a, b, _)| [a, b]));
        let metric = TaskMetric::new(&g, &keys);
        let rng = |purpose: u64| {
            stream(
                self.seed,
                Stream::RoutePlanner,
                &[u64::from(req.route_version), purpose],
            )
        };
        // The paper's swarm over waypoint priorities (its all-pairs tables are cubic in the
        // waypoints: only small graphs, or when asked for).
        let small = g.len() <= SMALL_GRAPH;
        let pso = |history: &mut Vec<f64>| {
            // Small graphs: decided on the all-pairs table (a lengthened edge may still be
            // the shortest way); large ones from the geometry, a sufficient test in O(n²).
            let metric_complete = if small || g.geometry().is_none() {
                crate::exact::is_metric_complete(&g, &g.all_pairs())
            } else {
                g.metric_complete_by_geometry() == Some(true)
            };
            let decoder = Decoder::new(&g, start, dest, budget_s)
                .focus_on_tasks(self.cfg.memetic && metric_complete);
            let mut rng = stream(
                self.seed,
                Stream::RoutePlanner,
                &[u64::from(req.route_version)],
            );
            pso_route(
                &decoder,
                &cost,
                &self.cfg.pso(),
                self.cfg.priority_bound,
                Memetic {
                    enabled: self.cfg.memetic,
                    kicks: self.cfg.kicks,
                },
                self.cfg.stop_rule(),
                &mut rng,
            )
            .map(|o| {
                *history = o.history;
                o.best
            })
        };
        let tour = || {
            let mut rng = rng(TOUR_STREAM);
            let limits = TourLimits {
                kicks: self.cfg.tour_kicks,
                work: self.cfg.tour_work,
            };
            solve(&g, &metric, start, dest, budget_s, limits, &mut rng)
                .map(|d| pad_route(&g, d, budget_s, PAD_LIMIT))
        };
        let by_cost = |a: &Decoded, b: &Decoded| {
            cost.cost(a.time, a.weight)
                .total_cmp(&cost.cost(b.time, b.weight))
        };

        let mut history = Vec::new();
        let mut proven = None;
        let mut upper_bound = None;
        let found: Option<Decoded> = if start == dest {
            Some(Decoded {
                route: vec![start],
                time: 0.0,
                weight: 0.0,
            })
        } else if metric.time(start, dest) > budget_s + TIME_EPS {
            None
        } else if tasks.is_empty() {
            // Nothing to collect: home the quickest way (the paper's cost would spend the
            // budget, flying for nothing).
            quickest_path(&g, start, dest).and_then(|route| {
                let (time, weight) = g.evaluate(&route)?;
                Some(Decoded {
                    route,
                    time,
                    weight,
                })
            })
        } else {
            match solver {
                RouteSolver::Pso => pso(&mut history),
                RouteSolver::Exact => {
                    // The subset DP on the task graph at any size; its search is a proof
                    // where the graph is metric-complete (decided from the geometry on
                    // large graphs, from the all-pairs table on small ones).
                    let exact = (tasks.len() <= MAX_DP_TASKS)
                        .then(|| {
                            if small {
                                exact_route(&g, start, dest, budget_s, self.exact_limits)
                            } else {
                                let complete = g.metric_complete_by_geometry() == Some(true);
                                exact_route_on(
                                    &g,
                                    &metric,
                                    complete,
                                    start,
                                    dest,
                                    budget_s,
                                    self.exact_limits,
                                )
                            }
                        })
                        .flatten();
                    match exact {
                        Some(o) if o.proven => {
                            proven = Some(true);
                            upper_bound = Some(o.upper_bound);
                            Some(o.best)
                        }
                        // Not proven (the search ran out of nodes, the graph is not
                        // metric-complete, or too many tasks for the subset DP): the tour
                        // search, on small graphs the PSO too, and the best of them — never
                        // worse than the PSO.
                        unproven => {
                            let bound = unproven.as_ref().map_or_else(
                                || knapsack_bound(&g, &metric, start, dest, budget_s),
                                |o| o.upper_bound,
                            );
                            let swarm = if small { pso(&mut history) } else { None };
                            let best = [unproven.map(|o| o.best), swarm, tour()]
                                .into_iter()
                                .flatten()
                                .min_by(by_cost);
                            proven = best.as_ref().map(|b| b.weight + 1e-9 >= bound);
                            upper_bound = Some(bound);
                            best
                        }
                    }
                }
            }
        };
        let (decoded, feasible) = match found {
            Some(d) => (d, true),
            None => {
                // Quickest way home, flagged infeasible.
                let path = quickest_path(&g, start, dest).ok_or(RouteError::Unreachable {
                    from: req.from,
                    dest: self.scenario.destination,
                })?;
                let (time, weight) = g.evaluate(&path).ok_or(RouteError::Unreachable {
                    from: req.from,
                    dest: self.scenario.destination,
                })?;
                (
                    Decoded {
                        route: path,
                        time,
                        weight,
                    },
                    false,
                )
            }
        };
        let waypoints: Vec<u32> = decoded.route.iter().map(|&i| i as u32 + 1).collect();
        let edge_expected_s: Vec<f64> = decoded
            .route
            .windows(2)
            .map(|p| g.time(p[0], p[1]))
            .collect();
        let task_count = decoded
            .route
            .windows(2)
            .filter(|p| g.weight(p[0], p[1]) > 0.0)
            .count();
        let feasible = feasible
            && violations(
                &self.scenario,
                &waypoints,
                req.from,
                self.scenario.destination,
                budget_s,
                self.time_factor,
                self.current,
                &self.forbidden(req),
            )
            .is_empty();
        let plan = RoutePlan {
            solver,
            waypoints,
            edge_expected_s,
            weight: decoded.weight,
            t_route_s: decoded.time,
            t_available_s: req.t_available_s,
            cost: cost.cost(decoded.time, decoded.weight),
            cpu_ms: started.elapsed_ms(),
            feasible,
            task_count: task_count as u32,
            upper_bound,
            proven: proven == Some(true),
        };
        Ok(RouteOutcome {
            plan,
            task_count,
            history,
            proven,
            upper_bound,
        })
    }
}
