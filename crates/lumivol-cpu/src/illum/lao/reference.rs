//! The readable specification of one direction: [`reference_direction`] evaluates the core's
//! formula point by point, `M` trilinear samples per LAO voxel.

use super::tables::{Grids, Tables};
use glam::DVec3;
use lumivol_core::clip::Clip;
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::interp;
use lumivol_core::tf::TfLut;
use lumivol_core::{with_voxels, Result, Volume, Voxel};
use rayon::prelude::*;

/// `I_k` of one direction (unweighted, no bias) at every point of the LAO grid, evaluated point
/// by point exactly as the core's formula says: `M` trilinear samples per point. The readable
/// specification the sweep is checked against, and the per-voxel loop a GPU shader runs; slow
/// on the CPU (for tests and small volumes).
pub fn reference_direction(
    volume: &Volume,
    lut: &TfLut,
    params: &LaoParams,
    dir: [f64; 3],
) -> Result<Vec<f32>> {
    reference_direction_clipped(volume, lut, params, &Clip::NONE, dir)
}

/// [`reference_direction`] of the volume clipped by `clip`: a sample outside the kept region
/// neither attenuates nor glows (`B = G = 1`).
pub fn reference_direction_clipped(
    volume: &Volume,
    lut: &TfLut,
    params: &LaoParams,
    clip: &Clip,
    dir: [f64; 3],
) -> Result<Vec<f32>> {
    params.validate()?;
    let grids = Grids::new(volume.dims(), &volume.geometry, params)?;
    let tables = Tables::new(lut, params.spacing(), params.emission);
    let ic = clip.in_index_space(&volume.geometry);
    let v = grids.data_step(dir);
    let steps: Vec<DVec3> = (0..params.samples).map(|i| v * params.sample_distance(i)).collect();
    let [g0, g1, g2] = grids.g;
    let inv_m = 1.0 / params.samples as f32;
    Ok(with_voxels!(volume.data(), data => {
        let data = data.as_slice();
        (0..g0 * g1 * g2)
            .into_par_iter()
            .map(|idx| {
                let p = [idx % g0, (idx / g0) % g1, idx / (g0 * g1)];
                let x = DVec3::new(
                    p[0] as f64 * grids.r[0],
                    p[1] as f64 * grids.r[1],
                    p[2] as f64 * grids.r[2],
                );
                // Step 1: walk the samples outwards, attenuating the light of each by those before.
                let (mut s, mut t) = (0f32, 1f32);
                for off in &steps {
                    let q = (x + *off).to_array();
                    if !ic.keeps(q) {
                        s += t;
                        continue;
                    }
                    let e = tables.index(trilinear(data, grids.n, q));
                    let (b, g) = (tables.trans[e], tables.glow.as_ref().map_or(1.0, |g| g[e]));
                    s += t * g;
                    t *= b;
                }
                // Step 2: the mean over the samples.
                s * inv_m
            })
            .collect()
    }))
}

/// The raw value at data position `p` (clamped into the box `[0, n − 1]³`) by trilinear
/// interpolation across y and z first, then along x ([`interp::lerp_yzx`]): the order the
/// sweep's rows use, which `interpolate` in `lao.wgsl` mirrors.
fn trilinear<T: Voxel>(data: &[T], n: [usize; 3], p: [f64; 3]) -> f32 {
    let (c, f) = interp::cell(p, n);
    let (sy, sz) = (n[0], n[0] * n[1]);
    let k = c[0] + sy * c[1] + sz * c[2];
    let corners = interp::corner_offsets(sy, sz).map(|o| data.get(k + o).map_or(0.0, |v| v.to_f32()));
    interp::lerp_yzx(corners, f.map(|v| v as f32))
}
