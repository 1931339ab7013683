//! Fault injection through the binary: kill or hang any role at any moment; the mission's
//! report must equal the fault-free run's (lockstep), apart from wall-clock, CPU, latency,
//! the restart counters and the fault list itself.

mod common;

use std::collections::HashMap;
use std::path::Path;
use std::process::Command;
use std::sync::{Mutex, OnceLock};
use std::time::{Duration, Instant};

use common::{
    ChildGuard, FAULT_FIELDS, TIMING_FIELDS, fixture_bin, read_report, stack, stack_bin, temp_dir,
    unique_run_id,
};

const T: Duration = Duration::from_secs(240);

fn run(dir: &Path, seed: u64, extra: &[&str]) -> (Option<i32>, serde_json::Value, String) {
    let seed = seed.to_string();
    let run_id = unique_run_id("fault");
    let mut args = vec![
        "run",
        "--lockstep",
        "--quiet",
        "--seed",
        &seed,
        "--run-id",
        &run_id,
        "--out",
        dir.to_str().unwrap(),
        "--timeout",
        "60",
    ];
    args.extend_from_slice(extra);
    let out = stack(&args, T);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let report = read_report(dir);
    (out.status.code(), report, stderr)
}

/// A report without what a fault may change (timing, restarts, the fault list).
fn strip(v: &serde_json::Value) -> serde_json::Value {
    common::strip(v, &[TIMING_FIELDS, FAULT_FIELDS])
}

/// Fault-free report per seed, computed once.
fn baseline(seed: u64) -> serde_json::Value {
    static CACHE: OnceLock<Mutex<HashMap<u64, serde_json::Value>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    if let Some(r) = cache.lock().unwrap().get(&seed) {
        return r.clone();
    }
    let (code, report, err) = run(&temp_dir("base"), seed, &[]);
    assert_eq!(code, Some(0), "baseline seed {seed}: {err}");
    cache.lock().unwrap().insert(seed, report.clone());
    report
}

/// The five kill instants of the matrix, from the fault-free run of the seed.
fn instants(base: &serde_json::Value) -> Vec<(String, &'static str)> {
    let wps = base["waypoints"].as_array().unwrap();
    let t1 = wps[0]["sim_time_s"].as_f64().unwrap();
    let t2 = wps[1]["sim_time_s"].as_f64().unwrap();
    // The waypoint whose decision was the first re-plan (or the last but one).
    let replan_at = base["route_calls"]
        .as_array()
        .unwrap()
        .iter()
        .skip(1)
        .find_map(|c| {
            let t = c["sim_time_s"].as_f64().unwrap();
            wps.iter()
                .position(|w| (w["sim_time_s"].as_f64().unwrap() - t).abs() < 1e-6)
        })
        .map_or(wps.len() - 1, |i| i + 1);
    vec![
        (format!("{}", (t1 + t2) / 2.0), "mid-edge"),
        ("waypoint:2".into(), "at a waypoint"),
        ("path:3".into(), "right after a publish"),
        ("route:1".into(), "during planning"),
        (format!("waypoint:{replan_at}"), "during re-planning"),
    ]
}

/// The report holds exactly one fault, of `kind` on `role`, detected `by`, and the role was
/// restarted once (no other role at all).
fn assert_one_fault<'r>(
    report: &'r serde_json::Value,
    role: &str,
    kind: &str,
    by: &str,
) -> &'r serde_json::Value {
    let faults = report["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{role}: {faults:?}");
    let f = &faults[0];
    assert_eq!(f["role"], role, "{f}");
    assert_eq!(f["kind"], kind, "{f}");
    assert_eq!(f["detected_by"], by, "{f}");
    for (r, n) in report["restarts"].as_object().unwrap() {
        let expected = u64::from(r == role);
        assert_eq!(
            n.as_u64(),
            Some(expected),
            "restarts of {r}: {}",
            report["restarts"]
        );
    }
    f
}

fn kill_matrix(role: &str) {
    for seed in [1, 2, 3] {
        let base = baseline(seed);
        for (when, what) in instants(&base) {
            let spec = format!("{role}@{when}");
            let (code, report, err) = run(&temp_dir("kill"), seed, &["--kill", &spec]);
            assert_eq!(code, Some(0), "seed {seed}, kill {spec} ({what}): {err}");
            let faults = report["faults"].as_array().unwrap();
            assert_eq!(faults.len(), 1, "seed {seed} {spec}: {faults:?}");
            let f = &faults[0];
            assert_eq!(f["detected_by"], "reaped");
            assert!(f["detection_ms"].as_f64().unwrap() < 50.0, "{f}");
            // A bound on recovery, not a speed target: ≈ 200–400 ms on an idle VM, 501 ms once
            // with both vCPUs busy elsewhere.
            assert!(f["recovery_ms"].as_f64().unwrap() < 1500.0, "{f}");
            assert_eq!(report["restarts"][role], 1);
            assert_eq!(
                strip(&report),
                strip(&base),
                "seed {seed}, kill {spec} ({what}): the report differs from the fault-free run"
            );
        }
    }
}

#[test]
fn killing_the_route_planner_anywhere_changes_nothing() {
    kill_matrix("route-planner");
}

#[test]
fn killing_the_path_planner_anywhere_changes_nothing() {
    kill_matrix("path-planner");
}

#[test]
fn killing_the_vehicle_emulator_anywhere_changes_nothing() {
    kill_matrix("vehicle-emulator");
}

#[test]
fn killing_any_role_during_a_hold_changes_nothing() {
    // Seed 86 starts with a hold of ≈ 839 s on a loiter before its first edge, reviewed
    // every 90 s (tests/stack_e2e.rs); kill each role in the middle of it.
    let seed = 86;
    let base = baseline(seed);
    // The first edge's path holds from its planning (t ≈ 0) for hold_s: the vehicle is on the
    // loiter at t = 400 exactly when 400 lies inside [planned, planned + hold_s], and the
    // first waypoint is reached only after the hold.
    let first = &base["path_calls"][0];
    let planned = first["sim_time_s"].as_f64().unwrap();
    let hold = first["hold_s"].as_f64().unwrap();
    assert!(
        planned < 400.0 && planned + hold > 400.0,
        "seed {seed} no longer holds over t = 400: {first}"
    );
    let reached = base["waypoints"][0]["sim_time_s"].as_f64().unwrap();
    assert!(
        reached > planned + hold,
        "{reached} vs hold to {}",
        planned + hold
    );
    for role in ["route-planner", "path-planner", "vehicle-emulator"] {
        let spec = format!("{role}@400");
        let (code, report, err) = run(&temp_dir("hold-kill"), seed, &["--kill", &spec]);
        assert_eq!(code, Some(0), "kill {spec}: {err}");
        assert_one_fault(&report, role, "sigkill", "reaped");
        assert_eq!(
            strip(&report),
            strip(&base),
            "kill {spec} during the hold: the report differs from the fault-free run"
        );
    }
}

#[test]
fn a_mid_edge_re_route_abandons_the_edge_and_survives_any_role_dying_at_it() {
    // Seed 271: on edge 9-14 a detour (T_path 2586 s for T_expected 1236 s) leaves too little
    // time to reach 14 and then home, so the vehicle stops and asks for a route from where it is.
    let seed = 271;
    let base = baseline(seed);
    let calls = base["route_calls"].as_array().unwrap();
    let k = calls
        .iter()
        .position(|c| c["reason"] == "mid_edge")
        .expect("seed 271 no longer re-routes mid-edge");
    let mid = &calls[k];
    let seq = mid["sequence"].as_array().unwrap();
    assert_eq!(
        seq[0], 0,
        "a mid-edge route starts at the virtual node 0: {mid}"
    );
    assert_eq!(mid["valid"], true, "{mid}");
    let t = mid["sim_time_s"].as_f64().unwrap();
    let paths = base["path_calls"].as_array().unwrap();
    // The edge being flown when it was abandoned, and the route's first leg from "here".
    let before = paths
        .iter()
        .rfind(|p| p["sim_time_s"].as_f64().unwrap() <= t && p["route_id"] != mid["version"])
        .unwrap();
    let abandoned: u64 = before["edge"]
        .as_str()
        .unwrap()
        .split('-')
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    let first_leg = paths
        .iter()
        .find(|p| p["route_id"] == mid["version"])
        .unwrap();
    assert_eq!(first_leg["edge"], format!("0-{}", seq[1]));
    assert_eq!(first_leg["feasible"], true);
    // The abandoned edge's end is never reached; the mission still ends home in time, clear.
    let reached: Vec<u64> = base["final_route"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_u64().unwrap())
        .collect();
    assert!(
        !reached.contains(&abandoned),
        "{reached:?} reached {abandoned}"
    );
    assert_eq!(base["success"], true);
    assert_eq!(base["collisions"], 0);
    assert!(base["t_remaining_s"].as_f64().unwrap() >= 0.0);
    // A role killed right as the re-route is published changes nothing.
    let route_no = mid["call_no"].as_u64().unwrap();
    for role in ["route-planner", "path-planner", "vehicle-emulator"] {
        let spec = format!("{role}@route:{route_no}");
        let (code, report, err) = run(&temp_dir("mid-kill"), seed, &["--kill", &spec]);
        assert_eq!(code, Some(0), "kill {spec}: {err}");
        assert_one_fault(&report, role, "sigkill", "reaped");
        assert_eq!(
            strip(&report),
            strip(&base),
            "kill {spec} at the mid-edge re-route"
        );
    }
}

#[test]
fn a_hung_role_is_detected_by_its_heartbeat_and_replaced() {
    let base = baseline(1);
    for role in ["route-planner", "path-planner", "vehicle-emulator"] {
        let spec = format!("{role}@waypoint:2");
        let (code, report, err) = run(&temp_dir("stop"), 1, &["--stop", &spec]);
        assert_eq!(code, Some(0), "{spec}: {err}");
        let f = assert_one_fault(&report, role, "sigstop", "heartbeat");
        // The liveness deadline is 250 ms and a role beats every 20 ms while it makes
        // progress, so a hang cannot be declared before 250 − 20 ms after the stop; how long
        // after the deadline it is seen depends on the load (a bound, not a speed target).
        let d = f["detection_ms"].as_f64().unwrap();
        assert!((230.0..2000.0).contains(&d), "{f}");
        // Recovery = detection + a fresh process opening its ≈ 20 iceoryx2 services and
        // beating (≈ 150–250 ms here: 380–490 ms in all for the emulator on an idle VM, 774 ms
        // once with both vCPUs busy elsewhere): a bound, not a speed target.
        assert!(f["recovery_ms"].as_f64().unwrap() < 1500.0, "{f}");
        assert_eq!(strip(&report), strip(&base), "{spec}");
    }
}

/// A mission whose `role` is the fixture process in `mode` (src/bin/auv-fixture.rs).
fn run_with_fixture(dir: &Path, role: &str, mode: &str) -> std::process::Output {
    let fixture = format!("{role}={}", fixture_bin().display());
    common::run_with_timeout(
        Command::new(stack_bin())
            .env("AUV_FIXTURE_MODE", mode)
            .args([
                "run",
                "--quiet",
                "--out",
                dir.to_str().unwrap(),
                "--exec",
                &fixture,
            ]),
        T,
    )
}

#[test]
fn a_crash_loop_gives_up_with_exit_code_3() {
    let dir = temp_dir("loop");
    let started = Instant::now();
    let out = run_with_fixture(&dir, "path-planner", "always-crash");
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("path-planner process keeps failing"), "{err}");
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "gave up promptly"
    );
    let report: serde_json::Value = read_report(&dir);
    assert_eq!(report["restarts"]["path-planner"], 5);
    assert_eq!(report["success"], false);
    // One fault: the first crash, seen by reaping it. The role never came back (no
    // replacement ever beat), so every later end belongs to it and it has no recovery.
    let faults = report["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{faults:?}");
    let f = &faults[0];
    assert_eq!(
        (&f["role"], &f["kind"], &f["detected_by"]),
        (&"path-planner".into(), &"crash".into(), &"reaped".into()),
        "{f}"
    );
    assert!(f["recovery_ms"].is_null(), "{f}");
}

#[test]
fn a_role_that_refuses_its_input_ends_the_run_with_exit_2_and_is_never_restarted() {
    let dir = temp_dir("bad-input");
    let out = run_with_fixture(&dir, "path-planner", "bad-input");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    // The role's own error line, in the launcher's.
    assert!(
        err.contains("path-planner process refused its input")
            && err.contains("--fixture-setting 42: refused on purpose"),
        "{err}"
    );
    assert!(!err.contains("keeps failing"), "{err}");
    let report = read_report(&dir);
    assert_eq!(
        report["restarts"]["path-planner"], 0,
        "{}",
        report["restarts"]
    );
    let faults = report["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 1, "{faults:?}");
}

#[test]
fn a_role_that_hangs_after_start_is_restarted_until_the_policy_gives_up() {
    let dir = temp_dir("hang");
    let out = run_with_fixture(&dir, "route-planner", "hang-after-init");
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("route-planner process keeps failing"), "{err}");
    let report: serde_json::Value = read_report(&dir);
    // The default policy: 5 restarts within its window, then it gives up. Every start hangs,
    // so every one of the six processes is declared hung by its heartbeat and killed.
    assert_eq!(report["restarts"]["route-planner"], 5);
    let faults = report["faults"].as_array().unwrap();
    assert_eq!(faults.len(), 6, "{faults:?}");
    for f in faults {
        assert_eq!(f["role"], "route-planner", "{f}");
        assert_eq!(f["detected_by"], "heartbeat", "{f}");
    }
    for role in ["path-planner", "vehicle-emulator"] {
        assert_eq!(report["restarts"][role], 0, "{role}");
    }
}

fn pid_alive(pid: i32) -> bool {
    // A zombie (reparented, not yet reaped by init) no longer runs.
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| {
            let state = s
                .rsplit(')')
                .next()
                .unwrap_or("")
                .split_whitespace()
                .next()
                .unwrap_or("");
            state != "Z" && state != "X"
        })
        .unwrap_or(false)
}

fn children_of(pid: u32) -> Vec<i32> {
    std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children"))
        .unwrap_or_default()
        .split_whitespace()
        .filter_map(|p| p.parse().ok())
        .collect()
}

#[test]
fn a_killed_launcher_leaves_no_orphans_and_the_next_run_starts_cleanly() {
    let dir = temp_dir("orphans");
    let mut launcher = ChildGuard::spawn(Command::new(stack_bin()).args([
        "run",
        "--quiet",
        "--realtime",
        "20",
        "--out",
        dir.to_str().unwrap(),
    ]));
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut kids = Vec::new();
    while kids.len() < 3 && Instant::now() < deadline {
        kids = children_of(launcher.pid());
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(kids.len(), 3, "the launcher started three roles");
    std::thread::sleep(Duration::from_millis(500));
    let pid = nix::unistd::Pid::from_raw(launcher.pid() as i32);
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGKILL).unwrap();
    assert!(launcher.wait_timeout(Duration::from_secs(10)).is_some());
    let deadline = Instant::now() + Duration::from_secs(5);
    while kids.iter().any(|k| pid_alive(*k)) && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    for k in &kids {
        assert!(!pid_alive(*k), "child {k} outlived the launcher");
    }
    let (code, report, err) = run(&temp_dir("after"), 1, &[]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(report["success"], true);
}

#[test]
fn a_process_with_the_wrong_payload_type_gets_a_clear_error() {
    let run_id = unique_run_id("types");
    let dir = temp_dir("types");
    let mut launcher = ChildGuard::spawn(
        Command::new(stack_bin())
            .args([
                "run",
                "--quiet",
                "--realtime",
                "200",
                "--run-id",
                &run_id,
                "--out",
                dir.to_str().unwrap(),
            ])
            .stdout(std::process::Stdio::null()),
    );
    // Until the route service exists, the fixture's open fails as "does not exist"; once
    // the route planner created it, the type check must refuse the open.
    let deadline = Instant::now() + Duration::from_secs(60);
    let err = loop {
        let out = common::run_with_timeout(
            Command::new(fixture_bin()).args(["wrong-type", "--run-id", &run_id]),
            Duration::from_secs(30),
        );
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        if !err.contains("DoesNotExist") {
            break err;
        }
        assert!(
            Instant::now() < deadline,
            "the route service never appeared: {err}"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(err.contains("IncompatibleTypes"), "{err}");
    let status = launcher.wait_timeout(T).expect("mission ends");
    assert!(status.success(), "the stack is unaffected");
}

#[test]
fn a_planning_call_of_several_seconds_is_not_a_hang() {
    // A swarm 500 times the paper's, run to its last iteration: the first path call alone
    // takes seconds of CPU (≈ 5 s on this VM), twenty times the 250 ms liveness deadline.
    let dir = temp_dir("long-call");
    let mission = dir.join("big-swarm.toml");
    let text = shared_types::mission::PAPER_MISSION_TOML
        .replacen(
            "[path_planner]\nparticles = 80\niterations = 100",
            "[path_planner]\nparticles = 4000\niterations = 1000",
            1,
        )
        .replacen("stall_iterations = 20", "stall_iterations = 0", 1);
    assert!(text.contains("particles = 4000") && text.contains("stall_iterations = 0"));
    std::fs::write(&mission, text).unwrap();
    let out_dir = dir.join("run");
    let out = stack(
        &[
            "run",
            "--lockstep",
            "--quiet",
            "--no-plots",
            "--mission",
            mission.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
            "--timeout",
            "15",
        ],
        T,
    );
    // What matters is that nothing was declared hung while the planner worked: the mission
    // ends in time (0) or, at this swarm size on this VM, is given up after 15 s (3).
    let code = out.status.code();
    assert!(
        matches!(code, Some(0) | Some(3)),
        "{code:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = read_report(&out_dir);
    // The call is long by construction: no stall rule, so every one of the 4000 particles
    // is scored in each of the 1000 iterations — 4 million cost evaluations, against the
    // ≈ 8000 of the paper's swarm that take milliseconds. It must outlast the liveness
    // deadline (250 ms) for the test to mean anything.
    let first = report["path_calls"][0]["cpu_ms"]
        .as_f64()
        .expect("a path call");
    assert!(
        first > 250.0,
        "the call took {first} ms: not longer than the liveness deadline"
    );
    assert_eq!(
        report["faults"],
        serde_json::json!([]),
        "{}",
        report["faults"]
    );
    for role in ["route-planner", "path-planner", "vehicle-emulator"] {
        assert_eq!(report["restarts"][role], 0, "{role}");
    }
}

/// The test process itself killed (a harness timed out, or a user's `pkill`): its drops never
/// run, so only the kernel can take its children down with it.
#[test]
fn a_killed_test_process_leaves_no_child_behind() {
    let dir = temp_dir("orphan");
    let pid_file = dir.join("child.pid");
    let mut spawner = ChildGuard::spawn(
        Command::new(std::env::current_exe().unwrap())
            .args(["--ignored", "--exact", "spawn_a_child_and_wait"])
            .args(["--test-threads", "1"])
            .env(SPAWNER_PID_FILE, &pid_file)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null()),
    );
    let deadline = Instant::now() + Duration::from_secs(60);
    let child: i32 = loop {
        if let Some(pid) = std::fs::read_to_string(&pid_file)
            .ok()
            .and_then(|s| s.trim().parse().ok())
        {
            break pid;
        }
        assert!(
            Instant::now() < deadline,
            "the spawner never started its child"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(is_running(child), "the child is running before the kill");
    let spawner_pid = nix::unistd::Pid::from_raw(spawner.pid() as i32);
    nix::sys::signal::kill(spawner_pid, nix::sys::signal::Signal::SIGKILL).unwrap();
    assert!(spawner.wait_timeout(Duration::from_secs(10)).is_some());
    let deadline = Instant::now() + Duration::from_secs(5);
    while is_running(child) {
        assert!(
            Instant::now() < deadline,
            "child {child} outlived the killed test process"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
}

const SPAWNER_PID_FILE: &str = "AUV_TEST_SPAWNER_PID_FILE";

/// Run only by `a_killed_test_process_leaves_no_child_behind`, in a copy of this binary: a
/// test that starts a long-lived child through [`ChildGuard`], says which, and waits.
#[test]
#[ignore = "a fixture of a_killed_test_process_leaves_no_child_behind"]
fn spawn_a_child_and_wait() {
    let Ok(pid_file) = std::env::var(SPAWNER_PID_FILE) else {
        eprintln!("skipped: a fixture of a_killed_test_process_leaves_no_child_behind, run by it");
        return;
    };
    let child = ChildGuard::spawn(Command::new("sleep").arg("120"));
    std::fs::write(pid_file, child.pid().to_string()).unwrap();
    std::thread::sleep(Duration::from_secs(120));
}

/// Alive and not a zombie (a reaped or dying process no longer counts).
fn is_running(pid: i32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .ok()
        .and_then(|s| {
            let state = s.rsplit_once(')')?.1.split_whitespace().next()?.to_string();
            Some(state != "Z" && state != "X")
        })
        .unwrap_or(false)
}
