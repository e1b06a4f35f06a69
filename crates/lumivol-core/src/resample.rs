//! Resampling a volume onto another number of voxels over the same box, by trilinear
//! interpolation: for benchmarks at sizes no data set has (the seed's 512³ from a 256³ CT) and
//! for tests.

use crate::error::{CoreError, Result};
use crate::interp::{cell_axis, lerp_xyz, CORNERS};
use crate::volume::{Volume, Voxel, VoxelData};
use crate::with_voxels;
use glam::DVec3;

/// `vol` resampled trilinearly onto `dims` voxels (each ≥ 2) spanning the same world box (the
/// first and last voxel centres stay where they are, the spacing scales to match), in the
/// volume's own voxel type (integer types rounded and saturated), with its rescale and name.
/// Errors: a dimension below 2 in `dims` or in `vol`, or more voxels than `usize` counts.
pub fn resampled(vol: &Volume, dims: [usize; 3]) -> Result<Volume> {
    let n = vol.dims();
    if dims.iter().chain(&n).any(|&d| d < 2) {
        return Err(CoreError::InvalidParameter(format!(
            "resampling {n:?} to {dims:?}: every dimension needs at least 2 voxels"
        )));
    }
    let count = dims[0]
        .checked_mul(dims[1])
        .and_then(|v| v.checked_mul(dims[2]))
        .ok_or_else(|| CoreError::InvalidParameter(format!("{dims:?} voxels overflow")))?;
    let data = with_voxels!(vol.data(), v => resample_typed(v, n, dims, count));
    let mut geometry = vol.geometry;
    let scale = |a: usize| (n[a] - 1) as f64 / (dims[a] - 1) as f64;
    geometry.spacing *= DVec3::new(scale(0), scale(1), scale(2));
    Ok(Volume::new(dims, data, geometry)?.with_rescale(vol.rescale)?.with_name(vol.name.clone()))
}

/// `vol` [`resampled`] to `factor` times its voxels per axis, named `"<name> ×factor"`; `vol`
/// itself for a factor of 1 (or 0). The benchmarks' 512³ from a 256³ CT. Errors as
/// [`resampled`].
pub fn upsampled(vol: Volume, factor: usize) -> Result<Volume> {
    if factor <= 1 {
        return Ok(vol);
    }
    let name = format!("{} ×{factor}", vol.name);
    Ok(resampled(&vol, vol.dims().map(|d| d * factor))?.with_name(name))
}

fn resample_typed<T: Voxel>(v: &[T], n: [usize; 3], m: [usize; 3], count: usize) -> VoxelData {
    // Per axis and output index: the input cell and the fraction within it (positions lie in
    // [0, n − 1], so the clamp changes none).
    let cells = |a: usize| -> Vec<(usize, f64)> {
        (0..m[a]).map(|i| cell_axis(i as f64 * (n[a] - 1) as f64 / (m[a] - 1) as f64, n[a])).collect()
    };
    let (cx, cy, cz) = (cells(0), cells(1), cells(2));
    let at = |x: usize, y: usize, z: usize| v[x + n[0] * (y + n[1] * z)].to_f64();
    let mut out = Vec::with_capacity(count);
    for &(z, fz) in &cz {
        for &(y, fy) in &cy {
            for &(x, fx) in &cx {
                let corners = CORNERS.map(|[dx, dy, dz]| at(x + dx, y + dy, z + dz));
                out.push(T::from_f64(lerp_xyz(corners, [fx, fy, fz])));
            }
        }
    }
    T::into_data(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Geometry;

    /// Trilinear resampling reproduces an affine function exactly (f32 data), keeps the box
    /// (spacing scaled, origin kept), the type, rescale and name; u8 data rounds; bad
    /// dimensions are errors.
    #[test]
    fn resampling_keeps_affine_functions_and_the_box() {
        let n = [5, 4, 3];
        let f = |x: f64, y: f64, z: f64| 2.0 * x - 0.5 * y + 3.0 * z + 1.0;
        let data: Vec<f32> =
            (0..60).map(|i| f((i % 5) as f64, ((i / 5) % 4) as f64, (i / 20) as f64) as f32).collect();
        let geo = Geometry {
            spacing: DVec3::new(1.0, 2.0, 3.0),
            origin: DVec3::new(4.0, 5.0, 6.0),
            ..Default::default()
        };
        let vol = Volume::new(n, VoxelData::F32(data.into()), geo).unwrap().with_name("affine");
        let m = [9, 7, 5];
        let r = resampled(&vol, m).unwrap();
        assert_eq!((r.dims(), r.name.as_str(), r.geometry.origin), (m, "affine", geo.origin));
        assert_eq!(r.geometry.spacing, DVec3::new(0.5, 1.0, 1.5));
        for z in 0..m[2] {
            for y in 0..m[1] {
                for x in 0..m[0] {
                    let want = f(x as f64 * 0.5, y as f64 * 0.5, z as f64 * 0.5);
                    let got = r.data().get_f64(x + m[0] * (y + m[1] * z));
                    assert!((got - want).abs() < 1e-5, "({x}, {y}, {z}): {got} vs {want}");
                }
            }
        }
        let u =
            Volume::new([2, 2, 2], VoxelData::U8(vec![0, 3, 0, 3, 0, 3, 0, 3].into()), Geometry::default())
                .unwrap();
        let r = resampled(&u, [3, 2, 2]).unwrap();
        assert_eq!(r.data(), &VoxelData::U8(vec![0, 2, 3, 0, 2, 3, 0, 2, 3, 0, 2, 3].into()));
        assert!(resampled(&u, [1, 2, 2]).is_err());
        let up = upsampled(u.clone().with_name("u"), 2).unwrap();
        assert_eq!((up.dims(), up.name.as_str()), ([4, 4, 4], "u ×2"));
        assert_eq!(upsampled(u.clone(), 1).unwrap(), u);
    }
}
