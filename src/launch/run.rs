//! `auv-stack run`: start the three role processes, supervise them, follow the mission on
//! the same iceoryx2 topics, and write the report.
//!
//! * The launcher writes the effective mission into the run directory and starts every role
//!   with it, so all processes plan the same instance.
//! * Children get a parent-death signal (SIGKILL), so they die with the launcher even if it is
//!   SIGKILLed; the launcher reaps every child.
//! * SIGINT/SIGTERM: the children get SIGTERM, then SIGKILL after a grace period.
//!
//! Three phases: [`prepare`] (mission, run directory, fault plan), [`Follow`] (the loop that
//! records what the roles publish and drives the supervisor), [`finish`] (statistics merged,
//! `report.json`, trajectory, plots, the printed Table 1).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use shared_types::ipc::{
    Bus, LatencySummary, RunId, RunKey, Subscriber, TopicLatency, WaitOutcome, Waiter,
    keep_key_private,
};
use shared_types::messages::{
    Heartbeat, IdRange, LocalPath, MissionProgress, MissionStatus, ObstacleSnapshot, Role, Route,
    VehicleStates,
};
use shared_types::node::{RoleStats, heartbeat_topic};
use shared_types::protocol::{check_path, check_progress, check_route, check_snapshot};
use shared_types::{Mission, Scenario};

use super::faults::{FaultKind, FaultRecord, FaultSpec, Observed, chaos};
use super::supervisor::{GaveUp, ProcSpec, Supervisor};
use crate::args::{ClockArgs, MissionArgs, mode_name};
use crate::exit::{CmdResult, Failure, INTERNAL, MISSION_FAILED, SUCCESS};
use crate::link::session::Endpoint;
use crate::observe::live::{DEFAULT_ADDRESS, Live};
use crate::observe::mission_view::MissionView;
use crate::observe::report::Recorder;
use crate::observe::scene::Topic;

#[derive(Debug, Args, Clone)]
pub struct RunArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    #[command(flatten)]
    pub clock: ClockArgs,
    /// Run directory (default `runs/<timestamp>-<seed>/`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Use this run id instead of a generated one.
    #[arg(long)]
    pub run_id: Option<String>,
    /// Give up (exit 3) when the mission has not ended after this many wall seconds.
    #[arg(long, default_value_t = 600.0, value_name = "S")]
    pub timeout: f64,
    /// No live progress lines on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Inject a SIGKILL: ROLE@SIMTIME, ROLE@waypoint:N, ROLE@route:N or ROLE@path:N
    /// (repeatable).
    #[arg(long, value_name = "ROLE@WHEN")]
    pub kill: Vec<String>,
    /// Inject a SIGSTOP (a hang), same forms as --kill (repeatable).
    #[arg(long, value_name = "ROLE@WHEN")]
    pub stop: Vec<String>,
    /// Inject three random SIGKILL/SIGSTOP faults drawn from SEED.
    #[arg(long, value_name = "SEED")]
    pub chaos: Option<u64>,
    /// No plots at the end.
    #[arg(long)]
    pub no_plots: bool,
    /// No mission.mcap.
    #[arg(long)]
    pub no_mcap: bool,
    /// Serve the mission live over the Foxglove WebSocket protocol at HOST:PORT (default
    /// 127.0.0.1:8765; port 0 picks a free one): the channels of mission.mcap, while it runs.
    /// Open it in Foxglove with "Open connection" → ws://HOST:PORT.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = DEFAULT_ADDRESS)]
    pub live: Option<String>,
    /// Use the run key in FILE (owner-only, from `auv-stack keygen`) instead of a fresh one,
    /// so tools started by hand (a monitor) can join the run.
    #[arg(long, value_name = "FILE")]
    pub key_file: Option<PathBuf>,
    /// Split the run as across two computers: the emulator in one iceoryx2 domain (the front
    /// seat), both planners in another (the back seat), joined only by two zenoh bridges
    /// over TCP on loopback (supervised like the roles: `--kill bridge-back@T` works).
    #[arg(long)]
    pub split: bool,
    /// With --split: the vehicle's name on the link (keys `auv/<vehicle>/<topic>`).
    #[arg(long, default_value = "v1", requires = "split")]
    pub vehicle: String,
    /// With --split: where the front bridge listens (default: a free port on 127.0.0.1); a
    /// shore station (`monitor --connect`) can connect there too.
    #[arg(long, value_name = "ENDPOINT", requires = "split")]
    pub link: Option<String>,
    /// Fly with a fleet: a bridge beside the run connects to the fleet's allocator at
    /// ENDPOINT (`fleet run` starts one), carrying `fleet_state` out and `fleet_tick` in. The
    /// mission's `[fleet]` names the vehicle (`v1` .. `v64`), which then hears the others
    /// as it flies and, in lockstep, waits for the fleet at every sonar period.
    #[arg(long, value_name = "ENDPOINT", conflicts_with = "split")]
    pub join_fleet: Option<String>,
    /// Run PROGRAM instead of `auv-stack ROLE` for a role (test fixtures), ROLE=PROGRAM.
    #[arg(long, value_name = "ROLE=PROGRAM", hide = true)]
    pub exec: Vec<String>,
}

impl RunArgs {
    pub fn run(&self) -> CmdResult {
        let started = Instant::now();
        let run = prepare(self)?;
        // Before any process starts: a viewer can be connected from the first message, and an
        // address in use fails the run before anything ran.
        let live = start_live(self)?;
        let stop = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, Arc::clone(&stop))
                .context("cannot install signal handlers")
                .map_err(Failure::internal)?;
        }
        // A child's end interrupts the launcher's wait at once (reaped on SIGCHLD, not found
        // by the next poll).
        signal_hook::flag::register(
            signal_hook::consts::SIGCHLD,
            Arc::new(AtomicBool::new(false)),
        )
        .context("cannot install the SIGCHLD handler")
        .map_err(Failure::internal)?;
        let mut seats: Vec<Option<&str>> = run.procs.iter().map(|p| p.seat.as_deref()).collect();
        seats.dedup();
        seats.sort();
        seats.dedup();
        let swept = shared_types::ipc::sweep_finished_runs();
        if swept > 0 && !self.quiet {
            eprintln!("removed what {swept} finished run(s) had left in shared memory");
        }
        let mut buses = Vec::new();
        for seat in seats {
            // The sweep above removed this run's dead nodes too (a reused `--run-id`).
            let id = in_seat(&run.id, seat)?;
            let bus = Bus::join(&id, &run.key, "launcher", false).map_err(Failure::internal)?;
            buses.push((seat.map(str::to_string), bus));
        }
        let subs =
            LauncherSubscribers::new(&buses, &run.procs, run.ids).map_err(Failure::internal)?;
        if !self.quiet {
            eprintln!(
                "run {} (seed {}, {}), run directory {}",
                run.id,
                run.mission.simulation.seed,
                mode_name(&run.mission),
                run.dir.display()
            );
        }
        let mut sup = Supervisor::new(
            run.id.clone(),
            run.key.clone(),
            run.mission_file.clone(),
            run.dir.clone(),
            run.mission.supervision.clone(),
            run.faults.clone(),
            run.procs.clone(),
        )
        .map_err(Failure::internal)?;
        if self.split
            && !self.quiet
            && let Some(front) = run.procs.iter().find(|p| p.role == Role::BridgeFront)
        {
            eprintln!(
                "split: emulator in seat {FRONT}, planners in seat {BACK}; the front bridge listens on {} (vehicle {})",
                front.args.last().map_or("-", String::as_str),
                self.vehicle
            );
        }
        let mut follow = Follow::new(self, &run, live)?;
        follow.phases.push(("setup", Instant::now()));
        if let Err(e) = sup.start_all() {
            sup.stop_all(GRACE);
            return Err(Failure::internal(e));
        }
        let deadline = started + Duration::from_secs_f64(self.timeout.max(1.0));
        let failure = follow.run(&subs, &mut sup, &stop, (deadline, self.timeout))?;
        sup.stop_all(GRACE);
        follow.phases.push(("stop", Instant::now()));
        // Wake words whose last user was killed (the launcher's own go when it exits).
        for (_, bus) in &buses {
            shared_types::ipc::Sleepers::sweep(bus.run());
        }
        let outcome = finish(self, &run, follow, &subs, &sup, failure, started);
        // The run's domains go with it, once its last node (the launcher's own) is dropped.
        drop(subs);
        let prefixes: Vec<String> = buses.iter().map(|(_, b)| b.run().file_prefix()).collect();
        drop(buses);
        for prefix in &prefixes {
            if let Err(e) = shared_types::ipc::retire(prefix) {
                eprintln!("warning: shared memory of {prefix} not removed: {e}");
            }
        }
        outcome
    }
}

/// Grace period between SIGTERM and SIGKILL.
const GRACE: Duration = Duration::from_secs(3);
/// Longest the launcher blocks in lockstep: heartbeats, which do not wake it, are drained at
/// least this often, and vehicle states and snapshots even when no lazy wake-up came.
const POLL_LOCKSTEP: Duration = Duration::from_millis(10);
/// Longest it blocks at the vehicle's pace: a tenth of the default 250 ms liveness deadline,
/// so a silent role is found late by at most this much. Heartbeats and child ends wake it
/// anyway.
const POLL_REALTIME: Duration = Duration::from_millis(25);

/// Everything decided before the first process starts.
struct Prepared {
    id: RunId,
    key: RunKey,
    mission: Mission,
    scenario: Scenario,
    ids: IdRange,
    dir: PathBuf,
    mission_file: PathBuf,
    faults: Vec<FaultSpec>,
    /// The processes to supervise (three, or five with --split).
    procs: Vec<ProcSpec>,
}

/// The seats of `run --split`.
const FRONT: &str = "front";
const BACK: &str = "back";

/// The processes of a run: the three roles (and with `--join-fleet` the bridge to the
/// fleet), or with `--split` the emulator and the front bridge in seat `front`, the planners
/// and the back bridge in seat `back`.
fn processes(args: &RunArgs, mission: &Mission) -> Result<Vec<ProcSpec>, Failure> {
    if !args.split {
        let mut procs: Vec<ProcSpec> = Role::MISSION.into_iter().map(ProcSpec::new).collect();
        if let Some(e) = &args.join_fleet {
            let allocator = Endpoint::parse("--join-fleet", e).map_err(Failure::bad_input)?;
            let vehicle = mission.fleet.as_ref().map_or("", |f| f.vehicle.as_str());
            procs.push(ProcSpec {
                args: vec![
                    "--vehicle".into(),
                    vehicle.into(),
                    "--side".into(),
                    "front".into(),
                    "--sole-publisher".into(),
                    "--topics".into(),
                    shared_types::wire::FLEET_TOPICS.join(","),
                    "--connect".into(),
                    allocator.to_string(),
                ],
                ..ProcSpec::new(Role::BridgeFront)
            });
        }
        return Ok(procs);
    }
    crate::launch::bridge::check_vehicle(&args.vehicle)?;
    let link = match &args.link {
        Some(e) => {
            let link = Endpoint::parse("--link", e).map_err(Failure::bad_input)?;
            link.check_listen("--link").map_err(Failure::bad_input)?;
            link
        }
        None => Endpoint::free_loopback().map_err(Failure::internal)?,
    };
    let seat = |role: Role, seat: &str, args: Vec<String>| ProcSpec {
        seat: Some(seat.to_string()),
        args,
        ..ProcSpec::new(role)
    };
    let bridge = |side: &str, flag: &str| {
        vec![
            "--vehicle".to_string(),
            args.vehicle.clone(),
            "--side".into(),
            side.into(),
            "--sole-publisher".into(),
            flag.into(),
            link.to_string(),
        ]
    };
    Ok(vec![
        seat(Role::RoutePlanner, BACK, Vec::new()),
        seat(Role::PathPlanner, BACK, Vec::new()),
        seat(Role::VehicleEmulator, FRONT, Vec::new()),
        seat(Role::BridgeFront, FRONT, bridge("front", "--listen")),
        seat(Role::BridgeBack, BACK, bridge("back", "--connect")),
    ])
}

/// The live view of `--live`, serving.
fn start_live(args: &RunArgs) -> Result<Option<Live>, Failure> {
    let Some(a) = &args.live else {
        return Ok(None);
    };
    let address = crate::observe::live::parse_address(a).map_err(Failure::bad_input)?;
    let live = Live::start(address, &Topic::MISSION).map_err(Failure::bad_input)?;
    if !args.quiet {
        eprintln!(
            "live: Foxglove WebSocket on ws://{} (in Foxglove: Open connection)",
            live.address()
        );
    }
    Ok(Some(live))
}

/// The run in `seat` (or the run's one domain).
fn in_seat(id: &RunId, seat: Option<&str>) -> Result<RunId, Failure> {
    match seat {
        Some(s) => id.in_seat(s).map_err(Failure::internal),
        None => Ok(id.clone()),
    }
}

/// The mission and run directory (checked fresh, with the effective mission written into it),
/// the run id and the planned faults.
fn prepare(args: &RunArgs) -> Result<Prepared, Failure> {
    keep_key_private();
    let key = match &args.key_file {
        Some(path) => RunKey::from_file(path).map_err(Failure::bad_input)?,
        None => RunKey::generate().map_err(Failure::internal)?,
    };
    let mut mission = args.mission.load()?;
    args.clock.apply(&mut mission)?;
    join_fleet(args, &mut mission)?;
    let scenario = Scenario::generate(&mission)?;
    let seed = mission.simulation.seed;
    let id = match &args.run_id {
        Some(id) => RunId::new(id).map_err(Failure::bad_input)?,
        None => RunId::generate(seed),
    };
    let mut faults = Vec::new();
    for (kind, flag, list) in [
        (FaultKind::Kill, "--kill", &args.kill),
        (FaultKind::Stop, "--stop", &args.stop),
    ] {
        for k in list {
            faults.push(
                FaultSpec::parse(kind, k)
                    .map_err(|e| Failure::bad_input(anyhow::anyhow!("{flag} {e}")))?,
            );
        }
    }
    if let Some(seed) = args.chaos {
        faults.extend(chaos(seed, scenario.t_available_s));
    }
    let mut procs = processes(args, &mission)?;
    for (role, program) in parse_overrides(&args.exec)? {
        for p in procs.iter_mut().filter(|p| p.role == role) {
            p.program = Some(program.clone());
        }
    }
    if let Some(f) = faults
        .iter()
        .find(|f| !procs.iter().any(|p| p.role == f.role))
    {
        return Err(Failure::bad_input(anyhow::anyhow!(
            "--kill/--stop {}: this run has no {} process (bridges run with --split)",
            f.describe(),
            f.role.as_str()
        )));
    }
    let dir = args.out.clone().unwrap_or_else(|| default_run_dir(seed));
    check_run_dir_is_fresh(&dir)?;
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("cannot create run directory {}", dir.display()))
        .map_err(Failure::bad_input)?;
    let mission_file = dir.join("mission.toml");
    std::fs::write(&mission_file, mission.to_toml_string()?)
        .with_context(|| format!("cannot write {}", mission_file.display()))
        .map_err(Failure::internal)?;
    let ids = IdRange {
        waypoints: scenario.waypoints.len() as u32,
    };
    Ok(Prepared {
        id,
        key,
        mission,
        scenario,
        ids,
        dir,
        mission_file,
        faults,
        procs,
    })
}

/// With `--join-fleet` the mission flies with its fleet (`fleet.live`); a mission that says
/// so without the flag would wait for a fleet nobody connects it to.
fn join_fleet(args: &RunArgs, mission: &mut Mission) -> Result<(), Failure> {
    let bad = |m: String| Failure::bad_input(anyhow::anyhow!(m));
    match (&args.join_fleet, mission.fleet.as_mut()) {
        (None, Some(f)) if f.live => Err(bad(
            "fleet.live: set by `run --join-fleet ENDPOINT` (the bridge to the fleet); without it the vehicle would wait for a fleet nobody connects it to"
                .into(),
        )),
        (Some(_), None) => Err(bad(
            "--join-fleet: the mission has no [fleet] section naming the vehicle (fleet.vehicle = \"v1\" and its fleet.tasks)"
                .into(),
        )),
        (Some(_), Some(f)) => {
            f.live = true;
            f.number().map(|_| ()).ok_or_else(|| {
                bad(format!(
                    "fleet.vehicle {:?}: a vehicle flying with its fleet is named v1 .. v64",
                    f.vehicle
                ))
            })
        }
        (None, _) => Ok(()),
    }
}

/// `runs/<timestamp>-<seed>/`, with `-2`, `-3`, … when that already exists.
fn default_run_dir(seed: u64) -> PathBuf {
    fresh_dir("", seed)
}

/// `runs/<prefix><timestamp>-<seed>/`, with `-2`, `-3`, … when that already exists.
pub(super) fn fresh_dir(prefix: &str, seed: u64) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let base = PathBuf::from("runs").join(format!("{prefix}{secs}-{seed}"));
    let mut dir = base.clone();
    let mut k = 2;
    while dir.exists() {
        dir = PathBuf::from(format!("{}-{k}", base.display()));
        k += 1;
    }
    dir
}

/// A run directory must not hold another run's results (they would be overwritten, and a
/// stale checkpoint could be mistaken for this run's).
fn check_run_dir_is_fresh(dir: &Path) -> Result<(), Failure> {
    for name in ["report.json", vehicle_emulator::checkpoint::FILE_NAME] {
        if dir.join(name).exists() {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "--out {}: the directory already holds a run ({name}); choose another directory",
                dir.display()
            )));
        }
    }
    Ok(())
}

fn parse_overrides(list: &[String]) -> Result<Vec<(Role, PathBuf)>, Failure> {
    list.iter()
        .map(|s| {
            let (role, prog) = s.split_once('=').ok_or_else(|| {
                Failure::bad_input(anyhow::anyhow!("--exec {s:?}: expected ROLE=PROGRAM"))
            })?;
            let role = Role::parse(role).ok_or_else(|| {
                Failure::bad_input(anyhow::anyhow!("--exec {s:?}: unknown role {role:?}"))
            })?;
            Ok((role, PathBuf::from(prog)))
        })
        .collect()
}

/// The launcher's own view of the run: every topic the report or the log needs.
struct LauncherSubscribers {
    route: Subscriber<Route>,
    path: Subscriber<LocalPath>,
    progress: Subscriber<MissionProgress>,
    state: Subscriber<VehicleStates>,
    /// One heartbeat service per process, in its seat.
    heartbeats: Vec<(Role, Subscriber<Heartbeat>)>,
    snapshot: Subscriber<ObstacleSnapshot>,
}

impl LauncherSubscribers {
    /// The mission's topics where the emulator is (with --split its seat also has the
    /// planners' topics, through the front bridge); each heartbeat where its process is.
    fn new(
        buses: &[(Option<String>, Bus)],
        procs: &[ProcSpec],
        ids: IdRange,
    ) -> Result<Self, shared_types::ipc::IpcError> {
        let bus_of = |seat: &Option<String>| {
            buses
                .iter()
                .find(|(s, _)| s == seat)
                .map(|(_, b)| b)
                .unwrap_or(&buses[0].1)
        };
        let emulator_seat = procs
            .iter()
            .find(|p| p.role == Role::VehicleEmulator)
            .and_then(|p| p.seat.clone());
        let bus = bus_of(&emulator_seat);
        Ok(LauncherSubscribers {
            route: Subscriber::new(bus, ids)?,
            path: Subscriber::new(bus, ids)?,
            progress: Subscriber::new(bus, ids)?,
            state: Subscriber::new(bus, ids)?,
            heartbeats: procs
                .iter()
                .map(|p| {
                    Subscriber::on(bus_of(&p.seat), &heartbeat_topic(p.role), ids)
                        .map(|s| (p.role, s))
                })
                .collect::<Result<_, _>>()?,
            snapshot: Subscriber::new(bus, ids)?,
        })
    }

    /// Delivery statistics per topic, as the launcher saw them.
    fn latency(&self) -> BTreeMap<String, TopicLatency> {
        let mut latency: BTreeMap<String, TopicLatency> = BTreeMap::new();
        for (name, t) in [
            ("route", self.route.stats()),
            ("local_path", self.path.stats()),
            ("mission_progress", self.progress.stats()),
            ("vehicle_state", self.state.stats()),
            ("obstacle_snapshot", self.snapshot.stats()),
        ] {
            latency.entry(name.to_string()).or_default().merge(&t);
        }
        for (_, h) in &self.heartbeats {
            latency
                .entry("heartbeat".to_string())
                .or_default()
                .merge(&h.stats());
        }
        latency
    }

    /// What the launcher's own subscribers rejected: message type → kind → count.
    fn rejected(&self) -> BTreeMap<String, BTreeMap<String, u64>> {
        let mut stats = RoleStats::default();
        stats.add_subscriber(&self.route);
        stats.add_subscriber(&self.path);
        stats.add_subscriber(&self.progress);
        stats.add_subscriber(&self.state);
        stats.add_subscriber(&self.snapshot);
        for (_, h) in &self.heartbeats {
            stats.add_subscriber(h);
        }
        stats.rejected
    }
}

/// What the launcher accumulates while the mission flies.
struct Follow {
    quiet: bool,
    /// Longest wait between turns.
    poll: Duration,
    scenario: Scenario,
    rec: Recorder,
    log: MissionView,
    seen: Observed,
    /// (t, x, y, z) every 2 s of simulated time.
    trajectory: Vec<[f64; 4]>,
    /// How long the roles run on once the mission is over (see [`BRIDGE_SETTLE`]).
    settle: Duration,
    /// When each phase of the run ended (`Report::wall_phases_s`).
    phases: Vec<(&'static str, Instant)>,
}

/// Once the mission is over, how long bridges get to forward its last messages (a shore
/// monitor waits for every vehicle's final progress) before the launcher stops the run.
/// Without bridges the roles are stopped at once: the final progress and everything
/// published before it are drained, and nothing a role does after it changes the report
/// (waiting 50 ms for the roles to take in the last messages was a fifth of a default run).
/// Roles started by hand linger by themselves (`shared_types::node::LINGER`).
const BRIDGE_SETTLE: Duration = Duration::from_millis(50);

impl Follow {
    fn new(args: &RunArgs, run: &Prepared, live: Option<Live>) -> Result<Follow, Failure> {
        let rec = Recorder::new(
            run.id.as_str(),
            run.mission.simulation.seed,
            &run.mission.name,
            &mode_name(&run.mission),
            run.scenario.t_available_s,
        );
        let mcap = run.dir.join("mission.mcap");
        let role_logs = run
            .procs
            .iter()
            .map(|p| {
                let name = p.role.as_str().to_string();
                let file = run.dir.join(format!("{name}.log"));
                (name, file)
            })
            .collect();
        let log = MissionView::new(
            &run.scenario,
            (!args.no_mcap).then_some(mcap.as_path()),
            live,
            role_logs,
        )
        .map_err(Failure::internal)?;
        let poll = match run.mission.simulation.mode {
            shared_types::mission::ClockMode::Lockstep => POLL_LOCKSTEP,
            shared_types::mission::ClockMode::Realtime => POLL_REALTIME,
        };
        Ok(Follow {
            quiet: args.quiet,
            poll,
            scenario: run.scenario.clone(),
            rec,
            log,
            seen: Observed::default(),
            trajectory: Vec::new(),
            settle: if run.procs.iter().any(|p| p.role.is_bridge()) {
                BRIDGE_SETTLE
            } else {
                Duration::ZERO
            },
            phases: Vec::new(),
        })
    }

    /// Follow the mission until it is over and the roles have stopped, or a failure (the
    /// returned reason: interrupted, timed out, the supervisor gave up).
    fn run(
        &mut self,
        subs: &LauncherSubscribers,
        sup: &mut Supervisor,
        stop: &AtomicBool,
        deadline: (Instant, f64),
    ) -> Result<Option<GaveUp>, Failure> {
        let (deadline, timeout_s) = deadline;
        let waiter = Waiter::new(false).map_err(Failure::internal)?;
        // Woken by each decision and waypoint; by snapshots and vehicle states lazily, once
        // per quarter of their queues (256 and 1024): in lockstep a snapshot comes every
        // ≈ 0.1 ms. Woken by each snapshot, the launcher took a core from the emulator and
        // path planner and, with a queue of 64, still lost 176 of 174 271 snapshots in
        // `batch --jobs 2`; lazily with 256 it lost none there, 7 % faster. Their news does
        // not keep it from blocking: a wake-up missed in the race with the announcement
        // leaves at most two quarters queued until the next. Heartbeats are read at the next
        // turn, at the latest after `poll`.
        let listeners = [
            subs.route.wake_source(),
            subs.path.wake_source(),
            subs.progress.wake_source(),
            subs.snapshot.lazy_wake_source(),
            subs.state.lazy_wake_source(),
        ];
        let _guards = waiter.attach(&listeners).map_err(Failure::internal)?;
        let mut failure: Option<GaveUp> = None;
        let mut over_at: Option<Instant> = None;
        loop {
            self.drain(subs, sup).map_err(Failure::internal)?;
            let over = self.rec.is_over();
            if over && over_at.is_none() {
                let now = Instant::now();
                over_at = Some(now);
                self.phases.push(("mission", now));
            }
            if !over {
                sup.inject(&self.seen);
            }
            sup.poll(over, self.seen.sim_time);
            if let Some(why) = &sup.gave_up {
                failure.get_or_insert_with(|| why.clone());
            }
            if stop.load(Ordering::Relaxed) {
                failure.get_or_insert_with(interrupted);
            }
            if Instant::now() > deadline && !over {
                failure.get_or_insert_with(|| GaveUp {
                    why: format!("mission not over after {timeout_s} s wall"),
                    code: INTERNAL,
                });
            }
            let settled = over_at.is_some_and(|t| t.elapsed() >= self.settle);
            if failure.is_some() || settled {
                return Ok(failure);
            }
            let news = || {
                subs.route.has_samples() || subs.path.has_samples() || subs.progress.has_samples()
            };
            if waiter.wait(self.poll, news).map_err(Failure::internal)? == WaitOutcome::Terminate {
                failure.get_or_insert_with(interrupted);
            }
        }
    }

    /// Take in everything the roles published since the last turn.
    fn drain(&mut self, subs: &LauncherSubscribers, sup: &mut Supervisor) -> anyhow::Result<()> {
        let sc = &self.scenario;
        let routes = subs.route.collect_checked(|r| check_route(sc, r))?;
        let paths = subs.path.collect_checked(|p| check_path(sc, p))?;
        let progress = subs.progress.collect_checked(|p| check_progress(sc, p))?;
        for r in routes {
            if self.rec.on_route(&r) {
                self.log.route(&r, &self.scenario)?;
                self.seen.route_calls += 1;
                self.print_route_call()?;
            }
        }
        for p in paths {
            if self.rec.on_path(&p) {
                self.log.path(&p)?;
                self.seen.path_calls += 1;
            }
        }
        if !progress.is_empty() && self.phases.len() == 1 {
            self.phases.push(("start", Instant::now()));
        }
        for p in progress {
            let new_waypoint = p.edges_done > self.seen.waypoints;
            self.rec.on_progress(&p);
            self.log.progress(&p)?;
            self.seen.sim_time = self.seen.sim_time.max(p.elapsed_s);
            self.seen.waypoints = self.seen.waypoints.max(p.edges_done);
            if new_waypoint {
                self.print_waypoint(&p)?;
            }
        }
        // The recorder shows a state every 2 s and a snapshot every 50 s of simulation time
        // (the trajectory keeps the same states); the others are left unread — in lockstep
        // nine snapshots in ten, the launcher's largest cost beside the two roles that set
        // the pace. A message of states none of which it shows is one whose newest it
        // would not show.
        let mut failed = None;
        subs.state.drain_sampled(
            self,
            |me, h| me.log.wants_state(h.sim_time_s),
            |me, m, _| {
                for v in m.states.as_slice() {
                    let t = v.sim_time_s;
                    me.seen.sim_time = me.seen.sim_time.max(t);
                    if let Err(e) = me.log.state(v) {
                        failed.get_or_insert(e);
                    }
                    if me.trajectory.last().is_none_or(|last| t - last[0] >= 2.0) {
                        me.trajectory
                            .push([t, v.position[0], v.position[1], v.position[2]]);
                    }
                }
            },
        )?;
        subs.snapshot.drain_sampled(
            self,
            |me, h| me.log.wants_snapshot(h.sim_time_s),
            |me, o, _| match check_snapshot(&me.scenario, o) {
                Ok(()) => {
                    if let Err(e) = me.log.snapshot(o) {
                        failed.get_or_insert(e);
                    }
                }
                Err(e) => subs.snapshot.reject_content(e.kind(), &e.to_string()),
            },
        )?;
        if let Some(e) = failed {
            return Err(e.into());
        }
        self.log.follow_role_logs(false)?;
        for (role, sub) in &subs.heartbeats {
            let role = *role;
            for h in sub.collect()? {
                // A beat counts for the role whose service it came on only.
                if Role::from_code(h.role) == Some(role) {
                    sup.on_heartbeat(role, h.pid, h.header.publish_ns);
                }
            }
        }
        Ok(())
    }

    fn print_route_call(&mut self) -> Result<(), crate::observe::mcap_log::LogError> {
        let Some(line) = self.rec.route_line() else {
            return Ok(());
        };
        if !self.quiet {
            eprintln!("{line}");
        }
        self.log.launcher_line(&line)
    }

    fn print_waypoint(
        &mut self,
        p: &MissionProgress,
    ) -> Result<(), crate::observe::mcap_log::LogError> {
        let line = self.rec.waypoint_line(p);
        if !self.quiet {
            eprintln!("{line}");
        }
        self.log.launcher_line(&line)
    }
}

/// The user stopped the run (SIGINT/SIGTERM).
fn interrupted() -> GaveUp {
    GaveUp {
        why: "interrupted".into(),
        code: INTERNAL,
    }
}

/// Merge every process's statistics into the report, write the run directory's results,
/// print Table 1 and the fault summary, and map the outcome to the exit code.
fn finish(
    args: &RunArgs,
    run: &Prepared,
    mut follow: Follow,
    subs: &LauncherSubscribers,
    sup: &Supervisor,
    failure: Option<GaveUp>,
    started: Instant,
) -> CmdResult {
    let report = &mut follow.rec.report;
    let mut summaries: BTreeMap<String, LatencySummary> = subs
        .latency()
        .iter()
        .map(|(k, v)| (format!("launcher/{k}"), v.summary()))
        .collect();
    for s in &read_role_stats(&run.dir) {
        for (topic, sum) in &s.topics {
            summaries.insert(format!("{}/{topic}", s.role), sum.clone());
        }
        for (name, sum) in &s.extra {
            summaries.insert(name.clone(), sum.clone());
        }
        merge_rejected(&mut report.rejected, &s.rejected);
        *report.cpu_s.entry(s.role.clone()).or_insert(0.0) += s.cpu_s;
        let count = |k: &str| s.counters.get(k).copied().unwrap_or(0);
        let p = &mut report.prediction;
        if count("prediction_pairs") > p.pairs {
            p.pairs = count("prediction_pairs");
            p.in_bound = count("prediction_in_bound");
            p.within_3_sigma = count("prediction_within_3_sigma");
        }
    }
    report
        .cpu_s
        .insert("launcher".into(), shared_types::clock::process_cpu_s());
    // From +0.0: an empty float sum is -0.0, which prints as "-0.00".
    report.planning_cpu_s = (report.route_calls.iter().map(|c| c.cpu_ms))
        .chain(report.path_calls.iter().map(|c| c.cpu_ms))
        .fold(0.0, |a, b| a + b)
        / 1e3;
    merge_rejected(&mut report.rejected, &subs.rejected());
    report.latency = summaries;
    for (role, n) in sup.restarts() {
        report.restarts.insert(role.as_str().into(), n);
    }
    report.faults = sup
        .faults
        .iter()
        .filter_map(|f| serde_json::to_value(f).ok())
        .collect();
    for f in &report.faults {
        follow.log.fault(f).map_err(Failure::internal)?;
    }
    for line in fault_lines(&sup.faults) {
        follow.log.launcher_line(&line).map_err(Failure::internal)?;
    }
    report.live = follow.log.finish().map_err(Failure::internal)?;
    write_trajectory(&run.dir, &follow.trajectory)?;
    // A geographic mission's route and trajectory, back for the field's GIS tools.
    let report_value = serde_json::to_value(&*report).map_err(Failure::internal)?;
    if let Some(geo) = crate::formats::run_geo::from_parts(
        &run.mission,
        &run.scenario,
        &report_value,
        &follow.trajectory,
    ) {
        crate::formats::geojson_out::write_run(&run.dir, &geo)
            .context("cannot write route.geojson and trajectory.geojson")
            .map_err(Failure::internal)?;
    }
    report.wall_s = started.elapsed().as_secs_f64();
    follow.phases.push(("report", Instant::now()));
    let mut from = started;
    for (phase, at) in &follow.phases {
        report
            .wall_phases_s
            .insert((*phase).to_string(), at.duration_since(from).as_secs_f64());
        from = *at;
    }
    let report_path = run.dir.join("report.json");
    let json = serde_json::to_string_pretty(&report).map_err(Failure::internal)?;
    std::fs::write(&report_path, json)
        .with_context(|| format!("cannot write {}", report_path.display()))
        .map_err(Failure::internal)?;
    if !args.no_plots
        && report.status.is_some()
        && let Err(e) = crate::observe::plots::run_plots(&run.dir)
    {
        eprintln!("warning: plots not written: {e:#}");
    }
    println!("{}", report.table());
    println!(
        "wall time {:.2} s; CPU {} (planning {:.2} s); report {}",
        report.wall_s,
        report
            .cpu_s
            .iter()
            .map(|(k, v)| format!("{k} {v:.2} s"))
            .collect::<Vec<_>>()
            .join(", "),
        report.planning_cpu_s,
        report_path.display()
    );
    if let Some(f) = failure {
        eprintln!("error: {}", f.why);
        return Ok(f.code);
    }
    for line in fault_lines(&sup.faults) {
        eprintln!("{line}");
    }
    Ok(match report.status {
        Some(MissionStatus::Succeeded) => SUCCESS,
        _ => MISSION_FAILED,
    })
}

fn merge_rejected(
    into: &mut BTreeMap<String, BTreeMap<String, u64>>,
    from: &BTreeMap<String, BTreeMap<String, u64>>,
) {
    for (message, kinds) in from {
        for (kind, n) in kinds {
            *into
                .entry(message.clone())
                .or_default()
                .entry(kind.clone())
                .or_insert(0) += n;
        }
    }
}

fn write_trajectory(dir: &Path, trajectory: &[[f64; 4]]) -> Result<(), Failure> {
    let csv: String = std::iter::once("t,x,y,z\n".to_string())
        .chain(
            trajectory
                .iter()
                .map(|p| format!("{},{},{},{}\n", p[0], p[1], p[2], p[3])),
        )
        .collect();
    std::fs::write(dir.join("trajectory.csv"), csv).map_err(Failure::internal)
}

/// The fault summary: one line over all faults, then one per fault (none without faults).
fn fault_lines(faults: &[FaultRecord]) -> Vec<String> {
    if faults.is_empty() {
        return Vec::new();
    }
    let worst = |by: &str, pick: fn(&FaultRecord) -> Option<f64>| {
        faults
            .iter()
            .filter(|f| f.detected_by.as_deref() == Some(by))
            .filter_map(pick)
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
    };
    let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1} ms"));
    let mut lines = vec![format!(
        "faults: {} injected or seen; process ends detected within {}, recovered within {}; hangs detected within {}, recovered within {}",
        faults.len(),
        show(worst("reaped", |f| f.detection_ms)),
        show(worst("reaped", |f| f.recovery_ms)),
        show(worst("heartbeat", |f| f.detection_ms)),
        show(worst("heartbeat", |f| f.recovery_ms)),
    )];
    lines.extend(faults.iter().map(|f| {
        format!(
            "fault: {} {} ({}) at t = {:.1} s: detected by {} after {} ms, recovered after {} ms",
            f.role,
            f.kind,
            f.trigger,
            f.sim_time_s,
            f.detected_by.as_deref().unwrap_or("-"),
            f.detection_ms.map_or("-".into(), |v| format!("{v:.1}")),
            f.recovery_ms.map_or("-".into(), |v| format!("{v:.1}"))
        )
    }));
    lines
}

/// The statistics files every role left in the run directory, in name order.
fn read_role_stats(dir: &Path) -> Vec<RoleStats> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("stats-") && n.ends_with(".json"))
        })
        .collect();
    paths.sort();
    paths
        .iter()
        .filter_map(|p| {
            std::fs::read(p)
                .ok()
                .and_then(|b| serde_json::from_slice::<RoleStats>(&b).ok())
        })
        .collect()
}
