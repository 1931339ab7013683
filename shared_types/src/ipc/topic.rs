//! Typed topics: a publish-subscribe service plus an event service for wake-ups, sent only
//! while a receiver may be blocked ([`super::wake`]).
//!
//! Every topic admits exactly one publisher (its owner; a restarted owner reclaims the slot
//! once the dead node is cleaned up), and a service found with other settings than
//! [`TopicQos::of`] (created by a foreign process) is refused. Every sample is authenticated
//! with the run key; a receiver copies it out of shared memory first, then checks the MAC,
//! the per-publisher sequence (replays), the run and the content, in that order.

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::mem::{MaybeUninit, size_of};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use super::latency::TopicLatency;
use super::wait::WakeSource;
use super::wake::{Sleepers, Wake};
use super::{Bus, Ipc, IpcError, KEY_LEN, RunKey, monotonic_ns};
use crate::messages::{Header, IdRange, Message};

/// Quality of service of one topic. One table ([`TopicQos::of`]) for the whole stack, so every
/// process opens a service with the same settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicQos {
    /// Samples a late-joining subscriber receives (the "last value" topics use 1).
    pub history: usize,
    /// Samples queued per subscriber before the oldest is overwritten.
    pub buffer: usize,
    pub max_publishers: usize,
    pub max_subscribers: usize,
    /// Whether a send wakes the subscribers. Periodic data that nobody waits for (vehicle
    /// states, heartbeats) is read when the reader next looks, not pushed with a wake-up per
    /// sample.
    pub notify: bool,
    /// A lazy subscriber ([`Subscriber::lazy_wake_source`]) is woken by every `lazy_every`-th
    /// message: a quarter of its queue, so it drains long before the queue overflows.
    pub lazy_every: u64,
}

impl TopicQos {
    pub fn of(topic: &str) -> TopicQos {
        let (history, buffer) = match topic {
            // A late joiner needs the last value of these.
            "route" | "mission_progress" => (1, 64),
            // One every ≈ 0.1 ms in lockstep: the launcher's recorder, woken lazily (every
            // 64th), keeps 192 of slack, ≈ 20 ms without a core.
            "obstacle_snapshot" => (1, 256),
            // The next edge's path and the pipelined one after it, plus re-plans.
            "local_path" => (4, 64),
            // A bridge that restarts (`auv-stack bridge`) must still find the verdicts sent
            // while it was down; receivers ignore verdicts on other snapshots.
            "path_ack" => (16, 64),
            "vehicle_state" => (0, 1024),
            // A vehicle of a fleet reports and then waits (lockstep) for the answer: a bridge
            // that subscribes after the report, or an emulator restarted before the answer,
            // must still find it.
            "fleet_state" | "fleet_tick" => (1, 64),
            _ => (0, 64),
        };
        TopicQos {
            history,
            buffer,
            // Single writer: the owner only.
            max_publishers: 1,
            // Peers, the launcher's recorder, monitors and bridges.
            max_subscribers: 12,
            notify: !(topic == "vehicle_state" || topic.starts_with("heartbeat")),
            lazy_every: (buffer as u64 / 4).max(1),
        }
    }
}

const MAX_NODES: usize = 32;

type PubSubFactory<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>;
type EventFactory = iceoryx2::service::port_factory::event::PortFactory<Ipc>;

fn service_name(name: &str) -> Result<ServiceName, IpcError> {
    name.try_into().map_err(|e| IpcError::Service {
        service: name.to_string(),
        reason: format!("{e:?}"),
    })
}

fn open_services<T: Message>(
    bus: &Bus,
    topic: &str,
) -> Result<(String, PubSubFactory<T>, EventFactory), IpcError> {
    let name = bus.run().service_name(topic);
    let qos = TopicQos::of(topic);
    let service_err = |service: &str, e: &dyn std::fmt::Debug| IpcError::Service {
        service: service.to_string(),
        reason: format!("{e:?}"),
    };
    let pubsub = bus
        .node()
        .service_builder(&service_name(&name)?)
        .publish_subscribe::<T>()
        .history_size(qos.history)
        .subscriber_max_buffer_size(qos.buffer)
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .max_nodes(MAX_NODES)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| service_err(&name, &e))?;
    let c = pubsub.static_config();
    let found = (
        c.max_publishers(),
        c.max_subscribers(),
        c.history_size(),
        c.subscriber_max_buffer_size(),
    );
    let wanted = (
        qos.max_publishers,
        qos.max_subscribers,
        qos.history,
        qos.buffer,
    );
    if found != wanted {
        return Err(IpcError::ForeignService {
            service: name,
            reason: format!(
                "(publishers, subscribers, history, buffer) = {found:?}, expected {wanted:?}"
            ),
        });
    }
    let ev_name = format!("{name}/ev");
    let event = bus
        .node()
        .service_builder(&service_name(&ev_name)?)
        .event()
        .max_notifiers(qos.max_publishers)
        .max_listeners(qos.max_subscribers)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| service_err(&ev_name, &e))?;
    if event.static_config().max_notifiers() != qos.max_publishers {
        return Err(IpcError::ForeignService {
            service: ev_name,
            reason: format!(
                "{} notifiers, expected {}",
                event.static_config().max_notifiers(),
                qos.max_publishers
            ),
        });
    }
    Ok((name, pubsub, event))
}

/// `msg`'s unused capacity ([`Message::unused`]) as two ordered ranges inside its bytes from
/// `from` on, the second after the first.
fn unused_from<T: Message>(msg: &T, from: usize) -> [std::ops::Range<usize>; 2] {
    let n = size_of::<T>();
    let clip = |r: std::ops::Range<usize>, lo: usize| {
        let start = r.start.clamp(lo, n);
        start..r.end.clamp(start, n)
    };
    let [a, b] = msg.unused();
    let a = clip(a, from);
    let b = clip(b, a.end);
    [a, b]
}

/// The bytes of a sample that its MAC covers: everything after the MAC field except the
/// unused capacity of its lists ([`Message::unused`]), in order.
fn mac_content<T: Message>(msg: &T) -> [&[u8]; 3] {
    // SAFETY: T is Pod (plain numbers and arrays, repr(C)), so viewing it as bytes is sound;
    // the header (and with it the 32-byte MAC) is its first field.
    let bytes =
        unsafe { std::slice::from_raw_parts((msg as *const T).cast::<u8>(), size_of::<T>()) };
    let [a, b] = unused_from(msg, KEY_LEN);
    [
        &bytes[KEY_LEN..a.start],
        &bytes[a.end..b.start],
        &bytes[b.end..],
    ]
}

/// A private copy of the sample `shared` in shared memory: its content, and zeros where its
/// lists' unused capacity is (a receiver's copy holds only what the MAC covers). Only the
/// content is read from shared memory: a snapshot of three obstacles is 0.4 of its 12 KB, and
/// every byte read there is a cache line fetched from the writer's core. The unused ranges
/// are computed from the lengths found in shared memory, which another process may still
/// change: the copy is checked on its own lengths afterwards ([`clear_unused`], then the MAC),
/// so a length that changed in between only fails the MAC.
fn copy_out<T: Message>(shared: &T) -> T {
    let [a, b] = unused_from(shared, 0);
    let mut copy = MaybeUninit::<T>::uninit();
    let src = (shared as *const T).cast::<u8>();
    let dst = copy.as_mut_ptr().cast::<u8>();
    // SAFETY: the ranges are ordered and inside size_of::<T>(), so every byte of the copy is
    // written exactly once, copied or zeroed; T is Pod, so any bytes are a valid T. A byte
    // copy (not a typed one) keeps every byte the MAC covers.
    unsafe {
        std::ptr::copy_nonoverlapping(src, dst, a.start);
        dst.add(a.start).write_bytes(0, a.end - a.start);
        std::ptr::copy_nonoverlapping(src.add(a.end), dst.add(a.end), b.start - a.end);
        dst.add(b.start).write_bytes(0, b.end - b.start);
        std::ptr::copy_nonoverlapping(src.add(b.end), dst.add(b.end), size_of::<T>() - b.end);
        copy.assume_init()
    }
}

/// The MAC of `msg` under `key`: what a publisher puts in its header.
pub fn seal<T: Message>(key: &RunKey, msg: &T) -> [u8; KEY_LEN] {
    key.mac_parts(T::NAME, &mac_content(msg))
}

/// Zero the unused capacity of `msg`'s lists: a receiver's copy then holds only what the
/// MAC covers (a publisher's loaned sample starts zeroed, so this is what was signed).
pub fn clear_unused<T: Message>(msg: &mut T) {
    for r in msg.unused() {
        if r.start < r.end && r.end <= size_of::<T>() {
            // SAFETY: T is Pod, every bit pattern (zeros included) is valid; the range lies
            // inside the value.
            unsafe {
                (msg as *mut T)
                    .cast::<u8>()
                    .add(r.start)
                    .write_bytes(0, r.end - r.start);
            }
        }
    }
}

/// Whether `msg` carries a MAC under `key` over its content: the first check a receiver
/// makes (a bridge makes it too, before it lets a message from the network into its host).
pub fn authentic<T: Message>(key: &RunKey, msg: &T) -> bool {
    key.verify_parts(T::NAME, &mac_content(msg), &msg.header().mac)
}

/// Publishing end of a topic.
pub struct Publisher<T: Message> {
    service: String,
    publisher: iceoryx2::port::publisher::Publisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
    sleepers: Sleepers,
    key: RunKey,
    run_hash: u64,
    id: u64,
    seq: u64,
    notify: bool,
    lazy_every: u64,
}

impl<T: Message> Publisher<T> {
    /// The publisher of `T`'s topic.
    pub fn new(bus: &Bus) -> Result<Publisher<T>, IpcError> {
        Self::on(bus, T::TOPIC)
    }

    /// The publisher of `T` on `topic` (e.g. one heartbeat service per role).
    pub fn on(bus: &Bus, topic: &str) -> Result<Publisher<T>, IpcError> {
        let (service, pubsub, event) = open_services::<T>(bus, topic)?;
        let publisher = pubsub.publisher_builder().create().map_err(|e| {
            if format!("{e:?}").contains("ExceedsMaxSupportedPublishers") {
                IpcError::SlotTaken {
                    service: service.clone(),
                }
            } else {
                IpcError::Port {
                    service: service.clone(),
                    port: "publisher",
                    reason: format!("{e:?}"),
                }
            }
        })?;
        let notifier = event.notifier_builder().create().map_err(|e| {
            if format!("{e:?}").contains("ExceedsMaxSupportedNotifiers") {
                IpcError::SlotTaken {
                    service: format!("{service}/ev"),
                }
            } else {
                IpcError::Port {
                    service: service.clone(),
                    port: "notifier",
                    reason: format!("{e:?}"),
                }
            }
        })?;
        // Unique across processes and restarts: pid, clock, and a per-process counter.
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let id = crate::rng::mix64((u64::from(std::process::id()) << 32) ^ monotonic_ns() ^ n);
        let sleepers = Sleepers::open(bus.run(), topic)?;
        Ok(Publisher {
            service,
            publisher,
            notifier,
            sleepers,
            key: bus.key().clone(),
            run_hash: bus.run().hash(),
            id,
            seq: 0,
            notify: TopicQos::of(topic).notify,
            lazy_every: TopicQos::of(topic).lazy_every,
        })
    }

    /// Loan a zeroed sample in shared memory, let `fill` write it in place (no copy, no
    /// serialisation), stamp and authenticate the header, send and notify. Returns the
    /// sequence number.
    ///
    /// If `fill` fails, nothing is sent and the error is returned.
    pub fn publish<E>(
        &mut self,
        sim_time_s: f64,
        fill: impl FnOnce(&mut T) -> Result<(), E>,
    ) -> Result<u64, PublishError<E>> {
        let mut sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| PublishError::Ipc(self.err(format!("loan: {e:?}"))))?;
        // SAFETY: T: Pod, so the all-zero bit pattern is a valid T; writing zeros over the
        // whole MaybeUninit<T> initialises it completely.
        let mut sample = unsafe {
            sample.payload_mut().as_mut_ptr().write_bytes(0, 1);
            sample.assume_init()
        };
        fill(sample.payload_mut()).map_err(|error| PublishError::Fill {
            message: T::NAME,
            error,
        })?;
        self.seq += 1;
        {
            let h = sample.payload_mut().header_mut();
            h.seq = self.seq;
            h.sim_time_s = sim_time_s;
            h.run_id = self.run_hash;
            h.publisher_id = self.id;
            h.publish_ns = monotonic_ns();
        }
        let mac = seal(&self.key, sample.payload());
        sample.payload_mut().header_mut().mac = mac;
        sample
            .send()
            .map_err(|e| PublishError::Ipc(self.err(format!("send: {e:?}"))))?;
        self.notify()?;
        Ok(self.seq)
    }

    /// Publish a copy of `msg` (header fields are overwritten).
    pub fn publish_copy(&mut self, sim_time_s: f64, msg: &T) -> Result<u64, IpcError> {
        self.publish(sim_time_s, |m: &mut T| {
            *m = *msg;
            Ok::<(), std::convert::Infallible>(())
        })
        .map_err(|e| match e {
            PublishError::Ipc(e) => e,
            PublishError::Fill { error, .. } => match error {},
        })
    }

    /// Send `msg` exactly as it is, header and MAC included (fault injection: replaying a
    /// captured sample, or one authenticated with another key).
    pub fn send_verbatim(&mut self, msg: &T) -> Result<(), IpcError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| self.err(format!("loan: {e:?}")))?;
        let sample = sample.write_payload(*msg);
        sample
            .send()
            .map_err(|e| self.err(format!("send: {e:?}")))?;
        self.notify::<std::convert::Infallible>()
            .map_err(|e| match e {
                PublishError::Ipc(e) => e,
                PublishError::Fill { error, .. } => match error {},
            })
    }

    /// Wake the receivers that may be blocked; none when all are polling (or none waits),
    /// lazy ones only on every `lazy_every`-th message.
    fn notify<E>(&self) -> Result<(), PublishError<E>> {
        if !self
            .sleepers
            .should_notify(self.notify, self.seq, self.lazy_every)
        {
            return Ok(());
        }
        self.notifier
            .notify()
            .map_err(|e| PublishError::Ipc(self.err(format!("notify: {e:?}"))))?;
        Ok(())
    }

    /// Deliver history to subscribers that joined since the last send.
    pub fn refresh(&self) {
        let _ = self.publisher.update_connections();
    }

    pub fn last_seq(&self) -> u64 {
        self.seq
    }

    fn err(&self, reason: String) -> IpcError {
        IpcError::Publish {
            service: self.service.clone(),
            reason,
        }
    }
}

/// Failure of [`Publisher::publish`]: the transport, or the caller's fill function.
#[derive(Debug, thiserror::Error)]
pub enum PublishError<E> {
    #[error(transparent)]
    Ipc(IpcError),
    #[error("{message} not sent: {error}")]
    Fill { message: &'static str, error: E },
}

/// Either way, nothing was sent: the one mapping every role uses.
impl<E: std::fmt::Display> From<PublishError<E>> for IpcError {
    fn from(e: PublishError<E>) -> IpcError {
        match e {
            PublishError::Ipc(e) => e,
            PublishError::Fill { message, error } => IpcError::Fill {
                message,
                reason: error.to_string(),
            },
        }
    }
}

/// A received, validated message with its delivery facts.
#[derive(Debug, Clone, Copy)]
pub struct Received {
    pub seq: u64,
    pub latency_ns: u64,
}

/// Receiving end of a topic; authenticates and validates everything it hands out.
pub struct Subscriber<T: Message> {
    service: String,
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>,
    listener: Listener<Ipc>,
    sleepers: Sleepers,
    key: RunKey,
    run_hash: u64,
    ids: IdRange,
    // Interior mutability lets `drain(&self)` run while a WaitSet guard borrows the listener.
    stats: RefCell<TopicLatency>,
    rejected_by_kind: RefCell<BTreeMap<String, u64>>,
    /// Highest sequence number accepted per publisher id (replay detection).
    last_seq: RefCell<BTreeMap<u64, u64>>,
}

impl<T: Message> Subscriber<T> {
    /// A subscriber of `T`'s topic.
    pub fn new(bus: &Bus, ids: IdRange) -> Result<Subscriber<T>, IpcError> {
        Self::on(bus, T::TOPIC, ids)
    }

    /// A subscriber of `T` on `topic`.
    pub fn on(bus: &Bus, topic: &str, ids: IdRange) -> Result<Subscriber<T>, IpcError> {
        let (service, pubsub, event) = open_services::<T>(bus, topic)?;
        let qos = TopicQos::of(topic);
        let subscriber = pubsub
            .subscriber_builder()
            .buffer_size(qos.buffer)
            .create()
            .map_err(|e| IpcError::Port {
                service: service.clone(),
                port: "subscriber",
                reason: format!("{e:?}"),
            })?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| IpcError::Port {
                service: service.clone(),
                port: "listener",
                reason: format!("{e:?}"),
            })?;
        let sleepers = Sleepers::open(bus.run(), topic)?;
        Ok(Subscriber {
            service,
            subscriber,
            listener,
            sleepers,
            key: bus.key().clone(),
            run_hash: bus.run().hash(),
            ids,
            stats: RefCell::new(TopicLatency::new()),
            rejected_by_kind: RefCell::new(BTreeMap::new()),
            last_seq: RefCell::new(BTreeMap::new()),
        })
    }

    /// Whether a sample is waiting (cheap: reads shared memory, no system call).
    pub fn has_samples(&self) -> bool {
        self.subscriber.has_samples().unwrap_or(false)
    }

    /// What a [`super::Waiter`] attaches to wait for this topic.
    pub fn wake_source(&self) -> WakeSource<'_> {
        WakeSource {
            listener: &self.listener,
            sleepers: &self.sleepers,
            wake: Wake::Prompt,
        }
    }

    /// For a reader that takes samples in batches (a recorder) and looks by itself at least
    /// as often as its queue can fill at the topic's pace: a wait on it is woken by every
    /// [`TopicQos::lazy_every`]-th message only, not by each.
    pub fn lazy_wake_source(&self) -> WakeSource<'_> {
        WakeSource {
            wake: Wake::Lazy,
            ..self.wake_source()
        }
    }

    /// Hand every accepted message to `f` in arrival order (the [`super::Waiter`] consumes
    /// the wake-ups). Each sample is first copied out of shared memory (another process may
    /// still write there; only its content, `copy_out`), then checked on the copy: MAC,
    /// replay, run, content. Rejected messages are
    /// counted and logged once per kind, never passed on. Returns the number accepted.
    pub fn drain(&self, mut f: impl FnMut(&T, Received)) -> Result<usize, IpcError> {
        self.drain_sampled(&mut (), |_, _| true, |_, m, r| f(m, r))
    }

    /// [`Subscriber::drain`] for a reader that uses only some samples (a recorder that keeps
    /// one pose in two): `wanted` sees each sample's header where it lies in shared memory,
    /// and only a sample it wants is copied out, checked and handed to `f`. The others cost a
    /// receive and nothing more; they are neither accepted nor rejected, and their sequence
    /// numbers are not counted as lost. Nothing from a skipped sample reaches the reader but
    /// the decision to skip it. Both see `reader`, whose state (what it kept last) decides.
    /// Returns the number accepted.
    pub fn drain_sampled<R>(
        &self,
        reader: &mut R,
        wanted: impl Fn(&R, &Header) -> bool,
        mut f: impl FnMut(&mut R, &T, Received),
    ) -> Result<usize, IpcError> {
        let mut n = 0;
        loop {
            let sample = self.subscriber.receive().map_err(|e| IpcError::Receive {
                service: self.service.clone(),
                reason: format!("{e:?}"),
            })?;
            let Some(sample) = sample else { break };
            let header = *sample.payload().header();
            if !wanted(reader, &header) {
                self.stats.borrow_mut().skip(header.publisher_id);
                continue;
            }
            let mut msg = copy_out(sample.payload());
            drop(sample);
            clear_unused(&mut msg);
            if let Some(r) = self.accept(&msg) {
                n += 1;
                f(reader, &msg, r);
            }
        }
        Ok(n)
    }

    /// The checks, in order; `None` when `msg` is rejected (and counted).
    fn accept(&self, msg: &T) -> Option<Received> {
        let now = monotonic_ns();
        let h = msg.header();
        if !authentic(&self.key, msg) {
            self.reject(
                "unauthenticated",
                "header.mac: not signed with this run's key",
            );
            return None;
        }
        {
            let mut last = self.last_seq.borrow_mut();
            let seen = last.entry(h.publisher_id).or_insert(0);
            if h.seq <= *seen {
                drop(last);
                self.reject(
                    "replayed",
                    "header.seq: not newer than a sample already accepted from this publisher",
                );
                return None;
            }
            *seen = h.seq;
        }
        if h.run_id != self.run_hash {
            self.reject("foreign_run_id", "header.run_id: sample from another run");
            return None;
        }
        if let Err(e) = msg.validate(&self.ids) {
            self.reject(e.kind(), &e.to_string());
            return None;
        }
        let latency_ns = if h.publish_ns > 0 && now >= h.publish_ns {
            now - h.publish_ns
        } else {
            0
        };
        self.stats
            .borrow_mut()
            .record(h.publisher_id, h.seq, latency_ns);
        Some(Received {
            seq: h.seq,
            latency_ns,
        })
    }

    /// Drain and keep a copy of the newest valid message only.
    pub fn latest(&self) -> Result<Option<T>, IpcError> {
        let mut last = None;
        self.drain(|m, _| last = Some(*m))?;
        Ok(last)
    }

    /// Drain and collect copies of all valid messages.
    pub fn collect(&self) -> Result<Vec<T>, IpcError> {
        let mut all = Vec::new();
        self.drain(|m, _| all.push(*m))?;
        Ok(all)
    }

    /// Drain and collect copies of the messages that also pass the receiver's protocol
    /// check (the second tier, [`crate::protocol`]); the others are rejected under the
    /// field the check names.
    pub fn collect_checked(
        &self,
        check: impl Fn(&T) -> Result<(), crate::protocol::ProtocolError>,
    ) -> Result<Vec<T>, IpcError> {
        let mut all = Vec::new();
        self.drain_checked(check, |m| all.push(*m))?;
        Ok(all)
    }

    /// [`Subscriber::collect_checked`] handing each message to `f` instead of collecting
    /// copies (a large message is copied once, where `f` keeps it).
    pub fn drain_checked(
        &self,
        check: impl Fn(&T) -> Result<(), crate::protocol::ProtocolError>,
        mut f: impl FnMut(&T),
    ) -> Result<usize, IpcError> {
        self.drain(|m, _| match check(m) {
            Ok(()) => f(m),
            Err(e) => self.reject(e.kind(), &e.to_string()),
        })
    }

    /// Rejections so far, by kind.
    pub fn rejected(&self) -> BTreeMap<String, u64> {
        self.rejected_by_kind.borrow().clone()
    }

    /// Samples rejected so far (every turn asks; no copy of the statistics).
    pub fn rejected_count(&self) -> u64 {
        self.stats.borrow().rejected
    }

    /// Delivery statistics so far (a copy: histograms included).
    pub fn stats(&self) -> TopicLatency {
        self.stats.borrow().clone()
    }

    /// Count a message the receiver's protocol logic rejected (content valid on its own but
    /// impossible in context), with a kind that names the field; logged once per kind.
    pub fn reject_content(&self, kind: &str, detail: &str) {
        self.reject(kind, detail);
    }

    fn reject(&self, kind: &str, detail: &str) {
        self.stats.borrow_mut().reject();
        let mut kinds = self.rejected_by_kind.borrow_mut();
        let count = kinds.entry(kind.to_string()).or_insert(0);
        if *count == 0 {
            eprintln!(
                "warning: rejected {} on {} ({kind}): {detail}; further rejections of this kind are counted silently",
                T::NAME,
                self.service
            );
        }
        *count += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::{ObstacleObs, ObstacleSnapshot};

    fn bytes<T>(msg: &T) -> &[u8] {
        // SAFETY: test messages are Pod.
        unsafe { std::slice::from_raw_parts((msg as *const T).cast::<u8>(), size_of::<T>()) }
    }

    #[test]
    fn a_copy_out_of_shared_memory_holds_the_content_and_zeros_in_unused_capacity() {
        let key = RunKey::from_bytes([3; KEY_LEN]);
        let mut sent = ObstacleSnapshot {
            snapshot_no: 7,
            ..Default::default()
        };
        for id in 1..=3 {
            let o = ObstacleObs {
                id,
                radius: 10.0 * f64::from(id),
                ..Default::default()
            };
            sent.obstacles.push(o).unwrap();
        }
        sent.header.mac = seal(&key, &sent);
        // What a reused chunk holds past the list's end: whatever the last sample left there.
        let mut shared = sent;
        let tail = unused_from(&shared, 0)[0].clone();
        assert!(tail.len() > 100 * size_of::<ObstacleObs>(), "{tail:?}");
        // SAFETY: inside the value; any bytes are a valid ObstacleSnapshot.
        unsafe {
            (&mut shared as *mut ObstacleSnapshot)
                .cast::<u8>()
                .add(tail.start)
                .write_bytes(0xAB, tail.len());
        }
        let copy = copy_out(&shared);
        assert_eq!(
            bytes(&copy),
            bytes(&sent),
            "content copied, capacity zeroed"
        );
        assert!(authentic(&key, &copy));
        // A length raised in shared memory after sealing: copied, and not authentic.
        let mut grown = shared;
        grown.obstacles.set_raw_len(5);
        let mut copy = copy_out(&grown);
        clear_unused(&mut copy);
        assert_eq!(copy.obstacles.len(), 5);
        assert!(!authentic(&key, &copy));
        // A length beyond the capacity: every byte copied, no range out of bounds.
        grown.obstacles.set_raw_len(u32::MAX);
        assert_eq!(bytes(&copy_out(&grown)), bytes(&grown));
    }
}
