//! zenoh sessions the stack opens: endpoints the user names, nothing else.
//!
//! zenoh's defaults scout for peers with UDP multicast (224.0.0.224:7446), gossip the peers
//! they learn, and a default peer listens on `tcp/[::]:0` (every interface). Every session
//! the stack opens turns scouting and gossip off and listens and connects exactly where its
//! flags say; `--zenoh-config FILE` is the explicit way to ask for anything else (discovery on
//! a vehicle LAN, TLS), and then the file's settings win except for the named endpoints.

use std::path::Path;
use std::time::Duration;

use anyhow::Context;

/// A TCP endpoint in zenoh's spelling, `tcp/HOST:PORT`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Endpoint(String);

impl Endpoint {
    /// Parse `tcp/HOST:PORT` (an IP address or a host name, a port 1-65535); `flag` names the
    /// option in the error.
    pub fn parse(flag: &str, s: &str) -> anyhow::Result<Endpoint> {
        let rest = s.strip_prefix("tcp/").ok_or_else(|| {
            anyhow::anyhow!("{flag} {s:?}: expected tcp/HOST:PORT (e.g. tcp/127.0.0.1:7447); only TCP is built in")
        })?;
        let (host, port) = rest
            .rsplit_once(':')
            .ok_or_else(|| anyhow::anyhow!("{flag} {s:?}: no port (expected tcp/HOST:PORT)"))?;
        let port: u16 = port
            .parse()
            .ok()
            .filter(|p| *p > 0)
            .ok_or_else(|| anyhow::anyhow!("{flag} {s:?}: port {port:?} is not 1-65535"))?;
        if host.is_empty() {
            anyhow::bail!("{flag} {s:?}: no host (expected tcp/HOST:PORT)");
        }
        if !is_host(host) {
            anyhow::bail!(
                "{flag} {s:?}: {host:?} is neither an IP address ([..] around IPv6) nor a host name"
            );
        }
        Ok(Endpoint(format!("tcp/{host}:{port}")))
    }

    /// The endpoint is one this host can listen on: its host names an address of this host
    /// and the port is free (bound and released at once). `flag` names the option in the
    /// error. Checked before anything starts: a bridge that cannot bind would only fail later.
    pub fn check_listen(&self, flag: &str) -> anyhow::Result<()> {
        use std::net::ToSocketAddrs;
        let hostport = &self.0["tcp/".len()..];
        let unbracketed = hostport.replace(['[', ']'], "");
        let (host, port) = unbracketed
            .rsplit_once(':')
            .ok_or_else(|| anyhow::anyhow!("{flag} {self}: no port"))?;
        let port: u16 = port
            .parse()
            .map_err(|_| anyhow::anyhow!("{flag} {self}: bad port"))?;
        let addrs: Vec<std::net::SocketAddr> = (host, port)
            .to_socket_addrs()
            .map_err(|e| anyhow::anyhow!("{flag} {self}: cannot resolve {host:?}: {e}"))?
            .collect();
        let mut last = None;
        for a in &addrs {
            match std::net::TcpListener::bind(a) {
                Ok(_) => return Ok(()),
                Err(e) => last = Some((*a, e)),
            }
        }
        match last {
            Some((a, e)) if e.kind() == std::io::ErrorKind::AddrNotAvailable => {
                Err(anyhow::anyhow!(
                    "{flag} {self}: cannot listen there: {a} is not an address of this host ({e})"
                ))
            }
            Some((a, e)) => Err(anyhow::anyhow!("{flag} {self}: cannot listen on {a}: {e}")),
            None => Err(anyhow::anyhow!(
                "{flag} {self}: {host:?} resolves to no address"
            )),
        }
    }

    /// A free TCP port on 127.0.0.1 as an endpoint (the kernel's pick, released at once).
    pub fn free_loopback() -> anyhow::Result<Endpoint> {
        let l = std::net::TcpListener::bind("127.0.0.1:0").context("no free port on 127.0.0.1")?;
        let port = l.local_addr()?.port();
        Ok(Endpoint(format!("tcp/127.0.0.1:{port}")))
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// What a session is to the others on the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Talks to the sessions it is connected to (both ends of `bench ipc`'s zenoh row).
    Peer,
    /// Also forwards between the sessions connected to it: a bridge that listens is where a
    /// vehicle's other seat and shore stations meet.
    Router,
    /// Everything goes through the router it connects to (zenoh peers do not forward for
    /// each other): a bridge that only connects, a shore station.
    Client,
}

/// The configuration of a session that listens on `listen` and connects to `connect` and
/// does nothing else: no multicast scouting, no gossip, quick reconnection (a restarted
/// bridge is back within a second).
pub fn config(
    mode: Mode,
    listen: &[Endpoint],
    connect: &[Endpoint],
    file: Option<&Path>,
) -> anyhow::Result<zenoh::Config> {
    let mut config = match file {
        Some(path) => zenoh::Config::from_file(path)
            .map_err(|e| anyhow::anyhow!("--zenoh-config {}: {e}", path.display()))?,
        None => {
            let mut c = zenoh::Config::default();
            let mode = match mode {
                Mode::Peer => r#""peer""#,
                Mode::Router => r#""router""#,
                Mode::Client => r#""client""#,
            };
            for (key, value) in [
                ("mode", mode),
                ("scouting/multicast/enabled", "false"),
                ("scouting/gossip/enabled", "false"),
                // Do not wait for a peer at start-up; keep trying in the background (a
                // timeout of 0 would mean one attempt and no retry).
                ("connect/timeout_ms", "-1"),
                ("connect/exit_on_failure", "false"),
                (
                    "connect/retry",
                    "{period_init_ms: 50, period_max_ms: 500, period_increase_factor: 2}",
                ),
                // Plugins and the admin space answer queries on the session: not ours.
                ("adminspace/enabled", "false"),
            ] {
                set(&mut c, key, value)?;
            }
            c
        }
    };
    let list = |eps: &[Endpoint]| {
        serde_json::to_string(&eps.iter().map(|e| e.as_str()).collect::<Vec<_>>())
            .unwrap_or_else(|_| "[]".into())
    };
    // Always explicit, also when empty: the default would listen on every interface.
    if file.is_none() || !listen.is_empty() {
        set(&mut config, "listen/endpoints", &list(listen))?;
    }
    if file.is_none() || !connect.is_empty() {
        set(&mut config, "connect/endpoints", &list(connect))?;
    }
    Ok(config)
}

/// An IP literal (IPv6 in brackets, as zenoh spells it) or a DNS host name (RFC 1123 labels:
/// 1-63 letters, digits and hyphens, not starting or ending with a hyphen).
fn is_host(host: &str) -> bool {
    if let Some(v6) = host.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
        return v6.parse::<std::net::Ipv6Addr>().is_ok();
    }
    if host.parse::<std::net::Ipv4Addr>().is_ok() {
        return true;
    }
    // All-numeric dotted names that are not valid IPv4 (999.1.1.1) are mistakes, not names.
    if host
        .split('.')
        .all(|l| l.bytes().all(|b| b.is_ascii_digit()))
    {
        return false;
    }
    host.len() <= 253
        && host.split('.').all(|label| {
            !label.is_empty()
                && label.len() <= 63
                && !label.starts_with('-')
                && !label.ends_with('-')
                && label
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b == b'-')
        })
}

fn set(config: &mut zenoh::Config, key: &str, value: &str) -> anyhow::Result<()> {
    config
        .insert_json5(key, value)
        .map_err(|e| anyhow::anyhow!("zenoh config {key} = {value}: {e}"))
}

/// Open a session with [`config`].
pub fn open(
    mode: Mode,
    listen: &[Endpoint],
    connect: &[Endpoint],
    file: Option<&Path>,
) -> anyhow::Result<zenoh::Session> {
    use zenoh::Wait;
    let config = config(mode, listen, connect, file)?;
    zenoh::open(config).wait().map_err(|e| {
        let names: Vec<&str> = listen.iter().map(|e| e.as_str()).collect();
        anyhow::anyhow!("cannot open the zenoh session (listen {names:?}): {e}")
    })
}

/// The frames a bridge that announced the liveliness token `token`
/// (`auv/<vehicle>/_bridge/<side>`) still holds in its `_recent` cache, oldest first: what a
/// peer that joined late missed. With the cache's key; none when the token names no
/// vehicle or nobody answers within [`QUERY_TIMEOUT`].
pub fn recent_frames(session: &zenoh::Session, token: &str) -> (String, Vec<Vec<u8>>) {
    use zenoh::Wait;
    let Some(vehicle) = token.strip_prefix("auv/").and_then(|t| t.split('/').next()) else {
        return (String::new(), Vec::new());
    };
    let side = token.rsplit('/').next().unwrap_or("");
    let key = format!("auv/{vehicle}/_recent/{side}");
    let Ok(replies) = session
        .get(key.clone())
        .target(zenoh::query::QueryTarget::All)
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(QUERY_TIMEOUT)
        .wait()
    else {
        return (key, Vec::new());
    };
    let mut frames = Vec::new();
    while let Ok(reply) = replies.recv() {
        if let Ok(sample) = reply.result() {
            frames.push(sample.payload().to_bytes().into_owned());
        }
    }
    (key, frames)
}

/// A publisher on `key` that waits for the link rather than drop a message (a lockstep
/// mission must not lose one).
pub fn lossless_publisher(
    session: &zenoh::Session,
    key: String,
) -> anyhow::Result<zenoh::pubsub::Publisher<'static>> {
    use zenoh::Wait;
    session
        .declare_publisher(key.clone())
        .congestion_control(zenoh::qos::CongestionControl::Block)
        .wait()
        .map_err(|e| anyhow::anyhow!("cannot declare the zenoh publisher {key}: {e}"))
}

/// How long a query for a peer's recent messages may take before the bridge goes on without
/// the answer (and asks again at the next gap).
pub const QUERY_TIMEOUT: Duration = Duration::from_secs(2);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_tcp_host_port_and_errors_name_the_flag() {
        assert_eq!(
            Endpoint::parse("--listen", "tcp/127.0.0.1:7447")
                .unwrap()
                .as_str(),
            "tcp/127.0.0.1:7447"
        );
        for bad in [
            "udp/127.0.0.1:7447",
            "tcp/127.0.0.1",
            "tcp/:7447",
            "tcp/h:0",
            "tcp/999.1.1.1:7447",
            "tcp/-host:7447",
            "tcp/a b:7447",
            "tcp/::1:7447",
            "tcp/[::g]:7447",
        ] {
            let e = Endpoint::parse("--connect", bad).unwrap_err().to_string();
            assert!(e.starts_with("--connect"), "{bad}: {e}");
        }
        for good in [
            "tcp/[::1]:7447",
            "tcp/front-seat.local:7447",
            "tcp/10.0.0.1:1",
        ] {
            assert!(Endpoint::parse("--connect", good).is_ok(), "{good}");
        }
    }

    #[test]
    fn a_listen_endpoint_must_be_an_address_of_this_host_with_a_free_port() {
        let free = Endpoint::free_loopback().unwrap();
        free.check_listen("--link").unwrap();
        // TEST-NET-1 (RFC 5737) is assigned to no host.
        let foreign = Endpoint::parse("--link", "tcp/192.0.2.1:7447").unwrap();
        let e = foreign.check_listen("--link").unwrap_err().to_string();
        assert!(
            e.starts_with("--link tcp/192.0.2.1:7447") && e.contains("not an address of this host"),
            "{e}"
        );
        // A port in use.
        let held = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let port = held.local_addr().unwrap().port();
        let busy = Endpoint::parse("--listen", &format!("tcp/127.0.0.1:{port}")).unwrap();
        let e = busy.check_listen("--listen").unwrap_err().to_string();
        assert!(
            e.starts_with("--listen") && e.contains("cannot listen"),
            "{e}"
        );
    }

    #[test]
    fn the_default_configuration_scouts_nowhere_and_listens_only_where_named() {
        let ep = Endpoint::parse("--listen", "tcp/127.0.0.1:7447").unwrap();
        let c = config(Mode::Router, std::slice::from_ref(&ep), &[], None).unwrap();
        let get = |k: &str| c.get_json(k).unwrap();
        assert_eq!(get("scouting/multicast/enabled"), "false");
        assert_eq!(get("scouting/gossip/enabled"), "false");
        assert!(get("listen/endpoints").contains("tcp/127.0.0.1:7447"));
        assert_eq!(get("connect/endpoints"), "[]");
        // Nothing named: nothing listened on (zenoh's own default is tcp/[::]:0).
        let c = config(Mode::Client, &[], &[], None).unwrap();
        assert_eq!(c.get_json("listen/endpoints").unwrap(), "[]");
    }
}
