//! The route-planner process: the outer layer on iceoryx2.
//!
//! Subscribes to `mission_progress` and `local_path`, publishes `route` and `heartbeat`.
//! At every waypoint it answers the emulator's MissionProgress with a decision: continue the
//! current route, re-plan (paper §3.2.2, Table 1 B "Replan Flag": T_path > T_expected; or the
//! executed edge took longer than T_expected; or the next edge was reported infeasible), or
//! finish. A path planner report that the edge the vehicle waits at is infeasible gets an
//! immediate new decision. Decisions depend only on message contents, so lockstep runs are
//! reproducible.

use std::collections::BTreeSet;
use std::time::Instant;

use shared_types::domain::RoutePlan;
use shared_types::ipc::{
    IpcError, PublishError, Publisher, Subscriber, WaitOutcome, Waiter, create_node,
};
use shared_types::messages::{LocalPath, MissionProgress, MissionStatus, Route, RouteReason};
use shared_types::node::{Heartbeater, LINGER, RoleContext, RoleStats, WAIT_SLICE, write_stats};

use crate::planner::{RouteError, RoutePlanner, RouteRequest};

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("route planning failed: {0}")]
    Plan(#[from] RouteError),
    #[error("cannot write route-planner statistics: {0}")]
    Stats(#[from] std::io::Error),
}

/// How a role run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    MissionOver,
    Terminated,
}

/// Times an infeasible next edge is re-planned around before the best effort is flown.
const MAX_INFEASIBLE_REPLANS: u32 = 2;

struct Decisions {
    planner: RoutePlanner,
    version: u32,
    call_no: u32,
    route: Option<RoutePlan>,
    /// The last MissionProgress decided on: (edges_done, decision_seq).
    decided: Option<(u32, u32)>,
    progress: Option<MissionProgress>,
    blocked: BTreeSet<(u32, u32)>,
    infeasible_here: u32,
    position_index: u32,
}

impl Decisions {
    fn request(&self, p: &MissionProgress) -> RouteRequest {
        RouteRequest {
            from: p.current_waypoint,
            t_available_s: p.t_available_s.max(0.0),
            visited: p.visited.as_slice().to_vec(),
            collected: p
                .collected_tasks
                .as_slice()
                .iter()
                .map(|[a, b]| (*a, *b))
                .collect(),
            blocked_edges: self.blocked.iter().copied().collect(),
            route_version: self.version + 1,
        }
    }

    fn replan(&mut self, p: &MissionProgress) -> Result<(), RouteError> {
        let req = self.request(p);
        let out = self.planner.plan(&req, self.planner.config().solver)?;
        self.version += 1;
        self.call_no += 1;
        self.position_index = 0;
        self.route = Some(out.plan);
        Ok(())
    }

    /// The decision for a new MissionProgress, or None (duplicate, or mission over).
    fn on_progress(&mut self, p: &MissionProgress) -> Result<Option<RouteReason>, RouteError> {
        let status = p.mission_status().unwrap_or(MissionStatus::Running);
        if status.is_final() {
            return Ok(None);
        }
        if self.decided.is_some_and(|(d, _)| d == p.edges_done) {
            return Ok(None);
        }
        self.progress = Some(*p);
        self.infeasible_here = 0;
        let here = p.current_waypoint;
        let replan = self.planner.replan_policy().clone();
        let reason = match &self.route {
            None => RouteReason::Initial,
            Some(route) => {
                let idx = route.waypoints.iter().position(|w| *w == here);
                let next = idx.and_then(|i| route.waypoints.get(i + 1).map(|n| (here, *n)));
                let eps = 1e-6;
                if let Some(i) = idx {
                    self.position_index = i as u32;
                }
                if next.is_none() {
                    // Off the route (cannot happen with a consistent emulator): plan anew.
                    RouteReason::EdgeInfeasible
                } else if next.is_some_and(|(a, b)| self.blocked.contains(&(a.min(b), a.max(b)))) {
                    RouteReason::EdgeInfeasible
                } else if replan.on_slow_path && p.edge_t_path_s > p.edge_t_expected_s + eps {
                    RouteReason::SlowPath
                } else if replan.on_edge_overrun && p.edge_actual_s > p.edge_t_expected_s + eps {
                    RouteReason::EdgeOverrun
                } else {
                    RouteReason::Continue
                }
            }
        };
        if reason != RouteReason::Continue {
            self.replan(p)?;
        }
        self.decided = Some((p.edges_done, 1));
        Ok(Some(reason))
    }

    /// A path report: remember infeasible edges; if the vehicle waits at that edge, decide again.
    fn on_path(&mut self, lp: &LocalPath) -> Result<Option<RouteReason>, RouteError> {
        if lp.feasible == 1 || lp.route_version != self.version {
            return Ok(None);
        }
        self.blocked
            .insert((lp.from.min(lp.to), lp.from.max(lp.to)));
        let (Some(p), Some((d, seq))) = (self.progress, self.decided) else {
            return Ok(None);
        };
        let waiting_here = p.current_waypoint == lp.from
            && lp.edge_index == self.position_index
            && lp.path_id == 0
            && p.edges_done == d;
        if !waiting_here {
            return Ok(None);
        }
        self.decided = Some((d, seq + 1));
        if self.infeasible_here < MAX_INFEASIBLE_REPLANS {
            self.infeasible_here += 1;
            self.replan(&p)?;
            Ok(Some(RouteReason::EdgeInfeasible))
        } else {
            Ok(Some(RouteReason::BestEffort))
        }
    }
}

pub fn run(ctx: RoleContext) -> Result<Exit, NodeError> {
    let node = create_node(&ctx.run, ctx.role.as_str(), true)?;
    let progress_sub = Subscriber::<MissionProgress>::new(&node, &ctx.run, ctx.ids)?;
    let path_sub = Subscriber::<LocalPath>::new(&node, &ctx.run, ctx.ids)?;
    let mut route_pub = Publisher::<Route>::new(&node, &ctx.run)?;
    let mut heartbeat = Heartbeater::new(&node, &ctx)?;
    let waiter = Waiter::new(true)?;
    let _guards = waiter.attach(&[progress_sub.listener(), path_sub.listener()])?;

    let mut d = Decisions {
        planner: RoutePlanner::new(&ctx.mission, &ctx.scenario),
        version: 0,
        call_no: 0,
        route: None,
        decided: None,
        progress: None,
        blocked: BTreeSet::new(),
        infeasible_here: 0,
        position_index: 0,
    };
    let mut finished_at: Option<Instant> = None;
    let mut sim_time = 0.0;
    let exit = loop {
        // Path reports first: a decision at a waypoint must see every report sent before it.
        let mut decisions = Vec::new();
        for lp in path_sub.collect()? {
            if let Some(reason) = d.on_path(&lp)? {
                decisions.push(reason);
            }
        }
        for p in progress_sub.collect()? {
            sim_time = p.elapsed_s;
            if p.mission_status().is_some_and(|s| s.is_final()) && finished_at.is_none() {
                finished_at = Some(Instant::now());
            }
            if let Some(reason) = d.on_progress(&p)? {
                decisions.push(reason);
            }
        }
        for reason in decisions {
            publish_decision(&mut route_pub, &d, reason, sim_time)?;
        }
        let rejected = progress_sub.stats().rejected + path_sub.stats().rejected;
        heartbeat.tick(sim_time, rejected)?;
        route_pub.refresh();
        if finished_at.is_some_and(|t| t.elapsed() > LINGER) {
            break Exit::MissionOver;
        }
        if waiter.wait(WAIT_SLICE)? == WaitOutcome::Terminate {
            break Exit::Terminated;
        }
    };
    let mut stats = RoleStats {
        role: ctx.role.as_str().into(),
        pid: std::process::id(),
        ..Default::default()
    };
    stats.add_topic(
        "mission_progress",
        "MissionProgress",
        &progress_sub.stats(),
        &progress_sub.rejected(),
    );
    stats.add_topic(
        "local_path",
        "LocalPath",
        &path_sub.stats(),
        &path_sub.rejected(),
    );
    write_stats(&ctx, &stats)?;
    Ok(exit)
}

fn publish_decision(
    publisher: &mut Publisher<Route>,
    d: &Decisions,
    reason: RouteReason,
    sim_time: f64,
) -> Result<(), NodeError> {
    let Some(route) = &d.route else {
        return Ok(());
    };
    let Some((decision_for, decision_seq)) = d.decided else {
        return Ok(());
    };
    let (version, call_no, position_index) = (d.version, d.call_no, d.position_index);
    publisher
        .publish(sim_time, |r: &mut Route| {
            r.version = version;
            r.reason = reason as u32;
            r.decision_for = decision_for;
            r.decision_seq = decision_seq;
            r.position_index = position_index;
            r.call_no = call_no;
            r.write_plan(route)
        })
        .map_err(|e| match e {
            PublishError::Ipc(e) => NodeError::Ipc(e),
            PublishError::Fill(e) => NodeError::Ipc(IpcError::Publish {
                service: "route".into(),
                reason: e.to_string(),
            }),
        })?;
    Ok(())
}
