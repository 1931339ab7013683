//! Scenario generation: the concrete mission instance drawn from a mission file and a seed.
//!
//! Waypoints are uniform in the operating volume (§2.1), edges carry eq. 1 lengths and times,
//! tasks are weighted edges, and each edge's obstacles follow eq. 4–6 (see [`crate::obstacle`]).
//! The same (mission, seed) always gives a byte-identical scenario.

use std::collections::{BTreeMap, BTreeSet};

use rand::RngExt;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::error::{FieldError, MissionError};
use crate::mission::{EdgeSpec, Field, FleetShare, Mission, TaskSpec};
use crate::obstacle::{ObstacleSpec, dist, generate_edge_obstacles};
use crate::rng::{Stream, stream};
use crate::world::World;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Waypoint {
    /// 1-based as in the paper.
    pub id: u32,
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Waypoint {
    pub fn pos(&self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
}

/// An undirected edge q_ij with eq. 1 length and time; `from < to`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Edge {
    pub from: u32,
    pub to: u32,
    pub length_m: f64,
    pub time_s: f64,
}

/// Whether two `[from, to]` pairs name the same undirected edge (either way round).
pub fn same_edge(a: &[u32; 2], b: &[u32; 2]) -> bool {
    a == b || (a[0] == b[1] && a[1] == b[0])
}

/// A task on an undirected edge, weighted by its priority w_Tij; `from < to`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Task {
    pub from: u32,
    pub to: u32,
    pub weight: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario {
    pub name: String,
    pub seed: u64,
    pub waypoints: Vec<Waypoint>,
    pub edges: Vec<Edge>,
    pub tasks: Vec<Task>,
    /// Every task of the mission when this vehicle flies a share of them (`[fleet]`): what a
    /// new share is drawn from ([`Scenario::share_tasks`]); empty outside a fleet.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub fleet_tasks: Vec<Task>,
    pub t_available_s: f64,
    pub start: u32,
    pub destination: u32,
    pub speed_mps: f64,
    /// The operating volume in the local frame (given, or derived from a listed world).
    pub field: Field,
    /// Charted obstacles, keep-out zones, seafloor and datum.
    #[serde(skip_serializing_if = "World::is_plain")]
    pub world: World,
}

/// The tasks of `all` that `share` lists; a listed pair that is no task of the mission is
/// refused, naming its entry.
fn share_of(
    all: Vec<Task>,
    share: &FleetShare,
    mission: &Mission,
) -> Result<Vec<Task>, MissionError> {
    let mut errors = Vec::new();
    let mut mine = BTreeSet::new();
    for (i, &[a, b]) in share.tasks.iter().enumerate() {
        let key = (a.min(b), a.max(b));
        if all.iter().any(|t| (t.from, t.to) == key) {
            mine.insert(key);
        } else {
            errors.push(FieldError {
                field: format!("fleet.tasks[{i}]"),
                message: format!("{a}-{b} is not one of the mission's {} tasks", all.len()),
                line: None,
                column: None,
            });
        }
    }
    if errors.is_empty() {
        return Ok(all
            .into_iter()
            .filter(|t| mine.contains(&(t.from, t.to)))
            .collect());
    }
    mission.provenance.locate(&mut errors);
    Err(MissionError::Scenario {
        origin: mission.provenance.origin.clone(),
        errors,
    })
}

impl Scenario {
    /// Draw the scenario of `mission` with its `simulation.seed` and run the tier-2 checks.
    pub fn generate(mission: &Mission) -> Result<Scenario, MissionError> {
        let seed = mission.simulation.seed;
        let g = &mission.graph;
        let (waypoints, world, field) = match g.waypoints.listed() {
            None => {
                // Validation guarantees a field when the waypoints are drawn.
                let f = mission.field.clone().unwrap_or(Field {
                    x_m: 1.0,
                    y_m: 1.0,
                    depth_m: 1.0,
                    x_min_m: 0.0,
                    y_min_m: 0.0,
                });
                let mut rng = stream(seed, Stream::Waypoints, &[]);
                let waypoints: Vec<Waypoint> = (1..=g.waypoints.count())
                    .map(|id| Waypoint {
                        id,
                        x: f.x_min_m + rng.random::<f64>() * f.x_m,
                        y: f.y_min_m + rng.random::<f64>() * f.y_m,
                        z: rng.random::<f64>() * f.depth_m,
                    })
                    .collect();
                let world = crate::world_build::charted(mission, None)?;
                (waypoints, world, f)
            }
            Some(list) => crate::world_build::listed(mission, list)?,
        };

        let n = g.waypoints.count();
        let forced: BTreeSet<(u32, u32)> = match &mission.tasks {
            TaskSpec::List { list } => list
                .iter()
                .map(|t| (t.from.min(t.to), t.from.max(t.to)))
                .collect(),
            TaskSpec::Random { .. } => BTreeSet::new(),
        };
        // Ascending (a, b) with a < b, each once (a sorted list: a complete graph of 1000
        // waypoints has 499 500 pairs).
        let mut pairs: Vec<(u32, u32)> = Vec::new();
        match &g.edges {
            EdgeSpec::Complete => {
                pairs.reserve(n as usize * n.saturating_sub(1) as usize / 2);
                for a in 1..=n {
                    for b in a + 1..=n {
                        pairs.push((a, b));
                    }
                }
            }
            EdgeSpec::Random { density } => {
                let mut rng = stream(seed, Stream::Edges, &[]);
                for a in 1..=n {
                    for b in a + 1..=n {
                        if rng.random::<f64>() < *density {
                            pairs.push((a, b));
                        }
                    }
                }
                pairs.extend(forced.iter().copied());
            }
            EdgeSpec::List { pairs: list } => {
                pairs.extend(list.iter().map(|[a, b]| ((*a).min(*b), (*a).max(*b))));
            }
        }
        pairs.sort_unstable();
        pairs.dedup();
        let speed = mission.vehicle.speed_mps;
        let pos = |id: u32| waypoints[(id - 1) as usize].pos();
        // Edges the world blocks are not in the graph (a task on one is refused by
        // `check_world`): through a keep-out zone (with the safety margin), or over ground
        // with no room for the vehicle (the floor shallower than the altitude it keeps).
        let task_pairs: BTreeSet<(u32, u32)> = forced.clone();
        let margin = mission.path_planner.safety_margin_m;
        pairs.retain(|&(a, b)| {
            task_pairs.contains(&(a, b)) || !world.blocks_segment(pos(a), pos(b), margin)
        });
        let edges: Vec<Edge> = pairs
            .iter()
            .map(|&(a, b)| {
                let length_m = dist(pos(a), pos(b));
                Edge {
                    from: a,
                    to: b,
                    length_m,
                    time_s: length_m / speed,
                }
            })
            .collect();

        let tasks: Vec<Task> = match &mission.tasks {
            TaskSpec::List { list } => {
                let mut t: Vec<Task> = list
                    .iter()
                    .map(|t| Task {
                        from: t.from.min(t.to),
                        to: t.from.max(t.to),
                        weight: t.weight,
                    })
                    .collect();
                t.sort_by_key(|t| (t.from, t.to));
                t
            }
            TaskSpec::Random {
                count,
                weight_min,
                weight_max,
            } => {
                let mut rng = stream(seed, Stream::Tasks, &[]);
                let mut all: Vec<(u32, u32)> = pairs.clone();
                all.shuffle(&mut rng);
                let mut chosen: Vec<Task> = all
                    .into_iter()
                    .take(*count as usize)
                    .map(|(a, b)| Task {
                        from: a,
                        to: b,
                        weight: f64::from(rng.random_range(*weight_min..=*weight_max)),
                    })
                    .collect();
                chosen.sort_by_key(|t| (t.from, t.to));
                chosen
            }
        };

        let (tasks, fleet_tasks) = match &mission.fleet {
            Some(share) => (share_of(tasks.clone(), share, mission)?, tasks),
            None => (tasks, Vec::new()),
        };
        let scenario = Scenario {
            name: mission.name.clone(),
            seed,
            waypoints,
            edges,
            tasks,
            fleet_tasks,
            t_available_s: mission.budget.t_available_s,
            start: g.start,
            destination: g.destination,
            speed_mps: speed,
            field,
            world,
        };
        scenario.check_world(mission)?;
        scenario.check_reachable(mission)?;
        Ok(scenario)
    }

    /// Tier-2 checks of a listed world: every keep-out zone a simple polygon, no waypoint
    /// inside a zone or a charted obstacle or closer to the seafloor than the mission's
    /// altitude, no task across a zone.
    fn check_world(&self, mission: &Mission) -> Result<(), MissionError> {
        let w = &self.world;
        let mut errors = Vec::new();
        let mut fail = |field: String, message: String| {
            errors.push(FieldError {
                field,
                message,
                line: None,
                column: None,
            })
        };
        // The file's index of waypoint `id` (listed waypoints may come in any order).
        let path_of = |id: u32| match mission.graph.waypoints.listed() {
            Some(l) => l
                .iter()
                .position(|e| e.id == id)
                .map_or("graph.waypoints".to_string(), |i| {
                    format!("graph.waypoints[{i}]")
                }),
            None => "graph.waypoints".to_string(),
        };
        for (i, k) in w.keep_out.iter().enumerate() {
            if !k.is_simple() {
                fail(
                    format!("keep_out[{i}]"),
                    format!(
                        "{}: not a simple polygon (its edges cross, or it has no area)",
                        k.name
                    ),
                );
            }
        }
        for wp in &self.waypoints {
            let xy = [wp.x, wp.y];
            // The key the file gave the position or depth in, to point at its line.
            let coord_key = if w.datum.is_some() { "lat_deg" } else { "x_m" };
            if let Some(k) = w.keep_out.iter().find(|k| k.contains(xy)) {
                fail(
                    format!("{}.{coord_key}", path_of(wp.id)),
                    format!("waypoint {} lies inside keep-out zone {:?}", wp.id, k.name),
                );
            }
            if let Some(o) = w.obstacles.iter().find(|o| {
                o.kind != crate::obstacle::ObstacleKind::Moving
                    && dist(o.center, wp.pos()) < o.radius_bound
            }) {
                fail(
                    format!("{}.{coord_key}", path_of(wp.id)),
                    format!(
                        "waypoint {} lies inside charted obstacle {} ({} m radius)",
                        wp.id,
                        o.id - crate::world::WORLD_OBSTACLE_ID_BASE,
                        o.radius_bound
                    ),
                );
            }
            if let Some(sf) = &w.seafloor
                && let Some(max) = sf.max_depth(wp.x, wp.y)
                && wp.z > max
            {
                fail(
                    format!("{}.depth_m", path_of(wp.id)),
                    format!(
                        "waypoint {} at {:.1} m depth is {:.1} m above the seafloor ({:.1} m deep there), less than seafloor.min_altitude_m = {}",
                        wp.id,
                        wp.z,
                        max + sf.min_altitude_m - wp.z,
                        max + sf.min_altitude_m,
                        sf.min_altitude_m
                    ),
                );
            }
        }
        let margin = mission.path_planner.safety_margin_m;
        for t in &self.tasks {
            let (Some(a), Some(b)) = (self.waypoint(t.from), self.waypoint(t.to)) else {
                continue;
            };
            // The task's entry in the file (the scenario sorts them).
            let field = || match &mission.tasks {
                TaskSpec::List { list } => list
                    .iter()
                    .position(|e| (e.from.min(e.to), e.from.max(e.to)) == (t.from, t.to))
                    .map_or("tasks.list".to_string(), |i| format!("tasks.list[{i}]")),
                TaskSpec::Random { .. } => "tasks".into(),
            };
            if let Some(k) = w.keep_out_blocks(a.pos(), b.pos(), margin) {
                fail(
                    field(),
                    format!(
                        "task {}-{} crosses keep-out zone {:?}",
                        t.from, t.to, k.name
                    ),
                );
            } else if w.blocks_segment(a.pos(), b.pos(), margin) {
                fail(
                    field(),
                    format!(
                        "task {}-{} passes over ground where the seafloor leaves less than seafloor.min_altitude_m of water",
                        t.from, t.to
                    ),
                );
            }
        }
        if errors.is_empty() {
            return Ok(());
        }
        mission.provenance.locate(&mut errors);
        Err(MissionError::Scenario {
            origin: mission.provenance.origin.clone(),
            errors,
        })
    }

    /// Tier-2 check: the destination must be reachable from the start within the budget.
    fn check_reachable(&self, mission: &Mission) -> Result<(), MissionError> {
        let mut errors = Vec::new();
        match self.shortest_time(self.start, self.destination) {
            None => errors.push(FieldError {
                field: "graph.edges".into(),
                message: format!(
                    "waypoint {} cannot be reached from waypoint {} (seed {})",
                    self.destination, self.start, self.seed
                ),
                line: None,
                column: None,
            }),
            Some(t) if t > self.t_available_s => errors.push(FieldError {
                field: "budget.t_available_s".into(),
                message: format!(
                    "the quickest route to the destination takes {t:.1} s, more than the {:.1} s available (seed {})",
                    self.t_available_s, self.seed
                ),
                line: None,
                column: None,
            }),
            Some(_) => {}
        }
        if errors.is_empty() {
            Ok(())
        } else {
            mission.provenance.locate(&mut errors);
            Err(MissionError::Scenario {
                origin: mission.provenance.origin.clone(),
                errors,
            })
        }
    }

    /// Dijkstra over edge times; `None` when unreachable.
    pub fn shortest_time(&self, from: u32, to: u32) -> Option<f64> {
        let n = self.waypoints.len();
        let mut adj: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
        for e in &self.edges {
            adj[(e.from - 1) as usize].push(((e.to - 1) as usize, e.time_s));
            adj[(e.to - 1) as usize].push(((e.from - 1) as usize, e.time_s));
        }
        let mut best = vec![f64::INFINITY; n];
        let mut done = vec![false; n];
        best[(from - 1) as usize] = 0.0;
        for _ in 0..n {
            let u = (0..n)
                .filter(|&i| !done[i] && best[i].is_finite())
                .min_by(|&a, &b| best[a].total_cmp(&best[b]))?;
            done[u] = true;
            if u == (to - 1) as usize {
                return Some(best[u]);
            }
            for &(v, t) in &adj[u] {
                if best[u] + t < best[v] {
                    best[v] = best[u] + t;
                }
            }
        }
        None
    }

    pub fn waypoint(&self, id: u32) -> Option<&Waypoint> {
        id.checked_sub(1)
            .and_then(|i| self.waypoints.get(i as usize))
    }

    pub fn edge(&self, a: u32, b: u32) -> Option<&Edge> {
        let key = (a.min(b), a.max(b));
        self.edges
            .binary_search_by_key(&key, |e| (e.from, e.to))
            .ok()
            .map(|i| &self.edges[i])
    }

    /// Time to fly the straight edge a → b at the vehicle's speed through the water in the
    /// mean `current` (direction matters); `None` for an unknown waypoint.
    pub fn ground_time(&self, a: u32, b: u32, current: [f64; 3]) -> Option<f64> {
        let (pa, pb) = (self.waypoint(a)?.pos(), self.waypoint(b)?.pos());
        Some(crate::motion::straight_time(
            self.speed_mps,
            current,
            pa,
            pb,
        ))
    }

    /// The mission's tasks that `share` names (`[from, to]` either way round), for a vehicle
    /// of a fleet handed a new share; `None` if one is no task of the mission.
    pub fn share_tasks(&self, share: &[[u32; 2]]) -> Option<Vec<Task>> {
        let mut out: Vec<Task> = share
            .iter()
            .map(|&[a, b]| {
                let key = (a.min(b), a.max(b));
                self.fleet_tasks
                    .iter()
                    .find(|t| (t.from, t.to) == key)
                    .copied()
            })
            .collect::<Option<_>>()?;
        out.sort_by_key(|t| (t.from, t.to));
        out.dedup_by_key(|t| (t.from, t.to));
        Some(out)
    }

    pub fn task_weight(&self, a: u32, b: u32) -> f64 {
        let key = (a.min(b), a.max(b));
        self.tasks
            .iter()
            .find(|t| (t.from, t.to) == key)
            .map_or(0.0, |t| t.weight)
    }

    /// The a-priori obstacles of edge {a, b} (empty when either id is unknown, and when the
    /// mission draws none per edge).
    pub fn edge_obstacles(&self, mission: &Mission, a: u32, b: u32) -> Vec<ObstacleSpec> {
        if !self.world.edge_obstacles {
            return Vec::new();
        }
        let points: Vec<[f64; 3]> = self.waypoints.iter().map(|w| w.pos()).collect();
        generate_edge_obstacles(
            self.seed,
            a,
            b,
            &points,
            &mission.obstacles,
            &self.field,
            mission.current.mean_mps,
        )
    }

    /// Serialise for `auv-stack scenario --json`.
    pub fn to_json(&self) -> serde_json::Value {
        // Serialising plain structs of numbers and strings cannot fail.
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    /// Task weights keyed by undirected edge.
    pub fn task_map(&self) -> BTreeMap<(u32, u32), f64> {
        self.tasks
            .iter()
            .map(|t| ((t.from, t.to), t.weight))
            .collect()
    }
}
