//! The renderer side of the engine: the ray caster the policy chose for a volume, given τ and
//! the illumination volume lazily (only when they changed since it last rendered), with the
//! CPU taking a frame over when `auto` chose a GPU that refuses it (an illumination volume
//! beyond its storage-binding limit, say).

use crate::backend::{self, BackendRequest, Device};
use crate::context::{TfKey, VolumeContext};
use crate::lod::{LodReport, LodState};
use crate::pass::Illum;
use crate::{EngineError, Result};
use lumivol_core::camera::Camera;
use lumivol_core::illum::IllumVolume;
use lumivol_core::multires::LodParams;
use lumivol_core::progress::Progress;
use lumivol_core::render::{Image, RenderParams, Renderer};
use lumivol_core::tf::TfLut;
use lumivol_core::TransferFunction;
use lumivol_cpu::CpuRenderer;
use lumivol_gpu::{GpuMultires, GpuRenderer};
use std::sync::Arc;

/// A renderer with the τ version and illumination it holds.
struct Slot<R> {
    r: R,
    tf: Option<TfKey>,
    illum: Option<Illum>,
}

/// The ray casters of one volume (see the module documentation).
pub struct Frames {
    ctx: Arc<VolumeContext>,
    request: BackendRequest,
    gpu: Option<Slot<Box<GpuRenderer>>>,
    cpu: Option<Slot<CpuRenderer>>,
    reason: Option<String>,
    tf: Option<(TfKey, TransferFunction)>,
    illum: Option<Illum>,
    uploads: u64,
    last: Device,
    fallback: bool,
    lod: Option<LodParams>,
    lod_state: Option<LodState>,
    /// The illumination a multiresolution frame samples, on the host.
    lod_illum: Option<(Illum, Arc<IllumVolume>)>,
    /// An illumination pass run on the blocks, at the [`LodState::generation`] of its atlas.
    block_illum: Option<(u64, Arc<Vec<f32>>)>,
    lod_samples: Option<u64>,
    /// The policy chose the GPU (a multiresolution frame uses it even where the full-resolution
    /// volume did not fit).
    gpu_chosen: bool,
    gpu_lod: Option<GpuLod>,
}

/// The multiresolution atlas on the device, at a [`LodState::generation`], with the
/// illumination volume it holds.
struct GpuLod {
    mr: Arc<lumivol_core::multires::MultiresVolume>,
    r: GpuMultires,
    generation: u64,
    illum: Option<Illum>,
}

// Frames move to a viewer's render thread.
const _: fn() = || {
    fn send<T: Send>() {}
    send::<Frames>();
};

impl Frames {
    /// The renderer `request` asks for over `ctx`'s volume, by the policy: `auto` takes a
    /// hardware GPU (uploading the volume now) and the CPU when there is none or the GPU cannot
    /// take the volume; `gpu` fails without an adapter.
    pub fn open(ctx: &Arc<VolumeContext>, request: BackendRequest) -> Result<Frames> {
        let choice = backend::choose(request, "the frame", backend::adapter());
        let mut f = Frames {
            ctx: ctx.clone(),
            request,
            gpu: None,
            cpu: None,
            reason: choice.reason,
            tf: None,
            illum: None,
            uploads: 0,
            last: choice.device,
            fallback: request == BackendRequest::Auto,
            lod: None,
            lod_state: None,
            lod_illum: None,
            block_illum: None,
            lod_samples: None,
            gpu_chosen: choice.device == Device::Gpu,
            gpu_lod: None,
        };
        if choice.device == Device::Gpu {
            let gpu = ctx.gpu().and_then(|(g, v)| Ok(GpuRenderer::with_volume(&g, v)?));
            match gpu {
                Ok(g) => f.gpu = Some(Slot { r: Box::new(g), tf: None, illum: None }),
                Err(e) if request == BackendRequest::Auto => {
                    f.reason = Some(backend::fallback_reason("the frame", &e));
                    f.last = Device::Cpu;
                }
                Err(e) => return Err(e),
            }
        }
        // The CPU renderer (and the brick grid it takes) is made when a frame first needs it:
        // `lumivol illum`'s sessions render none.
        Ok(f)
    }

    fn cpu_slot(&mut self) -> Result<&mut Slot<CpuRenderer>> {
        if self.cpu.is_none() {
            let r = CpuRenderer::with_grid(self.ctx.volume().clone(), self.ctx.grid().clone())?;
            self.cpu = Some(Slot { r, tf: None, illum: None });
        }
        self.cpu.as_mut().ok_or_else(|| EngineError::Usage("no CPU renderer".into()))
    }

    /// Lets the CPU draw the frames whose illumination volume the GPU refuses even when the
    /// GPU was asked for (`gpu`): a viewer keeps showing pictures; by default only `auto`
    /// falls back and an explicit `gpu` reports the refusal.
    pub fn set_fallback(&mut self, on: bool) {
        self.fallback = on || self.request == BackendRequest::Auto;
    }

    /// Sets τ for the next frames (baked by the renderer when it next renders, if changed).
    pub fn set_transfer_function(&mut self, tf: &TransferFunction) {
        let key = TfKey::of(tf);
        if self.tf.as_ref().map(|t| t.0) != Some(key) {
            self.tf = Some((key, tf.clone()));
        }
    }

    /// Renders the next frames from the multiresolution volume at `lod` (`None`: full
    /// resolution).
    pub fn set_lod(&mut self, lod: Option<LodParams>) {
        self.lod = lod;
    }

    /// The multiresolution state (after [`Frames::prepare_lod`] or a multiresolution frame).
    pub fn lod_state(&self) -> Option<&LodState> {
        self.lod.and(self.lod_state.as_ref())
    }

    /// The level of detail of the last multiresolution frame.
    pub fn lod_report(&self) -> Option<LodReport> {
        self.lod.and(self.lod_state.as_ref()).map(|s| s.report())
    }

    /// Sets (or clears) the illumination volume the next frames sample.
    pub fn set_illumination(&mut self, illum: Option<Illum>) {
        self.illum = illum;
    }

    /// Sets (or clears) the illumination on the blocks the next multiresolution frames
    /// sample instead of a full-resolution volume: one value per atlas sample of the atlas at
    /// `generation` ([`LodState::generation`]).
    pub fn set_block_illumination(&mut self, illum: Option<(u64, Arc<Vec<f32>>)>) {
        self.block_illum = illum;
    }

    /// Renders a frame with what was set. A frame that samples an illumination volume the
    /// GPU refuses is rendered on the CPU when `auto` chose the GPU (the reason says so; see
    /// [`Frames::set_fallback`]); with an explicit `gpu` the refusal is the error.
    pub fn render(
        &mut self,
        camera: &Camera,
        params: &RenderParams,
        progress: &dyn Progress,
    ) -> Result<Image> {
        let needs = params.shading.needs_illumination() && !params.mode.is_projection();
        if let Some(lod) = self.lod {
            // (The multiresolution casters do not clip: refused rather than ignored.)
            if !params.clip.is_none() {
                return Err(EngineError::Usage(crate::view::NO_CLIP_WITH_LOD.into()));
            }
            return self.render_lod(&lod, camera, params, needs, progress);
        }
        if self.gpu.is_some() {
            match self.render_gpu(camera, params, needs, progress) {
                Ok(img) => {
                    self.last = Device::Gpu;
                    return Ok(img);
                }
                Err(Refusal::Illum(e)) if self.fallback => {
                    self.reason = Some(format!(
                        "the CPU drew this frame: the GPU refused the illumination volume ({e})"
                    ));
                }
                Err(Refusal::Illum(e)) | Err(Refusal::Other(e)) => return Err(e),
            }
        }
        self.last = Device::Cpu;
        let tf = self.tf.clone();
        let illum = if needs { self.illum.clone() } else { None };
        let mut uploads = 0;
        let slot = self.cpu_slot()?;
        apply_tf(&mut slot.r, &mut slot.tf, tf.as_ref())?;
        if needs && !same(&slot.illum, &illum) {
            slot.r.set_illumination(illum.as_ref().map(|i| i.host()).transpose()?)?;
            slot.illum = illum;
            uploads += 1;
        }
        let img = slot.r.render(camera, params, progress)?;
        self.uploads += uploads;
        Ok(img)
    }

    /// Brings the multiresolution state to τ and the level of detail set (building the blocked
    /// volume on first use, with progress), so that a frame's time is its rays alone; returns
    /// τ's table.
    pub fn prepare_lod(&mut self, progress: &dyn Progress) -> Result<Arc<TfLut>> {
        let (key, tf) =
            self.tf.clone().ok_or_else(|| EngineError::Usage("no transfer function set".into()))?;
        let lut = self.ctx.lut(&tf)?;
        if let Some(lod) = self.lod {
            let state = LodState::bring(self.lod_state.take(), &self.ctx, &lod, key, &lut, progress)?;
            self.lod_state = Some(state);
        }
        Ok(lut)
    }

    /// A multiresolution frame on the CPU: the level selection and the atlas brought to τ and
    /// the budget ([`LodState::bring`]), then the rays.
    fn render_lod(
        &mut self,
        lod: &LodParams,
        camera: &Camera,
        params: &RenderParams,
        needs: bool,
        progress: &dyn Progress,
    ) -> Result<Image> {
        let lut = self.prepare_lod(progress)?;
        let blocks = self.block_illum.clone().filter(|_| needs);
        if self.gpu_chosen && blocks.is_none() {
            match self.render_lod_gpu(lod, camera, params, needs, &lut, progress) {
                Ok(img) => {
                    self.last = Device::Gpu;
                    self.lod_samples = None;
                    return Ok(img);
                }
                Err(e) if self.fallback && !e.is_cancelled() => {
                    self.reason =
                        Some(format!("the CPU drew this multiresolution frame: the GPU refused it ({e})"));
                }
                Err(e) => return Err(e),
            }
        }
        if self.gpu_chosen && blocks.is_some() {
            let why = "the GPU's multiresolution caster samples no illumination on blocks";
            if !self.fallback {
                return Err(EngineError::Usage(format!("{why}: use --lod-illum full or the CPU")));
            }
            self.reason = Some(format!("the CPU drew this multiresolution frame: {why}"));
        }
        let illum = match blocks {
            Some(_) => None,
            None => self.lod_illum_host(needs)?,
        };
        let Some(state) = self.lod_state.as_ref() else {
            return Err(EngineError::Usage("no level of detail set".into()));
        };
        if let Some((gen, _)) = &blocks {
            if *gen != state.generation() {
                return Err(EngineError::Usage("block illumination of another level selection".into()));
            }
        }
        let illum = match &blocks {
            Some((_, b)) => Some(lumivol_cpu::multires::MultiresIllum::Blocks(b.as_slice())),
            None => illum.as_deref().map(lumivol_cpu::multires::MultiresIllum::Grid),
        };
        let scene = lumivol_cpu::multires::MultiresScene {
            volume: state.volume(),
            atlas: state.atlas(),
            lut: &lut,
            illum,
            adaptive: lod.adaptive,
            overlay: lod.overlay,
        };
        let (img, stats) = lumivol_cpu::multires::render(&scene, camera, params, progress)?;
        self.lod_samples = Some(stats.samples);
        self.last = Device::Cpu;
        Ok(img)
    }

    /// The illumination a multiresolution frame samples, on the host (read back once per
    /// volume when a pass left it on the device).
    fn lod_illum_host(&mut self, needs: bool) -> Result<Option<Arc<IllumVolume>>> {
        let Some(i) = self.illum.as_ref().filter(|_| needs) else { return Ok(None) };
        if let Some((held, host)) = &self.lod_illum {
            if held.same(i) {
                return Ok(Some(host.clone()));
            }
        }
        let host = i.host()?;
        self.lod_illum = Some((i.clone(), host.clone()));
        self.uploads += 1;
        Ok(Some(host))
    }

    /// A multiresolution frame on the device: the atlas uploaded once, then only the ranges
    /// each update wrote ([`LodState::last_update`]); anew when the device's copy is older
    /// than the update before.
    fn render_lod_gpu(
        &mut self,
        lod: &LodParams,
        camera: &Camera,
        params: &RenderParams,
        needs: bool,
        lut: &TfLut,
        progress: &dyn Progress,
    ) -> Result<Image> {
        // What the device's caster cannot draw (the level overlay) is refused here, before
        // any upload, so the CPU takes the frame (or the refusal is the error).
        GpuMultires::supports(lod)?;
        let illum = if needs { self.illum.clone() } else { None };
        let host = self.lod_illum_host(needs)?;
        let state =
            self.lod_state.as_ref().ok_or_else(|| EngineError::Usage("no level of detail set".into()))?;
        let gen = state.generation();
        let fresh = match &mut self.gpu_lod {
            Some(g) if Arc::ptr_eq(&g.mr, state.volume()) && g.generation == gen => false,
            Some(g) if Arc::ptr_eq(&g.mr, state.volume()) && g.generation + 1 == gen => {
                g.r.update(state.atlas(), state.last_update())?;
                g.generation = gen;
                false
            }
            _ => true,
        };
        if fresh {
            let gctx = self.ctx.gpu_context()?;
            let r = GpuMultires::new(&gctx, state.volume(), state.atlas())?;
            self.gpu_lod = Some(GpuLod { mr: state.volume().clone(), r, generation: gen, illum: None });
        }
        let g = self.gpu_lod.as_mut().ok_or_else(|| EngineError::Usage("no GPU atlas".into()))?;
        if needs && !same(&g.illum, &illum) {
            g.r.set_illumination(host.as_deref())?;
            g.illum = illum;
            self.uploads += 1;
        }
        Ok(g.r.render(lut, camera, params, lod.adaptive, progress)?)
    }

    /// Bytes of the multiresolution atlas uploaded to the device so far (0 on the CPU).
    pub fn lod_bytes_uploaded(&self) -> u64 {
        self.gpu_lod.as_ref().map_or(0, |g| g.r.atlas_bytes_uploaded())
    }

    fn render_gpu(
        &mut self,
        camera: &Camera,
        params: &RenderParams,
        needs: bool,
        progress: &dyn Progress,
    ) -> std::result::Result<Image, Refusal> {
        let tf = self.tf.clone();
        let illum = if needs { self.illum.clone() } else { None };
        let Some(slot) = self.gpu.as_mut() else {
            return Err(Refusal::Other(EngineError::Usage("no GPU renderer".into())));
        };
        apply_tf(slot.r.as_mut(), &mut slot.tf, tf.as_ref()).map_err(Refusal::Other)?;
        if needs && !same(&slot.illum, &illum) {
            // A volume on this device is bound where it is; a host one is uploaded.
            let r: Result<()> = match &illum {
                Some(Illum::Gpu(g)) => slot.r.set_illumination_on_gpu(Some(g.clone())).map_err(Into::into),
                Some(Illum::Host(h)) => slot.r.set_illumination(Some(h.clone())).map_err(Into::into),
                None => slot.r.set_illumination(None).map_err(Into::into),
            };
            r.map_err(Refusal::Illum)?;
            slot.illum = illum;
            self.uploads += 1;
        }
        slot.r.render(camera, params, progress).map_err(|e| Refusal::Other(e.into()))
    }

    /// The renderer that drew the last frame, e.g. `"cpu (2 threads)"` or the adapter.
    pub fn name(&self) -> String {
        if let (Device::Gpu, Some(_), Some(_)) = (self.last, &self.gpu_lod, self.lod) {
            return self.ctx.opened_gpu().map_or_else(|| "gpu".into(), |g| g.adapter_info());
        }
        match (self.last, &self.gpu, &self.cpu) {
            (Device::Gpu, Some(g), _) => g.r.name(),
            (_, _, Some(c)) => c.r.name(),
            (_, Some(g), None) => g.r.name(),
            (_, None, None) => "none".into(),
        }
    }

    /// Where the last frame was drawn.
    pub fn device(&self) -> Device {
        self.last
    }

    /// Why `auto` chose what it chose (or took the CPU for a frame), if it did.
    pub fn reason(&self) -> Option<&str> {
        self.reason.as_deref()
    }

    /// Reconstructed samples of the last CPU frame.
    pub fn samples(&self) -> Option<u64> {
        if self.lod.is_some() {
            return self.lod_samples;
        }
        match self.last {
            Device::Cpu => self.cpu.as_ref().map(|c| c.r.last_stats().samples),
            Device::Gpu => None,
        }
    }

    /// Fraction of bricks τ leaves non-empty.
    pub fn occupied_fraction(&self) -> f64 {
        match (&self.gpu, &self.cpu, self.last) {
            (Some(g), _, Device::Gpu) => g.r.occupied_fraction(),
            (_, Some(c), _) => c.r.occupied_fraction(),
            _ => 0.0,
        }
    }

    /// Illumination volumes handed to a renderer so far.
    pub fn illum_uploads(&self) -> u64 {
        self.uploads
    }

    /// The CPU renderer, prepared for `params` (its normal volume built), for timings that
    /// leave preprocessing out of the first frame. Nothing for a GPU.
    pub fn prepare(&mut self, params: &RenderParams) -> Result<()> {
        if self.gpu.is_none() {
            self.cpu_slot()?.r.prepare(params);
        }
        Ok(())
    }
}

/// Why the GPU did not render a frame.
enum Refusal {
    /// It refused the illumination volume.
    Illum(EngineError),
    /// Anything else.
    Other(EngineError),
}

fn same(a: &Option<Illum>, b: &Option<Illum>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => a.same(b),
        (None, None) => true,
        _ => false,
    }
}

fn apply_tf(
    r: &mut dyn Renderer,
    held: &mut Option<TfKey>,
    tf: Option<&(TfKey, TransferFunction)>,
) -> Result<()> {
    match tf {
        Some((key, tf)) if *held != Some(*key) => {
            r.set_transfer_function(tf)?;
            *held = Some(*key);
            Ok(())
        }
        Some(_) => Ok(()),
        None => Err(EngineError::Usage("no transfer function set".into())),
    }
}
