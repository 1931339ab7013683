//! What the path planner plans against: the edge's operation window (eq. 8) and obstacles
//! predicted to the time the vehicle passes them.

use shared_types::domain::ObstacleEstimate;
use shared_types::obstacle::ObstacleKind;

use crate::bspline::P3;

/// Number of σ of position uncertainty added to a moving obstacle's radius. 3σ covers
/// 99.7 % of a Gaussian displacement along any one direction.
pub const SIGMA_FACTOR: f64 = shared_types::obstacle::PREDICTION_SIGMAS;

/// Local frame of one edge: along-track and cross-track horizontal unit vectors from the
/// start point; depth stays absolute.
#[derive(Debug, Clone, PartialEq)]
pub struct EdgeFrame {
    pub start: P3,
    pub end: P3,
    pub along: [f64; 2],
    pub cross: [f64; 2],
    /// Horizontal length of the edge.
    pub length_h: f64,
    pub depth_max: f64,
}

impl EdgeFrame {
    pub fn new(start: P3, end: P3, depth_max: f64) -> EdgeFrame {
        let dx = end[0] - start[0];
        let dy = end[1] - start[1];
        let length_h = (dx * dx + dy * dy).sqrt();
        let along = if length_h > 1e-9 {
            [dx / length_h, dy / length_h]
        } else {
            [1.0, 0.0]
        };
        EdgeFrame {
            start,
            end,
            along,
            cross: [-along[1], along[0]],
            length_h,
            depth_max,
        }
    }

    /// World point at along-track `s`, cross-track `q`, depth `z`.
    #[inline]
    pub fn world(&self, s: f64, q: f64, z: f64) -> P3 {
        [
            self.start[0] + s * self.along[0] + q * self.cross[0],
            self.start[1] + s * self.along[1] + q * self.cross[1],
            z,
        ]
    }

    /// Along- and cross-track coordinates of a world point.
    pub fn local(&self, p: P3) -> (f64, f64) {
        let dx = p[0] - self.start[0];
        let dy = p[1] - self.start[1];
        (
            dx * self.along[0] + dy * self.along[1],
            dx * self.cross[0] + dy * self.cross[1],
        )
    }

    /// eq. 8 bounds of the n interior control points as (s, q, z) triples: control point i
    /// lies in the i-th of n equal along-track slices, within ±`half_width` across track and
    /// within the depth limits.
    pub fn window(&self, n: usize, half_width: f64) -> (Vec<f64>, Vec<f64>) {
        let mut lo = Vec::with_capacity(3 * n);
        let mut hi = Vec::with_capacity(3 * n);
        let slice = self.length_h / n as f64;
        for i in 0..n {
            lo.extend_from_slice(&[i as f64 * slice, -half_width, 0.0]);
            hi.extend_from_slice(&[(i + 1) as f64 * slice, half_width, self.depth_max]);
        }
        (lo, hi)
    }

    /// A curve's interior control points as (s, q, z) triples, if its `control` points run
    /// from this frame's start to its end (the same edge, from the same place).
    pub fn interior(&self, control: &[P3]) -> Option<Vec<f64>> {
        let same = |a: P3, b: P3| dist(a, b) < 1e-6;
        let (first, last) = (control.first()?, control.last()?);
        if control.len() < 3 || !same(*first, self.start) || !same(*last, self.end) {
            return None;
        }
        let mut x = Vec::with_capacity(3 * (control.len() - 2));
        for p in &control[1..control.len() - 1] {
            let (s, q) = self.local(*p);
            x.extend_from_slice(&[s, q, p[2]]);
        }
        Some(x)
    }

    /// The straight line as interior control points: slice centres on the segment.
    pub fn straight(&self, n: usize) -> Vec<f64> {
        let mut x = Vec::with_capacity(3 * n);
        for i in 0..n {
            let f = (i as f64 + 0.5) / n as f64;
            let z = self.start[2] + f * (self.end[2] - self.start[2]);
            x.extend_from_slice(&[f * self.length_h, 0.0, z]);
        }
        x
    }
}

/// An obstacle as the optimiser sees it: a sphere whose centre moves linearly from
/// `center0` at `t0` and whose planning radius grows with the prediction horizon; there only
/// within its `window` (a stretch of another vehicle's planned path: while it flies it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedObstacle {
    pub id: u32,
    pub kind: ObstacleKind,
    pub center0: P3,
    pub velocity: P3,
    pub t0: f64,
    /// Radius the vehicle must keep clear of: radius (bound) + safety margin.
    pub radius: f64,
    /// Radius without the margin (the "true state model" for the independent check).
    pub true_radius: f64,
    pub sigma0: f64,
    pub sigma_growth: f64,
    /// From when until when it is there ([`shared_types::domain::ALWAYS`] for an obstacle of
    /// the sea).
    pub window: [f64; 2],
}

impl PlannedObstacle {
    pub fn from_estimate(e: &ObstacleEstimate, safety_margin: f64) -> PlannedObstacle {
        let moving = e.kind == ObstacleKind::Moving;
        PlannedObstacle {
            id: e.id,
            kind: e.kind,
            center0: e.position,
            velocity: if moving { e.velocity } else { [0.0; 3] },
            t0: e.observed_at_s,
            radius: e.radius + safety_margin,
            true_radius: e.radius,
            sigma0: e.sigma_m,
            sigma_growth: if moving { e.sigma_growth } else { 0.0 },
            window: e.window_s,
        }
    }

    /// Whether it is there at `t`.
    #[inline(always)]
    pub fn present_at(&self, t: f64) -> bool {
        self.window[0] <= t && t <= self.window[1]
    }

    /// Predicted centre at time `t` (no extrapolation backwards), within its window: the
    /// centres at two times bound where it is between them, so a box about them is a broad
    /// phase; whether it is there at all is [`PlannedObstacle::present_at`].
    #[inline]
    pub fn center_at(&self, t: f64) -> P3 {
        let t = t.clamp(self.window[0], self.window[1]);
        let dt = (t - self.t0).max(0.0);
        [
            self.center0[0] + self.velocity[0] * dt,
            self.center0[1] + self.velocity[1] * dt,
            self.center0[2] + self.velocity[2] * dt,
        ]
    }

    /// Planning radius at time `t`: radius + margin + 3σ(t), σ(t)² = σ0² + growth²·(t − t0)
    /// (a random walk's variance grows linearly with time).
    #[inline]
    pub fn radius_at(&self, t: f64) -> f64 {
        if self.sigma_growth == 0.0 {
            return self.radius + SIGMA_FACTOR * self.sigma0;
        }
        let dt = (t - self.t0).max(0.0);
        let var = self.sigma0 * self.sigma0 + self.sigma_growth * self.sigma_growth * dt;
        self.radius + SIGMA_FACTOR * var.sqrt()
    }

    pub fn speed(&self) -> f64 {
        norm(self.velocity)
    }

    /// Distance from `p` to its centre at `t`; infinite when it is not there.
    #[inline]
    pub fn distance_to_point(&self, p: P3, t: f64) -> f64 {
        if self.present_at(t) {
            dist(p, self.center_at(t))
        } else {
            f64::INFINITY
        }
    }

    /// Distance from its centre at `t` to the segment [a, b]; infinite when it is not there.
    #[inline]
    pub fn distance_to_segment(&self, t: f64, a: P3, b: P3) -> f64 {
        if self.present_at(t) {
            point_segment(self.center_at(t), a, b).0
        } else {
            f64::INFINITY
        }
    }
}

#[inline]
pub fn norm(v: P3) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

#[inline]
pub fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline]
pub fn dist(a: P3, b: P3) -> f64 {
    norm(sub(a, b))
}

/// Distance from point `c` to segment [a, b], and the segment parameter of the closest point.
#[inline]
pub fn point_segment(c: P3, a: P3, b: P3) -> (f64, f64) {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    let t = if len2 > 0.0 {
        ((ac[0] * ab[0] + ac[1] * ab[1] + ac[2] * ab[2]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let p = [a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]];
    (dist(c, p), t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_round_trips_and_window_follows_eq8() {
        let f = EdgeFrame::new([100.0, 200.0, 10.0], [400.0, 600.0, 50.0], 100.0);
        assert!((f.length_h - 500.0).abs() < 1e-9);
        let p = f.world(250.0, 30.0, 20.0);
        let (s, q) = f.local(p);
        assert!((s - 250.0).abs() < 1e-9 && (q - 30.0).abs() < 1e-9);
        let (lo, hi) = f.window(5, 100.0);
        assert_eq!(lo.len(), 15);
        for i in 0..5 {
            assert!((lo[3 * i] - 100.0 * i as f64).abs() < 1e-9);
            assert!((hi[3 * i] - 100.0 * (i + 1) as f64).abs() < 1e-9);
            assert_eq!((lo[3 * i + 1], hi[3 * i + 1]), (-100.0, 100.0));
            assert_eq!((lo[3 * i + 2], hi[3 * i + 2]), (0.0, 100.0));
        }
        let end = f.world(f.length_h, 0.0, 50.0);
        assert!(dist(end, f.end) < 1e-9);
    }

    #[test]
    fn moving_obstacle_prediction_drifts_and_grows() {
        let o = PlannedObstacle {
            id: 1,
            kind: ObstacleKind::Moving,
            center0: [0.0, 0.0, 50.0],
            velocity: [0.2, -0.1, 0.0],
            t0: 100.0,
            radius: 30.0,
            true_radius: 20.0,
            sigma0: 2.0,
            sigma_growth: 0.3,
            window: shared_types::domain::ALWAYS,
        };
        assert_eq!(o.center_at(100.0), [0.0, 0.0, 50.0]);
        assert_eq!(
            o.center_at(50.0),
            [0.0, 0.0, 50.0],
            "no backwards extrapolation"
        );
        let c = o.center_at(1100.0);
        assert!((c[0] - 200.0).abs() < 1e-9 && (c[1] + 100.0).abs() < 1e-9);
        assert!((o.radius_at(100.0) - (30.0 + 3.0 * 2.0)).abs() < 1e-9);
        let expect = 30.0 + 3.0 * (4.0f64 + 0.09 * 1000.0).sqrt();
        assert!((o.radius_at(1100.0) - expect).abs() < 1e-9);
    }

    #[test]
    fn point_segment_distance() {
        let (d, t) = point_segment([5.0, 3.0, 0.0], [0.0, 0.0, 0.0], [10.0, 0.0, 0.0]);
        assert!((d - 3.0).abs() < 1e-12 && (t - 0.5).abs() < 1e-12);
        let (d, t) = point_segment([-4.0, 3.0, 0.0], [0.0, 0.0, 0.0], [10.0, 0.0, 0.0]);
        assert!((d - 5.0).abs() < 1e-12 && t == 0.0);
    }
}
