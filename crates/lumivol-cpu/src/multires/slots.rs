//! What the illumination passes on blocks share: where the samples of an atlas slot sit, and
//! the parallel loop over blocks that fills one value per slot sample.

use lumivol_core::multires::{Atlas, BlockLayout, Interblock};
use lumivol_core::progress::Progress;
use lumivol_core::{CoreError, Result};
use rayon::prelude::*;

/// The voxel-index positions of block `b`'s slot samples at level `l`, in slot order (x
/// fastest): sample `i` at `b·B − ½ + (i + ½)·2ˡ` per axis (lumivol_core::multires), for
/// [`Interblock::Padded`] also the one-sample border (`i = −1` and `i = s`) at the positions
/// `write_block` reads it from: the global level coordinate clamped to the blocks' extent.
/// Every position is then clamped into the data box `[0, n − 1]`, as the passes clamp their
/// samples (a partial block's samples past the last voxel take the last voxel's value).
pub(crate) fn slot_positions(lay: &BlockLayout, interblock: Interblock, b: usize, l: usize) -> Vec<[f32; 3]> {
    let s = lay.samples(l);
    let h = (1u32 << l) as f64;
    let c = lay.coords(b);
    let (edge, first) = match interblock {
        Interblock::Blend => (s, 0i64),
        Interblock::Padded | Interblock::Baked => (s + 2, -1i64),
    };
    // Per axis, the positions of the slot's samples along it.
    let axis = |a: usize| -> Vec<f32> {
        let top = (lay.grid[a] * s) as i64 - 1;
        let max = (lay.dims[a] - 1) as f64;
        (0..edge as i64)
            .map(|j| {
                let g = ((c[a] * s) as i64 + first + j).clamp(0, top);
                (-0.5 + (g as f64 + 0.5) * h).clamp(0.0, max) as f32
            })
            .collect()
    };
    let (px, py, pz) = (axis(0), axis(1), axis(2));
    let mut out = Vec::with_capacity(edge * edge * edge);
    for &z in &pz {
        for &y in &py {
            for &x in &px {
                out.push([x, y, z]);
            }
        }
    }
    out
}

/// One value per sample of `atlas`: `f(b, positions)` gives block `b`'s slot values for the
/// positions of [`slot_positions`], for every block `b` with `want(b)`, in parallel over blocks,
/// a progress unit per block; the other samples (freed slots, unwanted blocks) keep `fill`'s
/// value at the same index, or `default` where `fill` is `None`. Cancellable between blocks.
pub(crate) fn fill_blocks(
    lay: &BlockLayout,
    atlas: &Atlas,
    fill: Option<&[f32]>,
    default: f32,
    want: impl Fn(usize) -> bool + Sync,
    f: impl Fn(usize, &[[f32; 3]]) -> Vec<f32> + Sync,
    progress: &dyn Progress,
) -> Result<(Vec<f32>, usize)> {
    let index = atlas.index();
    let mut out = match fill {
        Some(v) => v.to_vec(),
        None => vec![default; atlas.data().len()],
    };
    if out.len() != atlas.data().len() {
        return Err(CoreError::InvalidParameter("block values of another atlas".into()));
    }
    // Step 1: each wanted block's values, in parallel, on their own (slots are disjoint).
    let blocks: Vec<usize> = (0..index.len()).filter(|&b| want(b)).collect();
    let values = blocks
        .par_iter()
        .map(|&b| {
            if progress.cancelled() {
                return Err(CoreError::Cancelled);
            }
            let l = (index[b][1] & 0xff) as usize;
            let v = f(b, &slot_positions(lay, atlas.layout(), b, l));
            progress.advance(1);
            Ok(v)
        })
        .collect::<Result<Vec<Vec<f32>>>>()?;
    // Step 2: into their slots.
    for (&b, v) in blocks.iter().zip(values) {
        let off = index[b][0] as usize;
        out[off..off + v.len()].copy_from_slice(&v);
    }
    Ok((out, blocks.len()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use lumivol_core::multires::BlockSize;

    #[test]
    fn slot_positions_follow_the_block_layout() {
        let lay = BlockLayout::new([20, 16, 16], BlockSize::B8);
        // Block (1, 0, 0) at level 1: 4 samples per edge, 2 voxels apart, from 8 + ½.
        let p = slot_positions(&lay, Interblock::Blend, 1, 1);
        assert_eq!(p.len(), 64);
        assert_eq!(p[0], [8.5, 0.5, 0.5]);
        assert_eq!(p[3], [14.5, 0.5, 0.5]);
        // Block (2, 0, 0) is partial (voxels 16 … 19): its level-0 samples past 19 clamp to 19.
        let p = slot_positions(&lay, Interblock::Blend, 2, 0);
        assert_eq!(p[7][0], 19.0);
        // Padded: the border lies in the neighbours, clamped at the volume's faces.
        let p = slot_positions(&lay, Interblock::Padded, 0, 1);
        assert_eq!(p.len(), 216);
        assert_eq!(p[0], [0.5, 0.5, 0.5]);
        assert_eq!(p[5], [8.5, 0.5, 0.5]);
    }
}
