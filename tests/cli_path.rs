//! `plan-path` and `bench path` through the binary: JSON contracts.

mod common;

use std::time::Duration;

use common::{json, stack};

const T: Duration = Duration::from_secs(120);

#[test]
fn plan_path_reports_a_hold_for_a_moving_obstacle_across_the_goal() {
    // Seed 15, edge 6→30: a moving obstacle lies across waypoint 30 when the vehicle would
    // arrive (the one edge of `bench path --edges 1000` that collided before holds existed).
    let v = json(&[
        "plan-path",
        "--seed",
        "15",
        "--from",
        "6",
        "--to",
        "30",
        "--json",
    ]);
    let hold = v["hold_s"].as_f64().unwrap();
    assert!(hold > 0.0, "no hold: {}", v["hold_s"]);
    assert!(v["t_path_s"].as_f64().unwrap() > hold + v["t_straight_s"].as_f64().unwrap());
    assert_eq!(v["feasible"], true);
    assert_eq!(v["collision_free"], true);
    // The loiter comes first: the samples up to the hold stay within a lap's diameter of
    // the start.
    let samples = v["samples"].as_array().unwrap();
    let p = |s: &serde_json::Value| [s["x"].as_f64().unwrap(), s["y"].as_f64().unwrap()];
    let (start, t0) = (p(&samples[0]), samples[0]["t"].as_f64().unwrap());
    for s in samples
        .iter()
        .take_while(|s| s["t"].as_f64().unwrap() <= t0 + hold)
    {
        let q = p(s);
        assert!((q[0] - start[0]).hypot(q[1] - start[1]) <= 100.0 + 1e-6);
    }
}

#[test]
fn plan_path_json_contract() {
    let v = json(&["plan-path", "--from", "1", "--to", "14", "--json"]);
    assert_eq!(v["from"], 1);
    assert_eq!(v["to"], 14);
    let t_path = v["t_path_s"].as_f64().unwrap();
    let t_straight = v["t_straight_s"].as_f64().unwrap();
    assert!(t_path >= t_straight && t_path < 1.2 * t_straight);
    assert_eq!(v["collision_free"], true);
    assert_eq!(v["violation"], 0.0);
    assert_eq!(v["hold_s"], 0.0);
    assert!(v["cpu_ms"].as_f64().unwrap() > 0.0);
    let samples = v["samples"].as_array().unwrap();
    assert!(samples.len() >= 2);
    for k in ["t", "x", "y", "z"] {
        assert!(samples[0][k].is_f64(), "sample key {k}");
    }
    let obstacles = v["obstacles"].as_array().unwrap();
    assert_eq!(obstacles.len(), 14);
    for o in obstacles {
        assert!(["static", "uncertain", "moving"].contains(&o["kind"].as_str().unwrap()));
        for k in ["x", "y", "z", "radius", "vx", "vy", "vz"] {
            assert!(o[k].is_f64(), "obstacle key {k}");
        }
    }
    let history = v["history"].as_array().unwrap();
    // The initial swarm, then one record per iteration run (at most 100; fewer when it stalls).
    assert!((2..=101).contains(&history.len()), "{}", history.len());
    assert!(history[0]["cost"].is_f64() && history[0]["violation"].is_f64());
}

#[test]
fn plan_path_rejects_unknown_waypoints() {
    let out = stack(&["plan-path", "--from", "1", "--to", "31"], T);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn bench_path_json_contract() {
    let v = json(&["bench", "path", "--edges", "6", "--json"]);
    assert_eq!(v["edges"], 6);
    let f = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k}: {v}"));
    assert!(
        f("cpu_ms_p50") > 0.0 && f("cpu_ms_p50") <= f("cpu_ms_p99"),
        "{v}"
    );
    assert_eq!(v["collision_free_rate"], 1.0);
    // Every plan is clear of every planning sphere (violation 0, which the dense checker's
    // collision_free confirms against the true radii) ...
    assert_eq!(f("mean_violation"), 0.0);
    // ... and no path beats the straight line by more than the current can give: over ground
    // in the mean current of 0.18 m/s at V = 3 m/s, T ≥ T_straight · 3 / 3.18 per edge.
    let floor = 3.0 / (3.0 + 0.15f64.hypot(0.10));
    assert!(
        f("mean_time_ratio") >= floor && f("mean_time_ratio") <= f("worst_time_ratio"),
        "{v}"
    );
    // The edges whose straight segment is clear are some of all edges (none on these six:
    // each has 14 obstacles about its segment), and their worst is one of all.
    let clear_worst = f("clear_worst_time_ratio");
    match v["clear_edges"].as_u64().unwrap() {
        0 => assert_eq!(clear_worst, 0.0, "{v}"),
        n => assert!(
            n <= 6 && clear_worst >= floor && clear_worst <= f("worst_time_ratio"),
            "{v}"
        ),
    }
}

#[test]
fn bench_emulator_json_contract() {
    let v = json(&["bench", "emulator", "--sim-s", "2000", "--json"]);
    assert_eq!(v["model"], "kinematic");
    let f = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k}: {v}"));
    // At least what was asked for, in whole steps of dt: steps · dt.
    assert!(f(&v, "sim_s") >= 2000.0);
    assert!(
        (f(&v, "sim_s") - f(&v, "steps") * f(&v, "dt_s")).abs() < 1e-6,
        "{v}"
    );
    // The real-time factor is simulated over wall time.
    let factor = f(&v, "sim_s") / f(&v, "wall_s");
    assert!(
        (f(&v, "realtime_factor") - factor).abs() <= 1e-9 * factor,
        "{v}"
    );
    assert!(f(&v, "step_us_p50") > 0.0 && f(&v, "step_us_p50") <= f(&v, "step_us_p99"));
    let remus = json(&[
        "bench", "emulator", "--model", "remus100", "--sim-s", "2000", "--json",
    ]);
    assert_eq!(remus["model"], "remus100");
    // The REMUS-100 cannot fly the paper's 3 m/s: its top speed is about 5 knots (Prestero
    // 2001), 2.57 m/s.
    assert!(f(&remus, "speed_mps") < 5.0 * 1852.0 / 3600.0, "{remus}");
    assert!(f(&remus, "sim_s") >= 2000.0);
    // Prestero's sea trial: a 4° rudder step at 1.54 m/s gave about 10 °/s (read off a plot,
    // about ±30 %, ../shared/NOTES.md).
    let trial = &remus["prestero_turn"];
    let yaw = f(trial, "yaw_rate_deg_s");
    assert!((7.0..=13.0).contains(&yaw), "{trial}");
    let other = stack(&["bench", "emulator", "--model", "submarine"], T);
    assert_eq!(other.status.code(), Some(2));
}

#[test]
fn bench_ipc_json_contract_on_a_small_run() {
    let v = json(&[
        "bench",
        "ipc",
        "--payload",
        "64,65536",
        "--samples",
        "300",
        "--cells",
        "memcpy,iceoryx2-waitset,iceoryx2-hybrid,iceoryx2-bare,uds-raw,uds-serde",
        "--json",
    ]);
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 12);
    for r in results {
        for k in [
            "p50_us",
            "p99_us",
            "p999_us",
            "max_us",
            "cpu_us_per_msg",
            "floor_us",
        ] {
            assert!(r[k].as_f64().unwrap() > 0.0, "{k} in {r}");
        }
        assert_eq!(r["pattern"], "pingpong");
        assert_eq!(r["samples"], 300);
        let row = (
            r["transport"].as_str().unwrap(),
            r["mode"].as_str().unwrap(),
        );
        assert!(
            [
                ("memcpy", "floor"),
                ("iceoryx2", "waitset"),
                ("iceoryx2", "hybrid"),
                ("iceoryx2", "bare"),
                ("uds", "raw"),
                ("uds", "serde")
            ]
            .contains(&row),
            "{row:?}"
        );
    }
    // Every row writes and reads the whole payload: none beats half the copy floor.
    for r in results.iter().filter(|r| r["payload"] == 65536) {
        let (p50, floor) = (
            r["p50_us"].as_f64().unwrap(),
            r["floor_us"].as_f64().unwrap(),
        );
        assert!(p50 >= 0.5 * floor, "{r}");
    }
    let m = json(&[
        "bench",
        "ipc",
        "--message",
        "local_path",
        "--samples",
        "200",
        "--cells",
        "iceoryx2-hybrid",
        "--json",
    ]);
    let r = &m["results"][0];
    assert_eq!(r["message"], "local_path");
    assert!(r["mac_us"].as_f64().unwrap() > 0.0, "{r}");
    assert_eq!(r["samples"], 200);
    let bad = stack(&["bench", "ipc", "--pattern", "sometimes"], T);
    assert_eq!(bad.status.code(), Some(2));
}
