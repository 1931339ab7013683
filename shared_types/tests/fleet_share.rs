//! A vehicle of a fleet handed a new share of the tasks: the receivers' protocol check
//! counts what it collects against that share, and only against the mission's tasks.

use shared_types::domain::ProgressReport;
use shared_types::messages::{Message, MissionProgress};
use shared_types::mission::FleetShare;
use shared_types::protocol::check_progress;
use shared_types::{Mission, Scenario};

fn progress(s: &Scenario, a: u32, b: u32, weight: f64) -> MissionProgress {
    let mut p = MissionProgress::default();
    p.write_report(&ProgressReport {
        current_waypoint: b,
        previous_waypoint: Some(a),
        visited: vec![s.start, a, b],
        collected_tasks: vec![(a.min(b), a.max(b))],
        t_available_s: 5000.0,
        elapsed_s: 4000.0,
        edge_actual_s: 100.0,
        edge_t_path_s: 100.0,
        edge_t_expected_s: 100.0,
        collected_weight: weight,
        mid_edge: 0,
        position: [0.0; 3],
    })
    .unwrap();
    p.edges_done = 2;
    p
}

#[test]
fn a_task_handed_on_counts_only_under_the_share_that_names_it() {
    let mut mission = Mission::paper().unwrap();
    let alone = Scenario::generate(&mission).unwrap();
    let all = alone.tasks.clone();
    // Two tasks off the start and the destination, so a progress can have flown either.
    let mut usable = all.iter().filter(|t| {
        ![t.from, t.to]
            .iter()
            .any(|w| *w == alone.start || *w == alone.destination)
    });
    let mine = *usable.next().unwrap();
    let handed = *usable.next().unwrap();
    mission.fleet = Some(FleetShare {
        vehicle: "v2".into(),
        tasks: vec![[mine.from, mine.to]],
        launch_s: 0.0,
        separation_m: 30.0,
        others: Vec::new(),
        lost_at: None,
        live: false,
        clock_epoch_unix_s: None,
    });
    let s = Scenario::generate(&mission).unwrap();
    assert_eq!(s.tasks, vec![mine]);
    assert_eq!(s.fleet_tasks, all);

    let mut p = progress(&s, handed.from, handed.to, handed.weight);
    // Under its mission's share the edge carries no task of this vehicle's.
    let e = check_progress(&s, &p).unwrap_err();
    assert_eq!(e.field, "collected_tasks");
    // Handed on (share 1): it counts, at the mission's weight.
    p.task_set = 1;
    p.tasks
        .set(&[[handed.to, handed.from]], "MissionProgress", "tasks")
        .unwrap();
    check_progress(&s, &p).unwrap();
    p.collected_weight = handed.weight + 1.0;
    assert_eq!(
        check_progress(&s, &p).unwrap_err().field,
        "collected_weight"
    );
    // A share naming an edge that carries no task of the mission is refused by name.
    p.collected_weight = handed.weight;
    let not_a_task = (1..=30)
        .flat_map(|a| (a + 1..=30).map(move |b| [a, b]))
        .find(|&[a, b]| !all.iter().any(|t| (t.from, t.to) == (a, b)))
        .unwrap();
    p.tasks
        .set(
            &[[handed.from, handed.to], not_a_task],
            "MissionProgress",
            "tasks",
        )
        .unwrap();
    assert_eq!(check_progress(&s, &p).unwrap_err().field, "tasks");
    // Version 0 with a list is no share at all: the message itself is refused.
    p.validate(&Default::default()).unwrap();
    p.task_set = 0;
    let e = p.validate(&Default::default()).unwrap_err();
    assert!(e.to_string().contains("tasks"), "{e}");
}
