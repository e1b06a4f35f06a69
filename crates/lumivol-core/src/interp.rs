//! Trilinear interpolation, written once: the cell of a position clamped into a grid
//! ([`cell`], [`cell_f32`]) and the interpolation of a cell's 8 corners ([`lerp_xyz`], with
//! [`lerp_yzx`] and [`weighted_sum`] in the other operation orders some passes use).
//!
//! Positions are grid indices (sample `i` at `i`), `n ≥ 2` samples per axis. The corners of a
//! cell are numbered x fastest ([`CORNERS`]): corner `dx + 2·dy + 4·dz`.
//!
//! The three orders give the same value up to rounding, but not the same bits; each backend's
//! GPU shader repeats its CPU code's order operation for operation so that the two agree bitwise
//! (or to the last bits the GPU's arithmetic allows). Changing the order a caller uses changes
//! its pictures: a caller picks the variant its WGSL mirrors, named beside each one.

use std::ops::{Add, Mul, Sub};

/// The offsets `[dx, dy, dz]` of a cell's 8 corners from its lower corner, x fastest.
pub const CORNERS: [[usize; 3]; 8] =
    [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]];

/// The linear offsets of [`CORNERS`] in a grid stored x fastest with strides `sy` (one row) and
/// `sz` (one slice).
#[inline(always)]
pub fn corner_offsets(sy: usize, sz: usize) -> [usize; 8] {
    [0, 1, sy, sy + 1, sz, sz + 1, sz + sy, sz + sy + 1]
}

/// The cell of coordinate `x` on an axis of `n ≥ 2` samples: `x` clamped into `[0, n − 1]`
/// (`f64::clamp`, so a NaN stays NaN and lands in cell 0), the cell index `⌊x⌋` capped at
/// `n − 2` (so the last sample is fraction 1 of the last cell), and the fraction `x − i`.
#[inline(always)]
pub fn cell_axis(x: f64, n: usize) -> (usize, f64) {
    let x = x.clamp(0.0, (n - 1) as f64);
    // x ≥ 0, so truncation is the floor.
    let i = (x as usize).min(n - 2);
    (i, x - i as f64)
}

/// The cell holding position `p` clamped into a grid of `n` samples per axis (each ≥ 2):
/// [`cell_axis`] per axis, the lower corner and the fractions in `[0, 1]`.
#[inline(always)]
pub fn cell(p: [f64; 3], n: [usize; 3]) -> ([usize; 3], [f64; 3]) {
    let (x, y, z) = (cell_axis(p[0], n[0]), cell_axis(p[1], n[1]), cell_axis(p[2], n[2]));
    ([x.0, y.0, z.0], [x.1, y.1, z.1])
}

/// [`cell`] in f32, the ray caster's (`sample.wgsl`'s `cell_coords` and `illum_sample` mirror
/// it): `max_cell` is `n − 2` per axis as f32 (precomputed by callers in hot loops); `p` is
/// clamped with `max` and `min`, so a NaN lands on fraction 0 of cell 0 instead of staying NaN.
#[inline(always)]
pub fn cell_f32(p: [f32; 3], max_cell: [f32; 3]) -> ([u32; 3], [f32; 3]) {
    let mut c = [0u32; 3];
    let mut f = [0f32; 3];
    for a in 0..3 {
        // Clamp into [0, n−1]; truncation is the floor there (and needs no libm call).
        let x = p[a].max(0.0).min(max_cell[a] + 1.0);
        let i = (x as u32).min(max_cell[a] as u32);
        c[a] = i;
        f[a] = x - i as f32;
    }
    (c, f)
}

/// A value interpolated at a cell's corners: a float, or several float channels interpolated
/// independently.
pub trait Lerp: Copy {
    /// The type of a fraction or weight.
    type Scalar: Copy + Add<Output = Self::Scalar> + Sub<Output = Self::Scalar> + Mul<Output = Self::Scalar>;
    /// `1` as a [`Lerp::Scalar`].
    const ONE: Self::Scalar;
    /// Zero in every channel.
    const ZERO: Self;
    /// `self + t·(b − self)` per channel, evaluated in exactly that order.
    fn lerp(self, b: Self, t: Self::Scalar) -> Self;
    /// `self + w·b` per channel.
    fn add_weighted(self, b: Self, w: Self::Scalar) -> Self;
}

impl Lerp for f32 {
    type Scalar = f32;
    const ONE: f32 = 1.0;
    const ZERO: f32 = 0.0;
    #[inline(always)]
    fn lerp(self, b: f32, t: f32) -> f32 {
        self + t * (b - self)
    }
    #[inline(always)]
    fn add_weighted(self, b: f32, w: f32) -> f32 {
        self + w * b
    }
}

impl Lerp for f64 {
    type Scalar = f64;
    const ONE: f64 = 1.0;
    const ZERO: f64 = 0.0;
    #[inline(always)]
    fn lerp(self, b: f64, t: f64) -> f64 {
        self + t * (b - self)
    }
    #[inline(always)]
    fn add_weighted(self, b: f64, w: f64) -> f64 {
        self + w * b
    }
}

impl<const C: usize> Lerp for [f32; C] {
    type Scalar = f32;
    const ONE: f32 = 1.0;
    const ZERO: [f32; C] = [0.0; C];
    #[inline(always)]
    fn lerp(self, b: Self, t: f32) -> Self {
        let mut out = self;
        for (o, b) in out.iter_mut().zip(b) {
            *o = o.lerp(b, t);
        }
        out
    }
    #[inline(always)]
    fn add_weighted(self, b: Self, w: f32) -> Self {
        let mut out = self;
        for (o, b) in out.iter_mut().zip(b) {
            *o = o.add_weighted(b, w);
        }
        out
    }
}

/// Trilinear interpolation of a cell's corners `v` ([`CORNERS`] order) at fractions `f`: along
/// x, then y, then z, each step `a + t·(b − a)`:
///
/// ```text
/// x00 = lerp(v000, v100, fx)   x10 = lerp(v010, v110, fx)   x01 = …   x11 = …
/// y0  = lerp(x00, x10, fy)     y1  = lerp(x01, x11, fy)
/// out = lerp(y0, y1, fz)
/// ```
///
/// The order every trilinear sample uses unless said otherwise: the ray caster's `Sampler`
/// (mirrored by `interpolate` in `sample.wgsl`; its SIMD byte path repeats these lerps in
/// lanes), the illumination sampler (`illum_channel` in `sample.wgsl`), GLP's data and light
/// grid (`trilinear_data` and `local_at` in `glp.wgsl`) and resampling (in f64).
#[inline(always)]
pub fn lerp_xyz<V: Lerp>(v: [V; 8], f: [V::Scalar; 3]) -> V {
    let x00 = v[0].lerp(v[1], f[0]);
    let x10 = v[2].lerp(v[3], f[0]);
    let x01 = v[4].lerp(v[5], f[0]);
    let x11 = v[6].lerp(v[7], f[0]);
    let y0 = x00.lerp(x10, f[1]);
    let y1 = x01.lerp(x11, f[1]);
    y0.lerp(y1, f[2])
}

/// [`lerp_xyz`] in another order: across y, then z, then along x,
///
/// ```text
/// l0  = lerp(lerp(v000, v010, fy), lerp(v001, v011, fy), fz)
/// l1  = lerp(lerp(v100, v110, fy), lerp(v101, v111, fy), fz)
/// out = lerp(l0, l1, fx)
/// ```
///
/// LAO's: its line sweep interpolates a row's y and z first and then along the row in x, and
/// its point-by-point reference (and `interpolate` in `lao.wgsl`, which mirrors it) does the
/// same, so that the reference and the sweep sample the same values.
#[inline(always)]
pub fn lerp_yzx<V: Lerp>(v: [V; 8], f: [V::Scalar; 3]) -> V {
    let l0 = v[0].lerp(v[2], f[1]).lerp(v[4].lerp(v[6], f[1]), f[2]);
    let l1 = v[1].lerp(v[3], f[1]).lerp(v[5].lerp(v[7], f[1]), f[2]);
    l0.lerp(l1, f[0])
}

/// Trilinear interpolation as a weighted sum: `Σ (wx·wy)·wz · v` over the corners in
/// [`CORNERS`] order (z outermost, x innermost), `w = 1 − f` toward the lower corner and `f`
/// toward the upper one, summed from zero left to right.
///
/// GLP's scattering and ambient resampling (`trilinear_grid` in `glp.wgsl` and
/// `ambient.wgsl` mirror it).
#[inline(always)]
pub fn weighted_sum<V: Lerp>(v: [V; 8], f: [V::Scalar; 3]) -> V {
    let mut out = V::ZERO;
    for (k, &[dx, dy, dz]) in CORNERS.iter().enumerate() {
        let w = |d: usize, f: V::Scalar| if d == 1 { f } else { V::ONE - f };
        out = out.add_weighted(v[k], w(dx, f[0]) * w(dy, f[1]) * w(dz, f[2]));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small pseudo-random generator for the tests (uniform in [0, 1)).
    fn rng(seed: u32) -> impl FnMut() -> f32 {
        let mut st = seed;
        move || {
            st = st.wrapping_mul(1664525).wrapping_add(1013904223);
            (st >> 8) as f32 / (1u32 << 24) as f32
        }
    }

    /// Every variant reproduces a linear field `a + b·x + c·y + d·z` exactly where its values
    /// are exact (small integers, fractions in eighths), and to rounding elsewhere.
    #[test]
    fn a_linear_field_is_reproduced_exactly() {
        let field = |p: [f64; 3]| 1.0 + 2.0 * p[0] - 3.0 * p[1] + 5.0 * p[2];
        let corners = |c: [usize; 3]| CORNERS.map(|d| field([0, 1, 2].map(|a| (c[a] + d[a]) as f64)));
        let n = [5, 4, 3];
        for p in [[0.0, 0.0, 0.0], [1.25, 2.5, 0.125], [4.0, 3.0, 2.0], [3.875, 0.0, 1.5]] {
            let (c, f) = cell(p, n);
            let want = field(p);
            assert_eq!(lerp_xyz(corners(c), f), want, "{p:?}");
            assert_eq!(lerp_yzx(corners(c), f), want, "{p:?}");
            assert_eq!(weighted_sum(corners(c), f), want, "{p:?}");
        }
        let mut r = rng(7);
        for _ in 0..1000 {
            let p = [r() as f64 * 4.0, r() as f64 * 3.0, r() as f64 * 2.0];
            let (c, f) = cell(p, n);
            for got in [lerp_xyz(corners(c), f), lerp_yzx(corners(c), f), weighted_sum(corners(c), f)] {
                assert!((got - field(p)).abs() < 1e-12, "{p:?}: {got}");
            }
        }
    }

    /// Positions outside the grid are clamped onto its faces; the last sample is fraction 1 of
    /// the last cell; f64 and f32 cells agree.
    #[test]
    fn positions_are_clamped_into_the_grid() {
        let n = [5, 4, 2];
        assert_eq!(cell([-3.0, 1.5, 9.0], n), ([0, 1, 0], [0.0, 0.5, 1.0]));
        assert_eq!(cell([4.0, 3.0, 1.0], n), ([3, 2, 0], [1.0, 1.0, 1.0]));
        assert_eq!(cell_axis(2.75, 4), (2, 0.75));
        let max_cell = n.map(|d| (d - 2) as f32);
        assert_eq!(cell_f32([-3.0, 1.5, 9.0], max_cell), ([0, 1, 0], [0.0, 0.5, 1.0]));
        assert_eq!(cell_f32([4.0, 3.0, 1.0], max_cell), ([3, 2, 0], [1.0, 1.0, 1.0]));
        // A NaN lands in cell 0: NaN fractions in f64 (clamp keeps it), 0 in f32 (max drops it).
        let (c, f) = cell([f64::NAN, 0.0, 0.0], n);
        assert!(c == [0, 0, 0] && f[0].is_nan());
        assert_eq!(cell_f32([f32::NAN, 0.0, 0.0], max_cell), ([0, 0, 0], [0.0; 3]));
        // Inside, f32 and f64 find the same cell and fraction (exact in both).
        let mut r = rng(3);
        for _ in 0..1000 {
            let p = [r() * 6.0 - 1.0, r() * 5.0 - 1.0, r() * 3.0 - 1.0];
            let (c, f) = cell(p.map(f64::from), n);
            let (c32, f32_) = cell_f32(p, max_cell);
            assert_eq!(c.map(|v| v as u32), c32, "{p:?}");
            assert_eq!(f.map(|v| v as f32), f32_, "{p:?}");
        }
    }

    /// The stated orders, written out: each variant is bitwise the formula in its doc comment,
    /// the variants differ in the last bits, and channels interpolate independently.
    #[test]
    fn the_orders_are_the_stated_ones() {
        let lerp = |a: f32, b: f32, t: f32| a + t * (b - a);
        let mut r = rng(11);
        let mut differ = 0;
        for _ in 0..2000 {
            let v: [f32; 8] = std::array::from_fn(|_| r() * 1000.0 - 300.0);
            let f = [r(), r(), r()];
            let xyz = lerp(
                lerp(lerp(v[0], v[1], f[0]), lerp(v[2], v[3], f[0]), f[1]),
                lerp(lerp(v[4], v[5], f[0]), lerp(v[6], v[7], f[0]), f[1]),
                f[2],
            );
            let yzx = lerp(
                lerp(lerp(v[0], v[2], f[1]), lerp(v[4], v[6], f[1]), f[2]),
                lerp(lerp(v[1], v[3], f[1]), lerp(v[5], v[7], f[1]), f[2]),
                f[0],
            );
            let mut sum = 0f32;
            for (k, d) in CORNERS.iter().enumerate() {
                let w = |a: usize| if d[a] == 1 { f[a] } else { 1.0 - f[a] };
                sum += w(0) * w(1) * w(2) * v[k];
            }
            assert_eq!(lerp_xyz(v, f).to_bits(), xyz.to_bits());
            assert_eq!(lerp_yzx(v, f).to_bits(), yzx.to_bits());
            assert_eq!(weighted_sum(v, f).to_bits(), sum.to_bits());
            differ += (xyz != yzx || xyz != sum) as u32;
            // Two channels: each as if alone.
            let two: [[f32; 2]; 8] = v.map(|x| [x, -0.5 * x]);
            let [a, b] = lerp_xyz(two, f);
            assert_eq!([a.to_bits(), b.to_bits()], [xyz.to_bits(), lerp_xyz(two.map(|c| c[1]), f).to_bits()]);
        }
        // The orders are not interchangeable: they round differently.
        assert!(differ > 100, "{differ}");
    }
}
