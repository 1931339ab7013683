//! Lockstep look-ahead: while the path planner judges a snapshot, the world flies on as if
//! the verdict keeps the path in force, and holds back what it emits meanwhile.
//!
//! In lockstep the world stops at every sonar snapshot until the verdict comes (paper §3.3:
//! the path is re-validated against what the vehicle now knows), and nearly every verdict
//! keeps the path (1730 of the 1731 of the default mission). Flying the next sonar period
//! while the planner judges puts the emulator's work beside the planner's instead of after
//! it. The held outputs are published only once the verdict confirms the guess; any other
//! message — a route, a path, a verdict that replaces the path — puts the world back exactly
//! where it stopped and is applied as without look-ahead. Nothing anyone sees depends on the
//! look-ahead, so the reports stay identical; a process killed during one loses only what
//! nobody has heard of.

use crate::world::{AckIn, Output, World, WorldState, verdict_keeps_path};

/// A look-ahead under way: the world as it stopped, and what it emitted since.
pub struct Lookahead {
    base: WorldState,
    held: Vec<Output>,
    /// The snapshot whose verdict it waits for, and the path in force when it was taken.
    snapshot_no: u64,
    active_path_id: u32,
}

/// What the messages of a turn say about a look-ahead.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// The verdict keeps the path: the held outputs happened.
    Confirmed,
    /// Something else came: back to where the world stopped.
    Refuted,
    /// Nothing that concerns it yet.
    Undecided,
}

impl Lookahead {
    /// Start one if the world waits for a verdict in lockstep: it drives on for up to
    /// `max_steps` steps (to its next stop).
    pub fn start(world: &mut World, max_steps: u64) -> Option<Lookahead> {
        let (snapshot_no, active_path_id) = world.awaited_verdict()?;
        let base = world.st.clone();
        world.drive_on();
        let held = world.advance(max_steps);
        Some(Lookahead {
            base,
            held,
            snapshot_no,
            active_path_id,
        })
    }

    /// Fly on while nothing decided it (the world had stopped at the end of a chunk).
    pub fn extend(&mut self, world: &mut World, max_steps: u64) {
        if world.can_run() {
            self.held.extend(world.advance(max_steps));
        }
    }

    /// The verdict of this turn's messages, `others` being whether any route or path came
    /// with the acknowledgements `acks` (in arrival order). The first verdict on the awaited
    /// snapshot decides, as in [`World::on_ack`]; the others are ignored there too.
    pub fn decide(&self, others: bool, acks: &[AckIn]) -> Decision {
        if others {
            return Decision::Refuted;
        }
        match acks.iter().find(|a| a.snapshot_no == self.snapshot_no) {
            Some(a) if verdict_keeps_path(a, self.active_path_id) => Decision::Confirmed,
            Some(_) => Decision::Refuted,
            None => Decision::Undecided,
        }
    }

    /// Confirmed: what the world emitted meanwhile, to publish now.
    pub fn commit(self) -> Vec<Output> {
        self.held
    }

    /// Refuted: the world back where it stopped.
    pub fn abandon(self, world: &mut World) {
        world.st = self.base;
    }

    /// The world as everyone else knows it.
    pub fn base(&self) -> &WorldState {
        &self.base
    }
}
