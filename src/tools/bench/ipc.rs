//! `auv-stack bench ipc`: what zero-copy buys, like for like, between two processes.
//!
//! Every row does the same work per message: the producer writes every byte of the payload
//! afresh (a pattern that changes with the sequence number, `shared_types::ipc::fill_payload`)
//! and the consumer reads every byte and checks the checksum (a mismatch fails the bench).
//!
//! * `iceoryx2` — the payload is written in place in the loaned sample and read in place;
//!   waits: `waitset` (block on the event), `hybrid` (poll up to 50 µs, then block: the
//!   stack's lockstep wait), `spin` (poll forever; burns a core on each side).
//! * `iceoryx2` / `bare` — iceoryx2 alone (`ipc_bare`): no event service, the peer polls
//!   `receive`. The floor of the rows above.
//! * `uds` — a Unix stream socket: `raw` writes the bytes with `write_all` and reads them with
//!   `read_exact` into a reused buffer (the fastest a socket can be), `serde` serialises them
//!   with serde/postcard (what the stack would otherwise do).
//! * `zenoh` / `tcp` — a zenoh session in each process, TCP on 127.0.0.1: what leaving the
//!   host costs (`ipc_zenoh`).
//! * `memcpy` / `floor` — one in-process copy of the payload: the physical floor for producing
//!   it. Its p50 is every row's `floor_us`.
//!
//! Ping-pong: one-way latency = half the round trip (both directions carry the full
//! payload). Periodic: the sender publishes at a fixed rate; the receiver measures publish
//! stamp → receive (CLOCK_MONOTONIC is shared) and its own CPU. `--message M` runs the stack's
//! own messages through the real `Publisher`/`Subscriber` (loan, fill, sign; copy out,
//! authenticate, validate) and reports the MAC's own cost (`mac_us`).

use std::io::{BufRead, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use clap::Args;
use serde::{Deserialize, Serialize};
use shared_types::clock::monotonic_ns;
use shared_types::ipc::{
    BenchTopic, RawPublisher, RawSubscriber, RunId, TopicLatency, WaitStrategy, create_node,
    fill_payload_init, verify_payload,
};

use super::ipc_messages::{self, BenchMessage};
use crate::exit::{CmdResult, Failure, SUCCESS};

/// The hybrid strategy's polling window: the stack's own.
pub const HYBRID_SPIN: Duration = shared_types::ipc::HYBRID_SPIN;
/// Round trips discarded before measuring.
const WARMUP: usize = 1000;

#[derive(Debug, Args, Clone)]
pub struct IpcArgs {
    /// Payload sizes in bytes (ignored with --message).
    #[arg(long, value_delimiter = ',', default_value = "64,4096,65536,1048576")]
    pub payload: Vec<usize>,
    /// Measured messages per row (ping-pong round trips or periodic messages).
    #[arg(long)]
    pub samples: Option<usize>,
    /// `pingpong` or `periodic:HZ`.
    #[arg(long, default_value = "pingpong")]
    pub pattern: String,
    /// Rows: iceoryx2-waitset, iceoryx2-hybrid, iceoryx2-spin, iceoryx2-bare, uds-raw, uds-serde,
    /// zenoh-tcp, memcpy.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "memcpy,iceoryx2-waitset,iceoryx2-hybrid,iceoryx2-spin,iceoryx2-bare,uds-raw,uds-serde,zenoh-tcp"
    )]
    pub cells: Vec<String>,
    /// Bench one of the stack's messages through its real publisher and subscriber instead of
    /// raw bytes: route (30 waypoints), route:N (N waypoints), local_path or
    /// obstacle_snapshot.
    #[arg(long, value_name = "M")]
    pub message: Option<String>,
    #[arg(long)]
    pub json: bool,
}

/// The peer process (started by `bench ipc`).
#[derive(Debug, Args, Clone)]
pub struct PeerArgs {
    #[arg(long)]
    pub run_id: String,
    #[arg(long)]
    pub cell: String,
    #[arg(long)]
    pub payload: usize,
    #[arg(long)]
    pub samples: usize,
    #[arg(long)]
    pub pattern: String,
    #[arg(long)]
    pub socket: Option<PathBuf>,
    #[arg(long)]
    pub message: Option<String>,
    #[arg(long, hide = true)]
    pub key_fd: Option<i32>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pattern {
    PingPong,
    Periodic(f64),
}

pub(super) fn parse_pattern(s: &str) -> Result<Pattern, String> {
    if s == "pingpong" {
        return Ok(Pattern::PingPong);
    }
    match s.strip_prefix("periodic:").map(str::parse::<f64>) {
        Some(Ok(hz)) if hz.is_finite() && hz > 0.0 && hz <= 100_000.0 => Ok(Pattern::Periodic(hz)),
        _ => Err(format!(
            "--pattern {s:?}: use pingpong or periodic:HZ (0 < HZ <= 100000)"
        )),
    }
}

/// One row of the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Row {
    Iceoryx2(WaitStrategy),
    Iceoryx2Bare,
    UdsRaw,
    UdsSerde,
    ZenohTcp,
    Memcpy,
}

impl Row {
    pub(super) fn parse(cell: &str) -> Option<Row> {
        Some(match cell {
            "iceoryx2-waitset" => Row::Iceoryx2(WaitStrategy::Blocking),
            "iceoryx2-hybrid" => Row::Iceoryx2(WaitStrategy::Hybrid { spin: HYBRID_SPIN }),
            "iceoryx2-spin" => Row::Iceoryx2(WaitStrategy::Spin),
            "iceoryx2-bare" => Row::Iceoryx2Bare,
            "uds-raw" => Row::UdsRaw,
            "uds-serde" => Row::UdsSerde,
            "zenoh-tcp" => Row::ZenohTcp,
            "memcpy" => Row::Memcpy,
            _ => return None,
        })
    }
    fn names(self) -> (&'static str, &'static str) {
        match self {
            Row::Iceoryx2(s) => ("iceoryx2", s.name()),
            Row::Iceoryx2Bare => ("iceoryx2", "bare"),
            Row::UdsRaw => ("uds", "raw"),
            Row::UdsSerde => ("uds", "serde"),
            Row::ZenohTcp => ("zenoh", "tcp"),
            Row::Memcpy => ("memcpy", "floor"),
        }
    }
}

pub(super) fn process_cpu_ns() -> u64 {
    (shared_types::clock::process_cpu_s() * 1e9) as u64
}

/// The serde baseline's message: the whole payload as a byte vector.
#[derive(Serialize, Deserialize)]
struct Wire {
    bytes: Vec<u8>,
}

/// A Unix stream socket carrying whole payloads, raw or through serde.
struct Uds {
    stream: UnixStream,
    serde: bool,
    buf: Vec<u8>,
    frame: Vec<u8>,
    seq: u64,
}

impl Uds {
    fn new(stream: UnixStream, payload: usize, serde: bool) -> Uds {
        Uds {
            stream,
            serde,
            buf: vec![0; payload],
            frame: Vec::with_capacity(payload * 2 + 16),
            seq: 0,
        }
    }
    fn send(&mut self, stamp: u64) -> anyhow::Result<()> {
        self.seq += 1;
        if !self.serde {
            fill_payload_init(&mut self.buf, self.seq, stamp);
            self.stream.write_all(&self.buf)?;
            return Ok(());
        }
        let mut bytes = vec![0u8; self.buf.len()];
        fill_payload_init(&mut bytes, self.seq, stamp);
        self.frame.clear();
        self.frame.extend_from_slice(&[0u8; 8]);
        let mut frame = postcard::to_extend(&Wire { bytes }, std::mem::take(&mut self.frame))?;
        let len = (frame.len() - 8) as u64;
        frame[..8].copy_from_slice(&len.to_le_bytes());
        self.stream.write_all(&frame)?;
        self.frame = frame;
        Ok(())
    }
    /// The next payload, every byte read and checked: (seq, stamp).
    fn recv(&mut self) -> anyhow::Result<(u64, u64)> {
        if !self.serde {
            self.stream.read_exact(&mut self.buf)?;
            return Ok(verify_payload(&self.buf)?);
        }
        let mut len = [0u8; 8];
        self.stream.read_exact(&mut len)?;
        self.frame.resize(u64::from_le_bytes(len) as usize, 0);
        self.stream.read_exact(&mut self.frame)?;
        let msg: Wire = postcard::from_bytes(&self.frame)?;
        Ok(verify_payload(&msg.bytes)?)
    }
}

/// Results of one row, as printed.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    pub transport: String,
    pub mode: String,
    pub pattern: String,
    pub payload: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    pub samples: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub cpu_us_per_msg: f64,
    /// One in-process copy of this payload (p50): the floor for producing it.
    pub floor_us: f64,
    /// Signing one message with the run key (p50, in-process), `--message` only.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mac_us: Option<f64>,
}

/// What the peer reports back on its stdout.
#[derive(Debug, Serialize, Deserialize)]
pub(super) struct PeerReport {
    pub cpu_ns: u64,
    /// Periodic pattern: the receiver's one-way latency, summarised.
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub count: u64,
}

impl PeerReport {
    pub(super) fn of(cpu0: u64, hist: &TopicLatency) -> PeerReport {
        let s = hist.summary();
        PeerReport {
            cpu_ns: process_cpu_ns().saturating_sub(cpu0),
            p50_us: s.p50_us,
            p99_us: s.p99_us,
            p999_us: s.p999_us,
            max_us: s.max_us,
            count: s.count,
        }
    }
    pub(super) fn print(&self) -> Result<(), Failure> {
        println!(
            "{}",
            serde_json::to_string(self).map_err(Failure::internal)?
        );
        Ok(())
    }
}

pub(super) const RECV_TIMEOUT: Duration = Duration::from_secs(10);

pub(super) fn ipc_err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

impl PeerArgs {
    /// The peer: pong (ping-pong) or receiver (periodic).
    pub fn run(&self) -> CmdResult {
        let pattern =
            parse_pattern(&self.pattern).map_err(|e| Failure::bad_input(anyhow::anyhow!(e)))?;
        let total = self.samples
            + if pattern == Pattern::PingPong {
                WARMUP
            } else {
                0
            };
        if let Some(m) = &self.message {
            let m = BenchMessage::parse(m).map_err(|e| Failure::bad_input(anyhow::anyhow!(e)))?;
            return ipc_messages::peer(self, m, pattern, total);
        }
        let row = Row::parse(&self.cell)
            .ok_or_else(|| Failure::bad_input(anyhow::anyhow!("unknown cell {}", self.cell)))?;
        let cpu0 = process_cpu_ns();
        let mut hist = TopicLatency::new();
        match row {
            Row::Iceoryx2(strategy) => {
                let run = RunId::new(&self.run_id).map_err(Failure::bad_input)?;
                let node = create_node(&run, "bench-peer", true).map_err(Failure::internal)?;
                let sub = RawSubscriber::new(&node, &run, BenchTopic::Ping, strategy)
                    .map_err(Failure::internal)?;
                let mut publ = RawPublisher::new(&node, &run, BenchTopic::Pong, self.payload)
                    .map_err(Failure::internal)?;
                ready();
                for _ in 0..total {
                    let (_, stamp) = sub
                        .next(RECV_TIMEOUT)
                        .map_err(Failure::internal)?
                        .ok_or_else(|| {
                            Failure::internal(anyhow::anyhow!("peer: no message for 10 s"))
                        })?;
                    match pattern {
                        Pattern::PingPong => {
                            publ.send(stamp).map_err(Failure::internal)?;
                        }
                        Pattern::Periodic(_) => {
                            hist.record_value_ns(monotonic_ns().saturating_sub(stamp))
                        }
                    }
                }
            }
            Row::UdsRaw | Row::UdsSerde => {
                let path = self.socket.clone().ok_or_else(|| {
                    Failure::bad_input(anyhow::anyhow!("--socket needed for uds"))
                })?;
                let stream = UnixStream::connect(&path).map_err(Failure::internal)?;
                ready();
                let mut uds = Uds::new(stream, self.payload, row == Row::UdsSerde);
                for _ in 0..total {
                    let (_, stamp) = uds.recv().map_err(Failure::internal)?;
                    match pattern {
                        Pattern::PingPong => uds.send(stamp).map_err(Failure::internal)?,
                        Pattern::Periodic(_) => {
                            hist.record_value_ns(monotonic_ns().saturating_sub(stamp))
                        }
                    }
                }
            }
            Row::Iceoryx2Bare => {
                super::ipc_bare::peer(self, pattern, total, &mut hist).map_err(Failure::internal)?
            }
            Row::ZenohTcp => return super::ipc_zenoh::peer(self, pattern, total),
            Row::Memcpy => {
                return Err(Failure::bad_input(anyhow::anyhow!(
                    "memcpy runs in one process"
                )));
            }
        }
        PeerReport::of(cpu0, &hist).print()?;
        Ok(SUCCESS)
    }
}

/// Tell the parent we are connected.
pub(super) fn ready() {
    println!("ready");
    let _ = std::io::stdout().flush();
}

pub(super) struct PeerProc {
    child: std::process::Child,
    out: std::io::BufReader<std::process::ChildStdout>,
}

impl PeerProc {
    pub(super) fn start(
        cell: &str,
        run: &RunId,
        payload: usize,
        samples: usize,
        pattern: &str,
        extra: &[String],
        key: Option<&shared_types::ipc::RunKey>,
    ) -> anyhow::Result<PeerProc> {
        let exe = std::env::current_exe()?;
        let mut cmd = Command::new(exe);
        cmd.args(["bench-ipc-peer", "--run-id", run.as_str(), "--cell", cell])
            .args([
                "--payload",
                &payload.to_string(),
                "--samples",
                &samples.to_string(),
            ])
            .args(["--pattern", pattern])
            .args(extra)
            .stdout(Stdio::piped())
            .stdin(Stdio::null());
        let pipe = match key {
            Some(k) => Some(shared_types::ipc::pass_key(&mut cmd, k)?),
            None => None,
        };
        let mut child = cmd.spawn()?;
        drop(pipe);
        let out = std::io::BufReader::new(
            child
                .stdout
                .take()
                .ok_or_else(|| anyhow::anyhow!("no stdout"))?,
        );
        let mut p = PeerProc { child, out };
        anyhow::ensure!(p.line()? == "ready", "peer did not start");
        Ok(p)
    }
    fn line(&mut self) -> anyhow::Result<String> {
        let mut l = String::new();
        self.out.read_line(&mut l)?;
        Ok(l.trim().to_string())
    }
    pub(super) fn finish(mut self) -> anyhow::Result<PeerReport> {
        let l = self.line()?;
        let r: PeerReport =
            serde_json::from_str(&l).map_err(|e| anyhow::anyhow!("peer said {l:?}: {e}"))?;
        let _ = self.child.wait();
        Ok(r)
    }
}

impl Drop for PeerProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `samples` round trips after [`WARMUP`] unrecorded ones; `round_trip(t0)` sends the ping
/// stamped `t0` and waits for the pong. Records half the round trip.
pub(super) fn ping_pong(
    samples: usize,
    hist: &mut TopicLatency,
    mut round_trip: impl FnMut(u64) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    for i in 0..samples + WARMUP {
        let t0 = monotonic_ns();
        round_trip(t0)?;
        if i >= WARMUP {
            hist.record_value_ns((monotonic_ns() - t0) / 2);
        }
    }
    Ok(())
}

/// `send()` for `samples` messages at `hz`, each at its due time (no drift).
pub(super) fn paced(
    hz: f64,
    samples: usize,
    mut send: impl FnMut() -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let period = Duration::from_secs_f64(1.0 / hz);
    let start = Instant::now();
    for i in 0..samples {
        let due = start + period.mul_f64(i as f64);
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        send()?;
    }
    Ok(())
}

/// p50 of one in-process copy of `len` bytes (both buffers touched first).
pub(super) fn memcpy_floor(len: usize, samples: usize) -> TopicLatency {
    let mut src = vec![0u8; len];
    fill_payload_init(&mut src, 1, 0);
    // Destination half a page away from the source modulo 4 KiB: two buffers allocated one
    // after the other are 16 bytes apart modulo 4 KiB, which makes every load alias a recent
    // store (measured on this EPYC: a 64 KiB copy 31 µs instead of ≈ 5). A floor is the
    // best case.
    let mut dst_buf = vec![0u8; len + 4096];
    let off = (src.as_ptr() as usize + 2048).wrapping_sub(dst_buf.as_ptr() as usize) % 4096;
    let dst = &mut dst_buf[off..off + len];
    let mut hist = TopicLatency::new();
    for i in 0..samples.min(20_000) + 100 {
        src[i % len] = i as u8;
        let t0 = monotonic_ns();
        dst.copy_from_slice(std::hint::black_box(&src));
        std::hint::black_box(&*dst);
        if i >= 100 {
            hist.record_value_ns(monotonic_ns() - t0);
        }
    }
    hist
}

/// One two-process row over raw payloads.
fn run_row(
    row: Row,
    cell: &str,
    payload: usize,
    samples: usize,
    pattern_s: &str,
) -> anyhow::Result<(TopicLatency, u64, Option<PeerReport>)> {
    let pattern = parse_pattern(pattern_s).map_err(ipc_err)?;
    let run = RunId::generate(payload as u64);
    let mut hist = TopicLatency::new();
    let cpu0 = process_cpu_ns();
    let report = match row {
        Row::Memcpy => {
            let h = memcpy_floor(payload, samples);
            let cpu = process_cpu_ns().saturating_sub(cpu0);
            return Ok((h, cpu, None));
        }
        Row::Iceoryx2(s) => {
            let node = create_node(&run, "bench", true).map_err(ipc_err)?;
            let mut publ =
                RawPublisher::new(&node, &run, BenchTopic::Ping, payload).map_err(ipc_err)?;
            let sub = RawSubscriber::new(&node, &run, BenchTopic::Pong, s).map_err(ipc_err)?;
            let peer = PeerProc::start(cell, &run, payload, samples, pattern_s, &[], None)?;
            // Let the peer's ports connect before the first sample.
            std::thread::sleep(Duration::from_millis(100));
            match pattern {
                Pattern::PingPong => ping_pong(samples, &mut hist, |t0| {
                    publ.send(t0).map_err(ipc_err)?;
                    sub.next(RECV_TIMEOUT)
                        .map_err(ipc_err)?
                        .ok_or_else(|| anyhow::anyhow!("no pong for 10 s"))?;
                    Ok(())
                })?,
                Pattern::Periodic(hz) => paced(hz, samples, || {
                    publ.send(monotonic_ns()).map_err(ipc_err)?;
                    Ok(())
                })?,
            }
            peer.finish()?
        }
        Row::Iceoryx2Bare => super::ipc_bare::run_row(
            cell,
            &run,
            payload,
            samples,
            (pattern, pattern_s),
            &mut hist,
        )?,
        Row::ZenohTcp => {
            let (h, cpu, report) = super::ipc_zenoh::run_row(cell, payload, samples, pattern_s)?;
            return Ok((h, cpu, Some(report)));
        }
        Row::UdsRaw | Row::UdsSerde => {
            let dir = std::env::temp_dir().join(format!("auv-bench-{}", run.as_str()));
            std::fs::create_dir_all(&dir)?;
            let path = dir.join("sock");
            let listener = UnixListener::bind(&path)?;
            let extra = ["--socket".to_string(), path.display().to_string()];
            // The peer connects before it says it is ready; accept in a thread meanwhile.
            let accept = std::thread::spawn(move || listener.accept().map(|(s, _)| s));
            let peer = PeerProc::start(cell, &run, payload, samples, pattern_s, &extra, None)?;
            let stream = accept
                .join()
                .map_err(|_| anyhow::anyhow!("accept thread panicked"))??;
            let mut uds = Uds::new(stream, payload, row == Row::UdsSerde);
            match pattern {
                Pattern::PingPong => ping_pong(samples, &mut hist, |t0| {
                    uds.send(t0)?;
                    uds.recv()?;
                    Ok(())
                })?,
                Pattern::Periodic(hz) => paced(hz, samples, || uds.send(monotonic_ns()))?,
            }
            let r = peer.finish()?;
            let _ = std::fs::remove_dir_all(&dir);
            r
        }
    };
    Ok((hist, process_cpu_ns().saturating_sub(cpu0), Some(report)))
}

/// The table row from what both sides measured.
#[allow(clippy::too_many_arguments)]
pub(super) fn cell_of(
    (transport, mode): (&str, &str),
    pattern_s: &str,
    payload: usize,
    samples: usize,
    hist: &TopicLatency,
    own_cpu: u64,
    peer: Option<&PeerReport>,
    floor_us: f64,
) -> Cell {
    let pattern = parse_pattern(pattern_s).unwrap_or(Pattern::PingPong);
    let periodic = matches!(pattern, Pattern::Periodic(_)) && peer.is_some();
    let (p50, p99, p999, max, count) = match peer.filter(|_| periodic) {
        Some(r) => (r.p50_us, r.p99_us, r.p999_us, r.max_us, r.count),
        None => {
            let s = hist.summary();
            (s.p50_us, s.p99_us, s.p999_us, s.max_us, s.count)
        }
    };
    // Ping-pong: both sides' CPU over both directions; periodic: what a subscriber costs.
    let (cpu_ns, msgs) = match (peer, periodic) {
        (Some(r), true) => (r.cpu_ns, samples as f64),
        (Some(r), false) => (own_cpu + r.cpu_ns, 2.0 * samples as f64),
        (None, _) => (own_cpu, samples as f64),
    };
    Cell {
        transport: transport.into(),
        mode: mode.into(),
        pattern: pattern_s.to_string(),
        payload,
        message: None,
        samples: count,
        p50_us: p50,
        p99_us: p99,
        p999_us: p999,
        max_us: max,
        cpu_us_per_msg: cpu_ns as f64 / 1e3 / msgs.max(1.0),
        floor_us,
        mac_us: None,
    }
}

impl IpcArgs {
    pub fn run(&self) -> CmdResult {
        let pattern =
            parse_pattern(&self.pattern).map_err(|e| Failure::bad_input(anyhow::anyhow!(e)))?;
        let samples = self.samples.unwrap_or(match pattern {
            Pattern::PingPong => 20_000,
            Pattern::Periodic(hz) => (hz * 10.0).ceil() as usize,
        });
        let mut rows = Vec::new();
        for c in &self.cells {
            rows.push((
                c.clone(),
                Row::parse(c).ok_or_else(|| {
                    Failure::bad_input(anyhow::anyhow!(
                        "--cells {c:?}: use iceoryx2-waitset, iceoryx2-hybrid, iceoryx2-spin, iceoryx2-bare, uds-raw, uds-serde, zenoh-tcp or memcpy"
                    ))
                })?,
            ));
        }
        let results = match &self.message {
            Some(m) => {
                let m =
                    BenchMessage::parse(m).map_err(|e| Failure::bad_input(anyhow::anyhow!(e)))?;
                // Messages travel through the stack's own path only.
                rows.retain(|(_, r)| matches!(r, Row::Iceoryx2(_) | Row::Memcpy));
                ipc_messages::bench(m, &rows, samples, &self.pattern).map_err(Failure::internal)?
            }
            None => self.raw_rows(&rows, samples)?,
        };
        if self.json {
            crate::exit::print_json(&serde_json::json!({ "results": results }))?;
        }
        Ok(SUCCESS)
    }

    fn raw_rows(&self, rows: &[(String, Row)], samples: usize) -> Result<Vec<Cell>, Failure> {
        if let Some(p) = self.payload.iter().find(|p| **p < 32 || **p > 64 << 20) {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "--payload {p}: sizes must be in 32..=67108864 bytes"
            )));
        }
        let mut results = Vec::new();
        for &payload in &self.payload {
            // Measured before and after the rows; the lower one, so that a burst of load on
            // the machine during one measurement does not raise the floor above a row.
            let before = memcpy_floor(payload, samples).summary().p50_us;
            let first = results.len();
            for (cell, row) in rows {
                let (hist, cpu, peer) = run_row(*row, cell, payload, samples, &self.pattern)
                    .map_err(Failure::internal)?;
                let r = cell_of(
                    row.names(),
                    &self.pattern,
                    payload,
                    samples,
                    &hist,
                    cpu,
                    peer.as_ref(),
                    before,
                );
                results.push(r);
            }
            let after = memcpy_floor(payload, samples).summary().p50_us;
            for r in &mut results[first..] {
                r.floor_us = before.min(after);
                if !self.json {
                    print_row(r);
                }
            }
        }
        Ok(results)
    }
}

fn print_row(r: &Cell) {
    eprintln!(
        "{:<9} {:<8} {:<12} {:>8} B {:<18} p50 {:>9.2} us  p99 {:>9.2} us  p99.9 {:>9.2} us  max {:>9.2} us  n {:>6}  cpu {:>7.2} us/msg  floor {:>7.2} us{}",
        r.transport,
        r.mode,
        r.pattern,
        r.payload,
        r.message.as_deref().unwrap_or(""),
        r.p50_us,
        r.p99_us,
        r.p999_us,
        r.max_us,
        r.samples,
        r.cpu_us_per_msg,
        r.floor_us,
        r.mac_us
            .map_or(String::new(), |m| format!("  mac {m:.2} us"))
    );
}
