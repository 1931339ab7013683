//! Independent check of the paper's five route feasibility criteria (§3.2.1), written
//! against the scenario rather than the planner's graph so it can catch planner bugs.

use std::collections::BTreeSet;

use serde::Serialize;
use shared_types::Scenario;

/// The five criteria of §3.2.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Criterion {
    /// [1] starts at WP_S and ends at WP_D.
    StartsAndEndsRight,
    /// [2] uses only edges of the graph.
    ExistingEdgesOnly,
    /// [3] no waypoint twice.
    NoRepeatedWaypoint,
    /// [4] no edge twice.
    NoRepeatedEdge,
    /// [5] within T_available.
    WithinTime,
}

/// What the route may not use (re-planning removes visited edges and waypoints).
#[derive(Debug, Clone, Default)]
pub struct Forbidden {
    pub edges: BTreeSet<(u32, u32)>,
    pub waypoints: BTreeSet<u32>,
}

/// Criteria `route` violates (empty = feasible). Edge times are the straight-line times in
/// the mean `current` × `time_factor`, as the route planner expects them.
#[allow(clippy::too_many_arguments)]
pub fn violations(
    s: &Scenario,
    route: &[u32],
    start: u32,
    dest: u32,
    t_available: f64,
    time_factor: f64,
    current: [f64; 3],
    forbidden: &Forbidden,
) -> Vec<Criterion> {
    let mut v = Vec::new();
    if route.first() != Some(&start) || route.last() != Some(&dest) || route.len() < 2 {
        v.push(Criterion::StartsAndEndsRight);
    }
    let mut time = 0.0;
    let mut edges_ok = true;
    let mut seen_edges = BTreeSet::new();
    let mut repeated_edge = false;
    for pair in route.windows(2) {
        let key = (pair[0].min(pair[1]), pair[0].max(pair[1]));
        match s.edge(pair[0], pair[1]) {
            Some(e) if pair[0] != pair[1] && !forbidden.edges.contains(&key) => {
                time += s.ground_time(pair[0], pair[1], current).unwrap_or(e.time_s) * time_factor
            }
            _ => edges_ok = false,
        }
        if !seen_edges.insert(key) {
            repeated_edge = true;
        }
    }
    if !edges_ok {
        v.push(Criterion::ExistingEdgesOnly);
    }
    let mut seen = BTreeSet::new();
    let repeated = route.iter().any(|w| !seen.insert(*w))
        || route
            .iter()
            .skip(1)
            .any(|w| forbidden.waypoints.contains(w));
    if repeated {
        v.push(Criterion::NoRepeatedWaypoint);
    }
    if repeated_edge {
        v.push(Criterion::NoRepeatedEdge);
    }
    if time > t_available * (1.0 + 1e-12) + 1e-6 {
        v.push(Criterion::WithinTime);
    }
    v
}
