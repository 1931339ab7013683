//! Trust on the bus, through the real binaries: only the run's key holder can speak, only
//! one writer per topic, nothing a message says can crash or stall a role, and every file a
//! run creates is its user's alone.

mod common;

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use common::{
    ChildGuard, FAULT_FIELDS, TIMING_FIELDS, fixture_bin, read_report, stack, stack_bin, strip,
    temp_dir, unique_run_id,
};

const T: Duration = Duration::from_secs(240);

/// A lockstep mission of `seed`, with extra arguments; (exit code, report, stderr).
fn mission(
    dir: &Path,
    run_id: &str,
    seed: u64,
    extra: &[&str],
    env: &[(&str, &str)],
) -> (Option<i32>, serde_json::Value, String) {
    let seed = seed.to_string();
    let mut args = vec![
        "run",
        "--lockstep",
        "--quiet",
        "--no-plots",
        "--seed",
        &seed,
        "--run-id",
        run_id,
        "--out",
        dir.to_str().unwrap(),
        "--timeout",
        "90",
    ];
    args.extend_from_slice(extra);
    let mut cmd = Command::new(stack_bin());
    cmd.args(&args);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = common::run_with_timeout(&mut cmd, T);
    (
        out.status.code(),
        read_report(dir),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// A report without timing, faults and rejections: the mission itself. (The emulator's
/// prediction counters stay with the genuine emulator inside the man-in-the-middle fixture.)
fn mission_only(v: &serde_json::Value) -> serde_json::Value {
    strip(
        v,
        &[TIMING_FIELDS, FAULT_FIELDS, &["rejected", "prediction"]],
    )
}

fn rejected(report: &serde_json::Value, message: &str, kind: &str) -> u64 {
    report["rejected"][message][kind].as_u64().unwrap_or(0)
}

/// The fixture replaces `role` as a man in the middle that injects `mode`; the mission must
/// be the fault-free one, and the injected messages rejected as `message`/`kind`.
fn rogue_in_the_middle(role: &str, mode: &str, message: &str, kind: &str) {
    let (code, base, err) = mission(&temp_dir("trust-base"), &unique_run_id("tb"), 2, &[], &[]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        base["rejected"].as_object().unwrap().is_empty(),
        "{}",
        base["rejected"]
    );
    let dir = temp_dir("rogue");
    let exec = format!("{role}={}", fixture_bin().display());
    let env_mode = format!("rogue-{mode}");
    let (code, report, err) = mission(
        &dir,
        &unique_run_id("rg"),
        2,
        &["--exec", &exec],
        &[("AUV_FIXTURE_MODE", &env_mode)],
    );
    assert_eq!(code, Some(0), "{mode}: {err}");
    assert!(
        rejected(&report, message, kind) > 0,
        "{mode}: no {message}/{kind} rejections: {}",
        report["rejected"]
    );
    assert_eq!(mission_only(&report), mission_only(&base), "{mode}");
}

#[test]
fn a_forged_success_without_the_key_is_rejected_and_changes_nothing() {
    rogue_in_the_middle(
        "vehicle-emulator",
        "fake-success",
        "MissionProgress",
        "unauthenticated",
    );
}

#[test]
fn replayed_genuine_samples_are_rejected_and_change_nothing() {
    rogue_in_the_middle("vehicle-emulator", "replay", "MissionProgress", "replayed");
}

#[test]
fn a_keyed_snapshot_for_a_route_nobody_planned_neither_stalls_nor_changes_anything() {
    rogue_in_the_middle(
        "vehicle-emulator",
        "unknown-snapshot",
        "ObstacleSnapshot",
        "route_version",
    );
}

#[test]
fn a_keyed_route_version_from_the_future_is_rejected_and_changes_nothing() {
    rogue_in_the_middle("route-planner", "future-route", "Route", "version");
}

/// Whether a node named `name` is alive in `run_id`.
fn node_alive(run_id: &str, name: &str) -> bool {
    let run = shared_types::ipc::RunId::new(run_id).unwrap();
    shared_types::ipc::list_nodes(&run)
        .map(|ns| ns.iter().any(|n| n.alive && n.name == name))
        .unwrap_or(false)
}

/// Kill the route planner at waypoint 2 of a seed-1 run while a rogue waits for its `route`
/// publisher slot: the run's id, directory and exit status.
fn run_with_a_slot_grabber(tag: &str) -> (String, std::path::PathBuf, Option<i32>) {
    let run_id = unique_run_id(tag);
    let dir = temp_dir(tag);
    let mut launcher = ChildGuard::spawn(
        Command::new(stack_bin())
            .args([
                "run",
                "--realtime",
                "300",
                "--quiet",
                "--no-plots",
                "--seed",
                "1",
                "--run-id",
                &run_id,
                "--out",
                dir.to_str().unwrap(),
                "--kill",
                "route-planner@waypoint:2",
            ])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null()),
    );
    // The rogue joins once the route planner has decided (its publisher exists then): it can
    // only take the slot after the kill.
    let start = Instant::now();
    while !dir.join("route-planner.state.json").exists() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the route planner never came up"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let _rogue = ChildGuard::spawn(Command::new(fixture_bin()).args([
        "rogue",
        "grab-slot",
        "--run-id",
        &run_id,
        "--topic",
        "route",
        "--hold-ms",
        "60000",
    ]));
    let status = launcher.wait_timeout(T).expect("the run ends");
    (run_id, dir, status.code())
}

#[test]
fn a_publisher_that_takes_a_dead_roles_slot_ends_the_run_naming_the_topic() {
    // Who takes the free slot first, the rogue or the role's replacement, is up to the
    // scheduler (on a loaded host the replacement sometimes wins). When the replacement wins
    // the mission goes on as after any kill; try again until the rogue has the slot.
    const TRIES: usize = 3;
    let mut grabbed = None;
    for k in 0..TRIES {
        let (run_id, dir, code) = run_with_a_slot_grabber(&format!("grab{k}"));
        if code == Some(0) {
            let report = read_report(&dir);
            assert_eq!(report["success"], true);
            assert_eq!(
                report["restarts"]["route-planner"], 1,
                "{}",
                report["restarts"]
            );
            continue;
        }
        assert_eq!(code, Some(3));
        grabbed = Some((run_id, dir));
        break;
    }
    let (run_id, dir) =
        grabbed.unwrap_or_else(|| panic!("the rogue never took the slot in {TRIES} runs"));
    let report = read_report(&dir);
    let log = std::fs::read_to_string(dir.join("route-planner.log")).unwrap();
    assert!(
        log.contains(&format!("auv/{run_id}/route")) && log.contains("publisher slot is held"),
        "{log}"
    );
    // Nothing lost: the report holds the mission up to the fault, the state files are whole.
    assert_eq!(
        report["faults"][0]["kind"], "sigkill",
        "{}",
        report["faults"]
    );
    assert!(report["waypoints"].as_array().unwrap().len() >= 2);
    for f in [
        "route-planner.state.json",
        "path-planner.state.json",
        "emulator.checkpoint.json",
    ] {
        let bytes = std::fs::read(dir.join(f)).unwrap();
        serde_json::from_slice::<serde_json::Value>(&bytes).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
}

/// Every file of run `run_id` under iceoryx2's directories, with its mode.
fn iceoryx2_files(run_id: &str) -> Vec<(String, u32)> {
    let prefix = format!("auv_{run_id}_");
    let mut out = Vec::new();
    // Shared memory and, below it, iceoryx2's node and service files (`ICEORYX2_ROOT`).
    assert!(shared_types::ipc::ICEORYX2_ROOT.starts_with("/dev/shm/"));
    let mut dirs = vec![std::path::PathBuf::from("/dev/shm")];
    while let Some(d) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            let Ok(meta) = std::fs::symlink_metadata(&p) else {
                continue;
            };
            if meta.is_dir() {
                dirs.push(p);
            } else if p
                .file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(&prefix))
            {
                out.push((p.display().to_string(), meta.permissions().mode() & 0o777));
            }
        }
    }
    out
}

/// Where this test runs as root (CI), read `paths` as another user (uid 65534): every read
/// must be refused. As an ordinary user there is no other user to switch to.
fn other_user_cannot_read<'a>(paths: impl Iterator<Item = &'a str>) {
    if nix::unistd::geteuid().as_raw() != 0 || !Path::new("/usr/bin/setpriv").exists() {
        common::skipped(
            "the other-user read check",
            "not root (or no setpriv): there is no other user to read as",
        );
        return;
    }
    let mut checked = 0;
    for p in paths {
        let out = Command::new("/usr/bin/setpriv")
            .args(["--reuid=65534", "--regid=65534", "--clear-groups", "cat", p])
            .output()
            .unwrap();
        assert!(!out.status.success(), "another user read {p}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains("Permission denied"),
            "{p}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        checked += 1;
    }
    assert!(checked > 0);
}

fn run_dir_entries(dir: &Path) -> Vec<(String, u32, bool)> {
    let mut out = Vec::new();
    let mut dirs = vec![dir.to_path_buf()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let meta = e.metadata().unwrap();
            out.push((
                e.path().display().to_string(),
                meta.permissions().mode() & 0o777,
                meta.is_dir(),
            ));
            if meta.is_dir() {
                dirs.push(e.path());
            }
        }
    }
    out
}

#[test]
fn every_file_a_run_creates_is_owner_only_whatever_the_umask_and_whoever_creates_it() {
    let run_id = unique_run_id("perm");
    let parent = temp_dir("perm");
    let dir = parent.join("run");
    let sh = |cmd: String| {
        let mut c = Command::new("sh");
        c.args(["-c", &format!("umask 000; exec {cmd}")]);
        c
    };
    // The rogue creates every service first, with a permissive umask too.
    let mut rogue = ChildGuard::spawn(&mut sh(format!(
        "{} rogue open-services --run-id {run_id} --hold-ms 8000",
        fixture_bin().display()
    )));
    let start = Instant::now();
    while !node_alive(&run_id, "rogue-open") {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the rogue never came up"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut launch = sh(format!(
        "{} run --realtime 600 --quiet --no-plots --seed 1 --run-id {run_id} --out {}",
        stack_bin().display(),
        dir.display()
    ));
    let mut launcher = ChildGuard::spawn(launch.stdout(std::process::Stdio::null()));
    // Look while the mission flies (every role and the launcher have joined).
    let start = Instant::now();
    while ![
        "route-planner",
        "path-planner",
        "vehicle-emulator",
        "launcher",
    ]
    .iter()
    .all(|n| node_alive(&run_id, n))
    {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the stack never came up"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    let files = iceoryx2_files(&run_id);
    assert!(files.len() > 20, "{files:?}");
    for (path, mode) in &files {
        // iceoryx2 creates its per-prefix node counter with global access on purpose
        // (docs/SECURITY.md); it holds a node count, no mission data.
        if path.ends_with(".global_mgmt") {
            assert_eq!(*mode, 0o666, "{path}");
            continue;
        }
        assert_eq!(mode & 0o077, 0, "{path} is mode {mode:03o}");
    }
    assert_eq!(
        files
            .iter()
            .filter(|(p, _)| p.ends_with(".global_mgmt"))
            .count(),
        1
    );
    let status = launcher.wait_timeout(T).expect("mission ends");
    assert!(status.success());
    // The rogue held its services for its 8 s and left without an error of its own.
    let rogue_status = rogue
        .wait_timeout(Duration::from_secs(20))
        .expect("the rogue ends");
    assert!(rogue_status.success(), "{rogue_status}");
    let entries = run_dir_entries(&dir);
    assert!(entries.iter().any(|e| e.0.ends_with("report.json")));
    for (path, mode, is_dir) in &entries {
        assert_eq!(mode & 0o077, 0, "{path} is mode {mode:03o} (dir: {is_dir})");
    }
    other_user_cannot_read(entries.iter().filter(|e| !e.2).map(|e| e.0.as_str()));
    let top = std::fs::metadata(&dir).unwrap().permissions().mode() & 0o777;
    assert_eq!(top, 0o700);
}

#[test]
fn a_role_without_a_key_or_with_a_shared_key_file_refuses_to_start() {
    let dir = temp_dir("nokey");
    let run_id = unique_run_id("nokey");
    let out = stack(
        &["route-planner", "--run-id", &run_id],
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--key-file"));
    let key = dir.join("run.key");
    assert!(
        stack(&["keygen", key.to_str().unwrap()], Duration::from_secs(30))
            .status
            .success()
    );
    // keygen never overwrites a key.
    let again = stack(&["keygen", key.to_str().unwrap()], Duration::from_secs(30));
    assert_eq!(again.status.code(), Some(2));
    std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o644)).unwrap();
    let out = stack(
        &[
            "route-planner",
            "--run-id",
            &run_id,
            "--key-file",
            key.to_str().unwrap(),
        ],
        Duration::from_secs(30),
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("owner-only") && err.contains("chmod 600"),
        "{err}"
    );
}
