//! `fleet run` end to end: several complete stacks on one mission's tasks.

mod common;

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use common::{json, stack, temp_dir};

const T: Duration = Duration::from_secs(300);

fn fleet_report(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("fleet-report.json")).unwrap()).unwrap()
}

fn pair(t: &serde_json::Value) -> (u64, u64) {
    let (a, b) = (t[0].as_u64().unwrap(), t[1].as_u64().unwrap());
    (a.min(b), a.max(b))
}

/// Flies `fleet run --vehicles 3` on seed 1 into `dir`, with `extra` flags; its exit code.
fn fly_with(dir: &Path, extra: &[&str]) -> Option<i32> {
    fly_logged(dir, &[&["--no-mcap"], extra].concat())
}

/// [`fly_with`], writing the MCAP files unless `extra` says `--no-mcap`.
fn fly_logged(dir: &Path, extra: &[&str]) -> Option<i32> {
    let d = dir.to_str().unwrap();
    let mut args = vec![
        "fleet",
        "run",
        "--vehicles",
        "3",
        "--seed",
        "1",
        "--lockstep",
        "--quiet",
        "--out",
        d,
    ];
    args.extend_from_slice(extra);
    let out = stack(&args, T);
    assert!(
        dir.join("fleet-report.json").exists(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.status.code()
}

fn fly(dir: &Path) -> Option<i32> {
    fly_with(dir, &[])
}

#[test]
fn each_vehicle_flies_only_its_share_and_the_fleet_adds_up() {
    let dir = temp_dir("fleet-3");
    let code = fly(&dir);
    let r = fleet_report(&dir);
    let scenario = json(&["scenario", "--seed", "1", "--json"]);
    let weights: BTreeMap<(u64, u64), f64> = scenario["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| {
            let (a, b) = (t["from"].as_u64().unwrap(), t["to"].as_u64().unwrap());
            ((a.min(b), a.max(b)), t["weight"].as_f64().unwrap())
        })
        .collect();
    let vehicles = r["vehicles"].as_array().unwrap();
    assert_eq!(vehicles.len(), 3);
    let mut flown = BTreeMap::new();
    let mut total = 0.0;
    for v in vehicles {
        let name = v["name"].as_str().unwrap();
        // Each vehicle is a whole run of its own, in its own directory.
        let own: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join(name).join("report.json")).unwrap())
                .unwrap();
        assert_eq!(own["total_weight"], v["total_weight"], "{name}");
        let allocated: Vec<(u64, u64)> = v["allocated_tasks"]
            .as_array()
            .unwrap()
            .iter()
            .map(pair)
            .collect();
        let mut own_weight = 0.0;
        for t in v["collected_tasks"].as_array().unwrap() {
            let t = pair(t);
            assert!(allocated.contains(&t), "{name} flew {t:?}, not its task");
            assert!(
                flown.insert(t, name).is_none(),
                "task {t:?} collected twice"
            );
            own_weight += weights[&t];
        }
        assert!((own_weight - v["total_weight"].as_f64().unwrap()).abs() < 1e-9);
        total += own_weight;
    }
    assert!((total - r["total_weight"].as_f64().unwrap()).abs() < 1e-9);
    assert!(r["duplicated_tasks"].as_array().unwrap().is_empty());
    // Who flew what, per task, as the vehicles' own reports say.
    for t in r["tasks"].as_array().unwrap() {
        let by: Vec<&str> = t["flown_by"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert_eq!(
            by,
            flown
                .get(&pair(&t["task"]))
                .into_iter()
                .copied()
                .collect::<Vec<_>>()
        );
    }
    // Three vehicles collect more than one: the single-vehicle plan of the same mission.
    let alone = json(&["plan-route", "--seed", "1", "--json"]);
    assert!(
        total > alone["weight"].as_f64().unwrap(),
        "fleet {total}, one vehicle {}",
        alone["weight"]
    );
    assert!(total <= r["upper_bound"].as_f64().unwrap() + 1e-9);
    let collisions: u64 = vehicles
        .iter()
        .map(|v| v["collisions"].as_u64().unwrap())
        .sum();
    assert_eq!(code == Some(0), collisions == 0, "exit {code:?}: {r}");
}

#[test]
fn vehicles_put_in_the_water_one_at_a_time_keep_apart_where_launched_together_they_collide() {
    // Staggered (the default): every pair under way stays beyond the separation (30 m).
    let dir = temp_dir("fleet-stagger");
    let code = fly(&dir);
    let r = fleet_report(&dir);
    assert_eq!(code, Some(0), "{r}");
    assert!(
        r["vehicle_collisions"].as_array().unwrap().is_empty(),
        "{r}"
    );
    assert!(r["min_separation_m"].as_f64().unwrap() >= 30.0, "{r}");
    // All at once, the first two leave the start side by side: the emulators and the
    // report's own check of the tracks both see it.
    let dir = temp_dir("fleet-together");
    let code = fly_with(&dir, &["--launch-interval-s", "0"]);
    let r = fleet_report(&dir);
    assert_eq!(code, Some(1), "{r}");
    let first = &r["vehicle_collisions"][0];
    assert_eq!(first["vehicles"], serde_json::json!(["v1", "v2"]), "{r}");
    assert!(first["distance_m"].as_f64().unwrap() < 30.0, "{r}");
    assert!(
        first["sim_time_s"].as_f64().unwrap() < 60.0,
        "near the start: {r}"
    );
    let hit: u64 = (r["vehicles"].as_array().unwrap().iter())
        .map(|v| v["collisions"].as_u64().unwrap())
        .sum();
    assert!(hit > 0, "{r}");
}

#[test]
fn a_fleet_flown_twice_gives_the_same_report_and_the_same_scene() {
    let (a, b) = (temp_dir("fleet-a"), temp_dir("fleet-b"));
    assert_eq!(fly_logged(&a, &[]), fly_logged(&b, &[]));
    assert_eq!(fleet_report(&a), fleet_report(&b));
    let scene = std::fs::read(a.join("fleet.mcap")).unwrap();
    assert!(
        scene == std::fs::read(b.join("fleet.mcap")).unwrap(),
        "the fleet's scene differs between two lockstep runs of one seed"
    );
    check_scene(&a, &scene);
}

/// The fleet's scene says what the vehicles' own reports say: every vehicle drawn, and at
/// the end each one's flown tasks thick in its entity, its last state naming them.
fn check_scene(dir: &Path, scene: &[u8]) {
    use foxglove::Decode;
    use foxglove::messages::SceneUpdate;
    let out = stack(&["check-log", dir.join("fleet.mcap").to_str().unwrap()], T);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r = fleet_report(dir);
    let mut graph = None;
    let mut drawn = std::collections::BTreeSet::new();
    let mut last_state = BTreeMap::new();
    for m in mcap::MessageStream::new(scene).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            "/fleet/graph" => graph = Some(SceneUpdate::decode(&m.data[..]).unwrap()),
            "/fleet/vehicles" => {
                for e in SceneUpdate::decode(&m.data[..]).unwrap().entities {
                    drawn.insert(e.id);
                }
            }
            "/fleet/state" => {
                let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
                last_state.insert(v["vehicle"].as_str().unwrap().to_string(), v);
            }
            _ => {}
        }
    }
    let graph = graph.expect("no /fleet/graph");
    for v in r["vehicles"].as_array().unwrap() {
        let name = v["name"].as_str().unwrap();
        assert!(
            drawn.contains(&format!("vehicle/{name}")),
            "{name} never drawn"
        );
        let mut own: Vec<(u64, u64)> = v["collected_tasks"]
            .as_array()
            .unwrap()
            .iter()
            .map(pair)
            .collect();
        own.sort();
        let mut said: Vec<(u64, u64)> = last_state[name]["collected_tasks"]
            .as_array()
            .unwrap()
            .iter()
            .map(pair)
            .collect();
        said.sort();
        assert_eq!(said, own, "{name}'s last /fleet/state");
        let e = (graph.entities.iter())
            .find(|e| e.id == format!("tasks/{name}"))
            .unwrap_or_else(|| panic!("no tasks/{name} in the last /fleet/graph"));
        let thick: usize = (e.lines.iter())
            .filter(|l| l.thickness > 5.0)
            .map(|l| l.points.len() / 2)
            .sum();
        assert_eq!(thick, own.len(), "{name}'s flown tasks in the last graph");
    }
}

#[test]
fn a_share_naming_no_task_of_the_mission_is_refused() {
    let dir = temp_dir("fleet-share");
    let file = dir.join("share.toml");
    let mission = stack(&["mission", "--print"], T);
    let mut text = String::from_utf8(mission.stdout).unwrap();
    text.push_str("\n[fleet]\nvehicle = \"v2\"\ntasks = [[1, 2]]\n");
    std::fs::write(&file, text).unwrap();
    let out = stack(&["validate", file.to_str().unwrap()], T);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("fleet.tasks[0]") && err.contains("1-2"),
        "{err}"
    );
}

/// `(t, [x, y, z])` rows of a run directory's trajectory.csv.
fn trajectory(dir: &Path) -> Vec<(f64, [f64; 3])> {
    std::fs::read_to_string(dir.join("trajectory.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            (v[0], [v[1], v[2], v[3]])
        })
        .collect()
}

fn run_ok(args: &[&str]) {
    let out = stack(args, T);
    assert!(
        out.status.code().is_some_and(|c| c <= 1),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_vehicle_gives_way_to_one_that_stands_on_its_path() {
    // Where the embedded mission's vehicle is 300 s after the start, on its first edge, a
    // vehicle of the fleet stands for the whole mission. The vehicle that gives way to it
    // hears its state at every sonar period and must keep the separation (30 m) from it.
    let alone = temp_dir("fleet-alone");
    run_ok(&[
        "run",
        "--quiet",
        "--no-plots",
        "--no-mcap",
        "--out",
        alone.to_str().unwrap(),
    ]);
    let flown = trajectory(&alone);
    let there = flown.iter().find(|(t, _)| *t >= 300.0).unwrap().1;
    let scenario = json(&["scenario", "--json"]);
    let tasks: Vec<String> = scenario["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| format!("[{}, {}]", t["from"], t["to"]))
        .collect();
    let [x, y, z] = there;
    let mission = stack(&["mission", "--print"], T);
    let mut text = String::from_utf8(mission.stdout).unwrap();
    text.push_str(&format!(
        "\n[fleet]\nvehicle = \"v2\"\nseparation_m = 30.0\ntasks = [{}]\n\n[[fleet.others]]\nvehicle = \"v1\"\ntrack = [[0.0, {x}, {y}, {z}], [9000.0, {x}, {y}, {z}]]\n",
        tasks.join(", ")
    ));
    let dir = temp_dir("fleet-give-way");
    let file = dir.join("share.toml");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("run");
    run_ok(&[
        "run",
        "--quiet",
        "--no-plots",
        "--no-mcap",
        "--mission",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(r["collisions_by_kind"]["vehicle"], 0, "{r}");
    assert_eq!(r["collisions"], 0, "{r}");
    let closest = trajectory(&out)
        .iter()
        .map(|(_, p)| {
            (0..3)
                .map(|k| (p[k] - there[k]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(f64::INFINITY, f64::min);
    assert!(
        closest >= 30.0,
        "came within {closest:.1} m of the other vehicle"
    );
}

#[test]
fn a_lost_vehicles_unflown_tasks_are_handed_on_or_listed_lost_none_twice() {
    // Every process of v2 is killed at the first sonar period after its second waypoint;
    // the allocator sees it go (its bridge's liveliness token) and hands its unflown tasks,
    // with the survivors' own, to the survivors under way, who re-plan. Launched 600 s
    // apart, v1 killed at 300 s (a sonar period: 5 s) leaves its tasks to two vehicles still
    // on deck.
    for (name, extra, lost, waypoints, at) in [
        (
            "fleet-kill",
            &["--kill-vehicle", "v2@waypoint:2"][..],
            "v2",
            2,
            None,
        ),
        (
            "fleet-kill-early",
            &["--kill-vehicle", "v1@300", "--launch-interval-s", "600"][..],
            "v1",
            0,
            Some(300.0),
        ),
    ] {
        let dir = temp_dir(name);
        let code = fly_with(&dir, extra);
        check_loss(&dir, code, lost, waypoints);
        let a: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("allocator.json")).unwrap()).unwrap();
        if let Some(t) = at {
            assert_eq!(a["losses"][0]["time_s"], t, "{a}");
        }
        // Some task of the lost vehicle was handed to a survivor, who flew it.
        let r = fleet_report(&dir);
        let flown_by = |v: &str, t: (u64, u64)| {
            r["vehicles"].as_array().unwrap().iter().any(|x| {
                x["name"] == v
                    && x["collected_tasks"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .any(|c| pair(c) == t)
            })
        };
        let handed_on_and_flown = r["reallocations"].as_array().unwrap().iter().any(|m| {
            m["from"] == lost
                && m["to"]
                    .as_str()
                    .is_some_and(|to| flown_by(to, pair(&m["tasks"][0])))
        });
        assert!(
            handed_on_and_flown,
            "no task of {lost} handed on and flown: {r}"
        );
        // Every survivor under way handed tasks re-planned for its new share: from where it
        // was at the hand-over when it flew an edge that is no task of the new share (a
        // route from "here", waypoint 0), else at its next waypoint (one still on deck plans
        // its first route over it).
        if at.is_some() {
            continue;
        }
        let handed: BTreeMap<&str, f64> = (r["reallocations"].as_array().unwrap().iter())
            .filter(|m| m["from"] == lost)
            .filter_map(|m| Some((m["to"].as_str()?, m["time_s"].as_f64()?)))
            .collect();
        assert!(!handed.is_empty(), "{r}");
        for (v, t) in handed {
            let own: serde_json::Value =
                serde_json::from_slice(&std::fs::read(dir.join(v).join("report.json")).unwrap())
                    .unwrap();
            let share = tasks_of(&a["vehicles"], "name", v);
            let wanted = match flying_at(&own, t) {
                Some((e, collected)) if share.contains(&e) && !collected => "reassigned",
                Some(_) => "mid_edge",
                None => "reassigned",
            };
            let replanned = own["route_calls"].as_array().unwrap().iter().any(|c| {
                let when = c["sim_time_s"].as_f64().unwrap();
                c["reason"] == wanted
                    && match wanted {
                        "mid_edge" => when == t && c["sequence"][0] == 0,
                        _ => when >= t,
                    }
            });
            let calls = &own["route_calls"];
            assert!(
                replanned,
                "{v} did not re-plan ({wanted}) for its share of {t} s: {calls}"
            );
        }
    }
}

/// The `tasks` of the entry of `list` whose `key` is `name`, as pairs.
fn tasks_of(list: &serde_json::Value, key: &str, name: &str) -> Vec<(u64, u64)> {
    (list.as_array().unwrap().iter())
        .find(|x| x[key] == name)
        .unwrap()["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(pair)
        .collect()
}

/// The edge a vehicle flew at `t` by its own report (lower id first), and whether it had
/// collected that edge before; `None` before its first route or between edges.
fn flying_at(report: &serde_json::Value, t: f64) -> Option<((u64, u64), bool)> {
    let route = (report["route_calls"].as_array()?.iter())
        .rfind(|c| c["sim_time_s"].as_f64().is_some_and(|d| d < t))?;
    let decided = route["sim_time_s"].as_f64()?;
    let reached: Vec<u64> = (report["waypoints"].as_array()?.iter())
        .filter(|w| {
            w["sim_time_s"]
                .as_f64()
                .is_some_and(|s| s > decided && s <= t)
        })
        .filter_map(|w| w["waypoint"].as_u64())
        .collect();
    let seq = route["sequence"].as_array()?;
    let (a, b) = (
        seq.get(reached.len())?.as_u64()?,
        seq.get(reached.len() + 1)?.as_u64()?,
    );
    let start = report["route_calls"][0]["sequence"][0].as_u64()?;
    let before: Vec<u64> = std::iter::once(start)
        .chain(
            (report["waypoints"].as_array()?.iter())
                .filter(|w| w["sim_time_s"].as_f64().is_some_and(|s| s <= t))
                .filter_map(|w| w["waypoint"].as_u64()),
        )
        .collect();
    let edge = (a.min(b), a.max(b));
    let collected = before
        .windows(2)
        .any(|w| (w[0].min(w[1]), w[0].max(w[1])) == edge);
    Some((edge, collected))
}

/// `lost` was lost (after `waypoints` waypoints, if not 0), the others finished, and each of
/// its tasks not flown was handed on or listed lost, none collected twice.
fn check_loss(dir: &Path, code: Option<i32>, lost_name: &str, waypoints: usize) {
    let r = fleet_report(dir);
    assert_eq!(code, Some(0), "{r}");
    let status: BTreeMap<&str, &str> = r["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| (v["name"].as_str().unwrap(), v["status"].as_str().unwrap()))
        .collect();
    for (name, s) in &status {
        let want = if *name == lost_name {
            "lost"
        } else {
            "succeeded"
        };
        assert_eq!(*s, want, "{name}: {r}");
    }
    let v2 = r["vehicles"]
        .as_array()
        .unwrap()
        .iter()
        .find(|v| v["name"] == lost_name)
        .unwrap();
    // Its stack was killed, not ended: no report of its own; the allocator saw it go.
    assert!(!dir.join(lost_name).join("report.json").exists());
    let a: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("allocator.json")).unwrap()).unwrap();
    let loss = &a["losses"][0];
    assert_eq!(loss["vehicle"], lost_name, "{a}");
    assert_eq!(loss["injected"], true, "{a}");
    assert_eq!(loss["detected_by"], "liveliness", "{a}");
    if waypoints > 0 {
        // Lost at the sonar period on which it had reached that waypoint.
        let seen = a["vehicles"]
            .as_array()
            .unwrap()
            .iter()
            .find(|v| v["name"] == lost_name)
            .unwrap();
        assert_eq!(seen["edges_done"], waypoints, "{a}");
    }
    let flown_by_v2: Vec<(u64, u64)> = v2["collected_tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(pair)
        .collect();
    let given_v2 = tasks_of(&r["allocations"], "to", lost_name);
    let lost: Vec<(u64, u64)> = r["lost_tasks"]
        .as_array()
        .unwrap()
        .iter()
        .map(pair)
        .collect();
    let collected = |name: &str| -> Vec<(u64, u64)> {
        r["vehicles"]
            .as_array()
            .unwrap()
            .iter()
            .find(|v| v["name"] == name)
            .unwrap()["collected_tasks"]
            .as_array()
            .unwrap()
            .iter()
            .map(pair)
            .collect()
    };
    let unflown: Vec<_> = given_v2
        .iter()
        .filter(|t| !flown_by_v2.contains(t))
        .collect();
    assert!(
        !unflown.is_empty(),
        "v2 flew all its tasks before it was lost"
    );
    for t in unflown {
        let moved = r["reallocations"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| {
                m["from"] == lost_name
                    && m["tasks"].as_array().unwrap().iter().any(|x| pair(x) == *t)
            })
            .unwrap_or_else(|| {
                panic!("task {t:?} of {lost_name} neither handed on nor listed lost: {r}")
            });
        match moved["to"].as_str() {
            Some(to) => assert!(
                collected(to).contains(t) || lost.contains(t),
                "{to} got {t:?}, did not fly it, and it is not listed lost"
            ),
            None => assert!(lost.contains(t), "{t:?} dropped but not listed lost"),
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    for v in ["v1", "v2", "v3"] {
        for t in collected(v) {
            assert!(seen.insert(t), "task {t:?} collected twice");
        }
    }
    assert!(r["vehicle_collisions"].as_array().unwrap().is_empty());
    let d = dir.to_str().unwrap();
    let bad = stack(
        &[
            "fleet",
            "run",
            "--vehicles",
            "3",
            "--kill-vehicle",
            "v9@10",
            "--out",
            d,
        ],
        T,
    );
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--kill-vehicle"));
}

#[test]
fn ten_vehicles_each_with_tasks_fly_to_the_end_without_a_collision() {
    // The embedded mission grown to 100 waypoints and 40 tasks, with 300 s in hand: enough
    // tasks for ten vehicles.
    let mission = stack(&["mission", "--print"], T);
    let text = String::from_utf8(mission.stdout).unwrap();
    let mut grown = String::new();
    for line in text.lines() {
        grown.push_str(match line.trim() {
            "waypoints = 30" => "waypoints = 100",
            "destination = 30" => "destination = 100",
            "count = 10" => "count = 40",
            "reserve_s = 0.0" => "reserve_s = 300.0",
            _ => line,
        });
        grown.push('\n');
    }
    let dir = temp_dir("fleet-10");
    let file = dir.join("m100.toml");
    std::fs::write(&file, grown).unwrap();
    let out = dir.join("fleet");
    let args = [
        "fleet",
        "run",
        "--vehicles",
        "10",
        "--lockstep",
        "--no-mcap",
        "--quiet",
        "--mission",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let code = stack(&args, T).status.code();
    let r = fleet_report(&out);
    assert!(matches!(code, Some(0 | 1)), "exit {code:?}: {r}");
    let vehicles = r["vehicles"].as_array().unwrap();
    assert_eq!(vehicles.len(), 10);
    for v in vehicles {
        assert!(!v["allocated_tasks"].as_array().unwrap().is_empty(), "{v}");
        // Every vehicle reaches the end of its mission: home, or out of time on the way.
        let status = v["status"].as_str().unwrap();
        assert!(["succeeded", "failed_time"].contains(&status), "{v}");
        assert_eq!(v["collisions"], 0, "{v}");
    }
    assert!(
        r["vehicle_collisions"].as_array().unwrap().is_empty(),
        "{r}"
    );
    assert!(r["duplicated_tasks"].as_array().unwrap().is_empty());
    assert!(r["total_weight"].as_f64().unwrap() > r["single_vehicle_weight"].as_f64().unwrap());
}

#[test]
fn each_vehicle_starts_ends_and_budgets_as_the_missions_team_says() {
    let mission = stack(&["mission", "--print"], T);
    let mut text = String::from_utf8(mission.stdout).unwrap();
    text.push_str(
        "\n[[team]]\nstart = 1\ndestination = 30\n\n[[team]]\nstart = 5\ndestination = 30\nt_available_s = 7000.0\n\n[[team]]\nstart = 10\ndestination = 20\n",
    );
    let dir = temp_dir("fleet-team");
    let file = dir.join("team.toml");
    std::fs::write(&file, &text).unwrap();
    let out = dir.join("fleet");
    let f = file.to_str().unwrap();
    let o = out.to_str().unwrap();
    let args = [
        "fleet",
        "run",
        "--vehicles",
        "3",
        "--mission",
        f,
        "--no-mcap",
        "--quiet",
        "--out",
        o,
    ];
    let code = stack(&args, T).status.code();
    let r = fleet_report(&out);
    assert!(matches!(code, Some(0 | 1)), "{r}");
    for (name, from, to, budget) in [
        ("v1", 1, 30, 9000.0),
        ("v2", 5, 30, 7000.0),
        ("v3", 10, 20, 9000.0),
    ] {
        let own: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.join(name).join("report.json")).unwrap())
                .unwrap();
        let route = own["final_route"].as_array().unwrap();
        assert_eq!(route.first().unwrap(), from, "{name}: {own}");
        assert_eq!(route.last().unwrap(), to, "{name}: {own}");
        assert_eq!(own["t_available_s"], budget, "{name}");
    }
    let other = dir.join("other");
    let o = other.to_str().unwrap();
    let wrong = stack(
        &[
            "fleet",
            "run",
            "--vehicles",
            "2",
            "--mission",
            f,
            "--out",
            o,
        ],
        T,
    );
    assert_eq!(wrong.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&wrong.stderr).contains("--vehicles 2"));
    // A team member starting at a waypoint the mission does not have is refused by name.
    std::fs::write(&file, text.replacen("start = 5", "start = 99", 1)).unwrap();
    let bad = stack(&["validate", f], T);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("team[1].start"));
}

#[test]
fn joining_a_fleet_needs_a_vehicle_of_one_and_a_fleet_needs_the_flag() {
    // No [fleet] section: nothing names the vehicle on the fleet's link.
    let dir = temp_dir("join-no-fleet");
    let out = stack(
        &[
            "run",
            "--quiet",
            "--out",
            dir.join("r").to_str().unwrap(),
            "--join-fleet",
            "tcp/127.0.0.1:9",
        ],
        T,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--join-fleet"));
    // A mission that says it flies with its fleet, run without the link to one, would wait
    // for it forever: refused before anything starts.
    let mission = stack(&["mission", "--print"], T);
    let mut text = String::from_utf8(mission.stdout).unwrap();
    text.push_str("\n[fleet]\nvehicle = \"v1\"\ntasks = []\nlive = true\n");
    let file = dir.join("live.toml");
    std::fs::write(&file, text).unwrap();
    let out = stack(
        &[
            "run",
            "--quiet",
            "--mission",
            file.to_str().unwrap(),
            "--out",
            dir.join("r2").to_str().unwrap(),
        ],
        T,
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("fleet.live"));
    assert!(!dir.join("r2").join("report.json").exists());
}

#[test]
fn a_role_killed_mid_edge_in_a_fleet_changes_nothing() {
    // A fleet of two flown by `fleet run`, then the same fleet flown by hand from its
    // files (allocator, key, shares) with a role of v1 killed at t = 3000 s, mid-edge. A
    // restarted emulator replays from its last waypoint and reports times already answered:
    // the allocator must answer them again as it did. A restarted bridge takes v1's link
    // down for a moment: the allocator must hold the fleet, not count v1 lost. Either way
    // every vehicle's report is the one without the kill (timing and fault records aside).
    let a = temp_dir("fleet-ref");
    let code = stack(
        &[
            "fleet",
            "run",
            "--vehicles",
            "2",
            "--seed",
            "1",
            "--lockstep",
            "--no-mcap",
            "--quiet",
            "--out",
            a.to_str().unwrap(),
        ],
        T,
    )
    .status
    .code();
    assert_eq!(code, Some(0));
    for role in ["vehicle-emulator", "bridge-front"] {
        refly_with_a_kill(&a, role);
    }
}

/// Fly the fleet of `a` again by hand with `role` of v1 killed at t = 3000 s, and compare.
fn refly_with_a_kill(a: &Path, role: &str) {
    use common::{ChildGuard, FAULT_FIELDS, TIMING_FIELDS, free_port, stack_bin};
    let b = temp_dir("fleet-rekill");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let path = |p: &Path| p.to_str().unwrap().to_string();
    let mut allocator = ChildGuard::spawn(std::process::Command::new(stack_bin()).args([
        "fleet",
        "allocator",
        "--listen",
        &endpoint,
        "--key-file",
        &path(&a.join("fleet.key")),
        "--allocation",
        &path(&a.join("allocation.json")),
        "--mission",
        &path(&a.join("mission.toml")),
        "--lockstep",
        "--out",
        &path(&b.join("allocator.json")),
        "--timeout",
        "120",
    ]));
    let mut vehicles: Vec<ChildGuard> = ["v1", "v2"]
        .iter()
        .map(|v| {
            let mut cmd = std::process::Command::new(stack_bin());
            cmd.args([
                "run",
                "--quiet",
                "--no-plots",
                "--no-mcap",
                "--timeout",
                "120",
            ])
            .args(["--mission", &path(&a.join(v).join("share.toml"))])
            .args(["--key-file", &path(&a.join("fleet.key"))])
            .args(["--join-fleet", &endpoint])
            .args(["--run-id", &common::unique_run_id(v)])
            .args(["--out", &path(&b.join(v))])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null());
            if *v == "v1" {
                cmd.args(["--kill", &format!("{role}@3000")]);
            }
            ChildGuard::spawn(&mut cmd)
        })
        .collect();
    for v in &mut vehicles {
        let status = v.wait_timeout(T).expect("the vehicle's run ended");
        assert_eq!(status.code(), Some(0));
    }
    assert_eq!(allocator.wait_timeout(T).and_then(|s| s.code()), Some(0));
    let drop: &[&[&str]] = &[TIMING_FIELDS, FAULT_FIELDS];
    for v in ["v1", "v2"] {
        let want = common::read_report(&a.join(v));
        let got = common::read_report(&b.join(v));
        assert_eq!(
            common::strip(&got, drop),
            common::strip(&want, drop),
            "{v}, {role} killed"
        );
    }
    let killed = common::read_report(&b.join("v1"));
    assert_eq!(
        killed["faults"].as_array().map(Vec::len),
        Some(1),
        "{killed}"
    );
}

#[test]
fn a_shore_monitor_on_the_allocator_shows_who_owns_which_task() {
    use common::{ChildGuard, free_port, stack_bin};
    use std::process::{Command, Stdio};
    // A realtime fleet (the monitor joins while it flies) losing v2 at its second waypoint;
    // the monitor on the allocator's endpoint, with the first shares.
    let dir = temp_dir("fleet-shore");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let mut fleet = ChildGuard::spawn(
        Command::new(stack_bin())
            .args(["fleet", "run", "--vehicles", "3", "--realtime", "400"])
            .args(["--seed", "1", "--no-mcap", "--quiet", "--timeout", "150"])
            .args(["--kill-vehicle", "v2@waypoint:2", "--listen", &endpoint])
            .args(["--out", dir.to_str().unwrap()])
            .stdout(Stdio::null())
            .stderr(Stdio::null()),
    );
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    while !dir.join("allocation.json").exists() {
        assert!(std::time::Instant::now() < deadline, "no allocation.json");
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = stack(
        &[
            "monitor",
            "--connect",
            &endpoint,
            "--key-file",
            dir.join("fleet.key").to_str().unwrap(),
            "--allocation",
            dir.join("allocation.json").to_str().unwrap(),
            "--vehicles",
            "3",
            "--timeout",
            "150",
        ],
        T,
    );
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(out.status.code(), Some(0), "{text}");
    fleet.wait_timeout(T).expect("the fleet run ends");
    let last = |name: &str| -> String {
        (text.lines().rev())
            .find(|l| l.starts_with(&format!("{name} ")))
            .unwrap_or_else(|| panic!("no line for {name}: {text}"))
            .to_string()
    };
    let v2 = last("v2");
    assert!(v2.contains("fleet: lost"), "{v2}");
    assert!(v2.contains("bridge front lost"), "{v2}");
    // A fleet vehicle's routes stay aboard: the shore shows none rather than a version 0.
    assert!(v2.contains("route -") && !v2.contains("route v0"), "{v2}");
    // Each survivor's last line: the share the allocator ended with, every task it flew
    // marked, as its own report says.
    let allocator: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("allocator.json")).unwrap()).unwrap();
    let r = fleet_report(&dir);
    for name in ["v1", "v3"] {
        let line = last(name);
        let a = (allocator["vehicles"].as_array().unwrap().iter())
            .find(|v| v["name"] == name)
            .unwrap();
        let share = format!("share v{} [", a["task_set"]);
        let listed = line
            .split_once(&share)
            .unwrap_or_else(|| panic!("{name}: no {share:?} in {line}"))
            .1
            .split(']')
            .next()
            .unwrap();
        let listed: std::collections::BTreeSet<(u64, u64, bool)> = listed
            .split_whitespace()
            .map(|t| {
                let flown = t.ends_with('*');
                let (a, b) = t.trim_end_matches('*').split_once('-').unwrap();
                let (a, b): (u64, u64) = (a.parse().unwrap(), b.parse().unwrap());
                (a.min(b), a.max(b), flown)
            })
            .collect();
        let v = (r["vehicles"].as_array().unwrap().iter())
            .find(|v| v["name"] == name)
            .unwrap();
        let flown: Vec<(u64, u64)> = v["collected_tasks"]
            .as_array()
            .unwrap()
            .iter()
            .map(pair)
            .collect();
        let expected: std::collections::BTreeSet<(u64, u64, bool)> = (a["tasks"].as_array())
            .unwrap()
            .iter()
            .map(|t| {
                let (x, y) = pair(t);
                (x, y, flown.contains(&(x, y)))
            })
            .collect();
        assert_eq!(listed, expected, "{name}: {line}");
    }
}

#[test]
fn a_cut_link_loses_the_vehicle_and_back_it_flies_only_what_nobody_else_could() {
    // v2's link to the allocator is cut at its second waypoint for 1500 s of the fleet's
    // time: the allocator sees the link go, counts v2 lost after the grace, hands its unflown
    // tasks on; when the link is back, v2 gets a new share (what nobody could fly, planned
    // with it) and never flies a task it lost.
    let dir = temp_dir("fleet-cut");
    let code = fly_with(&dir, &["--cut-link", "v2@waypoint:2+1500"]);
    let r = fleet_report(&dir);
    assert_eq!(code, Some(0), "{r}");
    check_cut_and_back(&dir, &r, &["liveliness"], true);
}

/// v2 cut off and back (fleet report `r` in `dir`): lost once, seen as `detected_by` says,
/// by the cut; no task flown twice; back, it flew no task it lost unless it was handed it
/// back; every task it had not flown when lost went to a survivor or was listed lost. In
/// lockstep (`planned`) also: v2 finished, and each survivor flew what it was handed (in
/// real time a plan may come too late for a task).
fn check_cut_and_back(dir: &Path, r: &serde_json::Value, detected_by: &[&str], planned: bool) {
    assert!(r["duplicated_tasks"].as_array().unwrap().is_empty(), "{r}");
    let a: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("allocator.json")).unwrap()).unwrap();
    // The first loss is the cut's (in real time a later one is possible: a starved host can
    // delay an answer for longer than a vehicle waits).
    let losses = a["losses"].as_array().unwrap();
    assert!(!losses.is_empty() && (!planned || losses.len() == 1), "{a}");
    let loss = &losses[0];
    assert_eq!(
        (&loss["vehicle"], &loss["injected"]),
        (&serde_json::json!("v2"), &serde_json::json!(true)),
        "{a}"
    );
    let how = loss["detected_by"].as_str().unwrap();
    assert!(detected_by.contains(&how), "{how}: {a}");
    let moves = r["reallocations"].as_array().unwrap();
    let handed = |reason: &str, to: &str| -> Vec<(u64, u64)> {
        (moves.iter())
            .filter(|m| m["reason"] == reason && m["to"] == to)
            .map(|m| pair(&m["tasks"][0]))
            .collect()
    };
    let v2 = (r["vehicles"].as_array().unwrap().iter())
        .find(|v| v["name"] == "v2")
        .unwrap();
    if planned {
        assert_eq!(v2["status"], "succeeded", "back, it finished: {r}");
    }
    let before_cut: Vec<(u64, u64)> = (loss["unflown"].as_array().unwrap().iter())
        .map(pair)
        .collect();
    let given_back = handed("v2 back", "v2");
    for t in v2["collected_tasks"].as_array().unwrap().iter().map(pair) {
        assert!(
            !before_cut.contains(&t) || given_back.contains(&t),
            "v2 flew {t:?}, handed on when it was lost: {r}"
        );
    }
    // Every task v2 had not flown when it was lost went to a survivor or was listed lost,
    // and the survivors flew what they were handed.
    for t in &before_cut {
        let m = (moves.iter())
            .find(|m| m["reason"] == "v2 lost" && m["from"] == "v2" && pair(&m["tasks"][0]) == *t)
            .unwrap_or_else(|| panic!("{t:?} of v2 not reallocated: {r}"));
        if let Some(to) = m["to"].as_str().filter(|_| planned) {
            let flown = (r["vehicles"].as_array().unwrap().iter())
                .find(|v| v["name"] == to)
                .is_some_and(|v| {
                    v["collected_tasks"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .any(|c| pair(c) == *t)
                });
            assert!(flown, "{to} was handed {t:?} and did not fly it: {r}");
        }
    }
    assert!(moves.iter().any(|m| m["reason"] == "v2 back"), "{r}");
}

#[test]
fn in_real_time_a_cut_vehicle_gives_up_its_share_and_back_it_flies_only_what_nobody_else_could() {
    // v2's link is cut at its second waypoint for 1500 s of the fleet's time (3.75 s of wall
    // time at x400): it flies on, hears no answer for a second, gives up what the shore never
    // heard it collect and its share, and heads home; the allocator counts it lost (after
    // the grace, or from its own report when the link is back first) and hands its tasks
    // on; back, it rejoins with a new share. Whatever the timing: no task twice.
    let dir = temp_dir("fleet-cut-rt");
    let d = dir.to_str().unwrap();
    let out = stack(
        &[
            "fleet",
            "run",
            "--vehicles",
            "3",
            "--seed",
            "1",
            "--realtime",
            "400",
            "--no-mcap",
            "--quiet",
            "--cut-link",
            "v2@waypoint:2+1500",
            "--out",
            d,
        ],
        T,
    );
    let r = fleet_report(&dir);
    // While cut off nobody hears where it is: a close approach is possible, a failed stack
    // is not.
    assert!(matches!(out.status.code(), Some(0 | 1)), "{r}");
    let v2 = (r["vehicles"].as_array().unwrap().iter())
        .find(|v| v["name"] == "v2")
        .unwrap();
    assert_eq!(v2["exit_code"], 0, "{r}");
    let log = std::fs::read_to_string(dir.join("v2").join("vehicle-emulator.log")).unwrap();
    assert!(log.contains("link lost, share dropped"), "{log}");
    // One clock for the fleet: every vehicle's time 0 at the same wall time.
    let epochs: std::collections::BTreeSet<String> = ["v1", "v2", "v3"]
        .iter()
        .map(|v| {
            let share = std::fs::read_to_string(dir.join(v).join("share.toml")).unwrap();
            (share.lines())
                .find(|l| l.starts_with("clock_epoch_unix_s"))
                .unwrap_or_else(|| panic!("{v}: no clock epoch in {share}"))
                .to_string()
        })
        .collect();
    assert_eq!(epochs.len(), 1, "{epochs:?}");
    check_cut_and_back(&dir, &r, &["liveliness", "adrift"], false);
}

#[test]
fn a_cut_that_cannot_be_flown_is_refused_before_anything_starts() {
    for (extra, says) in [
        (
            &["--lockstep", "--cut-link", "v3@100"][..],
            "no vehicle \"v3\"",
        ),
        (&["--lockstep", "--cut-link", "v1@100+0"][..], "seconds > 0"),
        (
            &["--lockstep", "--cut-link", "v1@waypoint:x"][..],
            "waypoint count",
        ),
    ] {
        let dir = temp_dir("fleet-cut-bad");
        let mut args = vec!["fleet", "run", "--vehicles", "2", "--quiet", "--out"];
        args.push(dir.to_str().unwrap());
        args.extend_from_slice(extra);
        let out = stack(&args, T);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{extra:?}: {err}");
        assert!(
            err.contains("--cut-link") && err.contains(says),
            "{extra:?}: {err}"
        );
        assert!(
            !dir.join("allocation.json").exists(),
            "{extra:?} started a fleet"
        );
    }
}
