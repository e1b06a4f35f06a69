//! Illumination passes and the volumes they produce.
//!
//! Every advanced technique of lumivol (vicinity shading, dynamic and local ambient occlusion,
//! global light propagation) is a *pass* that turns the volume (and τ, and the lights) into an
//! [`IllumVolume`] on a grid aligned with the data; the ray caster only samples it. Each pass
//! declares what invalidates it ([`Depends`]), so that a camera move never recomputes
//! occlusion, and a τ change recomputes only what depends on τ.
//!
//! Passes: [`lao`] (local ambient occlusion, Hernell et al. 2007), [`glp`] (global light
//! propagation, Hernell et al. 2008), [`dao`] (dynamic ambient occlusion with colour bleeding,
//! Ropinski et al. 2008), [`vicinity`] (vicinity shading, Stewart 2003). A pass's parameters
//! live here, in the core; its computation lives in a backend (`lumivol_cpu::illum`,
//! `lumivol_gpu::illum`), with the same names and step comments in each.

pub mod dao;
pub mod glp;
pub mod lao;
pub mod vicinity;

use crate::error::{CoreError, Result};
use crate::volume::Geometry;
use serde::{Deserialize, Serialize};

/// What a pass's result depends on. A change to anything set here invalidates it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Depends {
    /// The voxels.
    pub data: bool,
    /// The transfer function.
    pub tf: bool,
    /// The lights.
    pub light: bool,
    /// The camera.
    pub camera: bool,
    /// The clipping planes and crop box ([`crate::clip::Clip`]): a pass that classifies
    /// samples by τ sees only the kept part of the volume.
    pub clip: bool,
}

impl Depends {
    /// True if a change described by `changed` invalidates a result with these dependencies.
    pub fn invalidated_by(&self, changed: Depends) -> bool {
        (self.data && changed.data)
            || (self.tf && changed.tf)
            || (self.light && changed.light)
            || (self.camera && changed.camera)
            || (self.clip && changed.clip)
    }
}

/// A volume of illumination values (`channels` f32 per voxel, interleaved, x fastest),
/// covering the same world box as the data volume at its own resolution (full, half, quarter…).
///
/// The layouts the ray casters sample ([`crate::render::Shading::accepts_channels`]):
/// - 1 channel: an ambient (or vicinity) term `I` — LAO, vicinity shading;
/// - 3 channels: an ambient light colour `I_rgb` — dynamic ambient occlusion with colour
///   bleeding;
/// - 4 channels: ambient `I_a` then light `L_rgb` — global light propagation with LAO
///   ("global + ambient").
#[derive(Debug, Clone, PartialEq)]
pub struct IllumVolume {
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// Values per voxel (1 for occlusion, 3 for colour bleeding or coloured light).
    pub channels: usize,
    /// The values.
    pub data: Vec<f32>,
    /// Where its voxels are in world space.
    pub geometry: Geometry,
}

impl IllumVolume {
    /// Checks that the layout is one the ray casters sample: 1, 3 or 4 channels, at least 2
    /// voxels along every axis, and as many values as the dimensions and channels say.
    pub fn validate(&self) -> Result<()> {
        let n = self.dims.iter().product::<usize>();
        if ![1, 3, 4].contains(&self.channels)
            || self.dims.iter().any(|&d| d < 2)
            || self.data.len() != n * self.channels
        {
            return Err(CoreError::InvalidParameter(format!(
                "illumination volume {:?} with {} channels and {} values cannot be sampled",
                self.dims,
                self.channels,
                self.data.len()
            )));
        }
        Ok(())
    }

    /// Bytes the values occupy.
    pub fn byte_size(&self) -> usize {
        self.data.len() * std::mem::size_of::<f32>()
    }
}

/// The resolution of an illumination volume relative to the data.
///
/// The illumination grid covers the same world box as the data (its first and last voxels sit
/// on the data's first and last voxels), with `m = ⌈(n − 1)/f⌉ + 1` voxels along an axis of `n`
/// data voxels (at least 2), `f` = 1, 2 or 4. Its voxel `j` sits at data index
/// `j·(n − 1)/(m − 1)`, the mapping the ray caster uses to sample it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Resolution {
    /// One illumination voxel per data voxel.
    Full,
    /// About half the data's voxels along each axis (an eighth of the voxels).
    #[default]
    Half,
    /// About a quarter along each axis (1/64 of the voxels).
    Quarter,
}

crate::named_enum!(
    Resolution,
    "resolution",
    [(Resolution::Full, "full"), (Resolution::Half, "half"), (Resolution::Quarter, "quarter")]
);

impl Resolution {
    /// Data voxels per illumination voxel, nominally: 1, 2 or 4.
    pub fn factor(self) -> usize {
        match self {
            Resolution::Full => 1,
            Resolution::Half => 2,
            Resolution::Quarter => 4,
        }
    }

    /// Parses [`Resolution::name`] (the same as `str::parse`).
    pub fn parse(s: &str) -> Option<Resolution> {
        s.parse().ok()
    }

    /// The illumination grid's dimensions for data of `dims` (every dimension ≥ 2).
    pub fn dims(self, dims: [usize; 3]) -> Result<[usize; 3]> {
        if dims.iter().any(|&n| n < 2) {
            return Err(CoreError::InvalidVolume(format!(
                "{}x{}x{}: an illumination volume needs at least 2 voxels along every axis",
                dims[0], dims[1], dims[2]
            )));
        }
        let f = self.factor();
        Ok(dims.map(|n| ((n - 1).div_ceil(f) + 1).max(2)))
    }

    /// The illumination grid's geometry for data of `dims` with `geometry`: the same origin and
    /// axes, the spacing scaled by `(n − 1)/(m − 1)`.
    pub fn geometry(self, dims: [usize; 3], geometry: &Geometry) -> Result<Geometry> {
        Ok(covering_geometry(dims, self.dims(dims)?, geometry))
    }
}

/// The geometry of an `m`-voxel grid covering the world box of data of `dims` with
/// `geometry` (first and last voxels on the data's): the same origin and axes, the spacing
/// scaled by `(n − 1)/(m − 1)`. Every dimension must be ≥ 2 (as [`Resolution::dims`] ensures).
pub fn covering_geometry(dims: [usize; 3], m: [usize; 3], geometry: &Geometry) -> Geometry {
    let scale = glam::DVec3::new(
        (dims[0] - 1) as f64 / (m[0] - 1) as f64,
        (dims[1] - 1) as f64 / (m[1] - 1) as f64,
        (dims[2] - 1) as f64 / (m[2] - 1) as f64,
    );
    Geometry { spacing: geometry.spacing * scale, ..*geometry }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolution_grids_cover_the_data_box() {
        assert_eq!(Resolution::Full.dims([256, 256, 130]).unwrap(), [256, 256, 130]);
        assert_eq!(Resolution::Half.dims([256, 256, 130]).unwrap(), [129, 129, 66]);
        assert_eq!(Resolution::Quarter.dims([256, 3, 2]).unwrap(), [65, 2, 2]);
        assert!(Resolution::Half.dims([256, 1, 4]).is_err());
        let g = Geometry::with_spacing(glam::DVec3::new(0.5, 1.0, 2.0));
        let h = Resolution::Half.geometry([9, 9, 4], &g).unwrap();
        // The last illumination voxel sits on the last data voxel.
        let last = h.index_to_world(glam::DVec3::new(4.0, 4.0, 2.0));
        assert!((last - g.index_to_world(glam::DVec3::new(8.0, 8.0, 3.0))).length() < 1e-12);
        assert_eq!(Resolution::parse("quarter"), Some(Resolution::Quarter));
        assert_eq!(Resolution::parse(Resolution::Half.name()), Some(Resolution::Half));
    }

    #[test]
    fn camera_moves_do_not_invalidate_occlusion() {
        let occlusion = Depends { data: true, tf: true, ..Default::default() };
        assert!(!occlusion.invalidated_by(Depends { camera: true, ..Default::default() }));
        assert!(occlusion.invalidated_by(Depends { tf: true, ..Default::default() }));
    }
}
