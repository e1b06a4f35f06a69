//! Engine work off the GIL, cancellable with Ctrl-C.
//!
//! The work runs on a scoped worker thread that never touches Python; the calling thread
//! waits for it with the GIL released, and every 50 ms takes the GIL back for a moment to run
//! the interpreter's signal handlers (`Python::check_signals`). A Ctrl-C there (or any handler
//! raising) sets the cancel flag the engine's passes and renderers poll through
//! [`Progress::cancelled`]; the work stops at its next check and the handler's exception
//! (`KeyboardInterrupt`) is raised. Other Python threads run meanwhile.

use crate::error;
use lumivol_core::progress::Progress;
use lumivol_engine::EngineError;
use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::time::Duration;

/// The cancel flag the engine polls.
#[derive(Debug, Default)]
pub struct Cancel(AtomicBool);

impl Progress for Cancel {
    fn cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// How often the waiting thread looks at Python's signals.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// Runs `work` on a worker thread with the GIL released; Ctrl-C cancels it.
pub fn run<T: Send>(
    py: Python<'_>,
    work: impl FnOnce(&dyn Progress) -> Result<T, EngineError> + Send,
) -> PyResult<T> {
    let cancel = Cancel::default();
    let mut interrupted: Option<PyErr> = None;
    let result = std::thread::scope(|s| {
        let (tx, rx) = mpsc::channel();
        let cancel = &cancel;
        s.spawn(move || {
            // The receiver outlives the worker (it is waited for below), so this cannot fail;
            // if it did, the wait would see the channel closed.
            let _ = tx.send(work(cancel));
        });
        let mut rx = rx;
        loop {
            // The receiver is Send, not Sync: it goes into the GIL-free closure and back.
            let (got, back) = py.detach(move || (rx.recv_timeout(SIGNAL_POLL), rx));
            rx = back;
            match got {
                Ok(r) => return Some(r),
                Err(mpsc::RecvTimeoutError::Disconnected) => return None,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    if interrupted.is_none() {
                        if let Err(e) = py.check_signals() {
                            cancel.0.store(true, Ordering::Relaxed);
                            interrupted = Some(e);
                        }
                    }
                }
            }
        }
    });
    match (result, interrupted) {
        (_, Some(e)) => Err(e),
        (Some(r), None) => r.map_err(error::engine),
        (None, None) => {
            Err(pyo3::exceptions::PyRuntimeError::new_err("the render thread stopped without a result"))
        }
    }
}
