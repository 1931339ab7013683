//! Byte-slice topics for the IPC benchmark (`auv-stack bench ipc`), with the stack's wait
//! strategies, and the payload every transport of the benchmark writes and checks alike:
//! a 24-byte head (sequence number, CLOCK_MONOTONIC stamp, checksum), then every other byte
//! written afresh for every message from a pattern that changes with the sequence number.
//! The receiver reads every byte and recomputes the checksum.

use std::mem::MaybeUninit;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;

use super::wake::{Sleepers, Wake};
use super::{IoxNode, Ipc, IpcError, RunId};

/// Bytes before the pattern: sequence number, stamp, checksum.
pub const HEAD: usize = 24;

/// A received payload whose checksum does not match what was written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("payload of message {seq}: checksum {found:#x}, expected {expected:#x}")]
pub struct ChecksumError {
    pub seq: u64,
    pub expected: u64,
    pub found: u64,
}

/// Word `i` of message `seq`'s pattern is `base(seq) + i·STEP`: every word differs from
/// the last message's, and producing it is one add per word (the loop vectorises, so writing
/// the pattern costs about what writing the bytes costs).
const STEP: u64 = 0xBF58_476D_1CE4_E5B9;

fn base(seq: u64) -> u64 {
    seq.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ 0x5851_F42D_4C95_7F2D
}

/// Write the whole payload of message `seq` into `buf` (at least [`HEAD`] bytes): every byte
/// of the pattern, then the head with the checksum (the wrapping sum of the pattern's 8-byte
/// words and tail bytes, the sequence number and the stamp: a changed byte anywhere but in
/// the checksum itself changes the sum).
pub fn fill_payload(buf: &mut [MaybeUninit<u8>], seq: u64, stamp: u64) {
    let body = &mut buf[HEAD..];
    let words = body.len() / 8;
    let b = base(seq);
    let ptr = body.as_mut_ptr().cast::<u64>();
    let mut w = b;
    for i in 0..words {
        // SAFETY: i < words, so the 8 bytes at 8·i lie inside `body`; unaligned writes of a
        // plain u64 into byte storage.
        unsafe { ptr.add(i).write_unaligned(w.to_le()) };
        w = w.wrapping_add(STEP);
    }
    // Σ (b + i·STEP) over i < words, in closed form (wrapping, like the receiver's sum).
    let n = words as u64;
    let tri = if n.is_multiple_of(2) {
        (n / 2).wrapping_mul(n.wrapping_sub(1))
    } else {
        n.wrapping_mul(n.wrapping_sub(1) / 2)
    };
    let mut sum = n
        .wrapping_mul(b)
        .wrapping_add(STEP.wrapping_mul(tri))
        .wrapping_add(seq)
        .wrapping_add(stamp);
    for (k, t) in body[8 * words..].iter_mut().enumerate() {
        let v = seq as u8 ^ k as u8;
        sum = sum.wrapping_add(u64::from(v));
        t.write(v);
    }
    for (i, v) in [seq, stamp, sum].iter().enumerate() {
        for (k, byte) in v.to_le_bytes().iter().enumerate() {
            buf[8 * i + k].write(*byte);
        }
    }
}

/// [`fill_payload`] into initialised memory.
pub fn fill_payload_init(buf: &mut [u8], seq: u64, stamp: u64) {
    // SAFETY: `[u8]` and `[MaybeUninit<u8>]` have the same layout; writing initialised bytes
    // through the latter keeps them initialised.
    let uninit = unsafe { &mut *(buf as *mut [u8] as *mut [MaybeUninit<u8>]) };
    fill_payload(uninit, seq, stamp);
}

fn le(b: &[u8]) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[..8]);
    u64::from_le_bytes(a)
}

/// Read every byte of a payload and check it: (sequence number, stamp).
pub fn verify_payload(buf: &[u8]) -> Result<(u64, u64), ChecksumError> {
    let (seq, stamp, expected) = (le(&buf[0..]), le(&buf[8..]), le(&buf[16..]));
    let body = &buf[HEAD..];
    let mut chunks = body.chunks_exact(8);
    let mut sum = (&mut chunks).fold(seq.wrapping_add(stamp), |s, c| s.wrapping_add(le(c)));
    for b in chunks.remainder() {
        sum = sum.wrapping_add(u64::from(*b));
    }
    if sum == expected {
        Ok((seq, stamp))
    } else {
        Err(ChecksumError {
            seq,
            expected,
            found: sum,
        })
    }
}

/// How a receiver waits for the next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitStrategy {
    /// Block on the event listener (one wake-up per sample).
    Blocking,
    /// Poll for up to `spin` first, then block: near-polling latency when traffic is dense,
    /// no burnt core when it is not.
    Hybrid { spin: Duration },
    /// Poll forever (reference only: burns a core).
    Spin,
}

impl WaitStrategy {
    pub fn name(&self) -> &'static str {
        match self {
            WaitStrategy::Blocking => "waitset",
            WaitStrategy::Hybrid { .. } => "hybrid",
            WaitStrategy::Spin => "spin",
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
    pub fn name(self) -> &'static str {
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

/// Sends byte samples of a fixed length, each written in full in place.
pub struct RawPublisher {
    publisher: iceoryx2::port::publisher::Publisher<Ipc, [u8], ()>,
    notifier: Notifier<Ipc>,
    sleepers: Sleepers,
    len: usize,
    seq: u64,
}

impl RawPublisher {
    pub fn new(
        node: &IoxNode,
        run: &RunId,
        topic: BenchTopic,
        len: usize,
    ) -> Result<Self, IpcError> {
        let len = len.max(HEAD);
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
            sleepers: Sleepers::open(run, topic.name())?,
            len,
            seq: 0,
        })
    }

    /// Loan, write the whole payload in place ([`fill_payload`]), send, notify if the
    /// receiver may be blocked (the stack's rule, `super::wake`).
    pub fn send(&mut self, stamp: u64) -> Result<u64, IpcError> {
        self.seq += 1;
        let mut sample = self
            .publisher
            .loan_slice_uninit(self.len)
            .map_err(|e| err("loan", e))?;
        fill_payload(sample.payload_mut(), self.seq, stamp);
        // SAFETY: fill_payload wrote every byte of the slice.
        let sample = unsafe { sample.assume_init() };
        sample.send().map_err(|e| err("send", e))?;
        if self.sleepers.anyone_asleep() {
            self.notifier.notify().map_err(|e| err("notify", e))?;
        }
        Ok(self.seq)
    }
}

/// Receives byte samples with a chosen wait strategy, reading and checking every byte.
pub struct RawSubscriber {
    subscriber: iceoryx2::port::subscriber::Subscriber<Ipc, [u8], ()>,
    listener: Listener<Ipc>,
    sleepers: Sleepers,
    strategy: WaitStrategy,
}

/// What a receive can fail with.
#[derive(Debug, thiserror::Error)]
pub enum RawReceiveError {
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error(transparent)]
    Checksum(#[from] ChecksumError),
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
            sleepers: Sleepers::open(run, topic.name())?,
            strategy,
        })
    }

    fn try_take(&self) -> Result<Option<(u64, u64)>, RawReceiveError> {
        match self.subscriber.receive().map_err(|e| err("receive", e))? {
            Some(sample) => Ok(Some(verify_payload(sample.payload())?)),
            None => Ok(None),
        }
    }

    /// The next sample's (sequence number, stamp), every byte checked, waiting at most
    /// `timeout`.
    pub fn next(&self, timeout: Duration) -> Result<Option<(u64, u64)>, RawReceiveError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(x) = self.try_take()? {
                return Ok(Some(x));
            }
            match self.strategy {
                WaitStrategy::Spin => std::hint::spin_loop(),
                WaitStrategy::Hybrid { spin } => {
                    // The stack's poll (`super::wait::poll`), keeping what it found.
                    let mut found = None;
                    super::wait::poll(Instant::now() + spin, || {
                        found = self.try_take().transpose();
                        found.is_some()
                    });
                    if let Some(x) = found {
                        return Ok(Some(x?));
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

    /// Announce, look once more, block, retract, consume the notifications (as
    /// [`super::Waiter::wait`] does).
    fn block(&self, deadline: Instant) -> Result<(), IpcError> {
        self.sleepers.announce(Wake::Prompt);
        std::sync::atomic::fence(std::sync::atomic::Ordering::SeqCst);
        let waiting = !self.subscriber.has_samples().unwrap_or(false);
        let left = deadline.saturating_duration_since(Instant::now());
        let woke = if waiting {
            self.listener
                .timed_wait(|_| {}, left)
                .map(|_| ())
                .map_err(|e| err("wait", e))
        } else {
            Ok(())
        };
        self.sleepers.retract(Wake::Prompt);
        let _ = self.listener.try_wait(|_| {});
        woke
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_changed_byte_anywhere_fails_the_check() {
        for len in [HEAD, 64, 1000, 4096 + 3] {
            let mut buf = vec![0u8; len];
            fill_payload_init(&mut buf, 7, 42);
            assert_eq!(verify_payload(&buf), Ok((7, 42)));
            // Sequence number, stamp, checksum and every byte of the pattern.
            for i in 0..len {
                let mut c = buf.clone();
                c[i] ^= 0x10;
                assert!(verify_payload(&c).is_err(), "len {len} byte {i}");
            }
        }
    }

    #[test]
    fn sequence_number_and_stamp_read_back_as_written() {
        for (seq, stamp) in [
            (0, 0),
            (1, u64::MAX),
            (u64::MAX, 123_456_789),
            (99, 1 << 40),
        ] {
            let mut buf = vec![0u8; 100];
            fill_payload_init(&mut buf, seq, stamp);
            assert_eq!(verify_payload(&buf), Ok((seq, stamp)));
        }
    }

    #[test]
    fn the_pattern_changes_with_every_message() {
        let (mut a, mut b) = (vec![0u8; 256], vec![0u8; 256]);
        fill_payload_init(&mut a, 1, 0);
        fill_payload_init(&mut b, 2, 0);
        let same = a[HEAD..]
            .iter()
            .zip(&b[HEAD..])
            .filter(|(x, y)| x == y)
            .count();
        assert!(same < 16, "{same} of 232 bytes unchanged");
    }
}
