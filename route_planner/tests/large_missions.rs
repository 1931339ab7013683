//! Missions beyond the subset DP (more than 16 tasks, more than 64 waypoints): the default
//! solver's routes are valid by the independent check, at least 0.98 of an independent
//! reference heuristic's weight, never worse than the PSO where that runs, the same for the
//! same seed; the task graph's distances are the shortest paths of the waypoint graph.

mod common;

use rand::RngExt;
use route_planner::feasibility::{Forbidden, violations};
use route_planner::graph::{RouteGraph, ShortestTimes};
use route_planner::task_tour::TaskMetric;
use route_planner::{RoutePlanner, RouteRequest};
use shared_types::mission::{EdgeSpec, Mission, RouteSolver};
use shared_types::motion::straight_time;
use shared_types::rng::{Stream, stream};
use shared_types::scenario::Scenario;

fn mission(waypoints: u32, tasks: u32, side_m: f64, t_available_s: f64, seed: u64) -> Mission {
    common::generated_mission(waypoints, tasks, side_m, t_available_s, seed)
}

/// The reference: a sequential greedy written against the scenario's geometry alone. From
/// where the vehicle is, fly to the task (and direction) with the most weight per second of
/// getting there and flying it, among those after which the destination is still reachable
/// in time, never entering a waypoint twice; then home.
fn reference_weight(m: &Mission, s: &Scenario) -> f64 {
    let tf = 1.0 + m.replan.path_time_allowance;
    let c = m.current.mean_mps;
    let pos = |id: u32| s.waypoint(id).unwrap().pos();
    let t = |a: u32, b: u32| straight_time(s.speed_mps, c, pos(a), pos(b)) * tf;
    let mut used = std::collections::BTreeSet::from([s.start]);
    let (mut at, mut clock, mut weight) = (s.start, 0.0, 0.0);
    let mut left: Vec<_> = s.tasks.clone();
    loop {
        let mut best: Option<(f64, usize, u32, u32)> = None;
        for (i, task) in left.iter().enumerate() {
            for (en, ex) in [(task.from, task.to), (task.to, task.from)] {
                if (en != at && used.contains(&en)) || used.contains(&ex) || ex == s.destination {
                    continue;
                }
                let spend = t(at, en) + t(en, ex);
                if clock + spend + t(ex, s.destination) > s.t_available_s {
                    continue;
                }
                let ratio = task.weight / spend;
                if best.is_none_or(|b| ratio > b.0) {
                    best = Some((ratio, i, en, ex));
                }
            }
        }
        let Some((_, i, en, ex)) = best else {
            return weight;
        };
        clock += t(at, en) + t(en, ex);
        weight += left[i].weight;
        used.insert(en);
        used.insert(ex);
        at = ex;
        left.remove(i);
    }
}

fn plan_and_check(m: &Mission, s: &Scenario, solver: RouteSolver) -> (f64, Vec<u32>) {
    let p = RoutePlanner::new(m, s);
    let out = p
        .plan(&RouteRequest::mission_start(s), solver)
        .expect("a plan");
    let plan = &out.plan;
    let v = violations(
        s,
        &plan.waypoints,
        s.start,
        s.destination,
        s.t_available_s,
        1.0 + m.replan.path_time_allowance,
        m.current.mean_mps,
        &Forbidden::default(),
    );
    assert!(v.is_empty(), "{}: violates {v:?}", m.name);
    assert!(plan.feasible, "{}: flagged infeasible", m.name);
    // The weight the route really collects, counted on the scenario.
    let collected: f64 = plan
        .waypoints
        .windows(2)
        .map(|p| s.task_weight(p[0], p[1]))
        .sum();
    assert!((collected - plan.weight).abs() < 1e-9, "reported weight");
    (plan.weight, plan.waypoints.clone())
}

#[test]
fn forty_waypoints_and_twenty_tasks_get_at_least_the_pso_and_the_reference() {
    for seed in [11, 12, 13] {
        let m = mission(40, 20, 10_000.0, 12_000.0, seed);
        let s = Scenario::generate(&m).unwrap();
        let (w, _) = plan_and_check(&m, &s, RouteSolver::Exact);
        let (pso, _) = plan_and_check(&m, &s, RouteSolver::Pso);
        let reference = reference_weight(&m, &s);
        assert!(reference > 0.0, "seed {seed}: the reference flies a task");
        assert!(w >= pso - 1e-9, "seed {seed}: {w} below the PSO's {pso}");
        assert!(
            w >= 0.98 * reference,
            "seed {seed}: {w} below 0.98 x {reference}"
        );
    }
}

#[test]
fn three_hundred_and_a_thousand_waypoints_get_valid_routes_above_the_reference() {
    for (n, tasks, side, t, seed) in [
        (300, 60, 30_000.0, 60_000.0, 21),
        (300, 60, 30_000.0, 60_000.0, 22),
        (1000, 200, 40_000.0, 100_000.0, 23),
    ] {
        let m = mission(n, tasks, side, t, seed);
        let s = Scenario::generate(&m).unwrap();
        let (w, route) = plan_and_check(&m, &s, RouteSolver::Exact);
        let reference = reference_weight(&m, &s);
        assert!(
            reference > 0.0,
            "{n}/{tasks} seed {seed}: the reference flies a task"
        );
        assert!(
            w >= 0.98 * reference,
            "{n}/{tasks} seed {seed}: {w} below 0.98 x {reference}"
        );
        // The same seed, the same route.
        assert_eq!(plan_and_check(&m, &s, RouteSolver::Exact).1, route);
    }
}

#[test]
fn task_graph_distances_are_the_waypoint_graphs_shortest_paths() {
    // A sparse random graph (many task ends not joined by one edge) and the complete one.
    for density in [0.08, 1.0] {
        for seed in 1..=4u64 {
            let mut m = mission(60, 12, 10_000.0, 40_000.0, seed);
            m.graph.edges = if density < 1.0 {
                EdgeSpec::Random { density }
            } else {
                EdgeSpec::Complete
            };
            let Ok(s) = Scenario::generate(&m) else {
                continue;
            };
            let tf = 1.0 + m.replan.path_time_allowance;
            let mut g = RouteGraph::from_scenario(&s, tf, m.current.mean_mps);
            // Lengthen a few edges, as a planned path slower than expected does.
            let mut rng = stream(seed, Stream::Bench, &[]);
            for e in s.edges.iter().take(40) {
                if rng.random::<f64>() < 0.5 {
                    let (a, b) = ((e.from - 1) as usize, (e.to - 1) as usize);
                    g.lengthen(a, b, 3.0 * g.time(a, b));
                }
            }
            let ap = g.all_pairs();
            let mut keys = vec![0, s.waypoints.len() - 1];
            keys.extend(g.tasks().iter().flat_map(|&(a, b, _)| [a, b]));
            let metric = TaskMetric::new(&g, &keys);
            for &a in &keys {
                for &b in &keys {
                    let (want, got) = (ap.time(a, b), metric.time(a, b));
                    assert!(
                        (want - got).abs() <= 1e-9 * want.max(1.0) || want == got,
                        "density {density} seed {seed}: {a}->{b} {got} vs Floyd-Warshall {want}"
                    );
                    if a == b || !want.is_finite() {
                        continue;
                    }
                    // The waypoints between them make a path of exactly that time.
                    let mut path = vec![a];
                    path.extend_from_slice(metric.interior(a, b));
                    path.push(b);
                    let (time, _) = g.evaluate(&path).expect("a path on existing edges");
                    assert!((time - want).abs() <= 1e-9 * want.max(1.0));
                }
            }
        }
    }
}

#[test]
fn a_sparse_large_graph_is_planned_through_detours() {
    // 120 waypoints with 6 % of the pairs as edges: connections between task ends are
    // multi-edge paths, which must keep the route simple.
    let mut flown = 0;
    for seed in 1..=3 {
        let mut m = mission(120, 24, 20_000.0, 60_000.0, seed);
        m.graph.edges = EdgeSpec::Random { density: 0.06 };
        let Ok(s) = Scenario::generate(&m) else {
            continue;
        };
        let (w, route) = plan_and_check(&m, &s, RouteSolver::Exact);
        let reference = reference_weight_on_edges(&m, &s);
        assert!(w >= 0.98 * reference, "seed {seed}: {w} vs {reference}");
        flown += usize::from(w > 0.0 && route.len() > 2);
    }
    assert!(flown > 0, "some mission flew tasks");
}

/// The reference on a graph that is not complete: the same greedy, moving only along
/// existing edges by Dijkstra (waypoints used once).
fn reference_weight_on_edges(m: &Mission, s: &Scenario) -> f64 {
    let tf = 1.0 + m.replan.path_time_allowance;
    let c = m.current.mean_mps;
    let n = s.waypoints.len();
    let t = |a: u32, b: u32| s.ground_time(a, b, c).unwrap() * tf;
    let dijkstra = |from: u32, used: &[bool]| -> Vec<f64> {
        let mut d = vec![f64::INFINITY; n + 1];
        let mut done = vec![false; n + 1];
        d[from as usize] = 0.0;
        loop {
            let u = (1..=n)
                .filter(|&i| !done[i] && d[i].is_finite())
                .min_by(|&a, &b| d[a].total_cmp(&d[b]));
            let Some(u) = u else { return d };
            done[u] = true;
            if used[u] && u != from as usize {
                continue;
            }
            for e in &s.edges {
                let (a, b) = (e.from as usize, e.to as usize);
                let v = if a == u {
                    b
                } else if b == u {
                    a
                } else {
                    continue;
                };
                let nd = d[u] + t(u as u32, v as u32);
                if nd < d[v] {
                    d[v] = nd;
                }
            }
        }
    };
    // Only tasks whose ends join directly to where the vehicle is count here: the
    // reference stays simple (a lower bound on what a planner can do).
    let mut used = vec![false; n + 1];
    used[s.start as usize] = true;
    let (mut at, mut clock, mut weight) = (s.start, 0.0, 0.0);
    let mut left = s.tasks.clone();
    loop {
        let mut best: Option<(f64, usize, u32, u32)> = None;
        for (i, task) in left.iter().enumerate() {
            for (en, ex) in [(task.from, task.to), (task.to, task.from)] {
                if en != at && s.edge(at, en).is_none() {
                    continue;
                }
                if (en != at && used[en as usize]) || used[ex as usize] {
                    continue;
                }
                let reach = if en == at { 0.0 } else { t(at, en) };
                let spend = reach + t(en, ex);
                let mut u2 = used.clone();
                u2[en as usize] = true;
                let home = dijkstra(ex, &u2)[s.destination as usize];
                if ex == s.destination || clock + spend + home > s.t_available_s {
                    continue;
                }
                let ratio = task.weight / spend;
                if best.is_none_or(|b| ratio > b.0) {
                    best = Some((ratio, i, en, ex));
                }
            }
        }
        let Some((_, i, en, ex)) = best else {
            return weight;
        };
        clock += if en == at { 0.0 } else { t(at, en) } + t(en, ex);
        weight += left[i].weight;
        used[en as usize] = true;
        used[ex as usize] = true;
        at = ex;
        left.remove(i);
    }
}
