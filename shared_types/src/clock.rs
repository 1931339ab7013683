//! Clocks for measurement: CLOCK_MONOTONIC (shared by all processes on the machine, for hop
//! latency) and the calling thread's CPU time (for planner CPU figures).

fn read(clock: nix::time::ClockId) -> u64 {
    match nix::time::clock_gettime(clock) {
        Ok(ts) => (ts.tv_sec() as u64)
            .saturating_mul(1_000_000_000)
            .saturating_add(ts.tv_nsec() as u64),
        // Both clocks are mandatory on Linux; 0 marks "no reading" to callers.
        Err(_) => 0,
    }
}

/// CLOCK_MONOTONIC in nanoseconds. The same clock in every process, so a publish stamp
/// taken in one process can be subtracted from a receive stamp taken in another.
pub fn monotonic_ns() -> u64 {
    read(nix::time::ClockId::CLOCK_MONOTONIC)
}

/// CPU time consumed by the calling thread, in nanoseconds.
pub fn thread_cpu_ns() -> u64 {
    read(nix::time::ClockId::CLOCK_THREAD_CPUTIME_ID)
}

/// Process CPU time at [`mark_process_start`], in nanoseconds.
static CPU_AT_START_NS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Call first thing in `main`. A process keeps its CPU time across `exec`, and `cargo run`
/// execs the program in its own process: after a build, ≈ 2 s of cargo's CPU would be
/// counted as the program's.
pub fn mark_process_start() {
    let now = read(nix::time::ClockId::CLOCK_PROCESS_CPUTIME_ID);
    CPU_AT_START_NS.store(now, std::sync::atomic::Ordering::Relaxed);
}

/// CPU time (user + system) consumed by this whole process since [`mark_process_start`]
/// (or since it began), all threads, in seconds.
pub fn process_cpu_s() -> f64 {
    let start = CPU_AT_START_NS.load(std::sync::atomic::Ordering::Relaxed);
    read(nix::time::ClockId::CLOCK_PROCESS_CPUTIME_ID).saturating_sub(start) as f64 / 1e9
}

/// Measures the CPU time of a piece of work on the current thread.
#[derive(Debug, Clone, Copy)]
pub struct CpuTimer(u64);

impl CpuTimer {
    pub fn start() -> CpuTimer {
        CpuTimer(thread_cpu_ns())
    }
    pub fn elapsed_ms(&self) -> f64 {
        thread_cpu_ns().saturating_sub(self.0) as f64 / 1e6
    }
}
