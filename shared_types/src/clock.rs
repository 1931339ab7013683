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
/// Wall time now, in seconds since the UNIX epoch (0 before it).
pub fn unix_now_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The monotonic instant at wall time `unix_s` (seconds since the UNIX epoch), past or
/// future: a wall-clock epoch several processes share, on each one's own clock.
pub fn instant_at_unix_s(unix_s: f64) -> std::time::Instant {
    let now = std::time::Instant::now();
    let ahead = unix_s - unix_now_s();
    let by = std::time::Duration::from_secs_f64(ahead.abs().min(1e9));
    if ahead >= 0.0 {
        now + by
    } else {
        now.checked_sub(by).unwrap_or(now)
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wall_time_ahead_or_behind_is_that_far_on_the_monotonic_clock() {
        let now = unix_now_s();
        let ahead = instant_at_unix_s(now + 30.0);
        let behind = instant_at_unix_s(now - 30.0);
        let to_ahead = ahead
            .duration_since(std::time::Instant::now())
            .as_secs_f64();
        let since_behind = behind.elapsed().as_secs_f64();
        assert!((29.0..=30.0).contains(&to_ahead), "{to_ahead}");
        assert!((30.0..=31.0).contains(&since_behind), "{since_behind}");
    }
}
