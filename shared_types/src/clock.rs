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

/// CPU time (user + system) consumed by this whole process so far, all threads, in seconds.
pub fn process_cpu_s() -> f64 {
    read(nix::time::ClockId::CLOCK_PROCESS_CPUTIME_ID) as f64 / 1e9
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
