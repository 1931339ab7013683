//! Obstacle specifications per route edge (paper eq. 4–6).
//!
//! An edge's obstacles are a deterministic function of (mission seed, edge): the planners
//! read them as the a-priori map, the emulator instantiates them as ground truth when the
//! vehicle sets off along the edge and then evolves them with its own ocean randomness.

use rand::RngExt;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::mission::{Field, ObstacleConfig};
use crate::rng::{Stream, stream};

/// The three kinds of the paper (§2.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, PartialOrd, Ord, Hash)]
#[serde(rename_all = "snake_case")]
pub enum ObstacleKind {
    /// eq. 4: fixed position and radius.
    Static,
    /// eq. 5: fixed position, radius redrawn every step within a known bound.
    Uncertain,
    /// eq. 6: drifts with the current, radius follows the B1/B2/B3 recursion.
    Moving,
}

impl ObstacleKind {
    pub fn code(self) -> u8 {
        match self {
            ObstacleKind::Static => 0,
            ObstacleKind::Uncertain => 1,
            ObstacleKind::Moving => 2,
        }
    }
    pub fn from_code(code: u8) -> Option<ObstacleKind> {
        match code {
            0 => Some(ObstacleKind::Static),
            1 => Some(ObstacleKind::Uncertain),
            2 => Some(ObstacleKind::Moving),
            _ => None,
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            ObstacleKind::Static => "static",
            ObstacleKind::Uncertain => "uncertain",
            ObstacleKind::Moving => "moving",
        }
    }
}

/// One obstacle as the scenario defines it, at the moment its edge becomes active (t = 0).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ObstacleSpec {
    pub id: u32,
    pub kind: ObstacleKind,
    pub center: [f64; 3],
    /// Nominal radius Θ_r.
    pub radius: f64,
    /// Largest radius the obstacle can take (uncertain and moving: r + kσ_u; static: r).
    pub radius_bound: f64,
    /// σ of the radius draw (uncertain, eq. 5) or of the recursion noise (moving, eq. 6).
    pub radius_sigma: f64,
    /// Expected drift velocity (moving: the mean current; others: zero).
    pub velocity: [f64; 3],
}

/// Stable obstacle id from the undirected edge and the index on it: below
/// [`crate::world::WORLD_OBSTACLE_ID_BASE`] for every pair of waypoint ids within
/// [`crate::limits::MAX_WAYPOINTS`] (1024² · 32 = 2²⁵), ordered as the pair (lo, hi).
pub fn obstacle_id(a: u32, b: u32, k: u32) -> u32 {
    let (lo, hi) = (a.min(b), a.max(b));
    ((lo * crate::limits::MAX_WAYPOINTS as u32 + hi) << 5) | (k & 31)
}

/// Generate the obstacles of the undirected edge {a, b}; `waypoints[i]` is waypoint i + 1.
///
/// eq. 4 places each obstacle about the segment: a point at a uniform fraction along it plus
/// a Gaussian offset with variance σ² = Θ_r (the paper's "σ² ≈ Θ_r"). Obstacles that would
/// swallow a waypoint — any waypoint, since obstacles of every edge flown stay in the water —
/// (closer than radius_bound + endpoint_clearance_m) are redrawn, and after 64 failed draws
/// left out, so that every waypoint can be reached and left.
pub fn generate_edge_obstacles(
    seed: u64,
    a: u32,
    b: u32,
    waypoints: &[[f64; 3]],
    cfg: &ObstacleConfig,
    field: &Field,
    current_mean: [f64; 3],
) -> Vec<ObstacleSpec> {
    let (Some(&pa), Some(&pb)) = (
        a.checked_sub(1).and_then(|i| waypoints.get(i as usize)),
        b.checked_sub(1).and_then(|i| waypoints.get(i as usize)),
    ) else {
        return Vec::new();
    };
    // Orient by id so both travel directions see the same obstacles.
    let (lo, hi, plo, phi) = if a <= b {
        (a, b, pa, pb)
    } else {
        (b, a, pb, pa)
    };
    let mut rng = stream(seed, Stream::EdgeObstacles, &[u64::from(lo), u64::from(hi)]);
    let kinds = std::iter::repeat_n(ObstacleKind::Static, cfg.static_per_edge as usize)
        .chain(std::iter::repeat_n(
            ObstacleKind::Uncertain,
            cfg.uncertain_per_edge as usize,
        ))
        .chain(std::iter::repeat_n(
            ObstacleKind::Moving,
            cfg.moving_per_edge as usize,
        ));
    let d = [phi[0] - plo[0], phi[1] - plo[1], phi[2] - plo[2]];
    let mut out = Vec::new();
    for (k, kind) in kinds.enumerate() {
        let radius = if cfg.radius_max_m > cfg.radius_min_m {
            rng.random_range(cfg.radius_min_m..cfg.radius_max_m)
        } else {
            cfg.radius_min_m
        };
        let (radius_sigma, radius_bound) = match kind {
            ObstacleKind::Static => (0.0, radius),
            ObstacleKind::Uncertain => (
                cfg.uncertain_radius_sigma_m,
                radius + cfg.bound_sigmas * cfg.uncertain_radius_sigma_m,
            ),
            // The recursion of eq. 6 wanders; the emulator keeps it within the same a-priori
            // bound as an uncertain obstacle's.
            ObstacleKind::Moving => (
                cfg.moving_radius_sigma_m,
                radius + cfg.bound_sigmas * cfg.uncertain_radius_sigma_m,
            ),
        };
        // σ² = Θ_r (eq. 4). Normal::new only fails for a non-finite σ, which the radius range
        // (validated positive and finite) excludes; fall back to no offset all the same.
        let offset = Normal::new(0.0, radius.sqrt()).ok();
        let mut placed = None;
        for _ in 0..64 {
            let u: f64 = rng.random();
            let mut c = [plo[0] + u * d[0], plo[1] + u * d[1], plo[2] + u * d[2]];
            if let Some(n) = &offset {
                for x in &mut c {
                    *x += n.sample(&mut rng);
                }
            }
            c[0] = c[0].clamp(field.x_min_m, field.x_min_m + field.x_m);
            c[1] = c[1].clamp(field.y_min_m, field.y_min_m + field.y_m);
            c[2] = c[2].clamp(0.0, field.depth_m);
            let clear = radius_bound + cfg.endpoint_clearance_m;
            if waypoints.iter().all(|w| dist(c, *w) >= clear) {
                placed = Some(c);
                break;
            }
        }
        let Some(center) = placed else { continue };
        out.push(ObstacleSpec {
            id: obstacle_id(lo, hi, k as u32),
            kind,
            center,
            radius,
            radius_bound,
            radius_sigma,
            velocity: if kind == ObstacleKind::Moving {
                current_mean
            } else {
                [0.0; 3]
            },
        });
    }
    out
}

/// σ growth per √s of a moving obstacle's position (see [`crate::domain::ObstacleEstimate`]).
///
/// How many σ of position uncertainty the planner adds to a moving obstacle's radius.
pub const PREDICTION_SIGMAS: f64 = 3.0;

/// The emulator moves a suspended obstacle by (V_c,mean + n)·dt each step with n ~ N(0, σ_c²)
/// per axis, so after time T its displacement from the mean drift has variance
/// σ_c²·dt·T per axis: σ(T) = σ_c·√dt·√T.
pub fn drift_sigma_growth(current_sigma_mps: f64, dt_s: f64) -> f64 {
    current_sigma_mps * dt_s.sqrt()
}

pub fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
