//! `run --live`: the [`super::scene`] channels served over the Foxglove WebSocket protocol (the
//! SDK's server) while the mission runs.
//!
//! The launcher's loop only pushes frames into a bounded queue and never waits: when the
//! queue is full the oldest frame is dropped and counted (`report.json` → `live.dropped`). A
//! thread of its own hands the frames to the server, which keeps a bounded outbox per viewer
//! (drop-oldest too; those drops are the SDK's and are not counted here). The roles are separate
//! processes and never see the viewer at all.
//!
//! A viewer that subscribes late first gets the latest message of each channel it subscribes
//! to (the graph is sent once, at the start; a route only when it changes), then the stream.

use std::collections::{BTreeMap, VecDeque};
use std::net::{IpAddr, SocketAddr};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;

use foxglove::WebSocketServer;
use foxglove::websocket::{Capability, ChannelView, Client, ServerListener};
use serde::{Deserialize, Serialize};

use super::scene::{Channels, Frame, Topic};

/// Foxglove's default WebSocket address.
pub const DEFAULT_ADDRESS: &str = "127.0.0.1:8765";
/// Frames the launcher may be ahead of the live thread.
const QUEUE: usize = 4096;
/// How long viewers get to be told the server stops.
const STOP_GRACE: std::time::Duration = std::time::Duration::from_secs(1);
/// Messages the SDK buffers per viewer.
const OUTBOX: usize = 2048;

#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("--live {0:?}: expected HOST:PORT with an IP address (e.g. 127.0.0.1:8765)")]
    Address(String),
    #[error("--live {0}: cannot serve the Foxglove WebSocket protocol there: {1}")]
    Serve(SocketAddr, String),
}

/// What the live view did, for the report.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LiveSummary {
    /// Where it served (`ws://` + this).
    pub address: String,
    /// Frames handed to the server.
    pub sent: u64,
    /// Frames the launcher's queue dropped because the live thread was behind.
    pub dropped: u64,
    /// Viewers that connected over the run.
    pub clients: u64,
    /// Most viewers connected at once.
    pub clients_max: u64,
}

#[derive(Default)]
struct Queue {
    frames: VecDeque<Frame>,
    dropped: u64,
    closed: bool,
}

/// The latest frame per channel, for viewers that subscribe late; and who is watching.
struct Latched {
    channels: Arc<Channels>,
    latest: Mutex<BTreeMap<Topic, Frame>>,
    /// (connected now, connected over the run, most at once).
    viewers: Mutex<(u64, u64, u64)>,
}

impl Latched {
    fn viewers(&self) -> std::sync::MutexGuard<'_, (u64, u64, u64)> {
        self.viewers
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

impl ServerListener for Latched {
    fn on_client_connect(&self) {
        let mut v = self.viewers();
        v.0 += 1;
        v.1 += 1;
        v.2 = v.2.max(v.0);
    }

    fn on_client_disconnect(&self) {
        let mut v = self.viewers();
        v.0 = v.0.saturating_sub(1);
    }

    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let Some(topic) = self.channels.topic_named(channel.topic()) else {
            return;
        };
        let frame = self
            .latest
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .get(&topic)
            .cloned();
        if let (Some(f), Some(sink)) = (frame, client.sink_id()) {
            self.channels.log_to(&f, sink);
        }
    }
}

pub struct Live {
    address: SocketAddr,
    queue: Arc<(Mutex<Queue>, Condvar)>,
    thread: Option<JoinHandle<(u64, u64, u64)>>,
}

/// `HOST:PORT` with an IP address (no name lookup: the stack names its endpoints).
pub fn parse_address(s: &str) -> Result<SocketAddr, LiveError> {
    let (host, port) = s
        .rsplit_once(':')
        .ok_or_else(|| LiveError::Address(s.into()))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    let ip: IpAddr = host.parse().map_err(|_| LiveError::Address(s.into()))?;
    let port: u16 = port.parse().map_err(|_| LiveError::Address(s.into()))?;
    Ok(SocketAddr::new(ip, port))
}

impl Live {
    /// Bind the server (port 0: any free one) and start the thread that feeds it.
    pub fn start(address: SocketAddr, topics: &[Topic]) -> Result<Live, LiveError> {
        let serve = |e: String| LiveError::Serve(address, e);
        let channels = Arc::new(Channels::new(topics).map_err(serve)?);
        let latched = Arc::new(Latched {
            channels: Arc::clone(&channels),
            latest: Mutex::default(),
            viewers: Mutex::default(),
        });
        let server = WebSocketServer::new()
            .name("auv-stack")
            .listener(Arc::clone(&latched) as Arc<dyn ServerListener>)
            .bind(address.ip().to_string(), address.port())
            .capabilities([Capability::Time])
            .message_backlog_size(OUTBOX)
            .context(&channels.context)
            .start_blocking()
            .map_err(|e| serve(e.to_string()))?;
        let bound = SocketAddr::new(address.ip(), server.port());
        let queue: Arc<(Mutex<Queue>, Condvar)> = Arc::default();
        let feed = Arc::clone(&queue);
        let thread = std::thread::Builder::new()
            .name("live".into())
            .spawn(move || feed_server(&feed, &latched, server))
            .map_err(|e| LiveError::Serve(bound, e.to_string()))?;
        Ok(Live {
            address: bound,
            queue,
            thread: Some(thread),
        })
    }

    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Queue frames for the viewers; never blocks on them.
    pub fn push(&self, frames: &[Frame]) {
        if frames.is_empty() {
            return;
        }
        let (lock, wake) = &*self.queue;
        let mut q = lock
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        for f in frames {
            if q.frames.len() >= QUEUE {
                q.frames.pop_front();
                q.dropped += 1;
            }
            q.frames.push_back(f.clone());
        }
        wake.notify_one();
    }

    /// Send what is queued, stop the server, and say what it did.
    pub fn finish(mut self) -> LiveSummary {
        let (lock, wake) = &*self.queue;
        lock.lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .closed = true;
        wake.notify_one();
        let (sent, clients, clients_max) = self
            .thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default();
        let dropped = lock
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .dropped;
        LiveSummary {
            address: self.address.to_string(),
            sent,
            dropped,
            clients,
            clients_max,
        }
    }
}

/// The live thread: frames to the server in order, the server's clock to simulation time.
fn feed_server(
    queue: &(Mutex<Queue>, Condvar),
    latched: &Latched,
    server: foxglove::WebSocketServerHandle,
) -> (u64, u64, u64) {
    let (lock, wake) = queue;
    let (mut sent, mut time) = (0u64, 0u64);
    loop {
        let batch: Vec<Frame> = {
            let mut q = lock
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            while q.frames.is_empty() && !q.closed {
                q = wake
                    .wait(q)
                    .unwrap_or_else(std::sync::PoisonError::into_inner);
            }
            if q.frames.is_empty() {
                break;
            }
            q.frames.drain(..).collect()
        };
        for f in &batch {
            latched.channels.log(f);
            if f.log_time_ns > time {
                time = f.log_time_ns;
                server.broadcast_time(time);
            }
        }
        sent += batch.len() as u64;
        let mut latest = latched
            .latest
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        for f in batch {
            latest.insert(f.topic, f);
        }
    }
    // Graceful (viewers get a close frame), but bounded: a viewer that stopped reading must
    // not hold the launcher; dropping the handle aborts what is left.
    let shutdown = server.stop();
    let (done, wait) = std::sync::mpsc::channel();
    let _ = std::thread::Builder::new()
        .name("live-stop".into())
        .spawn(move || {
            shutdown.wait_blocking();
            let _ = done.send(());
        });
    let _ = wait.recv_timeout(STOP_GRACE);
    let (_, clients, clients_max) = *latched.viewers();
    (sent, clients, clients_max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_are_ip_and_port() {
        assert_eq!(
            parse_address("127.0.0.1:8765").unwrap(),
            "127.0.0.1:8765".parse().unwrap()
        );
        assert_eq!(
            parse_address("[::1]:9").unwrap(),
            "[::1]:9".parse().unwrap()
        );
        for bad in ["localhost:8765", "127.0.0.1", "127.0.0.1:99999", ":8765"] {
            let e = parse_address(bad).unwrap_err().to_string();
            assert!(e.contains("--live") && e.contains(bad), "{e}");
        }
    }
}
