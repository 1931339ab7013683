//! # path_planner — the inner layer (paper §2.2, §3.1)
//!
//! The quickest collision-free 3-D path for one route edge among static, uncertain and
//! moving obstacles, as a clamped cubic B-spline whose interior control points a PSO places.
//!
//! * [`bspline`]: de Boor evaluation with derivatives (eq. 9), precomputed basis tables;
//! * [`model`]: the edge frame and operation window (eq. 8), obstacle prediction;
//! * [`cost`]: flight time (eq. 11–12), collision penalty at the time of passage (eq. 13),
//!   REMUS-100 curvature and pitch limits, with broad phase and early exit;
//! * [`planner`]: the PSO (eq. 10, Fig. 2) and the API;
//! * [`parallel`]: the swarm scored on several threads, identical to one;
//! * [`loiter`]: the holding pattern flown while a moving obstacle blocks the edge;
//! * [`checker`]: the independent dense collision check and the fast re-validation;
//! * [`node`]: the process (iceoryx2 wiring).

pub mod bspline;
pub mod checker;
pub mod cost;
pub mod limits;
pub mod loiter;
pub mod model;
pub mod node;
pub mod parallel;
pub mod planner;

pub use planner::{EdgeError, PathOutcome, PathPlanner, PathRequest};
