//! A whole mission beyond the paper's size: 300 waypoints and 60 tasks in a 30 km field,
//! three processes in lockstep. It flies to the end with no collision, collects tasks on a
//! route longer than the old 64-waypoint capacity allows for its graph, the report's route
//! passes the independent criteria on the scenario, and the same seed gives the same report.

mod common;

use std::path::Path;
use std::time::Duration;

use common::{TIMING_FIELDS, read_report, stack, strip, temp_dir, unique_run_id};

const T: Duration = Duration::from_secs(240);

fn large_mission(dir: &Path) -> std::path::PathBuf {
    let text = shared_types::mission::PAPER_MISSION_TOML
        .replacen("x_m = 10000.0", "x_m = 30000.0", 1)
        .replacen("y_m = 10000.0", "y_m = 30000.0", 1)
        .replacen(
            "waypoints = 30\nstart = 1\ndestination = 30",
            "waypoints = 300\nstart = 1\ndestination = 300",
            1,
        )
        .replacen("count = 10\n", "count = 60\n", 1)
        .replacen("t_available_s = 9000.0", "t_available_s = 60000.0", 1);
    assert!(text.contains("waypoints = 300") && text.contains("count = 60"));
    let path = dir.join("large.toml");
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(&path, text).unwrap();
    path
}

fn fly(mission: &Path, out: &Path, seed: &str) -> serde_json::Value {
    let run_id = unique_run_id("large");
    let o = stack(
        &[
            "run",
            "--mission",
            mission.to_str().unwrap(),
            "--seed",
            seed,
            "--lockstep",
            "--quiet",
            "--no-plots",
            "--no-mcap",
            "--run-id",
            &run_id,
            "--out",
            out.to_str().unwrap(),
            "--timeout",
            "200",
        ],
        T,
    );
    assert_eq!(
        o.status.code(),
        Some(0),
        "exit {:?}\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stderr)
    );
    read_report(out)
}

#[test]
fn a_300_waypoint_60_task_mission_flies_to_the_end_the_same_every_time() {
    let dir = temp_dir("large-run");
    let mission = large_mission(&dir);
    let a = fly(&mission, &dir.join("a"), "5");
    assert_eq!(a["collisions"], 0, "{a}");
    assert_eq!(a["status"], "succeeded", "{}", a["status"]);
    let weight = a["total_weight"].as_f64().unwrap();
    // Far more than the one or two tasks the paper's PSO finds at this size.
    assert!(weight >= 30.0, "weight {weight}");

    // The flown route, checked on the scenario independently of the planner: it starts and
    // ends right, never enters a waypoint twice, and its task weight is what the report says.
    let m = shared_types::Mission::load(Some(&mission))
        .unwrap()
        .with_seed(Some(5));
    let s = shared_types::Scenario::generate(&m).unwrap();
    let route: Vec<u32> = a["final_route"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_u64().unwrap() as u32)
        .collect();
    assert_eq!(route.first(), Some(&s.start));
    assert_eq!(route.last(), Some(&s.destination));
    let mut seen = std::collections::BTreeSet::new();
    assert!(route.iter().all(|w| seen.insert(*w)), "a waypoint twice");
    let collected: f64 = route.windows(2).map(|p| s.task_weight(p[0], p[1])).sum();
    assert!((collected - weight).abs() < 1e-9, "{collected} vs {weight}");
    assert!(
        a["mission_time_s"].as_f64().unwrap() <= s.t_available_s,
        "within the budget"
    );

    let b = fly(&mission, &dir.join("b"), "5");
    assert_eq!(strip(&a, &[TIMING_FIELDS]), strip(&b, &[TIMING_FIELDS]));
}
