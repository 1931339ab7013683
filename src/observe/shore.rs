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
    FleetState, FleetTick, IdRange, Message, MissionProgress, MissionStatus, Route, RouteReason,
};
use shared_types::scenario::same_edge;
use shared_types::wire;
use zenoh::Wait;

use crate::exit::{CmdResult, Failure, INTERNAL, SUCCESS};
use crate::formats::allocation::AllocationFile;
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
    /// What its fleet's link says, once it reports `fleet_state`.
    fleet: Option<FleetMember>,
}

/// A vehicle of a fleet (`run --join-fleet`) as the shore sees it on the allocator's link.
#[derive(Debug, Clone, Default, PartialEq)]
struct FleetMember {
    under_way: bool,
    heading_to: u32,
    /// The version of the share it flies, and the share when the shore knows it (version 0
    /// is its mission's: known from `--allocation`; a higher one from its ticks).
    task_set: u32,
    share: Option<Vec<[u32; 2]>>,
    /// A newer share handed out in a tick, not yet announced by the vehicle.
    offered: Option<(u32, Vec<[u32; 2]>)>,
    collected: Vec<[u32; 2]>,
    collisions_vehicle: u32,
    /// It lost the fleet's link and dropped its share (`FleetState.adrift`).
    adrift: bool,
}

impl FleetMember {
    /// `share v1 [3-8* 4-17]` (`*`: flown), or what is known without the share.
    fn tasks(&self) -> String {
        let flown = |t: &[u32; 2]| self.collected.iter().any(|c| same_edge(c, t));
        let list = |ts: &[[u32; 2]]| {
            ts.iter()
                .map(|t| format!("{}-{}{}", t[0], t[1], if flown(t) { "*" } else { "" }))
                .collect::<Vec<_>>()
                .join(" ")
        };
        let mut out = match &self.share {
            _ if self.adrift => format!(
                "share v{} (dropped: what the shore heard it collect) [{}]",
                self.task_set,
                list(&self.collected)
            ),
            Some(share) => format!("share v{} [{}]", self.task_set, list(share)),
            None => format!(
                "share v{} (its mission's), flown [{}]",
                self.task_set,
                list(&self.collected)
            ),
        };
        if let Some((v, tasks)) = &self.offered
            && *v > self.task_set
        {
            out.push_str(&format!(" -> v{v} [{}]", list(tasks)));
        }
        out
    }
}

impl Vehicle {
    fn line(&self, name: &str) -> String {
        let mut line = self.mission_line(name);
        if let Some(f) = &self.fleet {
            let state = if self.lost() {
                "lost"
            } else if self.over() {
                "ended"
            } else if f.adrift {
                "adrift (it lost the link)"
            } else if f.under_way {
                "under way"
            } else {
                "on deck"
            };
            line.push_str(&format!(
                "  fleet: {state}, heading to {}, {} vehicle collision(s), {}",
                f.heading_to,
                f.collisions_vehicle,
                f.tasks()
            ));
        }
        line
    }

    fn mission_line(&self, name: &str) -> String {
        // No route heard (a fleet vehicle's routes stay aboard): none shown.
        let route = match self.route_version {
            0 => "-   ".to_string(),
            v => format!("v{v:<3}"),
        };
        format!(
            "{name:<10} waypoint {:>3} ({:>2} edges)  t {:>7.1} s  T_available left {:>7.1} s  weight {:>5}  route {route} {:<9}  bridges [{}]  last fault: {}",
            self.waypoint.map_or("-".to_string(), |w| w.to_string()),
            self.edges_done,
            self.elapsed_s,
            self.t_left_s,
            self.weight,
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
        self.status.is_some_and(|s| s != MissionStatus::Running) || self.lost()
    }

    /// What a line change is judged by: not the clock (a fleet vehicle reports every sonar
    /// period; its line is new when it reaches a waypoint, its share or its state changes).
    fn significant(&self) -> Vehicle {
        Vehicle {
            elapsed_s: 0.0,
            t_left_s: 0.0,
            ..self.clone()
        }
    }

    /// A fleet vehicle whose link went and did not come back.
    fn lost(&self) -> bool {
        self.fleet.is_some()
            && self.bridges.is_empty()
            && self.status.is_none_or(|s| s == MissionStatus::Running)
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
    /// A fleet's first shares (`allocation.json`).
    pub allocation: Option<&'a std::path::Path>,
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
    let first_shares: BTreeMap<String, Vec<[u32; 2]>> = match args.allocation {
        Some(path) => (AllocationFile::read(path)?.vehicles.into_iter())
            .map(|v| (v.name, v.tasks))
            .collect(),
        None => BTreeMap::new(),
    };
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
    let code = follow(&sessions, &rx, &args, &first_shares);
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
    for topic in [
        Route::TOPIC,
        MissionProgress::TOPIC,
        FleetState::TOPIC,
        FleetTick::TOPIC,
    ] {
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

fn follow(
    sessions: &[zenoh::Session],
    rx: &Receiver<Event>,
    args: &ShoreArgs,
    first_shares: &BTreeMap<String, Vec<[u32; 2]>>,
) -> CmdResult {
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
            if let Some(f) = name.as_ref().and_then(|n| {
                let v = fleet.get_mut(n)?;
                let f = v.fleet.as_mut()?;
                (f.task_set == 0 && f.share.is_none()).then_some(())?;
                Some((f, first_shares.get(n)?))
            }) {
                f.0.share = Some(f.1.clone());
            }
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
            } else if !before.over() {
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
                Ok("fleet_state") => match checked::<FleetState>(&bytes, key, ids) {
                    Ok(m) => {
                        let t = m.header.sim_time_s;
                        if t >= v.elapsed_s {
                            v.waypoint = Some(m.waypoint);
                            v.edges_done = m.edges_done;
                            v.t_left_s = m.t_available_s;
                            v.weight = m.collected_weight;
                            v.elapsed_s = t;
                            v.status = MissionStatus::from_code(m.status);
                            let f = v.fleet.get_or_insert_with(FleetMember::default);
                            f.under_way = m.under_way == 1;
                            f.heading_to = m.heading_to;
                            f.collected = m.collected_tasks.as_slice().to_vec();
                            f.collisions_vehicle = m.collisions_vehicle;
                            f.adrift = m.adrift == 1;
                            if m.task_set != f.task_set {
                                f.task_set = m.task_set;
                                f.share = (f.offered.as_ref())
                                    .filter(|(v, _)| *v == m.task_set)
                                    .map(|(_, tasks)| tasks.clone());
                            }
                        }
                    }
                    Err(e) => v.last_fault = Some(e),
                },
                Ok("fleet_tick") => match checked::<FleetTick>(&bytes, key, ids) {
                    Ok(m) => {
                        let f = v.fleet.get_or_insert_with(FleetMember::default);
                        let newer = f.offered.as_ref().is_none_or(|(v, _)| m.task_set > *v);
                        if m.task_set > 0 && newer {
                            let tasks = m.tasks.as_slice().to_vec();
                            if m.task_set == f.task_set {
                                f.share = Some(tasks.clone());
                            }
                            f.offered = Some((m.task_set, tasks));
                        }
                    }
                    Err(e) => v.last_fault = Some(e),
                },
                Ok(_) => {}
                Err(e) => v.last_fault = Some(format!("refused a frame: {e}")),
            }
            let changed = v.significant() != before.significant();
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fleet_vehicle_shows_its_share_flown_and_offered_and_once_adrift_only_what_it_kept() {
        let mut f = FleetMember {
            task_set: 1,
            share: Some(vec![[3, 8], [4, 17]]),
            offered: Some((2, vec![[4, 17], [7, 20]])),
            collected: vec![[8, 3]],
            under_way: true,
            ..FleetMember::default()
        };
        assert_eq!(f.tasks(), "share v1 [3-8* 4-17] -> v2 [4-17 7-20]");
        let v = Vehicle {
            fleet: Some(f.clone()),
            bridges: vec!["front".into()],
            status: Some(MissionStatus::Running),
            ..Vehicle::default()
        };
        assert!(
            v.line("v2").contains("fleet: under way"),
            "{}",
            v.line("v2")
        );
        f.adrift = true;
        f.task_set = 2;
        f.offered = None;
        assert_eq!(
            f.tasks(),
            "share v2 (dropped: what the shore heard it collect) [8-3*]"
        );
        let v = Vehicle {
            fleet: Some(f),
            ..v
        };
        assert!(v.line("v2").contains("fleet: adrift"), "{}", v.line("v2"));
    }
}
