//! The vehicle-emulator process: owns the sim clock and plays vehicle and ocean on iceoryx2.
//!
//! Subscribes to `route`, `local_path` and `path_ack`; publishes `vehicle_state`,
//! `mission_progress`, `obstacle_snapshot` and `heartbeat`. Flying with a fleet
//! (`fleet.live`) it also publishes `fleet_state` at every sonar period and takes the
//! fleet's answer from `fleet_tick` (in lockstep it waits for it there; in real time a
//! report unanswered for [`LINK_LOST_S`] of wall time is a lost link: [`World::lose_link`]).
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
use shared_types::ipc::{Bus, IpcError, Publisher, Subscriber, TopicLatency, WakeSource};
use shared_types::messages::{
    FleetFix, FleetState, FleetTick, LocalPath, MissionProgress, ObstacleSnapshot, PathAck,
    PathSample, Route, StateSample, VehicleStates,
};
use shared_types::node::{Exit, Inputs, RoleContext, RoleLogic, RoleStats, Turn, run_role};
use shared_types::protocol::{check_path, check_route};

use crate::checkpoint::{self, Checkpoint, CheckpointError};
use crate::fleet::{Fix, PeerIn, TickIn};
use crate::lookahead::{Decision, Lookahead};
use crate::world::{
    AckIn, CollisionKind, FleetOut, Output, PathIn, Phase, ProgressOut, RouteIn, StateOut, World,
    WorldConfig, WorldState,
};
use shared_types::limits::{LINK_LOST_S, MAX_STATES_PER_MESSAGE};

#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("cannot write emulator statistics: {0}")]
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

/// Steps run between checks for messages and signals in lockstep.
const LOCKSTEP_CHUNK: u64 = 4000;

struct Publishers {
    state: Publisher<VehicleStates>,
    progress: Publisher<MissionProgress>,
    snapshot: Publisher<ObstacleSnapshot>,
    /// Flying with the fleet (`fleet.live`).
    fleet: Option<Publisher<FleetState>>,
}

/// Publish `outs` in order, consecutive vehicle states together in messages of up to
/// [`MAX_STATES_PER_MESSAGE`]; `on_progress` runs before a progress is published.
fn publish_all(
    p: &mut Publishers,
    outs: &[Output],
    mut on_progress: impl FnMut(&ProgressOut) -> Result<(), NodeError>,
) -> Result<(), NodeError> {
    let mut states: Vec<&StateOut> = Vec::new();
    for o in outs {
        if let Output::State(v) = o {
            states.push(v);
            if states.len() == MAX_STATES_PER_MESSAGE {
                publish_states(&mut p.state, &states)?;
                states.clear();
            }
            continue;
        }
        if !states.is_empty() {
            publish_states(&mut p.state, &states)?;
            states.clear();
        }
        if let Output::Progress(g) = o {
            on_progress(g)?;
        }
        publish(p, o)?;
    }
    if !states.is_empty() {
        publish_states(&mut p.state, &states)?;
    }
    Ok(())
}

/// One `VehicleStates` message of `states` (at most [`MAX_STATES_PER_MESSAGE`]), stamped with
/// the newest one's time.
fn publish_states(p: &mut Publisher<VehicleStates>, states: &[&StateOut]) -> Result<(), NodeError> {
    let Some(newest) = states.last() else {
        return Ok(());
    };
    p.publish(newest.sim_time_s, |m: &mut VehicleStates| {
        for v in states {
            m.states
                .push(StateSample {
                    sim_time_s: v.sim_time_s,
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
                })
                .map_err(|capacity| format!("states: more than {capacity}"))?;
        }
        Ok::<(), String>(())
    })
    .map_err(IpcError::from)?;
    Ok(())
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
                    m.collisions_seafloor = g.groundings;
                    m.collisions_keep_out = g.keep_out_entries;
                    m.collisions_vehicle = g.vehicle_approaches;
                    m.task_set = g.task_set;
                    m.tasks.set(&g.tasks, "MissionProgress", "tasks")?;
                    m.write_report(&g.report)
                })
                .map_err(IpcError::from)?;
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
                .map_err(IpcError::from)?;
        }
        // Batched by `publish_all`; a lone one goes as a batch of one.
        Output::State(v) => publish_states(&mut p.state, &[v])?,
        Output::Fleet(f) => {
            if let Some(fleet) = p.fleet.as_mut() {
                publish_fleet(fleet, f)?;
            }
        }
        Output::Collision {
            kind,
            obstacle,
            sim_time_s,
            position,
        } => {
            let what = match kind {
                CollisionKind::Obstacle => format!("with obstacle {obstacle}"),
                CollisionKind::Seafloor => "with the seafloor (grounding)".into(),
                CollisionKind::KeepOut => "into a keep-out zone".into(),
                CollisionKind::Vehicle => format!("with vehicle {obstacle} of the fleet"),
            };
            eprintln!(
                "vehicle-emulator: COLLISION {what} at t = {sim_time_s:.1} s, position ({:.1}, {:.1}, {:.1})",
                position[0], position[1], position[2]
            );
        }
    }
    Ok(())
}

fn publish_fleet(p: &mut Publisher<FleetState>, f: &FleetOut) -> Result<(), NodeError> {
    p.publish(f.sim_time_s, |m: &mut FleetState| {
        m.status = f.status as u32;
        m.under_way = u32::from(f.under_way);
        m.edges_done = f.edges_done;
        m.waypoint = f.waypoint;
        m.heading_to = f.heading_to;
        m.task_set = f.task_set;
        m.plan_ends = u32::from(f.plan_ends);
        m.adrift = u32::from(f.adrift);
        m.collisions_vehicle = f.collisions_vehicle;
        m.t_available_s = f.t_available_s;
        m.collected_weight = f.collected_weight;
        for x in &f.fixes {
            m.fixes
                .push(FleetFix {
                    sim_time_s: x.t,
                    position: x.p,
                    velocity: x.v,
                })
                .map_err(|capacity| format!("fixes: more than {capacity}"))?;
        }
        let tasks: Vec<[u32; 2]> = f.collected.iter().map(|&(a, b)| [a, b]).collect();
        m.collected_tasks
            .set(&tasks, "FleetState", "collected_tasks")
            .map_err(|e| e.to_string())?;
        let plan: Vec<PathSample> = f
            .plan
            .iter()
            .map(|&(t, pos)| PathSample { t, pos })
            .collect();
        m.plan
            .set(&plan, "FleetState", "plan")
            .map_err(|e| e.to_string())
    })
    .map_err(IpcError::from)?;
    Ok(())
}

/// A tick as the world takes it.
fn tick_in(t: &FleetTick) -> TickIn {
    let fixes = |fs: &[FleetFix]| {
        fs.iter()
            .map(|f| Fix {
                t: f.sim_time_s,
                p: f.position,
                v: f.velocity,
            })
            .collect()
    };
    TickIn {
        sim_time_s: t.header.sim_time_s,
        peers: (t.peers.as_slice().iter())
            .map(|p| PeerIn {
                vehicle: p.vehicle,
                fixes: fixes(p.fixes.as_slice()),
                plan: p.plan.as_slice().iter().map(|s| (s.t, s.pos)).collect(),
                plan_ends: p.plan_ends == 1,
            })
            .collect(),
        task_set: t.task_set,
        tasks: t.tasks.as_slice().to_vec(),
    }
}

/// Re-plan reaction: from publishing the MissionProgress that triggered a re-plan to
/// receiving the new route's first path.
#[derive(Default)]
struct Reaction {
    progress_sent: Option<(u32, u64)>,
    awaiting: Option<(u32, u64)>,
    hist: TopicLatency,
}

/// The emulator's subscribers.
struct EmulatorInputs {
    route: Subscriber<Route>,
    path: Subscriber<LocalPath>,
    ack: Subscriber<PathAck>,
    /// Flying with the fleet (`fleet.live`).
    fleet: Option<Subscriber<FleetTick>>,
}

impl Inputs for EmulatorInputs {
    fn wake_sources(&self) -> Vec<WakeSource<'_>> {
        let mut w = vec![
            self.route.wake_source(),
            self.path.wake_source(),
            self.ack.wake_source(),
        ];
        w.extend(self.fleet.as_ref().map(|f| f.wake_source()));
        w
    }
    fn has_samples(&self) -> bool {
        self.route.has_samples()
            || self.path.has_samples()
            || self.ack.has_samples()
            || self.fleet.as_ref().is_some_and(|f| f.has_samples())
    }
    fn rejected(&self) -> u64 {
        self.route.rejected_count()
            + self.path.rejected_count()
            + self.ack.rejected_count()
            + self.fleet.as_ref().map_or(0, |f| f.rejected_count())
    }
    fn report(&self, stats: &mut RoleStats) {
        stats.add_subscriber(&self.route);
        stats.add_subscriber(&self.path);
        stats.add_subscriber(&self.ack);
        if let Some(f) = &self.fleet {
            stats.add_subscriber(f);
        }
    }
}

/// The emulator on the bus: the world, its clock, and what it publishes.
struct EmulatorNode {
    ctx: RoleContext,
    world: World,
    pubs: Publishers,
    reaction: Reaction,
    /// Wall clock and step at start, for real time (a fleet's: its epoch, and 0).
    wall0: Instant,
    step0: u64,
    /// The next sonar period, flown while a verdict is pending (lockstep).
    ahead: Option<Lookahead>,
    /// Fleet ticks come in while a look-ahead runs: taken once it is decided.
    ticks: Vec<TickIn>,
    /// Real time with a fleet: the reports not answered yet, and when each went out.
    unanswered: std::collections::VecDeque<(f64, Instant)>,
    /// Real time with a fleet: the mission's final progress, held until the shore has
    /// answered the final report (or the link is lost: then without what it never heard).
    held_final: Option<Output>,
}

impl EmulatorNode {
    fn on_routes(&mut self, routes: Vec<Route>) {
        for r in routes {
            let Ok(plan) = r.to_plan(&self.ctx.ids) else {
                continue;
            };
            let Some(reason) = r.route_reason() else {
                continue;
            };
            if reason.is_replan()
                && let Some((d, t)) = self.reaction.progress_sent
                && d == r.decision_for
            {
                self.reaction.awaiting = Some((r.version, t));
            }
            self.world.on_route(RouteIn {
                version: r.version,
                reason,
                decision_for: r.decision_for,
                decision_seq: r.decision_seq,
                waypoints: plan.waypoints,
                edge_expected_s: plan.edge_expected_s,
            });
        }
    }

    fn on_paths(&mut self, paths: Vec<LocalPath>) {
        for p in paths {
            let Ok(plan) = p.to_plan(&self.ctx.ids) else {
                continue;
            };
            if let Some((v, t)) = self.reaction.awaiting
                && p.route_version == v
                && p.edge_index == 0
            {
                self.reaction
                    .hist
                    .record_value_ns(monotonic_ns().saturating_sub(t));
                self.reaction.awaiting = None;
            }
            self.world.on_path(PathIn {
                route_version: p.route_version,
                edge_index: p.edge_index,
                path_id: p.path_id,
                t_expected_s: p.t_expected_s,
                plan: plan.into(),
            });
        }
    }

    /// Steps the world may take now: a chunk in lockstep, up to the wall clock in real time.
    fn step_budget(&self) -> u64 {
        if self.world.cfg.lockstep {
            return LOCKSTEP_CHUNK;
        }
        let factor = self.ctx.mission.simulation.realtime_factor;
        let target =
            self.step0 + (self.wall0.elapsed().as_secs_f64() * factor / self.world.cfg.dt) as u64;
        target.saturating_sub(self.world.st.step)
    }

    /// Real time with a fleet: reports wait for their answers, and the final progress waits
    /// for the final report's when the mission ends with tasks the shore has not heard of.
    fn answers_awaited(&self) -> bool {
        !self.world.cfg.lockstep && self.world.cfg.live
    }

    /// Publish what the world produced; a waypoint is checkpointed before anyone hears of it.
    fn emit(&mut self, outs: &[Output]) -> Result<(), NodeError> {
        if self.answers_awaited() {
            let now = Instant::now();
            for o in outs {
                if let Output::Fleet(f) = o
                    && !f.adrift
                {
                    self.unanswered.push_back((f.sim_time_s, now));
                }
            }
            let unheard = self.world.unheard_tasks();
            if let Some(k) = outs
                .iter()
                .position(|o| matches!(o, Output::Progress(g) if g.status.is_final() && unheard))
            {
                let mut outs = outs.to_vec();
                self.held_final = Some(outs.remove(k));
                return self.publish_now(&outs);
            }
        }
        self.publish_now(outs)
    }

    /// Real time with a fleet: the answers to its reports, and the link lost when one has
    /// not come for [`LINK_LOST_S`].
    fn watch_link(&mut self, answered: &[f64]) -> Result<(), NodeError> {
        for &t in answered {
            while self.unanswered.front().is_some_and(|(s, _)| *s <= t) {
                self.unanswered.pop_front();
            }
        }
        let lost = (self.unanswered.front())
            .is_some_and(|(_, at)| at.elapsed().as_secs_f64() > LINK_LOST_S);
        if lost {
            self.unanswered.clear();
            let outs = self.world.lose_link();
            self.held_final = None;
            eprintln!(
                "vehicle-emulator: no answer from the fleet for {LINK_LOST_S} s at t = {:.1} s: link lost, share dropped",
                self.world.now()
            );
            self.publish_now(&outs)?;
        }
        if self.unanswered.is_empty()
            && let Some(held) = self.held_final.take()
        {
            self.publish_now(&[held])?;
        }
        Ok(())
    }

    fn publish_now(&mut self, outs: &[Output]) -> Result<(), NodeError> {
        let (ctx, world, reaction) = (&self.ctx, &self.world, &mut self.reaction);
        publish_all(&mut self.pubs, outs, |g| {
            // A waypoint anyone has heard of must survive a crash, or a restarted
            // emulator would announce an older one the planners have passed. `advance`
            // stops at a waypoint, so the world is in exactly that state.
            if let Some(dir) = &ctx.run_dir {
                checkpoint::write(
                    dir,
                    &Checkpoint {
                        seed: ctx.mission.simulation.seed,
                        mission_name: ctx.mission.name.clone(),
                        state: world.st.clone(),
                    },
                )?;
            }
            reaction.progress_sent = Some((g.edges_done, monotonic_ns()));
            Ok(())
        })
    }

    /// The world as the others know it: without a look-ahead's steps.
    fn committed(&self) -> &WorldState {
        self.ahead.as_ref().map_or(&self.world.st, Lookahead::base)
    }

    /// How long to block: not at all while the world can run in lockstep, until the next
    /// step in real time.
    fn wait(&self) -> Duration {
        let lockstep = self.world.cfg.lockstep;
        let phase = self.world.phase();
        let can_run = self.world.can_run() || (!lockstep && phase != Phase::Done);
        if lockstep && can_run {
            Duration::ZERO
        } else if lockstep {
            self.ctx.wait_slice()
        } else {
            let factor = self.ctx.mission.simulation.realtime_factor;
            let slice = self.ctx.wait_slice().as_secs_f64();
            Duration::from_secs_f64((self.world.cfg.dt / factor).min(slice))
        }
    }
}

impl RoleLogic for EmulatorNode {
    type Inputs = EmulatorInputs;
    type Error = NodeError;

    fn turn(&mut self, inputs: &EmulatorInputs) -> Result<Turn, NodeError> {
        let sc = &self.ctx.scenario;
        let routes = inputs.route.collect_checked(|r| check_route(sc, r))?;
        let paths = inputs.path.collect_checked(|p| check_path(sc, p))?;
        let acks: Vec<AckIn> = (inputs.ack.collect()?.iter())
            .map(|a| AckIn {
                snapshot_no: a.snapshot_no,
                route_version: a.route_version,
                edge_index: a.edge_index,
                path_id: a.path_id,
                still_valid: a.still_valid == 1,
            })
            .collect();
        if let Some(f) = &inputs.fleet {
            let own = self.ctx.mission.fleet.as_ref().and_then(|f| f.number());
            let ticks = f.collect()?;
            let len = self.ticks.len();
            (self.ticks).extend(ticks.iter().filter(|t| Some(t.vehicle) == own).map(tick_in));
            if self.answers_awaited() {
                let answered: Vec<f64> = self.ticks[len..].iter().map(|t| t.sim_time_s).collect();
                // The world takes the answers first: what they acknowledge is heard.
                for t in std::mem::take(&mut self.ticks) {
                    let outs = self.world.on_fleet(&t);
                    self.emit(&outs)?;
                }
                self.watch_link(&answered)?;
            }
        }
        let budget = self.step_budget();
        let others = !routes.is_empty() || !paths.is_empty();
        let decision = self.ahead.as_ref().map(|a| a.decide(others, &acks));
        match (self.ahead.take(), decision) {
            (Some(ahead), Some(Decision::Confirmed)) => {
                // The path planner waits for the snapshot, nobody for the states before it
                // (each topic keeps its own order).
                let (snapshot, rest): (Vec<Output>, Vec<Output>) = (ahead.commit())
                    .into_iter()
                    .partition(|o| matches!(o, Output::Snapshot(_)));
                self.emit(&snapshot)?;
                self.emit(&rest)?;
            }
            (Some(mut ahead), Some(Decision::Undecided)) => {
                ahead.extend(&mut self.world, budget);
                self.ahead = Some(ahead);
            }
            (refuted, _) => {
                if let Some(ahead) = refuted {
                    ahead.abandon(&mut self.world);
                }
                self.on_routes(routes);
                self.on_paths(paths);
                for a in acks {
                    self.world.on_ack(a);
                }
            }
        }
        if self.ahead.is_none() {
            for t in std::mem::take(&mut self.ticks) {
                let outs = self.world.on_fleet(&t);
                self.emit(&outs)?;
            }
            let outs = self.world.advance(budget);
            self.emit(&outs)?;
            self.ahead = Lookahead::start(&mut self.world, budget);
        }
        let committed = self.committed();
        Ok(Turn {
            sim_time_s: committed.step as f64 * self.world.cfg.dt,
            mission_over: committed.phase == Phase::Done && self.held_final.is_none(),
            wait: self.wait(),
        })
    }

    fn refresh(&self) {
        self.pubs.progress.refresh();
        self.pubs.snapshot.refresh();
        if let Some(f) = &self.pubs.fleet {
            f.refresh();
        }
    }

    fn report(&self, stats: &mut RoleStats) {
        let c = self.committed().coverage;
        for (name, n) in [
            ("prediction_pairs", c.pairs),
            ("prediction_in_bound", c.in_bound),
            ("prediction_within_3_sigma", c.within_3_sigma),
        ] {
            stats.counters.insert(name.into(), n);
        }
        stats
            .extra
            .insert("replan_reaction".into(), self.reaction.hist.summary());
    }
}

/// The world restored from the run directory's checkpoint (`--resume`), its waypoint
/// announced again so the planners answer it; or a new world, started.
fn start_world(ctx: &RoleContext, pubs: &mut Publishers) -> Result<World, NodeError> {
    let cfg = WorldConfig::new(&ctx.mission, &ctx.scenario);
    let restored = match &ctx.run_dir {
        Some(dir) if ctx.resume => checkpoint::read(dir, ctx.mission.simulation.seed)?,
        _ => None,
    };
    match restored {
        Some(cp) => {
            eprintln!(
                "vehicle-emulator: resuming from checkpoint at t = {:.1} s",
                cp.state.step as f64 * cfg.dt
            );
            let w = World::restore(cfg, cp.state);
            publish(pubs, &Output::Progress(w.progress()))?;
            Ok(w)
        }
        None => {
            let mut w = World::new(cfg);
            publish_all(pubs, &w.start(), |_| Ok(()))?;
            Ok(w)
        }
    }
}

pub fn run(ctx: RoleContext) -> Result<Exit, NodeError> {
    let bus = Bus::join(&ctx.run, &ctx.key, ctx.role.as_str(), true)?;
    let live = ctx.mission.fleet.as_ref().is_some_and(|f| f.live);
    let inputs = EmulatorInputs {
        route: Subscriber::new(&bus, ctx.ids)?,
        path: Subscriber::new(&bus, ctx.ids)?,
        ack: Subscriber::new(&bus, ctx.ids)?,
        fleet: live.then(|| Subscriber::new(&bus, ctx.ids)).transpose()?,
    };
    let mut pubs = Publishers {
        state: Publisher::new(&bus)?,
        progress: Publisher::new(&bus)?,
        snapshot: Publisher::new(&bus)?,
        fleet: live.then(|| Publisher::new(&bus)).transpose()?,
    };
    let world = start_world(&ctx, &mut pubs)?;
    let reaction = Reaction {
        progress_sent: Some((world.progress().edges_done, monotonic_ns())),
        ..Default::default()
    };
    // A fleet in real time shares one clock: simulation time 0 at its epoch, whenever this
    // emulator started (or restarted: it catches up).
    let epoch = (ctx.mission.fleet.as_ref())
        .and_then(|f| f.clock_epoch_unix_s)
        .filter(|_| !world.cfg.lockstep);
    let (wall0, step0) = match epoch {
        Some(e) => (shared_types::clock::instant_at_unix_s(e), 0),
        None => (Instant::now(), world.st.step),
    };
    let mut logic = EmulatorNode {
        ctx: ctx.clone(),
        world,
        pubs,
        reaction,
        wall0,
        step0,
        ahead: None,
        ticks: Vec::new(),
        unanswered: Default::default(),
        held_final: None,
    };
    run_role(&ctx, &inputs, &mut logic)
}
