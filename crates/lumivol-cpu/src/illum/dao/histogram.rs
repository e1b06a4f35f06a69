//! Local histograms `LH_j(x)` (Ropinski et al. 2008, eq. 1) of every voxel, packed to `j`
//! bins, computed as convolutions.
//!
//! ## Why convolutions by FFT
//! Packed bin `j` of every voxel's histogram is the convolution of the indicator volume
//! `χ_j(x̃) = [packed bin of f(x̃) = j]` with the radial kernel `K(d) = f_dist(|d|)` (`|d| ≤ r`,
//! `d ≠ 0`): `LH_j = χ_j ∗ K`. The paper instead accumulated `n` bins per voxel by visiting the
//! ~17 000 voxels of each sphere at r = 16, for every voxel (10.26 min and 9.4 GB for
//! 256×256×147). Here:
//! - only the `j` packed bins are convolved (the packing comes first, from the global
//!   histogram, see [`super::packing`]), so no `n`-bin histogram is ever held;
//! - the convolution costs `O(N log N)` per bin independently of `r`, where a direct sum costs
//!   `O(N r³)` and summed-area or separable schemes work only for a box or a constant `f_dist`
//!   (a sphere of constant weight by running sums still costs `O(N r²)`: a row sum per row of
//!   the sphere); the FFT takes any `f_dist` and anisotropic spacing alike. Measured on
//!   CT_AVM (256×242×154, r = 16, 17 000 taps, 2 busy cores): 4–7 s for j = 16, where
//!   [`reference_histogram`]'s loop extrapolates to about 1 800 s, and even a tight loop over
//!   a precomputed tap list at 1 ns a tap would need about 80 s;
//! - two bins go through one complex transform (`χ_j + i·χ_{j+1}`: the kernel is real, so the
//!   real and imaginary parts of the result are the two convolutions);
//! - the box is zero-padded by the kernel's extent `e` on one side only (a circular
//!   convolution over `N ≥ n + e` never wraps material into the wanted `[0, n)`), to lengths
//!   with factors 2, 3, 5, 7, and the transforms are pruned ([`super::fft3`]);
//! - the results are stored as `LH_j/W` (`W` the kernel's weight sum) in u16 fixed point,
//!   2·j bytes per voxel, bin-major: each pair writes two contiguous volumes. (Voxel-major
//!   rows made every pair stream through the whole store: on CT_AVM at j = 64 the histograms
//!   took 31 s instead of about 15.) The clustering transposes blocks of voxels as it reads.
//!
//! [`reference_histogram`] is the readable definition: the loop over the sphere the tests
//! compare with.

use super::fft3::{fft_len, Fft3};
use super::packing::Packing;
use glam::DVec3;
use lumivol_core::illum::dao::{fine_bin, DaoParams};
use lumivol_core::progress::Progress;
use lumivol_core::{with_voxels, CoreError, Result, Volume, Voxel};
use rayon::prelude::*;
use rustfft::num_complex::Complex32;

/// Fixed-point scale of the stored fractions `LH_j/W`.
const QUANT: f32 = 65535.0;
/// Most bytes of FFT buffers the pass allocates.
const MAX_FFT_BYTES: usize = 6 << 30;

/// The sphere `S_r` as index offsets with their weights `f_dist(|d|)`, centre excluded.
#[derive(Debug, Clone)]
pub struct Kernel {
    /// Largest offset along each index axis.
    pub extent: [usize; 3],
    /// Every offset inside the sphere with its weight.
    pub taps: Vec<([i32; 3], f64)>,
    /// `W = Σ f_dist`.
    pub weight_sum: f64,
}

impl Kernel {
    /// The kernel of `params` on the grid of `volume` (world distances in reference lengths).
    pub fn new(volume: &Volume, params: &DaoParams) -> Result<Kernel> {
        params.validate()?;
        let geo = &volume.geometry;
        let lin = geo.index_to_world_linear();
        let h = geo.spacing.min_element();
        let r = params.radius;
        let extent = [0, 1, 2].map(|a| (r * h / lin.col(a).length()).floor().max(0.0) as usize);
        let mut taps = Vec::new();
        let e = extent.map(|v| v as i32);
        for dz in -e[2]..=e[2] {
            for dy in -e[1]..=e[1] {
                for dx in -e[0]..=e[0] {
                    if let Some(w) = tap_weight(&lin, h, params, [dx, dy, dz]) {
                        taps.push(([dx, dy, dz], w));
                    }
                }
            }
        }
        let weight_sum = taps.iter().map(|t| t.1).sum::<f64>();
        if weight_sum.is_nan() || weight_sum <= 0.0 {
            return Err(CoreError::InvalidParameter(format!(
                "DAO radius {r} holds no neighbour on this grid (spacing {:?})",
                geo.spacing.to_array()
            )));
        }
        Ok(Kernel { extent, taps, weight_sum })
    }
}

/// `f_dist(|d|)` of index offset `d` if it lies in the sphere and is not the centre.
fn tap_weight(lin: &glam::DMat3, h: f64, params: &DaoParams, d: [i32; 3]) -> Option<f64> {
    if d == [0, 0, 0] {
        return None;
    }
    let dist = (*lin * DVec3::new(d[0] as f64, d[1] as f64, d[2] as f64)).length() / h;
    (dist <= params.radius).then(|| params.falloff.weight(dist, params.radius))
}

/// The local histogram of voxel `x` over the `n = 2^b` fine bins, by the loop over the sphere:
/// `LH_k(x) = Σ_{x̃ ∈ S_r(x), x̃ ≠ x, x̃ in the box} f_dist(|x − x̃|)·[fine bin of f(x̃) = k]`.
/// O(r³); the readable definition the fast path is tested against.
pub fn reference_histogram(volume: &Volume, x: [usize; 3], params: &DaoParams) -> Result<Vec<f64>> {
    params.validate()?;
    let dims = volume.dims();
    if (0..3).any(|a| x[a] >= dims[a]) {
        return Err(CoreError::InvalidParameter(format!("voxel {x:?} outside {dims:?}")));
    }
    let geo = &volume.geometry;
    let lin = geo.index_to_world_linear();
    let h = geo.spacing.min_element();
    let n = params.fine_bins();
    let range = volume.raw_range();
    let mut hist = vec![0.0; n];
    let e = [0, 1, 2].map(|a| (params.radius * h / lin.col(a).length()).floor() as i64);
    for dz in -e[2]..=e[2] {
        for dy in -e[1]..=e[1] {
            for dx in -e[0]..=e[0] {
                let p = [x[0] as i64 + dx, x[1] as i64 + dy, x[2] as i64 + dz];
                if (0..3).any(|a| p[a] < 0 || p[a] >= dims[a] as i64) {
                    continue;
                }
                if let Some(w) = tap_weight(&lin, h, params, [dx as i32, dy as i32, dz as i32]) {
                    let i = volume.index(p[0] as usize, p[1] as usize, p[2] as usize);
                    hist[fine_bin(volume.data().get_f64(i), range, n)] += w;
                }
            }
        }
    }
    Ok(hist)
}

/// The packed local histograms of every voxel, as fractions `LH_j/W` in u16 fixed point.
#[derive(Debug, Clone)]
pub struct PackedHistograms {
    /// Voxels along x, y, z.
    pub dims: [usize; 3],
    /// `j`.
    pub bins: usize,
    /// `W`, the kernel's weight sum.
    pub weight_sum: f64,
    /// `round(65535·LH_j/W)`, bin-major: the volume of bin 0 (x fastest), then bin 1, …
    pub(crate) data: Vec<u16>,
}

impl PackedHistograms {
    /// Voxels.
    pub fn voxels(&self) -> usize {
        self.dims.iter().product()
    }

    /// The fractions `LH_j/W` of voxel `i` (linear index).
    pub fn fractions(&self, i: usize) -> Vec<f32> {
        self.row(i).iter().map(|&q| q as f32 / QUANT).collect()
    }

    /// `LH_j` of voxel `i`, in weight units (as [`reference_histogram`], packed).
    pub fn weights(&self, i: usize) -> Vec<f64> {
        self.row(i).iter().map(|&q| q as f64 / QUANT as f64 * self.weight_sum).collect()
    }

    /// The stored values of voxel `i` (empty outside).
    pub(crate) fn row(&self, i: usize) -> Vec<u16> {
        let v = self.voxels();
        if i >= v {
            return Vec::new();
        }
        (0..self.bins).map(|p| self.data[p * v + i]).collect()
    }

    /// The stored values of voxels `start..start + len` into `out`, voxel-major (`j` per voxel).
    pub(crate) fn block(&self, start: usize, len: usize, out: &mut Vec<u16>) {
        let (v, j) = (self.voxels(), self.bins);
        let len = len.min(v.saturating_sub(start));
        out.clear();
        out.resize(len * j, 0);
        for p in 0..j {
            for (k, &q) in self.data[p * v + start..][..len].iter().enumerate() {
                out[k * j + p] = q;
            }
        }
    }

    /// The scale from a stored value to the fraction `LH_j/W`.
    pub(crate) fn unit() -> f32 {
        1.0 / QUANT
    }
}

/// The packed local histograms of every voxel of `volume` (see the module documentation).
/// Reports one unit per pair of bins; cancellable between pairs.
pub fn histograms(
    volume: &Volume,
    params: &DaoParams,
    packing: &Packing,
    progress: &dyn Progress,
) -> Result<PackedHistograms> {
    let kernel = Kernel::new(volume, params)?;
    packing.check()?;
    let dims = volume.dims();
    let j = packing.packed_bins;
    let voxels = volume.voxel_count();
    let range = volume.raw_range();
    let n = packing.map.len();
    if n != params.fine_bins() || j > 256 {
        return Err(CoreError::InvalidParameter(format!(
            "packing of {n} fine bins into {j} does not match the DAO parameters"
        )));
    }
    // Step 1: the packed bin of every voxel.
    let packed: Vec<u8> = with_voxels!(volume.data(), v => v
        .par_iter()
        .map(|&x| packing.map[fine_bin(x.to_f64(), range, n)] as u8)
        .collect());
    // Step 2: the padded box and the kernel's spectrum (real: the kernel is even).
    let padded = [0, 1, 2].map(|a| fft_len(dims[a] + kernel.extent[a]));
    let fft = Fft3::new(padded);
    let total = fft.len();
    if total.saturating_mul(12) > MAX_FFT_BYTES {
        return Err(CoreError::InvalidParameter(format!(
            "DAO histograms of {dims:?} at radius {} need {} MiB of FFT buffers (limit {} MiB)",
            params.radius,
            (total * 12) >> 20,
            MAX_FFT_BYTES >> 20
        )));
    }
    let mut buf = vec![Complex32::default(); total];
    let [px, py, pz] = padded.map(|v| v as i64);
    for &(d, w) in &kernel.taps {
        let (x, y, z) =
            ((d[0] as i64).rem_euclid(px), (d[1] as i64).rem_euclid(py), (d[2] as i64).rem_euclid(pz));
        buf[(x + px * (y + py * z)) as usize] = Complex32::new(w as f32, 0.0);
    }
    fft.forward(&mut buf, padded);
    // The inverse FFT's 1/N and the fraction's 1/W folded into the spectrum.
    let norm = 1.0 / (total as f64 * kernel.weight_sum);
    let spectrum: Vec<f32> = buf.par_iter().map(|c| (c.re as f64 * norm) as f32).collect();
    // Step 3: pairs of non-empty bins; an empty bin's histogram is 0 everywhere.
    let live: Vec<usize> = (0..j).filter(|&p| packing.fine_range(p).any(|k| packing.counts[k] > 0)).collect();
    let pairs: Vec<(usize, Option<usize>)> = live.chunks(2).map(|c| (c[0], c.get(1).copied())).collect();
    let mut data = vec![0u16; voxels * j];
    progress.start("DAO histograms", pairs.len() as u64);
    let [nx, ny, nz] = dims;
    for &(a, b) in &pairs {
        if progress.cancelled() {
            progress.finish();
            return Err(CoreError::Cancelled);
        }
        // Step 4: χ_a + i·χ_b into the box, zero elsewhere.
        buf.par_iter_mut().for_each(|c| *c = Complex32::default());
        buf.par_chunks_mut(padded[0] * padded[1]).take(nz).enumerate().for_each(|(z, plane)| {
            for y in 0..ny {
                let src = &packed[nx * (y + ny * z)..][..nx];
                let dst = &mut plane[padded[0] * y..][..nx];
                for (d, &s) in dst.iter_mut().zip(src) {
                    *d = Complex32::new((s as usize == a) as u8 as f32, (Some(s as usize) == b) as u8 as f32);
                }
            }
        });
        // Step 5: convolve: forward, times the spectrum, inverse.
        fft.forward(&mut buf, dims);
        buf.par_iter_mut().zip(spectrum.par_iter()).for_each(|(c, &k)| *c *= k);
        fft.inverse(&mut buf, dims);
        // Step 6: the fractions LH/W of the wanted box into the bin-major store, each bin's
        // volume written contiguously.
        let q = |v: f32| (v * QUANT + 0.5).clamp(0.0, QUANT) as u16;
        let (lo, hi) = data.split_at_mut(voxels * (a + 1));
        let out_a = &mut lo[voxels * a..];
        let out_b = b.and_then(|b| hi.get_mut(voxels * (b - a - 1)..voxels * (b - a)));
        let write = |out: &mut [u16], imag: bool| {
            out.par_chunks_mut(nx * ny).enumerate().for_each(|(z, o)| {
                let plane = &buf[padded[0] * padded[1] * z..];
                for y in 0..ny {
                    let src = &plane[padded[0] * y..][..nx];
                    for (d, c) in o[nx * y..][..nx].iter_mut().zip(src) {
                        *d = q(if imag { c.im } else { c.re });
                    }
                }
            })
        };
        write(out_a, false);
        if let Some(out_b) = out_b {
            write(out_b, true);
        }
        progress.advance(1);
    }
    progress.finish();
    Ok(PackedHistograms { dims, bins: j, weight_sum: kernel.weight_sum, data })
}
