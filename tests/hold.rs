//! Holding for a moving obstacle: an obstacle drifts across the goal waypoint just when the
//! vehicle would arrive, and no detour inside the window is long enough. The inner layer
//! must plan a loiter before the curve; the vehicle, following the published samples, must
//! fly the loiter, arrive when the plan says and never touch the obstacle.

use path_planner::checker::dense_check_plan;
use path_planner::model::dist;
use path_planner::{PathPlanner, PathRequest};
use shared_types::domain::ObstacleEstimate;
use shared_types::mission::Mission;
use shared_types::obstacle::ObstacleKind;
use vehicle_emulator::guidance::PathFollower;
use vehicle_emulator::kinematic::KinematicVehicle;

const START: [f64; 3] = [1000.0, 1000.0, 50.0];
const GOAL: [f64; 3] = [4000.0, 1000.0, 50.0];
/// The obstacle crosses the goal at this time (the straight flight takes 1000 s).
const CROSSING_S: f64 = 1000.0;
const OBSTACLE_SPEED: f64 = 0.25;
const OBSTACLE_RADIUS: f64 = 150.0;

/// The paper mission without current and with a narrow window (±200 m, ±450 m at the widest
/// attempt), so that no detour inside it takes long enough for the obstacle to pass.
fn mission() -> Mission {
    let mut m = Mission::paper().unwrap();
    m.current.mean_mps = [0.0; 3];
    m.path_planner.window_half_width_m = 200.0;
    m
}

fn drifting_over_goal(kind: ObstacleKind) -> ObstacleEstimate {
    ObstacleEstimate {
        id: 7,
        kind,
        sensed: true,
        position: [GOAL[0], GOAL[1] - OBSTACLE_SPEED * CROSSING_S, GOAL[2]],
        velocity: [0.0, OBSTACLE_SPEED, 0.0],
        radius: OBSTACLE_RADIUS,
        sigma_m: 0.0,
        sigma_growth: 0.0,
        observed_at_s: 0.0,
        window_s: shared_types::domain::ALWAYS,
    }
}

fn request(o: ObstacleEstimate) -> PathRequest {
    PathRequest {
        from: 1,
        to: 2,
        start: START,
        end: GOAL,
        depart_time_s: 0.0,
        obstacles: vec![o],
        keys: [1, 0, 0],
        hold_budget_s: f64::INFINITY,
        warm_start: None,
    }
}

#[test]
fn a_moving_obstacle_over_the_goal_is_waited_out_on_a_loiter() {
    let m = mission();
    let planner = PathPlanner::new(&m);
    let req = request(drifting_over_goal(ObstacleKind::Moving));
    let out = planner.plan(&req);
    let p = &out.plan;
    assert!(p.feasible, "violation {}", p.violation);
    let lap = std::f64::consts::TAU * 50.0 / m.vehicle.speed_mps;
    assert!(
        p.hold_s > 0.95 * lap,
        "hold {} s, one lap ≈ {lap} s",
        p.hold_s
    );
    // The hold is counted in the path time, and the samples span exactly that time.
    let first = p.samples[0];
    let last = p.samples[p.samples.len() - 1];
    assert_eq!(first.1, START);
    assert!(dist(last.1, GOAL) < 1e-6);
    assert!((last.0 - first.0 - p.t_path_s).abs() < 1e-6 * p.t_path_s);
    assert!(p.t_path_s > p.hold_s + 0.999 * out.t_straight);
    // The loiter stays behind the start and within one diameter of it.
    let leave = p
        .samples
        .iter()
        .position(|s| s.0 >= p.hold_s - 1e-9)
        .unwrap();
    assert!(
        p.samples[..=leave]
            .iter()
            .all(|(_, q)| q[0] <= START[0] + 1e-6 && dist(*q, START) <= 100.0 + 1e-6)
    );
    let planned = planner.planned_obstacles(&req.obstacles);
    let check = dense_check_plan(p, &out.spline, planner.speed(), planner.current(), &planned);
    assert!(check.collision_free, "{check:?}");
    // Reproducible: the same request, the same hold and samples.
    let again = planner.plan(&req);
    assert_eq!(again.plan.hold_s, p.hold_s);
    assert_eq!(again.plan.samples, p.samples);
}

#[test]
fn a_static_obstacle_over_the_goal_is_not_waited_for() {
    // Waiting cannot clear a static obstacle: no hold, the path is flagged infeasible.
    let planner = PathPlanner::new(&mission());
    let mut o = drifting_over_goal(ObstacleKind::Static);
    o.position = GOAL;
    let out = planner.plan(&request(o));
    assert_eq!(out.plan.hold_s, 0.0);
    assert!(!out.plan.feasible);
}

#[test]
fn the_vehicle_flies_the_loiter_and_arrives_on_time_and_clear() {
    let m = mission();
    let planner = PathPlanner::new(&m);
    let req = request(drifting_over_goal(ObstacleKind::Moving));
    let out = planner.plan(&req);
    assert!(out.plan.hold_s > 0.0);
    let points = out.plan.samples.iter().map(|s| s.1).collect();
    let hold_end = out
        .plan
        .samples
        .iter()
        .position(|s| s.0 >= out.plan.hold_s - 1e-9)
        .unwrap();
    let mut follower =
        PathFollower::new(points, 30.0, m.simulation.acceptance_radius_m).with_hold(hold_end);
    let v = &m.vehicle;
    // Arriving at the start along the edge's direction, as from a previous edge.
    let mut vehicle = KinematicVehicle::new(
        START,
        0.0,
        v.speed_mps,
        v.min_turn_radius_m,
        v.max_pitch_deg.to_radians(),
    );
    let dt = 0.5;
    let obstacle = drifting_over_goal(ObstacleKind::Moving);
    let mut min_clearance = f64::INFINITY;
    let mut arrived_at = None;
    let mut farthest_back: f64 = 0.0;
    for k in 0..20_000 {
        let t = k as f64 * dt;
        let g = follower.update(vehicle.position, v.speed_mps, [0.0; 3]);
        if g.arrived {
            arrived_at = Some(t);
            break;
        }
        vehicle.step(&g.command, [0.0; 3], dt);
        let c = [
            obstacle.position[0],
            obstacle.position[1] + OBSTACLE_SPEED * (t + dt),
            obstacle.position[2],
        ];
        min_clearance = min_clearance.min(dist(vehicle.position, c) - OBSTACLE_RADIUS);
        farthest_back = farthest_back.max(START[0] - vehicle.position[0]);
    }
    let arrived_at = arrived_at.expect("the vehicle arrives");
    // It really loitered (went round behind the start) ...
    assert!(
        farthest_back > 80.0,
        "farthest behind the start {farthest_back} m"
    );
    // ... arrived when planned (measured 0.4 % early: the acceptance radius and the loiter's
    // slight inward cut) ...
    let planned = out.plan.t_path_s;
    assert!(
        (arrived_at - planned).abs() < 0.01 * planned,
        "arrived at {arrived_at} s, planned {planned} s"
    );
    // ... and never touched the obstacle.
    assert!(min_clearance > 0.0, "min clearance {min_clearance} m");
}

#[test]
fn no_hold_longer_than_the_mission_can_afford() {
    let planner = PathPlanner::new(&mission());
    let mut req = request(drifting_over_goal(ObstacleKind::Moving));
    let free = planner.plan(&req);
    assert!(free.plan.hold_s > 0.0);
    // Budget just short of the hold found without a limit: a shorter hold that fits the
    // budget, or none that clears — and then the path is flagged for the router, never a
    // clear hold over the budget.
    req.hold_budget_s = free.plan.t_path_s - 1.0;
    let capped = planner.plan(&req);
    let lap = std::f64::consts::TAU * 50.0 / mission().vehicle.speed_mps;
    if capped.plan.feasible {
        assert!(capped.plan.hold_s < free.plan.hold_s, "{:?}", capped.plan);
        assert!(
            capped.plan.t_path_s <= req.hold_budget_s,
            "{:?}",
            capped.plan
        );
    } else if capped.plan.hold_s > 0.0 {
        // A wait on the loiter (still blocked after it) fits the budget too, or is one lap.
        assert!(
            capped.plan.hold_s + capped.t_straight <= req.hold_budget_s
                || (capped.plan.hold_s - lap).abs() < 0.01 * lap,
            "{:?}",
            capped.plan
        );
    }
    // Budget below any hold: flagged for the router; if the vehicle has to fly it, it waits
    // one lap rather than fly into the obstacle (the overrun makes the emulator ask for a
    // route from where it is).
    req.hold_budget_s = free.t_straight + 60.0;
    let none = planner.plan(&req);
    assert!(!none.plan.feasible);
    assert!(
        (none.plan.hold_s - lap).abs() < 0.01 * lap,
        "{}",
        none.plan.hold_s
    );
}

#[test]
fn an_edge_too_steep_for_the_pitch_limit_is_climbed_on_a_helix_first() {
    // A window of ±5 m (±11 m at the widest attempt): no room to lengthen the curve in it.
    let mut m = mission();
    m.path_planner.window_half_width_m = 5.0;
    let planner = PathPlanner::new(&m);
    let max_pitch = m.vehicle.max_pitch_deg.to_radians();
    // 40 m across, 30 m up: 37° straight, beyond the 25° limit.
    let req = PathRequest {
        from: 1,
        to: 2,
        start: [500.0, 500.0, 60.0],
        end: [540.0, 500.0, 30.0],
        depart_time_s: 0.0,
        obstacles: vec![],
        keys: [1, 0, 0],
        hold_budget_s: f64::INFINITY,
        warm_start: None,
    };
    assert!((30.0f64 / 40.0).atan() > max_pitch);
    let out = planner.plan(&req);
    let p = &out.plan;
    assert!(p.feasible, "{p:?}");
    assert!(p.hold_s > 0.0);
    // Every chord of the published samples within the pitch limit.
    for w in p.samples.windows(2) {
        let d = [
            w[1].1[0] - w[0].1[0],
            w[1].1[1] - w[0].1[1],
            w[1].1[2] - w[0].1[2],
        ];
        let pitch = d[2].abs().atan2(d[0].hypot(d[1]));
        assert!(
            pitch <= max_pitch + 1e-6,
            "chord pitch {}°",
            pitch.to_degrees()
        );
    }
    // The kinematic vehicle (pitch-limited) flies it and arrives at the goal's depth.
    let hold_end = p
        .samples
        .iter()
        .position(|s| s.0 >= p.hold_s - 1e-9)
        .unwrap();
    let points = p.samples.iter().map(|s| s.1).collect();
    let mut follower =
        PathFollower::new(points, 30.0, m.simulation.acceptance_radius_m).with_hold(hold_end);
    let v = &m.vehicle;
    let mut vehicle =
        KinematicVehicle::new(req.start, 0.0, v.speed_mps, v.min_turn_radius_m, max_pitch);
    let dt = 0.5;
    let arrived_at = (0..4000)
        .find(|_| {
            let g = follower.update(vehicle.position, v.speed_mps, [0.0; 3]);
            if !g.arrived {
                vehicle.step(&g.command, [0.0; 3], dt);
            }
            g.arrived
        })
        .map(|k| k as f64 * dt)
        .expect("arrives");
    assert!(
        (vehicle.position[2] - req.end[2]).abs() < m.simulation.acceptance_radius_m,
        "depth {}",
        vehicle.position[2]
    );
    assert!(
        (arrived_at - p.t_path_s).abs() < 0.05 * p.t_path_s,
        "arrived at {arrived_at} s, planned {} s",
        p.t_path_s
    );
}
