//! A reader that uses only some samples (`Subscriber::drain_sampled`) checks exactly those:
//! a skipped sample is neither accepted, rejected nor counted lost, whatever it holds, and a
//! wanted one is checked like any other.

use shared_types::ipc::{Bus, Publisher, RunId, RunKey, Subscriber};
use shared_types::messages::{IdRange, StateSample, VehicleStates};

fn state(t: f64) -> VehicleStates {
    let mut v = VehicleStates::default();
    v.header.sim_time_s = t;
    v.states
        .push(StateSample {
            sim_time_s: t,
            position: [t, 0.0, 10.0],
            ..Default::default()
        })
        .unwrap();
    v
}

#[test]
fn only_the_wanted_samples_are_checked_and_handed_on() {
    let run = RunId::new(&format!("sampled-{}", std::process::id())).unwrap();
    let bus = Bus::join(&run, &RunKey::generate().unwrap(), "sampled", false).unwrap();
    let mut publ = Publisher::<VehicleStates>::new(&bus).unwrap();
    let sub = Subscriber::<VehicleStates>::new(&bus, IdRange::default()).unwrap();
    for t in [0.0, 1.0, 2.0] {
        publ.publish_copy(t, &state(t)).unwrap();
    }
    // Not signed: skipped unread at 2.5, rejected when wanted at 6.
    let mut forged = state(2.5);
    forged.header.seq = 99;
    publ.send_verbatim(&forged).unwrap();
    for t in [3.0, 4.0, 5.0] {
        publ.publish_copy(t, &state(t)).unwrap();
    }
    let mut forged = state(6.0);
    forged.header.seq = 100;
    publ.send_verbatim(&forged).unwrap();

    // The reader wants even seconds; what it kept is its state.
    let mut kept: Vec<f64> = Vec::new();
    let accepted = sub
        .drain_sampled(
            &mut kept,
            |_, h| h.sim_time_s.fract() == 0.0 && (h.sim_time_s as i64) % 2 == 0,
            |kept, v, _| kept.push(v.states.as_slice()[0].position[0]),
        )
        .unwrap();
    assert_eq!(accepted, 3);
    assert_eq!(kept, vec![0.0, 2.0, 4.0]);
    assert_eq!(sub.rejected_count(), 1, "{:?}", sub.rejected());
    assert_eq!(sub.rejected().get("unauthenticated"), Some(&1));
    let stats = sub.stats().summary();
    assert_eq!(stats.count, 3);
    assert_eq!(stats.lost, 0, "the skipped samples are not lost");
}
