//! The second tier of message checks: content that is well-formed on its own
//! ([`crate::messages::Message::validate`]) but impossible for this mission — a visited list
//! that contains the destination of a running mission, a route version no route planner can
//! have made yet, a task edge that is not in the graph. An authenticated but buggy or
//! compromised publisher must not crash, crash-loop or deadlock a receiver: each receiver
//! runs these on its copy and rejects what fails, with a kind that names the field.

use std::collections::BTreeSet;

use crate::limits::{MAX_INFEASIBLE_REPLANS, MAX_ROUTE_LEN};
use crate::messages::{LocalPath, MissionProgress, MissionStatus, ObstacleSnapshot, Route};
use crate::scenario::Scenario;

/// A message that contradicts the mission or the protocol.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{message}.{field}: {reason}")]
pub struct ProtocolError {
    pub message: &'static str,
    pub field: &'static str,
    pub reason: String,
}

impl ProtocolError {
    /// The rejection kind: the field at fault.
    pub fn kind(&self) -> &'static str {
        self.field
    }
}

fn fail(message: &'static str, field: &'static str, reason: String) -> Result<(), ProtocolError> {
    Err(ProtocolError {
        message,
        field,
        reason,
    })
}

/// The highest route version a route planner can have produced by the decision for
/// `decision_for` edges done: at every decision point one re-plan, plus at most
/// [`MAX_INFEASIBLE_REPLANS`] around an edge the path planner reports infeasible.
pub fn max_route_version(decision_for: u32) -> u32 {
    (1 + MAX_INFEASIBLE_REPLANS).saturating_mul(decision_for.saturating_add(1))
}

/// The highest route version a whole mission of `scenario` can reach (a route visits each
/// waypoint at most once).
pub fn max_mission_route_version(scenario: &Scenario) -> u32 {
    max_route_version(scenario.waypoints.len() as u32)
}

fn distinct(message: &'static str, field: &'static str, ids: &[u32]) -> Result<(), ProtocolError> {
    let mut seen = BTreeSet::new();
    for w in ids {
        if !seen.insert(*w) {
            return fail(message, field, format!("waypoint {w} appears twice"));
        }
    }
    Ok(())
}

fn check_walk(
    s: &Scenario,
    message: &'static str,
    field: &'static str,
    ids: &[u32],
) -> Result<(), ProtocolError> {
    distinct(message, field, ids)?;
    for p in ids.windows(2) {
        if s.edge(p[0], p[1]).is_none() {
            return fail(
                message,
                field,
                format!("{}-{} is not an edge of the graph", p[0], p[1]),
            );
        }
    }
    Ok(())
}

/// A mission progress report against the scenario.
pub fn check_progress(s: &Scenario, m: &MissionProgress) -> Result<(), ProtocolError> {
    const M: &str = "MissionProgress";
    let visited = m.visited.as_slice();
    if visited.first() != Some(&s.start) {
        return fail(
            M,
            "visited",
            format!("does not begin at the start {}", s.start),
        );
    }
    if visited.last() != Some(&m.current_waypoint) {
        return fail(
            M,
            "current_waypoint",
            "is not the last waypoint visited".into(),
        );
    }
    if m.edges_done as usize + 1 != visited.len() {
        return fail(
            M,
            "edges_done",
            format!(
                "{} edges done but {} waypoints visited",
                m.edges_done,
                visited.len()
            ),
        );
    }
    // Distinct, but not necessarily joined by edges: a mid-edge re-route flies from where
    // the vehicle was straight to another waypoint.
    distinct(M, "visited", visited)?;
    let running = m.mission_status() == Some(MissionStatus::Running);
    if running && visited.contains(&s.destination) {
        return fail(
            M,
            "visited",
            format!(
                "contains the destination {} while the mission is running",
                s.destination
            ),
        );
    }
    let flown: BTreeSet<(u32, u32)> = visited
        .windows(2)
        .map(|p| (p[0].min(p[1]), p[0].max(p[1])))
        .collect();
    // A vehicle of a fleet handed a new share collects from it: its weights are the
    // mission's (every task it names must be one).
    let share = match m.task_set {
        0 => None,
        _ => Some(
            s.share_tasks(m.tasks.as_slice())
                .ok_or_else(|| ProtocolError {
                    message: M,
                    field: "tasks",
                    reason: "names a task the mission does not have".into(),
                })?,
        ),
    };
    let weight_of = |a: u32, b: u32| match &share {
        None => s.task_weight(a, b),
        Some(tasks) => (tasks.iter())
            .find(|t| (t.from, t.to) == (a.min(b), a.max(b)))
            .map_or(0.0, |t| t.weight),
    };
    let mut weight = 0.0;
    for &[a, b] in m.collected_tasks.as_slice() {
        let w = weight_of(a, b);
        if w <= 0.0 {
            return fail(M, "collected_tasks", format!("{a}-{b} carries no task"));
        }
        if !flown.contains(&(a.min(b), a.max(b))) {
            return fail(M, "collected_tasks", format!("{a}-{b} was not flown"));
        }
        weight += w;
    }
    if (weight - m.collected_weight).abs() > 1e-6 * weight.max(1.0) {
        return fail(
            M,
            "collected_weight",
            format!(
                "{} is not the weight of the tasks collected ({weight})",
                m.collected_weight
            ),
        );
    }
    if m.t_available_s > s.t_available_s + 1e-6 {
        return fail(
            M,
            "t_available_s",
            format!("{} exceeds the mission's budget", m.t_available_s),
        );
    }
    Ok(())
}

/// A route decision against the scenario.
pub fn check_route(s: &Scenario, r: &Route) -> Result<(), ProtocolError> {
    const M: &str = "Route";
    if r.decision_for as usize >= s.waypoints.len() {
        return fail(
            M,
            "decision_for",
            format!(
                "{} edges done is more than the graph allows",
                r.decision_for
            ),
        );
    }
    let bound = max_route_version(r.decision_for);
    if r.version == 0 || r.version > bound {
        return fail(
            M,
            "version",
            format!(
                "{} is not a version a route planner can have made by decision {} (1..={bound})",
                r.version, r.decision_for
            ),
        );
    }
    let wps = r.waypoints.as_slice();
    if wps.is_empty() || r.position_index as usize >= wps.len() {
        return fail(
            M,
            "position_index",
            format!(
                "{} is not an index of the {} waypoints",
                r.position_index,
                wps.len()
            ),
        );
    }
    // A route made mid-edge begins "here" (0) with a straight leg to its first waypoint.
    let walk = match wps.first() {
        Some(0) => &wps[1..],
        _ => wps,
    };
    check_walk(s, M, "waypoints", walk)
}

/// An obstacle snapshot: it names a route version and edge that can exist.
pub fn check_snapshot(s: &Scenario, o: &ObstacleSnapshot) -> Result<(), ProtocolError> {
    const M: &str = "ObstacleSnapshot";
    let bound = max_mission_route_version(s);
    if o.route_version == 0 || o.route_version > bound {
        return fail(
            M,
            "route_version",
            format!(
                "{} is not a route version of this mission (1..={bound})",
                o.route_version
            ),
        );
    }
    if o.edge_index as usize >= MAX_ROUTE_LEN.min(s.waypoints.len()) {
        return fail(
            M,
            "edge_index",
            format!("{} is beyond any route", o.edge_index),
        );
    }
    Ok(())
}

/// A local path: an edge of the graph, of a route version that can exist.
pub fn check_path(s: &Scenario, p: &LocalPath) -> Result<(), ProtocolError> {
    const M: &str = "LocalPath";
    let bound = max_mission_route_version(s);
    if p.route_version == 0 || p.route_version > bound {
        return fail(
            M,
            "route_version",
            format!(
                "{} is not a route version of this mission (1..={bound})",
                p.route_version
            ),
        );
    }
    // From 0 ("here"): the straight first leg of a mid-edge route.
    if p.from != 0 && s.edge(p.from, p.to).is_none() {
        return fail(
            M,
            "from",
            format!("{}-{} is not an edge of the graph", p.from, p.to),
        );
    }
    Ok(())
}
