//! The ray caster's per-sample look-ups, made cheap: a sample's fine brick and its τ entry,
//! each clamped in floats before one truncation (the definitions they must equal are
//! [`BrickGrid::fine_of_cell`] of the sampler's clamped cell and [`TfLut::index`]).

use crate::sample::truncate;
use glam::Vec3A;
use lumivol_core::grid::{BrickGrid, FINE};
use lumivol_core::tf::TfLut;

/// The fine brick ([`FINE`]³ cells) of a sample position: the position scaled to fine-brick
/// units and clamped in floats (one SIMD `min` for the three axes), then truncated. It gives
/// the fine brick of the sample's clamped cell
/// ([`Sampler::cell_coords_inside`](crate::sample::Sampler::cell_coords_inside)), since
/// ⌊p / F⌋ = ⌊⌊p⌋ / F⌋ for p ≥ 0, for every position the march produces (inside the volume up
/// to rounding). Far outside, or for a NaN lane, the two may differ (a NaN lane gives the last
/// fine brick here, cell 0 there); the index stays in the grid, and only the skip test reads it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FineIndex {
    /// Largest fine-brick coordinate per axis.
    max: Vec3A,
    stride_y: u32,
    stride_z: u32,
}

impl FineIndex {
    pub fn new(grid: &BrickGrid) -> FineIndex {
        let d = grid.fine_dims;
        FineIndex {
            max: Vec3A::new((d[0] - 1) as f32, (d[1] - 1) as f32, (d[2] - 1) as f32),
            stride_y: d[0] as u32,
            stride_z: (d[0] * d[1]) as u32,
        }
    }

    /// The linear index of the fine brick holding `p` (an index-space sample position). A NaN
    /// lane lands on the last fine brick (`minps` gives the bound), so the index is always in
    /// the grid.
    #[inline(always)]
    pub fn of(&self, p: Vec3A) -> usize {
        let q = (p * (1.0 / FINE as f32)).min(self.max);
        let [x, y, z, _] = truncate(q).map(|v| v as u32);
        x.wrapping_add(y.wrapping_mul(self.stride_y)).wrapping_add(z.wrapping_mul(self.stride_z)) as usize
    }
}

/// [`TfLut::index`] for the march's inner loop: the same entry, clamped in floats before one
/// truncation instead of after a saturating conversion.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LutIndex {
    raw_min: f32,
    scale: f32,
    /// The last entry, as a float.
    last: f32,
}

impl LutIndex {
    pub fn new(lut: &TfLut) -> LutIndex {
        LutIndex { raw_min: lut.raw_min, scale: lut.scale, last: lut.rgba.len().saturating_sub(1) as f32 }
    }

    /// The entry of raw value `v`, in `[0, last]` (NaN gives 0, as [`TfLut::index`] does).
    #[inline(always)]
    pub fn of(&self, v: f32) -> usize {
        let x = (v - self.raw_min) * self.scale + 0.5;
        // (`if` selects: maxss/minss, where `f32::clamp` adds NaN handling; NaN > 0 is false.)
        let x = if x > 0.0 { x } else { 0.0 };
        let x = if x < self.last { x } else { self.last };
        truncate(Vec3A::splat(x))[0] as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raycast::test_util::{grid, lcg};
    use crate::sample::Sampler;

    /// The fine index of a position is the fine brick of the sampler's clamped cell there,
    /// inside the volume, a rounding error outside it, and on its last face; and the LUT
    /// index is [`TfLut::index`], NaN and out-of-range values included.
    #[test]
    fn fast_indices_agree_with_their_definitions() {
        for n in [36, 37] {
            let g = grid(n);
            let data = vec![0u8; n * n * n];
            let s = Sampler::new(&data, [n; 3]).unwrap();
            let fine = FineIndex::new(&g);
            let last = (n - 1) as f32;
            let mut st = 3u64;
            let mut ps: Vec<Vec3A> =
                (0..2000).map(|_| Vec3A::new(lcg(&mut st), lcg(&mut st), lcg(&mut st)) * last).collect();
            ps.extend([
                Vec3A::ZERO,
                Vec3A::splat(last),
                Vec3A::new(-1e-5, last + 1e-4, 1.9999),
                Vec3A::splat(2.0),
            ]);
            for p in ps {
                let (cell, _) = s.cell_coords_inside(p);
                assert_eq!(fine.of(p), g.fine_of_cell(cell), "n {n}, p {p}");
            }
            assert!(fine.of(Vec3A::splat(f32::NAN)) < g.fine_dims.iter().product(), "NaN lands in the grid");
        }
        let tf = lumivol_core::TransferFunction {
            name: "test".into(),
            space: lumivol_core::tf::TfSpace::Value,
            color: vec![[-1000.0, 0.0, 0.0, 0.0], [3000.0, 1.0, 1.0, 1.0]],
            opacity: vec![[-1000.0, 0.0], [200.0, 0.0], [3000.0, 1.0]],
            emission: vec![],
        };
        let range = lumivol_core::Range { min: -1000.0, max: 3000.0 };
        let lut = TfLut::new(&tf, range, lumivol_core::Rescale::default(), range).unwrap();
        let li = LutIndex::new(&lut);
        let mut st = 5u64;
        let mut vs: Vec<f32> = (0..5000).map(|_| lcg(&mut st) * 6000.0 - 1500.0).collect();
        vs.extend([f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -1000.0, 3000.0, 1e30, -1e30]);
        for v in vs {
            assert_eq!(li.of(v), lut.index(v), "raw {v}");
        }
    }
}
