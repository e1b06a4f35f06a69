//! The precomputed normal volume of [`Gradient::Precomputed`], shared by every backend: per
//! voxel the unit world-space gradient direction by central differences, quantised to a 16-bit
//! octahedral code (Meyer et al., "On floating-point normal vectors", EGSR 2010; at worst 0.93°
//! off). A backend lights the codes once per frame (a table of the lighting terms of every
//! code: lumivol-cpu's `ShadeTable`, lumivol-gpu's `shade_table_new` in `normals.wgsl`) and
//! interpolates the terms of a cell's 8 corner codes trilinearly; VTK's fixed-point ray caster
//! does the same with its encoded normals (Engel et al., "Real-Time Volume Graphics" §5.3).
//!
//! Both backends shade from the same codes: the builder is here, sequential
//! ([`NormalVolume::build`]) and by slices ([`NormalVolume::build_slices`]) for a backend that
//! runs the slices in parallel and wraps the result ([`NormalVolume::from_codes`]).
//!
//! Depends on: the data (and its geometry) only; built once, reused for every τ and camera.
//!
//! [`Gradient::Precomputed`]: crate::render::Gradient::Precomputed

use crate::volume::{Geometry, Voxel};
use glam::{Mat3, Vec2, Vec3};

/// Levels per octahedral coordinate; code = 1 + u + LEVELS·v, 0 = no normal.
pub const LEVELS: u32 = 255;
/// Number of codes (0 included): every code [`encode`] gives is below it.
pub const CODES: usize = 1 + (LEVELS * LEVELS) as usize;

/// The octahedral code of a unit vector.
pub fn encode(n: Vec3) -> u16 {
    let p = Vec2::new(n.x, n.y) / (n.x.abs() + n.y.abs() + n.z.abs());
    let p = if n.z < 0.0 { (Vec2::ONE - Vec2::new(p.y.abs(), p.x.abs())) * p.signum() } else { p };
    let q = |x: f32| ((x * 0.5 + 0.5) * (LEVELS - 1) as f32).round().clamp(0.0, (LEVELS - 1) as f32) as u32;
    (1 + q(p.x) + LEVELS * q(p.y)) as u16
}

/// The unit vector of an octahedral code (`None` for code 0).
pub fn decode(code: u16) -> Option<Vec3> {
    if code == 0 {
        return None;
    }
    let c = code as u32 - 1;
    let f = |i: u32| i as f32 / (LEVELS - 1) as f32 * 2.0 - 1.0;
    let (x, y) = (f(c % LEVELS), f(c / LEVELS));
    let z = 1.0 - x.abs() - y.abs();
    let (x, y) = if z < 0.0 { ((1.0 - y.abs()) * x.signum(), (1.0 - x.abs()) * y.signum()) } else { (x, y) };
    Some(Vec3::new(x, y, z).normalize())
}

/// The matrix that maps an index-space gradient of a volume with geometry `geo` to world space:
/// the inverse transpose of index→world.
pub fn grad_to_world(geo: &Geometry) -> Mat3 {
    geo.index_to_world_linear().inverse().transpose().as_mat3()
}

/// Octahedral normal codes of a volume's voxels, x fastest; every code is below [`CODES`].
#[derive(Debug, Clone, PartialEq)]
pub struct NormalVolume {
    dims: [usize; 3],
    codes: Vec<u16>,
}

impl NormalVolume {
    /// Builds the normals of `data` (`dims`, x fastest) one slice after the other;
    /// `grad_to_world` maps an index-space gradient to world space ([`grad_to_world`]). `None`
    /// when `data` does not hold `dims` voxels or a dimension is below 2.
    pub fn build<T: Voxel>(data: &[T], dims: [usize; 3], grad_to_world: Mat3) -> Option<NormalVolume> {
        let mut codes = vec![0u16; data.len()];
        Self::build_slices(data, dims, grad_to_world, 0, &mut codes).then_some(())?;
        Some(NormalVolume { dims, codes })
    }

    /// Writes the codes of the z-slices `z0, z0 + 1, …` into `out` (whole slices of
    /// `dims[0]·dims[1]` codes): the parallel backends give each thread its own slices. Voxels
    /// whose gradient vanishes get code 0. Returns false, writing nothing, when `data` does
    /// not hold `dims` voxels, a dimension is below 2, or `out` is not whole slices inside
    /// the volume.
    pub fn build_slices<T: Voxel>(
        data: &[T],
        dims: [usize; 3],
        grad_to_world: Mat3,
        z0: usize,
        out: &mut [u16],
    ) -> bool {
        let [nx, ny, nz] = dims;
        let (sy, sz) = (nx, nx * ny);
        let fits = dims.iter().all(|&d| d >= 2)
            && nx.checked_mul(ny).and_then(|s| s.checked_mul(nz)) == Some(data.len())
            && out.len().is_multiple_of(sz)
            && z0.checked_add(out.len() / sz).is_some_and(|end| end <= nz);
        if !fits {
            return false;
        }
        for (dz, slice) in out.chunks_exact_mut(sz).enumerate() {
            let z = z0 + dz;
            let (z0, z1) = (z.saturating_sub(1), (z + 1).min(nz - 1));
            for y in 0..ny {
                let (y0, y1) = (y.saturating_sub(1), (y + 1).min(ny - 1));
                for x in 0..nx {
                    let (x0, x1) = (x.saturating_sub(1), (x + 1).min(nx - 1));
                    let at = |x: usize, y: usize, z: usize| data[x + sy * y + sz * z].to_f32();
                    // Step 1: central differences at the voxel, one-sided at the faces.
                    let g = Vec3::new(
                        (at(x1, y, z) - at(x0, y, z)) / (x1 - x0) as f32,
                        (at(x, y1, z) - at(x, y0, z)) / (y1 - y0) as f32,
                        (at(x, y, z1) - at(x, y, z0)) / (z1 - z0) as f32,
                    );
                    // Step 2: to world space, unit length, encoded.
                    let w = grad_to_world * g;
                    let len = w.length();
                    slice[x + nx * y] = if len > 0.0 && len.is_finite() { encode(w / len) } else { 0 };
                }
            }
        }
        true
    }

    /// Wraps the codes of a volume of `dims` written by [`NormalVolume::build_slices`]; `None`
    /// when their number is not the volume's or one of them is not a code (≥ [`CODES`]).
    pub fn from_codes(dims: [usize; 3], codes: Vec<u16>) -> Option<NormalVolume> {
        let n = dims[0].checked_mul(dims[1]).and_then(|s| s.checked_mul(dims[2]));
        (n == Some(codes.len()) && codes.iter().all(|&c| (c as usize) < CODES))
            .then_some(NormalVolume { dims, codes })
    }

    /// The codes, x fastest; each is below [`CODES`].
    #[inline(always)]
    pub fn codes(&self) -> &[u16] {
        &self.codes
    }

    /// The dimensions.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Bytes used.
    pub fn byte_size(&self) -> usize {
        self.codes.len() * 2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn octahedral_codes_round_trip_within_a_degree() {
        let mut worst = 0f32;
        for i in 0..2000 {
            // A spiral over the sphere, both hemispheres.
            let z = 1.0 - 2.0 * (i as f32 + 0.5) / 2000.0;
            let a = i as f32 * 2.399_963;
            let r = (1.0 - z * z).sqrt();
            let n = Vec3::new(r * a.cos(), r * a.sin(), z);
            let back = decode(encode(n)).unwrap();
            worst = worst.max(n.dot(back).clamp(-1.0, 1.0).acos().to_degrees());
        }
        // 255 levels per octahedral coordinate: the worst case is about 0.93°.
        assert!(worst < 1.0, "worst error {worst}°");
        assert_eq!(decode(0), None);
        assert!(encode(Vec3::Z) != 0 && encode(-Vec3::Z) != 0);
    }

    #[test]
    fn slices_build_what_the_whole_build_does_and_bad_shapes_are_refused() {
        let d = [5, 4, 6];
        let data: Vec<u16> = (0..120).map(|i| ((i * 37) % 101) as u16).collect();
        let m = Mat3::from_diagonal(Vec3::new(1.0, 0.5, 2.0));
        let whole = NormalVolume::build(&data, d, m).unwrap();
        let mut codes = vec![0u16; 120];
        for (z, slice) in codes.chunks_mut(20).enumerate() {
            assert!(NormalVolume::build_slices(&data, d, m, z, slice));
        }
        assert_eq!(NormalVolume::from_codes(d, codes).unwrap(), whole);
        assert!(whole.codes().iter().any(|&c| c != 0) && whole.byte_size() == 240);
        // Not whole slices, past the last slice, the wrong number of voxels, a flat volume.
        assert!(!NormalVolume::build_slices(&data, d, m, 0, &mut [0; 19]));
        assert!(!NormalVolume::build_slices(&data, d, m, 5, &mut [0; 40]));
        assert!(NormalVolume::build(&data[1..], d, m).is_none());
        assert!(NormalVolume::build(&data, [120, 1, 1], m).is_none());
        // Not a code, the wrong length.
        assert!(NormalVolume::from_codes(d, vec![CODES as u16; 120]).is_none());
        assert!(NormalVolume::from_codes(d, vec![0; 119]).is_none());
    }
}
