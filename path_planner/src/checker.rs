//! Checks of a finished path, independent of the optimiser's own sampling.
//!
//! * [`dense_check`]: samples the B-spline itself every ≤ 0.5 m of arc length and measures
//!   the clearance to every obstacle's modelled state at the time the vehicle is there
//!   (static: its radius; uncertain: its bound; moving: the predicted centre, its radius).
//!   No safety margin, no uncertainty inflation: this is the collision test of record for
//!   tests and benchmarks.
//! * [`dense_check_plan`]: the same for a whole plan, its loiter (if it holds) included.
//! * [`still_valid`]: the microsecond check the stack runs on every new obstacle snapshot,
//!   on the published samples of the remaining part of an active path.

use shared_types::motion::ground_speed;

use shared_types::domain::PathPlan;

use crate::bspline::{BSpline, P3};
use crate::model::{PlannedObstacle, SIGMA_FACTOR, dist, norm, sub};

/// Result of the dense check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DenseCheck {
    pub collision_free: bool,
    /// Smallest distance from the curve to an obstacle surface (negative inside).
    pub min_clearance_m: f64,
    pub worst_obstacle: Option<u32>,
    pub samples: usize,
}

/// Dense independent collision check of `curve` flown from `depart` at `speed` through the
/// water in the mean `current`.
pub fn dense_check(
    curve: &BSpline,
    depart: f64,
    speed: f64,
    current: P3,
    obstacles: &[PlannedObstacle],
) -> DenseCheck {
    // The largest coarse step bounds the parametric speed; refine so that no step exceeds
    // 0.25 m (well inside the ≤ 1 m the check promises).
    let coarse = 200 * curve.spans();
    let mut prev = curve.eval(0.0).0;
    let mut max_step: f64 = 0.0;
    for k in 1..=coarse {
        let p = curve.eval(k as f64 / coarse as f64).0;
        max_step = max_step.max(norm(sub(p, prev)));
        prev = p;
    }
    let n = ((max_step * coarse as f64 / 0.25).ceil() as usize).max(coarse);
    let mut min_clear = f64::INFINITY;
    let mut worst = None;
    let mut flight = 0.0;
    let mut prev = curve.eval(0.0).0;
    for k in 0..=n {
        let p = curve.eval(k as f64 / n as f64).0;
        let d = sub(p, prev);
        let l = norm(d);
        if l > 0.0 {
            flight += l / ground_speed(speed, current, [d[0] / l, d[1] / l, d[2] / l]);
        }
        prev = p;
        let t = depart + flight;
        for o in obstacles {
            let c = o.distance_to_point(p, t) - o.true_radius;
            if c < min_clear {
                min_clear = c;
                worst = Some(o.id);
            }
        }
    }
    DenseCheck {
        collision_free: min_clear > 0.0,
        min_clearance_m: min_clear,
        worst_obstacle: worst,
        samples: n + 1,
    }
}

/// [`dense_check`] of a plan's curve (leaving after the hold) and of its loiter samples,
/// each chord walked in steps ≤ 0.25 m at linearly interpolated times.
pub fn dense_check_plan(
    plan: &PathPlan,
    curve: &BSpline,
    speed: f64,
    current: P3,
    obstacles: &[PlannedObstacle],
) -> DenseCheck {
    let leave = plan.depart_time_s + plan.hold_s;
    let mut check = dense_check(curve, leave, speed, current, obstacles);
    let loiter = plan.loiter_samples();
    if loiter.is_empty() {
        return check;
    }
    for w in loiter.windows(2) {
        let ((t0, a), (t1, b)) = (w[0], w[1]);
        let steps = ((dist(a, b) / 0.25).ceil() as usize).max(1);
        for k in 0..=steps {
            let f = k as f64 / steps as f64;
            let p = [
                a[0] + f * (b[0] - a[0]),
                a[1] + f * (b[1] - a[1]),
                a[2] + f * (b[2] - a[2]),
            ];
            let t = t0 + f * (t1 - t0);
            for o in obstacles {
                let c = o.distance_to_point(p, t) - o.true_radius;
                if c < check.min_clearance_m {
                    check.min_clearance_m = c;
                    check.worst_obstacle = Some(o.id);
                }
            }
        }
        check.samples += steps + 1;
    }
    check.collision_free = check.min_clearance_m > 0.0;
    check
}

/// Outcome of re-validating an active path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Validity {
    Valid,
    /// The path comes too close to `obstacle` at sim time `at_s`.
    Conflict {
        obstacle: u32,
        at_s: f64,
    },
}

/// Re-validate the part of a path still ahead (samples from `now` on) against obstacles.
///
/// An obstacle conflicts when the path passes closer than its radius + half the planner's
/// safety margin + 3σ of its predicted position. The half margin is hysteresis: a plan made
/// with the full margin is not re-planned for changes smaller than half of it.
pub fn still_valid(
    samples: &[(f64, P3)],
    now: f64,
    obstacles: &[PlannedObstacle],
    safety_margin: f64,
) -> Validity {
    let ahead = ahead_of(samples, now);
    if ahead.len() < 2 {
        return Validity::Valid;
    }
    // Bounding boxes of what is ahead: of each block of segments, and of all of it.
    let segments = ahead.len() - 1;
    let blocks: Vec<(P3, P3)> = (0..segments.div_ceil(CHECK_BLOCK))
        .map(|k| bounds(&ahead[k * CHECK_BLOCK..=((k + 1) * CHECK_BLOCK).min(segments)]))
        .collect();
    let (lo, hi) = bounds(ahead);
    let t_end = ahead[ahead.len() - 1].0;
    let apart = |(lo, hi): (P3, P3), zone_lo: P3, zone_hi: P3| {
        (0..3).any(|k| hi[k] < zone_lo[k] || lo[k] > zone_hi[k])
    };
    for o in obstacles {
        // Where the centre can be while the path ahead is flown (it moves linearly, so
        // between its two ends), widened by the largest radius and a slack far above
        // rounding: a segment outside this box is farther than any radius it is tested
        // with, and skipping it cannot change the verdict.
        let r_max = radius(o, t_end, safety_margin);
        let (ca, cb) = (o.center_at(now), o.center_at(t_end));
        let reach = r_max * (1.0 + 1e-9) + 1e-9;
        let zone_lo: P3 = std::array::from_fn(|a| ca[a].min(cb[a]) - reach);
        let zone_hi: P3 = std::array::from_fn(|a| ca[a].max(cb[a]) + reach);
        if apart((lo, hi), zone_lo, zone_hi) {
            continue;
        }
        for (k, block) in blocks.iter().enumerate() {
            if apart(*block, zone_lo, zone_hi) {
                continue;
            }
            let last = ((k + 1) * CHECK_BLOCK).min(segments);
            for w in ahead[k * CHECK_BLOCK..=last].windows(2) {
                let ((t0, a), (t1, b)) = (w[0], w[1]);
                if apart(bounds(w), zone_lo, zone_hi) {
                    continue;
                }
                let tm = 0.5 * (t0.max(now) + t1);
                let r = radius(o, t1, safety_margin);
                let d = o.distance_to_segment(tm, a, b);
                if d < r {
                    return Validity::Conflict {
                        obstacle: o.id,
                        at_s: tm,
                    };
                }
            }
        }
    }
    Validity::Valid
}

/// Segments per block of a path ahead whose box [`still_valid`] tests before theirs.
const CHECK_BLOCK: usize = 16;

/// The bounding box of timed points.
fn bounds(points: &[(f64, P3)]) -> (P3, P3) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for (_, p) in points {
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    (lo, hi)
}

/// How deep the part of a path ahead of `now` reaches into the obstacles' planning spheres
/// (radius + safety margin + 3σ of the predicted position), in the optimiser's measure: per
/// obstacle its deepest relative penetration 1 − d/R, summed; 0 when clear of every one.
pub fn penetration_ahead(samples: &[(f64, P3)], now: f64, obstacles: &[PlannedObstacle]) -> f64 {
    let ahead = ahead_of(samples, now);
    let deepest = |o: &PlannedObstacle| {
        ahead.windows(2).fold(0.0_f64, |worst, w| {
            let ((t0, a), (t1, b)) = (w[0], w[1]);
            let d = o.distance_to_segment(0.5 * (t0.max(now) + t1), a, b);
            worst.max(1.0 - d / o.radius_at(t1))
        })
    };
    obstacles.iter().map(deepest).sum()
}

/// The samples still ahead at `now`, from the one just before it.
fn ahead_of(samples: &[(f64, P3)], now: f64) -> &[(f64, P3)] {
    let first = samples
        .iter()
        .position(|(t, _)| *t >= now)
        .map_or(samples.len(), |i| i.saturating_sub(1));
    &samples[first..]
}

fn radius(o: &PlannedObstacle, t: f64, margin: f64) -> f64 {
    let dt = (t - o.t0).max(0.0);
    let var = o.sigma0 * o.sigma0 + o.sigma_growth * o.sigma_growth * dt;
    o.true_radius + 0.5 * margin + SIGMA_FACTOR * var.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use shared_types::obstacle::ObstacleKind;
    use shared_types::rng::Rng as ChaCha8Rng;

    /// The definition: every segment against every obstacle, no box of any kind.
    fn still_valid_plain(
        samples: &[(f64, P3)],
        now: f64,
        obstacles: &[PlannedObstacle],
        margin: f64,
    ) -> Validity {
        let ahead = ahead_of(samples, now);
        if ahead.len() < 2 {
            return Validity::Valid;
        }
        for o in obstacles {
            for w in ahead.windows(2) {
                let ((t0, a), (t1, b)) = (w[0], w[1]);
                let tm = 0.5 * (t0.max(now) + t1);
                let d = o.distance_to_segment(tm, a, b);
                if d < radius(o, t1, margin) {
                    return Validity::Conflict {
                        obstacle: o.id,
                        at_s: tm,
                    };
                }
            }
        }
        Validity::Valid
    }

    fn charted(id: u32, center0: P3, radius: f64) -> PlannedObstacle {
        PlannedObstacle {
            id,
            kind: ObstacleKind::Static,
            center0,
            velocity: [0.0; 3],
            t0: 0.0,
            radius,
            true_radius: radius - 10.0,
            sigma0: 0.0,
            sigma_growth: 0.0,
            window: shared_types::domain::ALWAYS,
        }
    }

    #[test]
    fn penetration_ahead_is_the_deepest_reach_into_each_sphere_summed() {
        // Along x at 30 m depth, 2 m/s, a sample every 20 m from x = -500 to 500.
        let samples: Vec<(f64, P3)> = (0..=50)
            .map(|i| (10.0 * i as f64, [-500.0 + 20.0 * i as f64, 0.0, 30.0]))
            .collect();
        let obstacles = [
            charted(1, [0.0, 60.0, 30.0], 100.0), // passes 60 m from the centre: 0.4
            charted(2, [0.0, -150.0, 30.0], 100.0), // 150 m: clear
            charted(3, [200.0, 80.0, 30.0], 100.0), // 80 m: 0.2
        ];
        let p = penetration_ahead(&samples, 0.0, &obstacles);
        assert!((p - 0.6).abs() < 1e-9, "{p}");
        // From t = 400 s (x = 300 m) only the path from x = 280 m is ahead: 113 m from the
        // third obstacle, past the others.
        assert_eq!(penetration_ahead(&samples, 400.0, &obstacles), 0.0);
        // A moving obstacle is met where it is while the vehicle passes: it crosses the
        // track at x = 0 at t = 250 s, as the vehicle does, at 1 m/s. Each 10 s segment
        // sees it at the segment's middle time, 5 m off the track: 1 - 5/50. Standing
        // where it started, 250 m off, it would be clear.
        let mut moving = charted(4, [0.0, 250.0, 30.0], 50.0);
        moving.kind = ObstacleKind::Moving;
        moving.velocity = [0.0, -1.0, 0.0];
        let p = penetration_ahead(&samples, 0.0, &[moving]);
        assert!((p - 0.9).abs() < 1e-9, "{p}");
    }

    #[test]
    fn the_boxes_never_change_the_verdict() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (mut conflicts, mut valid) = (0, 0);
        for case in 0..3000 {
            // A wandering path of 20..200 samples, 2 s apart, ≈ 2 m/s.
            let n = rng.random_range(20..200);
            let mut p = [
                rng.random_range(-500.0..500.0),
                rng.random_range(-500.0..500.0),
                30.0,
            ];
            let mut heading: f64 = rng.random_range(0.0..6.3);
            let samples: Vec<(f64, P3)> = (0..n)
                .map(|i| {
                    heading += rng.random_range(-0.3..0.3);
                    p = [p[0] + 4.0 * heading.cos(), p[1] + 4.0 * heading.sin(), p[2]];
                    (2.0 * i as f64, p)
                })
                .collect();
            let obstacles: Vec<PlannedObstacle> = (0..rng.random_range(1..12))
                .map(|k| {
                    let moving = rng.random_bool(0.4);
                    PlannedObstacle {
                        id: k,
                        kind: if moving {
                            ObstacleKind::Moving
                        } else {
                            ObstacleKind::Uncertain
                        },
                        center0: [
                            rng.random_range(-700.0..700.0),
                            rng.random_range(-700.0..700.0),
                            rng.random_range(20.0..40.0),
                        ],
                        velocity: if moving {
                            [
                                rng.random_range(-1.0..1.0),
                                rng.random_range(-1.0..1.0),
                                0.0,
                            ]
                        } else {
                            [0.0; 3]
                        },
                        t0: rng.random_range(0.0..100.0),
                        radius: 0.0,
                        true_radius: rng.random_range(5.0..80.0),
                        sigma0: rng.random_range(0.0..10.0),
                        sigma_growth: rng.random_range(0.0..0.5),
                        window: shared_types::domain::ALWAYS,
                    }
                })
                // Every third a stretch of a vehicle's plan: there for a while from its t0.
                .map(|o| match o.id % 3 {
                    1 => PlannedObstacle {
                        window: [o.t0, o.t0 + 120.0 + 20.0 * f64::from(o.id)],
                        ..o
                    },
                    _ => o,
                })
                .collect();
            let now = rng.random_range(0.0..(2.0 * n as f64));
            let got = still_valid(&samples, now, &obstacles, 10.0);
            assert_eq!(
                got,
                still_valid_plain(&samples, now, &obstacles, 10.0),
                "case {case}"
            );
            match got {
                Validity::Valid => valid += 1,
                Validity::Conflict { .. } => conflicts += 1,
            }
        }
        // Both outcomes are exercised, often.
        assert!(
            conflicts > 300 && valid > 300,
            "{conflicts} conflicts, {valid} valid"
        );
    }
}
