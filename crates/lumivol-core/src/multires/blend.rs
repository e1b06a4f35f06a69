//! Interblock interpolation (Ljung, Lundström, Ynnerman, EuroVis 2006) written once over any
//! way of reading a block's own samples, and its baked form: each block's one-sample border
//! set so that one trilinear lookup in the padded slot gives the blend at the block's faces
//! ([`Interblock::Baked`](super::Interblock::Baked)).
//!
//! The CPU sampler (`lumivol_cpu::multires::MultiresSampler::sample_multires`) evaluates
//! [`blend`] over the atlas's slots; [`write_baked`] evaluates it over the selected levels of
//! the [`MultiresVolume`] while packing.

use super::{BlockLayout, Interblock, MultiresVolume};
use crate::interp::{corner_offsets, lerp_xyz};
use std::borrow::Cow;

/// The interblock interpolation at voxel-index position `p`: the (up to) 8 blocks whose
/// centres surround `p`, each read by `value(slot, p)` (its own samples, clamped to them),
/// blended with weights that ramp across each face between a block and its partner from the
/// lower block's last sample (face − ½h_L) to the upper block's first (face + ½h_U).
/// `slot(b)` looks block `b` up once and `spacing(slot)` is its sample spacing 2ˡ. `None`
/// when no block has weight (then the caller's home block alone answers).
#[inline(always)]
pub fn blend<S: Copy>(
    layout: &BlockLayout,
    p: [f32; 3],
    slot: impl Fn([usize; 3]) -> S,
    spacing: impl Fn(&S) -> f32,
    value: impl Fn(&S, [f32; 3]) -> f32,
) -> Option<f32> {
    // Step 2: the (up to) 8 blocks whose centres surround p: lo and lo + 1 per axis, each
    // looked up once.
    let bs = layout.block as f32;
    let inv_block = 1.0 / bs;
    let lo = [0, 1, 2].map(|a| ((p[a] + 0.5) * inv_block - 0.5).floor() as i64);
    let g = layout.grid.map(|n| n as i64);
    let exists = |b: [i64; 3]| (0..3).all(|a| b[a] >= 0 && b[a] < g[a]);
    let mut slots: [Option<S>; 8] = [None; 8];
    for (k, s) in slots.iter_mut().enumerate() {
        let b = [lo[0] + (k & 1) as i64, lo[1] + ((k >> 1) & 1) as i64, lo[2] + (k >> 2) as i64];
        if exists(b) {
            *s = Some(slot(b.map(|v| v as usize)));
        }
    }
    let (mut sum, mut wsum) = (0f32, 0f32);
    for k in 0..8 {
        let Some(sk) = slots[k] else { continue };
        // Step 3: the weight, a product over axes of a ramp across the face between b and
        // its partner along that axis: from the lower block's last sample (x_f − δ_L) to the
        // upper block's first (x_f + δ_U), δ half a sample spacing of each.
        let mut w = 1f32;
        for a in 0..3 {
            let bit = (k >> a) & 1;
            let Some(partner) = slots[k ^ (1 << a)] else { continue };
            let (lower, upper) = if bit == 0 { (&sk, &partner) } else { (&partner, &sk) };
            let (dl, du) = (0.5 * spacing(lower), 0.5 * spacing(upper));
            let face = (lo[a] + 1) as f32 * bs - 0.5;
            let t = ((p[a] - (face - dl)) / (dl + du)).clamp(0.0, 1.0);
            w *= if bit == 1 { t } else { 1.0 - t };
        }
        if w > 0.0 {
            // Step 4: each block sampled at p clamped to its own samples.
            sum += w * value(&sk, p);
            wsum += w;
        }
    }
    (wsum > 0.0).then(|| sum / wsum)
}

/// Block `b`'s own samples at level `l` (s³, x fastest): what [`Interblock::Blend`] stores.
pub(crate) fn own_samples(mr: &MultiresVolume, b: usize, l: usize) -> Vec<f32> {
    let s = mr.layout().samples(l);
    let mut v = vec![0f32; s * s * s];
    super::atlas::write_block(mr, &[], b, l, Interblock::Blend, &mut v);
    v
}

/// [`blend`] where the (up to) 8 blocks it weighs are all at level `l` (the caller checked):
/// every ramp then spans one sample spacing and the weights are the trilinear ones, so the
/// value is the trilinear interpolation of the 8 samples around `p` on level `l`'s grid over
/// the whole volume (clamped to it); `sample(j, s)` reads the sample at that grid's index `j`
/// (block `j / s`, its own sample `j % s`).
#[inline(always)]
pub fn one_level(
    layout: &BlockLayout,
    l: usize,
    p: [f32; 3],
    sample: impl Fn([usize; 3], usize) -> f32,
) -> f32 {
    let s = layout.block >> l;
    let n = layout.grid.map(|g| g * s);
    let inv_h = 1.0 / (1u32 << l) as f32;
    // u = (p + ½)/h − ½, written so that at level 0 it is p itself (no rounding).
    let shift = 0.5 * inv_h - 0.5;
    let u = [0, 1, 2].map(|a| (p[a] * inv_h + shift).clamp(0.0, (n[a] - 1) as f32));
    let c = [0, 1, 2].map(|a| (u[a] as usize).min(n[a].saturating_sub(2)));
    let f = [0, 1, 2].map(|a| u[a] - c[a] as f32);
    let v: [f32; 8] =
        std::array::from_fn(|k| sample([0, 1, 2].map(|a| (c[a] + (k >> a & 1)).min(n[a] - 1)), s));
    lerp_xyz(v, f)
}

/// A block's own samples at its selected level, gathered for baking.
struct Own<'a> {
    samples: Cow<'a, [f32]>,
    s: usize,
    h: f32,
    /// Index-space position of the block's lower faces.
    origin: [f32; 3],
}

impl<'a> Own<'a> {
    fn gather(
        lay: &BlockLayout,
        levels: &[u8],
        c: [usize; 3],
        own: &impl Fn(usize) -> Cow<'a, [f32]>,
    ) -> Own<'a> {
        let b = lay.linear(c);
        let l = levels[b] as usize;
        let bs = lay.block as f32;
        Own {
            samples: own(b),
            s: lay.samples(l),
            h: (1u32 << l) as f32,
            origin: c.map(|v| v as f32 * bs - 0.5),
        }
    }

    /// Trilinear in the block's own samples at `p`, clamped to them.
    fn at(&self, p: [f32; 3]) -> f32 {
        let s = self.s;
        if s == 1 {
            return self.samples[0];
        }
        let top = (s - 1) as f32;
        let u = [0, 1, 2].map(|a| ((p[a] - self.origin[a]) / self.h - 0.5).clamp(0.0, top));
        let c = u.map(|v| (v as usize).min(s - 2));
        let f = [0, 1, 2].map(|a| u[a] - c[a] as f32);
        let base = c[0] + s * (c[1] + s * c[2]);
        lerp_xyz(corner_offsets(s, s * s).map(|o| self.samples[base + o]), f)
    }
}

/// Writes block `b` at level `levels[b]` into `dst`, its padded slot of `(s + 2)³` samples:
/// its own samples inside, and a border baked from the interblock interpolation of the
/// selection `levels`.
///
/// Each border sample `j` is set so that the slot's trilinear interpolation at its anchor —
/// `j` with every coordinate outside the block moved onto the face, halfway between the
/// block's last sample and the border sample — equals [`blend`] there: with `m` coordinates
/// outside, the trilinear at the anchor is the mean of `2ᵐ` slot samples, `j` and `2ᵐ − 1`
/// with fewer coordinates outside (set first), so
/// `v_j = 2ᵐ·blend(anchor) − Σ others`.
/// Across a face along one axis this is the blend exactly (a linear ramp from the block's
/// last sample to its neighbour's first); over the face the two sides agree at each side's
/// anchors and differ between them by the bilinear interpolation of the blend on the two
/// sample grids. Between blocks of one level the border is the neighbours' samples (the
/// padded layout's border), at the volume's faces the block's own (clamped).
/// `own(n)` gives block `n`'s own samples at `levels[n]` ([`own_samples`], or a cache of them).
pub(crate) fn write_baked<'a>(
    lay: &BlockLayout,
    levels: &[u8],
    b: usize,
    dst: &mut [f32],
    own: &impl Fn(usize) -> Cow<'a, [f32]>,
) {
    let c = lay.coords(b);
    // Step 1: the own samples of the block and of its neighbours (up to 26), by offset.
    let mut near: Vec<Option<Own>> = Vec::with_capacity(27);
    for k in 0..27usize {
        let d = [k % 3, (k / 3) % 3, k / 9].map(|v| v as i64 - 1);
        let n = [0, 1, 2].map(|a| c[a] as i64 + d[a]);
        let inside = (0..3).all(|a| n[a] >= 0 && n[a] < lay.grid[a] as i64);
        near.push(inside.then(|| Own::gather(lay, levels, n.map(|v| v as usize), own)));
    }
    let home = near[13].as_ref().map(|o| (o.s, o.h, o.origin));
    let Some((s, h, origin)) = home else { return };
    let e = s + 2;
    let at = |x: usize, y: usize, z: usize| x + e * (y + e * z);
    // Step 2: the interior, the block's own samples.
    if let Some(own) = &near[13] {
        for z in 0..s {
            for y in 0..s {
                for x in 0..s {
                    dst[at(x + 1, y + 1, z + 1)] = own.samples[x + s * (y + s * z)];
                }
            }
        }
    }
    let f = |p: [f32; 3]| {
        let slot = |n: [usize; 3]| {
            let k = [0, 1, 2].map(|a| (n[a] as i64 - c[a] as i64 + 1) as usize);
            k[0] + 3 * (k[1] + 3 * k[2])
        };
        let own = |k: &usize| near[*k].as_ref();
        blend(lay, p, slot, |k| own(k).map_or(1.0, |o| o.h), |k, p| own(k).map_or(0.0, |o| o.at(p)))
            .unwrap_or_else(|| near[13].as_ref().map_or(0.0, |o| o.at(p)))
    };
    // Step 3: the border, by the number of coordinates outside the block.
    let bs = lay.block as f32;
    for m in 1..=3usize {
        for z in 0..e {
            for y in 0..e {
                for x in 0..e {
                    let j = [x, y, z];
                    let (mut out, mut n_out) = ([0usize; 3], 0);
                    for (a, &ja) in j.iter().enumerate() {
                        if ja == 0 || ja == e - 1 {
                            out[n_out] = a;
                            n_out += 1;
                        }
                    }
                    if n_out != m {
                        continue;
                    }
                    // The anchor: outside coordinates on the face, the others at their samples.
                    let anchor = [0, 1, 2].map(|a| {
                        if j[a] == 0 {
                            origin[a]
                        } else if j[a] == e - 1 {
                            origin[a] + bs
                        } else {
                            origin[a] + (j[a] as f32 - 0.5) * h
                        }
                    });
                    // The other corners of the anchor's cell: each outside coordinate either
                    // the border or the adjacent interior sample.
                    let mut others = 0f32;
                    for corner in 1..(1usize << m) {
                        let mut q = j;
                        for (bit, &a) in out[..m].iter().enumerate() {
                            if corner >> bit & 1 == 1 {
                                q[a] = if j[a] == 0 { 1 } else { e - 2 };
                            }
                        }
                        others += dst[at(q[0], q[1], q[2])];
                    }
                    dst[at(x, y, z)] = (1u32 << m) as f32 * f(anchor) - others;
                }
            }
        }
    }
}
