//! Helpers shared by the route planner's integration tests.

use shared_types::mission::{Field, Mission, TaskSpec, WaypointsSpec};

/// The paper mission with `waypoints` waypoints (the last the destination) and `tasks`
/// random tasks in a `side_m` square field, `t_available_s` to fly them, seed `seed`.
pub fn generated_mission(
    waypoints: u32,
    tasks: u32,
    side_m: f64,
    t_available_s: f64,
    seed: u64,
) -> Mission {
    let mut m = Mission::paper().unwrap().with_seed(Some(seed));
    m.field = Some(Field {
        x_m: side_m,
        y_m: side_m,
        depth_m: 100.0,
        x_min_m: 0.0,
        y_min_m: 0.0,
    });
    m.graph.waypoints = WaypointsSpec::Count(waypoints);
    m.graph.destination = waypoints;
    m.tasks = TaskSpec::Random {
        count: tasks,
        weight_min: 1,
        weight_max: 10,
    };
    m.budget.t_available_s = t_available_s;
    m
}
