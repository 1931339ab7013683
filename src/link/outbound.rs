//! Host → link: the bridge's subscribers on its host's topics, forwarding to zenoh.
//!
//! * Order: messages are forwarded in publish-time order across topics (a path before the
//!   verdict that names it), and a message stamped after the current drain began waits for
//!   the next drain — anything its publisher sent before it is then surely drained too.
//! * Recent frames stay in a cache (the last [`CACHE_PER_TOPIC`] per topic) that a peer
//!   queries when it (re)connects or finds a gap, so a bridge that was down misses nothing.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use shared_types::ipc::{Bus, IpcError, Subscriber, WakeSource};
use shared_types::messages::{IdRange, Message};
use shared_types::node::RoleStats;
use zenoh::Wait;

use super::{Ends, ForTopic, for_topic, not_bridged};

/// Frames kept per topic for peers that ask (the iceoryx2 subscriber buffer's size).
pub const CACHE_PER_TOPIC: usize = 64;

/// A drained message waiting to be forwarded.
pub struct Pending {
    pub publish_ns: u64,
    pub topic: usize,
    pub frame: Vec<u8>,
}

/// One outgoing topic, whatever its payload type.
pub trait Outgoing {
    fn topic(&self) -> &'static str;
    fn wake_source(&self) -> WakeSource<'_>;
    fn has_samples(&self) -> bool;
    /// Drain every accepted message as a frame into `out` (`encode` false: drain only);
    /// returns whether one of them says the mission is over.
    fn drain_frames(
        &self,
        index: usize,
        encode: bool,
        out: &mut Vec<Pending>,
    ) -> Result<bool, IpcError>;
    fn rejected(&self) -> u64;
    fn report(&self, stats: &mut RoleStats);
}

struct Topic<T: Message> {
    sub: Subscriber<T>,
    ended: Ends<T>,
}

impl<T: Message> Outgoing for Topic<T> {
    fn topic(&self) -> &'static str {
        T::TOPIC
    }
    fn wake_source(&self) -> WakeSource<'_> {
        self.sub.wake_source()
    }
    fn has_samples(&self) -> bool {
        self.sub.has_samples()
    }
    fn drain_frames(
        &self,
        index: usize,
        encode: bool,
        out: &mut Vec<Pending>,
    ) -> Result<bool, IpcError> {
        let mut over = false;
        self.sub.drain(|m, _| {
            over |= (self.ended)(m);
            if !encode {
                return;
            }
            let mut frame = Vec::new();
            shared_types::wire::encode(m, &mut frame);
            out.push(Pending {
                publish_ns: m.header().publish_ns,
                topic: index,
                frame,
            });
        })?;
        Ok(over)
    }
    fn rejected(&self) -> u64 {
        self.sub.rejected_count()
    }
    fn report(&self, stats: &mut RoleStats) {
        stats.add_subscriber(&self.sub);
    }
}

/// The subscriber of `topic` on `bus` (one of [`shared_types::wire::BRIDGED_TOPICS`]).
pub fn subscribe(bus: &Bus, topic: &str, ids: IdRange) -> Result<Box<dyn Outgoing>, IpcError> {
    struct Make<'a>(&'a Bus, IdRange);
    impl ForTopic for Make<'_> {
        type Out = Result<Box<dyn Outgoing>, IpcError>;
        fn with<T: Message>(self, ended: Ends<T>) -> Self::Out {
            Ok(Box::new(Topic {
                sub: Subscriber::<T>::new(self.0, self.1)?,
                ended,
            }))
        }
    }
    for_topic(topic, Make(bus, ids)).unwrap_or_else(|| Err(not_bridged(topic)))
}

/// The frames a peer can ask for again, in the order they were forwarded.
#[derive(Default)]
pub struct Cache {
    frames: VecDeque<(usize, Arc<Vec<u8>>)>,
    per_topic: Vec<usize>,
}

impl Cache {
    fn push(&mut self, topic: usize, frame: Arc<Vec<u8>>) {
        if self.per_topic.len() <= topic {
            self.per_topic.resize(topic + 1, 0);
        }
        self.per_topic[topic] += 1;
        self.frames.push_back((topic, frame));
        if self.per_topic[topic] > CACHE_PER_TOPIC
            && let Some(i) = self.frames.iter().position(|(t, _)| *t == topic)
            && let Some((t, _)) = self.frames.remove(i)
        {
            self.per_topic[t] -= 1;
        }
    }

    /// Every cached frame, oldest first.
    pub fn frames(&self) -> Vec<Arc<Vec<u8>>> {
        self.frames.iter().map(|(_, f)| Arc::clone(f)).collect()
    }
}

/// How long a "nobody subscribes" answer is trusted before zenoh is asked again.
const MATCHING_TTL: Duration = Duration::from_millis(100);

/// The zenoh end: one publisher per outgoing topic, and the cache.
pub struct Sender {
    publishers: Vec<zenoh::pubsub::Publisher<'static>>,
    /// Periodic topics (vehicle states) are only encoded and sent while a subscriber
    /// matches: thousands per lockstep mission that nobody may be reading.
    periodic: Vec<bool>,
    matching: Vec<Option<(bool, Instant)>>,
    cache: Arc<Mutex<Cache>>,
    pending: Vec<Pending>,
    pub forwarded: u64,
}

impl Sender {
    pub fn new(
        session: &zenoh::Session,
        keys: &[String],
        cache: Arc<Mutex<Cache>>,
    ) -> anyhow::Result<Sender> {
        let publishers: Vec<zenoh::pubsub::Publisher<'static>> = keys
            .iter()
            .map(|k| super::session::lossless_publisher(session, k.clone()))
            .collect::<anyhow::Result<_>>()?;
        let periodic: Vec<bool> = keys.iter().map(|k| k.ends_with("/vehicle_state")).collect();
        Ok(Sender {
            matching: vec![None; publishers.len()],
            periodic,
            publishers,
            cache,
            pending: Vec::new(),
            forwarded: 0,
        })
    }

    /// Drain `topics`, forward what is due in publish-time order; returns (mission over,
    /// frames still held for the next drain).
    pub fn turn(&mut self, topics: &[Box<dyn Outgoing>]) -> anyhow::Result<(bool, usize)> {
        let began = shared_types::ipc::monotonic_ns();
        let mut over = false;
        for (i, t) in topics.iter().enumerate() {
            let encode = !self.periodic[i] || self.matched(i);
            over |= t.drain_frames(i, encode, &mut self.pending)?;
        }
        self.pending.sort_by_key(|p| p.publish_ns);
        let due = self.pending.partition_point(|p| p.publish_ns <= began);
        for p in self.pending.drain(..due) {
            let frame = Arc::new(p.frame);
            // Cached before it is sent: a peer that asks now gets it either way (and
            // drops the copy it already has).
            if let Ok(mut c) = self.cache.lock() {
                c.push(p.topic, Arc::clone(&frame));
            }
            self.publishers[p.topic]
                .put(frame.as_slice())
                .wait()
                .map_err(|e| {
                    anyhow::anyhow!("cannot send {} to zenoh: {e}", topics[p.topic].topic())
                })?;
            self.forwarded += 1;
        }
        Ok((over, self.pending.len()))
    }
}

impl Sender {
    /// Whether a subscriber anywhere matches topic `i` (asked at most every [`MATCHING_TTL`]).
    fn matched(&mut self, i: usize) -> bool {
        let now = Instant::now();
        if let Some((m, at)) = self.matching[i]
            && now.duration_since(at) < MATCHING_TTL
        {
            return m;
        }
        let m = self.publishers[i]
            .matching_status()
            .wait()
            .map(|s| s.matching())
            .unwrap_or(true);
        self.matching[i] = Some((m, now));
        m
    }
}

/// Answer peers' queries for the cache, on a thread of its own (a query must not wait for
/// the bridge's next turn).
pub fn serve_cache(
    session: &zenoh::Session,
    key: String,
    cache: Arc<Mutex<Cache>>,
) -> anyhow::Result<std::thread::JoinHandle<()>> {
    let queryable = session
        .declare_queryable(key.clone())
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot declare the zenoh queryable {key}: {e}"))?;
    Ok(std::thread::Builder::new()
        .name("bridge-cache".into())
        .spawn(move || {
            // Ends when the session closes (the queryable's channel disconnects).
            while let Ok(query) = queryable.recv() {
                let frames = cache.lock().map(|c| c.frames()).unwrap_or_default();
                for f in frames {
                    if query.reply(key.clone(), f.as_slice()).wait().is_err() {
                        break;
                    }
                }
            }
        })?)
}
