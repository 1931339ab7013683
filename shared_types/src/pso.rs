//! The particle swarm of paper eq. 10, shared by both planners.
//!
//! v_i(t) = ω v_i(t−1) + c1 r1 (pbest_i − x_i) + c2 r2 (gbest − x_i);  x_i(t) = x_i(t−1) + v_i(t)
//!
//! with r1, r2 ~ U(0, 1) drawn per dimension, ω decreasing linearly over the iterations
//! ([`PsoConfig::inertia`]), velocities clamped to `vmax_fraction` of each dimension's range,
//! and positions clamped to the bounds (the velocity component that hit a bound is zeroed).
//! The planners differ only in what a position means and how it is scored.

use rand::RngExt;

use crate::mission::PsoConfig;
use crate::rng::Rng;

/// Cost function: `f(position, bound)`. When the cost is certain to be at least `bound`
/// (the particle's personal best), `f` may stop early and return any value ≥ `bound`.
pub trait CostFn {
    fn cost(&mut self, x: &[f64], bound: f64) -> f64;
}

impl<F: FnMut(&[f64], f64) -> f64> CostFn for F {
    fn cost(&mut self, x: &[f64], bound: f64) -> f64 {
        self(x, bound)
    }
}

/// Costs of the whole swarm at once: `out[p]` = f(particle p's position, `bounds[p]`), with
/// the early-exit contract of [`CostFn`]. Each cost depends only on its own particle, so an
/// implementation may compute them in any order or in parallel; the swarm applies them in
/// particle order, which keeps a parallel run identical to a sequential one.
pub trait BatchCostFn {
    fn costs(&mut self, positions: &[f64], dim: usize, bounds: &[f64], out: &mut [f64]);
}

/// A [`CostFn`] applied particle by particle.
struct OneByOne<'a, F>(&'a mut F);

impl<F: CostFn> BatchCostFn for OneByOne<'_, F> {
    fn costs(&mut self, positions: &[f64], dim: usize, bounds: &[f64], out: &mut [f64]) {
        for (p, (o, &b)) in out.iter_mut().zip(bounds).enumerate() {
            *o = self.0.cost(&positions[p * dim..(p + 1) * dim], b);
        }
    }
}

#[derive(Debug, Clone)]
pub struct Swarm {
    dim: usize,
    particles: usize,
    x: Vec<f64>,
    v: Vec<f64>,
    pbest_x: Vec<f64>,
    pbest_cost: Vec<f64>,
    gbest_x: Vec<f64>,
    gbest_cost: f64,
    lo: Vec<f64>,
    hi: Vec<f64>,
    vmax: Vec<f64>,
    /// The last batch's costs (kept to reuse the allocation).
    costs: Vec<f64>,
    /// One particle's random draws (r1, r2 per dimension) as the generator's bytes.
    draws: Vec<u8>,
}

impl Swarm {
    /// Particles uniform in [lo, hi] per dimension (eq. 8 for the path planner, U(−100, 100)
    /// priorities for the route planner), velocities uniform in ±vmax.
    pub fn new(
        cfg: &PsoConfig,
        lo: Vec<f64>,
        hi: Vec<f64>,
        vmax_fraction: f64,
        rng: &mut Rng,
    ) -> Swarm {
        let dim = lo.len();
        let particles = cfg.particles as usize;
        let vmax: Vec<f64> = lo
            .iter()
            .zip(&hi)
            .map(|(l, h)| (h - l).abs() * vmax_fraction)
            .collect();
        let mut x = vec![0.0; particles * dim];
        let mut v = vec![0.0; particles * dim];
        for p in 0..particles {
            for d in 0..dim {
                x[p * dim + d] = lo[d] + rng.random::<f64>() * (hi[d] - lo[d]);
                v[p * dim + d] = (2.0 * rng.random::<f64>() - 1.0) * vmax[d];
            }
        }
        Swarm {
            dim,
            particles,
            pbest_x: x.clone(),
            x,
            v,
            pbest_cost: vec![f64::INFINITY; particles],
            gbest_x: vec![0.0; dim],
            gbest_cost: f64::INFINITY,
            lo,
            hi,
            vmax,
            costs: Vec::new(),
            draws: vec![0; 16 * dim],
        }
    }

    /// Overwrite particle `p`'s position (seeding with a known solution).
    pub fn set_position(&mut self, p: usize, pos: &[f64]) {
        let d = self.dim;
        for (k, val) in pos.iter().enumerate().take(d) {
            self.x[p * d + k] = val.clamp(self.lo[k], self.hi[k]);
        }
    }

    /// Score the current positions and update personal and global bests.
    pub fn evaluate(&mut self, f: &mut impl CostFn) {
        self.evaluate_batch(&mut OneByOne(f));
    }

    /// [`Swarm::evaluate`] with the costs computed as one batch.
    pub fn evaluate_batch(&mut self, f: &mut impl BatchCostFn) {
        let d = self.dim;
        let mut costs = std::mem::take(&mut self.costs);
        costs.resize(self.particles, 0.0);
        f.costs(&self.x, d, &self.pbest_cost, &mut costs);
        for (p, &c) in costs.iter().enumerate() {
            let pos = &self.x[p * d..(p + 1) * d];
            if c < self.pbest_cost[p] {
                self.pbest_cost[p] = c;
                self.pbest_x[p * d..(p + 1) * d].copy_from_slice(pos);
                if c < self.gbest_cost {
                    self.gbest_cost = c;
                    self.gbest_x.copy_from_slice(pos);
                }
            }
        }
        self.costs = costs;
    }

    /// One eq. 10 move of every particle (iteration `it`), then evaluation.
    pub fn step(&mut self, cfg: &PsoConfig, it: u32, rng: &mut Rng, f: &mut impl CostFn) {
        self.step_batch(cfg, it, rng, &mut OneByOne(f));
    }

    /// [`Swarm::step`] with the costs computed as one batch.
    pub fn step_batch(
        &mut self,
        cfg: &PsoConfig,
        it: u32,
        rng: &mut Rng,
        f: &mut impl BatchCostFn,
    ) {
        self.advance(cfg, it, rng);
        self.evaluate_batch(f);
    }

    /// The eq. 10 move of every particle.
    fn advance(&mut self, cfg: &PsoConfig, it: u32, rng: &mut Rng) {
        crate::liveness::advance();
        let w = cfg.inertia(it);
        let d = self.dim;
        if d == 0 {
            return;
        }
        // Slices of one length, walked together: no bounds checks in the loop.
        let (lo, hi, vmax, gbest) = (
            &self.lo[..d],
            &self.hi[..d],
            &self.vmax[..d],
            &self.gbest_x[..d],
        );
        let draws = &mut self.draws[..16 * d];
        let particles = self
            .x
            .chunks_exact_mut(d)
            .zip(self.v.chunks_exact_mut(d))
            .zip(self.pbest_x.chunks_exact(d))
            .take(self.particles);
        for ((x, v), pbest) in particles {
            // The draws are the ones 2·d calls of `rng.random::<f64>()` would give, in the
            // same order (r1, r2 per dimension), taken in one copy (see [`unit`]).
            rand::Rng::fill_bytes(rng, draws);
            for (k, r) in draws.chunks_exact(16).enumerate().take(d) {
                let (r1, r2) = (unit(&r[..8]), unit(&r[8..]));
                let mut vel =
                    w * v[k] + cfg.c1 * r1 * (pbest[k] - x[k]) + cfg.c2 * r2 * (gbest[k] - x[k]);
                vel = vel.clamp(-vmax[k], vmax[k]);
                let mut pos = x[k] + vel;
                if pos < lo[k] {
                    pos = lo[k];
                    vel = 0.0;
                } else if pos > hi[k] {
                    pos = hi[k];
                    vel = 0.0;
                }
                v[k] = vel;
                x[k] = pos;
            }
        }
    }

    /// Put a known solution into the swarm (memetic/Lamarckian step): it replaces the
    /// particle with the worst personal best and becomes the global best if it is better.
    pub fn inject(&mut self, pos: &[f64], cost: f64) {
        let d = self.dim;
        let worst = (0..self.particles)
            .max_by(|&a, &b| self.pbest_cost[a].total_cmp(&self.pbest_cost[b]))
            .unwrap_or(0);
        let clamped: Vec<f64> = pos
            .iter()
            .enumerate()
            .map(|(k, v)| v.clamp(self.lo[k], self.hi[k]))
            .collect();
        self.x[worst * d..(worst + 1) * d].copy_from_slice(&clamped);
        self.pbest_x[worst * d..(worst + 1) * d].copy_from_slice(&clamped);
        self.pbest_cost[worst] = cost;
        if cost < self.gbest_cost {
            self.gbest_cost = cost;
            self.gbest_x.copy_from_slice(&clamped);
        }
    }

    pub fn best(&self) -> (&[f64], f64) {
        (&self.gbest_x, self.gbest_cost)
    }
    /// Personal best position of particle `p`.
    pub fn personal_best(&self, p: usize) -> &[f64] {
        &self.pbest_x[p * self.dim..(p + 1) * self.dim]
    }
    pub fn particles(&self) -> usize {
        self.particles
    }
    pub fn dim(&self) -> usize {
        self.dim
    }
}

/// What `rng.random::<f64>()` makes of the u64 whose little-endian bytes are `b`: (u64 >> 11)
/// · 2⁻⁵³. The generator's bytes are its successive u64s in little-endian order, so a
/// `fill_bytes` of 8·k bytes read this way gives the same k draws.
#[inline]
fn unit(b: &[u8]) -> f64 {
    let mut w = [0u8; 8];
    w.copy_from_slice(b);
    (u64::from_le_bytes(w) >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Stream, stream};

    #[test]
    fn bulk_draws_are_the_draws_of_random() {
        // Misaligned starts (an odd number of u32 words used) and lengths across the
        // generator's block boundary.
        for (skip, count) in [(0, 1), (1, 7), (3, 64), (5, 70), (0, 129)] {
            let mut a = stream(9, Stream::Bench, &[skip, count]);
            for _ in 0..skip {
                rand::Rng::next_u32(&mut a);
            }
            let mut b = a.clone();
            let mut bytes = vec![0u8; 8 * count as usize];
            for _ in 0..3 {
                rand::Rng::fill_bytes(&mut a, &mut bytes);
                for chunk in bytes.chunks(8) {
                    let want: f64 = b.random();
                    assert_eq!(
                        unit(chunk).to_bits(),
                        want.to_bits(),
                        "skip {skip}, count {count}"
                    );
                }
            }
        }
    }

    fn cfg() -> PsoConfig {
        PsoConfig {
            particles: 30,
            iterations: 200,
            c1: 1.5,
            c2: 2.0,
            inertia_start: 0.9,
            inertia_end: 0.4,
        }
    }

    #[test]
    fn minimises_a_shifted_sphere() {
        let cfg = cfg();
        let mut rng = stream(1, Stream::Bench, &[]);
        let target = [3.0, -2.0, 7.5, 0.5];
        let mut f = |x: &[f64], _b: f64| -> f64 {
            x.iter().zip(&target).map(|(a, b)| (a - b).powi(2)).sum()
        };
        let mut s = Swarm::new(&cfg, vec![-10.0; 4], vec![10.0; 4], 0.2, &mut rng);
        s.evaluate(&mut f);
        let first = s.best().1;
        for it in 0..cfg.iterations {
            s.step(&cfg, it, &mut rng, &mut f);
        }
        let (x, c) = s.best();
        assert!(c < 1e-4 && c < first, "cost {c}");
        for (a, b) in x.iter().zip(&target) {
            assert!((a - b).abs() < 0.02);
        }
    }

    #[test]
    fn positions_stay_within_bounds() {
        let cfg = cfg();
        let mut rng = stream(2, Stream::Bench, &[]);
        // Optimum outside the box: particles pile up on the bound, never beyond.
        let mut f = |x: &[f64], _b: f64| -> f64 { -x.iter().sum::<f64>() };
        let mut s = Swarm::new(&cfg, vec![0.0; 3], vec![1.0; 3], 0.5, &mut rng);
        s.evaluate(&mut f);
        for it in 0..50 {
            s.step(&cfg, it, &mut rng, &mut f);
            assert!(s.x.iter().all(|v| (0.0..=1.0).contains(v)));
        }
        assert!((s.best().1 + 3.0).abs() < 1e-9);
    }
}
