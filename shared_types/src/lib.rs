//! # shared_types — the one contract between the stack's processes
//!
//! * [`mission`]: the TOML mission file, its embedded default (the paper's scenario) and the
//!   static validation tier;
//! * [`world_spec`]: the mission file's own world (listed waypoints, charted obstacles,
//!   keep-out zones, seafloor grid, datum), in local metres or WGS84 degrees;
//! * [`scenario`] and [`obstacle`]: the concrete instance drawn deterministically from a
//!   mission and a seed (waypoints, edges, tasks, per-edge obstacles of eq. 4–6), with its
//!   [`world`] (the one world model: charted obstacles, zones, seafloor, datum) and its
//!   [`chart_index`] (what of the chart is near a point or an edge);
//! * [`geo`]: WGS84 to the local east/north frame and back; [`esri_grid`]: ESRI ASCII grids;
//! * [`messages`]: the `#[repr(C)]` zero-copy IPC payloads and their `validate()`;
//! * [`protocol`]: the second tier of message checks (content impossible for the mission);
//! * [`domain`]: the rich types the algorithms use, converted to and from the payloads;
//! * [`ipc`]: service naming, per-run isolation, nodes, ports, waiting and latency stats —
//!   the only module that talks to iceoryx2;
//! * [`motion`]: speed over ground in a current (for every time prediction);
//! * [`pso`]: the eq. 10 particle swarm both planners use;
//! * [`node`]: what every role process shares (context, the role loop, heartbeat, state);
//! * [`liveness`]: progress counting for the heartbeat (planners advance it per iteration);
//! * [`rng`]: reproducible random streams;
//! * [`wire`]: the frame a message travels in between hosts (the zenoh bridges).

pub mod chart_index;
pub mod clock;
pub mod domain;
pub mod error;
pub mod esri_grid;
pub mod geo;
pub mod ipc;
pub mod limits;
pub mod liveness;
pub mod messages;
pub mod mission;
pub mod motion;
pub mod node;
pub mod obstacle;
pub mod protocol;
pub mod pso;
pub mod rng;
pub mod scenario;
pub mod wire;
pub mod world;
mod world_build;
pub mod world_spec;

pub use error::{FieldError, MessageError, MissionError};
pub use mission::Mission;
pub use scenario::Scenario;
