//! Reconstruction: trilinear interpolation of the voxels and central-difference gradients,
//! in voxel-index space, on the volume's own voxel type.

use glam::Vec3A;
use lumivol_core::{interp, Voxel};

/// A view of a volume's voxels for sampling. Positions are voxel indices (voxel centres at
/// integers), inside `[0, n−1]` on each axis; callers clamp.
#[derive(Debug, Clone, Copy)]
pub struct Sampler<'a, T> {
    data: &'a [T],
    dims: [usize; 3],
    /// Largest valid cell origin per axis (n − 2), as f32.
    max_cell: [f32; 3],
    /// The same in lanes.
    max_cell_a: Vec3A,
    stride_y: usize,
    stride_z: usize,
    /// The voxels as bytes when `T` is `u8` ([`Voxel::as_bytes`], checked to cover them).
    bytes: Option<&'a [u8]>,
}

impl<'a, T: Voxel> Sampler<'a, T> {
    /// Wraps `data` of `dims` (every dimension ≥ 2, `data.len()` = product; the renderer
    /// checks both before it builds a sampler).
    pub fn new(data: &'a [T], dims: [usize; 3]) -> Option<Self> {
        if dims.iter().any(|&d| d < 2) || data.len() != dims[0] * dims[1] * dims[2] {
            return None;
        }
        Some(Sampler {
            data,
            dims,
            max_cell: dims.map(|d| (d - 2) as f32),
            max_cell_a: Vec3A::from_array(dims.map(|d| (d - 2) as f32)),
            stride_y: dims[0],
            stride_z: dims[0] * dims[1],
            bytes: T::as_bytes(data).filter(|b| b.len() == data.len()),
        })
    }

    /// The dimensions.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    #[inline(always)]
    fn at(&self, i: usize) -> f32 {
        // SAFETY: every caller derives `i` from cell origins clamped to [0, n−2] plus offsets of
        // at most one stride per axis, so `i` < nx·ny·nz = data.len() (checked in `new`).
        debug_assert!(i < self.data.len());
        unsafe { self.data.get_unchecked(i) }.to_f32()
    }

    /// The cell holding `p` (clamped into the volume): its lower corner voxel and the
    /// fractional position inside it.
    #[inline(always)]
    pub fn cell_coords(&self, p: [f32; 3]) -> ([u32; 3], [f32; 3]) {
        interp::cell_f32(p, self.max_cell)
    }

    /// Like [`Sampler::cell_coords`] for positions known to lie in the volume up to rounding
    /// (the ray caster's samples, clipped to the box): the position is clamped into
    /// `[0, n−2]` in lanes and truncated, and the fraction is taken from the unclamped
    /// position, so one a rounding error outside extrapolates by that error, never reads
    /// outside.
    #[inline(always)]
    pub fn cell_coords_inside(&self, p: Vec3A) -> ([u32; 3], [f32; 3]) {
        // One SIMD instruction each (maxps/minps: a NaN lane gives the bound, so cell 0).
        let c = p.max(Vec3A::ZERO).min(self.max_cell_a);
        let (t, floor) = truncate_both(c);
        ([t[0] as u32, t[1] as u32, t[2] as u32], (p - floor).to_array())
    }

    /// The linear index of voxel `c`.
    #[inline(always)]
    pub fn linear(&self, c: [u32; 3]) -> usize {
        c[0] as usize + self.stride_y * c[1] as usize + self.stride_z * c[2] as usize
    }

    /// The cell holding `p` (clamped): the linear index of its lower corner and the fraction.
    #[inline(always)]
    pub fn cell(&self, p: [f32; 3]) -> (usize, [f32; 3]) {
        let (c, f) = self.cell_coords(p);
        (self.linear(c), f)
    }

    /// The linear offsets of the 8 corners of a cell from its lower corner, x fastest.
    #[inline(always)]
    pub fn corner_offsets(&self) -> [usize; 8] {
        interp::corner_offsets(self.stride_y, self.stride_z)
    }

    /// The raw value at voxel position `p` by trilinear interpolation; `p` is clamped into
    /// the volume.
    #[inline(always)]
    pub fn trilinear(&self, p: [f32; 3]) -> f32 {
        let (base, f) = self.cell(p);
        self.interpolate(base, f)
    }

    /// Trilinear interpolation inside the cell whose lower corner has linear index `base`
    /// (from [`Sampler::cell`] or [`Sampler::cell_coords_inside`]: the reads are unchecked, so
    /// `base` must be a clamped cell's) at fraction `f`, in [`interp::lerp_xyz`]'s order (x, then
    /// y, then z), which `interpolate` in `sample.wgsl` mirrors.
    #[inline(always)]
    pub(crate) fn interpolate(&self, base: usize, f: [f32; 3]) -> f32 {
        #[cfg(target_arch = "x86_64")]
        if let Some(bytes) = self.bytes {
            return interpolate_u8(bytes, base, [self.stride_y, self.stride_z], f);
        }
        interp::lerp_xyz(self.corner_offsets().map(|o| self.at(base + o)), f)
    }

    /// The gradient of the raw field at `p` in index space, by central differences of the
    /// trilinear reconstruction one voxel either side (one-sided at the volume's faces).
    #[inline]
    pub fn gradient(&self, p: [f32; 3]) -> [f32; 3] {
        let mut g = [0f32; 3];
        for a in 0..3 {
            let hi_lim = self.max_cell[a] + 1.0;
            let lo = (p[a] - 1.0).max(0.0);
            let hi = (p[a] + 1.0).min(hi_lim);
            let mut q0 = p;
            let mut q1 = p;
            q0[a] = lo;
            q1[a] = hi;
            let h = hi - lo;
            g[a] = if h > 0.0 { (self.trilinear(q1) - self.trilinear(q0)) / h } else { 0.0 };
        }
        g
    }
}

/// The lanes of `p` truncated toward zero, without saturation (a NaN or a lane outside the
/// i32 range gives `i32::MIN`): one SSE2 instruction where `as` takes three saturating scalar
/// conversions.
#[inline(always)]
pub(crate) fn truncate(p: Vec3A) -> [i32; 4] {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cvttps_epi32, _mm_storeu_si128};
        let mut out = [0i32; 4];
        // SAFETY: SSE2 is part of the x86_64 baseline; the store writes 16 bytes into a
        // 16-byte array.
        unsafe { _mm_storeu_si128(out.as_mut_ptr().cast(), _mm_cvttps_epi32(p.into())) };
        out
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let f = |v: f32| if v.is_finite() && v.abs() < 2_147_483_520.0 { v as i32 } else { i32::MIN };
        [f(p.x), f(p.y), f(p.z), 0]
    }
}

/// [`Sampler::interpolate`] on bytes: the cell's 8 corners loaded two at a time (x
/// neighbours are adjacent bytes) and widened to floats in lanes, then the same lerps in the
/// same order (x, then y, then z), so the result is bitwise the scalar one.
///
/// The ray caster's hottest loop, so it stays written out in SSE2 rather than calling the
/// shared definition: [`interp::lerp_xyz`] is its specification, and
/// `tests::bytes_interpolate_like_the_shared_definition` checks it equals that bitwise.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn interpolate_u8(b: &[u8], base: usize, [sy, sz]: [usize; 2], f: [f32; 3]) -> f32 {
    use std::arch::x86_64::*;
    debug_assert!(base + sz + sy + 1 < b.len());
    // SAFETY: as in `Sampler::at`: the cell's corners (base + sy + sz + 1 the last) lie
    // inside the volume, so each 2-byte load reads two of its bytes; SSE2 is x86_64's
    // baseline.
    unsafe {
        let pair = |i: usize| u16::from_le_bytes(*b.as_ptr().add(i).cast::<[u8; 2]>()) as i32;
        let z0 = pair(base) | pair(base + sy) << 16; // v000 v100 v010 v110
        let z1 = pair(base + sz) | pair(base + sz + sy) << 16; // v001 v101 v011 v111
        let zero = _mm_setzero_si128();
        let bytes16 = _mm_unpacklo_epi8(_mm_set_epi32(0, 0, z1, z0), zero);
        let a = _mm_cvtepi32_ps(_mm_unpacklo_epi16(bytes16, zero));
        let c = _mm_cvtepi32_ps(_mm_unpackhi_epi16(bytes16, zero));
        // Lanes (v000, v010, v001, v011) and their x neighbours.
        let lo = _mm_shuffle_ps::<0b10_00_10_00>(a, c);
        let hi = _mm_shuffle_ps::<0b11_01_11_01>(a, c);
        let x = _mm_add_ps(lo, _mm_mul_ps(_mm_set1_ps(f[0]), _mm_sub_ps(hi, lo))); // x00 x10 x01 x11
        let ylo = _mm_shuffle_ps::<0b10_00_10_00>(x, x); // x00 x01
        let yhi = _mm_shuffle_ps::<0b11_01_11_01>(x, x); // x10 x11
        let y = _mm_add_ps(ylo, _mm_mul_ps(_mm_set1_ps(f[1]), _mm_sub_ps(yhi, ylo))); // y0 y1
        let y0 = _mm_cvtss_f32(y);
        let y1 = _mm_cvtss_f32(_mm_shuffle_ps::<0b01_01_01_01>(y, y));
        y0 + f[2] * (y1 - y0)
    }
}

/// [`truncate`] of lanes that are in range, as integers and as floats.
#[inline(always)]
fn truncate_both(p: Vec3A) -> ([i32; 4], Vec3A) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cvtepi32_ps, _mm_cvttps_epi32, _mm_storeu_si128};
        let mut out = [0i32; 4];
        // SAFETY: as in `truncate`.
        let f = unsafe {
            let t = _mm_cvttps_epi32(p.into());
            _mm_storeu_si128(out.as_mut_ptr().cast(), t);
            _mm_cvtepi32_ps(t)
        };
        (out, f.into())
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let t = truncate(p);
        (t, Vec3A::new(t[0] as f32, t[1] as f32, t[2] as f32))
    }
}

/// An illumination volume ([`lumivol_core::illum::IllumVolume`]) for sampling: 1, 3 or 4
/// interleaved f32 channels, trilinear in its own index space (clamped into the volume).
#[derive(Debug, Clone, Copy)]
pub struct IllumSampler<'a> {
    data: &'a [f32],
    channels: usize,
    max_cell: [f32; 3],
    stride_y: usize,
    stride_z: usize,
}

impl<'a> IllumSampler<'a> {
    /// Wraps `v` if its layout is valid ([`lumivol_core::illum::IllumVolume::validate`]).
    pub fn new(v: &'a lumivol_core::illum::IllumVolume) -> Option<Self> {
        v.validate().ok()?;
        Some(IllumSampler {
            data: &v.data,
            channels: v.channels,
            max_cell: v.dims.map(|d| (d - 2) as f32),
            stride_y: v.dims[0],
            stride_z: v.dims[0] * v.dims[1],
        })
    }

    /// The channels at index-space position `p`, trilinearly interpolated; a 1-channel volume
    /// gives its value in all four lanes, a 3-channel one `[r, g, b, 0]`.
    #[inline(always)]
    pub fn sample(&self, p: [f32; 3]) -> [f32; 4] {
        match self.channels {
            1 => [self.interp::<1>(p)[0]; 4],
            3 => {
                let v = self.interp::<3>(p);
                [v[0], v[1], v[2], 0.0]
            }
            _ => self.interp::<4>(p),
        }
    }

    /// The `C` channels at `p`: [`interp::cell_f32`], then [`interp::lerp_xyz`] per channel, the
    /// order `illum_sample` and `illum_channel` in `sample.wgsl` mirror.
    #[inline(always)]
    fn interp<const C: usize>(&self, p: [f32; 3]) -> [f32; C] {
        let (c, f) = interp::cell_f32(p, self.max_cell);
        let (sy, sz) = (self.stride_y, self.stride_z);
        let base = c[0] as usize + sy * c[1] as usize + sz * c[2] as usize;
        let mut v = [[0f32; C]; 8];
        for (k, off) in interp::corner_offsets(sy, sz).iter().enumerate() {
            let i = (base + off) * C;
            // `new` checked data.len() = voxels·C, and the clamped cell keeps every corner inside.
            v[k].copy_from_slice(&self.data[i..i + C]);
        }
        interp::lerp_xyz(v, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trilinear_reproduces_a_linear_field_exactly() {
        let d = [5, 4, 3];
        let f = |x: f32, y: f32, z: f32| 2.0 * x - 3.0 * y + 5.0 * z + 1.0;
        let data: Vec<f32> =
            (0..60).map(|i| f((i % 5) as f32, ((i / 5) % 4) as f32, (i / 20) as f32)).collect();
        let s = Sampler::new(&data, d).unwrap();
        for p in [[0.0, 0.0, 0.0], [1.3, 2.7, 0.2], [4.0, 3.0, 2.0], [3.99, 0.01, 1.5]] {
            assert!((s.trilinear(p) - f(p[0], p[1], p[2])).abs() < 1e-4, "{p:?}");
            let g = s.gradient(p);
            assert!((g[0] - 2.0).abs() < 1e-4 && (g[1] + 3.0).abs() < 1e-4 && (g[2] - 5.0).abs() < 1e-4);
        }
        // Clamped outside.
        assert!((s.trilinear([-3.0, 0.0, 0.0]) - f(0.0, 0.0, 0.0)).abs() < 1e-5);
        assert!(Sampler::new(&data, [60, 1, 1]).is_none());
    }

    /// Bytes interpolate bitwise like the same values as floats (the byte path loads the
    /// corners in lanes).
    #[test]
    fn bytes_interpolate_like_floats() {
        let d = [7, 6, 5];
        let bytes: Vec<u8> = (0..d[0] * d[1] * d[2]).map(|i| ((i * 73 + 11) % 256) as u8).collect();
        let floats: Vec<f32> = bytes.iter().map(|&b| b as f32).collect();
        let (a, b) = (Sampler::new(&bytes, d).unwrap(), Sampler::new(&floats, d).unwrap());
        let mut st = 1u32;
        for _ in 0..5000 {
            let mut r = || {
                st = st.wrapping_mul(1664525).wrapping_add(1013904223);
                (st >> 8) as f32 / (1u32 << 24) as f32
            };
            let p = [r() * 6.0, r() * 5.0, r() * 4.0];
            assert_eq!(a.trilinear(p).to_bits(), b.trilinear(p).to_bits(), "{p:?}");
        }
    }

    /// The SSE2 byte path equals the shared definition ([`interp::lerp_xyz`] of the corners as
    /// floats) bitwise, on random cells and fractions, including the fractions a little outside
    /// [0, 1] that [`Sampler::cell_coords_inside`] gives a position a rounding error outside.
    #[test]
    fn bytes_interpolate_like_the_shared_definition() {
        let d = [9, 7, 6];
        let mut st = 7u32;
        let mut r = || {
            st = st.wrapping_mul(1664525).wrapping_add(1013904223);
            (st >> 8) as f32 / (1u32 << 24) as f32
        };
        let bytes: Vec<u8> = (0..d[0] * d[1] * d[2]).map(|_| (r() * 256.0) as u8).collect();
        let s = Sampler::new(&bytes, d).unwrap();
        for i in 0..20000 {
            let c = [0, 1, 2].map(|a| ((r() * (d[a] - 1) as f32) as u32).min(d[a] as u32 - 2));
            let f = if i % 10 == 0 {
                [r() * 1.2 - 0.1, r() * 1.2 - 0.1, r() * 1.2 - 0.1]
            } else {
                [r(), r(), r()]
            };
            let base = s.linear(c);
            let want = interp::lerp_xyz(s.corner_offsets().map(|o| bytes[base + o] as f32), f);
            assert_eq!(s.interpolate(base, f).to_bits(), want.to_bits(), "{c:?} {f:?}");
        }
    }

    #[test]
    fn illumination_channels_interpolate_independently() {
        use lumivol_core::illum::IllumVolume;
        use lumivol_core::volume::Geometry;
        let dims = [3, 2, 2];
        // Four linear fields, one per channel.
        let f = |c: usize, x: f32, y: f32, z: f32| (c as f32 + 1.0) * x - y + 0.5 * c as f32 * z;
        let mut data = Vec::new();
        for i in 0..12 {
            let (x, y, z) = ((i % 3) as f32, ((i / 3) % 2) as f32, (i / 6) as f32);
            data.extend((0..4).map(|c| f(c, x, y, z)));
        }
        let v = IllumVolume { dims, channels: 4, data, geometry: Geometry::default() };
        let s = IllumSampler::new(&v).unwrap();
        let p = [1.4, 0.3, 0.8];
        let got = s.sample(p);
        for (c, g) in got.iter().enumerate() {
            assert!((g - f(c, p[0], p[1], p[2])).abs() < 1e-5, "channel {c}: {g}");
        }
        // Three channels: [r, g, b, 0]; one channel: the value four times.
        let v3 = IllumVolume { dims, channels: 3, data: (0..36).map(|i| i as f32).collect(), ..v.clone() };
        assert_eq!(IllumSampler::new(&v3).unwrap().sample([0.0; 3]), [0.0, 1.0, 2.0, 0.0]);
        let v1 = IllumVolume { dims, channels: 1, data: vec![0.25; 12], ..v.clone() };
        assert_eq!(IllumSampler::new(&v1).unwrap().sample([2.0, 1.0, 1.0]), [0.25; 4]);
        // A bad layout is refused.
        let bad = IllumVolume { channels: 2, data: vec![0.0; 24], ..v };
        assert!(IllumSampler::new(&bad).is_none());
    }
}
