//! Global light propagation on the CPU (Hernell, Ljung, Ynnerman, VG 2008; TECHNIQUES.md §5).
//!
//! What is computed is specified in [`lumivol_core::illum::glp`]. [`compute`] runs its steps,
//! each a function of its own with the names a WGSL port will carry:
//!
//! 1. [`direct::local_integration`]: per light voxel, `T_lp = 1 − α_lp` over one segment of
//!    length `L` toward the light, `M` trilinear samples of the full-resolution data.
//! 2. [`direct::global_attenuation`]: per light voxel, the segments chained through the light
//!    grid, `1 − α_g(s_1) = Π_{i≥1} T_lp(s_i)`, each `T_lp(s_i)` interpolated trilinearly.
//! 3. [`direct::direct_light`]: `I_d = I_0·c·(1 − α_g(s_1))·(1 − α_lp(s_0))`, summed over the
//!    lights into an RGB volume.
//! 4. [`rows::scattering_rows`] (when enabled): the direct light gathered over the
//!    neighbourhood `R_Ω` LAO-style with `I_bias`, added to it, a row of light voxels at a time;
//!    [`scattering_reference`] is the same gather per voxel ([`scatter::scattering`]), the
//!    readable specification the rows are checked against.
//!
//! [`reference`] is the independent specification the pass is checked against: per light
//! voxel, one shadow ray per light marched at full resolution (samples [`REFERENCE_STEP`]
//! apart) all the way to where it ends, no segments and no light grid in between.
//! [`global_ambient`] puts the light volume beside an LAO volume for "global + ambient"
//! shading.
//!
//! ## Cost
//! Step 1 takes `M` data samples per light voxel (fewer where the data's fine bricks are
//! transparent under τ: such a sample is 1 without reconstructing it); step 2 about `D/L`
//! light-grid look-ups (`D` the distance to where the ray ends), stopping where the light has
//! fallen below [`lumivol_core::illum::glp::MIN_TRANSMITTANCE`]; step 4 one data sample per
//! light voxel (the transmittance grid) and then `K·M_s` interpolations in the light and
//! transmittance grids, 8 voxels at a time, where the per-voxel gather reconstructs the data
//! `K·M_s` times; on bonsai 256³ (129³ light grid, K = 16, R_Ω = 8) 0.17 s at M_s = 4 and
//! 0.57 s at M_s = 16 against 11 s for the gather (2 threads). Every voxel depends only on its
//! own position, so slices run in parallel and the result is the same for any thread count.

mod ambient;
pub(crate) mod direct;
pub(crate) mod medium;
mod rows;
pub(crate) mod scatter;

pub use ambient::global_ambient;
pub use lumivol_core::illum::glp::{GlpLight, GlpParams, GlpScattering, LightSource, DEPENDS};

use lumivol_core::clip::Clip;
use lumivol_core::grid::BrickGrid;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::{NoProgress, Progress};
use lumivol_core::tf::TfLut;
use lumivol_core::{with_voxels, CoreError, Result, Volume, Voxel};
use medium::{Grids, Light, Medium};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// The sample spacing of [`reference`]'s shadow rays, in voxels of the smallest spacing.
pub const REFERENCE_STEP: f64 = 0.25;

/// The light volume: RGB light arriving at every voxel of the light grid (`params`'s
/// resolution over the data's world box), the direct light with shadows of every light summed,
/// plus first-order scattering when `params.scattering` is set. A progress stage `"glp"` of
/// one unit per light-grid slice and step; a cancellation returns [`CoreError::Cancelled`].
///
/// `lut` is τ baked over the volume's raw values ([`TfLut::for_volume`]), as for the renderer.
/// Errors: invalid parameters ([`GlpParams::validate`]), a volume with fewer than 2 voxels
/// along an axis, an empty lookup table.
pub fn compute(
    volume: &Volume,
    lut: &TfLut,
    params: &GlpParams,
    progress: &dyn Progress,
) -> Result<IllumVolume> {
    params.validate()?;
    compute_with_grid(volume, &BrickGrid::new(volume), lut, params, progress)
}

/// [`compute`] with the volume's brick grid ([`BrickGrid::new`], which depends on the data
/// only) built once by the caller: building it costs about as much as a whole 32³ light volume
/// of a 256³ volume, and the renderer keeps one anyway. Errors as [`compute`], and
/// [`CoreError::InvalidParameter`] for a grid built for other dimensions.
pub fn compute_with_grid(
    volume: &Volume,
    grid: &BrickGrid,
    lut: &TfLut,
    params: &GlpParams,
    progress: &dyn Progress,
) -> Result<IllumVolume> {
    compute_clipped(volume, grid, lut, params, &Clip::NONE, progress)
}

/// [`compute_with_grid`] over the volume clipped by `clip` (`lumivol_core::clip`): shadows and
/// scattering see only the kept part ([`Medium::clipped`]).
pub fn compute_clipped(
    volume: &Volume,
    grid: &BrickGrid,
    lut: &TfLut,
    params: &GlpParams,
    clip: &Clip,
    progress: &dyn Progress,
) -> Result<IllumVolume> {
    params.validate()?;
    let grids = Grids::new(volume.dims(), &volume.geometry, params)?;
    let lights: Vec<Light> = params.lights.iter().map(|l| Light::new(&grids, l)).collect();
    let units = grids.g[2] * (2 * lights.len() + params.scattering.is_some() as usize);
    progress.start("glp", units as u64);
    let r = with_voxels!(volume.data(), v => {
        let medium = Medium::new(volume, v.as_slice(), lut, grid).map(|m| m.clipped(clip, &volume.geometry));
        medium.and_then(|m| run(&m, &grids, &lights, params, progress))
    });
    progress.finish();
    r
}

fn run<T: Voxel>(
    medium: &Medium<T>,
    grids: &Grids,
    lights: &[Light],
    params: &GlpParams,
    progress: &dyn Progress,
) -> Result<IllumVolume> {
    let mut rgb = crate::zeroed_sum::<f32>(3 * grids.light_voxels());
    for light in lights {
        let t_lp = direct::local_integration(medium, grids, light, params, progress)?;
        direct::direct_light(&t_lp, grids, light, &mut rgb, progress)?;
    }
    if let Some(s) = &params.scattering {
        rgb = rows::scattering_rows(medium, grids, s, &rgb, progress)?;
    }
    Ok(IllumVolume { dims: grids.g, channels: 3, data: rgb, geometry: grids.light_geometry })
}

/// The independent reference for [`compute`]: for every light voxel `x` and light, the shadow
/// ray from `x` toward the light marched at the data's full resolution all the way to where it
/// ends (the box's exit or the point light), by the midpoint rule with samples
/// [`REFERENCE_STEP`] apart (the last one shorter, its opacity corrected to its length):
/// `L(x) = Σ_lights I_0·c·Π_j (1 − α_j)`. No segments, no light grid between `x` and the
/// light. With scattering, the per-voxel gather of [`scattering_reference`]
/// ([`scatter::scattering`]) over this direct light. Slow: `D/Δ` samples per voxel and light.
pub fn reference(volume: &Volume, lut: &TfLut, params: &GlpParams) -> Result<IllumVolume> {
    reference_clipped(volume, lut, params, &Clip::NONE)
}

/// [`reference`] over the volume clipped by `clip`: a shadow-ray sample outside the kept region
/// is transparent.
pub fn reference_clipped(
    volume: &Volume,
    lut: &TfLut,
    params: &GlpParams,
    clip: &Clip,
) -> Result<IllumVolume> {
    params.validate()?;
    let grids = Grids::new(volume.dims(), &volume.geometry, params)?;
    let lights: Vec<Light> = params.lights.iter().map(|l| Light::new(&grids, l)).collect();
    let grid = BrickGrid::new(volume);
    with_voxels!(volume.data(), v => {
        let medium = Medium::new(volume, v.as_slice(), lut, &grid)?.clipped(clip, &volume.geometry);
        let step = REFERENCE_STEP;
        let table = medium.table(step);
        let [g0, g1, _] = grids.g;
        let mut rgb = vec![0f32; 3 * grids.light_voxels()];
        rgb.par_chunks_mut(3).enumerate().for_each(|(i, px)| {
            let x = grids.light_voxel(i % g0, (i / g0) % g1, i / (g0 * g1));
            for light in &lights {
                let (v, end) = light.ray(&grids, x);
                // March from x to the end of the ray: whole steps, then what is left.
                let mut t = 1f32;
                let mut s = 0.0;
                while s < end && t > 0.0 {
                    let len = step.min(end - s);
                    t *= medium.sample(x + v * (s + 0.5 * len), len, step, &table);
                    s += step;
                }
                for (o, c) in px.iter_mut().zip(light.radiance) {
                    *o += c * t;
                }
            }
        });
        if let Some(s) = &params.scattering {
            rgb = scatter::scattering(&medium, &grids, s, &rgb, &NoProgress)?;
        }
        Ok(IllumVolume { dims: grids.g, channels: 3, data: rgb, geometry: grids.light_geometry })
    })
}

/// The scattering of `params.scattering` gathered per voxel by brute force over the direct light
/// `direct` (a light volume of `params`'s grid, e.g. [`compute`] without scattering):
/// `I_d + I_s` exactly as [`lumivol_core::illum::glp`] writes it, `K·M_s` data and light-grid
/// samples per voxel. The reference [`compute`]'s rows are tested against; slow.
/// Errors: as [`compute`], [`CoreError::InvalidParameter`] without scattering parameters or for
/// a `direct` volume of another grid or channel count.
pub fn scattering_reference(
    volume: &Volume,
    lut: &TfLut,
    params: &GlpParams,
    direct: &IllumVolume,
) -> Result<IllumVolume> {
    params.validate()?;
    let s = params.scattering.as_ref().ok_or_else(|| {
        CoreError::InvalidParameter("scattering_reference needs scattering parameters".into())
    })?;
    let grids = Grids::new(volume.dims(), &volume.geometry, params)?;
    if direct.dims != grids.g || direct.channels != 3 || direct.data.len() != 3 * grids.light_voxels() {
        return Err(CoreError::InvalidParameter(format!(
            "the direct light ({:?}, {} channels) is not an RGB volume of the {:?} light grid",
            direct.dims, direct.channels, grids.g
        )));
    }
    let grid = BrickGrid::new(volume);
    with_voxels!(volume.data(), v => {
        let medium = Medium::new(volume, v.as_slice(), lut, &grid)?;
        let data = scatter::scattering(&medium, &grids, s, &direct.data, &NoProgress)?;
        Ok(IllumVolume { dims: grids.g, channels: 3, data, geometry: grids.light_geometry })
    })
}

/// Runs `f(k, slice)` over the slices of `out` (`len` floats each) in parallel, one progress
/// unit per slice; once cancelled, the remaining slices are skipped and the result is
/// [`CoreError::Cancelled`].
fn slices(
    out: &mut [f32],
    len: usize,
    progress: &dyn Progress,
    f: impl Fn(usize, &mut [f32]) + Sync,
) -> Result<()> {
    let cancelled = AtomicBool::new(false);
    out.par_chunks_mut(len.max(1)).enumerate().for_each(|(k, slice)| {
        if cancelled.load(Ordering::Relaxed) || progress.cancelled() {
            cancelled.store(true, Ordering::Relaxed);
            return;
        }
        f(k, slice);
        progress.advance(1);
    });
    if cancelled.load(Ordering::Relaxed) {
        return Err(CoreError::Cancelled);
    }
    Ok(())
}
