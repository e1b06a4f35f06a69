//! Vicinity shading (Stewart 2003) as an [`IllumPass`] of one step, on the CPU
//! (`lumivol_cpu::illum::vicinity::compute`): the unoccluded fraction for every iso-value at
//! once, so it depends on the data alone.

use crate::backend::Device;
use crate::context::VolumeContext;
use crate::pass::{Illum, IllumPass, PassKind};
use crate::{EngineError, Result};
use lumivol_core::illum::vicinity::VicinityParams;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use std::sync::Arc;

/// Vicinity shading on the CPU.
pub struct CpuVicinity {
    ctx: Arc<VolumeContext>,
    params: VicinityParams,
    done: Option<Arc<IllumVolume>>,
}

impl CpuVicinity {
    /// The pass over `ctx`'s volume (checks the parameters now).
    pub fn new(ctx: &Arc<VolumeContext>, params: VicinityParams) -> Result<CpuVicinity> {
        params.validate()?;
        Ok(CpuVicinity { ctx: ctx.clone(), params, done: None })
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
        let v = lumivol_cpu::illum::vicinity::compute(self.ctx.volume(), &self.params, progress)?;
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
