//! [`super::MultiresSampler::sample`] for inner loops: the same reconstruction (interblock
//! interpolation, or the padded nearest block), the same operations in the same order, so the
//! same values bit for bit (tested), with the atlas index decoded once into a table of slots
//! ([`Slot`]: offset, samples per edge, sample spacing and its inverse, flags) and the slot
//! bounds checked once when the table is built instead of at every look-up.
//!
//! The passes on blocks ([`super::lao`]) call it `K·M` times per slot sample; the look-up in
//! the home block's interior (one trilinear interpolation) is split from the blend near faces so
//! that a caller that already knows the home block does not look it up again.

use lumivol_core::multires::{Atlas, BlockLayout, MultiresVolume};
use lumivol_core::{CoreError, Result};

/// One block's slot, decoded from its index entry.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Slot {
    /// First sample in the atlas.
    off: u32,
    /// Samples per edge of the slot (`s`, or `s + 2` padded).
    edge: u32,
    /// The block's level.
    pub(crate) level: u8,
    /// A caller's flag (the LAO pass: τ maps the block's bordered range to nothing).
    pub(crate) clear: bool,
    /// `1/2ˡ` and `½·2ˡ`.
    inv_h: f32,
    half: f32,
}

/// A packed volume's samples with the index decoded; see the module documentation.
#[derive(Debug, Clone)]
pub(crate) struct Recon<'a> {
    data: &'a [f32],
    slots: Vec<Slot>,
    grid: [usize; 3],
    layout: BlockLayout,
    bs: f32,
    inv_bs: f32,
    /// A padded layout (`Interblock::Padded`, `Baked`): the nearest block's padded slot, no blend.
    padded: bool,
}

impl<'a> Recon<'a> {
    /// The atlas's own samples of `mr`, each slot flagged by `clear(b)`. Errors: a slot past the
    /// end of the atlas (an atlas of another volume).
    pub(crate) fn new(
        mr: &MultiresVolume,
        atlas: &'a Atlas,
        clear: impl Fn(usize) -> bool,
    ) -> Result<Recon<'a>> {
        let lay: &BlockLayout = mr.layout();
        let padded = atlas.layout().padded();
        let data = atlas.data();
        let mut slots = Vec::with_capacity(atlas.index().len());
        for (b, &[off, e]) in atlas.index().iter().enumerate() {
            let level = (e & 0xff) as usize;
            if level >= lay.levels {
                return Err(CoreError::InvalidParameter("an atlas of another volume".into()));
            }
            let edge = atlas.layout().slot_edge(lay.samples(level));
            // The bounds every look-up relies on (see `block`): the whole slot lies in the data.
            if off as usize + edge * edge * edge > data.len() {
                return Err(CoreError::InvalidParameter("an atlas of another volume".into()));
            }
            let h = (1u32 << level) as f32;
            slots.push(Slot {
                off,
                edge: edge as u32,
                level: level as u8,
                clear: clear(b),
                inv_h: 1.0 / h,
                half: 0.5 * h,
            });
        }
        let bs = lay.block as f32;
        Ok(Recon { data, slots, grid: lay.grid, layout: *lay, bs, inv_bs: 1.0 / bs, padded })
    }

    /// The block holding `p` (`p` in the data box), as [`super::MultiresSampler::block_of`], with its
    /// linear index.
    #[inline(always)]
    pub(crate) fn home(&self, p: [f32; 3]) -> ([usize; 3], usize) {
        let b = [0, 1, 2].map(|a| (((p[a] + 0.5) * self.inv_bs).max(0.0) as usize).min(self.grid[a] - 1));
        (b, b[0] + self.grid[0] * (b[1] + self.grid[1] * b[2]))
    }

    /// Block `b`'s slot (`i` its linear index, from [`Recon::home`]).
    #[inline(always)]
    pub(crate) fn slot(&self, i: usize) -> Slot {
        self.slots[i]
    }

    /// [`super::MultiresSampler::sample`] at `p` (in the data box).
    #[inline]
    pub(crate) fn sample(&self, p: [f32; 3]) -> f32 {
        let (b, i) = self.home(p);
        self.sample_home(b, self.slots[i], p)
    }

    /// [`super::MultiresSampler::sample`] at `p` whose home block `b` has slot `slot`.
    #[inline(always)]
    pub(crate) fn sample_home(&self, b: [usize; 3], slot: Slot, p: [f32; 3]) -> f32 {
        if self.padded {
            return self.block(b, slot, p);
        }
        // Step 1: inside the home block's own samples, one trilinear look-up.
        let s1 = (slot.edge - 1) as f32;
        let inner = (0..3).all(|a| {
            let u = (p[a] - (b[a] as f32 * self.bs - 0.5)) * slot.inv_h - 0.5;
            (0.0..=s1).contains(&u)
        });
        if inner {
            self.block(b, slot, p)
        } else {
            self.blend(b, slot, p)
        }
    }

    /// Steps 2–4 of [`super::MultiresSampler::sample_multires`]: the blend of the up to 8 blocks whose
    /// centres surround `p`.
    #[cold]
    fn blend(&self, home: [usize; 3], home_slot: Slot, p: [f32; 3]) -> f32 {
        let lo = [0, 1, 2].map(|a| ((p[a] + 0.5) * self.inv_bs - 0.5).floor() as i64);
        let g = self.grid.map(|n| n as i64);
        // Per axis and side (0: lo, 1: lo + 1), whether that block coordinate exists.
        let ex = [0, 1, 2].map(|a| [lo[a] >= 0 && lo[a] < g[a], lo[a] + 1 >= 0 && lo[a] + 1 < g[a]]);
        let exists = |k: usize| ex[0][k & 1] && ex[1][(k >> 1) & 1] && ex[2][k >> 2];
        let coords = |k: usize| [0, 1, 2].map(|a| (lo[a] + ((k >> a) & 1) as i64) as usize);
        let linear = |c: [usize; 3]| c[0] + self.grid[0] * (c[1] + self.grid[1] * c[2]);
        let mut half = [0f32; 8];
        let mut one_level = true;
        for (k, h) in half.iter_mut().enumerate() {
            if exists(k) {
                let sk = self.slots[linear(coords(k))];
                *h = sk.half;
                one_level &= sk.level == home_slot.level;
            }
        }
        // Step 1b of the sampler: one level around p, the trilinear interpolation of its grid.
        if one_level {
            let lay = &self.layout;
            return lumivol_core::multires::blend::one_level(lay, home_slot.level as usize, p, |j, s| {
                let slot = self.slots[linear(j.map(|x| x / s))];
                let [x, y, z] = j.map(|x| x % s);
                self.data[slot.off as usize + x + s * (y + s * z)]
            });
        }
        let (mut sum, mut wsum) = (0f32, 0f32);
        for k in 0..8 {
            if !exists(k) {
                continue;
            }
            let mut w = 1f32;
            for a in 0..3 {
                let partner = k ^ (1 << a);
                if !exists(partner) {
                    continue;
                }
                let bit = (k >> a) & 1;
                let (lower, upper) = if bit == 0 { (k, partner) } else { (partner, k) };
                let (dl, du) = (half[lower], half[upper]);
                let face = (lo[a] + 1) as f32 * self.bs - 0.5;
                let t = ((p[a] - (face - dl)) / (dl + du)).clamp(0.0, 1.0);
                w *= if bit == 1 { t } else { 1.0 - t };
            }
            if w > 0.0 {
                let c = coords(k);
                sum += w * self.block(c, self.slots[linear(c)], p);
                wsum += w;
            }
        }
        if wsum > 0.0 {
            sum / wsum
        } else {
            self.block(home, home_slot, p)
        }
    }

    /// [`super::MultiresSampler::sample_block`]: block `b` (slot `slot`) alone at `p`.
    #[inline(always)]
    fn block(&self, b: [usize; 3], slot: Slot, p: [f32; 3]) -> f32 {
        let edge = slot.edge as usize;
        let off = slot.off as usize;
        if edge == 1 {
            // SAFETY: `new` checked off + edge³ ≤ data.len() for every slot.
            return unsafe { *self.data.get_unchecked(off) };
        }
        let shift = if self.padded { 0.5 } else { -0.5 };
        let top = (edge - 1) as f32;
        let u =
            [0, 1, 2].map(|a| ((p[a] - (b[a] as f32 * self.bs - 0.5)) * slot.inv_h + shift).clamp(0.0, top));
        let c = u.map(|v| (v as usize).min(edge - 2));
        let f = [0, 1, 2].map(|a| u[a] - c[a] as f32);
        let (sy, sz) = (edge, edge * edge);
        let base = off + c[0] + sy * c[1] + sz * c[2];
        // SAFETY: c ≤ edge − 2 per axis, so base + every corner offset ≤ off + edge³ − 1, and
        // `new` checked off + edge³ ≤ data.len().
        let v = lumivol_core::interp::corner_offsets(sy, sz)
            .map(|o| unsafe { *self.data.get_unchecked(base + o) });
        lumivol_core::interp::lerp_xyz(v, f)
    }
}

#[cfg(test)]
mod tests {
    use super::super::MultiresSampler;
    use super::*;
    use lumivol_core::multires::{BlockSize, Interblock, Selection};
    use lumivol_core::progress::NoProgress;
    use lumivol_core::{Geometry, Volume, VoxelData};
    use std::sync::Arc;

    /// Bit for bit [`super::MultiresSampler::sample`] at random positions and at the slot samples of a
    /// mix of levels (partial blocks at the far faces), both layouts.
    #[test]
    fn recon_samples_like_the_sampler() {
        let dims = [40, 36, 27];
        let mut v = Vec::new();
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    v.push(((x * 7 + y * 13 + z * 29) % 31) as f32 + (x as f32 * 0.3).sin());
                }
            }
        }
        let vol = Arc::new(Volume::new(dims, VoxelData::F32(v.into()), Geometry::default()).unwrap());
        let mr = super::super::build(vol, BlockSize::B8, &NoProgress).unwrap();
        for layout in [Interblock::Blend, Interblock::Padded, Interblock::Baked] {
            // Neighbours of other levels everywhere, then pairs of one level.
            let mixed: fn([usize; 3]) -> u8 = |b| ((b[0] + 2 * b[1] + 3 * b[2]) % 4) as u8;
            let pairs: fn([usize; 3]) -> u8 = |b| ((b[0] / 2 + b[1] / 2) % 2) as u8;
            for pick in [mixed, pairs] {
                let sel = Selection::forced(&mr, layout, pick);
                let atlas = Atlas::new(&mr, &sel, layout).unwrap();
                let s = MultiresSampler::new(&mr, &atlas);
                let r = Recon::new(&mr, &atlas, |_| false).unwrap();
                let mut seed = 7u64;
                let mut next = || crate::raycast::test_util::lcg(&mut seed);
                for _ in 0..20000 {
                    let p = [0, 1, 2].map(|a| next() * (dims[a] - 1) as f32);
                    assert_eq!(r.sample(p).to_bits(), s.sample(p).to_bits(), "{layout} at {p:?}");
                }
                for b in 0..mr.layout().block_count() {
                    let l = (atlas.index()[b][1] & 0xff) as usize;
                    for p in super::super::slots::slot_positions(mr.layout(), layout, b, l) {
                        assert_eq!(r.sample(p).to_bits(), s.sample(p).to_bits(), "{layout} at {p:?}");
                    }
                }
            }
        }
    }
}
