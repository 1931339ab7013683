//! `auv-stack monitor --run-id ID --key-file FILE`: watch a run on this host — one started by
//! `run --key-file FILE` or three roles started by hand — and print the progress lines `run`
//! prints (route calls, waypoints reached), until the mission is over.
//!
//! Read-only: it only subscribes, and every message is authenticated and checked like the
//! launcher checks it. It is never part of the protocol: no role waits for it, and it may be
//! started before, between or after the roles (it then sees what happens from then on).

use std::time::{Duration, Instant};

use clap::Args;
use shared_types::ipc::{Bus, RunId, Subscriber, WaitOutcome, Waiter};
use shared_types::messages::{IdRange, MissionProgress, Route};
use shared_types::protocol::{check_progress, check_route};

use crate::args::MissionArgs;
use crate::exit::{CmdResult, Failure, INTERNAL, SUCCESS};
use crate::launch::role::KeyArgs;
use crate::observe::report::Recorder;

/// Longest wait between two looks at the topics.
const POLL: Duration = Duration::from_millis(100);

#[derive(Debug, Args, Clone)]
pub struct MonitorArgs {
    /// The run to watch on this host.
    #[arg(long, required_unless_present = "connect", conflicts_with = "connect")]
    pub run_id: Option<String>,
    /// With --run-id: the seat to watch in a `run --split` (the emulator's is `front`).
    #[arg(long, value_name = "NAME", requires = "run_id")]
    pub seat: Option<String>,
    /// A shore station instead: join the vehicles' zenoh network at ENDPOINT (repeatable,
    /// e.g. the front bridge's tcp/127.0.0.1:7447) and keep one line per vehicle.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// With --connect: exit once N vehicles have been seen and every mission is over.
    #[arg(long, value_name = "N", requires = "connect")]
    pub vehicles: Option<usize>,
    /// With --connect to a fleet's allocator: its first shares of the tasks (`fleet run`'s
    /// `allocation.json`), so each vehicle's line names its tasks before any hand-over.
    #[arg(long, value_name = "FILE", requires = "connect")]
    pub allocation: Option<std::path::PathBuf>,
    /// With --connect: a zenoh configuration file instead of the loopback-only default.
    #[arg(long, value_name = "FILE", requires = "connect")]
    pub zenoh_config: Option<std::path::PathBuf>,
    /// The run's mission (to check ids and edges against; the same as the roles').
    #[command(flatten)]
    pub mission: MissionArgs,
    #[command(flatten)]
    pub key: KeyArgs,
    /// Give up (exit 3) when the mission has not ended after this many wall seconds.
    #[arg(long, value_name = "S", default_value_t = 3600.0)]
    pub timeout: f64,
}

impl MonitorArgs {
    pub fn run(&self) -> CmdResult {
        let key = self.key.load()?;
        let Some(run_id) = &self.run_id else {
            return crate::observe::shore::run(crate::observe::shore::ShoreArgs {
                connect: &self.connect,
                key,
                zenoh_config: self.zenoh_config.as_deref(),
                vehicles: self.vehicles,
                allocation: self.allocation.as_deref(),
                timeout_s: self.timeout,
            });
        };
        let mut run = RunId::new(run_id).map_err(Failure::bad_input)?;
        if let Some(seat) = &self.seat {
            run = run.in_seat(seat).map_err(Failure::bad_input)?;
        }
        let (mission, scenario) = self.mission.load_scenario()?;
        let bus = Bus::join(&run, &key, "monitor", true).map_err(Failure::internal)?;
        let ids = IdRange {
            waypoints: scenario.waypoints.len() as u32,
        };
        let routes: Subscriber<Route> = Subscriber::new(&bus, ids).map_err(Failure::internal)?;
        let progress: Subscriber<MissionProgress> =
            Subscriber::new(&bus, ids).map_err(Failure::internal)?;
        let waiter = Waiter::new(true).map_err(Failure::internal)?;
        let _guards = waiter
            .attach(&[routes.wake_source(), progress.wake_source()])
            .map_err(Failure::internal)?;
        let mut rec = Recorder::new(
            run.as_str(),
            mission.simulation.seed,
            &mission.name,
            &crate::args::mode_name(&mission),
            scenario.t_available_s,
        );
        println!(
            "monitoring run {} (mission {:?})",
            run.as_str(),
            mission.name
        );
        let deadline = Instant::now() + Duration::from_secs_f64(self.timeout.max(0.0));
        let mut waypoints = 0;
        loop {
            for r in routes
                .collect_checked(|r| check_route(&scenario, r))
                .map_err(Failure::internal)?
            {
                if rec.on_route(&r)
                    && let Some(line) = rec.route_line()
                {
                    println!("{line}");
                }
            }
            for p in progress
                .collect_checked(|p| check_progress(&scenario, p))
                .map_err(Failure::internal)?
            {
                rec.on_progress(&p);
                if p.edges_done > waypoints {
                    waypoints = p.edges_done;
                    println!("{}", rec.waypoint_line(&p));
                }
            }
            if rec.is_over() {
                println!(
                    "mission over: {} ({} waypoints reached)",
                    if rec.report.success {
                        "succeeded"
                    } else {
                        "failed"
                    },
                    waypoints
                );
                return Ok(SUCCESS);
            }
            if Instant::now() > deadline {
                eprintln!(
                    "monitor: the mission has not ended after {} s",
                    self.timeout
                );
                return Ok(INTERNAL);
            }
            if waiter
                .wait(POLL, || routes.has_samples() || progress.has_samples())
                .map_err(Failure::internal)?
                == WaitOutcome::Terminate
            {
                return Ok(SUCCESS);
            }
        }
    }
}
