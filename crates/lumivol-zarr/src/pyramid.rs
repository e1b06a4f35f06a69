//! The next-coarser pyramid level: means of 2×2×2 cells.

use lumivol_core::volume::Voxel;
use lumivol_core::{with_voxels, Result, Volume};
use rayon::prelude::*;

/// The factor each axis of `dims` shrinks by: 2, or 1 for an axis of one voxel.
pub fn factors(dims: [usize; 3]) -> [usize; 3] {
    dims.map(|d| if d > 1 { 2 } else { 1 })
}

/// `vol` halved along every axis longer than one voxel: each voxel the mean of its cell of up
/// to 2×2×2 voxels (fewer at an odd edge), rounded to the nearest value of the voxel type. The
/// geometry follows: spacing doubled, the origin moved to the first cell's centre.
pub fn halve(vol: &Volume) -> Result<Volume> {
    let d = vol.dims();
    let f = factors(d);
    let out = [0, 1, 2].map(|k| d[k].div_ceil(f[k]));
    let data = with_voxels!(vol.data(), v => Voxel::into_data(halve_typed(v, d, f, out)));
    let g = vol.geometry;
    let fv = glam::DVec3::new(f[0] as f64, f[1] as f64, f[2] as f64);
    let mut geometry = g;
    geometry.spacing = g.spacing * fv;
    geometry.origin = g.index_to_world((fv - 1.0) * 0.5);
    Ok(Volume::new(out, data, geometry)?.with_rescale(vol.rescale)?.with_name(vol.name.clone()))
}

fn halve_typed<T: Voxel + Send + Sync>(src: &[T], d: [usize; 3], f: [usize; 3], o: [usize; 3]) -> Vec<T> {
    let mut dst = vec![T::from_f64(0.0); o[0] * o[1] * o[2]];
    dst.par_chunks_mut(o[0] * o[1]).enumerate().for_each(|(z, slice)| {
        let zs = z * f[2]..(z * f[2] + f[2]).min(d[2]);
        for y in 0..o[1] {
            let ys = y * f[1]..(y * f[1] + f[1]).min(d[1]);
            for x in 0..o[0] {
                let xs = x * f[0]..(x * f[0] + f[0]).min(d[0]);
                let (mut sum, mut n) = (0.0f64, 0u32);
                for zz in zs.clone() {
                    for yy in ys.clone() {
                        for xx in xs.clone() {
                            sum += src[xx + d[0] * (yy + d[1] * zz)].to_f64();
                            n += 1;
                        }
                    }
                }
                slice[x + o[0] * y] = T::from_f64(sum / n as f64);
            }
        }
    });
    dst
}

#[cfg(test)]
mod tests {
    use super::*;
    use lumivol_core::{Geometry, VoxelData};

    #[test]
    fn means_of_cells_with_odd_edges() {
        // 3×2×1: cells {0,1}×{0,1} and {2}×{0,1}.
        let v = Volume::new([3, 2, 1], VoxelData::U8(vec![0, 2, 10, 4, 6, 20].into()), Geometry::default())
            .unwrap();
        let h = halve(&v).unwrap();
        assert_eq!(h.dims(), [2, 1, 1]);
        assert_eq!(h.data(), &VoxelData::U8(vec![3, 15].into()));
        assert_eq!(h.geometry.spacing, glam::DVec3::new(2.0, 2.0, 1.0));
        // The first cell's centre: (0.5, 0.5, 0) in the input's index space.
        assert_eq!(h.geometry.origin, glam::DVec3::new(0.5, 0.5, 0.0));
    }
}
