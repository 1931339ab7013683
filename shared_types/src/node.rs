//! What every role process shares: its context (run, mission, scenario, run directory), the
//! role loop ([`run_role`]: wait → drain → act → heartbeat), its heartbeat, its saved state,
//! and the statistics file it leaves in the run directory when it stops.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use crate::ipc::{
    Bus, IpcError, LatencySummary, Publisher, RunId, RunKey, Subscriber, WaitOutcome, Waiter,
    WakeSource,
};
use crate::liveness;
use crate::messages::{Heartbeat as HeartbeatMsg, IdRange, Message, Role};
use crate::{Mission, Scenario};

/// Heartbeat period (wall clock); the supervisor's default liveness deadline is 250 ms.
pub const HEARTBEAT_PERIOD: Duration = Duration::from_millis(20);
/// How long a role keeps its services up after the mission ended, so that late readers
/// (the launcher, a tool) still get the last values from history.
pub const LINGER: Duration = Duration::from_millis(500);
/// Longest a role blocks in one wait in lockstep (it then refreshes connections, so a
/// restarted peer gets the history it needs within this time).
pub const WAIT_SLICE: Duration = Duration::from_millis(20);
/// The same at the vehicle's pace (real time): a role idles between decisions and every
/// wake-up costs the battery.
pub const IDLE_SLICE: Duration = Duration::from_millis(250);

/// Everything a role process is started with.
#[derive(Debug, Clone)]
pub struct RoleContext {
    pub role: Role,
    pub run: RunId,
    /// The run key: authenticates what this role publishes and accepts.
    pub key: RunKey,
    pub mission: Mission,
    pub scenario: Scenario,
    /// Where checkpoints and the statistics file go (none when started by hand without one).
    pub run_dir: Option<PathBuf>,
    /// Continue from the role's saved state in the run directory (a restart).
    pub resume: bool,
    pub ids: IdRange,
}

impl RoleContext {
    /// Longest a role should block when it has nothing to do: [`WAIT_SLICE`] in lockstep,
    /// [`IDLE_SLICE`] in real time.
    pub fn wait_slice(&self) -> Duration {
        if self.lockstep() {
            WAIT_SLICE
        } else {
            IDLE_SLICE
        }
    }

    pub fn lockstep(&self) -> bool {
        self.mission.simulation.mode == crate::mission::ClockMode::Lockstep
    }

    pub fn new(
        role: Role,
        run: RunId,
        key: RunKey,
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
            key,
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
    /// What to wait on: every subscriber's [`WakeSource`].
    fn wake_sources(&self) -> Vec<WakeSource<'_>>;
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

/// The loop every role runs: turn, heartbeat report, refresh, wait (spin briefly, then
/// block) — until the mission is over or a termination signal arrives; then the statistics
/// file. The heartbeat thread runs beside it.
pub fn run_role<L: RoleLogic>(
    ctx: &RoleContext,
    inputs: &L::Inputs,
    logic: &mut L,
) -> Result<Exit, L::Error> {
    let heartbeat = Heartbeat::start(ctx)?;
    let waiter = Waiter::new(true)?;
    let _guards = waiter.attach(&inputs.wake_sources())?;
    let mut finished_at: Option<Instant> = None;
    let exit = loop {
        let turn = logic.turn(inputs)?;
        // What the turn saved before publishing is on disk before the next turn.
        sync_staged()?;
        if turn.mission_over && finished_at.is_none() {
            finished_at = Some(Instant::now());
        }
        heartbeat.report(turn.sim_time_s, inputs.rejected());
        logic.refresh();
        if finished_at.is_some_and(|t| t.elapsed() > LINGER) {
            break Exit::MissionOver;
        }
        // Spin briefly only where an answer is due within microseconds (a lockstep
        // handshake); at the vehicle's pace, block.
        let woke = liveness::waiting(|| {
            if ctx.lockstep() {
                waiter.wait_hybrid(turn.wait, || inputs.has_samples())
            } else {
                waiter.wait(turn.wait, || inputs.has_samples())
            }
        });
        if woke? == WaitOutcome::Terminate {
            break Exit::Terminated;
        }
    };
    drop(heartbeat);
    let mut stats = RoleStats::for_role(ctx);
    inputs.report(&mut stats);
    logic.report(&mut stats);
    stats.cpu_s = crate::clock::process_cpu_s();
    write_stats(ctx, &stats)?;
    Ok(exit)
}

/// Each role beats on its own service, so each has exactly one publisher.
pub fn heartbeat_topic(role: Role) -> String {
    format!("heartbeat/{}", role.as_str())
}

/// What the heartbeat thread reports besides liveness, updated by the main loop.
#[derive(Default)]
struct BeatInfo {
    sim_time_bits: AtomicU64,
    rejected: AtomicU64,
    stop: AtomicBool,
}

/// The role's heartbeat: a thread that beats every [`HEARTBEAT_PERIOD`] while the role makes
/// progress ([`crate::liveness`]: a loop turn or a PSO iteration since the last beat) or
/// waits for input, and stays silent when it does neither (stuck or stopped). It has its own
/// node: iceoryx2 ports stay on the thread that made them.
pub struct Heartbeat {
    info: Arc<BeatInfo>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Heartbeat {
    pub fn start(ctx: &RoleContext) -> Result<Heartbeat, IpcError> {
        let info = Arc::new(BeatInfo::default());
        let (run, key, role) = (ctx.run.clone(), ctx.key.clone(), ctx.role);
        let shared = Arc::clone(&info);
        let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), IpcError>>();
        let thread = std::thread::Builder::new()
            .name("heartbeat".into())
            .spawn(move || {
                let publisher =
                    Bus::join(&run, &key, &format!("{}-heartbeat", role.as_str()), false).and_then(
                        |bus| {
                            Ok((
                                Publisher::<HeartbeatMsg>::on(&bus, &heartbeat_topic(role))?,
                                bus,
                            ))
                        },
                    );
                let (mut publisher, _bus) = match publisher {
                    Ok(p) => {
                        let _ = ready_tx.send(Ok(()));
                        p
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                beat_while_alive(&mut publisher, role, &shared);
            })
            .map_err(|e| IpcError::Node {
                node: "heartbeat".into(),
                reason: e.to_string(),
            })?;
        let started = ready_rx.recv().unwrap_or_else(|_| {
            Err(IpcError::Node {
                node: "heartbeat".into(),
                reason: "the heartbeat thread ended before it started".into(),
            })
        });
        started?;
        Ok(Heartbeat {
            info,
            thread: Some(thread),
        })
    }

    /// What the next beats carry.
    pub fn report(&self, sim_time_s: f64, rejected: u64) {
        self.info
            .sim_time_bits
            .store(sim_time_s.to_bits(), Ordering::Relaxed);
        self.info.rejected.store(rejected, Ordering::Relaxed);
    }
}

impl Drop for Heartbeat {
    fn drop(&mut self) {
        self.info.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

fn beat_while_alive(publisher: &mut Publisher<HeartbeatMsg>, role: Role, info: &BeatInfo) {
    let mut last_progress = None;
    while !info.stop.load(Ordering::Relaxed) {
        let progress = liveness::progress();
        if last_progress != Some(progress) || liveness::is_waiting() {
            last_progress = Some(progress);
            let msg = HeartbeatMsg {
                role: role as u32,
                pid: std::process::id(),
                rejected: info.rejected.load(Ordering::Relaxed),
                ..Default::default()
            };
            let sim_time = f64::from_bits(info.sim_time_bits.load(Ordering::Relaxed));
            if publisher.publish_copy(sim_time, &msg).is_err() {
                return;
            }
            publisher.refresh();
        }
        // Parked, not asleep: a stopping role unparks it and does not wait out the period.
        std::thread::park_timeout(HEARTBEAT_PERIOD);
    }
}

/// Delivery statistics a role reports per subscribed topic.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct RoleStats {
    pub role: String,
    pub pid: u32,
    pub topics: BTreeMap<String, LatencySummary>,
    /// Rejected messages: message type → kind → count.
    pub rejected: BTreeMap<String, BTreeMap<String, u64>>,
    /// Role-specific measurements (e.g. the emulator's re-plan reaction latency).
    pub extra: BTreeMap<String, LatencySummary>,
    /// CPU time (user + system, all threads) this process used, in seconds.
    #[serde(default)]
    pub cpu_s: f64,
    /// Role-specific counts over the mission so far (they are part of the role's saved state,
    /// so a restarted role reports the whole mission: take the largest over its processes).
    #[serde(default)]
    pub counters: BTreeMap<String, u64>,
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
                .entry(T::NAME.to_string())
                .or_default()
                .entry(kind)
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

/// Write `bytes` to `path` atomically and durably: a temporary file of a name no other
/// writer uses, fsync, rename, fsync of the directory. A crash (of the process or the host)
/// leaves either the old file or the new one, never a torn one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    // Waiting for the disk is not a hang (a busy disk can hold an fsync for longer than the
    // liveness deadline, and a restarted role would wait for the same disk).
    liveness::waiting(|| {
        replace(path, bytes, true)?;
        sync_dir(path)
    })
}

/// Write `bytes` to `path` atomically, durable later: a temporary file renamed into place,
/// both fsyncs left to [`sync_staged`]. Once this returns, a restart after the process is
/// killed finds the new file (the page cache outlives the process), so a decision may be
/// published right after; a host crash before [`sync_staged`] may lose it. [`run_role`]
/// syncs after every turn.
pub fn stage_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    liveness::waiting(|| replace(path, bytes, false))?;
    let mut staged = STAGED.lock().unwrap_or_else(PoisonError::into_inner);
    if !staged.iter().any(|p| p == path) {
        staged.push(path.to_path_buf());
    }
    Ok(())
}

/// Files written by [`stage_atomic`] and not yet synced.
static STAGED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Make every file written by [`stage_atomic`] durable (fsync of the file, then of its
/// directory, which holds the rename).
pub fn sync_staged() -> std::io::Result<()> {
    let staged = std::mem::take(&mut *STAGED.lock().unwrap_or_else(PoisonError::into_inner));
    if staged.is_empty() {
        return Ok(());
    }
    liveness::waiting(|| {
        for path in &staged {
            std::fs::File::open(path)?.sync_all()?;
            sync_dir(path)?;
        }
        Ok(())
    })
}

/// Write `bytes` to a fresh temporary file next to `path` (fsynced if `durable`) and rename
/// it over `path`.
fn replace(path: &Path, bytes: &[u8], durable: bool) -> std::io::Result<()> {
    use std::io::Write;
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.{n}.tmp", std::process::id()));
    let mut f = std::fs::File::create(&tmp)?;
    f.write_all(bytes)?;
    if durable {
        f.sync_all()?;
    }
    drop(f);
    std::fs::rename(&tmp, path)
}

fn sync_dir(path: &Path) -> std::io::Result<()> {
    match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => std::fs::File::open(dir)?.sync_all(),
        None => Ok(()),
    }
}

/// An append-only log of small records next to a role's state file: what changed since the
/// state was last saved in full. Appends are plain writes — in the page cache at once, so they
/// survive the process being killed at any instant — and are not fsynced: they record what
/// the role can recompute or what nobody else has acted on durably yet. A torn last record
/// (the process died mid-write) is ignored on reading.
pub struct Journal {
    file: Option<std::fs::File>,
    path: Option<PathBuf>,
}

impl Journal {
    /// The journal of `ctx`'s role (none without a run directory).
    pub fn open(ctx: &RoleContext) -> std::io::Result<Journal> {
        let Some(dir) = &ctx.run_dir else {
            return Ok(Journal {
                file: None,
                path: None,
            });
        };
        let path = dir.join(format!("{}.journal", ctx.role.as_str()));
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)?;
        Ok(Journal {
            file: Some(file),
            path: Some(path),
        })
    }

    /// Append one record: a 4-byte length, then the record in postcard.
    pub fn append<T: Serialize>(&mut self, record: &T) -> std::io::Result<()> {
        use std::io::Write;
        let Some(f) = self.file.as_mut() else {
            return Ok(());
        };
        let body = postcard::to_stdvec(record).map_err(std::io::Error::other)?;
        let mut buf = Vec::with_capacity(4 + body.len());
        buf.extend_from_slice(&(body.len() as u32).to_le_bytes());
        buf.extend_from_slice(&body);
        f.write_all(&buf)
    }

    /// Every whole record, in order (when resuming).
    pub fn records<T: for<'de> Deserialize<'de>>(&self) -> std::io::Result<Vec<T>> {
        let Some(path) = &self.path else {
            return Ok(Vec::new());
        };
        let bytes = std::fs::read(path)?;
        let mut out = Vec::new();
        let mut at = 0;
        while at + 4 <= bytes.len() {
            let len = u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
                as usize;
            let Some(body) = bytes.get(at + 4..at + 4 + len) else {
                break;
            };
            match postcard::from_bytes(body) {
                Ok(r) => out.push(r),
                Err(_) => break,
            }
            at += 4 + len;
        }
        Ok(out)
    }

    /// Forget every record (the state they led to has just been saved in full).
    pub fn clear(&mut self) -> std::io::Result<()> {
        match self.file.as_mut() {
            Some(f) => f.set_len(0),
            None => Ok(()),
        }
    }
}

/// Where a role keeps the state it needs to resume after a restart.
pub fn state_path(run_dir: &Path, role: Role) -> PathBuf {
    run_dir.join(format!("{}.state.json", role.as_str()))
}

/// Persist the role's resumable state (no-op without a run directory): safe against a kill
/// at once, durable once [`sync_staged`] ran ([`stage_atomic`]).
pub fn save_state<T: Serialize>(ctx: &RoleContext, state: &T) -> std::io::Result<()> {
    let Some(dir) = &ctx.run_dir else {
        return Ok(());
    };
    let bytes = serde_json::to_vec(state).map_err(std::io::Error::other)?;
    stage_atomic(&state_path(dir, ctx.role), &bytes)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("auv-node-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_staged_file_is_in_place_at_once_and_synced_once() {
        let dir = scratch_dir("staged");
        let path = dir.join("role.state.json");
        stage_atomic(&path, b"first").unwrap();
        stage_atomic(&path, b"second").unwrap();
        // Readable by a restarted process before any fsync, with no temporary file left.
        assert_eq!(std::fs::read(&path).unwrap(), b"second");
        assert_eq!(names(&dir), ["role.state.json"]);
        let pending = |p: &Path| {
            STAGED
                .lock()
                .unwrap()
                .iter()
                .filter(|q| q.as_path() == p)
                .count()
        };
        assert_eq!(pending(&path), 1, "one sync per file, however often staged");
        sync_staged().unwrap();
        assert_eq!(pending(&path), 0);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_durable_write_replaces_the_file_and_leaves_no_temporary() {
        let dir = scratch_dir("durable");
        let path = dir.join("stats.json");
        write_atomic(&path, b"old").unwrap();
        write_atomic(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        assert_eq!(names(&dir), ["stats.json"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
