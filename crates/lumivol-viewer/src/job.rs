//! One computation at a time on a background thread, keyed, cancellable, with progress: the
//! GLP light volume, the DAO preprocessing and its per-τ modulation run on [`Job`]s (the LAO
//! refinement has its own incremental worker, [`crate::refine::Refiner`]).
//!
//! [`Job::start`] cancels the computation under way (through its
//! [`lumivol_core::progress::Progress`], between units of work) and queues the new one; the
//! thread runs only the newest queued. [`Job::poll`] returns the result of the current key once
//! it is there; results of keys started since are dropped.

use lumivol_core::progress::{Progress, Staged};
use lumivol_engine::EngineError;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The work of a job (an engine pass, mostly): runs on the thread with the job's progress and
/// cancellation.
pub type Work<T> = Box<dyn FnOnce(&dyn Progress) -> lumivol_engine::Result<T> + Send>;

/// Progress of one run: core's [`Staged`] (the stage's label beside the units done and the
/// cancel flag), read by the status line as a label and a fraction.
#[derive(Debug, Default)]
pub struct RunProgress(Staged);

impl Progress for RunProgress {
    fn start(&self, label: &str, total: u64) {
        self.0.start(label, total);
    }
    fn advance(&self, n: u64) {
        self.0.advance(n);
    }
    fn cancelled(&self) -> bool {
        self.0.cancelled()
    }
}

impl RunProgress {
    /// The stage's label and its fraction done (0 before the first stage starts).
    pub fn stage(&self) -> (String, f64) {
        let s = self.0.snapshot();
        let f = s.fraction();
        (s.label, f)
    }

    /// Asks the run to stop.
    pub(crate) fn cancel(&self) {
        self.0.cancel();
    }
}

struct Run<K, T> {
    id: u64,
    key: K,
    work: Work<T>,
    progress: Arc<RunProgress>,
}

struct Done<K, T> {
    id: u64,
    key: K,
    result: Result<T, String>,
    ms: f64,
}

/// A finished computation.
#[derive(Debug, Clone)]
pub struct Finished<K, T> {
    /// What it was computed from.
    pub key: K,
    /// The result.
    pub value: Arc<T>,
    /// Milliseconds it took on the thread.
    pub ms: f64,
}

/// A background computation keyed by `K` producing `T` (see the module documentation).
pub struct Job<K, T> {
    tx: Option<Sender<Run<K, T>>>,
    rx: Receiver<Done<K, T>>,
    thread: Option<std::thread::JoinHandle<()>>,
    next_id: u64,
    current: Option<(u64, K, Arc<RunProgress>)>,
    running: bool,
    failed: Option<String>,
    started: u64,
}

impl<K: Clone + PartialEq + Send + 'static, T: Send + Sync + 'static> Job<K, T> {
    /// Starts the thread `name`; `wake` is called after every finished computation.
    pub fn new(name: &str, wake: impl Fn() + Send + 'static) -> Job<K, T> {
        let (tx, runs) = mpsc::channel::<Run<K, T>>();
        let (out, rx) = mpsc::channel::<Done<K, T>>();
        let thread =
            std::thread::Builder::new().name(name.into()).spawn(move || worker(runs, out, wake)).ok();
        Job { tx: Some(tx), rx, thread, next_id: 0, current: None, running: false, failed: None, started: 0 }
    }

    /// Cancels the computation under way and starts `work` for `key`.
    pub fn start(&mut self, key: K, work: Work<T>) -> lumivol_engine::Result<()> {
        if let Some((_, _, p)) = &self.current {
            p.cancel();
        }
        self.next_id += 1;
        let progress = Arc::new(RunProgress::default());
        self.current = Some((self.next_id, key.clone(), progress.clone()));
        self.running = true;
        self.failed = None;
        self.started += 1;
        let run = Run { id: self.next_id, key, work, progress };
        let sent = self.tx.as_ref().map(|tx| tx.send(run).is_ok()).unwrap_or(false);
        if !sent {
            self.running = false;
            return Err(EngineError::Usage("a background thread of the viewer is gone".into()));
        }
        Ok(())
    }

    /// The key of the computation under way or done last.
    pub fn key(&self) -> Option<&K> {
        self.current.as_ref().map(|c| &c.1)
    }

    /// How many computations were started (for tests of what invalidates what).
    pub fn started(&self) -> u64 {
        self.started
    }

    /// True while the current key's computation runs.
    pub fn is_running(&self) -> bool {
        self.running
    }

    /// The current computation's stage and fraction done.
    pub fn progress(&self) -> Option<(String, f64)> {
        self.current.as_ref().filter(|_| self.running).map(|c| c.2.stage())
    }

    /// Why the current key's computation failed, if it did.
    pub fn failure(&self) -> Option<&str> {
        self.failed.as_deref()
    }

    /// The current key's result once it is there (older results are dropped).
    pub fn poll(&mut self) -> Option<Finished<K, T>> {
        let mut newest = None;
        while let Ok(d) = self.rx.try_recv() {
            if let Some(f) = self.accept(d) {
                newest = Some(f);
            }
        }
        newest
    }

    /// Waits up to `timeout` for the current key's result (for tests and benchmarks).
    pub fn wait(&mut self, timeout: Duration) -> Option<Finished<K, T>> {
        let t0 = Instant::now();
        while self.running && t0.elapsed() < timeout {
            if let Ok(d) = self.rx.recv_timeout(Duration::from_millis(20)) {
                if let Some(f) = self.accept(d) {
                    return Some(f);
                }
            }
        }
        None
    }

    fn accept(&mut self, d: Done<K, T>) -> Option<Finished<K, T>> {
        let current = self.current.as_ref().is_some_and(|c| c.0 == d.id);
        if !current {
            return None;
        }
        self.running = false;
        match d.result {
            Ok(v) => Some(Finished { key: d.key, value: Arc::new(v), ms: d.ms }),
            Err(e) => {
                self.failed = Some(e);
                None
            }
        }
    }
}

impl<K, T> Drop for Job<K, T> {
    fn drop(&mut self) {
        if let Some((_, _, p)) = &self.current {
            p.cancel();
        }
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn worker<K, T>(runs: Receiver<Run<K, T>>, out: Sender<Done<K, T>>, wake: impl Fn()) {
    while let Ok(mut run) = runs.recv() {
        // Only the newest queued run; the others were cancelled by their successor.
        while let Ok(newer) = runs.try_recv() {
            run = newer;
        }
        let t0 = Instant::now();
        let result = (run.work)(run.progress.as_ref());
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        let result = match result {
            Ok(v) => Ok(v),
            Err(e) if e.is_cancelled() => continue,
            Err(e) => Err(e.to_string()),
        };
        let _ = out.send(Done { id: run.id, key: run.key, result, ms });
        wake();
    }
}
