//! The x–y exchanged copy of the volume for x-dominant pairs (sweep step 2) and the way its sum
//! comes back (step 5).

use glam::{DMat3, DVec3};
use lumivol_core::Geometry;
use rayon::prelude::*;

/// The geometry of the grid with index axes x and y exchanged: the same world positions.
pub(super) fn swap_xy(g: &Geometry) -> Geometry {
    Geometry {
        spacing: DVec3::new(g.spacing.y, g.spacing.x, g.spacing.z),
        origin: g.origin,
        direction: DMat3::from_cols(g.direction.y_axis, g.direction.x_axis, g.direction.z_axis),
    }
}

/// Tile edge of the x–y transposes.
const TILE: usize = 32;

/// `data` (dims `d`, x fastest) with x and y exchanged: voxel `(x, y, z)` at `y + d₁·(x + d₀·z)`.
pub(super) fn transpose_xy<T: Copy + Send + Sync>(data: &[T], d: [usize; 3]) -> Vec<T> {
    let plane = d[0] * d[1];
    let Some(&fill) = data.first() else { return vec![] };
    let mut out = vec![fill; data.len()];
    out.par_chunks_mut(plane.max(1)).zip(data.par_chunks(plane.max(1))).for_each(|(dst, src)| {
        for y0 in (0..d[1]).step_by(TILE) {
            for x0 in (0..d[0]).step_by(TILE) {
                for y in y0..(y0 + TILE).min(d[1]) {
                    for x in x0..(x0 + TILE).min(d[0]) {
                        dst[y + d[1] * x] = src[x + d[0] * y];
                    }
                }
            }
        }
    });
    out
}

/// Adds `alt` (dims `d`, the x–y exchanged grid) into `sum` (the original grid).
pub(super) fn add_transposed_xy(alt: &[f32], d: [usize; 3], sum: &mut [f32]) {
    let plane = d[0] * d[1];
    sum.par_chunks_mut(plane.max(1)).zip(alt.par_chunks(plane.max(1))).for_each(|(dst, src)| {
        // `src` has x' = original y fastest (d[0] = original ny), `dst` original x fastest.
        for y0 in (0..d[0]).step_by(TILE) {
            for x0 in (0..d[1]).step_by(TILE) {
                for y in y0..(y0 + TILE).min(d[0]) {
                    for x in x0..(x0 + TILE).min(d[1]) {
                        dst[x + d[1] * y] += src[y + d[0] * x];
                    }
                }
            }
        }
    });
}
