//! The precomputed normal volume ([`Gradient::Precomputed`]) on the CPU: the core's octahedral
//! normal codes ([`lumivol_core::normals`], built here one z-slice per rayon task), and a
//! per-frame [`ShadeTable`] giving the lighting terms of every code, so that a shaded sample
//! costs eight 2-byte fetches and eight table look-ups, interpolated trilinearly — VTK's
//! fixed-point ray caster does the same with its encoded normals (Engel et al., "Real-Time
//! Volume Graphics" §5.3). The GPU ray caster shades from the same codes and the same table
//! (lumivol-gpu's `normals.wgsl` ports [`ShadeTable::new`] and [`NormalVolume::terms_in_cell`]).
//!
//! The table uses one view direction for the whole frame (the camera's), so highlights under a
//! perspective camera differ slightly from [`Gradient::Central`], which uses each ray's own.
//!
//! Depends on: the data (and its geometry) only; built once, reused for every τ and camera.
//!
//! [`Gradient::Precomputed`]: lumivol_core::render::Gradient::Precomputed
//! [`Gradient::Central`]: lumivol_core::render::Gradient::Central

use crate::sample::Sampler;
use crate::shading::terms;
use glam::{Mat3, Vec3};
use lumivol_core::normals::{self as core_normals, CODES};
use lumivol_core::render::Material;
use lumivol_core::Voxel;
use rayon::prelude::*;

pub use lumivol_core::normals::{decode, encode};

/// The core's normal codes ([`lumivol_core::normals::NormalVolume`]) with the sampling of
/// their lighting terms.
#[derive(Debug, Clone, PartialEq)]
pub struct NormalVolume {
    codes: core_normals::NormalVolume,
}

impl NormalVolume {
    /// Builds the normals of the volume behind `s` in parallel, one z-slice per task
    /// ([`core_normals::NormalVolume::build_slices`]); `grad_to_world` maps an index-space
    /// gradient to world space ([`core_normals::grad_to_world`]). Voxels whose gradient
    /// vanishes get code 0. `None` when `data` is not the sampler's volume.
    pub fn build<T: Voxel>(s: &Sampler<T>, data: &[T], grad_to_world: Mat3) -> Option<NormalVolume> {
        let dims = s.dims();
        let mut out = vec![0u16; data.len()];
        let whole = out
            .par_chunks_mut(dims[0] * dims[1])
            .enumerate()
            .map(|(z, slice)| core_normals::NormalVolume::build_slices(data, dims, grad_to_world, z, slice))
            .all(|ok| ok);
        let codes = core_normals::NormalVolume::from_codes(dims, out).filter(|_| whole)?;
        Some(NormalVolume { codes })
    }

    /// The codes, as the core holds them (the GPU ray caster builds the same).
    pub fn codes(&self) -> &core_normals::NormalVolume {
        &self.codes
    }

    /// Bytes used.
    pub fn byte_size(&self) -> usize {
        self.codes.byte_size()
    }

    /// The lighting terms `(d, s)` at `p`: the [`ShadeTable`] entries of the 8 corners of
    /// the cell, interpolated trilinearly.
    #[inline(always)]
    pub fn sample_terms<T: Voxel>(&self, s: &Sampler<T>, table: &ShadeTable, p: [f32; 3]) -> (f32, f32) {
        let (base, f) = s.cell(p);
        self.terms_in_cell(s, table, base, f)
    }

    /// [`NormalVolume::sample_terms`] in the cell whose lower corner has linear index `base`
    /// (from [`Sampler::cell`] or [`Sampler::cell_coords_inside`]) at fraction `f`.
    #[inline(always)]
    pub fn terms_in_cell<T: Voxel>(
        &self,
        s: &Sampler<T>,
        table: &ShadeTable,
        base: usize,
        f: [f32; 3],
    ) -> (f32, f32) {
        let off = s.corner_offsets();
        let codes = self.codes.codes();
        // One check for the cell's last corner (the largest offset) instead of one per corner:
        // a sampler of another volume than the normals' gets no shading rather than a panic.
        if base + off[7] >= codes.len() {
            return (1.0, 0.0);
        }
        // SAFETY: `base + o ≤ base + off[7] < codes.len()` for every corner (checked above).
        // A code is < CODES (the core's `NormalVolume` holds nothing else), and a table always
        // holds CODES entries (`ShadeTable::new`). Measured: the per-corner bounds checks were
        // 5 % of a shaded frame's instructions.
        unsafe { corner_terms(codes, &table.terms, base, off, f) }
    }
}

#[cfg(not(target_arch = "x86_64"))]
use corner_terms_portable as corner_terms;

/// The table entries of a cell's 8 corner codes, interpolated trilinearly (glam's lerp,
/// `a·(1 − t) + b·t`, along x, then y, then z).
///
/// # Safety
/// `base + off[k] < codes.len()` for every k, and every code is `< terms.len()`.
#[cfg(any(test, not(target_arch = "x86_64")))]
#[inline(always)]
unsafe fn corner_terms_portable(
    codes: &[u16],
    terms: &[[f32; 2]],
    base: usize,
    off: [usize; 8],
    f: [f32; 3],
) -> (f32, f32) {
    let c =
        off.map(|o| glam::Vec2::from_array(*terms.get_unchecked(*codes.get_unchecked(base + o) as usize)));
    let x00 = c[0].lerp(c[1], f[0]);
    let x10 = c[2].lerp(c[3], f[0]);
    let x01 = c[4].lerp(c[5], f[0]);
    let x11 = c[6].lerp(c[7], f[0]);
    let t = x00.lerp(x10, f[1]).lerp(x01.lerp(x11, f[1]), f[2]);
    (t.x, t.y)
}

/// `corner_terms_portable` with two corners' `(d, s)` per SIMD register: the same lerps in the same
/// order, so the result is bitwise the portable one, in half the instructions.
///
/// # Safety
/// `base + off[k] < codes.len()` for every k, and every code is `< terms.len()`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn corner_terms(
    codes: &[u16],
    terms: &[[f32; 2]],
    base: usize,
    off: [usize; 8],
    f: [f32; 3],
) -> (f32, f32) {
    use std::arch::x86_64::*;
    let entry = |k: usize| {
        let code = *codes.get_unchecked(base + off[k]) as usize;
        debug_assert!(code < terms.len());
        // An entry's 8 bytes as one f64, read unaligned (`[f32; 2]` is only 4-aligned).
        terms.get_unchecked(code).as_ptr().cast::<f64>().read_unaligned()
    };
    // Two corners' (d, s) in one register: lanes (d_a, s_a, d_b, s_b).
    let pair = |a: usize, b: usize| _mm_castpd_ps(_mm_set_pd(entry(b), entry(a)));
    let lerp = |a: __m128, b: __m128, t: f32| {
        _mm_add_ps(_mm_mul_ps(a, _mm_set1_ps(1.0 - t)), _mm_mul_ps(b, _mm_set1_ps(t)))
    };
    // Corners x fastest: 0 = (0,0,0), 1 = (1,0,0), 2 = (0,1,0), … 7 = (1,1,1).
    let x_y0 = lerp(pair(0, 2), pair(1, 3), f[0]); // x00, x10
    let x_y1 = lerp(pair(4, 6), pair(5, 7), f[0]); // x01, x11
    let lo = _mm_movelh_ps(x_y0, x_y1); // x00, x01
    let hi = _mm_movehl_ps(x_y1, x_y0); // x10, x11
    let y = lerp(lo, hi, f[1]); // y0 (z = 0), y1 (z = 1)
    let t = lerp(y, _mm_movehl_ps(y, y), f[2]);
    let mut out = [0f32; 4];
    _mm_storeu_ps(out.as_mut_ptr(), t);
    (out[0], out[1])
}

/// The lighting terms `(d, s)` of [`terms`] for every normal code, for one frame's light,
/// view direction and material.
#[derive(Debug, Clone, PartialEq)]
pub struct ShadeTable {
    terms: Vec<[f32; 2]>,
}

impl ShadeTable {
    /// The table for a light toward `to_light` seen from `to_eye` (unit vectors).
    pub fn new(to_light: Vec3, to_eye: Vec3, m: &Material) -> ShadeTable {
        // Every frame, so in parallel (65 026 codes, ~2 ms on one core).
        let terms = (0..CODES)
            .into_par_iter()
            .map(|c| {
                let n = decode(c as u16).unwrap_or(Vec3::ZERO);
                let (d, s) = terms(n, to_light, to_eye, m);
                [d, s]
            })
            .collect();
        ShadeTable { terms }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The SIMD corner interpolation is bitwise the portable one.
    #[test]
    fn corner_terms_in_lanes_match_the_portable_ones() {
        let n = 9;
        let data: Vec<f32> = (0..n * n * n).map(|i| ((i * 37) % 101) as f32).collect();
        let s = Sampler::new(&data, [n, n, n]).unwrap();
        let nv = NormalVolume::build(&s, &data, Mat3::IDENTITY).unwrap();
        let m = Material { ambient: 0.1, diffuse: 0.7, specular: 0.4, shininess: 16.0 };
        let table = ShadeTable::new(Vec3::new(0.3, -0.5, 0.8).normalize(), Vec3::Y, &m);
        let off = s.corner_offsets();
        let mut checked = 0;
        for base in 0..(n * n * n - off[7]) {
            for f in [[0.0, 0.0, 0.0], [0.25, 0.5, 0.75], [0.9, 0.1, 0.33], [1.0, 1.0, 1.0]] {
                // SAFETY: `base + off[7]` is inside, and the table holds every code.
                let (a, b) = unsafe {
                    (
                        corner_terms(nv.codes.codes(), &table.terms, base, off, f),
                        corner_terms_portable(nv.codes.codes(), &table.terms, base, off, f),
                    )
                };
                assert_eq!(a.0.to_bits(), b.0.to_bits(), "d at {base} {f:?}");
                assert_eq!(a.1.to_bits(), b.1.to_bits(), "s at {base} {f:?}");
                checked += 1;
            }
        }
        assert!(checked > 2000);
    }

    #[test]
    fn radial_field_normals_light_like_the_analytic_normal() {
        let n = 40;
        let c = 19.5f32;
        let data: Vec<f32> = (0..n * n * n)
            .map(|i| {
                let p = Vec3::new((i % n) as f32, ((i / n) % n) as f32, (i / (n * n)) as f32);
                (p - Vec3::splat(c)).length()
            })
            .collect();
        let s = Sampler::new(&data, [n, n, n]).unwrap();
        let nv = NormalVolume::build(&s, &data, Mat3::IDENTITY).unwrap();
        let m = Material { ambient: 0.0, diffuse: 1.0, specular: 0.0, shininess: 1.0 };
        let table = ShadeTable::new(Vec3::X, Vec3::X, &m);
        for p in [[28.3f32, 19.0, 21.7], [10.2, 12.0, 25.5], [19.5, 30.1, 19.5]] {
            let r = (Vec3::from(p) - Vec3::splat(c)).normalize();
            // Two-sided: the normal faces the eye (+x), so d = |r·x|. Interpolating shading
            // rather than normals rounds the kink of |·| at 0: 0.043 there, 0.005 elsewhere.
            let (d, _) = nv.sample_terms(&s, &table, p);
            assert!((d - r.x.abs()).abs() < 0.05, "{p:?}: {d} vs {}", r.x.abs());
        }
        assert_eq!(nv.byte_size(), n * n * n * 2);
    }
}
