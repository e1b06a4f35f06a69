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
