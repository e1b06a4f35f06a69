//! Progress reporting and cancellation for long work, without any terminal code.
//!
//! Library code reports through [`Progress`]; the CLI backs it with an indicatif bar, the viewer
//! with its status line, tests with [`NoProgress`]. Work checks [`Progress::cancelled`] between
//! chunks and returns [`crate::CoreError::Cancelled`].

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// A sink for progress; shared between worker threads, so every method takes `&self`.
pub trait Progress: Sync {
    /// Starts a stage of `total` units with a short label.
    fn start(&self, _label: &str, _total: u64) {}
    /// `n` more units are done.
    fn advance(&self, _n: u64) {}
    /// The stage is over.
    fn finish(&self) {}
    /// True once the user asked to stop.
    fn cancelled(&self) -> bool {
        false
    }
}

/// Reports nothing, never cancels.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoProgress;
impl Progress for NoProgress {}

/// Counts units and carries a cancel flag: for tests and for front ends that poll.
#[derive(Debug, Default)]
pub struct Counter {
    /// Units done so far in the current stage.
    pub done: AtomicU64,
    /// Units of the current stage.
    pub total: AtomicU64,
    /// Set to ask the work to stop.
    pub cancel: AtomicBool,
}

impl Progress for Counter {
    fn start(&self, _label: &str, total: u64) {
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

/// A [`Counter`] that also keeps the current stage's label and number, for front ends that
/// show the progress of work running on another thread (the viewer's jobs, the Python
/// package's wait loop): they poll [`Staged::snapshot`] and ask to stop with
/// [`Staged::cancel`].
#[derive(Debug, Default)]
pub struct Staged {
    /// The stage's number (counted from 1 by `start`; 0 before the first) and its label.
    stage: std::sync::Mutex<(u64, String)>,
    counter: Counter,
}

/// What a [`Staged`] progress reads at one moment.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Snapshot {
    /// The stage's number, 0 before the first stage starts (a new stage with the same label
    /// has a new number).
    pub stage: u64,
    /// The stage's label.
    pub label: String,
    /// Units done (at most `total`).
    pub done: u64,
    /// Units of the stage.
    pub total: u64,
}

impl Snapshot {
    /// The stage's fraction done, 0 for a stage of no units.
    pub fn fraction(&self) -> f64 {
        if self.total == 0 {
            0.0
        } else {
            self.done as f64 / self.total as f64
        }
    }
}

impl Progress for Staged {
    fn start(&self, label: &str, total: u64) {
        if let Ok(mut s) = self.stage.lock() {
            s.0 += 1;
            s.1 = label.to_string();
        }
        self.counter.start(label, total);
    }
    fn advance(&self, n: u64) {
        self.counter.advance(n);
    }
    fn cancelled(&self) -> bool {
        self.counter.cancelled()
    }
}

impl Staged {
    /// The stage and its units now.
    pub fn snapshot(&self) -> Snapshot {
        let (stage, label) = self.stage.lock().map(|s| (s.0, s.1.clone())).unwrap_or_default();
        let total = self.counter.total.load(Ordering::Relaxed);
        let done = self.counter.done.load(Ordering::Relaxed).min(total);
        Snapshot { stage, label, done, total }
    }

    /// Asks the work to stop (it does at its next [`Progress::cancelled`] check).
    pub fn cancel(&self) {
        self.counter.cancel.store(true, Ordering::Relaxed);
    }
}
