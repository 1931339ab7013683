//! The 6-DOF REMUS-100 model: hydrostatic and propeller-torque equilibria against their
//! closed forms, top speed, turning, autopilots and path following.

use vehicle_emulator::guidance::PathFollower;
use vehicle_emulator::kinematic::Command;
use vehicle_emulator::remus100::{B, MAX_FIN, MAX_RPM, Remus100, W, ZG, propeller};

fn level(speed: f64, yaw: f64) -> Command {
    Command {
        yaw,
        pitch: 0.0,
        speed,
    }
}

#[test]
fn without_thrust_and_fins_it_rises_at_the_terminal_rate_its_net_buoyancy_predicts() {
    // B − W = 7 N up against the cross-flow drag Z_w|w| = −1310 kg/m: √(7/1310) = 0.073 m/s.
    let mut v = Remus100::new([100.0, 200.0, 60.0], 0.3);
    for _ in 0..120 {
        v.integrate(0.5, [0.0; 3]);
    }
    let k = v.kinematics();
    let terminal = ((B - W) / 1310.0).sqrt();
    assert!(
        (k.velocity[2] + terminal).abs() < 0.002,
        "heave rate {} vs −{terminal}",
        k.velocity[2]
    );
    assert!(k.position[2] < 60.0 - 3.5, "rose: depth {}", k.position[2]);
    // The cross-flow moment M_w|w| trims it a little nose-up; it barely moves sideways.
    let drift = (k.position[0] - 100.0).hypot(k.position[1] - 200.0);
    assert!(drift < 1.0, "horizontal drift {drift} m");
    assert!(k.attitude[1].abs() < 0.01, "pitch {}", k.attitude[1]);
    assert!(k.attitude[0].abs() < 1e-9, "no roll without torque");
}

#[test]
fn full_rpm_in_level_flight_gives_the_top_speed() {
    let mut v = Remus100::new([0.0, 0.0, 50.0], 0.0);
    for _ in 0..600 {
        v.step(&level(3.0, 0.0), [0.0; 3], 0.5);
    }
    assert_eq!(v.actuators.rpm, MAX_RPM, "saturated");
    // The 2.5 m/s calibration is for pure axial flow; the trim angle of attack costs a little.
    assert!(
        v.nu[0] > 2.45 && v.nu[0] <= 2.5 + 1e-9,
        "top speed {}",
        v.nu[0]
    );
}

#[test]
fn the_propeller_torque_is_balanced_by_the_righting_moment() {
    // Steady straight run: K = −z_g W cosθ sinφ + Q = 0 (the rates vanish).
    for speed in [1.0, 1.54, 2.0] {
        let mut v = Remus100::new([0.0, 0.0, 50.0], 0.0);
        for _ in 0..800 {
            v.step(&level(speed, 0.0), [0.0; 3], 0.5);
        }
        let (_, torque) = propeller(v.actuators.rpm);
        let k = v.kinematics();
        let predicted = (torque / (ZG * W * k.attitude[1].cos())).asin();
        assert!(
            (k.attitude[0] - predicted).abs() < 0.003,
            "{speed} m/s: roll {} vs {predicted}",
            k.attitude[0]
        );
        assert!(k.attitude[0] < 0.0, "the torque rolls it to port");
    }
}

#[test]
fn a_fixed_rudder_turns_it_to_the_side_and_harder_with_more_rudder() {
    let rpm = MAX_RPM * 1.54 / 2.5;
    let mut last_rate = 0.0;
    // Below about 3° the propeller-torque roll (rudder trim ≈ −1°) and the open-loop
    // directional instability of the hull decide the side; above, the rudder does.
    for deg in [5.0f64, 9.0, 13.6] {
        let mut v = Remus100::new([0.0, 0.0, 50.0], 0.0);
        v.actuators.rpm = rpm;
        v.actuators.rudder = -deg.to_radians().min(MAX_FIN);
        for _ in 0..400 {
            v.integrate(0.5, [0.0; 3]);
        }
        let rate = v.nu[5];
        assert!(
            rate > last_rate,
            "{deg}°: yaw rate {rate} after {last_rate}"
        );
        assert!(v.nu[0] < 1.54, "speed drops in the turn: {}", v.nu[0]);
        last_rate = rate;
        let radius = v.nu[0] / rate;
        assert!(radius > 2.0 && radius < 40.0, "{deg}°: radius {radius} m");
    }
    let mut port = Remus100::new([0.0, 0.0, 50.0], 0.0);
    port.actuators.rpm = rpm;
    port.actuators.rudder = 5f64.to_radians();
    for _ in 0..400 {
        port.integrate(0.5, [0.0; 3]);
    }
    assert!(port.nu[5] < 0.0, "a positive rudder turns to port");
}

#[test]
fn autopilots_hold_heading_pitch_and_speed() {
    let mut v = Remus100::new([0.0, 0.0, 50.0], 0.0);
    let cmd = Command {
        yaw: 1.5,
        pitch: 0.1,
        speed: 2.0,
    };
    let mut max_fin: f64 = 0.0;
    for _ in 0..400 {
        v.step(&cmd, [0.0; 3], 0.5);
        max_fin = max_fin
            .max(v.actuators.rudder.abs())
            .max(v.actuators.stern.abs());
    }
    let k = v.kinematics();
    assert!(
        (k.attitude[2] - 1.5).abs() < 0.005,
        "heading {}",
        k.attitude[2]
    );
    assert!(
        (k.attitude[1] - 0.1).abs() < 0.005,
        "pitch {}",
        k.attitude[1]
    );
    assert!((v.nu[0] - 2.0).abs() < 0.01, "speed {}", v.nu[0]);
    assert!(max_fin <= MAX_FIN + 1e-12, "fins saturate at ±13.6°");
    assert!(
        max_fin > 0.5 * MAX_FIN,
        "the 1.5 rad heading step used the rudder"
    );
}

#[test]
fn follows_a_3d_path_in_a_current() {
    let pts: Vec<[f64; 3]> = (0..=60)
        .map(|i| {
            let s = i as f64 * 50.0;
            [s, 0.2 * s, 40.0 + 10.0 * (s / 600.0).sin()]
        })
        .collect();
    let mut f = PathFollower::new(pts, 30.0, 10.0);
    let mut v = Remus100::new([0.0, 0.0, 40.0], 0.0);
    let current = [0.1, -0.15, 0.0];
    let mut worst: f64 = 0.0;
    let mut arrived = false;
    for k in 0..4000 {
        let p = v.kinematics().position;
        let g = f.update(p, 2.0, current);
        if k > 200 {
            worst = worst.max(g.cross_track_m);
        }
        if g.arrived {
            arrived = true;
            break;
        }
        v.step(&g.command, current, 0.5);
    }
    assert!(arrived);
    assert!(worst < 10.0, "cross-track error {worst} m");
}

#[test]
fn the_turning_circle_is_steady_level_and_tighter_with_more_rudder() {
    use vehicle_emulator::remus100::steady_turn;
    let mut last = f64::INFINITY;
    for deg in [5.0f64, 10.0, 13.6] {
        let t = steady_turn(-deg.to_radians(), MAX_RPM);
        assert!(
            t.yaw_rate_deg_s > 0.0,
            "{t:?}: a negative rudder turns to starboard"
        );
        assert!(
            t.yaw_rate_spread_deg_s < 0.01 * t.yaw_rate_deg_s,
            "not steady: {t:?}"
        );
        assert!(t.diameter_m < last, "{t:?} after {last} m");
        // Speed is lost to the turn's drag: below the 2.5 m/s of straight flight at 1525 rpm.
        assert!(t.speed_mps < 2.5 && t.speed_mps > 1.5, "{t:?}");
        last = t.diameter_m;
    }
    // The port turn mirrors it, but for the propeller torque's roll (a few per cent).
    let s = steady_turn(-10f64.to_radians(), MAX_RPM);
    let p = steady_turn(10f64.to_radians(), MAX_RPM);
    assert!(p.yaw_rate_deg_s < 0.0);
    assert!(
        ((p.diameter_m - s.diameter_m) / s.diameter_m).abs() < 0.15,
        "{s:?} {p:?}"
    );
}

#[test]
fn the_tightest_turn_is_the_radius_mission_validation_allows_at_every_speed() {
    use vehicle_emulator::remus100::{min_turn_radius_m, steady_turn};
    // What validation uses is what the model flies at full rudder, whatever the speed.
    let floor = min_turn_radius_m();
    assert!((4.0..10.0).contains(&floor), "{floor} m");
    for rpm in [500.0, 1000.0, MAX_RPM] {
        let radius = steady_turn(-MAX_FIN, rpm).diameter_m / 2.0;
        assert!(
            (radius - floor).abs() < 0.1,
            "{rpm} rpm: {radius} m vs {floor} m"
        );
    }
    let mission = |radius: f64| {
        let text = shared_types::mission::PAPER_MISSION_TOML
            .replacen("model = \"kinematic\"", "model = \"remus100\"", 1)
            .replacen("speed_mps = 3.0", "speed_mps = 2.0", 1)
            .replacen(
                "min_turn_radius_m = 12.0",
                &format!("min_turn_radius_m = {radius}"),
                1,
            );
        shared_types::Mission::from_toml_str(
            &text,
            &shared_types::mission::MissionSource::File("test.toml".into()),
        )
        .unwrap()
    };
    assert!(vehicle_emulator::remus100::check_mission(&mission(floor + 0.5)).is_ok());
    let err = vehicle_emulator::remus100::check_mission(&mission(floor - 1.0)).unwrap_err();
    assert_eq!(err.fields(), vec!["vehicle.min_turn_radius_m".to_string()]);
    assert!(err.to_string().contains("line"), "{err}");
}

#[test]
fn prestero_sea_trial_turn_rate_is_reproduced_within_the_plots_uncertainty() {
    // Prestero (2001) §7, Fig. 7-7: at sea, a rudder step of about 4° at 1.54 m/s gave a yaw
    // rate of about 10°/s within 5 s; read off a plot with fin misalignment up to 5°, it
    // supports about ±30 %: 7–13°/s.
    let t = vehicle_emulator::remus100::prestero_turn();
    assert!((t.approach_speed_mps - 1.54).abs() < 0.01, "{t:?}");
    assert!((7.0..=13.0).contains(&t.yaw_rate_deg_s), "{t:?}");
    assert!((t.error_pct - 100.0 * (t.yaw_rate_deg_s - 10.0) / 10.0).abs() < 1e-9);
}
