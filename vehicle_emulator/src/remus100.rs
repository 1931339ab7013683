//! The REMUS-100 6-DOF model (Prestero 2001, "Verification of a six-degree of freedom
//! simulation model for the REMUS autonomous underwater vehicle", MIT/WHOI): rigid body,
//! added mass, quadratic cross-flow drag, body and fin lift, added-mass cross terms,
//! hydrostatics (weight 299 N, buoyancy 306 N, centre of gravity 1.96 cm below the centre of
//! buoyancy), fin and propeller forces. The coefficients are Prestero's published values;
//! the code is ours.
//!
//! State ν = (u, v, w, p, q, r) relative to the water, η = (x, y, z, φ, θ, ψ) with z depth;
//! the water moves with the (uniform) current, so η̇ = J(η)ν + V_c. Integrated with RK4 in
//! [`SUBSTEP`] sub-steps. Autopilots: heading PD → rudder, pitch PD → stern planes (both
//! saturated at ±13.6°, Prestero's fin limit), speed feed-forward + PI → propeller rpm.
//!
//! Propeller: thrust T = k_T·n|n| with k_T set so that the maximum 1525 rpm gives the
//! 2.5 m/s top speed of the REMUS-100 reference model against Prestero's axial drag
//! X_u|u| = −1.62 kg/m. (Prestero quotes 3.86 N at his 1.54 m/s nominal speed; this curve
//! gives 3.86 N at 941 rpm.) The propeller torque scales with the thrust from Prestero's
//! −0.543 N·m at 3.86 N.

use nalgebra::{Matrix6, Vector6};
use serde::{Deserialize, Serialize};
use shared_types::limits::REMUS100_MAX_SPEED_MPS;

use crate::P3;
use crate::kinematic::{Command, Kinematics, wrap};

// Prestero (2001), vehicle parameters.
/// Weight (N).
pub const W: f64 = 299.0;
/// Buoyancy (N).
pub const B: f64 = 306.0;
const G: f64 = 9.81;
const M: f64 = W / G; // 30.48 kg
/// Centre of gravity below the centre of buoyancy (m).
pub const ZG: f64 = 1.96e-2;
const IXX: f64 = 1.77e-1;
const IYY: f64 = 3.45;
const IZZ: f64 = 3.45;
// Added mass.
const X_UDOT: f64 = -9.30e-1;
const Y_VDOT: f64 = -3.55e1;
const Y_RDOT: f64 = 1.93;
const Z_WDOT: f64 = -3.55e1;
const Z_QDOT: f64 = -1.93;
const K_PDOT: f64 = -7.04e-2;
const M_WDOT: f64 = -1.93;
const M_QDOT: f64 = -4.88;
const N_VDOT: f64 = 1.93;
const N_RDOT: f64 = -4.88;
// Drag and lift.
const X_UU: f64 = -1.62;
const Y_VV: f64 = -1.31e3;
const Y_RR: f64 = 6.32e-1;
const Z_WW: f64 = -1.31e3;
const Z_QQ: f64 = -6.32e-1;
const K_PP: f64 = -1.30e-1;
const M_WW: f64 = 3.18;
const M_QQ: f64 = -1.88e2;
const N_VV: f64 = -3.18;
const N_RR: f64 = -9.40e1;
// Combined terms (added-mass cross terms, body lift, Munk moment, fin lift).
const X_WQ: f64 = -3.55e1;
const X_QQ: f64 = -1.93;
const X_VR: f64 = 3.55e1;
const X_RR: f64 = -1.93;
const Y_UV: f64 = -2.86e1;
const Y_UR: f64 = 5.22;
const Y_WP: f64 = 3.55e1;
const Y_PQ: f64 = 1.93;
const Z_UW: f64 = -2.86e1;
const Z_UQ: f64 = -5.22;
const Z_VP: f64 = -3.55e1;
const Z_RP: f64 = 1.93;
const M_UW: f64 = 2.40e1;
const M_UQ: f64 = -2.00;
const M_VP: f64 = -1.93;
const M_RP: f64 = 4.86;
const N_UV: f64 = -2.40e1;
const N_UR: f64 = -2.00;
const N_WP: f64 = -1.93;
const N_PQ: f64 = -4.86;
// Fins (per rad).
const Y_UUDR: f64 = 9.64;
const N_UUDR: f64 = -6.15;
const Z_UUDS: f64 = -9.64;
const M_UUDS: f64 = -6.15;
/// Prestero's fin limit.
pub const MAX_FIN: f64 = 13.6 * std::f64::consts::PI / 180.0;
/// Propeller limit (rpm).
pub const MAX_RPM: f64 = 1525.0;
/// Thrust coefficient k_T (N/rpm²): MAX_RPM gives the top speed against X_u|u|.
const K_T: f64 = -X_UU * REMUS100_MAX_SPEED_MPS * REMUS100_MAX_SPEED_MPS / (MAX_RPM * MAX_RPM);
const K_PROP_PER_N: f64 = -0.543 / 3.86;
/// Integration step (s).
pub const SUBSTEP: f64 = 0.02;

// Autopilot gains (tuned on this model: well damped heading and pitch steps).
const KP_PSI: f64 = 1.2;
const KD_PSI: f64 = 1.6;
const KP_THETA: f64 = 1.5;
const KD_THETA: f64 = 1.0;
// Integral action trims out the steady fin angles that the propeller torque (roll → yaw
// coupling) and the net buoyancy need.
const KI_PSI: f64 = 0.1;
const KI_THETA: f64 = 0.3;
const FIN_INTEGRAL_LIMIT: f64 = 0.5;
const KI_U: f64 = 200.0;
const KP_U: f64 = 300.0;

/// Fin and propeller settings.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Actuators {
    /// Rudder (rad).
    pub rudder: f64,
    /// Stern planes (rad).
    pub stern: f64,
    /// Propeller (rpm).
    pub rpm: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Remus100 {
    /// ν relative to the water.
    pub nu: [f64; 6],
    /// η = (x, y, z, φ, θ, ψ).
    pub eta: [f64; 6],
    pub actuators: Actuators,
    speed_integral: f64,
    heading_integral: f64,
    pitch_integral: f64,
    velocity: P3,
}

fn mass_inverse() -> Matrix6<f64> {
    #[rustfmt::skip]
    let m = Matrix6::new(
        M - X_UDOT, 0.0, 0.0, 0.0, M * ZG, 0.0,
        0.0, M - Y_VDOT, 0.0, -M * ZG, 0.0, -Y_RDOT,
        0.0, 0.0, M - Z_WDOT, 0.0, -Z_QDOT, 0.0,
        0.0, -M * ZG, 0.0, IXX - K_PDOT, 0.0, 0.0,
        M * ZG, 0.0, -M_WDOT, 0.0, IYY - M_QDOT, 0.0,
        0.0, -N_VDOT, 0.0, 0.0, 0.0, IZZ - N_RDOT,
    );
    // The mass matrix is symmetric positive definite for these coefficients (diagonally
    // dominant), so the inverse exists.
    m.try_inverse().unwrap_or_else(Matrix6::identity)
}

/// Propeller thrust (N) and roll torque (N·m) at `rpm`.
pub fn propeller(rpm: f64) -> (f64, f64) {
    let thrust = K_T * rpm * rpm.abs();
    (thrust, K_PROP_PER_N * thrust)
}

/// Forces and moments (X, Y, Z, K, M, N) at ν, attitude (φ, θ), actuators.
pub fn forces(nu: &[f64; 6], phi: f64, theta: f64, a: &Actuators) -> [f64; 6] {
    let [u, v, w, p, q, r] = *nu;
    let (sph, cph) = phi.sin_cos();
    let (sth, cth) = theta.sin_cos();
    let (thrust, torque) = propeller(a.rpm);
    let wb = W - B;
    let x = -wb * sth
        + X_UU * u * u.abs()
        + (X_WQ - M) * w * q
        + X_QQ * q * q
        + (X_VR + M) * v * r
        + X_RR * r * r
        - M * ZG * p * r
        + thrust;
    let y = wb * cth * sph
        + Y_VV * v * v.abs()
        + Y_RR * r * r.abs()
        + Y_UV * u * v
        + (Y_WP + M) * w * p
        + (Y_UR - M) * u * r
        - M * ZG * q * r
        + Y_PQ * p * q
        + Y_UUDR * u * u * a.rudder;
    let z = wb * cth * cph
        + Z_WW * w * w.abs()
        + Z_QQ * q * q.abs()
        + Z_UW * u * w
        + (Z_UQ + M) * u * q
        + (Z_VP - M) * v * p
        + M * ZG * (p * p + q * q)
        + Z_RP * r * p
        + Z_UUDS * u * u * a.stern;
    let k = -ZG * W * cth * sph + K_PP * p * p.abs() - (IZZ - IYY) * q * r - M * ZG * w * p
        + M * ZG * u * r
        + torque;
    let mm = -ZG * W * sth
        + M_WW * w * w.abs()
        + M_QQ * q * q.abs()
        + (M_RP - (IXX - IZZ)) * r * p
        + M * ZG * v * r
        - M * ZG * w * q
        + M_UQ * u * q
        + M_UW * u * w
        + M_VP * v * p
        + M_UUDS * u * u * a.stern;
    let n = N_VV * v * v.abs()
        + N_RR * r * r.abs()
        + N_UV * u * v
        + (N_PQ - (IYY - IXX)) * p * q
        + N_WP * w * p
        + N_UR * u * r
        + N_UUDR * u * u * a.rudder;
    [x, y, z, k, mm, n]
}

/// η̇ (without the current) from ν and the attitude.
fn kinematics(nu: &[f64; 6], eta: &[f64; 6]) -> [f64; 6] {
    let [u, v, w, p, q, r] = *nu;
    let (s1, c1) = eta[3].sin_cos();
    let (s2, c2) = eta[4].sin_cos();
    let (s3, c3) = eta[5].sin_cos();
    // Pitch stays far from ±90° (fins saturate at 13.6°, the planner limits pitch).
    let c2 = if c2.abs() < 1e-6 {
        1e-6f64.copysign(c2)
    } else {
        c2
    };
    let t2 = s2 / c2;
    [
        c3 * c2 * u + (c3 * s2 * s1 - s3 * c1) * v + (s3 * s1 + c3 * c1 * s2) * w,
        s3 * c2 * u + (c1 * c3 + s1 * s2 * s3) * v + (c1 * s2 * s3 - c3 * s1) * w,
        -s2 * u + c2 * s1 * v + c1 * c2 * w,
        p + s1 * t2 * q + c1 * t2 * r,
        c1 * q - s1 * r,
        s1 / c2 * q + c1 / c2 * r,
    ]
}

impl Remus100 {
    /// At rest at `position` heading `yaw`.
    pub fn new(position: P3, yaw: f64) -> Remus100 {
        Remus100 {
            nu: [0.0; 6],
            eta: [position[0], position[1], position[2], 0.0, 0.0, yaw],
            actuators: Actuators::default(),
            speed_integral: 0.0,
            heading_integral: 0.0,
            pitch_integral: 0.0,
            velocity: [0.0; 3],
        }
    }

    /// Speed through the water.
    pub fn speed(&self) -> f64 {
        (self.nu[0] * self.nu[0] + self.nu[1] * self.nu[1] + self.nu[2] * self.nu[2]).sqrt()
    }

    fn derivative(
        &self,
        nu: &[f64; 6],
        eta: &[f64; 6],
        minv: &Matrix6<f64>,
        a: &Actuators,
    ) -> ([f64; 6], [f64; 6]) {
        let f = forces(nu, eta[3], eta[4], a);
        let acc = minv * Vector6::from_row_slice(&f);
        let mut nd = [0.0; 6];
        nd.copy_from_slice(acc.as_slice());
        (nd, kinematics(nu, eta))
    }

    /// One RK4 step of length `h` with the actuators fixed.
    fn rk4(&mut self, h: f64, current: P3, minv: &Matrix6<f64>) {
        let (nu0, eta0) = (self.nu, self.eta);
        let a = self.actuators;
        let add = |x: &[f64; 6], d: &[f64; 6], s: f64| {
            let mut o = *x;
            for i in 0..6 {
                o[i] += s * d[i];
            }
            o
        };
        let (k1n, k1e) = self.derivative(&nu0, &eta0, minv, &a);
        let (k2n, k2e) = self.derivative(
            &add(&nu0, &k1n, h / 2.0),
            &add(&eta0, &k1e, h / 2.0),
            minv,
            &a,
        );
        let (k3n, k3e) = self.derivative(
            &add(&nu0, &k2n, h / 2.0),
            &add(&eta0, &k2e, h / 2.0),
            minv,
            &a,
        );
        let (k4n, k4e) = self.derivative(&add(&nu0, &k3n, h), &add(&eta0, &k3e, h), minv, &a);
        for i in 0..6 {
            self.nu[i] = nu0[i] + h / 6.0 * (k1n[i] + 2.0 * k2n[i] + 2.0 * k3n[i] + k4n[i]);
            self.eta[i] = eta0[i] + h / 6.0 * (k1e[i] + 2.0 * k2e[i] + 2.0 * k3e[i] + k4e[i]);
        }
        for (i, c) in current.iter().enumerate() {
            self.eta[i] += c * h;
        }
        self.eta[5] = wrap(self.eta[5]);
    }

    /// Advance by `dt` with the actuators fixed, in the current `current`.
    pub fn integrate(&mut self, dt: f64, current: P3) {
        self.advance(dt, current, None);
    }

    /// Advance by `dt` following `cmd`: the autopilots run at every [`SUBSTEP`] (an onboard
    /// inner loop is fast; holding fins for a whole 0.5 s guidance step makes the heading
    /// loop ring), the guidance command is held for `dt`.
    pub fn step(&mut self, cmd: &Command, current: P3, dt: f64) {
        self.advance(dt, current, Some(cmd));
    }

    fn advance(&mut self, dt: f64, current: P3, cmd: Option<&Command>) {
        let minv = mass_inverse();
        let steps = (dt / SUBSTEP).ceil().max(1.0) as usize;
        let h = dt / steps as f64;
        let start = [self.eta[0], self.eta[1], self.eta[2]];
        for _ in 0..steps {
            if let Some(cmd) = cmd {
                self.autopilot(cmd, h);
            }
            self.rk4(h, current, &minv);
        }
        self.velocity = [
            (self.eta[0] - start[0]) / dt,
            (self.eta[1] - start[1]) / dt,
            (self.eta[2] - start[2]) / dt,
        ];
    }

    /// Heading PD → rudder, pitch PD → stern planes, speed feed-forward + PI → rpm.
    fn autopilot(&mut self, cmd: &Command, h: f64) {
        let [u, _, _, _, _, r] = self.nu;
        let e_psi = wrap(cmd.yaw - self.eta[5]);
        // N_uudr < 0: a negative rudder turns to starboard (ψ increasing).
        self.heading_integral =
            (self.heading_integral + e_psi * h).clamp(-FIN_INTEGRAL_LIMIT, FIN_INTEGRAL_LIMIT);
        let rudder = -(KP_PSI * e_psi + KI_PSI * self.heading_integral - KD_PSI * r);
        let stern = self.pitch_fin(cmd.pitch, h);
        let target = cmd.speed.clamp(0.0, REMUS100_MAX_SPEED_MPS);
        let e_u = target - u;
        self.speed_integral = (self.speed_integral + e_u * h).clamp(-2.0, 2.0);
        let feed = MAX_RPM * target / REMUS100_MAX_SPEED_MPS;
        let rpm = if target <= 0.0 {
            0.0
        } else {
            feed + KP_U * e_u + KI_U * self.speed_integral
        };
        self.actuators = Actuators {
            rudder: rudder.clamp(-MAX_FIN, MAX_FIN),
            stern: stern.clamp(-MAX_FIN, MAX_FIN),
            rpm: rpm.clamp(0.0, MAX_RPM),
        };
    }

    /// Pitch PID → stern planes (unclamped) for `pitch` (rad), integrating over `h`.
    fn pitch_fin(&mut self, pitch: f64, h: f64) -> f64 {
        let e_theta = pitch.clamp(-0.6, 0.6) - self.eta[4];
        // M_uuds < 0: a negative stern plane pitches the nose up.
        self.pitch_integral =
            (self.pitch_integral + e_theta * h).clamp(-FIN_INTEGRAL_LIMIT, FIN_INTEGRAL_LIMIT);
        -(KP_THETA * e_theta + KI_THETA * self.pitch_integral - KD_THETA * self.nu[4])
    }

    pub fn kinematics(&self) -> Kinematics {
        Kinematics {
            position: [self.eta[0], self.eta[1], self.eta[2]],
            attitude: [self.eta[3], self.eta[4], self.eta[5]],
            velocity: self.velocity,
        }
    }
}

/// A steady turn at a fixed rudder (see [`steady_turn`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SteadyTurn {
    pub rudder_deg: f64,
    pub rpm: f64,
    /// Yaw rate (deg/s; positive = to starboard).
    pub yaw_rate_deg_s: f64,
    /// Horizontal speed through the water (m/s).
    pub speed_mps: f64,
    /// Turning diameter 2U/|r| (m).
    pub diameter_m: f64,
    pub roll_deg: f64,
    /// Largest deviation of the yaw rate from its mean over the last lap window (deg/s).
    pub yaw_rate_spread_deg_s: f64,
}

/// The classic turning-circle manoeuvre: straight and level at `rpm` for 100 s, then the
/// rudder fixed at `rudder` (rad; negative = to starboard, as in Prestero) while the pitch
/// autopilot keeps the hull level; measured over the last 100 s of 300 s in the turn.
pub fn steady_turn(rudder: f64, rpm: f64) -> SteadyTurn {
    let mut v = Remus100::new([0.0, 0.0, 50.0], 0.0);
    v.actuators.rpm = rpm;
    let minv = mass_inverse();
    let (settle, turn, window) = (100.0, 300.0, 100.0);
    let n = ((settle + turn) / SUBSTEP).round() as usize;
    let mut rates = Vec::new();
    let mut speed = 0.0;
    for k in 0..n {
        let t = k as f64 * SUBSTEP;
        let stern = v.pitch_fin(0.0, SUBSTEP);
        v.actuators.stern = stern.clamp(-MAX_FIN, MAX_FIN);
        if t >= settle {
            v.actuators.rudder = rudder.clamp(-MAX_FIN, MAX_FIN);
        }
        v.rk4(SUBSTEP, [0.0; 3], &minv);
        if t >= settle + turn - window {
            rates.push(v.nu[5]);
            speed += v.nu[0].hypot(v.nu[1]);
        }
    }
    let count = rates.len().max(1) as f64;
    let mean = rates.iter().sum::<f64>() / count;
    let spread = rates.iter().fold(0.0f64, |m, r| m.max((r - mean).abs()));
    let speed = speed / count;
    SteadyTurn {
        rudder_deg: rudder.clamp(-MAX_FIN, MAX_FIN).to_degrees(),
        rpm,
        yaw_rate_deg_s: mean.to_degrees(),
        speed_mps: speed,
        diameter_m: 2.0 * speed / mean.abs().max(1e-9),
        roll_deg: v.eta[3].to_degrees(),
        yaw_rate_spread_deg_s: spread.to_degrees(),
    }
}

/// The tightest steady turn the model flies: radius at full rudder and full rpm, level (the
/// same at every speed within a few cm, since fin and hull forces all scale with u²).
/// Computed once per process (≈ 20 000 integration steps) and cached; mission validation
/// rejects plans that would turn tighter.
pub fn min_turn_radius_m() -> f64 {
    static RADIUS: std::sync::OnceLock<f64> = std::sync::OnceLock::new();
    *RADIUS.get_or_init(|| steady_turn(-MAX_FIN, MAX_RPM).diameter_m / 2.0)
}

/// Check the mission's planned turn radius against what the REMUS-100 model can fly (a no-op
/// for the kinematic model, which turns as tight as it is told).
pub fn check_mission(m: &shared_types::Mission) -> Result<(), shared_types::MissionError> {
    if m.vehicle.model != shared_types::mission::VehicleModelKind::Remus100 {
        return Ok(());
    }
    m.check_turn_radius(min_turn_radius_m())
}

/// Steady straight and level speed at `rpm` (after 150 s).
fn straight_speed(rpm: f64) -> f64 {
    let mut v = Remus100::new([0.0, 0.0, 50.0], 0.0);
    v.actuators.rpm = rpm;
    let minv = mass_inverse();
    for _ in 0..(150.0 / SUBSTEP) as usize {
        let stern = v.pitch_fin(0.0, SUBSTEP);
        v.actuators.stern = stern.clamp(-MAX_FIN, MAX_FIN);
        v.rk4(SUBSTEP, [0.0; 3], &minv);
    }
    v.nu[0].hypot(v.nu[1])
}

/// Prestero's (2001, §7, Fig. 7-7) field manoeuvre, flown on the model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PresteroTurn {
    pub rudder_deg: f64,
    pub approach_speed_mps: f64,
    /// The model's yaw rate 5 s after the rudder step (the length of Prestero's record).
    pub yaw_rate_deg_s: f64,
    /// What the vehicle did at sea (read off Prestero's plot; it supports about ±30 %).
    pub reference_yaw_rate_deg_s: f64,
    pub error_pct: f64,
}

/// The sea trial's reference: a rudder step of about 4° at 1.54 m/s gave about 10°/s.
pub const PRESTERO_RUDDER_DEG: f64 = 4.0;
pub const PRESTERO_SPEED_MPS: f64 = 1.54;
pub const PRESTERO_YAW_RATE_DEG_S: f64 = 10.0;

/// Straight and level at the rpm that gives Prestero's 1.54 m/s (found by bisection), then a
/// 4° rudder step to starboard; the yaw rate 5 s later, as his record shows it.
pub fn prestero_turn() -> PresteroTurn {
    let (mut lo, mut hi) = (100.0, MAX_RPM);
    for _ in 0..30 {
        let mid = 0.5 * (lo + hi);
        if straight_speed(mid) < PRESTERO_SPEED_MPS {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let rpm = 0.5 * (lo + hi);
    let mut v = Remus100::new([0.0, 0.0, 50.0], 0.0);
    v.actuators.rpm = rpm;
    let minv = mass_inverse();
    let (settle, record) = (150.0, 5.0);
    let mut speed = 0.0;
    for k in 0..((settle + record) / SUBSTEP).round() as usize {
        let t = k as f64 * SUBSTEP;
        let stern = v.pitch_fin(0.0, SUBSTEP);
        v.actuators.stern = stern.clamp(-MAX_FIN, MAX_FIN);
        if t >= settle {
            v.actuators.rudder = -PRESTERO_RUDDER_DEG.to_radians();
        } else {
            speed = v.nu[0].hypot(v.nu[1]);
        }
        v.rk4(SUBSTEP, [0.0; 3], &minv);
    }
    let yaw_rate = v.nu[5].to_degrees().abs();
    PresteroTurn {
        rudder_deg: PRESTERO_RUDDER_DEG,
        approach_speed_mps: speed,
        yaw_rate_deg_s: yaw_rate,
        reference_yaw_rate_deg_s: PRESTERO_YAW_RATE_DEG_S,
        error_pct: 100.0 * (yaw_rate - PRESTERO_YAW_RATE_DEG_S) / PRESTERO_YAW_RATE_DEG_S,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_thrust_balances_the_axial_drag_at_the_top_speed() {
        let nu = [REMUS100_MAX_SPEED_MPS, 0.0, 0.0, 0.0, 0.0, 0.0];
        let a = Actuators {
            rpm: MAX_RPM,
            ..Actuators::default()
        };
        let f = forces(&nu, 0.0, 0.0, &a);
        assert!(f[0].abs() < 1e-9, "net surge force {}", f[0]);
        let (thrust, torque) = propeller(941.0);
        assert!(
            (thrust - 3.86).abs() < 0.02,
            "Prestero's nominal thrust: {thrust}"
        );
        assert!((torque + 0.543).abs() < 0.005, "and torque: {torque}");
    }
}
