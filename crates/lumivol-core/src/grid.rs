//! The min–max brick grid used for empty-space skipping (TECHNIQUES.md §0; pbrt-v4's majorant
//! grids). The volume is cut into bricks of [`BRICK`]³ cells; each brick keeps the range of
//! raw values of the voxels its cells touch (one voxel of overlap, so trilinear samples inside
//! the brick never read outside the range). Classifying the grid against a transfer function
//! marks the bricks whose range maps to α = 0 everywhere: rays skip them.
//!
//! Invalidated by: data (rebuild), τ (reclassify only, O(bricks)).

use crate::tf::TfLut;
use crate::volume::{Volume, Voxel};
use crate::with_voxels;

/// Cells per brick edge.
pub const BRICK: usize = 8;

/// Per-brick raw value ranges.
#[derive(Debug, Clone, PartialEq)]
pub struct BrickGrid {
    /// Bricks along x, y, z.
    pub dims: [usize; 3],
    /// `[min, max]` raw value per brick, x fastest.
    pub ranges: Vec<[f32; 2]>,
}

impl BrickGrid {
    /// Builds the grid of `vol`.
    pub fn new(vol: &Volume) -> BrickGrid {
        let d = vol.dims();
        let cells = d.map(|n| (n - 1).max(1));
        let dims = cells.map(|c| c.div_ceil(BRICK));
        let mut ranges = vec![[0f32; 2]; dims[0] * dims[1] * dims[2]];
        with_voxels!(vol.data(), v => build(v, d, dims, &mut ranges));
        BrickGrid { dims, ranges }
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

    /// Occupancy for DVR: `true` where some value in the brick has α > 0 under `lut`.
    pub fn classify(&self, lut: &TfLut) -> Vec<bool> {
        self.ranges.iter().map(|r| r[0] <= r[1] && lut.any_opaque(r[0], r[1])).collect()
    }

    /// Occupancy for isosurfaces: `true` where the brick's range contains the raw iso-value.
    pub fn classify_iso(&self, raw_iso: f32) -> Vec<bool> {
        self.ranges.iter().map(|r| r[0] <= raw_iso && raw_iso <= r[1]).collect()
    }
}

fn build<T: Voxel>(v: &[T], d: [usize; 3], bd: [usize; 3], ranges: &mut [[f32; 2]]) {
    // Brick (bx, by, bz) covers cells [B·b, B·b + B) and so voxels B·b ..= B·b + B (clamped):
    // one voxel of overlap with the next brick, so a trilinear sample in its cells stays in range.
    for bz in 0..bd[2] {
        let z1 = (bz * BRICK + BRICK).min(d[2] - 1);
        for by in 0..bd[1] {
            let y1 = (by * BRICK + BRICK).min(d[1] - 1);
            for bx in 0..bd[0] {
                let x0 = bx * BRICK;
                let x1 = (x0 + BRICK).min(d[0] - 1);
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                for z in bz * BRICK..=z1 {
                    for y in by * BRICK..=y1 {
                        let row = &v[d[0] * (y + d[1] * z)..][x0..=x1];
                        for &x in row {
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
        let v = Volume::new([n, n, n], VoxelData::U8(data), Geometry::default()).unwrap();
        let g = BrickGrid::new(&v);
        assert_eq!(g.dims, [3, 3, 3]);
        assert_eq!(g.ranges[g.linear([0, 0, 0])], [0.0, 200.0]);
        assert_eq!(g.ranges[g.linear([1, 0, 0])], [0.0, 200.0]);
        assert_eq!(g.ranges[g.linear([2, 0, 0])], [0.0, 0.0]);
        assert_eq!(g.classify_iso(100.0).iter().filter(|&&b| b).count(), 2);
    }
}
