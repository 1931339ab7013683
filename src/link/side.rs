//! The three places a bridge sits, and which topics each one's processes publish.

use clap::ValueEnum;
use shared_types::messages::Role;
use shared_types::wire::MISSION_TOPICS;

/// Which computer a bridge sits on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Side {
    /// Beside the vehicle emulator (the vehicle's own computer).
    Front,
    /// Beside the planners (the payload computer).
    Back,
    /// A shore station: receives everything, sends nothing.
    Shore,
}

impl Side {
    pub fn as_str(self) -> &'static str {
        match self {
            Side::Front => "front",
            Side::Back => "back",
            Side::Shore => "shore",
        }
    }

    pub fn role(self) -> Role {
        match self {
            Side::Front => Role::BridgeFront,
            Side::Back => Role::BridgeBack,
            Side::Shore => Role::BridgeShore,
        }
    }

    /// Whether this side's processes publish `topic`.
    pub fn owns(self, topic: &str) -> bool {
        match self {
            Side::Front => matches!(
                topic,
                "mission_progress" | "obstacle_snapshot" | "vehicle_state" | "fleet_state"
            ),
            Side::Back => matches!(topic, "route" | "local_path" | "path_ack"),
            Side::Shore => false,
        }
    }

    /// The topics bridged when `--topics` is not given: what the other side's processes
    /// consume, plus vehicle states for the shore (a fleet's topics only when named:
    /// `run --join-fleet` does).
    pub fn default_topics(self) -> Vec<&'static str> {
        match self {
            Side::Front | Side::Shore => MISSION_TOPICS.to_vec(),
            Side::Back => MISSION_TOPICS
                .iter()
                .copied()
                .filter(|t| *t != "vehicle_state")
                .collect(),
        }
    }
}
