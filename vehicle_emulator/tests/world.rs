//! The world driven by a scripted "planner": straight paths along a fixed route.

use shared_types::domain::PathPlan;
use shared_types::messages::{MissionStatus, RouteReason};
use shared_types::mission::Mission;
use shared_types::obstacle::{ObstacleKind, ObstacleSpec};
use shared_types::rng::{Stream, stream};
use shared_types::scenario::Scenario;
use vehicle_emulator::checkpoint::{self, Checkpoint};
use vehicle_emulator::lookahead::{Decision, Lookahead};
use vehicle_emulator::obstacles::{TrueObstacle, radius_recursion, uncertain_radius};
use vehicle_emulator::ocean::Ocean;
use vehicle_emulator::world::{AckIn, Output, PathIn, Phase, RouteIn, World, WorldConfig};

fn straight(from: u32, to: u32, a: [f64; 3], b: [f64; 3], depart: f64, speed: f64) -> PathPlan {
    let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
    let n = ((len / 20.0).ceil() as usize).max(1);
    let samples = (0..=n)
        .map(|i| {
            let f = i as f64 / n as f64;
            (
                depart + f * len / speed,
                [
                    a[0] + f * (b[0] - a[0]),
                    a[1] + f * (b[1] - a[1]),
                    a[2] + f * (b[2] - a[2]),
                ],
            )
        })
        .collect();
    PathPlan {
        from,
        to,
        control_points: vec![a, b],
        samples,
        depart_time_s: depart,
        t_path_s: len / speed,
        violation: 0.0,
        cost: 1.0,
        cpu_ms: 0.0,
        feasible: true,
        hold_s: 0.0,
    }
}

/// Drive the world along `route` with straight paths, acking every snapshot as valid.
/// Stops after `max_edges` edges (or at the end). Returns every output.
struct Script {
    route: Vec<u32>,
}

impl Script {
    fn serve(&self, w: &mut World, outs: &[Output]) {
        let s = w.cfg.scenario.clone();
        let speed = w.cfg.mission.vehicle.speed_mps;
        for o in outs {
            match o {
                Output::Progress(p) if p.status == MissionStatus::Running => {
                    let here = p.report.current_waypoint;
                    let pos = self.route.iter().position(|w| *w == here).unwrap();
                    let version = 1;
                    let rest: Vec<u32> = self.route.clone();
                    let expected: Vec<f64> = rest
                        .windows(2)
                        .map(|e| s.edge(e[0], e[1]).unwrap().time_s * 1.05)
                        .collect();
                    w.on_route(RouteIn {
                        version,
                        reason: if p.edges_done == 0 {
                            RouteReason::Initial
                        } else {
                            RouteReason::Continue
                        },
                        decision_for: p.edges_done,
                        decision_seq: 1,
                        waypoints: rest,
                        edge_expected_s: expected,
                    });
                    let (a, b) = (self.route[pos], self.route[pos + 1]);
                    let plan = straight(
                        a,
                        b,
                        s.waypoint(a).unwrap().pos(),
                        s.waypoint(b).unwrap().pos(),
                        p.sim_time_s,
                        speed,
                    );
                    w.on_path(PathIn {
                        route_version: version,
                        edge_index: pos as u32,
                        path_id: 0,
                        t_expected_s: 0.0,
                        plan: plan.into(),
                    });
                }
                Output::Snapshot(sn) => w.on_ack(AckIn {
                    snapshot_no: sn.snapshot_no,
                    route_version: sn.route_version,
                    edge_index: sn.edge_index,
                    path_id: 0,
                    still_valid: true,
                }),
                _ => {}
            }
        }
    }
}

fn setup() -> (Mission, Scenario, Vec<u32>) {
    let m = Mission::paper().unwrap();
    let s = Scenario::generate(&m).unwrap();
    // A route of short hops (nearest neighbours) that ends at the destination in time.
    let route = vec![1, 24, 30];
    (m, s, route)
}

fn run(w: &mut World, script: &Script, first: Vec<Output>, max_rounds: usize) -> Vec<Output> {
    let mut all = first.clone();
    script.serve(w, &first);
    for _ in 0..max_rounds {
        if w.phase() == Phase::Done {
            break;
        }
        let outs = w.advance(1_000_000);
        script.serve(w, &outs);
        all.extend(outs);
    }
    all
}

#[test]
fn straight_paths_through_obstacles_are_detected_as_collisions_and_the_mission_ends() {
    let (m, s, route) = setup();
    let mut w = World::new(WorldConfig::new(&m, &s));
    let script = Script {
        route: route.clone(),
    };
    let first = w.start();
    let outs = run(&mut w, &script, first, 100_000);
    assert_eq!(w.phase(), Phase::Done);
    let last = outs
        .iter()
        .rev()
        .find_map(|o| match o {
            Output::Progress(p) => Some(p.clone()),
            _ => None,
        })
        .unwrap();
    assert_eq!(last.report.visited, route);
    // eq. 4 puts obstacles on the straight segment: driving it blindly collides.
    let collisions = outs
        .iter()
        .filter(|o| matches!(o, Output::Collision { .. }))
        .count();
    assert!(collisions > 0);
    assert_eq!(last.collisions as usize, collisions);
    assert_eq!(last.status, MissionStatus::FailedCollision);
    // Each collision happened inside an obstacle of a traversed edge.
    assert!(
        outs.iter()
            .filter_map(|o| match o {
                Output::Collision { obstacle, .. } => Some(*obstacle),
                _ => None,
            })
            .all(|id| {
                s.edge_obstacles(&m, 1, 24)
                    .iter()
                    .chain(s.edge_obstacles(&m, 24, 30).iter())
                    .any(|o| o.id == id)
            })
    );
    // Snapshots came at the sonar period and states at the state rate.
    let states = outs
        .iter()
        .filter(|o| matches!(o, Output::State(_)))
        .count();
    let t = w.now();
    assert!((states as f64 - t).abs() <= 2.0, "{states} states in {t} s");
    // Elapsed time is the flight time plus the current's along-track effect (a few %).
    let flown: f64 = route
        .windows(2)
        .map(|e| s.edge(e[0], e[1]).unwrap().length_m)
        .sum::<f64>()
        / 3.0;
    assert!((t / flown - 1.0).abs() < 0.1, "{t} vs {flown}");
}

#[test]
fn checkpoint_restore_continue_is_bit_identical() {
    let (m, s, route) = setup();
    let cfg = WorldConfig::new(&m, &s);
    let script = Script { route };
    // Uninterrupted run.
    let mut a = World::new(cfg.clone());
    let first = a.start();
    let outs_a = run(&mut a, &script, first, 100_000);
    // Run to the first waypoint, checkpoint to disk, restore into a new world, continue.
    let mut b = World::new(cfg.clone());
    let first = b.start();
    script.serve(&mut b, &first);
    let mut outs_b = first;
    loop {
        let outs = b.advance(1_000_000);
        let at_waypoint = outs.iter().any(|o| matches!(o, Output::Progress(_)));
        outs_b.extend(outs.clone());
        if at_waypoint {
            // Checkpoint at the waypoint, before answering it.
            let dir = std::env::temp_dir().join(format!("auv-cp-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            checkpoint::write(
                &dir,
                &Checkpoint {
                    seed: m.simulation.seed,
                    mission_name: m.name.clone(),
                    state: b.st.clone(),
                },
            )
            .unwrap();
            let cp = checkpoint::read(&dir, m.simulation.seed).unwrap().unwrap();
            assert!(
                checkpoint::read(&dir, 999).is_err(),
                "another seed's checkpoint is refused"
            );
            let mut c = World::restore(cfg.clone(), cp.state);
            assert_eq!(c.st, b.st);
            script.serve(&mut c, &outs);
            let rest = run(&mut c, &script, Vec::new(), 100_000);
            outs_b.extend(rest);
            assert_eq!(c.st, a.st, "final states are identical");
            break;
        }
        script.serve(&mut b, &outs);
    }
    assert_eq!(
        outs_a, outs_b,
        "every output (trajectory, snapshots, progress) identical"
    );
}

#[test]
fn running_out_of_time_fails_the_mission() {
    let (mut m, _, _) = setup();
    m.budget.t_available_s = 2500.0;
    let s = Scenario::generate(&m).unwrap();
    let mut w = World::new(WorldConfig::new(&m, &s));
    let script = Script {
        route: vec![1, 24, 30],
    };
    let first = w.start();
    let outs = run(&mut w, &script, first, 100_000);
    let last = outs
        .iter()
        .rev()
        .find_map(|o| match o {
            Output::Progress(p) => Some(p.clone()),
            _ => None,
        })
        .unwrap();
    assert_eq!(last.status, MissionStatus::FailedTime);
    assert!((w.now() - 2500.0).abs() < 1.0);
}

#[test]
fn uncertain_radius_follows_eq5() {
    let mut rng = stream(3, Stream::Bench, &[]);
    let (r, sigma, k) = (50.0, 4.0, 3.0);
    let draws: Vec<f64> = (0..200_000)
        .map(|_| uncertain_radius(r, sigma, k, &mut rng))
        .collect();
    let mean = draws.iter().sum::<f64>() / draws.len() as f64;
    let var = draws.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / draws.len() as f64;
    assert!((mean - r).abs() < 0.05, "mean {mean}");
    // Truncation at ±3σ removes 0.27 % of the mass: variance ≈ 0.973 σ².
    assert!((var / (sigma * sigma) - 0.973).abs() < 0.02, "var {var}");
    assert!(
        draws
            .iter()
            .all(|x| (r - k * sigma..=r + k * sigma).contains(x))
    );
    // Independent of the previous value: lag-1 correlation ≈ 0.
    let cov = draws
        .windows(2)
        .map(|w| (w[0] - mean) * (w[1] - mean))
        .sum::<f64>()
        / (draws.len() - 1) as f64;
    assert!((cov / var).abs() < 0.01);
}

#[test]
fn moving_radius_recursion_follows_eq6() {
    let mut rng = stream(4, Stream::Bench, &[]);
    let sigma = 0.05;
    let (u, rho) = (0.24, 1.5);
    let n = 200_000;
    let mut dr = Vec::with_capacity(n);
    let mut drho = Vec::with_capacity(n);
    let mut dbeta = Vec::with_capacity(n);
    for _ in 0..n {
        let s0 = [40.0, rho, 2.0];
        let s1 = radius_recursion(s0, u, sigma, &mut rng);
        dr.push(s1[0] - s0[0]);
        drho.push(s1[1] - s0[1]);
        dbeta.push(s1[2] - s0[2]);
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let var = |v: &[f64]| {
        let m = mean(v);
        v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64
    };
    // B1: r ← r + U·ρ (deterministic given the state); B2: ρ, β get N(0, σ); B3: β gets U.
    assert!(dr.iter().all(|d| (d - u * rho).abs() < 1e-12));
    assert!(mean(&drho).abs() < 1e-3 && (var(&drho) / (sigma * sigma) - 1.0).abs() < 0.02);
    assert!((mean(&dbeta) - u).abs() < 1e-3 && (var(&dbeta) / (sigma * sigma) - 1.0).abs() < 0.02);
}

#[test]
fn moving_obstacles_drift_with_the_current_and_spread_as_predicted() {
    let spec = ObstacleSpec {
        id: 1,
        kind: ObstacleKind::Moving,
        center: [0.0, 0.0, 50.0],
        radius: 30.0,
        radius_bound: 42.0,
        radius_sigma: 0.05,
        velocity: [0.15, -0.1, 0.0],
    };
    let mut rng = stream(6, Stream::Bench, &[]);
    let (dt, steps, sigma_c) = (0.5, 2000, 0.3);
    // The ocean as the world samples it: the vehicle's current carries its own N(0, σ_c)
    // noise, which must not add to the obstacle's random walk (it did once: the true spread
    // was then √2 times the prediction).
    let ocean = Ocean {
        mean: [0.15, -0.1, 0.0],
        sigma: sigma_c,
    };
    let mut xs = Vec::new();
    for _ in 0..400 {
        let mut o = TrueObstacle::spawn(spec);
        for _ in 0..steps {
            let c = ocean.sample(&mut rng);
            o.step(&c, dt, sigma_c, 3.0, &mut rng);
            assert!(o.radius >= 0.8 * 30.0 - 1e-9 && o.radius <= 42.0 + 1e-9);
        }
        xs.push(o.center[0]);
    }
    let t = dt * steps as f64;
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt();
    assert!((mean - 0.15 * t).abs() < 2.0, "mean drift {mean}");
    let predicted = shared_types::obstacle::drift_sigma_growth(sigma_c, dt) * t.sqrt();
    assert!(
        (sd / predicted - 1.0).abs() < 0.1,
        "spread {sd} vs {predicted}"
    );
}

/// The world driven by `script`, every verdict of a snapshot answered through a look-ahead
/// that flew on meanwhile (the emulator's lockstep loop), confirmed by a verdict that keeps the
/// path. Returns every output, in the order published.
fn run_looking_ahead(w: &mut World, script: &Script, first: Vec<Output>) -> Vec<Output> {
    let mut all = Vec::new();
    let mut outs = first;
    for _ in 0..100_000 {
        if outs.is_empty() && w.phase() == Phase::Done {
            return all;
        }
        all.extend(outs.clone());
        let verdict = outs.iter().find_map(|o| match o {
            Output::Snapshot(sn) => Some(AckIn {
                snapshot_no: sn.snapshot_no,
                route_version: sn.route_version,
                edge_index: sn.edge_index,
                path_id: 0,
                still_valid: true,
            }),
            _ => None,
        });
        let others: Vec<Output> = outs
            .into_iter()
            .filter(|o| !matches!(o, Output::Snapshot(_)))
            .collect();
        script.serve(w, &others);
        outs = match verdict {
            Some(ack) => {
                let ahead = Lookahead::start(w, 1_000_000).expect("a verdict is awaited");
                assert_eq!(ahead.decide(false, &[ack]), Decision::Confirmed);
                ahead.commit()
            }
            None if w.phase() == Phase::Done => Vec::new(),
            None => w.advance(1_000_000),
        };
    }
    panic!("the mission did not end");
}

#[test]
fn a_look_ahead_confirmed_by_each_verdict_publishes_what_waiting_for_it_would() {
    let (m, s, route) = setup();
    let cfg = WorldConfig::new(&m, &s);
    assert!(cfg.lockstep, "the look-ahead is a lockstep matter");
    let script = Script { route };
    let mut a = World::new(cfg.clone());
    let first = a.start();
    let outs_a = run(&mut a, &script, first, 100_000);
    let mut b = World::new(cfg);
    let first = b.start();
    let outs_b = run_looking_ahead(&mut b, &script, first);
    let snapshots = outs_a
        .iter()
        .filter(|o| matches!(o, Output::Snapshot(_)))
        .count();
    assert!(snapshots > 100, "{snapshots} verdicts looked ahead of");
    assert_eq!(outs_a, outs_b, "the same outputs in the same order");
    assert_eq!(a.st, b.st, "the same final state");
}

#[test]
fn a_look_ahead_that_any_other_message_refutes_puts_the_world_back_where_it_stopped() {
    let (m, s, route) = setup();
    let mut w = World::new(WorldConfig::new(&m, &s));
    let script = Script { route };
    let first = w.start();
    script.serve(&mut w, &first);
    let snapshot = loop {
        let outs = w.advance(1_000_000);
        if let Some(sn) = outs.iter().find_map(|o| match o {
            Output::Snapshot(sn) => Some(sn.clone()),
            _ => None,
        }) {
            break sn;
        }
        script.serve(&mut w, &outs);
    };
    let stopped = w.st.clone();
    let verdict = |still_valid: bool, path_id: u32, snapshot_no: u64| AckIn {
        snapshot_no,
        route_version: snapshot.route_version,
        edge_index: snapshot.edge_index,
        path_id,
        still_valid,
    };
    let ahead = Lookahead::start(&mut w, 1_000_000).expect("a verdict is awaited");
    assert_ne!(w.st, stopped, "it flew on");
    let keeps = verdict(true, 0, snapshot.snapshot_no);
    let replaces = verdict(false, 1, snapshot.snapshot_no);
    let another = verdict(false, 1, snapshot.snapshot_no + 1000);
    assert_eq!(ahead.decide(false, &[another]), Decision::Undecided);
    assert_eq!(ahead.decide(false, &[another, keeps]), Decision::Confirmed);
    assert_eq!(ahead.decide(false, &[replaces, keeps]), Decision::Refuted);
    assert_eq!(
        ahead.decide(true, &[keeps]),
        Decision::Refuted,
        "a route or path came"
    );
    assert_eq!(ahead.base(), &stopped);
    ahead.abandon(&mut w);
    assert_eq!(w.st, stopped);
    // Back where it stopped, the world waits for the verdict as before.
    assert!(w.advance(1_000_000).is_empty());
    w.on_ack(keeps);
    assert!(!w.advance(1_000_000).is_empty());
}

/// A share of every task of `s` for `vehicle` flying with its fleet (30 m apart), put in the
/// water at `launch_s`.
fn live_share(s: &Scenario, vehicle: &str, launch_s: f64) -> shared_types::mission::FleetShare {
    shared_types::mission::FleetShare {
        vehicle: vehicle.into(),
        tasks: s.tasks.iter().map(|t| [t.from, t.to]).collect(),
        launch_s,
        separation_m: 30.0,
        others: Vec::new(),
        lost_at: None,
        live: true,
        clock_epoch_unix_s: None,
    }
}

#[test]
fn a_vehicle_flying_with_its_fleet_waits_for_it_every_sonar_period_and_counts_a_close_one() {
    use vehicle_emulator::fleet::{Fix, PeerIn, TickIn, peer_id};
    use vehicle_emulator::world::CollisionKind;

    let (mut m, s, route) = setup();
    m.fleet = Some(live_share(&s, "v1", 0.0));
    let s = Scenario::generate(&m).unwrap();
    let period = m.sonar.period_s;
    let mut w = World::new(WorldConfig::new(&m, &s));
    let script = Script { route };
    let first = w.start();
    script.serve(&mut w, &first);

    // To the first sonar period: one report with the period's fixes (one a second), no
    // snapshot yet, and the world stands still until the fleet answers.
    let outs = w.advance(1_000_000);
    let reports: Vec<_> = outs
        .iter()
        .filter_map(|o| match o {
            Output::Fleet(f) => Some(f.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(reports.len(), 1);
    let r = &reports[0];
    assert_eq!(r.sim_time_s, period);
    let times: Vec<f64> = r.fixes.iter().map(|f| f.t).collect();
    assert_eq!(times, (1..=5).map(f64::from).collect::<Vec<_>>());
    assert!(r.under_way);
    // And the path it flies, for the others: from the last fix (still turning onto the
    // line) to the edge's end, at the time the plan has it there.
    let here = r.fixes.last().unwrap().p;
    let end = s.waypoint(script.route[1]).unwrap().pos();
    assert!((2..=4).contains(&r.plan.len()), "{:?}", r.plan);
    assert_eq!(r.plan[0], (period, here));
    let gap = |a: [f64; 3], b: [f64; 3]| (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt();
    let (t_end, last) = r.plan[r.plan.len() - 1];
    assert!(gap(last, end) < 1e-9);
    let planned = (t_end - period) * m.vehicle.speed_mps;
    let left = gap(end, here);
    assert!((planned - left).abs() < 0.01 * left, "{planned} vs {left}");
    assert!(!outs.iter().any(|o| matches!(o, Output::Snapshot(_))));
    let t = w.now();
    assert!(w.advance(1000).is_empty());
    assert_eq!(w.now(), t);
    // An answer for another time is not the one awaited.
    assert!(
        w.on_fleet(&TickIn {
            sim_time_s: t - period,
            ..TickIn::default()
        })
        .is_empty()
    );
    assert!(!w.can_run());

    let tick = |t: f64, own: [f64; 3], dx: f64| TickIn {
        sim_time_s: t,
        peers: vec![PeerIn {
            vehicle: 2,
            fixes: vec![Fix {
                t,
                p: [own[0] + dx, own[1], own[2]],
                v: [1.0, 0.0, 0.0],
            }],
            plan: Vec::new(),
            plan_ends: false,
        }],
        ..TickIn::default()
    };
    let vehicle_hits = |outs: &[Output]| {
        outs.iter()
            .filter(|o| {
                matches!(
                    o,
                    Output::Collision {
                        kind: CollisionKind::Vehicle,
                        ..
                    }
                )
            })
            .count()
    };
    // v2 10 m from where this vehicle was: a collision (30 m separation), and the held
    // snapshot is taken with v2 in it, as wide as the separation.
    let outs = w.on_fleet(&tick(t, r.fixes.last().unwrap().p, 10.0));
    assert_eq!(vehicle_hits(&outs), 1);
    let snap = outs
        .iter()
        .find_map(|o| match o {
            Output::Snapshot(sn) => Some(sn.clone()),
            _ => None,
        })
        .expect("the held snapshot");
    let v2 = snap
        .obstacles
        .iter()
        .find(|e| e.id == peer_id(2))
        .expect("v2 in the snapshot");
    assert_eq!(v2.radius, 30.0);
    assert_eq!(v2.window_s, shared_types::domain::ALWAYS);

    // The next periods: still close (the same approach, not counted again), then apart,
    // then close again (a new one).
    let ack = |w: &mut World, outs: &[Output]| {
        for o in outs {
            if let Output::Snapshot(sn) = o {
                w.on_ack(AckIn {
                    snapshot_no: sn.snapshot_no,
                    route_version: sn.route_version,
                    edge_index: sn.edge_index,
                    path_id: 0,
                    still_valid: true,
                });
            }
        }
    };
    ack(&mut w, &outs);
    let mut counted = Vec::new();
    for dx in [20.0, 80.0, 5.0] {
        let report = (0..100)
            .find_map(|_| {
                let outs = w.advance(1_000_000);
                script.serve(&mut w, &outs);
                outs.into_iter().find_map(|o| match o {
                    Output::Fleet(f) => Some(f),
                    _ => None,
                })
            })
            .expect("a report");
        let now = w.now();
        assert_eq!((now % period, report.sim_time_s), (0.0, now));
        let outs = w.on_fleet(&tick(now, report.fixes.last().unwrap().p, dx));
        counted.push(vehicle_hits(&outs));
        ack(&mut w, &outs);
    }
    assert_eq!(counted, vec![0, 0, 1]);
}

/// Fly `w` (served by `script`) until a progress with `edges_done`, answering each fleet
/// report listing `task` collected with a tick only when `heard`, every other one always.
fn fly_to(w: &mut World, script: &Script, edges_done: u32, task: (u32, u32), heard: bool) {
    use vehicle_emulator::fleet::TickIn;
    for _ in 0..10_000 {
        let outs = w.advance(1_000_000);
        script.serve(w, &outs);
        for o in &outs {
            if let Output::Fleet(f) = o
                && (heard || !f.collected.contains(&task))
            {
                w.on_fleet(&TickIn {
                    sim_time_s: f.sim_time_s,
                    ..TickIn::default()
                });
            }
        }
        if outs
            .iter()
            .any(|o| matches!(o, Output::Progress(p) if p.edges_done == edges_done))
        {
            return;
        }
    }
    panic!("never reached {edges_done} edges");
}

/// The next fleet report of `w`.
fn next_report(w: &mut World) -> vehicle_emulator::world::FleetOut {
    (0..10_000)
        .find_map(|_| {
            w.advance(100).into_iter().find_map(|o| match o {
                Output::Fleet(f) => Some(f),
                _ => None,
            })
        })
        .expect("a report")
}

#[test]
fn a_vehicle_that_loses_its_fleets_link_gives_up_what_the_shore_never_heard_and_its_share() {
    use shared_types::mission::ClockMode;
    use vehicle_emulator::fleet::TickIn;

    let (mut m, s, _) = setup();
    // A task edge between two waypoints reached from the start and leading home.
    let t = (s.tasks.iter())
        .find(|t| {
            s.edge(s.start, t.from).is_some()
                && s.edge(t.to, s.destination).is_some()
                && t.from != s.start
                && t.to != s.destination
        })
        .copied()
        .expect("a task edge on the way");
    let script = Script {
        route: vec![s.start, t.from, t.to, s.destination],
    };
    m.simulation.mode = ClockMode::Realtime;
    m.fleet = Some(live_share(&s, "v1", 0.0));
    let s = Scenario::generate(&m).unwrap();
    let task = (t.from.min(t.to), t.from.max(t.to));
    let start = |m: &Mission| {
        let mut w = World::new(WorldConfig::new(m, &s));
        let first = w.start();
        script.serve(&mut w, &first);
        w
    };
    for heard in [false, true] {
        let kept: Vec<(u32, u32)> = if heard { vec![task] } else { Vec::new() };
        let weight = if heard { t.weight } else { 0.0 };

        // Under way on the last edge, the task collected at its end.
        let mut w = start(&m);
        fly_to(&mut w, &script, 2, task, heard);
        // Its report listing the task is the next one.
        let r = next_report(&mut w);
        assert!(r.collected.contains(&task) && !r.adrift);
        if heard {
            w.on_fleet(&TickIn {
                sim_time_s: r.sim_time_s,
                ..TickIn::default()
            });
        }
        assert_eq!(w.unheard_tasks(), !heard);
        assert_eq!(w.progress().report.mid_edge, 0);
        assert!(
            w.lose_link().is_empty(),
            "under way: announced by the next advance"
        );
        let p = w
            .advance(1)
            .into_iter()
            .find_map(|o| match o {
                Output::Progress(p) => Some(p),
                _ => None,
            })
            .expect("a route from here is asked for");
        // Its own reduction of the share: a version above the mission's, holding only what
        // the shore heard it collect; the edge home is no task of it: from here.
        assert_eq!(p.task_set, 1);
        assert_eq!(p.report.collected_tasks, kept);
        let listed: Vec<[u32; 2]> = kept.iter().map(|&(a, b)| [a, b]).collect();
        assert_eq!(p.tasks, listed);
        assert_eq!(p.report.collected_weight.to_bits(), weight.to_bits());
        assert_eq!(p.report.mid_edge, 1);
        assert_eq!(w.phase(), Phase::AwaitDecision);
        // Once only; its reports say it is adrift and wait for no answer.
        assert!(w.lose_link().is_empty());
        assert_eq!(w.progress().report.mid_edge, 1);
        let r = next_report(&mut w);
        assert!(r.adrift && r.task_set == 1 && !w.unheard_tasks());
        // The link back with a newer share: flown, no longer adrift.
        w.on_fleet(&TickIn {
            sim_time_s: r.sim_time_s,
            task_set: 2,
            tasks: vec![[t.from, t.to]],
            ..TickIn::default()
        });
        assert_eq!(w.progress().task_set, 2);
        let r = next_report(&mut w);
        assert!(!r.adrift && r.task_set == 2);

        // At the destination, the final report unanswered or answered: the final progress
        // without what the shore never heard of.
        let mut w = start(&m);
        fly_to(&mut w, &script, 3, task, heard);
        assert_eq!(w.phase(), Phase::Done);
        let p = w
            .lose_link()
            .into_iter()
            .find_map(|o| match o {
                Output::Progress(p) => Some(p),
                _ => None,
            })
            .expect("the final progress again");
        assert!(p.status.is_final());
        assert_eq!(p.report.collected_tasks, kept);
        assert_eq!(p.report.collected_weight.to_bits(), weight.to_bits());
    }

    // In lockstep the vehicle waits for the fleet: nothing is given up.
    let mut lockstep = m.clone();
    lockstep.simulation.mode = ClockMode::Lockstep;
    let mut w = start(&lockstep);
    assert!(w.lose_link().is_empty());
    assert_eq!(w.progress().task_set, 0);
}

#[test]
fn a_peer_seen_where_this_vehicle_waited_on_deck_is_no_collision() {
    use vehicle_emulator::fleet::{Fix, PeerIn, TickIn};
    use vehicle_emulator::world::CollisionKind;

    let (mut m, s, route) = setup();
    m.fleet = Some(live_share(&s, "v2", 20.0));
    let s = Scenario::generate(&m).unwrap();
    let start = s.waypoint(s.start).unwrap().pos();
    let mut w = World::new(WorldConfig::new(&m, &s));
    let script = Script { route };
    let first = w.start();
    script.serve(&mut w, &first);
    // Every report answered with nobody, until one after the launch.
    let report = loop {
        let outs = w.advance(1_000_000);
        script.serve(&mut w, &outs);
        let Some(f) = outs.iter().find_map(|o| match o {
            Output::Fleet(f) => Some(f.clone()),
            _ => None,
        }) else {
            continue;
        };
        if f.sim_time_s > 20.0 {
            break f;
        }
        w.on_fleet(&TickIn {
            sim_time_s: f.sim_time_s,
            ..TickIn::default()
        });
        for o in &outs {
            if let Output::Snapshot(sn) = o {
                w.on_ack(AckIn {
                    snapshot_no: sn.snapshot_no,
                    route_version: sn.route_version,
                    edge_index: sn.edge_index,
                    path_id: 0,
                    still_valid: true,
                });
            }
        }
    };
    // The other vehicle at the start at 10 s, while this one waited there on deck, and on
    // top of it at the report's time: one approach, the one under way.
    let here = report.fixes.last().unwrap().p;
    let outs = w.on_fleet(&TickIn {
        sim_time_s: report.sim_time_s,
        peers: vec![PeerIn {
            vehicle: 1,
            fixes: vec![
                Fix {
                    t: 10.0,
                    p: start,
                    v: [1.0, 0.0, 0.0],
                },
                Fix {
                    t: report.sim_time_s,
                    p: here,
                    v: [1.0, 0.0, 0.0],
                },
            ],
            plan: Vec::new(),
            plan_ends: false,
        }],
        ..TickIn::default()
    });
    let hits: Vec<f64> = outs
        .iter()
        .filter_map(|o| match o {
            Output::Collision {
                kind: CollisionKind::Vehicle,
                sim_time_s,
                ..
            } => Some(*sim_time_s),
            _ => None,
        })
        .collect();
    assert_eq!(hits, vec![report.sim_time_s]);
}
