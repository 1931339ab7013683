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
//! * Broad phase: a span lies in the box of its four control points; an obstacle whose swept
//!   sphere misses that box is not tested against the span's chords.
//! * excess = Σ over samples of relative curvature above 1/R_min and pitch above θ_max.
//! * The step terms make any violation cost more than doubling the path time, so a clear path
//!   always beats a slightly colliding shorter one.
//!
//! Early exit: the cost only grows as terms are added, so evaluation stops once it reaches
//! the particle's personal best.

use crate::bspline::{Basis, BasisTable, P3, combine};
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

/// Everything fixed during one planning call.
#[derive(Debug, Clone)]
pub struct PathCost {
    pub table: BasisTable,
    pub obstacles: Vec<PlannedObstacle>,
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

/// Scratch buffers reused across evaluations.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    pub pos: Vec<P3>,
    pub d1: Vec<P3>,
    pub d2: Vec<P3>,
    pub time: Vec<f64>,
    pub chord: Vec<f64>,
    pub spans: Vec<SpanInfo>,
    /// Bound on how much later than its sample time the vehicle can pass a point.
    pub lag: f64,
    /// (obstacle id, penetration) of every obstacle the candidate violates (complete
    /// evaluations only).
    pub conflicts: Vec<(u32, f64)>,
}

impl PathCost {
    pub fn evaluate(&self, ctrl: &[P3], bound: f64, s: &mut Scratch) -> Breakdown {
        let n = self.table.u.len();
        s.pos.resize(n, [0.0; 3]);
        s.d1.resize(n, [0.0; 3]);
        s.d2.resize(n, [0.0; 3]);
        s.time.resize(n, 0.0);
        // Stage 1: positions and length only (most candidates stop here once the swarm
        // has converged, since a longer path cannot beat the personal best).
        let t_path = match self.timed_positions(ctrl, bound, s) {
            Ok(t_path) => t_path,
            Err(partial) => {
                return Breakdown {
                    cost: partial / self.t_straight,
                    t_path: partial,
                    ..Default::default()
                };
            }
        };
        let mut b = Breakdown {
            cost: t_path / self.t_straight,
            t_path,
            ..Default::default()
        };
        if b.cost >= bound {
            return b;
        }
        // Stage 2: derivatives (for the dynamics limits and the chord bounds).
        for k in 0..n {
            let (_, d1, d2) = combine(&self.table.basis[k], ctrl);
            s.d1[k] = d1;
            s.d2[k] = d2;
        }
        let excess = self.dynamics_excess(s);
        b.dynamics_excess = excess;
        if excess > 0.0 {
            b.cost += DYNAMICS_STEP + DYNAMICS_WEIGHT * excess;
            if b.cost >= bound {
                return b;
            }
        }
        // Stage 3: collisions, at the time of passage.
        self.span_facts(ctrl, s);
        if self.collisions(bound, s, &mut b) {
            b.complete = true;
        }
        b
    }

    /// Sample positions and their times of passage, and the path time; `Err(time so far)`
    /// once the partial time alone reaches the bound: the rest of the curve only adds time,
    /// so the candidate cannot win whatever its penalties.
    fn timed_positions(&self, ctrl: &[P3], bound: f64, s: &mut Scratch) -> Result<f64, f64> {
        let t = &self.table;
        let timer = ChordTimer::new(self.speed, self.current);
        let mut t_path = 0.0;
        for k in 0..t.u.len() {
            let p = position(&t.basis[k], ctrl);
            if k > 0 {
                t_path += timer.time(sub(p, s.pos[k - 1]));
            }
            s.pos[k] = p;
            s.time[k] = self.depart_time + t_path;
            if k % 16 == 15 && t_path >= bound * self.t_straight {
                return Err(t_path);
            }
        }
        Ok(t_path)
    }

    /// REMUS-100 limits: curvature and pitch at every sample, compared squared (a root and a
    /// division only where a limit is exceeded). Σ of the relative excesses.
    fn dynamics_excess(&self, s: &Scratch) -> f64 {
        let max_curv2 = self.max_curvature * self.max_curvature;
        let sin_max2 = self.sin_max_pitch * self.sin_max_pitch;
        let mut excess = 0.0;
        for (d1, d2) in s.d1.iter().zip(&s.d2) {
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
                excess += kappa / self.max_curvature - 1.0;
            }
            // sin(pitch) = |d1_z| / |d1|.
            if d1[2] * d1[2] > sin_max2 * sp2 {
                let sin_pitch = d1[2].abs() / sp2.sqrt();
                excess += (sin_pitch - self.sin_max_pitch) / self.sin_max_pitch;
            }
        }
        excess
    }

    /// Per-span and per-chord quantities (they do not depend on the obstacle), and the timing
    /// lag bound.
    fn span_facts(&self, ctrl: &[P3], s: &mut Scratch) {
        let t = &self.table;
        let n = t.u.len();
        let spans = t.span_start.len() - 1;
        let h = 1.0 / (spans * SAMPLES_PER_SPAN) as f64;
        let chord_factor = h * h / 8.0;
        s.chord.resize(n, 0.0);
        let mut prev = norm(s.d2[0]);
        for k in 0..n - 1 {
            let next = norm(s.d2[k + 1]);
            s.chord[k] = chord_factor * prev.max(next);
            prev = next;
        }
        s.spans.clear();
        for j in 0..spans {
            let (k0, k1) = (t.span_start[j], t.span_start[j + 1]);
            let mut chord_max: f64 = 0.0;
            let mut dt_max: f64 = 0.0;
            for k in k0..k1 {
                chord_max = chord_max.max(s.chord[k]);
                dt_max = dt_max.max(s.time[k + 1] - s.time[k]);
            }
            let mut lo = [f64::INFINITY; 3];
            let mut hi = [f64::NEG_INFINITY; 3];
            for p in &ctrl[j..j + 4] {
                for a in 0..3 {
                    lo[a] = lo[a].min(p[a]);
                    hi[a] = hi[a].max(p[a]);
                }
            }
            s.spans.push(SpanInfo {
                k0,
                k1,
                chord_max,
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
        let length: f64 = s.pos.windows(2).map(|w| norm(sub(w[1], w[0]))).sum();
        let slowest = (self.speed - norm(self.current)).max(0.01 * self.speed);
        s.lag = ((polygon - length) / slowest).max(0.0);
    }

    /// Add every obstacle's deepest relative penetration to `b`; false when the cost reached
    /// the bound before every obstacle was tested.
    fn collisions(&self, bound: f64, s: &mut Scratch, b: &mut Breakdown) -> bool {
        let lag = s.lag;
        s.conflicts.clear();
        let mut violation = 0.0;
        for o in &self.obstacles {
            let speed = o.speed();
            let mut worst: f64 = 0.0;
            for sp in &s.spans {
                let (ta, tb) = (s.time[sp.k0], s.time[sp.k1] + lag);
                let reach = o.radius_at(tb) + sp.chord_max + speed * (0.5 * sp.dt_max + lag);
                if !box_reached(sp, o.center_at(ta), o.center_at(tb), reach) {
                    continue;
                }
                // One radius for the whole span: the radius grows with time, so its value at
                // the span's end bounds it; chord and drift allowances at their span maxima.
                let r2 = reach * reach;
                for k in sp.k0..sp.k1 {
                    let tm = 0.5 * (s.time[k] + s.time[k + 1]);
                    let d2 = point_segment_sq(o.center_at(tm), s.pos[k], s.pos[k + 1]);
                    if d2 < r2 {
                        worst = worst.max(1.0 - d2.sqrt() / reach);
                    }
                }
            }
            if worst > 0.0 {
                s.conflicts.push((o.id, worst));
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
/// of a span's four control points? The span (convex hull property) and every chord between
/// its samples lie in that box, so a miss means no chord of the span can be within `reach`.
#[inline]
fn box_reached(sp: &SpanInfo, ca: P3, cb: P3, reach: f64) -> bool {
    (0..3).all(|a| ca[a].max(cb[a]) + reach >= sp.lo[a] && ca[a].min(cb[a]) - reach <= sp.hi[a])
}

/// Squared distance from `c` to segment [a, b].
#[inline]
fn point_segment_sq(c: P3, a: P3, b: P3) -> f64 {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    let t = if len2 > 0.0 {
        ((ac[0] * ab[0] + ac[1] * ab[1] + ac[2] * ab[2]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let e = [ac[0] - t * ab[0], ac[1] - t * ab[1], ac[2] - t * ab[2]];
    e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
}

/// Σ N_i P_i only.
#[inline]
fn position(b: &Basis<4>, control: &[P3]) -> P3 {
    let mut p = [0.0; 3];
    for i in 0..4 {
        let c = control[b.first + i];
        p[0] += b.n[i] * c[0];
        p[1] += b.n[i] * c[1];
        p[2] += b.n[i] * c[2];
    }
    p
}
