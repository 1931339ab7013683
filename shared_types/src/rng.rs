//! Reproducible random streams.
//!
//! Every random draw in the stack comes from a ChaCha8 stream (stable across crate upgrades,
//! unlike `StdRng`) whose seed is derived from the mission seed and a tag naming its purpose
//! (waypoints, an edge's obstacles, a planner call, ...). Independent purposes never share a
//! stream, so adding draws to one cannot shift another.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The stream type used everywhere.
pub type Rng = ChaCha8Rng;

/// Purposes of streams; the discriminant is part of the derived seed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Stream {
    Waypoints = 1,
    Edges = 2,
    Tasks = 3,
    EdgeObstacles = 4,
    RoutePlanner = 5,
    PathPlanner = 6,
    Ocean = 7,
    Sonar = 8,
    Bench = 9,
}

/// SplitMix64 finaliser: a bijective mix with good avalanche.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Seed derived from the mission seed, the purpose and any further keys.
pub fn derive_seed(seed: u64, stream: Stream, keys: &[u64]) -> u64 {
    let mut h = mix64(seed ^ mix64(stream as u64));
    for k in keys {
        h = mix64(h ^ mix64(*k));
    }
    h
}

/// A fresh stream for (seed, purpose, keys).
pub fn stream(seed: u64, purpose: Stream, keys: &[u64]) -> Rng {
    Rng::seed_from_u64(derive_seed(seed, purpose, keys))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng as _;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: u64 = stream(7, Stream::Tasks, &[1]).next_u64();
        let b: u64 = stream(7, Stream::Tasks, &[1]).next_u64();
        let c: u64 = stream(7, Stream::Tasks, &[2]).next_u64();
        let d: u64 = stream(7, Stream::Edges, &[1]).next_u64();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
