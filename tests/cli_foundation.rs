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
    let wps = v["waypoints"].as_array().unwrap();
    assert_eq!(wps.len(), 30);
    assert_eq!(wps[0]["id"], 1);
    for k in ["x", "y", "z"] {
        assert!(wps[0][k].is_f64());
    }
    let e = &v["edges"][0];
    for k in ["from", "to", "length_m", "time_s"] {
        assert!(!e[k].is_null(), "edge key {k}");
    }
    let t = &v["tasks"][0];
    for k in ["from", "to", "weight"] {
        assert!(!t[k].is_null(), "task key {k}");
    }
}
