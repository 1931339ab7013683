//! The world's limits a path must respect beside the obstacles: keep-out zones (polygons over
//! the whole water column) and the seafloor (a minimum altitude above the grid).
//!
//! Both enter the path cost as violations, like an obstacle's, so a path that breaks them is
//! blocked (never flown while a clear one exists) and the swarm is pushed out of them:
//!
//! * keep-out: per zone, the deepest intrusion of the sampled polyline into the zone grown by
//!   the safety margin and the chord-to-curve bound (`margin`), as `d / (d + 100 m)`. A chord
//!   whose ends are both outside is tested as a segment, so a zone corner between two samples
//!   is not missed;
//! * seafloor: the deepest sample below `max_depth − margin` (the floor less the mission's
//!   altitude and the safety margin), as `d / (d + 10 m)`; samples over no grid cell are
//!   unconstrained. The grid is sampled at the chord ends and mid-points.

use std::sync::Arc;

use shared_types::world::{KeepOut, Seafloor, World};

/// Intrusion (m) at which a keep-out zone's violation reaches ½.
const KEEP_OUT_SCALE_M: f64 = 100.0;
/// Depth below the limit (m) at which the seafloor's violation reaches ½.
const SEAFLOOR_SCALE_M: f64 = 10.0;

/// What of the world a path call must keep out of.
#[derive(Debug, Clone, Default)]
pub struct WorldLimits {
    pub keep_out: Vec<KeepOut>,
    pub seafloor: Option<Arc<Seafloor>>,
    /// Safety margin (m) kept from zones and added to the altitude.
    pub margin: f64,
}

impl WorldLimits {
    pub fn of(world: &World, margin: f64) -> WorldLimits {
        WorldLimits {
            keep_out: world.keep_out.clone(),
            seafloor: world.seafloor.clone(),
            margin,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.keep_out.is_empty() && self.seafloor.is_none()
    }

    /// The violation of the polyline through (x[k], y[k], z[k]) whose chords deviate from
    /// the curve by at most `chord_bound` (m); 0 when it keeps every limit.
    pub fn violation(&self, x: &[f64], y: &[f64], z: &[f64], chord_bound: f64) -> f64 {
        let n = x.len().min(y.len()).min(z.len());
        if n == 0 {
            return 0.0;
        }
        let mut v = 0.0;
        let margin = self.margin + chord_bound;
        if !self.keep_out.is_empty() {
            let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            for k in 0..n {
                lo = [lo[0].min(x[k]), lo[1].min(y[k])];
                hi = [hi[0].max(x[k]), hi[1].max(y[k])];
            }
            for zone in &self.keep_out {
                let b = zone.bbox;
                if hi[0] < b[0] - margin
                    || lo[0] > b[2] + margin
                    || hi[1] < b[1] - margin
                    || lo[1] > b[3] + margin
                {
                    continue;
                }
                let d = keep_out_intrusion(zone, &x[..n], &y[..n], margin);
                if d > 0.0 {
                    v += d / (d + KEEP_OUT_SCALE_M);
                }
            }
        }
        if let Some(floor) = &self.seafloor {
            let mut worst: f64 = 0.0;
            let mut probe = |px: f64, py: f64, pz: f64| {
                if let Some(max) = floor.max_depth(px, py) {
                    worst = worst.max(pz - (max - margin));
                }
            };
            for k in 0..n {
                probe(x[k], y[k], z[k]);
                if k + 1 < n {
                    probe(
                        0.5 * (x[k] + x[k + 1]),
                        0.5 * (y[k] + y[k + 1]),
                        0.5 * (z[k] + z[k + 1]),
                    );
                }
            }
            if worst > 0.0 {
                v += worst / (worst + SEAFLOOR_SCALE_M);
            }
        }
        v
    }
}

/// The deepest intrusion (m) of the polyline into `zone` grown by `margin`: at the samples,
/// and along every chord that comes near the zone (probed at sixteenths, and a chord that
/// crosses the boundary at least a metre past the margin, so a corner between two samples
/// is not missed).
fn keep_out_intrusion(zone: &KeepOut, x: &[f64], y: &[f64], margin: f64) -> f64 {
    let n = x.len();
    let mut worst: f64 = 0.0;
    for k in 0..n {
        worst = worst.max(zone.intrusion([x[k], y[k]], margin));
    }
    let b = zone.bbox;
    for k in 1..n {
        let (a, c) = ([x[k - 1], y[k - 1]], [x[k], y[k]]);
        if a[0].max(c[0]) < b[0] - margin
            || a[0].min(c[0]) > b[2] + margin
            || a[1].max(c[1]) < b[1] - margin
            || a[1].min(c[1]) > b[3] + margin
        {
            continue;
        }
        let d = zone
            .points
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let q = zone.points[(i + 1) % zone.points.len()];
                shared_types::world::segment_segment_2d(a, c, *p, q)
            })
            .fold(f64::INFINITY, f64::min);
        if d > margin {
            continue;
        }
        let mut deepest = margin - d;
        if d == 0.0 {
            deepest = deepest.max(margin + 1.0);
        }
        for j in 1..16 {
            let t = f64::from(j) / 16.0;
            let q = [a[0] + t * (c[0] - a[0]), a[1] + t * (c[1] - a[1])];
            deepest = deepest.max(zone.intrusion(q, margin));
        }
        worst = worst.max(deepest);
    }
    worst
}

/// The nearest approach (m) of the polyline to any zone's boundary, negative when a point
/// lies inside a zone by that much; `None` without zones. For reports and tests.
pub fn keep_out_clearance(zones: &[KeepOut], points: &[[f64; 2]]) -> Option<f64> {
    if zones.is_empty() {
        return None;
    }
    let mut best = f64::INFINITY;
    for z in zones {
        for w in points.windows(2) {
            let d = z
                .points
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    let b = z.points[(i + 1) % z.points.len()];
                    shared_types::world::segment_segment_2d(w[0], w[1], *a, b)
                })
                .fold(f64::INFINITY, f64::min);
            best = best.min(d);
        }
        for p in points {
            let d = z.boundary_distance(*p);
            best = best.min(if z.contains(*p) { -d } else { d });
        }
    }
    Some(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_at(x0: f64) -> KeepOut {
        KeepOut::new(
            "zone".into(),
            vec![
                [x0, -50.0],
                [x0 + 100.0, -50.0],
                [x0 + 100.0, 50.0],
                [x0, 50.0],
            ],
        )
    }

    #[test]
    fn a_line_through_a_zone_is_violating_and_one_around_it_is_not() {
        let limits = WorldLimits {
            keep_out: vec![square_at(400.0)],
            seafloor: None,
            margin: 10.0,
        };
        let xs: Vec<f64> = (0..=10).map(|k| 100.0 * f64::from(k)).collect();
        let through = limits.violation(&xs, &[0.0; 11], &[50.0; 11], 0.0);
        assert!(through > 0.0);
        // 40 m north of the zone's edge: clear of the 10 m margin.
        let around = limits.violation(&xs, &[90.0; 11], &[50.0; 11], 0.0);
        assert_eq!(around, 0.0);
        // 5 m north: inside the margin.
        assert!(limits.violation(&xs, &[55.0; 11], &[50.0; 11], 0.0) > 0.0);
        // Two samples either side of a thin zone, the chord between crossing it.
        let thin = WorldLimits {
            keep_out: vec![KeepOut::new(
                "thin".into(),
                vec![
                    [490.0, -500.0],
                    [510.0, -500.0],
                    [510.0, 500.0],
                    [490.0, 500.0],
                ],
            )],
            seafloor: None,
            margin: 0.0,
        };
        assert!(thin.violation(&[450.0, 550.0], &[0.0, 0.0], &[50.0, 50.0], 0.0) > 0.0);
        // Deeper is worse.
        let deep = limits.violation(&xs, &[0.0; 11], &[50.0; 11], 0.0);
        let shallow = limits.violation(&xs, &[45.0; 11], &[50.0; 11], 0.0);
        assert!(deep > shallow && shallow > 0.0);
    }

    #[test]
    fn the_seafloor_limit_is_the_altitude_and_the_margin_above_the_grid() {
        use shared_types::esri_grid::Grid;
        // A flat floor 100 m deep (elevation -100), altitude 5 m, margin 2 m: 93 m is the limit.
        let grid = Grid::parse(
            "ncols 2\nnrows 2\nxllcorner -1000\nyllcorner -1000\ncellsize 2000\n-100 -100\n-100 -100\n",
            "flat",
        )
        .unwrap();
        let limits = WorldLimits {
            keep_out: vec![],
            seafloor: Some(Arc::new(Seafloor {
                grid,
                min_altitude_m: 5.0,
                source: "flat".into(),
            })),
            margin: 2.0,
        };
        assert_eq!(
            limits.violation(&[0.0, 10.0], &[0.0, 0.0], &[92.9, 92.9], 0.0),
            0.0
        );
        assert!(limits.violation(&[0.0, 10.0], &[0.0, 0.0], &[93.5, 92.0], 0.0) > 0.0);
        // Outside the grid nothing is known, nothing constrained.
        assert_eq!(limits.violation(&[5000.0], &[0.0], &[500.0], 0.0), 0.0);
    }
}
