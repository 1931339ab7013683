//! # vehicle_emulator — the REMUS-100 and the ocean
//!
//! Plays the vehicle and the world for the two planners; it takes local paths in and gives
//! vehicle state, mission progress and sensed obstacles out, so a real vehicle interface can
//! replace it.
//!
//! * [`kinematic`]: the paper-faithful constant-speed model with REMUS-100 turn/pitch limits;
//! * [`remus100`]: Prestero's 6-DOF REMUS-100 dynamics with heading, pitch and speed autopilots;
//! * [`vehicle`]: the model the mission selects;
//! * [`guidance`]: line-of-sight following of the planner's samples, cross-track error;
//! * [`ocean`]: uniform current plus the eq. 6 uncertainty;
//! * [`obstacles`]: ground-truth obstacles evolving per eq. 4–6;
//! * [`sonar`]: forward-looking sonar with measurement noise;
//! * [`world`]: the deterministic simulation state machine (clock, mission bookkeeping);
//! * [`lookahead`]: in lockstep, the next sonar period flown while a verdict is pending;
//! * [`checkpoint`]: atomic save and restore of the world;
//! * [`node`]: the process (iceoryx2 wiring).

pub mod checkpoint;
pub mod fleet;
pub mod guidance;
pub mod kinematic;
pub mod lookahead;
pub mod node;
pub mod obstacles;
pub mod ocean;
pub mod remus100;
pub mod sonar;
pub mod vehicle;
pub mod world;

/// A point or vector (x, y, z), z = depth.
pub type P3 = [f64; 3];
