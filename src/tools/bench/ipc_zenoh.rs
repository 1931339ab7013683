//! `bench ipc` row `zenoh-tcp`: the same payloads between the same two processes, through a
//! zenoh session each, over TCP on 127.0.0.1 — what leaving the host costs (the bridges of
//! `run --split` use exactly this path).
//!
//! Like for like with the other rows: the producer writes every byte of a fresh payload
//! into its buffer and puts it (zenoh copies it into its own buffers: there is no loan
//! without zenoh's shared-memory feature, which the stack does not build), the consumer reads
//! every byte of the received payload and checks the checksum. Subscribers block on zenoh's
//! FIFO channel, as an application would.

use std::time::Duration;

use shared_types::clock::monotonic_ns;
use shared_types::ipc::{RunId, TopicLatency, fill_payload_init, verify_payload};
use zenoh::Wait;

use super::ipc::{
    Pattern, PeerArgs, PeerProc, PeerReport, RECV_TIMEOUT, ipc_err, paced, parse_pattern,
    ping_pong, process_cpu_ns, ready,
};
use crate::exit::{CmdResult, Failure, SUCCESS};
use crate::link::session::{self, Endpoint};

/// Sequence number of the handshake pings (not counted, answered by the peer until the
/// parent hears back: a put before the peer's subscription reached the parent is lost).
const HELLO: u64 = u64::MAX;

type Sub = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

struct End {
    session: zenoh::Session,
    publisher: zenoh::pubsub::Publisher<'static>,
    subscriber: Sub,
    buf: Vec<u8>,
    seq: u64,
}

impl End {
    fn open(
        listen: &[Endpoint],
        connect: &[Endpoint],
        run: &RunId,
        out: &str,
        inp: &str,
        payload: usize,
    ) -> anyhow::Result<End> {
        let session = session::open(session::Mode::Peer, listen, connect, None)?;
        let publisher = session
            .declare_publisher(format!("bench/{}/{out}", run.as_str()))
            .congestion_control(zenoh::qos::CongestionControl::Block)
            .wait()
            .map_err(ipc_err)?;
        let subscriber = session
            .declare_subscriber(format!("bench/{}/{inp}", run.as_str()))
            .wait()
            .map_err(ipc_err)?;
        Ok(End {
            session,
            publisher,
            subscriber,
            buf: vec![0; payload],
            seq: 0,
        })
    }

    fn send(&mut self, seq: u64, stamp: u64) -> anyhow::Result<()> {
        fill_payload_init(&mut self.buf, seq, stamp);
        self.publisher
            .put(self.buf.as_slice())
            .wait()
            .map_err(ipc_err)
    }

    fn send_next(&mut self, stamp: u64) -> anyhow::Result<()> {
        self.seq += 1;
        self.send(self.seq, stamp)
    }

    /// The next payload, every byte read and checked: (seq, stamp); `None` on timeout.
    fn recv(&self, timeout: Duration) -> anyhow::Result<Option<(u64, u64)>> {
        let Some(sample) = self.subscriber.recv_timeout(timeout).map_err(ipc_err)? else {
            return Ok(None);
        };
        let bytes = sample.payload().to_bytes();
        Ok(Some(verify_payload(&bytes)?))
    }

    /// Ping until the peer answers (its subscription has reached us).
    fn handshake(&mut self) -> anyhow::Result<()> {
        let deadline = std::time::Instant::now() + RECV_TIMEOUT;
        loop {
            self.send(HELLO, monotonic_ns())?;
            if let Some((seq, _)) = self.recv(Duration::from_millis(100))?
                && seq == HELLO
            {
                // Drain the answers to earlier hellos.
                while self.recv(Duration::from_millis(50))?.is_some() {}
                return Ok(());
            }
            anyhow::ensure!(
                std::time::Instant::now() < deadline,
                "zenoh peer did not answer within {RECV_TIMEOUT:?}"
            );
        }
    }
}

/// The parent's side of one row.
pub(super) fn run_row(
    cell: &str,
    payload: usize,
    samples: usize,
    pattern_s: &str,
) -> anyhow::Result<(TopicLatency, u64, PeerReport)> {
    let pattern = parse_pattern(pattern_s).map_err(ipc_err)?;
    let run = RunId::generate(payload as u64);
    let endpoint = Endpoint::free_loopback()?;
    let cpu0 = process_cpu_ns();
    let mut end = End::open(
        std::slice::from_ref(&endpoint),
        &[],
        &run,
        "ping",
        "pong",
        payload,
    )?;
    let extra = ["--socket".to_string(), endpoint.to_string()];
    let peer = PeerProc::start(cell, &run, payload, samples, pattern_s, &extra, None)?;
    end.handshake()?;
    let mut hist = TopicLatency::new();
    match pattern {
        Pattern::PingPong => ping_pong(samples, &mut hist, |t0| {
            end.send_next(t0)?;
            end.recv(RECV_TIMEOUT)?
                .ok_or_else(|| anyhow::anyhow!("no pong for 10 s"))?;
            Ok(())
        })?,
        Pattern::Periodic(hz) => paced(hz, samples, || end.send_next(monotonic_ns()))?,
    }
    let report = peer.finish()?;
    let cpu = process_cpu_ns().saturating_sub(cpu0);
    let _ = end.session.close().wait();
    Ok((hist, cpu, report))
}

/// The peer's side: connect to the parent's endpoint (`--socket`), answer hellos, then pong
/// (ping-pong) or record one-way latency (periodic).
pub(super) fn peer(args: &PeerArgs, pattern: Pattern, total: usize) -> CmdResult {
    let run = RunId::new(&args.run_id).map_err(Failure::bad_input)?;
    let endpoint = args
        .socket
        .as_ref()
        .ok_or_else(|| Failure::bad_input(anyhow::anyhow!("--socket ENDPOINT needed for zenoh")))
        .and_then(|s| {
            Endpoint::parse("--socket", &s.to_string_lossy()).map_err(Failure::bad_input)
        })?;
    let cpu0 = process_cpu_ns();
    let mut end = End::open(&[], &[endpoint], &run, "pong", "ping", args.payload)
        .map_err(Failure::internal)?;
    ready();
    let mut hist = TopicLatency::new();
    let mut counted = 0;
    while counted < total {
        let (seq, stamp) = end
            .recv(RECV_TIMEOUT)
            .map_err(Failure::internal)?
            .ok_or_else(|| Failure::internal(anyhow::anyhow!("peer: no message for 10 s")))?;
        if seq == HELLO {
            end.send(HELLO, stamp).map_err(Failure::internal)?;
            continue;
        }
        counted += 1;
        match pattern {
            Pattern::PingPong => end.send_next(stamp).map_err(Failure::internal)?,
            Pattern::Periodic(_) => hist.record_value_ns(monotonic_ns().saturating_sub(stamp)),
        }
    }
    PeerReport::of(cpu0, &hist).print()?;
    let _ = end.session.close().wait();
    Ok(SUCCESS)
}
