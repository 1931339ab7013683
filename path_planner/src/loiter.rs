//! Holding pattern: loiter laps on a horizontal circle behind the edge's start.
//!
//! When every path into an edge conflicts with a moving obstacle (one drifting across the
//! goal waypoint, say), waiting is the only way through: an AUV cannot hover, so it flies
//! laps of a circle until the obstacle has passed, then the edge's curve. The circle passes
//! through the start with its centre one radius *behind* it (against the edge direction), so
//! the loiter never comes closer to the goal than the start is, and the vehicle leaves it
//! heading across the edge. A [`helix`] is the same circle flown while climbing or diving:
//! the way up or down a short edge steeper than the pitch limit.

use shared_types::motion::ground_speed;

use crate::bspline::P3;
use crate::model::{PlannedObstacle, norm, sub};

/// Loiter circle radius; at least twice the vehicle's minimum turn radius is used.
pub const LOITER_RADIUS_M: f64 = 50.0;
/// Chord length of the published loiter samples. A lap must have more segments than the
/// path follower searches ahead (12), or it could skip a lap.
pub const LOITER_SPACING_M: f64 = 10.0;

/// A holding pattern as time-stamped samples (first = last = the start).
#[derive(Debug, Clone, PartialEq)]
pub struct Loiter {
    pub samples: Vec<(f64, P3)>,
    /// Seconds from the first sample to the last.
    pub duration_s: f64,
}

/// `laps` laps on a circle of `radius` through `start`, centre `radius` behind it along the
/// horizontal unit vector `along`, flown anticlockwise from `depart` at `speed` through the
/// water in `current`.
pub fn loiter(
    start: P3,
    along: [f64; 2],
    radius: f64,
    laps: u32,
    depart: f64,
    speed: f64,
    current: P3,
) -> Loiter {
    helix(start, along, radius, laps, start[2], depart, speed, current)
}

/// A [`loiter`] whose depth changes at a constant rate from `start`'s to `end_depth`: the
/// way to climb or dive more than the pitch limit allows over a short edge.
#[allow(clippy::too_many_arguments)]
pub fn helix(
    start: P3,
    along: [f64; 2],
    radius: f64,
    laps: u32,
    end_depth: f64,
    depart: f64,
    speed: f64,
    current: P3,
) -> Loiter {
    let centre = [start[0] - radius * along[0], start[1] - radius * along[1]];
    let cross = [-along[1], along[0]];
    let per_lap = ((std::f64::consts::TAU * radius / LOITER_SPACING_M).ceil() as usize).max(16);
    let total = per_lap * laps as usize;
    let mut samples = Vec::with_capacity(total + 1);
    samples.push((depart, start));
    let mut t = depart;
    let mut prev = start;
    for k in 1..=total {
        let z = start[2] + (end_depth - start[2]) * k as f64 / total as f64;
        let p = if k % per_lap == 0 {
            // Close every lap exactly over the start.
            [start[0], start[1], z]
        } else {
            let a = std::f64::consts::TAU * (k % per_lap) as f64 / per_lap as f64;
            let (s, c) = a.sin_cos();
            [
                centre[0] + radius * (c * along[0] + s * cross[0]),
                centre[1] + radius * (c * along[1] + s * cross[1]),
                z,
            ]
        };
        let d = sub(p, prev);
        let l = norm(d);
        if l > 0.0 {
            t += l / ground_speed(speed, current, [d[0] / l, d[1] / l, d[2] / l]);
        }
        samples.push((t, p));
        prev = p;
    }
    Loiter {
        samples,
        duration_s: t - depart,
    }
}

/// Whether the loiter keeps clear of every obstacle's planning sphere (radius + margin + 3σ
/// at the time) on every chord.
pub fn is_clear(samples: &[(f64, P3)], obstacles: &[PlannedObstacle]) -> bool {
    samples.windows(2).all(|w| {
        let ((t0, a), (t1, b)) = (w[0], w[1]);
        let tm = 0.5 * (t0 + t1);
        obstacles.iter().all(|o| {
            // The obstacle moves during the chord: allow for half of that travel.
            let drift = 0.5 * o.speed() * (t1 - t0);
            o.distance_to_segment(tm, a, b) >= o.radius_at(t1) + drift
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::dist;
    use shared_types::obstacle::ObstacleKind;

    #[test]
    fn laps_close_on_the_start_and_take_circumference_over_speed() {
        let start = [100.0, 200.0, 30.0];
        let l = loiter(start, [0.0, 1.0], 50.0, 3, 10.0, 2.0, [0.0; 3]);
        assert_eq!(l.samples[0], (10.0, start));
        assert_eq!(l.samples.last().unwrap().1, start);
        let per_lap = (l.samples.len() - 1) / 3;
        assert_eq!(l.samples[per_lap].1, start);
        // Chords of a regular polygon: n·2R·sin(π/n) per lap.
        let n = per_lap as f64;
        let lap = n * 100.0 * (std::f64::consts::PI / n).sin();
        assert!((l.duration_s - 3.0 * lap / 2.0).abs() < 1e-9);
        // Centre behind the start: every point within 2R of the start, none ahead of it.
        for (_, p) in &l.samples {
            assert!(p[1] <= start[1] + 1e-9 && dist(*p, start) <= 100.0 + 1e-9);
            assert_eq!(p[2], 30.0);
        }
        assert!(l.samples.windows(2).all(|w| w[1].0 > w[0].0));
    }

    #[test]
    fn a_helix_changes_depth_evenly_and_ends_over_the_start() {
        let start = [0.0, 0.0, 60.0];
        let l = helix(start, [1.0, 0.0], 50.0, 2, 30.0, 0.0, 2.0, [0.0; 3]);
        let last = l.samples.last().unwrap().1;
        assert_eq!(last, [0.0, 0.0, 30.0]);
        let dz: Vec<f64> = l
            .samples
            .windows(2)
            .map(|w| w[1].1[2] - w[0].1[2])
            .collect();
        assert!(dz.iter().all(|d| (d - dz[0]).abs() < 1e-9 && *d < 0.0));
        // Every chord climbs at the same pitch: 30 m over two laps of n chords of a regular
        // n-gon of radius 50 (2R·sin(π/n) each), every point on the circle.
        let chords = l.samples.len() - 1;
        let n = (chords / 2) as f64;
        let horizontal = 2.0 * 50.0 * (std::f64::consts::PI / n).sin();
        let expected = (30.0 / chords as f64 / horizontal).atan();
        let centre = [-50.0, 0.0];
        for w in l.samples.windows(2) {
            let (a, b) = (w[0].1, w[1].1);
            let h = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
            let pitch = ((a[2] - b[2]) / h).atan();
            assert!((pitch - expected).abs() < 1e-9, "{pitch} vs {expected}");
            let r = ((b[0] - centre[0]).powi(2) + (b[1] - centre[1]).powi(2)).sqrt();
            assert!((r - 50.0).abs() < 1e-9, "{r}");
        }
        assert!(expected.to_degrees() > 2.5 && expected.to_degrees() < 3.0);
    }

    #[test]
    fn an_obstacle_crossing_the_circle_blocks_it_only_when_the_vehicle_is_there() {
        // One lap at 2 m/s: the vehicle is on the far side of the circle, (-100, 0), half a
        // lap after it left (0, 0).
        let l = loiter([0.0, 0.0, 50.0], [1.0, 0.0], 50.0, 1, 0.0, 2.0, [0.0; 3]);
        let half = l
            .samples
            .iter()
            .find(|(_, p)| (p[0] + 100.0).abs() < 1e-9 && p[1].abs() < 1e-9)
            .map(|(t, _)| *t)
            .unwrap();
        assert!((half - 0.5 * l.duration_s).abs() < 1e-9);
        // An obstacle of 10 m moving north at 1 m/s along x = -100, through the far side of
        // the circle at time `at`.
        let crossing = |at: f64| PlannedObstacle {
            id: 1,
            kind: ObstacleKind::Moving,
            center0: [-100.0, -at, 50.0],
            velocity: [0.0, 1.0, 0.0],
            t0: 0.0,
            radius: 10.0,
            true_radius: 8.0,
            sigma0: 0.0,
            sigma_growth: 0.0,
            window: shared_types::domain::ALWAYS,
        };
        assert!(!is_clear(&l.samples, &[crossing(half)]));
        // The same crossing long before the loiter, or after it ended: clear.
        assert!(is_clear(&l.samples, &[crossing(half - 200.0)]));
        assert!(is_clear(&l.samples, &[crossing(l.duration_s + 100.0)]));
        // During the loiter, but while the vehicle is on the near side: clear.
        assert!(is_clear(
            &l.samples,
            &[crossing(half - 0.5 * l.duration_s + 5.0)]
        ));
    }

    /// The published chords are at most LOITER_SPACING_M long (and more than the follower's
    /// 12-segment look-ahead per lap), flown anticlockwise round a centre one radius behind
    /// the start, whichever way the edge points; each chord is timed at the speed over ground
    /// of a crabbing vehicle in the current: c·u + √(V² − |c × u|²) along its direction u.
    #[test]
    fn laps_are_anticlockwise_chords_of_the_spacing_timed_over_ground() {
        let (speed, current) = (2.0, [0.6, -0.3, 0.0]);
        for along in [[1.0, 0.0], [0.0, 1.0], [-0.6, 0.8]] {
            let start = [10.0, 20.0, 40.0];
            let l = loiter(start, along, 50.0, 1, 5.0, speed, current);
            let centre = [start[0] - 50.0 * along[0], start[1] - 50.0 * along[1]];
            let mut area = 0.0;
            let mut t = 5.0;
            for w in l.samples.windows(2) {
                let ((_, a), (tb, b)) = (w[0], w[1]);
                let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
                let len = dx.hypot(dy);
                assert!(
                    len <= LOITER_SPACING_M + 1e-9 && len > 0.9 * LOITER_SPACING_M,
                    "{len}"
                );
                area += (a[0] - centre[0]) * (b[1] - centre[1])
                    - (b[0] - centre[0]) * (a[1] - centre[1]);
                let u = [dx / len, dy / len];
                let c_along = current[0] * u[0] + current[1] * u[1];
                let c_across = current[0] * u[1] - current[1] * u[0];
                t += len / (c_along + (speed * speed - c_across * c_across).sqrt());
                assert!((tb - t).abs() < 1e-9, "{tb} vs {t}");
            }
            assert!(area > 0.0, "clockwise for {along:?}");
            assert!(l.samples.len() - 1 > 12);
        }
        // A helix's chords climb: timed along their 3-D direction (a vertical current too).
        let current = [0.6, -0.3, 0.1];
        let h = helix(
            [0.0, 0.0, 60.0],
            [1.0, 0.0],
            50.0,
            2,
            20.0,
            0.0,
            speed,
            current,
        );
        let mut t = 0.0;
        for w in h.samples.windows(2) {
            let ((_, a), (tb, b)) = (w[0], w[1]);
            let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            let u = [d[0] / len, d[1] / len, d[2] / len];
            let c_along = current[0] * u[0] + current[1] * u[1] + current[2] * u[2];
            let c2 = current.iter().map(|c| c * c).sum::<f64>();
            t += len / (c_along + (speed * speed - (c2 - c_along * c_along)).sqrt());
            assert!((tb - t).abs() < 1e-9, "{tb} vs {t}");
        }
    }

    /// A chord is tested against a moving obstacle grown by half its travel during the chord.
    #[test]
    fn a_chord_allows_for_half_the_obstacles_travel_during_it() {
        // One 10 m chord flown in 5 s past an obstacle moving 10 m/s along it: 25 m of drift.
        let samples = [(0.0, [0.0, 0.0, 50.0]), (5.0, [10.0, 0.0, 50.0])];
        let at = |gap: f64| PlannedObstacle {
            id: 1,
            kind: ObstacleKind::Moving,
            // Abeam of the chord's middle at its mid-time 2.5 s, `gap` beyond the radius.
            center0: [5.0 - 25.0, 20.0 + gap, 50.0],
            velocity: [10.0, 0.0, 0.0],
            t0: 0.0,
            radius: 20.0,
            true_radius: 15.0,
            sigma0: 0.0,
            sigma_growth: 0.0,
            window: shared_types::domain::ALWAYS,
        };
        assert!(
            !is_clear(&samples, &[at(24.0)]),
            "inside the drift allowance"
        );
        assert!(is_clear(&samples, &[at(26.0)]), "beyond it");
    }

    #[test]
    fn a_moving_obstacle_crossing_the_circle_blocks_it_only_while_there() {
        let l = loiter([0.0, 0.0, 50.0], [1.0, 0.0], 50.0, 1, 0.0, 3.0, [0.0; 3]);
        let mut o = PlannedObstacle {
            id: 1,
            kind: ObstacleKind::Moving,
            center0: [-50.0, 0.0, 50.0],
            velocity: [0.0; 3],
            t0: 0.0,
            radius: 20.0,
            true_radius: 15.0,
            sigma0: 0.0,
            sigma_growth: 0.0,
            window: shared_types::domain::ALWAYS,
        };
        // Sitting in the middle of the circle, 50 m from every point: clear.
        assert!(is_clear(&l.samples, &[o]));
        o.radius = 55.0;
        assert!(!is_clear(&l.samples, &[o]));
        // Far away and moving away: clear.
        o.center0 = [-500.0, 0.0, 50.0];
        o.velocity = [-0.5, 0.0, 0.0];
        assert!(is_clear(&l.samples, &[o]));
    }
}
