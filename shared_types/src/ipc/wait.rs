//! Blocking waits on several topics at once (iceoryx2 WaitSet), with a timeout.

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use super::{Ipc, IpcError};

/// How long [`Waiter::wait_hybrid`] polls before it blocks.
pub const HYBRID_SPIN: Duration = Duration::from_micros(50);

/// Why a wait returned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitOutcome {
    /// At least one attached topic has news (or the timeout passed): drain the subscribers.
    Ready,
    /// SIGINT or SIGTERM: shut down.
    Terminate,
}

/// A WaitSet over the listeners of a process's subscribers.
pub struct Waiter {
    waitset: WaitSet<Ipc>,
    signals: bool,
}

impl Waiter {
    /// `signals`: let the WaitSet report SIGINT/SIGTERM as [`WaitOutcome::Terminate`].
    pub fn new(signals: bool) -> Result<Waiter, IpcError> {
        let waitset = WaitSetBuilder::new()
            .signal_handling_mode(if signals {
                SignalHandlingMode::HandleTerminationRequests
            } else {
                SignalHandlingMode::Disabled
            })
            .create::<Ipc>()
            .map_err(|e| IpcError::Wait(format!("create WaitSet: {e:?}")))?;
        Ok(Waiter { waitset, signals })
    }

    /// Attach listeners; keep the returned guards alive as long as you wait.
    pub fn attach<'w, 'a>(
        &'w self,
        listeners: &[&'a Listener<Ipc>],
    ) -> Result<Vec<WaitSetGuard<'w, 'a, Ipc>>, IpcError> {
        listeners
            .iter()
            .map(|l| {
                self.waitset
                    .attach_notification(*l)
                    .map_err(|e| IpcError::Wait(format!("attach: {e:?}")))
            })
            .collect()
    }

    /// The stack's default wait: poll `ready` (e.g. "a subscriber has samples") for up to
    /// [`HYBRID_SPIN`], then block like [`Waiter::wait`]. In a burst of messages (a lockstep
    /// handshake) the answer usually comes within the spin and costs no wake-up (a few µs
    /// instead of tens); when traffic is sparse the spin costs at most 50 µs of CPU per wait.
    /// `bench ipc` measures both strategies.
    pub fn wait_hybrid(
        &self,
        timeout: Duration,
        ready: impl Fn() -> bool,
    ) -> Result<WaitOutcome, IpcError> {
        let until = std::time::Instant::now() + HYBRID_SPIN.min(timeout);
        while std::time::Instant::now() < until {
            if ready() {
                return Ok(WaitOutcome::Ready);
            }
            std::hint::spin_loop();
        }
        self.wait(timeout)
    }

    /// Block until an attached listener fires or `timeout` passes.
    pub fn wait(&self, timeout: Duration) -> Result<WaitOutcome, IpcError> {
        match self
            .waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, timeout)
        {
            Ok(WaitSetRunResult::TerminationRequest) => Ok(WaitOutcome::Terminate),
            // Without iceoryx2's signal handling an interrupted wait is just a wake-up (e.g.
            // SIGCHLD in the launcher), not a request to stop.
            Ok(WaitSetRunResult::Interrupt) if self.signals => Ok(WaitOutcome::Terminate),
            Ok(_) => Ok(WaitOutcome::Ready),
            Err(e) => Err(IpcError::Wait(format!("{e:?}"))),
        }
    }
}
