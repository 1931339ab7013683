//! `auv-stack fleet allocator`: the fleet's shore-side process. The vehicles' bridges
//! (`run --join-fleet`) connect to it over zenoh; it hears every vehicle's `fleet_state`,
//! answers each with a `fleet_tick` (the others under way, [`super::fleet_clock`]), holds
//! the fleet's clock in lockstep, kills a vehicle at its `--kill-vehicle` time (by asking
//! its launcher: a line `kill vK` on stdout) and sees a vehicle lost when its bridge's
//! liveliness token goes, and then hands the tasks the lost vehicle had not flown, with the
//! survivors' own, to the survivors anew (the team allocation over each survivor's next
//! waypoint and time left; what none can fly in time is lost). `--cut-link` asks the
//! launcher to cut a vehicle's link (`cut vK`) and to restore it (`restore vK`); a vehicle
//! back is handed what nobody could fly. In real time a vehicle may tell it lost the link
//! first (`FleetState.adrift`: it dropped its share): lost at that report, and back at once. What it saw goes to `--out` (JSON) when the last
//! vehicle is done; the fleet's scene to `--mcap` and `--live`
//! ([`crate::observe::fleet_scene`]).
//!
//! Every frame is authenticated with the fleet key and validated before it counts; a tick
//! is signed with the fleet key for the vehicle's own run (the run id its reports carry).

use std::io::Write;
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use serde::{Deserialize, Serialize};
use shared_types::ipc::{RunKey, authentic, seal};
use shared_types::limits::MAX_WAYPOINTS;
use shared_types::messages::{
    FleetPeer, FleetState, FleetTick, Header, IdRange, Message, MissionStatus,
};
use shared_types::scenario::same_edge;
use shared_types::wire;
use zenoh::Wait;

use super::fleet_clock::{Due, FleetClock, Loss, Member, Report, Tick, Vehicle};
use crate::exit::{CmdResult, Failure, INTERNAL, SUCCESS};
use crate::formats::allocation::{AllocatedVehicle, AllocationFile};
use crate::link::session::{self, Endpoint};
use crate::observe::fleet_scene::{FleetScene, FleetVehicle};
use crate::observe::live::{Live, LiveSummary, parse_address};
use crate::observe::mcap_log::McapLog;
use crate::observe::scene::{EncodeError, Frame, Topic};

#[derive(Debug, Args, Clone)]
pub struct AllocatorArgs {
    /// Where the vehicles' bridges connect, e.g. tcp/127.0.0.1:7460.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: String,
    /// The fleet key (owner-only, `auv-stack keygen`): every vehicle's run key.
    #[arg(long, value_name = "FILE")]
    pub key_file: PathBuf,
    /// The vehicles and their tasks: `{"vehicles": [{"name": "v1", "start": 1,
    /// "destination": 30, "launch_s": 0.0, "tasks": [[1, 2]]}]}`.
    #[arg(long, value_name = "FILE")]
    pub allocation: PathBuf,
    /// The fleet's mission (its tasks, graph and seed): what a reallocation plans over.
    #[arg(long, value_name = "FILE")]
    pub mission: PathBuf,
    /// Hold the fleet's clock: a vehicle hears of the others only once all have reported
    /// the same sonar period (without it, each report is answered at once).
    #[arg(long)]
    pub lockstep: bool,
    /// Lose vehicle vK at simulation time T or on reaching its N-th waypoint: vK@T or
    /// vK@waypoint:N (repeatable); its launcher is asked to kill it (`kill vK` on stdout).
    #[arg(long, value_name = "vK@WHEN")]
    pub kill_vehicle: Vec<String>,
    /// Cut vehicle vK's link at simulation time T or its N-th waypoint, for SECONDS of the
    /// fleet's time (none: for good): vK@WHEN[+SECONDS] (repeatable); its launcher is asked
    /// to (`cut vK`, `restore vK` on stdout).
    #[arg(long, value_name = "vK@WHEN[+S]")]
    pub cut_link: Vec<String>,
    /// What the allocator saw (JSON), written when the last vehicle is done.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Give up (exit 3) after this many wall seconds.
    #[arg(long, default_value_t = 600.0, value_name = "S")]
    pub timeout: f64,
    /// Write the fleet's scene (every vehicle, the tasks by owner) to this MCAP file.
    #[arg(long, value_name = "FILE")]
    pub mcap: Option<PathBuf>,
    /// Serve the fleet's scene over the Foxglove WebSocket protocol at HOST:PORT.
    #[arg(long, value_name = "HOST:PORT")]
    pub live: Option<String>,
    /// The vehicles' separation (m): the size they are drawn at; default twice the
    /// mission's acceptance radius.
    #[arg(long, value_name = "M")]
    pub separation_m: Option<f64>,
}

/// What the allocator saw (`--out`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AllocatorLog {
    pub vehicles: Vec<VehicleLog>,
    pub losses: Vec<LossLog>,
    /// Tasks moved after a loss (`to` none: no survivor can fly it in time).
    pub reallocations: Vec<Reallocation>,
    pub reports_in: u64,
    pub ticks_out: u64,
    pub bytes_in: u64,
    pub bytes_out: u64,
    /// Frames refused (unauthenticated, malformed, from no vehicle of the fleet).
    pub refused: u64,
    pub wall_s: f64,
    /// The allocator's own CPU time.
    pub cpu_s: f64,
    /// What its live view did (`--live`).
    #[serde(default)]
    pub live: Option<LiveSummary>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct VehicleLog {
    pub name: String,
    /// `ended` (its mission's own status in `status`), `lost`, or `never_heard`.
    pub member: String,
    pub status: Option<MissionStatus>,
    pub last_report_s: Option<f64>,
    /// T_available left at its last report.
    pub t_available_s: Option<f64>,
    /// Edges it had flown (waypoints reached after its start) at its last report.
    pub edges_done: Option<u32>,
    pub collected_tasks: Vec<[u32; 2]>,
    /// Its share at the end, and the share's version (0: the first allocation).
    pub tasks: Vec<[u32; 2]>,
    pub task_set: u32,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Reallocation {
    pub time_s: f64,
    pub reason: String,
    pub from: String,
    pub to: Option<String>,
    pub tasks: Vec<[u32; 2]>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LossLog {
    pub vehicle: String,
    pub time_s: f64,
    /// `--kill-vehicle` or `--cut-link` (else: it went by itself).
    pub injected: bool,
    /// How the loss was seen.
    pub detected_by: String,
    /// Its tasks not collected when it was lost.
    pub unflown: Vec<[u32; 2]>,
}

enum Event {
    Frame(String, Vec<u8>),
    Token(String, bool),
}

/// How the scene names where a vehicle stands with the fleet.
fn member_name(m: Member) -> &'static str {
    match m {
        Member::Expected => "expected",
        Member::Flying | Member::Dying | Member::Cutting => "flying",
        Member::Silent => "silent",
        Member::Ended(..) => "ended",
        Member::Lost(_) | Member::Rejoining => "lost",
    }
}

/// The vehicle a key `auv/<vehicle>/...` is about.
fn vehicle_of(key: &str) -> Option<&str> {
    key.strip_prefix("auv/")?.split('/').next()
}

impl AllocatorArgs {
    pub fn run(&self) -> CmdResult {
        let listen = Endpoint::parse("--listen", &self.listen).map_err(Failure::bad_input)?;
        listen
            .check_listen("--listen")
            .map_err(Failure::bad_input)?;
        let key = RunKey::from_file(&self.key_file).map_err(Failure::bad_input)?;
        let mission = crate::formats::load_mission(Some(&self.mission))?;
        let scenario = shared_types::Scenario::generate(&mission)?;
        let (vehicles, plan) = self.read_allocation()?;
        let mut clock = FleetClock::new(vehicles, self.lockstep);
        for spec in &self.kill_vehicle {
            let (name, when) = super::fleet::parse_kill(spec, clock.vehicles.len() as u32)?;
            let k = clock.find(&name).ok_or_else(|| {
                Failure::bad_input(anyhow::anyhow!(
                    "--kill-vehicle {spec:?}: {name} is not in the allocation"
                ))
            })?;
            clock.kill_at(k, when);
        }
        for spec in &self.cut_link {
            let (name, when, for_s) = super::fleet::parse_cut(spec, clock.vehicles.len() as u32)?;
            let k = clock.find(&name).ok_or_else(|| {
                Failure::bad_input(anyhow::anyhow!(
                    "--cut-link {spec:?}: {name} is not in the allocation"
                ))
            })?;
            clock.cut_at(k, when, for_s);
        }
        let separation = self
            .separation_m
            .unwrap_or(2.0 * mission.simulation.acceptance_radius_m);
        let view = View::open(
            FleetScene::new(&scenario, separation),
            self.mcap.as_deref(),
            self.live.as_deref(),
        )?;
        let session = session::open(session::Mode::Router, &[listen], &[], None)
            .map_err(Failure::bad_input)?;
        let (tx, rx) = std::sync::mpsc::sync_channel::<Event>(4096);
        let _taps = tap(&session, &tx).map_err(Failure::internal)?;
        let mut link = Link::new(&session, &clock, key, view).map_err(Failure::internal)?;
        link.team = Some(Team {
            mission,
            scenario,
            plan,
            version: 0,
        });
        let started = Instant::now();
        let deadline = started + Duration::from_secs_f64(self.timeout.max(0.0));
        let code = link.follow(&session, &mut clock, &rx, deadline);
        if !self.lockstep {
            // The answer to the last final report must reach its vehicle before the session
            // closes: a mission that ended with tasks the shore has not acknowledged waits
            // for it, else gives them up.
            std::thread::sleep(TICKS_SETTLE);
        }
        let mut log = link.log(&clock, started.elapsed().as_secs_f64());
        let fleet = link.fleet(&clock);
        log.live = link.view.finish(&fleet).map_err(Failure::internal)?;
        let text = serde_json::to_string_pretty(&log).map_err(Failure::internal)?;
        std::fs::write(&self.out, text + "\n")
            .with_context(|| format!("cannot write {}", self.out.display()))
            .map_err(Failure::internal)?;
        Ok(code)
    }

    fn read_allocation(&self) -> Result<(Vec<Vehicle>, Vec<AllocatedVehicle>), Failure> {
        let path = &self.allocation;
        let file = AllocationFile::read(path)?;
        let plan = file.vehicles.clone();
        let vehicles = file
            .vehicles
            .into_iter()
            .enumerate()
            .map(|(i, v)| {
                let number = shared_types::mission::vehicle_number(&v.name).ok_or_else(|| {
                    Failure::bad_input(anyhow::anyhow!(
                        "--allocation {}: vehicles[{i}].name {:?}: expected v1 .. v64",
                        path.display(),
                        v.name
                    ))
                })?;
                Ok(Vehicle::new(&v.name, number, v.tasks))
            })
            .collect::<Result<Vec<_>, Failure>>()?;
        Ok((vehicles, plan))
    }
}

/// Every vehicle's reports, and its bridge's liveliness.
fn tap(
    session: &zenoh::Session,
    tx: &SyncSender<Event>,
) -> anyhow::Result<Vec<zenoh::pubsub::Subscriber<()>>> {
    let frames = tx.clone();
    let reports = session
        .declare_subscriber(format!("auv/*/{}", FleetState::TOPIC))
        .callback(move |s| {
            let _ = frames.send(Event::Frame(
                s.key_expr().as_str().to_string(),
                s.payload().to_bytes().into_owned(),
            ));
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot subscribe to the fleet's reports: {e}"))?;
    let tokens = tx.clone();
    let bridges = session
        .liveliness()
        .declare_subscriber("auv/*/_bridge/front")
        .history(true)
        .callback(move |s| {
            let up = s.kind() == zenoh::sample::SampleKind::Put;
            let _ = tokens.send(Event::Token(s.key_expr().as_str().to_string(), up));
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot watch the vehicles' bridges: {e}"))?;
    Ok(vec![reports, bridges])
}

/// How long a vehicle's link may stay down before it counts as lost: a bridge that crashed
/// is restarted by the vehicle's launcher within a second (zenoh reconnects within 0.5 s);
/// a killed vehicle is lost at once.
const LINK_GRACE: Duration = Duration::from_secs(3);

/// How long the allocator keeps its session once the fleet is done, in real time: zenoh
/// delivers on loopback in well under a millisecond.
const TICKS_SETTLE: Duration = Duration::from_millis(200);

/// What a reallocation plans with: the fleet's mission and scenario (every task), each
/// vehicle's start, destination and launch, and the last share version handed out.
struct Team {
    mission: shared_types::Mission,
    scenario: shared_types::Scenario,
    plan: Vec<AllocatedVehicle>,
    version: u32,
}

/// The survivors' new shares: `extra` (a lost vehicle's unflown tasks, or those nobody could
/// fly, with their last owner) and theirs (but the task edge each is flying now, which stays
/// its own) allocated anew over each one's
/// next waypoint, destination and time left; each changed share goes out as a new version
/// with its next ticks; the moves as the log lists them.
fn reallocate(
    team: &mut Team,
    clock: &mut FleetClock,
    (extra, among): (&[([u32; 2], usize)], &[usize]),
    time_s: f64,
    reason: &str,
) -> anyhow::Result<Vec<Reallocation>> {
    let survivors = among;
    let mut owner: Vec<([u32; 2], usize)> = extra.to_vec();
    let mut kept: Vec<Vec<[u32; 2]>> = vec![Vec::new(); clock.vehicles.len()];
    let mut members = Vec::new();
    let speed = team.scenario.speed_mps.max(1e-3);
    for &j in survivors {
        let v = &clock.vehicles[j];
        let Some(r) = v.last.as_ref() else { continue };
        let flying = [r.waypoint, r.heading_to];
        for t in v.unflown() {
            if r.under_way && flying[0] != flying[1] && same_edge(&t, &flying) {
                kept[j].push(t);
            } else {
                owner.push((t, j));
            }
        }
        let at = team.plan.iter().find(|p| p.name == v.name);
        let destination = at.map_or(team.scenario.destination, |p| p.destination);
        let launch_s = at.map_or(0.0, |p| p.launch_s);
        // Time left once at its next waypoint: the rest of the edge flown straight, or the
        // wait on deck until its launch.
        let to_go = match (
            r.under_way,
            r.fixes.last(),
            team.scenario.waypoint(r.heading_to),
        ) {
            (false, ..) => (launch_s - r.t).max(0.0),
            (true, Some(f), Some(w)) => {
                let q = w.pos();
                (0..3)
                    .map(|i| (q[i] - f.position[i]).powi(2))
                    .sum::<f64>()
                    .sqrt()
                    / speed
            }
            _ => 0.0,
        };
        members.push((
            j,
            (
                r.heading_to,
                destination,
                (r.t_available_s - to_go).max(0.0),
            ),
        ));
    }
    if owner.is_empty() {
        return Ok(Vec::new());
    }
    let mut pool = team.scenario.clone();
    pool.tasks
        .retain(|t| owner.iter().any(|(o, _)| same_edge(o, &[t.from, t.to])));
    let planner = route_planner::RoutePlanner::new(&team.mission, &pool);
    let vehicles: Vec<(u32, u32, f64)> = members.iter().map(|(_, m)| *m).collect();
    let plan = planner.plan_team(&vehicles)?;
    let tasks = planner.team_tasks();
    let new_owner = |t: &[u32; 2]| {
        (tasks.iter().zip(&plan.owner))
            .find(|((a, b, _), _)| same_edge(t, &[*a, *b]))
            .and_then(|(_, o)| o.map(|i| members[i].0))
    };
    team.version += 1;
    for &(j, _) in &members {
        let mut share = kept[j].clone();
        share.extend(
            owner
                .iter()
                .filter(|(t, _)| new_owner(t) == Some(j))
                .map(|(t, _)| *t),
        );
        let old = &clock.vehicles[j];
        let unchanged = share.len() == old.unflown().len()
            && share
                .iter()
                .all(|t| old.unflown().iter().any(|u| same_edge(t, u)));
        if !unchanged {
            let mut full: Vec<[u32; 2]> =
                (old.last.as_ref()).map_or(Vec::new(), |r| r.collected.clone());
            full.extend(share);
            clock.hand(j, team.version, full);
        }
    }
    Ok(owner
        .iter()
        .filter_map(|&(t, from)| {
            let to = new_owner(&t);
            (to != Some(from)).then(|| Reallocation {
                time_s,
                reason: reason.to_string(),
                from: clock.vehicles[from].name.clone(),
                to: to.map(|k| clock.vehicles[k].name.clone()),
                tasks: vec![t],
            })
        })
        .collect())
}

/// The reports a bridge that announced `token` still holds (its `_recent` cache holds every
/// topic it sends), as (key, bytes).
fn recent(session: &zenoh::Session, token: &str) -> Vec<(String, Vec<u8>)> {
    let Some(vehicle) = vehicle_of(token) else {
        return Vec::new();
    };
    let key = format!("auv/{vehicle}/{}", FleetState::TOPIC);
    let (_, frames) = session::recent_frames(session, token);
    (frames.into_iter())
        .filter(|f| wire::frame_head(f).is_ok_and(|h| h.topic == FleetState::TOPIC))
        .map(|f| (key.clone(), f))
        .collect()
}

/// The fleet's scene, to the MCAP file and the live view (either may be off).
struct View {
    scene: FleetScene,
    mcap: Option<McapLog>,
    live: Option<Live>,
    /// An encoding error, said once.
    failed: bool,
}

impl View {
    fn open(
        scene: FleetScene,
        mcap: Option<&std::path::Path>,
        live: Option<&str>,
    ) -> Result<View, Failure> {
        let mcap = (mcap.map(|p| McapLog::create(p, &Topic::FLEET)))
            .transpose()
            .map_err(Failure::bad_input)?;
        let live = match live {
            Some(a) => {
                let address = parse_address(a).map_err(Failure::bad_input)?;
                let live = Live::start(address, &Topic::FLEET).map_err(Failure::bad_input)?;
                eprintln!(
                    "fleet-allocator: live view on ws://{} (in Foxglove: Open connection)",
                    live.address()
                );
                Some(live)
            }
            None => None,
        };
        Ok(View {
            scene,
            mcap,
            live,
            failed: false,
        })
    }

    fn push(&mut self, frames: Result<Vec<Frame>, EncodeError>) {
        match frames {
            Ok(frames) => {
                if let Some(m) = &self.mcap {
                    m.write(&frames);
                }
                if let Some(l) = &self.live {
                    l.push(&frames);
                }
            }
            Err(e) if !self.failed => {
                self.failed = true;
                eprintln!("fleet-allocator: the fleet's scene stops: {e}");
            }
            Err(_) => {}
        }
    }

    fn is_on(&self) -> bool {
        self.mcap.is_some() || self.live.is_some()
    }

    fn show(&mut self, t: f64, fleet: &[FleetVehicle]) {
        if self.is_on() {
            let frames = self.scene.vehicles(t, fleet);
            self.push(frames);
        }
    }

    fn say(&mut self, line: &str) {
        if self.is_on() {
            let frame = self.scene.log(line).map(|f| vec![f]);
            self.push(frame);
        }
    }

    /// The fleet as it ended, every track, and the file closed.
    fn finish(&mut self, fleet: &[FleetVehicle]) -> anyhow::Result<Option<LiveSummary>> {
        let t = (fleet.iter())
            .filter_map(|v| v.report_s)
            .fold(0.0, f64::max);
        self.show(t, fleet);
        if self.is_on() {
            let tracks = self
                .scene
                .tracks_frame(t, fleet)
                .map(|f| f.into_iter().collect());
            self.push(tracks);
        }
        if let Some(mut m) = self.mcap.take() {
            m.flush()?;
            m.finish()?;
        }
        Ok(self.live.take().map(Live::finish))
    }
}

/// The allocator's ends of the link: one tick publisher per vehicle, and what it counted.
struct Link {
    key: RunKey,
    publishers: Vec<zenoh::pubsub::Publisher<'static>>,
    /// Per vehicle: the run id its reports carry, the last report's (publisher, seq), the
    /// ticks sent.
    run_hash: Vec<Option<u64>>,
    last_seq: Vec<Option<(u64, u64)>>,
    seq: Vec<u64>,
    publisher_id: u64,
    detected: Vec<String>,
    /// Since when each vehicle's link has been down (not killed: it may come back).
    silent: Vec<Option<Instant>>,
    /// What a reallocation plans with (`None`: losses are only listed).
    team: Option<Team>,
    /// Each vehicle's last report taken.
    last_state: Vec<Option<FleetState>>,
    view: View,
    reallocations: Vec<Reallocation>,
    /// Tasks handed to nobody (none could fly them in time), with their last owner.
    orphans: Vec<([u32; 2], usize)>,
    reports_in: u64,
    bytes_in: u64,
    bytes_out: u64,
    refused: u64,
}

impl Link {
    fn new(
        session: &zenoh::Session,
        clock: &FleetClock,
        key: RunKey,
        view: View,
    ) -> anyhow::Result<Link> {
        let publishers = (clock.vehicles.iter())
            .map(|v| {
                session::lossless_publisher(session, format!("auv/{}/{}", v.name, FleetTick::TOPIC))
            })
            .collect::<anyhow::Result<_>>()?;
        let n = clock.vehicles.len();
        Ok(Link {
            key,
            publishers,
            run_hash: vec![None; n],
            last_seq: vec![None; n],
            seq: vec![0; n],
            publisher_id: (u64::from(std::process::id()) << 32)
                ^ shared_types::clock::monotonic_ns(),
            detected: Vec::new(),
            silent: vec![None; n],
            team: None,
            last_state: vec![None; n],
            view,
            reallocations: Vec::new(),
            orphans: Vec::new(),
            reports_in: 0,
            bytes_in: 0,
            bytes_out: 0,
            refused: 0,
        })
    }

    /// Until every vehicle is done (exit 0) or the deadline (exit 3).
    fn follow(
        &mut self,
        session: &zenoh::Session,
        clock: &mut FleetClock,
        rx: &Receiver<Event>,
        deadline: Instant,
    ) -> i32 {
        loop {
            if let Err(e) = self.act(clock) {
                eprintln!("fleet-allocator: {e:#}");
                return INTERNAL;
            }
            if clock.over() {
                return SUCCESS;
            }
            let now = Instant::now();
            if now >= deadline {
                eprintln!("fleet-allocator: gave up waiting for the fleet (--timeout)");
                return INTERNAL;
            }
            match rx.recv_timeout((deadline - now).min(Duration::from_millis(200))) {
                Ok(Event::Frame(key, bytes)) => self.on_frame(clock, &key, &bytes),
                Ok(Event::Token(key, true)) => {
                    // A bridge that (re)appears: back in the fleet if it had fallen silent,
                    // then what it sent before the link was up.
                    if let Some(k) = vehicle_of(&key).and_then(|v| clock.find(v)) {
                        self.silent[k] = None;
                        if let Some(t) = clock.on_link_up(k)
                            && let Err(e) = self.send(&t, clock.vehicles[k].number)
                        {
                            eprintln!("fleet-allocator: cannot send a tick again: {e:#}");
                        }
                    }
                    for (key, bytes) in recent(session, &key) {
                        self.on_frame(clock, &key, &bytes);
                    }
                }
                Ok(Event::Token(key, false)) => {
                    if let Some(k) = vehicle_of(&key).and_then(|v| clock.find(v)) {
                        match clock.on_link_down(k) {
                            Some(loss) => self.lost(clock, loss, "liveliness"),
                            None if clock.vehicles[k].member == Member::Silent => {
                                self.silent[k] = Some(Instant::now());
                            }
                            None => {}
                        }
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return INTERNAL,
            }
            // A link down for longer than a bridge takes to come back: the vehicle is lost.
            for k in 0..self.silent.len() {
                if self.silent[k].is_some_and(|since| since.elapsed() >= LINK_GRACE) {
                    self.silent[k] = None;
                    if let Some(loss) = clock.on_gone(k) {
                        self.lost(clock, loss, "liveliness");
                    }
                }
            }
        }
    }

    /// A vehicle lost, as seen by `how` (`liveliness`: its link went; `adrift`: its own
    /// report says it dropped its share): say so, and hand its unflown tasks on.
    fn lost(&mut self, clock: &mut FleetClock, loss: Loss, how: &str) {
        let why = match how {
            "adrift" => "it heard no answer and dropped its share",
            _ => "its link went",
        };
        eprintln!(
            "fleet-allocator: {} lost at t = {:.1} s ({why}), {} task(s) not flown",
            clock.vehicles[loss.vehicle].name,
            loss.time_s,
            loss.unflown.len()
        );
        self.detected.push(how.into());
        let name = clock.vehicles[loss.vehicle].name.clone();
        self.view.say(&format!(
            "{name} lost at t = {:.1} s, {} task(s) not flown",
            loss.time_s,
            loss.unflown.len()
        ));
        let extra: Vec<([u32; 2], usize)> =
            loss.unflown.iter().map(|t| (*t, loss.vehicle)).collect();
        let survivors = clock.survivors();
        let reason = format!("{name} lost");
        self.hand_on(clock, (&extra, &survivors), loss.time_s, &reason);
    }

    /// Vehicle `k` is back from a cut link: its unflown tasks went to others when it was
    /// lost, so its share is what it collected, plus what it can fly of the tasks nobody
    /// could (the others' shares stay: they could not fly those then, and have less time
    /// now); it always gets a new share version: the one it flew before the cut is no longer
    /// its own.
    fn rejoin(&mut self, clock: &mut FleetClock, k: usize) {
        let name = clock.vehicles[k].name.clone();
        let t = clock.vehicles[k].last.as_ref().map_or(0.0, |r| r.t);
        eprintln!("fleet-allocator: {name} is back at t = {t:.1} s (its link came back)");
        self.view.say(&format!("{name} is back at t = {t:.1} s"));
        let collected =
            (clock.vehicles[k].last.as_ref()).map_or(Vec::new(), |r| r.collected.clone());
        let before = clock.vehicles[k].task_set;
        clock.vehicles[k].tasks = collected;
        // Its share version above its own reduction, if it made one (it takes only newer).
        let own = clock.vehicles[k].last.as_ref().map_or(0, |r| r.task_set);
        if let Some(team) = self.team.as_mut() {
            team.version = team.version.max(own);
        }
        let given_up = std::mem::take(&mut clock.vehicles[k].given_up);
        self.orphans.extend(given_up.into_iter().map(|t| (t, k)));
        let orphans = std::mem::take(&mut self.orphans);
        self.hand_on(clock, (&orphans, &[k]), t, &format!("{name} back"));
        if clock.vehicles[k].task_set == before
            && let Some(team) = self.team.as_mut()
        {
            team.version += 1;
            let tasks = clock.vehicles[k].tasks.clone();
            clock.hand(k, team.version, tasks);
        }
    }

    /// Plan `extra` (task, its last owner) and the unflown tasks of the vehicles `among`
    /// anew over them; log the moves; what nobody can fly waits for a vehicle that comes
    /// back.
    fn hand_on(
        &mut self,
        clock: &mut FleetClock,
        (extra, among): (&[([u32; 2], usize)], &[usize]),
        time_s: f64,
        reason: &str,
    ) {
        let Some(team) = self.team.as_mut() else {
            return;
        };
        match reallocate(team, clock, (extra, among), time_s, reason) {
            Ok(moves) => {
                for m in &moves {
                    let [a, b] = m.tasks[0];
                    self.view.say(&format!(
                        "task {a}-{b}: {} -> {}",
                        m.from,
                        m.to.as_deref().unwrap_or("nobody (lost)")
                    ));
                    if m.to.is_none()
                        && let Some(from) = clock.find(&m.from)
                    {
                        self.orphans.push((m.tasks[0], from));
                    }
                }
                self.reallocations.extend(moves);
            }
            Err(e) => eprintln!("fleet-allocator: no reallocation ({reason}): {e:#}"),
        }
    }

    /// Do what is due: kill and cut requests to the launcher, shares to vehicles back from
    /// a cut, ticks to the vehicles.
    fn act(&mut self, clock: &mut FleetClock) -> anyhow::Result<()> {
        loop {
            for k in std::mem::take(&mut clock.rejoined) {
                self.rejoin(clock, k);
            }
            match clock.due() {
                Due::Nothing => return Ok(()),
                Due::Kill(ks) => {
                    let mut out = std::io::stdout().lock();
                    for k in ks {
                        writeln!(out, "kill {}", clock.vehicles[k].name)?;
                        let line = format!("kill {} (--kill-vehicle)", clock.vehicles[k].name);
                        self.view.say(&line);
                    }
                    out.flush()?;
                }
                Due::Cut(ks) | Due::Restore(ks) => {
                    let cut = clock.vehicles[ks[0]].member == Member::Cutting;
                    let word = if cut { "cut" } else { "restore" };
                    let mut out = std::io::stdout().lock();
                    for k in ks {
                        writeln!(out, "{word} {}", clock.vehicles[k].name)?;
                        let line =
                            format!("{word} the link of {} (--cut-link)", clock.vehicles[k].name);
                        self.view.say(&line);
                        // Real time: a vehicle counted lost whose link is back rejoins when
                        // its bridge does; one whose stack ended meanwhile never will.
                        let rejoining = clock.vehicles[k].member == Member::Rejoining;
                        if !cut && rejoining && !clock.lockstep() {
                            self.silent[k] = Some(Instant::now());
                        }
                    }
                    out.flush()?;
                }
                Due::Ticks(ticks) => {
                    for t in &ticks {
                        self.send(t, clock.vehicles[t.to].number)?;
                    }
                    if let Some(t) = ticks.first().filter(|_| self.view.is_on()) {
                        let fleet = self.fleet(clock);
                        self.view.show(t.t, &fleet);
                    }
                }
            }
        }
    }

    fn on_frame(&mut self, clock: &mut FleetClock, key: &str, bytes: &[u8]) {
        let ids = IdRange {
            waypoints: MAX_WAYPOINTS as u32,
        };
        let Some(k) = vehicle_of(key).and_then(|v| clock.find(v)) else {
            self.refused += 1;
            return;
        };
        let m: FleetState = match wire::decode(bytes) {
            Ok(m) if authentic(&self.key, &m) => m,
            Ok(_) | Err(_) => {
                self.refused += 1;
                eprintln!(
                    "fleet-allocator: refused a frame on {key}: not a FleetState signed with the fleet key"
                );
                return;
            }
        };
        if let Err(e) = m.validate(&ids) {
            self.refused += 1;
            eprintln!("fleet-allocator: refused a FleetState from {key}: {e}");
            return;
        }
        let h = m.header;
        // A vehicle's run is the one its first report names; a repeat is dropped.
        if *self.run_hash[k].get_or_insert(h.run_id) != h.run_id {
            self.refused += 1;
            return;
        }
        // A vehicle back from a cut sends again what it last sent (it waits for its answer).
        let again = clock.vehicles[k].member == Member::Rejoining;
        if let Some((p, s)) = self.last_seq[k]
            && p == h.publisher_id
            && (h.seq < s || (h.seq == s && !again))
        {
            return;
        }
        self.last_seq[k] = Some((h.publisher_id, h.seq));
        self.last_state[k] = Some(m);
        self.reports_in += 1;
        self.bytes_in += bytes.len() as u64;
        let report = Report {
            t: h.sim_time_s,
            status: MissionStatus::from_code(m.status).unwrap_or(MissionStatus::Running),
            under_way: m.under_way == 1,
            edges_done: m.edges_done,
            waypoint: m.waypoint,
            heading_to: m.heading_to,
            t_available_s: m.t_available_s,
            fixes: m.fixes.as_slice().to_vec(),
            collected: m.collected_tasks.as_slice().to_vec(),
            plan: m.plan.as_slice().to_vec(),
            plan_ends: m.plan_ends == 1,
            task_set: m.task_set,
            adrift: m.adrift == 1,
        };
        // It dropped its share by itself (no answer for too long): lost, its tasks handed
        // on, and back at once with this report.
        if let Some(loss) = clock.on_adrift(k, &report) {
            self.lost(clock, loss, "adrift");
        }
        let replay = clock.on_report(k, report);
        if let Some(t) = replay
            && let Err(e) = self.send(&t, clock.vehicles[k].number)
        {
            eprintln!("fleet-allocator: cannot send a tick again: {e:#}");
        }
    }

    fn send(&mut self, t: &Tick, number: u32) -> anyhow::Result<()> {
        let Some(run_id) = self.run_hash[t.to] else {
            return Ok(());
        };
        self.seq[t.to] += 1;
        let mut m = FleetTick {
            header: Header {
                seq: self.seq[t.to],
                publish_ns: shared_types::clock::monotonic_ns(),
                sim_time_s: t.t,
                run_id,
                publisher_id: self.publisher_id,
                ..Header::default()
            },
            ..FleetTick::default()
        };
        m.vehicle = number;
        m.task_set = t.task_set;
        m.tasks
            .set(&t.tasks, "FleetTick", "tasks")
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        for peer in &t.peers {
            let mut p = FleetPeer {
                vehicle: peer.number,
                plan_ends: u32::from(peer.plan_ends),
                ..FleetPeer::default()
            };
            p.fixes
                .set(&peer.fixes, "FleetTick", "peers.fixes")
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            p.plan
                .set(&peer.plan, "FleetTick", "peers.plan")
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            m.peers
                .push(p)
                .map_err(|c| anyhow::anyhow!("FleetTick.peers: more than {c}"))?;
        }
        m.header.mac = seal(&self.key, &m);
        let mut frame = Vec::new();
        wire::encode(&m, &mut frame);
        self.bytes_out += frame.len() as u64;
        self.publishers[t.to]
            .put(frame)
            .wait()
            .map_err(|e| anyhow::anyhow!("cannot send a tick to zenoh: {e}"))
    }

    /// Every vehicle as the shore knows it now (for the scene).
    fn fleet(&self, clock: &FleetClock) -> Vec<FleetVehicle> {
        (clock.vehicles.iter().zip(&self.last_state))
            .map(|(v, m)| {
                let start = (self.team.as_ref())
                    .and_then(|t| {
                        let p = t.plan.iter().find(|p| p.name == v.name)?;
                        t.scenario.waypoint(p.start).map(|w| w.pos())
                    })
                    .unwrap_or([0.0; 3]);
                let fixes: Vec<(f64, [f64; 3])> = (m.iter())
                    .flat_map(|m| m.fixes.as_slice())
                    .map(|f| (f.sim_time_s, f.position))
                    .collect();
                let r = v.last.as_ref();
                FleetVehicle {
                    vehicle: v.name.clone(),
                    member: member_name(v.member).into(),
                    status: match r.map(|r| r.status) {
                        None | Some(MissionStatus::Running) => "running",
                        Some(MissionStatus::Succeeded) => "succeeded",
                        Some(_) => "failed",
                    }
                    .into(),
                    position: fixes.last().map_or(start, |f| f.1),
                    waypoint: m.map_or(0, |m| m.waypoint),
                    heading_to: m.map_or(0, |m| m.heading_to),
                    edges_done: m.map_or(0, |m| m.edges_done),
                    t_available_s: m.map_or(0.0, |m| m.t_available_s),
                    collected_weight: m.map_or(0.0, |m| m.collected_weight),
                    task_set: v.task_set,
                    tasks: v.tasks.clone(),
                    collected_tasks: r.map_or(Vec::new(), |r| r.collected.clone()),
                    collisions_vehicle: m.map_or(0, |m| m.collisions_vehicle),
                    report_s: r.map(|r| r.t),
                    // To 0.1 m and 0.1 s: far inside the plan's own tolerance, and 40 % fewer
                    // bytes in the scene.
                    plan: (r.iter().flat_map(|r| &r.plan))
                        .map(|s| {
                            [s.t, s.pos[0], s.pos[1], s.pos[2]].map(|x| (x * 10.0).round() / 10.0)
                        })
                        .collect(),
                    number: v.number,
                    fixes,
                }
            })
            .collect()
    }

    fn log(&self, clock: &FleetClock, wall_s: f64) -> AllocatorLog {
        AllocatorLog {
            vehicles: (clock.vehicles.iter())
                .map(|v| VehicleLog {
                    name: v.name.clone(),
                    member: match v.member {
                        Member::Expected => "never_heard",
                        Member::Flying | Member::Dying | Member::Silent | Member::Cutting => {
                            "flying"
                        }
                        Member::Ended(..) => "ended",
                        Member::Lost(_) | Member::Rejoining => "lost",
                    }
                    .into(),
                    status: v.last.as_ref().map(|r| r.status),
                    last_report_s: v.last.as_ref().map(|r| r.t),
                    t_available_s: v.last.as_ref().map(|r| r.t_available_s),
                    edges_done: v.last.as_ref().map(|r| r.edges_done),
                    collected_tasks: v.last.as_ref().map_or(Vec::new(), |r| r.collected.clone()),
                    tasks: v.tasks.clone(),
                    task_set: v.task_set,
                })
                .collect(),
            losses: (clock.losses.iter().zip(&self.detected))
                .map(|(l, how)| LossLog {
                    vehicle: clock.vehicles[l.vehicle].name.clone(),
                    time_s: l.time_s,
                    injected: l.injected,
                    detected_by: how.clone(),
                    unflown: l.unflown.clone(),
                })
                .collect(),
            reallocations: self.reallocations.clone(),
            reports_in: self.reports_in,
            ticks_out: clock.ticks_sent,
            bytes_in: self.bytes_in,
            bytes_out: self.bytes_out,
            refused: self.refused,
            wall_s,
            cpu_s: shared_types::clock::process_cpu_s(),
            live: None,
        }
    }
}
