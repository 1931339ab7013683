//! No wake-up is lost when senders notify only while a receiver may be blocked
//! (`shared_types::ipc::wake`): two threads (each with its own node, as two processes would
//! have) play ping-pong with blocking waits only, with pauses of every length around the
//! moment a receiver announces itself. A lost wake-up would leave a wait to its timeout.

use std::time::{Duration, Instant};

use shared_types::ipc::{Bus, Publisher, RunId, RunKey, Sleepers, Subscriber, WaitOutcome, Waiter};
use shared_types::messages::{IdRange, PathAck};

/// Far above any wake-up (tens of µs; a loaded machine's scheduling, milliseconds): a wait
/// that reaches it was not woken.
const TIMEOUT: Duration = Duration::from_secs(4);
const ROUNDS: u64 = 3000;

/// A pause of 0 to about 60 µs, spun or yielded, varying with `k`.
fn pause(k: u64) {
    match k % 5 {
        0 => {}
        1 => std::thread::yield_now(),
        _ => {
            let until = Instant::now() + Duration::from_micros((k * 7919) % 60);
            while Instant::now() < until {
                std::hint::spin_loop();
            }
        }
    }
}

/// Send `n`, then wait (blocking only) for the answer `n`. Returns the waits that ended
/// without news (spurious or timed out) and the longest wait.
fn side(
    run: &RunId,
    key: &RunKey,
    name: &str,
    out: &str,
    inp: &str,
    first: bool,
) -> (u64, Duration) {
    let bus = Bus::join(run, key, name, false).unwrap();
    let mut publ = Publisher::<PathAck>::on(&bus, out).unwrap();
    let sub = Subscriber::<PathAck>::on(&bus, inp, IdRange::default()).unwrap();
    let waiter = Waiter::new(false).unwrap();
    let _g = waiter.attach(&[sub.wake_source()]).unwrap();
    // Both ports exist before the first message.
    std::thread::sleep(Duration::from_millis(200));
    publ.refresh();
    let (mut empty, mut longest) = (0, Duration::ZERO);
    for n in 1..=ROUNDS {
        let mut send = |n: u64| {
            pause(n + if first { 0 } else { 3 });
            let ack = PathAck {
                snapshot_no: n,
                ..Default::default()
            };
            publ.publish_copy(0.0, &ack).unwrap();
        };
        if first {
            send(n);
        }
        let got = loop {
            if let Some(m) = sub.collect().unwrap().last() {
                break m.snapshot_no;
            }
            let t0 = Instant::now();
            assert_eq!(
                waiter.wait(TIMEOUT, || sub.has_samples()).unwrap(),
                WaitOutcome::Ready
            );
            longest = longest.max(t0.elapsed());
            assert!(
                t0.elapsed() < TIMEOUT,
                "{name}: round {n} waited for its timeout: a lost wake-up"
            );
            if !sub.has_samples() {
                empty += 1;
            }
        };
        assert_eq!(got, n, "{name}: answers arrive in order");
        if !first {
            send(n);
        }
    }
    (empty, longest)
}

#[test]
fn blocking_ping_pong_never_waits_for_its_timeout() {
    let run = RunId::new(&format!("wake-pp-{}", std::process::id())).unwrap();
    let key = RunKey::generate().unwrap();
    let (r2, k2) = (run.clone(), key.clone());
    let pong = std::thread::spawn(move || side(&r2, &k2, "pong", "t/pong", "t/ping", false));
    let (empty, longest) = side(&run, &key, "ping", "t/ping", "t/pong", true);
    let (pong_empty, pong_longest) = pong.join().unwrap();
    // Every round trip was answered, in order, and no wait reached its timeout (asserted
    // inside): each blocked receiver was woken by the sample it waited for.
    assert!(longest < TIMEOUT && pong_longest < TIMEOUT);
    // Wake-ups without news (a notification for a sample already taken) stay rare.
    assert!(
        empty + pong_empty < ROUNDS,
        "{empty} + {pong_empty} empty wake-ups"
    );
    // Nobody is left announced on either topic once both have stopped waiting.
    assert_eq!(Sleepers::open(&run, "t/ping").unwrap().count(), 0);
    assert_eq!(Sleepers::open(&run, "t/pong").unwrap().count(), 0);
}

#[test]
fn a_sender_notifies_only_while_a_receiver_is_announced() {
    let run = RunId::new(&format!("wake-an-{}", std::process::id())).unwrap();
    let key = RunKey::generate().unwrap();
    let bus = Bus::join(&run, &key, "solo", false).unwrap();
    let mut publ = Publisher::<PathAck>::on(&bus, "t/solo").unwrap();
    let sub = Subscriber::<PathAck>::on(&bus, "t/solo", IdRange::default()).unwrap();
    let waiter = Waiter::new(false).unwrap();
    let _g = waiter.attach(&[sub.wake_source()]).unwrap();
    let sleepers = Sleepers::open(&run, "t/solo").unwrap();
    // Nobody waits: the sample is there, but no notification was sent, so a wait that
    // ignores the subscriber's state (ready always false) blocks for its whole timeout.
    publ.publish_copy(0.0, &PathAck::default()).unwrap();
    assert_eq!(sleepers.count(), 0);
    let t0 = Instant::now();
    waiter.wait(Duration::from_millis(300), || false).unwrap();
    assert!(t0.elapsed() >= Duration::from_millis(300));
    // ... while the real check finds the sample without blocking.
    let t0 = Instant::now();
    waiter
        .wait(Duration::from_secs(20), || sub.has_samples())
        .unwrap();
    assert!(t0.elapsed() < Duration::from_secs(5));
    assert_eq!(sub.collect().unwrap().len(), 1);
    assert_eq!(sleepers.count(), 0, "the wait retracted");
}
