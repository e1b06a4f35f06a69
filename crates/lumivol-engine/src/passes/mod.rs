//! Every technique as an [`IllumPass`] on each backend it has, made by [`make`] with the
//! backend policy ([`crate::backend::choose`]).
//!
//! | pass | CPU | GPU | depends on |
//!
//! Every pass depends on the clip too ([`IllumParams::clip`]): it sees only the kept part.
//! |---|---|---|---|
//! | [`lao`] | the line sweep, incremental | the per-voxel shader, incremental | data, τ |
//! | [`glp`] | local piecewise integration, scattering by rows | the compute shader | data, τ, lights |
//! | [`dao`] | histograms, clusters (cached on disk), modulation per τ | – | data (τ for the modulation) |
//! | [`vicinity`] | the Bresenham sweep for every iso-value | – | data |

pub mod dao;
pub mod glp;
pub mod lao;
pub mod vicinity;

use crate::backend::{self, BackendRequest, Device};
use crate::context::VolumeContext;
use crate::pass::{IllumPass, PassKind};
use crate::{EngineError, Result};
use lumivol_core::clip::Clip;
use lumivol_core::illum::dao::DaoParams;
use lumivol_core::illum::glp::GlpParams;
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::vicinity::VicinityParams;
use lumivol_core::tf::TfLut;
use std::sync::Arc;

/// Every technique's parameters (what a scene file's `lao`, `glp`, `dao` and `vicinity`
/// blocks hold).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IllumParams {
    /// Local ambient occlusion (also the ambient term of "global + ambient").
    pub lao: LaoParams,
    /// Global light propagation.
    pub glp: GlpParams,
    /// "Global + ambient" without the LAO term when false (a constant ambient of 1).
    pub glp_no_ambient: bool,
    /// Dynamic ambient occlusion.
    pub dao: DaoParams,
    /// Vicinity shading.
    pub vicinity: VicinityParams,
    /// The clip every pass sees (`lumivol_core::clip`; a [`crate::View`] sets the frame's, see
    /// [`crate::View::pass_params`]).
    pub clip: Clip,
}

/// Where the passes that have both backends run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PassBackends {
    /// The LAO pass.
    pub lao: BackendRequest,
    /// The GLP light pass.
    pub glp: BackendRequest,
}

impl PassBackends {
    /// Where pass `kind` is asked to run: LAO's and GLP's requests; the CPU for the passes
    /// that have no GPU version.
    pub fn request(&self, kind: PassKind) -> BackendRequest {
        match kind {
            PassKind::Lao => self.lao,
            PassKind::GlpLight => self.glp,
            PassKind::DaoPrecompute | PassKind::Dao | PassKind::Vicinity => BackendRequest::Cpu,
        }
    }
}

/// A pass of `kind` over `ctx` with τ `lut` on the backend `request` names (the policy's
/// choice, said in the returned reason). `auto` falls back to the CPU when the GPU pass cannot
/// be made. DAO's passes are made by [`dao`] (they need its preprocessing).
pub fn make(
    kind: PassKind,
    ctx: &Arc<VolumeContext>,
    lut: &Arc<TfLut>,
    params: &IllumParams,
    request: BackendRequest,
) -> Result<(Box<dyn IllumPass>, Option<String>)> {
    let what = format!("the {} pass", kind.name());
    let choice = backend::choose(request, &what, backend::adapter());
    let cpu = || -> Result<Box<dyn IllumPass>> {
        Ok(match kind {
            PassKind::Lao => Box::new(lao::CpuLao::new(ctx, lut, params.lao, &params.clip)?),
            PassKind::GlpLight => Box::new(glp::CpuGlp::new(ctx, lut, &params.glp, &params.clip)?),
            PassKind::Vicinity => Box::new(vicinity::CpuVicinity::new(ctx, params.vicinity, &params.clip)?),
            PassKind::Dao | PassKind::DaoPrecompute => {
                return Err(EngineError::Usage("DAO passes are made by passes::dao".into()))
            }
        })
    };
    if choice.device == Device::Gpu {
        let gpu = match kind {
            PassKind::Lao => lao::GpuLao::new(ctx, lut, params.lao, &params.clip)
                .map(|p| Box::new(p) as Box<dyn IllumPass>),
            PassKind::GlpLight => glp::GpuGlp::new(ctx, lut, &params.glp, &params.clip)
                .map(|p| Box::new(p) as Box<dyn IllumPass>),
            // No GPU version: the CPU's, said as such.
            _ => {
                let why = format!("{what} runs on the CPU (it has no GPU version)");
                return Ok((cpu()?, Some(why)));
            }
        };
        return match gpu {
            Ok(p) => Ok((p, choice.reason)),
            Err(e) if request == BackendRequest::Auto && !e.is_cancelled() => {
                Ok((cpu()?, Some(backend::fallback_reason(&what, &e))))
            }
            Err(e) => Err(e),
        };
    }
    Ok((cpu()?, choice.reason))
}
