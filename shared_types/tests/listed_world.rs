//! A mission's own world in TOML: listed waypoints, charted obstacles, keep-out zones and a
//! seafloor; what each problem is refused for, and what the scenario makes of a good one.

use shared_types::mission::{Mission, MissionSource, PAPER_MISSION_TOML};
use shared_types::obstacle::ObstacleKind;
use shared_types::world::WORLD_OBSTACLE_ID_BASE;
use shared_types::{MissionError, Scenario};

/// The paper's mission with its own square of four waypoints (local metres) and `extra` TOML.
fn local_world(extra: &str) -> String {
    let base = PAPER_MISSION_TOML
        .replacen(
            "[field]\n# Operating volume; z is depth, positive down, 0 at the surface.\nx_m = 10000.0\ny_m = 10000.0\ndepth_m = 100.0\n",
            "",
            1,
        )
        .replacen("waypoints = 30\nstart = 1\ndestination = 30", "start = 1\ndestination = 4", 1)
        .replacen(
            "kind = \"random\"\ncount = 10\nweight_min = 1\nweight_max = 10",
            "kind = \"list\"\nlist = [{ from = 2, to = 3, weight = 5.0 }]",
            1,
        );
    assert!(!base.contains("waypoints = 30") && !base.contains("x_m = 10000.0"));
    let waypoints = "waypoints = [\n  { id = 1, x_m = 0.0, y_m = 0.0, depth_m = 20.0 },\n  { id = 2, x_m = 3000.0, y_m = 0.0, depth_m = 30.0 },\n  { id = 3, x_m = 3000.0, y_m = 3000.0, depth_m = 30.0 },\n  { id = 4, x_m = 0.0, y_m = 3000.0, depth_m = 20.0 },\n]\n";
    format!(
        "{}{extra}",
        base.replacen("[graph]\n", &format!("[graph]\n{waypoints}"), 1)
    )
}

fn parse(text: &str) -> Result<Mission, MissionError> {
    Mission::from_toml_str(text, &MissionSource::File("world.toml".into()))
}

fn expect(text: &str, field: &str, says: &str) {
    let err = match parse(text) {
        Err(e) => e,
        Ok(m) => Scenario::generate(&m).expect_err("should be refused"),
    };
    assert!(
        err.fields().iter().any(|f| f == field),
        "{field}: {:?} in {err}",
        err.fields()
    );
    assert!(err.to_string().contains(says), "{says:?} not in {err}");
}

#[test]
fn a_listed_world_becomes_the_scenario_in_local_metres() {
    let text = local_world(
        "\n[[keep_out]]\nname = \"pipe\"\npoints_m = [[1200.0, -500.0], [1800.0, -500.0], [1800.0, 3500.0], [1200.0, 3500.0]]\n",
    );
    let text = text.replacen(
        "moving_radius_sigma_m = 0.05",
        "moving_radius_sigma_m = 0.05\nlist = [\n  { kind = \"static\", x_m = 2500.0, y_m = 1500.0, depth_m = 30.0, radius_m = 40.0 },\n  { kind = \"uncertain\", x_m = 500.0, y_m = 1500.0, depth_m = 25.0, radius_m = 30.0, radius_sigma_m = 4.0 },\n  { kind = \"moving\", x_m = 2800.0, y_m = 2500.0, depth_m = 30.0, radius_m = 20.0, velocity_mps = [0.1, -0.05] },\n]",
        1,
    );
    let m = parse(&text).unwrap();
    let s = Scenario::generate(&m).unwrap();
    assert_eq!(s.waypoints.len(), 4);
    assert_eq!(s.waypoints[2].pos(), [3000.0, 3000.0, 30.0]);
    // The zone splits the square: 1-2 and 3-4 cross it, as do the diagonals; 1-4 and 2-3 do not.
    let pairs: Vec<(u32, u32)> = s.edges.iter().map(|e| (e.from, e.to)).collect();
    assert_eq!(pairs, vec![(1, 4), (2, 3)]);
    // Charted obstacles, numbered above the per-edge ones; none drawn per edge.
    let w = &s.world.obstacles;
    assert_eq!(w.len(), 3);
    assert_eq!(w[0].id, WORLD_OBSTACLE_ID_BASE);
    assert_eq!(w[1].kind, ObstacleKind::Uncertain);
    // r + bound_sigmas · σ = 30 + 3 · 4.
    assert_eq!(w[1].radius_bound, 42.0);
    assert_eq!(w[2].velocity, [0.1, -0.05, 0.0]);
    assert!(s.edge_obstacles(&m, 2, 3).is_empty());
    // The derived field holds everything.
    let f = &s.field;
    assert!(f.x_min_m < -500.0 && f.x_min_m + f.x_m > 3500.0 && f.depth_m >= 30.0);
}

#[test]
fn a_broken_world_is_refused_naming_the_field() {
    expect(
        &local_world("").replacen("{ id = 3, x_m", "{ id = 7, x_m", 1),
        "graph.waypoints[2].id",
        "numbered 1..=4",
    );
    expect(
        &local_world("").replacen(
            "{ id = 3, x_m = 3000.0, y_m = 3000.0",
            "{ id = 3, lat_deg = 1.0, lon_deg = 2.0",
            1,
        ),
        "graph.waypoints",
        "same coordinates",
    );
    expect(
        &local_world("").replacen(
            "{ id = 2, x_m = 3000.0, y_m = 0.0",
            "{ id = 2, x_m = 3000.0",
            1,
        ),
        "graph.waypoints[1]",
        "either x_m and y_m",
    );
    expect(
        &local_world("").replacen("moving_radius_sigma_m = 0.05", "moving_radius_sigma_m = 0.05\nlist = [{ kind = \"moving\", x_m = 1.0, y_m = 1.0, depth_m = 3.0, radius_m = 5.0 }]", 1),
        "obstacles.list[0].velocity_mps",
        "needs velocity_mps",
    );
    expect(
        &local_world("").replacen("moving_radius_sigma_m = 0.05", "moving_radius_sigma_m = 0.05\nlist = [{ kind = \"static\", lat_deg = 1.0, lon_deg = 1.0, depth_m = 3.0, radius_m = 5.0 }]", 1),
        "obstacles.list[0]",
        "the mission is local",
    );
    // A waypoint inside a zone, a self-crossing zone, a task across a zone.
    expect(
        &local_world(
            "\n[[keep_out]]\npoints_m = [[-100.0, -100.0], [100.0, -100.0], [100.0, 100.0], [-100.0, 100.0]]\n",
        ),
        "graph.waypoints[0].x_m",
        "inside keep-out zone",
    );
    expect(
        &local_world(
            "\n[[keep_out]]\npoints_m = [[500.0, 500.0], [900.0, 900.0], [900.0, 500.0], [500.0, 900.0]]\n",
        ),
        "keep_out[0]",
        "not a simple polygon",
    );
    expect(
        &local_world(
            "\n[[keep_out]]\npoints_m = [[2800.0, 1400.0], [3200.0, 1400.0], [3200.0, 1600.0], [2800.0, 1600.0]]\n",
        ),
        "tasks.list[0]",
        "crosses keep-out zone",
    );
    // A grid that is not there.
    expect(
        &local_world("\n[seafloor]\ngrid = \"/nonexistent/bathy.asc\"\nmin_altitude_m = 5.0\n"),
        "seafloor.grid",
        "/nonexistent/bathy.asc",
    );
}

#[test]
fn the_seafloor_refuses_a_waypoint_too_close_to_it_and_drops_edges_over_ground() {
    let dir = std::env::temp_dir().join(format!("listed-world-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // 100 m cells over the square; 60 m deep, a ridge at y = 1500 rising above the surface
    // between x = 2000 and 3400 (an island on edge 2-3).
    let mut asc =
        String::from("ncols 40\nnrows 40\nxllcorner -500\nyllcorner -500\ncellsize 100\n");
    for r in (0..40).rev() {
        let y = -500.0 + (f64::from(r) + 0.5) * 100.0;
        let row: Vec<String> = (0..40)
            .map(|c| {
                let x = -500.0 + (f64::from(c) + 0.5) * 100.0;
                let island = (y - 1500.0).abs() < 300.0 && x > 2000.0 && x < 3400.0;
                if island {
                    "5".to_string()
                } else {
                    "-60".to_string()
                }
            })
            .collect();
        asc.push_str(&row.join(" "));
        asc.push('\n');
    }
    let grid = dir.join("bathy.asc");
    std::fs::write(&grid, asc).unwrap();
    let with_floor = |alt: f64| {
        local_world(&format!(
            "\n[seafloor]\ngrid = \"{}\"\nmin_altitude_m = {alt}\n",
            grid.display()
        ))
        .replacen(
            "list = [{ from = 2, to = 3, weight = 5.0 }]",
            "list = [{ from = 1, to = 2, weight = 5.0 }]",
            1,
        )
    };
    // 60 m deep, waypoints at 20-30 m: 45 m of altitude would put waypoint 2 too near.
    expect(
        &with_floor(45.0),
        "graph.waypoints[1].depth_m",
        "seafloor.min_altitude_m",
    );
    let m = parse(&with_floor(10.0)).unwrap();
    let s = Scenario::generate(&m).unwrap();
    let pairs: Vec<(u32, u32)> = s.edges.iter().map(|e| (e.from, e.to)).collect();
    assert!(
        !pairs.contains(&(2, 3)),
        "edge 2-3 crosses the island: {pairs:?}"
    );
    assert!(pairs.contains(&(1, 2)) && pairs.contains(&(1, 4)));
    let floor = s.world.seafloor.as_ref().unwrap();
    assert_eq!(floor.floor_depth(1000.0, 1000.0), Some(60.0));
}
