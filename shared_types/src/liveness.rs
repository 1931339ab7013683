//! Liveness as progress, not as time: a process-wide counter that a role's loop and every
//! PSO iteration advance, and a flag for "blocked waiting for a message". A role's heartbeat
//! thread ([`crate::node`]) beats only while the counter moves or the loop waits, so a long
//! planning call is not a hang and a stopped or stuck process is.
//!
//! No IPC here: algorithm modules call [`advance`] without knowing who listens.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

static PROGRESS: AtomicU64 = AtomicU64::new(0);
static WAITING: AtomicBool = AtomicBool::new(false);

/// Some work was done (a loop turn, a PSO iteration).
pub fn advance() {
    PROGRESS.fetch_add(1, Ordering::Relaxed);
}

/// The progress counter.
pub fn progress() -> u64 {
    PROGRESS.load(Ordering::Relaxed)
}

/// Whether the main loop is blocked waiting for input (healthy, but not advancing).
pub fn is_waiting() -> bool {
    WAITING.load(Ordering::Relaxed)
}

/// Mark the span of `f` as waiting for input.
pub fn waiting<R>(f: impl FnOnce() -> R) -> R {
    WAITING.store(true, Ordering::Relaxed);
    let r = f();
    WAITING.store(false, Ordering::Relaxed);
    advance();
    r
}
