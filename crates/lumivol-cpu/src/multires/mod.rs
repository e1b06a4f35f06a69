//! Multiresolution volumes on the CPU (Ljung et al.; TECHNIQUES.md §4): the parallel build of
//! the blocks ([`build`]), interblock sampling ([`sample`], the specification
//! `multires.wgsl` mirrors) and the ray caster over a packed atlas ([`render`]) with adaptive
//! sampling (Ljung, Lundström, Ynnerman, VG 2006: the step follows the block's level).
//!
//! Illumination on the packed volume ([`lao`], [`glp`]; Hernell et al. 2007, 2008): passes
//! that sample the atlas and store one value per atlas sample in the same slots, which the ray
//! caster reads as [`MultiresIllum::Blocks`].

pub mod cells;
pub mod glp;
pub mod lao;
mod march;
mod recon;
pub mod sample;
mod slots;

use crate::raycast::IndexRay;
use crate::{cast_tiles, screen_rect, RenderStats};
use glam::Vec3;
use lumivol_core::camera::Camera;
use lumivol_core::illum::IllumVolume;
use lumivol_core::multires::{build_block, Atlas, BlockLayout, BlockSize, MultiresVolume};
use lumivol_core::progress::Progress;
use lumivol_core::render::{Image, Light, RenderParams};
use lumivol_core::tf::TfLut;
use lumivol_core::{CoreError, Result, Volume};
use rayon::prelude::*;
use std::sync::Arc;

pub use glp::{glp_blocks, glp_blocks_with};
pub use lao::{lao_blocks, lao_blocks_gather, lao_blocks_with, BlockLao, March, Reach};
pub use sample::MultiresSampler;

/// Builds the blocks of `volume` in parallel (one pass over the data), reporting a unit per
/// block; cancellable between blocks.
pub fn build(volume: Arc<Volume>, size: BlockSize, progress: &dyn Progress) -> Result<MultiresVolume> {
    if volume.dims().iter().any(|&n| n < 2) {
        return Err(CoreError::InvalidVolume(
            "a multiresolution volume needs 2 voxels along every axis".into(),
        ));
    }
    let layout = BlockLayout::new(volume.dims(), size);
    progress.start("multiresolution blocks", layout.block_count() as u64);
    let blocks = (0..layout.block_count())
        .into_par_iter()
        .map(|i| {
            if progress.cancelled() {
                return Err(CoreError::Cancelled);
            }
            let b = build_block(&volume, &layout, i);
            progress.advance(1);
            Ok(b)
        })
        .collect::<Result<Vec<_>>>()?;
    progress.finish();
    MultiresVolume::from_blocks(volume, size, blocks)
}

/// What a multiresolution frame samples besides the camera and the parameters.
#[derive(Debug, Clone, Copy)]
pub struct MultiresScene<'a> {
    /// The blocked volume (its geometry, rescale and block statistics).
    pub volume: &'a MultiresVolume,
    /// The selected blocks, packed.
    pub atlas: &'a Atlas,
    /// τ over the volume's raw values.
    pub lut: &'a TfLut,
    /// The illumination the shading models sample, when they do.
    pub illum: Option<MultiresIllum<'a>>,
    /// Step along the ray follows the block's level (Ljung 2006b); off: every block at the
    /// frame's step.
    pub adaptive: bool,
    /// Colour each sample by its block's level (`lumivol_core::multires::LEVEL_COLORS`): the
    /// shaded sample's brightness in the level's colour, its opacity kept (`LodParams::overlay`).
    pub overlay: bool,
}

/// An illumination volume for a multiresolution frame.
#[derive(Debug, Clone, Copy)]
pub enum MultiresIllum<'a> {
    /// A regular grid over the data's box (the full-resolution passes' output).
    Grid(&'a IllumVolume),
    /// One channel in the atlas's slots (a pass run on the multiresolution volume).
    Blocks(&'a [f32]),
}

/// Renders a frame of the packed multiresolution volume.
pub fn render(
    scene: &MultiresScene,
    camera: &Camera,
    p: &RenderParams,
    progress: &dyn Progress,
) -> Result<(Image, RenderStats)> {
    render_with(scene, camera, p, progress, true)
}

/// [`render`], skipping unoccupied cells inside blocks ([`cells`]) when `cells` (and empty-space
/// skipping) is on: the tests compare the two.
pub(crate) fn render_with(
    scene: &MultiresScene,
    camera: &Camera,
    p: &RenderParams,
    progress: &dyn Progress,
    cells: bool,
) -> Result<(Image, RenderStats)> {
    p.validate()?;
    let mr = scene.volume;
    let vol = mr.info();
    if scene.atlas.index().len() != mr.layout().block_count() {
        return Err(CoreError::InvalidParameter("an atlas of another volume".into()));
    }
    match scene.illum {
        Some(MultiresIllum::Grid(i)) => {
            i.validate()?;
            p.check_illumination(Some(i.channels))?;
        }
        Some(MultiresIllum::Blocks(d)) => {
            if d.len() != scene.atlas.data().len() {
                return Err(CoreError::InvalidParameter(
                    "a block illumination volume must hold one channel per atlas sample".into(),
                ));
            }
            p.check_illumination(Some(1))?;
        }
        None => p.check_illumination(None)?,
    }
    let geo = &vol.geometry;
    let (_, _, forward) = camera.basis();
    let to_light = match p.light {
        Light::Headlight => -forward,
        Light::Directional { direction } => direction.normalize(),
    }
    .as_vec3();
    let ctx = march::MarchCtx::new(scene, p, to_light, cells)?;
    let rays = camera.rays(p.width, p.height);
    let d = vol.dims;
    let box_max = Vec3::new((d[0] - 1) as f32, (d[1] - 1) as f32, (d[2] - 1) as f32);
    let screen = screen_rect(&rays, geo, Some((Vec3::ZERO, box_max)), p.width, p.height);
    cast_tiles(&rays, geo, p, screen, &[], progress, |ray: &IndexRay, _| ctx.cast(ray))
}

#[cfg(test)]
mod tests;
