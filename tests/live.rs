//! `run --live`: a WebSocket client of our own (tungstenite, speaking the Foxglove WebSocket
//! protocol by hand: serverInfo, advertise, subscribe, binary message data) watches a realtime
//! mission and decodes what it receives; a lockstep run with the live view on gives the report
//! of a run without it.

mod common;

use std::collections::BTreeMap;
use std::net::TcpStream;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{
    ChildGuard, TIMING_FIELDS, free_port, read_report, stack, stack_bin, temp_dir, unique_run_id,
};
use foxglove::Decode;
use foxglove::messages::{PoseInFrame, PosesInFrame, SceneUpdate};
use serde_json::{Value, json};
use tungstenite::Message;
use tungstenite::client::IntoClientRequest;

const T: Duration = Duration::from_secs(180);

type Socket = tungstenite::WebSocket<TcpStream>;

/// Connect with the SDK's subprotocol, retrying until the server is up (bounded).
fn connect(port: u16, deadline: Instant) -> Socket {
    loop {
        assert!(Instant::now() < deadline, "no live server on port {port}");
        let addr = format!("127.0.0.1:{port}").parse().unwrap();
        if let Ok(stream) = TcpStream::connect_timeout(&addr, Duration::from_millis(500)) {
            stream
                .set_read_timeout(Some(Duration::from_secs(10)))
                .unwrap();
            let mut req = format!("ws://127.0.0.1:{port}")
                .into_client_request()
                .unwrap();
            req.headers_mut()
                .insert("Sec-WebSocket-Protocol", "foxglove.sdk.v1".parse().unwrap());
            let (ws, resp) = tungstenite::client(req, stream).expect("WebSocket handshake");
            assert_eq!(
                resp.headers()["Sec-WebSocket-Protocol"],
                "foxglove.sdk.v1",
                "the server agreed to the protocol"
            );
            return ws;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// What the client saw of a channel.
#[derive(Debug, Default)]
struct Seen {
    schema: String,
    encoding: String,
    decoded: u32,
}

fn decode(schema: &str, payload: &[u8]) -> Result<(), String> {
    let world = |frame: &str| {
        if frame == "world" {
            Ok(())
        } else {
            Err(format!("frame {frame:?}"))
        }
    };
    match schema {
        "foxglove.SceneUpdate" => {
            let m = SceneUpdate::decode(payload).map_err(|e| e.to_string())?;
            let e = m.entities.first().ok_or("no entity")?;
            world(&e.frame_id)
        }
        "foxglove.PoseInFrame" => {
            let m = PoseInFrame::decode(payload).map_err(|e| e.to_string())?;
            m.pose.ok_or("no pose")?.position.ok_or("no position")?;
            world(&m.frame_id)
        }
        "foxglove.PosesInFrame" => {
            let m = PosesInFrame::decode(payload).map_err(|e| e.to_string())?;
            world(&m.frame_id)
        }
        other => Err(format!("unexpected schema {other}")),
    }
}

/// Watch until every channel in `wanted` decoded `at_least` messages; returns per topic what
/// was seen, the number of advertised channels, and the server times received.
fn watch(
    ws: &mut Socket,
    wanted: &[&str],
    at_least: u32,
    deadline: Instant,
) -> (BTreeMap<String, Seen>, usize, Vec<u64>) {
    let mut seen: BTreeMap<String, Seen> = BTreeMap::new();
    let mut by_subscription: BTreeMap<u32, String> = BTreeMap::new();
    let mut advertised = 0;
    let mut times = Vec::new();
    let mut server_info = false;
    while wanted
        .iter()
        .any(|t| seen.get(*t).is_none_or(|s| s.decoded < at_least))
    {
        assert!(
            Instant::now() < deadline,
            "not enough live messages: {seen:?}"
        );
        match ws.read().expect("a live frame") {
            Message::Text(text) => {
                let v: Value = serde_json::from_str(&text).unwrap();
                match v["op"].as_str() {
                    Some("serverInfo") => {
                        server_info = true;
                        let caps = v["capabilities"].as_array().unwrap();
                        assert!(caps.contains(&json!("time")), "{v}");
                    }
                    Some("advertise") => {
                        assert!(server_info, "serverInfo comes first");
                        let mut subscriptions = Vec::new();
                        for ch in v["channels"].as_array().unwrap() {
                            advertised += 1;
                            let topic = ch["topic"].as_str().unwrap().to_string();
                            if wanted.contains(&topic.as_str()) {
                                let sub = by_subscription.len() as u32 + 1;
                                by_subscription.insert(sub, topic.clone());
                                subscriptions.push(json!({"id": sub, "channelId": ch["id"]}));
                                seen.insert(
                                    topic,
                                    Seen {
                                        schema: ch["schemaName"].as_str().unwrap().into(),
                                        encoding: ch["encoding"].as_str().unwrap().into(),
                                        decoded: 0,
                                    },
                                );
                            }
                        }
                        if !subscriptions.is_empty() {
                            let msg = json!({"op": "subscribe", "subscriptions": subscriptions});
                            ws.send(Message::text(msg.to_string())).unwrap();
                        }
                    }
                    _ => {}
                }
            }
            Message::Binary(b) => match b.first() {
                // Message data: opcode, subscription id (u32 LE), log time (u64 LE), payload.
                Some(1) => {
                    let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                    let topic = &by_subscription[&sub];
                    let s = seen.get_mut(topic).unwrap();
                    decode(&s.schema, &b[13..]).unwrap_or_else(|e| panic!("{topic}: {e}"));
                    s.decoded += 1;
                }
                // Time: opcode, u64 LE.
                Some(2) => times.push(u64::from_le_bytes(b[1..9].try_into().unwrap())),
                _ => {}
            },
            _ => {}
        }
    }
    (seen, advertised, times)
}

/// `run --realtime FACTOR --seed SEED --live 127.0.0.1:PORT` in `dir`, its stderr in
/// `dir/stderr.txt`.
fn realtime_live_run(dir: &Path, port: u16, factor: &str, seed: &str, timeout: &str) -> ChildGuard {
    let run_id = unique_run_id("live");
    let err = std::fs::File::create(dir.join("stderr.txt")).unwrap();
    ChildGuard::spawn(
        Command::new(stack_bin())
            .args([
                "run",
                "--realtime",
                factor,
                "--seed",
                seed,
                "--no-plots",
                "--no-mcap",
            ])
            .args(["--run-id", &run_id, "--out", dir.to_str().unwrap()])
            .args(["--timeout", timeout, "--live", &format!("127.0.0.1:{port}")])
            .stdout(Stdio::null())
            .stderr(err),
    )
}

#[test]
fn a_foxglove_client_decodes_the_scene_and_trajectory_of_a_realtime_mission() {
    let dir = temp_dir("live");
    let port = free_port();
    let mut run = realtime_live_run(&dir, port, "400", "1", "120");
    let deadline = Instant::now() + Duration::from_secs(90);
    let mut ws = connect(port, deadline);
    let wanted = [
        "/scene/obstacles",
        "/vehicle/pose",
        "/trajectory",
        "/scene/graph",
    ];
    let (seen, advertised, times) = watch(&mut ws, &wanted[..3], 10, deadline);
    assert!(advertised >= 3, "{advertised} channels advertised");
    for (topic, schema) in [
        ("/scene/obstacles", "foxglove.SceneUpdate"),
        ("/vehicle/pose", "foxglove.PoseInFrame"),
        ("/trajectory", "foxglove.PosesInFrame"),
    ] {
        assert_eq!(seen[topic].schema, schema);
        assert_eq!(seen[topic].encoding, "protobuf");
    }
    assert!(!times.is_empty(), "the server sends its (simulation) time");
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "time runs forward");
    // A second viewer that joins mid-mission still gets the graph, sent once at the start.
    let mut late = connect(port, deadline);
    let (seen, _, _) = watch(&mut late, &wanted[3..], 1, deadline);
    assert_eq!(seen["/scene/graph"].decoded, 1);
    drop(ws);
    drop(late);
    let status = run.wait_timeout(T).expect("the run ends");
    let stderr = std::fs::read_to_string(dir.join("stderr.txt")).unwrap();
    // Ran to its end (a realtime mission's outcome depends on the machine's speed: exit 0,
    // or 1 for a mission failure), not into an internal failure or its timeout (exit 3).
    assert!(matches!(status.code(), Some(0 | 1)), "{status:?}: {stderr}");
    assert!(
        stderr.contains(&format!("ws://127.0.0.1:{port}")),
        "{stderr}"
    );
    let report = read_report(&dir);
    let live = &report["live"];
    assert_eq!(live["address"], format!("127.0.0.1:{port}"));
    assert_eq!(live["clients"], 2, "{live}");
    assert_eq!(live["clients_max"], 2, "{live}");
    assert!(live["sent"].as_u64().unwrap() > 1000, "{live}");
    assert!(live["dropped"].as_u64().is_some(), "{live}");
}

#[test]
fn a_foxglove_client_sees_every_vehicle_of_a_fleet_in_one_scene() {
    let dir = temp_dir("live-fleet");
    let port = free_port();
    let err = std::fs::File::create(dir.join("stderr.txt")).unwrap();
    let mut run = ChildGuard::spawn(
        Command::new(stack_bin())
            .args(["fleet", "run", "--vehicles", "2", "--realtime", "400"])
            .args(["--seed", "1", "--no-mcap", "--timeout", "120"])
            .args(["--out", dir.to_str().unwrap()])
            .args(["--live", &format!("127.0.0.1:{port}")])
            .stdout(Stdio::null())
            .stderr(err),
    );
    let deadline = Instant::now() + Duration::from_secs(90);
    let mut ws = connect(port, deadline);
    let (seen, advertised, _) = watch(&mut ws, &["/fleet/vehicles"], 10, deadline);
    assert_eq!(advertised, 5, "the fleet's channels, not a mission's");
    assert_eq!(seen["/fleet/vehicles"].schema, "foxglove.SceneUpdate");
    // A viewer that joins late gets the graph with the tasks' owners at once.
    let mut late = connect(port, deadline);
    let (seen, _, _) = watch(&mut late, &["/fleet/graph"], 1, deadline);
    assert_eq!(seen["/fleet/graph"].decoded, 1);
    drop(ws);
    drop(late);
    let status = run.wait_timeout(T).expect("the fleet run ends");
    let stderr = std::fs::read_to_string(dir.join("stderr.txt")).unwrap();
    assert!(matches!(status.code(), Some(0 | 1)), "{status:?}: {stderr}");
    let log: Value =
        serde_json::from_slice(&std::fs::read(dir.join("allocator.json")).unwrap()).unwrap();
    let live = &log["live"];
    assert_eq!(live["address"], format!("127.0.0.1:{port}"));
    assert_eq!(live["clients"], 2, "{live}");
    assert!(live["sent"].as_u64().unwrap() > 100, "{live}");
}

#[test]
fn a_viewer_that_stops_reading_does_not_hold_up_the_mission() {
    let dir = temp_dir("live-stalled");
    let port = free_port();
    let mut run = realtime_live_run(&dir, port, "1000", "3", "60");
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut ws = connect(port, deadline);
    // Subscribe to every channel, then never read again: the socket and the server's outbox
    // fill up while the mission flies.
    loop {
        let Message::Text(text) = ws.read().expect("advertise") else {
            continue;
        };
        let v: Value = serde_json::from_str(&text).unwrap();
        if v["op"] == "advertise" {
            let subs: Vec<Value> = v["channels"]
                .as_array()
                .unwrap()
                .iter()
                .enumerate()
                .map(|(i, ch)| json!({"id": i + 1, "channelId": ch["id"]}))
                .collect();
            let msg = json!({"op": "subscribe", "subscriptions": subs});
            ws.send(Message::text(msg.to_string())).unwrap();
            break;
        }
    }
    let status = run.wait_timeout(T).expect("the run ends");
    let stderr = std::fs::read_to_string(dir.join("stderr.txt")).unwrap();
    // The mission ran to its end instead of into the run's 60 s timeout (exit 3): at the
    // vehicle's pace its outcome depends on how fast the planners answer, so on a loaded
    // machine a mission failure (exit 1, e.g. a late re-plan) is an outcome, not a hold-up.
    assert!(matches!(status.code(), Some(0 | 1)), "{status:?}: {stderr}");
    let report = read_report(&dir);
    let end = report["status"].as_str().unwrap_or_default();
    assert!(
        end == "succeeded" || end.starts_with("failed_"),
        "status {end:?}"
    );
    assert_eq!(report["live"]["clients"], 1, "{}", report["live"]);
    // The viewer really fell behind: the server went on sending while it read nothing, so
    // its socket holds a backlog of what was sent (a reading viewer holds a frame or two).
    let backlog = unread_bytes(ws.get_ref());
    assert!(backlog > 64 * 1024, "{backlog} bytes unread");
    drop(ws);
}

/// Bytes received on `stream` and not yet read (FIONREAD).
fn unread_bytes(stream: &TcpStream) -> usize {
    use std::os::fd::AsRawFd;
    let mut n: libc::c_int = 0;
    // SAFETY: FIONREAD writes one c_int through the pointer, which points at `n`.
    let rc = unsafe { libc::ioctl(stream.as_raw_fd(), libc::FIONREAD, &mut n) };
    assert_eq!(rc, 0, "FIONREAD: {}", std::io::Error::last_os_error());
    usize::try_from(n).unwrap_or(0)
}

fn lockstep(dir: &Path, extra: &[&str]) -> (Option<i32>, Value, String) {
    let run_id = unique_run_id("live");
    let mut args = vec!["run", "--lockstep", "--quiet", "--no-plots", "--seed", "2"];
    args.extend(["--run-id", &run_id, "--out", dir.to_str().unwrap()]);
    args.extend_from_slice(extra);
    let out = stack(&args, T);
    (
        out.status.code(),
        read_report(dir),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn the_live_view_does_not_change_a_lockstep_mission() {
    let (code, plain, err) = lockstep(&temp_dir("plain"), &["--no-mcap"]);
    assert_eq!(code, Some(0), "{err}");
    let dir = temp_dir("live-lockstep");
    let (code, live, err) = lockstep(&dir, &["--live", "127.0.0.1:0"]);
    assert_eq!(code, Some(0), "{err}");
    let without = |r: &Value| common::strip(r, &[TIMING_FIELDS, &["live"]]);
    assert_eq!(without(&live), without(&plain));
    // With nobody watching nothing waits and nothing is lost: the live thread handed the
    // server exactly the messages mission.mcap holds.
    let summary = &live["live"];
    assert_eq!(summary["dropped"], 0, "{summary}");
    let check = stack(&["check-log", dir.to_str().unwrap()], T);
    assert!(check.status.success());
    let out = String::from_utf8_lossy(&check.stdout);
    let total: u64 = out
        .lines()
        .last()
        .and_then(|l| l.split(": ").nth(1))
        .and_then(|l| l.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("check-log: {out}"));
    assert_eq!(summary["sent"], total, "{summary}");
}

#[test]
fn bad_live_addresses_are_refused_before_anything_starts() {
    let held = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let busy = format!("127.0.0.1:{}", held.local_addr().unwrap().port());
    for (addr, says) in [
        ("localhost:8765", "expected HOST:PORT"),
        ("127.0.0.1", "expected HOST:PORT"),
        (busy.as_str(), "cannot serve"),
    ] {
        let dir = temp_dir("live-bad");
        let (code, report, err) = lockstep(&dir, &["--live", addr]);
        assert_eq!(code, Some(2), "--live {addr}: {err}");
        assert!(
            err.contains("--live") && err.contains(says),
            "--live {addr}: {err}"
        );
        assert!(report.is_null(), "no run happened");
        assert!(
            !dir.join("route-planner.log").exists(),
            "no role was started"
        );
    }
}
