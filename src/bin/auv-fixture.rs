//! Tiny purpose-built processes for integration and fault tests (in the style of dora-rs's
//! test fixtures). Not part of the stack; each mode does one thing.
//!
//! * `publish-route`: publishes a fixed, valid Route (two-process IPC test);
//! * `rogue`: publishes malformed messages on a run's topics (NaN, ids out of range,
//!   lengths over capacity, unknown codes, another run's id);
//! * `wrong-type`: opens a run's `route` service with a different payload type;
//! * started by the launcher in place of a role (`run --exec ROLE=auv-fixture`), with
//!   `AUV_FIXTURE_MODE` = `always-crash` (exit 1 at once) or `hang-after-init` (beat once,
//!   then never again).

use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use shared_types::domain::RoutePlan;
use shared_types::ipc::{Publisher, RunId, create_node};
use shared_types::messages::{
    Heartbeat, LocalPath, MissionProgress, ObstacleSnapshot, PathAck, Role, Route, RouteReason,
};
use shared_types::mission::RouteSolver;

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Publish a fixed, valid Route every 10 ms until `--for-ms` passes.
    PublishRoute {
        #[arg(long)]
        run_id: String,
        #[arg(long, default_value_t = 10_000)]
        for_ms: u64,
    },
    /// Publish malformed messages on every topic of a run until `--for-ms` passes.
    Rogue {
        #[arg(long)]
        run_id: String,
        #[arg(long, default_value_t = 3_000)]
        for_ms: u64,
    },
    /// Try to open the run's `route` service with a u64 payload.
    WrongType {
        #[arg(long)]
        run_id: String,
    },
}

/// The Route the fixture publishes; tests compare against the same values.
fn fixture_plan() -> RoutePlan {
    RoutePlan {
        solver: RouteSolver::Pso,
        waypoints: vec![1, 23, 16, 28, 30],
        edge_expected_s: vec![1514.3, 683.0, 333.8, 900.0],
        weight: 18.0,
        t_route_s: 3431.1,
        t_available_s: 9000.0,
        cost: 2.2097,
        cpu_ms: 1.5,
        feasible: true,
        task_count: 2,
    }
}

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

fn rogue(run_id: &str, for_ms: u64) -> anyhow::Result<()> {
    let run = RunId::new(run_id)?;
    let node = create_node(&run, "rogue", true)?;
    let mut route = Publisher::<Route>::new(&node, &run)?;
    let mut path = Publisher::<LocalPath>::new(&node, &run)?;
    let mut progress = Publisher::<MissionProgress>::new(&node, &run)?;
    let mut snapshot = Publisher::<ObstacleSnapshot>::new(&node, &run)?;
    let mut ack = Publisher::<PathAck>::new(&node, &run)?;
    let end = Instant::now() + Duration::from_millis(for_ms);
    let mut k = 0u64;
    while Instant::now() < end {
        k += 1;
        // NaN weight, a waypoint out of range, an unknown reason code.
        route
            .publish(0.0, |r: &mut Route| {
                r.version = 1000 + k as u32;
                r.reason = RouteReason::SlowPath as u32;
                r.write_plan(&fixture_plan())?;
                match k % 3 {
                    0 => r.weight = f64::NAN,
                    1 => r.waypoints.set(&[1, 999, 30], "Route", "waypoints")?,
                    _ => r.reason = 77,
                }
                Ok::<(), shared_types::MessageError>(())
            })
            .map_err(err)?;
        // Samples over capacity.
        path.publish(0.0, |p: &mut LocalPath| {
            p.from = 1;
            p.to = 2;
            p.samples.set_raw_len(100_000);
            Ok::<(), shared_types::MessageError>(())
        })
        .map_err(err)?;
        // Infinite time, and a sample that claims to come from another run.
        progress
            .publish(0.0, |m: &mut MissionProgress| {
                m.current_waypoint = 1;
                m.visited.set(&[1], "MissionProgress", "visited")?;
                m.t_available_s = f64::INFINITY;
                Ok::<(), shared_types::MessageError>(())
            })
            .map_err(err)?;
        snapshot
            .publish(0.0, |s: &mut ObstacleSnapshot| {
                s.obstacles.set_raw_len(u32::MAX);
                Ok::<(), shared_types::MessageError>(())
            })
            .map_err(err)?;
        ack.publish(0.0, |a: &mut PathAck| {
            a.still_valid = 9;
            Ok::<(), shared_types::MessageError>(())
        })
        .map_err(err)?;
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}

fn wrong_type(run_id: &str) -> anyhow::Result<()> {
    use iceoryx2::prelude::*;
    let run = RunId::new(run_id)?;
    let node = create_node(&run, "wrong-type", true)?;
    let name = run.service_name("route");
    let service_name: ServiceName = name
        .as_str()
        .try_into()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    match node
        .service_builder(&service_name)
        .publish_subscribe::<u64>()
        .open()
    {
        Ok(_) => anyhow::bail!("opened {name} as u64: the type check did not work"),
        Err(e) => {
            eprintln!("cannot open {name} with payload u64: {e:?}");
            std::process::exit(2);
        }
    }
}

/// Stand-in for a role process, chosen by `AUV_FIXTURE_MODE`.
fn role_fixture(role: Role, args: &[String]) -> anyhow::Result<()> {
    let mode = std::env::var("AUV_FIXTURE_MODE").unwrap_or_default();
    match mode.as_str() {
        "always-crash" => {
            eprintln!("fixture {}: crashing on purpose", role.as_str());
            std::process::exit(1);
        }
        "hang-after-init" => {
            let run_id = args
                .windows(2)
                .find(|w| w[0] == "--run-id")
                .map(|w| w[1].clone())
                .ok_or_else(|| anyhow::anyhow!("no --run-id"))?;
            let run = RunId::new(&run_id)?;
            let node = create_node(&run, role.as_str(), true)?;
            let mut hb = Publisher::<Heartbeat>::new(&node, &run)?;
            hb.publish_copy(
                0.0,
                &Heartbeat {
                    role: role as u32,
                    pid: std::process::id(),
                    ..Default::default()
                },
            )?;
            loop {
                std::thread::sleep(Duration::from_secs(60));
            }
        }
        other => anyhow::bail!("AUV_FIXTURE_MODE {other:?}: use always-crash or hang-after-init"),
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    if let Some(role) = args.get(1).and_then(|a| Role::parse(a)) {
        return role_fixture(role, &args[2..]);
    }
    match Cli::parse().command {
        Cmd::PublishRoute { run_id, for_ms } => {
            let run = RunId::new(&run_id)?;
            let node = create_node(&run, "fixture-route", true)?;
            let mut publisher = Publisher::<Route>::new(&node, &run)?;
            let plan = fixture_plan();
            let end = Instant::now() + Duration::from_millis(for_ms);
            while Instant::now() < end {
                publisher
                    .publish(0.0, |r: &mut Route| {
                        r.version = 1;
                        r.reason = RouteReason::Initial as u32;
                        r.call_no = 1;
                        r.write_plan(&plan)
                    })
                    .map_err(err)?;
                if node.wait(Duration::from_millis(10)).is_err() {
                    break;
                }
            }
            Ok(())
        }
        Cmd::Rogue { run_id, for_ms } => rogue(&run_id, for_ms),
        Cmd::WrongType { run_id } => wrong_type(&run_id),
    }
}
