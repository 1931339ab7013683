//! Supervision of the role processes: start, reap, detect hangs, restart with back-off, give
//! up on crash loops, inject faults.
//!
//! Detection runs through two channels: the launcher reaps its children every loop turn
//! (≤ 10 ms), and it tracks every role's heartbeat; a role that misses its heartbeat for the
//! liveness deadline (or never beats within the start-up deadline) is declared hung, killed
//! and restarted. Before a respawn the dead node's stale iceoryx2 resources are removed, and
//! the new process is started with `--resume` so it reloads its saved state.

use std::collections::VecDeque;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use shared_types::ipc::{RunId, RunKey, pass_key};
use shared_types::messages::Role;
use shared_types::mission::{RestartPolicy, RoleRestart, SupervisionConfig};

use super::faults::{FaultKind, FaultRecord, FaultSpec, Observed, Trigger};
use crate::exit::{BAD_INPUT, FOREIGN_WRITER, INTERNAL};

/// One process the supervisor keeps running: its role, its iceoryx2 seat and the arguments
/// beyond the ones every role gets.
#[derive(Debug, Clone)]
pub struct ProcSpec {
    pub role: Role,
    /// `run --split`: the seat (iceoryx2 domain) the process joins.
    pub seat: Option<String>,
    /// Bridges: `--vehicle`, `--side`, endpoints.
    pub args: Vec<String>,
    /// A replacement for `auv-stack` (test fixtures, `run --exec`).
    pub program: Option<PathBuf>,
}

impl ProcSpec {
    pub fn new(role: Role) -> ProcSpec {
        ProcSpec {
            role,
            seat: None,
            args: Vec::new(),
            program: None,
        }
    }
}

struct RoleProc {
    role: Role,
    spec: ProcSpec,
    policy: RoleRestart,
    child: Option<Child>,
    pid: Option<u32>,
    started: Instant,
    last_beat: Option<Instant>,
    restarts: u32,
    recent: VecDeque<Instant>,
    respawn_at: Option<Instant>,
    /// Index of the fault record waiting for this role's recovery.
    open_fault: Option<usize>,
}

pub struct Supervisor {
    run: RunId,
    key: RunKey,
    mission_file: PathBuf,
    run_dir: PathBuf,
    exe: PathBuf,
    cfg: SupervisionConfig,
    procs: Vec<RoleProc>,
    pub faults: Vec<FaultRecord>,
    planned: Vec<(FaultSpec, bool)>,
    pub gave_up: Option<GaveUp>,
}

/// Why the supervisor ended the run, and the launcher's exit code for it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GaveUp {
    pub why: String,
    pub code: i32,
}

impl GaveUp {
    fn internal(why: String) -> GaveUp {
        GaveUp {
            why,
            code: INTERNAL,
        }
    }
}

fn signal(child: &Child, sig: Signal) {
    if let Ok(pid) = i32::try_from(child.id()) {
        let _ = kill(Pid::from_raw(pid), sig);
    }
}

impl Supervisor {
    pub fn new(
        run: RunId,
        key: RunKey,
        mission_file: PathBuf,
        run_dir: PathBuf,
        cfg: SupervisionConfig,
        planned: Vec<FaultSpec>,
        specs: Vec<ProcSpec>,
    ) -> anyhow::Result<Supervisor> {
        let exe = std::env::current_exe().context("cannot find the auv-stack executable")?;
        let procs = specs
            .into_iter()
            .map(|spec| RoleProc {
                role: spec.role,
                policy: match spec.role {
                    Role::RoutePlanner => cfg.route_planner.clone(),
                    Role::PathPlanner => cfg.path_planner.clone(),
                    Role::VehicleEmulator => cfg.vehicle_emulator.clone(),
                    Role::BridgeFront | Role::BridgeBack | Role::BridgeShore => cfg.bridge.clone(),
                },
                spec,
                child: None,
                pid: None,
                started: Instant::now(),
                last_beat: None,
                restarts: 0,
                recent: VecDeque::new(),
                respawn_at: None,
                open_fault: None,
            })
            .collect();
        Ok(Supervisor {
            run,
            key,
            mission_file,
            run_dir,
            exe,
            cfg,
            procs,
            faults: Vec::new(),
            planned: planned.into_iter().map(|f| (f, false)).collect(),
            gave_up: None,
        })
    }

    pub fn log_path(&self, role: Role) -> PathBuf {
        self.run_dir.join(format!("{}.log", role.as_str()))
    }

    fn spawn(&self, spec: &ProcSpec, resume: bool) -> anyhow::Result<Child> {
        let role = spec.role;
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(self.log_path(role))
            .context("cannot open the role's log file")?;
        let program = spec.program.clone().unwrap_or_else(|| self.exe.clone());
        let mut cmd = Command::new(program);
        cmd.arg(if role.is_bridge() {
            "bridge"
        } else {
            role.as_str()
        })
        .args(&spec.args)
        .arg("--run-id")
        .arg(self.run.as_str())
        .arg("--mission")
        .arg(&self.mission_file)
        .arg("--run-dir")
        .arg(&self.run_dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::from(log));
        if resume {
            cmd.arg("--resume");
        }
        if let Some(seat) = &spec.seat {
            cmd.arg("--seat").arg(seat);
        }
        let key_pipe = pass_key(&mut cmd, &self.key)?;
        // SAFETY: pre_exec runs between fork and exec; it only calls prctl(PR_SET_PDEATHSIG),
        // which is async-signal-safe, and allocates nothing.
        unsafe {
            cmd.pre_exec(|| {
                nix::sys::prctl::set_pdeathsig(Signal::SIGKILL).map_err(std::io::Error::from)
            });
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("cannot start the {} process", role.as_str()));
        drop(key_pipe);
        child
    }

    /// Start every process.
    pub fn start_all(&mut self) -> anyhow::Result<()> {
        for i in 0..self.procs.len() {
            let child = self.spawn(&self.procs[i].spec, false)?;
            let p = &mut self.procs[i];
            p.pid = Some(child.id());
            p.child = Some(child);
            p.started = Instant::now();
        }
        Ok(())
    }

    /// A heartbeat from `role` with `pid`, published at `publish_ns` (CLOCK_MONOTONIC).
    pub fn on_heartbeat(&mut self, role: Role, pid: u32, publish_ns: u64) {
        let now = Instant::now();
        let Some(p) = self.procs.iter_mut().find(|p| p.role == role) else {
            return;
        };
        if p.pid != Some(pid) {
            return;
        }
        // A beat sent before the open fault (read only now), or by the process the fault hit,
        // is not a sign of the replacement's life.
        if let Some(f) = p.open_fault.and_then(|i| self.faults.get(i))
            && (publish_ns < f.at_ns || f.pid == Some(pid))
        {
            return;
        }
        p.last_beat = Some(now);
        if let Some(i) = p.open_fault.take()
            && let Some(f) = self.faults.get_mut(i)
            && let Some(at) = f.at
        {
            f.recovery_ms = Some(now.duration_since(at).as_secs_f64() * 1e3);
        }
    }

    fn record_fault(&mut self, role: Role, kind: &str, trigger: String, sim_time: f64) -> usize {
        let pid = self
            .procs
            .iter()
            .find(|p| p.role == role)
            .and_then(|p| p.pid);
        self.faults.push(FaultRecord {
            role: role.as_str().into(),
            kind: kind.into(),
            trigger,
            sim_time_s: sim_time,
            detected_by: None,
            detection_ms: None,
            recovery_ms: None,
            at: Some(Instant::now()),
            at_ns: shared_types::clock::monotonic_ns(),
            detected_at: None,
            pid,
        });
        self.faults.len() - 1
    }

    fn detected(&mut self, idx: usize, how: &str) {
        let now = Instant::now();
        if let Some(f) = self.faults.get_mut(idx)
            && f.detected_at.is_none()
        {
            f.detected_at = Some(now);
            f.detected_by = Some(how.into());
            f.detection_ms = f.at.map(|at| now.duration_since(at).as_secs_f64() * 1e3);
        }
    }

    /// Fire planned faults whose trigger has been reached.
    pub fn inject(&mut self, seen: &Observed) {
        for k in 0..self.planned.len() {
            let (spec, fired) = &self.planned[k];
            if *fired {
                continue;
            }
            let due = match spec.trigger {
                Trigger::SimTime(t) => seen.sim_time >= t,
                Trigger::Waypoint(n) => seen.waypoints >= n,
                Trigger::RouteCall(n) => seen.route_calls >= n,
                Trigger::PathCall(n) => seen.path_calls >= n,
            };
            if !due {
                continue;
            }
            let spec = spec.clone();
            let Some(i) = self.procs.iter().position(|p| p.role == spec.role) else {
                continue;
            };
            // A role that is down (restarting) is hit once it is back.
            let Some(child) = self.procs[i].child.as_ref() else {
                continue;
            };
            signal(
                child,
                match spec.kind {
                    FaultKind::Kill => Signal::SIGKILL,
                    FaultKind::Stop => Signal::SIGSTOP,
                },
            );
            let kind = match spec.kind {
                FaultKind::Kill => "sigkill",
                FaultKind::Stop => "sigstop",
            };
            // A fault on a role still down from an earlier one supersedes it.
            if let Some(prev) = self.procs[i].open_fault
                && let Some(f) = self.faults.get_mut(prev)
                && f.detected_by.is_none()
            {
                f.detected_by = Some("superseded".into());
            }
            let idx = self.record_fault(spec.role, kind, spec.describe(), seen.sim_time);
            self.procs[i].open_fault = Some(idx);
            self.planned[k].1 = true;
        }
    }

    /// Reap, check liveness, restart. `mission_over`: nothing is restarted any more.
    pub fn poll(&mut self, mission_over: bool, sim_time: f64) {
        let now = Instant::now();
        for i in 0..self.procs.len() {
            let exited = match self.procs[i].child.as_mut() {
                Some(c) => c.try_wait().ok().flatten(),
                None => None,
            };
            if let Some(status) = exited {
                self.procs[i].child = None;
                if !mission_over {
                    self.on_exit(i, status, now, sim_time);
                }
                continue;
            }
            if self.procs[i].child.is_some() && !mission_over {
                self.check_liveness(i, now, sim_time);
            }
            if !mission_over && self.procs[i].respawn_at.is_some_and(|at| now >= at) {
                self.respawn(i);
            }
        }
    }

    /// Role `i` ended: record it, and schedule its restart per policy or give up.
    fn on_exit(&mut self, i: usize, status: std::process::ExitStatus, now: Instant, sim_time: f64) {
        let role = self.procs[i].role;
        let idx = match self.procs[i].open_fault {
            Some(idx) => idx,
            None => {
                let kind = if status.success() { "exit" } else { "crash" };
                let idx = self.record_fault(role, kind, status.to_string(), sim_time);
                self.procs[i].open_fault = Some(idx);
                idx
            }
        };
        self.detected(idx, "reaped");
        let log = self.log_path(role);
        if status.code() == Some(FOREIGN_WRITER) {
            self.gave_up = Some(GaveUp::internal(format!(
                "the {} process cannot publish: {}; ending the run (see {})",
                role.as_str(),
                last_error_line(&log).unwrap_or_else(|| "a foreign process holds its topic".into()),
                log.display()
            )));
            return;
        }
        // Bad input (a flag, a file) is the same on every start: restarting cannot help.
        if status.code() == Some(BAD_INPUT) {
            self.gave_up = Some(GaveUp {
                why: format!(
                    "the {} process refused its input: {}; ending the run (see {})",
                    role.as_str(),
                    last_error_line(&log).unwrap_or_else(|| "exit code 2 (bad input)".into()),
                    log.display()
                ),
                code: BAD_INPUT,
            });
            return;
        }
        let restart = match self.procs[i].policy.policy {
            RestartPolicy::Never => false,
            RestartPolicy::OnFailure => !status.success(),
            RestartPolicy::Always => true,
        };
        if !restart {
            self.gave_up = Some(GaveUp::internal(format!(
                "the {} process ended before the mission was over ({status}) and its restart policy does not restart it; see {}",
                role.as_str(),
                log.display()
            )));
            return;
        }
        let p = &mut self.procs[i];
        let window = Duration::from_secs_f64(p.policy.window_s);
        while p
            .recent
            .front()
            .is_some_and(|t| now.duration_since(*t) > window)
        {
            p.recent.pop_front();
        }
        if p.recent.len() as u32 >= p.policy.max_restarts {
            self.gave_up = Some(GaveUp::internal(format!(
                "the {} process keeps failing: {} restarts within {} s (last: {status}); giving up; see {}",
                role.as_str(),
                p.recent.len(),
                p.policy.window_s,
                log.display()
            )));
            return;
        }
        p.recent.push_back(now);
        let backoff = p.policy.backoff(p.recent.len() as u32);
        p.respawn_at = Some(now + backoff);
    }

    /// A running role that has not beaten within its deadline is hung: SIGKILL it (it is
    /// reaped and restarted on a later turn).
    fn check_liveness(&mut self, i: usize, now: Instant, sim_time: f64) {
        let startup = Duration::from_secs_f64(self.cfg.startup_deadline_s);
        let liveness = Duration::from_secs_f64(self.cfg.liveness_deadline_s);
        let p = &self.procs[i];
        let hung = match p.last_beat {
            None => now.duration_since(p.started) > startup,
            Some(t) => now.duration_since(t) > liveness,
        };
        if !hung {
            return;
        }
        let role = p.role;
        let idx = match p.open_fault {
            Some(idx) => idx,
            None => {
                let idx = self.record_fault(role, "hang", "heartbeat deadline".into(), sim_time);
                self.procs[i].open_fault = Some(idx);
                idx
            }
        };
        self.detected(idx, "heartbeat");
        if let Some(c) = &self.procs[i].child {
            signal(c, Signal::SIGKILL);
        }
        self.procs[i].last_beat = Some(now);
    }

    /// Start role `i` again with `--resume`, after freeing its dead node's ports.
    fn respawn(&mut self, i: usize) {
        self.procs[i].respawn_at = None;
        let run = match &self.procs[i].spec.seat {
            Some(seat) => self.run.in_seat(seat).unwrap_or_else(|_| self.run.clone()),
            None => self.run.clone(),
        };
        let _ = shared_types::ipc::cleanup_dead_nodes(&run);
        match self.spawn(&self.procs[i].spec, true) {
            Ok(child) => {
                let p = &mut self.procs[i];
                p.pid = Some(child.id());
                p.child = Some(child);
                p.started = Instant::now();
                p.last_beat = None;
                p.restarts += 1;
            }
            Err(e) => self.gave_up = Some(GaveUp::internal(format!("{e:#}"))),
        }
    }

    pub fn restarts(&self) -> Vec<(Role, u32)> {
        self.procs.iter().map(|p| (p.role, p.restarts)).collect()
    }

    /// Stop every child: SIGCONT (a stopped one could not act on SIGTERM), SIGTERM, wait up to
    /// `grace`, SIGKILL, reap.
    pub fn stop_all(&mut self, grace: Duration) {
        for p in &self.procs {
            if let Some(c) = &p.child {
                signal(c, Signal::SIGCONT);
                signal(c, Signal::SIGTERM);
            }
        }
        let deadline = Instant::now() + grace;
        loop {
            let mut alive = false;
            for p in &mut self.procs {
                p.respawn_at = None;
                if let Some(c) = p.child.as_mut() {
                    match c.try_wait() {
                        Ok(Some(_)) => p.child = None,
                        _ => alive = true,
                    }
                }
            }
            if !alive {
                return;
            }
            if Instant::now() >= deadline {
                for p in &mut self.procs {
                    if let Some(mut c) = p.child.take() {
                        let _ = c.kill();
                        let _ = c.wait();
                    }
                }
                return;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// The last `error: ...` line a role wrote to its log (what it died of).
fn last_error_line(log: &std::path::Path) -> Option<String> {
    let text = std::fs::read_to_string(log).ok()?;
    text.lines()
        .rev()
        .find_map(|l| l.strip_prefix("error: ").map(str::to_owned))
}

impl Drop for Supervisor {
    fn drop(&mut self) {
        // Never leave a child behind, whatever path the launcher took out.
        for p in &mut self.procs {
            if let Some(mut c) = p.child.take() {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backoff_doubles_up_to_the_cap() {
        let r = RoleRestart {
            policy: RestartPolicy::OnFailure,
            max_restarts: 5,
            window_s: 60.0,
            backoff_initial_ms: 20,
            backoff_max_ms: 100,
        };
        let ms: Vec<u128> = (1..=5).map(|n| r.backoff(n).as_millis()).collect();
        assert_eq!(ms, vec![20, 40, 80, 100, 100]);
    }

    #[test]
    fn only_the_replacement_beating_is_a_recovery() {
        let mission = shared_types::Mission::paper().unwrap();
        let mut sup = Supervisor::new(
            RunId::generate(1),
            RunKey::generate().unwrap(),
            PathBuf::new(),
            PathBuf::new(),
            mission.supervision.clone(),
            Vec::new(),
            vec![ProcSpec::new(Role::RoutePlanner)],
        )
        .unwrap();
        sup.procs[0].pid = Some(100);
        let idx = sup.record_fault(Role::RoutePlanner, "sigstop", "test".into(), 0.0);
        sup.procs[0].open_fault = Some(idx);
        let after = sup.faults[idx].at_ns + 1;
        // The stopped process itself, with a beat stamped after the signal: still faulty.
        sup.on_heartbeat(Role::RoutePlanner, 100, after);
        assert_eq!(sup.faults[idx].recovery_ms, None);
        assert_eq!(sup.procs[0].open_fault, Some(idx));
        // Its replacement: recovered.
        sup.procs[0].pid = Some(200);
        sup.on_heartbeat(Role::RoutePlanner, 200, after + 1);
        assert!(sup.faults[idx].recovery_ms.is_some());
        assert_eq!(sup.procs[0].open_fault, None);
    }
}
