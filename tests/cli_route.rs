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
    assert_eq!(v["route"][0], 12);
    assert_eq!(v["t_available_s"], 3000.0);
    assert!(v["t_route_s"].as_f64().unwrap() <= 3000.0);
    let out = stack(&["plan-route", "--from", "77"], T);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn bench_route_json_contract() {
    let v = json(&["bench", "route", "--seeds", "1..3", "--json"]);
    assert_eq!(v["seeds"], 3);
    for k in ["cpu_ms_p50", "cpu_ms_p99", "mean_weight"] {
        assert!(v["pso"][k].is_f64(), "pso.{k}");
        assert!(v["exact"][k].is_f64(), "exact.{k}");
    }
    assert_eq!(v["exact"]["proven"], 3);
    for k in ["mean_ratio", "worst_ratio", "feasible_rate"] {
        assert!(v[k].is_f64(), "{k}");
    }
    assert_eq!(v["feasible_rate"], 1.0);
    // The default solver proves every route optimal, so the planner's worst case is the
    // optimum; the PSO (the paper's method) is measured against it.
    assert_eq!(v["solver"], "exact");
    assert_eq!(v["worst_ratio"], 1.0);
    let pso_worst = v["pso"]["worst_ratio"].as_f64().unwrap();
    assert!(pso_worst > 0.0 && pso_worst <= 1.0);
    let bad = stack(&["bench", "route", "--seeds", "5..2"], T);
    assert_eq!(bad.status.code(), Some(2));
}
