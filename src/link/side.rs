//! The three places a bridge sits, and which topics each one's processes publish.

use clap::ValueEnum;
use shared_types::messages::Role;
use shared_types::wire::BRIDGED_TOPICS;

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
                "mission_progress" | "obstacle_snapshot" | "vehicle_state"
            ),
            Side::Back => matches!(topic, "route" | "local_path" | "path_ack"),
            Side::Shore => false,
        }
    }

    /// The topics bridged when `--topics` is not given: what the other side's processes
    /// consume, plus vehicle states for the shore.
    pub fn default_topics(self) -> Vec<&'static str> {
        match self {
            Side::Front | Side::Shore => BRIDGED_TOPICS.to_vec(),
            Side::Back => BRIDGED_TOPICS
                .into_iter()
                .filter(|t| *t != "vehicle_state")
                .collect(),
        }
    }
}
