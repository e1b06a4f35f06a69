//! Rendering the viewer's frames on their own thread, through the engine's renderer.
//!
//! [`RenderWorker`] runs a `lumivol_engine::frames::Frames` (the ray caster the backend policy
//! chose for the volume's [`VolumeContext`]: a hardware GPU under `auto`, else the CPU, whose
//! ray caster shares the context's brick grid with the GLP pass) on a thread of its own, so
//! loading, uploading and rendering never block the window. Requests are coalesced: only the
//! newest frame asked for is rendered. τ and the illumination volume go to the renderer lazily,
//! when it next renders. A frame whose illumination volume the GPU refuses (over its
//! storage-binding limit, say) is drawn by the CPU, under `gpu` too (`Frames::set_fallback`):
//! the viewer keeps showing pictures.
//!
//! A multiresolution frame (a level of detail in the request) first brings the level
//! selection to τ and the budget (`Frames::prepare_lod`). The first frame at a block size
//! builds the blocked volume, seconds for a big volume: on this thread, with its progress
//! readable from the UI ([`RenderWorker::preparing`]) and cancelled when the request that
//! needs it is superseded by one at another block size or a new volume
//! ([`RenderWorker::cancel_preparation`]). A budget change only reselects levels.
//!
//! The image is shown as an egui texture (copied to the CPU and uploaded again each frame):
//! simple and robust; rendering straight into a texture the UI samples (zero copy) is future
//! work.

use crate::job::RunProgress;
use lumivol_core::camera::Camera;
use lumivol_core::multires::{BlockSize, LodParams};
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Image, RenderParams};
use lumivol_core::TransferFunction;
use lumivol_engine::frames::Frames;
use lumivol_engine::{BackendRequest, EngineError, Illum, LodReport, VolumeContext};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// A rendered frame.
#[derive(Debug, Clone)]
pub struct Frame {
    /// The request's id.
    pub id: u64,
    /// The picture.
    pub image: Image,
    /// Milliseconds the renderer took (τ/illumination uploads included).
    pub render_ms: f64,
    /// Which renderer drew it.
    pub renderer: String,
    /// The level of detail it was drawn at and what the selection made of it (`None`: full
    /// resolution).
    pub lod: Option<(LodParams, LodReport)>,
}

/// The viewer's renderer of `ctx`'s volume: `Frames::open` under `request`, the CPU drawing
/// the frames whose illumination the GPU refuses.
pub fn open_frames(ctx: &Arc<VolumeContext>, request: BackendRequest) -> lumivol_engine::Result<Frames> {
    let mut f = Frames::open(ctx, request)?;
    f.set_fallback(true);
    Ok(f)
}

enum Msg {
    Volume(Arc<VolumeContext>, BackendRequest),
    Tf(TransferFunction),
    Illum(Option<Illum>),
    Render(u64, Box<(Camera, RenderParams, Option<LodParams>)>),
}

/// The progress of the multiresolution preparation under way, shared with the UI.
type Preparing = Arc<Mutex<Option<Arc<RunProgress>>>>;

/// What the render thread says.
#[derive(Debug, Clone)]
pub enum WorkerReport {
    /// The renderer of a new volume is ready.
    Ready {
        /// Why the backend policy chose the renderer it chose (`auto`), if it did.
        reason: Option<String>,
    },
    /// A frame (boxed: it carries the image and its level-of-detail report).
    Frame(Box<Frame>),
    /// The request `id` was given up (its preparation cancelled); ask again.
    Cancelled(u64),
    /// Something failed (the message says what).
    Error(String),
}

/// The engine's renderer on its own thread (see the module documentation).
pub struct RenderWorker {
    tx: Option<Sender<Msg>>,
    rx: Receiver<WorkerReport>,
    thread: Option<std::thread::JoinHandle<()>>,
    next_id: u64,
    in_flight: Option<u64>,
    /// The block size the request in flight renders at.
    in_flight_block: Option<BlockSize>,
    preparing: Preparing,
}

impl RenderWorker {
    /// Starts the thread; `wake` is called after every report.
    pub fn new(wake: impl Fn() + Send + 'static) -> RenderWorker {
        let (tx, msg_rx) = mpsc::channel::<Msg>();
        let (out, rx) = mpsc::channel();
        let preparing = Preparing::default();
        let prep = preparing.clone();
        let thread = std::thread::Builder::new()
            .name("lumivol-render".into())
            .spawn(move || render_thread(msg_rx, out, prep, wake))
            .ok();
        RenderWorker {
            tx: Some(tx),
            rx,
            thread,
            next_id: 0,
            in_flight: None,
            in_flight_block: None,
            preparing,
        }
    }

    fn send(&self, m: Msg) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(m);
        }
    }

    /// A new renderer for the volume of `ctx` (opened, and the volume uploaded, on the thread).
    pub fn set_volume(&mut self, ctx: Arc<VolumeContext>, request: BackendRequest) {
        self.cancel_preparation();
        self.send(Msg::Volume(ctx, request));
    }

    /// τ for the next frames.
    pub fn set_transfer_function(&mut self, tf: TransferFunction) {
        self.send(Msg::Tf(tf));
    }

    /// The illumination volume for the next frames.
    pub fn set_illumination(&mut self, illum: Option<Illum>) {
        self.send(Msg::Illum(illum));
    }

    /// Asks for a frame, from the multiresolution volume at `lod` if given; returns its id.
    pub fn request(&mut self, camera: Camera, params: RenderParams, lod: Option<LodParams>) -> u64 {
        self.next_id += 1;
        self.in_flight = Some(self.next_id);
        self.in_flight_block = lod.map(|l| l.block);
        self.send(Msg::Render(self.next_id, Box::new((camera, params, lod))));
        self.next_id
    }

    /// The multiresolution preparation under way (building the blocked volume, selecting
    /// levels): its stage and fraction done.
    pub fn preparing(&self) -> Option<(String, f64)> {
        let p = self.preparing.lock().ok()?.clone()?;
        Some(p.stage())
    }

    /// The block size the request in flight renders at, while one is in flight.
    pub fn in_flight_block(&self) -> Option<BlockSize> {
        self.in_flight.and(self.in_flight_block)
    }

    /// Cancels the multiresolution preparation under way, if any: its request comes back as
    /// [`WorkerReport::Cancelled`]. For a request no longer wanted (another block size, full
    /// resolution, a new volume); a budget change needs none (the build is kept).
    pub fn cancel_preparation(&self) {
        if let Some(p) = self.preparing.lock().ok().and_then(|p| p.clone()) {
            p.cancel();
        }
    }

    /// True while the newest request has not come back.
    pub fn busy(&self) -> bool {
        self.in_flight.is_some()
    }

    /// Reports since the last call (frames older than the newest are dropped).
    pub fn poll(&mut self) -> Vec<WorkerReport> {
        let mut out: Vec<WorkerReport> = Vec::new();
        while let Ok(r) = self.rx.try_recv() {
            if let WorkerReport::Frame(f) = &r {
                if Some(f.id) == self.in_flight {
                    self.in_flight = None;
                }
                out.retain(|x| !matches!(x, WorkerReport::Frame(_)));
            }
            match &r {
                WorkerReport::Error(_) => self.in_flight = None,
                WorkerReport::Cancelled(id) if Some(*id) == self.in_flight => self.in_flight = None,
                _ => {}
            }
            out.push(r);
        }
        out
    }

    /// Waits for the frame `id` (or an error), for tests and benchmarks.
    pub fn wait_frame(&mut self, id: u64, timeout: std::time::Duration) -> lumivol_engine::Result<Frame> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            match self.rx.recv_timeout(std::time::Duration::from_millis(20)) {
                Ok(WorkerReport::Frame(f)) if f.id >= id => {
                    self.in_flight = None;
                    return Ok(*f);
                }
                Ok(WorkerReport::Error(e)) => {
                    self.in_flight = None;
                    return Err(EngineError::Usage(e));
                }
                Ok(WorkerReport::Cancelled(c)) if c >= id => {
                    self.in_flight = None;
                    return Err(EngineError::Usage(format!("frame {id} was cancelled")));
                }
                _ => {}
            }
        }
        Err(EngineError::Usage(format!("frame {id} did not come within {timeout:?}")))
    }
}

impl Drop for RenderWorker {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn render_thread(rx: Receiver<Msg>, out: Sender<WorkerReport>, preparing: Preparing, wake: impl Fn()) {
    let mut frames: Option<Frames> = None;
    let mut tf: Option<TransferFunction> = None;
    while let Ok(first) = rx.recv() {
        // Step 1: apply every message waiting; keep only the newest render request.
        let mut request = None;
        let mut msgs = vec![first];
        msgs.extend(rx.try_iter());
        for m in msgs {
            match m {
                Msg::Volume(ctx, backend) => {
                    // The old renderer (and its GPU memory) goes before the new one is opened.
                    frames = None;
                    match open_frames(&ctx, backend) {
                        Ok(mut f) => {
                            if let Some(t) = &tf {
                                f.set_transfer_function(t);
                            }
                            let _ = out.send(WorkerReport::Ready { reason: f.reason().map(String::from) });
                            frames = Some(f);
                        }
                        Err(e) => {
                            let _ = out.send(WorkerReport::Error(e.to_string()));
                        }
                    }
                }
                Msg::Tf(t) => {
                    if let Some(f) = frames.as_mut() {
                        f.set_transfer_function(&t);
                    }
                    tf = Some(t);
                }
                Msg::Illum(i) => {
                    if let Some(f) = frames.as_mut() {
                        f.set_illumination(i);
                    }
                }
                Msg::Render(id, r) => {
                    let (cam, params, lod) = *r;
                    request = Some((id, cam, params, lod))
                }
            }
        }
        // Step 2: a multiresolution request brings the blocked volume (built once per block
        // size) and the level selection to τ and the budget, with progress the UI shows.
        if let (Some((id, _, _, lod)), Some(f)) = (&request, frames.as_mut()) {
            f.set_lod(*lod);
            if lod.is_some() {
                let progress = Arc::new(RunProgress::default());
                if let Ok(mut p) = preparing.lock() {
                    *p = Some(progress.clone());
                }
                let prepared = f.prepare_lod(progress.as_ref());
                if let Ok(mut p) = preparing.lock() {
                    *p = None;
                }
                match prepared {
                    Ok(_) => {}
                    Err(e) => {
                        let _ = out.send(if e.is_cancelled() {
                            WorkerReport::Cancelled(*id)
                        } else {
                            WorkerReport::Error(e.to_string())
                        });
                        wake();
                        continue;
                    }
                }
            }
        }
        // Step 3: render the newest request.
        if let (Some((id, cam, params, lod)), Some(f)) = (request, frames.as_mut()) {
            let t0 = Instant::now();
            let report = match f.render(&cam, &params, &NoProgress) {
                Ok(image) => WorkerReport::Frame(Box::new(Frame {
                    id,
                    image,
                    render_ms: t0.elapsed().as_secs_f64() * 1e3,
                    renderer: f.name(),
                    lod: lod.zip(f.lod_report()),
                })),
                Err(e) => WorkerReport::Error(e.to_string()),
            };
            let _ = out.send(report);
        }
        wake();
    }
}
