//! Illumination passes on the CPU: each turns the volume and τ (and later the lights) into an
//! [`IllumVolume`] that the ray caster samples ([`lumivol_core::render::Renderer::set_illumination`]).
//!
//! - [`lao`]: local ambient occlusion (Hernell et al. 2007), by a sweep along lines of each
//!   direction, with [`lao::reference_direction`] as the readable per-voxel specification.
//! - [`glp`]: global light propagation (Hernell et al. 2008): shadows from directional and
//!   point lights by local piecewise integration, first-order scattering, with
//!   [`glp::reference`] (full-resolution shadow rays) as the readable specification.
//! - [`dao`]: dynamic ambient occlusion with colour bleeding (Ropinski et al. 2008): local
//!   histograms by FFT convolution, a tree-structured code book, per-τ modulation per cluster.
//!
//! A pass's result is kept across frames in an [`IllumCache`], which drops it only on a change
//! that invalidates it ([`lumivol_core::illum::Depends`]): a camera move reuses it.

pub mod dao;
pub mod glp;
pub mod lao;
pub mod vicinity;

use lumivol_core::illum::{Depends, IllumVolume};
use lumivol_core::Result;
use std::sync::Arc;

/// An illumination volume kept across frames with what it depends on.
///
/// Front ends call [`IllumCache::changed`] for every scene change and
/// [`IllumCache::get_or_compute`] before a frame: the pass runs again only after a change it
/// depends on. [`IllumCache::computations`] counts the runs (tests check that a camera move
/// adds none).
#[derive(Debug, Clone)]
pub struct IllumCache {
    depends: Depends,
    volume: Option<Arc<IllumVolume>>,
    computations: u64,
}

impl IllumCache {
    /// An empty cache for a pass with dependencies `depends` (e.g. [`lao::DEPENDS`]).
    pub fn new(depends: Depends) -> IllumCache {
        IllumCache { depends, volume: None, computations: 0 }
    }

    /// Reports a change of the scene; drops the volume if the change invalidates it. Returns
    /// true if it did.
    pub fn changed(&mut self, change: Depends) -> bool {
        let drop = self.volume.is_some() && self.depends.invalidated_by(change);
        if drop {
            self.volume = None;
        }
        drop
    }

    /// The kept volume, or a new one from `compute` if there is none.
    pub fn get_or_compute(
        &mut self,
        compute: impl FnOnce() -> Result<IllumVolume>,
    ) -> Result<Arc<IllumVolume>> {
        if let Some(v) = &self.volume {
            return Ok(v.clone());
        }
        let v = Arc::new(compute()?);
        self.computations += 1;
        self.volume = Some(v.clone());
        Ok(v)
    }

    /// The kept volume, if any.
    pub fn get(&self) -> Option<&Arc<IllumVolume>> {
        self.volume.as_ref()
    }

    /// How many times `compute` ran.
    pub fn computations(&self) -> u64 {
        self.computations
    }
}
