//! The direct light of one light (Hernell et al. 2008, §3–4): local piecewise integration,
//! global attenuation by chaining segments, the improved direct light.

use super::medium::{trilinear_grid, Grids, Light, Medium};
use super::slices;
use glam::DVec3;
use lumivol_core::illum::glp::{GlpParams, MIN_TRANSMITTANCE};
use lumivol_core::progress::Progress;
use lumivol_core::{Result, Voxel};

/// Step 1, local piecewise integration: for every light voxel `x`,
/// `T_lp(x) = 1 − α_lp(x) = Π_{n<M} (1 − α(n))` over the segment `[0, min(L, D(x))]` toward
/// the light, `M` samples `Δ = L/M` apart at the data's full resolution (Hernell 2008 eq. 3;
/// TECHNIQUES.md §5). One progress unit per slice of the light grid.
pub(crate) fn local_integration<T: Voxel>(
    medium: &Medium<T>,
    grids: &Grids,
    light: &Light,
    params: &GlpParams,
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    let (len, step) = (params.segment_length, params.spacing());
    let table = medium.table(step);
    let [g0, g1, _] = grids.g;
    let mut t_lp = vec![0f32; grids.light_voxels()];
    slices(&mut t_lp, g0 * g1, progress, |k, slice| {
        for (idx, t) in slice.iter_mut().enumerate() {
            let x = grids.light_voxel(idx % g0, idx / g0, k);
            let (v, end) = light.ray(grids, x);
            *t = medium.transmittance(x, v, end.min(len), step, &table);
        }
    })?;
    Ok(t_lp)
}

/// Step 2, global attenuation: `1 − α_g(s_1) = Π_{i≥1} (1 − α_lp(s_i))`, the segments
/// `s_i = x + i·L·ω` placed end to end from the end of `x`'s own segment to where the ray ends
/// (`i·L < D(x)`), `T_lp` interpolated trilinearly in the light grid (Hernell 2008 eq. 4). Stops
/// once the product is below [`MIN_TRANSMITTANCE`].
#[inline]
pub(crate) fn global_attenuation(t_lp: &[f32], grids: &Grids, light: &Light, x: DVec3) -> f32 {
    let (v, end) = light.ray(grids, x);
    let len = grids.segment;
    let mut t = 1f32;
    let mut i = 1usize;
    while (i as f64) * len < end {
        let s = x + v * (i as f64 * len);
        let [tl] = trilinear_grid::<1>(t_lp, grids.g, s / grids.r);
        t *= tl;
        if t < MIN_TRANSMITTANCE {
            break;
        }
        i += 1;
    }
    t
}

/// Step 3, the improved direct light: `I_d(s_0) = I_0·c·(1 − α_g(s_1))·(1 − α_lp(s_0))`
/// (Hernell 2008 eq. 5), added to the RGB light volume `rgb` (3 floats per light voxel). One
/// progress unit per slice.
pub(crate) fn direct_light(
    t_lp: &[f32],
    grids: &Grids,
    light: &Light,
    rgb: &mut [f32],
    progress: &dyn Progress,
) -> Result<()> {
    let [g0, g1, _] = grids.g;
    let c = light.radiance;
    slices(rgb, 3 * g0 * g1, progress, |k, slice| {
        let base = k * g0 * g1;
        for (idx, px) in slice.chunks_exact_mut(3).enumerate() {
            let x = grids.light_voxel(idx % g0, idx / g0, k);
            let local = t_lp[base + idx];
            if local == 0.0 {
                continue;
            }
            let d = local * global_attenuation(t_lp, grids, light, x);
            for (o, ci) in px.iter_mut().zip(c) {
                *o += ci * d;
            }
        }
    })
}
