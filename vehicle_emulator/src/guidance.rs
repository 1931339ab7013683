//! Line-of-sight path following on the planner's time-stamped samples.
//!
//! The follower keeps the index of the path segment the vehicle is on, finds the closest
//! point on the next few segments, and aims at the point `lookahead` metres further along
//! the path (3-D LOS). The commanded through-water heading corrects for the known mean
//! current so that the velocity over ground points at the LOS target (crab angle).

use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::P3;
use crate::kinematic::Command;

/// Segments searched ahead of the current one for the closest point.
const SEARCH_AHEAD: usize = 12;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PathFollower {
    // Shared, never changed: the world's state is copied at every lockstep look-ahead
    // (`crate::lookahead`), and a path of 512 points is 16 KB.
    points: Arc<[P3]>,
    /// Cumulative length at each point.
    cum: Arc<[f64]>,
    seg: usize,
    pub lookahead: f64,
    pub acceptance_radius: f64,
    /// Points `0..=hold_end` are a loiter (a hold before the curve), followed with
    /// [`LOITER_LOOKAHEAD_M`]: the LOS law flies a circle of radius R at R·cos(L/R), so the
    /// path's lookahead (L = 30 m) would cut a 50 m loiter to 41 m and every lap would end
    /// 17 % early; 8 m keeps it within 1.3 %.
    #[serde(default)]
    pub hold_end: usize,
    /// When the plan has the vehicle at each point (empty: not known).
    #[serde(default)]
    times: Arc<[f64]>,
}

/// Lookahead on a loiter (see [`PathFollower::hold_end`]).
pub const LOITER_LOOKAHEAD_M: f64 = 8.0;

/// One guidance update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuidanceOutput {
    pub command: Command,
    pub cross_track_m: f64,
    /// Distance along the path of the closest point.
    pub progress_m: f64,
    /// The path's end is reached (within the acceptance radius, or passed).
    pub arrived: bool,
}

fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn norm(v: P3) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Where on segment [a, b] the point nearest `p` lies, as a share of the way from `a`;
/// `None` for a segment of no length.
fn nearest_on(p: P3, a: P3, b: P3) -> Option<f64> {
    let ab = sub(b, a);
    let len2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    let ap = sub(p, a);
    (len2 > 0.0).then(|| ((ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2]) / len2).clamp(0.0, 1.0))
}

impl PathFollower {
    pub fn new(points: Vec<P3>, lookahead: f64, acceptance_radius: f64) -> PathFollower {
        let mut cum = Vec::with_capacity(points.len());
        let mut s = 0.0;
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                s += norm(sub(*p, points[i - 1]));
            }
            cum.push(s);
        }
        PathFollower {
            points: points.into(),
            cum: cum.into(),
            seg: 0,
            lookahead,
            acceptance_radius,
            hold_end: 0,
            times: Arc::default(),
        }
    }

    /// The plan's time at each point (as many as the points, else ignored).
    pub fn with_times(mut self, times: Vec<f64>) -> PathFollower {
        if times.len() == self.points.len() {
            self.times = times.into();
        }
        self
    }

    /// The rest of the path from `here` (a vehicle at `now`, near the segment it follows),
    /// timed as planned but from now: `(now, here)`, then every point still ahead at
    /// `now` + its planned time after the point of the path nearest `here`. Empty when the
    /// plan's times are not known or nothing is ahead.
    pub fn schedule_ahead(&self, here: P3, now: f64) -> Vec<(f64, P3)> {
        let n = self.points.len();
        if self.times.len() != n || n < 2 {
            return Vec::new();
        }
        let k = self.seg.min(n - 2);
        let f = nearest_on(here, self.points[k], self.points[k + 1]).unwrap_or(1.0);
        let t_here = self.times[k] + f * (self.times[k + 1] - self.times[k]);
        let mut out = vec![(now, here)];
        for i in k + 1..n {
            let t = now + (self.times[i] - t_here);
            if t > out[out.len() - 1].0 {
                out.push((t, self.points[i]));
            }
        }
        if out.len() < 2 {
            out.clear();
        }
        out
    }

    /// The first `hold_end + 1` points are a loiter.
    pub fn with_hold(mut self, hold_end: usize) -> PathFollower {
        self.hold_end = hold_end.min(self.points.len().saturating_sub(1));
        self
    }

    pub fn length(&self) -> f64 {
        self.cum.last().copied().unwrap_or(0.0)
    }

    pub fn end(&self) -> P3 {
        self.points.last().copied().unwrap_or([0.0; 3])
    }

    fn point_at(&self, s: f64) -> P3 {
        let s = s.clamp(0.0, self.length());
        let i = match self.cum.binary_search_by(|c| c.total_cmp(&s)) {
            Ok(i) => i.min(self.points.len() - 1),
            Err(i) => i.clamp(1, self.points.len() - 1),
        };
        if i == 0 {
            return self.points[0];
        }
        let (a, b) = (self.points[i - 1], self.points[i]);
        let len = self.cum[i] - self.cum[i - 1];
        let f = if len > 0.0 {
            (s - self.cum[i - 1]) / len
        } else {
            1.0
        };
        [
            a[0] + f * (b[0] - a[0]),
            a[1] + f * (b[1] - a[1]),
            a[2] + f * (b[2] - a[2]),
        ]
    }

    /// Guidance for a vehicle at `pos` moving at `speed` through water in `current`.
    pub fn update(&mut self, pos: P3, speed: f64, current: P3) -> GuidanceOutput {
        let n = self.points.len();
        if n < 2 {
            return GuidanceOutput {
                command: Command {
                    yaw: 0.0,
                    pitch: 0.0,
                    speed: 0.0,
                },
                cross_track_m: 0.0,
                progress_m: 0.0,
                arrived: true,
            };
        }
        // Closest point on the segments from the current one on.
        let mut best = (f64::INFINITY, self.seg, 0.0);
        let last = (self.seg + SEARCH_AHEAD).min(n - 2);
        for i in self.seg..=last {
            let (a, b) = (self.points[i], self.points[i + 1]);
            let ab = sub(b, a);
            let t = nearest_on(pos, a, b).unwrap_or(0.0);
            let q = [a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]];
            let d = norm(sub(pos, q));
            if d < best.0 {
                best = (d, i, t);
            }
        }
        let (cross_track, seg, t) = best;
        self.seg = seg;
        let progress = self.cum[seg] + t * (self.cum[seg + 1] - self.cum[seg]);
        let to_end = norm(sub(self.end(), pos));
        let passed_end = seg == n - 2 && t >= 1.0 - 1e-12;
        let arrived = to_end <= self.acceptance_radius
            || (passed_end && to_end <= 3.0 * self.acceptance_radius);
        let lookahead = if seg < self.hold_end {
            LOITER_LOOKAHEAD_M.min(self.lookahead)
        } else {
            self.lookahead
        };
        let target = self.point_at(progress + lookahead);
        let d = sub(target, pos);
        let dh = (d[0] * d[0] + d[1] * d[1]).sqrt();
        // Crab angle: choose the water heading u so that V·u + c (horizontal) points along d.
        let (ux, uy) = if dh > 1e-9 {
            let (ex, ey) = (d[0] / dh, d[1] / dh);
            let c_along = current[0] * ex + current[1] * ey;
            let c_cross2 = current[0] * current[0] + current[1] * current[1] - c_along * c_along;
            let v = speed.max(1e-9);
            let disc =
                c_along * c_along - (current[0] * current[0] + current[1] * current[1]) + v * v;
            if disc > 0.0 && c_cross2 < v * v {
                let lambda = c_along + disc.sqrt();
                (
                    (lambda * ex - current[0]) / v,
                    (lambda * ey - current[1]) / v,
                )
            } else {
                (ex, ey)
            }
        } else {
            (1.0, 0.0)
        };
        let yaw = uy.atan2(ux);
        let pitch = (-d[2]).atan2(dh);
        GuidanceOutput {
            command: Command { yaw, pitch, speed },
            cross_track_m: cross_track,
            progress_m: progress,
            arrived,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematic::KinematicVehicle;

    fn fly(points: Vec<P3>, start: P3, yaw: f64, current: P3) -> (Vec<f64>, usize) {
        let mut f = PathFollower::new(points, 30.0, 10.0);
        let mut v = KinematicVehicle::new(start, yaw, 3.0, 12.0, 25f64.to_radians());
        let mut xte = Vec::new();
        for k in 0..20_000 {
            let g = f.update(v.position, 3.0, current);
            xte.push(g.cross_track_m);
            if g.arrived {
                return (xte, k);
            }
            v.step(&g.command, current, 0.5);
        }
        (xte, usize::MAX)
    }

    #[test]
    fn follows_a_straight_path_in_a_cross_current() {
        let pts: Vec<P3> = (0..=50).map(|i| [i as f64 * 100.0, 0.0, 40.0]).collect();
        let (xte, steps) = fly(pts, [0.0, 0.0, 40.0], 0.0, [0.0, 0.4, 0.0]);
        assert!(steps < usize::MAX, "arrived");
        let worst = xte.iter().copied().fold(0.0, f64::max);
        assert!(worst < 1.0, "crab angle keeps the track: worst {worst} m");
        // Crabbing into a pure cross current c leaves sqrt(V² − c²) along track; arrival is
        // declared within the 10 m acceptance radius.
        let t = steps as f64 * 0.5;
        let expect = (5000.0 - 10.0) / (9.0f64 - 0.16).sqrt();
        assert!((t - expect).abs() < 1.0, "{t} vs {expect}");
    }

    #[test]
    fn converges_onto_the_path_from_an_offset_and_turns_corners() {
        let mut pts: Vec<P3> = (0..=20).map(|i| [i as f64 * 50.0, 0.0, 20.0]).collect();
        pts.extend((1..=20).map(|i| [1000.0, i as f64 * 50.0, 20.0]));
        let (xte, steps) = fly(pts, [0.0, 60.0, 20.0], -1.0, [0.1, 0.0, 0.0]);
        assert!(steps < usize::MAX, "arrived");
        let tail = &xte[xte.len() / 2..];
        assert!(tail.iter().copied().fold(0.0, f64::max) < 15.0);
        assert!(xte[0] > 50.0);
    }

    #[test]
    fn the_schedule_ahead_runs_from_here_and_now_as_planned() {
        // Planned at 2 m/s from t = 50 s: (0,0) → (100,0) → (100,100).
        let points = vec![[0.0, 0.0, 10.0], [100.0, 0.0, 10.0], [100.0, 100.0, 10.0]];
        let mut f = PathFollower::new(points.clone(), 30.0, 10.0);
        assert!(f.schedule_ahead([0.0; 3], 0.0).is_empty(), "no times: none");
        f = f.with_times(vec![50.0, 100.0, 150.0]);
        // Half-way along the first segment, 10 s late.
        let here = [50.0, 1.0, 10.0];
        f.update(here, 2.0, [0.0; 3]);
        let s = f.schedule_ahead(here, 85.0);
        assert_eq!(
            s,
            vec![(85.0, here), (110.0, points[1]), (160.0, points[2])]
        );
    }
}
