//! The paper-faithful vehicle: constant commanded speed through the water, state
//! η = (x, y, z, φ, θ, ψ) (eq. 7), yaw rate bounded by V / R_min, pitch bounded by θ_max and
//! its rate by [`MAX_PITCH_RATE`]. z is depth (positive down); θ > 0 is nose up.
//!
//! Heading is integrated exactly for a constant yaw rate within a step (the displacement of a
//! circular arc), so straight lines and steady turns match their closed forms.

use serde::{Deserialize, Serialize};

use crate::P3;

/// Pitch rate limit (REMUS-100 changes pitch by a few degrees per second; 10°/s is generous).
pub const MAX_PITCH_RATE: f64 = 10.0 * std::f64::consts::PI / 180.0;

/// What the guidance asks of the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Desired yaw ψ_d (rad, from +x towards +y).
    pub yaw: f64,
    /// Desired pitch θ_d (rad, nose up positive).
    pub pitch: f64,
    /// Desired speed through the water (m/s); 0 holds station.
    pub speed: f64,
}

/// η plus the velocity over ground.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Kinematics {
    pub position: P3,
    /// (φ, θ, ψ).
    pub attitude: P3,
    pub velocity: P3,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KinematicVehicle {
    pub position: P3,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    pub velocity: P3,
    max_yaw_rate: f64,
    max_pitch: f64,
}

/// Wrap an angle to (−π, π].
pub fn wrap(a: f64) -> f64 {
    let mut x =
        (a + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    if x <= -std::f64::consts::PI {
        x += 2.0 * std::f64::consts::PI;
    }
    x
}

impl KinematicVehicle {
    pub fn new(position: P3, yaw: f64, speed: f64, min_turn_radius: f64, max_pitch: f64) -> Self {
        KinematicVehicle {
            position,
            roll: 0.0,
            pitch: 0.0,
            yaw,
            velocity: [0.0; 3],
            max_yaw_rate: speed / min_turn_radius,
            max_pitch,
        }
    }

    pub fn max_yaw_rate(&self) -> f64 {
        self.max_yaw_rate
    }

    /// Advance by `dt` following `cmd`, drifted by the water current `current`.
    pub fn step(&mut self, cmd: &Command, current: P3, dt: f64) {
        let dpsi = wrap(cmd.yaw - self.yaw).clamp(-self.max_yaw_rate * dt, self.max_yaw_rate * dt);
        let target_pitch = cmd.pitch.clamp(-self.max_pitch, self.max_pitch);
        let dtheta = (target_pitch - self.pitch).clamp(-MAX_PITCH_RATE * dt, MAX_PITCH_RATE * dt);
        // Exact arc for a constant yaw rate: chord of length V·dt·sinc(Δψ/2) along the mean
        // heading. The pitch change is small per step; its midpoint value is used.
        let half = 0.5 * dpsi;
        let sinc = if half.abs() < 1e-9 {
            1.0
        } else {
            half.sin() / half
        };
        let heading = self.yaw + half;
        let theta = self.pitch + 0.5 * dtheta;
        let v = cmd.speed.max(0.0);
        let horizontal = v * theta.cos() * sinc;
        let dx = horizontal * heading.cos() * dt;
        let dy = horizontal * heading.sin() * dt;
        let dz = -v * theta.sin() * dt;
        self.position[0] += dx + current[0] * dt;
        self.position[1] += dy + current[1] * dt;
        self.position[2] += dz + current[2] * dt;
        self.velocity = [
            dx / dt + current[0],
            dy / dt + current[1],
            dz / dt + current[2],
        ];
        self.yaw = wrap(self.yaw + dpsi);
        self.pitch += dtheta;
    }

    pub fn kinematics(&self) -> Kinematics {
        Kinematics {
            position: self.position,
            attitude: [self.roll, self.pitch, self.yaw],
            velocity: self.velocity,
        }
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // per-axis comparisons read best as index loops
mod tests {
    use super::*;

    #[test]
    fn straight_line_matches_closed_form() {
        let mut v = KinematicVehicle::new([0.0, 0.0, 50.0], 0.3, 3.0, 12.0, 0.4);
        let c = [0.1, -0.2, 0.0];
        let cmd = Command {
            yaw: 0.3,
            pitch: 0.0,
            speed: 3.0,
        };
        for _ in 0..1000 {
            v.step(&cmd, c, 0.5);
        }
        let t = 500.0;
        let expect = [
            (3.0 * 0.3f64.cos() + 0.1) * t,
            (3.0 * 0.3f64.sin() - 0.2) * t,
            50.0,
        ];
        for a in 0..3 {
            assert!((v.position[a] - expect[a]).abs() < 1e-6, "{:?}", v.position);
        }
    }

    #[test]
    fn steady_turn_is_a_circle_of_the_minimum_radius() {
        let r_min = 12.0;
        let mut v = KinematicVehicle::new([0.0, 0.0, 20.0], 0.0, 3.0, r_min, 0.4);
        // Ask for a heading always far to the left: the yaw rate saturates at V / R_min.
        for k in 1..=200 {
            let cmd = Command {
                yaw: v.yaw + 2.0,
                pitch: 0.0,
                speed: 3.0,
            };
            v.step(&cmd, [0.0; 3], 0.1);
            let t = 0.1 * k as f64;
            let psi = 3.0 / r_min * t;
            // Circle centred at (0, R): x = R sin ψ, y = R (1 − cos ψ).
            let (x, y) = (r_min * psi.sin(), r_min * (1.0 - psi.cos()));
            assert!((v.position[0] - x).abs() < 1e-9 && (v.position[1] - y).abs() < 1e-9);
        }
    }

    #[test]
    fn pitch_and_its_rate_are_bounded_and_set_the_depth_rate() {
        let mut v = KinematicVehicle::new([0.0, 0.0, 90.0], 0.0, 3.0, 12.0, 25f64.to_radians());
        let cmd = Command {
            yaw: 0.0,
            pitch: 1.2, // beyond the limit
            speed: 3.0,
        };
        v.step(&cmd, [0.0; 3], 0.5);
        assert!(
            (v.pitch - MAX_PITCH_RATE * 0.5).abs() < 1e-12,
            "rate limited"
        );
        for _ in 0..100 {
            v.step(&cmd, [0.0; 3], 0.5);
        }
        assert!(
            (v.pitch - 25f64.to_radians()).abs() < 1e-12,
            "angle limited"
        );
        let z0 = v.position[2];
        v.step(&cmd, [0.0; 3], 1.0);
        assert!((z0 - v.position[2] - 3.0 * 25f64.to_radians().sin()).abs() < 1e-9);
    }

    #[test]
    fn wrap_keeps_angles_in_range() {
        for a in [-10.0, -3.2, -1.0, 0.0, 3.1, 3.2, 7.0, 100.0] {
            let w = wrap(a);
            assert!(w > -std::f64::consts::PI && w <= std::f64::consts::PI);
            assert!(
                ((a - w) / (2.0 * std::f64::consts::PI)).fract().abs() < 1e-9
                    || ((a - w) / (2.0 * std::f64::consts::PI)).fract().abs() > 1.0 - 1e-9
            );
        }
    }
}
