//! The vehicle-emulator process: owns the sim clock and plays vehicle and ocean on iceoryx2.
//!
//! Subscribes to `route`, `local_path` and `path_ack`; publishes `vehicle_state`,
//! `mission_progress`, `obstacle_snapshot` and `heartbeat`.
//!
//! * Lockstep: the world runs as fast as it can and stops whenever it needs an answer (a route
//!   decision at a waypoint, the next edge's path, the verdict on a snapshot); the process then
//!   blocks in a WaitSet.
//! * Real time: sim time follows the wall clock × `realtime_factor`; without a path the vehicle
//!   holds station and the time is spent.
//!
//! At every waypoint the world is checkpointed into the run directory; an emulator started
//! with `--resume` continues from it and re-announces the waypoint.

use std::time::{Duration, Instant};

use shared_types::clock::monotonic_ns;
use shared_types::ipc::{
    IpcError, PublishError, Publisher, Subscriber, TopicLatency, WaitOutcome, Waiter, create_node,
};
use shared_types::messages::{
    LocalPath, MissionProgress, MissionStatus, ObstacleSnapshot, PathAck, Route, VehicleState,
};
use shared_types::node::{Heartbeater, LINGER, RoleContext, RoleStats, WAIT_SLICE, write_stats};

use crate::checkpoint::{self, Checkpoint, CheckpointError};
use crate::world::{AckIn, Output, PathIn, Phase, RouteIn, World, WorldConfig};

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("cannot publish {0}: {1}")]
    Message(&'static str, String),
    #[error("cannot write emulator statistics: {0}")]
    Stats(#[from] std::io::Error),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    MissionOver(MissionStatus),
    Terminated,
}

/// Steps run between checks for messages and signals in lockstep.
const LOCKSTEP_CHUNK: u64 = 4000;

struct Publishers {
    state: Publisher<VehicleState>,
    progress: Publisher<MissionProgress>,
    snapshot: Publisher<ObstacleSnapshot>,
}

fn fill_err<E: std::fmt::Display>(what: &'static str) -> impl Fn(PublishError<E>) -> NodeError {
    move |e| match e {
        PublishError::Ipc(e) => NodeError::Ipc(e),
        PublishError::Fill(e) => NodeError::Message(what, e.to_string()),
    }
}

fn publish(p: &mut Publishers, out: &Output) -> Result<(), NodeError> {
    match out {
        Output::Progress(g) => {
            p.progress
                .publish(g.sim_time_s, |m: &mut MissionProgress| {
                    m.status = g.status as u32;
                    m.route_version = g.route_version;
                    m.edges_done = g.edges_done;
                    m.collisions = g.collisions;
                    m.write_report(&g.report)
                })
                .map_err(fill_err("MissionProgress"))?;
        }
        Output::Snapshot(s) => {
            p.snapshot
                .publish(s.sim_time_s, |m: &mut ObstacleSnapshot| {
                    m.snapshot_no = s.snapshot_no;
                    m.route_version = s.route_version;
                    m.edge_index = s.edge_index;
                    m.path_id = s.path_id;
                    m.depart_time_s = s.depart_time_s;
                    m.vehicle_position = s.vehicle_position;
                    m.write_estimates(&s.obstacles)
                })
                .map_err(fill_err("ObstacleSnapshot"))?;
        }
        Output::State(v) => {
            let msg = VehicleState {
                position: v.position,
                attitude: v.attitude,
                velocity: v.velocity,
                cross_track_m: v.cross_track_m,
                route_version: v.route_version,
                edge_index: v.edge_index,
                from: v.from,
                to: v.to,
                path_id: v.path_id,
                following: u32::from(v.following),
                ..Default::default()
            };
            p.state.publish_copy(v.sim_time_s, &msg)?;
        }
        Output::Collision {
            obstacle,
            sim_time_s,
            position,
        } => {
            eprintln!(
                "vehicle-emulator: COLLISION with obstacle {obstacle} at t = {sim_time_s:.1} s, position ({:.1}, {:.1}, {:.1})",
                position[0], position[1], position[2]
            );
        }
    }
    Ok(())
}

/// Re-plan reaction: from publishing the MissionProgress that triggered a re-plan to
/// receiving the new route's first path.
#[derive(Default)]
struct Reaction {
    progress_sent: Option<(u32, u64)>,
    awaiting: Option<(u32, u64)>,
    hist: TopicLatency,
}

pub fn run(ctx: RoleContext) -> Result<Exit, NodeError> {
    let node = create_node(&ctx.run, ctx.role.as_str(), true)?;
    let route_sub = Subscriber::<Route>::new(&node, &ctx.run, ctx.ids)?;
    let path_sub = Subscriber::<LocalPath>::new(&node, &ctx.run, ctx.ids)?;
    let ack_sub = Subscriber::<PathAck>::new(&node, &ctx.run, ctx.ids)?;
    let mut pubs = Publishers {
        state: Publisher::new(&node, &ctx.run)?,
        progress: Publisher::new(&node, &ctx.run)?,
        snapshot: Publisher::new(&node, &ctx.run)?,
    };
    let mut heartbeat = Heartbeater::new(&node, &ctx)?;
    let waiter = Waiter::new(true)?;
    let _guards = waiter.attach(&[
        route_sub.listener(),
        path_sub.listener(),
        ack_sub.listener(),
    ])?;

    let cfg = WorldConfig::new(&ctx.mission, &ctx.scenario);
    let seed = ctx.mission.simulation.seed;
    let restored = match &ctx.run_dir {
        Some(dir) if ctx.resume => checkpoint::read(dir, seed)?,
        _ => None,
    };
    let mut world = match restored {
        Some(cp) => {
            eprintln!(
                "vehicle-emulator: resuming from checkpoint at t = {:.1} s",
                cp.state.step as f64 * cfg.dt
            );
            let w = World::restore(cfg, cp.state);
            // Re-announce the waypoint so the planners answer it again.
            let progress = Output::Progress(w.progress());
            publish(&mut pubs, &progress)?;
            w
        }
        None => {
            let mut w = World::new(cfg);
            for o in w.start() {
                publish(&mut pubs, &o)?;
            }
            w
        }
    };
    let mut reaction = Reaction {
        progress_sent: Some((world.progress().edges_done, monotonic_ns())),
        ..Default::default()
    };
    let lockstep = world.cfg.lockstep;
    let factor = ctx.mission.simulation.realtime_factor;
    let wall0 = Instant::now();
    let step0 = world.st.step;
    let mut finished_at: Option<Instant> = None;
    let exit = loop {
        for r in route_sub.collect()? {
            let Ok(plan) = r.to_plan(&ctx.ids) else {
                continue;
            };
            let Some(reason) = r.route_reason() else {
                continue;
            };
            if reason.is_replan()
                && let Some((d, t)) = reaction.progress_sent
                && d == r.decision_for
            {
                reaction.awaiting = Some((r.version, t));
            }
            world.on_route(RouteIn {
                version: r.version,
                reason,
                decision_for: r.decision_for,
                decision_seq: r.decision_seq,
                waypoints: plan.waypoints,
                edge_expected_s: plan.edge_expected_s,
            });
        }
        for p in path_sub.collect()? {
            let Ok(plan) = p.to_plan(&ctx.ids) else {
                continue;
            };
            if let Some((v, t)) = reaction.awaiting
                && p.route_version == v
                && p.edge_index == 0
            {
                reaction
                    .hist
                    .record_value_ns(monotonic_ns().saturating_sub(t));
                reaction.awaiting = None;
            }
            world.on_path(PathIn {
                route_version: p.route_version,
                edge_index: p.edge_index,
                path_id: p.path_id,
                t_expected_s: p.t_expected_s,
                plan,
            });
        }
        for a in ack_sub.collect()? {
            world.on_ack(AckIn {
                snapshot_no: a.snapshot_no,
                route_version: a.route_version,
                edge_index: a.edge_index,
                path_id: a.path_id,
                still_valid: a.still_valid == 1,
            });
        }
        let budget = if lockstep {
            LOCKSTEP_CHUNK
        } else {
            let target = step0 + (wall0.elapsed().as_secs_f64() * factor / world.cfg.dt) as u64;
            target.saturating_sub(world.st.step)
        };
        let outs = world.advance(budget);
        for o in &outs {
            if let Output::Progress(g) = o {
                // Checkpoint first: a waypoint anyone has heard of must survive a crash, or
                // a restarted emulator would announce an older one the planners have passed.
                // `advance` stops at a waypoint, so the world is in exactly that state.
                if let Some(dir) = &ctx.run_dir {
                    checkpoint::write(
                        dir,
                        &Checkpoint {
                            seed,
                            mission_name: ctx.mission.name.clone(),
                            state: world.st.clone(),
                        },
                    )?;
                }
                reaction.progress_sent = Some((g.edges_done, monotonic_ns()));
            }
            publish(&mut pubs, o)?;
        }
        if world.phase() == Phase::Done && finished_at.is_none() {
            finished_at = Some(Instant::now());
        }
        let rejected =
            route_sub.stats().rejected + path_sub.stats().rejected + ack_sub.stats().rejected;
        heartbeat.tick(world.now(), rejected)?;
        pubs.progress.refresh();
        pubs.snapshot.refresh();
        if finished_at.is_some_and(|t| t.elapsed() > LINGER) {
            break Exit::MissionOver(world.st.status);
        }
        // Keep running without blocking while the world can make progress.
        let can_run =
            world.phase() == Phase::Driving || (!lockstep && world.phase() != Phase::Done);
        let timeout = if lockstep && can_run {
            Duration::ZERO
        } else if lockstep {
            WAIT_SLICE
        } else {
            // Real time: wake for the next step.
            Duration::from_secs_f64((world.cfg.dt / factor).min(WAIT_SLICE.as_secs_f64()))
        };
        let ready = || route_sub.has_samples() || path_sub.has_samples() || ack_sub.has_samples();
        if waiter.wait_hybrid(timeout, ready)? == WaitOutcome::Terminate {
            break Exit::Terminated;
        }
    };
    let mut stats = RoleStats::for_role(&ctx);
    stats.add_subscriber(&route_sub);
    stats.add_subscriber(&path_sub);
    stats.add_subscriber(&ack_sub);
    stats
        .extra
        .insert("replan_reaction".into(), reaction.hist.summary());
    write_stats(&ctx, &stats)?;
    Ok(exit)
}
