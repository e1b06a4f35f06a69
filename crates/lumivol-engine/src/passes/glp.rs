//! Global light propagation's light volume (Hernell et al. 2008) as an [`IllumPass`] of one
//! step: the CPU's local piecewise integration over the context's brick grid
//! (`lumivol_cpu::illum::glp::compute_with_grid`) or the GPU's compute shader
//! (`lumivol_gpu::illum::glp::GpuGlpPass`). The "global + ambient" volume the ray caster
//! samples is the light volume beside the LAO volume ([`global_ambient`]).

use crate::backend::Device;
use crate::context::VolumeContext;
use crate::pass::{Illum, IllumPass, PassKind};
use crate::{EngineError, Result};
use lumivol_core::clip::Clip;
use lumivol_core::illum::glp::GlpParams;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use std::sync::Arc;

/// The light volume on the CPU.
pub struct CpuGlp {
    ctx: Arc<VolumeContext>,
    lut: TfLut,
    params: GlpParams,
    clip: Clip,
    done: Option<Arc<IllumVolume>>,
}

impl CpuGlp {
    /// The pass over `ctx`'s volume under τ `lut`, clipped by `clip` (checks the parameters
    /// now).
    pub fn new(ctx: &Arc<VolumeContext>, lut: &TfLut, params: &GlpParams, clip: &Clip) -> Result<CpuGlp> {
        params.validate()?;
        Ok(CpuGlp { ctx: ctx.clone(), lut: lut.clone(), params: params.clone(), clip: *clip, done: None })
    }
}

impl IllumPass for CpuGlp {
    fn kind(&self) -> PassKind {
        PassKind::GlpLight
    }
    fn device(&self) -> Device {
        Device::Cpu
    }
    fn units(&self) -> (usize, usize) {
        (self.done.is_some() as usize, 1)
    }
    fn advance(&mut self, _n: usize, progress: &dyn Progress) -> Result<usize> {
        let v = self.ctx.volume();
        let light = lumivol_cpu::illum::glp::compute_clipped(
            v,
            self.ctx.grid(),
            &self.lut,
            &self.params,
            &self.clip,
            progress,
        )?;
        self.done = Some(Arc::new(light));
        Ok(1)
    }
    fn result(&self) -> Result<Illum> {
        self.done.clone().map(Illum::Host).ok_or_else(|| EngineError::Usage("GLP: not computed yet".into()))
    }
}

/// The light volume on the GPU, on the context's device and volume; it stays on the device.
pub struct GpuGlp {
    pass: lumivol_gpu::illum::glp::GpuGlpPass,
    done: Option<Arc<lumivol_gpu::GpuIllum>>,
}

impl GpuGlp {
    /// The pass over `ctx`'s volume under τ `lut`, clipped by `clip` (checks the parameters
    /// before the device).
    pub fn new(ctx: &VolumeContext, lut: &TfLut, params: &GlpParams, clip: &Clip) -> Result<GpuGlp> {
        params.validate()?;
        let (gpu, volume) = ctx.gpu()?;
        let pass = lumivol_gpu::illum::glp::GpuGlpPass::with_volume(&gpu, volume, lut, params.clone())?
            .clipped(clip)?;
        Ok(GpuGlp { pass, done: None })
    }
}

impl IllumPass for GpuGlp {
    fn kind(&self) -> PassKind {
        PassKind::GlpLight
    }
    fn device(&self) -> Device {
        Device::Gpu
    }
    fn units(&self) -> (usize, usize) {
        (self.done.is_some() as usize, 1)
    }
    fn advance(&mut self, _n: usize, progress: &dyn Progress) -> Result<usize> {
        self.done = Some(self.pass.compute_on_gpu(progress)?);
        Ok(1)
    }
    fn result(&self) -> Result<Illum> {
        self.done.clone().map(Illum::Gpu).ok_or_else(|| EngineError::Usage("GLP: not computed yet".into()))
    }
}

/// The 4-channel "global + ambient" volume: `ambient` (the LAO volume; `None` for a constant
/// ambient of 1) beside the light volume `light`: on the device when both are there
/// (`lumivol_gpu::illum::global_ambient_on_gpu`, a port of the CPU's), else on the host
/// (`lumivol_cpu::illum::glp::global_ambient`, reading a device volume back).
pub fn global_ambient(ctx: &VolumeContext, ambient: Option<&Illum>, light: &Illum) -> Result<Illum> {
    if let (Illum::Gpu(l), Some(gpu)) = (light, ctx.opened_gpu()) {
        let a = match ambient {
            None => Some(None),
            Some(Illum::Gpu(a)) => Some(Some(a.as_ref())),
            Some(Illum::Host(_)) => None,
        };
        if let Some(a) = a {
            return Ok(Illum::Gpu(lumivol_gpu::illum::global_ambient_on_gpu(&gpu, a, l)?));
        }
    }
    let a = ambient.map(|a| a.host()).transpose()?;
    let l = light.host()?;
    Ok(Illum::Host(Arc::new(lumivol_cpu::illum::glp::global_ambient(a.as_deref(), &l)?)))
}
