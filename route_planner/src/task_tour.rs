//! Missions beyond the subset DP: the route as a tour over task edges, searched directly.
//!
//! A route that collects a task set C flies each task edge once, in some order and
//! direction, and joins consecutive ones (the start, the tasks, the destination) by paths
//! between their ends. Only those ends matter, so the search works on the **task graph**:
//! the start, the destination and the tasks' end waypoints, joined by shortest-time paths
//! ([`TaskMetric`]). Its size follows the tasks, not the waypoints: 200 tasks in a
//! 1000-waypoint complete graph are 402 ends and 160 000 distances, not 499 500 edges and
//! a cubic all-pairs table.
//!
//! The tour search ([`solve`]) is an iterated local search, deterministic for a seed:
//! cheapest-ratio insertion (weight per added second) builds a tour within T_available;
//! a descent then shortens it (segment reversal, relocation with either direction),
//! trades a task for a heavier one and inserts what the saved time allows. Perturbation
//! rounds remove a random block of tasks, or a few anywhere, rebuild without them and
//! descend; a round's result is kept as the best when it is better (more weight, or the
//! same weight sooner) and continued from when it is within a shrinking margin of the best
//! (record-to-record travel). The rounds stop at [`TourLimits`]: a count, and a number of
//! candidate moves looked at. Every accepted move is checked on the expanded waypoint
//! route, which must stay simple (criteria [3]–[4]).
//! Not in the paper: its PSO over waypoint priorities does not reach such sizes
//! (docs/ARCHITECTURE.md, "Large missions").

use std::cell::Cell;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap};

use rand::RngExt;
use shared_types::rng::Rng;

use crate::decode::{Decoded, TIME_EPS};
use crate::graph::{RouteGraph, ShortestPaths, ShortestTimes, Wp};

/// A key waypoint's source runs one Dijkstra instead of one A* per target once it has more
/// targets than this without a direct shortest edge.
const ASTAR_TARGETS: usize = 8;
/// Perturbation rounds continue from a tour whose weight is within this fraction of the
/// best (shrinking to 0 as the rounds run out), and from the best every
/// `RESTART_EVERY` rounds otherwise (record-to-record travel).
const RECORD_MARGIN: f64 = 0.03;
const RESTART_EVERY: u32 = 50;

/// Shortest times between the key waypoints (start, destination, task ends) and the
/// waypoints in between where a connection is not a single edge.
#[derive(Debug, Clone)]
pub struct TaskMetric {
    /// Waypoint → key index (`u32::MAX`: not a key).
    key_of: Vec<u32>,
    keys: Vec<Wp>,
    time: Vec<f64>,
    /// Interior waypoints of the connections that are not one edge.
    via: HashMap<(u32, u32), Vec<Wp>>,
}

impl TaskMetric {
    /// Distances between `keys` on the usable graph (excluded waypoints are never passed).
    pub fn new(g: &RouteGraph, keys: &[Wp]) -> TaskMetric {
        let mut key_of = vec![u32::MAX; g.len()];
        let mut list = Vec::with_capacity(keys.len());
        for &k in keys {
            if key_of[k] == u32::MAX {
                key_of[k] = list.len() as u32;
                list.push(k);
            }
        }
        let k = list.len();
        let mut m = TaskMetric {
            key_of,
            time: vec![f64::INFINITY; k * k],
            keys: list,
            via: HashMap::new(),
        };
        let mut search = PathSearch::new(g.len());
        for i in 0..k {
            let a = m.keys[i];
            m.time[i * k + i] = 0.0;
            let mut pending = Vec::new();
            for j in 0..k {
                let b = m.keys[j];
                if i == j {
                    continue;
                }
                if g.direct_is_shortest(a, b) {
                    m.time[i * k + j] = g.time(a, b);
                } else {
                    pending.push(j);
                }
            }
            if pending.is_empty() {
                continue;
            }
            let astar = pending.len() <= ASTAR_TARGETS && g.geometry().is_some();
            if !astar {
                search.run(g, a, None);
            }
            for j in pending {
                let b = m.keys[j];
                if astar {
                    search.run(g, a, Some(b));
                }
                if let Some((t, path)) = search.path_to(b) {
                    m.time[i * k + j] = t;
                    if path.len() > 2 {
                        m.via
                            .insert((i as u32, j as u32), path[1..path.len() - 1].to_vec());
                    }
                }
            }
        }
        m
    }

    fn index(&self, w: Wp) -> usize {
        self.key_of[w] as usize
    }

    /// Waypoints strictly between key waypoints `a` and `b` on their shortest connection.
    pub fn interior(&self, a: Wp, b: Wp) -> &[Wp] {
        if self.via.is_empty() {
            return &[];
        }
        self.via
            .get(&(self.key_of[a], self.key_of[b]))
            .map_or(&[], |v| v.as_slice())
    }
}

impl ShortestPaths for TaskMetric {
    /// `a` and `b` must be key waypoints.
    fn path(&self, a: Wp, b: Wp) -> Option<Vec<Wp>> {
        if !self.time(a, b).is_finite() {
            return None;
        }
        if a == b {
            return Some(vec![a]);
        }
        let mut p = vec![a];
        p.extend_from_slice(self.interior(a, b));
        p.push(b);
        Some(p)
    }
}

impl ShortestTimes for TaskMetric {
    /// `a` and `b` must be key waypoints.
    #[inline]
    fn time(&self, a: Wp, b: Wp) -> f64 {
        self.time[self.index(a) * self.keys.len() + self.index(b)]
    }
}

/// Dijkstra (or A* towards one target, with the straight-line bound as its heuristic) over
/// the usable graph, with buffers reused between sources.
struct PathSearch {
    dist: Vec<f64>,
    pred: Vec<Wp>,
    done: Vec<bool>,
    touched: Vec<Wp>,
    heap: BinaryHeap<Entry>,
}

#[derive(PartialEq)]
struct Entry(f64, Wp);
impl Eq for Entry {}
impl Ord for Entry {
    fn cmp(&self, o: &Self) -> Ordering {
        // Smallest first; ties by waypoint so the search order is the same on every host.
        o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
    }
}
impl PartialOrd for Entry {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

impl PathSearch {
    fn new(n: usize) -> PathSearch {
        PathSearch {
            dist: vec![f64::INFINITY; n],
            pred: vec![usize::MAX; n],
            done: vec![false; n],
            touched: Vec::new(),
            heap: BinaryHeap::new(),
        }
    }

    /// Settle from `src`: everything, or until `target` is settled (A*).
    fn run(&mut self, g: &RouteGraph, src: Wp, target: Option<Wp>) {
        for &v in &self.touched {
            self.dist[v] = f64::INFINITY;
            self.pred[v] = usize::MAX;
            self.done[v] = false;
        }
        self.touched.clear();
        self.heap.clear();
        let h = |v: Wp| match (target, g.geometry()) {
            (Some(t), Some(geo)) => geo.lower_bound(v, t),
            _ => 0.0,
        };
        self.dist[src] = 0.0;
        self.touched.push(src);
        self.heap.push(Entry(h(src), src));
        while let Some(Entry(_, u)) = self.heap.pop() {
            if self.done[u] {
                continue;
            }
            self.done[u] = true;
            if Some(u) == target {
                return;
            }
            let du = self.dist[u];
            for &v in g.neighbours(u) {
                let t = du + g.time(u, v);
                if t < self.dist[v] {
                    if self.dist[v].is_infinite() {
                        self.touched.push(v);
                    }
                    self.dist[v] = t;
                    self.pred[v] = u;
                    self.heap.push(Entry(t + h(v), v));
                }
            }
        }
    }

    /// Time and waypoints (both ends included) of the shortest path found to `b`.
    fn path_to(&self, b: Wp) -> Option<(f64, Vec<Wp>)> {
        if !self.done[b] {
            return None;
        }
        let mut path = vec![b];
        let mut u = b;
        while self.pred[u] != usize::MAX {
            u = self.pred[u];
            path.push(u);
        }
        path.reverse();
        Some((self.dist[b], path))
    }
}

/// The quickest path from `a` to `b` on the usable graph (both ends included).
pub fn quickest_path(g: &RouteGraph, a: Wp, b: Wp) -> Option<Vec<Wp>> {
    let mut s = PathSearch::new(g.len());
    s.run(g, a, Some(b));
    s.path_to(b).map(|(_, p)| p)
}

/// A task in the tour and the direction it is flown in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Slot {
    task: u32,
    reversed: bool,
}

#[derive(Debug, Clone, PartialEq)]
struct Tour {
    seq: Vec<Slot>,
    time: f64,
    weight: f64,
}

impl Tour {
    fn better_than(&self, o: &Tour) -> bool {
        self.weight > o.weight + 1e-9
            || (self.weight + 1e-9 >= o.weight && self.time < o.time - 1e-6)
    }
}

/// Settings of [`solve`].
#[derive(Debug, Clone, Copy)]
pub struct TourLimits {
    /// Perturbation rounds after the first descent, at most.
    pub kicks: u32,
    /// No further round once this many candidate moves were looked at (small missions
    /// get more rounds than large ones for the same work; counted, not timed, so the
    /// result is the same on every host).
    pub work: u64,
}

struct Search<'a> {
    g: &'a RouteGraph,
    m: &'a TaskMetric,
    /// (a, b, weight) with a < b.
    tasks: Vec<(Wp, Wp, f64)>,
    start: Wp,
    dest: Wp,
    t_available: f64,
    /// Expanded-route membership: `mark[w] == stamp` while checking one candidate.
    mark: Vec<u32>,
    stamp: u32,
    /// Waypoints of the current tour's expanded route.
    used: Vec<bool>,
    /// Candidate moves looked at (the deterministic measure of the search's work).
    work: Cell<u64>,
}

impl<'a> Search<'a> {
    #[inline]
    fn count(&self, moves: u64) {
        self.work.set(self.work.get() + moves);
    }
    fn ends(&self, s: Slot) -> (Wp, Wp) {
        let (a, b, _) = self.tasks[s.task as usize];
        if s.reversed { (b, a) } else { (a, b) }
    }
    fn tau(&self, s: Slot) -> f64 {
        let (en, ex) = self.ends(s);
        self.g.time(en, ex)
    }
    fn d(&self, a: Wp, b: Wp) -> f64 {
        self.m.time(a, b)
    }
    /// The exit before gap `p` (the start for p = 0).
    fn before(&self, seq: &[Slot], p: usize) -> Wp {
        if p == 0 {
            self.start
        } else {
            self.ends(seq[p - 1]).1
        }
    }
    /// The entry after gap `p` (the destination for p = len).
    fn after(&self, seq: &[Slot], p: usize) -> Wp {
        seq.get(p).map_or(self.dest, |&s| self.ends(s).0)
    }

    fn time_of(&self, seq: &[Slot]) -> f64 {
        let mut t = 0.0;
        let mut x = self.start;
        for &s in seq {
            let (en, ex) = self.ends(s);
            t += self.d(x, en) + self.tau(s);
            x = ex;
        }
        t + self.d(x, self.dest)
    }

    /// The waypoint route of `seq`, `None` when it would enter a waypoint twice.
    fn expand(&mut self, seq: &[Slot]) -> Option<Vec<Wp>> {
        self.stamp = self.stamp.wrapping_add(1);
        if self.stamp == 0 {
            self.mark.fill(0);
            self.stamp = 1;
        }
        let stamp = self.stamp;
        let mut route = Vec::with_capacity(2 * seq.len() + 2);
        let visit = |w: Wp, mark: &mut Vec<u32>, route: &mut Vec<Wp>| -> Option<()> {
            if mark[w] == stamp {
                return None;
            }
            mark[w] = stamp;
            route.push(w);
            Some(())
        };
        let mut mark = std::mem::take(&mut self.mark);
        let result = (|| {
            visit(self.start, &mut mark, &mut route)?;
            let mut x = self.start;
            let stops = seq
                .iter()
                .flat_map(|&s| {
                    let (en, ex) = self.ends(s);
                    [(en, true), (ex, false)]
                })
                .chain(std::iter::once((self.dest, true)));
            for (w, joined) in stops {
                if joined {
                    if w == x {
                        continue;
                    }
                    for &v in self.m.interior(x, w) {
                        visit(v, &mut mark, &mut route)?;
                    }
                }
                visit(w, &mut mark, &mut route)?;
                x = w;
            }
            Some(())
        })();
        self.mark = mark;
        result.map(|()| route)
    }

    /// Accept `seq` as the tour when its expanded route is simple.
    fn adopt(&mut self, tour: &mut Tour, seq: Vec<Slot>) -> bool {
        let Some(route) = self.expand(&seq) else {
            return false;
        };
        self.used.fill(false);
        for &w in &route {
            self.used[w] = true;
        }
        tour.time = self.time_of(&seq);
        tour.weight = seq.iter().map(|s| self.tasks[s.task as usize].2).sum();
        tour.seq = seq;
        true
    }

    /// The cheapest gap for task `k` (either direction) in `seq`: (added time, gap, slot).
    /// For one task the best weight per added second is the least added time.
    fn cheapest_gap(&self, seq: &[Slot], k: usize) -> Option<(f64, usize, Slot)> {
        let mut best: Option<(f64, usize, Slot)> = None;
        for reversed in [false, true] {
            let s = Slot {
                task: k as u32,
                reversed,
            };
            for p in 0..=seq.len() {
                if let Some(delta) = self.insertion_delta(seq, p, s)
                    && best.is_none_or(|b| delta < b.0)
                {
                    best = Some((delta, p, s));
                }
            }
        }
        best
    }

    /// Added time of `s` in gap `p`, `None` when its ends are in the route already (other
    /// than where they join it).
    #[inline]
    fn insertion_delta(&self, seq: &[Slot], p: usize, s: Slot) -> Option<f64> {
        self.count(1);
        let (en, ex) = self.ends(s);
        let (x, y) = (self.before(seq, p), self.after(seq, p));
        if x == y || (self.used[en] && en != x) || (self.used[ex] && ex != y) {
            return None;
        }
        Some(self.d(x, en) + self.tau(s) + self.d(ex, y) - self.d(x, y))
    }

    /// Cheapest-ratio insertion (weight per added second) until nothing more fits; tasks
    /// with `banned` set are not inserted. Each task's cheapest gap is kept between rounds
    /// and looked at again only where an insertion changed it.
    fn fill(&mut self, tour: &mut Tour, banned: &[bool]) {
        let m = self.tasks.len();
        let mut out = banned.to_vec();
        for s in &tour.seq {
            out[s.task as usize] = true;
        }
        let mut best: Vec<Option<(f64, usize, Slot)>> = (0..m)
            .map(|k| {
                if out[k] {
                    None
                } else {
                    self.cheapest_gap(&tour.seq, k)
                }
            })
            .collect();
        loop {
            let slack = self.t_available + TIME_EPS - tour.time;
            let mut pick: Option<(f64, usize)> = None;
            for (k, b) in best.iter().enumerate() {
                if let Some((delta, _, _)) = *b
                    && !out[k]
                    && delta <= slack
                {
                    let ratio = self.tasks[k].2 / delta.max(1e-9);
                    // Ties: the lower task index (the scan order), the same on every host.
                    if pick.is_none_or(|p| ratio > p.0) {
                        pick = Some((ratio, k));
                    }
                }
            }
            let Some((_, k)) = pick else { return };
            let Some((_, p, s)) = best[k] else { return };
            let mut seq = tour.seq.clone();
            seq.insert(p, s);
            out[k] = true;
            best[k] = None;
            if !self.adopt(tour, seq) {
                // Its connections pass waypoints of the route: not in this fill.
                continue;
            }
            let (en, ex) = self.ends(s);
            for (j, entry) in best.iter_mut().enumerate() {
                let Some((delta, q, c)) = *entry else {
                    continue;
                };
                let (cen, cex) = self.ends(c);
                let touched = q == p
                    || [cen, cex].iter().any(|v| *v == en || *v == ex)
                    || !self.m.via.is_empty();
                *entry = if touched {
                    self.cheapest_gap(&tour.seq, j)
                } else {
                    // The gaps after p moved one on; p's old gap became p and p + 1.
                    let mut b = (delta, if q > p { q + 1 } else { q }, c);
                    for gap in [p, p + 1] {
                        for reversed in [false, true] {
                            let c2 = Slot { reversed, ..c };
                            if let Some(delta) = self.insertion_delta(&tour.seq, gap, c2)
                                && delta < b.0
                            {
                                b = (delta, gap, c2);
                            }
                        }
                    }
                    Some(b)
                };
            }
        }
    }

    /// Descent: shorten, upgrade, refill, until no move helps.
    fn descend(&mut self, tour: &mut Tour) {
        let none = vec![false; self.tasks.len()];
        loop {
            let before = tour.clone();
            self.reverse_segments(tour);
            self.relocate(tour);
            self.upgrade(tour);
            self.fill(tour, &none);
            if !tour.better_than(&before) {
                return;
            }
        }
    }

    /// 2-opt on the task order: fly a block of tasks backwards (each one reversed), when
    /// that is quicker. Times are asymmetric (the current), so the block's own time changes
    /// too: prefix sums of its forward and backward times make each candidate O(1).
    fn reverse_segments(&mut self, tour: &mut Tour) {
        let mut improved = true;
        while improved {
            improved = false;
            let seq = tour.seq.clone();
            let n = seq.len();
            // fwd[q]: time from the entry of slot 0 to the exit of slot q as flown;
            // bwd[q]: the same stretch flown backwards, from exit q to entry 0.
            let mut fwd = vec![0.0; n];
            let mut bwd = vec![0.0; n];
            for q in 0..n {
                let s = seq[q];
                let (en, ex) = self.ends(s);
                let (join_f, join_b) = if q == 0 {
                    (0.0, 0.0)
                } else {
                    let pex = self.ends(seq[q - 1]).1;
                    (fwd[q - 1] + self.d(pex, en), bwd[q - 1] + self.d(en, pex))
                };
                fwd[q] = join_f + self.tau(s);
                bwd[q] = join_b + self.g.time(ex, en);
            }
            self.count((n * n / 2) as u64);
            'outer: for i in 0..n {
                let (en_i, _) = self.ends(seq[i]);
                let x = self.before(&seq, i);
                for j in i + 1..n {
                    let (_, ex_j) = self.ends(seq[j]);
                    let y = self.after(&seq, j + 1);
                    let (f_ij, b_ij) = if i == 0 {
                        (fwd[j], bwd[j])
                    } else {
                        // The stretch i..j: fwd[j] − fwd[i−1] − the join into i.
                        let pex = self.ends(seq[i - 1]).1;
                        (
                            fwd[j] - fwd[i - 1] - self.d(pex, en_i),
                            bwd[j] - bwd[i - 1] - self.d(en_i, pex),
                        )
                    };
                    let old = self.d(x, en_i) + f_ij + self.d(ex_j, y);
                    let new = self.d(x, ex_j) + b_ij + self.d(en_i, y);
                    if new < old - 1e-6 {
                        let mut cand = seq.clone();
                        cand[i..=j].reverse();
                        for s in &mut cand[i..=j] {
                            s.reversed = !s.reversed;
                        }
                        if self.time_of(&cand) < tour.time - 1e-6 && self.adopt(tour, cand) {
                            improved = true;
                            break 'outer;
                        }
                    }
                }
            }
        }
    }

    /// Move one task (either direction) to the gap where it costs least, when quicker.
    fn relocate(&mut self, tour: &mut Tour) {
        let mut improved = true;
        while improved {
            improved = false;
            for i in 0..tour.seq.len() {
                let s = tour.seq[i];
                let (en, ex) = self.ends(s);
                let (x, y) = (self.before(&tour.seq, i), self.after(&tour.seq, i + 1));
                let base = tour.time - (self.d(x, en) + self.tau(s) + self.d(ex, y)) + self.d(x, y);
                let mut rest = tour.seq.clone();
                rest.remove(i);
                self.count(2 * tour.seq.len() as u64);
                let mut best: Option<(f64, usize, Slot)> = None;
                for reversed in [false, true] {
                    let c = Slot { reversed, ..s };
                    let (en, ex) = self.ends(c);
                    for p in 0..=rest.len() {
                        let (x, y) = (self.before(&rest, p), self.after(&rest, p));
                        let t = base + self.d(x, en) + self.tau(c) + self.d(ex, y) - self.d(x, y);
                        if t < tour.time - 1e-6 && best.is_none_or(|b| t < b.0) {
                            best = Some((t, p, c));
                        }
                    }
                }
                if let Some((_, p, c)) = best {
                    rest.insert(p, c);
                    if self.adopt(tour, rest) {
                        improved = true;
                        break;
                    }
                }
            }
        }
    }

    /// Replace a task by a heavier one that fits in its place.
    fn upgrade(&mut self, tour: &mut Tour) {
        let mut in_tour = vec![false; self.tasks.len()];
        for s in &tour.seq {
            in_tour[s.task as usize] = true;
        }
        let mut i = 0;
        while i < tour.seq.len() {
            let old = tour.seq[i];
            let (oen, oex) = self.ends(old);
            let (x, y) = (self.before(&tour.seq, i), self.after(&tour.seq, i + 1));
            let old_cost = self.d(x, oen) + self.tau(old) + self.d(oex, y);
            let w_old = self.tasks[old.task as usize].2;
            let mut best: Option<(f64, f64, Slot)> = None;
            self.count(2 * self.tasks.len() as u64);
            for (k, &(_, _, w)) in self.tasks.iter().enumerate() {
                if in_tour[k] || w <= w_old + 1e-9 {
                    continue;
                }
                for reversed in [false, true] {
                    let s = Slot {
                        task: k as u32,
                        reversed,
                    };
                    let (en, ex) = self.ends(s);
                    // The old task's own ends are free for the new one.
                    let free = |v: Wp| !self.used[v] || v == oen || v == oex;
                    if !(free(en) || en == x) || !(free(ex) || ex == y) {
                        continue;
                    }
                    let t = tour.time - old_cost + self.d(x, en) + self.tau(s) + self.d(ex, y);
                    if t <= self.t_available + TIME_EPS
                        && best.is_none_or(|b| w > b.0 + 1e-9 || (w + 1e-9 >= b.0 && t < b.1))
                    {
                        best = Some((w, t, s));
                    }
                }
            }
            if let Some((_, _, s)) = best {
                let mut seq = tour.seq.clone();
                seq[i] = s;
                if self.adopt(tour, seq) {
                    in_tour[old.task as usize] = false;
                    in_tour[s.task as usize] = true;
                    continue;
                }
            }
            i += 1;
        }
    }
}

/// The tour search of the module docs on graph `g` from `start` to `dest` within
/// `t_available`, over `metric` (built with at least those ends as keys). `None` when not
/// even the way home fits.
pub fn solve(
    g: &RouteGraph,
    metric: &TaskMetric,
    start: Wp,
    dest: Wp,
    t_available: f64,
    limits: TourLimits,
    rng: &mut Rng,
) -> Option<Decoded> {
    if metric.time(start, dest) > t_available + TIME_EPS {
        return None;
    }
    let mut s = Search {
        g,
        m: metric,
        tasks: g.tasks(),
        start,
        dest,
        t_available,
        mark: vec![0; g.len()],
        stamp: 0,
        used: vec![false; g.len()],
        work: Cell::new(0),
    };
    let mut best = Tour {
        seq: Vec::new(),
        time: 0.0,
        weight: 0.0,
    };
    if !s.adopt(&mut best, Vec::new()) {
        return None;
    }
    let none = vec![false; s.tasks.len()];
    s.fill(&mut best, &none);
    s.descend(&mut best);
    let mut current = best.clone();
    for kick in 0..limits.kicks {
        if current.seq.is_empty() || s.work.get() >= limits.work {
            break;
        }
        let len = current.seq.len();
        let mut seq = current.seq.clone();
        let mut banned = vec![false; s.tasks.len()];
        if kick % 2 == 0 {
            // A block of consecutive tasks: room for a different way through that stretch.
            let block = 1 + rng.random_range(0..len.div_ceil(4).max(1));
            let at = rng.random_range(0..=len - block.min(len));
            for r in seq.drain(at..(at + block).min(len)) {
                banned[r.task as usize] = true;
            }
        } else {
            // A few tasks anywhere.
            for _ in 0..(1 + rng.random_range(0..3usize)).min(seq.len()) {
                let r = seq.remove(rng.random_range(0..seq.len()));
                banned[r.task as usize] = true;
            }
        }
        let mut cand = current.clone();
        if !s.adopt(&mut cand, seq) {
            continue;
        }
        s.fill(&mut cand, &banned);
        s.descend(&mut cand);
        // Walk on plateaus (the same weight, even if slower) so the next kick starts
        // elsewhere; keep the best seen.
        if cand.better_than(&best) {
            best = cand.clone();
        }
        // Record-to-record travel: accept what is within a shrinking margin of the best.
        let done = (f64::from(kick) / f64::from(limits.kicks))
            .max(s.work.get() as f64 / limits.work as f64)
            .min(1.0);
        let margin = RECORD_MARGIN * best.weight * (1.0 - done);
        if cand.weight + margin + 1e-9 >= best.weight {
            current = cand;
        } else if kick % RESTART_EVERY == 0 {
            current = best.clone();
        }
    }
    let route = s.expand(&best.seq)?;
    let (time, weight) = g.evaluate(&route)?;
    Some(Decoded {
        route,
        time,
        weight,
    })
}
