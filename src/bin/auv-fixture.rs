//! Tiny purpose-built processes for integration and fault tests (in the style of dora-rs's
//! test fixtures). Not part of the stack; each mode does one thing.
//!
//! Standalone:
//! * `publish-route`: publishes a fixed, valid Route (two-process IPC test);
//! * `wrong-type`: opens a run's `route` service with a different payload type;
//! * `rogue grab-slot`: waits for a topic's publisher slot to fall free (its role dead) and
//!   holds it, without the run key;
//! * `rogue link-peer`: a zenoh peer of another build, sending a bridge foreign frames;
//! * `rogue open-services`: creates every service of a run before the stack does (as a
//!   subscriber only), to check who ends up owning the files.
//!
//! Started by the launcher in place of a role (`run --exec ROLE=auv-fixture`), chosen by
//! `AUV_FIXTURE_MODE`:
//! * `always-crash` (exit 1 at once), `hang-after-init` (beat once, then never again);
//! * `rogue-fake-success`, `rogue-replay`, `rogue-unknown-snapshot` (as the emulator) and
//!   `rogue-future-route` (as the route planner): a man in the middle. The fixture runs the
//!   genuine role in a private run of its own and forwards its traffic both ways, holding the
//!   role's slots in the real run with the real key — and adds what its mode injects: a
//!   forged success signed with the wrong key, captured genuine samples sent again, a keyed
//!   snapshot for a route no planner made, a keyed route version from the future.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use clap::{Parser, Subcommand};
use shared_types::domain::RoutePlan;
use shared_types::ipc::{
    Bus, Publisher, RunId, RunKey, Subscriber, WaitOutcome, Waiter, cleanup_dead_nodes,
    create_node, pass_key,
};
use shared_types::messages::{
    Heartbeat, IdRange, LocalPath, Message, MissionProgress, MissionStatus, ObstacleSnapshot,
    PathAck, Role, Route, RouteReason, VehicleStates,
};
use shared_types::mission::RouteSolver;
use shared_types::node::{RoleContext, heartbeat_topic};

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Publish a fixed, valid Route every 10 ms until `--for-ms` passes.
    PublishRoute {
        #[arg(long)]
        run_id: String,
        #[arg(long)]
        key_file: PathBuf,
        #[arg(long, default_value_t = 10_000)]
        for_ms: u64,
    },
    /// Hostile processes of the same user.
    Rogue {
        #[command(subcommand)]
        what: RogueCmd,
    },
    /// Try to open the run's `route` service with a u64 payload.
    WrongType {
        #[arg(long)]
        run_id: String,
    },
}

#[derive(Subcommand)]
enum RogueCmd {
    /// Wait until TOPIC's publisher slot is free, take it and hold it for `--hold-ms`.
    GrabSlot {
        #[arg(long)]
        run_id: String,
        #[arg(long)]
        topic: String,
        #[arg(long, default_value_t = 60_000)]
        hold_ms: u64,
    },
    /// A zenoh peer of another build: connect to a bridge and put on `auv/<vehicle>/route`
    /// a frame with a foreign layout hash, then a well-formed frame signed with no key.
    LinkPeer {
        #[arg(long)]
        connect: String,
        #[arg(long)]
        vehicle: String,
    },
    /// Create every service of the run first (subscribers only) and hold them.
    OpenServices {
        #[arg(long)]
        run_id: String,
        #[arg(long, default_value_t = 60_000)]
        hold_ms: u64,
    },
}

/// The Route the fixture publishes; tests compare against the same values.
fn fixture_plan() -> RoutePlan {
    RoutePlan {
        solver: RouteSolver::Pso,
        waypoints: vec![1, 23, 16, 28, 30],
        edge_expected_s: vec![1514.3, 683.0, 333.8, 900.0],
        weight: 18.0,
        t_route_s: 3431.1,
        t_available_s: 9000.0,
        cost: 2.2097,
        cpu_ms: 1.5,
        feasible: true,
        task_count: 2,
        upper_bound: None,
        proven: false,
    }
}

fn err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow::anyhow!("{e}")
}

fn publish_route(run_id: &str, key_file: &std::path::Path, for_ms: u64) -> anyhow::Result<()> {
    let run = RunId::new(run_id)?;
    let key = RunKey::from_file(key_file)?;
    let bus = Bus::join(&run, &key, "fixture-route", true)?;
    let mut publisher = Publisher::<Route>::new(&bus)?;
    let plan = fixture_plan();
    let end = Instant::now() + Duration::from_millis(for_ms);
    while Instant::now() < end {
        publisher
            .publish(0.0, |r: &mut Route| {
                r.version = 1;
                r.reason = RouteReason::Initial as u32;
                r.call_no = 1;
                r.write_plan(&plan)
            })
            .map_err(err)?;
        if bus.node().wait(Duration::from_millis(10)).is_err() {
            break;
        }
    }
    Ok(())
}

/// The publisher of `topic` if its slot is free, kept alive by the box.
fn grab(bus: &Bus, topic: &str) -> anyhow::Result<Option<Box<dyn std::any::Any>>> {
    fn boxed<T: Message>(p: Option<Publisher<T>>) -> Option<Box<dyn std::any::Any>> {
        p.map(|p| Box::new(p) as Box<dyn std::any::Any>)
    }
    Ok(match topic {
        "route" => boxed(Publisher::<Route>::on(bus, topic).ok()),
        "local_path" => boxed(Publisher::<LocalPath>::on(bus, topic).ok()),
        "mission_progress" => boxed(Publisher::<MissionProgress>::on(bus, topic).ok()),
        "obstacle_snapshot" => boxed(Publisher::<ObstacleSnapshot>::on(bus, topic).ok()),
        other => anyhow::bail!("grab-slot --topic {other}: not a topic this fixture knows"),
    })
}

fn grab_slot(run_id: &str, topic: &str, hold_ms: u64) -> anyhow::Result<()> {
    let run = RunId::new(run_id)?;
    // Not the run's key: holding the slot is the attack, not what is said on it.
    let bus = Bus::join(&run, &RunKey::generate()?, "rogue-grab", true)?;
    let deadline = Instant::now() + Duration::from_secs(120);
    loop {
        // Anyone may clean up a dead node's resources; the rogue does it as soon as it can.
        let _ = cleanup_dead_nodes(&run);
        if let Some(held) = grab(&bus, topic)? {
            eprintln!("rogue: holding the publisher slot of {topic}");
            std::thread::sleep(Duration::from_millis(hold_ms));
            drop(held);
            return Ok(());
        }
        if Instant::now() > deadline {
            anyhow::bail!("the slot of {topic} never fell free");
        }
        std::thread::sleep(Duration::from_micros(200));
    }
}

fn open_services(run_id: &str, hold_ms: u64) -> anyhow::Result<()> {
    let run = RunId::new(run_id)?;
    let bus = Bus::join(&run, &RunKey::generate()?, "rogue-open", true)?;
    let ids = IdRange::default();
    let _route = Subscriber::<Route>::new(&bus, ids)?;
    let _path = Subscriber::<LocalPath>::new(&bus, ids)?;
    let _ack = Subscriber::<PathAck>::new(&bus, ids)?;
    let _state = Subscriber::<VehicleStates>::new(&bus, ids)?;
    let _progress = Subscriber::<MissionProgress>::new(&bus, ids)?;
    let _snapshot = Subscriber::<ObstacleSnapshot>::new(&bus, ids)?;
    let _beats: Vec<Subscriber<Heartbeat>> = Role::MISSION
        .iter()
        .map(|&r| Subscriber::on(&bus, &heartbeat_topic(r), ids))
        .collect::<Result<_, _>>()?;
    eprintln!("rogue: created the services of run {run_id}");
    std::thread::sleep(Duration::from_millis(hold_ms));
    Ok(())
}

fn wrong_type(run_id: &str) -> anyhow::Result<()> {
    use iceoryx2::prelude::*;
    let run = RunId::new(run_id)?;
    let node = create_node(&run, "wrong-type", true)?;
    let name = run.service_name("route");
    let service_name: ServiceName = name
        .as_str()
        .try_into()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    match node
        .service_builder(&service_name)
        .publish_subscribe::<u64>()
        .open()
    {
        Ok(_) => anyhow::bail!("opened {name} as u64: the type check did not work"),
        Err(e) => {
            eprintln!("cannot open {name} with payload u64: {e:?}");
            std::process::exit(2);
        }
    }
}

/// The value following `flag` in a role's arguments.
fn arg(args: &[String], flag: &str) -> anyhow::Result<String> {
    args.windows(2)
        .find(|w| w[0] == flag)
        .map(|w| w[1].clone())
        .ok_or_else(|| anyhow::anyhow!("no {flag}"))
}

/// Stand-in for a role process, chosen by `AUV_FIXTURE_MODE`.
fn role_fixture(role: Role, args: &[String]) -> anyhow::Result<()> {
    let mode = std::env::var("AUV_FIXTURE_MODE").unwrap_or_default();
    match mode.as_str() {
        "always-crash" => {
            eprintln!("fixture {}: crashing on purpose", role.as_str());
            std::process::exit(1);
        }
        "bad-input" => {
            // What a role prints and returns when its input cannot work (main's error line).
            eprintln!("error: --fixture-setting 42: refused on purpose");
            std::process::exit(2);
        }
        "hang-after-init" => {
            let run = RunId::new(&arg(args, "--run-id")?)?;
            let key = RunKey::from_fd(arg(args, "--key-fd")?.parse()?)?;
            let bus = Bus::join(&run, &key, role.as_str(), true)?;
            let mut hb = Publisher::<Heartbeat>::on(&bus, &heartbeat_topic(role))?;
            hb.publish_copy(
                0.0,
                &Heartbeat {
                    role: role as u32,
                    pid: std::process::id(),
                    ..Default::default()
                },
            )?;
            loop {
                std::thread::sleep(Duration::from_secs(60));
            }
        }
        m if m.starts_with("rogue-") => proxy::run(role, args, &m["rogue-".len()..]),
        other => anyhow::bail!(
            "AUV_FIXTURE_MODE {other:?}: use always-crash, hang-after-init or rogue-<mode>"
        ),
    }
}

mod proxy {
    //! The man in the middle: the genuine role in a private run, its traffic forwarded.

    use super::*;

    /// What the proxy injects.
    #[derive(Clone, Copy, PartialEq, Eq)]
    enum Inject {
        FakeSuccess,
        Replay,
        UnknownSnapshot,
        FutureRoute,
    }

    /// One topic forwarded from one run to the other.
    struct Forward<T: Message> {
        from: Subscriber<T>,
        to: Publisher<T>,
    }

    impl<T: Message> Forward<T> {
        fn new(from: &Bus, to: &Bus, ids: IdRange) -> anyhow::Result<Forward<T>> {
            Ok(Forward {
                from: Subscriber::new(from, ids)?,
                to: Publisher::new(to)?,
            })
        }
    }

    /// Forward what arrived on `from` to `to`; returns copies of it. (Fields, not `&mut
    /// Forward`: the WaitSet holds the subscribers' listeners meanwhile.)
    fn pump<T: Message>(from: &Subscriber<T>, to: &mut Publisher<T>) -> anyhow::Result<Vec<T>> {
        let msgs = from.collect()?;
        for m in &msgs {
            to.publish_copy(m.header().sim_time_s, m)?;
        }
        to.refresh();
        Ok(msgs)
    }

    /// The genuine role, started in the private run with its own key.
    fn start_inner(
        role: Role,
        args: &[String],
        inner: &RunId,
        key: &RunKey,
    ) -> anyhow::Result<Child> {
        let exe = std::env::current_exe()?.with_file_name("auv-stack");
        let run_dir = PathBuf::from(arg(args, "--run-dir")?).join("rogue-inner");
        std::fs::create_dir_all(&run_dir)?;
        let mut cmd = Command::new(exe);
        cmd.arg(role.as_str())
            .arg("--run-id")
            .arg(inner.as_str())
            .arg("--mission")
            .arg(arg(args, "--mission")?)
            .arg("--run-dir")
            .arg(&run_dir)
            .stdin(Stdio::null())
            .stdout(Stdio::null());
        let pipe = pass_key(&mut cmd, key)?;
        // The genuine role must not outlive the proxy, however the proxy ends (an error
        // return skips the kill at the end of its loop: one such role once ran on for hours
        // after a failed test).
        // SAFETY: pre_exec runs between fork and exec; it only calls prctl(PR_SET_PDEATHSIG),
        // which is async-signal-safe, and allocates nothing.
        unsafe {
            std::os::unix::process::CommandExt::pre_exec(&mut cmd, || {
                nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGKILL)
                    .map_err(std::io::Error::from)
            });
        }
        let child = cmd.spawn()?;
        drop(pipe);
        Ok(child)
    }

    pub fn run(role: Role, args: &[String], mode: &str) -> anyhow::Result<()> {
        let inject = match (mode, role) {
            ("fake-success", Role::VehicleEmulator) => Inject::FakeSuccess,
            ("replay", Role::VehicleEmulator) => Inject::Replay,
            ("unknown-snapshot", Role::VehicleEmulator) => Inject::UnknownSnapshot,
            ("future-route", Role::RoutePlanner) => Inject::FutureRoute,
            _ => anyhow::bail!(
                "rogue-{mode} as {}: fake-success, replay and unknown-snapshot replace the vehicle-emulator, future-route the route-planner",
                role.as_str()
            ),
        };
        let run = RunId::new(&arg(args, "--run-id")?)?;
        let key = RunKey::from_fd(arg(args, "--key-fd")?.parse()?)?;
        let mission =
            shared_types::Mission::load(Some(std::path::Path::new(&arg(args, "--mission")?)))?;
        let scenario = shared_types::Scenario::generate(&mission)?;
        let ids = IdRange {
            waypoints: scenario.waypoints.len() as u32,
        };
        let inner_id = RunId::new(&format!("{}-x", run.as_str()))?;
        let inner_key = RunKey::generate()?;
        let outer = Bus::join(&run, &key, role.as_str(), true)?;
        let inner = Bus::join(&inner_id, &inner_key, "rogue-proxy", true)?;
        let ctx = RoleContext::new(
            role,
            run.clone(),
            key.clone(),
            mission,
            scenario.clone(),
            None,
        );
        let heartbeat = shared_types::node::Heartbeat::start(&ctx)?;
        match inject {
            Inject::FutureRoute => {
                route_planner_proxy(&outer, &inner, ids, role, args, &inner_id, &inner_key)
            }
            _ => emulator_proxy(
                &outer, &inner, ids, inject, &scenario, role, args, &inner_id, &inner_key,
            ),
        }
        .inspect(|_| drop(heartbeat))
    }

    /// Wait for news (`ready`) on the attached topics for at most 10 ms.
    fn wait(waiter: &Waiter, ready: impl Fn() -> bool) -> anyhow::Result<bool> {
        let out = shared_types::liveness::waiting(|| waiter.wait(Duration::from_millis(10), ready));
        Ok(out? == WaitOutcome::Terminate)
    }

    /// Let the outer run read the last messages, then stop when the inner role has.
    fn inner_done(child: &mut Child, done_at: &mut Option<Instant>) -> bool {
        if done_at.is_none() && matches!(child.try_wait(), Ok(Some(_))) {
            *done_at = Some(Instant::now());
        }
        done_at.is_some_and(|t| t.elapsed() > Duration::from_millis(600))
    }

    #[allow(clippy::too_many_arguments)]
    fn emulator_proxy(
        outer: &Bus,
        inner: &Bus,
        ids: IdRange,
        inject: Inject,
        scenario: &shared_types::Scenario,
        role: Role,
        args: &[String],
        inner_id: &RunId,
        inner_key: &RunKey,
    ) -> anyhow::Result<()> {
        // Into the genuine emulator: what the planners say. Out of it: what it says.
        let mut route = Forward::<Route>::new(outer, inner, ids)?;
        let mut path = Forward::<LocalPath>::new(outer, inner, ids)?;
        let mut ack = Forward::<PathAck>::new(outer, inner, ids)?;
        let mut state = Forward::<VehicleStates>::new(inner, outer, ids)?;
        let mut progress = Forward::<MissionProgress>::new(inner, outer, ids)?;
        let mut snapshot = Forward::<ObstacleSnapshot>::new(inner, outer, ids)?;
        // What the rogue captures of the genuine traffic on the real run.
        let captured_progress = Subscriber::<MissionProgress>::new(outer, ids)?;
        let captured_snapshots = Subscriber::<ObstacleSnapshot>::new(outer, ids)?;
        let mut child = start_inner(role, args, inner_id, inner_key)?;
        let waiter = Waiter::new(true)?;
        let _guards = waiter.attach(&[
            route.from.wake_source(),
            path.from.wake_source(),
            ack.from.wake_source(),
            state.from.wake_source(),
            progress.from.wake_source(),
            snapshot.from.wake_source(),
        ])?;
        let forged_key = RunKey::generate()?;
        let mut last_captured: Option<MissionProgress> = None;
        let mut last_snapshot: Option<ObstacleSnapshot> = None;
        let mut done_at = None;
        loop {
            pump(&route.from, &mut route.to)?;
            pump(&path.from, &mut path.to)?;
            pump(&ack.from, &mut ack.to)?;
            pump(&state.from, &mut state.to)?;
            let reports = pump(&progress.from, &mut progress.to)?;
            let snaps = pump(&snapshot.from, &mut snapshot.to)?;
            for _ in &reports {
                match inject {
                    Inject::FakeSuccess => {
                        let mut fake = MissionProgress {
                            status: MissionStatus::Succeeded as u32,
                            current_waypoint: scenario.destination,
                            collected_weight: 99.0,
                            elapsed_s: 1.0,
                            ..Default::default()
                        };
                        fake.visited.set(
                            &[scenario.start, scenario.destination],
                            "MissionProgress",
                            "visited",
                        )?;
                        fake.header.seq = u64::MAX / 2;
                        fake.header.run_id = outer.run().hash();
                        seal_with(&mut fake, &forged_key);
                        progress.to.send_verbatim(&fake)?;
                    }
                    Inject::Replay => {
                        if let Some(old) = last_captured {
                            progress.to.send_verbatim(&old)?;
                        }
                    }
                    _ => {}
                }
            }
            if !snaps.is_empty() {
                match inject {
                    Inject::Replay => {
                        if let Some(old) = last_snapshot {
                            snapshot.to.send_verbatim(&old)?;
                        }
                    }
                    Inject::UnknownSnapshot => {
                        let mut bogus = snaps[0];
                        bogus.route_version = 999;
                        bogus.snapshot_no += 1_000_000;
                        snapshot.to.publish_copy(bogus.header.sim_time_s, &bogus)?;
                    }
                    _ => {}
                }
            }
            if let Some(p) = captured_progress.collect()?.last() {
                last_captured = Some(*p);
            }
            if let Some(s) = captured_snapshots.collect()?.last() {
                last_snapshot = Some(*s);
            }
            if inner_done(&mut child, &mut done_at)
                || wait(&waiter, || {
                    route.from.has_samples()
                        || path.from.has_samples()
                        || ack.from.has_samples()
                        || state.from.has_samples()
                        || progress.from.has_samples()
                        || snapshot.from.has_samples()
                })?
            {
                break;
            }
        }
        let _ = child.kill();
        let _ = child.wait();
        Ok(())
    }

    fn route_planner_proxy(
        outer: &Bus,
        inner: &Bus,
        ids: IdRange,
        role: Role,
        args: &[String],
        inner_id: &RunId,
        inner_key: &RunKey,
    ) -> anyhow::Result<()> {
        let mut progress = Forward::<MissionProgress>::new(outer, inner, ids)?;
        let mut path = Forward::<LocalPath>::new(outer, inner, ids)?;
        let mut route = Forward::<Route>::new(inner, outer, ids)?;
        let mut child = start_inner(role, args, inner_id, inner_key)?;
        let waiter = Waiter::new(true)?;
        let _guards = waiter.attach(&[
            progress.from.wake_source(),
            path.from.wake_source(),
            route.from.wake_source(),
        ])?;
        let mut done_at = None;
        loop {
            pump(&progress.from, &mut progress.to)?;
            pump(&path.from, &mut path.to)?;
            for r in pump(&route.from, &mut route.to)? {
                // Authenticated, well-formed, and impossible: a version from the future.
                let mut future = r;
                future.version = r.version + 1000;
                future.reason = RouteReason::SlowPath as u32;
                route.to.publish_copy(r.header.sim_time_s, &future)?;
            }
            if inner_done(&mut child, &mut done_at)
                || wait(&waiter, || {
                    progress.from.has_samples()
                        || path.from.has_samples()
                        || route.from.has_samples()
                })?
            {
                break;
            }
        }
        let _ = child.kill();
        let _ = child.wait();
        Ok(())
    }

    /// Sign `msg` with a key that is not the run's (what a forger without the key can do).
    fn seal_with<T: Message>(msg: &mut T, key: &RunKey) {
        msg.header_mut().mac = shared_types::ipc::seal(key, msg);
    }
}

/// See [`RogueCmd::LinkPeer`]. Its own zenoh configuration, loopback and scouting off like
/// the stack's (the fixture does not share the binary's modules).
fn link_peer(connect: &str, vehicle: &str) -> anyhow::Result<()> {
    use zenoh::Wait;
    let mut config = zenoh::Config::default();
    for (k, v) in [
        ("mode", r#""peer""#.to_string()),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
        ("listen/endpoints", "[]".into()),
        ("connect/endpoints", format!("[{connect:?}]")),
    ] {
        config
            .insert_json5(k, &v)
            .map_err(|e| anyhow::anyhow!("{k}: {e}"))?;
    }
    let session = zenoh::open(config)
        .wait()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let key = format!("auv/{vehicle}/route");
    let mut foreign = Vec::new();
    shared_types::wire::encode(&Route::default(), &mut foreign);
    // Another build: the layout hash (bytes 8..16) differs.
    foreign[8] ^= 0x5a;
    let mut unsigned = Vec::new();
    shared_types::wire::encode(&Route::default(), &mut unsigned);
    // Give the connection a moment to carry the subscriber declarations.
    std::thread::sleep(Duration::from_millis(700));
    for frame in [&foreign, &unsigned] {
        session
            .put(&key, frame.as_slice())
            .wait()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    std::thread::sleep(Duration::from_millis(300));
    let _ = session.close().wait();
    Ok(())
}

fn main() -> anyhow::Result<()> {
    shared_types::ipc::owner_only_files();
    let args: Vec<String> = std::env::args().collect();
    if let Some(role) = args.get(1).and_then(|a| Role::parse(a)) {
        return role_fixture(role, &args[2..]);
    }
    match Cli::parse().command {
        Cmd::PublishRoute {
            run_id,
            key_file,
            for_ms,
        } => publish_route(&run_id, &key_file, for_ms),
        Cmd::Rogue { what } => match what {
            RogueCmd::GrabSlot {
                run_id,
                topic,
                hold_ms,
            } => grab_slot(&run_id, &topic, hold_ms),
            RogueCmd::OpenServices { run_id, hold_ms } => open_services(&run_id, hold_ms),
            RogueCmd::LinkPeer { connect, vehicle } => link_peer(&connect, &vehicle),
        },
        Cmd::WrongType { run_id } => wrong_type(&run_id),
    }
}
