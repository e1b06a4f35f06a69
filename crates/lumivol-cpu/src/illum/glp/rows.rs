//! Step 4, scattering, a row of light voxels at a time: the gather of [`super::scatter`]
//! (Hernell 2008 §5, LAO's integral, Hernell 2007 eq. 1–2, with the direct light `I_d` as the
//! emission) for all the voxels of a light-grid row at once.
//!
//! Sample `m` of direction `k` lies at `x + s_m·d_k`, in light-grid index units at the same
//! offset `o_{k,m} = s_m·v_k/r` from every voxel `x`: its trilinear weights are the same along a
//! whole row, so the gather becomes, per offset, weighted sums of shifted rows, which the CPU
//! computes 8 voxels at a time.
//!
//! 1. **Transmittance grid.** `B(x) = 1 − α_{Δ_s}` of the data at every light voxel, the data
//!    reconstructed there from the full-resolution volume (τ and the data only: a light change
//!    leaves it as it is).
//! 2. **Offsets.** Each `o_{k,m}` split into its cell (integer) and its fractions.
//! 3. **Rows.** Per row and direction, outwards from the voxel: `S += T·I_d(x + o)`, then
//!    `T *= B(x + o)` where `x + o` lies in the box (nothing outside the data attenuates, as in
//!    the gather), `I_d` trilinear in the light grid (clamped to its box as the gather clamps
//!    it), `B` trilinear in the transmittance grid.
//!
//! The one difference from the per-voxel gather: `B` between light voxels is interpolated
//! instead of reconstructing the data at each sample (tests bound it). Cost per light voxel:
//! `K·M_s` times 28 multiply-adds, against `K·M_s` data and light-grid reconstructions for the
//! gather. Every voxel depends only on its own neighbourhood: the same result for any thread
//! count.

use super::medium::{Grids, Medium};
use super::slices;
use lumivol_core::illum::glp::GlpScattering;
use lumivol_core::progress::Progress;
use lumivol_core::{Result, Voxel};
use rayon::prelude::*;

/// Step 4 row by row: `I_d + I_bias + (1/K)·Σ_k Σ_m (1/M_s)·T·I_d` per channel (module docs).
/// `direct` holds RGB per light voxel. Progress: one unit per slice; a cancellation returns
/// [`lumivol_core::CoreError::Cancelled`].
pub(crate) fn scattering_rows<T: Voxel>(
    medium: &Medium<T>,
    grids: &Grids,
    params: &GlpScattering,
    direct: &[f32],
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    let b = transmittance_grid(medium, grids, params);
    let light = planar(direct, grids.light_voxels());
    let offsets = offsets(grids, params);
    let pad = offsets.iter().map(|o| o.cell[0].unsigned_abs() as usize).max().unwrap_or(0) + 1;
    let norm = 1.0 / (params.directions * params.samples) as f32;
    let bias = params.bias as f32;
    let [g0, g1, _] = grids.g;
    let mut out = vec![0f32; direct.len()];
    slices(&mut out, 3 * g0 * g1, progress, |z, slice| {
        let mut rows = RowSums::new(g0, pad);
        for y in 0..g1 {
            rows.gather(grids.g, [y, z], &offsets, params.samples, &light, &b);
            let base = 3 * g0 * (y + g1 * z);
            let px = slice.chunks_exact_mut(3).skip(g0 * y).take(g0);
            for (x, o) in px.enumerate() {
                for (c, v) in o.iter_mut().enumerate() {
                    *v = direct[base + 3 * x + c] + bias + rows.sum[c][x] * norm;
                }
            }
        }
    })?;
    Ok(out)
}

/// Step 1: `1 − α_{Δ_s}` at every light voxel, x fastest.
fn transmittance_grid<T: Voxel>(medium: &Medium<T>, grids: &Grids, params: &GlpScattering) -> Vec<f32> {
    let step = params.spacing();
    let table = medium.table(step);
    let [g0, g1, _] = grids.g;
    let mut b = vec![1f32; grids.light_voxels()];
    b.par_chunks_mut(g0 * g1).enumerate().for_each(|(z, slice)| {
        for (i, v) in slice.iter_mut().enumerate() {
            *v = medium.sample(grids.light_voxel(i % g0, i / g0, z), step, step, &table);
        }
    });
    b
}

/// The RGB light as three planes, one per channel.
fn planar(rgb: &[f32], voxels: usize) -> [Vec<f32>; 3] {
    std::array::from_fn(|c| (0..voxels).map(|i| rgb[3 * i + c]).collect())
}

/// Step 2: where sample `m` of direction `k` sits relative to its voxel, at `k·M_s + m`.
#[derive(Debug, Clone, Copy)]
struct Offset {
    cell: [i64; 3],
    frac: [f32; 3],
}

fn offsets(grids: &Grids, params: &GlpScattering) -> Vec<Offset> {
    let mut out = Vec::with_capacity(params.directions * params.samples);
    for v in super::scatter::data_directions(grids, params) {
        for m in 0..params.samples {
            let o = v * params.sample_distance(m) / grids.r;
            let c = o.floor();
            out.push(Offset {
                cell: [c.x as i64, c.y as i64, c.z as i64],
                frac: [(o.x - c.x) as f32, (o.y - c.y) as f32, (o.z - c.z) as f32],
            });
        }
    }
    out
}

/// Step 3's buffers for one row: the sums, the running transmittance and the sample rows.
struct RowSums {
    g0: usize,
    pad: usize,
    sum: [Vec<f32>; 3],
    t: Vec<f32>,
    /// `I_d` per channel and `B` blended across y and z, with `pad` entries before the row and
    /// `pad + 1` after it (`I_d` clamped there; `B`'s are read only with weight 0).
    light: [Vec<f32>; 3],
    b: Vec<f32>,
}

impl RowSums {
    fn new(g0: usize, pad: usize) -> Self {
        let row = || vec![0f32; g0 + 2 * pad + 1];
        RowSums {
            g0,
            pad,
            sum: std::array::from_fn(|_| vec![0.0; g0]),
            t: vec![1.0; g0],
            light: std::array::from_fn(|_| row()),
            // Its padding is only ever read with weight 0 (`inside_range`).
            b: vec![1f32; g0 + 2 * pad + 1],
        }
    }

    /// The gather of row `(y, z)` into `self.sum`.
    fn gather(
        &mut self,
        g: [usize; 3],
        [y, z]: [usize; 2],
        offsets: &[Offset],
        samples: usize,
        light: &[Vec<f32>; 3],
        b: &[f32],
    ) {
        self.sum.iter_mut().for_each(|s| s.fill(0.0));
        for dir in offsets.chunks(samples.max(1)) {
            self.t.fill(1.0);
            for o in dir {
                let inside = self.blend(g, [y, z], o, light, b);
                let start = (self.pad as i64 + o.cell[0]) as usize;
                let (lo, hi) = if inside { inside_range(g[0], o.cell[0], o.frac[0]) } else { (0, 0) };
                let rows = Taps { light: &self.light, b: &self.b, start, fx: o.frac[0] };
                accumulate(&mut self.sum, &mut self.t, &rows, lo, hi);
            }
        }
    }

    /// The four rows around `(y, z) + o` blended across y and z into `self.light` and `self.b`,
    /// with the padding beyond the row's ends. Returns whether the samples' y and z lie in the
    /// box (else nothing attenuates along this row, and `self.b` is left as it is).
    fn blend(
        &mut self,
        g: [usize; 3],
        [y, z]: [usize; 2],
        o: &Offset,
        light: &[Vec<f32>; 3],
        b: &[f32],
    ) -> bool {
        let (g0, pad) = (self.g0, self.pad);
        let (yy, zz) = (y as i64 + o.cell[1], z as i64 + o.cell[2]);
        let [_, fy, fz] = o.frac;
        let corners = [
            (yy, zz, (1.0 - fy) * (1.0 - fz)),
            (yy + 1, zz, fy * (1.0 - fz)),
            (yy, zz + 1, (1.0 - fy) * fz),
            (yy + 1, zz + 1, fy * fz),
        ];
        let clamp = |v: i64, n: usize| v.clamp(0, n as i64 - 1) as usize;
        let row = |cy: usize, cz: usize| g0 * (cy + g[1] * cz);
        let light_rows = corners.map(|(cy, cz, w)| (row(clamp(cy, g[1]), clamp(cz, g[2])), w));
        for (dst, src) in self.light.iter_mut().zip(light) {
            let rows = light_rows.map(|(r, w)| (&src[r..r + g0], w));
            blend4(&mut dst[pad..pad + g0], rows);
            let (first, last) = (dst[pad], dst[pad + g0 - 1]);
            dst[..pad].fill(first);
            dst[pad + g0..].fill(last);
        }
        // The transmittance only where the sample lies in the box along y and z (the gather's
        // test); there every corner row with a weight is in the grid.
        if !(in_box(yy, fy, g[1]) && in_box(zz, fz, g[2])) {
            return false;
        }
        let b_rows = corners.map(|(cy, cz, w)| {
            let r = row(clamp(cy, g[1]), clamp(cz, g[2]));
            (&b[r..r + g0], w)
        });
        blend4(&mut self.b[pad..pad + g0], b_rows);
        true
    }
}

/// Whether the position `c + f` (cell `c`, fraction `f` in [0, 1)) lies in `[0, n − 1]`.
#[inline]
fn in_box(c: i64, f: f32, n: usize) -> bool {
    let top = n as i64 - 1;
    c >= 0 && (c < top || (c == top && f == 0.0))
}

/// The voxels `x` of a row whose sample `x + c + f` lies in `[0, g0 − 1]` along x, `lo..hi`.
#[inline]
fn inside_range(g0: usize, c: i64, f: f32) -> (usize, usize) {
    let n = g0 as i64;
    let lo = (-c).clamp(0, n);
    // The last inside voxel: x + c ≤ g0 − 2, or g0 − 1 with no fraction.
    let hi = (n - 1 - c + (f == 0.0) as i64).clamp(lo, n);
    (lo as usize, hi as usize)
}

/// `dst[x] = Σ_i w_i·rows_i[x]` (a row shorter than `dst`, or empty, counts 0 there), with AVX2
/// where the CPU has it.
fn blend4(dst: &mut [f32], rows: [(&[f32], f32); 4]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { blend4_avx2(dst, rows) };
        return;
    }
    blend4_impl(dst, rows);
}

/// [`blend4`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn blend4_avx2(dst: &mut [f32], rows: [(&[f32], f32); 4]) {
    blend4_impl(dst, rows);
}

#[inline(always)]
fn blend4_impl(dst: &mut [f32], rows: [(&[f32], f32); 4]) {
    let n = dst.len();
    let full = rows.iter().all(|(r, _)| r.len() >= n);
    if full {
        let [(a, wa), (b, wb), (c, wc), (d, wd)] = rows;
        for (o, (((a, b), c), d)) in dst.iter_mut().zip(a.iter().zip(b).zip(c).zip(d)) {
            *o = wa * a + wb * b + wc * c + wd * d;
        }
        return;
    }
    dst.fill(0.0);
    for (r, w) in rows {
        for (o, v) in dst.iter_mut().zip(r) {
            *o += w * v;
        }
    }
}

/// The blended rows of one sample offset: `I_d` and `B` at `start + x` and `start + x + 1`,
/// weighted `1 − fx` and `fx`.
struct Taps<'a> {
    light: &'a [Vec<f32>; 3],
    b: &'a [f32],
    start: usize,
    fx: f32,
}

/// One sample along a row: `sum += t·I_d` for every voxel, then `t *= B` for the voxels
/// `lo..hi` whose sample lies in the box (beyond it nothing attenuates). AVX2 where the CPU has
/// it.
fn accumulate(sum: &mut [Vec<f32>; 3], t: &mut [f32], taps: &Taps, lo: usize, hi: usize) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { accumulate_avx2(sum, t, taps, lo, hi) };
        return;
    }
    accumulate_impl(sum, t, taps, lo, hi);
}

/// [`accumulate`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn accumulate_avx2(sum: &mut [Vec<f32>; 3], t: &mut [f32], taps: &Taps, lo: usize, hi: usize) {
    accumulate_impl(sum, t, taps, lo, hi);
}

#[inline(always)]
fn accumulate_impl(sum: &mut [Vec<f32>; 3], t: &mut [f32], taps: &Taps, lo: usize, hi: usize) {
    let n = t.len();
    let (fx, gx) = (taps.fx, 1.0 - taps.fx);
    // The padding makes every tap exist (`RowSums::new`).
    fn pair(v: &[f32], start: usize, n: usize) -> (&[f32], &[f32]) {
        debug_assert!(start + n < v.len(), "a sample row without its padding");
        (v.get(start..start + n).unwrap_or(&[]), v.get(start + 1..start + n + 1).unwrap_or(&[]))
    }
    let [s0, s1, s2] = sum;
    let (r0, r1) = pair(&taps.light[0], taps.start, n);
    let (g0, g1) = pair(&taps.light[1], taps.start, n);
    let (b0, b1) = pair(&taps.light[2], taps.start, n);
    let lanes = s0.iter_mut().zip(s1.iter_mut()).zip(s2.iter_mut()).zip(t.iter());
    let light = r0.iter().zip(r1).zip(g0.iter().zip(g1)).zip(b0.iter().zip(b1));
    for ((((s0, s1), s2), &tv), (((r0, r1), (g0, g1)), (b0, b1))) in lanes.zip(light) {
        *s0 += tv * (gx * r0 + fx * r1);
        *s1 += tv * (gx * g0 + fx * g1);
        *s2 += tv * (gx * b0 + fx * b1);
    }
    let (t0, t1) = pair(taps.b, taps.start, n);
    for ((tv, a), b) in t[lo..hi].iter_mut().zip(&t0[lo..hi]).zip(&t1[lo..hi]) {
        *tv *= gx * a + fx * b;
    }
}
