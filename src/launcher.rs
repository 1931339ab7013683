//! `auv-stack run`: start the three role processes, supervise them, follow the mission on
//! the same iceoryx2 topics, and write the report.
//!
//! * The launcher writes the effective mission into the run directory and starts every role
//!   with it, so all processes plan the same instance.
//! * Children get a parent-death signal (SIGKILL), so they die with the launcher even if it is
//!   SIGKILLed; the launcher reaps every child.
//! * SIGINT/SIGTERM: the children get SIGTERM, then SIGKILL after a grace period.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use shared_types::ipc::{
    LatencySummary, RunId, Subscriber, TopicLatency, WaitOutcome, Waiter, create_node,
};
use shared_types::messages::{
    Heartbeat, LocalPath, MissionProgress, MissionStatus, ObstacleSnapshot, Role, Route,
    VehicleState,
};
use shared_types::node::RoleStats;

use crate::cli::MissionArgs;
use crate::exit::{CmdResult, Failure, INTERNAL, MISSION_FAILED, SUCCESS};
use crate::mcap_log::MissionLog;
use crate::report::Recorder;
use crate::roles::ClockArgs;
use crate::supervisor::{FaultKind, FaultSpec, Observed, Supervisor};

#[derive(Debug, Args, Clone)]
pub struct RunArgs {
    #[command(flatten)]
    pub mission: MissionArgs,
    #[command(flatten)]
    pub clock: ClockArgs,
    /// Run directory (default `runs/<timestamp>-<seed>/`).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Use this run id instead of a generated one.
    #[arg(long)]
    pub run_id: Option<String>,
    /// Give up (exit 3) when the mission has not ended after this many wall seconds.
    #[arg(long, default_value_t = 600.0, value_name = "S")]
    pub timeout: f64,
    /// No live progress lines on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Inject a SIGKILL: ROLE@SIMTIME, ROLE@waypoint:N, ROLE@route:N or ROLE@path:N
    /// (repeatable).
    #[arg(long, value_name = "ROLE@WHEN")]
    pub kill: Vec<String>,
    /// Inject a SIGSTOP (a hang), same forms as --kill (repeatable).
    #[arg(long, value_name = "ROLE@WHEN")]
    pub stop: Vec<String>,
    /// Inject three random SIGKILL/SIGSTOP faults drawn from SEED.
    #[arg(long, value_name = "SEED")]
    pub chaos: Option<u64>,
    /// No plots at the end.
    #[arg(long)]
    pub no_plots: bool,
    /// No mission.mcap.
    #[arg(long)]
    pub no_mcap: bool,
    /// Run PROGRAM instead of `auv-stack ROLE` for a role (test fixtures), ROLE=PROGRAM.
    #[arg(long, value_name = "ROLE=PROGRAM", hide = true)]
    pub exec: Vec<String>,
}

/// Grace period between SIGTERM and SIGKILL.
const GRACE: Duration = Duration::from_secs(3);

/// `runs/<timestamp>-<seed>/`, with `-2`, `-3`, … when that already exists.
fn default_run_dir(seed: u64) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let base = PathBuf::from("runs").join(format!("{secs}-{seed}"));
    let mut dir = base.clone();
    let mut k = 2;
    while dir.exists() {
        dir = PathBuf::from(format!("{}-{k}", base.display()));
        k += 1;
    }
    dir
}

/// A run directory must not hold another run's results (they would be overwritten, and a
/// stale checkpoint could be mistaken for this run's).
fn check_run_dir_is_fresh(dir: &Path) -> Result<(), Failure> {
    for name in ["report.json", vehicle_emulator::checkpoint::FILE_NAME] {
        if dir.join(name).exists() {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "--out {}: the directory already holds a run ({name}); choose another directory",
                dir.display()
            )));
        }
    }
    Ok(())
}

fn parse_overrides(list: &[String]) -> Result<Vec<(Role, PathBuf)>, Failure> {
    list.iter()
        .map(|s| {
            let (role, prog) = s.split_once('=').ok_or_else(|| {
                Failure::bad_input(anyhow::anyhow!("--exec {s:?}: expected ROLE=PROGRAM"))
            })?;
            let role = Role::parse(role).ok_or_else(|| {
                Failure::bad_input(anyhow::anyhow!("--exec {s:?}: unknown role {role:?}"))
            })?;
            Ok((role, PathBuf::from(prog)))
        })
        .collect()
}

pub fn run(args: &RunArgs) -> CmdResult {
    let started = Instant::now();
    let mut mission = args.mission.load()?;
    args.clock.apply(&mut mission)?;
    let scenario = shared_types::Scenario::generate(&mission)?;
    let seed = mission.simulation.seed;
    let run = match &args.run_id {
        Some(id) => RunId::new(id).map_err(Failure::bad_input)?,
        None => RunId::generate(seed),
    };
    let run_dir = args.out.clone().unwrap_or_else(|| default_run_dir(seed));
    check_run_dir_is_fresh(&run_dir)?;
    std::fs::create_dir_all(&run_dir)
        .with_context(|| format!("cannot create run directory {}", run_dir.display()))
        .map_err(Failure::bad_input)?;
    let mission_file = run_dir.join("mission.toml");
    let text = mission.to_toml_string()?;
    std::fs::write(&mission_file, text)
        .with_context(|| format!("cannot write {}", mission_file.display()))
        .map_err(Failure::internal)?;

    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop))
            .context("cannot install signal handlers")
            .map_err(Failure::internal)?;
    }

    let removed = shared_types::ipc::cleanup_dead_nodes(&run).map_err(Failure::internal)?;
    if removed > 0 && !args.quiet {
        eprintln!("removed stale resources of {removed} dead node(s)");
    }
    let node = create_node(&run, "launcher", false).map_err(Failure::internal)?;
    let ids = shared_types::messages::IdRange {
        waypoints: scenario.waypoints.len() as u32,
    };
    let route_sub = Subscriber::<Route>::new(&node, &run, ids).map_err(Failure::internal)?;
    let path_sub = Subscriber::<LocalPath>::new(&node, &run, ids).map_err(Failure::internal)?;
    let progress_sub =
        Subscriber::<MissionProgress>::new(&node, &run, ids).map_err(Failure::internal)?;
    let state_sub = Subscriber::<VehicleState>::new(&node, &run, ids).map_err(Failure::internal)?;
    let heartbeat_sub =
        Subscriber::<Heartbeat>::new(&node, &run, ids).map_err(Failure::internal)?;
    let snapshot_sub =
        Subscriber::<ObstacleSnapshot>::new(&node, &run, ids).map_err(Failure::internal)?;
    let waiter = Waiter::new(false).map_err(Failure::internal)?;
    let _guards = waiter
        .attach(&[
            route_sub.listener(),
            path_sub.listener(),
            progress_sub.listener(),
            state_sub.listener(),
            heartbeat_sub.listener(),
            snapshot_sub.listener(),
        ])
        .map_err(Failure::internal)?;

    if !args.quiet {
        eprintln!(
            "run {} (seed {seed}, {}), run directory {}",
            run,
            match mission.simulation.mode {
                shared_types::mission::ClockMode::Lockstep => "lockstep".to_string(),
                shared_types::mission::ClockMode::Realtime =>
                    format!("real time x{}", mission.simulation.realtime_factor),
            },
            run_dir.display()
        );
    }
    let mut faults = Vec::new();
    for k in &args.kill {
        faults.push(
            FaultSpec::parse(FaultKind::Kill, k)
                .map_err(|e| Failure::bad_input(anyhow::anyhow!("--kill {e}")))?,
        );
    }
    for k in &args.stop {
        faults.push(
            FaultSpec::parse(FaultKind::Stop, k)
                .map_err(|e| Failure::bad_input(anyhow::anyhow!("--stop {e}")))?,
        );
    }
    if let Some(seed) = args.chaos {
        faults.extend(crate::supervisor::chaos(seed, scenario.t_available_s));
    }
    let overrides = parse_overrides(&args.exec)?;
    let mut sup = Supervisor::new(
        run.clone(),
        mission_file.clone(),
        run_dir.clone(),
        mission.supervision.clone(),
        overrides,
        faults,
    )
    .map_err(Failure::internal)?;
    if let Err(e) = sup.start_all() {
        sup.stop_all(GRACE);
        return Err(Failure::internal(e));
    }

    let mode = match mission.simulation.mode {
        shared_types::mission::ClockMode::Lockstep => "lockstep".to_string(),
        shared_types::mission::ClockMode::Realtime => {
            format!("realtime x{}", mission.simulation.realtime_factor)
        }
    };
    let mut rec = Recorder::new(
        run.as_str(),
        seed,
        &mission.name,
        &mode,
        scenario.t_available_s,
    );
    let log_path = run_dir.join("mission.mcap");
    let mut log = if args.no_mcap {
        MissionLog::off()
    } else {
        MissionLog::create(&log_path, &scenario).map_err(Failure::internal)?
    };
    let deadline = started + Duration::from_secs_f64(args.timeout.max(1.0));
    let mut over_at: Option<Instant> = None;
    let mut failure: Option<String> = None;
    let mut seen = Observed::default();
    let mut trajectory: Vec<[f64; 4]> = Vec::new();
    loop {
        for r in route_sub.collect().map_err(Failure::internal)? {
            if rec.on_route(&r) {
                log.route(&r, &scenario).map_err(Failure::internal)?;
                seen.route_calls += 1;
                if !args.quiet
                    && let Some(c) = rec.report.route_calls.last()
                {
                    eprintln!(
                        "[t={:>7.1} s] route v{} ({:?}): {} tasks, weight {}, T_route {:.0} of {:.0} s: {}",
                        c.sim_time_s,
                        c.version,
                        c.reason,
                        c.task_count,
                        c.weight,
                        c.t_route_s,
                        c.t_available_s,
                        c.sequence
                            .iter()
                            .map(|w| w.to_string())
                            .collect::<Vec<_>>()
                            .join("-")
                    );
                }
            }
        }
        for p in path_sub.collect().map_err(Failure::internal)? {
            if rec.on_path(&p) {
                log.path(&p).map_err(Failure::internal)?;
                seen.path_calls += 1;
            }
        }
        for p in progress_sub.collect().map_err(Failure::internal)? {
            let new_waypoint = p.edges_done > seen.waypoints;
            rec.on_progress(&p);
            log.progress(&p).map_err(Failure::internal)?;
            seen.sim_time = seen.sim_time.max(p.elapsed_s);
            seen.waypoints = seen.waypoints.max(p.edges_done);
            if !args.quiet && new_waypoint {
                eprintln!(
                    "[t={:>7.1} s] waypoint {} reached ({} edges flown), T_available left {:.1} s, weight {}, re-plans {}",
                    p.elapsed_s,
                    p.current_waypoint,
                    p.edges_done,
                    p.t_available_s,
                    p.collected_weight,
                    rec.report.replans
                );
            }
        }
        for v in state_sub.collect().map_err(Failure::internal)? {
            seen.sim_time = seen.sim_time.max(v.header.sim_time_s);
            log.state(&v).map_err(Failure::internal)?;
            if trajectory
                .last()
                .is_none_or(|last: &[f64; 4]| v.header.sim_time_s - last[0] >= 2.0)
            {
                trajectory.push([
                    v.header.sim_time_s,
                    v.position[0],
                    v.position[1],
                    v.position[2],
                ]);
            }
        }
        for o in snapshot_sub.collect().map_err(Failure::internal)? {
            log.snapshot(&o).map_err(Failure::internal)?;
        }
        for h in heartbeat_sub.collect().map_err(Failure::internal)? {
            if let Some(role) = Role::from_code(h.role) {
                sup.on_heartbeat(role, h.pid);
            }
        }
        if rec.is_over() && over_at.is_none() {
            over_at = Some(Instant::now());
        }
        if !rec.is_over() {
            sup.inject(&seen);
        }
        sup.poll(rec.is_over(), seen.sim_time);
        if let Some(why) = &sup.gave_up {
            failure.get_or_insert_with(|| why.clone());
        }
        if stop.load(Ordering::Relaxed) {
            failure.get_or_insert_with(|| "interrupted".into());
        }
        if Instant::now() > deadline && !rec.is_over() {
            failure
                .get_or_insert_with(|| format!("mission not over after {} s wall", args.timeout));
        }
        if failure.is_some()
            || (rec.is_over() && (sup.all_exited() || over_at.is_some_and(|t| t.elapsed() > GRACE)))
        {
            break;
        }
        if waiter
            .wait(Duration::from_millis(10))
            .map_err(Failure::internal)?
            == WaitOutcome::Terminate
        {
            failure.get_or_insert_with(|| "interrupted".into());
        }
    }
    sup.stop_all(GRACE);

    // Merge delivery statistics: the launcher's own and every role's.
    let mut latency: BTreeMap<String, TopicLatency> = BTreeMap::new();
    let mut merge = |name: &str, t: TopicLatency| {
        latency.entry(name.to_string()).or_default().merge(&t);
    };
    merge("route", route_sub.stats());
    merge("local_path", path_sub.stats());
    merge("mission_progress", progress_sub.stats());
    merge("vehicle_state", state_sub.stats());
    merge("heartbeat", heartbeat_sub.stats());
    let mut summaries: BTreeMap<String, LatencySummary> = latency
        .iter()
        .map(|(k, v)| (format!("launcher/{k}"), v.summary()))
        .collect();
    let role_stats = read_role_stats(&run_dir);
    for s in &role_stats {
        for (topic, sum) in &s.topics {
            summaries.insert(format!("{}/{topic}", s.role), sum.clone());
        }
        for (name, sum) in &s.extra {
            summaries.insert(name.clone(), sum.clone());
        }
        for (k, n) in &s.rejected {
            *rec.report.rejected.entry(k.clone()).or_insert(0) += n;
        }
    }
    rec.report.latency = summaries;
    for (role, n) in sup.restarts() {
        rec.report.restarts.insert(role.as_str().into(), n);
    }
    rec.report.faults = sup
        .faults
        .iter()
        .filter_map(|f| serde_json::to_value(f).ok())
        .collect();
    for f in &rec.report.faults {
        log.fault(f).map_err(Failure::internal)?;
    }
    log.finish().map_err(Failure::internal)?;
    let csv: String = std::iter::once("t,x,y,z\n".to_string())
        .chain(
            trajectory
                .iter()
                .map(|p| format!("{},{},{},{}\n", p[0], p[1], p[2], p[3])),
        )
        .collect();
    std::fs::write(run_dir.join("trajectory.csv"), csv).map_err(Failure::internal)?;
    rec.report.wall_s = started.elapsed().as_secs_f64();
    let report_path = run_dir.join("report.json");
    let json = serde_json::to_string_pretty(&rec.report).map_err(Failure::internal)?;
    std::fs::write(&report_path, json)
        .with_context(|| format!("cannot write {}", report_path.display()))
        .map_err(Failure::internal)?;
    if !args.no_plots
        && rec.report.status.is_some()
        && let Err(e) = crate::plots::run_plots(&run_dir)
    {
        eprintln!("warning: plots not written: {e:#}");
    }
    println!("{}", rec.report.table());
    println!(
        "wall time {:.2} s; report {}",
        rec.report.wall_s,
        report_path.display()
    );
    if let Some(f) = failure {
        eprintln!("error: {f}");
        return Ok(INTERNAL);
    }
    if !sup.faults.is_empty() {
        let worst = |by: &str, pick: fn(&crate::supervisor::FaultRecord) -> Option<f64>| {
            sup.faults
                .iter()
                .filter(|f| f.detected_by.as_deref() == Some(by))
                .filter_map(pick)
                .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
        };
        let show = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1} ms"));
        eprintln!(
            "faults: {} injected or seen; process ends detected within {}, recovered within {}; hangs detected within {}, recovered within {}",
            sup.faults.len(),
            show(worst("reaped", |f| f.detection_ms)),
            show(worst("reaped", |f| f.recovery_ms)),
            show(worst("heartbeat", |f| f.detection_ms)),
            show(worst("heartbeat", |f| f.recovery_ms)),
        );
    }
    for f in &sup.faults {
        eprintln!(
            "fault: {} {} ({}) at t = {:.1} s: detected by {} after {} ms, recovered after {} ms",
            f.role,
            f.kind,
            f.trigger,
            f.sim_time_s,
            f.detected_by.as_deref().unwrap_or("-"),
            f.detection_ms.map_or("-".into(), |v| format!("{v:.1}")),
            f.recovery_ms.map_or("-".into(), |v| format!("{v:.1}"))
        );
    }
    Ok(match rec.report.status {
        Some(MissionStatus::Succeeded) => SUCCESS,
        _ => MISSION_FAILED,
    })
}

fn read_role_stats(dir: &Path) -> Vec<RoleStats> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("stats-") && n.ends_with(".json"))
        })
        .collect();
    paths.sort();
    for p in paths {
        if let Some(s) = std::fs::read(&p)
            .ok()
            .and_then(|b| serde_json::from_slice::<RoleStats>(&b).ok())
        {
            out.push(s);
        }
    }
    out
}
