//! The bridge's loop: host topics out to zenoh on the role loop's thread, zenoh frames in on
//! a thread of its own.
//!
//! Which way a topic goes follows from who publishes it ([`Side::owns`]): a bridge
//! subscribes on its host to the topics its side owns and publishes there the ones it does
//! not, and on zenoh the other way round, so nothing it received from zenoh goes back out.
//! Beside a complete run on one host (a bridge started to let peers watch it), a topic of the
//! other side that a role of this host already publishes is served outbound instead.
//!
//! Keys: `auv/<vehicle>/<topic>` carry frames ([`shared_types::wire`]);
//! `auv/<vehicle>/_bridge/<side>` is each bridge's liveliness token and
//! `auv/<vehicle>/_recent/<side>` its queryable cache of recent frames.

use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use shared_types::ipc::{Bus, IpcError, WakeSource};
use shared_types::node::{Inputs, RoleContext, RoleLogic, RoleStats, Turn, run_role};
use zenoh::Wait;

use super::inbound::{self, Event, Inbound, Shared};
use super::outbound::{self, Cache, Outgoing, Sender};
use super::side::Side;

/// Errors of a bridge's run.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error("{0:#}")]
    Link(#[from] anyhow::Error),
}

impl BridgeError {
    pub fn as_ipc(&self) -> Option<&IpcError> {
        match self {
            BridgeError::Ipc(e) => Some(e),
            _ => None,
        }
    }
}

/// Run the bridge of `side` for `vehicle` on `session` until the mission is over or it is
/// told to stop.
pub fn bridge(
    ctx: &RoleContext,
    session: &zenoh::Session,
    vehicle: &str,
    side: Side,
    topics: &[&'static str],
    sole_publisher: bool,
) -> Result<(), BridgeError> {
    let v = vehicle;
    let (outgoing, incoming): (Vec<&str>, Vec<&str>) =
        topics.iter().copied().partition(|t| side.owns(t));
    let bus = Bus::join(&ctx.run, &ctx.key, ctx.role.as_str(), true)?;
    let shared = Arc::new(Shared::default());
    let (inbound_thread, local) =
        start_inbound(ctx, session, (v, side), &incoming, &shared, sole_publisher)?;
    // What the other side owns but a role of this host publishes goes out, not in.
    let outgoing: Vec<&str> = outgoing.into_iter().chain(local).collect();
    let subs: Vec<Box<dyn Outgoing>> = outgoing
        .iter()
        .map(|t| outbound::subscribe(&bus, t, ctx.ids))
        .collect::<Result<_, _>>()?;
    let keys: Vec<String> = outgoing.iter().map(|t| format!("auv/{v}/{t}")).collect();
    let cache = Arc::new(Mutex::new(Cache::default()));
    let sender = Sender::new(session, &keys, Arc::clone(&cache))?;
    outbound::serve_cache(session, format!("auv/{v}/_recent/{}", side.as_str()), cache)?;

    // Announce this bridge last: a peer that sees the token finds the cache and the taps up.
    let token_key = format!("auv/{v}/_bridge/{}", side.as_str());
    let _token = session
        .liveliness()
        .declare_token(token_key.clone())
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot declare the liveliness token {token_key}: {e}"))?;

    let inputs = BridgeInputs { subs };
    let mut logic = BridgeLogic {
        sender,
        shared: Arc::clone(&shared),
        slice: ctx.wait_slice(),
        over: false,
        sim_time_s: 0.0,
    };
    let result = run_role(ctx, &inputs, &mut logic);
    shared.stop.store(true, Ordering::Relaxed);
    let _ = inbound_thread.join();
    result.map(|_| ())
}

/// Start the inbound thread (it makes its own node: iceoryx2 ports stay on their thread).
fn start_inbound(
    ctx: &RoleContext,
    session: &zenoh::Session,
    (vehicle, side): (&str, Side),
    incoming: &[&'static str],
    shared: &Arc<Shared>,
    sole_publisher: bool,
) -> Result<(std::thread::JoinHandle<()>, Vec<&'static str>), BridgeError> {
    let (events_tx, events_rx) = std::sync::mpsc::sync_channel::<Event>(4096);
    let keys: Vec<String> = incoming
        .iter()
        .map(|t| format!("auv/{vehicle}/{t}"))
        .collect();
    let v = vehicle.to_string();
    let taps = inbound::tap(
        session,
        &keys,
        &format!("auv/{vehicle}/_bridge/*"),
        &format!("auv/{vehicle}/_bridge/{}", side.as_str()),
        move |token| {
            let peer_side = token.rsplit('/').next().unwrap_or("");
            format!("auv/{v}/_recent/{peer_side}")
        },
        events_tx,
    )?;
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<Vec<&'static str>, BridgeError>>();
    let (ctx, session, shared) = (ctx.clone(), session.clone(), Arc::clone(shared));
    let incoming: Vec<&'static str> = incoming.to_vec();
    let slice = ctx.wait_slice();
    let thread = std::thread::Builder::new()
        .name("bridge-inbound".into())
        .spawn(move || {
            let _taps = taps;
            let started = Bus::join(
                &ctx.run,
                &ctx.key,
                &format!("{}-inbound", ctx.role.as_str()),
                false,
            )
            .map_err(BridgeError::from)
            .and_then(|bus| {
                let inbound = Inbound::new(&ctx, session, &bus, &incoming, shared, sole_publisher)?;
                Ok((inbound, bus))
            });
            match started {
                Ok((inbound, _bus)) => {
                    let _ = ready_tx.send(Ok(inbound.local.clone()));
                    inbound.run(events_rx, slice);
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                }
            }
        })?;
    match ready_rx.recv() {
        Ok(Ok(local)) => Ok((thread, local)),
        Ok(Err(e)) => Err(e),
        Err(_) => Err(BridgeError::Link(anyhow::anyhow!(
            "the inbound thread ended before it started"
        ))),
    }
}

struct BridgeInputs {
    subs: Vec<Box<dyn Outgoing>>,
}

impl Inputs for BridgeInputs {
    fn wake_sources(&self) -> Vec<WakeSource<'_>> {
        self.subs.iter().map(|s| s.wake_source()).collect()
    }
    fn has_samples(&self) -> bool {
        self.subs.iter().any(|s| s.has_samples())
    }
    fn rejected(&self) -> u64 {
        self.subs.iter().map(|s| s.rejected()).sum()
    }
    fn report(&self, stats: &mut RoleStats) {
        for s in &self.subs {
            s.report(stats);
        }
    }
}

struct BridgeLogic {
    sender: Sender,
    shared: Arc<Shared>,
    slice: Duration,
    over: bool,
    sim_time_s: f64,
}

impl RoleLogic for BridgeLogic {
    type Inputs = BridgeInputs;
    type Error = BridgeError;

    fn turn(&mut self, inputs: &BridgeInputs) -> Result<Turn, BridgeError> {
        let (over, held) = self.sender.turn(&inputs.subs)?;
        self.over |= over || self.shared.mission_over.load(Ordering::Relaxed);
        Ok(Turn {
            sim_time_s: self.sim_time_s,
            mission_over: self.over,
            wait: if held > 0 { Duration::ZERO } else { self.slice },
        })
    }

    fn refresh(&self) {}

    fn report(&self, stats: &mut RoleStats) {
        stats
            .counters
            .insert("to_link".into(), self.sender.forwarded);
        if let Ok(s) = self.shared.stats.lock() {
            for (k, v) in [
                ("from_link", s.delivered),
                ("duplicates_dropped", s.duplicates),
                ("syncs", s.syncs),
                ("lost", s.lost),
            ] {
                stats.counters.insert(k.into(), v);
            }
            for (message, kinds) in &s.rejected {
                for (kind, n) in kinds {
                    *stats
                        .rejected
                        .entry(message.clone())
                        .or_default()
                        .entry(kind.clone())
                        .or_insert(0) += n;
                }
            }
        }
    }
}
