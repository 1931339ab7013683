//! # route_planner — the outer layer (paper §2.1, §3.2)
//!
//! Task assignment on a waypoint graph: find the route from the current waypoint to the
//! destination that collects the most task weight within T_available, using the time well.
//!
//! * [`graph`]: adjacency, eq. 1 times, task weights, shortest-time tables;
//! * [`decode`]: the paper's priority-adjacency decoder, made time-aware so every particle
//!   decodes to a feasible route;
//! * [`cost`]: the route cost (eq. 14 as intended — see the module for the deviation);
//! * [`pso_router`]: the PSO of eq. 10 over priority vectors;
//! * [`exact`]: a proven-optimal solver (subset DP + realisation search) beside it;
//! * [`bound`]: an upper bound on the weight at any size (a fractional knapsack relaxation);
//! * [`feasibility`]: an independent check of the five criteria;
//! * [`task_tour`]: missions beyond the subset DP — an iterated local search over task
//!   edges joined by shortest paths, whose work follows the tasks, not the waypoints;
//! * [`planner`]: the API used by the process and the CLI, including re-planning;
//! * [`team`]: a fleet's allocation of the tasks (the team orienteering problem), with the
//!   tour search as each vehicle's block solver;

pub mod bound;
pub mod cost;
pub mod decode;
pub mod exact;
pub mod feasibility;
pub mod graph;
pub mod local_search;
pub mod node;
pub mod planner;
pub mod pso_router;
pub mod task_tour;
pub mod team;

pub use planner::{RouteError, RouteOutcome, RoutePlanner, RouteRequest};
