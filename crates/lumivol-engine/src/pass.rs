//! The illumination pass: one interface over every technique on every backend.
//!
//! A pass turns the volume (and τ, and the lights) into an illumination volume that the ray
//! caster samples. It says what it depends on ([`PassKind::depends`]), which makes its
//! [`PassKey`]: a change outside the key (a camera move above all) reuses the result. An
//! incremental pass (LAO) advances a few directions at a time, each step a valid estimate;
//! the others complete in one step.

use crate::backend::Device;
use crate::context::{TfKey, VolumeContext};
use crate::Result;
use lumivol_core::illum::{Depends, IllumVolume};
use lumivol_core::progress::Progress;
use lumivol_gpu::GpuIllum;
use std::sync::Arc;

/// The passes the engine runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PassKind {
    /// Local ambient occlusion (Hernell et al. 2007): data, τ, clip.
    Lao,
    /// Global light propagation's light volume (Hernell et al. 2008): data, τ, lights, clip.
    GlpLight,
    /// Dynamic ambient occlusion's preprocessing, local histograms and their clusters
    /// (Ropinski et al. 2008): data and clip.
    DaoPrecompute,
    /// Dynamic ambient occlusion's per-τ modulation into the ambient colour volume: data, τ,
    /// clip.
    Dao,
    /// Vicinity shading (Stewart 2003): data and clip.
    Vicinity,
}

impl PassKind {
    /// What the pass's result depends on (the core's declaration for the technique).
    pub fn depends(self) -> Depends {
        match self {
            PassKind::Lao => lumivol_core::illum::lao::DEPENDS,
            PassKind::GlpLight => lumivol_core::illum::glp::DEPENDS,
            PassKind::DaoPrecompute => lumivol_core::illum::dao::PRECOMP_DEPENDS,
            PassKind::Dao => lumivol_core::illum::dao::DEPENDS,
            PassKind::Vicinity => lumivol_core::illum::vicinity::DEPENDS,
        }
    }

    /// A name for messages and progress bars.
    pub fn name(self) -> &'static str {
        match self {
            PassKind::Lao => "LAO",
            PassKind::GlpLight => "GLP",
            PassKind::DaoPrecompute => "DAO preprocessing",
            PassKind::Dao => "DAO",
            PassKind::Vicinity => "vicinity",
        }
    }
}

/// What a pass's result was computed from: only the parts its [`Depends`] names are set, so
/// keys that differ in anything else (the camera, or τ for a data-only pass) are equal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PassKey {
    /// The pass.
    pub kind: PassKind,
    /// The volume ([`VolumeContext::id`]), when the pass depends on the data.
    pub data: Option<u64>,
    /// τ's version, when it depends on τ.
    pub tf: Option<TfKey>,
    /// The lights' hash, when it depends on the lights.
    pub light: Option<u64>,
    /// The clip's key ([`lumivol_core::clip::Clip::key`]), when it depends on the clip.
    pub clip: Option<u64>,
    /// The pass's own parameters (their hash; lights excluded).
    pub params: u64,
}

impl PassKey {
    /// The key of `kind` over `ctx` under τ `tf` and lights `light`, with parameters `params`;
    /// what the pass does not depend on is left out. Unclipped ([`PassKey::clipped`] adds the
    /// clip).
    pub fn new(kind: PassKind, ctx: &VolumeContext, tf: TfKey, light: u64, params: u64) -> PassKey {
        let d = kind.depends();
        PassKey {
            kind,
            data: d.data.then_some(ctx.id()),
            tf: d.tf.then_some(tf),
            light: d.light.then_some(light),
            clip: d.clip.then_some(0),
            params,
        }
    }

    /// The same key under the clip whose key is `clip` (0: none), if the pass depends on it.
    pub fn clipped(self, clip: u64) -> PassKey {
        PassKey { clip: self.kind.depends().clip.then_some(clip), ..self }
    }
}

/// An illumination volume where it lives: on the host (every CPU pass), or on the device
/// (the GPU passes' results, which the GPU ray caster samples where they are: no read-back).
#[derive(Clone)]
pub enum Illum {
    /// On the host.
    Host(Arc<IllumVolume>),
    /// On the device.
    Gpu(Arc<GpuIllum>),
}

impl std::fmt::Debug for Illum {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (dims, channels) = self.layout();
        let at = if matches!(self, Illum::Host(_)) { "host" } else { "gpu" };
        write!(f, "Illum({at}, {dims:?}, {channels} channels)")
    }
}

impl Illum {
    /// The volume on the host: itself, or read back from the device (counted by the
    /// device's `bytes_read_back`: for export, and for a CPU renderer).
    pub fn host(&self) -> Result<Arc<IllumVolume>> {
        match self {
            Illum::Host(v) => Ok(v.clone()),
            Illum::Gpu(g) => Ok(Arc::new(g.read_back()?)),
        }
    }

    /// Its dimensions and channels.
    pub fn layout(&self) -> ([usize; 3], usize) {
        match self {
            Illum::Host(v) => (v.dims, v.channels),
            Illum::Gpu(g) => (g.dims(), g.channels()),
        }
    }

    /// True if both are the same allocation (the renderer is not given it again).
    pub fn same(&self, other: &Illum) -> bool {
        match (self, other) {
            (Illum::Host(a), Illum::Host(b)) => Arc::ptr_eq(a, b),
            (Illum::Gpu(a), Illum::Gpu(b)) => Arc::ptr_eq(a, b),
            _ => false,
        }
    }
}

/// One technique's computation on one backend (see the module documentation).
pub trait IllumPass: Send {
    /// Which pass it is.
    fn kind(&self) -> PassKind;
    /// Where it runs.
    fn device(&self) -> Device;
    /// Units done and in all (directions for LAO; 0 of 1, then 1 of 1, for one-step passes).
    fn units(&self) -> (usize, usize);
    /// Advances by up to `n` units (at least one); returns how many it did.
    fn advance(&mut self, n: usize, progress: &dyn Progress) -> Result<usize>;
    /// The current estimate (after at least one unit).
    fn result(&self) -> Result<Illum>;
    /// True once every unit is done.
    fn is_complete(&self) -> bool {
        let (done, all) = self.units();
        done >= all
    }
    /// Runs the remaining units and returns the result, as a progress stage named after the
    /// pass over its units (LAO's directions advance it; a pass with stages of its own, such as
    /// DAO's histograms and code book, starts them within it).
    fn run(&mut self, progress: &dyn Progress) -> Result<Illum> {
        let (done, all) = self.units();
        progress.start(self.kind().name(), all as u64);
        progress.advance(done as u64);
        while !self.is_complete() {
            let (done, all) = self.units();
            if let Err(e) = self.advance(all - done, progress) {
                progress.finish();
                return Err(e);
            }
        }
        progress.finish();
        self.result()
    }
}
