//! Local search on the task sequence of a route, used by the PSO router as a memetic step.
//!
//! A route is reduced to the ordered, oriented list of task edges it traverses; the
//! waypoints between tasks are re-joined by shortest-time paths. Moves: insert a task, remove
//! one, replace one by another, relocate one, flip its direction. A move is taken when it
//! raises the weight within T_available, or keeps the weight and shortens the route (which
//! leaves room for later insertions). The result is written back into the swarm as a
//! priority vector that decodes to exactly that route ([`encode_route`]), so the swarm
//! learns from it (Lamarckian learning).

use rand::RngExt;
use shared_types::rng::Rng;

use crate::decode::TIME_EPS;
use crate::graph::{AllPairs, RouteGraph, Wp};

pub struct TaskSequenceSearch<'a> {
    g: &'a RouteGraph,
    ap: AllPairs,
    tasks: Vec<(Wp, Wp, f64)>,
    start: Wp,
    dest: Wp,
    t_available: f64,
    /// Evaluations made (for accounting).
    pub evaluations: u64,
}

impl<'a> TaskSequenceSearch<'a> {
    pub fn new(g: &'a RouteGraph, start: Wp, dest: Wp, t_available: f64) -> Self {
        TaskSequenceSearch {
            ap: g.all_pairs(),
            tasks: g.tasks(),
            g,
            start,
            dest,
            t_available,
            evaluations: 0,
        }
    }

    /// (entry, exit) of task `k` run forwards (`o = 0`, a→b) or backwards.
    fn ends(&self, k: usize, o: usize) -> (Wp, Wp) {
        let (a, b, _) = self.tasks[k];
        if o == 1 { (b, a) } else { (a, b) }
    }

    /// The tasks a route traverses, in order.
    pub fn sequence_of(&self, route: &[Wp]) -> Vec<usize> {
        route
            .windows(2)
            .filter_map(|p| {
                self.tasks
                    .iter()
                    .position(|&(a, b, _)| (a, b) == (p[0], p[1]) || (b, a) == (p[0], p[1]))
            })
            .collect()
    }

    /// Directions of the tasks of `seq` that make the quickest route (a two-state dynamic
    /// programme along the sequence; connections are shortest paths). Returns that route's
    /// time and fills `orient` (1 = task run b→a).
    fn orient(&self, seq: &[usize], orient: &mut [u8]) -> f64 {
        let k = seq.len();
        if k == 0 {
            return self.ap.time(self.start, self.dest);
        }
        let mut cost = [[f64::INFINITY; 2]; MAX_SEQ];
        let mut from = [[0u8; 2]; MAX_SEQ];
        for (o, c) in cost[0].iter_mut().enumerate() {
            let (en, ex) = self.ends(seq[0], o);
            *c = self.ap.time(self.start, en) + self.g.time(en, ex);
        }
        for i in 1..k {
            for o in 0..2 {
                let (en, ex) = self.ends(seq[i], o);
                for po in 0..2 {
                    let (_, pex) = self.ends(seq[i - 1], po);
                    let c = cost[i - 1][po] + self.ap.time(pex, en) + self.g.time(en, ex);
                    if c < cost[i][o] {
                        cost[i][o] = c;
                        from[i][o] = po as u8;
                    }
                }
            }
        }
        let end = |o: usize| cost[k - 1][o] + self.ap.time(self.ends(seq[k - 1], o).1, self.dest);
        let mut o = if end(1) < end(0) { 1 } else { 0 };
        let time = end(o);
        for i in (0..k).rev() {
            orient[i] = o as u8;
            o = from[i][o] as usize;
        }
        time
    }

    /// The quickest simple route running `seq` in order (see [`Self::orient`]), if any.
    pub fn route_of(&self, seq: &[usize]) -> Option<Vec<Wp>> {
        if seq.len() > MAX_SEQ {
            return None;
        }
        let mut orient = [0u8; MAX_SEQ];
        self.orient(seq, &mut orient);
        let mut route = vec![self.start];
        let mut seen = vec![false; self.g.len()];
        seen[self.start] = true;
        let mut x = self.start;
        for (i, &t) in seq.iter().enumerate() {
            let (en, ex) = self.ends(t, usize::from(orient[i]));
            let path = self.ap.path(x, en)?;
            for &v in path[1..].iter().chain(std::iter::once(&ex)) {
                if seen[v] {
                    return None;
                }
                seen[v] = true;
                route.push(v);
            }
            x = ex;
        }
        let path = self.ap.path(x, self.dest)?;
        for &v in &path[1..] {
            if seen[v] {
                return None;
            }
            route.push(v);
        }
        (route.last() == Some(&self.dest)).then_some(route)
    }

    /// (time, weight) of a sequence, if it forms a valid route within T_available.
    /// Allocation-free: orientations by the same DP as [`Self::route_of`], waypoints tracked
    /// in a bitmask (n ≤ 64).
    fn eval(&mut self, seq: &[usize]) -> Option<(f64, f64)> {
        self.evaluations += 1;
        let k = seq.len();
        let mut orient = [0u8; MAX_SEQ];
        let time = self.orient(seq, &mut orient);
        if time > self.t_available + TIME_EPS {
            return None;
        }
        // Walk the route: distinct waypoints, and the weight it collects.
        let mut seen: u64 = 1 << self.start;
        let mut weight = 0.0;
        let mut x = self.start;
        let visit = |from: Wp, to: Wp, seen: &mut u64, weight: &mut f64| -> Option<()> {
            if from == to {
                return Some(());
            }
            if self.g.has_edge(from, to) && self.g.time(from, to) <= self.ap.time(from, to) + 1e-9 {
                if *seen & (1 << to) != 0 {
                    return None;
                }
                *seen |= 1 << to;
                *weight += self.g.weight(from, to);
                return Some(());
            }
            let path = self.ap.path(from, to)?;
            for p in path.windows(2) {
                if *seen & (1 << p[1]) != 0 {
                    return None;
                }
                *seen |= 1 << p[1];
                *weight += self.g.weight(p[0], p[1]);
            }
            Some(())
        };
        for (i, &t) in seq.iter().enumerate() {
            let (en, ex) = self.ends(t, orient[i] as usize);
            if en == self.dest || (x != en && seen & (1 << en) != 0) {
                return None;
            }
            visit(x, en, &mut seen, &mut weight)?;
            visit(en, ex, &mut seen, &mut weight)?;
            if ex == self.dest && i + 1 < k {
                return None;
            }
            x = ex;
        }
        visit(x, self.dest, &mut seen, &mut weight)?;
        Some((time, weight))
    }

    /// More weight, or the same weight in less time.
    fn better(a: (f64, f64), b: (f64, f64)) -> bool {
        a.1 > b.1 + 1e-9 || (a.1 + 1e-9 >= b.1 && a.0 < b.0 - 1e-6)
    }

    /// Descent until no move helps; returns the sequence and its score. Without `rng` it
    /// takes the best improving move each time; with one it takes a random improving move
    /// (used after a perturbation, so the search does not fall back into the same optimum).
    pub fn improve(
        &mut self,
        mut seq: Vec<usize>,
        mut rng: Option<&mut Rng>,
    ) -> Option<(Vec<usize>, f64, f64)> {
        if seq.len() > MAX_SEQ || self.g.len() > 64 {
            return None;
        }
        let mut cur = self.eval(&seq)?;
        let m = self.tasks.len();
        let mut cand: Vec<usize> = Vec::with_capacity(m + 1);
        loop {
            let mut best: Option<(Move, (f64, f64))> = None;
            let mut improving: Vec<(Move, (f64, f64))> = Vec::new();
            let randomised = rng.is_some();
            let mut consider =
                |mv: Move, score: Option<(f64, f64)>, best: &mut Option<(Move, (f64, f64))>| {
                    if let Some(score) = score {
                        if randomised {
                            if Self::better(score, cur) {
                                improving.push((mv, score));
                            }
                        } else if Self::better(score, best.map_or(cur, |b| b.1)) {
                            *best = Some((mv, score));
                        }
                    }
                };
            let len = seq.len();
            for k in 0..m {
                if seq.contains(&k) {
                    continue;
                }
                if len < MAX_SEQ {
                    for pos in 0..=len {
                        cand.clear();
                        cand.extend_from_slice(&seq[..pos]);
                        cand.push(k);
                        cand.extend_from_slice(&seq[pos..]);
                        let s = self.eval(&cand);
                        consider(Move::Insert(pos, k), s, &mut best);
                    }
                }
                for pos in 0..len {
                    cand.clear();
                    cand.extend_from_slice(&seq);
                    cand[pos] = k;
                    let s = self.eval(&cand);
                    consider(Move::Replace(pos, k), s, &mut best);
                }
            }
            for pos in 0..len {
                cand.clear();
                cand.extend_from_slice(&seq);
                cand.remove(pos);
                let s = self.eval(&cand);
                consider(Move::Remove(pos), s, &mut best);
                for to in 0..len {
                    if to != pos {
                        cand.clear();
                        cand.extend_from_slice(&seq);
                        let it = cand.remove(pos);
                        cand.insert(to, it);
                        let s = self.eval(&cand);
                        consider(Move::Relocate(pos, to), s, &mut best);
                    }
                }
            }
            if let Some(r) = rng.as_deref_mut().filter(|_| !improving.is_empty()) {
                best = Some(improving[r.random_range(0..improving.len())]);
            }
            match best {
                Some((mv, score)) => {
                    match mv {
                        Move::Insert(pos, k) => seq.insert(pos, k),
                        Move::Replace(pos, k) => seq[pos] = k,
                        Move::Remove(pos) => {
                            seq.remove(pos);
                        }
                        Move::Relocate(pos, to) => {
                            let it = seq.remove(pos);
                            seq.insert(to, it);
                        }
                    }
                    cur = score;
                }
                None => return Some((seq, cur.0, cur.1)),
            }
        }
    }
}

/// Longest task sequence the search handles: it serves the PSO on graphs of up to 64
/// waypoints (bit sets in a word); larger missions use [`crate::task_tour`].
const MAX_SEQ: usize = 32;

#[derive(Debug, Clone, Copy)]
enum Move {
    Insert(usize, usize),
    Replace(usize, usize),
    Remove(usize),
    Relocate(usize, usize),
}

/// A priority vector that the decoder turns into exactly `route`: priorities decrease along
/// the route and every other waypoint gets the lowest value. From each route waypoint the
/// next one is then the highest-priority unvisited neighbour, and it passes the time check
/// because the rest of the route reaches the destination in time.
pub fn encode_route(route: &[Wp], n: usize, bound: f64) -> Vec<f64> {
    let mut p = vec![-bound; n];
    let step = bound / (n as f64 + 1.0);
    for (i, &v) in route.iter().enumerate() {
        p[v] = bound - step * i as f64;
    }
    p
}
