//! The waypoint graph as the route planner sees it (paper §2.1, eq. 1–2).
//!
//! Dense n×n matrices: edge time (∞ = no edge), task weight (0 = none), adjacency lists.
//! Re-planning removes visited edges, excludes visited waypoints and zeroes collected tasks
//! ([`RouteGraph::restricted`], one rebuild for all of them); the shortest-time tables used
//! for feasibility pruning are recomputed from what is left.
//!
//! A graph built from a scenario knows where its waypoints are ([`Geometry`]): the straight
//! time in the mean current is a lower bound on every path between two waypoints (the
//! time to cover a displacement in a uniform current is a gauge, so it obeys the triangle
//! inequality), and an edge whose time equals that bound is a shortest path without a
//! search ([`RouteGraph::direct_is_shortest`]). That keeps the large-mission planner's
//! distances between task ends linear in the pairs it needs instead of cubic in the graph.

use std::sync::Arc;

use shared_types::Scenario;
use shared_types::motion::straight_time;

/// Where the waypoints are and how fast the vehicle covers a straight line between them.
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    pub positions: Vec<[f64; 3]>,
    pub speed_mps: f64,
    pub current: [f64; 3],
    pub time_factor: f64,
}

impl Geometry {
    /// The least time any path from `a` to `b` can take (∞ where the current is faster
    /// than the vehicle in that direction).
    #[inline]
    pub fn lower_bound(&self, a: Wp, b: Wp) -> f64 {
        straight_time(
            self.speed_mps,
            self.current,
            self.positions[a],
            self.positions[b],
        ) * self.time_factor
    }
}

/// Internal waypoint index (0-based); external ids are index + 1.
pub type Wp = usize;

#[derive(Debug, Clone, PartialEq)]
pub struct RouteGraph {
    n: usize,
    /// Expected time of edge i → j (eq. 1 in the current, directed) including the path
    /// allowance; ∞ where no edge.
    time: Vec<f64>,
    /// Task weight w_Tij; 0 where no (remaining) task.
    weight: Vec<f64>,
    /// Waypoints that may not be entered (visited earlier in the mission).
    excluded: Vec<bool>,
    /// Neighbours per waypoint, ascending.
    adj: Vec<Vec<Wp>>,
    /// Task edges as (a, b) with a < b, ascending (weights in `weight`).
    task_edges: Vec<(Wp, Wp)>,
    /// Waypoint positions (graphs from a scenario; `None` for abstract test graphs).
    geometry: Option<Arc<Geometry>>,
}

impl RouteGraph {
    /// Build from a scenario. An edge a → b is expected to take its straight-line time in the
    /// mean `current` (so a → b and b → a differ) times `time_factor` = 1 + path allowance
    /// (T_expected).
    pub fn from_scenario(s: &Scenario, time_factor: f64, current: [f64; 3]) -> RouteGraph {
        let n = s.waypoints.len();
        let mut g = RouteGraph::empty(n);
        g.geometry = Some(Arc::new(Geometry {
            positions: s.waypoints.iter().map(|w| w.pos()).collect(),
            speed_mps: s.speed_mps,
            current,
            time_factor,
        }));
        for e in &s.edges {
            let (a, b) = ((e.from - 1) as usize, (e.to - 1) as usize);
            let ab = s.ground_time(e.from, e.to, current).unwrap_or(e.time_s);
            let ba = s.ground_time(e.to, e.from, current).unwrap_or(e.time_s);
            g.time[a * n + b] = ab * time_factor;
            g.time[b * n + a] = ba * time_factor;
        }
        for t in &s.tasks {
            g.set_weight((t.from - 1) as usize, (t.to - 1) as usize, t.weight);
        }
        g.rebuild_adjacency();
        g
    }

    fn empty(n: usize) -> RouteGraph {
        RouteGraph {
            n,
            time: vec![f64::INFINITY; n * n],
            weight: vec![0.0; n * n],
            excluded: vec![false; n],
            adj: vec![Vec::new(); n],
            task_edges: Vec::new(),
            geometry: None,
        }
    }

    fn set_weight(&mut self, a: Wp, b: Wp, w: f64) {
        let n = self.n;
        if self.weight[a * n + b] == 0.0 && w != 0.0 {
            let key = (a.min(b), a.max(b));
            if let Err(i) = self.task_edges.binary_search(&key) {
                self.task_edges.insert(i, key);
            }
        }
        self.weight[a * n + b] = w;
        self.weight[b * n + a] = w;
    }

    /// A graph from explicit edges (tests and benchmarks): `(a, b, time, weight)`, 0-based.
    pub fn from_edges(n: usize, edges: &[(Wp, Wp, f64, f64)]) -> RouteGraph {
        let mut g = RouteGraph::empty(n);
        for &(a, b, t, w) in edges {
            g.set_time(a, b, t);
            g.set_weight(a, b, w);
        }
        g.rebuild_adjacency();
        g
    }

    /// What is left of this graph for one planning call, with a single adjacency rebuild:
    /// `removed` edges gone (both directions), `excluded` waypoints not to be entered,
    /// `collected` tasks worth 0, and `slower` directed edges taking at least their time.
    pub fn restricted(
        &self,
        removed: &[(Wp, Wp)],
        excluded: &[Wp],
        collected: &[(Wp, Wp)],
        slower: &[(Wp, Wp, f64)],
    ) -> RouteGraph {
        let mut g = self.clone();
        for &(a, b) in removed {
            g.set_time(a, b, f64::INFINITY);
        }
        for &a in excluded {
            g.excluded[a] = true;
        }
        for &(a, b) in collected {
            g.weight[a * g.n + b] = 0.0;
            g.weight[b * g.n + a] = 0.0;
        }
        for &(a, b, t) in slower {
            g.lengthen(a, b, t);
        }
        g.rebuild_adjacency();
        g
    }

    pub fn geometry(&self) -> Option<&Geometry> {
        self.geometry.as_deref()
    }

    /// Whether the edge a → b exists and no path between them is quicker: its time is the
    /// straight-line bound (needs the geometry; `false` for abstract graphs).
    #[inline]
    pub fn direct_is_shortest(&self, a: Wp, b: Wp) -> bool {
        match &self.geometry {
            Some(geo) if self.has_edge(a, b) => {
                self.time(a, b) <= geo.lower_bound(a, b) * (1.0 + 1e-9)
            }
            _ => false,
        }
    }

    /// Every pair of usable waypoints joined by an edge that is a shortest path, decided
    /// from the geometry in O(n²) (`None` without one: use the all-pairs table).
    pub fn metric_complete_by_geometry(&self) -> Option<bool> {
        self.geometry.as_ref()?;
        let usable: Vec<Wp> = (0..self.n).filter(|&a| !self.excluded[a]).collect();
        Some(usable.iter().all(|&a| {
            usable
                .iter()
                .all(|&b| a == b || self.direct_is_shortest(a, b))
        }))
    }

    /// What a planned path says edge `a → b` takes, when that is longer than expected (an
    /// absent edge stays absent).
    pub fn lengthen(&mut self, a: Wp, b: Wp, t: f64) {
        let i = a * self.n + b;
        if self.time[i].is_finite() && t > self.time[i] {
            self.time[i] = t;
        }
    }

    fn set_time(&mut self, a: Wp, b: Wp, t: f64) {
        self.time[a * self.n + b] = t;
        self.time[b * self.n + a] = t;
    }

    fn rebuild_adjacency(&mut self) {
        for a in 0..self.n {
            self.adj[a] = (0..self.n)
                .filter(|&b| b != a && self.time[a * self.n + b].is_finite() && !self.excluded[b])
                .collect();
        }
    }

    pub fn len(&self) -> usize {
        self.n
    }
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
    #[inline]
    pub fn time(&self, a: Wp, b: Wp) -> f64 {
        self.time[a * self.n + b]
    }
    #[inline]
    pub fn weight(&self, a: Wp, b: Wp) -> f64 {
        self.weight[a * self.n + b]
    }
    pub fn has_edge(&self, a: Wp, b: Wp) -> bool {
        a != b && self.time(a, b).is_finite()
    }
    /// Usable neighbours of `a` (existing edge, not excluded).
    pub fn neighbours(&self, a: Wp) -> &[Wp] {
        &self.adj[a]
    }
    pub fn is_excluded(&self, a: Wp) -> bool {
        self.excluded[a]
    }

    /// Remaining tasks as (a, b, weight) with a < b, ascending.
    pub fn tasks(&self) -> Vec<(Wp, Wp, f64)> {
        self.task_edges
            .iter()
            .filter_map(|&(a, b)| {
                let w = self.weight(a, b);
                (w > 0.0 && self.has_edge(a, b) && !self.excluded[a] && !self.excluded[b])
                    .then_some((a, b, w))
            })
            .collect()
    }

    /// Shortest time from every waypoint to `dest` (Dijkstra on the usable graph; `dest`
    /// may be entered, excluded waypoints may not). ∞ = unreachable.
    pub fn shortest_to(&self, dest: Wp) -> Vec<f64> {
        let n = self.n;
        let mut dist = vec![f64::INFINITY; n];
        let mut done = vec![false; n];
        dist[dest] = 0.0;
        for _ in 0..n {
            let mut u = usize::MAX;
            let mut best = f64::INFINITY;
            for i in 0..n {
                if !done[i] && dist[i] < best {
                    best = dist[i];
                    u = i;
                }
            }
            if u == usize::MAX {
                break;
            }
            done[u] = true;
            // Paths may pass through u only if u can be entered.
            if self.excluded[u] && u != dest {
                continue;
            }
            for v in 0..n {
                // Towards the destination: v reaches it through u.
                let t = self.time(v, u);
                if t.is_finite() && dist[u] + t < dist[v] {
                    dist[v] = dist[u] + t;
                }
            }
        }
        dist
    }

    /// All-pairs shortest times over usable waypoints (Floyd–Warshall), with successor
    /// matrix for path reconstruction.
    pub fn all_pairs(&self) -> AllPairs {
        let n = self.n;
        let mut d = vec![f64::INFINITY; n * n];
        let mut next = vec![usize::MAX; n * n];
        for a in 0..n {
            d[a * n + a] = 0.0;
            next[a * n + a] = a;
            for b in 0..n {
                if self.has_edge(a, b) {
                    d[a * n + b] = self.time(a, b);
                    next[a * n + b] = b;
                }
            }
        }
        for k in 0..n {
            if self.excluded[k] {
                continue;
            }
            for i in 0..n {
                let dik = d[i * n + k];
                if !dik.is_finite() {
                    continue;
                }
                for j in 0..n {
                    let alt = dik + d[k * n + j];
                    if alt < d[i * n + j] {
                        d[i * n + j] = alt;
                        next[i * n + j] = next[i * n + k];
                    }
                }
            }
        }
        AllPairs { n, d, next }
    }

    /// Time and collected weight of a route (each task counted once); `None` if it uses a
    /// missing edge.
    pub fn evaluate(&self, route: &[Wp]) -> Option<(f64, f64)> {
        let mut t = 0.0;
        let mut w = 0.0;
        for pair in route.windows(2) {
            let (a, b) = (pair[0], pair[1]);
            if !self.has_edge(a, b) {
                return None;
            }
            t += self.time(a, b);
            w += self.weight(a, b);
        }
        Some((t, w))
    }
}

/// Shortest times between waypoints, however they were computed.
pub trait ShortestTimes {
    fn time(&self, a: Wp, b: Wp) -> f64;
}

/// ... and the waypoints of those paths.
pub trait ShortestPaths: ShortestTimes {
    /// Waypoints from `a` to `b` inclusive, or `None` when unreachable.
    fn path(&self, a: Wp, b: Wp) -> Option<Vec<Wp>>;
}

impl ShortestTimes for AllPairs {
    #[inline]
    fn time(&self, a: Wp, b: Wp) -> f64 {
        AllPairs::time(self, a, b)
    }
}

impl ShortestPaths for AllPairs {
    fn path(&self, a: Wp, b: Wp) -> Option<Vec<Wp>> {
        AllPairs::path(self, a, b)
    }
}

/// Shortest times between all pairs and the paths that realise them.
#[derive(Debug, Clone)]
pub struct AllPairs {
    n: usize,
    d: Vec<f64>,
    next: Vec<usize>,
}

impl AllPairs {
    #[inline]
    pub fn time(&self, a: Wp, b: Wp) -> f64 {
        self.d[a * self.n + b]
    }
    /// Waypoints from `a` to `b` inclusive, or `None` when unreachable.
    pub fn path(&self, a: Wp, b: Wp) -> Option<Vec<Wp>> {
        if !self.time(a, b).is_finite() {
            return None;
        }
        let mut p = vec![a];
        let mut u = a;
        while u != b {
            u = self.next[u * self.n + b];
            if u == usize::MAX || p.len() > self.n {
                return None;
            }
            p.push(u);
        }
        Some(p)
    }
}
