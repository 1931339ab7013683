//! What every role process shares: its context (run, mission, scenario, run directory), the
//! role loop ([`run_role`]: wait → drain → act → heartbeat), its heartbeat, its saved state,
//! and the statistics file it leaves in the run directory when it stops.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::ipc::{
    IoxNode, IpcError, LatencySummary, Listener, Publisher, RunId, Subscriber, WaitOutcome, Waiter,
};
use crate::messages::{Heartbeat, IdRange, Message, Role};
use crate::{Mission, Scenario};

/// Heartbeat period (wall clock).
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(50);
/// How long a role keeps its services up after the mission ended, so that late readers
/// (the launcher, a tool) still get the last values from history.
pub const LINGER: Duration = Duration::from_millis(500);
/// Longest a role blocks in one wait (it then refreshes connections and beats).
pub const WAIT_SLICE: Duration = Duration::from_millis(20);

/// Everything a role process is started with.
#[derive(Debug, Clone)]
pub struct RoleContext {
    pub role: Role,
    pub run: RunId,
    pub mission: Mission,
    pub scenario: Scenario,
    /// Where checkpoints and the statistics file go (none when started by hand without one).
    pub run_dir: Option<PathBuf>,
    /// Continue from the role's saved state in the run directory (a restart).
    pub resume: bool,
    pub ids: IdRange,
}

impl RoleContext {
    pub fn new(
        role: Role,
        run: RunId,
        mission: Mission,
        scenario: Scenario,
        run_dir: Option<PathBuf>,
    ) -> RoleContext {
        let ids = IdRange {
            waypoints: scenario.waypoints.len() as u32,
        };
        RoleContext {
            role,
            run,
            mission,
            scenario,
            run_dir,
            resume: false,
            ids,
        }
    }
}

/// How a role process ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    /// The mission is over (and the role lingered for late readers).
    MissionOver,
    /// SIGINT or SIGTERM.
    Terminated,
}

/// What one turn of a role asks of its loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Turn {
    /// Simulation time the role has reached (carried in its heartbeat).
    pub sim_time_s: f64,
    /// The mission is over: linger for [`LINGER`], then stop.
    pub mission_over: bool,
    /// Longest the loop may block before the next turn (`Duration::ZERO`: at once).
    pub wait: Duration,
}

/// A role's subscribers: what its loop waits on.
pub trait Inputs {
    /// Every subscriber's event listener.
    fn listeners(&self) -> Vec<&Listener>;
    /// Whether any subscriber holds a sample (cheap: no system call).
    fn has_samples(&self) -> bool;
    /// Samples rejected so far, over all subscribers.
    fn rejected(&self) -> u64;
    /// Put every subscriber's statistics into `stats`.
    fn report(&self, stats: &mut RoleStats);
}

/// A role's behaviour: one turn drains its inputs, decides, saves what it must before
/// others can see it, and publishes.
pub trait RoleLogic {
    type Inputs: Inputs;
    type Error: From<IpcError> + From<std::io::Error>;
    fn turn(&mut self, inputs: &Self::Inputs) -> Result<Turn, Self::Error>;
    /// Deliver history to subscribers that joined since the last send.
    fn refresh(&self);
    /// Role-specific figures for the statistics file.
    fn report(&self, _stats: &mut RoleStats) {}
}

/// The loop every role runs: turn, heartbeat, refresh, wait (spin briefly, then block) —
/// until the mission is over or a termination signal arrives; then the statistics file.
pub fn run_role<L: RoleLogic>(
    ctx: &RoleContext,
    node: &IoxNode,
    inputs: &L::Inputs,
    logic: &mut L,
) -> Result<Exit, L::Error> {
    let mut heartbeat = Heartbeater::new(node, ctx)?;
    let waiter = Waiter::new(true)?;
    let _guards = waiter.attach(&inputs.listeners())?;
    let mut finished_at: Option<Instant> = None;
    let exit = loop {
        let turn = logic.turn(inputs)?;
        if turn.mission_over && finished_at.is_none() {
            finished_at = Some(Instant::now());
        }
        heartbeat.tick(turn.sim_time_s, inputs.rejected())?;
        logic.refresh();
        if finished_at.is_some_and(|t| t.elapsed() > LINGER) {
            break Exit::MissionOver;
        }
        if waiter.wait_hybrid(turn.wait, || inputs.has_samples())? == WaitOutcome::Terminate {
            break Exit::Terminated;
        }
    };
    let mut stats = RoleStats::for_role(ctx);
    inputs.report(&mut stats);
    logic.report(&mut stats);
    write_stats(ctx, &stats)?;
    Ok(exit)
}

/// Publishes the role's heartbeat every [`HEARTBEAT_PERIOD`].
pub struct Heartbeater {
    publisher: Publisher<Heartbeat>,
    role: Role,
    last: Option<Instant>,
}

impl Heartbeater {
    pub fn new(node: &IoxNode, ctx: &RoleContext) -> Result<Heartbeater, IpcError> {
        Ok(Heartbeater {
            publisher: Publisher::new(node, &ctx.run)?,
            role: ctx.role,
            last: None,
        })
    }

    /// Beat if the period has passed.
    pub fn tick(&mut self, sim_time_s: f64, rejected: u64) -> Result<(), IpcError> {
        if self.last.is_some_and(|t| t.elapsed() < HEARTBEAT_PERIOD) {
            return Ok(());
        }
        self.last = Some(Instant::now());
        let role = self.role as u32;
        let pid = std::process::id();
        self.publisher.publish_copy(
            sim_time_s,
            &Heartbeat {
                role,
                pid,
                rejected,
                ..Default::default()
            },
        )?;
        self.publisher.refresh();
        Ok(())
    }
}

/// Delivery statistics a role reports per subscribed topic.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct RoleStats {
    pub role: String,
    pub pid: u32,
    pub topics: BTreeMap<String, LatencySummary>,
    /// Rejected messages by "Type/kind".
    pub rejected: BTreeMap<String, u64>,
    /// Role-specific measurements (e.g. the emulator's re-plan reaction latency).
    pub extra: BTreeMap<String, LatencySummary>,
}

impl RoleStats {
    /// Empty statistics of this process in `ctx`'s role.
    pub fn for_role(ctx: &RoleContext) -> RoleStats {
        RoleStats {
            role: ctx.role.as_str().into(),
            pid: std::process::id(),
            ..Default::default()
        }
    }

    /// What `sub` received (latency) and rejected, under its topic and message names.
    pub fn add_subscriber<T: Message>(&mut self, sub: &Subscriber<T>) {
        self.topics
            .insert(T::TOPIC.to_string(), sub.stats().summary());
        for (kind, n) in sub.rejected() {
            *self
                .rejected
                .entry(format!("{}/{kind}", T::NAME))
                .or_insert(0) += n;
        }
    }
}

pub fn stats_path(run_dir: &Path, role: Role) -> PathBuf {
    run_dir.join(format!(
        "stats-{}-{}.json",
        role.as_str(),
        std::process::id()
    ))
}

/// Write the role's statistics into the run directory (if any).
pub fn write_stats(ctx: &RoleContext, stats: &RoleStats) -> std::io::Result<()> {
    let Some(dir) = &ctx.run_dir else {
        return Ok(());
    };
    let bytes = serde_json::to_vec_pretty(stats).map_err(std::io::Error::other)?;
    write_atomic(&stats_path(dir, ctx.role), &bytes)
}

/// Write `bytes` to `path` atomically: a temporary file, fsync, rename. A crash leaves either
/// the old file or the new one, never a torn one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let tmp = path.with_extension("tmp");
    let mut f = std::fs::File::create(&tmp)?;
    f.write_all(bytes)?;
    f.sync_all()?;
    drop(f);
    std::fs::rename(tmp, path)
}

/// Where a role keeps the state it needs to resume after a restart.
pub fn state_path(run_dir: &Path, role: Role) -> PathBuf {
    run_dir.join(format!("{}.state.json", role.as_str()))
}

/// Persist the role's resumable state (no-op without a run directory).
pub fn save_state<T: Serialize>(ctx: &RoleContext, state: &T) -> std::io::Result<()> {
    let Some(dir) = &ctx.run_dir else {
        return Ok(());
    };
    let bytes = serde_json::to_vec(state).map_err(std::io::Error::other)?;
    write_atomic(&state_path(dir, ctx.role), &bytes)
}

/// The state saved by a previous incarnation of this role, when resuming.
pub fn load_state<T: for<'de> Deserialize<'de>>(ctx: &RoleContext) -> std::io::Result<Option<T>> {
    let Some(dir) = ctx.run_dir.as_ref().filter(|_| ctx.resume) else {
        return Ok(None);
    };
    match std::fs::read(state_path(dir, ctx.role)) {
        Ok(bytes) => serde_json::from_slice(&bytes)
            .map(Some)
            .map_err(std::io::Error::other),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e),
    }
}
