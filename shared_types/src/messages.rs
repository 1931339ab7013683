//! IPC payloads: `#[repr(C)]`, fixed capacity, no pointers, `ZeroCopySend` with a stable
//! `type_name`, so that all three processes agree on the layout of every shared-memory sample.
//!
//! Every field is a plain number or an array of them, so **every bit pattern is a valid
//! value**: a sample written by a buggy or hostile process can be read without undefined
//! behaviour, and [`Message::validate`] then decides whether it is usable (finite numbers,
//! known codes, ids in range, lengths within capacity). Enums travel as `u8` codes.
//!
//! Capacities are in [`crate::limits`]; sizes and alignments are asserted at compile time.

use iceoryx2::prelude::ZeroCopySend;

use crate::error::MessageError;
use crate::limits::*;
use crate::obstacle::ObstacleKind;

/// Marker for payloads whose every bit pattern (all-zero included) is a valid value.
///
/// # Safety
/// Implement only for `#[repr(C)]` types made of integers, floats and arrays or structs of
/// them, with no padding-sensitive invariants (no `bool`, `char`, enums, references).
pub unsafe trait Pod: Copy + ZeroCopySend + core::fmt::Debug + Send + 'static {}

/// Fixed-capacity list: `len` valid items at the front of `items`.
///
/// Unlike `iceoryx2_bb_container::StaticVec` (which trusts its length field), reading never
/// goes out of bounds even if `len` was corrupted by another process: [`FixedVec::as_slice`]
/// clamps, and `validate` reports the over-length.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct FixedVec<T: Copy, const N: usize> {
    len: u32,
    _pad: u32,
    items: [T; N],
}

// SAFETY: repr(C), made only of u32 and an array of ZeroCopySend items; no pointers.
unsafe impl<T: ZeroCopySend + Copy, const N: usize> ZeroCopySend for FixedVec<T, N> {}

impl<T: Copy + Default, const N: usize> Default for FixedVec<T, N> {
    fn default() -> Self {
        FixedVec {
            len: 0,
            _pad: 0,
            items: [T::default(); N],
        }
    }
}

impl<T: Copy + PartialEq, const N: usize> PartialEq for FixedVec<T, N> {
    fn eq(&self, other: &Self) -> bool {
        self.len == other.len && self.as_slice() == other.as_slice()
    }
}

impl<T: Copy, const N: usize> FixedVec<T, N> {
    pub const CAPACITY: usize = N;

    /// The valid items (clamped to capacity, so this never reads out of bounds).
    pub fn as_slice(&self) -> &[T] {
        &self.items[..(self.len as usize).min(N)]
    }
    /// Length as stored (may exceed capacity in a corrupted sample).
    pub fn raw_len(&self) -> usize {
        self.len as usize
    }
    pub fn len(&self) -> usize {
        self.as_slice().len()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn clear(&mut self) {
        self.len = 0;
    }
    pub fn push(&mut self, x: T) -> Result<(), usize> {
        let i = self.len as usize;
        if i >= N {
            return Err(N);
        }
        self.items[i] = x;
        self.len += 1;
        Ok(())
    }
    /// Replace the content; fails (content unchanged) when `src` exceeds the capacity.
    pub fn set(
        &mut self,
        src: &[T],
        message: &'static str,
        field: &'static str,
    ) -> Result<(), MessageError> {
        if src.len() > N {
            return Err(MessageError::OverCapacity {
                message,
                field,
                len: src.len(),
                capacity: N,
            });
        }
        self.items[..src.len()].copy_from_slice(src);
        self.len = src.len() as u32;
        Ok(())
    }
    /// Bytes of this list (from its start) past its valid items: unused capacity, which the
    /// MAC does not cover and a receiver zeroes (empty when `len` is at or over capacity).
    pub fn unused_bytes(&self) -> std::ops::Range<usize> {
        let items = core::mem::offset_of!(Self, items);
        let size = core::mem::size_of::<T>();
        items + self.len() * size..items + N * size
    }
    /// Test hook for rogue-publisher tests: store an arbitrary length.
    pub fn set_raw_len(&mut self, len: u32) {
        self.len = len;
    }
    fn check_len(&self, message: &'static str, field: &'static str) -> Result<(), MessageError> {
        if self.raw_len() > N {
            Err(MessageError::OverCapacity {
                message,
                field,
                len: self.raw_len(),
                capacity: N,
            })
        } else {
            Ok(())
        }
    }
}

/// What a receiver checks ids against: the mission's waypoint count.
#[derive(Debug, Clone, Copy)]
pub struct IdRange {
    pub waypoints: u32,
}

impl Default for IdRange {
    fn default() -> Self {
        IdRange {
            waypoints: MAX_WAYPOINTS as u32,
        }
    }
}

/// Common header of every message.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.Header")]
pub struct Header {
    /// Keyed BLAKE3 over everything after this field, bound to the message type
    /// ([`crate::ipc::RunKey::mac`]). First, so the MAC covers one contiguous range.
    pub mac: [u8; 32],
    /// Per-publisher sequence number, starting at 1 (0 = never set).
    pub seq: u64,
    /// CLOCK_MONOTONIC at publish, in ns (for hop latency).
    pub publish_ns: u64,
    /// Simulation time the content refers to.
    pub sim_time_s: f64,
    /// Hash of the run id, so a sample from another run is recognised.
    pub run_id: u64,
    /// Identifies the publisher (sequence numbers count per publisher; several processes
    /// publish heartbeats, and a restarted one starts again at 1).
    pub publisher_id: u64,
}

/// Common behaviour of all payloads.
pub trait Message: Pod {
    /// Topic name under `auv/<run-id>/`.
    const TOPIC: &'static str;
    /// Message type name for errors and counters.
    const NAME: &'static str;
    fn header(&self) -> &Header;
    fn header_mut(&mut self) -> &mut Header;
    /// Reject anything the receiver cannot safely use.
    fn validate(&self, ids: &IdRange) -> Result<(), MessageError>;
    /// The unused capacity of the message's lists, as byte ranges from its start, ascending
    /// (empty ranges where a list is full or the message has none). Nothing in them is
    /// content: the MAC skips them and a receiver zeroes them in its copy, so a list costs
    /// what it holds, not what it could hold.
    fn unused(&self) -> [std::ops::Range<usize>; 2] {
        [0..0, 0..0]
    }
}

/// `range` (from the start of `list`) as a range from the start of `msg`.
fn within<M, L>(msg: &M, list: &L, range: std::ops::Range<usize>) -> std::ops::Range<usize> {
    let base = (list as *const L as usize) - (msg as *const M as usize);
    base + range.start..base + range.end
}

fn finite(message: &'static str, field: &'static str, x: f64) -> Result<(), MessageError> {
    if x.is_finite() {
        Ok(())
    } else {
        Err(MessageError::NotFinite { message, field })
    }
}

fn finite_all(message: &'static str, field: &'static str, xs: &[f64]) -> Result<(), MessageError> {
    xs.iter().try_for_each(|x| finite(message, field, *x))
}

fn in_range(
    message: &'static str,
    field: &'static str,
    x: f64,
    lo: f64,
    hi: f64,
    range: &'static str,
) -> Result<(), MessageError> {
    finite(message, field, x)?;
    if x < lo || x > hi {
        Err(MessageError::OutOfRange {
            message,
            field,
            value: x,
            range,
        })
    } else {
        Ok(())
    }
}

fn waypoint_id(
    message: &'static str,
    field: &'static str,
    id: u32,
    ids: &IdRange,
) -> Result<(), MessageError> {
    if id == 0 || id > ids.waypoints {
        Err(MessageError::OutOfRange {
            message,
            field,
            value: f64::from(id),
            range: "1..=waypoints",
        })
    } else {
        Ok(())
    }
}

/// A share of tasks as a fleet hands it on: none at version 0, waypoint ids in range.
fn share_ok(
    message: &'static str,
    task_set: u32,
    tasks: &FixedVec<[u32; 2], MAX_TASKS>,
    ids: &IdRange,
) -> Result<(), MessageError> {
    tasks.check_len(message, "tasks")?;
    if task_set == 0 && !tasks.is_empty() {
        return Err(MessageError::Inconsistent {
            message,
            field: "tasks",
            reason: "task_set 0 is the mission's own share: no tasks listed",
        });
    }
    for [a, b] in tasks.as_slice() {
        waypoint_id(message, "tasks", *a, ids)?;
        waypoint_id(message, "tasks", *b, ids)?;
    }
    Ok(())
}

fn status_ok(message: &'static str, status: u32) -> Result<(), MessageError> {
    match MissionStatus::from_code(status) {
        Some(_) => Ok(()),
        None => Err(MessageError::UnknownCode {
            message,
            field: "status",
            code: status,
        }),
    }
}

fn header_ok(message: &'static str, h: &Header) -> Result<(), MessageError> {
    in_range(
        message,
        "header.sim_time_s",
        h.sim_time_s,
        0.0,
        1e9,
        "[0, 1e9]",
    )
}

// ---------------------------------------------------------------------------------------
// VehicleStates

/// One state of the vehicle, at a fixed simulation rate.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.StateSample")]
pub struct StateSample {
    /// Simulation time of this state.
    pub sim_time_s: f64,
    /// η position (x, y, z), z = depth, m.
    pub position: [f64; 3],
    /// η attitude (φ, θ, ψ), rad.
    pub attitude: [f64; 3],
    /// Velocity over ground, m/s.
    pub velocity: [f64; 3],
    /// Cross-track error to the followed path, m.
    pub cross_track_m: f64,
    pub route_version: u32,
    pub edge_index: u32,
    pub from: u32,
    pub to: u32,
    pub path_id: u32,
    /// 1 while following a path, 0 while holding (no path).
    pub following: u32,
}

/// The vehicle's states since the emulator last published, oldest first (emulator →
/// launcher, bridges): one per turn of the emulator — in real time the state of the moment,
/// in lockstep the states of a sonar period at once. One message, one MAC and one hand-over
/// per turn instead of one per state (five per sonar period in lockstep). `header.sim_time_s`
/// is the newest state's time.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.VehicleStates")]
pub struct VehicleStates {
    pub header: Header,
    pub states: FixedVec<StateSample, MAX_STATES_PER_MESSAGE>,
}
unsafe impl Pod for VehicleStates {}

impl Message for VehicleStates {
    const TOPIC: &'static str = "vehicle_state";
    const NAME: &'static str = "VehicleStates";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn unused(&self) -> [std::ops::Range<usize>; 2] {
        [within(self, &self.states, self.states.unused_bytes()), 0..0]
    }
    fn validate(&self, _ids: &IdRange) -> Result<(), MessageError> {
        let n = Self::NAME;
        header_ok(n, &self.header)?;
        self.states.check_len(n, "states")?;
        for s in self.states.as_slice() {
            finite(n, "states.sim_time_s", s.sim_time_s)?;
            finite_all(n, "states.position", &s.position)?;
            finite_all(n, "states.attitude", &s.attitude)?;
            finite_all(n, "states.velocity", &s.velocity)?;
            finite(n, "states.cross_track_m", s.cross_track_m)?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// FleetState, FleetTick

/// Where a vehicle of a fleet was at one moment, and how fast it went.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.FleetFix")]
pub struct FleetFix {
    pub sim_time_s: f64,
    pub position: [f64; 3],
    /// Velocity over ground, m/s.
    pub velocity: [f64; 3],
}

fn fixes_ok(
    n: &'static str,
    field: &'static str,
    fixes: &FixedVec<FleetFix, MAX_FLEET_FIXES>,
) -> Result<(), MessageError> {
    fixes.check_len(n, field)?;
    for f in fixes.as_slice() {
        finite_all(n, field, &f.position)?;
        finite_all(n, field, &f.velocity)?;
    }
    let times = fixes.as_slice().iter().map(|f| f.sim_time_s);
    times_ok(n, field, times, "fixes must be in increasing time")
}

/// Simulation times in [0, 1e9], each later than the one before.
fn times_ok(
    n: &'static str,
    field: &'static str,
    times: impl Iterator<Item = f64>,
    reason: &'static str,
) -> Result<(), MessageError> {
    let mut last = f64::NEG_INFINITY;
    for t in times {
        in_range(n, field, t, 0.0, 1e9, "[0, 1e9]")?;
        if t <= last {
            return Err(MessageError::Inconsistent {
                message: n,
                field,
                reason,
            });
        }
        last = t;
    }
    Ok(())
}

/// A vehicle's report to its fleet (emulator → bridge → the fleet's allocator), at every
/// sonar period and once more when its mission ends: where it was since the last one, where
/// it is on its route, what it has collected. `header.sim_time_s` is the period's end; in
/// lockstep the emulator then waits for the [`FleetTick`] of that time.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.FleetState")]
pub struct FleetState {
    pub header: Header,
    /// [`MissionStatus`] code: a final one leaves the fleet.
    pub status: u32,
    /// 1 once in the water (0: waiting at the start, at the surface, for its launch).
    pub under_way: u32,
    pub edges_done: u32,
    /// The waypoint it is at or last left.
    pub waypoint: u32,
    /// The end of the edge it flies (`waypoint` when it is at one): where a new share of
    /// tasks would start from.
    pub heading_to: u32,
    /// Contact episodes with other vehicles closer than the separation, so far.
    pub collisions_vehicle: u32,
    /// The version of the share of tasks it flies (0: its mission's; see [`FleetTick`]).
    pub task_set: u32,
    /// 1 when `plan` ends where its mission does (it is recovered there), 0 when it flies on.
    pub plan_ends: u32,
    /// 1 once it has lost the fleet's link (real time: no answer to a report for
    /// [`crate::limits::LINK_LOST_S`] of wall time) and dropped its share: only the tasks
    /// the fleet heard it collect are still its own (`task_set` is then its own reduction).
    pub adrift: u32,
    pub _pad: u32,
    /// T_available left = budget − elapsed.
    pub t_available_s: f64,
    pub collected_weight: f64,
    /// Its states since its last report, oldest first (the newest [`MAX_FLEET_FIXES`]).
    pub fixes: FixedVec<FleetFix, MAX_FLEET_FIXES>,
    /// Task edges collected so far, as (lower id, higher id).
    pub collected_tasks: FixedVec<[u32; 2], MAX_TASKS>,
    /// The path it plans to fly from its newest fix on, as timed points (the first its
    /// position at `header.sim_time_s`); empty when it flies no planned path.
    pub plan: FixedVec<PathSample, MAX_FLEET_PLAN>,
}
unsafe impl Pod for FleetState {}

impl Message for FleetState {
    const TOPIC: &'static str = "fleet_state";
    const NAME: &'static str = "FleetState";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn unused(&self) -> [std::ops::Range<usize>; 2] {
        [
            within(self, &self.fixes, self.fixes.unused_bytes()),
            within(
                self,
                &self.collected_tasks,
                self.collected_tasks.unused_bytes(),
            ),
        ]
    }
    fn validate(&self, ids: &IdRange) -> Result<(), MessageError> {
        let n = Self::NAME;
        header_ok(n, &self.header)?;
        status_ok(n, self.status)?;
        flag_ok(n, "under_way", self.under_way)?;
        flag_ok(n, "plan_ends", self.plan_ends)?;
        flag_ok(n, "adrift", self.adrift)?;
        waypoint_id(n, "waypoint", self.waypoint, ids)?;
        waypoint_id(n, "heading_to", self.heading_to, ids)?;
        finite(n, "t_available_s", self.t_available_s)?;
        finite(n, "collected_weight", self.collected_weight)?;
        fixes_ok(n, "fixes", &self.fixes)?;
        if self
            .fixes
            .as_slice()
            .last()
            .is_some_and(|f| f.sim_time_s > self.header.sim_time_s)
        {
            return Err(MessageError::Inconsistent {
                message: n,
                field: "fixes",
                reason: "no fix may be newer than header.sim_time_s",
            });
        }
        self.collected_tasks.check_len(n, "collected_tasks")?;
        for [a, b] in self.collected_tasks.as_slice() {
            waypoint_id(n, "collected_tasks", *a, ids)?;
            waypoint_id(n, "collected_tasks", *b, ids)?;
        }
        plan_ok(n, "plan", &self.plan)
    }
}

/// A 0/1 field.
fn flag_ok(n: &'static str, field: &'static str, v: u32) -> Result<(), MessageError> {
    if v > 1 {
        return Err(MessageError::UnknownCode {
            message: n,
            field,
            code: v,
        });
    }
    Ok(())
}

/// A planned path's points: finite, times strictly increasing, none or at least two.
fn plan_ok(
    n: &'static str,
    field: &'static str,
    plan: &FixedVec<PathSample, MAX_FLEET_PLAN>,
) -> Result<(), MessageError> {
    plan.check_len(n, field)?;
    if plan.len() == 1 {
        return Err(MessageError::Inconsistent {
            message: n,
            field,
            reason: "a plan needs at least two points",
        });
    }
    for s in plan.as_slice() {
        finite_all(n, field, &s.pos)?;
    }
    let times = plan.as_slice().iter().map(|s| s.t);
    times_ok(n, field, times, "times must increase")
}

/// Another vehicle of the fleet as one [`FleetTick`] tells it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.FleetPeer")]
pub struct FleetPeer {
    /// Its number in the fleet (`v3` is 3).
    pub vehicle: u32,
    /// See [`FleetState::plan_ends`].
    pub plan_ends: u32,
    /// Its fixes of the period, oldest first.
    pub fixes: FixedVec<FleetFix, MAX_FLEET_FIXES>,
    /// The path it plans to fly from its newest fix on (see [`FleetState::plan`]).
    pub plan: FixedVec<PathSample, MAX_FLEET_PLAN>,
}

/// What the fleet's allocator tells one vehicle after a sonar period (allocator → that
/// vehicle's bridge → its emulator): the other vehicles under way and where they were in
/// the period. `header.sim_time_s` is the period's end, the time of the [`FleetState`]s it
/// answers; in lockstep it is the barrier the vehicle waits at.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.FleetTick")]
pub struct FleetTick {
    pub header: Header,
    /// The vehicle it is for (its number in the fleet).
    pub vehicle: u32,
    /// The version of its share of tasks: 0 is its mission's, each reallocation (a vehicle
    /// of the fleet lost) a higher one, listed in `tasks`.
    pub task_set: u32,
    /// Its share (`task_set` ≥ 1): the mission's task edges it is to collect, `[from, to]`.
    pub tasks: FixedVec<[u32; 2], MAX_TASKS>,
    /// The nearest others under way, at most [`MAX_FLEET_PEERS`].
    pub peers: FixedVec<FleetPeer, MAX_FLEET_PEERS>,
}
unsafe impl Pod for FleetTick {}

impl Message for FleetTick {
    const TOPIC: &'static str = "fleet_tick";
    const NAME: &'static str = "FleetTick";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn unused(&self) -> [std::ops::Range<usize>; 2] {
        [
            within(self, &self.tasks, self.tasks.unused_bytes()),
            within(self, &self.peers, self.peers.unused_bytes()),
        ]
    }
    fn validate(&self, ids: &IdRange) -> Result<(), MessageError> {
        let n = Self::NAME;
        header_ok(n, &self.header)?;
        share_ok(n, self.task_set, &self.tasks, ids)?;
        self.peers.check_len(n, "peers")?;
        for p in self.peers.as_slice() {
            if p.vehicle == 0
                || p.vehicle as usize > MAX_FLEET_VEHICLES
                || p.vehicle == self.vehicle
            {
                return Err(MessageError::OutOfRange {
                    message: n,
                    field: "peers.vehicle",
                    value: f64::from(p.vehicle),
                    range: "1..=64, not the vehicle itself",
                });
            }
            fixes_ok(n, "peers.fixes", &p.fixes)?;
            plan_ok(n, "peers.plan", &p.plan)?;
            flag_ok(n, "peers.plan_ends", p.plan_ends)?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// MissionProgress

/// Mission status codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MissionStatus {
    Running = 0,
    Succeeded = 1,
    FailedTime = 2,
    FailedCollision = 3,
    Aborted = 4,
    /// A vehicle of a fleet lost where it was (`fleet run --kill-vehicle`).
    Lost = 5,
}

impl MissionStatus {
    pub fn from_code(c: u32) -> Option<MissionStatus> {
        Some(match c {
            0 => MissionStatus::Running,
            1 => MissionStatus::Succeeded,
            2 => MissionStatus::FailedTime,
            3 => MissionStatus::FailedCollision,
            4 => MissionStatus::Aborted,
            5 => MissionStatus::Lost,
            _ => return None,
        })
    }
    pub fn is_final(self) -> bool {
        self != MissionStatus::Running
    }
}

/// Emitted at mission start, at every reached waypoint and at the end (emulator → all).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.MissionProgress")]
pub struct MissionProgress {
    pub header: Header,
    /// [`MissionStatus`] code.
    pub status: u32,
    /// Waypoint the vehicle is at (the one just reached).
    pub current_waypoint: u32,
    /// Waypoint the finished edge started from (0 at mission start).
    pub previous_waypoint: u32,
    /// Route version the finished edge belonged to (0 at mission start).
    pub route_version: u32,
    /// Number of edges completed so far.
    pub edges_done: u32,
    /// Contact episodes so far, of every kind: obstacles, groundings and keep-out entries.
    pub collisions: u32,
    /// 0 at a waypoint; k ≥ 1: the k-th request, on the edge being flown, to re-route from
    /// the vehicle's `position` (that edge can no longer be finished in time).
    pub mid_edge: u32,
    /// Of `collisions`: groundings (the seafloor) ...
    pub collisions_seafloor: u32,
    /// ... and entries into keep-out zones ...
    pub collisions_keep_out: u32,
    /// ... and approaches to another vehicle of a fleet closer than its separation.
    pub collisions_vehicle: u32,
    /// The share of tasks in force (a fleet's vehicle after a reallocation; 0: the
    /// mission's), and its tasks: the route planner plans over these from here on.
    pub task_set: u32,
    pub _pad: u32,
    /// Executed time of the finished edge.
    pub edge_actual_s: f64,
    /// The path planner's T_path for the finished edge (last path flown on it).
    pub edge_t_path_s: f64,
    /// The route planner's T_expected for the finished edge.
    pub edge_t_expected_s: f64,
    /// T_available left = budget − elapsed.
    pub t_available_s: f64,
    pub elapsed_s: f64,
    pub collected_weight: f64,
    /// The vehicle's position (where a mid-edge re-route starts).
    pub position: [f64; 3],
    /// Waypoints visited so far, start first.
    pub visited: FixedVec<u32, MAX_ROUTE_LEN>,
    /// Task edges collected so far, as (lower id, higher id).
    pub collected_tasks: FixedVec<[u32; 2], MAX_TASKS>,
    /// The share `task_set` names (empty at 0). Beyond the two lists the MAC skips: its
    /// unused capacity is signed as zeros (a progress is rare).
    pub tasks: FixedVec<[u32; 2], MAX_TASKS>,
}
unsafe impl Pod for MissionProgress {}

impl MissionProgress {
    pub fn mission_status(&self) -> Option<MissionStatus> {
        MissionStatus::from_code(self.status)
    }
}

impl Message for MissionProgress {
    const TOPIC: &'static str = "mission_progress";
    const NAME: &'static str = "MissionProgress";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn unused(&self) -> [std::ops::Range<usize>; 2] {
        [
            within(self, &self.visited, self.visited.unused_bytes()),
            within(
                self,
                &self.collected_tasks,
                self.collected_tasks.unused_bytes(),
            ),
        ]
    }
    fn validate(&self, ids: &IdRange) -> Result<(), MessageError> {
        let n = Self::NAME;
        header_ok(n, &self.header)?;
        status_ok(n, self.status)?;
        waypoint_id(n, "current_waypoint", self.current_waypoint, ids)?;
        if self.previous_waypoint != 0 {
            waypoint_id(n, "previous_waypoint", self.previous_waypoint, ids)?;
        }
        if u64::from(self.collisions_seafloor)
            + u64::from(self.collisions_keep_out)
            + u64::from(self.collisions_vehicle)
            > u64::from(self.collisions)
        {
            return Err(MessageError::Inconsistent {
                message: n,
                field: "collisions_seafloor",
                reason: "groundings, keep-out entries and vehicle approaches are part of collisions",
            });
        }
        finite(n, "edge_actual_s", self.edge_actual_s)?;
        finite(n, "edge_t_path_s", self.edge_t_path_s)?;
        finite(n, "edge_t_expected_s", self.edge_t_expected_s)?;
        finite(n, "t_available_s", self.t_available_s)?;
        in_range(n, "elapsed_s", self.elapsed_s, 0.0, 1e9, "[0, 1e9]")?;
        finite(n, "collected_weight", self.collected_weight)?;
        finite_all(n, "position", &self.position)?;
        self.visited.check_len(n, "visited")?;
        self.collected_tasks.check_len(n, "collected_tasks")?;
        share_ok(n, self.task_set, &self.tasks, ids)?;
        for w in self.visited.as_slice() {
            waypoint_id(n, "visited", *w, ids)?;
        }
        for [a, b] in self.collected_tasks.as_slice() {
            waypoint_id(n, "collected_tasks", *a, ids)?;
            waypoint_id(n, "collected_tasks", *b, ids)?;
        }
        if self.visited.as_slice().last() != Some(&self.current_waypoint) {
            return Err(MessageError::Inconsistent {
                message: n,
                field: "visited",
                reason: "must end at current_waypoint",
            });
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// Route

/// Why a route was published.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RouteReason {
    /// The first plan of the mission.
    Initial = 0,
    /// Decision at a waypoint: the current route stays valid (same version).
    Continue = 1,
    /// Re-plan: T_path > T_expected on the finished edge (Table 1 B "Replan Flag").
    SlowPath = 2,
    /// Re-plan: the executed edge took longer than planned.
    EdgeOverrun = 3,
    /// Re-plan: the path planner reported the next edge infeasible.
    EdgeInfeasible = 4,
    /// The mission is over; no more edges.
    Finished = 5,
    /// No better route exists: fly the path planner's best effort on the next edge.
    BestEffort = 6,
    /// Re-plan from the vehicle's position on the edge being flown, which can no longer be
    /// finished in time for any route home (not in the paper: it re-plans at waypoints only).
    /// The route's first waypoint is 0, "here" (`Route::start_position`).
    MidEdge = 7,
    /// Re-plan: the fleet handed this vehicle a new share of its tasks (another vehicle was
    /// lost; not in the paper, which flies one vehicle).
    Reassigned = 8,
}

impl RouteReason {
    pub fn from_code(c: u32) -> Option<RouteReason> {
        Some(match c {
            0 => RouteReason::Initial,
            1 => RouteReason::Continue,
            2 => RouteReason::SlowPath,
            3 => RouteReason::EdgeOverrun,
            4 => RouteReason::EdgeInfeasible,
            5 => RouteReason::Finished,
            6 => RouteReason::BestEffort,
            7 => RouteReason::MidEdge,
            8 => RouteReason::Reassigned,
            _ => return None,
        })
    }
    pub fn is_replan(self) -> bool {
        matches!(
            self,
            RouteReason::SlowPath
                | RouteReason::EdgeOverrun
                | RouteReason::EdgeInfeasible
                | RouteReason::MidEdge
                | RouteReason::Reassigned
        )
    }
}

/// The outer layer's plan (route planner → path planner, emulator, launcher).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.Route")]
pub struct Route {
    pub header: Header,
    /// Increases with every (re-)plan; a `Continue` decision repeats the current version.
    pub version: u32,
    /// [`RouteReason`] code.
    pub reason: u32,
    /// `edges_done` of the MissionProgress this decision answers (a logical number that
    /// survives process restarts, unlike the transport sequence number).
    pub decision_for: u32,
    /// 1 for the first decision at that point, 2, 3 … for later ones (after the path planner
    /// reported the next edge infeasible).
    pub decision_seq: u32,
    /// Index in `waypoints` of the waypoint the vehicle is at (0 for a fresh route).
    pub position_index: u32,
    /// Route-planner call number that produced this version (1-based).
    pub call_no: u32,
    /// 1 = pso, 2 = exact.
    pub solver: u32,
    /// 1 when the route passed the five feasibility criteria.
    pub feasible: u32,
    /// Tasks (not yet collected) the route traverses.
    pub task_count: u32,
    /// 1 when the weight is proven the most any route can collect.
    pub proven: u32,
    pub waypoints: FixedVec<u32, MAX_ROUTE_LEN>,
    /// T_expected per edge (len = waypoints − 1).
    pub edge_expected_s: FixedVec<f64, MAX_ROUTE_LEN>,
    pub weight: f64,
    pub t_route_s: f64,
    pub t_available_s: f64,
    pub cost: f64,
    pub cpu_ms: f64,
    /// Where a `MidEdge` route starts (its waypoint 0); zero otherwise.
    pub start_position: [f64; 3],
    /// An upper bound on the weight any route could collect (a relaxation); negative when
    /// the solver computed none.
    pub upper_bound: f64,
}
unsafe impl Pod for Route {}

impl Message for Route {
    const TOPIC: &'static str = "route";
    const NAME: &'static str = "Route";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn unused(&self) -> [std::ops::Range<usize>; 2] {
        [
            within(self, &self.waypoints, self.waypoints.unused_bytes()),
            within(
                self,
                &self.edge_expected_s,
                self.edge_expected_s.unused_bytes(),
            ),
        ]
    }
    fn validate(&self, ids: &IdRange) -> Result<(), MessageError> {
        let n = Self::NAME;
        header_ok(n, &self.header)?;
        if RouteReason::from_code(self.reason).is_none() {
            return Err(MessageError::UnknownCode {
                message: n,
                field: "reason",
                code: self.reason,
            });
        }
        if !(1..=2).contains(&self.solver) {
            return Err(MessageError::UnknownCode {
                message: n,
                field: "solver",
                code: self.solver,
            });
        }
        self.waypoints.check_len(n, "waypoints")?;
        self.edge_expected_s.check_len(n, "edge_expected_s")?;
        for (i, w) in self.waypoints.as_slice().iter().enumerate() {
            // A route made mid-edge starts "here" (0; every later decision on it repeats it).
            if !(i == 0 && *w == 0) {
                waypoint_id(n, "waypoints", *w, ids)?;
            }
        }
        finite_all(n, "start_position", &self.start_position)?;
        finite(n, "upper_bound", self.upper_bound)?;
        if self.proven > 1 {
            return Err(MessageError::UnknownCode {
                message: n,
                field: "proven",
                code: self.proven,
            });
        }
        if self.waypoints.len() < 2 && self.reason != RouteReason::Finished as u32 {
            return Err(MessageError::Inconsistent {
                message: n,
                field: "waypoints",
                reason: "a route needs at least two waypoints",
            });
        }
        if self.edge_expected_s.len() + 1 != self.waypoints.len().max(1) {
            return Err(MessageError::Inconsistent {
                message: n,
                field: "edge_expected_s",
                reason: "needs one entry per route edge",
            });
        }
        for t in self.edge_expected_s.as_slice() {
            in_range(n, "edge_expected_s", *t, 0.0, 1e9, "[0, 1e9]")?;
        }
        finite(n, "weight", self.weight)?;
        finite(n, "t_route_s", self.t_route_s)?;
        finite(n, "t_available_s", self.t_available_s)?;
        finite(n, "cost", self.cost)?;
        finite(n, "cpu_ms", self.cpu_ms)
    }
}

impl Route {
    pub fn route_reason(&self) -> Option<RouteReason> {
        RouteReason::from_code(self.reason)
    }
}

// ---------------------------------------------------------------------------------------
// LocalPath

/// A time-stamped point of a local path.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.PathSample")]
pub struct PathSample {
    /// Absolute simulation time at which the vehicle is planned to be here.
    pub t: f64,
    pub pos: [f64; 3],
}

/// Why a local path was planned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathReason {
    /// The edge's first plan (possibly pipelined ahead of arrival).
    Initial = 0,
    /// Re-plan from the vehicle's position: a snapshot invalidated the active path, or a
    /// hold being flown can be cut short (the obstacle waited for clears sooner).
    ObstacleChange = 1,
}

/// The inner layer's plan for one route edge (path planner → emulator, route planner).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.LocalPath")]
pub struct LocalPath {
    pub header: Header,
    pub route_version: u32,
    /// Index of the edge in the route (0 = first edge).
    pub edge_index: u32,
    pub from: u32,
    pub to: u32,
    /// 0 for the edge's first plan, k for its k-th re-plan.
    pub path_id: u32,
    /// [`PathReason`] code.
    pub reason: u32,
    /// 1 when the optimiser found a collision-free path (violation 0).
    pub feasible: u32,
    /// Path-planner call number (1-based, over the whole mission).
    pub call_no: u32,
    /// `snapshot_no` of the snapshot this plan was made against (0 = a-priori map only).
    pub snapshot_no: u64,
    /// Simulation time at the path's first sample.
    pub depart_time_s: f64,
    /// Planned flight time of this path (eq. 12).
    pub t_path_s: f64,
    /// The route planner's expectation for the edge.
    pub t_expected_s: f64,
    /// Collision violation measure (eq. 13 penalty, 0 = clear).
    pub violation: f64,
    /// Path cost (normalised: T_path / T_straight + penalties).
    pub cost: f64,
    pub cpu_ms: f64,
    /// Seconds spent loitering on a circle through the first sample before the curve
    /// starts (a hold until a moving obstacle has passed, or a helix up or down an edge
    /// steeper than the pitch limit); 0 = none. Included in `t_path_s`; the loiter is part
    /// of `samples`.
    pub hold_s: f64,
    pub control_points: FixedVec<[f64; 3], MAX_CONTROL_POINTS>,
    pub samples: FixedVec<PathSample, MAX_PATH_SAMPLES>,
}
unsafe impl Pod for LocalPath {}

impl Message for LocalPath {
    const TOPIC: &'static str = "local_path";
    const NAME: &'static str = "LocalPath";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn unused(&self) -> [std::ops::Range<usize>; 2] {
        [
            within(
                self,
                &self.control_points,
                self.control_points.unused_bytes(),
            ),
            within(self, &self.samples, self.samples.unused_bytes()),
        ]
    }
    fn validate(&self, ids: &IdRange) -> Result<(), MessageError> {
        let n = Self::NAME;
        header_ok(n, &self.header)?;
        // from = 0: the straight first leg of a mid-edge route, from the vehicle's position.
        if self.from != 0 {
            waypoint_id(n, "from", self.from, ids)?;
        }
        waypoint_id(n, "to", self.to, ids)?;
        if self.reason > 1 {
            return Err(MessageError::UnknownCode {
                message: n,
                field: "reason",
                code: self.reason,
            });
        }
        self.control_points.check_len(n, "control_points")?;
        self.samples.check_len(n, "samples")?;
        for c in self.control_points.as_slice() {
            finite_all(n, "control_points", c)?;
        }
        let mut last_t = f64::NEG_INFINITY;
        for s in self.samples.as_slice() {
            finite(n, "samples.t", s.t)?;
            finite_all(n, "samples.pos", &s.pos)?;
            if s.t < last_t {
                return Err(MessageError::Inconsistent {
                    message: n,
                    field: "samples.t",
                    reason: "sample times must not decrease",
                });
            }
            last_t = s.t;
        }
        if self.samples.len() < 2 {
            return Err(MessageError::Inconsistent {
                message: n,
                field: "samples",
                reason: "a path needs at least two samples",
            });
        }
        in_range(n, "depart_time_s", self.depart_time_s, 0.0, 1e9, "[0, 1e9]")?;
        in_range(n, "t_path_s", self.t_path_s, 0.0, 1e9, "[0, 1e9]")?;
        in_range(
            n,
            "hold_s",
            self.hold_s,
            0.0,
            self.t_path_s,
            "[0, t_path_s]",
        )?;
        finite(n, "t_expected_s", self.t_expected_s)?;
        in_range(n, "violation", self.violation, 0.0, f64::MAX, ">= 0")?;
        finite(n, "cost", self.cost)?;
        finite(n, "cpu_ms", self.cpu_ms)
    }
}

// ---------------------------------------------------------------------------------------
// ObstacleSnapshot

/// Where an obstacle estimate comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObstacleSource {
    /// The a-priori map (scenario), propagated by the drift model.
    Map = 0,
    /// A sonar measurement.
    Sonar = 1,
}

/// One obstacle as the vehicle knows it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.ObstacleObs")]
pub struct ObstacleObs {
    pub id: u32,
    /// [`ObstacleKind`] code.
    pub kind: u32,
    /// [`ObstacleSource`] code.
    pub source: u32,
    pub _pad: u32,
    /// Estimated centre at `observed_at_s`.
    pub position: [f64; 3],
    /// Estimated drift velocity.
    pub velocity: [f64; 3],
    /// Radius to plan against (the bound for uncertain obstacles).
    pub radius: f64,
    /// 1-σ position uncertainty at `observed_at_s`.
    pub sigma_m: f64,
    /// Growth of the position σ per √s of prediction horizon.
    pub sigma_growth: f64,
    pub observed_at_s: f64,
    /// From when until when it is there ([`crate::domain::ALWAYS`], or a stretch of a
    /// vehicle's planned path).
    pub window_s: [f64; 2],
}

impl ObstacleObs {
    pub fn obstacle_kind(&self) -> Option<ObstacleKind> {
        u8::try_from(self.kind)
            .ok()
            .and_then(ObstacleKind::from_code)
    }
}

/// What the vehicle knows about obstacles near its route (emulator → path planner).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.ObstacleSnapshot")]
pub struct ObstacleSnapshot {
    pub header: Header,
    /// Logical snapshot number (1, 2, … over the mission; survives restarts).
    pub snapshot_no: u64,
    /// Route version and edge the vehicle is on when the snapshot was taken.
    pub route_version: u32,
    pub edge_index: u32,
    /// Path id the vehicle is flying on that edge, and when it actually set off on the edge.
    pub path_id: u32,
    pub _pad: u32,
    pub depart_time_s: f64,
    /// Vehicle position when the snapshot was taken.
    pub vehicle_position: [f64; 3],
    pub obstacles: FixedVec<ObstacleObs, MAX_SNAPSHOT_OBSTACLES>,
}
unsafe impl Pod for ObstacleSnapshot {}

impl Message for ObstacleSnapshot {
    const TOPIC: &'static str = "obstacle_snapshot";
    const NAME: &'static str = "ObstacleSnapshot";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn unused(&self) -> [std::ops::Range<usize>; 2] {
        [
            within(self, &self.obstacles, self.obstacles.unused_bytes()),
            0..0,
        ]
    }
    fn validate(&self, _ids: &IdRange) -> Result<(), MessageError> {
        let n = Self::NAME;
        header_ok(n, &self.header)?;
        finite_all(n, "vehicle_position", &self.vehicle_position)?;
        self.obstacles.check_len(n, "obstacles")?;
        for o in self.obstacles.as_slice() {
            if o.obstacle_kind().is_none() {
                return Err(MessageError::UnknownCode {
                    message: n,
                    field: "obstacles.kind",
                    code: o.kind,
                });
            }
            if o.source > 1 {
                return Err(MessageError::UnknownCode {
                    message: n,
                    field: "obstacles.source",
                    code: o.source,
                });
            }
            finite_all(n, "obstacles.position", &o.position)?;
            finite_all(n, "obstacles.velocity", &o.velocity)?;
            in_range(n, "obstacles.radius", o.radius, 0.0, 1e5, "[0, 1e5]")?;
            in_range(n, "obstacles.sigma_m", o.sigma_m, 0.0, 1e5, "[0, 1e5]")?;
            in_range(
                n,
                "obstacles.sigma_growth",
                o.sigma_growth,
                0.0,
                1e3,
                "[0, 1e3]",
            )?;
            finite(n, "obstacles.observed_at_s", o.observed_at_s)?;
            finite_all(n, "obstacles.window_s", &o.window_s)?;
            if o.window_s[0] > o.window_s[1] {
                return Err(MessageError::Inconsistent {
                    message: n,
                    field: "obstacles.window_s",
                    reason: "it must not end before it starts",
                });
            }
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// PathAck

/// The path planner's answer to a snapshot: the active path is still valid, or a
/// replacement (with `path_id`) has been published. In lockstep the emulator waits for it.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.PathAck")]
pub struct PathAck {
    pub header: Header,
    /// `snapshot_no` this answers.
    pub snapshot_no: u64,
    pub route_version: u32,
    pub edge_index: u32,
    /// Path id now in force for the edge.
    pub path_id: u32,
    /// 1 = the active path stayed valid, 0 = replaced.
    pub still_valid: u32,
}
unsafe impl Pod for PathAck {}

impl Message for PathAck {
    const TOPIC: &'static str = "path_ack";
    const NAME: &'static str = "PathAck";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn validate(&self, _ids: &IdRange) -> Result<(), MessageError> {
        header_ok(Self::NAME, &self.header)?;
        if self.still_valid > 1 {
            return Err(MessageError::UnknownCode {
                message: Self::NAME,
                field: "still_valid",
                code: self.still_valid,
            });
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------
// Heartbeat

/// The roles of the stack: the three of the mission, and the zenoh bridges that carry a
/// run's topics off the host (`auv-stack bridge`; one per side of a link).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Role {
    RoutePlanner = 0,
    PathPlanner = 1,
    VehicleEmulator = 2,
    /// The bridge beside the emulator (the vehicle's front-seat computer).
    BridgeFront = 3,
    /// The bridge beside the planners (the payload, back-seat computer).
    BridgeBack = 4,
    /// A shore station's bridge (receives only).
    BridgeShore = 5,
}

impl Role {
    /// The mission's three processes (every run has them).
    pub const MISSION: [Role; 3] = [Role::RoutePlanner, Role::PathPlanner, Role::VehicleEmulator];
    pub const ALL: [Role; 6] = [
        Role::RoutePlanner,
        Role::PathPlanner,
        Role::VehicleEmulator,
        Role::BridgeFront,
        Role::BridgeBack,
        Role::BridgeShore,
    ];
    pub fn from_code(c: u32) -> Option<Role> {
        Role::ALL.get(c as usize).copied()
    }
    /// The role's name: subcommand (mission roles), node and file name.
    pub fn as_str(self) -> &'static str {
        match self {
            Role::RoutePlanner => "route-planner",
            Role::PathPlanner => "path-planner",
            Role::VehicleEmulator => "vehicle-emulator",
            Role::BridgeFront => "bridge-front",
            Role::BridgeBack => "bridge-back",
            Role::BridgeShore => "bridge-shore",
        }
    }
    pub fn parse(s: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.as_str() == s)
    }
    pub fn is_bridge(self) -> bool {
        !Role::MISSION.contains(&self)
    }
}

/// Liveness beacon of each role (all → launcher).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("auv.Heartbeat")]
pub struct Heartbeat {
    pub header: Header,
    /// [`Role`] code.
    pub role: u32,
    pub pid: u32,
    /// Messages this role rejected as invalid so far.
    pub rejected: u64,
}
unsafe impl Pod for Heartbeat {}

impl Message for Heartbeat {
    const TOPIC: &'static str = "heartbeat";
    const NAME: &'static str = "Heartbeat";
    fn header(&self) -> &Header {
        &self.header
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
    fn validate(&self, _ids: &IdRange) -> Result<(), MessageError> {
        header_ok(Self::NAME, &self.header)?;
        if Role::from_code(self.role).is_none() {
            return Err(MessageError::UnknownCode {
                message: Self::NAME,
                field: "role",
                code: self.role,
            });
        }
        Ok(())
    }
}

// Layout guards: a change here changes the wire contract between processes.
const HEADER: usize = 32 + 40;
const _: () = {
    use core::mem::{align_of, size_of};
    assert!(size_of::<Header>() == HEADER);
    assert!(align_of::<Header>() == 8);
    assert!(size_of::<StateSample>() == 11 * 8 + 6 * 4);
    assert!(size_of::<VehicleStates>() == HEADER + 8 + 112 * MAX_STATES_PER_MESSAGE);
    assert!(size_of::<PathSample>() == 32);
    assert!(size_of::<ObstacleObs>() == 16 + 12 * 8);
    assert!(
        size_of::<MissionProgress>()
            == HEADER + 48 + 9 * 8 + (8 + 4 * MAX_ROUTE_LEN) + 2 * (8 + 8 * MAX_TASKS)
    );
    assert!(
        size_of::<Route>()
            == HEADER + 40 + (8 + 4 * MAX_ROUTE_LEN) + (8 + 8 * MAX_ROUTE_LEN) + 9 * 8
    );
    assert!(
        size_of::<LocalPath>()
            == HEADER + 40 + 7 * 8 + (8 + 24 * MAX_CONTROL_POINTS) + (8 + 32 * MAX_PATH_SAMPLES)
    );
    assert!(
        size_of::<ObstacleSnapshot>()
            == HEADER + 8 + 8 + 16 + 24 + 8 + 112 * MAX_SNAPSHOT_OBSTACLES
    );
    assert!(size_of::<PathAck>() == HEADER + 24);
    assert!(size_of::<Heartbeat>() == HEADER + 16);
    assert!(size_of::<FleetFix>() == 7 * 8);
    assert!(
        size_of::<FleetState>()
            == HEADER
                + 40
                + 16
                + (8 + 56 * MAX_FLEET_FIXES)
                + (8 + 8 * MAX_TASKS)
                + (8 + 32 * MAX_FLEET_PLAN)
    );
    assert!(size_of::<FleetPeer>() == 8 + 8 + 56 * MAX_FLEET_FIXES + 8 + 32 * MAX_FLEET_PLAN);
    assert!(
        size_of::<FleetTick>()
            == HEADER + 8 + (8 + 8 * MAX_TASKS) + 8 + size_of::<FleetPeer>() * MAX_FLEET_PEERS
    );
    assert!(align_of::<LocalPath>() == 8 && align_of::<Route>() == 8);
};
