//! Off the host: zenoh sessions on named endpoints only ([`session`]), the bridge that
//! mirrors a run's iceoryx2 topics to zenoh and back ([`bridge`], [`outbound`], [`inbound`])
//! and the side a bridge sits on ([`side`]). No clap commands here: `launch/bridge.rs` is the
//! role's entry point, `observe/monitor.rs` the shore view.

pub mod bridge;
pub mod inbound;
pub mod outbound;
pub mod session;
pub mod side;
