//! The direct light of global light propagation on the multiresolution volume (Hernell, Ljung,
//! Ynnerman, VG 2008; TECHNIQUES.md §4–5): "light propagation run[s] on this packed volume".
//!
//! One value per atlas sample, in the atlas's slots (fewer values where the data are coarse),
//! rendered as [`super::MultiresIllum::Blocks`]: at each sample's voxel-index position `x`,
//!
//! ```text
//! L(x) = Σ_lights I_0·c̄·Π_j (1 − α_j)
//! ```
//!
//! the light's transmittance from `x` to where its ray ends (the box's exit, or a point light)
//! as the exp-free discrete product of `crate::illum::glp::reference`'s shadow ray: midpoint
//! samples `Δ = L/M` apart (the GLP segment's own spacing, [`GlpParams::spacing`]), the last
//! one shorter, each sample's opacity corrected to its length (`1 − (1 − α_ref)^len`), so a
//! homogeneous medium gives `(1 − α_ref)^D` exactly, at any level. The data are reconstructed
//! by [`MultiresSampler::sample`]. `c̄` is the mean of the light's RGB colour: the full-resolution
//! light volume is RGB, a block illumination volume one channel, so for white lights `L` is each
//! of its channels.
//!
//! Relation to the full-resolution pass: Hernell's pass splits the ray into segments of length
//! `L`, integrates the first at full resolution and chains the rest through a coarse light grid
//! (`I_d(s_0) = I_0·(1 − α_g(s_1))·(1 − α_lp(s_0))`, 2008 eq. 5). On blocks the multiresolution
//! volume itself is the coarse representation: the ray marches through it with the step of
//! each block's level, so no light grid is needed; what is computed is the quantity both the
//! segment pass and its reference approximate, the transmittance toward the light (at level 0
//! it equals `glp::reference` marched at `Δ`).
//!
//! Adaptive ([`March::Adaptive`]): in a block at level `l ≥ 1` the step is
//! `⌊2ˡ/(Δ·|v|)⌋·Δ`, `|v|` voxels per reference length toward the light; blocks whose bordered
//! value range τ maps to α = 0 are crossed in one step. Not done here: first-order scattering
//! and the ambient term on blocks (`params.scattering` must be `None`).

use super::lao::March;
use super::slots::fill_blocks;
use super::MultiresSampler;
use crate::illum::glp::medium::{Grids, Light};
use glam::DVec3;
use lumivol_core::illum::glp::GlpParams;
use lumivol_core::multires::{Atlas, MultiresVolume};
use lumivol_core::progress::Progress;
use lumivol_core::tf::{correct_opacity, TfLut};
use lumivol_core::{CoreError, Result};

/// The direct light of every atlas sample, [`March::Adaptive`]; see the module documentation.
/// A progress stage `"glp blocks"` of one unit per block, cancellable between blocks. Errors:
/// invalid parameters, scattering requested, an atlas of another volume, an empty lookup table.
pub fn glp_blocks(
    mr: &MultiresVolume,
    atlas: &Atlas,
    lut: &TfLut,
    params: &GlpParams,
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    glp_blocks_with(mr, atlas, lut, params, March::Adaptive, progress)
}

/// [`glp_blocks`] with the rays sampled by `march`.
pub fn glp_blocks_with(
    mr: &MultiresVolume,
    atlas: &Atlas,
    lut: &TfLut,
    params: &GlpParams,
    march: March,
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    params.validate()?;
    if params.scattering.is_some() {
        return Err(CoreError::InvalidParameter(
            "GLP on blocks computes the direct light only: scattering is not available there".into(),
        ));
    }
    if atlas.index().len() != mr.layout().block_count() {
        return Err(CoreError::InvalidParameter("an atlas of another volume".into()));
    }
    if lut.rgba.is_empty() {
        return Err(CoreError::InvalidTransferFunction("empty lookup table".into()));
    }
    let grids = Grids::new(mr.info().dims, &mr.info().geometry, params)?;
    let lights: Vec<(Light, f32)> = params
        .lights
        .iter()
        .map(|l| {
            let c = l.radiance();
            (Light::new(&grids, l), ((c[0] + c[1] + c[2]) / 3.0) as f32)
        })
        .collect();
    let step = params.spacing();
    let table: Vec<f32> = lut.rgba.iter().map(|e| 1.0 - correct_opacity(e[3], step as f32)).collect();
    let clear: Vec<bool> = mr.stats().iter().map(|s| !lut.any_opaque(s.range[0], s.range[1])).collect();
    let s = MultiresSampler::new(mr, atlas);
    let k = Kernel { s, grids: &grids, lut, table, clear, step, adaptive: march == March::Adaptive };
    progress.start("glp blocks", atlas.index().len() as u64);
    let r = fill_blocks(
        mr.layout(),
        atlas,
        None,
        0.0,
        |_| true,
        |_, pos| {
            pos.iter()
                .map(|p| {
                    let x = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                    lights.iter().map(|(l, c)| c * k.transmittance(l, x)).sum()
                })
                .collect()
        },
        progress,
    );
    progress.finish();
    Ok(r?.0)
}

struct Kernel<'a> {
    s: MultiresSampler<'a>,
    grids: &'a Grids,
    lut: &'a TfLut,
    /// `1 − α_Δ` per τ entry.
    table: Vec<f32>,
    /// Per block: τ maps its bordered range to α = 0.
    clear: Vec<bool>,
    step: f64,
    adaptive: bool,
}

impl Kernel<'_> {
    /// `Π_j (1 − α_j)` from `x` toward `light` to where the ray ends.
    fn transmittance(&self, light: &Light, x: DVec3) -> f32 {
        let (v, end) = light.ray(self.grids, x);
        let vlen = v.length();
        let mut t = 1f32;
        let mut s = 0.0;
        while s < end && t > 0.0 {
            // Step 1: the step here: Δ, or with adaptive sampling the block's sample spacing
            // (a transparent block crossed at once).
            let mut len = self.step;
            if self.adaptive {
                let p = x + v * s;
                let b = self.s.block_of(p.as_vec3().to_array());
                if self.clear[self.s.layout().linear(b)] {
                    let exit = self.block_exit(x, v, s, b);
                    s = exit.max(s + self.step);
                    continue;
                }
                let (l, _) = self.s.level_of(b);
                if l > 0 {
                    let n = ((1u32 << l) as f64 / (self.step * vlen)).floor().max(1.0);
                    len = n * self.step;
                }
            }
            // Step 2: the midpoint sample, its opacity corrected to its length (shorter where
            // the ray ends).
            let len = len.min(end - s);
            let p = x + v * (s + 0.5 * len);
            let e = self.lut.index(self.s.sample(p.as_vec3().to_array()));
            t *= if len == self.step {
                self.table[e]
            } else {
                1.0 - correct_opacity(self.lut.rgba[e][3], len as f32)
            };
            s += len;
        }
        t
    }

    /// The ray distance `s' > s` where `x + v·s'` leaves block `b`'s box.
    fn block_exit(&self, x: DVec3, v: DVec3, s: f64, b: [usize; 3]) -> f64 {
        let bs = self.s.layout().block as f64;
        let mut far = f64::INFINITY;
        for a in 0..3 {
            if v[a] == 0.0 {
                continue;
            }
            let lo = b[a] as f64 * bs - 0.5;
            let (t0, t1) = ((lo - x[a]) / v[a], (lo + bs - x[a]) / v[a]);
            far = far.min(t0.max(t1));
        }
        far.max(s)
    }
}
