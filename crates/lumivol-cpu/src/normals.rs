//! The precomputed normal volume ([`Gradient::Precomputed`]): per voxel the unit world-space
//! gradient direction by central differences, quantised to 8 bits per component, so that a
//! shaded sample costs one trilinear fetch of 4-byte normals instead of six value samples
//! (Engel et al., "Real-Time Volume Graphics" §5.3; VTK's fixed-point ray caster also
//! precomputes quantised normals).
//!
//! Depends on: the data (and its geometry) only; built once, reused for every τ and camera.
//!
//! [`Gradient::Precomputed`]: lumivol_core::render::Gradient::Precomputed

use crate::sample::Sampler;
use glam::{Mat3, Vec3};
use lumivol_core::Voxel;
use rayon::prelude::*;

/// Components are stored as `round(127·n)`.
const Q: f32 = 127.0;

/// Unit normals quantised to `[i8; 4]` (x, y, z, unused), x fastest.
#[derive(Debug, Clone, PartialEq)]
pub struct NormalVolume {
    data: Vec<[i8; 4]>,
}

impl NormalVolume {
    /// Builds the normals of the volume behind `s`; `grad_to_world` maps an index-space
    /// gradient to world space (the inverse transpose of index→world). Voxels whose gradient
    /// vanishes get the zero vector.
    pub fn build<T: Voxel>(s: &Sampler<T>, data: &[T], grad_to_world: Mat3) -> NormalVolume {
        let [nx, ny, nz] = s.dims();
        let at = |x: usize, y: usize, z: usize| data[x + nx * (y + ny * z)].to_f32();
        // Central differences at a voxel, one-sided at the faces.
        let diff = |i: usize, n: usize, f: &dyn Fn(usize) -> f32| -> f32 {
            let (lo, hi) = (i.saturating_sub(1), (i + 1).min(n - 1));
            (f(hi) - f(lo)) / (hi - lo) as f32
        };
        let mut out = vec![[0i8; 4]; nx * ny * nz];
        out.par_chunks_mut(nx * ny).enumerate().for_each(|(z, slice)| {
            for y in 0..ny {
                for x in 0..nx {
                    let g = Vec3::new(
                        diff(x, nx, &|i| at(i, y, z)),
                        diff(y, ny, &|j| at(x, j, z)),
                        diff(z, nz, &|k| at(x, y, k)),
                    );
                    let w = grad_to_world * g;
                    let len = w.length();
                    if len > 0.0 && len.is_finite() {
                        let n = w / len * Q;
                        slice[x + nx * y] = [n.x.round() as i8, n.y.round() as i8, n.z.round() as i8, 0];
                    }
                }
            }
        });
        NormalVolume { data: out }
    }

    /// Bytes used.
    pub fn byte_size(&self) -> usize {
        self.data.len() * 4
    }

    /// The trilinearly interpolated normal at `p` (not unit length; zero where the
    /// interpolated normals cancel or vanish).
    #[inline(always)]
    pub fn sample<T: Voxel>(&self, s: &Sampler<T>, p: [f32; 3]) -> Vec3 {
        let (base, f) = s.cell(p);
        let off = s.corner_offsets();
        let mut c = [Vec3::ZERO; 8];
        for (k, o) in off.iter().enumerate() {
            // `cell` clamps the lower corner to n − 2, so every corner is inside the volume.
            let q = self.data[base + o];
            c[k] = Vec3::new(q[0] as f32, q[1] as f32, q[2] as f32);
        }
        let x00 = c[0].lerp(c[1], f[0]);
        let x10 = c[2].lerp(c[3], f[0]);
        let x01 = c[4].lerp(c[5], f[0]);
        let x11 = c[6].lerp(c[7], f[0]);
        let n = x00.lerp(x10, f[1]).lerp(x01.lerp(x11, f[1]), f[2]);
        // Interpolated normals much shorter than unit length mean no reliable direction.
        if n.length_squared() < (0.1 * Q) * (0.1 * Q) {
            Vec3::ZERO
        } else {
            n
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn radial_field_normals_point_outward_within_a_degree() {
        let n = 40;
        let c = 19.5f32;
        let data: Vec<f32> = (0..n * n * n)
            .map(|i| {
                let p = Vec3::new((i % n) as f32, ((i / n) % n) as f32, (i / (n * n)) as f32);
                (p - Vec3::splat(c)).length()
            })
            .collect();
        let s = Sampler::new(&data, [n, n, n]).unwrap();
        let nv = NormalVolume::build(&s, &data, Mat3::IDENTITY);
        for p in [[28.3f32, 19.0, 21.7], [10.2, 12.0, 25.5], [19.5, 30.1, 19.5]] {
            let g = nv.sample(&s, p).normalize();
            let r = (Vec3::from(p) - Vec3::splat(c)).normalize();
            assert!(g.dot(r) > 1f32.to_radians().cos(), "{p:?}: {g} vs {r}");
        }
        assert_eq!(nv.byte_size(), n * n * n * 4);
    }
}
