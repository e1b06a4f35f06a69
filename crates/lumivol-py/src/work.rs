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
use lumivol_core::progress::Progress;
use lumivol_engine::EngineError;
use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Mutex};
use std::time::Duration;

/// The work's state as the waiting thread reads it: the cancel flag the engine polls, and the
/// current stage's label, size and units done (written by the worker, read under the GIL).
#[derive(Debug, Default)]
pub struct Shared {
    cancel: AtomicBool,
    done: AtomicU64,
    total: AtomicU64,
    /// The stage's number (counted from 1 by `start`) and its label.
    stage: Mutex<(u64, String)>,
}

impl Progress for Shared {
    fn start(&self, label: &str, total: u64) {
        if let Ok(mut s) = self.stage.lock() {
            s.0 += 1;
            s.1 = label.to_string();
        }
        self.done.store(0, Ordering::Relaxed);
        self.total.store(total, Ordering::Relaxed);
    }
    fn advance(&self, n: u64) {
        self.done.fetch_add(n, Ordering::Relaxed);
    }
    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }
}

/// What was last reported: (stage, done, total).
type Reported = (u64, u64, u64);

impl Shared {
    /// Calls `cb(label, done, total)` when the progress moved since `last`.
    fn report(&self, cb: &Bound<'_, PyAny>, last: &mut Reported) -> PyResult<()> {
        let (stage, label) = match self.stage.lock() {
            Ok(s) => (s.0, s.1.clone()),
            Err(_) => return Ok(()),
        };
        let total = self.total.load(Ordering::Relaxed);
        let done = self.done.load(Ordering::Relaxed).min(total);
        if stage == 0 || (stage, done, total) == *last {
            return Ok(());
        }
        *last = (stage, done, total);
        cb.call1((label, done, total)).map(|_| ())
    }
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
    let shared = Shared::default();
    let mut interrupted: Option<PyErr> = None;
    let mut last: Reported = (0, 0, 0);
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
                    Some(cb) if checked.is_ok() => shared.report(cb, &mut last),
                    _ => Ok(()),
                };
                if let Err(e) = checked.and(reported) {
                    shared.cancel.store(true, Ordering::Relaxed);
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
