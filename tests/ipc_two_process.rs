//! Two processes over iceoryx2: a child publishes a Route, this test receives and validates it.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::{ChildGuard, fixture_bin, temp_dir, unique_run_id};
use shared_types::ipc::{Bus, RunId, RunKey, Subscriber, WaitOutcome, Waiter};

/// A fresh key, and the owner-only file the fixture reads it from.
fn key_file(tag: &str) -> (RunKey, std::path::PathBuf) {
    let path = temp_dir(tag).join("run.key");
    let key = RunKey::generate().unwrap();
    key.write_new_file(&path).unwrap();
    (key, path)
}
use shared_types::messages::{IdRange, Route, RouteReason};

#[test]
fn route_published_by_a_child_process_arrives_valid() {
    let run_id = unique_run_id("route2p");
    let run = RunId::new(&run_id).unwrap();
    let (key, file) = key_file("route2p");
    let bus = Bus::join(&run, &key, "test-receiver", false).unwrap();
    let sub = Subscriber::<Route>::new(&bus, IdRange { waypoints: 30 }).unwrap();
    let _child = ChildGuard::spawn(Command::new(fixture_bin()).args([
        "publish-route",
        "--run-id",
        &run_id,
        "--key-file",
        file.to_str().unwrap(),
        "--for-ms",
        "20000",
    ]));

    let waiter = Waiter::new(false).unwrap();
    let _guards = waiter.attach(&[sub.wake_source()]).unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut got = None;
    while got.is_none() && Instant::now() < deadline {
        assert_eq!(
            waiter
                .wait(Duration::from_millis(100), || sub.has_samples())
                .unwrap(),
            WaitOutcome::Ready
        );
        got = sub.latest().unwrap();
    }
    let route = got.expect("no Route from the child within 20 s");
    let plan = route
        .to_plan(&IdRange { waypoints: 30 })
        .expect("valid route");
    assert_eq!(plan.waypoints, vec![1, 23, 16, 28, 30]);
    assert_eq!(plan.edge_expected_s.len(), 4);
    assert_eq!(route.version, 1);
    assert_eq!(route.route_reason(), Some(RouteReason::Initial));
    assert!(route.header.seq >= 1);
    assert!(route.header.publish_ns > 0);
    // The hop was measured.
    assert!(sub.stats().summary().count >= 1);
}

/// Waits (bounded) until `done` holds, checking `never` between polls: the event, not a time.
fn until(what: &str, mut done: impl FnMut() -> bool, mut never: impl FnMut()) {
    let deadline = Instant::now() + Duration::from_secs(20);
    while !done() {
        never();
        assert!(Instant::now() < deadline, "{what} within 20 s");
        std::thread::sleep(Duration::from_millis(10));
    }
    never();
}

#[test]
fn a_different_run_id_sees_nothing() {
    let run_id = unique_run_id("iso-a");
    let other = unique_run_id("iso-b");
    let (key, file) = key_file("iso");
    // The positive control: a subscriber of the publisher's own run, with the same key.
    let own_bus = Bus::join(&RunId::new(&run_id).unwrap(), &key, "test-own", false).unwrap();
    let own = Subscriber::<Route>::new(&own_bus, IdRange { waypoints: 30 }).unwrap();
    let bus = Bus::join(&RunId::new(&other).unwrap(), &key, "test-other", false).unwrap();
    let sub = Subscriber::<Route>::new(&bus, IdRange { waypoints: 30 }).unwrap();
    let _child = ChildGuard::spawn(Command::new(fixture_bin()).args([
        "publish-route",
        "--run-id",
        &run_id,
        "--key-file",
        file.to_str().unwrap(),
        "--for-ms",
        "30000",
    ]));
    // The child publishes every 10 ms: once its own run has taken in 20 of its routes, the
    // other run has had every chance to see one.
    let mut received = 0;
    until(
        "the child's own run received 20 routes",
        || {
            received += own.collect().unwrap().len();
            received >= 20
        },
        || {
            assert!(
                sub.latest().unwrap().is_none(),
                "received another run's Route"
            )
        },
    );
    assert!(sub.rejected().is_empty(), "{:?}", sub.rejected());
}

#[test]
fn samples_signed_with_another_key_are_rejected_as_unauthenticated() {
    let run_id = unique_run_id("auth");
    let run = RunId::new(&run_id).unwrap();
    let (_, file) = key_file("auth-pub");
    // The receiver holds a different key than the publisher.
    let bus = Bus::join(&run, &RunKey::generate().unwrap(), "test-receiver", false).unwrap();
    let sub = Subscriber::<Route>::new(&bus, IdRange { waypoints: 30 }).unwrap();
    let _child = ChildGuard::spawn(Command::new(fixture_bin()).args([
        "publish-route",
        "--run-id",
        &run_id,
        "--key-file",
        file.to_str().unwrap(),
        "--for-ms",
        "30000",
    ]));
    until(
        "20 forged routes rejected",
        || sub.rejected().get("unauthenticated").copied().unwrap_or(0) >= 20,
        || assert!(sub.latest().unwrap().is_none(), "accepted a forged Route"),
    );
    let rejected = sub.rejected();
    assert_eq!(rejected.len(), 1, "nothing else was checked: {rejected:?}");
}
