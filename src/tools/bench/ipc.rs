//! `auv-stack bench ipc`: what zero-copy buys, side by side with the transport a user would
//! otherwise pick, between two separate processes.
//!
//! * iceoryx2 (the stack's path): the sender loans a sample in shared memory, writes its
//!   16-byte stamp in place (the payload is produced in place, as the stack's publishers do)
//!   and sends; the receiver reads the stamp in place. Wait strategies: blocking WaitSet-style
//!   event wake-up, hybrid (poll for a bounded window, then block), busy-poll (reference).
//! * Unix domain socket baseline: the same message (stamp + payload bytes) serialised with
//!   serde/postcard, length-prefixed, written to a stream socket; the receiver blocks in
//!   `read`, then deserialises.
//!
//! Ping-pong: one-way latency = half the round trip, measured by the pinging process.
//! Periodic: the sender publishes at a fixed rate, the receiver measures publish stamp →
//! receive (CLOCK_MONOTONIC is shared) and its own CPU use. CPU per message adds both
//! processes' CPU time (`CLOCK_PROCESS_CPUTIME_ID`).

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
};

use crate::exit::{CmdResult, Failure, SUCCESS};

/// The hybrid strategy's polling window: the stack's own.
pub const HYBRID_SPIN: Duration = shared_types::ipc::HYBRID_SPIN;
/// Round trips discarded before measuring.
const WARMUP: usize = 1000;

#[derive(Debug, Args, Clone)]
pub struct IpcArgs {
    /// Payload sizes in bytes.
    #[arg(long, value_delimiter = ',', default_value = "64,4096,65536,1048576")]
    pub payload: Vec<usize>,
    /// Measured messages per cell (ping-pong round trips or periodic messages).
    #[arg(long)]
    pub samples: Option<usize>,
    /// `pingpong` or `periodic:HZ`.
    #[arg(long, default_value = "pingpong")]
    pub pattern: String,
    /// Transports/modes to measure (default: all but busy-poll).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "iceoryx2-waitset,iceoryx2-hybrid,uds"
    )]
    pub cells: Vec<String>,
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
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Pattern {
    PingPong,
    Periodic(f64),
}

fn parse_pattern(s: &str) -> Result<Pattern, String> {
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

fn strategy(cell: &str) -> Option<WaitStrategy> {
    match cell {
        "iceoryx2-waitset" => Some(WaitStrategy::Blocking),
        "iceoryx2-hybrid" => Some(WaitStrategy::Hybrid { spin: HYBRID_SPIN }),
        "iceoryx2-busy-poll" => Some(WaitStrategy::BusyPoll),
        _ => None,
    }
}

fn process_cpu_ns() -> u64 {
    match nix::time::clock_gettime(nix::time::ClockId::CLOCK_PROCESS_CPUTIME_ID) {
        Ok(t) => t.tv_sec() as u64 * 1_000_000_000 + t.tv_nsec() as u64,
        Err(_) => 0,
    }
}

/// The serialised baseline message.
#[derive(Serialize, Deserialize)]
struct Wire {
    seq: u64,
    stamp: u64,
    data: Vec<u8>,
}

struct Uds {
    stream: UnixStream,
    buf: Vec<u8>,
    data: Vec<u8>,
}

impl Uds {
    fn new(stream: UnixStream, payload: usize) -> Uds {
        Uds {
            stream,
            buf: Vec::with_capacity(payload + 64),
            data: (0..payload.saturating_sub(16)).map(|i| i as u8).collect(),
        }
    }
    fn send(&mut self, seq: u64, stamp: u64) -> std::io::Result<()> {
        let msg = Wire {
            seq,
            stamp,
            data: self.data.clone(),
        };
        self.buf.clear();
        self.buf.extend_from_slice(&[0u8; 8]);
        let bytes = postcard::to_extend(&msg, std::mem::take(&mut self.buf))
            .map_err(std::io::Error::other)?;
        self.buf = bytes;
        let len = (self.buf.len() - 8) as u64;
        self.buf[..8].copy_from_slice(&len.to_le_bytes());
        self.stream.write_all(&self.buf)
    }
    fn recv(&mut self) -> std::io::Result<(u64, u64)> {
        let mut len = [0u8; 8];
        self.stream.read_exact(&mut len)?;
        let len = u64::from_le_bytes(len) as usize;
        self.buf.resize(len, 0);
        self.stream.read_exact(&mut self.buf)?;
        let msg: Wire = postcard::from_bytes(&self.buf).map_err(std::io::Error::other)?;
        Ok((msg.seq, msg.stamp))
    }
}

/// Results of one cell, as printed.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    pub transport: String,
    pub mode: String,
    pub pattern: String,
    pub payload: usize,
    pub samples: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub cpu_us_per_msg: f64,
}

/// What the peer reports back on its stdout.
#[derive(Debug, Serialize, Deserialize)]
struct PeerReport {
    cpu_ns: u64,
    /// Periodic pattern: the receiver's one-way latency samples (ns), summarised.
    p50_us: f64,
    p99_us: f64,
    p999_us: f64,
    max_us: f64,
    count: u64,
}

const RECV_TIMEOUT: Duration = Duration::from_secs(10);

fn ipc_err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

/// The peer: pong (ping-pong) or receiver (periodic).
impl PeerArgs {
    pub fn run(&self) -> CmdResult {
        peer(self)
    }
}

impl IpcArgs {
    pub fn run(&self) -> CmdResult {
        bench_ipc(self)
    }
}

fn peer(args: &PeerArgs) -> CmdResult {
    let pattern =
        parse_pattern(&args.pattern).map_err(|e| Failure::bad_input(anyhow::anyhow!(e)))?;
    let cpu0 = process_cpu_ns();
    let mut hist = TopicLatency::new();
    let total = args.samples
        + if pattern == Pattern::PingPong {
            WARMUP
        } else {
            0
        };
    if let Some(strategy) = strategy(&args.cell) {
        let run = RunId::new(&args.run_id).map_err(Failure::bad_input)?;
        let node = create_node(&run, "bench-peer", true).map_err(Failure::internal)?;
        let sub = RawSubscriber::new(&node, &run, BenchTopic::Ping, strategy)
            .map_err(Failure::internal)?;
        let mut publ = RawPublisher::new(&node, &run, BenchTopic::Pong, args.payload)
            .map_err(Failure::internal)?;
        // Tell the parent we are connected.
        println!("ready");
        let _ = std::io::stdout().flush();
        for _ in 0..total {
            let Some((_, stamp)) = sub.next(RECV_TIMEOUT).map_err(Failure::internal)? else {
                return Err(Failure::internal(anyhow::anyhow!(
                    "peer: no message for 10 s"
                )));
            };
            match pattern {
                Pattern::PingPong => {
                    publ.send(stamp).map_err(Failure::internal)?;
                }
                Pattern::Periodic(_) => hist.record_value_ns(monotonic_ns().saturating_sub(stamp)),
            }
        }
    } else {
        let path = args
            .socket
            .clone()
            .ok_or_else(|| Failure::bad_input(anyhow::anyhow!("--socket needed for uds")))?;
        let stream = UnixStream::connect(&path).map_err(Failure::internal)?;
        println!("ready");
        let _ = std::io::stdout().flush();
        let mut uds = Uds::new(stream, args.payload);
        for _ in 0..total {
            let (seq, stamp) = uds.recv().map_err(Failure::internal)?;
            match pattern {
                Pattern::PingPong => uds.send(seq, stamp).map_err(Failure::internal)?,
                Pattern::Periodic(_) => hist.record_value_ns(monotonic_ns().saturating_sub(stamp)),
            }
        }
    }
    let s = hist.summary();
    let report = PeerReport {
        cpu_ns: process_cpu_ns().saturating_sub(cpu0),
        p50_us: s.p50_us,
        p99_us: s.p99_us,
        p999_us: s.p999_us,
        max_us: s.max_us,
        count: s.count,
    };
    println!(
        "{}",
        serde_json::to_string(&report).map_err(Failure::internal)?
    );
    Ok(SUCCESS)
}

struct PeerProc {
    child: std::process::Child,
    out: std::io::BufReader<std::process::ChildStdout>,
}

impl PeerProc {
    fn start(
        cell: &str,
        run: &RunId,
        payload: usize,
        samples: usize,
        pattern: &str,
        socket: Option<&PathBuf>,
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
            .stdout(Stdio::piped())
            .stdin(Stdio::null());
        if let Some(p) = socket {
            cmd.arg("--socket").arg(p);
        }
        let mut child = cmd.spawn()?;
        let out = std::io::BufReader::new(
            child
                .stdout
                .take()
                .ok_or_else(|| anyhow::anyhow!("no stdout"))?,
        );
        Ok(PeerProc { child, out })
    }
    fn line(&mut self) -> anyhow::Result<String> {
        let mut l = String::new();
        self.out.read_line(&mut l)?;
        Ok(l.trim().to_string())
    }
    fn finish(mut self) -> anyhow::Result<PeerReport> {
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

/// `samples` round trips after [`WARMUP`] unrecorded ones; `round_trip(i, t0)` sends the
/// ping stamped `t0` and waits for the pong. Records half the round trip.
fn ping_pong(
    samples: usize,
    hist: &mut TopicLatency,
    mut round_trip: impl FnMut(u64, u64) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    for i in 0..samples + WARMUP {
        let t0 = monotonic_ns();
        round_trip(i as u64, t0)?;
        if i >= WARMUP {
            hist.record_value_ns((monotonic_ns() - t0) / 2);
        }
    }
    Ok(())
}

/// `send(i)` for `samples` messages at `hz`, each at its due time (no drift).
fn paced(
    hz: f64,
    samples: usize,
    mut send: impl FnMut(u64) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let period = Duration::from_secs_f64(1.0 / hz);
    let start = Instant::now();
    for i in 0..samples {
        let due = start + period.mul_f64(i as f64);
        if let Some(d) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(d);
        }
        send(i as u64)?;
    }
    Ok(())
}

fn run_cell(cell: &str, payload: usize, samples: usize, pattern_s: &str) -> anyhow::Result<Cell> {
    let pattern = parse_pattern(pattern_s).map_err(ipc_err)?;
    let run = RunId::generate(payload as u64);
    let (transport, mode) = match cell {
        "uds" => ("uds".to_string(), "blocking-read".to_string()),
        c => {
            let s = strategy(c).ok_or_else(|| anyhow::anyhow!("unknown cell {c:?}"))?;
            ("iceoryx2".to_string(), s.name().to_string())
        }
    };
    let mut hist = TopicLatency::new();
    let cpu0 = process_cpu_ns();
    let peer_report;
    if let Some(s) = strategy(cell) {
        let node = create_node(&run, "bench", true).map_err(ipc_err)?;
        let mut publ =
            RawPublisher::new(&node, &run, BenchTopic::Ping, payload).map_err(ipc_err)?;
        let sub = RawSubscriber::new(&node, &run, BenchTopic::Pong, s).map_err(ipc_err)?;
        let mut peer = PeerProc::start(cell, &run, payload, samples, pattern_s, None)?;
        anyhow::ensure!(peer.line()? == "ready", "peer did not start");
        // Let the peer's ports connect before the first sample.
        std::thread::sleep(Duration::from_millis(100));
        match pattern {
            Pattern::PingPong => ping_pong(samples, &mut hist, |_, t0| {
                publ.send(t0).map_err(ipc_err)?;
                sub.next(RECV_TIMEOUT)
                    .map_err(ipc_err)?
                    .ok_or_else(|| anyhow::anyhow!("no pong for 10 s"))?;
                Ok(())
            })?,
            Pattern::Periodic(hz) => paced(hz, samples, |_| {
                publ.send(0).map_err(ipc_err)?;
                Ok(())
            })?,
        }
        peer_report = peer.finish()?;
    } else {
        let dir = std::env::temp_dir().join(format!("auv-bench-{}", run.as_str()));
        std::fs::create_dir_all(&dir)?;
        let path = dir.join("sock");
        let listener = UnixListener::bind(&path)?;
        let mut peer = PeerProc::start(cell, &run, payload, samples, pattern_s, Some(&path))?;
        let (stream, _) = listener.accept()?;
        anyhow::ensure!(peer.line()? == "ready", "peer did not start");
        let mut uds = Uds::new(stream, payload);
        match pattern {
            Pattern::PingPong => ping_pong(samples, &mut hist, |i, t0| {
                uds.send(i, t0)?;
                uds.recv()?;
                Ok(())
            })?,
            Pattern::Periodic(hz) => paced(hz, samples, |i| {
                uds.send(i, monotonic_ns())?;
                Ok(())
            })?,
        }
        peer_report = peer.finish()?;
        let _ = std::fs::remove_dir_all(&dir);
    }
    let own_cpu = process_cpu_ns().saturating_sub(cpu0);
    let msgs = (samples.max(1) as f64)
        * if pattern == Pattern::PingPong {
            2.0
        } else {
            1.0
        };
    let (p50, p99, p999, max, count) = match pattern {
        Pattern::PingPong => {
            let s = hist.summary();
            (s.p50_us, s.p99_us, s.p999_us, s.max_us, s.count)
        }
        Pattern::Periodic(_) => (
            peer_report.p50_us,
            peer_report.p99_us,
            peer_report.p999_us,
            peer_report.max_us,
            peer_report.count,
        ),
    };
    // Periodic: the receiver's CPU is what a subscriber costs; ping-pong: both sides.
    let cpu_ns = match pattern {
        Pattern::PingPong => own_cpu + peer_report.cpu_ns,
        Pattern::Periodic(_) => peer_report.cpu_ns,
    };
    Ok(Cell {
        transport,
        mode,
        pattern: pattern_s.to_string(),
        payload,
        samples: count,
        p50_us: p50,
        p99_us: p99,
        p999_us: p999,
        max_us: max,
        cpu_us_per_msg: cpu_ns as f64 / 1e3 / msgs,
    })
}

fn bench_ipc(args: &IpcArgs) -> CmdResult {
    let pattern =
        parse_pattern(&args.pattern).map_err(|e| Failure::bad_input(anyhow::anyhow!(e)))?;
    let samples = args.samples.unwrap_or(match pattern {
        Pattern::PingPong => 100_000,
        Pattern::Periodic(hz) => (hz * 10.0).ceil() as usize,
    });
    for c in &args.cells {
        if c != "uds" && strategy(c).is_none() {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "--cells {c:?}: use iceoryx2-waitset, iceoryx2-hybrid, iceoryx2-busy-poll or uds"
            )));
        }
    }
    if let Some(p) = args.payload.iter().find(|p| **p < 16 || **p > 64 << 20) {
        return Err(Failure::bad_input(anyhow::anyhow!(
            "--payload {p}: sizes must be in 16..=67108864 bytes"
        )));
    }
    let mut results = Vec::new();
    for &payload in &args.payload {
        for cell in &args.cells {
            let r = run_cell(cell, payload, samples, &args.pattern).map_err(Failure::internal)?;
            if !args.json {
                eprintln!(
                    "{:<9} {:<13} {:<12} {:>8} B  p50 {:>9.2} us  p99 {:>9.2} us  p99.9 {:>9.2} us  max {:>9.2} us  n {:>7}  cpu {:>7.2} us/msg",
                    r.transport,
                    r.mode,
                    r.pattern,
                    r.payload,
                    r.p50_us,
                    r.p99_us,
                    r.p999_us,
                    r.max_us,
                    r.samples,
                    r.cpu_us_per_msg
                );
            }
            results.push(r);
        }
    }
    if args.json {
        let v = serde_json::json!({ "results": results });
        crate::exit::print_json(&v)?;
    }
    Ok(SUCCESS)
}
