//! Off the host: `run --split` (emulator and planners in two iceoryx2 domains joined only by
//! two zenoh bridges over loopback TCP) must give the single-host report, survive a bridge
//! being killed, open no socket but the named endpoint, and refuse frames of another layout.

mod common;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{
    ChildGuard, FAULT_FIELDS, TIMING_FIELDS, free_port, read_report, stack, stack_bin, temp_dir,
    unique_run_id,
};

const T: Duration = Duration::from_secs(240);

fn run(dir: &Path, seed: u64, extra: &[&str]) -> (Option<i32>, serde_json::Value, String) {
    let seed = seed.to_string();
    let run_id = unique_run_id("link");
    let mut args = vec![
        "run",
        "--lockstep",
        "--quiet",
        "--no-plots",
        "--no-mcap",
        "--seed",
        &seed,
        "--run-id",
        &run_id,
        "--out",
        dir.to_str().unwrap(),
        "--timeout",
        "90",
    ];
    args.extend_from_slice(extra);
    let out = stack(&args, T);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    (out.status.code(), read_report(dir), stderr)
}

/// A fresh run key in `dir`.
fn keygen(dir: &Path) -> std::path::PathBuf {
    let key = dir.join("run.key");
    assert!(
        stack(&["keygen", key.to_str().unwrap()], T)
            .status
            .success()
    );
    key
}

/// A bridge's statistics file in `dir` (the last one written for that role).
fn bridge_counters(dir: &Path, role: &str) -> Vec<serde_json::Value> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if name.starts_with(&format!("stats-{role}-")) {
            let v: serde_json::Value =
                serde_json::from_slice(&std::fs::read(e.path()).unwrap()).unwrap();
            out.push(v);
        }
    }
    out
}

#[test]
fn a_split_run_gives_the_single_host_report() {
    for seed in [1, 4] {
        let (code, single, err) = run(&temp_dir("single"), seed, &[]);
        assert_eq!(code, Some(0), "single-host seed {seed}: {err}");
        let dir = temp_dir("split");
        let (code, split, err) = run(&dir, seed, &["--split"]);
        assert_eq!(code, Some(0), "split seed {seed}: {err}");
        let without = |r: &serde_json::Value| common::strip(r, &[TIMING_FIELDS, &["restarts"]]);
        assert_eq!(without(&split), without(&single), "seed {seed}");
        // Both bridges ran, nothing restarted, nothing was lost or refused (a repeat — a
        // frame both live and in a peer's cache at start-up — is dropped, not delivered).
        for role in ["bridge-front", "bridge-back"] {
            assert_eq!(split["restarts"][role], 0, "seed {seed}: {role}");
            let stats = bridge_counters(&dir, role);
            assert_eq!(stats.len(), 1, "seed {seed}: one {role} process");
            let c = &stats[0]["counters"];
            assert!(c["to_link"].as_u64().unwrap() > 0, "{role}: {c}");
            assert!(c["from_link"].as_u64().unwrap() > 0, "{role}: {c}");
            assert_eq!(c["lost"], 0, "{role}: {c}");
        }
        // What one bridge sent is what the other delivered (vehicle states aside, which no
        // back-seat process subscribes to).
        let back = &bridge_counters(&dir, "bridge-back")[0]["counters"];
        let front = &bridge_counters(&dir, "bridge-front")[0]["counters"];
        assert_eq!(back["to_link"], front["from_link"], "seed {seed}");
    }
}

#[test]
fn killing_a_bridge_mid_mission_leaves_the_report_unchanged() {
    let seed = 2;
    let (code, base, err) = run(&temp_dir("base"), seed, &[]);
    assert_eq!(code, Some(0), "{err}");
    let wps = base["waypoints"].as_array().unwrap();
    let mid =
        (wps[1]["sim_time_s"].as_f64().unwrap() + wps[2]["sim_time_s"].as_f64().unwrap()) / 2.0;
    for kill in [
        format!("bridge-back@{mid}"),
        "bridge-front@waypoint:3".to_string(),
        "bridge-back@path:4".to_string(),
    ] {
        let dir = temp_dir("kill");
        let (code, report, err) = run(&dir, seed, &["--split", "--kill", &kill]);
        assert_eq!(code, Some(0), "--kill {kill}: {err}");
        assert_eq!(
            common::strip(&report, &[TIMING_FIELDS, FAULT_FIELDS]),
            common::strip(&base, &[TIMING_FIELDS, FAULT_FIELDS]),
            "--kill {kill}"
        );
        let role = kill.split('@').next().unwrap();
        assert_eq!(report["restarts"][role], 1, "--kill {kill}");
        let fault = &report["faults"][0];
        assert_eq!(fault["role"], role);
        assert!(fault["recovery_ms"].as_f64().is_some(), "{fault}");
        // The restarted bridge (the killed one wrote no statistics) resumed where the dead
        // one stopped: it asked its peer for what it missed, and lost nothing.
        let stats = bridge_counters(&dir, role);
        assert_eq!(stats.len(), 1, "--kill {kill}");
        let c = &stats[0]["counters"];
        assert!(c["syncs"].as_u64().unwrap() >= 1, "--kill {kill}: {c}");
        assert_eq!(c["lost"], 0, "--kill {kill}: {c}");
    }
    // A bridge only exists in a split run.
    let (code, _, err) = run(&temp_dir("nobridge"), seed, &["--kill", "bridge-back@100"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("bridge-back"), "{err}");
}

/// Socket inodes of `pid` (from its file descriptors).
fn socket_inodes(pid: u32) -> BTreeSet<u64> {
    let mut out = BTreeSet::new();
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return out;
    };
    for fd in fds.flatten() {
        if let Ok(target) = std::fs::read_link(fd.path()) {
            let t = target.to_string_lossy().to_string();
            if let Some(n) = t.strip_prefix("socket:[").and_then(|r| r.strip_suffix(']')) {
                out.insert(n.parse().unwrap());
            }
        }
    }
    out
}

/// (local, remote) "ADDR:PORT" in hex as /proc/net/* prints them, by inode.
fn net_table(name: &str) -> Vec<(u64, String, String)> {
    let text = std::fs::read_to_string(format!("/proc/net/{name}")).unwrap_or_default();
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            Some((
                f.get(9)?.parse().ok()?,
                f.get(1)?.to_string(),
                f.get(2)?.to_string(),
            ))
        })
        .collect()
}

/// Every socket of `pid` is a Unix socket (iceoryx2's events) or TCP between 127.0.0.1
/// endpoints with `port` at one end.
fn assert_only_loopback_tcp_on(pid: u32, port: u16) -> usize {
    let unix: BTreeSet<u64> = std::fs::read_to_string("/proc/net/unix")
        .unwrap_or_default()
        .lines()
        .skip(1)
        .filter_map(|l| l.split_whitespace().nth(6)?.parse().ok())
        .collect();
    let tcp = net_table("tcp");
    let others: Vec<(u64, String, String)> = ["tcp6", "udp", "udp6", "raw", "raw6"]
        .iter()
        .flat_map(|t| net_table(t))
        .collect();
    let loopback_port = format!("0100007F:{port:04X}");
    let mut tcp_sockets = 0;
    for inode in socket_inodes(pid) {
        if unix.contains(&inode) {
            continue;
        }
        assert!(
            !others.iter().any(|(i, ..)| *i == inode),
            "process {pid} has a non-IPv4-TCP socket (inode {inode}): UDP, IPv6 or raw"
        );
        let Some((_, local, remote)) = tcp.iter().find(|(i, ..)| *i == inode) else {
            // Closed between the two reads.
            continue;
        };
        assert!(local.starts_with("0100007F:"), "socket on {local}");
        assert!(
            remote == "00000000:0000" || remote.starts_with("0100007F:"),
            "connection to {remote}"
        );
        assert!(
            *local == loopback_port || *remote == loopback_port,
            "TCP socket {local} -> {remote} not on the named port {port}"
        );
        tcp_sockets += 1;
    }
    tcp_sockets
}

#[test]
fn bridges_open_only_the_named_loopback_endpoint_and_refuse_foreign_frames() {
    let dir = temp_dir("sockets");
    let key = keygen(&dir);
    let run_id = unique_run_id("sock");
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let bridge = |side: &str, flag: &str, seat: &str, log: &str| {
        let log = std::fs::File::create(dir.join(log)).unwrap();
        ChildGuard::spawn(
            Command::new(stack_bin())
                .args([
                    "bridge",
                    "--run-id",
                    &run_id,
                    "--seat",
                    seat,
                    "--key-file",
                    key.to_str().unwrap(),
                    "--vehicle",
                    "v1",
                    "--side",
                    side,
                    flag,
                    &endpoint,
                ])
                .stdout(Stdio::null())
                .stderr(Stdio::from(log)),
        )
    };
    let front = bridge("front", "--listen", "front", "front.log");
    let back = bridge("back", "--connect", "back", "back.log");
    // Up and connected: each has its TCP socket(s) on the port.
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let f = assert_only_loopback_tcp_on(front.pid(), port);
        let b = assert_only_loopback_tcp_on(back.pid(), port);
        if f >= 2 && b >= 1 {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "bridges not connected: front {f} TCP sockets, back {b}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    // Still only those after a while (no late scouting or gossip).
    std::thread::sleep(Duration::from_millis(1500));
    assert_only_loopback_tcp_on(front.pid(), port);
    assert_only_loopback_tcp_on(back.pid(), port);

    // A peer of another build (its layout hash differs) and a peer that does not sign: both
    // refused by name, and the bridge keeps running.
    let out = common::run_with_timeout(
        Command::new(common::fixture_bin()).args([
            "rogue",
            "link-peer",
            "--connect",
            &endpoint,
            "--vehicle",
            "v1",
        ]),
        T,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let deadline = Instant::now() + Duration::from_secs(10);
    let log = loop {
        let log = std::fs::read_to_string(dir.join("front.log")).unwrap();
        if (log.contains("layout_mismatch") && log.contains("unauthenticated"))
            || Instant::now() > deadline
        {
            break log;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(
        log.contains("refused Route from the link (layout_mismatch)")
            && log.contains("topic route"),
        "{log}"
    );
    assert!(log.contains("(unauthenticated)"), "{log}");
    let mut front = front;
    assert!(
        front.wait_timeout(Duration::from_millis(300)).is_none(),
        "the front bridge died of a foreign frame: {log}"
    );
    drop(back);
}

#[test]
fn a_shore_monitor_shows_every_vehicle_on_the_network() {
    let dir = temp_dir("shore");
    let key = keygen(&dir);
    let links = [free_port(), free_port()].map(|p| format!("tcp/127.0.0.1:{p}"));
    let monitor_out = dir.join("monitor.out");
    let mut monitor = ChildGuard::spawn(
        Command::new(stack_bin())
            .args([
                "monitor",
                "--connect",
                &links[0],
                "--connect",
                &links[1],
                "--key-file",
                key.to_str().unwrap(),
                "--vehicles",
                "2",
                "--timeout",
                "200",
            ])
            .stdout(std::fs::File::create(&monitor_out).unwrap())
            .stderr(Stdio::null()),
    );
    // Two vehicles with their own missions (seeds), one fleet key.
    let missions: Vec<_> = [("v1", 1), ("v2", 3)]
        .iter()
        .zip(&links)
        .map(|((name, seed), link)| {
            let out = dir.join(name);
            let child = ChildGuard::spawn(
                Command::new(stack_bin())
                    .args([
                        "run",
                        "--quiet",
                        "--no-plots",
                        "--no-mcap",
                        "--split",
                        "--vehicle",
                        name,
                        "--link",
                        link,
                        "--seed",
                        &seed.to_string(),
                        "--key-file",
                        key.to_str().unwrap(),
                        "--run-id",
                        &unique_run_id(name),
                        "--out",
                        out.to_str().unwrap(),
                    ])
                    .stdout(Stdio::null())
                    .stderr(Stdio::null()),
            );
            (name.to_string(), out, child)
        })
        .collect();
    for (name, _, mut child) in missions {
        let status = child.wait_timeout(T).expect("mission timed out");
        assert!(status.success(), "{name}");
    }
    let status = monitor.wait_timeout(Duration::from_secs(60));
    let text = std::fs::read_to_string(&monitor_out).unwrap();
    assert!(status.is_some_and(|s| s.success()), "monitor: {text}");
    assert!(text.contains("2 vehicle(s), every mission over"), "{text}");
    for (name, seed) in [("v1", 1), ("v2", 3)] {
        let report = read_report(&dir.join(name));
        assert_eq!(report["status"], "succeeded", "{name} (seed {seed})");
        let last = text
            .lines()
            .rfind(|l| l.starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("no line for {name}: {text}"));
        // The shore's last word on each vehicle is its report's outcome.
        let weight = report["total_weight"].as_f64().unwrap();
        assert!(last.contains("succeeded"), "{last}");
        assert!(
            last.contains(&format!("weight {weight:>5}")),
            "{last} vs {weight}"
        );
        let dest = report["waypoints"].as_array().unwrap().last().unwrap()["waypoint"]
            .as_u64()
            .unwrap();
        assert!(
            last.contains(&format!("waypoint {dest:>3}")),
            "{last} vs {dest}"
        );
        // The back seat's routes reach the shore through the front seat's bridge.
        let routes = report["route_calls"].as_array().unwrap().len();
        assert!(
            last.contains(&format!("route v{routes:<3}")),
            "{last} vs {routes} route calls"
        );
    }
}

#[test]
fn a_link_outage_at_the_vehicles_pace_is_survived() {
    // The back bridge killed and its restart held for 1.5 s (the supervisor's back-off) while
    // the mission flies at 300× real time: 450 s of mission time without the link.
    let dir = temp_dir("outage");
    let printed = stack(&["mission", "--print"], T);
    assert!(printed.status.success());
    let mut mission = String::from_utf8(printed.stdout).unwrap();
    let default = "bridge = { policy = \"on-failure\", max_restarts = 5, window_s = 60.0, backoff_initial_ms = 20, backoff_max_ms = 2000 }";
    assert!(
        mission.contains(default),
        "the embedded mission's bridge policy changed"
    );
    mission = mission.replace(
        default,
        "bridge = { policy = \"on-failure\", max_restarts = 5, window_s = 60.0, backoff_initial_ms = 1500, backoff_max_ms = 1500 }",
    );
    let file = dir.join("outage.toml");
    std::fs::write(&file, mission).unwrap();
    let out_dir = dir.join("run");
    let run_id = unique_run_id("outage");
    let out = stack(
        &[
            "run",
            "--quiet",
            "--no-plots",
            "--no-mcap",
            "--split",
            "--mission",
            file.to_str().unwrap(),
            "--realtime",
            "300",
            "--kill",
            "bridge-back@3000",
            "--run-id",
            &run_id,
            "--out",
            out_dir.to_str().unwrap(),
            "--timeout",
            "120",
        ],
        T,
    );
    let report = read_report(&out_dir);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(report["status"], "succeeded");
    assert_eq!(report["collisions"], 0);
    assert_eq!(report["restarts"]["bridge-back"], 1);
    let fault = &report["faults"][0];
    assert!(
        fault["recovery_ms"].as_f64().unwrap() >= 1500.0,
        "the outage lasted the held back-off: {fault}"
    );
    // Both ends re-synchronised from each other's caches after the outage.
    for role in ["bridge-front", "bridge-back"] {
        let stats = bridge_counters(&out_dir, role);
        assert!(
            stats
                .iter()
                .any(|s| s["counters"]["syncs"].as_u64().unwrap() >= 1),
            "{role}: {stats:?}"
        );
    }
}

#[test]
fn a_bridge_started_by_hand_beside_a_single_host_run_serves_it_to_peers() {
    let dir = temp_dir("beside");
    let key = keygen(&dir);
    let run_id = unique_run_id("beside");
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let out = dir.join("run");
    let mut mission = ChildGuard::spawn(
        Command::new(stack_bin())
            .args([
                "run",
                "--quiet",
                "--no-plots",
                "--no-mcap",
                "--realtime",
                "400",
                "--key-file",
                key.to_str().unwrap(),
                "--run-id",
                &run_id,
                "--out",
                out.to_str().unwrap(),
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    // Beside a *running* mission: its planners hold their topics' publisher slots (a bridge
    // that came first would take them and be the run's foreign writer). The route planner
    // saves its state before its first route is visible.
    let deadline = Instant::now() + Duration::from_secs(30);
    while !out.join("route-planner.state.json").exists() {
        assert!(Instant::now() < deadline, "the run did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    let bridge_log = dir.join("bridge.log");
    let _bridge = ChildGuard::spawn(
        Command::new(stack_bin())
            .args([
                "bridge",
                "--run-id",
                &run_id,
                "--key-file",
                key.to_str().unwrap(),
                "--vehicle",
                "v1",
                "--side",
                "front",
                "--listen",
                &endpoint,
            ])
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&bridge_log).unwrap()),
    );
    let shore = common::run_with_timeout(
        Command::new(stack_bin()).args([
            "monitor",
            "--connect",
            &endpoint,
            "--key-file",
            key.to_str().unwrap(),
            "--vehicles",
            "1",
            "--timeout",
            "150",
        ]),
        T,
    );
    let text = String::from_utf8_lossy(&shore.stdout).to_string();
    assert!(shore.status.success(), "{text}");
    assert!(mission.wait_timeout(T).is_some_and(|s| s.success()));
    let report = read_report(&out);
    let last = text
        .lines()
        .rfind(|l| l.starts_with("v1 "))
        .unwrap_or_else(|| panic!("no line for v1: {text}"));
    assert!(last.contains("succeeded"), "{last}");
    // The routes come from the run's own route planner, served out by the bridge.
    let routes = report["route_calls"].as_array().unwrap().len();
    assert!(
        last.contains(&format!("route v{routes:<3}")),
        "{last} vs {routes} route calls"
    );
    let log = std::fs::read_to_string(&bridge_log).unwrap();
    assert!(
        log.contains("route has its own publisher on this host"),
        "{log}"
    );
}

#[test]
fn bad_link_flags_are_refused_naming_the_flag() {
    let dir = temp_dir("flags");
    let key = keygen(&dir);
    let k = key.to_str().unwrap();
    for (args, says) in [
        (
            vec!["--side", "front", "--listen", "udp/127.0.0.1:7447"],
            "--listen",
        ),
        (
            vec!["--side", "back", "--connect", "tcp/127.0.0.1"],
            "--connect",
        ),
        (
            vec!["--side", "front", "--topics", "route,nonsense"],
            "--topics",
        ),
        (vec!["--side", "front", "--vehicle", "a/b"], "--vehicle"),
        (
            vec!["--side", "front", "--zenoh-config", "/nonexistent.json5"],
            "--zenoh-config",
        ),
        // TEST-NET-1 (RFC 5737): an address of no host, so never one to listen on.
        (
            vec!["--side", "front", "--listen", "tcp/192.0.2.1:7447"],
            "not an address of this host",
        ),
        (
            vec!["--side", "back", "--connect", "tcp/300.1.2.3:7447"],
            "--connect",
        ),
    ] {
        let mut all = vec!["bridge", "--run-id", "flags", "--key-file", k];
        all.extend(args.iter().copied());
        let out = stack(&all, T);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
    let out = stack(
        &["run", "--split", "--link", "tcp/127.0.0.1:0", "--quiet"],
        T,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--link"));
    // A public address that is not this host's, and a port already taken: refused before
    // any process starts (no run directory, no restart).
    let held = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let taken = format!("tcp/127.0.0.1:{}", held.local_addr().unwrap().port());
    for (k, (link, says)) in [
        ("tcp/8.8.8.8:7447", "not an address of this host"),
        (taken.as_str(), "cannot listen"),
    ]
    .into_iter()
    .enumerate()
    {
        let out_dir = dir.join(format!("run-{k}"));
        let out = stack(
            &[
                "run",
                "--split",
                "--link",
                link,
                "--out",
                out_dir.to_str().unwrap(),
            ],
            T,
        );
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "--link {link}: {err}");
        assert!(
            err.contains("--link") && err.contains(says),
            "--link {link}: {err}"
        );
        assert!(!err.contains("restart"), "--link {link}: {err}");
        assert!(!out_dir.exists(), "--link {link}: a run directory was made");
    }
}
