//! A fleet's allocation (the team orienteering problem): each task collected at most once,
//! every vehicle's route valid by the independent check within its own budget, the team's
//! weight the optimum of an exhaustive search on small missions, at least one vehicle's
//! alone, within the bound, the same for the same seed.

mod common;

use route_planner::exact::{ExactLimits, exact_route};
use route_planner::feasibility::{Forbidden, violations};
use route_planner::graph::RouteGraph;
use route_planner::task_tour::TourLimits;
use route_planner::team::{TeamLimits, TeamPlan, TeamVehicle, allocate};
use shared_types::mission::Mission;
use shared_types::rng::{Stream, stream};
use shared_types::scenario::Scenario;

fn mission(waypoints: u32, tasks: u32, t_available_s: f64, seed: u64) -> Mission {
    common::generated_mission(waypoints, tasks, 6000.0, t_available_s, seed)
}

fn limits() -> TeamLimits {
    TeamLimits {
        tour: TourLimits {
            kicks: 200,
            work: 2_000_000,
        },
        rounds: 8,
    }
}

fn graph(m: &Mission, s: &Scenario) -> RouteGraph {
    RouteGraph::from_scenario(s, 1.0 + m.replan.path_time_allowance, m.current.mean_mps)
}

fn plan(m: &Mission, s: &Scenario, vehicles: &[TeamVehicle]) -> TeamPlan {
    let mut rng = stream(m.simulation.seed, Stream::Tasks, &[77]);
    allocate(&graph(m, s), vehicles, limits(), &mut rng)
}

/// Every vehicle's route is valid by the independent five-criteria check within its own
/// budget; every task is collected by its owner's route and by no other's count; the team's
/// weight is the scenario's weights of the owned tasks.
fn check(m: &Mission, s: &Scenario, vehicles: &[TeamVehicle], p: &TeamPlan) {
    let g = graph(m, s);
    let tasks = g.tasks();
    assert_eq!(p.owner.len(), tasks.len());
    for (k, (v, r)) in vehicles.iter().zip(&p.routes).enumerate() {
        let r = r
            .as_ref()
            .expect("every vehicle gets home in these missions");
        let ids: Vec<u32> = r.route.iter().map(|&w| w as u32 + 1).collect();
        let bad = violations(
            s,
            &ids,
            v.start as u32 + 1,
            v.dest as u32 + 1,
            v.t_available,
            1.0 + m.replan.path_time_allowance,
            m.current.mean_mps,
            &Forbidden::default(),
        );
        assert!(bad.is_empty(), "vehicle {k}: {bad:?} on {ids:?}");
        // What the route collects for the team: its owned tasks, each flown.
        let owned: f64 = tasks
            .iter()
            .zip(&p.owner)
            .filter(|(_, o)| **o == Some(k))
            .map(|(&(a, b, w), _)| {
                assert!(
                    r.route
                        .windows(2)
                        .any(|e| (e[0], e[1]) == (a, b) || (e[0], e[1]) == (b, a)),
                    "vehicle {k} owns {a}-{b} without flying it"
                );
                w
            })
            .sum();
        assert!(
            (owned - r.weight).abs() < 1e-9,
            "vehicle {k}: {owned} vs {}",
            r.weight
        );
    }
    let owned: f64 = tasks
        .iter()
        .zip(&p.owner)
        .filter(|(_, o)| o.is_some())
        .map(|(t, _)| s.task_weight(t.0 as u32 + 1, t.1 as u32 + 1))
        .sum();
    assert!((owned - p.weight).abs() < 1e-9);
    assert!(p.weight <= p.upper_bound + 1e-9);
}

/// The team optimum by exhaustion: every assignment of the tasks to no one or one of the
/// vehicles, each vehicle's best route over its share proven by the subset DP.
fn optimum(g: &RouteGraph, vehicles: &[TeamVehicle]) -> f64 {
    let tasks = g.tasks();
    let k = vehicles.len() + 1;
    let mut best = 0.0f64;
    for code in 0..k.pow(tasks.len() as u32) {
        let mut share = vec![Vec::new(); vehicles.len()];
        let mut c = code;
        for &(a, b, _) in &tasks {
            let who = c % k;
            c /= k;
            for (v, s) in share.iter_mut().enumerate() {
                if who != v + 1 {
                    s.push((a, b));
                }
            }
        }
        let total: f64 =
            vehicles
                .iter()
                .zip(&share)
                .map(|(v, not_mine)| {
                    let own = g.restricted(&[], &[], not_mine, &[]);
                    exact_route(&own, v.start, v.dest, v.t_available, ExactLimits::default())
                        .map_or(0.0, |o| {
                            assert!(o.proven);
                            o.best.weight
                        })
                })
                .sum();
        best = best.max(total);
    }
    best
}

#[test]
fn two_vehicles_reach_the_exhaustive_optimum_on_small_missions() {
    for seed in [1, 2, 3, 4] {
        let m = mission(12, 6, 3000.0, seed);
        let s = Scenario::generate(&m).unwrap();
        let (start, dest) = (s.start as usize - 1, s.destination as usize - 1);
        let vehicles = [
            TeamVehicle {
                start,
                dest,
                t_available: 3000.0,
            },
            TeamVehicle {
                start: dest,
                dest: start,
                t_available: 2400.0,
            },
        ];
        let p = plan(&m, &s, &vehicles);
        check(&m, &s, &vehicles, &p);
        let best = optimum(&graph(&m, &s), &vehicles);
        assert!(
            (p.weight - best).abs() < 1e-9,
            "seed {seed}: {} vs the optimum {best}",
            p.weight
        );
    }
}

#[test]
fn a_fleet_collects_at_least_one_vehicle_alone_and_each_task_once() {
    for seed in [5, 6, 7] {
        let m = mission(40, 20, 5000.0, seed);
        let s = Scenario::generate(&m).unwrap();
        let (start, dest) = (s.start as usize - 1, s.destination as usize - 1);
        let one = TeamVehicle {
            start,
            dest,
            t_available: 5000.0,
        };
        let alone = plan(&m, &s, &[one]);
        let fleet = [one, one, one];
        let p = plan(&m, &s, &fleet);
        check(&m, &s, &fleet, &p);
        assert!(
            p.weight >= alone.weight - 1e-9,
            "seed {seed}: {} vs {}",
            p.weight,
            alone.weight
        );
        // Three vehicles share what one cannot reach in time: they collect more.
        assert!(p.weight > alone.weight, "seed {seed}: {}", p.weight);
        assert_eq!(p, plan(&m, &s, &fleet), "seed {seed}: not reproducible");
    }
}

/// The reference for the team problem: a parallel greedy written against the scenario's
/// geometry alone (complete graphs). Of every vehicle and every task left (either
/// direction), take the one with the most weight per second of getting there from where that
/// vehicle is and flying it, such that the vehicle still gets home in time, no vehicle
/// entering a waypoint twice; until nothing fits.
fn reference_team_weight(m: &Mission, s: &Scenario, vehicles: &[TeamVehicle]) -> f64 {
    let tf = 1.0 + m.replan.path_time_allowance;
    let c = m.current.mean_mps;
    let pos = |id: u32| s.waypoint(id).unwrap().pos();
    let t =
        |a: u32, b: u32| shared_types::motion::straight_time(s.speed_mps, c, pos(a), pos(b)) * tf;
    struct At {
        at: u32,
        dest: u32,
        clock: f64,
        budget: f64,
        used: std::collections::BTreeSet<u32>,
    }
    let mut fleet: Vec<At> = vehicles
        .iter()
        .map(|v| At {
            at: v.start as u32 + 1,
            dest: v.dest as u32 + 1,
            clock: 0.0,
            budget: v.t_available,
            used: std::collections::BTreeSet::from([v.start as u32 + 1]),
        })
        .collect();
    let mut left = s.tasks.clone();
    let mut weight = 0.0;
    loop {
        let mut best: Option<(f64, usize, usize, u32, u32)> = None;
        for (k, v) in fleet.iter().enumerate() {
            for (i, task) in left.iter().enumerate() {
                for (en, ex) in [(task.from, task.to), (task.to, task.from)] {
                    let entered = en != v.at && v.used.contains(&en);
                    if entered || v.used.contains(&ex) || ex == v.dest {
                        continue;
                    }
                    let spend = t(v.at, en) + t(en, ex);
                    if v.clock + spend + t(ex, v.dest) > v.budget {
                        continue;
                    }
                    let ratio = task.weight / spend;
                    if best.is_none_or(|b| ratio > b.0) {
                        best = Some((ratio, k, i, en, ex));
                    }
                }
            }
        }
        let Some((_, k, i, en, ex)) = best else {
            return weight;
        };
        let v = &mut fleet[k];
        v.clock += t(v.at, en) + t(en, ex);
        v.used.insert(en);
        v.used.insert(ex);
        v.at = ex;
        weight += left.remove(i).weight;
    }
}

#[test]
fn a_fleet_gets_at_least_the_reference_team_greedy() {
    for (waypoints, tasks, budget, seeds) in
        [(40, 20, 5000.0, [5, 6, 7]), (100, 40, 6000.0, [8, 9, 10])]
    {
        for seed in seeds {
            let m = mission(waypoints, tasks, budget, seed);
            let s = Scenario::generate(&m).unwrap();
            let (start, dest) = (s.start as usize - 1, s.destination as usize - 1);
            let fleet = [
                TeamVehicle {
                    start,
                    dest,
                    t_available: budget,
                },
                TeamVehicle {
                    start: dest,
                    dest: start,
                    t_available: 0.8 * budget,
                },
                TeamVehicle {
                    start: 1,
                    dest,
                    t_available: 0.6 * budget,
                },
            ];
            let p = plan(&m, &s, &fleet);
            check(&m, &s, &fleet, &p);
            let reference = reference_team_weight(&m, &s, &fleet);
            assert!(
                p.weight >= 0.98 * reference,
                "{waypoints}/{tasks} seed {seed}: {} vs the reference {reference}",
                p.weight
            );
        }
    }
}
