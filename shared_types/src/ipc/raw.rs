//! Byte-slice topics for the IPC benchmark (`auv-stack bench ipc`), with the stack's wait
//! strategies. The payload is `[u8]` of any length; its first 16 bytes carry a sequence
//! number and a CLOCK_MONOTONIC stamp.

use std::collections::HashSet;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;

use super::{IoxNode, Ipc, IpcError, RunId, monotonic_ns};

/// How a receiver waits for the next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Block on the event listener (one wake-up per sample).
    Blocking,
    /// Poll for up to `spin` first, then block: near-polling latency when traffic is dense,
    /// no burnt core when it is not.
    Hybrid { spin: Duration },
    /// Poll forever (reference only: burns a core).
    BusyPoll,
}

impl WaitStrategy {
    pub fn name(&self) -> &'static str {
        match self {
            WaitStrategy::Blocking => "waitset",
            WaitStrategy::Hybrid { .. } => "hybrid",
            WaitStrategy::BusyPoll => "busy-poll",
        }
    }
}

/// The two benchmark directions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BenchTopic {
    Ping,
    Pong,
}

impl BenchTopic {
    fn name(self) -> &'static str {
        match self {
            BenchTopic::Ping => "bench/ping",
            BenchTopic::Pong => "bench/pong",
        }
    }
}

fn service(run: &RunId, topic: &str) -> Result<ServiceName, IpcError> {
    let name = run.service_name(topic);
    name.as_str().try_into().map_err(|e| IpcError::Service {
        service: name.clone(),
        reason: format!("{e:?}"),
    })
}

fn err(what: &str, e: impl std::fmt::Debug) -> IpcError {
    IpcError::Service {
        service: what.into(),
        reason: format!("{e:?}"),
    }
}

/// Sends byte samples of a fixed length.
pub struct RawPublisher {
    publisher: iceoryx2::port::publisher::Publisher<Ipc, [u8], ()>,
    notifier: Notifier<Ipc>,
    len: usize,
    /// Chunks of shared memory this process has filled completely once; writing the header
    /// is then enough (the rest stays initialised: nobody else writes our chunks).
    filled: HashSet<usize>,
    seq: u64,
}

impl RawPublisher {
    pub fn new(
        node: &IoxNode,
        run: &RunId,
        topic: BenchTopic,
        len: usize,
    ) -> Result<Self, IpcError> {
        let len = len.max(16);
        let pubsub = node
            .service_builder(&service(run, topic.name())?)
            .publish_subscribe::<[u8]>()
            .subscriber_max_buffer_size(4)
            .open_or_create()
            .map_err(|e| err(topic.name(), e))?;
        let publisher = pubsub
            .publisher_builder()
            .initial_max_slice_len(len)
            .create()
            .map_err(|e| err(topic.name(), e))?;
        let event = node
            .service_builder(&service(run, &format!("{}/ev", topic.name()))?)
            .event()
            .open_or_create()
            .map_err(|e| err(topic.name(), e))?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| err(topic.name(), e))?;
        Ok(RawPublisher {
            publisher,
            notifier,
            len,
            filled: HashSet::new(),
            seq: 0,
        })
    }

    /// Loan, write the stamp (and, the first time a chunk is used, the payload), send, notify.
    /// `stamp` = 0 stamps the current time.
    pub fn send(&mut self, stamp: u64) -> Result<u64, IpcError> {
        self.seq += 1;
        let mut sample = self
            .publisher
            .loan_slice_uninit(self.len)
            .map_err(|e| err("loan", e))?;
        let payload = sample.payload_mut();
        let addr = payload.as_ptr() as usize;
        if self.filled.insert(addr) {
            for (i, b) in payload.iter_mut().enumerate() {
                b.write(i as u8);
            }
        }
        let t = if stamp == 0 { monotonic_ns() } else { stamp };
        for (i, b) in self
            .seq
            .to_le_bytes()
            .iter()
            .chain(t.to_le_bytes().iter())
            .enumerate()
        {
            payload[i].write(*b);
        }
        // SAFETY: every byte of this chunk was written: all of them the first time this
        // chunk was loaned (tracked by address in `filled`), the header just now; iceoryx2
        // never writes into a publisher's chunks, so earlier bytes are still initialised.
        let sample = unsafe { sample.assume_init() };
        sample.send().map_err(|e| err("send", e))?;
        self.notifier.notify().map_err(|e| err("notify", e))?;
        Ok(self.seq)
    }
}

/// Receives byte samples with a chosen wait strategy.
pub struct RawSubscriber {
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, [u8], ()>,
    listener: Listener<Ipc>,
    strategy: WaitStrategy,
}

impl RawSubscriber {
    pub fn new(
        node: &IoxNode,
        run: &RunId,
        topic: BenchTopic,
        strategy: WaitStrategy,
    ) -> Result<Self, IpcError> {
        let pubsub = node
            .service_builder(&service(run, topic.name())?)
            .publish_subscribe::<[u8]>()
            .subscriber_max_buffer_size(4)
            .open_or_create()
            .map_err(|e| err(topic.name(), e))?;
        let subscriber = pubsub
            .subscriber_builder()
            .create()
            .map_err(|e| err(topic.name(), e))?;
        let event = node
            .service_builder(&service(run, &format!("{}/ev", topic.name()))?)
            .event()
            .open_or_create()
            .map_err(|e| err(topic.name(), e))?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| err(topic.name(), e))?;
        Ok(RawSubscriber {
            subscriber,
            listener,
            strategy,
        })
    }

    fn try_take(&self) -> Result<Option<(u64, u64)>, IpcError> {
        match self.subscriber.receive().map_err(|e| err("receive", e))? {
            Some(sample) => {
                let p = sample.payload();
                let mut seq = [0u8; 8];
                let mut t = [0u8; 8];
                seq.copy_from_slice(&p[..8]);
                t.copy_from_slice(&p[8..16]);
                Ok(Some((u64::from_le_bytes(seq), u64::from_le_bytes(t))))
            }
            None => Ok(None),
        }
    }

    /// The next sample's (sequence number, stamp), waiting at most `timeout`.
    pub fn next(&self, timeout: Duration) -> Result<Option<(u64, u64)>, IpcError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(x) = self.try_take()? {
                // Consume the wake-up that came with it.
                let _ = self.listener.try_wait(|_| {});
                return Ok(Some(x));
            }
            match self.strategy {
                WaitStrategy::BusyPoll => std::hint::spin_loop(),
                WaitStrategy::Hybrid { spin } => {
                    let until = Instant::now() + spin;
                    while Instant::now() < until {
                        if let Some(x) = self.try_take()? {
                            let _ = self.listener.try_wait(|_| {});
                            return Ok(Some(x));
                        }
                        std::hint::spin_loop();
                    }
                    self.block(deadline)?;
                }
                WaitStrategy::Blocking => self.block(deadline)?,
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
        }
    }

    fn block(&self, deadline: Instant) -> Result<(), IpcError> {
        let left = deadline.saturating_duration_since(Instant::now());
        self.listener
            .timed_wait(|_| {}, left)
            .map_err(|e| err("wait", e))?;
        Ok(())
    }
}
