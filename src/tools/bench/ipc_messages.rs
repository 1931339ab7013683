//! `bench ipc --message M`: the stack's own messages between two processes through the real
//! `Publisher`/`Subscriber` — loan, fill in place, sign; copy out, authenticate, validate —
//! both directions carrying a full message, with the stack's wait strategies.

use std::time::{Duration, Instant};

use shared_types::clock::monotonic_ns;
use shared_types::domain::{ObstacleEstimate, PathPlan, RoutePlan};
use shared_types::ipc::{
    Bus, IpcError, Publisher, RunId, RunKey, Subscriber, TopicLatency, WaitOutcome, WaitStrategy,
    Waiter,
};
use shared_types::limits::MAX_ROUTE_LEN;
use shared_types::messages::{IdRange, LocalPath, Message, ObstacleSnapshot, Route};
use shared_types::mission::RouteSolver;
use shared_types::obstacle::ObstacleKind;

use super::ipc::{
    Cell, Pattern, PeerArgs, PeerProc, PeerReport, RECV_TIMEOUT, Row, cell_of, ipc_err,
    memcpy_floor, paced, parse_pattern, ping_pong, process_cpu_ns, ready,
};
use crate::exit::{CmdResult, Failure, SUCCESS};

/// The messages `--message` knows, each filled to its working size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BenchMessage {
    /// A route of this many waypoints (`route` = the paper's 30, `route:N`).
    Route(usize),
    LocalPath,
    ObstacleSnapshot,
}

/// Waypoints of the route `--message route` sends (the paper's mission).
const PAPER_ROUTE: usize = 30;

impl BenchMessage {
    pub fn parse(s: &str) -> Result<BenchMessage, String> {
        let bad = || {
            format!(
                "--message {s:?}: use route, route:N (2 <= N <= {MAX_ROUTE_LEN} waypoints), local_path or obstacle_snapshot"
            )
        };
        match s {
            "route" => Ok(BenchMessage::Route(PAPER_ROUTE)),
            "local_path" => Ok(BenchMessage::LocalPath),
            "obstacle_snapshot" => Ok(BenchMessage::ObstacleSnapshot),
            _ => match s.strip_prefix("route:").map(str::parse::<usize>) {
                Some(Ok(n)) if (2..=MAX_ROUTE_LEN).contains(&n) => Ok(BenchMessage::Route(n)),
                _ => Err(bad()),
            },
        }
    }

    /// The name as given on the command line (and passed to the peer).
    fn name(self) -> String {
        match self {
            BenchMessage::Route(PAPER_ROUTE) => "route".into(),
            BenchMessage::Route(n) => format!("route:{n}"),
            BenchMessage::LocalPath => "local_path".into(),
            BenchMessage::ObstacleSnapshot => "obstacle_snapshot".into(),
        }
    }
}

/// A message the bench can fill afresh for every send (content changes with `seq`).
trait Fill: Message {
    fn fill(&mut self, seq: u64, m: BenchMessage) -> Result<(), shared_types::MessageError>;
}

impl Fill for Route {
    fn fill(&mut self, seq: u64, m: BenchMessage) -> Result<(), shared_types::MessageError> {
        let n = match m {
            BenchMessage::Route(n) => n,
            _ => PAPER_ROUTE,
        };
        self.version = 1 + (seq % 3) as u32;
        self.write_plan(&RoutePlan {
            solver: RouteSolver::Pso,
            waypoints: (1..=n as u32).collect(),
            edge_expected_s: (0..n as u64 - 1)
                .map(|i| 100.0 + (seq + i) as f64)
                .collect(),
            weight: 10.0,
            t_route_s: 2900.0,
            t_available_s: 9000.0,
            cost: 1.0,
            cpu_ms: 1.0,
            feasible: true,
            task_count: 3,
            upper_bound: None,
            proven: false,
        })
    }
}

impl Fill for LocalPath {
    fn fill(&mut self, seq: u64, _: BenchMessage) -> Result<(), shared_types::MessageError> {
        self.path_id = seq as u32;
        self.write_plan(&PathPlan {
            from: 1,
            to: 2,
            control_points: vec![[seq as f64, 0.0, 50.0]; 8],
            samples: (0..512)
                .map(|i| (i as f64, [i as f64 + seq as f64, 0.0, 50.0]))
                .collect(),
            depart_time_s: 0.0,
            t_path_s: 511.0,
            violation: 0.0,
            cost: 1.0,
            cpu_ms: 1.0,
            feasible: true,
            hold_s: 0.0,
        })
    }
}

impl Fill for ObstacleSnapshot {
    fn fill(&mut self, seq: u64, _: BenchMessage) -> Result<(), shared_types::MessageError> {
        self.snapshot_no = seq;
        self.route_version = 1;
        let obstacles: Vec<ObstacleEstimate> = (0..72)
            .map(|i| ObstacleEstimate {
                id: i,
                kind: ObstacleKind::Moving,
                sensed: true,
                position: [i as f64 + seq as f64, 10.0, 50.0],
                velocity: [0.1, 0.0, 0.0],
                radius: 20.0,
                sigma_m: 1.0,
                sigma_growth: 0.1,
                observed_at_s: seq as f64,
                window_s: shared_types::domain::ALWAYS,
            })
            .collect();
        self.write_estimates(&obstacles)
    }
}

/// The receiving side's wait for the next message on `sub`.
fn next<T: Message>(
    sub: &Subscriber<T>,
    waiter: &Waiter,
    strategy: WaitStrategy,
) -> anyhow::Result<T> {
    let deadline = Instant::now() + RECV_TIMEOUT;
    loop {
        if let Some(m) = sub.collect().map_err(ipc_err)?.into_iter().next() {
            return Ok(m);
        }
        anyhow::ensure!(Instant::now() < deadline, "no message for 10 s");
        let left = deadline.saturating_duration_since(Instant::now());
        let out = match strategy {
            WaitStrategy::Spin => {
                std::hint::spin_loop();
                WaitOutcome::Ready
            }
            WaitStrategy::Hybrid { .. } => waiter
                .wait_hybrid(left, || sub.has_samples())
                .map_err(ipc_err)?,
            WaitStrategy::Blocking => waiter.wait(left, || sub.has_samples()).map_err(ipc_err)?,
        };
        anyhow::ensure!(out != WaitOutcome::Terminate, "terminated");
    }
}

fn publish<T: Fill>(p: &mut Publisher<T>, seq: u64, what: BenchMessage) -> Result<(), IpcError> {
    p.publish(0.0, |m: &mut T| m.fill(seq, what))?;
    Ok(())
}

fn strategy_of(cell: &str) -> anyhow::Result<WaitStrategy> {
    match Row::parse(cell) {
        Some(Row::Iceoryx2(s)) => Ok(s),
        _ => {
            anyhow::bail!("--message runs through iceoryx2 only: use iceoryx2-* rows (and memcpy)")
        }
    }
}

fn pinger<T: Fill>(
    what: BenchMessage,
    cell: &str,
    samples: usize,
    pattern_s: &str,
) -> anyhow::Result<(TopicLatency, u64, PeerReport)> {
    let strategy = strategy_of(cell)?;
    let pattern = parse_pattern(pattern_s).map_err(ipc_err)?;
    let run = RunId::generate(std::mem::size_of::<T>() as u64);
    let key = RunKey::generate()?;
    let bus = Bus::join(&run, &key, "bench", true)?;
    let mut publ = Publisher::<T>::on(&bus, "bench/ping")?;
    let sub = Subscriber::<T>::on(&bus, "bench/pong", IdRange::default())?;
    let waiter = Waiter::new(true)?;
    let _g = waiter.attach(&[sub.wake_source()])?;
    let extra = ["--message".to_string(), what.name()];
    let cpu0 = process_cpu_ns();
    let peer = PeerProc::start(cell, &run, 0, samples, pattern_s, &extra, Some(&key))?;
    std::thread::sleep(Duration::from_millis(100));
    let mut hist = TopicLatency::new();
    let mut seq = 0;
    match pattern {
        Pattern::PingPong => ping_pong(samples, &mut hist, |_| {
            seq += 1;
            publish(&mut publ, seq, what)?;
            next(&sub, &waiter, strategy)?;
            Ok(())
        })?,
        Pattern::Periodic(hz) => paced(hz, samples, || {
            seq += 1;
            Ok(publish(&mut publ, seq, what)?)
        })?,
    }
    let report = peer.finish()?;
    Ok((hist, process_cpu_ns().saturating_sub(cpu0), report))
}

fn pong<T: Fill>(
    args: &PeerArgs,
    what: BenchMessage,
    pattern: Pattern,
    total: usize,
) -> anyhow::Result<PeerReport> {
    let strategy = strategy_of(&args.cell)?;
    let key = RunKey::from_fd(args.key_fd.ok_or_else(|| anyhow::anyhow!("no --key-fd"))?)?;
    let run = RunId::new(&args.run_id)?;
    let bus = Bus::join(&run, &key, "bench-peer", true)?;
    let sub = Subscriber::<T>::on(&bus, "bench/ping", IdRange::default())?;
    let mut publ = Publisher::<T>::on(&bus, "bench/pong")?;
    let waiter = Waiter::new(true)?;
    let _g = waiter.attach(&[sub.wake_source()])?;
    ready();
    let cpu0 = process_cpu_ns();
    let mut hist = TopicLatency::new();
    for k in 0..total {
        let m = next(&sub, &waiter, strategy)?;
        match pattern {
            Pattern::PingPong => publish(&mut publ, k as u64 + 1, what)?,
            Pattern::Periodic(_) => {
                hist.record_value_ns(monotonic_ns().saturating_sub(m.header().publish_ns))
            }
        }
    }
    Ok(PeerReport::of(cpu0, &hist))
}

pub(super) fn peer(args: &PeerArgs, m: BenchMessage, pattern: Pattern, total: usize) -> CmdResult {
    let report = match m {
        BenchMessage::Route(_) => pong::<Route>(args, m, pattern, total),
        BenchMessage::LocalPath => pong::<LocalPath>(args, m, pattern, total),
        BenchMessage::ObstacleSnapshot => pong::<ObstacleSnapshot>(args, m, pattern, total),
    }
    .map_err(Failure::internal)?;
    report.print()?;
    Ok(SUCCESS)
}

/// p50 of signing one filled `T` (the publisher's share of the MAC; a receiver pays the same
/// again to verify).
fn mac_p50<T: Fill + Default>(what: BenchMessage) -> anyhow::Result<f64> {
    let key = RunKey::generate()?;
    let mut msg = T::default();
    msg.fill(1, what)?;
    let mut hist = TopicLatency::new();
    for _ in 0..2000 {
        let t0 = monotonic_ns();
        std::hint::black_box(shared_types::ipc::seal(&key, &msg));
        hist.record_value_ns(monotonic_ns() - t0);
    }
    Ok(hist.summary().p50_us)
}

fn bench_typed<T: Fill + Default>(
    what: BenchMessage,
    rows: &[(String, Row)],
    samples: usize,
    pattern_s: &str,
) -> anyhow::Result<Vec<Cell>> {
    let size = std::mem::size_of::<T>();
    let floor = memcpy_floor(size, samples).summary().p50_us;
    let mac = mac_p50::<T>(what)?;
    let mut out = Vec::new();
    for (cell, row) in rows {
        let mut c = match row {
            Row::Memcpy => {
                let cpu0 = process_cpu_ns();
                let h = memcpy_floor(size, samples);
                let cpu = process_cpu_ns().saturating_sub(cpu0);
                cell_of(
                    ("memcpy", "floor"),
                    pattern_s,
                    size,
                    samples,
                    &h,
                    cpu,
                    None,
                    floor,
                )
            }
            Row::Iceoryx2(s) => {
                let (hist, cpu, report) = pinger::<T>(what, cell, samples, pattern_s)?;
                cell_of(
                    ("iceoryx2", s.name()),
                    pattern_s,
                    size,
                    samples,
                    &hist,
                    cpu,
                    Some(&report),
                    floor,
                )
            }
            _ => anyhow::bail!(
                "--message runs through iceoryx2 only: use iceoryx2-* rows and memcpy"
            ),
        };
        c.message = Some(what.name());
        c.mac_us = Some(mac);
        eprintln!(
            "{:<9} {:<8} {:<18} {:>6} B  p50 {:>8.2} us  p99 {:>8.2} us  cpu {:>7.2} us/msg  floor {:>6.2} us  mac {:>6.2} us",
            c.transport,
            c.mode,
            what.name(),
            size,
            c.p50_us,
            c.p99_us,
            c.cpu_us_per_msg,
            c.floor_us,
            mac
        );
        out.push(c);
    }
    Ok(out)
}

pub(super) fn bench(
    m: BenchMessage,
    rows: &[(String, Row)],
    samples: usize,
    pattern_s: &str,
) -> anyhow::Result<Vec<Cell>> {
    match m {
        BenchMessage::Route(_) => bench_typed::<Route>(m, rows, samples, pattern_s),
        BenchMessage::LocalPath => bench_typed::<LocalPath>(m, rows, samples, pattern_s),
        BenchMessage::ObstacleSnapshot => {
            bench_typed::<ObstacleSnapshot>(m, rows, samples, pattern_s)
        }
    }
}
