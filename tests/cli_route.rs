//! `plan-route` and `bench route` through the binary: JSON contracts.

mod common;

use std::time::Duration;

use common::{json, stack};

const T: Duration = Duration::from_secs(120);

#[test]
fn plan_route_json_contract_for_both_solvers() {
    let pso = json(&["plan-route", "--solver", "pso", "--json"]);
    assert_eq!(pso["solver"], "pso");
    let route: Vec<u64> = pso["route"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(route.first(), Some(&1));
    assert_eq!(route.last(), Some(&30));
    assert_eq!(pso["feasible"], true);
    assert!(pso["t_route_s"].as_f64().unwrap() <= pso["t_available_s"].as_f64().unwrap());
    assert!(pso["cpu_ms"].as_f64().unwrap() > 0.0);
    // The initial swarm, then one best per iteration: all 100, or fewer once 50 in a row
    // found no better route (the embedded mission's stop rule), and never a worse one.
    let history: Vec<f64> = pso["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!((51..=101).contains(&history.len()), "{}", history.len());
    assert!(history.windows(2).all(|w| w[1] <= w[0]));
    if history.len() < 101 {
        assert_eq!(history[history.len() - 51], history[history.len() - 1]);
    }
    assert!(pso["weight"].as_f64().unwrap() > 0.0);

    // The mission's own solver by default: the exact one, which proves its route optimal.
    let exact = json(&["plan-route", "--json"]);
    assert_eq!(exact["solver"], "exact");
    assert_eq!(exact["proven"], true);
    assert!(exact["weight"].as_f64().unwrap() >= pso["weight"].as_f64().unwrap());
}

#[test]
fn plan_route_from_a_waypoint_with_a_budget() {
    let v = json(&[
        "plan-route",
        "--from",
        "12",
        "--t-available",
        "3000",
        "--json",
    ]);
    let route: Vec<u64> = v["route"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_u64().unwrap())
        .collect();
    assert_eq!(route.first(), Some(&12));
    assert_eq!(route.last(), Some(&30), "a route ends at the destination");
    // Its time from the scenario's own edges: their length at V = 3 m/s through the water,
    // over ground in the mission's mean current of |(0.15, -0.10)| = 0.18 m/s (between
    // 3 - 0.18 and 3 + 0.18 m/s), times the 5 % path allowance; and within the budget.
    let sc = json(&["scenario", "--json"]);
    let wps = common::scenario_waypoints(&sc);
    let straight: f64 = route
        .windows(2)
        .map(|w| {
            let (p, q) = (wps[&w[0]], wps[&w[1]]);
            ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt() / 3.0
        })
        .sum();
    let t_route = v["t_route_s"].as_f64().unwrap();
    assert!(t_route <= 3000.0, "{t_route}");
    let c = 0.15f64.hypot(0.10);
    let (fastest, slowest) = (1.05 * 3.0 / (3.0 + c), 1.05 * 3.0 / (3.0 - c));
    assert!(
        t_route >= fastest * straight && t_route <= slowest * straight,
        "{t_route} vs straight {straight}"
    );
    // Its weight: the tasks it flies, from the scenario (an edge flown either way counts).
    let mut weight = 0.0;
    for t in sc["tasks"].as_array().unwrap() {
        let (a, b) = (t["from"].as_u64().unwrap(), t["to"].as_u64().unwrap());
        if route
            .windows(2)
            .any(|w| (w[0], w[1]) == (a, b) || (w[0], w[1]) == (b, a))
        {
            weight += t["weight"].as_f64().unwrap();
        }
    }
    assert_eq!(v["weight"].as_f64().unwrap(), weight, "{v}");
    let out = stack(&["plan-route", "--from", "77"], T);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn bench_route_json_contract() {
    let v = json(&["bench", "route", "--seeds", "1..3", "--json"]);
    assert_eq!(v["seeds"], 3);
    let f = |a: &str, b: &str| v[a][b].as_f64().unwrap_or_else(|| panic!("{a}.{b}: {v}"));
    for solver in ["pso", "exact"] {
        assert!(
            f(solver, "cpu_ms_p50") > 0.0 && f(solver, "cpu_ms_p50") <= f(solver, "cpu_ms_p99")
        );
    }
    // The exact solver proves its routes optimal: no mean below the PSO's.
    assert_eq!(v["exact"]["proven"], 3);
    assert!(f("exact", "mean_weight") >= f("pso", "mean_weight"), "{v}");
    assert!(f("pso", "worst_ratio") <= f("pso", "mean_ratio") && f("pso", "mean_ratio") <= 1.0);
    assert_eq!(v["feasible_rate"], 1.0);
    // The mission's solver against the best route either solver found, per seed: the exact
    // one is never beaten, so its worst ratio is 1 (measured, not set).
    assert_eq!(v["solver"], "exact");
    assert_eq!(v["worst_ratio"], 1.0);
    assert_eq!(v["mean_ratio"], 1.0);
    let pso_worst = v["pso"]["worst_ratio"].as_f64().unwrap();
    assert!(pso_worst > 0.0 && pso_worst <= 1.0);
    let bad = stack(&["bench", "route", "--seeds", "5..2"], T);
    assert_eq!(bad.status.code(), Some(2));
}

/// More tasks than the subset DP takes (20 > 16): the default solver still returns a route
/// with tasks — the best of the PSO and what the exact search found, never worse than the
/// PSO — and says how far from optimal it may be (an upper bound that holds at any size).
#[test]
fn a_mission_with_more_tasks_than_the_subset_dp_gets_a_route_with_tasks() {
    let dir = common::temp_dir("dp-tasks");
    let file = dir.join("forty.toml");
    let text = shared_types::mission::PAPER_MISSION_TOML
        .replacen("waypoints = 30\n", "waypoints = 40\n", 1)
        .replacen("destination = 30\n", "destination = 40\n", 1)
        .replacen("count = 10\n", "count = 20\n", 1)
        .replacen("t_available_s = 9000.0", "t_available_s = 12000.0", 1);
    assert!(text.contains("count = 20") && text.contains("waypoints = 40"));
    std::fs::write(&file, text).unwrap();
    let f = file.to_str().unwrap();
    let default = json(&["plan-route", "--mission", f, "--json"]);
    let pso = json(&["plan-route", "--mission", f, "--solver", "pso", "--json"]);
    assert_eq!(default["feasible"], true, "{default}");
    assert!(default["task_count"].as_u64().unwrap() > 0, "{default}");
    let (w, w_pso) = (
        default["weight"].as_f64().unwrap(),
        pso["weight"].as_f64().unwrap(),
    );
    assert!(w > 0.0 && w >= w_pso, "{w} vs the PSO's {w_pso}");
    let ub = default["upper_bound"].as_f64().unwrap();
    assert!(ub >= w, "bound {ub} below the route's weight {w}");
    // At most every task's weight.
    let s = json(&["scenario", "--mission", f, "--json"]);
    let all: f64 = s["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["weight"].as_f64().unwrap())
        .sum();
    assert!(ub <= all + 1e-9, "{ub} vs {all}");
    let gap = default["gap"].as_f64().unwrap();
    if default["proven"] == true {
        assert_eq!(gap, 0.0);
    } else {
        assert!((gap - (1.0 - w / ub)).abs() < 1e-12, "{gap}");
    }
    let route: Vec<u64> = default["route"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!((route.first(), route.last()), (Some(&1), Some(&40)));
}

#[test]
fn fleet_plan_collects_each_task_once_and_more_than_one_vehicle() {
    for seed in ["1", "7"] {
        let plan = json(&["fleet", "plan", "--vehicles", "3", "--seed", seed, "--json"]);
        let scenario = json(&["scenario", "--seed", seed, "--json"]);
        let weight_of = |a: u64, b: u64| -> Option<f64> {
            scenario["tasks"].as_array().unwrap().iter().find_map(|t| {
                let (f, to) = (t["from"].as_u64().unwrap(), t["to"].as_u64().unwrap());
                ((f, to) == (a, b) || (f, to) == (b, a)).then(|| t["weight"].as_f64().unwrap())
            })
        };
        let mut seen = std::collections::BTreeSet::new();
        let mut total = 0.0;
        let vehicles = plan["vehicles"].as_array().unwrap();
        assert_eq!(vehicles.len(), 3);
        for v in vehicles {
            let route: Vec<u64> = v["route"]
                .as_array()
                .unwrap()
                .iter()
                .map(|w| w.as_u64().unwrap())
                .collect();
            assert_eq!(route.first(), Some(&1), "{v}");
            assert_eq!(route.last(), Some(&30), "{v}");
            assert!(v["t_route_s"].as_f64().unwrap() <= v["t_available_s"].as_f64().unwrap());
            let mut own = 0.0;
            for t in v["collected_tasks"].as_array().unwrap() {
                let (a, b) = (t[0].as_u64().unwrap(), t[1].as_u64().unwrap());
                assert!(seen.insert((a.min(b), a.max(b))), "task {a}-{b} twice");
                assert!(
                    route
                        .windows(2)
                        .any(|e| (e[0], e[1]) == (a, b) || (e[0], e[1]) == (b, a)),
                    "{} does not fly its task {a}-{b}",
                    v["name"]
                );
                own += weight_of(a, b).expect("a task of the scenario");
            }
            assert!(
                (own - v["total_weight"].as_f64().unwrap()).abs() < 1e-9,
                "{v}"
            );
            total += own;
        }
        assert!((total - plan["total_weight"].as_f64().unwrap()).abs() < 1e-9);
        assert!(total <= plan["upper_bound"].as_f64().unwrap() + 1e-9);
        assert!(
            total > plan["single_vehicle_weight"].as_f64().unwrap(),
            "seed {seed}: {plan}"
        );
    }
    let out = stack(&["fleet", "plan", "--vehicles", "0"], T);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--vehicles"));
}
