//! Exact route solver: proven maximum task weight within T_available.
//!
//! 1. **Relaxation (upper bound).** A route that collects task set C traverses C's edges in
//!    some order and orientation, joined by paths no shorter than the shortest-time metric.
//!    A dynamic programme over task subsets on that metric gives, for every subset, the least
//!    time any route collecting it can take; the heaviest subset that fits T_available bounds
//!    the optimum from above.
//! 2. **Realisation.** Subsets are tried heaviest first; a depth-first search over orders and
//!    orientations (best-first, pruned by the DP bound) joins tasks by shortest paths and keeps
//!    the route simple (criteria [3]–[4]). The first subset that can be realised is optimal.
//! 3. **Proof.** When the usable graph is *metric-complete* (every pair joined by an edge that
//!    is itself a shortest path — the complete Euclidean graph, also after re-planning removes
//!    visited waypoints) the search in 2 is exhaustive: any valid route can be shortcut to
//!    direct connections without repeating a waypoint, so a subset the search cannot realise
//!    has no valid route. Otherwise, or when the node budget runs out, the result is reported
//!    as not proven unless it reaches the DP upper bound.
//!
//! Afterwards the route is padded with detour waypoints to use the remaining time (paper:
//! minimum remaining time, but not zero); padding never removes a task.

use crate::decode::{Decoded, TIME_EPS};
use crate::graph::{AllPairs, RouteGraph, ShortestPaths, Wp};

/// Largest task count for the subset DP (2^m · 2m states).
pub const MAX_DP_TASKS: usize = 16;

#[derive(Debug, Clone)]
pub struct ExactOutcome {
    pub best: Decoded,
    /// The weight is proven maximal.
    pub proven: bool,
    /// Upper bound on the achievable weight from the relaxation.
    pub upper_bound: f64,
    pub search_nodes: u64,
}

#[derive(Debug, Clone, Copy)]
pub struct ExactLimits {
    pub node_budget: u64,
}

impl Default for ExactLimits {
    fn default() -> Self {
        ExactLimits {
            node_budget: 2_000_000,
        }
    }
}

struct TaskEnds {
    entry: Vec<Wp>,
    exit: Vec<Wp>,
    tau: Vec<f64>,
    task_of: Vec<usize>,
}

/// The exact solver on the all-pairs table (graphs of up to a few dozen waypoints).
pub fn exact_route(
    g: &RouteGraph,
    start: Wp,
    dest: Wp,
    t_available: f64,
    limits: ExactLimits,
) -> Option<ExactOutcome> {
    let ap = g.all_pairs();
    let metric_complete = is_metric_complete(g, &ap);
    exact_route_on(g, &ap, metric_complete, start, dest, t_available, limits)
}

/// The exact solver on shortest paths `ap` between the start, the destination and the
/// task ends (any size of graph: [`crate::task_tour::TaskMetric`]); `metric_complete` as
/// [`is_metric_complete`] says of the graph.
pub fn exact_route_on(
    g: &RouteGraph,
    ap: &impl ShortestPaths,
    metric_complete: bool,
    start: Wp,
    dest: Wp,
    t_available: f64,
    limits: ExactLimits,
) -> Option<ExactOutcome> {
    if ap.time(start, dest) > t_available + TIME_EPS {
        return None;
    }
    let tasks = g.tasks();
    let m = tasks.len();
    if m > MAX_DP_TASKS {
        return None;
    }
    // Orientation slot s = 2k + o: o = 0 enters at a and leaves at b, o = 1 the reverse.
    let mut ends = TaskEnds {
        entry: Vec::with_capacity(2 * m),
        exit: Vec::with_capacity(2 * m),
        tau: Vec::with_capacity(2 * m),
        task_of: Vec::with_capacity(2 * m),
    };
    for (k, &(a, b, _)) in tasks.iter().enumerate() {
        for (en, ex) in [(a, b), (b, a)] {
            ends.entry.push(en);
            ends.exit.push(ex);
            ends.tau.push(g.time(en, ex));
            ends.task_of.push(k);
        }
    }
    let slots = 2 * m;
    let full = 1usize << m;
    // back[mask * slots + s]: least time from entry(s) covering `mask` (which contains
    // task_of(s)) starting with slot s, ending at dest.
    let mut back = vec![f64::INFINITY; full * slots];
    let mut masks: Vec<usize> = (1..full).collect();
    masks.sort_by_key(|m| m.count_ones());
    for &mask in &masks {
        for s in 0..slots {
            let k = ends.task_of[s];
            if mask & (1 << k) == 0 {
                continue;
            }
            let rest = mask & !(1 << k);
            let base = ends.tau[s];
            let best = if rest == 0 {
                ap.time(ends.exit[s], dest)
            } else {
                let mut b = f64::INFINITY;
                for s2 in 0..slots {
                    if rest & (1 << ends.task_of[s2]) == 0 {
                        continue;
                    }
                    let v = ap.time(ends.exit[s], ends.entry[s2]) + back[rest * slots + s2];
                    if v < b {
                        b = v;
                    }
                }
                b
            };
            back[mask * slots + s] = base + best;
        }
    }
    let weight_of = |mask: usize| -> f64 {
        (0..m)
            .filter(|k| mask & (1 << k) != 0)
            .map(|k| tasks[k].2)
            .sum()
    };
    let mut candidates: Vec<(usize, f64, f64)> = Vec::new(); // (mask, weight, min time)
    candidates.push((0, 0.0, ap.time(start, dest)));
    for mask in 1..full {
        let mut t = f64::INFINITY;
        for s in 0..slots {
            if mask & (1 << ends.task_of[s]) != 0 {
                t = t.min(ap.time(start, ends.entry[s]) + back[mask * slots + s]);
            }
        }
        if t <= t_available + TIME_EPS {
            candidates.push((mask, weight_of(mask), t));
        }
    }
    candidates.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.2.total_cmp(&b.2)));
    let upper_bound = candidates.first().map_or(0.0, |c| c.1);

    let mut search = Search {
        g,
        ap,
        ends: &ends,
        back: &back,
        slots,
        dest,
        t_available,
        nodes: 0,
        budget: limits.node_budget,
        exhausted: false,
    };
    let mut best: Option<Decoded> = None;
    let mut all_exhaustive = true;
    for &(mask, w, _) in &candidates {
        if best.as_ref().is_some_and(|b| b.weight + 1e-9 >= w) {
            break;
        }
        search.exhausted = false;
        let mut visited = vec![false; g.len()];
        visited[start] = true;
        let mut route = vec![start];
        if let Some(r) = search.realise(mask, start, 0.0, &mut visited, &mut route) {
            let (time, weight) = g.evaluate(&r)?;
            if best.as_ref().is_none_or(|b| weight > b.weight) {
                best = Some(Decoded {
                    route: r,
                    time,
                    weight,
                });
            }
        } else if search.exhausted {
            all_exhaustive = false;
        }
    }
    let best = best?;
    let proven = best.weight + 1e-9 >= upper_bound || (metric_complete && all_exhaustive);
    let padded = pad_route(g, best, t_available, usize::MAX);
    Some(ExactOutcome {
        best: padded,
        proven,
        upper_bound,
        search_nodes: search.nodes,
    })
}

/// Every usable pair is joined by an edge that is a shortest path.
pub fn is_metric_complete(g: &RouteGraph, ap: &AllPairs) -> bool {
    let n = g.len();
    for a in 0..n {
        if g.is_excluded(a) {
            continue;
        }
        for b in 0..n {
            if a == b || g.is_excluded(b) {
                continue;
            }
            if !g.has_edge(a, b) || g.time(a, b) > ap.time(a, b) + 1e-9 {
                return false;
            }
        }
    }
    true
}

struct Search<'a, M> {
    g: &'a RouteGraph,
    ap: &'a M,
    ends: &'a TaskEnds,
    back: &'a [f64],
    slots: usize,
    dest: Wp,
    t_available: f64,
    nodes: u64,
    budget: u64,
    exhausted: bool,
}

impl<M: ShortestPaths> Search<'_, M> {
    /// Extend `route` (ending at `x` at time `t`) by the tasks of `rest`, then to dest.
    fn realise(
        &mut self,
        rest: usize,
        x: Wp,
        t: f64,
        visited: &mut [bool],
        route: &mut Vec<Wp>,
    ) -> Option<Vec<Wp>> {
        self.nodes += 1;
        if self.nodes > self.budget {
            self.exhausted = true;
            return None;
        }
        if rest == 0 {
            let path = self.ap.path(x, self.dest)?;
            if t + self.ap.time(x, self.dest) > self.t_available + TIME_EPS {
                return None;
            }
            if path[1..].iter().any(|&v| visited[v]) {
                return None;
            }
            let mut r = route.clone();
            r.extend_from_slice(&path[1..]);
            return Some(r);
        }
        // Children best-first by their lower bound.
        let mut children: Vec<(f64, usize)> = (0..self.slots)
            .filter(|&s| rest & (1 << self.ends.task_of[s]) != 0)
            .map(|s| {
                let lb = t + self.ap.time(x, self.ends.entry[s]) + self.back[rest * self.slots + s];
                (lb, s)
            })
            .filter(|(lb, _)| *lb <= self.t_available + TIME_EPS)
            .collect();
        children.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, s) in children {
            let (en, ex) = (self.ends.entry[s], self.ends.exit[s]);
            let Some(path) = self.ap.path(x, en) else {
                continue;
            };
            // Waypoints this step adds: the connection (after x) and the task's far end.
            let mut added: Vec<Wp> = path[1..].to_vec();
            added.push(ex);
            let k = self.ends.task_of[s];
            let last_task = rest & !(1 << k) == 0;
            let mut ok = true;
            for (i, &v) in added.iter().enumerate() {
                // The destination may only be the very last waypoint of the route.
                let dest_ok = v != self.dest || (last_task && i == added.len() - 1);
                if visited[v] || added[..i].contains(&v) || !dest_ok {
                    ok = false;
                    break;
                }
            }
            if !ok {
                continue;
            }
            for &v in &added {
                visited[v] = true;
            }
            let before = route.len();
            route.extend_from_slice(&added);
            let t2 = t + self.ap.time(x, en) + self.g.time(en, ex);
            let found = self.realise(rest & !(1 << k), ex, t2, visited, route);
            route.truncate(before);
            for &v in &added {
                visited[v] = false;
            }
            if found.is_some() {
                return found;
            }
            if self.exhausted {
                return None;
            }
        }
        None
    }
}

/// Use the remaining time: insert unused waypoints into non-task edges of the route, each
/// time the insertion that brings T_route closest to T_available without exceeding it; at
/// most `max_added` of them.
pub fn pad_route(g: &RouteGraph, mut d: Decoded, t_available: f64, max_added: usize) -> Decoded {
    let n = g.len();
    for _ in 0..max_added {
        let mut used = vec![false; n];
        for &v in &d.route {
            used[v] = true;
        }
        let mut best: Option<(usize, Wp, f64, f64)> = None; // (position, waypoint, time, weight)
        for i in 0..d.route.len() - 1 {
            let (a, b) = (d.route[i], d.route[i + 1]);
            if g.weight(a, b) > 0.0 {
                continue; // never drop a task edge
            }
            for (v, &in_route) in used.iter().enumerate() {
                if in_route || g.is_excluded(v) || !g.has_edge(a, v) || !g.has_edge(v, b) {
                    continue;
                }
                let t = d.time - g.time(a, b) + g.time(a, v) + g.time(v, b);
                if t > t_available + TIME_EPS {
                    continue;
                }
                let w = d.weight + g.weight(a, v) + g.weight(v, b);
                let better = match best {
                    None => true,
                    Some((_, _, bt, bw)) => w > bw + 1e-9 || (w + 1e-9 >= bw && t > bt),
                };
                if better {
                    best = Some((i + 1, v, t, w));
                }
            }
        }
        match best {
            Some((pos, v, t, w)) if t > d.time => {
                d.route.insert(pos, v);
                d.time = t;
                d.weight = w;
            }
            _ => return d,
        }
    }
    d
}
