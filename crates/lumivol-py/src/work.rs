//! Engine work off the GIL, cancellable with Ctrl-C, with its progress reported to Python.
//!
//! The work runs on a scoped worker thread that never touches Python; the calling thread
//! waits for it with the GIL released, and every 50 ms takes the GIL back for a moment to run
//! the interpreter's signal handlers (`Python::check_signals`) and, when the work's progress
//! moved, to call the caller's progress callback `progress(label, done, total)`. A Ctrl-C
//! there (or a handler or the callback raising) sets the cancel flag the engine's passes and
//! renderers poll through [`Progress::cancelled`]; the work stops at its next check and the
//! exception (`KeyboardInterrupt`) is raised. Other Python threads run meanwhile.

use crate::error;
use lumivol_core::progress::{Progress, Snapshot, Staged};
use lumivol_engine::EngineError;
use pyo3::prelude::*;
use std::sync::mpsc;
use std::time::Duration;

/// Calls `cb(label, done, total)` when the work's progress moved since `last` (a snapshot,
/// whose stage number tells a new stage of the same label from the old one).
fn report(p: &Staged, cb: &Bound<'_, PyAny>, last: &mut Snapshot) -> PyResult<()> {
    let now = p.snapshot();
    if now.stage == 0 || now == *last {
        return Ok(());
    }
    let r = cb.call1((now.label.as_str(), now.done, now.total)).map(|_| ());
    *last = now;
    r
}

/// How often the waiting thread looks at Python's signals and the work's progress.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// Runs `work` on a worker thread with the GIL released; Ctrl-C cancels it, `progress` (a
/// callable, or None) hears of its stages.
pub fn run<T: Send>(
    py: Python<'_>,
    progress: Option<&Bound<'_, PyAny>>,
    work: impl FnOnce(&dyn Progress) -> Result<T, EngineError> + Send,
) -> PyResult<T> {
    let shared = Staged::default();
    let mut interrupted: Option<PyErr> = None;
    let mut last = Snapshot::default();
    let result = std::thread::scope(|s| {
        let (tx, rx) = mpsc::channel();
        let shared = &shared;
        s.spawn(move || {
            // The receiver outlives the worker (it is waited for below), so this cannot fail;
            // if it did, the wait would see the channel closed.
            let _ = tx.send(work(shared));
        });
        let mut rx = rx;
        loop {
            // The receiver is Send, not Sync: it goes into the GIL-free closure and back.
            let (got, back) = py.detach(move || (rx.recv_timeout(SIGNAL_POLL), rx));
            rx = back;
            let timed_out = matches!(got, Err(mpsc::RecvTimeoutError::Timeout));
            if interrupted.is_none() {
                let checked = if timed_out { py.check_signals() } else { Ok(()) };
                let reported = match progress {
                    Some(cb) if checked.is_ok() => report(shared, cb, &mut last),
                    _ => Ok(()),
                };
                if let Err(e) = checked.and(reported) {
                    shared.cancel();
                    interrupted = Some(e);
                }
            }
            match got {
                Ok(r) => return Some(r),
                Err(mpsc::RecvTimeoutError::Disconnected) => return None,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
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
