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

/// Buffers one decoding reuses from the last (the swarm decodes thousands of particles per
/// call: allocating them per particle cost more than a tenth of the call).
#[derive(Debug, Clone, Default)]
pub struct DecodeScratch {
    route: Vec<Wp>,
    times: Vec<f64>,
    visited: Vec<u64>,
    tried: Vec<u64>,
    /// Visited or tried from the current position: the one set the inner loop reads.
    blocked: Vec<u64>,
}

impl DecodeScratch {
    /// The route of the last successful [`Decoder::decode_with`].
    pub fn route(&self) -> &[Wp] {
        &self.route
    }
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
    candidate: Vec<bool>,
    /// Per waypoint u, the candidates v among its neighbours (in adjacency order) with the
    /// edge time u → v and v's shortest time to the destination: the decoder's inner loop
    /// reads one array instead of three tables.
    moves: Vec<Vec<(Wp, f64, f64)>>,
}

impl<'a> Decoder<'a> {
    pub fn new(graph: &'a RouteGraph, start: Wp, dest: Wp, t_available: f64) -> Decoder<'a> {
        let to_dest = graph.shortest_to(dest);
        Decoder {
            candidate: vec![true; graph.len()],
            moves: Vec::new(),
            step_budget: 20 * graph.len() * graph.len(),
            graph,
            to_dest,
            start,
            dest,
            t_available,
        }
        .with_moves()
    }

    fn with_moves(mut self) -> Self {
        let g = self.graph;
        self.moves = (0..g.len())
            .map(|u| {
                g.neighbours(u)
                    .iter()
                    .filter(|&&v| self.candidate[v])
                    .map(|&v| (v, g.time(u, v), self.to_dest[v]))
                    .collect()
            })
            .collect();
        self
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
        self.with_moves()
    }

    /// True when some route within T_available exists at all.
    pub fn has_feasible_route(&self) -> bool {
        self.to_dest[self.start] <= self.t_available + TIME_EPS
    }

    /// Decode `priority` (one value per waypoint). `None` only when no feasible route was
    /// found within the step budget (or none exists).
    pub fn decode(&self, priority: &[f64]) -> Option<Decoded> {
        let mut s = DecodeScratch::default();
        let (time, weight) = self.decode_with(priority, &mut s)?;
        Some(Decoded {
            route: s.route,
            time,
            weight,
        })
    }

    /// The unblocked move from `u` (reached at `t`) to the neighbour of highest priority from
    /// which the destination is still in time, and its arrival time.
    #[inline(always)]
    fn best_move(
        &self,
        u: Wp,
        t: f64,
        priority: &[f64],
        blocked: impl Fn(Wp) -> bool,
    ) -> Option<(Wp, f64)> {
        let mut best: Option<(Wp, f64)> = None;
        let mut best_p = f64::NEG_INFINITY;
        let latest = self.t_available + TIME_EPS;
        for &(v, t_uv, v_to_dest) in &self.moves[u] {
            if blocked(v) {
                continue;
            }
            let arrive = t + t_uv;
            if arrive + v_to_dest > latest {
                continue;
            }
            let p = priority[v];
            // Ties break towards the earlier neighbour so decoding is deterministic.
            if p > best_p {
                best_p = p;
                best = Some((v, arrive));
            }
        }
        best
    }

    /// [`Decoder::decode`] into reused buffers: the route's (time, weight), the route itself
    /// in [`DecodeScratch::route`].
    pub fn decode_with(&self, priority: &[f64], s: &mut DecodeScratch) -> Option<(f64, f64)> {
        if !self.has_feasible_route() {
            return None;
        }
        let g = self.graph;
        // Visited waypoints, and the candidates already tried from each route position (for
        // backtracking), as bit sets.
        let words = g.len().div_ceil(64);
        let bit = |set: &[u64], v: Wp| set[v / 64] >> (v % 64) & 1 == 1;
        let DecodeScratch {
            route,
            times,
            visited,
            tried,
            blocked,
        } = s;
        route.clear();
        route.push(self.start);
        times.clear();
        times.push(0.0);
        visited.clear();
        visited.resize(words, 0);
        visited[self.start / 64] |= 1 << (self.start % 64);
        tried.clear();
        tried.resize(words, 0);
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
            let best = if words == 1 {
                // Up to 64 waypoints (the paper's 30): the set in a register.
                let set = visited[0] | tried_here[0];
                self.best_move(u, t, priority, |v| set >> (v % 64) & 1 == 1)
            } else {
                blocked.clear();
                blocked.extend(visited.iter().zip(tried_here).map(|(a, b)| a | b));
                self.best_move(u, t, priority, |v| bit(blocked, v))
            };
            match best {
                Some((v, arrive)) => {
                    tried[depth * words + v / 64] |= 1 << (v % 64);
                    visited[v / 64] |= 1 << (v % 64);
                    route.push(v);
                    times.push(arrive);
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
        g.evaluate(route)
    }
}
