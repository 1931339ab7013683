//! Message validation: NaN, out-of-range ids, over-capacity lengths and unknown codes are
//! rejected with an error naming the message and field; good messages round-trip.

use shared_types::MessageError;
use shared_types::domain::{ObstacleEstimate, PathPlan, ProgressReport, RoutePlan};
use shared_types::messages::*;
use shared_types::mission::RouteSolver;
use shared_types::obstacle::ObstacleKind;

const IDS: IdRange = IdRange { waypoints: 30 };

fn good_route() -> Route {
    let mut r = Route {
        version: 1,
        reason: RouteReason::Initial as u32,
        ..Default::default()
    };
    r.write_plan(&RoutePlan {
        solver: RouteSolver::Pso,
        waypoints: vec![1, 5, 30],
        edge_expected_s: vec![100.0, 200.0],
        weight: 4.0,
        t_route_s: 300.0,
        t_available_s: 9000.0,
        cost: 1.0,
        cpu_ms: 2.0,
        feasible: true,
        task_count: 1,
        upper_bound: None,
        proven: false,
    })
    .unwrap();
    r
}

fn good_path() -> LocalPath {
    let mut p = LocalPath::default();
    p.write_plan(&PathPlan {
        from: 1,
        to: 5,
        control_points: vec![[0.0; 3], [1.0; 3], [2.0; 3]],
        samples: vec![(0.0, [0.0; 3]), (1.0, [1.0; 3]), (2.0, [2.0; 3])],
        depart_time_s: 0.0,
        t_path_s: 2.0,
        violation: 0.0,
        cost: 1.0,
        cpu_ms: 1.0,
        feasible: true,
        hold_s: 0.0,
    })
    .unwrap();
    p
}

fn good_progress() -> MissionProgress {
    let mut p = MissionProgress::default();
    p.write_report(&ProgressReport {
        current_waypoint: 5,
        previous_waypoint: Some(1),
        visited: vec![1, 5],
        collected_tasks: vec![(1, 5)],
        t_available_s: 8000.0,
        elapsed_s: 1000.0,
        edge_actual_s: 1000.0,
        edge_t_path_s: 990.0,
        edge_t_expected_s: 1010.0,
        collected_weight: 3.0,
        mid_edge: 0,
        position: [10.0, 20.0, 30.0],
    })
    .unwrap();
    p
}

#[test]
fn good_messages_round_trip() {
    let r = good_route();
    let plan = r.to_plan(&IDS).unwrap();
    assert_eq!(plan.waypoints, vec![1, 5, 30]);
    let p = good_path().to_plan(&IDS).unwrap();
    assert_eq!(p.samples.len(), 3);
    let g = good_progress().to_report(&IDS).unwrap();
    assert_eq!(g.collected_tasks, vec![(1, 5)]);
    let mut snap = ObstacleSnapshot::default();
    let est = ObstacleEstimate {
        id: 7,
        kind: ObstacleKind::Moving,
        sensed: true,
        position: [1.0, 2.0, 3.0],
        velocity: [0.1, 0.0, 0.0],
        radius: 20.0,
        sigma_m: 2.0,
        sigma_growth: 0.3,
        observed_at_s: 12.0,
        window_s: shared_types::domain::ALWAYS,
    };
    snap.write_estimates(&[est]).unwrap();
    assert_eq!(snap.to_estimates(&IDS).unwrap(), vec![est]);
}

#[test]
fn nan_is_rejected_naming_the_field() {
    let mut r = good_route();
    r.weight = f64::NAN;
    assert_eq!(
        r.validate(&IDS),
        Err(MessageError::NotFinite {
            message: "Route",
            field: "weight"
        })
    );
    let mut p = good_path();
    p.t_path_s = f64::INFINITY;
    assert!(matches!(
        p.validate(&IDS),
        Err(MessageError::NotFinite {
            field: "t_path_s",
            ..
        }) | Err(MessageError::OutOfRange {
            field: "t_path_s",
            ..
        })
    ));
    let mut v = VehicleStates::default();
    let mut s = StateSample::default();
    v.states.push(s).unwrap();
    s.position[1] = f64::NAN;
    v.states.push(s).unwrap();
    assert_eq!(
        v.validate(&IDS),
        Err(MessageError::NotFinite {
            message: "VehicleStates",
            field: "states.position"
        })
    );
    // A length beyond the capacity (another process wrote it) is refused, never read past.
    let cap = shared_types::limits::MAX_STATES_PER_MESSAGE;
    v.states.set_raw_len(cap as u32 + 1);
    assert!(matches!(
        v.validate(&IDS),
        Err(MessageError::OverCapacity { field: "states", capacity, .. }) if capacity == cap
    ));
}

#[test]
fn out_of_range_ids_are_rejected() {
    let mut r = good_route();
    r.waypoints.set(&[1, 31, 30], "Route", "waypoints").unwrap();
    assert!(matches!(
        r.validate(&IDS),
        Err(MessageError::OutOfRange {
            message: "Route",
            field: "waypoints",
            ..
        })
    ));
    let mut g = good_progress();
    g.current_waypoint = 0;
    assert!(matches!(
        g.validate(&IDS),
        Err(MessageError::OutOfRange {
            field: "current_waypoint",
            ..
        })
    ));
    let mut p = good_path();
    p.to = 99;
    assert!(matches!(
        p.validate(&IDS),
        Err(MessageError::OutOfRange { field: "to", .. })
    ));
}

#[test]
fn lengths_over_capacity_are_rejected_and_reading_stays_in_bounds() {
    let mut r = good_route();
    r.waypoints.set_raw_len(10_000);
    assert_eq!(
        r.waypoints.as_slice().len(),
        shared_types::limits::MAX_ROUTE_LEN,
        "reads are clamped to capacity"
    );
    assert!(matches!(
        r.validate(&IDS),
        Err(MessageError::OverCapacity {
            field: "waypoints",
            capacity: shared_types::limits::MAX_ROUTE_LEN,
            ..
        })
    ));
    let mut s = ObstacleSnapshot::default();
    s.obstacles.set_raw_len(u32::MAX);
    assert!(matches!(
        s.validate(&IDS),
        Err(MessageError::OverCapacity { .. })
    ));
    // Writing more than fits is an error, not a truncation.
    let over = shared_types::limits::MAX_ROUTE_LEN + 1;
    let too_many: Vec<u32> = (1..=over as u32).collect();
    assert!(matches!(
        r.waypoints.set(&too_many, "Route", "waypoints"),
        Err(MessageError::OverCapacity { len, .. }) if len == over
    ));
}

#[test]
fn unknown_codes_are_rejected() {
    let mut r = good_route();
    r.reason = 77;
    assert!(matches!(
        r.validate(&IDS),
        Err(MessageError::UnknownCode {
            field: "reason",
            ..
        })
    ));
    let mut g = good_progress();
    g.status = 9;
    assert!(matches!(
        g.validate(&IDS),
        Err(MessageError::UnknownCode {
            field: "status",
            ..
        })
    ));
    let h = Heartbeat {
        role: 6,
        ..Default::default()
    };
    assert!(matches!(
        h.validate(&IDS),
        Err(MessageError::UnknownCode { field: "role", .. })
    ));
}

#[test]
fn inconsistent_messages_are_rejected() {
    let mut r = good_route();
    r.edge_expected_s
        .set(&[1.0], "Route", "edge_expected_s")
        .unwrap();
    assert!(matches!(
        r.validate(&IDS),
        Err(MessageError::Inconsistent {
            field: "edge_expected_s",
            ..
        })
    ));
    let mut p = good_path();
    let mut samples = p.samples.as_slice().to_vec();
    samples.swap(0, 2);
    p.samples.set(&samples, "LocalPath", "samples").unwrap();
    assert!(matches!(
        p.validate(&IDS),
        Err(MessageError::Inconsistent {
            field: "samples.t",
            ..
        })
    ));
}

#[test]
fn all_zero_messages_are_safe_to_validate() {
    // A zeroed sample (what a publisher loans before filling) must be readable without a
    // panic, and rejected exactly where zero means nothing: waypoint ids count from 1, and
    // solver codes are 1 (PSO) and 2 (exact). Empty lists and zero vectors are fine.
    assert!(matches!(
        Route::default().validate(&IDS),
        Err(MessageError::UnknownCode {
            field: "solver",
            code: 0,
            ..
        })
    ));
    assert!(matches!(
        LocalPath::default().validate(&IDS),
        Err(MessageError::OutOfRange { field: "to", .. })
    ));
    assert!(matches!(
        MissionProgress::default().validate(&IDS),
        Err(MessageError::OutOfRange {
            field: "current_waypoint",
            ..
        })
    ));
    assert!(ObstacleSnapshot::default().validate(&IDS).is_ok());
    assert!(VehicleStates::default().validate(&IDS).is_ok());
    assert!(PathAck::default().validate(&IDS).is_ok());
}

/// The bytes of `m` as a slice.
fn bytes_of<T: Message>(m: &T) -> &[u8] {
    // SAFETY: messages are Pod.
    unsafe { std::slice::from_raw_parts((m as *const T).cast::<u8>(), std::mem::size_of::<T>()) }
}

#[test]
fn the_mac_covers_every_used_byte_and_skips_unused_capacity() {
    use shared_types::ipc::{KEY_LEN, RunKey, authentic, clear_unused, seal};
    let key = RunKey::from_bytes([7; 32]);
    let mut r = good_route();
    r.header_mut().mac = seal(&key, &r);
    assert!(authentic(&key, &r));
    // By the layout: the waypoint list's items start 8 bytes into it (len, pad), and the
    // route's first waypoints are used; what follows them up to the list's capacity is not
    // content, nor is the unused tail of edge_expected_s.
    let wp = std::mem::offset_of!(Route, waypoints) + 8;
    let used_wp = r.waypoints.len() * 4;
    let ex = std::mem::offset_of!(Route, edge_expected_s) + 8;
    let used_ex = r.edge_expected_s.len() * 8;
    let b = bytes_of(&r);
    let joined: Vec<u8> = [
        &b[KEY_LEN..wp + used_wp],
        &b[wp + 4 * shared_types::limits::MAX_ROUTE_LEN..ex + used_ex],
        &b[ex + 8 * shared_types::limits::MAX_ROUTE_LEN..],
    ]
    .concat();
    assert_eq!(
        r.header().mac,
        key.mac("Route", &joined),
        "the MAC is of exactly those bytes"
    );

    let flip = |r: &Route, at: usize| {
        let mut c = *r;
        // SAFETY: any byte pattern is a valid Route.
        unsafe { *(&mut c as *mut Route).cast::<u8>().add(at) ^= 0x5a };
        c
    };
    // A byte of unused capacity: still authentic, and a receiver's copy is zero there.
    let mut tail = flip(&r, wp + used_wp + 3);
    assert!(authentic(&key, &tail));
    clear_unused(&mut tail);
    assert_eq!(bytes_of(&tail), bytes_of(&r));
    // A used item, the length of a list, a field after the lists: refused.
    for at in [wp, wp + used_wp - 1, wp - 8, ex + used_ex - 1, b.len() - 1] {
        assert!(!authentic(&key, &flip(&r, at)), "byte {at} is not covered");
    }
    // A list filled to capacity leaves nothing out.
    let mut full = good_route();
    let all: Vec<u32> = (1..=shared_types::limits::MAX_ROUTE_LEN as u32).collect();
    full.waypoints.set(&all, "Route", "waypoints").unwrap();
    full.header_mut().mac = seal(&key, &full);
    assert!(!authentic(&key, &flip(&full, wp + 4 * all.len() - 1)));
}

#[test]
fn a_fleet_vehicle_plan_and_an_obstacle_window_are_checked_naming_the_field() {
    use shared_types::messages::{FleetPeer, FleetState, FleetTick, PathSample};
    let at = |t: f64, x: f64| PathSample {
        t,
        pos: [x, 0.0, 20.0],
    };
    let mut s = FleetState {
        waypoint: 1,
        heading_to: 1,
        ..FleetState::default()
    };
    s.plan.set(&[at(5.0, 0.0), at(50.0, 90.0)], "", "").unwrap();
    assert_eq!(s.validate(&IDS), Ok(()));
    // Times that do not increase, a lone point, a NaN.
    s.plan.set(&[at(5.0, 0.0), at(5.0, 90.0)], "", "").unwrap();
    assert!(matches!(
        s.validate(&IDS),
        Err(MessageError::Inconsistent { field: "plan", .. })
    ));
    s.plan.set(&[at(5.0, 0.0)], "", "").unwrap();
    assert!(matches!(
        s.validate(&IDS),
        Err(MessageError::Inconsistent { field: "plan", .. })
    ));
    s.plan
        .set(&[at(5.0, 0.0), at(9.0, f64::NAN)], "", "")
        .unwrap();
    assert!(matches!(
        s.validate(&IDS),
        Err(MessageError::NotFinite { field: "plan", .. })
    ));
    // The same in a tick, for a peer.
    let mut tick = FleetTick {
        vehicle: 1,
        ..FleetTick::default()
    };
    let mut peer = FleetPeer {
        vehicle: 2,
        ..FleetPeer::default()
    };
    peer.plan
        .set(&[at(9.0, 0.0), at(5.0, 1.0)], "", "")
        .unwrap();
    tick.peers.push(peer).unwrap();
    assert!(matches!(
        tick.validate(&IDS),
        Err(MessageError::Inconsistent {
            field: "peers.plan",
            ..
        })
    ));
    // An obstacle there until before it is there.
    let mut snap = ObstacleSnapshot::default();
    let mut est = shared_types::domain::ObstacleEstimate {
        id: 1,
        kind: ObstacleKind::Moving,
        sensed: true,
        position: [0.0; 3],
        velocity: [1.0, 0.0, 0.0],
        radius: 30.0,
        sigma_m: 1.0,
        sigma_growth: 0.1,
        observed_at_s: 10.0,
        window_s: [10.0, 60.0],
    };
    snap.write_estimates(&[est]).unwrap();
    assert_eq!(snap.to_estimates(&IDS).unwrap(), vec![est]);
    est.window_s = [60.0, 10.0];
    snap.write_estimates(&[est]).unwrap();
    assert!(matches!(
        snap.to_estimates(&IDS),
        Err(MessageError::Inconsistent {
            field: "obstacles.window_s",
            ..
        })
    ));
}
