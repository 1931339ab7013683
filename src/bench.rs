//! `bench route|path|emulator|ipc`: measurements over many seeds. Use `--release`.

use route_planner::feasibility::violations;
use route_planner::{RoutePlanner, RouteRequest};
use shared_types::mission::RouteSolver;

use crate::cli::MissionArgs;
use crate::exit::{CmdResult, Failure, SUCCESS};
use crate::stats::{mean, percentile};
use shared_types::ipc::TopicLatency;

/// Parse `A..B` (inclusive) or a single seed.
pub fn parse_seed_range(s: &str) -> Result<(u64, u64), String> {
    let parse = |x: &str| {
        x.trim()
            .parse::<u64>()
            .map_err(|_| format!("invalid seed {x:?} in range {s:?}"))
    };
    match s.split_once("..") {
        Some((a, b)) => {
            let (a, b) = (parse(a)?, parse(b.trim_start_matches('='))?);
            if a > b {
                Err(format!("empty seed range {s:?}"))
            } else {
                Ok((a, b))
            }
        }
        None => parse(s).map(|a| (a, a)),
    }
}

pub fn bench_route(args: &MissionArgs, seeds: (u64, u64), json: bool) -> CmdResult {
    let base = args.load()?;
    let mut pso_ms = Vec::new();
    let mut exact_ms = Vec::new();
    let mut pso_w = Vec::new();
    let mut exact_w = Vec::new();
    let mut ratios = Vec::new();
    let mut proven = 0u64;
    let mut feasible = 0u64;
    let mut checked = 0u64;
    let mut worst: Option<(u64, f64)> = None;
    for seed in seeds.0..=seeds.1 {
        let mission = base.clone().with_seed(Some(seed));
        let scenario = shared_types::Scenario::generate(&mission)?;
        let planner = RoutePlanner::new(&mission, &scenario);
        let req = RouteRequest::mission_start(&scenario);
        let p = planner
            .plan(&req, RouteSolver::Pso)
            .map_err(Failure::internal)?;
        let e = planner
            .plan(&req, RouteSolver::Exact)
            .map_err(Failure::internal)?;
        for plan in [&p.plan, &e.plan] {
            checked += 1;
            let v = violations(
                &scenario,
                &plan.waypoints,
                scenario.start,
                scenario.destination,
                scenario.t_available_s,
                planner.time_factor(),
                planner.current(),
                &planner.forbidden(&req),
            );
            if v.is_empty() && plan.feasible {
                feasible += 1;
            } else {
                eprintln!("seed {seed}: {:?} route infeasible: {v:?}", plan.solver);
            }
        }
        if e.proven == Some(true) {
            proven += 1;
        }
        pso_ms.push(p.plan.cpu_ms);
        exact_ms.push(e.plan.cpu_ms);
        pso_w.push(p.plan.weight);
        exact_w.push(e.plan.weight);
        let ratio = if e.plan.weight > 0.0 {
            p.plan.weight / e.plan.weight
        } else {
            1.0
        };
        if worst.is_none_or(|(_, r)| ratio < r) {
            worst = Some((seed, ratio));
        }
        ratios.push(ratio);
    }
    let n = ratios.len();
    let worst_ratio = worst.map_or(1.0, |w| w.1);
    let out = serde_json::json!({
        "seeds": n,
        "seed_range": [seeds.0, seeds.1],
        "pso": {
            "cpu_ms_p50": percentile(&pso_ms, 0.5),
            "cpu_ms_p99": percentile(&pso_ms, 0.99),
            "mean_weight": mean(&pso_w),
        },
        "exact": {
            "cpu_ms_p50": percentile(&exact_ms, 0.5),
            "cpu_ms_p99": percentile(&exact_ms, 0.99),
            "mean_weight": mean(&exact_w),
            "proven": proven,
        },
        "mean_ratio": mean(&ratios),
        "worst_ratio": worst_ratio,
        "worst_seed": worst.map(|w| w.0),
        "feasible_rate": feasible as f64 / checked.max(1) as f64,
    });
    if json {
        crate::exit::print_json(&out)?;
    } else {
        println!(
            "bench route over seeds {}..{} ({n} seeds)",
            seeds.0, seeds.1
        );
        println!("            cpu p50 ms  cpu p99 ms  mean weight");
        println!(
            "  pso       {:>10.3}  {:>10.3}  {:>11.3}",
            percentile(&pso_ms, 0.5),
            percentile(&pso_ms, 0.99),
            mean(&pso_w)
        );
        println!(
            "  exact     {:>10.3}  {:>10.3}  {:>11.3}   proven optimal: {proven}/{n}",
            percentile(&exact_ms, 0.5),
            percentile(&exact_ms, 0.99),
            mean(&exact_w)
        );
        println!(
            "  PSO/exact weight ratio: mean {:.4}, worst {:.4} (seed {})",
            mean(&ratios),
            worst_ratio,
            worst.map_or(0, |w| w.0)
        );
        println!("  feasible (independent five-criteria check): {feasible}/{checked}");
    }
    Ok(SUCCESS)
}

pub fn bench_path(args: &MissionArgs, edges: usize, seed: u64, json: bool) -> CmdResult {
    use rand::RngExt;
    let base = args.load()?;
    let mut rng = shared_types::rng::stream(seed, shared_types::rng::Stream::Bench, &[2]);
    let mut cpu = Vec::new();
    let mut ratios = Vec::new();
    let mut clear_ratios = Vec::new();
    let mut violations = Vec::new();
    let mut free = 0usize;
    let mut feasible = 0usize;
    let mut failures = Vec::new();
    let per_scenario = 50;
    let mut scenario = None;
    for k in 0..edges {
        if k % per_scenario == 0 {
            let m = base
                .clone()
                .with_seed(Some(seed + (k / per_scenario) as u64));
            let s = shared_types::Scenario::generate(&m)?;
            scenario = Some((m, s));
        }
        // Set on the first iteration (k = 0) and every `per_scenario` after.
        let Some((m, s)) = scenario.as_ref() else {
            continue;
        };
        let e = s.edges[rng.random_range(0..s.edges.len())];
        let (a, b) = if rng.random::<bool>() {
            (e.from, e.to)
        } else {
            (e.to, e.from)
        };
        let req = crate::plan::edge_request(m, s, a, b, [k as u64, 0, 0])?;
        let planner = path_planner::PathPlanner::new(m);
        let out = planner.plan(&req);
        let planned = planner.planned_obstacles(&req.obstacles);
        let check = path_planner::checker::dense_check_plan(
            &out.plan,
            &out.spline,
            planner.speed(),
            planner.current(),
            &planned,
        );
        let straight_clear = straight_is_clear(&req, &planned, planner.speed(), planner.current());
        cpu.push(out.plan.cpu_ms);
        let ratio = out.plan.t_path_s / out.t_straight;
        ratios.push(ratio);
        if straight_clear {
            clear_ratios.push(ratio);
        }
        violations.push(out.plan.violation);
        if out.plan.feasible {
            feasible += 1;
        }
        if check.collision_free {
            free += 1;
        } else {
            failures.push(serde_json::json!({
                "seed": s.seed, "from": a, "to": b,
                "min_clearance_m": check.min_clearance_m,
                "violation": out.plan.violation,
                "obstacle": check.worst_obstacle,
            }));
        }
    }
    let n = edges.max(1);
    let worst = |v: &[f64]| v.iter().copied().fold(0.0f64, f64::max);
    let out = serde_json::json!({
        "edges": edges,
        "seed": seed,
        "cpu_ms_p50": percentile(&cpu, 0.5),
        "cpu_ms_p99": percentile(&cpu, 0.99),
        "collision_free_rate": free as f64 / n as f64,
        "mean_time_ratio": mean(&ratios),
        "worst_time_ratio": worst(&ratios),
        "clear_edges": clear_ratios.len(),
        "clear_mean_time_ratio": mean(&clear_ratios),
        "clear_worst_time_ratio": worst(&clear_ratios),
        "mean_violation": mean(&violations),
        "planner_feasible_rate": feasible as f64 / n as f64,
        "failures": failures,
    });
    if json {
        crate::exit::print_json(&out)?;
    } else {
        println!(
            "bench path over {edges} random edges (scenario seeds from {seed}, {per_scenario} edges each)"
        );
        println!(
            "  CPU per call: p50 {:.2} ms, p99 {:.2} ms",
            percentile(&cpu, 0.5),
            percentile(&cpu, 0.99)
        );
        println!(
            "  collision-free (independent dense check): {free}/{edges} = {:.2} %",
            100.0 * free as f64 / n as f64
        );
        println!(
            "  T_path / T_straight: mean {:.4}, worst {:.4}; on the {} edges whose straight segment is clear: mean {:.4}, worst {:.4}",
            mean(&ratios),
            worst(&ratios),
            clear_ratios.len(),
            mean(&clear_ratios),
            worst(&clear_ratios)
        );
        println!(
            "  mean violation {:.6}; planner reports {feasible}/{edges} paths clear of its own margins",
            mean(&violations)
        );
        for f in &failures {
            println!("  failure: {f}");
        }
    }
    Ok(SUCCESS)
}

/// The straight segment, checked densely against the same obstacle model.
fn straight_is_clear(
    req: &path_planner::PathRequest,
    obstacles: &[path_planner::model::PlannedObstacle],
    speed: f64,
    current: [f64; 3],
) -> bool {
    let (a, b) = (req.start, req.end);
    let ctrl: Vec<[f64; 3]> = (0..4)
        .map(|i| {
            let f = i as f64 / 3.0;
            [
                a[0] + f * (b[0] - a[0]),
                a[1] + f * (b[1] - a[1]),
                a[2] + f * (b[2] - a[2]),
            ]
        })
        .collect();
    let line = path_planner::bspline::BSpline::clamped(4, ctrl);
    path_planner::checker::dense_check(&line, req.depart_time_s, speed, current, obstacles)
        .collision_free
}

/// Drive the emulator alone (no IPC, no planning in the timed loop) for the paper mission's
/// length: the exact solver's route flown on pre-planned local paths, missions repeated
/// until `sim_s` simulated seconds have passed. Times every step.
pub fn bench_emulator(args: &MissionArgs, model: &str, sim_s: f64, json: bool) -> CmdResult {
    use shared_types::mission::VehicleModelKind;
    use vehicle_emulator::world::{AckIn, Output, PathIn, Phase, RouteIn, World, WorldConfig};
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
    let scenario = shared_types::scenario::Scenario::generate(&mission)?;
    mission.simulation.mode = shared_types::mission::ClockMode::Lockstep;
    let planner = route_planner::RoutePlanner::new(&mission, &scenario);
    let req = route_planner::RouteRequest::mission_start(&scenario);
    let route = planner
        .plan(&req, shared_types::mission::RouteSolver::Exact)
        .map_err(Failure::internal)?
        .plan;
    let path_planner = path_planner::PathPlanner::new(&mission);
    let mut paths = Vec::new();
    for (k, w) in route.waypoints.windows(2).enumerate() {
        let req = crate::plan::edge_request(&mission, &scenario, w[0], w[1], [1, k as u64, 0])?;
        paths.push(path_planner.plan(&req).plan);
    }
    let mut steps = TopicLatency::new();
    let mut simulated = 0.0;
    let mut obstacles_max = 0usize;
    let wall = std::time::Instant::now();
    while simulated < sim_s {
        let mut world = World::new(WorldConfig::new(&mission, &scenario));
        let mut pending = world.start();
        loop {
            for o in &pending {
                match o {
                    Output::Progress(p)
                        if p.status == shared_types::messages::MissionStatus::Running =>
                    {
                        world.on_route(RouteIn {
                            version: 1,
                            reason: shared_types::messages::RouteReason::Continue,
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
                                plan: plan.clone(),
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
            if world.phase() == Phase::Done || world.now() + simulated >= sim_s {
                break;
            }
            let t0 = shared_types::clock::monotonic_ns();
            pending = world.advance(1);
            steps.record_value_ns(shared_types::clock::monotonic_ns().saturating_sub(t0));
            obstacles_max = obstacles_max.max(world.live_obstacles().count());
        }
        simulated += world.now();
    }
    let wall_s = wall.elapsed().as_secs_f64();
    let s = steps.summary();
    // The turning-circle manoeuvre at full rpm (the figures docs/ARCHITECTURE.md compares
    // with Fossen's reference simulation).
    let turns: Vec<vehicle_emulator::remus100::SteadyTurn> = if kind == VehicleModelKind::Remus100 {
        [5.0f64, 10.0, 13.6]
            .iter()
            .map(|d| {
                vehicle_emulator::remus100::steady_turn(
                    -d.to_radians(),
                    vehicle_emulator::remus100::MAX_RPM,
                )
            })
            .collect()
    } else {
        Vec::new()
    };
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
        "obstacles_alive_max": obstacles_max,
    });
    if !turns.is_empty() {
        out["steady_turns"] = serde_json::to_value(&turns).map_err(Failure::internal)?;
    }
    if json {
        crate::exit::print_json(&out)?;
    } else {
        println!(
            "bench emulator ({model}): {simulated:.0} s simulated in {wall_s:.3} s wall = {:.0}x real time; step p50 {:.2} us, p99 {:.2} us over {} steps of {} s, up to {obstacles_max} obstacles alive",
            simulated / wall_s,
            s.p50_us,
            s.p99_us,
            s.count,
            mission.simulation.dt_s
        );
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
    }
    Ok(SUCCESS)
}
