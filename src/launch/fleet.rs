//! `auv-stack fleet run`: N vehicles share one mission's tasks and fly at once.
//!
//! The allocation ([`crate::tools::fleet::allocate`], `route_planner::team`) splits the tasks
//! before anything starts. The fleet's allocator ([`super::allocator`], `fleet allocator`)
//! listens on a loopback port; each vehicle with tasks is then a complete stack — `run
//! --join-fleet` as a child process, with its own iceoryx2 domain (run id `<fleet>-vK`), the
//! fleet key, its run directory `DIR/vK/` — on the mission with its share written in
//! (`[fleet]`: its tasks, the others being edges like any other to it; its launch time; the
//! separation). All fly at once in one world (one seed: the same obstacles, currents and
//! clock), put in the water one at a time (`--launch-interval-s`).
//!
//! At every sonar period each vehicle reports to the allocator over zenoh and hears back
//! where the others under way were; its path planner avoids them like any moving obstacle,
//! its emulator counts an approach closer than the separation as a collision (kind
//! `vehicle`). In lockstep the allocator holds the fleet's clock, so the same seed gives the
//! same fleet. `--kill-vehicle` has the allocator ask for a vehicle's death at a sonar
//! period; this launcher SIGKILLs every process of it, the allocator sees its link go and
//! hands its unflown tasks to the survivors, who re-plan. `--cut-link` puts a relay
//! ([`super::link_cut`]) between a vehicle and the allocator, which this launcher cuts and
//! restores when the allocator asks.
//! `DIR/fleet-report.json` adds the vehicles up against the allocation's upper bound and
//! one vehicle alone, and checks the separation again on the tracks, every second,
//! independently of the emulators; `DIR/fleet.mcap` is the fleet's scene as the allocator
//! saw it.
//!
//! Not yet (issue #33): the others' planned paths in the prediction, a hand-over mid-edge.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use serde::Serialize;
use shared_types::ipc::{RunId, RunKey};
use shared_types::mission::{ClockMode, FleetShare, LossTrigger};
use shared_types::scenario::same_edge;
use shared_types::{Mission, Scenario};

use super::allocator::AllocatorLog;
use super::link_cut::CutLink;
use crate::args::{ClockArgs, MissionArgs, mode_name};
use crate::exit::{CmdResult, Failure, INTERNAL, MISSION_FAILED, SUCCESS};
use crate::formats::allocation::{AllocatedVehicle, AllocationFile};
use crate::link::session::Endpoint;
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
    /// the survivors, or are reported lost.
    #[arg(long, value_name = "vK@WHEN")]
    pub kill_vehicle: Vec<String>,
    /// Cut vehicle vK's link to the allocator at simulation time T or its N-th waypoint,
    /// for SECONDS of the fleet's time (none: for good): vK@WHEN[+SECONDS] (repeatable).
    /// The allocator counts it lost once the link has been down 3 s and hands its tasks on;
    /// back, it flies what nobody else could. In real time the vehicle flies on: with no
    /// answer for 1 s of wall time it gives up the tasks the shore never heard it collect,
    /// drops its share and heads home.
    #[arg(long, value_name = "vK@WHEN[+S]")]
    pub cut_link: Vec<String>,
    /// No `fleet.mcap` (the fleet's scene) and no per-vehicle `mission.mcap`.
    #[arg(long)]
    pub no_mcap: bool,
    /// Serve the fleet's scene (every vehicle, the tasks by owner) over the Foxglove
    /// WebSocket protocol at HOST:PORT while the fleet flies.
    #[arg(long, value_name = "HOST:PORT")]
    pub live: Option<String>,
    /// Where the allocator listens for the vehicles (and a shore monitor may connect);
    /// default a free loopback port.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Option<String>,
    /// No table on stdout.
    #[arg(long)]
    pub quiet: bool,
}

/// `--kill-vehicle vK@SIMTIME` or `vK@waypoint:N` of a fleet of `vehicles`: the vehicle's
/// name and when it is lost.
pub fn parse_kill(spec: &str, vehicles: u32) -> Result<(String, LossTrigger), Failure> {
    parse_when("--kill-vehicle", spec, vehicles)
}

/// `--cut-link vK@WHEN[+SECONDS]`: the vehicle, when its link is cut, and for how long of
/// the fleet's time (none: for good).
pub fn parse_cut(spec: &str, vehicles: u32) -> Result<(String, LossTrigger, Option<f64>), Failure> {
    let (when, for_s) = match spec.rsplit_once('+') {
        Some((when, s)) => {
            let s = s.parse::<f64>().ok().filter(|s| s.is_finite() && *s > 0.0);
            let s = s.ok_or_else(|| {
                Failure::bad_input(anyhow::anyhow!(
                    "--cut-link {spec:?}: the cut's length after '+' is not a number of seconds > 0"
                ))
            })?;
            (when, Some(s))
        }
        None => (spec, None),
    };
    let (name, trigger) = parse_when("--cut-link", when, vehicles)?;
    Ok((name, trigger, for_s))
}

fn parse_when(flag: &str, spec: &str, vehicles: u32) -> Result<(String, LossTrigger), Failure> {
    let bad = |why: String| Failure::bad_input(anyhow::anyhow!("{flag} {spec:?}: {why}"));
    let (name, when) = spec
        .split_once('@')
        .ok_or_else(|| bad("expected vK@SIMTIME or vK@waypoint:N".into()))?;
    name.strip_prefix('v')
        .and_then(|k| k.parse().ok())
        .and_then(|k: u32| (1..=vehicles).contains(&k).then_some(k))
        .ok_or_else(|| bad(format!("no vehicle {name:?} (v1..v{vehicles})")))?;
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
                .ok_or_else(|| bad(format!("{when:?} is not a simulation time in seconds")))?,
        ),
    };
    Ok((name.to_string(), trigger))
}

/// A vehicle's stack, killed (with its roles, by their parent-death signal) if the fleet run
/// ends first.
struct Vehicle {
    name: String,
    dir: PathBuf,
    /// `None`: given no task, it stays on deck (is never launched).
    child: Option<Child>,
    exit: Option<i32>,
    /// Killed by the fleet (`--kill-vehicle`, or the fleet ending without it).
    killed: bool,
    /// Its link to the allocator, when it is to be cut (`--cut-link`).
    link: Option<CutLink>,
}

impl Vehicle {
    /// Note its stack's exit code once it has ended.
    fn poll(&mut self) -> std::io::Result<()> {
        if let (None, Some(child)) = (self.exit, self.child.as_mut())
            && let Some(status) = child.try_wait()?
        {
            self.exit = Some(status.code().unwrap_or(INTERNAL));
        }
        Ok(())
    }

    /// Every process of its stack at once: SIGKILL of its launcher.
    fn kill(&mut self) {
        if let (None, Some(child)) = (self.exit, self.child.as_mut()) {
            let _ = child.kill();
            let _ = child.wait();
            self.killed = true;
        }
    }
}

/// The fleet's allocator as `fleet run` holds it: the process, its kill requests, where the
/// vehicles' bridges connect to it, the fleet key.
struct FleetLink {
    allocator: Child,
    requests: std::sync::mpsc::Receiver<(String, String)>,
    endpoint: Endpoint,
    key_file: PathBuf,
}

/// What the allocator saw (empty if it wrote nothing).
fn read_allocator_log(dir: &Path) -> AllocatorLog {
    std::fs::read(dir.join("allocator.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or(AllocatorLog {
            vehicles: Vec::new(),
            losses: Vec::new(),
            reallocations: Vec::new(),
            reports_in: 0,
            ticks_out: 0,
            bytes_in: 0,
            bytes_out: 0,
            refused: 0,
            wall_s: 0.0,
            cpu_s: 0.0,
            live: None,
        })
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
        let listen = self.check_faults_and_endpoints()?;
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
        let lockstep = mission.simulation.mode == ClockMode::Lockstep;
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
        let link = self
            .start_allocator(
                &exe,
                (&dir, &mission),
                &plan,
                (lockstep, separation, listen),
            )
            .map_err(Failure::internal)?;
        if let (Some(a), false) = (&self.live, self.quiet) {
            eprintln!("fleet: the fleet's scene live on ws://{a} (in Foxglove: Open connection)");
        }
        let mut vehicles = Vec::new();
        let mut launched = 0;
        // In real time every vehicle's simulation time is 0 at one wall time, a moment after
        // all their stacks have started.
        let epoch = (!lockstep)
            .then(|| shared_types::clock::unix_now_s() + 0.5 + 0.25 * f64::from(self.vehicles));
        for (k, v) in plan.vehicles.iter().enumerate() {
            if v.tasks.is_empty() {
                vehicles.push(Vehicle {
                    name: v.name.clone(),
                    dir: dir.join(&v.name),
                    child: None,
                    exit: Some(SUCCESS),
                    killed: false,
                    link: None,
                });
                continue;
            }
            let own = FleetShare {
                vehicle: v.name.clone(),
                tasks: v.tasks.clone(),
                launch_s: self.launch_interval_s * f64::from(launched),
                separation_m: separation,
                others: Vec::new(),
                lost_at: None,
                live: true,
                clock_epoch_unix_s: epoch,
            };
            launched += 1;
            vehicles.push(
                self.start(&exe, &mission, (&dir, &fleet_id, &link), own, members[k])
                    .map_err(Failure::internal)?,
            );
        }
        let allocator_exit = self.supervise(link, &mut vehicles, lockstep)?;
        let log = read_allocator_log(&dir);
        let report = FleetReport::gather(
            &plan,
            &log,
            &vehicles,
            &scenario,
            separation,
            mission.simulation.acceptance_radius_m,
            self.launch_interval_s,
        )?;
        let text = serde_json::to_string_pretty(&report).map_err(Failure::internal)?;
        std::fs::write(dir.join("fleet-report.json"), text + "\n")
            .context("cannot write fleet-report.json")
            .map_err(Failure::internal)?;
        if !self.quiet {
            report.print(&dir);
        }
        let failed_stack = allocator_exit != Some(SUCCESS)
            || vehicles
                .iter()
                .any(|v| !v.killed && v.exit.is_none_or(|c| c > 1));
        Ok(if failed_stack {
            INTERNAL
        } else if report.success {
            SUCCESS
        } else {
            MISSION_FAILED
        })
    }

    /// The fleet's key and allocation in `dir`, and its allocator, listening on a free
    /// loopback port for the vehicles' bridges.
    fn start_allocator(
        &self,
        exe: &Path,
        (dir, mission): (&Path, &Mission),
        plan: &Allocation,
        (lockstep, separation, endpoint): (bool, f64, Endpoint),
    ) -> anyhow::Result<FleetLink> {
        let key_file = dir.join("fleet.key");
        RunKey::generate()?.write_new_file(&key_file)?;
        let mission_file = dir.join("mission.toml");
        std::fs::write(&mission_file, mission.to_toml_string()?)?;
        let allocation = AllocationFile {
            vehicles: (plan.vehicles.iter())
                .filter(|v| !v.tasks.is_empty())
                .enumerate()
                .map(|(i, v)| AllocatedVehicle {
                    name: v.name.clone(),
                    start: v.start,
                    destination: v.destination,
                    launch_s: self.launch_interval_s * i as f64,
                    tasks: v.tasks.clone(),
                })
                .collect(),
        };
        let allocation_file = dir.join("allocation.json");
        std::fs::write(
            &allocation_file,
            serde_json::to_string_pretty(&allocation)? + "\n",
        )?;
        let mut cmd = Command::new(exe);
        cmd.args(["fleet", "allocator", "--listen", endpoint.as_str()])
            .arg("--key-file")
            .arg(&key_file)
            .arg("--allocation")
            .arg(&allocation_file)
            .arg("--mission")
            .arg(&mission_file)
            .arg("--out")
            .arg(dir.join("allocator.json"))
            .arg("--timeout")
            .arg((self.timeout + 10.0).to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::from(std::fs::File::create(
                dir.join("allocator.log"),
            )?));
        if lockstep {
            cmd.arg("--lockstep");
        }
        cmd.arg("--separation-m").arg(separation.to_string());
        if !self.no_mcap {
            cmd.arg("--mcap").arg(dir.join("fleet.mcap"));
        }
        if let Some(a) = &self.live {
            cmd.arg("--live").arg(a);
        }
        for k in &self.kill_vehicle {
            cmd.arg("--kill-vehicle").arg(k);
        }
        for c in &self.cut_link {
            cmd.arg("--cut-link").arg(c);
        }
        let mut child = cmd.spawn().context("cannot start the fleet's allocator")?;
        // Its requests, a line each: `kill vK`, `cut vK`, `restore vK`.
        let (tx, requests) = std::sync::mpsc::channel();
        let stdout = child
            .stdout
            .take()
            .context("the allocator's stdout is not piped")?;
        std::thread::spawn(move || {
            use std::io::BufRead;
            for line in std::io::BufReader::new(stdout)
                .lines()
                .map_while(Result::ok)
            {
                if let Some((word, name)) = line.split_once(' ')
                    && ["kill", "cut", "restore"].contains(&word)
                {
                    let _ = tx.send((word.to_string(), name.trim().to_string()));
                }
            }
        });
        Ok(FleetLink {
            allocator: child,
            requests,
            endpoint,
            key_file,
        })
    }

    /// Until every vehicle's stack and the allocator have ended: a vehicle the allocator
    /// asks to be killed loses every process at once (SIGKILL of its launcher; its roles
    /// follow by their parent-death signal). The allocator's exit code.
    fn supervise(
        &self,
        mut link: FleetLink,
        vehicles: &mut [Vehicle],
        lockstep: bool,
    ) -> Result<Option<i32>, Failure> {
        let deadline = Instant::now() + Duration::from_secs_f64(self.timeout.max(1.0) + 20.0);
        let mut allocator_exit = None;
        loop {
            match link.requests.recv_timeout(Duration::from_millis(5)) {
                Ok((word, name)) => {
                    if let Some(v) = vehicles.iter_mut().find(|v| v.name == name) {
                        let link = v.link.as_ref();
                        match word.as_str() {
                            "kill" => v.kill(),
                            "cut" => link.into_iter().for_each(CutLink::cut),
                            _ => link.into_iter().for_each(CutLink::restore),
                        }
                        if !self.quiet {
                            let what = match word.as_str() {
                                "kill" => "lost (killed, --kill-vehicle)",
                                "cut" => "link cut (--cut-link)",
                                _ => "link restored (--cut-link)",
                            };
                            eprintln!("fleet: {name} {what}");
                        }
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {}
            }
            for v in vehicles.iter_mut() {
                v.poll().map_err(Failure::internal)?;
            }
            if allocator_exit.is_none() {
                allocator_exit = link
                    .allocator
                    .try_wait()
                    .map_err(Failure::internal)?
                    .map(|s| s.code().unwrap_or(INTERNAL));
            }
            // In lockstep a vehicle whose link stays cut waits for a fleet that has ended: end
            // it (in real time it flies home by itself).
            if allocator_exit.is_some() && lockstep {
                for v in vehicles
                    .iter_mut()
                    .filter(|v| v.link.as_ref().is_some_and(CutLink::is_cut))
                {
                    v.kill();
                }
            }
            let stacks_done = vehicles.iter().all(|v| v.exit.is_some() || v.killed);
            if stacks_done && allocator_exit.is_some() {
                return Ok(allocator_exit);
            }
            // A fleet without its allocator waits for nobody: end it.
            let allocator_failed = allocator_exit.is_some_and(|c| c != SUCCESS);
            if allocator_failed || Instant::now() > deadline {
                for v in vehicles.iter_mut() {
                    v.kill();
                }
                let _ = link.allocator.kill();
                let _ = link.allocator.wait();
                return Ok(allocator_exit.or(Some(INTERNAL)));
            }
        }
    }

    /// The fault flags and addresses checked before anything starts; where the allocator
    /// listens.
    fn check_faults_and_endpoints(&self) -> Result<Endpoint, Failure> {
        for spec in &self.kill_vehicle {
            parse_kill(spec, self.vehicles)?;
        }
        for spec in &self.cut_link {
            parse_cut(spec, self.vehicles)?;
        }
        if let Some(a) = &self.live {
            crate::observe::live::parse_address(a).map_err(Failure::bad_input)?;
        }
        match &self.listen {
            Some(e) => {
                let e = Endpoint::parse("--listen", e).map_err(Failure::bad_input)?;
                e.check_listen("--listen").map_err(Failure::bad_input)?;
                Ok(e)
            }
            None => Endpoint::free_loopback().map_err(Failure::internal),
        }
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

    /// Start vehicle `name`'s stack on its share of the tasks, joined to the fleet.
    fn start(
        &self,
        exe: &Path,
        mission: &Mission,
        (fleet_dir, fleet_id, link): (&Path, &RunId, &FleetLink),
        share: FleetShare,
        (start, destination, t_available_s): (u32, u32, f64),
    ) -> anyhow::Result<Vehicle> {
        let name = share.vehicle.clone();
        let cut = (self.cut_link.iter()).any(|c| c.split('@').next() == Some(name.as_str()));
        let cut_link = cut.then(|| CutLink::start(&link.endpoint)).transpose()?;
        let join = cut_link.as_ref().map_or(&link.endpoint, CutLink::endpoint);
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
            .arg("--key-file")
            .arg(&link.key_file)
            .arg("--join-fleet")
            .arg(join.as_str())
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
            killed: false,
            link: cut_link,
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
    /// to the other vehicles (at their fixes, as the fleet told it).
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
    fn gather(
        plan: &Allocation,
        log: &AllocatorLog,
        vehicles: &[Vehicle],
        scenario: &shared_types::Scenario,
        separation: f64,
        acceptance: f64,
        launch_interval_s: f64,
    ) -> Result<FleetReport, Failure> {
        let shares: Vec<Vec<[u32; 2]>> = plan.vehicles.iter().map(|v| v.tasks.clone()).collect();
        let (rows, tracks) = vehicle_rows(plan, log, vehicles, scenario, acceptance);
        // From the tracks, independently of what each vehicle's emulator counted.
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
                    // Who holds it at the end: a lost vehicle's task may have been handed
                    // on (the allocator's last shares), else who was given it first.
                    owner: (log.reallocations.iter().rev())
                        .find(|m| m.tasks.iter().any(is))
                        .map(|m| m.to.clone())
                        .unwrap_or_else(|| {
                            (shares.iter().zip(&rows))
                                .find(|(share, _)| share.iter().any(is))
                                .map(|(_, r)| r.name.clone())
                        }),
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
            // After a loss: who was handed what (`to` none: no survivor can fly it in time).
            reallocations: (log.reallocations.iter())
                .map(|m| Move {
                    time_s: m.time_s,
                    reason: m.reason.clone(),
                    from: Some(m.from.clone()),
                    to: m.to.clone(),
                    tasks: m.tasks.clone(),
                })
                .collect(),
            // Given to a vehicle at some point, flown by none.
            lost_tasks: tasks
                .iter()
                .filter(|t| {
                    let given = plan
                        .vehicles
                        .iter()
                        .any(|v| v.tasks.iter().any(|g| same_edge(g, &t.task)));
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

/// `(t, [x, y, z])` rows of a vehicle's trajectory.
type Track = Vec<(f64, [f64; 3])>;

/// Each vehicle as the fleet report lists it, and its track while under way: from its own
/// report, or, for a vehicle lost with its stack, from what the allocator last heard.
fn vehicle_rows(
    plan: &Allocation,
    log: &AllocatorLog,
    vehicles: &[Vehicle],
    scenario: &shared_types::Scenario,
    acceptance: f64,
) -> (Vec<VehicleRow>, Vec<Track>) {
    let weight_of = |t: &(u32, u32)| {
        (plan.tasks.iter())
            .find(|&&(a, b, _)| same_edge(&[a, b], &[t.0, t.1]))
            .map_or(0.0, |&(_, _, w)| w)
    };
    let mut rows = Vec::new();
    let mut tracks = Vec::new();
    for (v, planned) in vehicles.iter().zip(&plan.vehicles) {
        let report = read_report(&v.dir);
        let seen = log.vehicles.iter().find(|l| l.name == v.name);
        let lost = v.killed || seen.is_some_and(|l| l.member == "lost");
        let status = match v.child {
            None => "idle".to_string(),
            Some(_) if lost => "lost".to_string(),
            Some(_) => report
                .status
                .and_then(|s| serde_json::to_value(s).ok())
                .and_then(|s| s.as_str().map(str::to_owned))
                .unwrap_or_else(|| "no report".into()),
        };
        // A vehicle lost with its stack left no report: what the fleet last heard of it.
        let collected: Vec<(u32, u32)> = match (lost, seen) {
            (true, Some(l)) => l.collected_tasks.iter().map(|t| (t[0], t[1])).collect(),
            _ => report.collected_tasks.clone(),
        };
        rows.push(VehicleRow {
            name: v.name.clone(),
            exit_code: v.exit.filter(|_| !v.killed),
            status,
            total_weight: if lost {
                collected.iter().map(weight_of).fold(0.0, |a, w| a + w)
            } else {
                report.total_weight
            },
            collected_tasks: collected,
            allocated_tasks: planned.tasks.clone(),
            final_route: report.final_route.clone(),
            t_remaining_s: match (v.child.is_some(), lost, seen) {
                (false, ..) => planned.t_available_s,
                (true, true, Some(l)) => l.t_available_s.unwrap_or(0.0),
                _ => report.t_remaining_s,
            },
            collisions: report.collisions,
            collisions_by_kind: report.collisions_by_kind.clone(),
            faults: report.faults.clone(),
        });
        let track = read_track(&v.dir.join("trajectory.csv")).unwrap_or_default();
        let ends = (planned.start, planned.destination);
        tracks.push(under_way(&track, scenario, ends, acceptance));
    }
    (rows, tracks)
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
