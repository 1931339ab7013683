//! Link → host: frames from zenoh, checked and published on the host's topics.
//!
//! Each frame is refused unless its layout hash is this build's (the error names the topic),
//! its MAC verifies under the run key, it belongs to the run and passes `validate()`. Then
//! exactly-once: the bridge remembers the last sequence number per original publisher
//! (journalled, so a restarted bridge remembers too), drops what it has delivered, and on a
//! gap — or when a peer bridge (re)appears — asks the peers for their recent frames before it
//! goes on, so nothing is lost and nothing arrives twice or out of order.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use serde::{Deserialize, Serialize};
use shared_types::ipc::{Bus, IpcError, Publisher, RunKey, authentic};
use shared_types::messages::{IdRange, Message};
use shared_types::node::{Journal, RoleContext};
use shared_types::wire::{self, WireError};
use zenoh::Wait;

use super::session::QUERY_TIMEOUT;
use super::{Ends, ForTopic, for_topic, not_bridged};

/// What the zenoh callbacks hand the inbound thread.
pub enum Event {
    Frame(Vec<u8>),
    /// A peer bridge's liveliness token appeared: its cache key.
    PeerUp(String),
    PeerDown(String),
}

/// Why a frame was not delivered.
pub struct Refusal {
    pub message: &'static str,
    pub kind: &'static str,
    pub detail: String,
}

/// Whether `(publisher, seq)` is the next message of its publisher.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Admit {
    Next,
    Duplicate,
    Gap,
}

/// One incoming topic's publisher, whatever its payload type.
pub trait Incoming {
    /// Decode and check `frame`; if `admit` says so, publish it. Returns what `admit` said
    /// and whether the message ends the mission.
    fn deliver(
        &mut self,
        frame: &[u8],
        admit: &mut dyn FnMut(u64, u64) -> Admit,
    ) -> Result<(Admit, bool), Refusal>;
    /// Deliver history to host subscribers that joined since the last send.
    fn refresh(&self);
}

struct Topic<T: Message> {
    publisher: Publisher<T>,
    key: RunKey,
    run_hash: u64,
    ids: IdRange,
    ended: Ends<T>,
}

impl<T: Message> Incoming for Topic<T> {
    fn deliver(
        &mut self,
        frame: &[u8],
        admit: &mut dyn FnMut(u64, u64) -> Admit,
    ) -> Result<(Admit, bool), Refusal> {
        let refuse = |kind: &'static str, detail: String| Refusal {
            message: T::NAME,
            kind,
            detail,
        };
        let msg: T = wire::decode(frame).map_err(|e: WireError| refuse(e.kind(), e.to_string()))?;
        if !authentic(&self.key, &msg) {
            return Err(refuse(
                "unauthenticated",
                "header.mac: not signed with this run's key".into(),
            ));
        }
        let h = msg.header();
        if h.run_id != self.run_hash {
            return Err(refuse(
                "foreign_run_id",
                "header.run_id: sample from another run".into(),
            ));
        }
        msg.validate(&self.ids)
            .map_err(|e| refuse(e.kind(), e.to_string()))?;
        let verdict = admit(h.publisher_id, h.seq);
        if verdict == Admit::Next {
            self.publisher
                .send_verbatim(&msg)
                .map_err(|e| refuse("host_publish", e.to_string()))?;
        }
        Ok((verdict, (self.ended)(&msg)))
    }
    fn refresh(&self) {
        self.publisher.refresh();
    }
}

/// The publisher of `topic` on `bus`.
pub fn publisher(bus: &Bus, topic: &str, ids: IdRange) -> Result<Box<dyn Incoming>, IpcError> {
    struct Make<'a>(&'a Bus, IdRange);
    impl ForTopic for Make<'_> {
        type Out = Result<Box<dyn Incoming>, IpcError>;
        fn with<T: Message>(self, ended: Ends<T>) -> Self::Out {
            Ok(Box::new(Topic {
                publisher: Publisher::<T>::new(self.0)?,
                key: self.0.key().clone(),
                run_hash: self.0.run().hash(),
                ids: self.1,
                ended,
            }))
        }
    }
    for_topic(topic, Make(bus, ids)).unwrap_or_else(|| Err(not_bridged(topic)))
}

/// One journal record: a message delivered to the host.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct Delivered {
    topic: u16,
    publisher: u64,
    seq: u64,
}

/// What the inbound side counts (for the bridge's statistics file).
#[derive(Debug, Clone, Default)]
pub struct InboundStats {
    pub delivered: u64,
    pub duplicates: u64,
    /// Queries for peers' recent frames (on a new peer or a gap).
    pub syncs: u64,
    /// Messages a gap was found to have lost for good (no peer had them any more).
    pub lost: u64,
    pub rejected: BTreeMap<String, BTreeMap<String, u64>>,
}

/// Shared between the inbound thread and the bridge's main loop.
#[derive(Default)]
pub struct Shared {
    pub stats: Mutex<InboundStats>,
    pub mission_over: AtomicBool,
    pub stop: AtomicBool,
}

/// The inbound thread's state.
pub struct Inbound {
    session: zenoh::Session,
    /// By topic code; `None` for topics this bridge does not carry inbound.
    topics: Vec<Option<Box<dyn Incoming>>>,
    /// Last delivered sequence number per (topic code, original publisher).
    last: BTreeMap<(u16, u64), u64>,
    journal: Journal,
    /// Cache keys of the peer bridges that are up.
    peers: Vec<String>,
    shared: Arc<Shared>,
    /// Frames past a gap, waiting for the peers' answer.
    held: Vec<Vec<u8>>,
    /// Vehicle states are periodic: a lost one is not worth a query.
    lossy_topic: Option<u16>,
    /// Carried topics that already have a publisher on this host (served outbound instead).
    pub local: Vec<&'static str>,
}

impl Inbound {
    pub fn new(
        ctx: &RoleContext,
        session: zenoh::Session,
        bus: &Bus,
        carried: &[&str],
        shared: Arc<Shared>,
        sole_publisher: bool,
    ) -> Result<Inbound, super::bridge::BridgeError> {
        let mut topics: Vec<Option<Box<dyn Incoming>>> = Vec::new();
        let mut local = Vec::new();
        for t in wire::BRIDGED_TOPICS {
            if !carried.contains(&t) {
                topics.push(None);
                continue;
            }
            match publisher(bus, t, ctx.ids) {
                Ok(p) => topics.push(Some(p)),
                // Beside a complete run on one host (a bridge started to let peers watch
                // it), the topic's own role publishes here: serve it to peers instead.
                Err(IpcError::SlotTaken { service }) if !sole_publisher => {
                    eprintln!(
                        "{}: {service} has its own publisher on this host; bridged outbound",
                        ctx.role.as_str()
                    );
                    local.push(t);
                    topics.push(None);
                }
                Err(e) => return Err(e.into()),
            }
        }
        let journal = Journal::open(ctx)?;
        let mut last = BTreeMap::new();
        if ctx.resume {
            for d in journal.records::<Delivered>()? {
                let e = last.entry((d.topic, d.publisher)).or_insert(0);
                *e = (*e).max(d.seq);
            }
        }
        Ok(Inbound {
            session,
            topics,
            last,
            journal,
            peers: Vec::new(),
            shared,
            held: Vec::new(),
            lossy_topic: wire::topic_code("vehicle_state"),
            local,
        })
    }

    /// Run until told to stop: deliver frames, sync with peers that appear.
    pub fn run(mut self, events: Receiver<Event>, slice: Duration) {
        while !self.shared.stop.load(Ordering::Relaxed) {
            shared_types::liveness::advance();
            for t in self.topics.iter().flatten() {
                t.refresh();
            }
            match events.recv_timeout(slice) {
                Ok(Event::Frame(f)) => self.on_frame(f),
                Ok(Event::PeerUp(key)) => {
                    if !self.peers.contains(&key) {
                        self.peers.push(key.clone());
                    }
                    self.sync(&[key]);
                }
                Ok(Event::PeerDown(key)) => self.peers.retain(|k| *k != key),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
        }
    }

    fn on_frame(&mut self, frame: Vec<u8>) {
        if self.deliver(&frame, false) == Some(Admit::Gap) {
            self.held.push(frame);
            let peers = self.peers.clone();
            self.sync(&peers);
            // What the peers could not fill is gone: go on from here.
            for f in std::mem::take(&mut self.held) {
                self.deliver(&f, true);
            }
        }
    }

    /// Ask `peers` for their recent frames and deliver the ones not delivered yet, in order.
    fn sync(&mut self, peers: &[String]) {
        for key in peers {
            self.count(|s| s.syncs += 1);
            let replies = match self
                .session
                .get(key.clone())
                .target(zenoh::query::QueryTarget::All)
                // Every reply has the same key: consolidating would keep only one.
                .consolidation(zenoh::query::ConsolidationMode::None)
                .timeout(QUERY_TIMEOUT)
                .wait()
            {
                Ok(r) => r,
                Err(e) => {
                    eprintln!("warning: cannot query {key}: {e}");
                    continue;
                }
            };
            while let Ok(reply) = replies.recv() {
                if let Ok(sample) = reply.result() {
                    let bytes = sample.payload().to_bytes().into_owned();
                    self.deliver(&bytes, true);
                }
            }
        }
    }

    /// Deliver one frame. `accept_gap`: a gap is delivered across (after a sync).
    fn deliver(&mut self, frame: &[u8], accept_gap: bool) -> Option<Admit> {
        let code = match wire::frame_head(frame) {
            Ok(h) => wire::topic_code(h.topic)?,
            Err(e) => {
                self.refuse(Refusal {
                    message: "frame",
                    kind: e.kind(),
                    detail: e.to_string(),
                });
                return None;
            }
        };
        let lossy = Some(code) == self.lossy_topic;
        let last = &mut self.last;
        let journal = &mut self.journal;
        let mut lost = 0;
        let mut admit = |publisher: u64, seq: u64| {
            let prev = last.get(&(code, publisher)).copied();
            match prev {
                Some(p) if seq <= p => return Admit::Duplicate,
                Some(p) if seq > p + 1 && !accept_gap && !lossy => return Admit::Gap,
                Some(p) => lost += seq - p - 1,
                None => {}
            }
            last.insert((code, publisher), seq);
            let _ = journal.append(&Delivered {
                topic: code,
                publisher,
                seq,
            });
            Admit::Next
        };
        let topic = self.topics.get_mut(code as usize)?.as_mut()?;
        match topic.deliver(frame, &mut admit) {
            Ok((verdict, ended)) => {
                if ended {
                    self.shared.mission_over.store(true, Ordering::Relaxed);
                }
                self.count(|s| match verdict {
                    Admit::Next => {
                        s.delivered += 1;
                        if !lossy {
                            s.lost += lost;
                        }
                    }
                    Admit::Duplicate => s.duplicates += 1,
                    Admit::Gap => {}
                });
                Some(verdict)
            }
            Err(r) => {
                self.refuse(r);
                None
            }
        }
    }

    fn refuse(&self, r: Refusal) {
        let first = self.count(|s| {
            let n = s
                .rejected
                .entry(r.message.to_string())
                .or_default()
                .entry(r.kind.to_string())
                .or_insert(0);
            *n += 1;
            *n == 1
        });
        if first {
            eprintln!(
                "error: refused {} from the link ({}): {}; further refusals of this kind are counted silently",
                r.message, r.kind, r.detail
            );
        }
    }

    fn count<R: Default>(&self, f: impl FnOnce(&mut InboundStats) -> R) -> R {
        self.shared
            .stats
            .lock()
            .map(|mut s| f(&mut s))
            .unwrap_or_default()
    }
}

/// Subscribe `session` to the carried topics' keys and to the peers' liveliness; every event
/// goes into one channel, so frames and peer changes are handled in arrival order.
pub struct Taps {
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _liveliness: zenoh::pubsub::Subscriber<()>,
}

pub fn tap(
    session: &zenoh::Session,
    keys: &[String],
    peers_key: &str,
    own_token: &str,
    cache_key_of: impl Fn(&str) -> String + Send + Sync + 'static,
    events: SyncSender<Event>,
) -> anyhow::Result<Taps> {
    let mut subscribers = Vec::new();
    for k in keys {
        let tx = events.clone();
        subscribers.push(
            session
                .declare_subscriber(k.clone())
                .callback(move |sample| {
                    // Blocks when the thread falls behind: back-pressure to the link, never
                    // a dropped message.
                    let _ = tx.send(Event::Frame(sample.payload().to_bytes().into_owned()));
                })
                .wait()
                .map_err(|e| anyhow::anyhow!("cannot subscribe to {k}: {e}"))?,
        );
    }
    let own = own_token.to_string();
    let liveliness = session
        .liveliness()
        .declare_subscriber(peers_key.to_string())
        .history(true)
        .callback(move |sample| {
            let token = sample.key_expr().as_str();
            if token == own {
                return;
            }
            let key = cache_key_of(token);
            let _ = events.send(match sample.kind() {
                zenoh::sample::SampleKind::Put => Event::PeerUp(key),
                zenoh::sample::SampleKind::Delete => Event::PeerDown(key),
            });
        })
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot watch {peers_key}: {e}"))?;
    Ok(Taps {
        _subscribers: subscribers,
        _liveliness: liveliness,
    })
}
