//! Tiny purpose-built processes for integration and fault tests (in the style of dora-rs's
//! test fixtures). Not part of the stack; each subcommand does one thing.

use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use shared_types::domain::RoutePlan;
use shared_types::ipc::{Publisher, RunId, create_node};
use shared_types::messages::{Route, RouteReason};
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

fn main() -> anyhow::Result<()> {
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
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                if node.wait(Duration::from_millis(10)).is_err() {
                    break;
                }
            }
            Ok(())
        }
    }
}
