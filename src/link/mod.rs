//! Off the host: zenoh sessions on named endpoints only ([`session`]), the bridge that
//! mirrors a run's iceoryx2 topics to zenoh and back ([`bridge`], [`outbound`], [`inbound`]),
//! the side a bridge sits on ([`side`]), and [`for_topic`], the one map from a topic name to
//! its payload type. No clap commands here: `launch/bridge.rs` is the
//! role's entry point, `observe/monitor.rs` the shore view.

pub mod bridge;
pub mod inbound;
pub mod outbound;
pub mod session;
pub mod side;

use shared_types::messages::{
    FleetState, FleetTick, LocalPath, Message, MissionProgress, MissionStatus, ObstacleSnapshot,
    PathAck, Route, VehicleStates,
};

/// Whether a message ends the mission (only a final `MissionProgress` does).
pub type Ends<T> = fn(&T) -> bool;

/// Something to build for one bridged topic, whatever its payload type.
pub trait ForTopic {
    type Out;
    fn with<T: Message>(self, ends: Ends<T>) -> Self::Out;
}

/// `f` for `topic`'s payload type; `None` for a topic that is not bridged.
pub fn for_topic<F: ForTopic>(topic: &str, f: F) -> Option<F::Out> {
    fn never<T>(_: &T) -> bool {
        false
    }
    fn progress_ends(p: &MissionProgress) -> bool {
        MissionStatus::from_code(p.status).is_some_and(|s| s != MissionStatus::Running)
    }
    fn fleet_state_ends(p: &FleetState) -> bool {
        MissionStatus::from_code(p.status).is_some_and(|s| s != MissionStatus::Running)
    }
    Some(match topic {
        "route" => f.with::<Route>(never),
        "local_path" => f.with::<LocalPath>(never),
        "path_ack" => f.with::<PathAck>(never),
        "mission_progress" => f.with::<MissionProgress>(progress_ends),
        "obstacle_snapshot" => f.with::<ObstacleSnapshot>(never),
        "vehicle_state" => f.with::<VehicleStates>(never),
        "fleet_state" => f.with::<FleetState>(fleet_state_ends),
        "fleet_tick" => f.with::<FleetTick>(never),
        _ => return None,
    })
}

/// The error for a topic [`for_topic`] does not know.
pub fn not_bridged(topic: &str) -> shared_types::ipc::IpcError {
    shared_types::ipc::IpcError::Service {
        service: topic.to_string(),
        reason: "not a bridged topic".into(),
    }
}
