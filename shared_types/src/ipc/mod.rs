//! The iceoryx2 layer: the only code that spells service names, builds iceoryx2 configs,
//! creates nodes and ports, waits for events and records hop latency.
//!
//! * Every service of a run lives under `auv/<run-id>/<topic>` **and** in an iceoryx2 config
//!   whose file prefix is derived from the run id, so two runs (or two tests) on one machine
//!   never see each other's shared memory.
//! * Each topic is a publish-subscribe service paired with an event service of the same name
//!   plus `/ev`; subscribers block in a WaitSet (no busy loops), and publishing notifies only
//!   while one may be blocked ([`Sleepers`]).
//! * Dead nodes (SIGKILLed processes) are detected through iceoryx2's liveness locks and their
//!   stale resources removed by [`cleanup_dead_nodes`].

mod auth;
mod latency;
mod raw;
mod sweep;
mod topic;
mod wait;
mod wake;

pub use crate::clock::monotonic_ns;
pub use auth::{KEY_LEN, KeyError, RunKey, keep_key_private, pass_key};
pub use latency::{LatencySummary, TopicLatency};
pub use raw::{
    BenchTopic, ChecksumError, HEAD, RawPublisher, RawReceiveError, RawSubscriber, WaitStrategy,
    fill_payload, fill_payload_init, verify_payload,
};
pub use sweep::{retire, sweep_finished_runs};
pub use topic::{
    PublishError, Publisher, Received, Subscriber, TopicQos, authentic, clear_unused, seal,
};
pub use wait::{
    HYBRID_SPIN, WaitOutcome, Waiter, WakeSource, termination_requested, watch_termination,
};
pub use wake::Sleepers;

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

/// The iceoryx2 service flavour used across processes.
pub type Ipc = iceoryx2::service::ipc::Service;
pub type IoxNode = iceoryx2::node::Node<Ipc>;

/// Errors of the IPC layer.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    #[error("invalid run id {0:?}: use 1-40 characters from [A-Za-z0-9_-]")]
    InvalidRunId(String),
    #[error("cannot create iceoryx2 node {node}: {reason}")]
    Node { node: String, reason: String },
    #[error("cannot open service {service}: {reason}")]
    Service { service: String, reason: String },
    #[error(
        "topic {service}: its publisher slot is held by another process (a foreign publisher, or this role's predecessor before cleanup); nothing was published"
    )]
    SlotTaken { service: String },
    #[error("topic {service} was created by a foreign process with other settings: {reason}")]
    ForeignService { service: String, reason: String },
    #[error("cannot create {port} port on {service}: {reason}")]
    Port {
        service: String,
        port: &'static str,
        reason: String,
    },
    #[error("cannot publish on {service}: {reason}")]
    Publish { service: String, reason: String },
    #[error("cannot publish {message}: {reason}")]
    Fill {
        message: &'static str,
        reason: String,
    },
    #[error("cannot receive on {service}: {reason}")]
    Receive { service: String, reason: String },
    #[error("waiting failed: {0}")]
    Wait(String),
    #[error("timed out after {0:?} waiting for {1}")]
    Timeout(std::time::Duration, String),
}

impl IpcError {
    /// A foreign process holds or shaped one of this process's topics: restarting cannot
    /// help, the run must end.
    pub fn is_foreign_writer(&self) -> bool {
        matches!(
            self,
            IpcError::SlotTaken { .. } | IpcError::ForeignService { .. }
        )
    }
}

/// A run's identity: names its services and isolates its shared memory.
///
/// A run may span several iceoryx2 domains on one host (`run --split`: the front seat's
/// emulator and the back seat's planners, joined only by their zenoh bridges). The seat
/// separates the shared memory; the run id, carried in every header, stays the run's own, so
/// a message crossing the link belongs to the same run on both sides.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId {
    id: String,
    seat: Option<String>,
}

impl RunId {
    pub fn new(s: &str) -> Result<RunId, IpcError> {
        if valid_name(s) {
            Ok(RunId {
                id: s.to_string(),
                seat: None,
            })
        } else {
            Err(IpcError::InvalidRunId(s.to_string()))
        }
    }

    /// The same run in the iceoryx2 domain of `seat` (a name like the run id's).
    pub fn in_seat(&self, seat: &str) -> Result<RunId, IpcError> {
        if !valid_name(seat) || seat.len() > 16 {
            return Err(IpcError::InvalidRunId(format!("{}.{seat}", self.id)));
        }
        Ok(RunId {
            id: self.id.clone(),
            seat: Some(seat.to_string()),
        })
    }

    /// A fresh id from the seed, the process id and the clock.
    pub fn generate(seed: u64) -> RunId {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        let tag = crate::rng::mix64(nanos ^ (u64::from(std::process::id()) << 32));
        RunId {
            id: format!("s{seed}-{:08x}", tag as u32),
            seat: None,
        }
    }

    pub fn as_str(&self) -> &str {
        &self.id
    }

    pub fn seat(&self) -> Option<&str> {
        self.seat.as_deref()
    }

    /// 64-bit hash carried in every message header (the run's, whatever the seat).
    pub fn hash(&self) -> u64 {
        self.id.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
        })
    }

    /// The service name of `topic` in this run.
    pub fn service_name(&self, topic: &str) -> String {
        format!("auv/{}/{}", self.id, topic)
    }

    /// The start of every shared-memory file name of this run (and seat).
    pub fn file_prefix(&self) -> String {
        match &self.seat {
            Some(seat) => format!("auv_{}.{seat}_", self.id),
            None => format!("auv_{}_", self.id),
        }
    }

    /// iceoryx2 config of this run: default settings (never a system-wide config file, so a
    /// run is reproducible) with a per-run (and per-seat) file prefix under
    /// [`ICEORYX2_ROOT`].
    pub fn config(&self) -> Result<Config, IpcError> {
        // iceoryx2 file names allow [A-Za-z0-9._-]; run ids and seats are a subset without
        // '.', so `<id>.<seat>` cannot collide with another run's prefix.
        config_of_prefix(&self.file_prefix())
    }
}

/// The iceoryx2 configuration of the domain whose files start with `prefix`.
fn config_of_prefix(prefix: &str) -> Result<Config, IpcError> {
    let invalid = |what: String| IpcError::Node {
        node: prefix.to_string(),
        reason: what,
    };
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|e| invalid(format!("invalid file prefix: {e:?}")))?;
    let root = Path::new(ICEORYX2_ROOT.as_bytes())
        .map_err(|e| invalid(format!("invalid iceoryx2 root {ICEORYX2_ROOT}: {e:?}")))?;
    config.global.set_root_path(&root);
    // iceoryx2 looks for dead nodes of the domain (four files each) when a node is created,
    // when one is dropped and whenever a service is opened: 12–14 services per role made
    // that most of a role's start-up. Once per node is enough — at its creation, before it
    // opens its services (a process started by hand after a killed predecessor finds its
    // publisher slots freed); the launcher also cleans before it restarts a role and when the
    // run ends (`retire`).
    config.global.service.cleanup_dead_nodes_on_open = false;
    config.global.node.cleanup_dead_nodes_on_destruction = false;
    Ok(config)
}

/// Where iceoryx2 keeps its node and service files (static configs, node details, event
/// sockets). In memory, like the shared-memory segments themselves: iceoryx2 fsyncs each of
/// these files, which on a disk-backed `/tmp` cost 0.2–18 ms apiece and made joining a run
/// most of a role's start-up (the launcher's seven subscribers took 14.7 ms, 5.3 ms here). As
/// short as iceoryx2's default `/tmp/iceoryx2/`, so event socket paths stay as far from the
/// 108-byte limit.
pub const ICEORYX2_ROOT: &str = "/dev/shm/iox2/";

fn valid_name(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 40
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.seat {
            Some(seat) => write!(f, "{} ({seat} seat)", self.id),
            None => f.write_str(&self.id),
        }
    }
}

/// Quiet iceoryx2's own console logging unless `IOX2_LOG_LEVEL` asks for more.
pub fn init_logging() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// Everything this process creates from now on (shared memory, event sockets, files) is
/// for its user only, whatever umask it was started with and whichever process creates a
/// service first: every process of the workspace that touches iceoryx2 comes through here.
pub fn owner_only_files() {
    nix::sys::stat::umask(nix::sys::stat::Mode::from_bits_truncate(0o077));
}

/// A process's membership of a run: its iceoryx2 node, the run, and the run key that
/// authenticates what it publishes and what it accepts.
pub struct Bus {
    node: IoxNode,
    run: RunId,
    key: RunKey,
}

impl Bus {
    /// Join `run` as node `name`. `signals`: as [`create_node`].
    pub fn join(run: &RunId, key: &RunKey, name: &str, signals: bool) -> Result<Bus, IpcError> {
        Ok(Bus {
            node: create_node(run, name, signals)?,
            run: run.clone(),
            key: key.clone(),
        })
    }
    pub fn node(&self) -> &IoxNode {
        &self.node
    }
    pub fn run(&self) -> &RunId {
        &self.run
    }
    pub fn key(&self) -> &RunKey {
        &self.key
    }
}

/// Create this process's node in the run. `signals`: SIGINT/SIGTERM end this process's
/// waits ([`watch_termination`]; role processes); the launcher handles signals itself and
/// passes `false`. iceoryx2's own signal handler is never installed (see `wait`).
pub fn create_node(run: &RunId, name: &str, signals: bool) -> Result<IoxNode, IpcError> {
    init_logging();
    owner_only_files();
    if signals {
        watch_termination()?;
    }
    let config = run.config()?;
    let node_name = NodeName::new(name).map_err(|e| IpcError::Node {
        node: name.into(),
        reason: format!("{e:?}"),
    })?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| IpcError::Node {
            node: name.into(),
            reason: format!("{e:?}"),
        })
}

/// A node seen in a run's node registry.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeInfo {
    pub name: String,
    pub pid: i32,
    pub alive: bool,
}

/// List the nodes of a run (alive and dead).
pub fn list_nodes(run: &RunId) -> Result<Vec<NodeInfo>, IpcError> {
    let config = run.config()?;
    let mut out = Vec::new();
    Node::<Ipc>::list(&config, |state| {
        match &state {
            NodeState::Alive(v) => out.push(info_of(v.details(), true)),
            NodeState::Dead(v) => out.push(info_of(v.details(), false)),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::Node {
        node: "<list>".into(),
        reason: format!("{e:?}"),
    })?;
    Ok(out)
}

fn info_of(details: &Option<iceoryx2::node::NodeDetails>, alive: bool) -> NodeInfo {
    match details {
        Some(d) => NodeInfo {
            name: d.name().as_str().to_string(),
            pid: d.process_id().value(),
            alive,
        },
        None => NodeInfo {
            name: String::new(),
            pid: 0,
            alive,
        },
    }
}

/// Remove the stale resources of every dead node of the run; returns how many were removed.
pub fn cleanup_dead_nodes(run: &RunId) -> Result<usize, IpcError> {
    remove_dead_nodes(&run.config()?)
}

/// [`cleanup_dead_nodes`] of the domain `config` describes.
fn remove_dead_nodes(config: &Config) -> Result<usize, IpcError> {
    let mut dead = Vec::new();
    Node::<Ipc>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::Node {
        node: "<list>".into(),
        reason: format!("{e:?}"),
    })?;
    let mut removed = 0;
    for view in dead {
        if view.try_remove_stale_resources().is_ok() {
            removed += 1;
        }
    }
    Ok(removed)
}
