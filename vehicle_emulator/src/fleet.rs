//! The other vehicles of a fleet, as this vehicle's world has them (`fleet.others` of its
//! mission): each follows its recorded track while under way, is known to this vehicle
//! through the fleet's state messages (its position and velocity, at every sonar period,
//! planned around like a moving obstacle), and is a collision when closer than the
//! separation.

use shared_types::domain::ObstacleEstimate;
use shared_types::mission::Mission;
use shared_types::obstacle::ObstacleKind;
use shared_types::world::WORLD_OBSTACLE_ID_BASE;

use crate::P3;

/// Obstacle ids of the other vehicles: above every charted obstacle's
/// (`WORLD_OBSTACLE_ID_BASE` + its index in the chart).
pub const FLEET_ID_BASE: u32 = WORLD_OBSTACLE_ID_BASE + (1 << 29);

#[derive(Debug, Clone)]
pub struct OtherVehicle {
    pub id: u32,
    pub name: String,
    track: Vec<(f64, P3)>,
}

impl OtherVehicle {
    /// Index of the track segment holding `t`, `None` before or after the track.
    fn segment(&self, t: f64) -> Option<usize> {
        let k = self.track.partition_point(|(s, _)| *s <= t);
        (k >= 1 && k < self.track.len()).then(|| k - 1)
    }

    /// Where it is at `t` (linear between the track's rows); `None` when not under way.
    pub fn position_at(&self, t: f64) -> Option<P3> {
        let k = self.segment(t)?;
        let ((t0, a), (t1, b)) = (self.track[k], self.track[k + 1]);
        let f = (t - t0) / (t1 - t0);
        Some(std::array::from_fn(|i| a[i] + f * (b[i] - a[i])))
    }

    /// Its velocity at `t`: that of the track segment holding it.
    pub fn velocity_at(&self, t: f64) -> Option<P3> {
        let k = self.segment(t)?;
        let ((t0, a), (t1, b)) = (self.track[k], self.track[k + 1]);
        Some(std::array::from_fn(|i| (b[i] - a[i]) / (t1 - t0)))
    }

    /// What its state message at `t` tells this vehicle: a moving obstacle of radius
    /// `separation` about its position, σ `sigma_m`, drifting like the others.
    pub fn estimate(
        &self,
        t: f64,
        separation: f64,
        sigma_m: f64,
        sigma_growth: f64,
    ) -> Option<ObstacleEstimate> {
        Some(ObstacleEstimate {
            id: self.id,
            kind: ObstacleKind::Moving,
            sensed: true,
            position: self.position_at(t)?,
            velocity: self.velocity_at(t)?,
            radius: separation,
            sigma_m,
            sigma_growth,
            observed_at_s: t,
        })
    }
}

/// The vehicles `mission` gives way to (none outside a fleet).
pub fn others(mission: &Mission) -> Vec<OtherVehicle> {
    let Some(f) = &mission.fleet else {
        return Vec::new();
    };
    f.others
        .iter()
        .enumerate()
        .map(|(k, o)| OtherVehicle {
            id: FLEET_ID_BASE + k as u32,
            name: o.vehicle.clone(),
            track: o.track.iter().map(|r| (r[0], [r[1], r[2], r[3]])).collect(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn east() -> OtherVehicle {
        // 2 m/s east from x = 0 at t = 10 s, samples 2 s apart, to t = 20 s.
        OtherVehicle {
            id: FLEET_ID_BASE,
            name: "v1".into(),
            track: (0..=5)
                .map(|k| {
                    let t = 10.0 + 2.0 * k as f64;
                    (t, [2.0 * (t - 10.0), 0.0, 20.0])
                })
                .collect(),
        }
    }

    #[test]
    fn a_vehicle_is_where_its_track_says_and_nowhere_outside_it() {
        let v = east();
        assert_eq!(v.position_at(13.0), Some([6.0, 0.0, 20.0]));
        assert_eq!(v.velocity_at(13.0), Some([2.0, 0.0, 0.0]));
        assert_eq!(v.position_at(9.9), None);
        assert_eq!(v.position_at(20.0), None);
        let e = v.estimate(11.0, 30.0, 1.0, 0.1).unwrap();
        assert_eq!(e.position, [2.0, 0.0, 20.0]);
        assert_eq!(e.kind, ObstacleKind::Moving);
        assert_eq!((e.radius, e.observed_at_s), (30.0, 11.0));
    }
}
