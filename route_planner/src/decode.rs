//! Priority-adjacency decoding of a particle into a feasible route (paper §3.2.1, Fig. 4).
//!
//! A particle is a priority per waypoint. Starting at WP_S, the decoder repeatedly appends
//! the highest-priority neighbour until it reaches WP_D. Visited waypoints are skipped (the
//! paper's "large negative priority"), so are used edges (a simple path never reuses one).
//! The decoder is **time-aware**: it skips a neighbour from which the destination can no
//! longer be reached within T_available, so every decoded route meets all five criteria.
//! On graphs where the shortest-time table is optimistic (it may pass through waypoints the
//! route already used) a dead end can occur; the decoder then backtracks, trying the next
//! priority, within a step budget.

use crate::graph::{RouteGraph, Wp};

/// Slack on the time comparison so that a route exactly at T_available is accepted.
pub const TIME_EPS: f64 = 1e-6;

/// A decoded route.
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub route: Vec<Wp>,
    pub time: f64,
    pub weight: f64,
}

/// Everything the decoder needs for one planning call.
pub struct Decoder<'a> {
    pub graph: &'a RouteGraph,
    /// Shortest time from each waypoint to the destination.
    pub to_dest: Vec<f64>,
    pub start: Wp,
    pub dest: Wp,
    pub t_available: f64,
    /// Dead-end backtracking budget (steps).
    pub step_budget: usize,
    /// Waypoints the decoder may choose (see [`Decoder::focus_on_tasks`]).
    pub candidate: Vec<bool>,
}

impl<'a> Decoder<'a> {
    pub fn new(graph: &'a RouteGraph, start: Wp, dest: Wp, t_available: f64) -> Decoder<'a> {
        let to_dest = graph.shortest_to(dest);
        Decoder {
            candidate: vec![true; graph.len()],
            step_budget: 20 * graph.len() * graph.len(),
            graph,
            to_dest,
            start,
            dest,
            t_available,
        }
    }

    /// Restrict the choice to task endpoints and the destination (memetic mode). Only on
    /// graphs where every waypoint can be entered directly from every other; elsewhere the
    /// waypoints between tasks are needed as stepping stones, and all stay candidates.
    pub fn focus_on_tasks(mut self, metric_complete: bool) -> Self {
        if metric_complete {
            self.candidate = vec![false; self.graph.len()];
            for (a, b, _) in self.graph.tasks() {
                self.candidate[a] = true;
                self.candidate[b] = true;
            }
            self.candidate[self.start] = true;
            self.candidate[self.dest] = true;
        }
        self
    }

    /// True when some route within T_available exists at all.
    pub fn has_feasible_route(&self) -> bool {
        self.to_dest[self.start] <= self.t_available + TIME_EPS
    }

    /// Decode `priority` (one value per waypoint). `None` only when no feasible route was
    /// found within the step budget (or none exists).
    pub fn decode(&self, priority: &[f64]) -> Option<Decoded> {
        if !self.has_feasible_route() {
            return None;
        }
        let g = self.graph;
        // Visited waypoints, and the candidates already tried from each route position (for
        // backtracking), as bit sets: one allocation each instead of one per step.
        let words = g.len().div_ceil(64);
        let bit = |set: &[u64], v: Wp| set[v / 64] >> (v % 64) & 1 == 1;
        let mut route: Vec<Wp> = vec![self.start];
        let mut times: Vec<f64> = vec![0.0];
        let mut visited = vec![0u64; words];
        visited[self.start / 64] |= 1 << (self.start % 64);
        let mut tried: Vec<u64> = vec![0; words];
        let mut steps = 0;
        while let Some(&u) = route.last() {
            if u == self.dest {
                break;
            }
            steps += 1;
            if steps > self.step_budget {
                return None;
            }
            let t = times[times.len() - 1];
            let depth = route.len() - 1;
            let tried_here = &tried[depth * words..(depth + 1) * words];
            let mut best: Option<Wp> = None;
            let mut best_p = f64::NEG_INFINITY;
            for &v in g.neighbours(u) {
                if !self.candidate[v] || bit(&visited, v) || bit(tried_here, v) {
                    continue;
                }
                let arrive = t + g.time(u, v);
                if arrive + self.to_dest[v] > self.t_available + TIME_EPS {
                    continue;
                }
                let p = priority[v];
                // Ties break towards the lower index so decoding is deterministic.
                if p > best_p {
                    best_p = p;
                    best = Some(v);
                }
            }
            match best {
                Some(v) => {
                    tried[depth * words + v / 64] |= 1 << (v % 64);
                    visited[v / 64] |= 1 << (v % 64);
                    route.push(v);
                    times.push(t + g.time(u, v));
                    tried.extend(std::iter::repeat_n(0, words));
                }
                None => {
                    // Dead end: back up one waypoint and try its next candidate.
                    if route.len() == 1 {
                        return None;
                    }
                    visited[u / 64] &= !(1 << (u % 64));
                    route.pop();
                    times.pop();
                    tried.truncate(tried.len() - words);
                }
            }
        }
        let (time, weight) = g.evaluate(&route)?;
        Some(Decoded {
            route,
            time,
            weight,
        })
    }
}
