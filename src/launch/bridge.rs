//! `auv-stack bridge`: the role that mirrors a run's topics between its iceoryx2 domain and
//! zenoh (the mechanics are in [`crate::link`]).

use std::path::PathBuf;

use clap::Args;
use zenoh::Wait;

use super::role::{RoleArgs, exit_code, split};
use crate::exit::{CmdResult, Failure};
use crate::link::bridge::bridge;
use crate::link::session::{self, Endpoint};
use crate::link::side::Side;
use shared_types::wire::BRIDGED_TOPICS;

#[derive(Debug, Args, Clone)]
pub struct BridgeArgs {
    #[command(flatten)]
    pub role: RoleArgs,
    /// The vehicle's name on the network (keys `auv/<vehicle>/<topic>`).
    #[arg(long, default_value = "v1")]
    pub vehicle: String,
    /// Which computer this bridge sits on.
    #[arg(long, value_enum)]
    pub side: Side,
    /// Listen for peers here, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Connect to a peer here, e.g. tcp/127.0.0.1:7447 (repeatable; retried until it answers).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Topics to bridge, comma-separated (default: what the other side needs).
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub topics: Vec<String>,
    /// This bridge is the only publisher of the other side's topics on its host (a seat of
    /// `run --split`): a publisher slot found taken is a foreign writer (exit 4), not a
    /// local role. Without it, a bridge beside a complete run on one host leaves topics that
    /// have their own publisher alone (it then only serves the run to peers).
    #[arg(long)]
    pub sole_publisher: bool,
    /// A zenoh configuration file (JSON5) instead of the stack's loopback-only default; the
    /// endpoints named by --listen/--connect still apply.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
}

/// A vehicle name: like a run id, so it is one key-expression chunk.
pub fn check_vehicle(name: &str) -> Result<(), Failure> {
    let ok = !name.is_empty()
        && name.len() <= 40
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(Failure::bad_input(anyhow::anyhow!(
            "--vehicle {name:?}: use 1-40 characters from [A-Za-z0-9_-]"
        )))
    }
}

impl BridgeArgs {
    pub fn run(&self) -> CmdResult {
        check_vehicle(&self.vehicle)?;
        let topics = self.topics()?;
        let parse = |flag: &str, list: &[String]| {
            list.iter()
                .map(|s| Endpoint::parse(flag, s))
                .collect::<anyhow::Result<Vec<_>>>()
                .map_err(Failure::bad_input)
        };
        let listen = parse("--listen", &self.listen)?;
        let connect = parse("--connect", &self.connect)?;
        for l in &listen {
            l.check_listen("--listen").map_err(Failure::bad_input)?;
        }
        if let Some(f) = &self.zenoh_config
            && !f.is_file()
        {
            return Err(Failure::bad_input(anyhow::anyhow!(
                "--zenoh-config {}: no such file",
                f.display()
            )));
        }
        let role = self.side.role();
        let ctx = self.role.context(role)?;
        // A bridge that listens is where the vehicle's seats and shore stations meet.
        let mode = if listen.is_empty() {
            session::Mode::Client
        } else {
            session::Mode::Router
        };
        let session = session::open(mode, &listen, &connect, self.zenoh_config.as_deref())
            .map_err(Failure::bad_input)?;
        let started = std::time::Instant::now();
        let result = bridge(
            &ctx,
            &session,
            &self.vehicle,
            self.side,
            &topics,
            self.sole_publisher,
        );
        let _ = session.close().wait();
        if self.role.key.key_fd.is_none() {
            eprintln!(
                "{}: {} after {:.1} s wall, {:.2} s CPU",
                role.as_str(),
                if result.is_ok() { "stopped" } else { "failed" },
                started.elapsed().as_secs_f64(),
                shared_types::clock::process_cpu_s(),
            );
        }
        exit_code(split(result, |e| e.as_ipc()))
    }

    fn topics(&self) -> Result<Vec<&'static str>, Failure> {
        if self.topics.is_empty() {
            return Ok(self.side.default_topics());
        }
        self.topics
            .iter()
            .map(|t| {
                BRIDGED_TOPICS.into_iter().find(|b| b == t).ok_or_else(|| {
                    Failure::bad_input(anyhow::anyhow!(
                        "--topics: {t:?} is not a bridged topic (one of {})",
                        BRIDGED_TOPICS.join(", ")
                    ))
                })
            })
            .collect()
    }
}
