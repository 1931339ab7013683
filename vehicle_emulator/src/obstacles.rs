//! Ground-truth obstacles (paper eq. 4–6), alive inside the emulator only.
//!
//! * Static (eq. 4): fixed.
//! * Uncertain static (eq. 5): each step the radius is redrawn, independently of its previous
//!   value, from N(r, σ²) truncated to the bound r ± kσ.
//! * Moving uncertain (eq. 6): Θ_p(t) = Θ_p(t−1) ± U(Θ_p0, σ): the centre drifts with the mean
//!   current plus its own random walk, Θ_p(t) = Θ_p(t−1) + (V̄_c + n)·dt with n ~ N(0, σ_c²)
//!   per horizontal axis — one noise term, so its spread about the mean drift grows as
//!   σ_c√dt·√t, exactly what the planner predicts (`shared_types::obstacle::drift_sigma_growth`).
//!   (Adding the vehicle's current sample V_c = V̄_c + n' on top, as an earlier version did,
//!   made the true spread √2 times the predicted one.) The radius follows
//!   the recursion Θ_r(t) = B1 Θ_r(t−1) + B2 N(0, σ) + B3 with the state (r, ρ, β):
//!   r ← r + U·ρ, ρ ← ρ + N(0, σ), β ← β + N(0, σ) + U, where U = U_R^C(t). ρ is a radius
//!   rate, β an accumulated uncertainty. The radius is kept in [0.8 r0, bound] (the a-priori
//!   bound the planner plans against); at a limit ρ is reset to 0.

use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use shared_types::obstacle::{ObstacleKind, ObstacleSpec};
use shared_types::rng::Rng;

use crate::P3;
use crate::ocean::CurrentSample;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrueObstacle {
    pub spec: ObstacleSpec,
    pub center: P3,
    pub radius: f64,
    /// eq. 6 state (r, ρ, β) of a moving obstacle.
    pub state: [f64; 3],
}

fn normal(rng: &mut Rng, sigma: f64) -> f64 {
    // σ comes from validated, finite, non-negative configuration.
    Normal::new(0.0, sigma).map_or(0.0, |n| n.sample(rng))
}

/// One step of the eq. 6 radius recursion (unclamped), exposed for the statistics tests.
pub fn radius_recursion(state: [f64; 3], u: f64, sigma: f64, rng: &mut Rng) -> [f64; 3] {
    let [r, rho, beta] = state;
    [
        r + u * rho,
        rho + normal(rng, sigma),
        beta + normal(rng, sigma) + u,
    ]
}

/// One eq. 5 draw: N(r, σ²) truncated to r ± kσ.
pub fn uncertain_radius(r: f64, sigma: f64, k: f64, rng: &mut Rng) -> f64 {
    (r + normal(rng, sigma))
        .clamp(r - k * sigma, r + k * sigma)
        .max(0.0)
}

impl TrueObstacle {
    pub fn spawn(spec: ObstacleSpec) -> TrueObstacle {
        TrueObstacle {
            center: spec.center,
            radius: spec.radius,
            state: [spec.radius, 0.0, 0.0],
            spec,
        }
    }

    /// Advance by `dt` in the current `c`; `drift_sigma` is σ_c, `bound_sigmas` the k of eq. 5.
    pub fn step(
        &mut self,
        c: &CurrentSample,
        dt: f64,
        drift_sigma: f64,
        bound_sigmas: f64,
        rng: &mut Rng,
    ) {
        match self.spec.kind {
            ObstacleKind::Static => {}
            ObstacleKind::Uncertain => {
                self.radius =
                    uncertain_radius(self.spec.radius, self.spec.radius_sigma, bound_sigmas, rng);
            }
            ObstacleKind::Moving => {
                let nx = normal(rng, drift_sigma);
                let ny = normal(rng, drift_sigma);
                self.center[0] += (c.mean[0] + nx) * dt;
                self.center[1] += (c.mean[1] + ny) * dt;
                self.center[2] += c.mean[2] * dt;
                let mut s =
                    radius_recursion(self.state, c.uncertainty, self.spec.radius_sigma, rng);
                let (lo, hi) = (0.8 * self.spec.radius, self.spec.radius_bound);
                if s[0] < lo || s[0] > hi {
                    s[0] = s[0].clamp(lo, hi);
                    s[1] = 0.0;
                }
                self.state = s;
                self.radius = s[0];
            }
        }
    }

    /// Distance from `p` to this obstacle's surface (negative inside).
    pub fn clearance(&self, p: P3) -> f64 {
        let d = [
            p[0] - self.center[0],
            p[1] - self.center[1],
            p[2] - self.center[2],
        ];
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() - self.radius
    }
}
