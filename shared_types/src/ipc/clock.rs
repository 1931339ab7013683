//! CLOCK_MONOTONIC timestamps shared by all processes on the machine.

/// CLOCK_MONOTONIC in nanoseconds. The same clock in every process, so a publish stamp
/// taken in one process can be subtracted from a receive stamp taken in another.
pub fn monotonic_ns() -> u64 {
    match nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC) {
        Ok(ts) => (ts.tv_sec() as u64)
            .saturating_mul(1_000_000_000)
            .saturating_add(ts.tv_nsec() as u64),
        // CLOCK_MONOTONIC is mandatory on Linux; 0 marks "no stamp" to receivers.
        Err(_) => 0,
    }
}
