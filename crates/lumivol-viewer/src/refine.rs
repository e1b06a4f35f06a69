//! Progressive refinement of the LAO volume on a background thread.
//!
//! Hernell, Ljung and Ynnerman 2007 (§4, "incremental update") refine local ambient occlusion
//! a few rays per frame so that a transfer-function change is answered at once and the picture
//! improves frame by frame. The [`Refiner`] drives the engine's LAO pass (a
//! `Box<dyn IllumPass>` from `lumivol_engine::passes::make`, on the backend the policy picks
//! for the viewer's request: the GPU's per-voxel shader on a hardware adapter under `auto`, the
//! CPU's line sweep otherwise, lavapipe included, where the sweep is by far the faster) on its
//! own thread: after a [`Refiner::restart`] it publishes the unoccluded estimate (`I = 1 +
//! I_bias`) at once, then advances the pass in steps sized to a time budget (`n = budget / time
//! of one direction`, at least 1), publishing each estimate `I = I_bias + (1/k)·Σ_{j≤k} I_j`
//! (a valid estimate after every step; after all K the full LAO volume, the same as the pass
//! run in one go). A restart cancels the running pass between directions.

use crate::state::LaoKey;
use lumivol_core::clip::Clip;
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use lumivol_engine::{
    passes, BackendRequest, Device, Illum, IllumParams, IllumPass, PassKind, VolumeContext,
};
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
    pub illum: Illum,
    /// Directions in it, `k`.
    pub done: usize,
    /// Directions in all, `K`.
    pub total: usize,
    /// Milliseconds the refinement has run since its restart.
    pub elapsed_ms: f64,
    /// Where the pass runs.
    pub device: Device,
}

/// What the worker says.
#[derive(Debug, Clone)]
pub enum Report {
    /// A better estimate.
    Update(Update),
    /// Where the backend policy put the pass and why (said once per restart, if it says why).
    Note {
        /// For which key.
        key: LaoKey,
        /// The policy's reason.
        note: String,
    },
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
    /// The clip the pass sees (its hash is in the key).
    clip: Clip,
    ctx: Arc<VolumeContext>,
    lut: Arc<TfLut>,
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
    notes: Vec<String>,
    /// The newest estimate received for `key` (so that a refinement finished before anyone
    /// waited is still seen as finished).
    last: Option<Update>,
}

impl Refiner {
    /// Starts the worker thread; each step adds directions for about `budget`; the pass runs
    /// where the policy puts `request`. `wake` is called after every published estimate (the
    /// app passes `egui::Context::request_repaint`).
    pub fn new(budget: Duration, request: BackendRequest, wake: impl Fn() + Send + 'static) -> Refiner {
        let (tx, job_rx) = mpsc::channel::<Job>();
        let (report_tx, rx) = mpsc::channel::<Report>();
        let thread = std::thread::Builder::new()
            .name("lumivol-lao-refine".into())
            .spawn(move || worker(job_rx, report_tx, budget, request, wake))
            .ok();
        Refiner {
            tx: Some(tx),
            rx,
            thread,
            cancel: None,
            key: None,
            progress: (0, 0),
            failed: None,
            notes: Vec::new(),
            last: None,
        }
    }

    /// Starts refining the LAO volume of `ctx`'s volume clipped by `clip` (whose hash the key
    /// holds) under τ's table `lut` with `key.params`, cancelling the refinement under way.
    pub fn restart(
        &mut self,
        key: LaoKey,
        clip: Clip,
        ctx: Arc<VolumeContext>,
        lut: Arc<TfLut>,
    ) -> lumivol_engine::Result<()> {
        key.params.validate()?;
        if let Some(c) = self.cancel.take() {
            c.store(true, Ordering::Relaxed);
        }
        let cancel = Arc::new(AtomicBool::new(false));
        self.cancel = Some(cancel.clone());
        self.key = Some(key);
        self.progress = (0, key.params.directions);
        self.failed = None;
        self.last = None;
        let sent = self.tx.as_ref().is_some_and(|tx| tx.send(Job { key, clip, ctx, lut, cancel }).is_ok());
        if !sent {
            return Err(lumivol_engine::EngineError::Usage("the LAO refinement thread is gone".into()));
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

    /// Where the current refinement runs, once it published an estimate.
    pub fn device(&self) -> Option<Device> {
        self.last.as_ref().map(|u| u.device)
    }

    /// True while directions remain.
    pub fn is_refining(&self) -> bool {
        self.key.is_some() && self.failed.is_none() && self.progress.0 < self.progress.1
    }

    /// Why the last refinement failed, if it did.
    pub fn failure(&self) -> Option<&str> {
        self.failed.as_deref()
    }

    /// The backend policy's notes received so far (where it put the pass and why); taking
    /// them empties the list.
    pub fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }

    /// Takes one report: true if it was an estimate of the current key, which it keeps.
    fn accept(&mut self, r: Report) -> Option<Update> {
        match r {
            Report::Update(u) if Some(u.key) == self.key => {
                self.progress = (u.done, u.total);
                self.last = Some(u.clone());
                Some(u)
            }
            Report::Failed { key, message } if Some(key) == self.key => {
                self.failed = Some(message);
                None
            }
            Report::Note { key, note } if Some(key) == self.key => {
                self.notes.push(note);
                None
            }
            _ => None,
        }
    }

    /// The newest estimate for the current key published since the last call (older ones and
    /// those of cancelled keys are dropped).
    pub fn poll(&mut self) -> Option<Update> {
        let mut newest = None;
        loop {
            match self.rx.try_recv() {
                Ok(r) => {
                    if let Some(u) = self.accept(r) {
                        newest = Some(u);
                    }
                }
                Err(_) => return newest,
            }
        }
    }

    /// Waits (up to `timeout`) until the current refinement is complete, returning its last
    /// estimate: for tests, benchmarks and `lumivol render --scene` style use.
    pub fn wait_complete(&mut self, timeout: Duration) -> Option<Update> {
        let complete = |u: &Update, key: Option<LaoKey>| u.done == u.total && Some(u.key) == key;
        if let Some(u) = self.last.as_ref().filter(|u| complete(u, self.key)) {
            return Some(u.clone());
        }
        let t0 = Instant::now();
        while t0.elapsed() < timeout && self.failed.is_none() {
            if let Ok(r) = self.rx.recv_timeout(Duration::from_millis(50)) {
                if let Some(u) = self.accept(r).filter(|u| complete(u, self.key)) {
                    return Some(u);
                }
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

/// The refinement under way: its job, the engine's pass, when it started.
struct Current {
    job: Job,
    pass: Box<dyn IllumPass>,
    t0: Instant,
}

/// The worker: one job at a time, the newest one; refinement in budgeted steps.
fn worker(
    jobs: Receiver<Job>,
    out: Sender<Report>,
    budget: Duration,
    request: BackendRequest,
    wake: impl Fn(),
) {
    let mut current: Option<Current> = None;
    let fail = |key: LaoKey, e: &dyn std::fmt::Display| {
        let _ = out.send(Report::Failed { key, message: e.to_string() });
        wake();
    };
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
            // Step 2: the engine's pass where the policy puts it, and the unoccluded estimate
            // published at once.
            current = None;
            let t0 = Instant::now();
            let params = IllumParams { lao: job.key.params, clip: job.clip, ..IllumParams::default() };
            match passes::make(PassKind::Lao, &job.ctx, &job.lut, &params, request) {
                Ok((pass, reason)) => {
                    if let Some(note) = reason {
                        let _ = out.send(Report::Note { key: job.key, note });
                    }
                    let c = Current { job, pass, t0 };
                    match publish(&out, &c) {
                        Ok(()) => {
                            wake();
                            current = Some(c);
                        }
                        Err(e) => fail(c.job.key, &e),
                    }
                }
                Err(e) => fail(job.key, &e),
            }
            continue;
        }
        let Some(c) = current.as_mut() else { continue };
        if c.pass.is_complete() || c.job.cancel.load(Ordering::Relaxed) {
            current = None;
            continue;
        }
        // Step 3: as many directions as fit the budget, from the time of those done.
        let done = c.pass.units().0;
        let per_dir = if done == 0 { budget } else { c.t0.elapsed().div_f64(done as f64) };
        let n = ((budget.as_secs_f64() / per_dir.as_secs_f64().max(1e-6)) as usize).max(1);
        let stepped = c.pass.advance(n, &JobProgress(&c.job.cancel)).and_then(|_| publish(&out, c));
        match stepped {
            Ok(()) => wake(),
            Err(e) if e.is_cancelled() => current = None,
            Err(e) => {
                fail(c.job.key, &e);
                current = None;
            }
        }
    }
}

fn publish(out: &Sender<Report>, c: &Current) -> lumivol_engine::Result<()> {
    let (done, total) = c.pass.units();
    let _ = out.send(Report::Update(Update {
        key: c.job.key,
        illum: c.pass.result()?,
        done,
        total,
        elapsed_ms: c.t0.elapsed().as_secs_f64() * 1e3,
        device: c.pass.device(),
    }));
    Ok(())
}
