//! A spatial index of a chart's obstacles, so that "what is near this point, this segment"
//! costs what lies near it, not what the chart holds (a survey chart may list 10 000
//! wrecks, rocks and buoys, nearly all of them far from any one edge).
//!
//! Fixed obstacles (static and uncertain) sit in an R*-tree ([`rstar`]) by their centre's
//! horizontal position; a query widens its box by the largest radius bound, so callers get a
//! superset and apply their own exact test. Moving obstacles drift over the mission, so they
//! are listed apart and every query returns them all.

use rstar::primitives::GeomWithData;
use rstar::{AABB, RTree};

use crate::obstacle::{ObstacleKind, ObstacleSpec};

type Entry = GeomWithData<[f64; 2], u32>;

#[derive(Debug, Clone)]
pub struct ChartIndex {
    fixed: RTree<Entry>,
    /// The largest radius bound of a fixed obstacle.
    max_bound: f64,
    /// Indices of the moving obstacles.
    moving: Vec<u32>,
}

impl ChartIndex {
    pub fn new(obstacles: &[ObstacleSpec]) -> ChartIndex {
        let mut fixed = Vec::new();
        let mut moving = Vec::new();
        let mut max_bound: f64 = 0.0;
        for (i, o) in obstacles.iter().enumerate() {
            if o.kind == ObstacleKind::Moving {
                moving.push(i as u32);
            } else {
                max_bound = max_bound.max(o.radius_bound);
                fixed.push(GeomWithData::new([o.center[0], o.center[1]], i as u32));
            }
        }
        ChartIndex {
            fixed: RTree::bulk_load(fixed),
            max_bound,
            moving,
        }
    }

    /// Indices (into the list the index was built from), ascending, of every fixed obstacle
    /// whose bounding sphere may come within `reach` of the box spanned by `points`
    /// horizontally, and of every moving one.
    pub fn near_box(&self, points: &[[f64; 3]], reach: f64) -> Vec<usize> {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let pad = reach + self.max_bound;
        let mut out: Vec<usize> = self.moving.iter().map(|&i| i as usize).collect();
        if lo[0].is_finite() && pad.is_finite() {
            let env = AABB::from_corners([lo[0] - pad, lo[1] - pad], [hi[0] + pad, hi[1] + pad]);
            out.extend(self.fixed.locate_in_envelope(&env).map(|e| e.data as usize));
        } else if lo[0].is_finite() {
            out.extend(self.fixed.iter().map(|e| e.data as usize));
        }
        out.sort_unstable();
        out
    }

    /// Fixed obstacles whose bounding sphere may come within `reach` of `p` (a superset),
    /// and every moving one; ascending.
    pub fn near_point(&self, p: [f64; 3], reach: f64) -> Vec<usize> {
        self.near_box(&[p], reach)
    }

    pub fn len(&self) -> usize {
        self.fixed.size() + self.moving.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obstacle(kind: ObstacleKind, x: f64, y: f64, r: f64) -> ObstacleSpec {
        ObstacleSpec {
            id: 0,
            kind,
            center: [x, y, 30.0],
            radius: r,
            radius_bound: r,
            radius_sigma: 0.0,
            velocity: [0.0; 3],
        }
    }

    #[test]
    fn queries_return_every_obstacle_that_can_be_near_and_the_moving_ones() {
        // A 100 x 100 lattice of fixed obstacles 100 m apart, radii 5..=54 m, two moving.
        let mut list: Vec<ObstacleSpec> = (0..10_000)
            .map(|i| {
                let (x, y) = ((i % 100) as f64 * 100.0, (i / 100) as f64 * 100.0);
                obstacle(ObstacleKind::Static, x, y, 5.0 + (i % 50) as f64)
            })
            .collect();
        list.push(obstacle(ObstacleKind::Moving, 50_000.0, 0.0, 10.0));
        list.push(obstacle(ObstacleKind::Moving, -50_000.0, 0.0, 10.0));
        let index = ChartIndex::new(&list);
        assert_eq!(index.len(), 10_002);
        let mut rng = crate::rng::stream(3, crate::rng::Stream::Bench, &[]);
        use rand::RngExt;
        for _ in 0..200 {
            let a = [
                rng.random_range(-500.0..10_500.0),
                rng.random_range(-500.0..10_500.0),
                0.0,
            ];
            let b = [
                a[0] + rng.random_range(-800.0..800.0),
                a[1] + rng.random_range(-800.0..800.0),
                0.0,
            ];
            let reach = rng.random_range(0.0..300.0);
            let got = index.near_box(&[a, b], reach);
            // By definition: every fixed obstacle whose sphere reaches the widened box.
            let want: Vec<usize> = (0..list.len())
                .filter(|&i| {
                    let o = &list[i];
                    if o.kind == ObstacleKind::Moving {
                        return true;
                    }
                    let gap = |k: usize| {
                        let (lo, hi) = (a[k].min(b[k]), a[k].max(b[k]));
                        (lo - o.center[k]).max(o.center[k] - hi).max(0.0)
                    };
                    gap(0).max(gap(1)) <= reach + o.radius_bound
                })
                .collect();
            for i in &want {
                assert!(got.binary_search(i).is_ok(), "obstacle {i} missed");
            }
            // A superset, but not the whole chart.
            assert!(got.len() < list.len() / 4, "{} returned", got.len());
            assert!(got.windows(2).all(|w| w[0] < w[1]), "ascending, once each");
        }
        assert_eq!(
            index.near_point([-1e6, -1e6, 0.0], 10.0),
            vec![10_000, 10_001]
        );
    }
}
