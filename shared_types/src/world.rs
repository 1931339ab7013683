//! The one world model every mission becomes, generated or imported: beside the waypoint
//! graph (in [`crate::scenario::Scenario`]), the charted obstacles, the keep-out zones, the
//! seafloor and the datum, all in the mission's local frame (metres east `x`, north `y`,
//! depth `z` positive down).
//!
//! The planners and the emulator read the same world: whatever the emulator can collide
//! with, the planners know about from the start (charted obstacles, zones, floor), and the
//! sonar refines what moves.

use std::sync::{Arc, OnceLock};

use serde::Serialize;

use crate::chart_index::ChartIndex;
use crate::esri_grid::Grid;
use crate::geo::Datum;
use crate::obstacle::ObstacleSpec;

/// Ids of charted obstacles start here, above every id the per-edge generator gives.
pub const WORLD_OBSTACLE_ID_BASE: u32 = 1 << 30;

/// A keep-out zone: a simple polygon in the local frame over the whole water column.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KeepOut {
    pub name: String,
    /// Vertices in order, not closed (the last connects back to the first).
    pub points: Vec<[f64; 2]>,
    /// [x_min, y_min, x_max, y_max].
    pub bbox: [f64; 4],
}

impl KeepOut {
    pub fn new(name: String, mut points: Vec<[f64; 2]>) -> KeepOut {
        if points.len() > 1 && points.first() == points.last() {
            points.pop();
        }
        let mut bbox = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in &points {
            bbox = [
                bbox[0].min(p[0]),
                bbox[1].min(p[1]),
                bbox[2].max(p[0]),
                bbox[3].max(p[1]),
            ];
        }
        KeepOut { name, points, bbox }
    }

    fn edges(&self) -> impl Iterator<Item = ([f64; 2], [f64; 2])> + '_ {
        let n = self.points.len();
        (0..n).map(move |i| (self.points[i], self.points[(i + 1) % n]))
    }

    /// Whether `p` lies inside (even-odd rule; a point on the boundary may go either way).
    pub fn contains(&self, p: [f64; 2]) -> bool {
        if p[0] < self.bbox[0] || p[0] > self.bbox[2] || p[1] < self.bbox[1] || p[1] > self.bbox[3]
        {
            return false;
        }
        let mut inside = false;
        for (a, b) in self.edges() {
            if (a[1] > p[1]) != (b[1] > p[1]) {
                let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                if p[0] < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Distance from `p` to the polygon's boundary.
    pub fn boundary_distance(&self, p: [f64; 2]) -> f64 {
        self.edges()
            .map(|(a, b)| point_segment_2d(p, a, b))
            .fold(f64::INFINITY, f64::min)
    }

    /// How far `p` is from being clear by `margin`: 0 when it lies outside and at least
    /// `margin` from the boundary, else the distance it would have to move (inside: its
    /// depth plus the margin).
    pub fn intrusion(&self, p: [f64; 2], margin: f64) -> f64 {
        let near = p[0] >= self.bbox[0] - margin
            && p[0] <= self.bbox[2] + margin
            && p[1] >= self.bbox[1] - margin
            && p[1] <= self.bbox[3] + margin;
        if !near {
            return 0.0;
        }
        let d = self.boundary_distance(p);
        if self.contains(p) {
            d + margin
        } else {
            (margin - d).max(0.0)
        }
    }

    /// Whether the segment a–b comes within `margin` of the zone (or enters it).
    pub fn near_segment(&self, a: [f64; 2], b: [f64; 2], margin: f64) -> bool {
        let lo = [a[0].min(b[0]) - margin, a[1].min(b[1]) - margin];
        let hi = [a[0].max(b[0]) + margin, a[1].max(b[1]) + margin];
        if hi[0] < self.bbox[0]
            || lo[0] > self.bbox[2]
            || hi[1] < self.bbox[1]
            || lo[1] > self.bbox[3]
        {
            return false;
        }
        if self.contains(a) || self.contains(b) {
            return true;
        }
        self.edges()
            .any(|(p, q)| segment_segment_2d(a, b, p, q) <= margin)
    }

    /// Whether the polygon is simple: at least three vertices, no two edges crossing (other
    /// than neighbours at their shared vertex), a non-zero area.
    pub fn is_simple(&self) -> bool {
        let n = self.points.len();
        if n < 3 {
            return false;
        }
        let area: f64 = self
            .edges()
            .map(|(a, b)| a[0] * b[1] - b[0] * a[1])
            .sum::<f64>()
            .abs();
        if area <= 0.0 {
            return false;
        }
        let e: Vec<_> = self.edges().collect();
        for i in 0..n {
            for j in i + 1..n {
                let neighbours = j == i + 1 || (i == 0 && j == n - 1);
                if !neighbours && segment_segment_2d(e[i].0, e[i].1, e[j].0, e[j].1) == 0.0 {
                    return false;
                }
            }
        }
        true
    }
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Distance from `p` to the segment a–b.
pub fn point_segment_2d(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let ab = sub(b, a);
    let len2 = ab[0] * ab[0] + ab[1] * ab[1];
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * ab[0]).hypot(p[1] - a[1] - t * ab[1])
}

/// Distance between the segments a–b and c–d (0 when they cross or touch).
pub fn segment_segment_2d(a: [f64; 2], b: [f64; 2], c: [f64; 2], d: [f64; 2]) -> f64 {
    let (d1, d2) = (cross(sub(b, a), sub(c, a)), cross(sub(b, a), sub(d, a)));
    let (d3, d4) = (cross(sub(d, c), sub(a, c)), cross(sub(d, c), sub(b, c)));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return 0.0;
    }
    point_segment_2d(a, c, d)
        .min(point_segment_2d(b, c, d))
        .min(point_segment_2d(c, a, b))
        .min(point_segment_2d(d, a, b))
}

/// The seafloor: elevation (m, negative below the surface, as GEBCO and NOAA grids store
/// it) on a grid in the local frame, and how far above it the vehicle must stay.
#[derive(Debug, Clone, PartialEq)]
pub struct Seafloor {
    pub grid: Grid,
    pub min_altitude_m: f64,
    /// The file it came from (for errors and reports).
    pub source: String,
}

impl Seafloor {
    /// Depth of the seafloor below the surface at (x, y); `None` where the grid says nothing
    /// (outside it, or NODATA).
    pub fn floor_depth(&self, x: f64, y: f64) -> Option<f64> {
        self.grid.sample(x, y).map(|e| -e)
    }

    /// The deepest the vehicle may be at (x, y): `min_altitude_m` above the floor.
    pub fn max_depth(&self, x: f64, y: f64) -> Option<f64> {
        self.floor_depth(x, y).map(|d| d - self.min_altitude_m)
    }
}

/// Everything a mission's world holds beside its waypoint graph.
#[derive(Debug, Clone, Default, Serialize)]
pub struct World {
    /// Geographic missions: the local frame's origin on WGS84.
    pub datum: Option<Datum>,
    /// Charted obstacles, as they are at t = 0; in the water for the whole mission.
    pub obstacles: Vec<ObstacleSpec>,
    pub keep_out: Vec<KeepOut>,
    #[serde(skip)]
    pub seafloor: Option<Arc<Seafloor>>,
    /// Whether each route edge also gets the paper's random obstacles (eq. 4–6) when the
    /// vehicle sets off along it.
    pub edge_obstacles: bool,
    /// The spatial index of `obstacles`, built on first use ([`World::chart_index`]).
    #[serde(skip)]
    pub(crate) chart_index: OnceLock<Arc<ChartIndex>>,
}

/// The index is derived from the obstacles: two worlds are equal when what they hold is.
impl PartialEq for World {
    fn eq(&self, o: &World) -> bool {
        self.datum == o.datum
            && self.obstacles == o.obstacles
            && self.keep_out == o.keep_out
            && self.seafloor == o.seafloor
            && self.edge_obstacles == o.edge_obstacles
    }
}

impl World {
    /// The paper's world: nothing charted, obstacles drawn per edge.
    pub fn generated() -> World {
        World {
            edge_obstacles: true,
            ..World::default()
        }
    }

    /// What of the chart is near a point or a segment, in time that follows what is near
    /// (built from `obstacles` on the first call; `obstacles` must not change after it).
    pub fn chart_index(&self) -> &ChartIndex {
        self.chart_index
            .get_or_init(|| Arc::new(ChartIndex::new(&self.obstacles)))
    }

    /// The paper's generated world (nothing charted): left out of `scenario --json`.
    pub fn is_plain(&self) -> bool {
        self.datum.is_none()
            && self.obstacles.is_empty()
            && self.keep_out.is_empty()
            && self.seafloor.is_none()
            && self.edge_obstacles
    }

    /// Whether the straight segment a–b cannot be a route edge: it crosses a keep-out zone
    /// (within `margin`), or passes over ground where the floor leaves no room for the vehicle
    /// (shallower than its altitude), so no path near it can be flown.
    pub fn blocks_segment(&self, a: [f64; 3], b: [f64; 3], margin: f64) -> bool {
        if self.keep_out_blocks(a, b, margin).is_some() {
            return true;
        }
        let Some(floor) = &self.seafloor else {
            return false;
        };
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        let step = 0.5 * floor.grid.dx.min(floor.grid.dy);
        let n = ((len / step).ceil() as usize).clamp(1, 100_000);
        (0..=n).any(|k| {
            let t = k as f64 / n as f64;
            floor
                .max_depth(a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]))
                .is_some_and(|d| d < 0.0)
        })
    }

    /// How far the straight segment a–b (positions with depth) breaks the world's limits:
    /// whether it crosses a keep-out zone (within `margin`), for the route planner's edges.
    pub fn keep_out_blocks(&self, a: [f64; 3], b: [f64; 3], margin: f64) -> Option<&KeepOut> {
        self.keep_out
            .iter()
            .find(|k| k.near_segment([a[0], a[1]], [b[0], b[1]], margin))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> KeepOut {
        KeepOut::new(
            "sq".into(),
            vec![
                [0.0, 0.0],
                [10.0, 0.0],
                [10.0, 10.0],
                [0.0, 10.0],
                [0.0, 0.0],
            ],
        )
    }

    #[test]
    fn a_square_contains_its_inside_and_measures_its_boundary() {
        let k = square();
        assert_eq!(k.points.len(), 4, "the closing vertex is dropped");
        assert!(k.contains([5.0, 5.0]) && k.contains([0.5, 9.5]));
        assert!(!k.contains([-0.5, 5.0]) && !k.contains([5.0, 10.5]) && !k.contains([11.0, 11.0]));
        assert_eq!(k.boundary_distance([5.0, 2.0]), 2.0);
        assert_eq!(k.boundary_distance([13.0, 14.0]), 5.0);
        assert_eq!(k.intrusion([5.0, 2.0], 3.0), 5.0);
        assert_eq!(k.intrusion([12.0, 5.0], 3.0), 1.0);
        assert_eq!(k.intrusion([14.0, 5.0], 3.0), 0.0);
        assert!(k.is_simple());
    }

    #[test]
    fn segments_are_blocked_when_they_cross_or_pass_within_the_margin() {
        let k = square();
        assert!(
            k.near_segment([-5.0, 5.0], [15.0, 5.0], 0.0),
            "straight through"
        );
        assert!(
            k.near_segment([5.0, 5.0], [50.0, 50.0], 0.0),
            "starts inside"
        );
        assert!(
            !k.near_segment([-5.0, 12.0], [15.0, 12.0], 1.0),
            "2 m above"
        );
        assert!(k.near_segment([-5.0, 12.0], [15.0, 12.0], 2.5));
        // A concave zone: a U whose notch the segment passes through untouched.
        let u = KeepOut::new(
            "u".into(),
            vec![
                [0.0, 0.0],
                [30.0, 0.0],
                [30.0, 30.0],
                [20.0, 30.0],
                [20.0, 10.0],
                [10.0, 10.0],
                [10.0, 30.0],
                [0.0, 30.0],
            ],
        );
        assert!(u.is_simple());
        assert!(!u.contains([15.0, 20.0]));
        assert!(!u.near_segment([15.0, 12.0], [15.0, 40.0], 1.0));
        assert!(u.near_segment([5.0, 20.0], [25.0, 20.0], 0.0));
    }

    #[test]
    fn self_crossing_and_degenerate_rings_are_not_simple() {
        let bow = KeepOut::new(
            "bow".into(),
            vec![[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]],
        );
        assert!(!bow.is_simple());
        let line = KeepOut::new("line".into(), vec![[0.0, 0.0], [5.0, 0.0], [10.0, 0.0]]);
        assert!(!line.is_simple());
        let two = KeepOut::new("two".into(), vec![[0.0, 0.0], [5.0, 0.0]]);
        assert!(!two.is_simple());
    }
}
