//! Micro-benchmarks of the path cost, the planner's inner loop (≈ 85 % of a call's CPU in
//! `perf`): one candidate curve scored on real edges of the paper's scenarios.
//!
//! * `full`: candidates spread over the widest window, scored without a bound — what a
//!   swarm whose best path is still blocked pays for every particle (the retries and holds
//!   that make `bench path`'s tail);
//! * `near_straight`: candidates within 30 m of the straight line against a bound just above
//!   its time — a converged swarm, where most candidates stop after the first stage.
//!
//! Run with `cargo bench -p path_planner`.

use divan::Bencher;
use path_planner::bspline::P3;
use path_planner::cost::{PathCost, Scratch};
use path_planner::model::EdgeFrame;
use path_planner::planner::control_points;
use path_planner::{PathPlanner, PathRequest};
use rand::RngExt;
use shared_types::rng::{Stream, stream};
use shared_types::{Mission, Scenario};

fn main() {
    divan::main();
}

/// Edges of `bench path`: seed 9's 11 → 15 (its first swarm stays blocked, the widest
/// window clears it), seed 8's 2 → 25 (held), seed 20's 3 → 23 (one swarm, all 100
/// iterations).
const EDGES: [(u64, u32, u32); 3] = [(9, 11, 15), (8, 2, 25), (20, 3, 23)];
const CANDIDATES: usize = 512;

struct Case {
    cost: PathCost,
    candidates: Vec<Vec<P3>>,
}

/// `CANDIDATES` curves of edge `(seed, from, to)`, interior points drawn within `half_width`
/// of the straight line (and within the along-track slices of eq. 8).
fn case((seed, from, to): (u64, u32, u32), half_width: f64) -> Case {
    let m = Mission::paper()
        .expect("the embedded mission")
        .with_seed(Some(seed));
    let s = Scenario::generate(&m).expect("the paper's scenario");
    let obstacles = PathRequest::apriori_obstacles(&m, &s, from, to, 0.0);
    let req = PathRequest::for_edge(&m, &s, from, to, None, 0.0, obstacles, [0; 3])
        .expect("an edge of the scenario");
    let (frame, cost) = PathPlanner::new(&m).first_cost(&req);
    let n = m.path_planner.control_points as usize;
    let mut rng = stream(seed, Stream::Bench, &[7]);
    let candidates = (0..CANDIDATES)
        .map(|_| curve(&frame, n, half_width, &mut rng))
        .collect();
    Case { cost, candidates }
}

fn curve(
    frame: &EdgeFrame,
    n: usize,
    half_width: f64,
    rng: &mut shared_types::rng::Rng,
) -> Vec<P3> {
    let straight = frame.straight(n);
    let (lo, hi) = frame.window(n, half_width);
    let x: Vec<f64> = (0..3 * n)
        .map(|i| match i % 3 {
            // Across track and depth within the half width of the straight line's value.
            1 | 2 => (straight[i] + rng.random_range(-half_width..half_width)).clamp(lo[i], hi[i]),
            _ => rng.random_range(lo[i]..hi[i]),
        })
        .collect();
    let mut ctrl = vec![[0.0; 3]; n + 2];
    control_points(frame, &x, &mut ctrl);
    ctrl
}

fn score_all(bencher: Bencher, c: &Case, bound: f64) {
    let mut scratch = Scratch::default();
    bencher
        .counter(divan::counter::ItemsCount::new(c.candidates.len()))
        .bench_local(|| {
            let mut total = 0.0;
            for ctrl in &c.candidates {
                total += c
                    .cost
                    .evaluate(divan::black_box(ctrl), bound, &mut scratch)
                    .cost;
            }
            total
        });
}

#[divan::bench(args = EDGES)]
fn full(bencher: Bencher, edge: (u64, u32, u32)) {
    let c = case(edge, 1350.0);
    score_all(bencher, &c, f64::INFINITY);
}

#[divan::bench(args = EDGES)]
fn near_straight(bencher: Bencher, edge: (u64, u32, u32)) {
    let c = case(edge, 30.0);
    score_all(bencher, &c, 1.01);
}
