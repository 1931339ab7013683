//! Forward-looking sonar: what the vehicle senses beyond its a-priori map.
//!
//! An obstacle is detected when its surface is within `range` and the bearing to its centre
//! lies within ±fov/2 of the vehicle's heading (horizontal plane). A detection reports the
//! centre with Gaussian noise σ_n per axis.

use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use shared_types::rng::Rng;

use crate::P3;
use crate::kinematic::wrap;
use crate::obstacles::TrueObstacle;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sonar {
    pub range: f64,
    pub half_fov: f64,
    pub noise_sigma: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    pub id: u32,
    pub center: P3,
}

impl Sonar {
    pub fn sees(&self, pos: P3, yaw: f64, o: &TrueObstacle) -> bool {
        let d = [
            o.center[0] - pos[0],
            o.center[1] - pos[1],
            o.center[2] - pos[2],
        ];
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if dist - o.radius > self.range {
            return false;
        }
        if dist <= o.radius {
            return true;
        }
        let bearing = d[1].atan2(d[0]);
        wrap(bearing - yaw).abs() <= self.half_fov
    }

    pub fn scan<'a>(
        &self,
        pos: P3,
        yaw: f64,
        obstacles: impl IntoIterator<Item = &'a TrueObstacle>,
        rng: &mut Rng,
    ) -> Vec<Detection> {
        let noise = Normal::new(0.0, self.noise_sigma).ok();
        obstacles
            .into_iter()
            .filter(|o| self.sees(pos, yaw, o))
            .map(|o| {
                let mut c = o.center;
                if let Some(n) = &noise {
                    for x in &mut c {
                        *x += n.sample(rng);
                    }
                }
                Detection {
                    id: o.spec.id,
                    center: c,
                }
            })
            .collect()
    }
}
