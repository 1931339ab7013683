//! The roles' SIGTERM flag survives the SIGCONT that comes with it.
//!
//! The launcher stops a role with SIGCONT then SIGTERM (a stopped role must run to act on
//! it). When both are pending at once the kernel delivers the lower number first, SIGTERM,
//! then SIGCONT. iceoryx2's handler keeps only the last signal, so SIGCONT erased the
//! request and the role ran on for its 500 ms linger (2 runs in 30). Its own process: the
//! flag, once raised, ends every wait of the process.

use nix::sys::signal::{SigSet, Signal, raise};
use shared_types::ipc::{termination_requested, watch_termination};

#[test]
fn a_sigcont_delivered_after_a_sigterm_does_not_erase_the_termination_request() {
    watch_termination().unwrap();
    assert!(!termination_requested());
    let mut pending = SigSet::empty();
    pending.add(Signal::SIGTERM);
    pending.add(Signal::SIGCONT);
    // Thread-directed and blocked: both wait, then arrive together, SIGTERM first.
    pending.thread_block().unwrap();
    raise(Signal::SIGCONT).unwrap();
    raise(Signal::SIGTERM).unwrap();
    pending.thread_unblock().unwrap();
    assert!(termination_requested());
    // Asking again does not consume it (iceoryx2's `termination_requested` did).
    assert!(termination_requested());
}
