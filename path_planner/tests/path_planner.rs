//! Path planner properties: obstacle avoidance, agreement of the optimiser's penalty with the
//! independent dense check, moving-obstacle prediction, reproducibility.

use path_planner::bspline::{BSpline, P3};
use path_planner::checker::{Validity, dense_check, still_valid};
use path_planner::cost::{CostParams, PathCost, Scratch};
use path_planner::model::PlannedObstacle;
use path_planner::{PathPlanner, PathRequest};
use rand::RngExt;
use shared_types::domain::{ALWAYS, ObstacleEstimate};
use shared_types::mission::Mission;
use shared_types::obstacle::ObstacleKind;
use shared_types::rng::{Stream, stream};

/// The paper mission without mean current, so timings are distance / 3 m/s.
fn mission() -> Mission {
    let mut m = Mission::paper().unwrap();
    m.current.mean_mps = [0.0; 3];
    m
}

fn obstacle(id: u32, kind: ObstacleKind, pos: P3, r: f64) -> ObstacleEstimate {
    ObstacleEstimate {
        id,
        kind,
        sensed: false,
        position: pos,
        velocity: [0.0; 3],
        radius: r,
        sigma_m: 0.0,
        sigma_growth: 0.0,
        observed_at_s: 0.0,
        window_s: shared_types::domain::ALWAYS,
    }
}

fn request(obstacles: Vec<ObstacleEstimate>) -> PathRequest {
    PathRequest {
        from: 1,
        to: 2,
        start: [1000.0, 1000.0, 50.0],
        end: [4000.0, 1000.0, 50.0],
        depart_time_s: 0.0,
        obstacles,
        keys: [1, 0, 0],
        hold_budget_s: f64::INFINITY,
        warm_start: None,
    }
}

#[test]
fn clear_edge_gives_the_straight_line() {
    let planner = PathPlanner::new(&mission());
    let out = planner.plan(&request(vec![]));
    assert!(out.plan.feasible);
    assert_eq!(out.plan.violation, 0.0);
    assert!(
        out.plan.t_path_s <= 1.0001 * out.t_straight,
        "{} vs {}",
        out.plan.t_path_s,
        out.t_straight
    );
    assert_eq!(out.plan.samples.first().unwrap().1, [1000.0, 1000.0, 50.0]);
    let last = out.plan.samples.last().unwrap();
    assert!((last.1[0] - 4000.0).abs() < 1e-6);
    assert!(
        (last.0 - out.plan.t_path_s).abs() < 1e-6,
        "last sample at arrival time"
    );
}

#[test]
fn goes_around_an_obstacle_on_the_straight_line() {
    let planner = PathPlanner::new(&mission());
    let rock = obstacle(7, ObstacleKind::Static, [2500.0, 1000.0, 50.0], 80.0);
    let req = request(vec![rock]);
    let out = planner.plan(&req);
    assert!(out.plan.feasible, "violation {}", out.plan.violation);
    let planned = planner.planned_obstacles(&req.obstacles);
    let check = dense_check(
        &out.spline,
        0.0,
        planner.speed(),
        planner.current(),
        &planned,
    );
    assert!(check.collision_free, "{check:?}");
    assert!(
        check.min_clearance_m >= planner.safety_margin() - 1e-6,
        "keeps the safety margin"
    );
    // A detour, but a short one.
    assert!(out.plan.t_path_s > out.t_straight);
    assert!(out.plan.t_path_s < 1.05 * out.t_straight);
    // History: violation ends at zero, cost never rises; the swarm stopped early only after
    // 20 iterations that gained at most 0.1 % (the embedded mission's stop rule).
    let h = &out.history;
    assert!(h.len() <= 101, "{} records", h.len());
    if h.len() < 101 {
        let last = h.last().unwrap().cost;
        assert!(h[h.len() - 21].cost - last <= 1e-3 * last);
    }
    assert_eq!(h.last().unwrap().violation, 0.0);
    assert!(h.windows(2).all(|w| w[1].cost <= w[0].cost + 1e-12));
}

#[test]
fn a_swarm_blocked_for_good_stops_once_its_violation_settles() {
    // The goal inside a rock: every curve ends at its centre, so the deepest penetration is
    // 1 whatever the swarm does. Each of the three attempts should stop as soon as the stall
    // window is full, 20 iterations after the initial swarm, instead of running all 100.
    let m = mission();
    let (particles, iterations) = (m.path_planner.particles, m.path_planner.iterations);
    let window = m.path_planner.stall_iterations;
    assert!(m.path_planner.blocked_stall_tolerance > 0.0 && window < iterations);
    let rock = obstacle(7, ObstacleKind::Static, [4000.0, 1000.0, 50.0], 80.0);
    let req = request(vec![rock]);
    let settled = PathPlanner::new(&m).plan(&req);
    let mut paper = m.clone();
    paper.path_planner.blocked_stall_tolerance = 0.0;
    let full = PathPlanner::new(&paper).plan(&req);
    for out in [&settled, &full] {
        assert!(!out.plan.feasible);
        assert_eq!(out.attempts, 3);
        assert_eq!(out.conflicts, vec![(7, 1.0)]);
    }
    let per_attempt = |iterations: u32| u64::from(3 * particles * (iterations + 1));
    assert_eq!(settled.evaluations, per_attempt(window));
    assert_eq!(full.evaluations, per_attempt(iterations));
}

#[test]
fn planning_is_reproducible_per_keys() {
    let planner = PathPlanner::new(&mission());
    let rock = obstacle(7, ObstacleKind::Static, [2500.0, 1000.0, 50.0], 80.0);
    let a = planner.plan(&request(vec![rock]));
    let b = planner.plan(&request(vec![rock]));
    assert_eq!(a.plan.control_points, b.plan.control_points);
    let mut r = request(vec![rock]);
    r.keys = [2, 0, 0];
    let c = planner.plan(&r);
    assert_ne!(a.plan.control_points, c.plan.control_points);
}

#[test]
fn a_re_plan_keeps_the_earlier_curve_or_starts_from_it() {
    let rocks = vec![
        obstacle(7, ObstacleKind::Static, [2000.0, 1000.0, 50.0], 90.0),
        obstacle(8, ObstacleKind::Static, [3000.0, 1060.0, 50.0], 90.0),
    ];
    let keyed = |k: u64| {
        let mut r = request(rocks.clone());
        r.keys = [k, 0, 0];
        r
    };
    let planner = PathPlanner::new(&mission());
    let first = planner.plan(&keyed(1));
    assert!(first.plan.feasible);
    // The embedded stop rule would stop a swarm on it (clear, ≤ 1.02): kept as it is.
    assert!(first.plan.cost <= 1.02, "{}", first.plan.cost);
    let mut again = keyed(2);
    again.warm_start = Some(first.plan.control_points.clone());
    let kept = planner.plan(&again);
    assert_eq!(kept.plan.control_points, first.plan.control_points);
    assert_eq!((kept.attempts, kept.evaluations), (0, 1));
    assert_eq!(kept.plan.t_path_s, first.plan.t_path_s);

    // With a bound below it, the swarms run, seeded with it: never worse, though the
    // stream of the re-plan alone (found below) ends worse.
    let mut strict = mission();
    strict.path_planner.stall_below = 1.000_001;
    // A short search, so that streams end apart.
    strict.path_planner.iterations = 12;
    strict.path_planner.stall_iterations = 10;
    let planner = PathPlanner::new(&strict);
    let first = planner.plan(&keyed(1));
    let worse = (2..60)
        .find(|&k| planner.plan(&keyed(k)).plan.cost > first.plan.cost + 1e-9)
        .expect("some stream ends worse than the first plan");
    let mut warm = keyed(worse);
    warm.warm_start = Some(first.plan.control_points.clone());
    let re = planner.plan(&warm);
    assert!(re.plan.feasible && re.attempts >= 1);
    assert!(
        re.history[0].cost <= first.plan.cost + 1e-12,
        "the earlier curve is in the first swarm: {} vs {}",
        re.history[0].cost,
        first.plan.cost
    );
    assert!(re.plan.cost <= first.plan.cost + 1e-12);

    // A curve that does not start here (another edge's) is no warm start: the cold plan.
    let mut elsewhere = keyed(worse);
    let shifted: Vec<P3> = first
        .plan
        .control_points
        .iter()
        .map(|p| [p[0], p[1] + 10.0, p[2]])
        .collect();
    elsewhere.warm_start = Some(shifted);
    assert_eq!(
        planner.plan(&elsewhere).plan.control_points,
        planner.plan(&keyed(worse)).plan.control_points
    );
}

#[test]
fn a_kept_curve_is_checked_at_the_new_departure() {
    // A boulder drifting onto the straight line: 300 m off it when the first plan passes
    // (at t ≈ 500 s), on it when a re-plan leaving 600 s later passes. The earlier curve
    // is not kept then.
    let planner = PathPlanner::new(&mission());
    let mut drifter = obstacle(9, ObstacleKind::Moving, [2500.0, 1550.0, 50.0], 40.0);
    drifter.velocity = [0.0, -0.5, 0.0];
    let first = planner.plan(&request(vec![drifter]));
    assert!(first.plan.feasible);
    let mut later = request(vec![drifter]);
    later.depart_time_s = 600.0;
    later.keys = [2, 0, 0];
    later.warm_start = Some(first.plan.control_points.clone());
    let re = planner.plan(&later);
    assert!(re.plan.feasible, "violation {}", re.plan.violation);
    assert!(re.evaluations > 1, "searched, not kept");
    assert_ne!(re.plan.control_points, first.plan.control_points);
}

#[test]
fn moving_obstacle_is_avoided_where_it_will_be() {
    // The obstacle starts 600 m north of the line and drifts south at 0.5 m/s: it reaches the
    // line at x = 2500 after 1200 s, but the vehicle at 3 m/s passes x = 2500 after 500 s,
    // when the obstacle is still 350 m north. No detour is needed…
    let planner = PathPlanner::new(&mission());
    let mut passing = obstacle(3, ObstacleKind::Moving, [2500.0, 1600.0, 50.0], 60.0);
    passing.velocity = [0.0, -0.5, 0.0];
    let out = planner.plan(&request(vec![passing]));
    assert!(out.plan.feasible);
    assert!(
        out.plan.t_path_s < 1.001 * out.t_straight,
        "no detour needed for an obstacle that passes later"
    );
    // …while one that reaches the line just when the vehicle does is avoided.
    let mut arriving = passing;
    arriving.position = [2500.0, 1250.0, 50.0]; // on the line at t = 500 s
    let out = planner.plan(&request(vec![arriving]));
    assert!(out.plan.feasible);
    let planned = planner.planned_obstacles(&[arriving]);
    let check = dense_check(
        &out.spline,
        0.0,
        planner.speed(),
        planner.current(),
        &planned,
    );
    assert!(check.collision_free, "{check:?}");
    assert!(
        out.plan.t_path_s > 1.0005 * out.t_straight,
        "detour around the arriving obstacle"
    );
    // The straight line would have hit it: the prediction is what made the detour.
    let line = BSpline::clamped(
        4,
        vec![
            [1000.0, 1000.0, 50.0],
            [2000.0, 1000.0, 50.0],
            [3000.0, 1000.0, 50.0],
            [4000.0, 1000.0, 50.0],
        ],
    );
    assert!(!dense_check(&line, 0.0, planner.speed(), planner.current(), &planned).collision_free);
}

/// Random curves and obstacles: the optimiser's penalty is zero exactly when the dense check
/// finds the curve clear, up to the optimiser's stated tolerance on that curve: penalty 0 ⇒
/// dense clear, always; dense clearance beyond the tolerance ⇒ penalty 0. For static
/// obstacles the tolerance is the chord bound (metres); moving obstacles add how far they move
/// in half a chord's time and in the timing lag.
fn penalty_agrees_with_dense_check(moving_obstacles: bool) -> (usize, usize, f64) {
    let mut rng = stream(5 + u64::from(moving_obstacles), Stream::Bench, &[]);
    let (mut clear, mut hit) = (0, 0);
    let mut tolerances = Vec::new();
    for _ in 0..400 {
        let ctrl: Vec<P3> = (0..8)
            .map(|i| {
                [
                    i as f64 * 400.0 + rng.random_range(-60.0..60.0),
                    rng.random_range(-150.0..150.0),
                    rng.random_range(0.0..100.0),
                ]
            })
            .collect();
        let mut obstacles = Vec::new();
        for k in 0..6u32 {
            let moving = moving_obstacles && k % 2 == 0;
            let r = rng.random_range(10.0..100.0);
            obstacles.push(PlannedObstacle {
                id: k,
                kind: if moving {
                    ObstacleKind::Moving
                } else {
                    ObstacleKind::Static
                },
                center0: [
                    rng.random_range(0.0..2800.0),
                    rng.random_range(-200.0..200.0),
                    rng.random_range(0.0..100.0),
                ],
                velocity: if moving {
                    [
                        rng.random_range(-0.3..0.3),
                        rng.random_range(-0.3..0.3),
                        0.0,
                    ]
                } else {
                    [0.0; 3]
                },
                t0: 0.0,
                radius: r,
                true_radius: r,
                sigma0: 0.0,
                sigma_growth: 0.0,
                window: shared_types::domain::ALWAYS,
            });
        }
        let cost = PathCost::new(
            8,
            obstacles.clone(),
            CostParams {
                speed: 3.0,
                current: [0.0; 3],
                depart_time: 0.0,
                t_straight: 1000.0,
                max_curvature: 1e9,
                sin_max_pitch: 1.0,
            },
        );
        let mut scratch = Scratch::default();
        let b = cost.evaluate(&ctrl, f64::INFINITY, &mut scratch);
        let chord = scratch.chord_bound();
        let dt = scratch
            .time
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(0.0, f64::max);
        let v_max = obstacles.iter().map(|o| o.speed()).fold(0.0, f64::max);
        let tolerance = chord + v_max * (0.5 * dt + scratch.lag);
        tolerances.push(tolerance);
        let curve = BSpline::clamped(4, ctrl);
        let dense = dense_check(&curve, 0.0, 3.0, [0.0; 3], &obstacles);
        if b.violation == 0.0 {
            assert!(
                dense.collision_free,
                "penalty 0 but the curve collides: {dense:?}"
            );
            clear += 1;
        }
        if !dense.collision_free {
            assert!(b.violation > 0.0);
            hit += 1;
        }
        if dense.min_clearance_m > tolerance + 1e-6 {
            assert_eq!(
                b.violation, 0.0,
                "clear by {} m (tolerance {tolerance} m) but penalised",
                dense.min_clearance_m
            );
        }
    }
    let mean = tolerances.iter().sum::<f64>() / tolerances.len() as f64;
    (clear, hit, mean)
}

#[test]
fn penalty_is_zero_exactly_when_the_dense_check_is_clear() {
    let (clear, hit, tolerance) = penalty_agrees_with_dense_check(false);
    assert!(clear > 20 && hit > 20, "{clear} clear, {hit} hit");
    assert!(
        tolerance < 10.0,
        "static obstacles: mean tolerance {tolerance} m"
    );
    let (clear, hit, _) = penalty_agrees_with_dense_check(true);
    assert!(clear > 20 && hit > 20, "{clear} clear, {hit} hit");
}

#[test]
fn revalidation_flags_an_obstacle_that_moved_onto_the_path() {
    let planner = PathPlanner::new(&mission());
    let out = planner.plan(&request(vec![]));
    let samples = &out.plan.samples;
    let near = obstacle(9, ObstacleKind::Moving, [3000.0, 1200.0, 50.0], 40.0);
    let planned = planner.planned_obstacles(&[near]);
    assert_eq!(
        still_valid(samples, 0.0, &planned, planner.safety_margin()),
        Validity::Valid
    );
    let mut onto = near;
    onto.position = [3000.0, 1010.0, 50.0];
    let planned = planner.planned_obstacles(&[onto]);
    match still_valid(samples, 0.0, &planned, planner.safety_margin()) {
        Validity::Conflict { obstacle, at_s } => {
            assert_eq!(obstacle, 9);
            assert!(
                (at_s - 2000.0 / 3.0).abs() < 20.0,
                "conflict where the path passes x = 3000"
            );
        }
        v => panic!("expected a conflict, got {v:?}"),
    }
    // Behind the vehicle it no longer matters.
    assert_eq!(
        still_valid(samples, 800.0, &planned, planner.safety_margin()),
        Validity::Valid
    );
}

#[test]
fn path_time_accounts_for_the_current() {
    let mut m = mission();
    m.current.mean_mps = [0.5, 0.0, 0.0];
    let planner = PathPlanner::new(&m);
    let with = planner.plan(&request(vec![]));
    assert!(
        (with.plan.t_path_s - 3000.0 / 3.5).abs() < 0.5,
        "{}",
        with.plan.t_path_s
    );
    let mut back = request(vec![]);
    std::mem::swap(&mut back.start, &mut back.end);
    let against = planner.plan(&back);
    assert!((against.plan.t_path_s - 3000.0 / 2.5).abs() < 0.5);
}

#[test]
fn scenario_edges_are_planned_collision_free() {
    let m = Mission::paper().unwrap();
    let s = shared_types::Scenario::generate(&m).unwrap();
    let planner = PathPlanner::new(&m);
    let growth = shared_types::obstacle::drift_sigma_growth(m.current.sigma_mps, m.simulation.dt_s);
    for e in s.edges.iter().step_by(40) {
        let obstacles: Vec<ObstacleEstimate> = s
            .edge_obstacles(&m, e.from, e.to)
            .iter()
            .map(|o| ObstacleEstimate::from_spec(o, 0.0, growth))
            .collect();
        let req = PathRequest {
            from: e.from,
            to: e.to,
            start: s.waypoint(e.from).unwrap().pos(),
            end: s.waypoint(e.to).unwrap().pos(),
            depart_time_s: 0.0,
            obstacles,
            keys: [1, 0, 0],
            hold_budget_s: f64::INFINITY,
            warm_start: None,
        };
        let out = planner.plan(&req);
        let planned = planner.planned_obstacles(&req.obstacles);
        let check = dense_check(
            &out.spline,
            0.0,
            planner.speed(),
            planner.current(),
            &planned,
        );
        assert!(
            out.plan.feasible && check.collision_free,
            "edge {}-{}: {check:?}",
            e.from,
            e.to
        );
        assert!(out.plan.samples.len() >= 2 && out.plan.samples.len() <= 512);
    }
}

/// Everything a plan says except the CPU it took.
fn plan_fields(p: &shared_types::domain::PathPlan) -> impl PartialEq + std::fmt::Debug {
    let bits = |v: f64| v.to_bits();
    (
        p.control_points
            .iter()
            .map(|c| c.map(bits))
            .collect::<Vec<_>>(),
        p.samples
            .iter()
            .map(|(t, q)| (bits(*t), q.map(bits)))
            .collect::<Vec<_>>(),
        [p.t_path_s, p.violation, p.cost, p.hold_s, p.depart_time_s].map(bits),
        p.feasible,
    )
}

/// The paper mission of `seed` and the request for its edge `a` → `b` at time 0, with the
/// edge's a-priori obstacles.
fn scenario_edge(seed: u64, a: u32, b: u32) -> (Mission, PathRequest) {
    let m = Mission::paper().unwrap().with_seed(Some(seed));
    let s = shared_types::Scenario::generate(&m).unwrap();
    let obstacles = PathRequest::apriori_obstacles(&m, &s, a, b, 0.0);
    let req = PathRequest::for_edge(&m, &s, a, b, None, 0.0, obstacles, [1, 0, 0]).unwrap();
    (m, req)
}

#[test]
fn the_swarm_on_several_threads_returns_the_same_paths_to_the_bit() {
    // Edges of the paper's scenarios with their generated obstacles, including seed 15's
    // 6 → 30, which needs a hold (several swarms), and edges whose first swarm collides.
    let mut cases = vec![(15, 6, 30)];
    for seed in 1..=3u64 {
        for (a, b) in [(1, 23), (23, 30), (5, 17)] {
            cases.push((seed, a, b));
        }
    }
    let mut held = 0;
    for (seed, a, b) in cases {
        let (m, req) = scenario_edge(seed, a, b);
        let plan_on = |threads: u32| {
            let mut m = m.clone();
            m.path_planner.threads = threads;
            let planner = PathPlanner::new(&m);
            assert_eq!(planner.threads(), threads as usize);
            planner.plan(&req)
        };
        let one = plan_on(1);
        for threads in [2, 3] {
            let many = plan_on(threads);
            assert_eq!(
                plan_fields(&one.plan),
                plan_fields(&many.plan),
                "seed {seed} edge {a}-{b} on {threads} threads"
            );
            assert_eq!(one.evaluations, many.evaluations);
        }
        if one.plan.hold_s > 0.0 {
            held += 1;
        }
    }
    assert!(held >= 1, "no case exercised a hold");
}

#[test]
fn holds_screened_short_pick_the_hold_and_curve_of_holds_flown_to_the_end() {
    // Edges whose every attempt is blocked by a moving obstacle (the slowest calls of
    // `bench path`): several holds are clear, and the shortest total is not the first.
    for (seed, a, b) in [(15, 6, 30), (8, 2, 25), (18, 25, 5)] {
        let (m, req) = scenario_edge(seed, a, b);
        let plan_with = |screen: u32| {
            let mut m = m.clone();
            m.path_planner.hold_screen_iterations = screen;
            PathPlanner::new(&m).plan(&req)
        };
        let (full, screened) = (
            plan_with(0),
            plan_with(m.path_planner.hold_screen_iterations),
        );
        assert!(
            full.plan.hold_s > 0.0 && full.plan.feasible,
            "seed {seed} {a}-{b}"
        );
        assert_eq!(
            plan_fields(&full.plan),
            plan_fields(&screened.plan),
            "seed {seed} edge {a}-{b}"
        );
        assert!(
            screened.evaluations < full.evaluations,
            "seed {seed} {a}-{b}: {} vs {}",
            screened.evaluations,
            full.evaluations
        );
    }
}

/// A moving obstacle that drifts onto the goal and stays on it far longer than the longest
/// hold: 80 m radius, 0.05 m/s north from 100 m south of the goal.
fn squatter() -> ObstacleEstimate {
    ObstacleEstimate {
        velocity: [0.0, 0.05, 0.0],
        ..obstacle(9, ObstacleKind::Moving, [4000.0, 900.0, 50.0], 80.0)
    }
}

#[test]
fn a_goal_blocked_beyond_every_hold_is_waited_for_on_a_clear_loiter() {
    let planner = PathPlanner::new(&mission());
    let req = request(vec![squatter()]);
    let out = planner.plan(&req);
    // Still blocked after the wait (the obstacle covers the goal for ~ 1 h): flagged, so it
    // is re-planned while the vehicle waits.
    assert!(!out.plan.feasible && out.plan.violation > 0.0);
    assert!(out.plan.hold_s > 0.0, "flown straight into the obstacle");
    let loiter = out.plan.loiter_samples();
    assert!(loiter.len() > 16);
    let goal = req.end;
    let d_start = dist2(req.start, goal);
    let clearance = 80.0 + planner.safety_margin();
    for &(t, p) in loiter {
        let centre = [4000.0, 900.0 + 0.05 * t, 50.0];
        assert!(dist2(p, centre) >= clearance, "t {t}: {p:?}");
        assert!(
            dist2(p, goal) >= d_start - 1e-6,
            "the wait comes closer to the goal"
        );
    }
    assert_eq!(loiter[0], (0.0, req.start));
}

#[test]
fn a_wait_fits_the_time_left_else_is_the_shortest_lap() {
    let planner = PathPlanner::new(&mission());
    let roomy = planner.plan(&request(vec![squatter()]));
    let mut tight = request(vec![squatter()]);
    // The straight line (1000 s) and not even one 50 m lap (~105 s) fit.
    tight.hold_budget_s = 1050.0;
    let tight = planner.plan(&tight);
    let lap_s = std::f64::consts::TAU * 50.0 / 3.0;
    assert!(
        (tight.plan.hold_s - lap_s).abs() < 0.01 * lap_s,
        "{}",
        tight.plan.hold_s
    );
    assert!(roomy.plan.hold_s > 4.0 * lap_s, "{}", roomy.plan.hold_s);
}

#[test]
fn no_wait_where_the_loiter_itself_is_not_clear() {
    // The obstacle passes over the start as well: circling there is no safer than flying.
    let planner = PathPlanner::new(&mission());
    let mut req = request(vec![squatter()]);
    req.obstacles.push(ObstacleEstimate {
        velocity: [0.0, 0.05, 0.0],
        ..obstacle(10, ObstacleKind::Moving, [1000.0, 990.0, 50.0], 80.0)
    });
    let out = planner.plan(&req);
    assert!(!out.plan.feasible);
    assert_eq!(out.plan.hold_s, 0.0);
}

fn dist2(a: P3, b: P3) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Another vehicle of a fleet: east at 2 m/s from (2100, 400) until t = 200 s, then north
/// across the edge, at (2500, 1000) at t = 500 s, when a vehicle flying the edge straight is
/// there too. As stretches of its plan (each there only while it flies it), or, as a vehicle
/// that tells no plan is known, on at its velocity from its last fix.
fn crossing_vehicle(with_plan: bool) -> Vec<ObstacleEstimate> {
    let stretch = |k: u32, at: P3, v: P3, t: f64, window: [f64; 2]| ObstacleEstimate {
        id: 100 + k,
        kind: ObstacleKind::Moving,
        sensed: true,
        position: at,
        velocity: v,
        radius: 33.0,
        sigma_m: 1.0,
        sigma_growth: 0.05,
        observed_at_s: t,
        window_s: window,
    };
    let (east, north) = ([2.0, 0.0, 0.0], [0.0, 2.0, 0.0]);
    if !with_plan {
        return vec![stretch(0, [2100.0, 400.0, 50.0], east, 0.0, ALWAYS)];
    }
    vec![
        stretch(0, [2100.0, 400.0, 50.0], east, 0.0, [ALWAYS[0], 200.0]),
        stretch(1, [2500.0, 400.0, 50.0], north, 200.0, [200.0, 800.0]),
        stretch(2, [2500.0, 1600.0, 50.0], north, 800.0, [800.0, ALWAYS[1]]),
    ]
}

/// Where that vehicle really is at `t`.
fn crossing_at(t: f64) -> P3 {
    if t <= 200.0 {
        [2100.0 + 2.0 * t, 400.0, 50.0]
    } else {
        [2500.0, 400.0 + 2.0 * (t - 200.0), 50.0]
    }
}

/// The closest the plan's samples come to the crossing vehicle at their times.
fn closest_to_crossing(plan: &shared_types::domain::PathPlan) -> f64 {
    (plan.samples.iter())
        .map(|&(t, p)| dist2(p, crossing_at(t)))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn another_vehicle_is_kept_clear_of_along_the_path_it_plans() {
    let planner = PathPlanner::new(&mission());
    // Told only its velocity, it seems to pass far ahead of the edge: the straight line is
    // planned, and meets it.
    let blind = planner.plan(&request(crossing_vehicle(false)));
    assert!(blind.plan.feasible);
    assert!(blind.plan.t_path_s <= 1.001 * blind.t_straight);
    assert!(closest_to_crossing(&blind.plan) < 30.0);
    // Told its plan, the path keeps the separation from it all along.
    let told = planner.plan(&request(crossing_vehicle(true)));
    assert!(told.plan.feasible, "violation {}", told.plan.violation);
    let closest = closest_to_crossing(&told.plan);
    assert!(closest >= 30.0, "closest approach {closest:.1} m");
}
