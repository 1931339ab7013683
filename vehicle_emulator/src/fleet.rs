//! The other vehicles of a fleet, as this vehicle's world has them.
//!
//! * Flying with the fleet (`fleet.live`, [`FleetLink`]): at every sonar period the vehicle
//!   reports its fixes of the period to the fleet's allocator and hears back where the
//!   others under way were ([`TickIn`]); in lockstep it waits for that answer, so every
//!   vehicle's world sees the others at the same simulation times. Each other vehicle is a
//!   moving obstacle from its last fix (planned around like any), and an approach closer
//!   than the separation at any fix is a collision (kind `vehicle`).
//! * Giving way to recorded tracks (`fleet.others`, [`OtherVehicle`]): each follows its
//!   track while under way, known to this vehicle at every sonar period.

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};
use shared_types::domain::ObstacleEstimate;
use shared_types::limits::MAX_FLEET_FIXES;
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

/// The obstacle id of vehicle number `vehicle` of the fleet.
pub fn peer_id(vehicle: u32) -> u32 {
    FLEET_ID_BASE + vehicle
}

/// A vehicle at one moment: time, position, velocity over ground.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fix {
    pub t: f64,
    pub p: P3,
    pub v: P3,
}

/// Another vehicle under way as a tick tells it: its number and its fixes of the period.
#[derive(Debug, Clone, PartialEq)]
pub struct PeerIn {
    pub vehicle: u32,
    pub fixes: Vec<Fix>,
}

/// The fleet after the period ending at `sim_time_s`, and this vehicle's share of the tasks
/// (version `task_set`; 0: its mission's).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TickIn {
    pub sim_time_s: f64,
    pub peers: Vec<PeerIn>,
    pub task_set: u32,
    pub tasks: Vec<[u32; 2]>,
}

/// This vehicle's side of a live fleet (part of the checkpoint).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FleetLink {
    /// Lockstep: the tick it waits for (the time of its last report).
    pub awaiting: Option<f64>,
    /// The sonar period's snapshot waits for that tick (the others in it are of its time).
    pub snapshot_due: bool,
    /// The final report (mission over) has gone out.
    pub final_sent: bool,
    /// The time of the last tick taken.
    last_tick_s: Option<f64>,
    /// Own fixes not reported yet, and the last ones reported (to check the peers' against).
    unsent: Vec<Fix>,
    recent: Vec<Fix>,
    /// Obstacle ids of the vehicles the last tick told of.
    heard: BTreeSet<u32>,
}

impl FleetLink {
    /// An own fix (at the state rate; one not newer than the last is ignored).
    pub fn record(&mut self, fix: Fix) {
        if self.recent.last().is_some_and(|f| f.t >= fix.t) {
            return;
        }
        self.unsent.push(fix);
        self.recent.push(fix);
        let keep = 3 * MAX_FLEET_FIXES;
        if self.recent.len() > keep {
            self.recent.drain(..self.recent.len() - keep);
        }
    }

    /// The fixes for the next report: the newest [`MAX_FLEET_FIXES`] since the last one.
    pub fn take_unsent(&mut self) -> Vec<Fix> {
        let from = self.unsent.len().saturating_sub(MAX_FLEET_FIXES);
        let out = self.unsent[from..].to_vec();
        self.unsent.clear();
        out
    }

    /// Whether `tick` is news: in lockstep the one awaited, in real time a newer one. Taking
    /// it ends the wait.
    pub fn take(&mut self, tick: &TickIn, lockstep: bool) -> bool {
        let news = if lockstep {
            self.awaiting == Some(tick.sim_time_s)
        } else {
            self.last_tick_s.is_none_or(|t| tick.sim_time_s > t)
        };
        if news {
            self.awaiting = None;
            self.last_tick_s = Some(tick.sim_time_s);
        }
        news
    }

    /// The vehicles `tick` tells of, by obstacle id; returns those it no longer tells of.
    pub fn hear(&mut self, tick: &TickIn) -> Vec<u32> {
        let now: BTreeSet<u32> = tick.peers.iter().map(|p| peer_id(p.vehicle)).collect();
        let gone = self.heard.difference(&now).copied().collect();
        self.heard = now;
        gone
    }

    /// Where this vehicle was at `t`: between its recent fixes (linear), `None` outside them.
    pub fn own_at(&self, t: f64) -> Option<P3> {
        let k = self.recent.partition_point(|f| f.t < t);
        let b = self.recent.get(k)?;
        if b.t == t {
            return Some(b.p);
        }
        let a = self.recent.get(k.checked_sub(1)?)?;
        let f = (t - a.t) / (b.t - a.t);
        Some(std::array::from_fn(|i| a.p[i] + f * (b.p[i] - a.p[i])))
    }
}

/// What another vehicle's last fix tells this one: a moving obstacle of radius
/// `separation` about it, σ `sigma_m`, drifting like the others.
pub fn peer_estimate(
    vehicle: u32,
    fix: &Fix,
    separation: f64,
    sigma_m: f64,
    sigma_growth: f64,
) -> ObstacleEstimate {
    ObstacleEstimate {
        id: peer_id(vehicle),
        kind: ObstacleKind::Moving,
        sensed: true,
        position: fix.p,
        velocity: fix.v,
        radius: separation,
        sigma_m,
        sigma_growth,
        observed_at_s: fix.t,
    }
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

    fn fix(t: f64, x: f64) -> Fix {
        Fix {
            t,
            p: [x, 0.0, 20.0],
            v: [1.0, 0.0, 0.0],
        }
    }

    #[test]
    fn a_live_link_reports_each_fix_once_and_remembers_where_it_was() {
        let mut l = FleetLink::default();
        for k in 1..=5 {
            l.record(fix(f64::from(k), 2.0 * f64::from(k)));
        }
        let sent = l.take_unsent();
        assert_eq!(sent.len(), 5);
        assert!(l.take_unsent().is_empty());
        // Exactly at a fix, between two (2 m per second), and outside them.
        assert_eq!(l.own_at(3.0), Some([6.0, 0.0, 20.0]));
        assert_eq!(l.own_at(3.25), Some([6.5, 0.0, 20.0]));
        assert_eq!(l.own_at(0.5), None);
        assert_eq!(l.own_at(5.5), None);
        // A long period reports its newest fixes only.
        for k in 6..=20 {
            l.record(fix(f64::from(k), 0.0));
        }
        let sent = l.take_unsent();
        assert_eq!(sent.len(), MAX_FLEET_FIXES);
        assert_eq!(sent.last().map(|f| f.t), Some(20.0));
    }

    #[test]
    fn lockstep_takes_the_awaited_tick_only_and_real_time_any_newer_one() {
        let tick = |t: f64| TickIn {
            sim_time_s: t,
            ..TickIn::default()
        };
        let mut l = FleetLink {
            awaiting: Some(10.0),
            ..Default::default()
        };
        assert!(!l.take(&tick(5.0), true));
        assert!(l.take(&tick(10.0), true));
        assert_eq!(l.awaiting, None);
        assert!(!l.take(&tick(10.0), true));
        let mut r = FleetLink::default();
        assert!(r.take(&tick(5.0), false));
        assert!(!r.take(&tick(5.0), false));
        assert!(!r.take(&tick(4.0), false));
        assert!(r.take(&tick(6.0), false));
    }

    #[test]
    fn vehicles_no_longer_told_of_are_forgotten() {
        let mut l = FleetLink::default();
        let peers = |ks: &[u32]| TickIn {
            sim_time_s: 5.0,
            peers: ks
                .iter()
                .map(|&k| PeerIn {
                    vehicle: k,
                    fixes: vec![fix(5.0, 0.0)],
                })
                .collect(),
            ..TickIn::default()
        };
        assert!(l.hear(&peers(&[2, 3])).is_empty());
        assert_eq!(l.hear(&peers(&[3])), vec![peer_id(2)]);
    }
}
