//! The ocean current: a uniform mean plus the paper's uncertainty (eq. 6).
//!
//! Each step the current the vehicle feels is V_c = mean + n with n ~ N(0, σ_c²) on each
//! horizontal axis, drawn once per step. The magnitude of the perturbation, U_R^C = |n|, drives
//! the moving obstacles' radius recursion; their position follows the mean current plus a
//! random walk of their own (one noise term, as the planner predicts: `obstacles.rs`).

use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use shared_types::rng::Rng;

use crate::P3;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurrentSample {
    /// The mean current (what suspended obstacles drift with, plus their own random walk).
    pub mean: P3,
    pub velocity: P3,
    /// U_R^C(t) = |V_c − mean|.
    pub uncertainty: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ocean {
    pub mean: P3,
    pub sigma: f64,
}

impl Ocean {
    pub fn sample(&self, rng: &mut Rng) -> CurrentSample {
        let (nx, ny) = match Normal::new(0.0, self.sigma) {
            Ok(n) => (n.sample(rng), n.sample(rng)),
            // σ is validated finite and >= 0, for which Normal::new cannot fail.
            Err(_) => (0.0, 0.0),
        };
        CurrentSample {
            mean: self.mean,
            velocity: [self.mean[0] + nx, self.mean[1] + ny, self.mean[2]],
            uncertainty: (nx * nx + ny * ny).sqrt(),
        }
    }
}
