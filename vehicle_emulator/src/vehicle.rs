//! The vehicle model the mission file selects (`vehicle.model`).

use serde::{Deserialize, Serialize};
use shared_types::mission::{VehicleModelKind, VehicleSpec};

use crate::P3;
use crate::kinematic::{Command, KinematicVehicle, Kinematics};
use crate::remus100::Remus100;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Vehicle {
    Kinematic(KinematicVehicle),
    Remus100(Box<Remus100>),
}

impl Vehicle {
    pub fn new(spec: &VehicleSpec, position: P3, yaw: f64) -> Vehicle {
        match spec.model {
            VehicleModelKind::Kinematic => Vehicle::Kinematic(KinematicVehicle::new(
                position,
                yaw,
                spec.speed_mps,
                spec.min_turn_radius_m,
                spec.max_pitch_deg.to_radians(),
            )),
            VehicleModelKind::Remus100 => Vehicle::Remus100(Box::new(Remus100::new(position, yaw))),
        }
    }

    pub fn step(&mut self, cmd: &Command, current: P3, dt: f64) {
        match self {
            Vehicle::Kinematic(v) => v.step(cmd, current, dt),
            Vehicle::Remus100(v) => v.step(cmd, current, dt),
        }
    }

    pub fn kinematics(&self) -> Kinematics {
        match self {
            Vehicle::Kinematic(v) => v.kinematics(),
            Vehicle::Remus100(v) => v.kinematics(),
        }
    }

    pub fn position(&self) -> P3 {
        self.kinematics().position
    }

    pub fn yaw(&self) -> f64 {
        self.kinematics().attitude[2]
    }
}
