//! Local ambient occlusion on the multiresolution volume (Hernell, Ljung, Ynnerman, VG 2007
//! §4–5; TECHNIQUES.md §3–4): "LAO … run[s] on this packed volume: fewer samples where
//! occlusion is low".
//!
//! The LAO values are stored in the atlas's own slots, one per atlas sample, so a block at
//! level `l` gets `(B/2ˡ)³` values: fewer where the data are coarse. Each is Hernell's
//! integral (2007 eq. 1–2, discretised as [`lumivol_core::illum::lao`] says) at that sample's
//! voxel-index position,
//!
//! ```text
//! I_k(x) = Σ_{m<M} (1/M)·(1 + c_{E,m})·Π_{i<m}(1 − α_i),    I(x) = I_bias + (1/K)·Σ_k w_k·I_k(x)
//! ```
//!
//! with the same directions ([`directions`]), weights, start offset `a`, spacing
//! `Δ = (R_Ω − a)/M`, emission and opacity correction as the full-resolution pass (τ's tables
//! are the pass's own `Tables`), the data reconstructed by [`MultiresSampler::sample`]
//! (interblock interpolation, Ljung 2006) instead of trilinearly from the voxels. With every
//! block at level 0 and [`Interblock::Blend`] that reconstruction *is* the trilinear one, so
//! the values are the full-resolution LAO at the voxels (tested).
//! [`lumivol_core::illum::lao::LaoParams::resolution`] is not used: the block levels decide the
//! resolution. The result renders as [`super::MultiresIllum::Blocks`].
//!
//! Empty blocks (τ leaves them transparent; the selection keeps them at 1³) get their one
//! sample's LAO like any other block rather than 1: rays skip them, but their neighbours'
//! samples near the shared face blend with that value (interblock interpolation), and the air
//! beside a surface is occluded too. It costs one LAO evaluation per empty block.
//!
//! ## Adaptive sampling along the LAO rays ([`March::Adaptive`])
//! Where a ray's sample falls in a block at level `l ≥ 1`, whose samples are `2ˡ` voxels
//! apart, the next `n = ⌊2ˡ/(Δ·|v|)⌋` samples (`|v|` voxels per reference length along the
//! direction; at most the samples left) are taken as one: reconstructed once at the middle of
//! the group, the group's opacity corrected to its length (`(1 − α_Δ)ⁿ`), its emission summed
//! in closed form (`Σ_{j<n} (1 − α_Δ)ʲ`). Level-0 blocks are sampled at every `Δ`, so the
//! result at full resolution is unchanged. A sample in a block whose bordered value range τ
//! maps to no attenuation and no emission is counted as lit without reconstructing it (Ljung's
//! empty blocks; exact at level 0, where every sample in a block lies in that range).
//! [`March::Uniform`] takes all `M` samples everywhere: the definition, to measure against.
//!
//! ## Incremental updates ([`BlockLao::update`])
//! A budget change (same τ, same parameters) changes the levels of some blocks
//! ([`lumivol_core::multires::Atlas::update`]). [`BlockLao`] keeps the atlas index its values
//! were computed for and recomputes only the blocks whose level changed ([`Reach::Changed`]),
//! or those and every block whose LAO rays reach a changed block ([`Reach::Dependent`], exactly
//! the from-scratch result: a block's occlusion is sampled through its neighbours' levels).
//! Blocks that only moved (a repacked atlas) are copied. A τ change changes the occlusion
//! everywhere, so [`BlockLao::update`] recomputes every block when τ's tables differ from the
//! ones the values were computed with.

use super::recon::Recon;
use super::slots::fill_blocks;
use super::MultiresSampler;
use crate::illum::lao::tables::{Grids, Tables};
use glam::DVec3;
use lumivol_core::illum::lao::{directions, LaoParams};
use lumivol_core::multires::{Atlas, MultiresVolume, MAX_LEVELS};
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use lumivol_core::{CoreError, Result};

/// How the rays of the passes on blocks are sampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum March {
    /// Every sample at the pass's own spacing, in every block (the definition).
    Uniform,
    /// Fewer, longer samples (opacity corrected) in coarse blocks; transparent blocks counted
    /// without reconstructing the data (Ljung 2006b).
    #[default]
    Adaptive,
}

/// Which blocks [`BlockLao::update`] recomputes after a budget change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Reach {
    /// Only the blocks whose level changed: the others keep values sampled through their
    /// neighbours' previous levels.
    #[default]
    Changed,
    /// The blocks whose level changed and every block whose LAO rays (radius `R_Ω`) and
    /// interpolation reach one of them: the from-scratch result.
    Dependent,
}

/// The LAO of every atlas sample ([`BlockLao::values`], one per `atlas.data()` sample) with
/// [`March::Adaptive`]; see the module documentation. Equivalent to
/// [`BlockLao::compute`]`(…).into_values()`.
pub fn lao_blocks(
    mr: &MultiresVolume,
    atlas: &Atlas,
    lut: &TfLut,
    params: &LaoParams,
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    lao_blocks_with(mr, atlas, lut, params, March::Adaptive, progress)
}

/// [`lao_blocks`] with the rays sampled by `march`.
pub fn lao_blocks_with(
    mr: &MultiresVolume,
    atlas: &Atlas,
    lut: &TfLut,
    params: &LaoParams,
    march: March,
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    Ok(BlockLao::compute(mr, atlas, lut, params, march, progress)?.into_values())
}

/// [`lao_blocks_with`] by the readable definition: every sample reconstructed by
/// [`MultiresSampler::sample`] at its position computed from the formula, no early exit. The
/// specification the fast path ([`lao_blocks_with`]) is tested against; about 10× slower.
pub fn lao_blocks_gather(
    mr: &MultiresVolume,
    atlas: &Atlas,
    lut: &TfLut,
    params: &LaoParams,
    march: March,
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    let tables = check(mr, atlas, lut, params)?;
    let kernel = Kernel::new(mr, atlas, &tables, params, march)?;
    progress.start("lao blocks", atlas.index().len() as u64);
    let r = kernel.fill_with(None, |_| true, progress, |x| kernel.at_gather(x));
    progress.finish();
    Ok(r?.0)
}

/// LAO values in an atlas's slots together with the index, τ and parameters they were
/// computed for, so that a budget change recomputes only what it changed.
#[derive(Debug, Clone)]
pub struct BlockLao {
    params: LaoParams,
    march: March,
    tables: Tables,
    values: Vec<f32>,
    index: Vec<[u32; 2]>,
    recomputed: usize,
}

impl BlockLao {
    /// Computes every block's LAO (a progress stage `"lao blocks"` of one unit per block;
    /// cancellable between blocks). Errors: invalid parameters, an atlas of another volume, an
    /// empty lookup table.
    pub fn compute(
        mr: &MultiresVolume,
        atlas: &Atlas,
        lut: &TfLut,
        params: &LaoParams,
        march: March,
        progress: &dyn Progress,
    ) -> Result<BlockLao> {
        let tables = check(mr, atlas, lut, params)?;
        let kernel = Kernel::new(mr, atlas, &tables, params, march)?;
        progress.start("lao blocks", atlas.index().len() as u64);
        let r = kernel.fill(None, |_| true, progress);
        progress.finish();
        let (values, recomputed) = r?;
        Ok(BlockLao { params: *params, march, tables, values, index: atlas.index().to_vec(), recomputed })
    }

    /// Brings the values to `atlas` (the same atlas after [`Atlas::update`], or one packed anew
    /// for another budget) under `lut`: blocks at the level they were computed for are kept
    /// (copied where the atlas moved them), the others recomputed with `reach`'s dependents.
    /// If τ's tables differ from those of the last computation, every block is recomputed (τ
    /// changes the occlusion everywhere). Returns the number of blocks recomputed; a
    /// progress stage `"lao blocks"` of that many units. Errors as [`BlockLao::compute`]; on a
    /// cancellation the values are left as they were.
    pub fn update(
        &mut self,
        mr: &MultiresVolume,
        atlas: &Atlas,
        lut: &TfLut,
        reach: Reach,
        progress: &dyn Progress,
    ) -> Result<usize> {
        let tables = check(mr, atlas, lut, &self.params)?;
        let index = atlas.index();
        if index.len() != self.index.len() {
            return Err(CoreError::InvalidParameter("an atlas of another volume".into()));
        }
        let same_tf = tables.trans == self.tables.trans && tables.glow == self.tables.glow;
        let level = |e: [u32; 2]| e[1] & 0xff;
        // Step 1: the blocks whose level changed (all of them after a τ change).
        let changed: Vec<bool> =
            index.iter().zip(&self.index).map(|(&n, &o)| !same_tf || level(n) != level(o)).collect();
        let kernel = Kernel::new(mr, atlas, &tables, &self.params, self.march)?;
        let redo = match reach {
            Reach::Changed => changed.clone(),
            Reach::Dependent => kernel.dependents(&changed),
        };
        // Step 2: the kept blocks' values at their (possibly new) offsets.
        let lay = mr.layout();
        let mut kept = vec![0f32; atlas.data().len()];
        for (b, (&n, &o)) in index.iter().zip(&self.index).enumerate() {
            if !redo[b] {
                let len = atlas.layout().slot_samples(lay.samples(level(n) as usize));
                let (src, dst) = (o[0] as usize, n[0] as usize);
                kept[dst..dst + len].copy_from_slice(&self.values[src..src + len]);
            }
        }
        // Step 3: the others anew.
        let count = redo.iter().filter(|&&r| r).count();
        progress.start("lao blocks", count as u64);
        let r = kernel.fill(Some(&kept), |b| redo[b], progress);
        progress.finish();
        let (values, recomputed) = r?;
        self.tables = tables;
        self.values = values;
        self.index = index.to_vec();
        self.recomputed = recomputed;
        Ok(recomputed)
    }

    /// One LAO value per atlas sample (freed slots hold 0).
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// The values, taken.
    pub fn into_values(self) -> Vec<f32> {
        self.values
    }

    /// The atlas index the values were computed for.
    pub fn index(&self) -> &[[u32; 2]] {
        &self.index
    }

    /// Blocks recomputed by the last [`BlockLao::compute`] or [`BlockLao::update`].
    pub fn recomputed(&self) -> usize {
        self.recomputed
    }

    /// The parameters.
    pub fn params(&self) -> &LaoParams {
        &self.params
    }
}

fn check(mr: &MultiresVolume, atlas: &Atlas, lut: &TfLut, params: &LaoParams) -> Result<Tables> {
    params.validate()?;
    if atlas.index().len() != mr.layout().block_count() {
        return Err(CoreError::InvalidParameter("an atlas of another volume".into()));
    }
    if lut.rgba.is_empty() || lut.rgba.len() != lut.emission.len() {
        return Err(CoreError::InvalidTransferFunction("empty or inconsistent lookup table".into()));
    }
    Ok(Tables::new(lut, params.spacing(), params.emission))
}

/// What every LAO ray of one computation shares.
struct Kernel<'a> {
    mr: &'a MultiresVolume,
    atlas: &'a Atlas,
    s: MultiresSampler<'a>,
    tables: &'a Tables,
    params: LaoParams,
    /// Per direction: the index displacement per reference length, the weight, and its length
    /// in voxels.
    dirs: Vec<(DVec3, f32, f64)>,
    /// Per direction, what the fast path precomputes ([`Ray`]).
    rays: Vec<Ray>,
    /// The atlas's slots, decoded, flagged with `clear`.
    recon: Recon<'a>,
    /// Per block: τ maps its bordered range to no attenuation and no emission.
    clear: Vec<bool>,
    march: March,
    /// The data box's upper corner (n − 1 per axis).
    max: DVec3,
}

impl<'a> Kernel<'a> {
    fn new(
        mr: &'a MultiresVolume,
        atlas: &'a Atlas,
        tables: &'a Tables,
        params: &LaoParams,
        march: March,
    ) -> Result<Kernel<'a>> {
        let grids = Grids::new(mr.volume(), params)?;
        let dirs: Vec<(DVec3, f32, f64)> = directions(params.directions)
            .into_iter()
            .map(|(d, w)| {
                let v = grids.data_step(d);
                (v, w as f32, v.length())
            })
            .collect();
        let clear: Vec<bool> = mr.stats().iter().map(|s| tables.empty(s.range[0], s.range[1])).collect();
        let recon = Recon::new(mr, atlas, |b| clear[b])?;
        let d = mr.layout().dims;
        let rays = Ray::all(&dirs, params);
        Ok(Kernel {
            mr,
            atlas,
            s: MultiresSampler::new(mr, atlas),
            tables,
            params: *params,
            dirs,
            rays,
            recon,
            clear,
            march,
            max: DVec3::new((d[0] - 1) as f64, (d[1] - 1) as f64, (d[2] - 1) as f64),
        })
    }

    fn fill(
        &self,
        kept: Option<&[f32]>,
        want: impl Fn(usize) -> bool + Sync,
        progress: &dyn Progress,
    ) -> Result<(Vec<f32>, usize)> {
        self.fill_with(kept, want, progress, |x| self.at(x))
    }

    fn fill_with(
        &self,
        kept: Option<&[f32]>,
        want: impl Fn(usize) -> bool + Sync,
        progress: &dyn Progress,
        at: impl Fn([f32; 3]) -> f32 + Sync,
    ) -> Result<(Vec<f32>, usize)> {
        fill_blocks(
            self.mr.layout(),
            self.atlas,
            kept,
            0.0,
            want,
            |_, pos| pos.iter().map(|p| at(*p)).collect(),
            progress,
        )
    }

    /// [`Kernel::at_gather`], fast: the sample positions from each direction's table of
    /// offsets ([`Ray`]), the reconstruction by [`Recon`] (the same values as
    /// [`MultiresSampler::sample`]), the home block found once where the adaptive march's
    /// block test and the sample share a position, and a ray left as soon as its
    /// transmittance is exactly 0 (every later term is then `0·G = 0`). The same sum in the
    /// same order as the definition, so the same value.
    fn at(&self, x: [f32; 3]) -> f32 {
        let x = DVec3::new(x[0] as f64, x[1] as f64, x[2] as f64);
        let m = self.params.samples;
        let inv_m = 1.0 / m as f32;
        let trans = &self.tables.trans[..];
        let glow = self.tables.glow.as_deref();
        let adaptive = self.march == March::Adaptive;
        let r = &self.recon;
        let at = |o: DVec3| (x + o).clamp(DVec3::ZERO, self.max).as_vec3().to_array();
        let mut total = 0f32;
        for (&(_, w, _), ray) in self.dirs.iter().zip(&self.rays) {
            let (mut sum, mut t) = (0f32, 1f32);
            let mut i = 0usize;
            while i < m {
                // Step 1: the block of sample i; clear blocks add the light as is, coarse ones
                // take the next n samples as one (Kernel::at_gather, steps 2–3).
                let mut n = 1usize;
                let raw = if adaptive {
                    let p = at(ray.off[2 * i + 1]);
                    let (b, bi) = r.home(p);
                    let slot = r.slot(bi);
                    if slot.clear {
                        sum += t;
                        i += 1;
                        continue;
                    }
                    n = ray.group[slot.level as usize].min(m - i);
                    if n == 1 {
                        r.sample_home(b, slot, p)
                    } else {
                        r.sample(at(ray.off[2 * i + n]))
                    }
                } else {
                    r.sample(at(ray.off[2 * i + 1]))
                };
                let e = self.tables.index(raw);
                let (bt, g) = (trans[e], glow.map_or(1.0, |g| g[e]));
                for _ in 0..n {
                    sum += t * g;
                    t *= bt;
                }
                i += n;
                if t == 0.0 {
                    break;
                }
            }
            total += w * (sum * inv_m);
        }
        self.params.bias as f32 + total / self.dirs.len() as f32
    }

    /// `I(x) = I_bias + (1/K)·Σ_k w_k·I_k(x)` at voxel-index position `x` (Hernell 2007 eq. 2):
    /// the readable definition.
    fn at_gather(&self, x: [f32; 3]) -> f32 {
        let x = DVec3::new(x[0] as f64, x[1] as f64, x[2] as f64);
        let (m, a, delta) = (self.params.samples, self.params.offset, self.params.spacing());
        let inv_m = 1.0 / m as f32;
        let trans = &self.tables.trans;
        let glow = self.tables.glow.as_deref();
        let adaptive = self.march == March::Adaptive;
        let mut total = 0f32;
        for &(v, w, vlen) in &self.dirs {
            // Step 1: walk the samples outwards, attenuating the light of each by those before
            // (Hernell 2007 eq. 1, the left Riemann sum of lumivol_core::illum::lao).
            let (mut sum, mut t) = (0f32, 1f32);
            let mut i = 0usize;
            while i < m {
                let mut n = 1usize;
                if adaptive {
                    // Step 2: the block of sample i: transparent blocks add their light as is;
                    // coarse blocks take the next n samples as one.
                    let p = (x + v * (a + (i as f64 + 0.5) * delta)).clamp(DVec3::ZERO, self.max);
                    let b = self.s.block_of(p.as_vec3().to_array());
                    if self.clear[self.s.layout().linear(b)] {
                        sum += t;
                        i += 1;
                        continue;
                    }
                    let (l, _) = self.s.level_of(b);
                    if l > 0 {
                        let k = ((1u32 << l) as f64 / (delta * vlen)).floor() as usize;
                        n = k.clamp(1, m - i);
                    }
                }
                // Step 3: one reconstruction at the middle of the n samples, τ's opacity
                // corrected to Δ, raised to n for the group's length.
                let p = (x + v * (a + (i as f64 + 0.5 * n as f64) * delta)).clamp(DVec3::ZERO, self.max);
                let e = self.tables.index(self.s.sample(p.as_vec3().to_array()));
                let (bt, g) = (trans[e], glow.map_or(1.0, |g| g[e]));
                for _ in 0..n {
                    sum += t * g;
                    t *= bt;
                }
                i += n;
            }
            // Step 4: the mean over the samples, weighted.
            total += w * (sum * inv_m);
        }
        // Step 5: the mean over the directions, plus the bias.
        self.params.bias as f32 + total / self.dirs.len() as f32
    }

    /// The blocks that are `changed` or whose LAO rays and their interpolation reach a changed
    /// block: a block `b` reads block `c` where a sample position of `b` (within half a block
    /// of `b`'s box, the padded border) plus a ray offset (at most `R_Ω·|v_a|` along axis `a`)
    /// lies within half a block of `c`'s box (interblock interpolation blends the blocks whose
    /// centres surround a position). In block units: `|b_a − c_a| < R_Ω·max|v_a|/B + 2`.
    fn dependents(&self, changed: &[bool]) -> Vec<bool> {
        let lay = self.mr.layout();
        let bs = lay.block as f64;
        let reach = [0, 1, 2].map(|a| {
            let r = self.dirs.iter().map(|(v, _, _)| v[a].abs()).fold(0.0, f64::max) * self.params.radius;
            ((r / bs + 2.0).ceil() as i64 - 1).max(0)
        });
        let g = lay.grid.map(|n| n as i64);
        let mut out = vec![false; changed.len()];
        for (c, _) in changed.iter().enumerate().filter(|(_, &ch)| ch) {
            let cc = lay.coords(c).map(|v| v as i64);
            for z in (cc[2] - reach[2]).max(0)..=(cc[2] + reach[2]).min(g[2] - 1) {
                for y in (cc[1] - reach[1]).max(0)..=(cc[1] + reach[1]).min(g[1] - 1) {
                    for x in (cc[0] - reach[0]).max(0)..=(cc[0] + reach[0]).min(g[0] - 1) {
                        out[lay.linear([x as usize, y as usize, z as usize])] = true;
                    }
                }
            }
        }
        out
    }
}

/// What the fast path precomputes per direction.
struct Ray {
    /// `v·(a + (j/2)·Δ)` for `j = 0 ..= 2M`: sample `i`'s offset is `off[2i + 1]`, the middle
    /// of the group of `n` samples from `i` is `off[2i + n]` (the definition's
    /// `v·(a + (i + ½n)·Δ)`, the same f64 operations).
    off: Vec<DVec3>,
    /// Per level `l`, the samples the adaptive march takes as one (≥ 1, before the cut at the
    /// samples left): `⌊2ˡ/(Δ·|v|)⌋`, 1 at level 0.
    group: [usize; MAX_LEVELS],
}

impl Ray {
    fn all(dirs: &[(DVec3, f32, f64)], params: &LaoParams) -> Vec<Ray> {
        let (m, a, delta) = (params.samples, params.offset, params.spacing());
        dirs.iter()
            .map(|&(v, _, vlen)| Ray {
                off: (0..=2 * m).map(|j| v * (a + (j as f64 * 0.5) * delta)).collect(),
                group: std::array::from_fn(|l| {
                    if l == 0 {
                        1
                    } else {
                        (((1u32 << l) as f64 / (delta * vlen)).floor() as usize).max(1)
                    }
                }),
            })
            .collect()
    }
}
