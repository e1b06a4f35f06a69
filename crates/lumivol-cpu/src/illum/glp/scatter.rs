//! First-order scattering (Hernell et al. 2008, §5): the direct light gathered over a
//! spherical neighbourhood the way local ambient occlusion gathers emission (Hernell 2007
//! eq. 1–2; [`lumivol_core::illum::lao`]), with the direct light `I_d` in place of `1 + c_E`.

use super::medium::{trilinear_grid, Grids, Medium};
use super::slices;
use glam::DVec3;
use lumivol_core::illum::glp::GlpScattering;
use lumivol_core::illum::lao::directions;
use lumivol_core::progress::Progress;
use lumivol_core::{Result, Voxel};

/// Step 4, scattering: for every light voxel `x`,
/// `I_s(x) = I_bias + (1/K)·Σ_k Σ_{m<M_s} (1/M_s)·I_d(x + s_m·d_k)·Π_{i<m}(1 − α_{k,i})`,
/// `s_m = a + (m + ½)Δ_s`, the LAO direction set `d_k`, `α` τ's opacity corrected to `Δ_s`
/// (nothing outside the data's box attenuates), `I_d` interpolated trilinearly in `direct`
/// (RGB per light voxel, clamped to the grid's box). Returns `I_d + I_s` per channel. One
/// progress unit per slice.
pub(crate) fn scattering<T: Voxel>(
    medium: &Medium<T>,
    grids: &Grids,
    params: &GlpScattering,
    direct: &[f32],
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    let step = params.spacing();
    let table = medium.table(step);
    let dirs = data_directions(grids, params);
    let dist: Vec<f64> = (0..params.samples).map(|m| params.sample_distance(m)).collect();
    let top = DVec3::new((grids.n[0] - 1) as f64, (grids.n[1] - 1) as f64, (grids.n[2] - 1) as f64);
    let inside = |p: DVec3| p.cmpge(DVec3::ZERO).all() && p.cmple(top).all();
    let norm = 1.0 / (params.directions * params.samples) as f32;
    let bias = params.bias as f32;
    let [g0, g1, _] = grids.g;
    let mut out = vec![0f32; direct.len()];
    slices(&mut out, 3 * g0 * g1, progress, |k, slice| {
        let base = 3 * k * g0 * g1;
        for (idx, px) in slice.chunks_exact_mut(3).enumerate() {
            let x = grids.light_voxel(idx % g0, idx / g0, k);
            let mut sum = [0f32; 3];
            for v in &dirs {
                // Walk the samples outwards, the direct light of each attenuated by those
                // before it.
                let mut t = 1f32;
                for &s in &dist {
                    let p = x + *v * s;
                    let l = trilinear_grid::<3>(direct, grids.g, p / grids.r);
                    for (o, li) in sum.iter_mut().zip(l) {
                        *o += t * li;
                    }
                    if inside(p) {
                        t *= medium.sample(p, step, step, &table);
                        if t == 0.0 {
                            break;
                        }
                    }
                }
            }
            for (c, o) in px.iter_mut().enumerate() {
                *o = direct[base + 3 * idx + c] + bias + sum[c] * norm;
            }
        }
    })?;
    Ok(out)
}

/// The gather's directions `d_k` (the LAO direction set) as data-index displacements per
/// reference length: what the per-voxel gather and the rows step along.
pub(super) fn data_directions(grids: &Grids, params: &GlpScattering) -> Vec<DVec3> {
    directions(params.directions).into_iter().map(|(d, _)| grids.data_step(DVec3::from_array(d))).collect()
}
