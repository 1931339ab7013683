//! The path-planner process: the inner layer on iceoryx2.
//!
//! Subscribes to `route`, `obstacle_snapshot` and `mission_progress`; publishes `local_path`,
//! `path_ack` and `heartbeat`.
//!
//! * A new route version: plan its first edge from the vehicle's waypoint, then the second
//!   one ahead of time (pipelined), for the departure time predicted from the first path.
//! * A "continue" decision at a waypoint: make sure the edge about to start has a path and
//!   pipeline the one after it.
//! * Every obstacle snapshot: re-validate the path being flown against what the vehicle now
//!   knows ([`crate::checker::still_valid`]); if it conflicts, re-plan from the vehicle's
//!   position and publish the replacement before acknowledging. The emulator waits for the
//!   acknowledgement in lockstep mode.
//!
//! Within one wake-up, routes are handled before snapshots, so a snapshot is always judged
//! against the decision that preceded it.

use std::collections::BTreeMap;
use std::time::Instant;

use shared_types::domain::{ObstacleEstimate, PathPlan};
use shared_types::ipc::{
    IpcError, PublishError, Publisher, Subscriber, WaitOutcome, Waiter, create_node,
};
use shared_types::messages::{
    LocalPath, MissionProgress, ObstacleSnapshot, PathAck, PathReason, Route, RouteReason,
};
use shared_types::node::{Heartbeater, LINGER, RoleContext, RoleStats, WAIT_SLICE, write_stats};
use shared_types::obstacle::drift_sigma_growth;

use crate::checker::{Validity, still_valid};
use crate::planner::{PathPlanner, PathRequest};

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("cannot publish {0}: {1}")]
    Message(&'static str, String),
    #[error("cannot write path-planner statistics: {0}")]
    Stats(#[from] std::io::Error),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    MissionOver,
    Terminated,
}

#[derive(Debug, Clone)]
struct Planned {
    plan: PathPlan,
    path_id: u32,
}

#[derive(Debug, Clone)]
struct RouteView {
    version: u32,
    waypoints: Vec<u32>,
    expected: Vec<f64>,
}

/// A path to publish.
struct Publish {
    version: u32,
    edge_index: u32,
    path_id: u32,
    reason: PathReason,
    t_expected: f64,
    snapshot_no: u64,
    call_no: u32,
    plan: PathPlan,
}

struct Inner {
    ctx: RoleContext,
    planner: PathPlanner,
    growth: f64,
    route: Option<RouteView>,
    paths: BTreeMap<(u32, u32), Planned>,
    knowledge: Vec<ObstacleEstimate>,
    snapshot_no: u64,
    call_no: u32,
}

impl Inner {
    fn obstacles_for(
        &self,
        from: u32,
        to: u32,
        depart: f64,
        mid_edge: bool,
    ) -> Vec<ObstacleEstimate> {
        let specs = self
            .ctx
            .scenario
            .edge_obstacles(&self.ctx.mission, from, to);
        let mut out: Vec<ObstacleEstimate> = specs
            .iter()
            .map(|s| {
                let prior = ObstacleEstimate::from_spec(s, depart, self.growth);
                // On the edge being flown, what the vehicle has sensed replaces the map.
                if mid_edge {
                    self.knowledge
                        .iter()
                        .find(|k| k.id == s.id)
                        .copied()
                        .unwrap_or(prior)
                } else {
                    prior
                }
            })
            .collect();
        // Obstacles of other live edges (e.g. the previous edge's drifting ones).
        for k in &self.knowledge {
            if !specs.iter().any(|s| s.id == k.id) {
                out.push(*k);
            }
        }
        out
    }

    fn plan_edge(
        &mut self,
        version: u32,
        edge_index: u32,
        start: Option<[f64; 3]>,
        depart: f64,
        path_id: u32,
        reason: PathReason,
    ) -> Option<Publish> {
        let route = self.route.as_ref()?;
        let k = edge_index as usize;
        let (from, to) = (*route.waypoints.get(k)?, *route.waypoints.get(k + 1)?);
        let t_expected = route.expected.get(k).copied().unwrap_or(0.0);
        let s = &self.ctx.scenario;
        let start_pos = start.or_else(|| s.waypoint(from).map(|w| w.pos()))?;
        let end_pos = s.waypoint(to)?.pos();
        let req = PathRequest {
            from,
            to,
            start: start_pos,
            end: end_pos,
            depart_time_s: depart,
            obstacles: self.obstacles_for(from, to, depart, start.is_some()),
            keys: [
                u64::from(version),
                u64::from(edge_index),
                u64::from(path_id),
            ],
        };
        let out = self.planner.plan(&req);
        self.call_no += 1;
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
        self.paths.insert(
            (version, edge_index),
            Planned {
                plan: out.plan.clone(),
                path_id,
            },
        );
        Some(Publish {
            version,
            edge_index,
            path_id,
            reason,
            t_expected,
            snapshot_no: self.snapshot_no,
            call_no: self.call_no,
            plan: out.plan,
        })
    }

    /// Make sure edge `k` has a path, and pipeline edge `k + 1`.
    fn prepare(&mut self, version: u32, k: u32, now: f64) -> Vec<Publish> {
        let mut out = Vec::new();
        let depart_next = match self.paths.get(&(version, k)) {
            Some(p) => p.plan.depart_time_s + p.plan.t_path_s,
            None => match self.plan_edge(version, k, None, now, 0, PathReason::Initial) {
                Some(p) => {
                    let t = p.plan.depart_time_s + p.plan.t_path_s;
                    out.push(p);
                    t
                }
                None => return out,
            },
        };
        if !self.paths.contains_key(&(version, k + 1))
            && let Some(p) =
                self.plan_edge(version, k + 1, None, depart_next, 0, PathReason::Initial)
        {
            out.push(p);
        }
        out
    }

    fn on_route(&mut self, r: &Route) -> Vec<Publish> {
        let reason = r.route_reason();
        if reason == Some(RouteReason::Finished) {
            return Vec::new();
        }
        let now = r.header.sim_time_s;
        let newer = self
            .route
            .as_ref()
            .is_none_or(|cur| r.version > cur.version);
        if newer {
            self.route = Some(RouteView {
                version: r.version,
                waypoints: r.waypoints.as_slice().to_vec(),
                expected: r.edge_expected_s.as_slice().to_vec(),
            });
            self.paths.retain(|(v, _), _| *v == r.version);
            return self.prepare(r.version, 0, now);
        }
        if self
            .route
            .as_ref()
            .is_some_and(|cur| cur.version == r.version)
        {
            return self.prepare(r.version, r.position_index, now);
        }
        Vec::new()
    }

    /// Judge the active path against a snapshot: (ack, replacement path).
    fn on_snapshot(&mut self, s: &ObstacleSnapshot) -> (PathAck, Option<Publish>) {
        self.snapshot_no = s.snapshot_no;
        self.knowledge = s.to_estimates(&self.ctx.ids).unwrap_or_default();
        let mut ack = PathAck {
            snapshot_no: s.snapshot_no,
            route_version: s.route_version,
            edge_index: s.edge_index,
            path_id: s.path_id,
            still_valid: 1,
            ..Default::default()
        };
        let Some(active) = self.paths.get(&(s.route_version, s.edge_index)).cloned() else {
            return (ack, None);
        };
        ack.path_id = active.path_id;
        let now = s.header.sim_time_s;
        // Samples as flown: the emulator re-timed them to the actual departure.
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
        let obstacles = self.planner.planned_obstacles(&self.knowledge);
        match still_valid(&samples, now, &obstacles, self.planner.safety_margin()) {
            Validity::Valid => (ack, None),
            Validity::Conflict { .. } => {
                let replacement = self.plan_edge(
                    s.route_version,
                    s.edge_index,
                    Some(s.vehicle_position),
                    now,
                    active.path_id + 1,
                    PathReason::ObstacleChange,
                );
                if let Some(p) = &replacement {
                    ack.path_id = p.path_id;
                    ack.still_valid = 0;
                }
                (ack, replacement)
            }
        }
    }
}

pub fn run(ctx: RoleContext) -> Result<Exit, NodeError> {
    let node = create_node(&ctx.run, ctx.role.as_str(), true)?;
    let route_sub = Subscriber::<Route>::new(&node, &ctx.run, ctx.ids)?;
    let snapshot_sub = Subscriber::<ObstacleSnapshot>::new(&node, &ctx.run, ctx.ids)?;
    let progress_sub = Subscriber::<MissionProgress>::new(&node, &ctx.run, ctx.ids)?;
    let mut path_pub = Publisher::<LocalPath>::new(&node, &ctx.run)?;
    let mut ack_pub = Publisher::<PathAck>::new(&node, &ctx.run)?;
    let mut heartbeat = Heartbeater::new(&node, &ctx)?;
    let waiter = Waiter::new(true)?;
    let _guards = waiter.attach(&[
        route_sub.listener(),
        snapshot_sub.listener(),
        progress_sub.listener(),
    ])?;
    let growth = drift_sigma_growth(ctx.mission.current.sigma_mps, ctx.mission.simulation.dt_s);
    let mut inner = Inner {
        planner: PathPlanner::new(&ctx.mission),
        ctx: ctx.clone(),
        growth,
        route: None,
        paths: BTreeMap::new(),
        knowledge: Vec::new(),
        snapshot_no: 0,
        call_no: 0,
    };
    let mut finished_at: Option<Instant> = None;
    let mut sim_time = 0.0;
    let exit = loop {
        for r in route_sub.collect()? {
            sim_time = r.header.sim_time_s;
            for p in inner.on_route(&r) {
                publish_path(&mut path_pub, &p, sim_time)?;
            }
        }
        for s in snapshot_sub.collect()? {
            sim_time = s.header.sim_time_s;
            let (ack, replacement) = inner.on_snapshot(&s);
            if let Some(p) = replacement {
                publish_path(&mut path_pub, &p, sim_time)?;
            }
            ack_pub.publish_copy(sim_time, &ack)?;
        }
        for p in progress_sub.collect()? {
            if p.mission_status().is_some_and(|s| s.is_final()) && finished_at.is_none() {
                finished_at = Some(Instant::now());
            }
        }
        let rejected = route_sub.stats().rejected
            + snapshot_sub.stats().rejected
            + progress_sub.stats().rejected;
        heartbeat.tick(sim_time, rejected)?;
        path_pub.refresh();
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
    stats.add_topic("route", "Route", &route_sub.stats(), &route_sub.rejected());
    stats.add_topic(
        "obstacle_snapshot",
        "ObstacleSnapshot",
        &snapshot_sub.stats(),
        &snapshot_sub.rejected(),
    );
    stats.add_topic(
        "mission_progress",
        "MissionProgress",
        &progress_sub.stats(),
        &progress_sub.rejected(),
    );
    write_stats(&ctx, &stats)?;
    Ok(exit)
}

fn publish_path(
    publisher: &mut Publisher<LocalPath>,
    p: &Publish,
    sim_time: f64,
) -> Result<(), NodeError> {
    publisher
        .publish(sim_time, |m: &mut LocalPath| {
            m.route_version = p.version;
            m.edge_index = p.edge_index;
            m.path_id = p.path_id;
            m.reason = p.reason as u32;
            m.call_no = p.call_no;
            m.snapshot_no = p.snapshot_no;
            m.t_expected_s = p.t_expected;
            m.write_plan(&p.plan)
        })
        .map_err(|e| match e {
            PublishError::Ipc(e) => NodeError::Ipc(e),
            PublishError::Fill(e) => NodeError::Message("LocalPath", e.to_string()),
        })?;
    Ok(())
}
