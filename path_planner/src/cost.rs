//! Path cost (paper eq. 11–13): flight time plus penalties, evaluated fast.
//!
//! ```text
//! cost = T_path / T_straight                                   (eq. 12, normalised)
//!      + COLLISION_STEP · [violation > 0] + COLLISION_WEIGHT · violation          (eq. 13)
//!      + DYNAMICS_STEP  · [excess > 0]    + DYNAMICS_WEIGHT  · excess   (REMUS-100 limits)
//! ```
//!
//! * T_path is the flight time along the sampled curve (eq. 11–12): each chord's length over
//!   the speed over ground along it (V through the water, crabbing in the mean current).
//! * violation = Σ over obstacles of the deepest relative penetration max(0, 1 − d/R), where d
//!   is the distance from the curve to the obstacle's centre **at the time the vehicle passes**
//!   and R its planning radius then ([`crate::model::PlannedObstacle::radius_at`]).
//! * The curve is sampled at fixed parameters (8 per span). A chord of the sampled polyline
//!   deviates from the curve by at most h²/8 · max|C''| (h the parameter step); a cubic
//!   B-spline's C'' is linear in each span, so the maximum is at a chord's end. Each chord is
//!   tested with R enlarged by that bound and by the distance a moving obstacle covers in half
//!   the chord's time, so a zero penalty means the *curve* is clear, not just the samples.
//! * Broad phase: a span's chords lie in the box of its samples; an obstacle whose swept
//!   sphere misses that box is not tested against them (nor against any span when it misses
//!   the whole curve's box).
//! * excess = Σ over samples of relative curvature above 1/R_min and pitch above θ_max.
//! * The world's keep-out zones and seafloor ([`crate::limits`]) add to the violation after
//!   the obstacles, so a path into a zone or too near the floor is blocked like a colliding
//!   one.
//! * The step terms make any violation cost more than doubling the path time, so a clear path
//!   always beats a slightly colliding shorter one.
//!
//! Early exit: the cost only grows as terms are added, so evaluation stops once it reaches
//! the particle's personal best: after the time (checked every 16 samples), after the
//! obstacle that stopped the previous candidate of the same [`Scratch`] (tested before the
//! limits and the other obstacles: neighbours in a swarm often hit the same one), after the
//! limits, or after any obstacle. When to stop is all that depends on that order; a complete
//! cost sums its terms in the order above.
//!
//! Speed: samples, derivatives and chords are kept as structure-of-arrays and computed in
//! fixed blocks of a span's samples (no bounds checks; the compiler unrolls them into vector
//! operations); per-span maxima and boxes are trees of comparisons on squared norms (one
//! root per span, not per sample); a span's chords are tested against an obstacle all at once
//! and only the nearest is kept. The arithmetic of every term is the same, in the same order,
//! as the scalar definitions above, so the result is the same to the bit (a test checks time
//! and penalty against the definitions computed from the B-spline itself).

use std::sync::Arc;

use crate::bspline::{BasisTable, P3};
use crate::limits::WorldLimits;
use shared_types::motion::ChordTimer;

use crate::model::{PlannedObstacle, norm, sub};

pub const COLLISION_STEP: f64 = 1.0;
pub const COLLISION_WEIGHT: f64 = 10.0;
pub const DYNAMICS_STEP: f64 = 0.5;
pub const DYNAMICS_WEIGHT: f64 = 1.0;
/// Samples per B-spline span in the optimiser.
pub const SAMPLES_PER_SPAN: usize = 8;

/// One evaluated candidate.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Breakdown {
    pub cost: f64,
    pub t_path: f64,
    pub violation: f64,
    pub dynamics_excess: f64,
    /// False when evaluation stopped early (fields after the stop are lower bounds).
    pub complete: bool,
}

/// What a candidate is scored against, apart from the obstacles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CostParams {
    /// Speed through the water and the mean current: each chord is timed at the speed over
    /// ground along it ([`shared_types::motion::ground_speed`]).
    pub speed: f64,
    pub current: P3,
    pub depart_time: f64,
    pub t_straight: f64,
    pub max_curvature: f64,
    /// sin of the maximum pitch angle.
    pub sin_max_pitch: f64,
}

/// Samples that share the same four control points (`first`..`first + 4`).
#[derive(Debug, Clone, Copy)]
struct Run {
    first: usize,
    k0: usize,
    k1: usize,
}

/// The basis table as structure-of-arrays: `n[i][k]` is the i-th non-zero basis function
/// at sample k (and `d1`, `d2` its derivatives).
#[derive(Debug, Clone, Default)]
struct BasisSoa {
    n: [Vec<f64>; 4],
    d1: [Vec<f64>; 4],
    d2: [Vec<f64>; 4],
    runs: Vec<Run>,
}

impl BasisSoa {
    fn new(t: &BasisTable) -> BasisSoa {
        let mut b = BasisSoa::default();
        for (k, rec) in t.basis.iter().enumerate() {
            for i in 0..4 {
                b.n[i].push(rec.n[i]);
                b.d1[i].push(rec.d1[i]);
                b.d2[i].push(rec.d2[i]);
            }
            match b.runs.last_mut() {
                Some(r) if r.first == rec.first => r.k1 = k + 1,
                _ => b.runs.push(Run {
                    first: rec.first,
                    k0: k,
                    k1: k + 1,
                }),
            }
        }
        b
    }

    /// `out[a][k]` = Σ_i w[i][k] · ctrl[first + i][a], summed in i order from 0.
    #[inline(always)]
    fn combine(&self, w: &[Vec<f64>; 4], ctrl: &[P3], out: &mut [Vec<f64>; 3]) {
        const B: usize = SAMPLES_PER_SPAN;
        for r in &self.runs {
            let c = &ctrl[r.first..r.first + 4];
            // In blocks of B samples (a span's: every run has one, the last one more), copied
            // into fixed-size arrays: no bounds checks or reloads in the loop, which the
            // compiler unrolls into vector operations.
            let mut k = r.k0;
            while k + B <= r.k1 {
                let block = |v: &[f64]| -> [f64; B] {
                    let mut a = [0.0; B];
                    a.copy_from_slice(&v[k..k + B]);
                    a
                };
                let (w0, w1, w2, w3) = (block(&w[0]), block(&w[1]), block(&w[2]), block(&w[3]));
                for (a, o) in out.iter_mut().enumerate() {
                    let mut v = [0.0; B];
                    for i in 0..B {
                        v[i] = 0.0
                            + w0[i] * c[0][a]
                            + w1[i] * c[1][a]
                            + w2[i] * c[2][a]
                            + w3[i] * c[3][a];
                    }
                    o[k..k + B].copy_from_slice(&v);
                }
                k += B;
            }
            for k in k..r.k1 {
                for (a, o) in out.iter_mut().enumerate() {
                    o[k] = 0.0
                        + w[0][k] * c[0][a]
                        + w[1][k] * c[1][a]
                        + w[2][k] * c[2][a]
                        + w[3][k] * c[3][a];
                }
            }
        }
    }
}

/// Everything fixed during one planning call.
#[derive(Debug, Clone)]
pub struct PathCost {
    /// [`SAMPLES_PER_SPAN`] samples per span, which the span loops rely on.
    table: BasisTable,
    pub obstacles: Vec<PlannedObstacle>,
    pub params: CostParams,
    soa: BasisSoa,
    /// |velocity| of each obstacle.
    speeds: Vec<f64>,
    /// Whether each obstacle neither moves nor grows: its centre and radius are the same at
    /// every time (`center_at` adds zero), so the broad phase skips computing them.
    still: Vec<bool>,
    /// Keep-out zones and the seafloor, when the mission has any.
    limits: Option<Arc<WorldLimits>>,
}

/// Scratch buffers reused across evaluations (per axis: x, y, z).
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    pos: [Vec<f64>; 3],
    d1: [Vec<f64>; 3],
    d2: [Vec<f64>; 3],
    /// Chord k − 1 → k per axis (index k − 1), its squared length and its flight time.
    chord: [Vec<f64>; 3],
    chord_l2: Vec<f64>,
    chord_time: Vec<f64>,
    /// Each chord's length, and the middle of its time of passage (stage 3).
    chord_len: Vec<f64>,
    chord_mid_time: Vec<f64>,
    /// Time of passage of each sample.
    pub time: Vec<f64>,
    spans: Vec<SpanInfo>,
    /// Bound on how much later than its sample time the vehicle can pass a point.
    pub lag: f64,
    /// (obstacle id, penetration) of every obstacle the candidate violates (complete
    /// evaluations only).
    pub conflicts: Vec<(u32, f64)>,
    /// The obstacle (index) that stopped the last candidate scored with this scratch, tested
    /// first on the next one. Only when to stop depends on it, never a complete cost: a
    /// swarm scored on any number of threads gets the same plans.
    suspect: Option<usize>,
}

impl Scratch {
    /// The union of the spans' facts: every sample, the largest allowances, the box of all.
    fn whole_curve(&self) -> SpanInfo {
        let mut w = SpanInfo {
            k0: self.spans.first().map_or(0, |s| s.k0),
            k1: self.spans.last().map_or(0, |s| s.k1),
            chord_max: 0.0,
            dt_max: 0.0,
            lo: [f64::INFINITY; 3],
            hi: [f64::NEG_INFINITY; 3],
        };
        for sp in &self.spans {
            w.chord_max = larger(w.chord_max, sp.chord_max);
            w.dt_max = larger(w.dt_max, sp.dt_max);
            for a in 0..3 {
                w.lo[a] = smaller(w.lo[a], sp.lo[a]);
                w.hi[a] = larger(w.hi[a], sp.hi[a]);
            }
        }
        w
    }

    /// The largest chord-to-curve deviation bound of the last evaluation (stage 3 only).
    pub fn chord_bound(&self) -> f64 {
        self.spans.iter().map(|s| s.chord_max).fold(0.0, f64::max)
    }

    fn resize(&mut self, n: usize) {
        if self.time.len() == n {
            return;
        }
        for v in self
            .pos
            .iter_mut()
            .chain(self.d1.iter_mut())
            .chain(self.d2.iter_mut())
        {
            v.resize(n, 0.0);
        }
        for v in self.chord.iter_mut() {
            v.resize(n.saturating_sub(1), 0.0);
        }
        self.chord_l2.resize(n.saturating_sub(1), 0.0);
        self.chord_time.resize(n.saturating_sub(1), 0.0);
        self.chord_len.resize(n.saturating_sub(1), 0.0);
        self.chord_mid_time.resize(n.saturating_sub(1), 0.0);
        self.time.resize(n, 0.0);
    }
}

impl PathCost {
    /// The cost of curves with `control_points` control points (start and end included).
    pub fn new(
        control_points: usize,
        obstacles: Vec<PlannedObstacle>,
        params: CostParams,
    ) -> PathCost {
        let table = BasisTable::new(control_points, SAMPLES_PER_SPAN);
        let soa = BasisSoa::new(&table);
        let speeds = obstacles.iter().map(PlannedObstacle::speed).collect();
        let still = obstacles
            .iter()
            .map(|o| o.velocity == [0.0; 3] && o.sigma_growth == 0.0)
            .collect();
        PathCost {
            table,
            obstacles,
            params,
            soa,
            speeds,
            still,
            limits: None,
        }
    }

    /// The same cost, also keeping the curve out of the world's keep-out zones and above its
    /// seafloor ([`crate::limits`]); a violation counts like an obstacle's.
    pub fn with_limits(mut self, limits: Arc<WorldLimits>) -> PathCost {
        self.limits = (!limits.is_empty()).then_some(limits);
        self
    }

    pub fn evaluate(&self, ctrl: &[P3], bound: f64, s: &mut Scratch) -> Breakdown {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.evaluate_avx2(ctrl, bound, s) };
        }
        self.evaluate_here(ctrl, bound, s)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn evaluate_avx2(&self, ctrl: &[P3], bound: f64, s: &mut Scratch) -> Breakdown {
        self.evaluate_here(ctrl, bound, s)
    }

    #[inline(always)]
    fn evaluate_here(&self, ctrl: &[P3], bound: f64, s: &mut Scratch) -> Breakdown {
        let n = self.table.u.len();
        s.resize(n);
        let t_straight = self.params.t_straight;
        // Stage 1: positions and length only (most candidates stop here once the swarm
        // has converged, since a longer path cannot beat the personal best).
        let t_path = match self.timed_positions(ctrl, bound, s) {
            Ok(t_path) => t_path,
            Err(partial) => {
                return Breakdown {
                    cost: partial / t_straight,
                    t_path: partial,
                    ..Default::default()
                };
            }
        };
        let mut b = Breakdown {
            cost: t_path / t_straight,
            t_path,
            ..Default::default()
        };
        if b.cost >= bound {
            return b;
        }
        // Stage 2: the chord bounds (from C''), then the obstacle that stopped this
        // scratch's last candidate. Candidates near each other in a swarm often hit the same
        // obstacle, and one that does cannot win whatever else it breaks: its cost is at
        // least the time plus that penalty (every other term only adds, and rounding keeps
        // that order), so it stops here without the limits or the other obstacles.
        self.soa.combine(&self.soa.d2, ctrl, &mut s.d2);
        self.span_facts(ctrl, s);
        let whole = s.whole_curve();
        if let Some(i) = s.suspect.filter(|&i| i < self.obstacles.len()) {
            let worst = self.penetration(i, s, &whole);
            let floor = b.cost + COLLISION_STEP + COLLISION_WEIGHT * worst;
            if worst > 0.0 && floor >= bound {
                return Breakdown {
                    cost: floor,
                    violation: worst,
                    ..b
                };
            }
        }
        // Stage 3: the vehicle limits.
        self.soa.combine(&self.soa.d1, ctrl, &mut s.d1);
        let excess = self.dynamics_excess(s);
        b.dynamics_excess = excess;
        if excess > 0.0 {
            b.cost += DYNAMICS_STEP + DYNAMICS_WEIGHT * excess;
            if b.cost >= bound {
                return b;
            }
        }
        // Stage 4: collisions, at the time of passage.
        if self.collisions(bound, s, &whole, &mut b) {
            b.complete = true;
        }
        b
    }

    /// Sample positions and their times of passage, and the path time; `Err(time so far)`
    /// once the partial time alone reaches the bound: the rest of the curve only adds time,
    /// so the candidate cannot win whatever its penalties.
    #[inline(always)]
    fn timed_positions(&self, ctrl: &[P3], bound: f64, s: &mut Scratch) -> Result<f64, f64> {
        let p = &self.params;
        self.soa.combine(&self.soa.n, ctrl, &mut s.pos);
        let n = s.time.len();
        for (pos, chord) in s.pos.iter().zip(s.chord.iter_mut()) {
            for (c, w) in chord.iter_mut().zip(pos.windows(2)) {
                *c = w[1] - w[0];
            }
        }
        ChordTimer::new(p.speed, p.current).times(
            &s.chord[0],
            &s.chord[1],
            &s.chord[2],
            &mut s.chord_l2,
            &mut s.chord_time,
        );
        let limit = bound * p.t_straight;
        let mut t_path = 0.0;
        let (time, chord_time) = (&mut s.time[..n], &s.chord_time[..n - 1]);
        time[0] = p.depart_time;
        // Checked every 16 samples (at k = 15, 31, …): the sum runs on unchecked between.
        let mut k = 1;
        while k < n {
            let end = ((k | 15) + 1).min(n);
            for j in k..end {
                t_path += chord_time[j - 1];
                time[j] = p.depart_time + t_path;
            }
            if end % 16 == 0 && t_path >= limit {
                return Err(t_path);
            }
            k = end;
        }
        Ok(t_path)
    }

    /// REMUS-100 limits: curvature and pitch at every sample, compared squared (a root and a
    /// division only where a limit is exceeded). Σ of the relative excesses.
    #[inline(always)]
    fn dynamics_excess(&self, s: &Scratch) -> f64 {
        let (max_curvature, sin_max_pitch) = (self.params.max_curvature, self.params.sin_max_pitch);
        let max_curv2 = max_curvature * max_curvature;
        let sin_max2 = sin_max_pitch * sin_max_pitch;
        let ([d1x, d1y, d1z], [d2x, d2y, d2z]) = (&s.d1, &s.d2);
        let n = d1x.len().min(d1y.len()).min(d1z.len());
        let n = n.min(d2x.len()).min(d2y.len()).min(d2z.len());
        let (d1x, d1y, d1z) = (&d1x[..n], &d1y[..n], &d1z[..n]);
        let (d2x, d2y, d2z) = (&d2x[..n], &d2y[..n], &d2z[..n]);
        // Most candidates break neither limit: find that without branches first (a loop the
        // compiler vectorises; it flags every sample the exact loop below could count).
        let mut over = false;
        for k in 0..n {
            let sp2 = d1x[k] * d1x[k] + d1y[k] * d1y[k] + d1z[k] * d1z[k];
            let cx = d1y[k] * d2z[k] - d1z[k] * d2y[k];
            let cy = d1z[k] * d2x[k] - d1x[k] * d2z[k];
            let cz = d1x[k] * d2y[k] - d1y[k] * d2x[k];
            let cross2 = cx * cx + cy * cy + cz * cz;
            let curving = cross2 > max_curv2 * sp2 * sp2 * sp2;
            let pitching = d1z[k] * d1z[k] > sin_max2 * sp2;
            over |= curving | pitching;
        }
        if !over {
            return 0.0;
        }
        let mut excess = 0.0;
        for k in 0..n {
            let d1 = [d1x[k], d1y[k], d1z[k]];
            let d2 = [d2x[k], d2y[k], d2z[k]];
            let sp2 = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2];
            if sp2 < 1e-18 {
                continue;
            }
            let cross = [
                d1[1] * d2[2] - d1[2] * d2[1],
                d1[2] * d2[0] - d1[0] * d2[2],
                d1[0] * d2[1] - d1[1] * d2[0],
            ];
            let cross2 = cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2];
            // κ = |d1 × d2| / |d1|³.
            if cross2 > max_curv2 * sp2 * sp2 * sp2 {
                let kappa = cross2.sqrt() / (sp2 * sp2.sqrt());
                excess += kappa / max_curvature - 1.0;
            }
            // sin(pitch) = |d1_z| / |d1|.
            if d1[2] * d1[2] > sin_max2 * sp2 {
                let sin_pitch = d1[2].abs() / sp2.sqrt();
                excess += (sin_pitch - sin_max_pitch) / sin_max_pitch;
            }
        }
        excess
    }

    /// Per-span quantities (they do not depend on the obstacle), and the timing lag bound.
    #[inline(always)]
    fn span_facts(&self, ctrl: &[P3], s: &mut Scratch) {
        let t = &self.table;
        let spans = t.span_start.len() - 1;
        let h = 1.0 / (spans * SAMPLES_PER_SPAN) as f64;
        let chord_factor = h * h / 8.0;
        let [d2x, d2y, d2z] = &s.d2;
        s.spans.clear();
        for j in 0..spans {
            let (k0, k1) = (t.span_start[j], t.span_start[j + 1]);
            // A chord's bound is h²/8 · the larger |C''| at its ends; the span's largest is
            // taken on the squared norms (the root is monotonic). The chords tested lie in
            // the box of their end samples.
            // Every span has SAMPLES_PER_SPAN chords (the cost builds its own table), so the
            // fixed-size blocks always apply; the loops after them are the same maxima.
            let samples = |v: &[f64]| -> Option<SpanSamples> { v[k0..=k1].try_into().ok() };
            let (d2_max, dt_max, lo, hi) = match (
                samples(d2x),
                samples(d2y),
                samples(d2z),
                samples(&s.time),
                samples(&s.pos[0]),
                samples(&s.pos[1]),
                samples(&s.pos[2]),
            ) {
                (Some(x), Some(y), Some(z), Some(time), Some(px), Some(py), Some(pz)) => {
                    let mut d2 = [0.0; SAMPLES_PER_SPAN + 1];
                    for k in 0..d2.len() {
                        d2[k] = x[k] * x[k] + y[k] * y[k] + z[k] * z[k];
                    }
                    let mut dt = [0.0; SAMPLES_PER_SPAN];
                    for k in 0..dt.len() {
                        dt[k] = time[k + 1] - time[k];
                    }
                    let dt_max = larger(0.0, largest(&dt));
                    let (bx, by, bz) = (extremes(&px), extremes(&py), extremes(&pz));
                    let d2_max = larger(0.0, extremes(&d2).1);
                    (d2_max, dt_max, [bx.0, by.0, bz.0], [bx.1, by.1, bz.1])
                }
                _ => {
                    let mut d2_max: f64 = 0.0;
                    for k in k0..=k1 {
                        d2_max =
                            larger(d2_max, d2x[k] * d2x[k] + d2y[k] * d2y[k] + d2z[k] * d2z[k]);
                    }
                    let mut dt_max: f64 = 0.0;
                    for w in s.time[k0..=k1].windows(2) {
                        dt_max = larger(dt_max, w[1] - w[0]);
                    }
                    let mut lo = [f64::INFINITY; 3];
                    let mut hi = [f64::NEG_INFINITY; 3];
                    for a in 0..3 {
                        for &v in &s.pos[a][k0..=k1] {
                            lo[a] = smaller(lo[a], v);
                            hi[a] = larger(hi[a], v);
                        }
                    }
                    (d2_max, dt_max, lo, hi)
                }
            };
            s.spans.push(SpanInfo {
                k0,
                k1,
                chord_max: chord_factor * d2_max.sqrt(),
                dt_max,
                lo,
                hi,
            });
        }
        // The sample times use the chord length, which is at most the arc length; the arc
        // length is at most the control polygon's length (B-spline corner cutting), so the
        // true time of passage is late by at most `lag`. A moving obstacle covers at most
        // speed · lag in that time.
        let polygon: f64 = ctrl.windows(2).map(|w| norm(sub(w[1], w[0]))).sum();
        for (len, l2) in s.chord_len.iter_mut().zip(&s.chord_l2) {
            *len = l2.sqrt();
        }
        let length: f64 = s.chord_len.iter().sum();
        for (mid, t) in s.chord_mid_time.iter_mut().zip(s.time.windows(2)) {
            *mid = 0.5 * (t[0] + t[1]);
        }
        let p = &self.params;
        let slowest = (p.speed - norm(p.current)).max(0.01 * p.speed);
        s.lag = ((polygon - length) / slowest).max(0.0);
    }

    /// Add every obstacle's deepest relative penetration to `b`; false when the cost reached
    /// the bound before every obstacle was tested (the obstacle that made it is the next
    /// candidate's [`Scratch::suspect`]).
    #[inline(always)]
    fn collisions(&self, bound: f64, s: &mut Scratch, whole: &SpanInfo, b: &mut Breakdown) -> bool {
        s.conflicts.clear();
        let mut violation = 0.0;
        for (i, o) in self.obstacles.iter().enumerate() {
            let worst = self.penetration(i, s, whole);
            if worst > 0.0 {
                s.conflicts.push((o.id, worst));
                if violation == 0.0 {
                    b.cost += COLLISION_STEP;
                }
                violation += worst;
                b.cost += COLLISION_WEIGHT * worst;
                b.violation = violation;
                if b.cost >= bound {
                    s.suspect = Some(i);
                    return false;
                }
            }
        }
        if let Some(limits) = &self.limits {
            let worst = limits.violation(&s.pos[0], &s.pos[1], &s.pos[2], whole.chord_max);
            if worst > 0.0 {
                if violation == 0.0 {
                    b.cost += COLLISION_STEP;
                }
                violation += worst;
                b.cost += COLLISION_WEIGHT * worst;
                b.violation = violation;
                if b.cost >= bound {
                    return false;
                }
            }
        }
        b.violation = violation;
        true
    }

    /// Obstacle `i`'s deepest relative penetration of the sampled curve (0 when clear);
    /// `whole` is [`Scratch::whole_curve`].
    #[inline(always)]
    fn penetration(&self, i: usize, s: &Scratch, whole: &SpanInfo) -> f64 {
        let (o, speed, lag) = (&self.obstacles[i], self.speeds[i], s.lag);
        let still = self.still[i];
        let center_at = |t: f64| if still { o.center0 } else { o.center_at(t) };
        let mut worst: f64 = 0.0;
        // The whole curve's box first: it holds every span's, over a time interval that
        // holds every span's, with the largest allowances; a miss there is a miss in every
        // span.
        let (ta, tb) = (s.time[whole.k0], s.time[whole.k1] + lag);
        let reach_any = o.radius_at(tb) + whole.chord_max + speed * (0.5 * whole.dt_max + lag);
        if !box_reached(whole, center_at(ta), center_at(tb), reach_any) {
            return worst;
        }
        for sp in &s.spans {
            let (ta, tb) = (s.time[sp.k0], s.time[sp.k1] + lag);
            let (ca, cb) = (center_at(ta), center_at(tb));
            // First with the whole curve's reach: every term of it is at least the span's
            // (a later time, the largest allowances), so a miss is a miss, found without
            // the span's radius (a square root for an uncertain obstacle).
            if !box_reached(sp, ca, cb, reach_any) {
                continue;
            }
            let reach = o.radius_at(tb) + sp.chord_max + speed * (0.5 * sp.dt_max + lag);
            if !box_reached(sp, ca, cb, reach) {
                continue;
            }
            // One radius for the whole span: the radius grows with time, so its value at
            // the span's end bounds it; chord and drift allowances at their span maxima.
            // The deepest penetration is at the nearest chord.
            let nearest = nearest_chord_sq(o, s, sp.k0, sp.k1);
            if nearest < reach * reach {
                worst = larger(worst, 1.0 - nearest.sqrt() / reach);
            }
        }
        worst
    }
}

/// The smallest squared distance from `o`'s centre, at the middle of each chord's time, to
/// the chords k → k + 1 for k in `k0..k1`.
#[inline(always)]
fn nearest_chord_sq(o: &PlannedObstacle, s: &Scratch, k0: usize, k1: usize) -> f64 {
    let mut nearest = f64::INFINITY;
    // In blocks of SAMPLES_PER_SPAN (a span's chords: every block but a short last one):
    // distances in a fixed-length loop without branches or a carried dependency, which the
    // compiler vectorises, then their minimum.
    let mut k = k0;
    while k + SAMPLES_PER_SPAN <= k1 {
        nearest = smaller(nearest, nearest_in_block(o, s, k));
        k += SAMPLES_PER_SPAN;
    }
    for j in k..k1 {
        nearest = smaller(nearest, chord_sq(o, s, j));
    }
    nearest
}

/// [`chord_sq`] of the SAMPLES_PER_SPAN chords from `k`, and their minimum.
#[inline(always)]
fn nearest_in_block(o: &PlannedObstacle, s: &Scratch, k: usize) -> f64 {
    const B: usize = SAMPLES_PER_SPAN;
    let block = |v: &[f64]| -> [f64; B] {
        let mut a = [0.0; B];
        a.copy_from_slice(&v[k..k + B]);
        a
    };
    let (px, py, pz) = (block(&s.pos[0]), block(&s.pos[1]), block(&s.pos[2]));
    let (cx, cy, cz) = (block(&s.chord[0]), block(&s.chord[1]), block(&s.chord[2]));
    let (mid, len2) = (block(&s.chord_mid_time), block(&s.chord_l2));
    let mut d2 = [0.0; B];
    for i in 0..B {
        d2[i] = point_chord_sq(
            o,
            mid[i],
            [px[i], py[i], pz[i]],
            [cx[i], cy[i], cz[i]],
            len2[i],
        );
    }
    d2.into_iter().fold(f64::INFINITY, smaller)
}

/// Squared distance from `o`'s centre at the middle of chord `j`'s time to the chord.
#[inline(always)]
fn chord_sq(o: &PlannedObstacle, s: &Scratch, j: usize) -> f64 {
    let p = [s.pos[0][j], s.pos[1][j], s.pos[2][j]];
    let ab = [s.chord[0][j], s.chord[1][j], s.chord[2][j]];
    point_chord_sq(o, s.chord_mid_time[j], p, ab, s.chord_l2[j])
}

/// Squared distance from `o`'s centre at `time` to the chord from `a` along `ab`
/// (`len2` = |ab|², computed once in stage 1). Written without branches: a zero-length
/// chord's projection is discarded by a select, not skipped.
#[inline(always)]
fn point_chord_sq(o: &PlannedObstacle, time: f64, a: P3, ab: P3, len2: f64) -> f64 {
    let c = o.center_at(time);
    let ac = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let projected = ((ac[0] * ab[0] + ac[1] * ab[1] + ac[2] * ab[2]) / len2).clamp(0.0, 1.0);
    let t = if len2 > 0.0 { projected } else { 0.0 };
    let e = [ac[0] - t * ab[0], ac[1] - t * ab[1], ac[2] - t * ab[2]];
    let d2 = e[0] * e[0] + e[1] * e[1] + e[2] * e[2];
    if o.present_at(time) {
        d2
    } else {
        f64::INFINITY
    }
}

/// The samples of one span: its chords' ends.
type SpanSamples = [f64; SAMPLES_PER_SPAN + 1];
const _: () = assert!(SAMPLES_PER_SPAN == 8, "the trees below halve 8 chords");

/// The largest of a span's chord values (not NaN), as a tree of pairwise comparisons, which
/// the compiler turns into vector instructions (the maximum does not depend on the order).
#[inline(always)]
fn largest(v: &[f64; SAMPLES_PER_SPAN]) -> f64 {
    let mut m = [0.0; 4];
    for i in 0..4 {
        m[i] = larger(v[i], v[i + 4]);
    }
    larger(larger(m[0], m[2]), larger(m[1], m[3]))
}

/// The smallest and the largest of a span's samples (not NaN), as trees (see [`largest`]).
#[inline(always)]
fn extremes(v: &SpanSamples) -> (f64, f64) {
    let (mut lo, mut hi) = ([0.0; 4], [0.0; 4]);
    for i in 0..4 {
        lo[i] = smaller(v[i], v[i + 4]);
        hi[i] = larger(v[i], v[i + 4]);
    }
    let last = SAMPLES_PER_SPAN;
    (
        smaller(
            smaller(smaller(lo[0], lo[2]), smaller(lo[1], lo[3])),
            v[last],
        ),
        larger(larger(larger(hi[0], hi[2]), larger(hi[1], hi[3])), v[last]),
    )
}

/// The larger of two numbers that are not NaN (one machine instruction: `f64::max` also
/// handles NaN, which costs a compare and a blend per call in these loops).
#[inline(always)]
fn larger(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// The smaller of two numbers that are not NaN (see [`larger`]).
#[inline(always)]
fn smaller(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// Per-span facts shared by all obstacle tests of one candidate.
#[derive(Debug, Clone, Copy, Default)]
pub struct SpanInfo {
    k0: usize,
    k1: usize,
    chord_max: f64,
    dt_max: f64,
    lo: P3,
    hi: P3,
}

/// Broad phase: does a sphere of radius `reach` centred anywhere on [ca, cb] touch the box
/// of a span's samples? Every chord between them lies in that box, so a miss means no chord
/// of the span can be within `reach`.
#[inline(always)]
fn box_reached(sp: &SpanInfo, ca: P3, cb: P3, reach: f64) -> bool {
    (0..3).all(|a| {
        larger(ca[a], cb[a]) + reach >= sp.lo[a] && smaller(ca[a], cb[a]) - reach <= sp.hi[a]
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;
    use shared_types::obstacle::ObstacleKind;
    use shared_types::rng::{Stream, stream};

    /// 14 obstacles (every third one moving) along a 2 km edge, REMUS-like limits.
    fn fixture_cost(rng: &mut shared_types::rng::Rng) -> PathCost {
        let obstacles: Vec<PlannedObstacle> = (0..14)
            .map(|i| {
                let moving = i % 3 == 0;
                PlannedObstacle {
                    id: i,
                    kind: if moving {
                        ObstacleKind::Moving
                    } else {
                        ObstacleKind::Static
                    },
                    center0: [
                        rng.random_range(0.0..2000.0),
                        rng.random_range(-300.0..300.0),
                        50.0,
                    ],
                    velocity: if moving { [0.3, -0.2, 0.0] } else { [0.0; 3] },
                    t0: 0.0,
                    radius: rng.random_range(20.0..120.0),
                    true_radius: 20.0,
                    sigma0: 2.0,
                    sigma_growth: if moving { 0.05 } else { 0.0 },
                    // Two are stretches of a vehicle's plan: there only for a while.
                    window: match i {
                        3 => [450.0, 550.0],
                        9 => [f64::MIN, 250.0],
                        _ => shared_types::domain::ALWAYS,
                    },
                }
            })
            .collect();
        let params = CostParams {
            speed: 2.5,
            current: [0.2, 0.1, 0.0],
            depart_time: 100.0,
            t_straight: 800.0,
            max_curvature: 1.0 / 20.0,
            sin_max_pitch: 0.5,
        };
        PathCost::new(8, obstacles, params)
    }

    /// A random curve of the fixture's edge (6 interior control points up to `cross` m off
    /// the line and `depth` m off 50 m depth).
    fn random_curve(rng: &mut shared_types::rng::Rng, cross: f64, depth: f64) -> Vec<P3> {
        let mut ctrl = vec![[0.0, 0.0, 50.0]];
        for k in 1..7 {
            let along = 2000.0 * k as f64 / 7.0;
            ctrl.push([
                along,
                rng.random_range(-cross..cross),
                rng.random_range(50.0 - depth..50.0 + depth),
            ]);
        }
        ctrl.push([2000.0, 0.0, 50.0]);
        ctrl
    }

    /// The cost compiled for AVX2 (taken when the CPU has it) and the baseline build of the
    /// same code give the same bits: the plans do not depend on the host's vector unit. On a
    /// CPU without AVX2 there is no second build to compare: the test says it skipped.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_vector_build_scores_every_candidate_like_the_baseline() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            // Straight to stderr: a passing test's captured output is never shown.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "skipped: the AVX2 comparison: this CPU has no AVX2, so the cost has no vector build"
            );
            return;
        }
        let mut rng = stream(5, Stream::Bench, &[]);
        let cost = fixture_cost(&mut rng);
        let (mut a, mut b) = (Scratch::default(), Scratch::default());
        for _ in 0..2000 {
            let ctrl = random_curve(&mut rng, 400.0, 35.0);
            let bound = if rng.random::<bool>() {
                f64::INFINITY
            } else {
                rng.random_range(1.0..3.0)
            };
            // SAFETY: the CPU has AVX2 (checked above).
            let x = unsafe { cost.evaluate_avx2(&ctrl, bound, &mut a) };
            let y = cost.evaluate_here(&ctrl, bound, &mut b);
            let bits = |z: &Breakdown| {
                [z.cost, z.t_path, z.violation, z.dynamics_excess].map(f64::to_bits)
            };
            assert_eq!(bits(&x), bits(&y));
            assert_eq!(x.complete, y.complete);
        }
    }

    /// Flight time and collision penalty against their definitions, computed plainly from
    /// the B-spline (no sample table, broad phase, blocks or early exit): T_path = Σ chord
    /// length / speed over ground; violation = Σ over obstacles of the largest 1 − d/R over
    /// the chords, d the distance from the centre at the chord's middle time, R the radius at
    /// the end of the chord's span (plus the lag) with the chord and drift allowances. The
    /// broad phase only skips what cannot reach, so it changes nothing.
    #[test]
    fn time_and_penalty_follow_their_definitions() {
        use crate::bspline::BSpline;
        use shared_types::motion::ground_speed;
        let mut rng = stream(7, Stream::Bench, &[]);
        let crowded = fixture_cost(&mut rng);
        // Three of the obstacles, so that many curves are clear.
        let sparse = PathCost::new(8, crowded.obstacles[..3].to_vec(), crowded.params);
        let p = crowded.params;
        let table = &crowded.table;
        let spans = table.span_start.len() - 1;
        let h = 1.0 / (spans * SAMPLES_PER_SPAN) as f64;
        let mut s = Scratch::default();
        let (mut colliding, mut clear) = (0, 0);
        for i in 0..1500 {
            let ctrl = if i % 2 == 0 {
                random_curve(&mut rng, 400.0, 35.0)
            } else {
                random_curve(&mut rng, 60.0, 5.0)
            };
            let cost = if i % 3 == 0 { &sparse } else { &crowded };
            let b = cost.evaluate(&ctrl, f64::INFINITY, &mut s);
            let spline = BSpline::clamped(4, ctrl.clone());
            let at: Vec<(P3, P3)> = table
                .u
                .iter()
                .map(|&u| {
                    let (pos, _, d2) = spline.eval(u);
                    (pos, d2)
                })
                .collect();
            let mut time = vec![p.depart_time];
            let mut length = 0.0;
            for w in at.windows(2) {
                let d = sub(w[1].0, w[0].0);
                let l = norm(d);
                let dt = if l > 0.0 {
                    l / ground_speed(p.speed, p.current, [d[0] / l, d[1] / l, d[2] / l])
                } else {
                    0.0
                };
                time.push(time.last().unwrap() + dt);
                length += l;
            }
            let t_path = time.last().unwrap() - p.depart_time;
            assert!(
                (b.t_path - t_path).abs() <= 1e-9 * t_path,
                "{} vs {t_path}",
                b.t_path
            );
            let polygon: f64 = ctrl.windows(2).map(|w| norm(sub(w[1], w[0]))).sum();
            let slowest = (p.speed - norm(p.current)).max(0.01 * p.speed);
            let lag = ((polygon - length) / slowest).max(0.0);
            let mut violation = 0.0;
            for o in &cost.obstacles {
                let mut worst: f64 = 0.0;
                for j in 0..spans {
                    let (k0, k1) = (table.span_start[j], table.span_start[j + 1]);
                    let d2_max = (k0..=k1).map(|k| norm(at[k].1)).fold(0.0, f64::max);
                    let dt_max = (k0..k1).map(|k| time[k + 1] - time[k]).fold(0.0, f64::max);
                    let reach = o.radius_at(time[k1] + lag)
                        + h * h / 8.0 * d2_max
                        + o.speed() * (0.5 * dt_max + lag);
                    for k in k0..k1 {
                        let tm = 0.5 * (time[k] + time[k + 1]);
                        let d = o.distance_to_segment(tm, at[k].0, at[k + 1].0);
                        worst = worst.max(1.0 - d / reach);
                    }
                }
                violation += worst;
            }
            assert!(
                (b.violation - violation).abs() <= 1e-9 * violation.max(1.0),
                "curve {i}: {} vs {violation}",
                b.violation
            );
            if violation > 0.0 {
                colliding += 1;
            } else {
                clear += 1;
            }
        }
        assert!(colliding > 100 && clear > 50, "{colliding} / {clear}");
    }

    /// The dynamics excess against its definition — Σ over samples of κ/κ_max − 1 where the
    /// curvature κ = |C′ × C″| / |C′|³ is above κ_max, and of sin θ / sin θ_max − 1 where the
    /// pitch θ (sin θ = |C′_z| / |C′|) is above θ_max — on curves that exceed and curves that
    /// do not.
    #[test]
    fn the_dynamics_excess_follows_its_definition() {
        use crate::bspline::BSpline;
        let mut rng = stream(6, Stream::Bench, &[]);
        // Limits this edge's curves can break: a 1.5 km turn radius, a 4.6° pitch.
        let mut cost = fixture_cost(&mut rng);
        cost.params.max_curvature = 1.0 / 1500.0;
        cost.params.sin_max_pitch = 0.08;
        let (kmax, smax) = (cost.params.max_curvature, cost.params.sin_max_pitch);
        let mut s = Scratch::default();
        let (mut exceeding, mut within) = (0, 0);
        for i in 0..2000 {
            let ctrl = if i % 2 == 0 {
                random_curve(&mut rng, 400.0, 35.0)
            } else {
                random_curve(&mut rng, 10.0, 2.0)
            };
            let b = cost.evaluate(&ctrl, f64::INFINITY, &mut s);
            // The derivatives from the B-spline itself, at the cost's sample parameters.
            let spline = BSpline::clamped(4, ctrl.clone());
            let mut expected = 0.0;
            for &u in &cost.table.u {
                let (_, d1, d2) = spline.eval(u);
                let speed = norm(d1);
                if speed < 1e-9 {
                    continue;
                }
                let cross = [
                    d1[1] * d2[2] - d1[2] * d2[1],
                    d1[2] * d2[0] - d1[0] * d2[2],
                    d1[0] * d2[1] - d1[1] * d2[0],
                ];
                let kappa = norm(cross) / speed.powi(3);
                expected += (kappa / kmax - 1.0).max(0.0);
                expected += ((d1[2].abs() / speed - smax) / smax).max(0.0);
            }
            if expected > 0.0 {
                exceeding += 1;
            } else {
                within += 1;
            }
            assert!(
                (b.dynamics_excess - expected).abs() <= 1e-9 * expected.max(1.0),
                "{} vs {expected}",
                b.dynamics_excess
            );
        }
        assert!(exceeding > 100 && within > 100, "{exceeding} / {within}");
    }
}
