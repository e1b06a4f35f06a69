//! Empty-space skipping inside a stored block: each block cut into 4×4×4 cells, a cell
//! marked occupied when τ gives any value the reconstruction can take in it a non-zero
//! opacity (the multiresolution counterpart of the brick grid's fine bricks,
//! `lumivol_core::grid::BrickGrid`). Rays skip unoccupied cells to their exit, as they skip
//! transparent blocks; with a fixed step the picture is unchanged (tested).
//!
//! Invalidated by: τ, the selection (levels change the values a cell can take). The camera
//! invalidates nothing.

use super::sample::Slot;
use super::MultiresSampler;
use lumivol_core::multires::Interblock;
use lumivol_core::tf::TfLut;
use rayon::prelude::*;

/// Cells per block edge (a block's mask has `CELLS³` = 64 bits).
pub const CELLS: usize = 4;

/// Per block, bit `x + 4·(y + 4·z)` set when cell `(x, y, z)` may hold a sample τ makes
/// visible; 0 for the blocks rays skip whole (empty, or transparent: skipped by its flag as on
/// the GPU, although near a coarse neighbour its reconstruction can reach the neighbour's
/// values).
pub fn occupancy(s: &MultiresSampler, lut: &TfLut) -> Vec<u64> {
    (0..s.layout().block_count())
        .into_par_iter()
        .map(|b| block_occupancy(s, lut, s.layout().coords(b)))
        .collect()
}

/// [`occupancy`] of the one block `c` (what a frame computes on a ray's first visit: a frame
/// of a large volume whose rays meet few of its blocks pays for those alone).
pub fn block_occupancy(s: &MultiresSampler, lut: &TfLut, c: [usize; 3]) -> u64 {
    if s.march_entry(c, true).1 {
        return 0;
    }
    block_mask(s, lut, c)
}

/// [`occupancy`] of block `c`: the range of values each cell can take, classified by τ.
fn block_mask(s: &MultiresSampler, lut: &TfLut, c: [usize; 3]) -> u64 {
    let lay = s.layout();
    let home = s.slot(c);
    let w = lay.block as f32 / CELLS as f32;
    // The neighbours whose weight can reach into the block (interblock interpolation only):
    // within half the home block's sample spacing of the face toward each.
    let mut near: Vec<([i64; 3], Slot)> = Vec::new();
    if s.interblock() == Interblock::Blend {
        for k in 0..27usize {
            let d = [k % 3, (k / 3) % 3, k / 9].map(|v| v as i64 - 1);
            let n = [0, 1, 2].map(|a| c[a] as i64 + d[a]);
            if d != [0; 3] && (0..3).all(|a| n[a] >= 0 && n[a] < lay.grid[a] as i64) {
                near.push((d, s.slot(n.map(|v| v as usize))));
            }
        }
    }
    let reach = 0.5 * home.h;
    let bs = lay.block as f32;
    let mut mask = 0u64;
    for z in 0..CELLS {
        for y in 0..CELLS {
            for x in 0..CELLS {
                let i = [x, y, z];
                let lo = [0, 1, 2].map(|a| home.origin[a] + i[a] as f32 * w);
                let hi = lo.map(|v| v + w);
                // Step 1: the values the home block's own samples give in the cell.
                let [mut mn, mut mx] = s.slot_range(&home, lo, hi);
                // Step 2: with interblock interpolation, each neighbour with weight in the
                // cell adds the values of its samples nearest to it (clamped, as it is read).
                for (d, sl) in &near {
                    let touches = (0..3).all(|a| match d[a] {
                        1 => hi[a] > home.origin[a] + bs - reach,
                        -1 => lo[a] < home.origin[a] + reach,
                        _ => true,
                    });
                    if touches {
                        let [a, b] = s.slot_range(sl, lo, hi);
                        mn = mn.min(a);
                        mx = mx.max(b);
                    }
                }
                // Step 3: occupied when τ gives any value in the range an opacity.
                if lut.any_opaque(mn, mx) {
                    mask |= 1 << (x + CELLS * (y + CELLS * z));
                }
            }
        }
    }
    mask
}
