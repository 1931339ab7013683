//! The swarm's costs on several threads.
//!
//! Every particle's cost depends only on its own position and personal best
//! ([`shared_types::pso::BatchCostFn`]), so worker threads score chunks of particles with
//! their own scratch buffers and the swarm applies the costs in particle order: a run on N
//! threads is identical to the run on one.
//!
//! A swarm scores 80 particles about every 150 µs, a hundred times in a row. Waking a
//! sleeping thread for each batch costs as much as the batch on this VM (an idle vCPU is
//! halted), which is what a general pool does between batches — measured: rayon gave 1.06×.
//! So the helpers are scoped threads that live for one swarm and spin between its batches:
//! they cost CPU only while a swarm runs.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{PoisonError, RwLock};

use shared_types::clock::thread_cpu_ns;
use shared_types::pso::BatchCostFn;

use crate::bspline::P3;
use crate::cost::{PathCost, Scratch};
use crate::model::EdgeFrame;
use crate::planner::control_points;

/// Particles per claim: small enough that threads even out early exits, large enough that
/// claiming is cheap.
const CHUNK: usize = 4;
/// Spins before a waiting helper yields its core (≈ 50 µs).
const SPINS_BEFORE_YIELD: u32 = 20_000;

/// One batch: the positions and bounds to score (a copy, so the swarm can move between
/// batches while no helper holds a borrow of it).
#[derive(Default)]
struct Batch {
    positions: Vec<f64>,
    bounds: Vec<f64>,
    dim: usize,
}

/// What the threads of one swarm share.
struct Shared<'a> {
    frame: &'a EdgeFrame,
    cost: &'a PathCost,
    batch: RwLock<Batch>,
    /// Costs as f64 bits, one per particle.
    out: Vec<AtomicU64>,
    /// Batch number: bumped when a batch is ready.
    epoch: AtomicU64,
    /// Next chunk to claim, and chunks finished, in the current batch.
    next: AtomicUsize,
    done: AtomicUsize,
    chunks: AtomicUsize,
    stop: AtomicBool,
    /// CPU time of the helpers, added when they stop.
    helper_cpu_ns: AtomicU64,
}

impl Shared<'_> {
    /// Claim and score chunks of the current batch until none is left.
    fn work(&self, scratch: &mut Scratch, ctrl: &mut Vec<P3>) {
        loop {
            let c = self.next.fetch_add(1, Ordering::AcqRel);
            if c >= self.chunks.load(Ordering::Acquire) {
                return;
            }
            {
                let b = self.batch.read().unwrap_or_else(PoisonError::into_inner);
                ctrl.resize(b.dim / 3 + 2, [0.0; 3]);
                let n = b.bounds.len();
                for p in c * CHUNK..((c + 1) * CHUNK).min(n) {
                    control_points(self.frame, &b.positions[p * b.dim..(p + 1) * b.dim], ctrl);
                    let cost = self.cost.evaluate(ctrl, b.bounds[p], scratch).cost;
                    self.out[p].store(cost.to_bits(), Ordering::Relaxed);
                }
            }
            self.done.fetch_add(1, Ordering::AcqRel);
        }
    }

    fn helper(&self) {
        let started = thread_cpu_ns();
        let (mut scratch, mut ctrl) = (Scratch::default(), Vec::new());
        let mut seen = 0;
        loop {
            let mut spins = 0u32;
            loop {
                if self.stop.load(Ordering::Acquire) {
                    self.helper_cpu_ns
                        .fetch_add(thread_cpu_ns().saturating_sub(started), Ordering::AcqRel);
                    return;
                }
                let e = self.epoch.load(Ordering::Acquire);
                if e != seen {
                    seen = e;
                    break;
                }
                spins += 1;
                if spins < SPINS_BEFORE_YIELD {
                    std::hint::spin_loop();
                } else {
                    std::thread::yield_now();
                }
            }
            self.work(&mut scratch, &mut ctrl);
        }
    }
}

/// Scores a swarm's particles as curves of one edge, on the calling thread and the helpers.
pub struct SwarmCost<'s, 'a> {
    shared: &'s Shared<'a>,
    helpers: bool,
    /// The calling thread's scratch buffers.
    scratch: Scratch,
    ctrl: Vec<P3>,
    pub evaluations: u64,
}

impl<'a> SwarmCost<'_, 'a> {
    /// Run `f` with a scorer of `particles` particles for `frame` and `cost` on `threads`
    /// threads (the calling one included); returns what `f` returns and the CPU time the
    /// helpers used (ns).
    pub fn with<R>(
        frame: &'a EdgeFrame,
        cost: &'a PathCost,
        particles: usize,
        threads: usize,
        f: impl FnOnce(&mut SwarmCost<'_, 'a>) -> R,
    ) -> (R, u64) {
        let shared = Shared {
            frame,
            cost,
            batch: RwLock::new(Batch::default()),
            out: (0..particles).map(|_| AtomicU64::new(0)).collect(),
            epoch: AtomicU64::new(0),
            next: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
            chunks: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            helper_cpu_ns: AtomicU64::new(0),
        };
        let helpers = threads.saturating_sub(1);
        let mut sc = SwarmCost {
            shared: &shared,
            helpers: helpers > 0,
            scratch: Scratch::default(),
            ctrl: Vec::new(),
            evaluations: 0,
        };
        let r = if helpers == 0 {
            f(&mut sc)
        } else {
            std::thread::scope(|scope| {
                let handles: Vec<_> = (0..helpers)
                    .map(|_| scope.spawn(|| shared.helper()))
                    .collect();
                let r = f(&mut sc);
                shared.stop.store(true, Ordering::Release);
                for h in handles {
                    // A helper only scores; if one panicked, its chunk was never marked done
                    // and the batch would not have returned: nothing to recover here.
                    let _ = h.join();
                }
                r
            })
        };
        (r, shared.helper_cpu_ns.load(Ordering::Acquire))
    }
}

impl BatchCostFn for SwarmCost<'_, '_> {
    fn costs(&mut self, positions: &[f64], dim: usize, bounds: &[f64], out: &mut [f64]) {
        let n = out.len();
        self.evaluations += n as u64;
        let sh = self.shared;
        if !self.helpers || sh.out.len() < n {
            self.ctrl.resize(dim / 3 + 2, [0.0; 3]);
            for (p, o) in out.iter_mut().enumerate() {
                control_points(sh.frame, &positions[p * dim..(p + 1) * dim], &mut self.ctrl);
                *o = sh
                    .cost
                    .evaluate(&self.ctrl, bounds[p], &mut self.scratch)
                    .cost;
            }
            return;
        }
        {
            let mut b = sh.batch.write().unwrap_or_else(PoisonError::into_inner);
            b.positions.clear();
            b.positions.extend_from_slice(&positions[..n * dim]);
            b.bounds.clear();
            b.bounds.extend_from_slice(&bounds[..n]);
            b.dim = dim;
        }
        let chunks = n.div_ceil(CHUNK);
        sh.chunks.store(chunks, Ordering::Release);
        sh.next.store(0, Ordering::Release);
        sh.done.store(0, Ordering::Release);
        sh.epoch.fetch_add(1, Ordering::AcqRel);
        sh.work(&mut self.scratch, &mut self.ctrl);
        // A helper still scoring its last chunk may have lost its core (more threads than
        // cores): spin a little, then let it run.
        let mut spins = 0u32;
        while sh.done.load(Ordering::Acquire) < chunks {
            spins += 1;
            if spins < SPINS_BEFORE_YIELD {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        for (o, v) in out.iter_mut().zip(&sh.out) {
            *o = f64::from_bits(v.load(Ordering::Relaxed));
        }
    }
}
