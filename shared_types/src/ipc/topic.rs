//! Typed topics: a publish-subscribe service plus an event service for wake-ups.

use std::cell::RefCell;
use std::collections::BTreeMap;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use super::latency::TopicLatency;
use super::{IoxNode, Ipc, IpcError, RunId, monotonic_ns};
use crate::messages::{IdRange, Message};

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
}

impl TopicQos {
    pub fn of(topic: &str) -> TopicQos {
        let (history, buffer) = match topic {
            // A late joiner needs the last value of these.
            "route" | "mission_progress" | "obstacle_snapshot" => (1, 64),
            // The next edge's path and the pipelined one after it, plus re-plans.
            "local_path" => (4, 64),
            "vehicle_state" => (0, 256),
            _ => (0, 64),
        };
        TopicQos {
            history,
            buffer,
            // The owner, its restarted successor before cleanup, tools and tests.
            max_publishers: 4,
            // Peers, the launcher's recorder, tools and tests.
            max_subscribers: 12,
        }
    }
}

const MAX_NODES: usize = 32;

type PubSubFactory<T> = iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, T, ()>;
type EventFactory = iceoryx2::service::port_factory::event::PortFactory<Ipc>;

fn open_services<T: Message>(
    node: &IoxNode,
    run: &RunId,
) -> Result<(String, PubSubFactory<T>, EventFactory), IpcError> {
    let name = run.service_name(T::TOPIC);
    let qos = TopicQos::of(T::TOPIC);
    let service_name: ServiceName = name.as_str().try_into().map_err(|e| IpcError::Service {
        service: name.clone(),
        reason: format!("{e:?}"),
    })?;
    let pubsub = node
        .service_builder(&service_name)
        .publish_subscribe::<T>()
        .history_size(qos.history)
        .subscriber_max_buffer_size(qos.buffer)
        .max_publishers(qos.max_publishers)
        .max_subscribers(qos.max_subscribers)
        .max_nodes(MAX_NODES)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| IpcError::Service {
            service: name.clone(),
            reason: format!("{e:?}"),
        })?;
    let ev_name = format!("{name}/ev");
    let ev_service: ServiceName = ev_name.as_str().try_into().map_err(|e| IpcError::Service {
        service: ev_name.clone(),
        reason: format!("{e:?}"),
    })?;
    let event = node
        .service_builder(&ev_service)
        .event()
        .max_notifiers(qos.max_publishers)
        .max_listeners(qos.max_subscribers)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| IpcError::Service {
            service: ev_name,
            reason: format!("{e:?}"),
        })?;
    Ok((name, pubsub, event))
}

/// Publishing end of a topic.
pub struct Publisher<T: Message> {
    service: String,
    publisher: iceoryx2::port::publisher::Publisher<Ipc, T, ()>,
    notifier: Notifier<Ipc>,
    run_hash: u64,
    id: u64,
    seq: u64,
}

impl<T: Message> Publisher<T> {
    pub fn new(node: &IoxNode, run: &RunId) -> Result<Publisher<T>, IpcError> {
        let (service, pubsub, event) = open_services::<T>(node, run)?;
        let publisher = pubsub
            .publisher_builder()
            .create()
            .map_err(|e| IpcError::Port {
                service: service.clone(),
                port: "publisher",
                reason: format!("{e:?}"),
            })?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| IpcError::Port {
                service: service.clone(),
                port: "notifier",
                reason: format!("{e:?}"),
            })?;
        // Unique across processes and restarts: pid, clock, and a per-process counter.
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let id = crate::rng::mix64((u64::from(std::process::id()) << 32) ^ monotonic_ns() ^ n);
        Ok(Publisher {
            service,
            publisher,
            notifier,
            run_hash: run.hash(),
            id,
            seq: 0,
        })
    }

    /// Loan a zeroed sample in shared memory, let `fill` write it in place (no copy, no
    /// serialisation), stamp the header, send and notify. Returns the sequence number.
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
        sample
            .send()
            .map_err(|e| PublishError::Ipc(self.err(format!("send: {e:?}"))))?;
        self.notifier
            .notify()
            .map_err(|e| PublishError::Ipc(self.err(format!("notify: {e:?}"))))?;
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

/// Receiving end of a topic; validates everything it hands out.
pub struct Subscriber<T: Message> {
    service: String,
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, T, ()>,
    listener: Listener<Ipc>,
    run_hash: u64,
    ids: IdRange,
    // Interior mutability lets `drain(&self)` run while a WaitSet guard borrows the listener.
    stats: RefCell<TopicLatency>,
    rejected_by_kind: RefCell<BTreeMap<String, u64>>,
}

impl<T: Message> Subscriber<T> {
    pub fn new(node: &IoxNode, run: &RunId, ids: IdRange) -> Result<Subscriber<T>, IpcError> {
        let (service, pubsub, event) = open_services::<T>(node, run)?;
        let qos = TopicQos::of(T::TOPIC);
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
        Ok(Subscriber {
            service,
            subscriber,
            listener,
            run_hash: run.hash(),
            ids,
            stats: RefCell::new(TopicLatency::new()),
            rejected_by_kind: RefCell::new(BTreeMap::new()),
        })
    }

    /// Whether a sample is waiting (cheap: reads shared memory, no system call).
    pub fn has_samples(&self) -> bool {
        self.subscriber.has_samples().unwrap_or(false)
    }

    /// The event listener, to attach to a [`super::Waiter`].
    pub fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    /// Consume pending wake-ups, then hand every valid message to `f` in arrival order,
    /// reading it in place in shared memory. Invalid messages are counted and logged once per
    /// kind, never passed on. Returns the number of valid messages.
    pub fn drain(&self, mut f: impl FnMut(&T, Received)) -> Result<usize, IpcError> {
        // Events first: a sample sent after the last receive below re-arms the listener.
        let _ = self.listener.try_wait(|_| {});
        let mut n = 0;
        loop {
            let sample = self.subscriber.receive().map_err(|e| IpcError::Receive {
                service: self.service.clone(),
                reason: format!("{e:?}"),
            })?;
            let Some(sample) = sample else { break };
            let msg: &T = sample.payload();
            let now = monotonic_ns();
            let h = msg.header();
            if h.run_id != self.run_hash {
                self.reject("foreign_run_id", "header.run_id: sample from another run");
                continue;
            }
            if let Err(e) = msg.validate(&self.ids) {
                self.reject(e.kind(), &e.to_string());
                continue;
            }
            let latency_ns = if h.publish_ns > 0 && now >= h.publish_ns {
                now - h.publish_ns
            } else {
                0
            };
            self.stats
                .borrow_mut()
                .record(h.publisher_id, h.seq, latency_ns);
            n += 1;
            f(
                msg,
                Received {
                    seq: h.seq,
                    latency_ns,
                },
            );
        }
        Ok(n)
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

    /// Rejections so far, by kind.
    pub fn rejected(&self) -> BTreeMap<String, u64> {
        self.rejected_by_kind.borrow().clone()
    }

    /// Delivery statistics so far.
    pub fn stats(&self) -> TopicLatency {
        self.stats.borrow().clone()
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
