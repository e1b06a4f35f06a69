//! Vicinity shading (Stewart 2003) as an [`IllumPass`] of one step, on the CPU
//! (`lumivol_cpu::illum::vicinity::compute`): the unoccluded fraction for every iso-value at
//! once, so it depends on the data (and the clip: the occluders are the clipped volume's).

use crate::backend::Device;
use crate::context::VolumeContext;
use crate::pass::{Illum, IllumPass, PassKind};
use crate::{EngineError, Result};
use lumivol_core::clip::Clip;
use lumivol_core::illum::vicinity::VicinityParams;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use std::sync::Arc;

/// Vicinity shading on the CPU.
pub struct CpuVicinity {
    ctx: Arc<VolumeContext>,
    params: VicinityParams,
    clip: Clip,
    done: Option<Arc<IllumVolume>>,
}

impl CpuVicinity {
    /// The pass over `ctx`'s volume clipped by `clip` (checks the parameters now).
    pub fn new(ctx: &Arc<VolumeContext>, params: VicinityParams, clip: &Clip) -> Result<CpuVicinity> {
        params.validate()?;
        Ok(CpuVicinity { ctx: ctx.clone(), params, clip: *clip, done: None })
    }
}

impl IllumPass for CpuVicinity {
    fn kind(&self) -> PassKind {
        PassKind::Vicinity
    }
    fn device(&self) -> Device {
        Device::Cpu
    }
    fn units(&self) -> (usize, usize) {
        (self.done.is_some() as usize, 1)
    }
    fn advance(&mut self, _n: usize, progress: &dyn Progress) -> Result<usize> {
        // A clip: the occluders of the clipped volume (removed voxels at the data's lowest
        // value occlude nothing, `Clip::clipped_volume`).
        let v = if self.clip.is_none() {
            lumivol_cpu::illum::vicinity::compute(self.ctx.volume(), &self.params, progress)?
        } else {
            let cut = self.clip.clipped_volume(self.ctx.volume())?;
            lumivol_cpu::illum::vicinity::compute(&cut, &self.params, progress)?
        };
        self.done = Some(Arc::new(v));
        Ok(1)
    }
    fn result(&self) -> Result<Illum> {
        self.done
            .clone()
            .map(Illum::Host)
            .ok_or_else(|| EngineError::Usage("vicinity: not computed yet".into()))
    }
}
