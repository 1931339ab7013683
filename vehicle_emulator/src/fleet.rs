//! The other vehicles of a fleet, as this vehicle's world has them.
//!
//! * Flying with the fleet (`fleet.live`, [`FleetLink`]): at every sonar period the vehicle
//!   reports its fixes of the period to the fleet's allocator and hears back where the
//!   others under way were ([`TickIn`]); in lockstep it waits for that answer, so every
//!   vehicle's world sees the others at the same simulation times. Each other vehicle is a
//!   moving obstacle: along the path it plans to fly, as it reports it ([`thin_plan`],
//!   [`peer_estimates`]), else on from its last fix at its velocity; it is planned around
//!   like any, and an approach closer than the separation at any fix is a collision (kind
//!   `vehicle`). A task collected counts for the fleet once a tick has answered a report
//!   listing it ([`FleetLink::heard_collected`]); a vehicle that loses the link gives up
//!   the others.
//! * Giving way to recorded tracks (`fleet.others`, [`OtherVehicle`]): each follows its
//!   track while under way, known to this vehicle at every sonar period.

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};
use shared_types::domain::{ALWAYS, ObstacleEstimate};
use shared_types::limits::{MAX_FLEET_FIXES, MAX_FLEET_PLAN, MAX_FLEET_VEHICLES};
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

    /// What it tells this vehicle at `t`: its track from there on is the path it plans, as
    /// a live vehicle's plan is ([`peer_estimates`]: thinned, ending where the track does);
    /// nothing when it is not under way.
    pub fn estimates(
        &self,
        t: f64,
        separation: f64,
        sigma_m: f64,
        sigma_growth: f64,
    ) -> Vec<ObstacleEstimate> {
        let (Some(p), Some(v)) = (self.position_at(t), self.velocity_at(t)) else {
            return Vec::new();
        };
        let ahead: Vec<(f64, P3)> = std::iter::once((t, p))
            .chain(self.track.iter().filter(|(s, _)| *s > t).copied())
            .collect();
        let plan = thin_plan(&ahead, PLAN_TOLERANCE * separation);
        let fix = Fix { t, p, v };
        let number = peer_of(self.id).unwrap_or(0);
        peer_estimates(
            number,
            &fix,
            (&plan, true),
            separation,
            sigma_m,
            sigma_growth,
        )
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
            // Numbered above every live vehicle of a fleet: a mission may have both.
            id: peer_id(MAX_FLEET_VEHICLES as u32 + 1 + k as u32),
            name: o.vehicle.clone(),
            track: o.track.iter().map(|r| (r[0], [r[1], r[2], r[3]])).collect(),
        })
        .collect()
}

/// The obstacle id of vehicle number `vehicle` of the fleet (of the first stretch of its
/// planned path; stretch k is `PLAN_ID_STRIDE`·k above it).
pub fn peer_id(vehicle: u32) -> u32 {
    FLEET_ID_BASE + vehicle
}

/// Between the obstacle ids of one vehicle's stretches (above every vehicle number).
pub const PLAN_ID_STRIDE: u32 = 1 << 16;

/// The vehicle number of a fleet obstacle id (of any of its stretches).
pub fn peer_of(id: u32) -> Option<u32> {
    id.checked_sub(FLEET_ID_BASE).map(|d| d % PLAN_ID_STRIDE)
}

/// How far the stretches of a thinned plan may stray from the path, as a share of the
/// separation (the others add it to the radius they keep clear of).
pub const PLAN_TOLERANCE: f64 = 0.1;

/// Points of a path looked at when thinning it (evenly spread over what is ahead): bounds
/// the work of a report, and at the default sampling keeps them within a few metres of
/// each other on a 1 km edge.
const PLAN_CANDIDATES: usize = 96;

/// A timed path up to where it first comes within `radius` of `center` (that point
/// interpolated); the whole path if it never does.
pub fn up_to_sphere(path: &[(f64, P3)], center: P3, radius: f64) -> Vec<(f64, P3)> {
    let inside =
        |p: &P3| (0..3).map(|i| (p[i] - center[i]).powi(2)).sum::<f64>() <= radius * radius;
    let Some(k) = path.iter().position(|(_, p)| inside(p)) else {
        return path.to_vec();
    };
    let mut out = path[..k].to_vec();
    let Some(&(ta, a)) = out.last() else {
        return out;
    };
    // Bisect the chord into the sphere for where it crosses (it starts outside).
    let (tb, b) = path[k];
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        let p: P3 = std::array::from_fn(|i| a[i] + mid * (b[i] - a[i]));
        if inside(&p) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    out.push((
        ta + hi * (tb - ta),
        std::array::from_fn(|i| a[i] + hi * (b[i] - a[i])),
    ));
    out
}

/// A timed path (`(now, here)` first, see `PathFollower::schedule_ahead`) as at most
/// [`MAX_FLEET_PLAN`] points: each straight stretch between two kept points, flown at
/// constant velocity, passes every point looked at between them (at most
/// `PLAN_CANDIDATES`, spread evenly over the path) at its time within `tolerance`.
/// When the path needs more points, the plan ends early (the rest is not told).
pub fn thin_plan(path: &[(f64, P3)], tolerance: f64) -> Vec<(f64, P3)> {
    if path.len() < 2 {
        return Vec::new();
    }
    let step = path.len().div_ceil(PLAN_CANDIDATES).max(1);
    let mut c: Vec<(f64, P3)> = path.iter().step_by(step).copied().collect();
    if c.last() != path.last() {
        c.push(path[path.len() - 1]);
    }
    let strays = |a: usize, b: usize| {
        let ((ta, pa), (tb, pb)) = (c[a], c[b]);
        c[a + 1..b].iter().any(|&(t, p)| {
            let f = (t - ta) / (tb - ta);
            let d2: f64 = (0..3)
                .map(|i| (pa[i] + f * (pb[i] - pa[i]) - p[i]).powi(2))
                .sum();
            d2 > tolerance * tolerance
        })
    };
    let mut kept = vec![c[0]];
    let mut a = 0;
    while a + 1 < c.len() && kept.len() < MAX_FLEET_PLAN {
        let mut b = a + 1;
        while b + 1 < c.len() && !strays(a, b + 1) {
            b += 1;
        }
        kept.push(c[b]);
        a = b;
    }
    kept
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
    /// The path it plans to fly from its last fix on (empty: none told).
    pub plan: Vec<(f64, P3)>,
    /// The plan ends where its mission does (it is recovered there).
    pub plan_ends: bool,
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
    /// The vehicles the last tick told of (their numbers).
    heard: BTreeSet<u32>,
    /// The reports not answered yet: their time, and how many tasks each listed collected.
    #[serde(default)]
    unanswered: Vec<(f64, usize)>,
    /// How many of its collected tasks (the first ones) the fleet has heard of: a report
    /// listing them was answered. The others are provisional until then.
    #[serde(default)]
    pub heard_collected: usize,
    /// Real time: it lost the fleet's link and dropped its share ([`crate::world::World::lose_link`]).
    #[serde(default)]
    pub adrift: bool,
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

    /// A report at `t` listing `collected` tasks collected went out.
    pub fn reported(&mut self, t: f64, collected: usize) {
        self.unanswered.push((t, collected));
    }

    /// A tick of time `t` answers every report up to `t`: what they listed is heard.
    pub fn answered(&mut self, t: f64) {
        let k = self.unanswered.partition_point(|r| r.0 <= t);
        if let Some(&(_, n)) = k.checked_sub(1).and_then(|i| self.unanswered.get(i)) {
            self.heard_collected = self.heard_collected.max(n);
        }
        self.unanswered.drain(..k);
    }

    /// The link is given up: nothing is waiting for an answer any more.
    pub fn give_up(&mut self) {
        self.adrift = true;
        self.unanswered.clear();
    }

    /// The vehicles `tick` tells of, by number; returns those it no longer tells of.
    pub fn hear(&mut self, tick: &TickIn) -> Vec<u32> {
        let now: BTreeSet<u32> = tick.peers.iter().map(|p| p.vehicle).collect();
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
fn peer_estimate(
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
        window_s: ALWAYS,
    }
}

/// What another vehicle's report tells this one: with a plan (its thinned path from its
/// last fix on, and whether its mission ends there), one moving obstacle per stretch, each
/// there only while the vehicle flies it, and after the plan's end — unless it is recovered
/// there — on at the last stretch's velocity; without one, its last fix at its velocity.
/// The radius is the separation plus the plan's tolerance; σ grows
/// from the fix as for any moving obstacle.
pub fn peer_estimates(
    vehicle: u32,
    fix: &Fix,
    (plan, ends): (&[(f64, P3)], bool),
    separation: f64,
    sigma_m: f64,
    sigma_growth: f64,
) -> Vec<ObstacleEstimate> {
    if plan.len() < 2 {
        return vec![peer_estimate(
            vehicle,
            fix,
            separation,
            sigma_m,
            sigma_growth,
        )];
    }
    let radius = separation * (1.0 + PLAN_TOLERANCE);
    let mut out = Vec::with_capacity(plan.len());
    let mut velocity = fix.v;
    for (k, w) in plan.windows(2).enumerate() {
        let ((ta, a), (tb, b)) = (w[0], w[1]);
        velocity = std::array::from_fn(|i| (b[i] - a[i]) / (tb - ta));
        let from = if k == 0 { ALWAYS[0] } else { ta };
        out.push(stretch(vehicle, k, a, velocity, ta, [from, tb]));
    }
    let (t_end, end) = plan[plan.len() - 1];
    if !ends {
        out.push(stretch(
            vehicle,
            plan.len() - 1,
            end,
            velocity,
            t_end,
            [t_end, ALWAYS[1]],
        ));
    }
    for e in &mut out {
        let dt = (e.observed_at_s - fix.t).max(0.0);
        e.radius = radius;
        e.sigma_m = (sigma_m * sigma_m + sigma_growth * sigma_growth * dt).sqrt();
        e.sigma_growth = sigma_growth;
    }
    out
}

fn stretch(
    vehicle: u32,
    k: usize,
    at: P3,
    velocity: P3,
    t: f64,
    window_s: [f64; 2],
) -> ObstacleEstimate {
    ObstacleEstimate {
        id: peer_id(vehicle) + PLAN_ID_STRIDE * k as u32,
        kind: ObstacleKind::Moving,
        sensed: true,
        position: at,
        velocity,
        radius: 0.0,
        sigma_m: 0.0,
        sigma_growth: 0.0,
        observed_at_s: t,
        window_s,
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
    fn recorded_tracks_are_numbered_apart_from_every_live_vehicle() {
        let mut m = Mission::paper().unwrap();
        m.fleet = Some(shared_types::mission::FleetShare {
            vehicle: "v1".into(),
            tasks: Vec::new(),
            launch_s: 0.0,
            separation_m: 30.0,
            others: (0..3)
                .map(|k| shared_types::mission::FleetTrack {
                    vehicle: format!("rec{k}"),
                    track: vec![[0.0, 0.0, 0.0, 5.0], [10.0, 10.0, 0.0, 5.0]],
                })
                .collect(),
            lost_at: None,
            live: true,
            clock_epoch_unix_s: None,
        });
        let numbers: Vec<u32> = others(&m).iter().filter_map(|o| peer_of(o.id)).collect();
        assert_eq!(numbers.len(), 3);
        let live = 1..=MAX_FLEET_VEHICLES as u32;
        assert!(numbers.iter().all(|n| !live.contains(n)), "{numbers:?}");
        let distinct: BTreeSet<u32> = numbers.iter().copied().collect();
        assert_eq!(distinct.len(), 3);
    }

    #[test]
    fn a_vehicle_is_where_its_track_says_and_nowhere_outside_it() {
        let v = east();
        assert_eq!(v.position_at(13.0), Some([6.0, 0.0, 20.0]));
        assert_eq!(v.velocity_at(13.0), Some([2.0, 0.0, 0.0]));
        assert_eq!(v.position_at(9.9), None);
        assert_eq!(v.position_at(20.0), None);
        // Straight on: one stretch from where it is to the track's end, and nothing after.
        let es = v.estimates(11.0, 30.0, 1.0, 0.1);
        assert_eq!(es.len(), 1);
        let e = es[0];
        assert_eq!(
            (e.id, e.position, e.velocity),
            (v.id, [2.0, 0.0, 20.0], [2.0, 0.0, 0.0])
        );
        assert_eq!(e.kind, ObstacleKind::Moving);
        assert_eq!((e.radius, e.observed_at_s), (33.0, 11.0));
        assert_eq!(e.window_s, [ALWAYS[0], 20.0]);
        assert!(v.estimates(20.0, 30.0, 1.0, 0.1).is_empty());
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
                    plan: Vec::new(),
                    plan_ends: false,
                })
                .collect(),
            ..TickIn::default()
        };
        assert!(l.hear(&peers(&[2, 3])).is_empty());
        assert_eq!(l.hear(&peers(&[3])), vec![2]);
    }

    /// Where a timed path (linear between its points) is at `t`, within its times.
    fn on(path: &[(f64, P3)], t: f64) -> P3 {
        let k = path
            .partition_point(|(s, _)| *s <= t)
            .clamp(1, path.len() - 1);
        let ((t0, a), (t1, b)) = (path[k - 1], path[k]);
        let f = ((t - t0) / (t1 - t0)).clamp(0.0, 1.0);
        std::array::from_fn(|i| a[i] + f * (b[i] - a[i]))
    }

    fn gap(a: P3, b: P3) -> f64 {
        (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
    }

    #[test]
    fn a_thinned_plan_stays_within_its_tolerance_of_the_path_at_every_time() {
        // 600 m east at 2 m/s, a half circle of radius 60 m, 600 m back west; one point a
        // second (more than the candidates looked at).
        let mut path = Vec::new();
        let mut t = 0.0;
        for k in 0..300 {
            path.push((t, [2.0 * f64::from(k), 0.0, 30.0]));
            t += 1.0;
        }
        let arc_s = std::f64::consts::PI * 60.0 / 2.0;
        for k in 0..=(arc_s as u32) {
            let a = f64::from(k) / arc_s * std::f64::consts::PI;
            path.push((t, [600.0 + 60.0 * a.sin(), 60.0 - 60.0 * a.cos(), 30.0]));
            t += 1.0;
        }
        for k in 0..300 {
            path.push((t, [600.0 - 2.0 * f64::from(k), 120.0, 30.0]));
            t += 1.0;
        }
        let thin = thin_plan(&path, 3.0);
        assert_eq!(thin[0], path[0]);
        assert!(thin.len() <= MAX_FLEET_PLAN && thin.len() >= 3, "{thin:?}");
        assert!(thin.windows(2).all(|w| w[1].0 > w[0].0));
        // Within the tolerance (and a little for the candidates' spacing) wherever it goes.
        let end = thin[thin.len() - 1].0;
        for &(t, p) in path.iter().filter(|(t, _)| *t <= end) {
            let d = gap(on(&thin, t), p);
            assert!(d <= 3.0 + 1.0, "t {t}: {d:.2} m off");
        }
        // A straight path needs its two ends only.
        let straight: Vec<(f64, P3)> = (0..500)
            .map(|k| (f64::from(k), [1.5 * f64::from(k), 0.5 * f64::from(k), 20.0]))
            .collect();
        assert_eq!(thin_plan(&straight, 3.0), vec![straight[0], straight[499]]);
        assert!(thin_plan(&straight[..1], 3.0).is_empty());
    }

    #[test]
    fn a_plan_becomes_one_obstacle_per_stretch_there_only_while_it_is_flown() {
        let plan = vec![
            (100.0, [0.0, 0.0, 20.0]),
            (150.0, [100.0, 0.0, 20.0]),
            (250.0, [100.0, 200.0, 20.0]),
        ];
        let last = Fix {
            t: 100.0,
            p: plan[0].1,
            v: [2.0, 0.0, 0.0],
        };
        let es = peer_estimates(4, &last, (&plan, false), 30.0, 1.0, 0.1);
        assert_eq!(es.len(), 3, "two stretches and what comes after");
        let ids: BTreeSet<u32> = es.iter().map(|e| e.id).collect();
        assert_eq!(ids.len(), 3);
        assert!(es.iter().all(|e| peer_of(e.id) == Some(4)));
        assert_eq!(es[0].id, peer_id(4));
        // At every time exactly where the plan has it, by the one stretch there then (both
        // at a point where two meet), and on past the plan's end at its last velocity.
        for k in 0..=400 {
            let t = 100.0 + f64::from(k);
            let there: Vec<&ObstacleEstimate> = es.iter().filter(|e| e.present_at(t)).collect();
            assert!(!there.is_empty() && there.len() <= 2, "t {t}");
            let expect = if t <= 250.0 {
                on(&plan, t)
            } else {
                [100.0, 200.0 + 2.0 * (t - 250.0), 20.0]
            };
            for e in there {
                let dt = t - e.observed_at_s;
                let p = std::array::from_fn(|i| e.position[i] + e.velocity[i] * dt);
                assert!(gap(p, expect) < 1e-9, "t {t}: {p:?} vs {expect:?}");
            }
        }
        // Kept clear of by the separation and the plan's tolerance; σ grown from the fix.
        assert!(
            es.iter()
                .all(|e| e.radius == 33.0 && e.kind == ObstacleKind::Moving)
        );
        assert_eq!(es[0].sigma_m, 1.0);
        assert!((es[2].sigma_m - (1.0f64 + 0.01 * 150.0).sqrt()).abs() < 1e-12);
        // Without a plan: the last fix, at its velocity, at any time.
        let alone = peer_estimates(4, &last, (&[], false), 30.0, 1.0, 0.1);
        assert_eq!(alone.len(), 1);
        assert_eq!(
            (alone[0].velocity, alone[0].window_s),
            ([2.0, 0.0, 0.0], ALWAYS)
        );
    }
}
