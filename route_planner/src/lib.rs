//! route_planner
