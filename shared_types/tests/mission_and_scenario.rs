//! Mission files (round trip, every validation class names its field) and scenarios
//! (deterministic per seed).

use shared_types::mission::{Mission, MissionSource, PAPER_MISSION_TOML};
use shared_types::obstacle::ObstacleKind;
use shared_types::{MissionError, Scenario};

fn parse(text: &str) -> Result<Mission, MissionError> {
    Mission::from_toml_str(text, &MissionSource::File("test.toml".into()))
}

/// Apply a line substitution to the paper mission and expect an error naming `field`.
fn expect_field_error(from: &str, to: &str, field: &str) -> MissionError {
    assert!(
        PAPER_MISSION_TOML.contains(from),
        "fixture text {from:?} not in paper.toml"
    );
    let text = PAPER_MISSION_TOML.replacen(from, to, 1);
    let err = parse(&text).expect_err(&format!("{to:?} should be rejected"));
    assert!(
        err.fields().iter().any(|f| f == field),
        "error for {to:?} should name {field}, got {:?}: {err}",
        err.fields()
    );
    let line = err.line().expect("error carries a line");
    let line_text = text.lines().nth(line - 1).unwrap_or("");
    let leaf = field.rsplit('.').next().unwrap().split('[').next().unwrap();
    assert!(
        line_text.contains(leaf) || line_text.starts_with('['),
        "line {line} ({line_text:?}) should point at {field}"
    );
    err
}

#[test]
fn mission_round_trips_through_toml() {
    let m = Mission::paper().unwrap();
    let text = m.to_toml_string().unwrap();
    let back = parse(&text).unwrap();
    let (mut a, mut b) = (m.clone(), back);
    a.provenance = Default::default();
    b.provenance = Default::default();
    assert_eq!(a, b);
}

#[test]
fn syntax_errors_name_line_and_column() {
    let text = PAPER_MISSION_TOML.replacen("waypoints = 30", "waypoints = = 30", 1);
    match parse(&text).unwrap_err() {
        MissionError::Parse { line, .. } => {
            assert!(text.lines().nth(line - 1).unwrap().contains("waypoints"));
        }
        e => panic!("expected a parse error, got {e}"),
    }
}

#[test]
fn type_errors_name_the_field() {
    expect_field_error(
        "waypoints = 30",
        "waypoints = \"thirty\"",
        "graph.waypoints",
    );
    expect_field_error("\nc1 = 1.5", "\nc1 = \"fast\"", "route_planner.c1");
}

#[test]
fn unknown_fields_are_rejected_with_their_path() {
    let e = expect_field_error("seed = 1\n", "seed = 1\nsede = 2\n", "simulation.sede");
    assert!(e.to_string().contains("unknown field"), "{e}");
}

#[test]
fn range_errors_name_the_field() {
    expect_field_error(
        "t_available_s = 9000.0",
        "t_available_s = -1.0",
        "budget.t_available_s",
    );
    expect_field_error("speed_mps = 3.0", "speed_mps = 0.0", "vehicle.speed_mps");
    expect_field_error("reserve_s = 0.0", "reserve_s = 9000.0", "budget.reserve_s");
    expect_field_error("reserve_s = 0.0", "reserve_s = -5.0", "budget.reserve_s");
    expect_field_error("particles = 80", "particles = 1", "route_planner.particles");
    expect_field_error("dt_s = 0.5", "dt_s = 0.0", "simulation.dt_s");
    expect_field_error(
        "radius_max_m = 100.0",
        "radius_max_m = 1.0",
        "obstacles.radius_max_m",
    );
}

#[test]
fn ids_must_exist_and_start_differs_from_destination() {
    expect_field_error("start = 1\n", "start = 31\n", "graph.start");
    expect_field_error("destination = 30", "destination = 1", "graph.destination");
}

#[test]
fn tasks_must_lie_on_existing_edges() {
    let text = PAPER_MISSION_TOML
        .replacen(
            "edges = { kind = \"complete\" }",
            "edges = { kind = \"list\", pairs = [[1, 2], [2, 30]] }",
            1,
        )
        .replacen(
            "kind = \"random\"\ncount = 10\nweight_min = 1\nweight_max = 10",
            "kind = \"list\"\nlist = [{ from = 1, to = 2, weight = 3.0 }, { from = 5, to = 6, weight = 2.0 }]",
            1,
        );
    let err = parse(&text).unwrap_err();
    assert!(err.fields().contains(&"tasks.list[1]".to_string()), "{err}");
    assert!(
        err.to_string().contains("not in graph.edges.pairs"),
        "{err}"
    );
}

#[test]
fn capacities_are_enforced() {
    use shared_types::limits::{MAX_TASKS, MAX_WAYPOINTS};
    let over = format!("waypoints = {}", MAX_WAYPOINTS + 1);
    expect_field_error("waypoints = 30", &over, "graph.waypoints");
    let over = format!("count = {}", MAX_TASKS + 1);
    expect_field_error("count = 10", &over, "tasks.count");
    expect_field_error("static_per_edge = 6", "static_per_edge = 20", "obstacles");
    expect_field_error(
        "control_points = 6",
        "control_points = 15",
        "path_planner.control_points",
    );
}

#[test]
fn remus100_model_cannot_be_asked_for_three_metres_per_second() {
    expect_field_error(
        "model = \"kinematic\"",
        "model = \"remus100\"",
        "vehicle.speed_mps",
    );
}

#[test]
fn unreachable_budget_is_a_scenario_error_naming_the_field() {
    let m =
        parse(&PAPER_MISSION_TOML.replacen("t_available_s = 9000.0", "t_available_s = 10.0", 1))
            .unwrap();
    let err = Scenario::generate(&m).unwrap_err();
    assert!(matches!(err, MissionError::Scenario { .. }));
    assert_eq!(err.fields(), vec!["budget.t_available_s".to_string()]);
    assert!(err.line().is_some());
}

#[test]
fn same_seed_gives_byte_identical_scenarios_and_different_seeds_differ() {
    let m = Mission::paper().unwrap();
    let a = serde_json::to_string(&Scenario::generate(&m).unwrap()).unwrap();
    let b = serde_json::to_string(&Scenario::generate(&m).unwrap()).unwrap();
    assert_eq!(a, b);
    let c =
        serde_json::to_string(&Scenario::generate(&m.clone().with_seed(Some(2))).unwrap()).unwrap();
    assert_ne!(a, c);
}

#[test]
fn paper_scenario_has_the_papers_dimensions() {
    let m = Mission::paper().unwrap();
    let s = Scenario::generate(&m).unwrap();
    assert_eq!(s.waypoints.len(), 30);
    assert_eq!(s.edges.len(), 435, "complete graph on 30 waypoints");
    assert_eq!(s.tasks.len(), 10);
    for w in &s.waypoints {
        assert!((0.0..=10000.0).contains(&w.x) && (0.0..=10000.0).contains(&w.y));
        assert!((0.0..=100.0).contains(&w.z));
    }
    for e in &s.edges {
        assert!(e.from < e.to);
        let (a, b) = (s.waypoint(e.from).unwrap(), s.waypoint(e.to).unwrap());
        let d = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2) + (a.z - b.z).powi(2)).sqrt();
        assert!((d - e.length_m).abs() < 1e-9, "eq. 1 distance");
        assert!((e.time_s - d / 3.0).abs() < 1e-9, "eq. 1 time");
    }
    for t in &s.tasks {
        assert!(s.edge(t.from, t.to).is_some(), "task on an existing edge");
        assert!((1.0..=10.0).contains(&t.weight) && t.weight.fract() == 0.0);
    }
}

#[test]
fn edge_obstacles_follow_the_mission_counts_and_keep_waypoints_clear() {
    let m = Mission::paper().unwrap();
    let s = Scenario::generate(&m).unwrap();
    let mut total = 0;
    for e in s.edges.iter().take(60) {
        let obs = s.edge_obstacles(&m, e.from, e.to);
        assert_eq!(
            obs,
            s.edge_obstacles(&m, e.to, e.from),
            "direction-independent"
        );
        assert!(obs.len() <= 14);
        total += obs.len();
        for o in &obs {
            for w in &s.waypoints {
                let d = shared_types::obstacle::dist(o.center, w.pos());
                assert!(
                    d >= o.radius_bound + 150.0,
                    "obstacle {} too close to waypoint {}",
                    o.id,
                    w.id
                );
            }
            assert!(o.radius > 0.0 && o.radius < 100.0);
            match o.kind {
                ObstacleKind::Static => assert_eq!(o.radius_bound, o.radius),
                ObstacleKind::Uncertain => assert!(o.radius_bound > o.radius),
                ObstacleKind::Moving => assert_eq!(o.velocity, m.current.mean_mps),
            }
        }
    }
    // Long edges get all 14; only very short ones lose some.
    assert!(total > 60 * 10, "{total}");
}
