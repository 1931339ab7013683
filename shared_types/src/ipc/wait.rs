//! Blocking waits on several topics at once (iceoryx2 WaitSet), with a timeout. A wait
//! announces itself on every attached topic's [`Sleepers`] word before its last look, so
//! senders notify only while it may be blocked (`super::wake`).
//!
//! SIGINT and SIGTERM are kept in a flag of our own ([`watch_termination`]), not in
//! iceoryx2's signal handler: that one remembers only the last signal, so a SIGCONT delivered
//! after a SIGTERM (the launcher sends both to stop a role, and a process that is not running
//! takes pending signals lowest number first) erased the request and the role ran on.

use std::cell::RefCell;
use std::sync::atomic::{AtomicBool, Ordering, fence};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use super::wake::{Sleepers, Wake};
use super::{Ipc, IpcError};

/// What a [`Waiter`] blocks on: a topic's event listener, its sleepers' words, and which of
/// them this wait counts in.
#[derive(Clone, Copy)]
pub struct WakeSource<'a> {
    pub(crate) listener: &'a Listener<Ipc>,
    pub(crate) sleepers: &'a Sleepers,
    pub(crate) wake: Wake,
}

/// How long [`Waiter::wait_hybrid`] polls before it blocks.
pub const HYBRID_SPIN: Duration = Duration::from_micros(50);
/// Of that, how long it spins without giving the core away.
const PURE_SPIN: Duration = Duration::from_micros(5);

/// Look at `ready` until it holds (true) or `until` passes (false): for [`PURE_SPIN`] in a
/// tight loop (a handshake's answer usually comes within a microsecond or two), then yielding
/// the core between looks — on two cores with three busy processes, a poller that only
/// spins keeps the process it waits for (or the launcher) off a core.
pub(crate) fn poll(until: Instant, mut ready: impl FnMut() -> bool) -> bool {
    let yield_from = Instant::now() + PURE_SPIN;
    loop {
        if ready() {
            return true;
        }
        let now = Instant::now();
        if now >= until {
            return false;
        }
        if now < yield_from {
            std::hint::spin_loop();
        } else {
            std::thread::yield_now();
        }
    }
}

static TERMINATION: OnceLock<Result<Arc<AtomicBool>, String>> = OnceLock::new();

/// From now on, remember a SIGINT or SIGTERM of this process until it is asked
/// ([`termination_requested`]); the signal also interrupts a blocked wait. Idempotent.
pub fn watch_termination() -> Result<(), IpcError> {
    TERMINATION
        .get_or_init(|| {
            let flag = Arc::new(AtomicBool::new(false));
            for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
                signal_hook::flag::register(sig, Arc::clone(&flag))
                    .map_err(|e| format!("cannot install the handler of signal {sig}: {e}"))?;
            }
            Ok(flag)
        })
        .as_ref()
        .map(|_| ())
        .map_err(|e| IpcError::Wait(e.clone()))
}

/// Whether SIGINT or SIGTERM came since [`watch_termination`].
pub fn termination_requested() -> bool {
    matches!(TERMINATION.get(), Some(Ok(flag)) if flag.load(Ordering::Relaxed))
}

/// Why a wait returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitOutcome {
    /// At least one attached topic has news (or the timeout passed): drain the subscribers.
    Ready,
    /// SIGINT or SIGTERM: shut down.
    Terminate,
}

/// A WaitSet over the listeners of a process's subscribers.
pub struct Waiter<'a> {
    waitset: WaitSet<Ipc>,
    signals: bool,
    sources: RefCell<Vec<WakeSource<'a>>>,
}

impl<'a> Waiter<'a> {
    /// `signals`: report SIGINT/SIGTERM as [`WaitOutcome::Terminate`] (else a signal only
    /// ends a blocked wait early, e.g. SIGCHLD in the launcher).
    pub fn new(signals: bool) -> Result<Waiter<'a>, IpcError> {
        if signals {
            watch_termination()?;
        }
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Ipc>()
            .map_err(|e| IpcError::Wait(format!("create WaitSet: {e:?}")))?;
        Ok(Waiter {
            waitset,
            signals,
            sources: RefCell::new(Vec::new()),
        })
    }

    /// Attach topics; keep the returned guards alive as long as you wait.
    pub fn attach<'w>(
        &'w self,
        sources: &[WakeSource<'a>],
    ) -> Result<Vec<WaitSetGuard<'w, 'a, Ipc>>, IpcError> {
        self.sources.borrow_mut().extend_from_slice(sources);
        sources
            .iter()
            .map(|s| {
                self.waitset
                    .attach_notification(s.listener)
                    .map_err(|e| IpcError::Wait(format!("attach: {e:?}")))
            })
            .collect()
    }

    /// The stack's default wait: poll `ready` (e.g. "a subscriber has samples") for up to
    /// [`HYBRID_SPIN`], then block like [`Waiter::wait`]. In a burst of messages (a lockstep
    /// handshake) the answer usually comes within the spin and costs no wake-up and no
    /// system call on either side; when traffic is sparse the spin costs at most 50 µs of
    /// CPU per wait. `bench ipc` measures both strategies.
    pub fn wait_hybrid(
        &self,
        timeout: Duration,
        ready: impl Fn() -> bool,
    ) -> Result<WaitOutcome, IpcError> {
        if self.terminated() {
            return Ok(WaitOutcome::Terminate);
        }
        if poll(Instant::now() + HYBRID_SPIN.min(timeout), &ready) {
            return Ok(WaitOutcome::Ready);
        }
        self.wait(timeout, ready)
    }

    /// Block until an attached topic has news (`ready`: "a subscriber has samples") or
    /// `timeout` passes. The wait announces itself to the senders, then looks at `ready`
    /// once more and blocks only if it is still false; afterwards it retracts and consumes
    /// the notifications that came meanwhile (one that comes later only ends the next wait
    /// early).
    pub fn wait(
        &self,
        timeout: Duration,
        ready: impl Fn() -> bool,
    ) -> Result<WaitOutcome, IpcError> {
        let sources = self.sources.borrow();
        for s in sources.iter() {
            s.sleepers.announce(s.wake);
        }
        fence(Ordering::SeqCst);
        let outcome = if self.terminated() {
            Ok(WaitOutcome::Terminate)
        } else if ready() {
            Ok(WaitOutcome::Ready)
        } else {
            self.block(timeout)
        };
        for s in sources.iter() {
            s.sleepers.retract(s.wake);
            let _ = s.listener.try_wait(|_| {});
        }
        outcome
    }

    /// A termination request this wait must report.
    fn terminated(&self) -> bool {
        self.signals && termination_requested()
    }

    /// A signal that comes between the last look at the flag and the block is seen when the
    /// block ends: at the latest after `timeout` (a role's wait slice).
    fn block(&self, timeout: Duration) -> Result<WaitOutcome, IpcError> {
        match self
            .waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)
        {
            Ok(_) if self.terminated() => Ok(WaitOutcome::Terminate),
            Ok(_) => Ok(WaitOutcome::Ready),
            Err(e) => Err(IpcError::Wait(format!("{e:?}"))),
        }
    }
}
