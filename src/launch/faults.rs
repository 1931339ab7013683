//! Fault injection (`--kill`, `--stop`, `--chaos`) and the fault records of the report.

use std::time::Instant;

use serde::Serialize;
use shared_types::messages::Role;

/// What triggers an injected fault.
#[derive(Debug, Clone, PartialEq)]
pub enum Trigger {
    /// Simulation time reached (seconds).
    SimTime(f64),
    /// The n-th waypoint reached (MissionProgress with edges_done = n).
    Waypoint(u32),
    /// The n-th route-planner call seen.
    RouteCall(u32),
    /// The n-th path-planner call seen.
    PathCall(u32),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FaultKind {
    /// SIGKILL.
    Kill,
    /// SIGSTOP (a hang).
    Stop,
}

#[derive(Debug, Clone, PartialEq)]
pub struct FaultSpec {
    pub role: Role,
    pub kind: FaultKind,
    pub trigger: Trigger,
}

impl FaultSpec {
    /// `ROLE@SIMTIME`, `ROLE@waypoint:N`, `ROLE@route:N` or `ROLE@path:N`.
    pub fn parse(kind: FaultKind, s: &str) -> Result<FaultSpec, String> {
        let (role, at) = s
            .split_once('@')
            .ok_or_else(|| format!("{s:?}: expected ROLE@SIMTIME or ROLE@EVENT:N"))?;
        let role = Role::parse(role).ok_or_else(|| {
            format!("{s:?}: unknown role {role:?} (route-planner, path-planner, vehicle-emulator)")
        })?;
        let trigger = match at.split_once(':') {
            None => Trigger::SimTime(
                at.parse::<f64>()
                    .ok()
                    .filter(|t| t.is_finite() && *t >= 0.0)
                    .ok_or_else(|| format!("{s:?}: {at:?} is not a simulation time in seconds"))?,
            ),
            Some((event, n)) => {
                let n: u32 = n
                    .parse()
                    .map_err(|_| format!("{s:?}: {n:?} is not a count"))?;
                match event {
                    "waypoint" => Trigger::Waypoint(n),
                    "route" => Trigger::RouteCall(n),
                    "path" => Trigger::PathCall(n),
                    _ => {
                        return Err(format!(
                            "{s:?}: unknown event {event:?} (waypoint, route, path)"
                        ));
                    }
                }
            }
        };
        Ok(FaultSpec {
            role,
            kind,
            trigger,
        })
    }

    pub fn describe(&self) -> String {
        match &self.trigger {
            Trigger::SimTime(t) => format!("{}@{t}", self.role.as_str()),
            Trigger::Waypoint(n) => format!("{}@waypoint:{n}", self.role.as_str()),
            Trigger::RouteCall(n) => format!("{}@route:{n}", self.role.as_str()),
            Trigger::PathCall(n) => format!("{}@path:{n}", self.role.as_str()),
        }
    }
}

/// What the launcher has observed so far, for triggers.
#[derive(Debug, Clone, Copy, Default)]
pub struct Observed {
    pub sim_time: f64,
    pub waypoints: u32,
    pub route_calls: u32,
    pub path_calls: u32,
}

/// A fault that happened (injected or not), as it appears in the report.
#[derive(Debug, Clone, Serialize)]
pub struct FaultRecord {
    pub role: String,
    pub kind: String,
    pub trigger: String,
    pub sim_time_s: f64,
    /// How it was noticed: "reaped" (the process ended), "heartbeat" (deadline missed), or
    /// "superseded" (another fault hit the role before this one was noticed).
    pub detected_by: Option<String>,
    /// Fault → detected, wall milliseconds.
    pub detection_ms: Option<f64>,
    /// Fault → the role's replacement beating again, wall milliseconds.
    pub recovery_ms: Option<f64>,
    #[serde(skip)]
    pub(super) at: Option<Instant>,
    /// CLOCK_MONOTONIC at the fault: a beat published before it (still queued when the
    /// fault hit) says nothing about recovery.
    #[serde(skip)]
    pub(super) at_ns: u64,
    #[serde(skip)]
    pub(super) detected_at: Option<Instant>,
    /// The process the fault hit: its own beats never count as recovery (on a busy VM a
    /// stopped process can still publish a beat stamped just after the SIGSTOP was sent).
    #[serde(skip)]
    pub(super) pid: Option<u32>,
}

/// Random faults for `--chaos SEED`: three faults on random roles at random times.
pub fn chaos(seed: u64, t_available: f64) -> Vec<FaultSpec> {
    use rand::RngExt;
    let mut rng = shared_types::rng::stream(seed, shared_types::rng::Stream::Bench, &[7]);
    (0..3)
        .map(|_| FaultSpec {
            role: Role::MISSION[rng.random_range(0..3usize)],
            kind: if rng.random::<f64>() < 0.7 {
                FaultKind::Kill
            } else {
                FaultKind::Stop
            },
            trigger: Trigger::SimTime(rng.random_range(0.05..0.9) * t_available),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_specs_parse() {
        let f = FaultSpec::parse(FaultKind::Kill, "path-planner@1234.5").unwrap();
        assert_eq!(f.role, Role::PathPlanner);
        assert_eq!(f.trigger, Trigger::SimTime(1234.5));
        let f = FaultSpec::parse(FaultKind::Stop, "vehicle-emulator@waypoint:3").unwrap();
        assert_eq!(f.trigger, Trigger::Waypoint(3));
        assert_eq!(f.describe(), "vehicle-emulator@waypoint:3");
        for bad in [
            "planner@10",
            "route-planner",
            "route-planner@x",
            "route-planner@lap:2",
            "route-planner@-1",
        ] {
            assert!(FaultSpec::parse(FaultKind::Kill, bad).is_err(), "{bad}");
        }
    }
}
