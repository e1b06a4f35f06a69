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
//! ## How it is computed fast
//! [`Kernel::at_gather`] is the definition ([`lao_blocks_gather`]). The pass itself computes a
//! block at level `l` from a grid of its neighbourhood at spacing `2ˡ` through its slot
//! samples (the reconstruction at the grid points, clamped into the data box, assembled from
//! per-block tiles computed once and shared), so that every ray sample of every slot sample is
//! one trilinear look-up at an offset and with fractions that are the same for all of the
//! block's samples, row by row, and rows whose cells τ maps to nothing are summed without
//! look-ups. With [`March::Adaptive`] a block's rays take its own level's groups of `n`
//! samples everywhere (the definition takes the level of the block each sample falls in). At
//! level 0 the grid holds the voxels and the result is the definition's to rounding (tested);
//! coarse blocks see their neighbourhood at their own resolution (tested against the gather).
//!
//! Measured (128³ ao-scene, B = 16, K = M = R_Ω = 16, 2 threads on a loaded 2-core machine,
//! `examples/lao_blocks_bench`, side by side in one run): before (the gather, adaptive) 4:1
//! 34.4 s, 8:1 16.3 s, 16:1 7.8 s against the full-resolution sweep pass 1.57 s; after 4:1
//! 3.55 s, 8:1 2.05 s, 16:1 0.87 s against 1.22 s. Error against the full-resolution LAO
//! where α > 0: before 8:1 mean 0.0131, max 0.370; after mean 0.0133, max 0.359 (all voxels
//! 0.0091 → 0.0125). Issue 17's target (8:1 three times faster than the full-resolution pass)
//! is not met: the look-ups at level 0 and the tile reconstruction dominate.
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
use lumivol_core::multires::{Atlas, Interblock, MultiresVolume, MAX_LEVELS};
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use lumivol_core::{CoreError, Result};
use std::sync::OnceLock;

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
    /// Per level and block, the reconstruction at the level's grid points in the block
    /// ([`Tile`]), computed on first use and shared by the neighbourhoods that read it.
    tiles: Vec<Vec<OnceLock<Tile>>>,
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
        let grids = Grids::new(mr.info().dims, &mr.info().geometry, params)?;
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
            tiles: (0..mr.layout().levels)
                .map(|_| (0..mr.layout().block_count()).map(|_| OnceLock::new()).collect())
                .collect(),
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
        fill_blocks(self.mr.layout(), self.atlas, kept, 0.0, want, |b, pos| self.block(b, pos), progress)
    }

    /// Block `b`'s values at its slot positions `pos`, from a grid of its neighbourhood at its
    /// own level ([`Neighbourhood`]): every ray sample is a trilinear look-up at an offset
    /// and with fractions that are the same for every slot sample, row by row. Samples not on
    /// the grid (a partial block's, clamped into the data box) are gathered ([`Kernel::at`]).
    fn block(&self, b: usize, pos: &[[f32; 3]]) -> Vec<f32> {
        let lay = self.mr.layout();
        let l = (self.atlas.index()[b][1] & 0xff) as usize;
        let nb = Neighbourhood::new(self, b, l);
        if nb.clear {
            // Every factor is 1: each direction's sum is M·(1/M), as the arithmetic below
            // would compute it, the same for every slot sample.
            let m = self.params.samples;
            let one = m as f32 * (1.0 / m as f32);
            let total = self.dirs.iter().fold(0f32, |acc, &(_, w, _)| acc + w * one);
            return vec![self.params.bias as f32 + total / self.dirs.len() as f32; pos.len()];
        }
        let (edge, first) = match self.atlas.layout() {
            Interblock::Blend => (lay.samples(l), 0usize),
            Interblock::Padded | Interblock::Baked => (lay.samples(l) + 2, 1usize),
        };
        debug_assert_eq!(pos.len(), edge * edge * edge);
        let m = self.params.samples;
        let inv_m = 1.0 / m as f32;
        let trans = &self.tables.trans[..];
        let glow = self.tables.glow.as_deref();
        let row = edge;
        let count = edge * edge * edge;
        let mut total = vec![0f32; count];
        let (mut sum, mut t) = (vec![0f32; count], vec![0f32; count]);
        let e = nb.dims;
        let h = (1u32 << l) as f64;
        for (&(_, w, _), ray) in self.dirs.iter().zip(&self.rays) {
            sum.fill(0.0);
            t.fill(1.0);
            let n_group = if self.march == March::Adaptive { ray.group[l] } else { 1 };
            let mut i = 0usize;
            while i < m {
                // Step 1: the group of n samples from i, reconstructed once at its middle: the
                // same cell offset and fractions for every slot sample.
                let n = n_group.min(m - i);
                let q = ray.off[2 * i + n] / h;
                let c = [q.x.floor(), q.y.floor(), q.z.floor()];
                let f = [(q.x - c[0]) as f32, (q.y - c[1]) as f32, (q.z - c[2]) as f32];
                let c = c.map(|v| v as i64);
                let corner = lumivol_core::interp::corner_offsets(e[0], e[0] * e[1]);
                for z in 0..edge {
                    for y in 0..edge {
                        // Grid index of slot sample (0, y, z) displaced by c.
                        let g = [0, y, z].map(|v| v + nb.pad - first);
                        let base = (g[0] as i64 + c[0]) as usize
                            + e[0] * ((g[1] as i64 + c[1]) as usize + e[1] * (g[2] as i64 + c[2]) as usize);
                        let o = (z * edge + y) * row;
                        let (srow, trow) = (&mut sum[o..o + row], &mut t[o..o + row]);
                        let lo = [0, 1, 2].map(|a| (g[a] as i64 + c[a]) as usize);
                        if nb.clear_box(lo, [lo[0] + row + 1, lo[1] + 2, lo[2] + 2]) {
                            // Every factor of the row is B = G = 1: the same sums without the
                            // look-ups.
                            for (sx, &tx) in srow.iter_mut().zip(trow.iter()) {
                                for _ in 0..n {
                                    *sx += tx;
                                }
                            }
                            continue;
                        }
                        // SAFETY: the grid holds slot index + pad + c + 1 on every axis for
                        // c = ⌊offset/h⌋ with |offset/h| < pad − 1 (Neighbourhood::new), so every
                        // corner of every sample in this row lies inside it.
                        let cell = &nb.values[base..base + row + corner[7]];
                        for x in 0..row {
                            let v = corner.map(|k| unsafe { *cell.get_unchecked(x + k) });
                            let raw = lumivol_core::interp::lerp_xyz(v, f);
                            let k = self.tables.index(raw);
                            let (bt, gl) = (trans[k], glow.map_or(1.0, |g| g[k]));
                            let (mut sx, mut tx) = (srow[x], trow[x]);
                            for _ in 0..n {
                                sx += tx * gl;
                                tx *= bt;
                            }
                            srow[x] = sx;
                            trow[x] = tx;
                        }
                    }
                }
                i += n;
            }
            for (o, s) in total.iter_mut().zip(&sum) {
                *o += w * (s * inv_m);
            }
        }
        let bias = self.params.bias as f32;
        let k = self.dirs.len() as f32;
        let mut out: Vec<f32> = total.iter().map(|s| bias + s / k).collect();
        // Step 2: the slot samples off the grid (clamped into the data box) gathered.
        for (j, p) in pos.iter().enumerate() {
            let idx = [j % edge, (j / edge) % edge, j / (edge * edge)];
            let on = (0..3).all(|a| nb.position(a, idx[a] + nb.pad - first) == p[a]);
            if !on {
                out[j] = self.at(*p);
            }
        }
        out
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

    /// Block `c`'s [`Tile`] at level `l`.
    fn tile(&self, c: usize, l: usize) -> &Tile {
        self.tiles[l][c].get_or_init(|| {
            let lay = self.mr.layout();
            let (s, h) = (lay.samples(l), (1u32 << l) as f64);
            let b = lay.coords(c);
            let pos = |a: usize, j: usize| {
                ((b[a] * lay.block) as f64 - 0.5 + (j as f64 + 0.5) * h).clamp(0.0, self.max[a]) as f32
            };
            let mut values = Vec::with_capacity(s * s * s);
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for z in 0..s {
                for y in 0..s {
                    for x in 0..s {
                        let v = self.recon.sample([pos(0, x), pos(1, y), pos(2, z)]);
                        lo = lo.min(v);
                        hi = hi.max(v);
                        values.push(v);
                    }
                }
            }
            Tile { values, clear: self.tables.empty(lo, hi) }
        })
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

/// The data around one block at the block's level: the reconstruction
/// ([`MultiresSampler::sample`], clamped into the data box) at every point of a regular grid of
/// spacing `h = 2ˡ` through the block's slot samples, `pad` points beyond them on every side,
/// enough for every ray sample of every slot sample and its trilinear cell.
struct Neighbourhood {
    values: Vec<f32>,
    dims: [usize; 3],
    pad: usize,
    /// Position of grid point 0 per axis (before clamping), and h.
    origin: [f64; 3],
    h: f64,
    /// τ maps every value of the grid to no attenuation and no emission.
    clear: bool,
    /// `(n + 1)³` prefix sums of the points τ does not map to nothing (empty when `clear`).
    active: Vec<u32>,
}

/// The reconstruction at level `l`'s grid points in one block (`(B/2ˡ)³`, x fastest; positions
/// clamped into the data box) and whether τ maps every one to no attenuation and no emission.
struct Tile {
    values: Vec<f32>,
    clear: bool,
}

impl Neighbourhood {
    fn new(k: &Kernel, b: usize, l: usize) -> Neighbourhood {
        let lay = k.mr.layout();
        let h = (1u32 << l) as f64;
        let s = lay.samples(l);
        // The farthest ray sample from its slot sample, in grid units, over every direction
        // and axis; + 2 so that the cell's upper corner of a padded slot's border fits.
        let far = k.rays.iter().flat_map(|r| r.off.iter()).map(|o| o.abs().max_element()).fold(0.0, f64::max);
        let pad = (far / h).floor() as usize + 2;
        let c = lay.coords(b);
        let origin = [0, 1, 2].map(|a| (c[a] * lay.block) as f64 - 0.5 + 0.5 * h - pad as f64 * h);
        let n = s + 2 * pad;
        let dims = [n, n, n];
        let mut values = Vec::with_capacity(n * n * n);
        let max = k.max;
        let grid = lay.grid;
        // Global grid index of neighbourhood index j on axis a, if inside the blocks' grid.
        let global = |a: usize, j: usize| {
            let g = (c[a] * s + j) as i64 - pad as i64;
            (g >= 0 && g < (grid[a] * s) as i64).then_some(g as usize)
        };
        let mut clear = true;
        for z in 0..n {
            let pz = (origin[2] + z as f64 * h).clamp(0.0, max.z) as f32;
            let gz = global(2, z);
            for y in 0..n {
                let py = (origin[1] + y as f64 * h).clamp(0.0, max.y) as f32;
                let gy = global(1, y);
                let mut x = 0usize;
                while x < n {
                    // A run of the row inside one tile is copied; the rest reconstructed.
                    if let (Some(gx), Some(gy), Some(gz)) = (global(0, x), gy, gz) {
                        let tc = [gx / s, gy / s, gz / s];
                        let tile = k.tile(lay.linear(tc), l);
                        clear &= tile.clear;
                        let (lx, ly, lz) = (gx % s, gy % s, gz % s);
                        let run = (s - lx).min(n - x);
                        let o = lx + s * (ly + s * lz);
                        values.extend_from_slice(&tile.values[o..o + run]);
                        x += run;
                    } else {
                        let px = (origin[0] + x as f64 * h).clamp(0.0, max.x) as f32;
                        let v = k.recon.sample([px, py, pz]);
                        let e = k.tables.index(v);
                        clear &=
                            k.tables.trans[e] == 1.0 && k.tables.glow.as_ref().is_none_or(|g| g[e] == 1.0);
                        values.push(v);
                        x += 1;
                    }
                }
            }
        }
        // Counts of the grid points τ attenuates or makes glow, as 3D prefix sums, so that a
        // row of look-ups whose cells are all clear is told in O(1).
        let m = n + 1;
        let mut active = vec![0u32; m * m * m];
        if !clear {
            for z in 0..n {
                for y in 0..n {
                    let mut run = 0u32;
                    for x in 0..n {
                        let e = k.tables.index(values[x + n * (y + n * z)]);
                        run += (k.tables.trans[e] != 1.0
                            || k.tables.glow.as_ref().is_some_and(|g| g[e] != 1.0))
                            as u32;
                        let i = (x + 1) + m * ((y + 1) + m * (z + 1));
                        active[i] = run + active[i - m] + active[i - m * m] - active[i - m - m * m];
                    }
                }
            }
        }
        Neighbourhood { values, dims, pad, origin, h, clear, active }
    }

    /// True if τ maps every grid point of the box `[lo, hi)` to no attenuation and no emission.
    #[inline]
    fn clear_box(&self, lo: [usize; 3], hi: [usize; 3]) -> bool {
        let m = self.dims[0] + 1;
        let p = |x: usize, y: usize, z: usize| self.active[x + m * (y + m * z)] as i64;
        let c =
            p(hi[0], hi[1], hi[2]) - p(lo[0], hi[1], hi[2]) - p(hi[0], lo[1], hi[2]) - p(hi[0], hi[1], lo[2])
                + p(lo[0], lo[1], hi[2])
                + p(lo[0], hi[1], lo[2])
                + p(hi[0], lo[1], lo[2])
                - p(lo[0], lo[1], lo[2]);
        c == 0
    }

    /// The position of grid index `j` on axis `a`, as the slot positions compute it.
    fn position(&self, a: usize, j: usize) -> f32 {
        (self.origin[a] + j as f64 * self.h) as f32
    }
}
