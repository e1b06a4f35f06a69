//! The direct light of one light (Hernell et al. 2008, §3–4): local piecewise integration,
//! global attenuation by chaining segments, the improved direct light.

use super::medium::{cell, Grids, Light, Medium};
use super::slices;
use glam::DVec3;
use lumivol_core::illum::glp::{GlpParams, MIN_TRANSMITTANCE};
use lumivol_core::interp;
use lumivol_core::progress::Progress;
use lumivol_core::{Result, Voxel};
use rayon::prelude::*;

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
) -> Result<LocalVolume> {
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
    Ok(LocalVolume::new(t_lp, grids.g))
}

/// The light grid of `T_lp = 1 − α_lp`, with a bit per cell set where all 8 corners are 1
/// (nothing attenuates there), so that chaining through empty space skips the interpolation
/// (which would give exactly 1).
pub(crate) struct LocalVolume {
    /// `T_lp` per light voxel, x fastest.
    pub t: Vec<f32>,
    g: [usize; 3],
    clear: Vec<u64>,
}

impl LocalVolume {
    fn new(t: Vec<f32>, g: [usize; 3]) -> LocalVolume {
        let c = g.map(|n| n - 1);
        let (sy, sz) = (g[0], g[0] * g[1]);
        let one = |k: usize| t.get(k).is_some_and(|&v| v == 1.0);
        let bits: Vec<bool> = (0..c[0] * c[1] * c[2])
            .into_par_iter()
            .map(|i| {
                let k = i % c[0] + sy * ((i / c[0]) % c[1]) + sz * (i / (c[0] * c[1]));
                [0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1].iter().all(|&o| one(k + o))
            })
            .collect();
        let mut clear = vec![0u64; bits.len().div_ceil(64)];
        for (i, _) in bits.iter().enumerate().filter(|(_, &b)| b) {
            clear[i >> 6] |= 1 << (i & 63);
        }
        LocalVolume { t, g, clear }
    }

    /// `T_lp` at light-grid position `p` (clamped into the grid), trilinearly.
    #[inline]
    pub fn at(&self, p: DVec3) -> f32 {
        let g = self.g;
        let (c, f) = cell(g, p);
        let ci = c[0] + (g[0] - 1) * (c[1] + (g[1] - 1) * c[2]);
        if self.clear.get(ci >> 6).is_some_and(|w| (w >> (ci & 63)) & 1 != 0) {
            return 1.0;
        }
        let (sy, sz) = (g[0], g[0] * g[1]);
        let k = c[0] + sy * c[1] + sz * c[2];
        // The order `local_at` in `glp.wgsl` mirrors.
        interp::lerp_xyz(interp::corner_offsets(sy, sz).map(|o| self.t.get(k + o).copied().unwrap_or(1.0)), f)
    }
}

/// Step 2, global attenuation: `1 − α_g(s_1) = Π_{i≥1} (1 − α_lp(s_i))`, the segments
/// `s_i = x + i·L·ω` placed end to end from the end of `x`'s own segment to where the ray ends
/// (`i·L < D(x)`), `T_lp` interpolated trilinearly in the light grid (Hernell 2008 eq. 4). Stops
/// once the product is below [`MIN_TRANSMITTANCE`].
#[inline]
pub(crate) fn global_attenuation(t_lp: &LocalVolume, grids: &Grids, light: &Light, x: DVec3) -> f32 {
    let (v, end) = light.ray(grids, x);
    let len = grids.segment;
    // In light-grid index space: s_i = x/r + i·(L·v/r).
    let (p0, dp) = (x / grids.r, v * len / grids.r);
    let mut t = 1f32;
    let mut i = 1usize;
    while (i as f64) * len < end {
        t *= t_lp.at(p0 + dp * i as f64);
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
    t_lp: &LocalVolume,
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
            let local = t_lp.t[base + idx];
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
