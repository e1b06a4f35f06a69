//! Local ambient occlusion (Hernell et al. 2007) as an [`IllumPass`]: the CPU's line sweep
//! (`lumivol_cpu::illum::lao::LaoPass`) and the GPU's per-voxel shader
//! (`lumivol_gpu::illum::lao::GpuLaoPass`), both incremental (a few directions per step, each
//! step normalised by the directions done, so every step is a valid estimate).

use crate::backend::Device;
use crate::context::VolumeContext;
use crate::pass::{Illum, IllumPass, PassKind};
use crate::Result;
use lumivol_core::clip::Clip;
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use std::sync::Arc;

/// LAO on the CPU.
pub struct CpuLao(lumivol_cpu::illum::lao::LaoPass);

impl CpuLao {
    /// The pass over `ctx`'s volume under τ `lut`, clipped by `clip`.
    pub fn new(ctx: &VolumeContext, lut: &TfLut, params: LaoParams, clip: &Clip) -> Result<CpuLao> {
        Ok(CpuLao(lumivol_cpu::illum::lao::LaoPass::new(ctx.volume().clone(), lut, params)?.clipped(clip)))
    }
}

impl IllumPass for CpuLao {
    fn kind(&self) -> PassKind {
        PassKind::Lao
    }
    fn device(&self) -> Device {
        Device::Cpu
    }
    fn units(&self) -> (usize, usize) {
        (self.0.directions_done(), self.0.direction_set().len())
    }
    fn advance(&mut self, n: usize, progress: &dyn Progress) -> Result<usize> {
        Ok(self.0.add_directions(n, progress)?)
    }
    fn result(&self) -> Result<Illum> {
        Ok(Illum::Host(Arc::new(self.0.volume())))
    }
}

/// LAO on the GPU, on the context's device and volume; its estimate stays on the device.
pub struct GpuLao(lumivol_gpu::illum::lao::GpuLaoPass);

impl GpuLao {
    /// The pass over `ctx`'s volume under τ `lut` clipped by `clip` (checks the parameters
    /// before the device).
    pub fn new(ctx: &VolumeContext, lut: &TfLut, params: LaoParams, clip: &Clip) -> Result<GpuLao> {
        params.validate()?;
        let (gpu, volume) = ctx.gpu()?;
        let dirs = lumivol_core::illum::lao::directions(params.directions);
        let pass = lumivol_gpu::illum::lao::GpuLaoPass::with_volume(&gpu, volume, lut, params, dirs)?;
        Ok(GpuLao(pass.clipped(clip)?))
    }
}

impl IllumPass for GpuLao {
    fn kind(&self) -> PassKind {
        PassKind::Lao
    }
    fn device(&self) -> Device {
        Device::Gpu
    }
    fn units(&self) -> (usize, usize) {
        (self.0.directions_done(), self.0.direction_set().len())
    }
    fn advance(&mut self, n: usize, progress: &dyn Progress) -> Result<usize> {
        Ok(self.0.add_directions(n, progress)?)
    }
    fn result(&self) -> Result<Illum> {
        Ok(Illum::Gpu(self.0.illum_on_gpu()?))
    }
}
