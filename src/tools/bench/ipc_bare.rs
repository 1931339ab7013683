//! The `iceoryx2 bare` row: iceoryx2 with nothing of the stack around it — a byte-slice
//! publish-subscribe service and no event service; loan, write the payload, send; the peer
//! polls `receive` and reads every byte. The floor the stack's own rows are measured
//! against (the same payload work as every row: `fill_payload` / `verify_payload`).

use std::mem::MaybeUninit;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use shared_types::clock::monotonic_ns;
use shared_types::ipc::{HEAD, IoxNode, Ipc, RunId, TopicLatency, fill_payload, verify_payload};

use super::ipc::{Pattern, PeerArgs, PeerProc, PeerReport, RECV_TIMEOUT, ipc_err};

type Pub = iceoryx2::port::publisher::Publisher<Ipc, [u8], ()>;
type Sub = iceoryx2::port::subscriber::Subscriber<Ipc, [u8], ()>;

fn service(
    node: &IoxNode,
    run: &RunId,
    topic: &str,
) -> anyhow::Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, [u8], ()>>
{
    let name = run.service_name(&format!("bench/bare/{topic}"));
    let name: ServiceName = name
        .as_str()
        .try_into()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    node.service_builder(&name)
        .publish_subscribe::<[u8]>()
        .subscriber_max_buffer_size(4)
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("{topic}: {e:?}"))
}

struct End {
    publisher: Pub,
    subscriber: Sub,
    len: usize,
    seq: u64,
}

impl End {
    fn new(node: &IoxNode, run: &RunId, out: &str, inp: &str, len: usize) -> anyhow::Result<End> {
        let len = len.max(HEAD);
        let publisher = service(node, run, out)?
            .publisher_builder()
            .initial_max_slice_len(len)
            .create()
            .map_err(|e| anyhow::anyhow!("{out}: {e:?}"))?;
        let subscriber = service(node, run, inp)?
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("{inp}: {e:?}"))?;
        Ok(End {
            publisher,
            subscriber,
            len,
            seq: 0,
        })
    }

    fn send(&mut self, stamp: u64) -> anyhow::Result<()> {
        self.seq += 1;
        let mut sample = self
            .publisher
            .loan_slice_uninit(self.len)
            .map_err(|e| anyhow::anyhow!("loan: {e:?}"))?;
        let buf: &mut [MaybeUninit<u8>] = sample.payload_mut();
        fill_payload(buf, self.seq, stamp);
        // SAFETY: fill_payload wrote every byte of the slice.
        let sample = unsafe { sample.assume_init() };
        sample.send().map_err(|e| anyhow::anyhow!("send: {e:?}"))?;
        Ok(())
    }

    /// Poll until a sample comes (every byte checked): its stamp.
    fn recv(&self) -> anyhow::Result<u64> {
        let deadline = Instant::now() + RECV_TIMEOUT;
        loop {
            if let Some(s) = self
                .subscriber
                .receive()
                .map_err(|e| anyhow::anyhow!("receive: {e:?}"))?
            {
                return Ok(verify_payload(s.payload()).map_err(ipc_err)?.1);
            }
            anyhow::ensure!(Instant::now() < deadline, "no message for 10 s");
            std::hint::spin_loop();
        }
    }
}

/// The pinging side of the row.
pub(super) fn run_row(
    cell: &str,
    run: &RunId,
    payload: usize,
    samples: usize,
    pattern: (Pattern, &str),
    hist: &mut TopicLatency,
) -> anyhow::Result<PeerReport> {
    let node = shared_types::ipc::create_node(run, "bench", true).map_err(ipc_err)?;
    let mut end = End::new(&node, run, "ping", "pong", payload)?;
    let peer = PeerProc::start(cell, run, payload, samples, pattern.1, &[], None)?;
    std::thread::sleep(Duration::from_millis(100));
    match pattern.0 {
        Pattern::PingPong => super::ipc::ping_pong(samples, hist, |t0| {
            end.send(t0)?;
            end.recv()?;
            Ok(())
        })?,
        Pattern::Periodic(hz) => super::ipc::paced(hz, samples, || end.send(monotonic_ns()))?,
    }
    peer.finish()
}

/// The peer: pong or receiver.
pub(super) fn peer(
    args: &PeerArgs,
    pattern: Pattern,
    total: usize,
    hist: &mut TopicLatency,
) -> anyhow::Result<()> {
    let run = RunId::new(&args.run_id)?;
    let node = shared_types::ipc::create_node(&run, "bench-peer", true).map_err(ipc_err)?;
    let mut end = End::new(&node, &run, "pong", "ping", args.payload)?;
    super::ipc::ready();
    for _ in 0..total {
        let stamp = end.recv()?;
        match pattern {
            Pattern::PingPong => end.send(stamp)?,
            Pattern::Periodic(_) => hist.record_value_ns(monotonic_ns().saturating_sub(stamp)),
        }
    }
    Ok(())
}
