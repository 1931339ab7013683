//! `bench emulator`: the emulator alone — simulated seconds per wall second, wall time per
//! step, and the REMUS-100 manoeuvres.

use clap::Args;
use shared_types::clock::monotonic_ns;
use shared_types::domain::{PathPlan, RoutePlan};
use shared_types::ipc::TopicLatency;
use shared_types::messages::{MissionStatus, RouteReason};
use shared_types::mission::{ClockMode, RouteSolver, VehicleModelKind};
use shared_types::{Mission, Scenario};
use vehicle_emulator::remus100;
use vehicle_emulator::world::{AckIn, Output, PathIn, Phase, RouteIn, World, WorldConfig};

use crate::args::MissionArgs;
use crate::exit::{CmdResult, Failure, SUCCESS};
use crate::tools::plan_path::edge_request;

/// The emulator alone: simulated seconds per wall second, wall time per step.
#[derive(Debug, Args, Clone)]
pub struct EmulatorArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    /// Vehicle model: kinematic | remus100.
    #[arg(long, default_value = "kinematic")]
    pub model: String,
    /// Simulated seconds (the paper mission's length by default).
    #[arg(long, default_value_t = 9000.0)]
    pub sim_s: f64,
    #[arg(long)]
    pub json: bool,
}

impl EmulatorArgs {
    pub fn run(&self) -> CmdResult {
        bench_emulator(&self.mission, &self.model, self.sim_s, self.json)
    }
}

/// Drive the emulator alone (no IPC, no planning in the timed loop) for the paper mission's
/// length: the exact solver's route flown on pre-planned local paths, missions repeated
/// until `sim_s` simulated seconds have passed. Times every step.
fn bench_emulator(args: &MissionArgs, model: &str, sim_s: f64, json: bool) -> CmdResult {
    let kind = match model {
        "kinematic" => VehicleModelKind::Kinematic,
        "remus100" => VehicleModelKind::Remus100,
        other => {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "--model {other}: expected kinematic or remus100"
            )));
        }
    };
    let mut mission = args.load()?;
    mission.vehicle.model = kind;
    if kind == VehicleModelKind::Remus100 {
        // The paper's 3 m/s is beyond the REMUS-100's top speed; cruise at 80 % of it.
        let cruise = 0.8 * shared_types::limits::REMUS100_MAX_SPEED_MPS;
        mission.vehicle.speed_mps = mission.vehicle.speed_mps.min(cruise);
    }
    let scenario = Scenario::generate(&mission)?;
    mission.simulation.mode = ClockMode::Lockstep;
    let (route, paths) = planned_mission(&mission, &scenario)?;
    let wall = std::time::Instant::now();
    let driven = drive(&mission, &scenario, &route, &paths, sim_s);
    let wall_s = wall.elapsed().as_secs_f64();
    let s = driven.steps.summary();
    // The turning-circle manoeuvre at full rpm (the figures docs/ARCHITECTURE.md compares
    // with Fossen's reference simulation).
    let turns: Vec<remus100::SteadyTurn> = if kind == VehicleModelKind::Remus100 {
        [5.0f64, 10.0, 13.6]
            .iter()
            .map(|d| remus100::steady_turn(-d.to_radians(), remus100::MAX_RPM))
            .collect()
    } else {
        Vec::new()
    };
    let simulated = driven.simulated_s;
    let mut out = serde_json::json!({
        "model": model,
        "speed_mps": mission.vehicle.speed_mps,
        "sim_s": simulated,
        "wall_s": wall_s,
        "realtime_factor": simulated / wall_s,
        "step_us_p50": s.p50_us,
        "step_us_p99": s.p99_us,
        "steps": s.count,
        "dt_s": mission.simulation.dt_s,
        "obstacles_alive_max": driven.obstacles_max,
    });
    let prestero = (kind == VehicleModelKind::Remus100).then(remus100::prestero_turn);
    if !turns.is_empty() {
        out["steady_turns"] = serde_json::to_value(&turns).map_err(Failure::internal)?;
    }
    if let Some(p) = &prestero {
        out["prestero_turn"] = serde_json::to_value(p).map_err(Failure::internal)?;
        out["min_turn_radius_m"] = serde_json::json!(remus100::min_turn_radius_m());
    }
    if json {
        crate::exit::print_json(&out)?;
        return Ok(SUCCESS);
    }
    println!(
        "bench emulator ({model}): {simulated:.0} s simulated in {wall_s:.3} s wall = {:.0}x real time; step p50 {:.2} us, p99 {:.2} us over {} steps of {} s, up to {} obstacles alive",
        simulated / wall_s,
        s.p50_us,
        s.p99_us,
        s.count,
        mission.simulation.dt_s,
        driven.obstacles_max
    );
    if let Some(p) = &prestero {
        println!(
            "  Prestero's sea trial (rudder {:.0} deg at {:.2} m/s): yaw rate {:.2} deg/s after 5 s vs {:.0} deg/s at sea ({:+.1} %)",
            p.rudder_deg,
            p.approach_speed_mps,
            p.yaw_rate_deg_s,
            p.reference_yaw_rate_deg_s,
            p.error_pct
        );
    }
    for t in &turns {
        println!(
            "  turning circle, rudder {:.1} deg at {:.0} rpm, level: diameter {:.2} m, yaw rate {:.2} deg/s, speed {:.2} m/s, roll {:.1} deg",
            t.rudder_deg.abs(),
            t.rpm,
            t.diameter_m,
            t.yaw_rate_deg_s,
            t.speed_mps,
            t.roll_deg
        );
    }
    Ok(SUCCESS)
}

/// The exact solver's route and a local path for each of its edges.
fn planned_mission(
    mission: &Mission,
    scenario: &Scenario,
) -> Result<(RoutePlan, Vec<PathPlan>), Failure> {
    let planner = route_planner::RoutePlanner::new(mission, scenario);
    let req = route_planner::RouteRequest::mission_start(scenario);
    let route = planner
        .plan(&req, RouteSolver::Exact)
        .map_err(Failure::internal)?
        .plan;
    let path_planner = path_planner::PathPlanner::new(mission).in_world(scenario);
    let mut paths = Vec::new();
    for (k, w) in route.waypoints.windows(2).enumerate() {
        let req = edge_request(mission, scenario, w[0], w[1], [1, k as u64, 0])?;
        paths.push(path_planner.plan(&req).plan);
    }
    Ok((route, paths))
}

struct Driven {
    steps: TopicLatency,
    simulated_s: f64,
    obstacles_max: usize,
}

/// Fly the planned mission again and again, answering the world as the planners would
/// (continue at every waypoint, every snapshot still valid), timing every step.
fn drive(
    mission: &Mission,
    scenario: &Scenario,
    route: &RoutePlan,
    paths: &[PathPlan],
    sim_s: f64,
) -> Driven {
    let mut d = Driven {
        steps: TopicLatency::new(),
        simulated_s: 0.0,
        obstacles_max: 0,
    };
    while d.simulated_s < sim_s {
        let mut world = World::new(WorldConfig::new(mission, scenario));
        let mut pending = world.start();
        loop {
            for o in &pending {
                answer(&mut world, o, route, paths);
            }
            if world.phase() == Phase::Done || world.now() + d.simulated_s >= sim_s {
                break;
            }
            let t0 = monotonic_ns();
            pending = world.advance(1);
            d.steps.record_value_ns(monotonic_ns().saturating_sub(t0));
            d.obstacles_max = d.obstacles_max.max(world.live_obstacles().count());
        }
        d.simulated_s += world.now();
    }
    d
}

fn answer(world: &mut World, o: &Output, route: &RoutePlan, paths: &[PathPlan]) {
    match o {
        Output::Progress(p) if p.status == MissionStatus::Running => {
            world.on_route(RouteIn {
                version: 1,
                reason: RouteReason::Continue,
                decision_for: p.edges_done,
                decision_seq: 1,
                waypoints: route.waypoints.clone(),
                edge_expected_s: route.edge_expected_s.clone(),
            });
            let k = p.edges_done as usize;
            if let Some(plan) = paths.get(k) {
                world.on_path(PathIn {
                    route_version: 1,
                    edge_index: k as u32,
                    path_id: 0,
                    t_expected_s: route.edge_expected_s[k],
                    plan: plan.clone().into(),
                });
            }
        }
        Output::Snapshot(s) => world.on_ack(AckIn {
            snapshot_no: s.snapshot_no,
            route_version: s.route_version,
            edge_index: s.edge_index,
            path_id: s.path_id,
            still_valid: true,
        }),
        _ => {}
    }
}
