//! Micro-benchmarks of the message layer: `validate()` of the largest payloads, and an
//! in-process loan → fill → send → receive round of a Route and a LocalPath.
//! Run with `cargo bench -p shared_types`.

use divan::Bencher;
use shared_types::domain::{PathPlan, RoutePlan};
use shared_types::ipc::{Bus, Publisher, RunId, RunKey, Subscriber};
use shared_types::messages::{IdRange, LocalPath, Message, ObstacleSnapshot, Route};
use shared_types::mission::RouteSolver;

fn main() {
    divan::main();
}

fn plan() -> PathPlan {
    PathPlan {
        from: 1,
        to: 2,
        control_points: vec![[0.0; 3]; 8],
        samples: (0..512)
            .map(|i| (i as f64, [i as f64, 0.0, 50.0]))
            .collect(),
        depart_time_s: 0.0,
        t_path_s: 511.0,
        violation: 0.0,
        cost: 1.0,
        cpu_ms: 1.0,
        feasible: true,
        hold_s: 0.0,
    }
}

fn route_plan() -> RoutePlan {
    RoutePlan {
        solver: RouteSolver::Pso,
        waypoints: (1..=30).collect(),
        edge_expected_s: vec![100.0; 29],
        weight: 10.0,
        t_route_s: 2900.0,
        t_available_s: 9000.0,
        cost: 1.0,
        cpu_ms: 1.0,
        feasible: true,
        task_count: 3,
        upper_bound: None,
        proven: false,
    }
}

#[divan::bench]
fn validate_local_path_512_samples(b: Bencher) {
    let mut m = LocalPath::default();
    m.write_plan(&plan()).unwrap();
    let ids = IdRange::default();
    b.bench(|| divan::black_box(&m).validate(&ids));
}

#[divan::bench]
fn validate_obstacle_snapshot_empty(b: Bencher) {
    let m = ObstacleSnapshot::default();
    let ids = IdRange::default();
    b.bench(|| divan::black_box(&m).validate(&ids));
}

#[divan::bench]
fn loan_fill_send_receive_route(b: Bencher) {
    let run = RunId::new(&format!("bench-route-{}", std::process::id())).unwrap();
    let bus = Bus::join(&run, &RunKey::generate().unwrap(), "bench", false).unwrap();
    let mut publ = Publisher::<Route>::new(&bus).unwrap();
    let sub = Subscriber::<Route>::new(&bus, IdRange::default()).unwrap();
    let p = route_plan();
    b.bench_local(|| {
        publ.publish(0.0, |r: &mut Route| {
            r.version = 1;
            r.write_plan(&p)
        })
        .unwrap();
        sub.drain(|m, _| {
            divan::black_box(m.weight);
        })
        .unwrap()
    });
}

#[divan::bench]
fn loan_fill_send_receive_local_path(b: Bencher) {
    let run = RunId::new(&format!("bench-path-{}", std::process::id())).unwrap();
    let bus = Bus::join(&run, &RunKey::generate().unwrap(), "bench", false).unwrap();
    let mut publ = Publisher::<LocalPath>::new(&bus).unwrap();
    let sub = Subscriber::<LocalPath>::new(&bus, IdRange::default()).unwrap();
    let p = plan();
    b.bench_local(|| {
        publ.publish(0.0, |m: &mut LocalPath| m.write_plan(&p))
            .unwrap();
        sub.drain(|m, _| {
            divan::black_box(m.t_path_s);
        })
        .unwrap()
    });
}
