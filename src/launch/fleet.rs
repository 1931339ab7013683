//! `auv-stack fleet run`: N vehicles share one mission's tasks.
//!
//! The allocation ([`crate::tools::fleet::allocate`], `route_planner::team`) splits the tasks
//! before anything starts; each vehicle is then a complete stack — `run` as a child process,
//! with its own iceoryx2 domain (run id `<fleet>-vK`), run key and run directory `DIR/vK/` —
//! whose mission is the fleet's with its share written in (`[fleet]`: its tasks, the others
//! being edges like any other to it; its launch time; the separation; the tracks of the
//! vehicles it gives way to). The vehicles are put in the water one at a time
//! (`--launch-interval-s`) into one world (one seed: the same obstacles, currents and clock).
//!
//! Keeping apart is prioritised planning: v1 has right of way, v2 gives way to v1, v3 to
//! both, ... Each vehicle's emulator plays the vehicles before it along their tracks, tells
//! it their state at every sonar period (as the fleet's state messages would), and counts an
//! approach closer than the separation as a collision (kind `vehicle`); its path planner
//! avoids them like any moving obstacle. So the stacks fly one after another, each once the
//! tracks it gives way to are known. `DIR/fleet-report.json` adds the vehicles up against
//! the allocation's upper bound and one vehicle alone, and checks the separation again on
//! the tracks, every second, independently of the emulators.
//!
//! Not yet (issue #33): a shore allocator process over zenoh, the vehicles flying at once
//! and exchanging their states live, and a lost vehicle's tasks handed on.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use serde::Serialize;
use shared_types::ipc::RunId;
use shared_types::messages::MissionStatus;
use shared_types::mission::{FleetShare, FleetTrack, LossTrigger};
use shared_types::{Mission, Scenario};

use crate::args::{ClockArgs, MissionArgs, mode_name};
use crate::exit::{CmdResult, Failure, INTERNAL, MISSION_FAILED, SUCCESS};
use crate::observe::report::Report;
use crate::tools::fleet::{Allocation, allocate, team_of};

#[derive(Debug, Args, Clone)]
pub struct FleetRunArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    #[command(flatten)]
    pub clock: ClockArgs,
    /// Vehicles in the fleet.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=64))]
    pub vehicles: u32,
    /// Fleet directory (default `runs/fleet-<timestamp>-<seed>/`): `fleet-report.json` and
    /// one run directory per vehicle.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Two vehicles under way closer than this (m) count as a collision (kind `vehicle`);
    /// default twice the acceptance radius.
    #[arg(long, value_name = "M")]
    pub separation_m: Option<f64>,
    /// Vehicles are put in the water one at a time, this far apart (s of simulation time),
    /// in order: the first at 0, the next at this, ...; each waits at the start until then,
    /// its budget running. A vehicle the allocation gives no task stays on deck.
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    pub launch_interval_s: f64,
    /// Give up (exit 3) when a vehicle's mission has not ended after this many wall seconds.
    #[arg(long, default_value_t = 600.0, value_name = "S")]
    pub timeout: f64,
    /// Lose vehicle vK (its stack ends where it is) at simulation time T or on reaching
    /// its N-th waypoint: vK@T or vK@waypoint:N (repeatable). Its tasks not yet flown go to
    /// the vehicles launched after it, or are reported lost.
    #[arg(long, value_name = "vK@WHEN")]
    pub kill_vehicle: Vec<String>,
    /// No per-vehicle mission.mcap.
    #[arg(long)]
    pub no_mcap: bool,
    /// No table on stdout.
    #[arg(long)]
    pub quiet: bool,
}

/// A vehicle's stack, killed (with its process group's roles, by their parent-death signal)
/// if the fleet run ends first.
struct Vehicle {
    name: String,
    dir: PathBuf,
    /// `None`: given no task, it stays on deck (is never launched).
    child: Option<Child>,
    exit: Option<i32>,
}

impl Vehicle {
    /// Its stack's exit code once it ends; `None` if it is still running after `patience`
    /// (its own `--timeout` should have ended it) or was never started.
    fn wait(&mut self, patience: Duration) -> std::io::Result<Option<i32>> {
        let deadline = Instant::now() + patience;
        let Some(child) = self.child.as_mut() else {
            return Ok(None);
        };
        loop {
            if let Some(status) = child.try_wait()? {
                return Ok(Some(status.code().unwrap_or(INTERNAL)));
            }
            if Instant::now() > deadline {
                return Ok(None);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

impl Drop for Vehicle {
    fn drop(&mut self) {
        if let Some(child) = &mut self.child {
            if let Ok(None) = child.try_wait() {
                let _ = child.kill();
            }
            let _ = child.wait();
        }
    }
}

impl FleetRunArgs {
    pub fn run(&self) -> CmdResult {
        let mut mission = self.mission.load()?;
        self.clock.apply(&mut mission)?;
        let scenario = Scenario::generate(&mission)?;
        let separation = self.separation(&mission, &scenario)?;
        let kills = self.kills()?;
        // Each budget from the vehicle's launch: the k-th launched has k intervals less.
        let team = team_of(&mission, &scenario, self.vehicles, self.launch_interval_s)?;
        let plan = allocate(&mission, &scenario, &team)?;
        let members = team_of(&mission, &scenario, self.vehicles, 0.0)?;
        let dir = self
            .out
            .clone()
            .unwrap_or_else(|| super::run::fresh_dir("fleet-", scenario.seed));
        refuse_used(&dir, &plan)?;
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create the fleet directory {}", dir.display()))
            .map_err(Failure::bad_input)?;
        let fleet_id = RunId::generate(scenario.seed);
        if !self.quiet {
            eprintln!(
                "fleet {} of {} vehicles (seed {}, {}), fleet directory {}",
                fleet_id.as_str(),
                self.vehicles,
                scenario.seed,
                mode_name(&mission),
                dir.display()
            );
        }
        let exe = std::env::current_exe().map_err(Failure::internal)?;
        let acceptance = mission.simulation.acceptance_radius_m;
        // In order of priority: each vehicle gives way to those before it, whose tracks
        // are then known (prioritised planning: v1 has right of way over all).
        let names: Vec<String> = plan.vehicles.iter().map(|v| v.name.clone()).collect();
        let mut shares: Vec<Vec<[u32; 2]>> =
            plan.vehicles.iter().map(|v| v.tasks.clone()).collect();
        let mut reallocations = Vec::new();
        let mut vehicles: Vec<Vehicle> = Vec::new();
        let mut others: Vec<FleetTrack> = Vec::new();
        for (k, name) in names.iter().enumerate() {
            if shares[k].is_empty() {
                vehicles.push(Vehicle {
                    name: name.clone(),
                    dir: dir.join(name),
                    child: None,
                    exit: Some(SUCCESS),
                });
                continue;
            }
            let own = FleetShare {
                vehicle: name.clone(),
                tasks: shares[k].clone(),
                launch_s: self.launch_interval_s * others.len() as f64,
                separation_m: separation,
                others: others.clone(),
                lost_at: kills.get(name.as_str()).copied(),
            };
            let mut v = self
                .start(&exe, &mission, &dir, &fleet_id, own, members[k])
                .map_err(Failure::internal)?;
            let patience = Duration::from_secs_f64(self.timeout.max(1.0) + 10.0);
            v.exit = v.wait(patience).map_err(Failure::internal)?;
            let landed = read_report(&v.dir);
            let lost = self.loss(&shares, k, &landed, others.len() + 1);
            let moves = match lost {
                Some(lost) => {
                    let fleet = (names.as_slice(), members.as_slice());
                    self.reassign(&mission, &scenario, &mut shares, fleet, &lost)?
                }
                None => Vec::new(),
            };
            reallocations.extend(moves);
            let track = read_track(&v.dir.join("trajectory.csv")).unwrap_or_default();
            others.push(FleetTrack {
                vehicle: name.clone(),
                track: under_way(&track, &scenario, (members[k].0, members[k].1), acceptance)
                    .into_iter()
                    .map(|(t, p)| [t, p[0], p[1], p[2]])
                    .collect(),
            });
            vehicles.push(v);
        }
        let report = FleetReport::gather(
            &plan,
            &shares,
            reallocations,
            &vehicles,
            &scenario,
            separation,
            acceptance,
            self.launch_interval_s,
        )?;
        let text = serde_json::to_string_pretty(&report).map_err(Failure::internal)?;
        std::fs::write(dir.join("fleet-report.json"), text + "\n")
            .context("cannot write fleet-report.json")
            .map_err(Failure::internal)?;
        if !self.quiet {
            report.print(&dir);
        }
        let failed_stack = vehicles.iter().any(|v| v.exit.is_none_or(|c| c > 1));
        Ok(if failed_stack {
            INTERNAL
        } else if report.success {
            SUCCESS
        } else {
            MISSION_FAILED
        })
    }

    /// `--kill-vehicle` as vehicle name → when it is lost.
    fn kills(&self) -> Result<BTreeMap<&str, LossTrigger>, Failure> {
        let mut out = BTreeMap::new();
        for spec in &self.kill_vehicle {
            let bad =
                |why: String| Failure::bad_input(anyhow::anyhow!("--kill-vehicle {spec:?}: {why}"));
            let (name, when) = spec
                .split_once('@')
                .ok_or_else(|| bad("expected vK@SIMTIME or vK@waypoint:N".into()))?;
            name.strip_prefix('v')
                .and_then(|k| k.parse().ok())
                .and_then(|k: u32| (1..=self.vehicles).contains(&k).then_some(k))
                .ok_or_else(|| bad(format!("no vehicle {name:?} (v1..v{})", self.vehicles)))?;
            let trigger = match when.strip_prefix("waypoint:") {
                Some(n) => LossTrigger::Waypoint(
                    n.parse()
                        .ok()
                        .filter(|n| *n >= 1)
                        .ok_or_else(|| bad(format!("{n:?} is not a waypoint count >= 1")))?,
                ),
                None => LossTrigger::SimTime(
                    when.parse::<f64>()
                        .ok()
                        .filter(|t| t.is_finite() && *t >= 0.0)
                        .ok_or_else(|| {
                            bad(format!("{when:?} is not a simulation time in seconds"))
                        })?,
                ),
            };
            out.insert(name, trigger);
        }
        Ok(out)
    }

    /// Vehicle `k`'s loss, if its report says it was lost; `launched` vehicles are in the
    /// water by then, itself included.
    fn loss(
        &self,
        shares: &[Vec<[u32; 2]>],
        k: usize,
        report: &Report,
        launched: usize,
    ) -> Option<Loss> {
        if report.status != Some(MissionStatus::Lost) {
            return None;
        }
        Some(Loss {
            vehicle: k,
            time_s: report.mission_time_s,
            unflown: shares[k]
                .iter()
                .filter(|t| !report.collected_tasks.iter().any(|&(a, b)| same(t, [a, b])))
                .copied()
                .collect(),
            next_launch_s: self.launch_interval_s * launched as f64,
        })
    }

    /// After a vehicle is lost, the vehicles launched after the loss share their tasks and
    /// its unflown ones anew; what none of them can fly in time is left out (lost). Those
    /// already in the water keep theirs: handing a task to a vehicle under way is not built
    /// (the stacks fly one after another, so the loss is news only to vehicles not launched
    /// yet). The moves, as the report lists them.
    fn reassign(
        &self,
        mission: &Mission,
        scenario: &Scenario,
        shares: &mut [Vec<[u32; 2]>],
        (names, members): (&[String], &[(u32, u32, f64)]),
        lost: &Loss,
    ) -> Result<Vec<Move>, Failure> {
        let later: Vec<usize> = (lost.vehicle + 1..shares.len()).collect();
        if lost.unflown.is_empty() || later.is_empty() || lost.next_launch_s < lost.time_s {
            return Ok(lost
                .unflown
                .iter()
                .map(|t| Move {
                    time_s: lost.time_s,
                    reason: format!("{} lost; no vehicle launched after it", names[lost.vehicle]),
                    from: Some(names[lost.vehicle].clone()),
                    to: None,
                    tasks: vec![*t],
                })
                .collect());
        }
        let mut owner: Vec<([u32; 2], usize)> =
            lost.unflown.iter().map(|t| (*t, lost.vehicle)).collect();
        for &j in &later {
            owner.extend(shares[j].iter().map(|t| (*t, j)));
        }
        let mut pool = scenario.clone();
        pool.tasks
            .retain(|t| owner.iter().any(|(o, _)| same(o, [t.from, t.to])));
        let team: Vec<(u32, u32, f64)> = (later.iter().enumerate())
            .map(|(i, &j)| {
                let (a, b, t) = members[j];
                (
                    a,
                    b,
                    t - lost.next_launch_s - self.launch_interval_s * i as f64,
                )
            })
            .collect();
        let plan = allocate(mission, &pool, &team)?;
        let new_owner = |t: &[u32; 2]| {
            later
                .iter()
                .zip(&plan.vehicles)
                .find(|(_, v)| v.tasks.iter().any(|n| same(n, *t)))
                .map(|(&j, _)| j)
        };
        let moves = owner
            .iter()
            .filter_map(|&(t, from)| {
                let to = new_owner(&t);
                (to != Some(from)).then(|| Move {
                    time_s: lost.time_s,
                    reason: format!("{} lost", names[lost.vehicle]),
                    from: Some(names[from].clone()),
                    to: to.map(|j| names[j].clone()),
                    tasks: vec![t],
                })
            })
            .collect();
        for (&j, new) in later.iter().zip(&plan.vehicles) {
            shares[j] = new.tasks.clone();
        }
        Ok(moves)
    }

    /// The separation to keep, once the flags are checked against the mission.
    fn separation(&self, mission: &Mission, scenario: &Scenario) -> Result<f64, Failure> {
        let last_launch = self.launch_interval_s * f64::from(self.vehicles - 1);
        if !(self.launch_interval_s.is_finite()
            && self.launch_interval_s >= 0.0
            && last_launch < scenario.t_available_s)
        {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "--launch-interval-s: {} s puts the last of {} vehicles in the water at {last_launch} s, not within the {} s available",
                self.launch_interval_s,
                self.vehicles,
                scenario.t_available_s
            )));
        }
        match self.separation_m {
            Some(s) if s.is_finite() && s >= 0.0 => Ok(s),
            Some(s) => Err(Failure::bad_input(anyhow::anyhow!(
                "--separation-m: a distance of 0 m or more, got {s}"
            ))),
            None => Ok(2.0 * mission.simulation.acceptance_radius_m),
        }
    }

    /// Start vehicle `name`'s stack on its share of the tasks.
    fn start(
        &self,
        exe: &Path,
        mission: &Mission,
        fleet_dir: &Path,
        fleet_id: &RunId,
        share: FleetShare,
        (start, destination, t_available_s): (u32, u32, f64),
    ) -> anyhow::Result<Vehicle> {
        let name = share.vehicle.clone();
        let dir = fleet_dir.join(&name);
        std::fs::create_dir_all(&dir)?;
        let mut own = mission.clone();
        own.fleet = Some(share);
        own.team.clear();
        own.graph.start = start;
        own.graph.destination = destination;
        own.budget.t_available_s = t_available_s;
        let share_file = dir.join("share.toml");
        std::fs::write(&share_file, own.to_toml_string()?)?;
        let log = std::fs::File::create(dir.join("launcher.log"))?;
        let mut cmd = Command::new(exe);
        cmd.arg("run")
            .arg("--quiet")
            .arg("--no-plots")
            .arg("--mission")
            .arg(&share_file)
            .arg("--out")
            .arg(&dir)
            .arg("--run-id")
            .arg(format!("{}-{name}", fleet_id.as_str()))
            .arg("--timeout")
            .arg(self.timeout.to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::from(log.try_clone()?))
            .stderr(Stdio::from(log));
        if self.no_mcap {
            cmd.arg("--no-mcap");
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start vehicle {name}"))?;
        Ok(Vehicle {
            name,
            dir,
            child: Some(child),
            exit: None,
        })
    }
}

#[derive(Debug, Serialize)]
struct VehicleRow {
    name: String,
    /// The vehicle's `run` exit code (0 success, 1 mission failed; none: still running when
    /// the fleet gave up).
    exit_code: Option<i32>,
    status: String,
    total_weight: f64,
    collected_tasks: Vec<(u32, u32)>,
    allocated_tasks: Vec<[u32; 2]>,
    final_route: Vec<u32>,
    t_remaining_s: f64,
    /// Collisions its own emulator counted: obstacles, seafloor, keep-out, and approaches
    /// to the vehicles it gives way to.
    collisions: u32,
    collisions_by_kind: BTreeMap<String, u32>,
    faults: Vec<serde_json::Value>,
}

/// Tasks given to a vehicle (`from` none: the first allocation) or taken from one.
#[derive(Debug, Serialize)]
struct Move {
    time_s: f64,
    reason: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    from: Option<String>,
    /// `None`: no vehicle left can fly it in time (lost).
    to: Option<String>,
    tasks: Vec<[u32; 2]>,
}

/// A vehicle lost: which, when, its tasks it had not flown, and when the next vehicle can
/// be launched at the earliest.
struct Loss {
    vehicle: usize,
    time_s: f64,
    unflown: Vec<[u32; 2]>,
    next_launch_s: f64,
}

/// Whether two `[from, to]` pairs name the same (undirected) task edge.
fn same(a: &[u32; 2], b: [u32; 2]) -> bool {
    (a[0].min(a[1]), a[0].max(a[1])) == (b[0].min(b[1]), b[0].max(b[1]))
}

/// A run directory's report (empty when it has none).
fn read_report(dir: &Path) -> Report {
    std::fs::read(dir.join("report.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or_default()
}

#[derive(Debug, Serialize)]
struct TaskRow {
    task: [u32; 2],
    weight: f64,
    owner: Option<String>,
    flown_by: Vec<String>,
}

/// Two vehicles under way closer than the separation.
#[derive(Debug, Serialize)]
struct Approach {
    vehicles: [String; 2],
    sim_time_s: f64,
    distance_m: f64,
}

#[derive(Debug, Serialize)]
struct FleetReport {
    seed: u64,
    success: bool,
    total_weight: f64,
    upper_bound: f64,
    planned_weight: f64,
    single_vehicle_weight: f64,
    separation_m: f64,
    launch_interval_s: f64,
    /// Closest two vehicles under way came (m), from their tracks; none with fewer than two.
    min_separation_m: Option<f64>,
    /// Every approach closer than `separation_m`, from the tracks (every second).
    vehicle_collisions: Vec<Approach>,
    vehicles: Vec<VehicleRow>,
    allocations: Vec<Move>,
    reallocations: Vec<Move>,
    lost_tasks: Vec<[u32; 2]>,
    /// Tasks collected by more than one vehicle (none by construction; checked).
    duplicated_tasks: Vec<[u32; 2]>,
    tasks: Vec<TaskRow>,
}

impl FleetReport {
    #[allow(clippy::too_many_arguments)]
    fn gather(
        plan: &Allocation,
        shares: &[Vec<[u32; 2]>],
        reallocations: Vec<Move>,
        vehicles: &[Vehicle],
        scenario: &shared_types::Scenario,
        separation: f64,
        acceptance: f64,
        launch_interval_s: f64,
    ) -> Result<FleetReport, Failure> {
        let mut rows = Vec::new();
        let mut tracks = Vec::new();
        for ((v, share), planned) in vehicles.iter().zip(shares).zip(&plan.vehicles) {
            let report = read_report(&v.dir);
            let status = match v.child {
                None => "idle".to_string(),
                Some(_) => report
                    .status
                    .and_then(|s| serde_json::to_value(s).ok())
                    .and_then(|s| s.as_str().map(str::to_owned))
                    .unwrap_or_else(|| "no report".into()),
            };
            rows.push(VehicleRow {
                name: v.name.clone(),
                exit_code: v.exit,
                status,
                total_weight: report.total_weight,
                collected_tasks: report.collected_tasks.clone(),
                allocated_tasks: share.clone(),
                final_route: report.final_route.clone(),
                t_remaining_s: match v.child {
                    None => planned.t_available_s,
                    Some(_) => report.t_remaining_s,
                },
                collisions: report.collisions,
                collisions_by_kind: report.collisions_by_kind.clone(),
                faults: report.faults.clone(),
            });
            let track = read_track(&v.dir.join("trajectory.csv")).unwrap_or_default();
            let ends = (planned.start, planned.destination);
            tracks.push(under_way(&track, scenario, ends, acceptance));
        }
        // From the tracks, independently of what each vehicle's emulator counted (the one
        // with right of way counts none: it does not know the others).
        let (approaches, min_separation) = approaches(&rows, &tracks, separation);
        let tasks: Vec<TaskRow> = plan
            .tasks
            .iter()
            .map(|&(a, b, weight)| {
                let key = (a.min(b), a.max(b));
                let is = |t: &[u32; 2]| (t[0].min(t[1]), t[0].max(t[1])) == key;
                TaskRow {
                    task: [a, b],
                    weight,
                    // The last in order that was given it: a task of a lost vehicle moves
                    // to a later one.
                    owner: shares
                        .iter()
                        .zip(&rows)
                        .rev()
                        .find(|(share, _)| share.iter().any(is))
                        .map(|(_, r)| r.name.clone()),
                    flown_by: rows
                        .iter()
                        .filter(|r| r.collected_tasks.iter().any(|&(x, y)| is(&[x, y])))
                        .map(|r| r.name.clone())
                        .collect(),
                }
            })
            .collect();
        // A vehicle lost by --kill-vehicle is the test's doing; the others must finish.
        let success = approaches.is_empty()
            && rows
                .iter()
                .all(|r| (r.exit_code == Some(0) || r.status == "lost") && r.collisions == 0);
        Ok(FleetReport {
            seed: scenario.seed,
            success,
            total_weight: rows.iter().map(|r| r.total_weight).sum(),
            upper_bound: plan.upper_bound,
            planned_weight: plan.total_weight,
            single_vehicle_weight: plan.single_vehicle_weight,
            separation_m: separation,
            launch_interval_s,
            min_separation_m: min_separation,
            vehicle_collisions: approaches,
            allocations: plan
                .vehicles
                .iter()
                .map(|v| Move {
                    time_s: 0.0,
                    reason: "initial".into(),
                    from: None,
                    to: Some(v.name.clone()),
                    tasks: v.tasks.clone(),
                })
                .collect(),
            reallocations,
            // Given to a vehicle at some point, flown by none.
            lost_tasks: tasks
                .iter()
                .filter(|t| {
                    let given = plan
                        .vehicles
                        .iter()
                        .any(|v| v.tasks.iter().any(|g| same(g, t.task)));
                    (given || t.owner.is_some()) && t.flown_by.is_empty()
                })
                .map(|t| t.task)
                .collect(),
            duplicated_tasks: tasks
                .iter()
                .filter(|t| t.flown_by.len() > 1)
                .map(|t| t.task)
                .collect(),
            tasks,
            vehicles: rows,
        })
    }

    fn print(&self, dir: &Path) {
        println!(
            "{:<6} {:<18} {:>7} {:>12} {:>10}  tasks",
            "vehicle", "status", "weight", "remaining s", "collisions"
        );
        for r in &self.vehicles {
            println!(
                "{:<6} {:<18} {:>7} {:>12.1} {:>10}  {:?}",
                r.name, r.status, r.total_weight, r.t_remaining_s, r.collisions, r.collected_tasks
            );
        }
        println!(
            "fleet weight {} (planned {}, upper bound {:.1}; one vehicle alone {}); closest approach {}; {} vehicle collision(s): {}",
            self.total_weight,
            self.planned_weight,
            self.upper_bound,
            self.single_vehicle_weight,
            self.min_separation_m
                .map_or("-".into(), |d| format!("{d:.1} m")),
            self.vehicle_collisions.len(),
            if self.success { "SUCCESS" } else { "FAILED" }
        );
        println!("report {}", dir.join("fleet-report.json").display());
    }
}

/// A fleet directory must not hold another fleet run's results (they would be mixed).
fn refuse_used(dir: &Path, plan: &Allocation) -> Result<(), Failure> {
    let held = std::iter::once(dir.join("fleet-report.json"))
        .chain(
            plan.vehicles
                .iter()
                .map(|v| dir.join(&v.name).join("report.json")),
        )
        .find(|f| f.exists());
    if let Some(f) = held {
        return Err(Failure::bad_input(anyhow::anyhow!(
            "--out {}: the directory already holds a fleet run ({}); choose another directory",
            dir.display(),
            f.display()
        )));
    }
    Ok(())
}

/// `(t, [x, y, z])` rows of a run's trajectory.csv.
fn read_track(path: &Path) -> Option<Vec<(f64, [f64; 3])>> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut out = Vec::new();
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line.split(',').filter_map(|x| x.parse().ok()).collect();
        if let [t, x, y, z] = v[..] {
            out.push((t, [x, y, z]));
        }
    }
    Some(out)
}

/// The part of a track between leaving the start's acceptance sphere and entering the
/// destination's: vehicles are launched and recovered there one at a time, at the surface.
fn under_way(
    track: &[(f64, [f64; 3])],
    sc: &shared_types::Scenario,
    (start, destination): (u32, u32),
    r: f64,
) -> Vec<(f64, [f64; 3])> {
    let near = |id: u32, p: [f64; 3], r: f64| {
        sc.waypoint(id).is_some_and(|w| {
            let q = w.pos();
            let d2: f64 = (0..3).map(|a| (p[a] - q[a]).powi(2)).sum();
            d2 <= r * r
        })
    };
    let first = track
        .iter()
        .position(|(_, p)| !near(start, *p, r))
        .unwrap_or(track.len());
    let last = track[first..]
        .iter()
        .position(|(_, p)| near(destination, *p, r))
        .map_or(track.len(), |k| first + k);
    track[first..last].to_vec()
}

/// Position on `track` at `t` (linear between samples), `None` outside it.
fn at(track: &[(f64, [f64; 3])], t: f64) -> Option<[f64; 3]> {
    let k = track.partition_point(|(s, _)| *s < t);
    if k == 0 {
        return (track.first()?.0 == t).then(|| track[0].1);
    }
    let (t1, b) = *track.get(k)?;
    let (t0, a) = track[k - 1];
    let f = if t1 > t0 { (t - t0) / (t1 - t0) } else { 0.0 };
    Some(std::array::from_fn(|i| a[i] + f * (b[i] - a[i])))
}

/// Every time two vehicles come closer than `separation` (once per approach: a pair counts
/// again only after it was farther apart again), checked every second of simulation time;
/// and the closest they came.
fn approaches(
    rows: &[VehicleRow],
    tracks: &[Vec<(f64, [f64; 3])>],
    separation: f64,
) -> (Vec<Approach>, Option<f64>) {
    let mut out = Vec::new();
    let mut closest: Option<f64> = None;
    for i in 0..tracks.len() {
        for j in i + 1..tracks.len() {
            let (a, b) = (&tracks[i], &tracks[j]);
            let (Some(a0), Some(b0)) = (a.first(), b.first()) else {
                continue;
            };
            let (Some(a1), Some(b1)) = (a.last(), b.last()) else {
                continue;
            };
            let (from, to) = (a0.0.max(b0.0).ceil(), a1.0.min(b1.0));
            let mut inside = false;
            let mut t = from;
            while t <= to {
                if let (Some(p), Some(q)) = (at(a, t), at(b, t)) {
                    let d = (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>().sqrt();
                    closest = Some(closest.map_or(d, |c| c.min(d)));
                    if d < separation && !inside {
                        out.push(Approach {
                            vehicles: [rows[i].name.clone(), rows[j].name.clone()],
                            sim_time_s: t,
                            distance_m: d,
                        });
                    }
                    inside = d < separation;
                }
                t += 1.0;
            }
        }
    }
    (out, closest)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(name: &str) -> VehicleRow {
        VehicleRow {
            name: name.into(),
            exit_code: Some(0),
            status: "succeeded".into(),
            total_weight: 0.0,
            collected_tasks: Vec::new(),
            allocated_tasks: Vec::new(),
            final_route: Vec::new(),
            t_remaining_s: 0.0,
            collisions: 0,
            collisions_by_kind: BTreeMap::new(),
            faults: Vec::new(),
        }
    }

    /// Straight at 2 m/s from `from` along `dir` (a unit vector), sampled every 2 s for 100 s.
    fn straight(from: [f64; 2], dir: [f64; 2]) -> Vec<(f64, [f64; 3])> {
        (0..=50)
            .map(|k| {
                let t = 2.0 * k as f64;
                (
                    t,
                    [from[0] + 2.0 * t * dir[0], from[1] + 2.0 * t * dir[1], 30.0],
                )
            })
            .collect()
    }

    #[test]
    fn crossing_tracks_are_one_approach_at_the_first_second_inside() {
        // A east along y = 0, B north along x = 0: both at the origin at t = 50 s, apart by
        // √2·|2t − 100| m, so closer than 30 m from t = 39.4 s to 60.6 s.
        let a = straight([-100.0, 0.0], [1.0, 0.0]);
        let b = straight([0.0, -100.0], [0.0, 1.0]);
        let far = straight([-100.0, 500.0], [1.0, 0.0]);
        let rows = [row("v1"), row("v2"), row("v3")];
        let (found, closest) = approaches(&rows, &[a, b, far], 30.0);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].vehicles, ["v1".to_string(), "v2".to_string()]);
        assert_eq!(found[0].sim_time_s, 40.0);
        assert!((found[0].distance_m - 20.0 * 2f64.sqrt()).abs() < 1e-9);
        assert!(closest.unwrap().abs() < 1e-9);
    }

    #[test]
    fn a_pair_that_parts_and_meets_again_counts_twice() {
        // B waits at (0, 20) while A passes east (t = 50 s) and back west (t = 150 s).
        let mut a = straight([-100.0, 0.0], [1.0, 0.0]);
        let back: Vec<(f64, [f64; 3])> = straight([100.0, 0.0], [-1.0, 0.0])
            .into_iter()
            .skip(1)
            .map(|(t, p)| (t + 100.0, p))
            .collect();
        a.extend(back);
        let b: Vec<(f64, [f64; 3])> = (0..=100)
            .map(|k| (2.0 * k as f64, [0.0, 20.0, 30.0]))
            .collect();
        let (found, closest) = approaches(&[row("v1"), row("v2")], &[a, b], 30.0);
        let times: Vec<f64> = found.iter().map(|f| f.sim_time_s).collect();
        // Closer than 30 m while |x| < √(30² − 20²) = 22.4 m: from x = -22 (t = 39 s) and,
        // on the way back, from x = 22 (t = 139 s).
        assert_eq!(times, [39.0, 139.0]);
        assert!((closest.unwrap() - 20.0).abs() < 1e-9);
    }

    #[test]
    fn a_track_is_interpolated_and_ends_where_it_ends() {
        let a = straight([0.0, 0.0], [1.0, 0.0]);
        assert_eq!(at(&a, 3.0), Some([6.0, 0.0, 30.0]));
        assert_eq!(at(&a, 0.0), Some([0.0, 0.0, 30.0]));
        assert_eq!(at(&a, 100.5), None);
        assert_eq!(at(&a, -1.0), None);
    }
}
