//! `auv-stack monitor --connect ENDPOINT`: a shore station in the terminal. It joins the
//! vehicles' zenoh network at the named endpoints (scouting off, like every session the stack
//! opens) and keeps one line per vehicle: waypoint, edges flown, T_available left, weight,
//! route version, and the last fault it saw (a re-plan and its reason, a bridge lost, a
//! refused frame). On a terminal the lines are redrawn in place; otherwise a line is printed
//! whenever a vehicle's state changes.
//!
//! Read-only like the local monitor: it subscribes, authenticates every frame with the fleet
//! key (`--key-file`) and decodes only frames of this build's layout.

use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use shared_types::ipc::{RunKey, authentic};
use shared_types::limits::MAX_WAYPOINTS;
use shared_types::messages::{
    IdRange, Message, MissionProgress, MissionStatus, Route, RouteReason,
};
use shared_types::wire;
use zenoh::Wait;

use crate::exit::{CmdResult, Failure, INTERNAL, SUCCESS};
use crate::link::session::{self, Endpoint};
use crate::observe::report::reason_name;

/// What the shore knows of one vehicle.
#[derive(Debug, Clone, Default, PartialEq)]
struct Vehicle {
    waypoint: Option<u32>,
    edges_done: u32,
    t_left_s: f64,
    weight: f64,
    elapsed_s: f64,
    route_version: u32,
    status: Option<MissionStatus>,
    last_fault: Option<String>,
    bridges: Vec<String>,
}

impl Vehicle {
    fn line(&self, name: &str) -> String {
        format!(
            "{name:<10} waypoint {:>3} ({:>2} edges)  t {:>7.1} s  T_available left {:>7.1} s  weight {:>5}  route v{:<3} {:<9}  bridges [{}]  last fault: {}",
            self.waypoint.map_or("-".to_string(), |w| w.to_string()),
            self.edges_done,
            self.elapsed_s,
            self.t_left_s,
            self.weight,
            self.route_version,
            match self.status {
                None => "",
                Some(MissionStatus::Running) => "running",
                Some(MissionStatus::Succeeded) => "succeeded",
                Some(_) => "failed",
            },
            self.bridges.join(" "),
            self.last_fault.as_deref().unwrap_or("-"),
        )
    }

    fn over(&self) -> bool {
        self.status.is_some_and(|s| s != MissionStatus::Running)
    }
}

enum Event {
    Frame(String, Vec<u8>),
    /// A bridge's liveliness token (key, up), seen on the session with this index.
    Token(usize, String, bool),
}

/// The vehicle chunk of `auv/<vehicle>/...`.
fn vehicle_of(key: &str) -> Option<String> {
    let mut parts = key.split('/');
    (parts.next() == Some("auv")).then_some(())?;
    parts.next().map(str::to_string)
}

pub struct ShoreArgs<'a> {
    pub connect: &'a [String],
    pub key: RunKey,
    pub zenoh_config: Option<&'a std::path::Path>,
    /// Exit once this many vehicles have been seen and all their missions are over.
    pub vehicles: Option<usize>,
    pub timeout_s: f64,
}

pub fn run(args: ShoreArgs) -> CmdResult {
    let connect = args
        .connect
        .iter()
        .map(|s| Endpoint::parse("--connect", s))
        .collect::<anyhow::Result<Vec<_>>>()
        .map_err(Failure::bad_input)?;
    // One client session per endpoint: a zenoh client attaches to one router only (the
    // first of its endpoints that answers), and each vehicle's front bridge is its own router.
    let (tx, rx) = std::sync::mpsc::sync_channel::<Event>(4096);
    let mut sessions = Vec::new();
    let mut taps = Vec::new();
    for (index, endpoint) in connect.iter().enumerate() {
        let session = session::open(
            session::Mode::Client,
            &[],
            std::slice::from_ref(endpoint),
            args.zenoh_config,
        )
        .map_err(Failure::bad_input)?;
        taps.push(tap(&session, index, &tx)?);
        sessions.push(session);
    }
    drop(tx);
    println!(
        "shore: connecting to {}",
        connect
            .iter()
            .map(|e| e.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let code = follow(&sessions, &rx, &args);
    drop(taps);
    for s in sessions {
        let _ = s.close().wait();
    }
    code
}

/// What one session listens to: routes, progress and the bridges' liveliness tokens.
type Taps = Vec<zenoh::pubsub::Subscriber<()>>;

fn tap(
    session: &zenoh::Session,
    index: usize,
    tx: &std::sync::mpsc::SyncSender<Event>,
) -> Result<Taps, Failure> {
    let mut subs = Vec::new();
    for topic in [Route::TOPIC, MissionProgress::TOPIC] {
        let tx = tx.clone();
        subs.push(
            session
                .declare_subscriber(format!("auv/*/{topic}"))
                .callback(move |s| {
                    let _ = tx.send(Event::Frame(
                        s.key_expr().as_str().to_string(),
                        s.payload().to_bytes().into_owned(),
                    ));
                })
                .wait()
                .map_err(|e| Failure::internal(anyhow::anyhow!("cannot subscribe: {e}")))?,
        );
    }
    let tx = tx.clone();
    let tokens = session
        .liveliness()
        .declare_subscriber("auv/*/_bridge/*")
        .history(true)
        .callback(move |s| {
            let up = s.kind() == zenoh::sample::SampleKind::Put;
            let _ = tx.send(Event::Token(index, s.key_expr().as_str().to_string(), up));
        })
        .wait()
        .map_err(|e| Failure::internal(anyhow::anyhow!("cannot watch the bridges: {e}")))?;
    subs.push(tokens);
    Ok(subs)
}

/// A bridge's recent frames (its `_recent` cache): what a shore that joined late missed.
fn recent(session: &zenoh::Session, token: &str) -> Vec<Event> {
    let (key, frames) = session::recent_frames(session, token);
    frames
        .into_iter()
        .map(|f| Event::Frame(key.clone(), f))
        .collect()
}

fn follow(sessions: &[zenoh::Session], rx: &Receiver<Event>, args: &ShoreArgs) -> CmdResult {
    let ids = IdRange {
        waypoints: MAX_WAYPOINTS as u32,
    };
    let terminal = std::io::stdout().is_terminal();
    let mut fleet: BTreeMap<String, Vehicle> = BTreeMap::new();
    let mut drawn = 0usize;
    let deadline = Instant::now() + Duration::from_secs_f64(args.timeout_s.max(0.0));
    loop {
        let event = match rx.recv_timeout(Duration::from_millis(200)) {
            Ok(e) => Some(e),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => return Ok(INTERNAL),
        };
        // A bridge that appears: first what it sent before this shore was listening.
        let mut events: Vec<Event> = match &event {
            Some(Event::Token(index, token, true)) => recent(&sessions[*index], token),
            _ => Vec::new(),
        };
        events.extend(event);
        for event in events {
            let (name, changed) = apply(&mut fleet, event, &args.key, &ids);
            if changed && let Some(name) = name {
                if terminal {
                    // Redraw the fleet in place.
                    if drawn > 0 {
                        print!("\x1b[{drawn}A");
                    }
                    for (n, v) in &fleet {
                        println!("\x1b[2K{}", v.line(n));
                    }
                    drawn = fleet.len();
                } else if let Some(v) = fleet.get(&name) {
                    println!("{}", v.line(&name));
                }
            }
        }
        if let Some(n) = args.vehicles
            && fleet.len() >= n
            && fleet.values().all(Vehicle::over)
        {
            println!("shore: {} vehicle(s), every mission over", fleet.len());
            return Ok(SUCCESS);
        }
        if Instant::now() > deadline {
            eprintln!("shore: timed out after {} s", args.timeout_s);
            return Ok(INTERNAL);
        }
    }
}

/// Take in one event; returns the vehicle it concerns and whether its line changed.
fn apply(
    fleet: &mut BTreeMap<String, Vehicle>,
    event: Event,
    key: &RunKey,
    ids: &IdRange,
) -> (Option<String>, bool) {
    match event {
        Event::Token(_, token, up) => {
            let Some(name) = vehicle_of(&token) else {
                return (None, false);
            };
            let side = token.rsplit('/').next().unwrap_or("").to_string();
            let v = fleet.entry(name.clone()).or_default();
            let before = v.clone();
            v.bridges.retain(|s| *s != side);
            if up {
                v.bridges.push(side);
                v.bridges.sort();
            } else if !v.over() {
                v.last_fault = Some(format!("bridge {side} lost at t {:.1} s", v.elapsed_s));
            }
            let changed = *v != before;
            (Some(name), changed)
        }
        Event::Frame(k, bytes) => {
            let Some(name) = vehicle_of(&k) else {
                return (None, false);
            };
            let v = fleet.entry(name.clone()).or_default();
            let before = v.clone();
            match wire::frame_head(&bytes).map(|h| h.topic) {
                Ok("route") => match checked::<Route>(&bytes, key, ids) {
                    Ok(r) => {
                        if r.version > v.route_version {
                            v.route_version = r.version;
                            if let Some(reason) =
                                RouteReason::from_code(r.reason).filter(|r| r.is_replan())
                            {
                                v.last_fault = Some(format!(
                                    "re-plan ({}) at t {:.1} s",
                                    reason_name(reason),
                                    r.header.sim_time_s
                                ));
                            }
                        }
                    }
                    Err(e) => v.last_fault = Some(e),
                },
                Ok("mission_progress") => match checked::<MissionProgress>(&bytes, key, ids) {
                    Ok(p) => {
                        if p.elapsed_s >= v.elapsed_s {
                            v.waypoint = Some(p.current_waypoint);
                            v.edges_done = p.edges_done;
                            v.t_left_s = p.t_available_s;
                            v.weight = p.collected_weight;
                            v.elapsed_s = p.elapsed_s;
                            v.status = p.mission_status();
                            if p.collisions > 0 {
                                v.last_fault = Some(format!("{} collision(s)", p.collisions));
                            }
                        }
                    }
                    Err(e) => v.last_fault = Some(e),
                },
                Ok(_) => {}
                Err(e) => v.last_fault = Some(format!("refused a frame: {e}")),
            }
            let changed = *v != before;
            (Some(name), changed)
        }
    }
}

/// A frame's message, authenticated with the fleet key and validated; the error says why not.
fn checked<T: Message>(bytes: &[u8], key: &RunKey, ids: &IdRange) -> Result<T, String> {
    let m: T = wire::decode(bytes).map_err(|e| format!("refused a frame: {e}"))?;
    if !authentic(key, &m) {
        return Err(format!(
            "refused a {}: not signed with the fleet key",
            T::NAME
        ));
    }
    m.validate(ids)
        .map_err(|e| format!("refused a {}: {e}", T::NAME))?;
    Ok(m)
}
