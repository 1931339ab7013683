//! `fleet run --cut-link`: a vehicle's link to the allocator that can be cut and restored.
//!
//! The vehicle's bridge connects to a loopback relay instead of the allocator; the relay
//! copies bytes both ways. Cutting closes every connection through it and turns away new
//! ones until it is restored, so both ends see the link go as they would see a modem drop:
//! the allocator's router loses the vehicle's session (its bridge's liveliness token goes),
//! the bridge keeps trying to reconnect. Nothing of zenoh's is changed: this is the wire.

use std::io::{Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::Context;

use crate::link::session::Endpoint;

pub struct CutLink {
    endpoint: Endpoint,
    cut: Arc<AtomicBool>,
    open: Arc<Mutex<Vec<TcpStream>>>,
}

impl CutLink {
    /// A relay on a free loopback port to `to` (a `tcp/127.0.0.1:PORT` endpoint).
    pub fn start(to: &Endpoint) -> anyhow::Result<CutLink> {
        let target: SocketAddr = (to.as_str().strip_prefix("tcp/"))
            .and_then(|a| a.parse().ok())
            .with_context(|| format!("--cut-link needs a tcp/IP:PORT allocator, not {to}"))?;
        let listener = TcpListener::bind("127.0.0.1:0").context("no free port on 127.0.0.1")?;
        let endpoint = Endpoint::parse("--cut-link", &format!("tcp/{}", listener.local_addr()?))?;
        let cut = Arc::new(AtomicBool::new(false));
        let open: Arc<Mutex<Vec<TcpStream>>> = Arc::default();
        let (c, o) = (Arc::clone(&cut), Arc::clone(&open));
        std::thread::Builder::new()
            .name("cut-link".into())
            .spawn(move || accept(&listener, target, &c, &o))?;
        Ok(CutLink {
            endpoint,
            cut,
            open,
        })
    }

    /// Where the vehicle connects.
    pub fn endpoint(&self) -> &Endpoint {
        &self.endpoint
    }

    /// Close every connection and turn new ones away.
    pub fn cut(&self) {
        self.cut.store(true, Ordering::SeqCst);
        let mut open = self.open.lock().unwrap_or_else(|e| e.into_inner());
        for s in open.drain(..) {
            let _ = s.shutdown(Shutdown::Both);
        }
    }

    pub fn restore(&self) {
        self.cut.store(false, Ordering::SeqCst);
    }

    pub fn is_cut(&self) -> bool {
        self.cut.load(Ordering::SeqCst)
    }
}

fn accept(
    listener: &TcpListener,
    target: SocketAddr,
    cut: &Arc<AtomicBool>,
    open: &Arc<Mutex<Vec<TcpStream>>>,
) {
    for inbound in listener.incoming() {
        let Ok(inbound) = inbound else { continue };
        if cut.load(Ordering::SeqCst) {
            let _ = inbound.shutdown(Shutdown::Both);
            continue;
        }
        let Ok(outbound) = TcpStream::connect_timeout(&target, Duration::from_secs(2)) else {
            let _ = inbound.shutdown(Shutdown::Both);
            continue;
        };
        let _ = (inbound.set_nodelay(true), outbound.set_nodelay(true));
        let clones = (inbound.try_clone(), outbound.try_clone());
        let (Ok(in2), Ok(out2)) = clones else {
            continue;
        };
        {
            let mut o = open.lock().unwrap_or_else(|e| e.into_inner());
            o.retain(|s| s.peer_addr().is_ok());
            if let (Ok(a), Ok(b)) = (inbound.try_clone(), outbound.try_clone()) {
                o.extend([a, b]);
            }
        }
        // A cut between the check and the registration above would miss these two.
        if cut.load(Ordering::SeqCst) {
            let _ = (
                inbound.shutdown(Shutdown::Both),
                outbound.shutdown(Shutdown::Both),
            );
            continue;
        }
        std::thread::spawn(move || pipe(inbound, out2));
        std::thread::spawn(move || pipe(outbound, in2));
    }
}

/// Bytes from `from` to `to` until either side closes; then both are closed.
fn pipe(mut from: TcpStream, mut to: TcpStream) {
    let mut buf = [0u8; 16 * 1024];
    loop {
        match from.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => {
                if to.write_all(&buf[..n]).is_err() {
                    break;
                }
            }
        }
    }
    let _ = (from.shutdown(Shutdown::Both), to.shutdown(Shutdown::Both));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cut_link_closes_what_is_open_and_turns_new_connections_away_until_restored() {
        let server = TcpListener::bind("127.0.0.1:0").unwrap();
        let to = Endpoint::parse("t", &format!("tcp/{}", server.local_addr().unwrap())).unwrap();
        std::thread::spawn(move || {
            for s in server.incoming().flatten() {
                std::thread::spawn(move || {
                    let mut s = s;
                    let mut b = [0u8; 64];
                    while let Ok(n) = s.read(&mut b) {
                        if n == 0 || s.write_all(&b[..n]).is_err() {
                            break;
                        }
                    }
                });
            }
        });
        let link = CutLink::start(&to).unwrap();
        let addr: SocketAddr = link.endpoint().as_str()[4..].parse().unwrap();
        let echo = |s: &mut TcpStream| -> bool {
            s.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
            let mut b = [0u8; 4];
            s.write_all(b"ping").is_ok() && s.read_exact(&mut b).is_ok() && &b == b"ping"
        };
        let mut a = TcpStream::connect(addr).unwrap();
        assert!(echo(&mut a), "bytes go through");
        link.cut();
        assert!(!echo(&mut a), "an open connection is closed");
        let mut b = TcpStream::connect(addr).unwrap();
        assert!(!echo(&mut b), "a new one is turned away");
        link.restore();
        let mut c = TcpStream::connect(addr).unwrap();
        assert!(echo(&mut c), "restored");
    }
}
