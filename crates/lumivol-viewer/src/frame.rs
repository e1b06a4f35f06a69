//! Rendering the viewer's frames through `lumivol_core::render::Renderer`.
//!
//! [`FrameRenderer`] holds the renderers of one volume: `lumivol_gpu::GpuRenderer` when wgpu
//! finds a hardware adapter (or, with [`BackendChoice::Gpu`], any adapter, lavapipe too), else
//! `lumivol_cpu::CpuRenderer`. On a software adapter the CPU path is the faster one (on the
//! 2-core machine lavapipe took 4.2 s for an 800×600 Phong frame of a 128³ volume, the CPU
//! 0.3 s), so `Auto` leaves lavapipe out, as `lumivol render --backend auto` does. A frame
//! whose shading samples an illumination volume goes to the GPU only if it accepts one
//! (`set_illumination`); otherwise the CPU renders it. Each renderer gets τ and the
//! illumination lazily, when it next renders. [`RenderWorker`] runs a `FrameRenderer` on its
//! own thread, so loading, uploading and rendering never block the window; requests are
//! coalesced (only the newest frame is rendered).
//!
//! The image is shown as an egui texture (copied to the CPU and uploaded again each frame):
//! simple and robust; rendering straight into a texture the UI samples (zero copy) is future
//! work.

use lumivol_core::camera::Camera;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Image, RenderParams, Renderer};
use lumivol_core::{Result, TransferFunction, Volume};
use lumivol_cpu::CpuRenderer;
use lumivol_gpu::GpuRenderer;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::Arc;
use std::time::Instant;

/// Which renderer the viewer uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendChoice {
    /// The GPU when wgpu finds a hardware adapter, else the CPU.
    #[default]
    Auto,
    /// The CPU reference path only.
    Cpu,
    /// The GPU on any adapter wgpu finds, a software one too (an error without any); a frame
    /// the GPU refuses (an illumination volume over its storage limit) goes to the CPU.
    Gpu,
}

/// One renderer with what it was last given.
struct Slot<R> {
    r: R,
    tf_gen: u64,
    illum_gen: u64,
}

/// The renderers of one volume (see the module documentation).
pub struct FrameRenderer {
    volume: Arc<Volume>,
    gpu: Option<Slot<Box<GpuRenderer>>>,
    gpu_error: Option<String>,
    gpu_takes_illum: bool,
    cpu: Option<Slot<CpuRenderer>>,
    tf: Option<TransferFunction>,
    tf_gen: u64,
    illum: Option<Arc<IllumVolume>>,
    illum_gen: u64,
}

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
}

impl FrameRenderer {
    /// Prepares the renderers of `volume`: with `Auto` (a hardware adapter) or `Gpu` (any) a
    /// GPU renderer is opened now, uploading the volume; `Gpu` fails without an adapter.
    pub fn new(volume: Arc<Volume>, choice: BackendChoice) -> Result<FrameRenderer> {
        let mut f = FrameRenderer {
            volume,
            gpu: None,
            gpu_error: None,
            gpu_takes_illum: true,
            cpu: None,
            tf: None,
            tf_gen: 0,
            illum: None,
            illum_gen: 0,
        };
        if choice == BackendChoice::Auto {
            // Ask which adapter wgpu would take before uploading anything to it.
            match lumivol_gpu::probe() {
                Ok((info, true)) => {
                    f.gpu_error = Some(format!(
                        "the only GPU adapter is a software one ({info}); --backend gpu takes it"
                    ))
                }
                Ok(_) => {}
                Err(e) => f.gpu_error = Some(e.to_string()),
            }
        }
        if choice != BackendChoice::Cpu && f.gpu_error.is_none() {
            match GpuRenderer::new(f.volume.clone()) {
                Ok(g) => f.gpu = Some(Slot { r: Box::new(g), tf_gen: 0, illum_gen: 0 }),
                Err(e) if choice == BackendChoice::Gpu => return Err(e.into()),
                Err(e) => f.gpu_error = Some(e.to_string()),
            }
        }
        Ok(f)
    }

    /// Why the GPU is not used, if it is not.
    pub fn gpu_error(&self) -> Option<&str> {
        self.gpu_error.as_deref()
    }

    /// Sets τ for the next frames.
    pub fn set_transfer_function(&mut self, tf: TransferFunction) {
        self.tf = Some(tf);
        self.tf_gen += 1;
    }

    /// Sets (or clears) the illumination volume for the next frames.
    pub fn set_illumination(&mut self, illum: Option<Arc<IllumVolume>>) {
        self.illum = illum;
        self.illum_gen += 1;
        // A new volume (a smaller one after a resolution change) may fit where the last did
        // not; the GPU checks the size before it uploads anything, so trying again is cheap.
        self.gpu_takes_illum = true;
    }

    /// Renders a frame on the renderer that can draw it (see the module documentation).
    pub fn render(&mut self, camera: &Camera, params: &RenderParams) -> Result<(Image, String)> {
        let tf = self.tf.clone().ok_or_else(|| {
            lumivol_core::CoreError::InvalidTransferFunction("no transfer function set yet".into())
        })?;
        let needs_illum = params.shading.needs_illumination();
        // Step 1: the GPU, when it has one and it can take the frame.
        if self.gpu.is_some() && (!needs_illum || self.gpu_takes_illum) {
            let (tf_gen, illum_gen, illum) = (self.tf_gen, self.illum_gen, self.illum.clone());
            let Some(g) = self.gpu.as_mut() else { unreachable_none()? };
            if g.tf_gen != tf_gen {
                g.r.set_transfer_function(&tf)?;
                g.tf_gen = tf_gen;
            }
            let mut usable = true;
            if needs_illum && g.illum_gen != illum_gen {
                match g.r.set_illumination(illum) {
                    Ok(()) => g.illum_gen = illum_gen,
                    // The GPU refused the volume (e.g. over its storage-binding limit): the CPU
                    // draws those frames.
                    Err(_) => {
                        self.gpu_takes_illum = false;
                        usable = false;
                    }
                }
            }
            if usable {
                let img = g.r.render(camera, params, &NoProgress)?;
                return Ok((img, g.r.name()));
            }
        }
        // Step 2: the CPU reference path.
        if self.cpu.is_none() {
            self.cpu = Some(Slot { r: CpuRenderer::new(self.volume.clone())?, tf_gen: 0, illum_gen: 0 });
        }
        let (tf_gen, illum_gen, illum) = (self.tf_gen, self.illum_gen, self.illum.clone());
        let Some(c) = self.cpu.as_mut() else { unreachable_none()? };
        if c.tf_gen != tf_gen {
            c.r.set_transfer_function(&tf)?;
            c.tf_gen = tf_gen;
        }
        if c.illum_gen != illum_gen {
            c.r.set_illumination(illum)?;
            c.illum_gen = illum_gen;
        }
        let img = c.r.render(camera, params, &NoProgress)?;
        Ok((img, c.r.name()))
    }
}

/// The error for an `Option` just checked to be `Some` (never returned in practice; no panic).
fn unreachable_none<T>() -> Result<T> {
    Err(lumivol_core::CoreError::InvalidParameter("renderer vanished".into()))
}

enum Msg {
    Volume(Arc<Volume>, BackendChoice),
    Tf(TransferFunction),
    Illum(Option<Arc<IllumVolume>>),
    Render(u64, Camera, RenderParams),
}

/// What the render thread says.
#[derive(Debug, Clone)]
pub enum WorkerReport {
    /// The renderers of a new volume are ready (with why the GPU is not used, if not).
    Ready {
        /// Why the GPU is not used.
        gpu_error: Option<String>,
    },
    /// A frame.
    Frame(Frame),
    /// Something failed (the message says what).
    Error(String),
}

/// A [`FrameRenderer`] on its own thread (see the module documentation).
pub struct RenderWorker {
    tx: Option<Sender<Msg>>,
    rx: Receiver<WorkerReport>,
    thread: Option<std::thread::JoinHandle<()>>,
    next_id: u64,
    in_flight: Option<u64>,
}

impl RenderWorker {
    /// Starts the thread; `wake` is called after every report.
    pub fn new(wake: impl Fn() + Send + 'static) -> RenderWorker {
        let (tx, msg_rx) = mpsc::channel::<Msg>();
        let (out, rx) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("lumivol-render".into())
            .spawn(move || render_thread(msg_rx, out, wake))
            .ok();
        RenderWorker { tx: Some(tx), rx, thread, next_id: 0, in_flight: None }
    }

    fn send(&self, m: Msg) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(m);
        }
    }

    /// New renderers for `volume` (the volume is uploaded on the thread).
    pub fn set_volume(&mut self, volume: Arc<Volume>, choice: BackendChoice) {
        self.send(Msg::Volume(volume, choice));
    }

    /// τ for the next frames.
    pub fn set_transfer_function(&mut self, tf: TransferFunction) {
        self.send(Msg::Tf(tf));
    }

    /// The illumination volume for the next frames.
    pub fn set_illumination(&mut self, illum: Option<Arc<IllumVolume>>) {
        self.send(Msg::Illum(illum));
    }

    /// Asks for a frame; returns its id.
    pub fn request(&mut self, camera: Camera, params: RenderParams) -> u64 {
        self.next_id += 1;
        self.in_flight = Some(self.next_id);
        self.send(Msg::Render(self.next_id, camera, params));
        self.next_id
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
            if let WorkerReport::Error(_) = &r {
                self.in_flight = None;
            }
            out.push(r);
        }
        out
    }

    /// Waits for the frame `id` (or an error), for tests and benchmarks.
    pub fn wait_frame(&mut self, id: u64, timeout: std::time::Duration) -> Result<Frame> {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            match self.rx.recv_timeout(std::time::Duration::from_millis(20)) {
                Ok(WorkerReport::Frame(f)) if f.id >= id => {
                    self.in_flight = None;
                    return Ok(f);
                }
                Ok(WorkerReport::Error(e)) => {
                    self.in_flight = None;
                    return Err(lumivol_core::CoreError::InvalidParameter(e));
                }
                _ => {}
            }
        }
        Err(lumivol_core::CoreError::InvalidParameter(format!("frame {id} did not come within {timeout:?}")))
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

fn render_thread(rx: Receiver<Msg>, out: Sender<WorkerReport>, wake: impl Fn()) {
    let mut fr: Option<FrameRenderer> = None;
    let mut tf: Option<TransferFunction> = None;
    while let Ok(first) = rx.recv() {
        // Step 1: apply every message waiting; keep only the newest render request.
        let mut request = None;
        let mut msgs = vec![first];
        msgs.extend(rx.try_iter());
        for m in msgs {
            match m {
                Msg::Volume(v, choice) => match FrameRenderer::new(v, choice) {
                    Ok(mut f) => {
                        if let Some(t) = &tf {
                            f.set_transfer_function(t.clone());
                        }
                        let _ = out.send(WorkerReport::Ready { gpu_error: f.gpu_error().map(String::from) });
                        fr = Some(f);
                    }
                    Err(e) => {
                        let _ = out.send(WorkerReport::Error(e.to_string()));
                        fr = None;
                    }
                },
                Msg::Tf(t) => {
                    if let Some(f) = fr.as_mut() {
                        f.set_transfer_function(t.clone());
                    }
                    tf = Some(t);
                }
                Msg::Illum(i) => {
                    if let Some(f) = fr.as_mut() {
                        f.set_illumination(i);
                    }
                }
                Msg::Render(id, cam, params) => request = Some((id, cam, params)),
            }
        }
        // Step 2: render the newest request.
        if let (Some((id, cam, params)), Some(f)) = (request, fr.as_mut()) {
            let t0 = Instant::now();
            let report = match f.render(&cam, &params) {
                Ok((image, renderer)) => WorkerReport::Frame(Frame {
                    id,
                    image,
                    render_ms: t0.elapsed().as_secs_f64() * 1e3,
                    renderer,
                }),
                Err(e) => WorkerReport::Error(e.to_string()),
            };
            let _ = out.send(report);
        }
        wake();
    }
}
