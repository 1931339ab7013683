//! Helpers shared by the integration tests: unique run ids and child processes that are
//! always killed and reaped, so a failing test can neither hang nor leak processes.

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

pub fn stack_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_auv-stack"))
}

pub fn fixture_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_auv-fixture"))
}

/// A run id no other test (or test process) uses.
pub fn unique_run_id(tag: &str) -> String {
    static COUNTER: AtomicU32 = AtomicU32::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("t-{tag}-{}-{n}-{:x}", std::process::id(), nanos)
}

/// A child process killed and reaped on drop, and killed by the kernel when the test
/// process dies first (a harness killed by a signal runs no drop).
pub struct ChildGuard {
    pub child: Option<Child>,
}

impl ChildGuard {
    pub fn spawn(cmd: &mut Command) -> ChildGuard {
        use std::os::unix::process::CommandExt;
        // SAFETY: pre_exec runs between fork and exec; it only calls prctl(PR_SET_PDEATHSIG),
        // which is async-signal-safe, and allocates nothing. The signal follows the thread
        // that spawned the child: every test keeps its children on its own thread.
        unsafe {
            cmd.pre_exec(|| {
                nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGKILL)
                    .map_err(std::io::Error::from)
            });
        }
        let child = cmd
            .stdin(Stdio::null())
            .spawn()
            .expect("spawn child process");
        ChildGuard { child: Some(child) }
    }

    pub fn pid(&self) -> u32 {
        self.child.as_ref().map(|c| c.id()).unwrap_or(0)
    }

    /// Wait for exit up to `timeout`; kill on timeout and return None.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let deadline = Instant::now() + timeout;
        let child = self.child.as_mut()?;
        loop {
            if let Ok(Some(status)) = child.try_wait() {
                self.child = None;
                return Some(status);
            }
            if Instant::now() >= deadline {
                let _ = child.kill();
                let _ = child.wait();
                self.child = None;
                return None;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Run a command to completion with a hard timeout; panics if it does not finish.
pub fn run_with_timeout(cmd: &mut Command, timeout: Duration) -> Output {
    let mut guard = ChildGuard::spawn(cmd.stdout(Stdio::piped()).stderr(Stdio::piped()));
    let mut child = guard.child.take().expect("child");
    let out_pipe = child.stdout.take();
    let err_pipe = child.stderr.take();
    let out_t = std::thread::spawn(move || read_all(out_pipe));
    let err_t = std::thread::spawn(move || read_all(err_pipe));
    guard.child = Some(child);
    let status = guard
        .wait_timeout(timeout)
        .unwrap_or_else(|| panic!("command timed out after {timeout:?}: {cmd:?}"));
    Output {
        status,
        stdout: out_t.join().unwrap_or_default(),
        stderr: err_t.join().unwrap_or_default(),
    }
}

fn read_all<R: std::io::Read>(r: Option<R>) -> Vec<u8> {
    let mut buf = Vec::new();
    if let Some(mut r) = r {
        let _ = r.read_to_end(&mut buf);
    }
    buf
}

/// `auv-stack <args>` with a timeout.
pub fn stack(args: &[&str], timeout: Duration) -> Output {
    run_with_timeout(Command::new(stack_bin()).args(args), timeout)
}

/// `auv-stack <args>` that must succeed and print JSON on stdout.
pub fn json(args: &[&str]) -> serde_json::Value {
    let out = stack(args, Duration::from_secs(600));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

/// A TCP port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    l.local_addr().unwrap().port()
}

/// A fresh directory under the system's temporary directory, unique to this call.
pub fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(unique_run_id(tag));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A run directory's `report.json`, or `Null` when there is none.
pub fn read_report(dir: &std::path::Path) -> serde_json::Value {
    std::fs::read(dir.join("report.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or(serde_json::Value::Null)
}

/// Fields of a report that depend on the machine and the moment, not on the mission: wall
/// clock, CPU time, delivery latency, the run id.
pub const TIMING_FIELDS: &[&str] = &[
    "wall_s",
    "wall_phases_s",
    "cpu_ms",
    "cpu_s",
    "planning_cpu_s",
    "latency",
    "run_id",
];
/// What injected faults change besides timing: the restart counters and the fault list.
pub const FAULT_FIELDS: &[&str] = &["restarts", "faults"];

/// `v` without the `drop` keys, at any depth.
pub fn strip(v: &serde_json::Value, drop: &[&[&str]]) -> serde_json::Value {
    match v {
        serde_json::Value::Object(m) => serde_json::Value::Object(
            m.iter()
                .filter(|(k, _)| !drop.iter().any(|d| d.contains(&k.as_str())))
                .map(|(k, x)| (k.clone(), strip(x, drop)))
                .collect(),
        ),
        serde_json::Value::Array(a) => {
            serde_json::Value::Array(a.iter().map(|x| strip(x, drop)).collect())
        }
        x => x.clone(),
    }
}

/// Say on the test's real stderr (not the captured output, which a passing test hides) that
/// a check did not run, and why.
pub fn skipped(test: &str, why: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "skipped: {test}: {why}");
}

/// The waypoints of `scenario --seed SEED --json`: id → (x, y, z).
pub fn scenario_waypoints(v: &serde_json::Value) -> std::collections::BTreeMap<u64, [f64; 3]> {
    v["waypoints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| {
            let c = |k: &str| w[k].as_f64().unwrap();
            (w["id"].as_u64().unwrap(), [c("x"), c("y"), c("z")])
        })
        .collect()
}
