//! The path-planner process: the inner layer on iceoryx2.
//!
//! Subscribes to `route`, `obstacle_snapshot` and `mission_progress`; publishes `local_path`,
//! `path_ack` and `heartbeat`.
//!
//! * A new route version: plan its first edge from the vehicle's waypoint, then the second
//!   one ahead of time (pipelined), for the departure time predicted from the first path.
//! * A "continue" decision at a waypoint: make sure the edge about to start has a path and
//!   pipeline the one after it.
//! * Every obstacle snapshot: re-validate the path being flown (the snapshot names it)
//!   against what the vehicle now knows ([`crate::checker::still_valid`]); if it conflicts,
//!   re-plan from the vehicle's position and publish the replacement before acknowledging.
//!   The emulator waits for the acknowledgement in lockstep mode.
//!
//! Within one wake-up, routes are handled before snapshots, so a snapshot is always judged
//! against the decision that preceded it.
//!
//! Its state (every path of the current route, what it knows of the obstacles, its verdicts)
//! is saved in the run directory after every change; a restarted path planner (`--resume`)
//! reloads it and publishes the current route's paths and its last verdict again (receivers
//! ignore repeats). A snapshot judged before gets the same verdict again, so an emulator
//! replaying an edge from its checkpoint sees exactly the answers of the first time.

use std::sync::Arc;

use serde::{Deserialize, Serialize};
use shared_types::domain::{ObstacleEstimate, PathPlan};
use shared_types::ipc::{Bus, IpcError, Publisher, Subscriber, WakeSource};
use shared_types::messages::{
    LocalPath, MissionProgress, ObstacleSnapshot, PathAck, PathReason, Route, RouteReason,
};
use shared_types::node::{
    Exit, Inputs, Journal, RoleContext, RoleLogic, RoleStats, Turn, load_state, run_role,
    save_state,
};
use shared_types::obstacle::ObstacleKind;
use shared_types::protocol::{check_progress, check_route, check_snapshot};
use shared_types::world::WORLD_OBSTACLE_ID_BASE;

use crate::checker::{Validity, penetration_ahead, still_valid};
use crate::planner::{PathPlanner, PathRequest};

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("path-planner state or statistics file: {0}")]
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

/// How often a hold being flown is reviewed (simulation seconds).
const HOLD_REVIEW_S: f64 = 90.0;
/// A review replaces the hold only by a path at least this much faster.
const HOLD_REVIEW_GAIN_S: f64 = 30.0;

/// A wait on a loiter (a plan still blocked after it) is planned anew when it has less than
/// this left (simulation seconds; two snapshot periods).
const WAIT_RENEW_S: f64 = 10.0;

/// The samples of `samples` at or before `leave` (the end of its loiter).
fn waiting_until(samples: &[(f64, [f64; 3])], leave: f64) -> &[(f64, [f64; 3])] {
    &samples[..samples.partition_point(|s| s.0 <= leave)]
}

/// A path as published.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Planned {
    version: u32,
    edge_index: u32,
    path_id: u32,
    reason: PathReason,
    t_expected: f64,
    snapshot_no: u64,
    call_no: u32,
    /// Simulation time of the message that caused this plan (the publish stamp; the same
    /// when the path is sent again after a restart).
    sim_time: f64,
    plan: PathPlan,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct RouteView {
    version: u32,
    waypoints: Vec<u32>,
    expected: Vec<f64>,
    /// Where a mid-edge route's first leg (from waypoint 0) starts.
    #[serde(default)]
    start: Option<[f64; 3]>,
}

/// One planning call: which path, from where, for when.
struct Job {
    version: u32,
    edge_index: u32,
    /// Mid-edge re-plan from the vehicle's position; `None` = from the edge's waypoint.
    start: Option<[f64; 3]>,
    depart: f64,
    path_id: u32,
    reason: PathReason,
    /// Simulation time of the message that caused the call.
    sim_time: f64,
    /// When the path found replaces the one in force.
    adopt: Adopt,
    /// Planned ahead, while the vehicle flies (else the vehicle waits for it).
    ahead: bool,
}

/// When a re-plan's path is published.
enum Adopt {
    /// Whatever is found.
    Always,
    /// Only a clear path faster than this (s); its holds fit in it too.
    IfFaster(f64),
    /// A clear path, or one that reaches no deeper into the obstacles that stay where they
    /// are (static and uncertain) than the rest of the path in force (`active`, its samples
    /// as flown, from `now`), both measured alike against the call's obstacles. A conflict
    /// with a moving obstacle's prediction may resolve as it comes closer (and holds and
    /// waits answer it); one with a charted obstacle does not. Seed 1233: from a gap between
    /// obstacles, every re-plan dodging a moving one's prediction 50 s ahead cut through a
    /// charted one's bound instead, each from deeper in, until the vehicle touched it.
    IfNoDeeper {
        active: Vec<(f64, [f64; 3])>,
        now: f64,
    },
}

/// Verdicts remembered for snapshots that may be asked about again.
const ACK_MEMORY: usize = 512;

/// Everything the path planner knows; saved after every change.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct PlannerState {
    route: Option<RouteView>,
    /// Every path of the current route version, in publication order.
    paths: Vec<Planned>,
    knowledge: Vec<ObstacleEstimate>,
    snapshot_no: u64,
    call_no: u32,
    /// Verdicts given: (snapshot number, path id in force, still valid).
    acks: Vec<(u64, u32, u32)>,
    /// The last route decision handled: (route version, index of the vehicle's waypoint).
    decided: Option<(u32, u32)>,
    /// Edge still to pipeline: (route version, edge index, predicted departure, decision time).
    next: Option<(u32, u32, f64, f64)>,
    /// Simulation time of the last review of a hold being flown ([`HOLD_REVIEW_S`]).
    #[serde(default)]
    hold_reviewed_at: Option<f64>,
    /// The latest curve planned from each waypoint edge, any route version: a re-plan of the
    /// edge starts from it ([`PathRequest::warm_start`]).
    #[serde(default)]
    warm: Vec<WarmStart>,
}

/// Edges whose latest curve is kept for warm starts (the oldest is forgotten first): more
/// than a route re-planned a few times touches.
const WARM_STARTS_KEPT: usize = 64;

/// An edge's latest curve, leaving its waypoint `from`.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct WarmStart {
    from: u32,
    to: u32,
    control_points: Vec<[f64; 3]>,
}

impl PlannerState {
    fn path(&self, version: u32, edge_index: u32, path_id: u32) -> Option<&Planned> {
        self.paths
            .iter()
            .find(|p| p.version == version && p.edge_index == edge_index && p.path_id == path_id)
    }
    fn warm_start(&self, from: u32, to: u32) -> Option<Vec<[f64; 3]>> {
        self.warm
            .iter()
            .find(|w| w.from == from && w.to == to)
            .map(|w| w.control_points.clone())
    }

    /// Remember `plan` as its edge's latest curve, if it leaves a waypoint and was clear.
    fn remember_curve(&mut self, plan: &PathPlan, mid_edge: bool) {
        if mid_edge || !plan.feasible {
            return;
        }
        self.warm
            .retain(|w| !(w.from == plan.from && w.to == plan.to));
        if self.warm.len() >= WARM_STARTS_KEPT {
            self.warm.remove(0);
        }
        self.warm.push(WarmStart {
            from: plan.from,
            to: plan.to,
            control_points: plan.control_points.clone(),
        });
    }

    fn latest(&self, version: u32, edge_index: u32) -> Option<&Planned> {
        self.paths
            .iter()
            .filter(|p| p.version == version && p.edge_index == edge_index)
            .max_by_key(|p| p.path_id)
    }
}

struct Inner {
    ctx: Arc<RoleContext>,
    /// For calls planned ahead (`path_planner.threads`).
    planner: PathPlanner,
    /// For calls the vehicle waits for (`path_planner.urgent_threads`).
    urgent: PathPlanner,
    st: PlannerState,
}

impl Inner {
    fn obstacles_for(
        &self,
        from: u32,
        to: u32,
        depart: f64,
        mid_edge: bool,
    ) -> Vec<ObstacleEstimate> {
        let prior =
            PathRequest::apriori_obstacles(&self.ctx.mission, &self.ctx.scenario, from, to, depart);
        let known = |id: u32| self.st.knowledge.iter().find(|k| k.id == id).copied();
        let mut out: Vec<ObstacleEstimate> = prior
            .iter()
            .map(|p| {
                // On the edge being flown, what the vehicle has sensed replaces the map; so it
                // does for charted obstacles, in the water since the start.
                if mid_edge || p.id >= WORLD_OBSTACLE_ID_BASE {
                    known(p.id).unwrap_or(*p)
                } else {
                    *p
                }
            })
            .collect();
        // Obstacles already in the water near this edge (e.g. an earlier edge's drifting ones).
        for k in &self.st.knowledge {
            if !prior.iter().any(|p| p.id == k.id) {
                out.push(*k);
            }
        }
        out
    }

    fn plan_edge(&mut self, job: Job) -> Option<Planned> {
        let Job {
            version,
            edge_index,
            start,
            depart,
            path_id,
            reason,
            sim_time,
            adopt,
            ahead,
        } = job;
        if let Some(done) = self.st.path(version, edge_index, path_id) {
            return Some(done.clone());
        }
        let route = self.st.route.as_ref()?;
        let k = edge_index as usize;
        let (from, to) = (*route.waypoints.get(k)?, *route.waypoints.get(k + 1)?);
        let t_expected = route.expected.get(k).copied().unwrap_or(0.0);
        // The first leg of a mid-edge route leaves from where the vehicle stopped.
        let start = start.or(if from == 0 { route.start } else { None });
        let obstacles = self.obstacles_for(from, to, depart, start.is_some());
        let keys = [
            u64::from(version),
            u64::from(edge_index),
            u64::from(path_id),
        ];
        let (m, s) = (&self.ctx.mission, &self.ctx.scenario);
        let mut req = PathRequest::for_edge(m, s, from, to, start, depart, obstacles, keys).ok()?;
        if let Adopt::IfFaster(bound) = adopt {
            req.hold_budget_s = req.hold_budget_s.min(bound);
        }
        if start.is_none() && m.path_planner.warm_start {
            req.warm_start = self.st.warm_start(from, to);
        }
        let planner = if ahead { &self.planner } else { &self.urgent };
        let out = planner.plan(&req);
        let adopted = match &adopt {
            Adopt::Always => true,
            Adopt::IfFaster(bound) => out.plan.feasible && out.plan.t_path_s < *bound,
            Adopt::IfNoDeeper { active, now } => {
                let mut fixed = self.planner.planned_obstacles(&req.obstacles);
                fixed.retain(|o| o.kind != ObstacleKind::Moving);
                out.plan.feasible
                    || penetration_ahead(&out.plan.samples, *now, &fixed)
                        <= penetration_ahead(active, *now, &fixed)
            }
        };
        if !adopted {
            return None;
        }
        self.st.call_no += 1;
        self.st.remember_curve(&out.plan, start.is_some());
        self.log_history(version, edge_index, path_id, from, to, &out.history);
        if !out.plan.feasible {
            let detail: Vec<String> = out
                .conflicts
                .iter()
                .map(|(id, pen)| {
                    let o = req.obstacles.iter().find(|o| o.id == *id);
                    format!(
                        "obstacle {id} ({}, r {:.1} m, sensed {}, seen at t = {:.0} s) penetration {pen:.3}",
                        o.map_or("?", |o| o.kind.as_str()),
                        o.map_or(0.0, |o| o.radius),
                        o.is_some_and(|o| o.sensed),
                        o.map_or(0.0, |o| o.observed_at_s)
                    )
                })
                .collect();
            eprintln!(
                "path-planner: edge {from}-{to} (route v{version}, edge {edge_index}, path {path_id}) infeasible after {} attempt(s): violation {:.4}, dynamics excess {:.4}; {}",
                out.attempts,
                out.plan.violation,
                out.dynamics_excess,
                detail.join("; ")
            );
        }
        if out.plan.hold_s > 0.0 {
            let loiter = out.plan.loiter_samples();
            let first = loiter.first().map_or(0.0, |s| s.1[2]);
            let top = loiter.last().map_or(first, |s| s.1[2]);
            let why = if (top - first).abs() > 1.0 {
                format!("a helix from {first:.0} m to {top:.0} m depth, the edge being too steep")
            } else {
                "a hold until a moving obstacle has passed".to_string()
            };
            eprintln!(
                "path-planner: edge {from}-{to} (route v{version}, edge {edge_index}, path {path_id}) loiters {:.0} s first: {why}",
                out.plan.hold_s
            );
        }
        let planned = Planned {
            version,
            edge_index,
            path_id,
            reason,
            t_expected,
            snapshot_no: self.st.snapshot_no,
            call_no: self.st.call_no,
            sim_time,
            plan: out.plan,
        };
        self.st.paths.push(planned.clone());
        Some(planned)
    }

    /// Append the call's per-iteration history (paper Fig. 7–9) to the run directory's
    /// `path-history.jsonl`, for `auv-stack plot`. Best effort: plotting data only.
    fn log_history(
        &self,
        version: u32,
        edge_index: u32,
        path_id: u32,
        from: u32,
        to: u32,
        history: &[crate::planner::IterationRecord],
    ) {
        use std::io::Write;
        let Some(dir) = &self.ctx.run_dir else { return };
        let line = serde_json::json!({
            "call_no": self.st.call_no,
            "route_version": version,
            "edge_index": edge_index,
            "path_id": path_id,
            "edge": format!("{from}-{to}"),
            "history": history,
        });
        if let Ok(mut f) = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(dir.join("path-history.jsonl"))
        {
            let _ = writeln!(f, "{line}");
        }
    }

    /// Make sure edge `k` has a path, and note that edge `k + 1` is to be pipelined (by
    /// [`Inner::pipeline`], once edge `k`'s path is out: the vehicle waits for that one).
    fn prepare(&mut self, version: u32, k: u32, now: f64) -> Vec<Planned> {
        let mut out = Vec::new();
        let depart_next = match self.st.latest(version, k) {
            Some(p) => p.plan.depart_time_s + p.plan.t_path_s,
            None => match self.plan_edge(Job {
                version,
                edge_index: k,
                start: None,
                depart: now,
                path_id: 0,
                reason: PathReason::Initial,
                sim_time: now,
                adopt: Adopt::Always,
                ahead: false,
            }) {
                Some(p) => {
                    let t = p.plan.depart_time_s + p.plan.t_path_s;
                    out.push(p);
                    t
                }
                None => return out,
            },
        };
        if self.st.latest(version, k + 1).is_none() {
            self.st.next = Some((version, k + 1, depart_next, now));
        }
        out
    }

    /// Plan the edge after the next one, for its predicted departure.
    fn pipeline(&mut self) -> Option<Planned> {
        let (version, k, depart, sim_time) = self.st.next.take()?;
        if self.st.latest(version, k).is_some() {
            return None;
        }
        self.plan_edge(Job {
            version,
            edge_index: k,
            start: None,
            depart,
            path_id: 0,
            reason: PathReason::Initial,
            sim_time,
            adopt: Adopt::Always,
            ahead: true,
        })
    }

    fn on_route(&mut self, r: &Route) -> Vec<Planned> {
        if r.route_reason() == Some(RouteReason::Finished) {
            return Vec::new();
        }
        let now = r.header.sim_time_s;
        let newer = self
            .st
            .route
            .as_ref()
            .is_none_or(|cur| r.version > cur.version);
        if newer {
            self.st.route = Some(RouteView {
                version: r.version,
                waypoints: r.waypoints.as_slice().to_vec(),
                expected: r.edge_expected_s.as_slice().to_vec(),
                start: (r.waypoints.as_slice().first() == Some(&0)).then_some(r.start_position),
            });
            self.st.paths.retain(|p| p.version == r.version);
            self.st.decided = Some((r.version, 0));
            return self.prepare(r.version, 0, now);
        }
        if self
            .st
            .route
            .as_ref()
            .is_some_and(|cur| cur.version == r.version)
        {
            let k = self.st.decided.map_or(0, |(_, k)| k).max(r.position_index);
            self.st.decided = Some((r.version, k));
            let fresh = self.prepare(r.version, r.position_index, now);
            if !fresh.is_empty() {
                return fresh;
            }
            // A decision seen before: the emulator may have restarted and lost the paths in
            // flight, so send them again (it ignores paths it already has).
            let k = r.position_index;
            return [k, k + 1]
                .iter()
                .filter_map(|&e| self.st.latest(r.version, e).cloned())
                .collect();
        }
        Vec::new()
    }

    /// A snapshot of an edge whose route decision has not arrived yet must wait for it: the
    /// decision's pipelined planning has to use the knowledge from before this snapshot, as it
    /// would have if the messages had arrived in the order they were sent.
    fn ready_for(&self, s: &ObstacleSnapshot) -> bool {
        if self.st.acks.iter().any(|a| a.0 == s.snapshot_no) {
            return true;
        }
        match self.st.decided {
            Some((v, k)) => (v, k) >= (s.route_version, s.edge_index),
            None => false,
        }
    }

    /// The verdict on a snapshot, and the replacement path if the active one conflicts.
    fn on_snapshot(&mut self, s: &ObstacleSnapshot) -> (PathAck, Option<Planned>) {
        let mut ack = PathAck {
            snapshot_no: s.snapshot_no,
            route_version: s.route_version,
            edge_index: s.edge_index,
            path_id: s.path_id,
            still_valid: 1,
            ..Default::default()
        };
        // Asked again (an emulator replaying from its checkpoint): the same verdict.
        if let Some(&(_, path_id, valid)) = self.st.acks.iter().find(|a| a.0 == s.snapshot_no) {
            ack.path_id = path_id;
            ack.still_valid = valid;
            let replacement = if valid == 0 {
                self.st
                    .path(s.route_version, s.edge_index, path_id)
                    .cloned()
            } else {
                None
            };
            return (ack, replacement);
        }
        self.st.snapshot_no = s.snapshot_no;
        self.st.knowledge = s.to_estimates(&self.ctx.ids).unwrap_or_default();
        let replacement = self.judge(s);
        if let Some(p) = &replacement {
            ack.path_id = p.path_id;
            ack.still_valid = 0;
        }
        self.st
            .acks
            .push((s.snapshot_no, ack.path_id, ack.still_valid));
        if self.st.acks.len() > ACK_MEMORY {
            self.st.acks.remove(0);
        }
        (ack, replacement)
    }

    /// Re-validate the path the vehicle is flying; re-plan from its position on a conflict.
    fn judge(&mut self, s: &ObstacleSnapshot) -> Option<Planned> {
        let active = self.st.path(s.route_version, s.edge_index, s.path_id)?;
        let now = s.header.sim_time_s;
        // Samples as flown: the emulator re-timed a pipelined path to the actual departure.
        let shift = if active.path_id == 0 {
            s.depart_time_s - active.plan.depart_time_s
        } else {
            0.0
        };
        let samples: Vec<(f64, [f64; 3])> = active
            .plan
            .samples
            .iter()
            .map(|(t, p)| (t + shift, *p))
            .collect();
        let (active_path_id, feasible, hold_s) =
            (active.path_id, active.plan.feasible, active.plan.hold_s);
        let leave = active.plan.depart_time_s + shift + hold_s;
        let obstacles = self.planner.planned_obstacles(&self.st.knowledge);
        let replan = |adopt| Job {
            version: s.route_version,
            edge_index: s.edge_index,
            start: Some(s.vehicle_position),
            depart: now,
            path_id: active_path_id + 1,
            reason: PathReason::ObstacleChange,
            sim_time: now,
            adopt,
            ahead: false,
        };
        let margin = self.planner.safety_margin();
        match still_valid(&samples, now, &obstacles, margin) {
            // Waiting on a loiter for a way into a blocked edge (`wait_first`): while the
            // loiter ahead stays clear, only a clear path replaces it, so the vehicle keeps
            // its circle instead of starting a new one at every snapshot.
            Validity::Conflict { .. }
                if !feasible
                    && hold_s > 0.0
                    && now + WAIT_RENEW_S < leave
                    && still_valid(waiting_until(&samples, leave), now, &obstacles, margin)
                        == Validity::Valid =>
            {
                self.plan_edge(replan(Adopt::IfFaster(f64::INFINITY)))
            }
            Validity::Conflict { .. } => self.plan_edge(replan(Adopt::IfNoDeeper {
                active: samples.clone(),
                now,
            })),
            Validity::Valid => {
                // On a loiter: the obstacle waited for may clear sooner than predicted when
                // the hold was planned (its uncertainty grew with the horizon then).
                let due = self
                    .st
                    .hold_reviewed_at
                    .is_none_or(|t| now - t >= HOLD_REVIEW_S || now < t);
                if hold_s <= 0.0 || now >= leave || !due {
                    return None;
                }
                self.st.hold_reviewed_at = Some(now);
                let remaining = samples.last().map_or(0.0, |l| l.0 - now);
                self.plan_edge(replan(Adopt::IfFaster(remaining - HOLD_REVIEW_GAIN_S)))
            }
        }
    }
}

/// A verdict that kept the path in force, as journaled: enough to restore the state it led
/// to (the obstacle knowledge is replaced wholesale by every snapshot).
#[derive(Debug, Clone, Serialize, Deserialize)]
struct VerdictRecord {
    snapshot_no: u64,
    ack: (u64, u32, u32),
    knowledge: Vec<ObstacleEstimate>,
    hold_reviewed_at: Option<f64>,
}

impl VerdictRecord {
    fn of(st: &PlannerState) -> VerdictRecord {
        VerdictRecord {
            snapshot_no: st.snapshot_no,
            ack: st.acks.last().copied().unwrap_or_default(),
            knowledge: st.knowledge.clone(),
            hold_reviewed_at: st.hold_reviewed_at,
        }
    }

    fn apply(self, st: &mut PlannerState) {
        if st.acks.iter().any(|a| a.0 == self.ack.0) {
            return;
        }
        st.snapshot_no = self.snapshot_no;
        st.knowledge = self.knowledge;
        st.hold_reviewed_at = self.hold_reviewed_at;
        st.acks.push(self.ack);
        if st.acks.len() > ACK_MEMORY {
            st.acks.remove(0);
        }
    }
}

/// The state a restarted path planner continues from: the last full save, then the verdicts
/// journaled after it.
fn resumed_state(ctx: &RoleContext, journal: &Journal) -> Result<PlannerState, NodeError> {
    let mut st: PlannerState = load_state(ctx)?.unwrap_or_default();
    if ctx.resume {
        for r in journal.records::<VerdictRecord>()? {
            r.apply(&mut st);
        }
    }
    Ok(st)
}

/// The path planner's subscribers.
struct PathInputs {
    route: Subscriber<Route>,
    snapshot: Subscriber<ObstacleSnapshot>,
    progress: Subscriber<MissionProgress>,
}

impl Inputs for PathInputs {
    fn wake_sources(&self) -> Vec<WakeSource<'_>> {
        vec![
            self.route.wake_source(),
            self.snapshot.wake_source(),
            self.progress.wake_source(),
        ]
    }
    fn has_samples(&self) -> bool {
        self.route.has_samples() || self.snapshot.has_samples() || self.progress.has_samples()
    }
    fn rejected(&self) -> u64 {
        self.route.rejected_count()
            + self.snapshot.rejected_count()
            + self.progress.rejected_count()
    }
    fn report(&self, stats: &mut RoleStats) {
        stats.add_subscriber(&self.route);
        stats.add_subscriber(&self.snapshot);
        stats.add_subscriber(&self.progress);
    }
}

/// The path planner's behaviour on the bus.
struct PathNode {
    inner: Inner,
    path_pub: Publisher<LocalPath>,
    ack_pub: Publisher<PathAck>,
    /// Verdicts since the state was last saved in full.
    journal: Journal,
    /// Snapshots waiting for the route decision of their edge.
    /// Boxed: a snapshot is 12 KB, moved in and out of the queue by pointer.
    waiting: Vec<Box<ObstacleSnapshot>>,
    sim_time: f64,
    mission_over: bool,
}

impl PathNode {
    /// Resumed: what was published before the crash may not have arrived.
    fn republish(&mut self) -> Result<(), NodeError> {
        eprintln!(
            "path-planner: resuming with {} path(s)",
            self.inner.st.paths.len()
        );
        for p in &self.inner.st.paths {
            publish_path(&mut self.path_pub, p)?;
        }
        if let Some(p) = self.inner.pipeline() {
            self.save()?;
            publish_path(&mut self.path_pub, &p)?;
        }
        if let Some(&(snapshot_no, path_id, still_valid)) = self.inner.st.acks.last() {
            let ack = PathAck {
                snapshot_no,
                path_id,
                still_valid,
                ..Default::default()
            };
            self.ack_pub.publish_copy(self.sim_time, &ack)?;
        }
        Ok(())
    }
}

impl PathNode {
    /// Save the whole state before a path is published (a decision others act on); the
    /// journal's verdicts are in it now.
    fn save(&mut self) -> Result<(), NodeError> {
        save_state(&self.inner.ctx, &self.inner.st)?;
        self.journal.clear()?;
        Ok(())
    }

    /// Judge every waiting snapshot whose route decision has arrived, in order. One that
    /// still waits does not hold up later ones (in lockstep the emulator sends the next
    /// snapshot only after the verdict on this one, so a later one can only be ready if this
    /// one never will be); once a later snapshot has been judged, an earlier one still
    /// waiting is stale and rejected.
    fn judge_waiting(&mut self, inputs: &PathInputs) -> Result<(), NodeError> {
        let mut i = 0;
        while i < self.waiting.len() {
            if !self.inner.ready_for(&self.waiting[i]) {
                i += 1;
                continue;
            }
            let s = self.waiting.remove(i);
            self.sim_time = s.header.sim_time_s;
            let (ack, replacement) = self.inner.on_snapshot(&s);
            match &replacement {
                Some(p) => {
                    self.save()?;
                    publish_path(&mut self.path_pub, p)?;
                }
                // A verdict that keeps the path: a journal record, no fsync.
                None => self.journal.append(&VerdictRecord::of(&self.inner.st))?,
            }
            self.ack_pub.publish_copy(self.sim_time, &ack)?;
            let judged = s.snapshot_no;
            self.waiting.retain(|w| {
                let stale = w.snapshot_no < judged;
                if stale {
                    inputs.snapshot.reject_content(
                        "route_version",
                        &format!(
                            "snapshot {} waits for route version {} that never came, and snapshot {judged} came after it",
                            w.snapshot_no, w.route_version
                        ),
                    );
                }
                !stale
            });
            i = 0;
        }
        Ok(())
    }
}

impl RoleLogic for PathNode {
    type Inputs = PathInputs;
    type Error = NodeError;

    fn turn(&mut self, inputs: &PathInputs) -> Result<Turn, NodeError> {
        let ctx = Arc::clone(&self.inner.ctx);
        let sc = &ctx.scenario;
        for r in inputs.route.collect_checked(|r| check_route(sc, r))? {
            self.sim_time = r.header.sim_time_s;
            let new = self.inner.on_route(&r);
            if !new.is_empty() {
                self.save()?;
            }
            for p in &new {
                publish_path(&mut self.path_pub, p)?;
            }
            if let Some(p) = self.inner.pipeline() {
                self.save()?;
                publish_path(&mut self.path_pub, &p)?;
            }
        }
        let waiting = &mut self.waiting;
        inputs
            .snapshot
            .drain_checked(|o| check_snapshot(sc, o), |o| waiting.push(Box::new(*o)))?;
        self.judge_waiting(inputs)?;
        for p in inputs.progress.collect_checked(|p| check_progress(sc, p))? {
            if p.mission_status().is_some_and(|s| s.is_final()) {
                self.mission_over = true;
            }
        }
        Ok(Turn {
            sim_time_s: self.sim_time,
            mission_over: self.mission_over,
            wait: ctx.wait_slice(),
        })
    }

    fn refresh(&self) {
        self.path_pub.refresh();
        // Verdicts have history too (a restarted bridge must find the ones it missed).
        self.ack_pub.refresh();
    }
}

pub fn run(ctx: RoleContext) -> Result<Exit, NodeError> {
    let bus = Bus::join(&ctx.run, &ctx.key, ctx.role.as_str(), true)?;
    let inputs = PathInputs {
        route: Subscriber::new(&bus, ctx.ids)?,
        snapshot: Subscriber::new(&bus, ctx.ids)?,
        progress: Subscriber::new(&bus, ctx.ids)?,
    };
    let mut journal = Journal::open(&ctx)?;
    let st = resumed_state(&ctx, &journal)?;
    if !ctx.resume {
        journal.clear()?;
    }
    let mut logic = PathNode {
        inner: Inner {
            planner: PathPlanner::new(&ctx.mission).in_world(&ctx.scenario),
            urgent: PathPlanner::new(&ctx.mission)
                .in_world(&ctx.scenario)
                .on_threads(ctx.mission.path_planner.urgent_thread_count()),
            ctx: Arc::new(ctx.clone()),
            st,
        },
        journal,
        path_pub: Publisher::new(&bus)?,
        ack_pub: Publisher::new(&bus)?,
        waiting: Vec::new(),
        sim_time: 0.0,
        mission_over: false,
    };
    if logic.inner.st.route.is_some() {
        logic.republish()?;
    }
    run_role(&ctx, &inputs, &mut logic)
}

fn publish_path(publisher: &mut Publisher<LocalPath>, p: &Planned) -> Result<(), NodeError> {
    publisher
        .publish(p.sim_time, |m: &mut LocalPath| {
            m.route_version = p.version;
            m.edge_index = p.edge_index;
            m.path_id = p.path_id;
            m.reason = p.reason as u32;
            m.call_no = p.call_no;
            m.snapshot_no = p.snapshot_no;
            m.t_expected_s = p.t_expected;
            m.write_plan(&p.plan)
        })
        .map_err(IpcError::from)?;
    Ok(())
}
