//! The route-planner process: the outer layer on iceoryx2.
//!
//! Subscribes to `mission_progress` and `local_path`, publishes `route` and `heartbeat`.
//! At every waypoint it answers the emulator's MissionProgress with a decision: continue the
//! current route, re-plan (paper §3.2.2, Table 1 B "Replan Flag": T_path > T_expected; or the
//! executed edge took longer than T_expected; or the next edge was reported infeasible), or
//! finish. A path planner report that the edge the vehicle waits at is infeasible gets an
//! immediate new decision. Decisions depend only on message contents, so lockstep runs are
//! reproducible.
//!
//! Its whole decision state is saved in the run directory before every decision is
//! published; a restarted route planner (`--resume`) reloads it, publishes its last decision
//! again (receivers ignore repeats) and carries on from the emulator's MissionProgress.

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};
use shared_types::domain::{ProgressReport, RoutePlan};
use shared_types::ipc::{Bus, IpcError, Publisher, Subscriber, WakeSource};
use shared_types::messages::{LocalPath, MissionProgress, MissionStatus, Route, RouteReason};
use shared_types::node::{
    Exit, Inputs, RoleContext, RoleLogic, RoleStats, Turn, load_state, run_role, save_state,
};
use shared_types::protocol::{check_path, check_progress};

use crate::planner::{RouteError, RoutePlanner, RouteRequest};

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("route planning failed: {0}")]
    Plan(#[from] RouteError),
    #[error("route-planner state or statistics file: {0}")]
    Io(#[from] std::io::Error),
}

impl NodeError {
    /// The bus failure behind this error, if it is one.
    pub fn as_ipc(&self) -> Option<&IpcError> {
        match self {
            NodeError::Ipc(e) => Some(e),
            _ => None,
        }
    }
}

use shared_types::limits::MAX_INFEASIBLE_REPLANS;

/// Everything the route planner knows; saved before every decision.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct DecisionState {
    version: u32,
    call_no: u32,
    route: Option<RoutePlan>,
    /// The last decision: (edges_done it answers, decision_seq, reason).
    decided: Option<(u32, u32, RouteReason)>,
    /// The MissionProgress decided on last: (edges_done, report).
    progress: Option<(u32, ProgressReport)>,
    blocked: BTreeSet<(u32, u32)>,
    /// Infeasible path reports already acted on: (route version, edge index, path id).
    seen_infeasible: BTreeSet<(u32, u32, u32)>,
    infeasible_here: u32,
    position_index: u32,
    sim_time: f64,
    /// The latest planned path time of each directed edge of the current route version:
    /// (from, to, T_path).
    #[serde(default)]
    known: Vec<(u32, u32, f64)>,
    /// The last mid-edge request answered (its number on the edge being flown), and where the
    /// route it made starts.
    #[serde(default)]
    mid_edge: u32,
    #[serde(default)]
    start: Option<[f64; 3]>,
    /// Ends of edges abandoned mid-way: no later route goes there.
    #[serde(default)]
    abandoned: BTreeSet<u32>,
    /// The share of tasks planned over (a fleet's reallocation; 0: the mission's), and its
    /// tasks.
    #[serde(default)]
    task_set: u32,
    #[serde(default)]
    tasks: Vec<[u32; 2]>,
}

struct Decisions {
    planner: RoutePlanner,
    st: DecisionState,
}

impl Decisions {
    /// A planner over the share of tasks `tasks` (`task_set` ≥ 1) or the mission's own;
    /// `None` when the share names a task the mission does not have.
    fn planner_for(ctx: &RoleContext, task_set: u32, tasks: &[[u32; 2]]) -> Option<RoutePlanner> {
        if task_set == 0 {
            return Some(RoutePlanner::new(&ctx.mission, &ctx.scenario));
        }
        let mut scenario = ctx.scenario.clone();
        scenario.tasks = scenario.share_tasks(tasks)?;
        Some(RoutePlanner::new(&ctx.mission, &scenario))
    }

    /// The emulator reports a new share of the tasks (a vehicle of the fleet was lost):
    /// plan over it from now on. Whether it is new.
    fn take_share(&mut self, m: &MissionProgress, ctx: &RoleContext) -> bool {
        if m.task_set <= self.st.task_set {
            return false;
        }
        let tasks = m.tasks.as_slice();
        let Some(planner) = Self::planner_for(ctx, m.task_set, tasks) else {
            return false;
        };
        self.planner = planner;
        self.st.task_set = m.task_set;
        self.st.tasks = tasks.to_vec();
        true
    }

    /// The next route version's request, from what the emulator reported.
    fn request(&self, p: &ProgressReport) -> RouteRequest {
        RouteRequest {
            from: p.current_waypoint,
            t_available_s: p.t_available_s.max(0.0),
            visited: p.visited.clone(),
            collected: p.collected_tasks.clone(),
            blocked_edges: self.st.blocked.iter().copied().collect(),
            route_version: self.st.version + 1,
            known_times: self.st.known.clone(),
            avoid: self.st.abandoned.iter().copied().collect(),
        }
    }

    fn replan(&mut self, p: &ProgressReport) -> Result<(), RouteError> {
        let req = self.request(p);
        let out = self.planner.plan(&req, self.planner.config().solver)?;
        self.st.version += 1;
        self.st.call_no += 1;
        self.st.position_index = 0;
        self.st.route = Some(out.plan);
        Ok(())
    }

    /// The decision for a MissionProgress (repeated for one already decided), or None
    /// (an older one, or the mission is over).
    fn on_progress(
        &mut self,
        m: &MissionProgress,
        ctx: &RoleContext,
    ) -> Result<Option<RouteReason>, RouteError> {
        if m.mission_status()
            .unwrap_or(MissionStatus::Running)
            .is_final()
        {
            return Ok(None);
        }
        if m.mid_edge > 0 {
            return self.on_mid_edge(m, ctx);
        }
        if let Some((d, _, reason)) = self.st.decided {
            if d == m.edges_done && self.st.route.is_some() {
                // The emulator announces this waypoint again (it was restarted): repeat the
                // decision; it ignores repeats it has already seen.
                return Ok(Some(reason));
            }
            if d > m.edges_done {
                return Ok(None);
            }
        }
        let Ok(p) = m.to_report(&ctx.ids) else {
            return Ok(None);
        };
        self.st.progress = Some((m.edges_done, p.clone()));
        self.st.infeasible_here = 0;
        self.st.mid_edge = 0;
        self.st.sim_time = m.elapsed_s;
        let here = p.current_waypoint;
        let reassigned = self.take_share(m, ctx);
        let policy = self.planner.replan_policy().clone();
        let reason = match &self.st.route {
            None => RouteReason::Initial,
            Some(_) if reassigned => RouteReason::Reassigned,
            Some(route) => {
                let idx = route.waypoints.iter().position(|w| *w == here);
                let next = idx.and_then(|i| route.waypoints.get(i + 1).map(|n| (here, *n)));
                if let Some(i) = idx {
                    self.st.position_index = i as u32;
                }
                let eps = 1e-6;
                match next {
                    // Off the route (cannot happen with a consistent emulator): plan anew.
                    None => RouteReason::EdgeInfeasible,
                    Some((a, b)) if self.st.blocked.contains(&(a.min(b), a.max(b))) => {
                        RouteReason::EdgeInfeasible
                    }
                    _ if policy.on_slow_path && p.edge_t_path_s > p.edge_t_expected_s + eps => {
                        RouteReason::SlowPath
                    }
                    // Paths already planned for edges still ahead are slower than expected, so
                    // much that the route no longer fits the time left: re-plan now, with those
                    // edges' real times, while there is still a choice.
                    _ if policy.on_slow_path
                        && self.rest_of_route_s(route, idx.unwrap_or(0)) > p.t_available_s =>
                    {
                        RouteReason::SlowPath
                    }
                    _ if policy.on_edge_overrun && p.edge_actual_s > p.edge_t_expected_s + eps => {
                        RouteReason::EdgeOverrun
                    }
                    _ => RouteReason::Continue,
                }
            }
        };
        if reason != RouteReason::Continue {
            self.replan(&p)?;
        }
        self.st.decided = Some((m.edges_done, 1, reason));
        Ok(Some(reason))
    }

    /// The emulator stopped on an edge it can no longer finish in time: a route from where it
    /// is (repeated when it asks again after a restart).
    fn on_mid_edge(
        &mut self,
        m: &MissionProgress,
        ctx: &RoleContext,
    ) -> Result<Option<RouteReason>, RouteError> {
        let Some((d, seq, reason)) = self.st.decided else {
            return Ok(None);
        };
        if d != m.edges_done {
            return Ok(None);
        }
        if m.mid_edge <= self.st.mid_edge {
            return Ok((reason == RouteReason::MidEdge).then_some(reason));
        }
        let Ok(p) = m.to_report(&ctx.ids) else {
            return Ok(None);
        };
        // A new share of the fleet's tasks asks for a route over it from here; otherwise the
        // edge being flown is given up: reaching its end was what cost too much.
        let reassigned = self.take_share(m, ctx);
        if let Some(end) = (self.st.route.as_ref())
            .filter(|_| !reassigned)
            .and_then(|r| {
                r.waypoints
                    .get(self.st.position_index as usize + 1)
                    .copied()
            })
        {
            self.st.abandoned.insert(end);
        }
        let req = self.request(&p);
        let out =
            self.planner
                .plan_from_position(&req, p.position, self.planner.config().solver)?;
        self.st.version += 1;
        self.st.call_no += 1;
        self.st.position_index = 0;
        self.st.route = Some(out.plan);
        self.st.start = Some(p.position);
        self.st.mid_edge = m.mid_edge;
        self.st.sim_time = m.elapsed_s;
        self.st.decided = Some((d, seq + 1, RouteReason::MidEdge));
        Ok(Some(RouteReason::MidEdge))
    }

    /// The time `route` needs from index `from` on: each edge's T_expected, or its planned
    /// path's time where that is longer.
    fn rest_of_route_s(&self, route: &RoutePlan, from: usize) -> f64 {
        route
            .waypoints
            .windows(2)
            .zip(&route.edge_expected_s)
            .skip(from)
            .map(|(w, &expected)| {
                self.st
                    .known
                    .iter()
                    .filter(|&&(a, b, _)| (a, b) == (w[0], w[1]))
                    .fold(expected, |m, &(_, _, t)| m.max(t))
            })
            .sum()
    }

    /// A path report: remember its time, and infeasible edges; if the vehicle waits at an
    /// infeasible edge, decide again.
    fn on_path(&mut self, lp: &LocalPath) -> Result<Option<RouteReason>, RouteError> {
        // (Not the first leg of a mid-edge route: it starts off the graph.)
        if lp.feasible == 1 && lp.route_version == self.st.version && lp.from != 0 {
            self.st
                .known
                .retain(|&(a, b, _)| (a, b) != (lp.from, lp.to));
            self.st.known.push((lp.from, lp.to, lp.t_path_s));
        }
        // The first leg of a mid-edge route is no graph edge: nothing to drop.
        if lp.feasible == 1 || lp.route_version != self.st.version || lp.from == 0 {
            return Ok(None);
        }
        self.st
            .blocked
            .insert((lp.from.min(lp.to), lp.from.max(lp.to)));
        if !self
            .st
            .seen_infeasible
            .insert((lp.route_version, lp.edge_index, lp.path_id))
        {
            return Ok(None);
        }
        let (Some((pd, p)), Some((d, seq, _))) = (self.st.progress.clone(), self.st.decided) else {
            return Ok(None);
        };
        let waiting_here = p.current_waypoint == lp.from
            && lp.edge_index == self.st.position_index
            && lp.path_id == 0
            && pd == d;
        if !waiting_here {
            return Ok(None);
        }
        let reason = if self.st.infeasible_here < MAX_INFEASIBLE_REPLANS {
            self.st.infeasible_here += 1;
            self.replan(&p)?;
            RouteReason::EdgeInfeasible
        } else {
            RouteReason::BestEffort
        };
        self.st.decided = Some((d, seq + 1, reason));
        Ok(Some(reason))
    }
}

/// The route planner's subscribers.
struct RouteInputs {
    progress: Subscriber<MissionProgress>,
    path: Subscriber<LocalPath>,
}

impl Inputs for RouteInputs {
    fn wake_sources(&self) -> Vec<WakeSource<'_>> {
        vec![self.progress.wake_source(), self.path.wake_source()]
    }
    fn has_samples(&self) -> bool {
        self.progress.has_samples() || self.path.has_samples()
    }
    fn rejected(&self) -> u64 {
        self.progress.rejected_count() + self.path.rejected_count()
    }
    fn report(&self, stats: &mut RoleStats) {
        stats.add_subscriber(&self.progress);
        stats.add_subscriber(&self.path);
    }
}

/// The route planner's behaviour on the bus.
struct RouteNode {
    ctx: RoleContext,
    d: Decisions,
    route_pub: Publisher<Route>,
    mission_over: bool,
}

impl RoleLogic for RouteNode {
    type Inputs = RouteInputs;
    type Error = NodeError;

    fn turn(&mut self, inputs: &RouteInputs) -> Result<Turn, NodeError> {
        let s = &self.ctx.scenario;
        // Path reports first: a decision at a waypoint must see every report sent before it.
        for lp in inputs.path.collect_checked(|p| check_path(s, p))? {
            match self.d.on_path(&lp) {
                Ok(Some(reason)) => {
                    save_state(&self.ctx, &self.d.st)?;
                    publish_decision(&mut self.route_pub, &self.d.st, reason)?;
                }
                Ok(None) => {}
                Err(e) => inputs.path.reject_content("unplannable", &e.to_string()),
            }
        }
        for p in inputs.progress.collect_checked(|p| check_progress(s, p))? {
            if p.mission_status().is_some_and(|s| s.is_final()) {
                self.mission_over = true;
            }
            match self.d.on_progress(&p, &self.ctx) {
                Ok(Some(reason)) => {
                    save_state(&self.ctx, &self.d.st)?;
                    publish_decision(&mut self.route_pub, &self.d.st, reason)?;
                }
                Ok(None) => {}
                // A report no route can answer (it passed the protocol checks, so the graph
                // itself is cut): counted and logged, never a crash loop.
                Err(e) => inputs
                    .progress
                    .reject_content("unplannable", &e.to_string()),
            }
        }
        Ok(Turn {
            sim_time_s: self.d.st.sim_time,
            mission_over: self.mission_over,
            wait: self.ctx.wait_slice(),
        })
    }

    fn refresh(&self) {
        self.route_pub.refresh();
    }
}

pub fn run(ctx: RoleContext) -> Result<Exit, NodeError> {
    let bus = Bus::join(&ctx.run, &ctx.key, ctx.role.as_str(), true)?;
    let inputs = RouteInputs {
        progress: Subscriber::new(&bus, ctx.ids)?,
        path: Subscriber::new(&bus, ctx.ids)?,
    };
    let st: DecisionState = load_state(&ctx)?.unwrap_or_default();
    // Resumed after a reallocation: the share it was planning over.
    let planner = Decisions::planner_for(&ctx, st.task_set, &st.tasks)
        .unwrap_or_else(|| RoutePlanner::new(&ctx.mission, &ctx.scenario));
    let mut logic = RouteNode {
        d: Decisions { planner, st },
        route_pub: Publisher::new(&bus)?,
        ctx,
        mission_over: false,
    };
    if let Some((_, _, reason)) = logic.d.st.decided {
        // Resumed: the decision may not have reached anyone before the crash.
        eprintln!(
            "route-planner: resuming at route version {}",
            logic.d.st.version
        );
        publish_decision(&mut logic.route_pub, &logic.d.st, reason)?;
    }
    let ctx = logic.ctx.clone();
    run_role(&ctx, &inputs, &mut logic)
}

fn publish_decision(
    publisher: &mut Publisher<Route>,
    st: &DecisionState,
    reason: RouteReason,
) -> Result<(), NodeError> {
    let (Some(route), Some((decision_for, decision_seq, _))) = (&st.route, st.decided) else {
        return Ok(());
    };
    let (version, call_no, position_index) = (st.version, st.call_no, st.position_index);
    // A mid-edge route starts at the vehicle's position (waypoint 0 of the route).
    let start = match route.waypoints.first() {
        Some(0) => st.start.unwrap_or_default(),
        _ => [0.0; 3],
    };
    publisher
        .publish(st.sim_time, |r: &mut Route| {
            r.start_position = start;
            r.version = version;
            r.reason = reason as u32;
            r.decision_for = decision_for;
            r.decision_seq = decision_seq;
            r.position_index = position_index;
            r.call_no = call_no;
            r.write_plan(route)
        })
        .map_err(IpcError::from)?;
    Ok(())
}
