//! The fleet's allocator without its network: who is in the fleet, what each vehicle last
//! reported, when a sonar period is complete, what each vehicle is told then, when a vehicle
//! is to be lost (`--kill-vehicle`) and what it leaves undone.
//!
//! In lockstep the period ending at `t` is complete when every vehicle still in the fleet
//! has reported at `t` (each then waits for its tick); only then does anyone hear of the
//! others, so every vehicle's world sees the same fleet at the same simulation times
//! whatever the processes' speeds. A vehicle due to be lost is killed at such a barrier and
//! the barrier holds until its loss is seen (its bridge's liveliness token goes): the loss
//! then happens at `t` in every run. In real time a vehicle is answered at once with what
//! the others last said (its final report too: what it collected counts once heard), a cut
//! vehicle flies on, its cut ends at the fleet's time (the newest report of a vehicle
//! flying), and it rejoins when it reports again — a report saying it dropped its share
//! by itself ([`FleetClock::on_adrift`]) is a loss and a rejoin at once. A vehicle whose emulator was restarted replays from its last
//! waypoint: it reports times already answered again, and gets the same ticks again.

use shared_types::limits::MAX_FLEET_PEERS;
use shared_types::messages::{FleetFix, MissionStatus, PathSample};
use shared_types::mission::LossTrigger;
use shared_types::scenario::same_edge;

/// One vehicle's report, as the allocator keeps it.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    pub t: f64,
    pub status: MissionStatus,
    pub under_way: bool,
    pub edges_done: u32,
    /// The waypoint it is at or last left.
    pub waypoint: u32,
    /// The end of the edge it flies (where a new share starts from).
    pub heading_to: u32,
    pub t_available_s: f64,
    pub fixes: Vec<FleetFix>,
    pub collected: Vec<[u32; 2]>,
    /// The path it plans from its last fix on (empty: none), and whether its mission ends
    /// there.
    pub plan: Vec<PathSample>,
    pub plan_ends: bool,
    /// The version of the share it flies, and whether that is its own reduction: it lost
    /// the fleet's link (real time) and dropped the rest of its share.
    pub task_set: u32,
    pub adrift: bool,
}

/// Where a vehicle stands with the fleet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Member {
    /// Not heard of yet.
    Expected,
    Flying,
    /// Its mission ended (its last report's status, at this time).
    Ended(MissionStatus, f64),
    /// Killed at a barrier; its loss not seen yet.
    Dying,
    /// Its link cut at a barrier (`--cut-link`), not seen to go yet.
    Cutting,
    /// Its link went by itself: lost if it stays down (a bridge restarting comes back).
    Silent,
    /// Gone at this time (its last report's).
    Lost(f64),
    /// Lost, its link restored at a barrier: back once it reports.
    Rejoining,
}

#[derive(Debug, Clone)]
pub struct Vehicle {
    pub name: String,
    /// Its number in the fleet (`v3` is 3).
    pub number: u32,
    /// Its share of the tasks, and the share's version (0: the first allocation, which its
    /// mission holds; a reallocation hands out a higher one in its ticks).
    pub tasks: Vec<[u32; 2]>,
    pub task_set: u32,
    pub member: Member,
    pub last: Option<Report>,
    /// The time of the last tick it was sent.
    answered: Option<f64>,
    kill: Option<LossTrigger>,
    /// `--cut-link`: when (taken once it fires), and for how long of the fleet's time
    /// (none: for good).
    cut: Option<LossTrigger>,
    cut_for_s: Option<f64>,
    /// Its link was cut at a barrier: lost, it comes back after `cut_for_s`.
    was_cut: bool,
    /// The fleet time its cut link comes back at.
    restore_at: Option<f64>,
    /// The share version of the last time it dropped its share by itself (adrift) that the
    /// allocator has acted on: its reports say so until it hears of its new share.
    adrift_seen: Option<u32>,
    /// What it said it collected, given up when it came back (see [`FleetClock::on_report`]).
    pub given_up: Vec<[u32; 2]>,
}

impl Vehicle {
    pub fn new(name: &str, number: u32, tasks: Vec<[u32; 2]>) -> Vehicle {
        Vehicle {
            name: name.to_string(),
            number,
            tasks,
            task_set: 0,
            member: Member::Expected,
            last: None,
            answered: None,
            kill: None,
            cut: None,
            cut_for_s: None,
            was_cut: false,
            restore_at: None,
            adrift_seen: None,
            given_up: Vec::new(),
        }
    }

    /// Its tasks not in its last report's collected ones.
    pub fn unflown(&self) -> Vec<[u32; 2]> {
        let done = self.last.as_ref().map_or(&[][..], |r| &r.collected[..]);
        (self.tasks.iter())
            .filter(|t| !done.iter().any(|d| same_edge(d, t)))
            .copied()
            .collect()
    }

    fn is_in(&self) -> bool {
        matches!(
            self.member,
            Member::Expected
                | Member::Flying
                | Member::Dying
                | Member::Cutting
                | Member::Silent
                | Member::Rejoining
        ) || (self.restore_at.is_some() && matches!(self.member, Member::Lost(_)))
    }

    fn due_to_die(&self, r: &Report) -> bool {
        self.kill.is_some_and(|when| met(when, r))
    }

    fn due_to_cut(&self, r: &Report) -> bool {
        self.cut.is_some_and(|when| met(when, r))
    }
}

fn met(when: LossTrigger, r: &Report) -> bool {
    match when {
        LossTrigger::SimTime(t) => r.t >= t,
        LossTrigger::Waypoint(n) => r.edges_done >= n,
    }
}

/// Another vehicle under way as a tick tells of it.
#[derive(Debug, Clone, PartialEq)]
pub struct Peer {
    pub number: u32,
    pub fixes: Vec<FleetFix>,
    /// The path it plans from its last fix on (empty: none), and whether its mission ends
    /// there.
    pub plan: Vec<PathSample>,
    pub plan_ends: bool,
}

/// What one vehicle is told: the time, each other vehicle under way with its fixes and
/// plan, and its share of the tasks.
#[derive(Debug, Clone, PartialEq)]
pub struct Tick {
    pub to: usize,
    pub t: f64,
    pub peers: Vec<Peer>,
    pub task_set: u32,
    pub tasks: Vec<[u32; 2]>,
}

/// A vehicle lost, and what it leaves undone.
#[derive(Debug, Clone, PartialEq)]
pub struct Loss {
    pub vehicle: usize,
    pub time_s: f64,
    /// Killed by `--kill-vehicle` or cut off by `--cut-link` (else: lost by itself).
    pub injected: bool,
    pub unflown: Vec<[u32; 2]>,
}

/// What the allocator is to do now.
#[derive(Debug, Clone, PartialEq)]
pub enum Due {
    /// Kill these vehicles (their time has come at this barrier).
    Kill(Vec<usize>),
    /// Cut these vehicles' links, and restore those (`--cut-link`).
    Cut(Vec<usize>),
    Restore(Vec<usize>),
    Ticks(Vec<Tick>),
    Nothing,
}

pub struct FleetClock {
    pub vehicles: Vec<Vehicle>,
    /// Every tick sent, per vehicle, by its time's bits: what a replay is answered with.
    sent: Vec<std::collections::BTreeMap<u64, Tick>>,
    lockstep: bool,
    pub losses: Vec<Loss>,
    pub ticks_sent: u64,
    /// Vehicles back from a cut link, not yet handed a share again.
    pub rejoined: Vec<usize>,
}

impl FleetClock {
    pub fn new(vehicles: Vec<Vehicle>, lockstep: bool) -> FleetClock {
        FleetClock {
            sent: vec![Default::default(); vehicles.len()],
            vehicles,
            lockstep,
            losses: Vec::new(),
            ticks_sent: 0,
            rejoined: Vec::new(),
        }
    }

    /// `--kill-vehicle`: vehicle `k` is lost when its report meets `when`.
    pub fn kill_at(&mut self, k: usize, when: LossTrigger) {
        self.vehicles[k].kill = Some(when);
    }

    /// `--cut-link`: vehicle `k`'s link is cut when its report meets `when`, and restored
    /// when the fleet's clock has gone on `for_s` (lockstep only).
    pub fn cut_at(&mut self, k: usize, when: LossTrigger, for_s: Option<f64>) {
        self.vehicles[k].cut = Some(when);
        self.vehicles[k].cut_for_s = for_s;
    }

    pub fn lockstep(&self) -> bool {
        self.lockstep
    }

    pub fn find(&self, name: &str) -> Option<usize> {
        self.vehicles.iter().position(|v| v.name == name)
    }

    /// Vehicle `k` reported (reports from a vehicle no longer in the fleet are dropped). A
    /// report of a time already answered is a replay (its emulator restarted from its last
    /// waypoint): the tick it had then, to send again.
    pub fn on_report(&mut self, k: usize, r: Report) -> Option<Tick> {
        let v = &mut self.vehicles[k];
        if v.member == Member::Rejoining {
            // Back from a cut: where it waited (or went on to) is its place in the fleet. A
            // vehicle that flew on without the link (real time) gave up what the shore had
            // not heard it collect: the tasks of those the allocator had heard of go back
            // into the pool.
            let before = v.last.as_ref().map_or(Vec::new(), |l| l.collected.clone());
            v.given_up = (before.into_iter())
                .filter(|t| !r.collected.iter().any(|c| same_edge(c, t)))
                .collect();
            v.restore_at = None;
            v.was_cut = false;
            v.answered = None;
            v.adrift_seen = r.adrift.then_some(r.task_set);
            v.member = if r.status.is_final() {
                Member::Ended(r.status, r.t)
            } else {
                self.rejoined.push(k);
                Member::Flying
            };
            v.last = Some(r);
            return None;
        }
        if !matches!(v.member, Member::Expected | Member::Flying) {
            return None;
        }
        if v.last.as_ref().is_some_and(|l| r.t <= l.t) {
            return self.sent[k].get(&r.t.to_bits()).cloned();
        }
        v.member = if r.status.is_final() {
            Member::Ended(r.status, r.t)
        } else {
            Member::Flying
        };
        v.last = Some(r);
        None
    }

    /// Vehicle `k` reports `r` having dropped its share by itself (real time: it heard no
    /// answer for a while): lost now, with what it says it collected, and back at once (its
    /// report, taken next, rejoins it). `None` when that was already acted on or it is not
    /// flying with the fleet.
    pub fn on_adrift(&mut self, k: usize, r: &Report) -> Option<Loss> {
        let v = &mut self.vehicles[k];
        if !r.adrift || v.adrift_seen == Some(r.task_set) || v.member != Member::Flying {
            return None;
        }
        let collected = &r.collected;
        let loss = Loss {
            vehicle: k,
            time_s: r.t,
            injected: v.was_cut,
            unflown: (v.tasks.iter())
                .filter(|t| !collected.iter().any(|c| same_edge(c, t)))
                .copied()
                .collect(),
        };
        v.member = Member::Rejoining;
        v.adrift_seen = Some(r.task_set);
        self.losses.push(loss.clone());
        Some(loss)
    }

    /// Vehicle `k`'s link went: a vehicle being killed is lost now (the loss returned);
    /// another falls silent (it holds the barrier) until its link comes back or the caller
    /// gives up on it ([`FleetClock::on_gone`]).
    pub fn on_link_down(&mut self, k: usize) -> Option<Loss> {
        match self.vehicles[k].member {
            Member::Dying => self.on_gone(k),
            Member::Expected | Member::Flying | Member::Cutting => {
                self.vehicles[k].member = Member::Silent;
                None
            }
            _ => None,
        }
    }

    /// Vehicle `k`'s link is back after falling silent: in the fleet again, with the tick
    /// of its last report to send again (it may have been lost with the link).
    pub fn on_link_up(&mut self, k: usize) -> Option<Tick> {
        let v = &mut self.vehicles[k];
        // Real time: a cut link restored after the vehicle was counted lost (the grace ran
        // out first): back once it reports.
        let restored = v.was_cut && v.cut_for_s.is_some() && v.restore_at.is_none();
        if !self.lockstep && restored && matches!(v.member, Member::Lost(_)) {
            v.member = Member::Rejoining;
            return None;
        }
        if v.member != Member::Silent {
            return None;
        }
        v.member = match v.last {
            Some(_) => Member::Flying,
            None => Member::Expected,
        };
        let t = v.last.as_ref()?.t;
        self.sent[k].get(&t.to_bits()).cloned()
    }

    /// Vehicle `k` is gone: lost where it last reported, unless its mission had ended.
    /// Returns the loss.
    pub fn on_gone(&mut self, k: usize) -> Option<Loss> {
        let v = &mut self.vehicles[k];
        let t = v.last.as_ref().map_or(0.0, |r| r.t);
        let injected = match v.member {
            Member::Expected | Member::Flying | Member::Silent | Member::Cutting => v.was_cut,
            Member::Dying => true,
            // Its link restored, it never came back (its stack ended while cut off).
            Member::Rejoining => {
                v.member = Member::Lost(t);
                return None;
            }
            Member::Ended(..) | Member::Lost(_) => return None,
        };
        v.member = Member::Lost(t);
        // In real time the cut's end was set when it was cut (the vehicle flies on).
        if let (true, Some(for_s), true) = (v.was_cut, v.cut_for_s, self.lockstep) {
            v.restore_at = Some(t + for_s);
        }
        let loss = Loss {
            vehicle: k,
            time_s: t,
            injected,
            unflown: v.unflown(),
        };
        self.losses.push(loss.clone());
        Some(loss)
    }

    /// The vehicles that can still be handed tasks: flying (or on deck), not being killed.
    pub fn survivors(&self) -> Vec<usize> {
        (0..self.vehicles.len())
            .filter(|&k| self.vehicles[k].member == Member::Flying)
            .collect()
    }

    /// Vehicle `k`'s new share (version `task_set`), sent with its next ticks.
    pub fn hand(&mut self, k: usize, task_set: u32, tasks: Vec<[u32; 2]>) {
        let v = &mut self.vehicles[k];
        v.tasks = tasks;
        v.task_set = task_set;
    }

    /// No vehicle is still in the fleet.
    pub fn over(&self) -> bool {
        !self.vehicles.iter().any(Vehicle::is_in)
    }

    /// What to do now (call again after acting on it until [`Due::Nothing`]).
    pub fn due(&mut self) -> Due {
        if self.lockstep {
            self.due_lockstep()
        } else {
            self.due_realtime()
        }
    }

    fn due_lockstep(&mut self) -> Due {
        let inside: Vec<usize> = (0..self.vehicles.len())
            .filter(|&k| self.vehicles[k].is_in())
            .collect();
        // Everyone in the fleet has reported and waits for its answer; the earliest are
        // answered first (all at one time but for a vehicle back from a cut, which catches
        // up or is caught up with). A vehicle being killed or cut holds the barrier until
        // its link is seen to go, one being restored until it reports again.
        let mut t: Option<f64> = None;
        for &k in &inside {
            let v = &self.vehicles[k];
            if matches!(v.member, Member::Lost(_)) {
                continue;
            }
            let (Member::Flying, Some(r)) = (v.member, &v.last) else {
                return Due::Nothing;
            };
            if v.answered == Some(r.t) {
                return Due::Nothing;
            }
            t = Some(t.map_or(r.t, |t| t.min(r.t)));
        }
        // With nobody flying the fleet's clock has stopped: a cut link comes back now.
        let t_fleet = t.unwrap_or(f64::INFINITY);
        let restore: Vec<usize> = (inside.iter().copied())
            .filter(|&k| self.vehicles[k].restore_at.is_some_and(|at| t_fleet >= at))
            .filter(|&k| matches!(self.vehicles[k].member, Member::Lost(_)))
            .collect();
        if !restore.is_empty() {
            for &k in &restore {
                self.vehicles[k].member = Member::Rejoining;
            }
            return Due::Restore(restore);
        }
        let Some(t) = t else {
            return Due::Nothing;
        };
        let now: Vec<usize> = (inside.iter().copied())
            .filter(|&k| {
                let v = &self.vehicles[k];
                v.member == Member::Flying && v.last.as_ref().is_some_and(|r| r.t == t)
            })
            .collect();
        let due = |f: fn(&Vehicle, &Report) -> bool| -> Vec<usize> {
            (now.iter().copied())
                .filter(|&k| {
                    let v = &self.vehicles[k];
                    v.last.as_ref().is_some_and(|r| f(v, r))
                })
                .collect()
        };
        let dying = due(Vehicle::due_to_die);
        if !dying.is_empty() {
            for &k in &dying {
                self.vehicles[k].member = Member::Dying;
            }
            return Due::Kill(dying);
        }
        let cut = due(Vehicle::due_to_cut);
        if !cut.is_empty() {
            for &k in &cut {
                let v = &mut self.vehicles[k];
                v.member = Member::Cutting;
                v.cut = None;
                v.was_cut = true;
            }
            return Due::Cut(cut);
        }
        Due::Ticks(now.iter().map(|&k| self.tick(k, t)).collect())
    }

    fn due_realtime(&mut self) -> Due {
        let mut kill = Vec::new();
        let mut cut = Vec::new();
        let mut ticks = Vec::new();
        for k in 0..self.vehicles.len() {
            let v = &self.vehicles[k];
            let (Member::Flying | Member::Ended(..), Some(r)) = (v.member, &v.last) else {
                continue;
            };
            let flying = v.member == Member::Flying;
            if flying && v.due_to_die(r) {
                kill.push(k);
            } else if flying && v.due_to_cut(r) {
                cut.push(k);
            } else if v.answered != Some(r.t) {
                // A final report is answered too: the vehicle's last tasks count once the
                // shore has heard of them.
                ticks.push((k, r.t));
            }
        }
        if !kill.is_empty() {
            for &k in &kill {
                self.vehicles[k].member = Member::Dying;
            }
            return Due::Kill(kill);
        }
        if !cut.is_empty() {
            for &k in &cut {
                let v = &mut self.vehicles[k];
                v.member = Member::Cutting;
                v.cut = None;
                v.was_cut = true;
                let t = v.last.as_ref().map_or(0.0, |r| r.t);
                v.restore_at = v.cut_for_s.map(|s| t + s);
            }
            return Due::Cut(cut);
        }
        // The fleet's time is the newest report of a vehicle flying with it; a cut link comes
        // back once it has gone on for the cut's length (at once when nobody flies).
        let t_fleet = (self.vehicles.iter())
            .filter(|v| v.member == Member::Flying)
            .filter_map(|v| v.last.as_ref().map(|r| r.t))
            .reduce(f64::max)
            .unwrap_or(f64::INFINITY);
        let restore: Vec<usize> = (0..self.vehicles.len())
            .filter(|&k| self.vehicles[k].restore_at.is_some_and(|at| t_fleet >= at))
            .collect();
        if !restore.is_empty() {
            for &k in &restore {
                let v = &mut self.vehicles[k];
                v.restore_at = None;
                // Counted lost already: back once it reports. Not yet (the link came back
                // within the grace): it never left.
                if matches!(v.member, Member::Lost(_)) {
                    v.member = Member::Rejoining;
                }
            }
            return Due::Restore(restore);
        }
        if ticks.is_empty() {
            Due::Nothing
        } else {
            Due::Ticks(ticks.into_iter().map(|(k, t)| self.tick(k, t)).collect())
        }
    }

    /// Vehicle `k`'s tick at `t`: the others under way (their last reports), nearest first,
    /// at most [`MAX_FLEET_PEERS`].
    fn tick(&mut self, k: usize, t: f64) -> Tick {
        let lockstep = self.lockstep;
        let here = (self.vehicles[k].last.as_ref())
            .and_then(|r| r.fixes.last())
            .map(|f| f.position);
        let mut peers: Vec<(f64, Peer)> = (self.vehicles.iter().enumerate())
            .filter(|&(j, v)| j != k && v.member == Member::Flying)
            .filter_map(|(_, v)| {
                let r = v.last.as_ref().filter(|r| r.under_way)?;
                // In lockstep only what had happened by `t` (a vehicle catching up after a
                // cut hears of nobody ahead of it in time); in real time the latest.
                let fixes: Vec<FleetFix> = (r.fixes.iter())
                    .filter(|f| !lockstep || f.sim_time_s <= t)
                    .copied()
                    .collect();
                let last = fixes.last()?;
                let d = here.map_or(0.0, |h| {
                    (0..3)
                        .map(|i| (h[i] - last.position[i]).powi(2))
                        .sum::<f64>()
                });
                // A plan from a later fix than the last one told is not told either.
                let told = last.sim_time_s == r.t;
                let peer = Peer {
                    number: v.number,
                    fixes,
                    plan: if told { r.plan.clone() } else { Vec::new() },
                    plan_ends: told && r.plan_ends,
                };
                Some((d, peer))
            })
            .collect();
        peers.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.number.cmp(&b.1.number)));
        peers.truncate(MAX_FLEET_PEERS);
        let v = &mut self.vehicles[k];
        v.answered = Some(t);
        self.ticks_sent += 1;
        let tick = Tick {
            to: k,
            t,
            peers: peers.into_iter().map(|(_, p)| p).collect(),
            task_set: v.task_set,
            tasks: if v.task_set > 0 {
                v.tasks.clone()
            } else {
                Vec::new()
            },
        };
        self.sent[k].insert(t.to_bits(), tick.clone());
        tick
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fleet(n: u32, lockstep: bool) -> FleetClock {
        let vehicles = (1..=n)
            .map(|k| Vehicle::new(&format!("v{k}"), k, vec![[k, k + 10]]))
            .collect();
        FleetClock::new(vehicles, lockstep)
    }

    fn report(t: f64, x: f64) -> Report {
        Report {
            t,
            status: MissionStatus::Running,
            under_way: true,
            edges_done: (t / 100.0) as u32,
            waypoint: 1,
            heading_to: 1,
            t_available_s: 9000.0 - t,
            fixes: vec![FleetFix {
                sim_time_s: t,
                position: [x, 0.0, 10.0],
                velocity: [1.0, 0.0, 0.0],
            }],
            collected: Vec::new(),
            plan: Vec::new(),
            plan_ends: false,
            task_set: 0,
            adrift: false,
        }
    }

    fn ticks(d: Due) -> Vec<Tick> {
        match d {
            Due::Ticks(t) => t,
            other => panic!("expected ticks, got {other:?}"),
        }
    }

    #[test]
    fn a_lockstep_period_closes_only_when_every_vehicle_has_reported_it() {
        let mut c = fleet(3, true);
        c.on_report(0, report(5.0, 0.0));
        let mut v2 = report(5.0, 50.0);
        let at = |t: f64, x: f64| PathSample {
            t,
            pos: [x, 0.0, 10.0],
        };
        v2.plan = vec![at(5.0, 50.0), at(95.0, 140.0)];
        v2.plan_ends = true;
        c.on_report(1, v2);
        assert_eq!(c.due(), Due::Nothing);
        c.on_report(2, report(5.0, 20.0));
        let t = ticks(c.due());
        assert_eq!(t.len(), 3);
        // v1 hears v3 (20 m off) before v2 (50 m), and never itself; v2 with its plan.
        assert_eq!(
            t[0].peers.iter().map(|p| p.number).collect::<Vec<_>>(),
            [3, 2]
        );
        assert_eq!(t[0].peers[1].plan, vec![at(5.0, 50.0), at(95.0, 140.0)]);
        assert!(t[0].peers[1].plan_ends && !t[0].peers[0].plan_ends);
        assert!(t.iter().all(|t| t.t == 5.0));
        // Answered: nothing more until the next period is complete.
        assert_eq!(c.due(), Due::Nothing);
        c.on_report(0, report(10.0, 1.0));
        assert_eq!(c.due(), Due::Nothing);
    }

    #[test]
    fn a_vehicle_whose_mission_ended_leaves_the_barrier_and_the_ticks() {
        let mut c = fleet(2, true);
        c.on_report(0, report(5.0, 0.0));
        let mut end = report(3.0, 9.0);
        end.status = MissionStatus::Succeeded;
        c.on_report(1, end);
        let t = ticks(c.due());
        assert_eq!(t.len(), 1);
        assert!(t[0].peers.is_empty());
        c.on_report(0, report(10.0, 0.0));
        assert_eq!(ticks(c.due()).len(), 1);
        let mut end = report(12.0, 0.0);
        end.status = MissionStatus::Succeeded;
        c.on_report(0, end);
        assert!(c.over());
    }

    #[test]
    fn a_kill_holds_the_barrier_until_the_loss_is_seen_and_leaves_its_tasks_unflown() {
        let mut c = fleet(2, true);
        c.kill_at(1, LossTrigger::Waypoint(2));
        c.on_report(0, report(100.0, 0.0));
        c.on_report(1, report(100.0, 500.0));
        assert_eq!(ticks(c.due()).len(), 2);
        c.on_report(0, report(200.0, 0.0));
        let mut r = report(200.0, 500.0);
        r.collected = vec![[12, 2]];
        c.on_report(1, r);
        assert_eq!(c.due(), Due::Kill(vec![1]));
        assert_eq!(c.due(), Due::Nothing);
        let loss = c.on_link_down(1).expect("lost");
        assert!(loss.injected);
        assert_eq!(loss.time_s, 200.0);
        // Its task [2, 12] was collected (either way round): nothing left undone.
        assert!(loss.unflown.is_empty());
        let t = ticks(c.due());
        assert_eq!(t.len(), 1);
        assert_eq!(t[0].to, 0);
        assert!(t[0].peers.is_empty());
    }

    #[test]
    fn a_link_that_comes_back_holds_the_barrier_meanwhile_and_gets_its_tick_again() {
        let mut c = fleet(2, true);
        c.on_report(0, report(5.0, 0.0));
        c.on_report(1, report(5.0, 5.0));
        let sent = ticks(c.due());
        c.on_report(0, report(10.0, 0.0));
        assert_eq!(c.on_link_down(1), None);
        c.on_report(1, report(10.0, 5.0));
        // Silent: its report is not taken, the barrier holds.
        assert_eq!(c.due(), Due::Nothing);
        assert_eq!(c.on_link_up(1), Some(sent[1].clone()));
        c.on_report(1, report(10.0, 5.0));
        assert_eq!(ticks(c.due()).len(), 2);
        assert!(c.losses.is_empty());
    }

    #[test]
    fn a_cut_link_is_a_loss_and_back_it_catches_up_with_the_fleet_alone() {
        let mut c = fleet(2, true);
        c.cut_at(1, LossTrigger::SimTime(10.0), Some(20.0));
        c.on_report(0, report(5.0, 0.0));
        c.on_report(1, report(5.0, 500.0));
        assert_eq!(ticks(c.due()).len(), 2);
        c.on_report(0, report(10.0, 0.0));
        c.on_report(1, report(10.0, 500.0));
        assert_eq!(c.due(), Due::Cut(vec![1]));
        assert_eq!(
            c.due(),
            Due::Nothing,
            "the barrier holds while the link goes"
        );
        assert_eq!(c.on_link_down(1), None);
        let loss = c.on_gone(1).expect("lost once the link stays down");
        assert!(loss.injected);
        assert_eq!(loss.time_s, 10.0);
        // The fleet flies on without it; at 30 s (10 + 20) its link is restored and the
        // barrier waits for it.
        for t in [10.0, 15.0, 20.0, 25.0] {
            let sent = ticks(c.due());
            assert_eq!((sent.len(), sent[0].to, sent[0].t), (1, 0, t));
            c.on_report(0, report(t + 5.0, 0.0));
        }
        assert_eq!(c.due(), Due::Restore(vec![1]));
        assert_eq!(c.due(), Due::Nothing);
        assert!(!c.over());
        // Back, it sends again the report it waits on (10 s): it is answered alone, hearing
        // of nobody ahead of it in time, until it is at the fleet's time.
        c.on_report(1, report(10.0, 500.0));
        assert_eq!(c.rejoined, vec![1]);
        for t in [10.0, 15.0, 20.0, 25.0] {
            let sent = ticks(c.due());
            assert_eq!((sent.len(), sent[0].to, sent[0].t), (1, 1, t));
            assert!(sent[0].peers.is_empty(), "v1's fix is of 30 s: {sent:?}");
            assert_eq!(c.due(), Due::Nothing);
            c.on_report(1, report(t + 5.0, 500.0));
        }
        let both = ticks(c.due());
        assert_eq!(
            both.iter().map(|t| (t.to, t.t)).collect::<Vec<_>>(),
            [(0, 30.0), (1, 30.0)]
        );
        assert_eq!(both[1].peers.len(), 1);
        // Cut once: the same trigger met again is no cut.
        c.on_report(0, report(35.0, 0.0));
        c.on_report(1, report(35.0, 500.0));
        assert_eq!(ticks(c.due()).len(), 2);
    }

    #[test]
    fn a_cut_longer_than_the_rest_of_the_fleets_mission_ends_when_the_others_do() {
        let mut c = fleet(2, true);
        c.cut_at(1, LossTrigger::SimTime(5.0), Some(1e6));
        c.on_report(0, report(5.0, 0.0));
        c.on_report(1, report(5.0, 500.0));
        assert_eq!(c.due(), Due::Cut(vec![1]));
        c.on_link_down(1);
        c.on_gone(1).expect("lost");
        ticks(c.due());
        let mut end = report(10.0, 0.0);
        end.status = MissionStatus::Succeeded;
        c.on_report(0, end);
        assert_eq!(c.due(), Due::Restore(vec![1]), "nobody flies: back now");
        c.on_report(1, report(5.0, 500.0));
        let t = ticks(c.due());
        assert_eq!((t.len(), t[0].to, t[0].t), (1, 1, 5.0));
    }

    #[test]
    fn a_vehicle_that_goes_by_itself_is_lost_with_its_unflown_tasks() {
        let mut c = fleet(2, true);
        c.on_report(0, report(5.0, 0.0));
        c.on_report(1, report(5.0, 5.0));
        ticks(c.due());
        c.on_report(0, report(10.0, 0.0));
        assert_eq!(c.on_link_down(1), None);
        let loss = c.on_gone(1).expect("lost");
        assert!(!loss.injected);
        assert_eq!((loss.time_s, loss.unflown.clone()), (5.0, vec![[2, 12]]));
        // The survivor is answered without it; an ended vehicle's link going is no loss.
        assert_eq!(ticks(c.due()).len(), 1);
        let mut end = report(15.0, 0.0);
        end.status = MissionStatus::Succeeded;
        c.on_report(0, end);
        assert_eq!(c.on_gone(0), None);
        assert!(c.over());
    }

    #[test]
    fn a_replayed_report_gets_the_tick_it_had_then_and_moves_nothing() {
        let mut c = fleet(2, true);
        c.on_report(0, report(5.0, 0.0));
        c.on_report(1, report(5.0, 50.0));
        let first = ticks(c.due());
        c.on_report(0, report(10.0, 1.0));
        c.on_report(1, report(10.0, 49.0));
        ticks(c.due());
        // v1's emulator restarts from before 5 s: it reports 5 s again.
        let again = c
            .on_report(0, report(5.0, 0.0))
            .expect("the tick of 5 s again");
        assert_eq!(again, first[0]);
        // Its report of 10 s stays the one the barrier knows; nothing else is due.
        assert_eq!(c.vehicles[0].last.as_ref().map(|r| r.t), Some(10.0));
        assert_eq!(c.due(), Due::Nothing);
        // A report of a time not answered yet is no replay.
        c.on_report(0, report(15.0, 2.0));
        assert_eq!(c.on_report(0, report(15.0, 2.0)), None);
    }

    #[test]
    fn in_real_time_each_report_is_answered_with_the_others_latest() {
        let mut c = fleet(2, false);
        c.on_report(0, report(5.0, 0.0));
        let t = ticks(c.due());
        assert_eq!((t.len(), t[0].peers.len()), (1, 0));
        c.on_report(1, report(4.0, 3.0));
        let t = ticks(c.due());
        assert_eq!((t[0].to, t[0].peers[0].number), (1, 1));
        assert_eq!(c.due(), Due::Nothing);
    }

    #[test]
    fn in_real_time_a_final_report_is_answered_once() {
        let mut c = fleet(1, false);
        let mut end = report(50.0, 0.0);
        end.status = MissionStatus::Succeeded;
        c.on_report(0, end);
        let t = ticks(c.due());
        assert_eq!((t.len(), t[0].to, t[0].t), (1, 0, 50.0));
        assert_eq!(c.due(), Due::Nothing);
        assert!(c.over());
    }

    /// A report of a vehicle that lost the fleet's link and dropped its share (its own
    /// reduction `task_set`), listing `collected`.
    fn adrift(t: f64, task_set: u32, collected: Vec<[u32; 2]>) -> Report {
        Report {
            adrift: true,
            task_set,
            collected,
            ..report(t, 500.0)
        }
    }

    #[test]
    fn in_real_time_a_cut_vehicle_is_lost_after_the_grace_and_back_it_rejoins_by_reporting() {
        let mut c = fleet(2, false);
        c.cut_at(1, LossTrigger::SimTime(10.0), Some(20.0));
        c.on_report(0, report(5.0, 0.0));
        c.on_report(1, report(5.0, 500.0));
        assert_eq!(ticks(c.due()).len(), 2);
        c.on_report(0, report(10.0, 0.0));
        // Collected at 10 s, heard by the shore, never answered: it is cut.
        c.on_report(
            1,
            Report {
                collected: vec![[2, 12]],
                ..report(10.0, 500.0)
            },
        );
        assert_eq!(c.due(), Due::Cut(vec![1]));
        let t = ticks(c.due());
        assert_eq!(
            (t.len(), t[0].to),
            (1, 0),
            "no answer for a vehicle being cut"
        );
        assert_eq!(c.on_link_down(1), None);
        let loss = c.on_gone(1).expect("lost after the grace");
        assert!(loss.injected);
        // Its task was in its last report heard: collected, as far as the fleet knows.
        assert_eq!((loss.time_s, loss.unflown.len()), (10.0, 0));
        // The fleet's time is its newest report: restored at 30 s (10 + 20).
        c.on_report(0, report(20.0, 0.0));
        ticks(c.due());
        assert!(!c.over(), "the allocator waits for the cut to end");
        c.on_report(0, report(30.0, 0.0));
        assert_eq!(c.due(), Due::Restore(vec![1]));
        assert_eq!(c.vehicles[1].member, Member::Rejoining);
        assert_eq!(c.on_link_up(1), None);
        // Back: it gave up what it had collected since its last answer; that goes back.
        let back = adrift(40.0, 1, Vec::new());
        assert_eq!(c.on_adrift(1, &back), None, "lost already: no second loss");
        c.on_report(1, back);
        assert_eq!(c.rejoined, vec![1]);
        assert_eq!(c.vehicles[1].given_up, vec![[2, 12]]);
        assert_eq!(c.vehicles[1].member, Member::Flying);
        // Until it hears of its new share its reports say adrift: not a new loss.
        assert_eq!(c.on_adrift(1, &adrift(45.0, 1, Vec::new())), None);
        assert_eq!(c.losses.len(), 1);
    }

    /// Two vehicles in real time, v2's link cut at 10 s for 5 s, v1 answered at 10 s.
    fn cut_at_ten_for_five() -> FleetClock {
        let mut c = fleet(2, false);
        c.cut_at(1, LossTrigger::SimTime(10.0), Some(5.0));
        c.on_report(0, report(10.0, 0.0));
        c.on_report(1, report(10.0, 500.0));
        assert_eq!(c.due(), Due::Cut(vec![1]));
        ticks(c.due());
        c
    }

    #[test]
    fn in_real_time_a_vehicle_that_dropped_its_share_within_the_grace_says_so_and_rejoins() {
        let mut c = cut_at_ten_for_five();
        assert_eq!(c.on_link_down(1), None);
        c.on_report(0, report(15.0, 0.0));
        // Restored before the allocator gave up on it: it never left the fleet.
        assert_eq!(c.due(), Due::Restore(vec![1]));
        assert_eq!(c.vehicles[1].member, Member::Silent);
        assert_eq!(c.on_link_up(1), None, "no tick was sent at 10 s");
        assert_eq!(c.vehicles[1].member, Member::Flying);
        // But it had given up its share: lost at its report, its tasks handed on, back.
        let r = adrift(20.0, 1, Vec::new());
        let loss = c.on_adrift(1, &r).expect("a loss");
        assert!(loss.injected);
        assert_eq!((loss.time_s, loss.unflown.clone()), (20.0, vec![[2, 12]]));
        c.on_report(1, r);
        assert_eq!(c.rejoined, vec![1]);
        assert_eq!(c.on_adrift(1, &adrift(25.0, 1, Vec::new())), None);
        // A later reduction of its own (another lost link) is a loss again.
        assert!(c.on_adrift(1, &adrift(60.0, 3, Vec::new())).is_some());
        assert_eq!(c.losses.len(), 2);
    }

    #[test]
    fn in_real_time_a_restored_vehicle_that_never_comes_back_is_given_up() {
        let mut c = cut_at_ten_for_five();
        c.on_link_down(1);
        c.on_gone(1).expect("lost");
        let mut end = report(12.0, 0.0);
        end.status = MissionStatus::Succeeded;
        c.on_report(0, end);
        assert_eq!(c.due(), Due::Restore(vec![1]), "nobody flies: back now");
        assert!(!c.over());
        // Its stack ended while it was cut off: nobody reports, the allocator stops waiting.
        assert_eq!(c.on_gone(1), None);
        assert_eq!(c.losses.len(), 1);
        ticks(c.due());
        assert!(c.over());
    }
}
