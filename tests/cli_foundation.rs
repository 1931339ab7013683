//! The foundation subcommands through the real binary: exit codes and output contracts.

mod common;

use std::time::Duration;

use common::stack;

const T: Duration = Duration::from_secs(60);

#[test]
fn mission_print_is_the_embedded_file_and_validates() {
    let out = stack(&["mission", "--print"], T);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text, shared_types::mission::PAPER_MISSION_TOML);
    let dir = common::temp_dir("cli");
    let path = dir.join("paper.toml");
    std::fs::write(&path, &text).unwrap();
    let out = stack(&["validate", path.to_str().unwrap()], T);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn invalid_file_exits_2_naming_field_and_line() {
    let dir = common::temp_dir("cli");
    let path = dir.join("bad.toml");
    let text = shared_types::mission::PAPER_MISSION_TOML.replacen("start = 1\n", "start = 99\n", 1);
    std::fs::write(&path, &text).unwrap();
    let out = stack(&["validate", path.to_str().unwrap()], T);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    let line = text.lines().position(|l| l == "start = 99").unwrap() + 1;
    assert!(err.contains("graph.start"), "{err}");
    assert!(err.contains(&format!("line {line}")), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn missing_file_exits_2() {
    let out = stack(&["validate", "/nonexistent/mission.toml"], T);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/mission.toml"));
}

#[test]
fn scenario_json_has_the_contract_keys_and_is_deterministic() {
    let a = stack(&["scenario", "--seed", "7", "--json"], T);
    assert!(a.status.success());
    let b = stack(&["scenario", "--seed", "7", "--json"], T);
    assert_eq!(a.stdout, b.stdout, "same seed, byte-identical output");
    let c = stack(&["scenario", "--seed", "8", "--json"], T);
    assert_ne!(a.stdout, c.stdout);
    let v: serde_json::Value = serde_json::from_slice(&a.stdout).unwrap();
    assert_eq!(v["seed"], 7);
    assert_eq!(v["start"], 1);
    assert_eq!(v["destination"], 30);
    assert_eq!(v["t_available_s"], 9000.0);
    assert_eq!(v["speed_mps"], 3.0);
    let wps = common::scenario_waypoints(&v);
    // The paper's field: 30 waypoints in 10 km × 10 km × 100 m, numbered 1..=30.
    assert_eq!(
        wps.keys().copied().collect::<Vec<_>>(),
        (1..=30).collect::<Vec<_>>()
    );
    for (id, p) in &wps {
        assert!(
            (0.0..=10_000.0).contains(&p[0])
                && (0.0..=10_000.0).contains(&p[1])
                && (0.0..=100.0).contains(&p[2]),
            "waypoint {id} at {p:?} is outside the field"
        );
    }
    // The complete graph by default (docs/ARCHITECTURE.md): every pair once, its length the
    // distance between its waypoints and its time that length at V = 3 m/s.
    let edges = v["edges"].as_array().unwrap();
    assert_eq!(edges.len(), 30 * 29 / 2);
    let mut pairs = std::collections::BTreeSet::new();
    for e in edges {
        let (a, b) = (e["from"].as_u64().unwrap(), e["to"].as_u64().unwrap());
        assert!(pairs.insert((a.min(b), a.max(b))), "edge {a}-{b} twice");
        let (p, q) = (wps[&a], wps[&b]);
        let d = ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt();
        let length = e["length_m"].as_f64().unwrap();
        assert!(
            (length - d).abs() < 1e-6 * d,
            "edge {a}-{b}: {length} vs {d}"
        );
        assert!((e["time_s"].as_f64().unwrap() - d / 3.0).abs() < 1e-6 * d);
    }
    // Ten tasks (the paper's), each on an edge of the graph with a positive weight.
    let tasks = v["tasks"].as_array().unwrap();
    assert_eq!(tasks.len(), 10);
    for t in tasks {
        let (a, b) = (t["from"].as_u64().unwrap(), t["to"].as_u64().unwrap());
        assert!(
            pairs.contains(&(a.min(b), a.max(b))),
            "task {a}-{b} is no edge"
        );
        assert!(t["weight"].as_f64().unwrap() > 0.0, "{t}");
    }
}
