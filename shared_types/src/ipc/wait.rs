//! Blocking waits on several topics at once (iceoryx2 WaitSet), with a timeout.

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use super::{Ipc, IpcError};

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
