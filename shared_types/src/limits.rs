//! Fixed capacities of the IPC messages and the mission limits derived from them.
//!
//! Every message is a fixed-size `#[repr(C)]` value in shared memory, so every list in it has
//! a compile-time capacity. Mission validation rejects files that would exceed one.

/// Waypoints in a graph (paper: 30; a large survey: 1000).
pub const MAX_WAYPOINTS: usize = 1024;
/// Waypoints in one route (a simple path visits each waypoint at most once).
pub const MAX_ROUTE_LEN: usize = MAX_WAYPOINTS;
/// Weighted task edges in a mission (paper: 10).
pub const MAX_TASKS: usize = 256;
/// B-spline control points of a local path, including the two end points (paper: 6 + 2).
pub const MAX_CONTROL_POINTS: usize = 16;
/// Time-stamped samples of a local path.
pub const MAX_PATH_SAMPLES: usize = 512;
/// Obstacles generated for one route edge.
pub const MAX_OBSTACLES_PER_EDGE: usize = 24;
/// Obstacles in one snapshot: what can reach the path planner's widest window about the
/// active and the next edge (their own, earlier edges' and moving charted ones), nearest first.
pub const MAX_SNAPSHOT_OBSTACLES: usize = 128;
/// Vehicle states in one message: a lockstep sonar period holds five (5 s at one per
/// second); more in one turn go in several messages.
pub const MAX_STATES_PER_MESSAGE: usize = 8;
/// Fixes of one vehicle in a fleet message: a sonar period's states (five at the default
/// 5 s and 1 Hz; a longer period sends its newest eight).
pub const MAX_FLEET_FIXES: usize = 8;
/// Points of the path ahead a fleet vehicle tells the others of (its planned path, thinned
/// to within a few metres, over as much of it as they reach).
pub const MAX_FLEET_PLAN: usize = 8;
/// Vehicles of a fleet (`fleet run --vehicles`).
pub const MAX_FLEET_VEHICLES: usize = 64;
/// Other vehicles one fleet tick tells a vehicle of: the nearest under way.
pub const MAX_FLEET_PEERS: usize = 15;
/// Wall seconds a fleet vehicle in real time waits for the answer to a report before it
/// counts its link lost and drops its share (a tick answers within milliseconds on a live
/// link). Under the allocator's 3 s grace for a link that is down, so a cut vehicle stops
/// flying its share about when the allocator hands it on; a bridge that crashed and came
/// back within it costs nothing.
pub const LINK_LOST_S: f64 = 1.0;

/// Top speed of the 6-DOF REMUS-100 model at full propeller rpm (Prestero 2001 quotes a
/// maximum of about 5 knots). The emulator's tests check the model against this figure.
pub const REMUS100_MAX_SPEED_MPS: f64 = 2.5;

/// Times the route planner re-plans around an infeasible next edge before it tells the
/// emulator to fly the best effort (bounds how fast route versions can grow).
pub const MAX_INFEASIBLE_REPLANS: u32 = 2;
