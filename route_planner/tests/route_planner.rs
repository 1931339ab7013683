//! Route planner properties: every decode is feasible, the exact solver equals brute force,
//! re-planning removes what it must, results are reproducible.

use rand::RngExt;
use route_planner::decode::{DecodeScratch, Decoder};
use route_planner::exact::{ExactLimits, exact_route};
use route_planner::feasibility::violations;
use route_planner::graph::{RouteGraph, Wp};
use route_planner::local_search::encode_route;
use route_planner::{RoutePlanner, RouteRequest};
use shared_types::domain::RoutePlan;
use shared_types::mission::{Mission, RouteSolver, TaskSpec};
use shared_types::motion::straight_time;
use shared_types::rng::{Rng, Stream, stream};
use shared_types::scenario::Scenario;

/// Random Euclidean graph on `n` points; each pair present with probability `density`;
/// `tasks` random task edges with integer weights 1..=9.
fn random_graph(
    rng: &mut Rng,
    n: usize,
    density: f64,
    tasks: usize,
) -> (RouteGraph, Vec<[f64; 2]>) {
    let pts: Vec<[f64; 2]> = (0..n)
        .map(|_| [rng.random::<f64>() * 1000.0, rng.random::<f64>() * 1000.0])
        .collect();
    let mut edges = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            if rng.random::<f64>() < density {
                let d = ((pts[a][0] - pts[b][0]).powi(2) + (pts[a][1] - pts[b][1]).powi(2)).sqrt();
                edges.push((a, b, d, 0.0));
            }
        }
    }
    let mut idx: Vec<usize> = (0..edges.len()).collect();
    for i in 0..idx.len() {
        let j = rng.random_range(i..idx.len());
        idx.swap(i, j);
    }
    for &i in idx.iter().take(tasks) {
        edges[i].3 = f64::from(rng.random_range(1..=9u32));
    }
    (RouteGraph::from_edges(n, &edges), pts)
}

/// All five criteria, checked directly on the graph.
fn assert_feasible(g: &RouteGraph, route: &[Wp], s: Wp, d: Wp, t: f64) {
    assert_eq!(route.first(), Some(&s), "[1] start");
    assert_eq!(route.last(), Some(&d), "[1] end");
    let mut seen = std::collections::BTreeSet::new();
    for w in route {
        assert!(seen.insert(*w), "[3] waypoint {w} twice in {route:?}");
        assert!(*w == s || !g.is_excluded(*w), "excluded waypoint {w}");
    }
    let mut edges = std::collections::BTreeSet::new();
    for p in route.windows(2) {
        assert!(g.has_edge(p[0], p[1]), "[2] missing edge {p:?}");
        assert!(
            edges.insert((p[0].min(p[1]), p[0].max(p[1]))),
            "[4] edge twice"
        );
    }
    let (time, _) = g.evaluate(route).unwrap();
    assert!(time <= t + 1e-6, "[5] {time} > {t}");
}

#[test]
fn every_decoded_route_is_feasible_on_random_graphs_and_priorities() {
    let mut rng = stream(11, Stream::Bench, &[]);
    let mut decoded = 0;
    for case in 0..300 {
        let n = rng.random_range(4..=20);
        let density = if case % 3 == 0 {
            1.0
        } else {
            rng.random_range(0.25..0.9)
        };
        let (g, _) = random_graph(&mut rng, n, density, n / 2);
        let (s, d) = (0, n - 1);
        let quickest = g.shortest_to(d)[s];
        if !quickest.is_finite() {
            continue;
        }
        let t = quickest * rng.random_range(1.0..4.0);
        let dec = Decoder::new(&g, s, d, t);
        // One scratch reused over every particle, as the swarm does: nothing of one decoding
        // leaks into the next.
        let mut scratch = DecodeScratch::default();
        for _ in 0..20 {
            let p: Vec<f64> = (0..n).map(|_| rng.random_range(-100.0..100.0)).collect();
            let r = dec
                .decode(&p)
                .expect("a feasible route exists, so decoding must find one");
            assert_feasible(&g, &r.route, s, d, t);
            let reused = dec.decode_with(&p, &mut scratch);
            assert_eq!(reused, Some((r.time, r.weight)));
            assert_eq!(scratch.route(), r.route.as_slice());
            decoded += 1;
        }
        // The focused decoder (memetic mode) too, on complete graphs.
        if density == 1.0 {
            let dec = Decoder::new(&g, s, d, t).focus_on_tasks(true);
            let p: Vec<f64> = (0..n).map(|_| rng.random_range(-100.0..100.0)).collect();
            let r = dec.decode(&p).unwrap();
            assert_feasible(&g, &r.route, s, d, t);
        }
    }
    assert!(decoded > 3000, "{decoded}");
}

/// Brute force: every simple path from s to d within t, maximum weight.
fn brute_force(g: &RouteGraph, s: Wp, d: Wp, t: f64) -> f64 {
    #[allow(clippy::too_many_arguments)]
    fn go(
        g: &RouteGraph,
        u: Wp,
        d: Wp,
        t: f64,
        time: f64,
        w: f64,
        seen: &mut Vec<bool>,
        best: &mut f64,
    ) {
        if u == d {
            *best = best.max(w);
            return;
        }
        for &v in g.neighbours(u) {
            let nt = time + g.time(u, v);
            if !seen[v] && nt <= t + 1e-6 {
                seen[v] = true;
                go(g, v, d, t, nt, w + g.weight(u, v), seen, best);
                seen[v] = false;
            }
        }
    }
    let mut seen = vec![false; g.len()];
    seen[s] = true;
    let mut best = f64::NEG_INFINITY;
    go(g, s, d, t, 0.0, 0.0, &mut seen, &mut best);
    best
}

#[test]
fn exact_solver_equals_brute_force_on_small_graphs() {
    let mut rng = stream(12, Stream::Bench, &[]);
    let mut compared = 0;
    let mut proven_complete = 0;
    for case in 0..400 {
        let n = rng.random_range(4..=9);
        let complete = case % 2 == 0;
        let density = if complete {
            1.0
        } else {
            rng.random_range(0.4..0.9)
        };
        let tasks = rng.random_range(1..=n);
        let (g, _) = random_graph(&mut rng, n, density, tasks);
        let (s, d) = (0, n - 1);
        let quickest = g.shortest_to(d)[s];
        if !quickest.is_finite() {
            continue;
        }
        let t = quickest * rng.random_range(1.0..3.5);
        let truth = brute_force(&g, s, d, t);
        let out = exact_route(&g, s, d, t, ExactLimits::default()).expect("feasible instance");
        assert_feasible(&g, &out.best.route, s, d, t);
        assert!(out.upper_bound + 1e-9 >= truth, "bound below the optimum");
        if out.proven {
            assert!(
                (out.best.weight - truth).abs() < 1e-9,
                "case {case}: exact {} vs brute force {truth} (route {:?})",
                out.best.weight,
                out.best.route
            );
        } else {
            assert!(out.best.weight <= truth + 1e-9);
        }
        if complete {
            assert!(out.proven, "complete Euclidean graphs are always proven");
            proven_complete += 1;
        }
        compared += 1;
    }
    assert!(compared > 300 && proven_complete > 150);
}

#[test]
fn encoded_routes_decode_back_to_themselves() {
    let mut rng = stream(13, Stream::Bench, &[]);
    for _ in 0..200 {
        let n = rng.random_range(5..=15);
        let (g, _) = random_graph(&mut rng, n, 1.0, n / 2);
        let t = g.shortest_to(n - 1)[0] * 3.0;
        let out = exact_route(&g, 0, n - 1, t, ExactLimits::default()).unwrap();
        let p = encode_route(&out.best.route, n, 100.0);
        let back = Decoder::new(&g, 0, n - 1, t).decode(&p).unwrap();
        assert_eq!(back.route, out.best.route);
    }
}

fn small_mission(seed: u64) -> (Mission, Scenario) {
    let mut m = Mission::paper().unwrap().with_seed(Some(seed));
    m.graph.waypoints = shared_types::mission::WaypointsSpec::Count(9);
    m.graph.destination = 9;
    m.tasks = TaskSpec::Random {
        count: 5,
        weight_min: 1,
        weight_max: 9,
    };
    m.budget.t_available_s = 6000.0;
    let s = Scenario::generate(&m).unwrap();
    (m, s)
}

#[test]
fn pso_matches_exact_on_small_missions_and_is_always_feasible() {
    for seed in 1..=20 {
        let (m, s) = small_mission(seed);
        let p = RoutePlanner::new(&m, &s);
        let req = RouteRequest {
            from: 1,
            t_available_s: 6000.0,
            visited: vec![1],
            route_version: 1,
            ..Default::default()
        };
        let pso = p.plan(&req, RouteSolver::Pso).unwrap();
        let exact = p.plan(&req, RouteSolver::Exact).unwrap();
        assert!(pso.plan.feasible && exact.plan.feasible);
        assert_eq!(exact.proven, Some(true));
        assert!(pso.plan.weight <= exact.plan.weight + 1e-9);
        assert_eq!(pso.plan.weight, exact.plan.weight, "seed {seed}");
        // Every iteration, or stopped after `stall_iterations` without a better route.
        let (h, stall) = (&pso.history, m.route_planner.stall_iterations as usize);
        assert!(h.len() <= m.route_planner.iterations as usize + 1);
        if h.len() < m.route_planner.iterations as usize + 1 {
            assert_eq!(h[h.len() - 1 - stall], h[h.len() - 1], "seed {seed}");
        }
        assert!(h.windows(2).all(|w| w[1] <= w[0]), "gbest never worsens");
    }
}

#[test]
fn paper_pso_without_memetic_step_is_feasible_but_weaker_or_equal() {
    let (mut m, s) = small_mission(3);
    m.route_planner.memetic = false;
    let p = RoutePlanner::new(&m, &s);
    let req = RouteRequest {
        from: 1,
        t_available_s: 6000.0,
        visited: vec![1],
        route_version: 1,
        ..Default::default()
    };
    let pso = p.plan(&req, RouteSolver::Pso).unwrap();
    let exact = p.plan(&req, RouteSolver::Exact).unwrap();
    assert!(pso.plan.feasible);
    assert!(pso.plan.weight <= exact.plan.weight + 1e-9);
}

#[test]
fn replanning_removes_visited_edges_waypoints_and_collected_tasks() {
    let m = Mission::paper().unwrap();
    let s = Scenario::generate(&m).unwrap();
    let p = RoutePlanner::new(&m, &s);
    let first = p
        .plan(
            &RouteRequest {
                from: 1,
                t_available_s: 9000.0,
                visited: vec![1],
                route_version: 1,
                ..Default::default()
            },
            RouteSolver::Exact,
        )
        .unwrap();
    let r = &first.plan.waypoints;
    // Drive the first two edges, then re-plan from the third waypoint.
    let visited: Vec<u32> = r[..3].to_vec();
    let here = r[2];
    let spent: f64 = first.plan.edge_expected_s[..2].iter().sum();
    let collected: Vec<(u32, u32)> = visited
        .windows(2)
        .filter(|w| s.task_weight(w[0], w[1]) > 0.0)
        .map(|w| (w[0].min(w[1]), w[0].max(w[1])))
        .collect();
    let req = RouteRequest {
        from: here,
        t_available_s: 9000.0 - spent,
        visited: visited.clone(),
        collected: collected.clone(),
        route_version: 2,
        ..Default::default()
    };
    let g = p.graph_for(&req).unwrap();
    for w in visited.windows(2) {
        assert!(
            !g.has_edge((w[0] - 1) as usize, (w[1] - 1) as usize),
            "visited edge removed"
        );
    }
    for &(a, b) in &collected {
        assert_eq!(
            g.weight((a - 1) as usize, (b - 1) as usize),
            0.0,
            "collected task worth 0"
        );
    }
    for solver in [RouteSolver::Pso, RouteSolver::Exact] {
        let again = p.plan(&req, solver).unwrap();
        assert!(again.plan.feasible);
        assert_eq!(again.plan.waypoints[0], here);
        for w in &again.plan.waypoints[1..] {
            assert!(!visited.contains(w), "{solver:?} revisits {w}");
        }
        let v = violations(
            &s,
            &again.plan.waypoints,
            here,
            s.destination,
            req.t_available_s,
            p.time_factor(),
            p.current(),
            &p.forbidden(&req),
        );
        assert!(v.is_empty(), "{v:?}");
        // Weight counts only tasks not yet collected.
        let fresh: f64 = again
            .plan
            .waypoints
            .windows(2)
            .map(|w| {
                let key = (w[0].min(w[1]), w[0].max(w[1]));
                if collected.contains(&key) {
                    0.0
                } else {
                    s.task_weight(w[0], w[1])
                }
            })
            .sum();
        assert_eq!(again.plan.weight, fresh);
    }
}

#[test]
fn a_call_is_reproducible_and_seeded_by_route_version() {
    let m = Mission::paper().unwrap();
    let s = Scenario::generate(&m).unwrap();
    let p = RoutePlanner::new(&m, &s);
    let req = |v| RouteRequest {
        from: 1,
        t_available_s: 9000.0,
        visited: vec![1],
        route_version: v,
        ..Default::default()
    };
    let a = p.plan(&req(1), RouteSolver::Pso).unwrap();
    let b = p.plan(&req(1), RouteSolver::Pso).unwrap();
    assert_eq!(a.plan.waypoints, b.plan.waypoints);
    assert_eq!(a.history, b.history);
    // Without the memetic step (which often reaches the optimum at once, flattening the
    // history) the swarm's trajectory shows that another version draws another stream.
    let mut cfg = p.config().clone();
    cfg.memetic = false;
    let pure = p.clone().with_config(cfg);
    let x = pure.plan(&req(1), RouteSolver::Pso).unwrap();
    let y = pure.plan(&req(1), RouteSolver::Pso).unwrap();
    let z = pure.plan(&req(2), RouteSolver::Pso).unwrap();
    assert_eq!(x.history, y.history);
    assert_ne!(x.history, z.history, "another version draws another stream");
}

#[test]
fn impossible_budget_returns_the_quickest_route_flagged_infeasible() {
    let m = Mission::paper().unwrap();
    let s = Scenario::generate(&m).unwrap();
    let p = RoutePlanner::new(&m, &s);
    let req = RouteRequest {
        from: 1,
        t_available_s: 10.0,
        visited: vec![1],
        route_version: 1,
        ..Default::default()
    };
    for solver in [RouteSolver::Pso, RouteSolver::Exact] {
        let out = p.plan(&req, solver).unwrap();
        assert!(!out.plan.feasible);
        assert_eq!(out.plan.waypoints, vec![1, 30]);
    }
    assert!(
        p.plan(&RouteRequest { from: 99, ..req }, RouteSolver::Pso)
            .is_err()
    );
}

#[test]
fn with_nothing_left_to_collect_the_route_is_the_quickest_way_home() {
    let m = Mission::paper().unwrap();
    let s = Scenario::generate(&m).unwrap();
    let p = RoutePlanner::new(&m, &s);
    // Dijkstra over the edges' expected times, from the destination.
    let n = s.waypoints.len();
    let mut best = vec![f64::INFINITY; n + 1];
    let mut done = vec![false; n + 1];
    best[s.destination as usize] = 0.0;
    while let Some(u) = (1..=n)
        .filter(|&w| !done[w] && best[w].is_finite())
        .min_by(|&a, &b| best[a].total_cmp(&best[b]))
    {
        done[u] = true;
        for e in &s.edges {
            let v = if e.from as usize == u {
                e.to
            } else if e.to as usize == u {
                e.from
            } else {
                continue;
            };
            let t = best[u] + p.expected_time(e.from, e.to).unwrap();
            if t < best[v as usize] {
                best[v as usize] = t;
            }
        }
    }
    let all: Vec<(u32, u32)> = s.tasks.iter().map(|t| (t.from, t.to)).collect();
    for from in [1, 5, 17] {
        let req = RouteRequest {
            from,
            t_available_s: s.t_available_s,
            visited: vec![from],
            collected: all.clone(),
            route_version: 1,
            ..Default::default()
        };
        for solver in [RouteSolver::Pso, RouteSolver::Exact] {
            let out = p.plan(&req, solver).unwrap();
            assert!(out.plan.feasible && out.plan.weight == 0.0);
            let quickest = best[from as usize];
            assert!(
                (out.plan.t_route_s - quickest).abs() < 1e-6 * quickest,
                "from {from}: {} s, the quickest way {quickest} s: {:?}",
                out.plan.t_route_s,
                out.plan.waypoints
            );
        }
    }
    // From mid-edge too: straight home, or straight to a waypoint and the quickest way on.
    let (a, b) = (s.waypoint(1).unwrap().pos(), s.waypoint(5).unwrap().pos());
    let here: [f64; 3] = std::array::from_fn(|i| 0.5 * (a[i] + b[i]));
    let leg = |w: u32| {
        straight_time(s.speed_mps, p.current(), here, s.waypoint(w).unwrap().pos())
            * p.time_factor()
    };
    let quickest = (2..=n as u32)
        .map(|w| leg(w) + best[w as usize])
        .fold(leg(s.destination), f64::min);
    let req = RouteRequest {
        from: 1,
        t_available_s: s.t_available_s,
        visited: vec![1],
        collected: all,
        route_version: 2,
        ..Default::default()
    };
    let out = p
        .plan_from_position(&req, here, RouteSolver::Exact)
        .unwrap();
    assert!(out.plan.feasible);
    assert!(
        (out.plan.t_route_s - quickest).abs() < 1e-6 * quickest,
        "mid-edge: {} s, the quickest way {quickest} s: {:?}",
        out.plan.t_route_s,
        out.plan.waypoints
    );
}

#[test]
fn a_reserve_is_kept_when_a_route_fits_and_given_up_when_none_would() {
    let m = Mission::paper().unwrap();
    let s = Scenario::generate(&m).unwrap();
    let req = RouteRequest {
        from: 1,
        t_available_s: m.budget.t_available_s,
        visited: vec![1],
        route_version: 1,
        ..Default::default()
    };
    let plain = RoutePlanner::new(&m, &s)
        .plan(&req, RouteSolver::Exact)
        .unwrap()
        .plan;
    let mut reserved = m.clone();
    reserved.budget.reserve_s = 1000.0;
    let p = RoutePlanner::new(&reserved, &s);
    for solver in [RouteSolver::Exact, RouteSolver::Pso] {
        let kept = p.plan(&req, solver).unwrap().plan;
        assert!(kept.feasible);
        assert!(
            kept.t_route_s <= m.budget.t_available_s - 1000.0 + 1e-9,
            "{solver:?}: {} s",
            kept.t_route_s
        );
        assert!(kept.weight <= plain.weight);
        assert_eq!(kept.t_available_s, m.budget.t_available_s, "reported as is");
    }
    // The direct edge home takes longer than T_available − reserve: the reserve is given up.
    let direct = plain.t_route_s.min(
        RoutePlanner::new(&m, &s)
            .plan(
                &RouteRequest {
                    t_available_s: 1.0,
                    ..req.clone()
                },
                RouteSolver::Exact,
            )
            .unwrap()
            .plan
            .t_route_s,
    );
    let tight = RouteRequest {
        t_available_s: direct + 500.0,
        ..req
    };
    let out = p.plan(&tight, RouteSolver::Exact).unwrap().plan;
    assert!(out.feasible, "fits T_available without the reserve");
    assert!(out.t_route_s > tight.t_available_s - 1000.0);
}

/// Half-way along the initial route's first edge (and that route).
fn mid_first_edge(m: &Mission, s: &Scenario, p: &RoutePlanner) -> ([f64; 3], Vec<u32>) {
    let first = p
        .plan(
            &RouteRequest {
                from: 1,
                t_available_s: m.budget.t_available_s,
                visited: vec![1],
                route_version: 1,
                ..Default::default()
            },
            RouteSolver::Exact,
        )
        .unwrap();
    let (a, b) = (
        s.waypoint(first.plan.waypoints[0]).unwrap().pos(),
        s.waypoint(first.plan.waypoints[1]).unwrap().pos(),
    );
    let mid = [0, 1, 2].map(|i| (a[i] + b[i]) / 2.0);
    (mid, first.plan.waypoints)
}

/// A mid-edge route from half-way along the first edge with `budget` left.
fn mid_edge_route(
    budget: f64,
) -> (
    Mission,
    Scenario,
    RoutePlanner,
    [f64; 3],
    Vec<u32>,
    RoutePlan,
) {
    let m = Mission::paper().unwrap();
    let s = Scenario::generate(&m).unwrap();
    let p = RoutePlanner::new(&m, &s);
    let (here, first) = mid_first_edge(&m, &s, &p);
    let req = RouteRequest {
        from: 1,
        t_available_s: budget,
        visited: vec![1],
        route_version: 2,
        ..Default::default()
    };
    let out = p
        .plan_from_position(&req, here, RouteSolver::Exact)
        .unwrap();
    (m, s, p, here, first, out.plan)
}

#[test]
fn a_mid_edge_route_starts_here_and_joins_the_graph_at_an_unvisited_waypoint() {
    let (m, s, p, here, first, plan) = mid_edge_route(6000.0);
    let r = &plan;
    assert_eq!(r.waypoints[0], 0, "the virtual start node");
    assert_eq!(*r.waypoints.last().unwrap(), s.destination);
    assert!(!r.waypoints[1..].contains(&1), "waypoint 1 was visited");
    assert!(r.feasible && r.t_route_s <= 6000.0);
    assert_eq!(r.edge_expected_s.len(), r.waypoints.len() - 1);
    let sum: f64 = r.edge_expected_s.iter().sum();
    assert!((sum - r.t_route_s).abs() < 1e-6);
    // The straight first leg takes at least its length over the fastest ground speed.
    let join = s.waypoint(r.waypoints[1]).unwrap().pos();
    let len = (0..3)
        .map(|i| (join[i] - here[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    let c = m.current.mean_mps;
    let fastest = m.vehicle.speed_mps + (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
    assert!(r.edge_expected_s[0] >= len / fastest - 1e-9);
    // Carrying on to the abandoned edge's end is one of the candidates: no worse than it.
    let carry_on = p
        .plan(
            &RouteRequest {
                from: first[1],
                t_available_s: 6000.0
                    - p.time_factor()
                        * straight_time(
                            m.vehicle.speed_mps,
                            c,
                            here,
                            s.waypoint(first[1]).unwrap().pos(),
                        ),
                visited: vec![1, first[1]],
                route_version: 2,
                ..Default::default()
            },
            RouteSolver::Exact,
        )
        .unwrap();
    assert!(r.weight >= carry_on.plan.weight - 1e-9);
}

#[test]
fn a_mid_edge_route_with_no_time_left_goes_straight_home_flagged_infeasible() {
    let (_, s, _, _, _, plan) = mid_edge_route(1.0);
    assert_eq!(plan.waypoints, vec![0, s.destination]);
    assert!(!plan.feasible);
    assert!(plan.t_route_s > 1.0);
}

#[test]
fn a_route_keeps_off_avoided_waypoints_but_never_off_the_destination() {
    let m = Mission::paper().unwrap();
    let s = Scenario::generate(&m).unwrap();
    let p = RoutePlanner::new(&m, &s);
    let (here, first) = mid_first_edge(&m, &s, &p);
    let plain = p
        .plan_from_position(
            &RouteRequest {
                from: 1,
                t_available_s: 6000.0,
                visited: vec![1],
                route_version: 2,
                ..Default::default()
            },
            here,
            RouteSolver::Exact,
        )
        .unwrap()
        .plan;
    // Avoid every waypoint the plain route visits (the edge's end among them), and the
    // destination too: the route joins the graph elsewhere and still ends home.
    assert!(plain.waypoints.len() > 3, "{:?}", plain.waypoints);
    let mut avoid: Vec<u32> = plain.waypoints[1..].to_vec();
    avoid.push(first[1]);
    let req = RouteRequest {
        from: 1,
        t_available_s: 6000.0,
        visited: vec![1],
        route_version: 2,
        avoid: avoid.clone(),
        ..Default::default()
    };
    let r = p
        .plan_from_position(&req, here, RouteSolver::Exact)
        .unwrap()
        .plan;
    assert_eq!(*r.waypoints.last().unwrap(), s.destination);
    for w in &r.waypoints[1..r.waypoints.len() - 1] {
        assert!(!avoid.contains(w), "{:?} visits avoided {w}", r.waypoints);
    }
    assert!(r.feasible && r.t_route_s <= 6000.0);
    // From a waypoint, too: the graph route leaves out what is avoided.
    let from_start = p
        .plan(
            &RouteRequest {
                avoid: avoid.clone(),
                ..RouteRequest::mission_start(&s)
            },
            RouteSolver::Exact,
        )
        .unwrap()
        .plan;
    let inner = &from_start.waypoints[1..from_start.waypoints.len() - 1];
    assert!(inner.iter().all(|w| !avoid.contains(w)), "{inner:?}");
    assert_eq!(*from_start.waypoints.last().unwrap(), s.destination);
}
