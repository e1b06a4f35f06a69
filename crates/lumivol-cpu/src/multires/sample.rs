//! Sampling a packed multiresolution volume: interblock interpolation (Ljung, Lundström,
//! Ynnerman, EuroVis 2006) and the padded nearest-block fallback. `multires.wgsl` in
//! `lumivol-gpu` mirrors these functions under the same names and step comments.
//!
//! Positions are voxel indices of the full-resolution volume (voxel centres at integers).
//! Block `b` covers `[b·B − ½, (b+1)·B − ½]` per axis; its level-`l` sample `i` sits at
//! `b·B − ½ + (i + ½)·h` with `h = 2ˡ` (lumivol_core::multires).

use lumivol_core::multires::blend::{blend, one_level};
use lumivol_core::multires::{Atlas, BlockLayout, Interblock, MultiresVolume, EMPTY_FLAG, TRANSPARENT_FLAG};

/// A packed multiresolution volume for sampling: the atlas index and one array laid out in
/// its slots (the volume's samples, or an illumination volume stored in the same blocks).
#[derive(Debug, Clone, Copy)]
pub struct MultiresSampler<'a> {
    data: &'a [f32],
    index: &'a [[u32; 2]],
    layout: BlockLayout,
    interblock: Interblock,
    /// Index-space upper corner (n − 1 per axis).
    max: [f32; 3],
    /// 1 / B.
    inv_block: f32,
}

impl<'a> MultiresSampler<'a> {
    /// Samples `atlas`'s values of `mr`.
    pub fn new(mr: &MultiresVolume, atlas: &'a Atlas) -> MultiresSampler<'a> {
        MultiresSampler::with_data(mr.layout(), atlas, atlas.data())
    }

    /// Samples `data` laid out in `atlas`'s slots (`data.len()` = the atlas's; checked by the
    /// caller, e.g. an illumination pass that wrote one value per slot sample).
    pub fn with_data(layout: &BlockLayout, atlas: &'a Atlas, data: &'a [f32]) -> MultiresSampler<'a> {
        debug_assert_eq!(data.len(), atlas.data().len());
        MultiresSampler {
            data,
            index: atlas.index(),
            layout: *layout,
            interblock: atlas.layout(),
            max: layout.dims.map(|n| (n - 1) as f32),
            inv_block: 1.0 / layout.block as f32,
        }
    }

    /// The block layout.
    pub fn layout(&self) -> &BlockLayout {
        &self.layout
    }

    /// The block holding `p` (clamped into the grid), as grid coordinates.
    #[inline(always)]
    pub fn block_of(&self, p: [f32; 3]) -> [usize; 3] {
        [0, 1, 2].map(|a| (((p[a] + 0.5) * self.inv_block).max(0.0) as usize).min(self.layout.grid[a] - 1))
    }

    /// Block `b`'s level and whether τ left it empty.
    #[inline(always)]
    pub fn level_of(&self, b: [usize; 3]) -> (usize, bool) {
        let e = self.index[self.layout.linear(b)][1];
        ((e & 0xff) as usize, e & EMPTY_FLAG != 0)
    }

    /// Block `b`'s level and whether rays skip it: always when it is empty (not stored), and
    /// when τ leaves it transparent if `skip_transparent` (empty-space skipping).
    #[inline(always)]
    pub fn march_entry(&self, b: [usize; 3], skip_transparent: bool) -> (usize, bool) {
        let e = self.index[self.layout.linear(b)][1];
        let skip = e & EMPTY_FLAG != 0 || (skip_transparent && e & TRANSPARENT_FLAG != 0);
        ((e & 0xff) as usize, skip)
    }

    /// The reconstructed value at `p` under the atlas's [`Interblock`] mode.
    #[inline]
    pub fn sample(&self, p: [f32; 3]) -> f32 {
        match self.interblock {
            Interblock::Blend => self.sample_multires(p),
            Interblock::Padded | Interblock::Baked => self.sample_block(self.block_of(p), p),
        }
    }

    /// [`MultiresSampler::sample`] at `p` in block `b` (the block holding `p`), whose slot
    /// the caller looked up: its own samples first, the neighbours only near its faces.
    #[inline(always)]
    pub fn sample_in(&self, sl: &Slot, p: [f32; 3]) -> f32 {
        self.sample_inner(sl, p).unwrap_or_else(|| self.sample(p))
    }

    /// Interblock interpolation at `p`.
    pub fn sample_multires(&self, p: [f32; 3]) -> f32 {
        // Step 1: inside the home block's own samples (at least half a sample spacing from
        // every face toward a neighbour) no neighbour has weight: one trilinear lookup.
        let home = self.block_of(p);
        let hs = self.slot(home);
        if let Some(v) = self.sample_inner(&hs, p) {
            return v;
        }
        // Step 1b: where the blocks around p all have the home block's level, the blend is
        // the trilinear interpolation of their samples as one grid.
        if let Some(v) = self.sample_one_level(&hs, p) {
            return v;
        }
        // Steps 2–4 (lumivol_core::multires::blend): the surrounding blocks, their weights,
        // each sampled clamped to its own samples.
        blend(&self.layout, p, |b| self.slot(b), |sl| sl.h, |sl, p| self.sample_slot(sl, p))
            .unwrap_or_else(|| self.sample_slot(&hs, p))
    }

    /// Interblock interpolation at `p` when the (up to) 8 blocks whose centres surround it
    /// (those the blend weighs) are all at the home block's level ([`Interblock::Blend`] slots):
    /// then every ramp of the blend spans one sample spacing, its weights are the trilinear
    /// ones, and the value is the trilinear interpolation of the 8 samples around `p` on that
    /// level's grid over the whole volume, read directly. `None` where a level differs.
    #[inline]
    fn sample_one_level(&self, hs: &Slot, p: [f32; 3]) -> Option<f32> {
        if self.interblock != Interblock::Blend {
            return None;
        }
        let g = self.layout.grid;
        let lo = [0, 1, 2].map(|a| ((p[a] + 0.5) * self.inv_block - 0.5).floor() as i64);
        for k in 0..8usize {
            let b = [0, 1, 2].map(|a| lo[a] + (k >> a & 1) as i64);
            if (0..3).all(|a| b[a] >= 0 && b[a] < g[a] as i64) {
                let e = self.index[self.layout.linear(b.map(|v| v as usize))][1];
                if (e & 0xff) as usize != hs.level {
                    return None;
                }
            }
        }
        Some(one_level(&self.layout, hs.level, p, |j, s| {
            let off = self.index[self.layout.linear(j.map(|x| x / s))][0] as usize;
            let [x, y, z] = j.map(|x| x % s);
            self.data[off + x + s * (y + s * z)]
        }))
    }

    /// Block `b`'s slot: where its samples are and how positions map into them.
    #[inline(always)]
    pub fn slot(&self, b: [usize; 3]) -> Slot {
        let [off, e] = self.index[self.layout.linear(b)];
        let l = (e & 0xff) as usize;
        let s = self.layout.block >> l;
        let h = (1u32 << l) as f32;
        let bs = self.layout.block as f32;
        let (edge, shift, inner) = match self.interblock {
            Interblock::Blend => (s, -0.5, [0.0, (s - 1) as f32]),
            Interblock::Padded | Interblock::Baked => (s + 2, 0.5, [0.5, s as f32 + 0.5]),
        };
        Slot {
            inner,
            off: off as usize,
            edge,
            origin: b.map(|c| c as f32 * bs - 0.5),
            h,
            inv_h: 1.0 / h,
            shift,
            level: l,
        }
    }

    /// The value at `p` from `sl` alone when that is the whole answer, else `None`:
    /// [`Interblock::Blend`], `p` among the block's own samples (no neighbour has weight);
    /// [`Interblock::Padded`], `p` inside the block.
    #[inline(always)]
    pub fn sample_inner(&self, sl: &Slot, p: [f32; 3]) -> Option<f32> {
        let u = [0, 1, 2].map(|a| (p[a] - sl.origin[a]) * sl.inv_h + sl.shift);
        if !u.iter().all(|v| (sl.inner[0]..=sl.inner[1]).contains(v)) {
            return None;
        }
        Some(self.trilinear(sl, u))
    }

    /// The range `[min, max]` of the values [`MultiresSampler::sample_slot`] can return for a
    /// point of the index-space box `[lo, hi]` (clamped to the slot's samples as it clamps):
    /// the extremes of the slot samples its trilinear interpolation reads there.
    pub fn slot_range(&self, sl: &Slot, lo: [f32; 3], hi: [f32; 3]) -> [f32; 2] {
        let e = sl.edge;
        let top = (e - 1) as f32;
        let span = [0, 1, 2].map(|a| {
            let u = |x: f32| ((x - sl.origin[a]) * sl.inv_h + sl.shift).clamp(0.0, top);
            let cell = |v: f32| (v as usize).min(e.saturating_sub(2));
            (cell(u(lo[a])), (cell(u(hi[a])) + 1).min(e - 1))
        });
        let slot = &self.data[sl.off..sl.off + e * e * e];
        let (mut mn, mut mx) = (f32::INFINITY, f32::NEG_INFINITY);
        for z in span[2].0..=span[2].1 {
            for y in span[1].0..=span[1].1 {
                let row = &slot[e * (y + e * z)..];
                for &v in &row[span[0].0..=span[0].1] {
                    mn = mn.min(v);
                    mx = mx.max(v);
                }
            }
        }
        [mn, mx]
    }

    /// The atlas's layout.
    pub fn interblock(&self) -> Interblock {
        self.interblock
    }

    /// Block `b` alone at `p`: trilinear in its own samples, clamped to them
    /// ([`Interblock::Blend`]), or in its padded slot ([`Interblock::Padded`]).
    #[inline]
    pub fn sample_block(&self, b: [usize; 3], p: [f32; 3]) -> f32 {
        self.sample_slot(&self.slot(b), p)
    }

    /// [`MultiresSampler::sample_block`] of a slot already looked up.
    #[inline(always)]
    fn sample_slot(&self, sl: &Slot, p: [f32; 3]) -> f32 {
        let top = (sl.edge - 1) as f32;
        let u = [0, 1, 2].map(|a| ((p[a] - sl.origin[a]) * sl.inv_h + sl.shift).clamp(0.0, top));
        self.trilinear(sl, u)
    }

    /// Trilinear interpolation in `sl` at sample-grid position `u` (inside `[0, edge − 1]`).
    #[inline(always)]
    fn trilinear(&self, sl: &Slot, u: [f32; 3]) -> f32 {
        let edge = sl.edge;
        let slot = &self.data[sl.off..sl.off + edge * edge * edge];
        if edge == 1 {
            return slot[0];
        }
        let c = u.map(|v| (v as usize).min(edge - 2));
        let f = [0, 1, 2].map(|a| u[a] - c[a] as f32);
        let (sy, sz) = (edge, edge * edge);
        let base = c[0] + sy * c[1] + sz * c[2];
        let v = lumivol_core::interp::corner_offsets(sy, sz).map(|o| slot[base + o]);
        lumivol_core::interp::lerp_xyz(v, f)
    }

    /// The gradient at `p` by central differences of [`MultiresSampler::sample`] one sample
    /// spacing of the home block either side (one voxel at full resolution, as
    /// `Sampler::gradient`), one-sided at the volume's faces. Where the six points lie among
    /// the home block's own samples they are read from its slot alone.
    pub fn gradient(&self, p: [f32; 3]) -> [f32; 3] {
        let hs = self.slot(self.block_of(p));
        let d = hs.h;
        let at = |q: [f32; 3]| self.sample_inner(&hs, q).unwrap_or_else(|| self.sample(q));
        let mut g = [0f32; 3];
        for a in 0..3 {
            let (lo, hi) = ((p[a] - d).max(0.0), (p[a] + d).min(self.max[a]));
            let (mut q0, mut q1) = (p, p);
            q0[a] = lo;
            q1[a] = hi;
            g[a] = if hi > lo { (at(q1) - at(q0)) / (hi - lo) } else { 0.0 };
        }
        g
    }
}

/// A block's slot as [`MultiresSampler`] reads it.
#[derive(Debug, Clone, Copy)]
pub struct Slot {
    off: usize,
    edge: usize,
    /// Index-space position of the block's lower faces, `b·B − ½`.
    pub(crate) origin: [f32; 3],
    /// Sample spacing 2ˡ and its inverse.
    pub(crate) h: f32,
    inv_h: f32,
    /// From `(p − origin)/h` to the slot's grid: −½ (own samples), +½ (padded).
    shift: f32,
    /// The slot-grid range where the slot alone gives the value ([`MultiresSampler::sample_inner`]).
    inner: [f32; 2],
    /// The block's level.
    pub level: usize,
}
