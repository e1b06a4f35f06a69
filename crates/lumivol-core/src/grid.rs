//! The min–max brick grid used for empty-space skipping (TECHNIQUES.md §0; pbrt-v4's majorant
//! grids). The volume is cut into bricks of [`BRICK`]³ cells; each brick keeps the range of
//! raw values of the voxels its cells touch (one voxel of overlap, so trilinear samples inside
//! the brick never read outside the range). Classifying the grid against a transfer function
//! marks the bricks whose range maps to α = 0 everywhere: rays skip them.
//!
//! Two levels: rays walk the coarse bricks ([`BRICK`]³ cells) with a DDA, and inside an occupied
//! one test each sample's fine brick ([`FINE`]³ cells) before reconstructing it.
//!
//! Invalidated by: data (rebuild), τ (reclassify only, O(bricks)).

use crate::tf::TfLut;
use crate::volume::{Volume, Voxel};
use crate::with_voxels;

/// Cells per brick edge (the bricks rays walk).
pub const BRICK: usize = 8;
/// Cells per fine brick edge (tested per sample inside occupied bricks).
pub const FINE: usize = 2;
/// Fine bricks per brick edge.
const PER: usize = BRICK / FINE;

/// Per-brick raw value ranges at two levels.
#[derive(Debug, Clone, PartialEq)]
pub struct BrickGrid {
    /// Bricks along x, y, z.
    pub dims: [usize; 3],
    /// `[min, max]` raw value per brick, x fastest.
    pub ranges: Vec<[f32; 2]>,
    /// Fine bricks along x, y, z.
    pub fine_dims: [usize; 3],
    /// `[min, max]` raw value per fine brick, x fastest.
    pub fine_ranges: Vec<[f32; 2]>,
    /// Linear-index strides of the fine grid along y and z.
    fine_stride: [u32; 2],
}

/// Which bricks may hold visible samples, at both levels.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Occupancy {
    /// Per brick.
    pub coarse: Vec<bool>,
    /// Per fine brick, one bit each (bit `i % 64` of word `i / 64`), so that the fine level
    /// of a 512³ volume stays in a few MiB of cache.
    pub fine_bits: Vec<u64>,
}

fn pack_bits(it: impl Iterator<Item = bool>) -> Vec<u64> {
    let mut out = Vec::new();
    for (i, b) in it.enumerate() {
        if i % 64 == 0 {
            out.push(0);
        }
        if b {
            if let Some(w) = out.last_mut() {
                *w |= 1 << (i % 64);
            }
        }
    }
    out
}

impl Occupancy {
    /// True if fine brick `i` may hold visible samples.
    #[inline(always)]
    pub fn fine_occupied(&self, i: usize) -> bool {
        self.fine_bits.get(i >> 6).is_some_and(|w| (w >> (i & 63)) & 1 != 0)
    }

    /// The voxel-index box `(lo, hi)` around the occupied bricks of `grid`, clamped to the
    /// volume (`max` = n − 1 per axis); `None` when no brick is occupied.
    pub fn bounding_box(&self, grid: &BrickGrid, max: [f32; 3]) -> Option<([f32; 3], [f32; 3])> {
        let mut lo = [usize::MAX; 3];
        let mut hi = [0usize; 3];
        let d = grid.dims;
        for z in 0..d[2] {
            for y in 0..d[1] {
                for x in 0..d[0] {
                    if self.coarse[x + d[0] * (y + d[1] * z)] {
                        for (a, c) in [x, y, z].into_iter().enumerate() {
                            lo[a] = lo[a].min(c);
                            hi[a] = hi[a].max(c + 1);
                        }
                    }
                }
            }
        }
        if lo[0] == usize::MAX {
            return None;
        }
        let b = BRICK as f32;
        Some((
            [0, 1, 2].map(|a| (lo[a] as f32 * b).min(max[a])),
            [0, 1, 2].map(|a| (hi[a] as f32 * b).min(max[a])),
        ))
    }

    /// Fraction of coarse bricks occupied.
    pub fn fraction(&self) -> f64 {
        if self.coarse.is_empty() {
            return 1.0;
        }
        self.coarse.iter().filter(|&&b| b).count() as f64 / self.coarse.len() as f64
    }
}

impl BrickGrid {
    /// True if this grid was built for a volume of `dims` voxels (the grid of one volume handed
    /// to a renderer or pass of another is refused with this).
    pub fn fits(&self, dims: [usize; 3]) -> bool {
        let cells = dims.map(|n| n.saturating_sub(1).max(1));
        self.fine_dims == cells.map(|c| c.div_ceil(FINE)) && self.dims == cells.map(|c| c.div_ceil(BRICK))
    }

    /// Builds the grid of `vol` (one pass over the voxels).
    pub fn new(vol: &Volume) -> BrickGrid {
        let d = vol.dims();
        let cells = d.map(|n| (n - 1).max(1));
        let fine_dims = cells.map(|c| c.div_ceil(FINE));
        let mut fine_ranges = vec![[0f32; 2]; fine_dims[0] * fine_dims[1] * fine_dims[2]];
        with_voxels!(vol.data(), v => build_fine(v, d, fine_dims, &mut fine_ranges));
        // A brick is the union of the fine bricks it covers.
        let dims = cells.map(|c| c.div_ceil(BRICK));
        let mut ranges = vec![[f32::INFINITY, f32::NEG_INFINITY]; dims[0] * dims[1] * dims[2]];
        for z in 0..fine_dims[2] {
            for y in 0..fine_dims[1] {
                for x in 0..fine_dims[0] {
                    let f = fine_ranges[x + fine_dims[0] * (y + fine_dims[1] * z)];
                    let r = &mut ranges[x / PER + dims[0] * (y / PER + dims[1] * (z / PER))];
                    r[0] = r[0].min(f[0]);
                    r[1] = r[1].max(f[1]);
                }
            }
        }
        let fine_stride = [fine_dims[0] as u32, (fine_dims[0] * fine_dims[1]) as u32];
        BrickGrid { dims, ranges, fine_dims, fine_ranges, fine_stride }
    }

    /// Brick index of a voxel-space position (clamped into the grid).
    #[inline(always)]
    pub fn brick_of(&self, p: [f32; 3]) -> [usize; 3] {
        let f = |i: usize| ((p[i].max(0.0) as usize) / BRICK).min(self.dims[i] - 1);
        [f(0), f(1), f(2)]
    }

    /// Linear index of brick `b`.
    #[inline(always)]
    pub fn linear(&self, b: [usize; 3]) -> usize {
        b[0] + self.dims[0] * (b[1] + self.dims[1] * b[2])
    }

    /// Linear index of the fine brick holding the cell with lower corner `c`.
    #[inline(always)]
    pub fn fine_of_cell(&self, c: [u32; 3]) -> usize {
        let f = FINE as u32;
        ((c[0] / f) + self.fine_dims[0] as u32 * ((c[1] / f) + self.fine_dims[1] as u32 * (c[2] / f)))
            as usize
    }

    /// Occupancy for DVR: where some value in the brick has α > 0 under `lut`.
    pub fn classify(&self, lut: &TfLut) -> Occupancy {
        let test = |r: &[f32; 2]| r[0] <= r[1] && lut.any_opaque(r[0], r[1]);
        Occupancy {
            coarse: self.ranges.iter().map(test).collect(),
            fine_bits: pack_bits(self.fine_ranges.iter().map(test)),
        }
    }

    /// Occupancy for isosurfaces: where the brick holds a value at or beyond the raw
    /// iso-value on the inside (`sign` = the rescale slope's sign: inside is
    /// `sign·(raw − iso) ≥ 0`). Bricks wholly outside are skipped; bricks wholly inside are
    /// kept, so a ray entering the surface there still finds it.
    pub fn classify_iso(&self, raw_iso: f32, sign: f32) -> Occupancy {
        let test = |r: &[f32; 2]| if sign >= 0.0 { r[1] >= raw_iso } else { r[0] <= raw_iso };
        Occupancy {
            coarse: self.ranges.iter().map(test).collect(),
            fine_bits: pack_bits(self.fine_ranges.iter().map(test)),
        }
    }
}

/// Fine brick (bx, by, bz) covers cells [F·b, F·b + F) and so voxels F·b ..= F·b + F (clamped):
/// one voxel of overlap with the next, so a trilinear sample in its cells stays in its range.
fn build_fine<T: Voxel>(v: &[T], d: [usize; 3], bd: [usize; 3], ranges: &mut [[f32; 2]]) {
    for bz in 0..bd[2] {
        let z1 = (bz * FINE + FINE).min(d[2] - 1);
        for by in 0..bd[1] {
            let y1 = (by * FINE + FINE).min(d[1] - 1);
            for bx in 0..bd[0] {
                let x0 = bx * FINE;
                let x1 = (x0 + FINE).min(d[0] - 1);
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                for z in bz * FINE..=z1 {
                    for y in by * FINE..=y1 {
                        for &x in &v[d[0] * (y + d[1] * z)..][x0..=x1] {
                            let x = x.to_f32();
                            lo = lo.min(x);
                            hi = hi.max(x);
                        }
                    }
                }
                ranges[bx + bd[0] * (by + bd[1] * bz)] = [lo, hi];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::{Geometry, VoxelData};

    #[test]
    fn ranges_cover_every_cell_voxel() {
        let n = 20;
        let mut data = vec![0u8; n * n * n];
        // One bright voxel on a brick boundary (x = 8) must be in both bricks that touch it.
        data[8 + n * (3 + n * 3)] = 200;
        let v = Volume::new([n, n, n], VoxelData::U8(data.into()), Geometry::default()).unwrap();
        let g = BrickGrid::new(&v);
        assert_eq!(g.dims, [3, 3, 3]);
        assert_eq!(g.ranges[g.linear([0, 0, 0])], [0.0, 200.0]);
        assert_eq!(g.ranges[g.linear([1, 0, 0])], [0.0, 200.0]);
        assert_eq!(g.ranges[g.linear([2, 0, 0])], [0.0, 0.0]);
        assert_eq!(g.classify_iso(100.0, 1.0).coarse.iter().filter(|&&b| b).count(), 2);
        // With a negative slope, inside is below the iso-value: every brick holds a 0.
        assert!(g.classify_iso(100.0, -1.0).coarse.iter().all(|&b| b));
        // Fine level: the voxel at x = 8 touches fine bricks 1 and 2 along x (cells 4..8, 8..12).
        let occ = g.classify_iso(100.0, 1.0);
        assert_eq!(occ.fine_bits.iter().map(|w| w.count_ones()).sum::<u32>(), 2);
        assert!(occ.fine_occupied(g.fine_of_cell([7, 3, 3])) && occ.fine_occupied(g.fine_of_cell([8, 3, 3])));
        assert!(!occ.fine_occupied(g.fine_of_cell([3, 3, 3])));
    }
}
