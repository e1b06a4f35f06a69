//! Progressive refinement of the LAO volume on a background thread.
//!
//! Hernell, Ljung and Ynnerman 2007 (§4, "incremental update") refine local ambient occlusion
//! a few rays per frame so that a transfer-function change is answered at once and the picture
//! improves frame by frame. The [`Refiner`] runs `lumivol_cpu::illum::lao::LaoPass` on its
//! own thread: after a [`Refiner::restart`] it publishes the unoccluded estimate (`I = 1 +
//! I_bias`) at once, then adds directions in steps sized to a time budget (`n = budget / time
//! of one direction`, at least 1), publishing each estimate `I = I_bias + (1/k)·Σ_{j≤k} I_j`
//! (a valid estimate after every step; after all K the full LAO volume, the same as
//! `lumivol_cpu::illum::lao::compute`). A restart cancels the running pass between directions.

use crate::state::LaoKey;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use lumivol_core::{CoreError, TransferFunction, Volume};
use lumivol_cpu::illum::lao::LaoPass;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// One published estimate.
#[derive(Debug, Clone)]
pub struct Update {
    /// What it was computed from.
    pub key: LaoKey,
    /// The estimate over the data's world box.
    pub illum: Arc<IllumVolume>,
    /// Directions in it, `k`.
    pub done: usize,
    /// Directions in all, `K`.
    pub total: usize,
    /// Milliseconds the refinement has run since its restart.
    pub elapsed_ms: f64,
}

/// What the worker says.
#[derive(Debug, Clone)]
pub enum Report {
    /// A better estimate.
    Update(Update),
    /// The pass could not run (bad parameters, a volume too small…).
    Failed {
        /// For which key.
        key: LaoKey,
        /// Why.
        message: String,
    },
}

struct Job {
    key: LaoKey,
    volume: Arc<Volume>,
    lut: TfLut,
    cancel: Arc<AtomicBool>,
}

/// Cancellation of one job.
struct JobProgress<'a>(&'a AtomicBool);
impl Progress for JobProgress<'_> {
    fn cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// The background LAO refinement (see the module documentation).
pub struct Refiner {
    tx: Option<Sender<Job>>,
    rx: Receiver<Report>,
    thread: Option<std::thread::JoinHandle<()>>,
    cancel: Option<Arc<AtomicBool>>,
    key: Option<LaoKey>,
    progress: (usize, usize),
    failed: Option<String>,
    /// The newest estimate received for `key` (so that a refinement finished before anyone
    /// waited is still seen as finished).
    last: Option<Update>,
}

impl Refiner {
    /// Starts the worker thread; each step adds directions for about `budget`. `wake` is
    /// called after every published estimate (the app passes `egui::Context::request_repaint`).
    pub fn new(budget: Duration, wake: impl Fn() + Send + 'static) -> Refiner {
        let (tx, job_rx) = mpsc::channel::<Job>();
        let (report_tx, rx) = mpsc::channel::<Report>();
        let thread = std::thread::Builder::new()
            .name("lumivol-lao-refine".into())
            .spawn(move || worker(job_rx, report_tx, budget, wake))
            .ok();
        Refiner {
            tx: Some(tx),
            rx,
            thread,
            cancel: None,
            key: None,
            progress: (0, 0),
            failed: None,
            last: None,
        }
    }

    /// Starts refining the LAO volume of `volume` under `tf` with `key.params`, cancelling the
    /// refinement under way. τ is baked as the renderers bake it ([`TfLut::for_volume`]).
    pub fn restart(
        &mut self,
        key: LaoKey,
        volume: Arc<Volume>,
        tf: &TransferFunction,
    ) -> lumivol_core::Result<()> {
        key.params.validate()?;
        let lut = TfLut::for_volume(tf, &volume)?;
        if let Some(c) = self.cancel.take() {
            c.store(true, Ordering::Relaxed);
        }
        let cancel = Arc::new(AtomicBool::new(false));
        self.cancel = Some(cancel.clone());
        self.key = Some(key);
        self.progress = (0, key.params.directions);
        self.failed = None;
        self.last = None;
        let sent =
            self.tx.as_ref().map(|tx| tx.send(Job { key, volume, lut, cancel }).is_ok()).unwrap_or(false);
        if !sent {
            return Err(CoreError::InvalidParameter("the LAO refinement thread is gone".into()));
        }
        Ok(())
    }

    /// The key of the refinement under way or done.
    pub fn key(&self) -> Option<LaoKey> {
        self.key
    }

    /// Directions done and in all, of the last published estimate.
    pub fn progress(&self) -> (usize, usize) {
        self.progress
    }

    /// True while directions remain.
    pub fn is_refining(&self) -> bool {
        self.key.is_some() && self.failed.is_none() && self.progress.0 < self.progress.1
    }

    /// Why the last refinement failed, if it did.
    pub fn failure(&self) -> Option<&str> {
        self.failed.as_deref()
    }

    /// The newest estimate for the current key published since the last call (older ones and
    /// those of cancelled keys are dropped).
    pub fn poll(&mut self) -> Option<Update> {
        let mut newest = None;
        loop {
            match self.rx.try_recv() {
                Ok(Report::Update(u)) if Some(u.key) == self.key => {
                    self.progress = (u.done, u.total);
                    self.last = Some(u.clone());
                    newest = Some(u);
                }
                Ok(Report::Failed { key, message }) if Some(key) == self.key => self.failed = Some(message),
                Ok(_) => {}
                Err(_) => return newest,
            }
        }
    }

    /// Waits (up to `timeout`) until the current refinement is complete, returning its last
    /// estimate: for tests, benchmarks and `lumivol render --scene` style use.
    pub fn wait_complete(&mut self, timeout: Duration) -> Option<Update> {
        if let Some(u) = self.last.as_ref().filter(|u| u.done == u.total && Some(u.key) == self.key) {
            return Some(u.clone());
        }
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            match self.rx.recv_timeout(Duration::from_millis(50)) {
                Ok(Report::Update(u)) if Some(u.key) == self.key => {
                    self.progress = (u.done, u.total);
                    self.last = Some(u.clone());
                    if u.done == u.total {
                        return Some(u);
                    }
                }
                Ok(Report::Failed { key, message }) if Some(key) == self.key => {
                    self.failed = Some(message);
                    return None;
                }
                _ => {}
            }
        }
        None
    }
}

impl Drop for Refiner {
    fn drop(&mut self) {
        if let Some(c) = self.cancel.take() {
            c.store(true, Ordering::Relaxed);
        }
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The worker: one job at a time, the newest one; refinement in budgeted steps.
fn worker(jobs: Receiver<Job>, out: Sender<Report>, budget: Duration, wake: impl Fn()) {
    let mut current: Option<(Job, LaoPass, Instant)> = None;
    loop {
        // Step 1: take the newest job (block only when there is nothing to refine).
        let next = if current.is_some() {
            match jobs.try_recv() {
                Ok(j) => Some(j),
                Err(TryRecvError::Empty) => None,
                Err(TryRecvError::Disconnected) => return,
            }
        } else {
            match jobs.recv() {
                Ok(j) => Some(j),
                Err(_) => return,
            }
        };
        if let Some(mut job) = next {
            while let Ok(newer) = jobs.try_recv() {
                job = newer;
            }
            // Step 2: a new pass, and the unoccluded estimate published at once.
            let t0 = Instant::now();
            match LaoPass::new(job.volume.clone(), &job.lut, job.key.params) {
                Ok(pass) => {
                    publish(&out, &job, &pass, t0);
                    wake();
                    current = Some((job, pass, t0));
                }
                Err(e) => {
                    let _ = out.send(Report::Failed { key: job.key, message: e.to_string() });
                    wake();
                    current = None;
                }
            }
            continue;
        }
        let Some((job, pass, t0)) = current.as_mut() else { continue };
        if pass.is_complete() || job.cancel.load(Ordering::Relaxed) {
            current = None;
            continue;
        }
        // Step 3: as many directions as fit the budget, from the time of the last one.
        let per_dir = if pass.directions_done() == 0 {
            budget
        } else {
            t0.elapsed().div_f64(pass.directions_done() as f64)
        };
        let n = ((budget.as_secs_f64() / per_dir.as_secs_f64().max(1e-6)) as usize).max(1);
        match pass.add_directions(n, &JobProgress(&job.cancel)) {
            Ok(_) => {
                publish(&out, job, pass, *t0);
                wake();
            }
            Err(CoreError::Cancelled) => current = None,
            Err(e) => {
                let _ = out.send(Report::Failed { key: job.key, message: e.to_string() });
                wake();
                current = None;
            }
        }
    }
}

fn publish(out: &Sender<Report>, job: &Job, pass: &LaoPass, t0: Instant) {
    let _ = out.send(Report::Update(Update {
        key: job.key,
        illum: Arc::new(pass.volume()),
        done: pass.directions_done(),
        total: pass.params().directions,
        elapsed_ms: t0.elapsed().as_secs_f64() * 1e3,
    }));
}
