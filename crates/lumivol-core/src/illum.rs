//! Illumination passes and the volumes they produce.
//!
//! Every advanced technique of lumivol (vicinity shading, dynamic and local ambient occlusion,
//! global light propagation) is a *pass* that turns the volume (and τ, and the lights) into an
//! [`IllumVolume`] on a grid aligned with the data; the ray caster only samples it. Each pass
//! declares what invalidates it ([`Depends`]), so that a camera move never recomputes
//! occlusion, and a τ change recomputes only what depends on τ.

use crate::volume::Geometry;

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
}

impl Depends {
    /// True if a change described by `changed` invalidates a result with these dependencies.
    pub fn invalidated_by(&self, changed: Depends) -> bool {
        (self.data && changed.data)
            || (self.tf && changed.tf)
            || (self.light && changed.light)
            || (self.camera && changed.camera)
    }
}

/// A volume of illumination values (`channels` f32 per voxel, x fastest), covering the same
/// world box as the data volume at its own resolution (full, half, quarter…).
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_moves_do_not_invalidate_occlusion() {
        let occlusion = Depends { data: true, tf: true, ..Default::default() };
        assert!(!occlusion.invalidated_by(Depends { camera: true, ..Default::default() }));
        assert!(occlusion.invalidated_by(Depends { tf: true, ..Default::default() }));
    }
}
