//! The full stack through the binary: a mission end to end, determinism in lockstep, and a
//! manual launch of the three roles without the launcher, in reverse order.

mod common;

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use common::{ChildGuard, TIMING_FIELDS, json, stack, stack_bin, strip, temp_dir, unique_run_id};

const T: Duration = Duration::from_secs(240);

fn run_mission(dir: &Path, seed: &str, run_id: &str) -> serde_json::Value {
    let out = stack(
        &[
            "run",
            "--seed",
            seed,
            "--lockstep",
            "--quiet",
            "--run-id",
            run_id,
            "--out",
            dir.to_str().unwrap(),
            "--timeout",
            "200",
        ],
        T,
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    // The embedded mission succeeds on the seeds these tests fly (exit 0), and the exit code
    // says what the report says.
    assert_eq!(
        out.status.code(),
        Some(0),
        "seed {seed}: exit {:?}\n{stdout}\n{stderr}",
        out.status.code()
    );
    assert!(
        stdout.contains("Table 1 (A)") && stdout.contains("Table 1 (B)"),
        "{stdout}"
    );
    let report = std::fs::read(dir.join("report.json")).expect("report.json written");
    let report: serde_json::Value = serde_json::from_slice(&report).unwrap();
    assert_eq!(report["success"], true, "seed {seed}: {}", report["status"]);
    assert_eq!(report["status"], "succeeded");
    report
}

#[test]
fn full_mission_succeeds_and_reports_the_contract_keys() {
    let dir = temp_dir("e2e");
    let r = run_mission(&dir, "1", &unique_run_id("e2e"));
    for k in [
        "run_id",
        "seed",
        "success",
        "collisions",
        "route_calls",
        "path_calls",
        "final_route",
        "total_weight",
        "mission_time_s",
        "t_remaining_s",
        "replans",
        "latency",
        "restarts",
        "wall_s",
    ] {
        assert!(r.get(k).is_some(), "report.json lacks {k}");
    }
    assert_eq!(r["success"], true, "{r}");
    assert_eq!(r["collisions"], 0);
    let route: Vec<u64> = r["final_route"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(route.first(), Some(&1));
    assert_eq!(route.last(), Some(&30));
    let t = r["mission_time_s"].as_f64().unwrap();
    let left = r["t_remaining_s"].as_f64().unwrap();
    assert!(t <= 9000.0 && (t + left - 9000.0).abs() < 1e-6);
    assert!(r["total_weight"].as_f64().unwrap() > 0.0);
    assert!(!r["route_calls"].as_array().unwrap().is_empty());
    assert!(r["path_calls"].as_array().unwrap().len() >= route.len() - 1);
    // Table 1 B as the paper prints it: the first edge leaves at t = 0 with the whole budget,
    // so the time left after it is 9000 − T_path (the paper: 9000 − 1476 = 7524 after 1-23);
    // the PP flag is set exactly when T_path fits T_expected.
    let first = &r["path_calls"][0];
    let t_path = first["t_path_s"].as_f64().unwrap();
    let after = first["t_available_after_s"].as_f64().unwrap();
    assert!((after - (9000.0 - t_path)).abs() < 1e-6, "{first}");
    for c in r["path_calls"].as_array().unwrap() {
        let fits = c["t_path_s"].as_f64().unwrap() <= c["t_expected_s"].as_f64().unwrap();
        assert_eq!(c["pp_flag"], fits, "{c}");
    }
    // Time and prediction accounting.
    assert!(r["planning_cpu_s"].as_f64().unwrap() > 0.0);
    for role in [
        "launcher",
        "route-planner",
        "path-planner",
        "vehicle-emulator",
    ] {
        assert!(r["cpu_s"][role].as_f64().unwrap() > 0.0, "cpu_s.{role}");
    }
    // The wall time in phases, each of them spent, together the whole.
    let phases = &r["wall_phases_s"];
    let mut sum = 0.0;
    for phase in ["setup", "start", "mission", "stop", "report"] {
        let s = phases[phase].as_f64().unwrap_or(-1.0);
        assert!(s > 0.0, "wall_phases_s.{phase} = {s}: {phases}");
        sum += s;
    }
    let wall = r["wall_s"].as_f64().unwrap();
    assert!((sum - wall).abs() < 1e-3, "phases {sum} s, wall {wall} s");
    // The moving obstacles drift as a random walk with exactly the σ the planner predicts
    // (vehicle_emulator::obstacles), so the truth lies within 3σ on each horizontal axis
    // with probability 0.9973² ≈ 0.995 per pair.
    let p = &r["prediction"];
    let pairs = p["pairs"].as_u64().unwrap() as f64;
    assert!(pairs > 100.0, "{p}");
    let within = p["within_3_sigma"].as_u64().unwrap() as f64;
    assert!(within / pairs > 0.98, "{p}");
    let lat = r["latency"].as_object().unwrap();
    let hop = &lat["launcher/mission_progress"];
    for k in ["count", "p50_us", "p99_us", "p999_us", "max_us"] {
        assert!(hop.get(k).is_some(), "latency entry lacks {k}");
    }
    assert!(hop["count"].as_u64().unwrap() >= route.len() as u64 - 1);
    assert!(lat.contains_key("route-planner/mission_progress"));
    assert!(lat.contains_key("vehicle-emulator/local_path"));
    // The launcher's recorder accounts for every snapshot the path planner judged (one per
    // 5 s sonar cycle) and every vehicle state (one per simulated second): recorded, left
    // unread (it shows a state every 2 s and a snapshot every 50 s) or counted lost (its
    // queue overflowed while the launcher had no core: under CI's load it lost 76 of 8657
    // states once).
    let snapshots = &lat["launcher/obstacle_snapshot"];
    let judged = lat["path-planner/obstacle_snapshot"]["count"]
        .as_u64()
        .unwrap();
    assert_eq!(
        ["count", "skipped", "lost"]
            .iter()
            .map(|k| snapshots[k].as_u64().unwrap())
            .sum::<u64>(),
        judged,
        "{snapshots}"
    );
    assert!(judged as f64 >= (t / 5.0).floor() - 1.0);
    // States come several to a message (a sonar period's five in lockstep): at most one
    // message per state; unless some were lost (a launcher without a core for ≈ 0.1 s: the
    // queue holds 1024 messages), the trajectory the recorder wrote holds a state every 2 s
    // from the first second to the last two — every state it wanted reached it.
    let states = &lat["launcher/vehicle_state"];
    let messages = ["count", "skipped", "lost"]
        .iter()
        .map(|k| states[k].as_u64().unwrap())
        .sum::<u64>() as f64;
    assert!(messages <= t && messages >= (t / 8.0).floor(), "{states}");
    let rows: Vec<f64> = std::fs::read_to_string(dir.join("trajectory.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(
        rows.windows(2).all(|w| w[1] - w[0] >= 2.0),
        "at most one per 2 s"
    );
    if states["lost"] == 0 {
        assert_eq!(rows.first(), Some(&1.0));
        assert!(
            rows.windows(2).all(|w| w[1] - w[0] == 2.0),
            "a state every 2 s"
        );
        assert!(
            rows.last().is_some_and(|&last| t - last < 2.0),
            "up to the end"
        );
    }
    // The emulator's checkpoint is its final state: this mission's, over, at the destination
    // (within the 15 m acceptance radius of waypoint 30), after the mission's steps of 0.5 s.
    let checkpoint: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("emulator.checkpoint.json")).unwrap())
            .unwrap();
    assert_eq!(checkpoint["seed"], 1);
    assert_eq!(checkpoint["mission_name"], r["mission"]);
    let state = &checkpoint["state"];
    assert_eq!(state["phase"], "Done");
    assert_eq!(state["status"], "succeeded");
    assert_eq!(
        state["step"].as_f64().unwrap() * 0.5,
        t,
        "{}",
        state["step"]
    );
    let at: Vec<f64> = state["vehicle"]["Kinematic"]["position"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    let goal = common::scenario_waypoints(&json(&["scenario", "--seed", "1", "--json"]))[&30];
    let miss =
        ((at[0] - goal[0]).powi(2) + (at[1] - goal[1]).powi(2) + (at[2] - goal[2]).powi(2)).sqrt();
    assert!(miss <= 15.0, "the vehicle ended {miss} m from waypoint 30");
    // The MCAP log reads back, every message valid against its channel's schema.
    let check = stack(&["check-log", dir.to_str().unwrap()], T);
    let text = String::from_utf8_lossy(&check.stdout);
    assert!(
        check.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&check.stderr)
    );
    // Foxglove's well-known schemas where Foxglove has a type, the stack's own elsewhere.
    for (topic, schema) in [
        ("/scene/graph", "foxglove.SceneUpdate (protobuf)"),
        ("/scene/route", "foxglove.SceneUpdate (protobuf)"),
        ("/scene/path", "foxglove.SceneUpdate (protobuf)"),
        ("/scene/obstacles", "foxglove.SceneUpdate (protobuf)"),
        ("/vehicle/pose", "foxglove.PoseInFrame (protobuf)"),
        ("/trajectory", "foxglove.PosesInFrame (protobuf)"),
        ("/log", "foxglove.Log (protobuf)"),
        ("/mission_progress", "auv.MissionProgress (json)"),
    ] {
        assert!(
            text.lines()
                .any(|l| l.starts_with(topic) && l.ends_with(schema)),
            "no {topic} with {schema} in the log: {text}"
        );
    }
    // Plots, as SVG and PNG, non-trivial.
    for name in ["map", "path_calls", "time_budget"] {
        for ext in ["svg", "png"] {
            let f = dir.join(format!("{name}.{ext}"));
            let len = std::fs::metadata(&f).map(|m| m.len()).unwrap_or(0);
            assert!(len > 10_000, "{} is {len} bytes", f.display());
        }
    }
    // A second run into the same directory is refused (no overwritten results).
    let again = stack(&["run", "--quiet", "--out", dir.to_str().unwrap()], T);
    assert_eq!(again.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&again.stderr).contains("already holds a run"));
}

#[test]
fn lockstep_runs_of_the_same_seed_give_identical_reports() {
    let (a, b) = (temp_dir("det-a"), temp_dir("det-b"));
    let ra = run_mission(&a, "3", &unique_run_id("det-a"));
    let rb = run_mission(&b, "3", &unique_run_id("det-b"));
    // Only the timing fields may differ between two runs of the same seed.
    assert_eq!(strip(&ra, &[TIMING_FIELDS]), strip(&rb, &[TIMING_FIELDS]));
    // The checkpoints (the emulator's whole final state) are identical too.
    let ca = std::fs::read(a.join("emulator.checkpoint.json")).unwrap();
    let cb = std::fs::read(b.join("emulator.checkpoint.json")).unwrap();
    assert_eq!(ca, cb);
}

#[test]
fn roles_started_by_hand_in_reverse_order_complete_a_mission() {
    let run_id = unique_run_id("manual");
    let dir = temp_dir("manual");
    let key = dir.join("run.key");
    let out = stack(&["keygen", key.to_str().unwrap()], T);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let role = |name: &str| {
        let mut c = Command::new(stack_bin());
        c.args([
            name,
            "--run-id",
            &run_id,
            "--seed",
            "2",
            "--run-dir",
            dir.to_str().unwrap(),
            "--key-file",
            key.to_str().unwrap(),
        ]);
        c
    };
    // A monitor first (it may start in any order; it only reads), then the roles in reverse
    // order, with pauses, no launcher.
    let monitor_out = dir.join("monitor.out");
    let mut monitor = ChildGuard::spawn(
        Command::new(stack_bin())
            .args([
                "monitor",
                "--run-id",
                &run_id,
                "--seed",
                "2",
                "--key-file",
                key.to_str().unwrap(),
                "--timeout",
                "200",
            ])
            .stdout(std::fs::File::create(&monitor_out).unwrap()),
    );
    std::thread::sleep(Duration::from_millis(300));
    let mut emulator = ChildGuard::spawn(&mut role("vehicle-emulator"));
    std::thread::sleep(Duration::from_millis(300));
    let mut path = ChildGuard::spawn(&mut role("path-planner"));
    std::thread::sleep(Duration::from_millis(300));
    let mut route = ChildGuard::spawn(&mut role("route-planner"));
    // Each role ends by itself once the mission is over.
    for (name, c) in [
        ("emulator", &mut emulator),
        ("path", &mut path),
        ("route", &mut route),
    ] {
        let status = c
            .wait_timeout(T)
            .unwrap_or_else(|| panic!("{name} did not finish"));
        assert!(status.success(), "{name}: {status}");
    }
    let cp: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("emulator.checkpoint.json")).unwrap())
            .unwrap();
    let visited = cp["state"]["visited"].as_array().unwrap();
    assert_eq!(visited.first().unwrap(), 1);
    assert_eq!(visited.last().unwrap(), 30, "reached the destination");
    assert_eq!(cp["state"]["status"], "succeeded");
    // The monitor ends by itself too, having printed one line per waypoint reached, in order.
    let status = monitor.wait_timeout(T).expect("monitor did not finish");
    assert!(status.success(), "monitor: {status}");
    let printed = std::fs::read_to_string(&monitor_out).unwrap();
    let reached: Vec<u64> = printed
        .lines()
        .filter_map(|l| l.split("] waypoint ").nth(1))
        .map(|rest| rest.split(' ').next().unwrap().parse().unwrap())
        .collect();
    let expected: Vec<u64> = visited[1..].iter().map(|w| w.as_u64().unwrap()).collect();
    assert_eq!(reached, expected, "{printed}");
    assert!(printed.contains("route v1"), "{printed}");
    assert!(printed.contains("mission over: succeeded"), "{printed}");
}

#[test]
fn bad_mission_file_exits_2_before_starting_anything() {
    let dir = temp_dir("bad");
    let path = dir.join("bad.toml");
    std::fs::write(
        &path,
        shared_types::mission::PAPER_MISSION_TOML.replacen(
            "speed_mps = 3.0",
            "speed_mps = -3.0",
            1,
        ),
    )
    .unwrap();
    let out = stack(
        &[
            "run",
            "--mission",
            path.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ],
        T,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("vehicle.speed_mps"));
    assert!(!dir.join("report.json").exists());
}

#[test]
fn a_batch_summarises_its_missions() {
    let dir = temp_dir("batch");
    let out = stack(
        &[
            "batch",
            "--seeds",
            "4..5",
            "--jobs",
            "2",
            "--out",
            dir.to_str().unwrap(),
        ],
        T,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["runs"], 2);
    for k in [
        "success_rate",
        "collisions",
        "mean_mission_time_ratio",
        "mean_total_weight",
        "mean_weight_ratio_to_initial_optimum",
        "mean_replans",
        "route_cpu_ms_p50",
        "path_cpu_ms_p99",
        "missions_with_loiter_plans",
        "restarts",
    ] {
        assert!(!s[k].is_null(), "summary lacks {k}");
    }
    let runs = s["per_run"].as_array().unwrap();
    assert_eq!(runs[0]["seed"], 4);
    assert!(
        runs.iter()
            .all(|r| r["initial_optimum"].as_f64().unwrap() > 0.0)
    );
    let md = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(md.contains("| 4 |") && md.contains("| 5 |"), "{md}");
    for f in [
        "fig10_mission_time.png",
        "fig11_cost_weight.svg",
        "fig12_cpu.png",
    ] {
        assert!(
            std::fs::metadata(dir.join(f)).map(|m| m.len()).unwrap_or(0) > 5_000,
            "{f}"
        );
    }
    // Each mission is an ordinary run, isolated in its own directory.
    for r in runs {
        let seed = r["seed"].as_u64().unwrap();
        let report: serde_json::Value = serde_json::from_slice(
            &std::fs::read(dir.join(format!("seed-{seed}/report.json"))).unwrap(),
        )
        .unwrap();
        assert_eq!(r["status"], report["status"], "seed {seed}");
        assert_eq!(r["total_weight"], report["total_weight"], "seed {seed}");
        let loiters = report["path_calls"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| c["hold_s"].as_f64().unwrap() > 0.0)
            .count();
        assert_eq!(r["loiter_plans"], loiters, "seed {seed}");
        let reaction = &report["latency"]["replan_reaction"];
        assert_eq!(r["replan_reactions"], reaction["count"], "seed {seed}");
        let ms = |k: &str| r[k].as_f64().unwrap();
        if reaction["count"].as_u64().unwrap() > 0 {
            let p50_ms = reaction["p50_us"].as_f64().unwrap() / 1e3;
            assert!(
                (ms("replan_reaction_ms_p50") - p50_ms).abs() < 1e-9,
                "seed {seed}"
            );
            assert!(
                0.0 < p50_ms && p50_ms <= ms("replan_reaction_ms_max"),
                "seed {seed}"
            );
        }
    }
    let reacted = runs
        .iter()
        .filter(|r| r["replan_reactions"].as_u64().unwrap() > 0)
        .count();
    assert_eq!(s["replan_reaction_missions"], reacted);
    let slowest = runs
        .iter()
        .map(|r| r["replan_reaction_ms_max"].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert_eq!(s["replan_reaction_ms_max"].as_f64().unwrap(), slowest);
}

#[test]
fn a_mission_flown_on_the_remus100_model_keeps_to_its_planned_edge_times() {
    let dir = temp_dir("remus");
    let mission = dir.join("remus.toml");
    let text = String::from_utf8(stack(&["mission", "--print"], T).stdout).unwrap();
    let text = text
        .replace("model = \"kinematic\"", "model = \"remus100\"")
        .replace("speed_mps = 3.0", "speed_mps = 2.0");
    assert!(text.contains("model = \"remus100\"") && text.contains("speed_mps = 2.0"));
    std::fs::write(&mission, text).unwrap();
    let out_dir = dir.join("run");
    let out = stack(
        &[
            "run",
            "--mission",
            mission.to_str().unwrap(),
            "--seed",
            "1",
            "--lockstep",
            "--quiet",
            "--no-plots",
            "--run-id",
            &unique_run_id("remus"),
            "--out",
            out_dir.to_str().unwrap(),
            "--timeout",
            "200",
        ],
        T,
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_dir.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["collisions"], 0);
    let edges = r["waypoints"].as_array().unwrap();
    assert!(edges.len() >= 2);
    // The 6-DOF vehicle with its autopilots flies each local path in about the time the
    // path planner predicted for it (the last edge ends inside the acceptance radius).
    for w in &edges[..edges.len() - 1] {
        let ratio = w["edge_actual_s"].as_f64().unwrap() / w["edge_t_path_s"].as_f64().unwrap();
        assert!(
            (0.97..1.03).contains(&ratio),
            "edge to {}: actual/planned {ratio}",
            w["waypoint"]
        );
    }
}

#[test]
fn a_hold_for_a_moving_obstacle_is_flown_for_its_planned_time() {
    // Seed 86: a moving obstacle lies across the first edge, 1-8, when the vehicle would
    // pass; the path planner holds on a loiter before it (found in `batch --seeds 1..100`).
    let dir = temp_dir("hold");
    let r = run_mission(&dir, "86", &unique_run_id("hold"));
    assert_eq!(r["status"], "succeeded", "{r}");
    assert_eq!(r["collisions"], 0);
    let calls = r["path_calls"].as_array().unwrap();
    let held: Vec<_> = calls
        .iter()
        .filter(|c| c["hold_s"].as_f64().unwrap() > 0.0)
        .collect();
    assert!(!held.is_empty(), "no path held: {calls:?}");
    for c in &held {
        assert_eq!(c["feasible"], true);
        assert!(c["t_path_s"].as_f64().unwrap() > c["hold_s"].as_f64().unwrap());
    }
    // The edge the last hold belongs to was flown in its planned time, the hold included.
    let edge = held[held.len() - 1]["edge"].as_str().unwrap();
    let to: u64 = edge.rsplit('-').next().unwrap().parse().unwrap();
    let w = r["waypoints"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w["waypoint"].as_u64() == Some(to))
        .expect("the held edge's waypoint was reached");
    let ratio = w["edge_actual_s"].as_f64().unwrap() / w["edge_t_path_s"].as_f64().unwrap();
    assert!((0.97..1.03).contains(&ratio), "actual/planned {ratio}");
}

#[test]
fn a_goal_covered_longer_than_any_hold_is_waited_for_not_flown_into() {
    // Seeds 923 and 609 (found in `batch --seeds 601..1200`): a moving obstacle drifts onto
    // the goal waypoint of the edge being flown and stays there longer than the longest
    // hold, so every path into it conflicts. Both used to fly the best of those paths and
    // collide; now the vehicle waits on a clear loiter (a plan flagged infeasible with a
    // hold). On 923 it then flies the edge; on 609 the wait overruns the time left, so it
    // re-routes from where it is, around the covered waypoint 25. On 1422 (1201..1800) the
    // first leg of such a route from mid-edge is infeasible too, and the decision at its end
    // must still come (the leg is no graph edge the router could drop).
    for seed in ["923", "609", "1422"] {
        let dir = temp_dir(&format!("wait-{seed}"));
        let r = run_mission(&dir, seed, &unique_run_id("wait"));
        assert_eq!(r["collisions"], 0, "seed {seed}");
        let waits = r["path_calls"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| c["hold_s"].as_f64().unwrap() > 0.0 && c["feasible"] == false)
            .count();
        assert!(waits > 0, "seed {seed}: no wait planned");
        if seed != "609" {
            continue;
        }
        assert!(
            r["replan_reasons"]["mid_edge"].as_u64().unwrap() >= 1,
            "{r}"
        );
        let route: Vec<u64> = r["final_route"]
            .as_array()
            .unwrap()
            .iter()
            .map(|w| w.as_u64().unwrap())
            .collect();
        assert!(!route.contains(&25), "{route:?}");
    }
}

#[test]
fn a_replan_that_only_finds_a_deeper_way_does_not_replace_the_path_in_force() {
    // Seed 1233 (found in `batch --seeds 1201..1800`): on edge 8-25 the vehicle flies a gap
    // between a charted uncertain obstacle (bound 108 m) and a cluster; a moving obstacle's
    // prediction then conflicts with the path 50 s ahead. Every re-plan from the gap cut
    // through the charted obstacle's bound instead (17-34 % of its planning sphere), each
    // from deeper in, until the vehicle touched it 101 m from its centre (9 contacts). A
    // re-plan that is not clear now replaces the path only if it reaches less deep.
    let dir = temp_dir("deeper-1233");
    let r = run_mission(&dir, "1233", &unique_run_id("deeper"));
    assert_eq!(r["collisions"], 0, "{r}");
    assert_eq!(r["success"], true, "{r}");
}

/// A batch's summary.json in `dir`.
fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap()
}

fn batch_ok(args: &[&str]) {
    let mut all = vec!["batch", "--jobs", "2", "--no-plots"];
    if args.first() == Some(&"merge") {
        all = vec!["batch"];
    }
    all.extend_from_slice(args);
    let out = stack(&all, T);
    assert!(
        out.status.success(),
        "{all:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn sharded_batches_merge_into_the_single_batch() {
    let (one, a, b, merged) = (
        temp_dir("batch-one"),
        temp_dir("shard-1"),
        temp_dir("shard-2"),
        temp_dir("merged"),
    );
    let p = |d: &Path| d.to_str().unwrap().to_string();
    batch_ok(&["--seeds", "1..6", "--out", &p(&one)]);
    batch_ok(&["--seeds", "1..6", "--shard", "1/2", "--out", &p(&a)]);
    batch_ok(&["--seeds", "1..6", "--shard", "2/2", "--out", &p(&b)]);
    let seeds = |d: &Path| -> Vec<u64> {
        summary(d)["per_run"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["seed"].as_u64().unwrap())
            .collect()
    };
    assert_eq!(seeds(&a), vec![1, 3, 5]);
    assert_eq!(seeds(&b), vec![2, 4, 6]);
    batch_ok(&["merge", &p(&a), &p(&b), "--out", &p(&merged)]);
    // Timing aside (wall clock, CPU per call, re-plan reactions), the merge is the single
    // batch.
    let timing: &[&str] = &[
        "wall_s",
        "route_cpu_ms_p50",
        "route_cpu_ms_p99",
        "path_cpu_ms_p50",
        "path_cpu_ms_p99",
        "route_cpu_ms",
        "path_cpu_ms",
        "replan_reaction_ms_p50",
        "replan_reaction_ms_p90",
        "replan_reaction_ms_max",
    ];
    assert_eq!(
        strip(&summary(&merged), &[timing]),
        strip(&summary(&one), &[timing])
    );
    // Overlapping shards are refused, naming the seed.
    let out = stack(&["batch", "merge", &p(&a), &p(&a), "--out", &p(&merged)], T);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("seed 1"));
}
