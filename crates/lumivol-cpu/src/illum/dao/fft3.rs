//! A 3D complex FFT over a padded box (x fastest), built from rustfft's 1D transforms, run in
//! parallel over lines, and *pruned*: the forward transform is told how much of the box holds
//! non-zero input and skips the lines that are all zero; the inverse is told how much of the
//! box is wanted and skips the lines nobody reads. The transforms are unnormalised, as rustfft's.

use rayon::prelude::*;
use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};
use std::sync::Arc;

/// The smallest length `≥ min` whose prime factors are 2, 3, 5 and 7 (fast for rustfft).
pub(crate) fn fft_len(min: usize) -> usize {
    let mut n = min.max(1);
    loop {
        let mut m = n;
        for p in [2, 3, 5, 7] {
            while m.is_multiple_of(p) {
                m /= p;
            }
        }
        if m == 1 {
            return n;
        }
        n += 1;
    }
}

/// Plans of the three axes, forward and inverse.
pub(crate) struct Fft3 {
    /// The padded box: lengths along x, y, z.
    pub dims: [usize; 3],
    fwd: [Arc<dyn Fft<f32>>; 3],
    inv: [Arc<dyn Fft<f32>>; 3],
}

/// A raw pointer to the buffer, shared by the z-line tasks, which touch disjoint elements.
#[derive(Clone, Copy)]
struct SharedPtr(*mut Complex32);
// SAFETY: every task that receives the pointer reads and writes only the elements of its own
// y index (see `Fft3::axis_z`), so no two threads touch the same element.
unsafe impl Send for SharedPtr {}
unsafe impl Sync for SharedPtr {}

impl Fft3 {
    pub(crate) fn new(dims: [usize; 3]) -> Fft3 {
        let mut planner = FftPlanner::<f32>::new();
        Fft3 {
            dims,
            fwd: dims.map(|n| planner.plan_fft_forward(n)),
            inv: dims.map(|n| planner.plan_fft_inverse(n)),
        }
    }

    /// Voxels of the box.
    pub(crate) fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// The forward transform of `buf`, whose input is zero outside `[0, live)` on every axis.
    pub(crate) fn forward(&self, buf: &mut [Complex32], live: [usize; 3]) {
        // Step 1: x lines of the rows that hold input; the others stay zero.
        self.axis_x(buf, &self.fwd[0], live[1], live[2]);
        // Step 2: y lines of the planes that hold input.
        self.axis_y(buf, &self.fwd[1], live[2]);
        // Step 3: every z line.
        self.axis_z(buf, &self.fwd[2]);
    }

    /// The inverse transform of `buf`, computing correct values only inside `[0, live)`.
    pub(crate) fn inverse(&self, buf: &mut [Complex32], live: [usize; 3]) {
        // Step 1: every z line.
        self.axis_z(buf, &self.inv[2]);
        // Step 2: y lines of the planes wanted.
        self.axis_y(buf, &self.inv[1], live[2]);
        // Step 3: x lines of the rows wanted.
        self.axis_x(buf, &self.inv[0], live[1], live[2]);
    }

    fn axis_x(&self, buf: &mut [Complex32], plan: &Arc<dyn Fft<f32>>, rows: usize, planes: usize) {
        let [nx, ny, _] = self.dims;
        buf.par_chunks_mut(nx * ny).take(planes).for_each_init(
            || vec![Complex32::default(); plan.get_inplace_scratch_len()],
            |scratch, plane| plan.process_with_scratch(&mut plane[..nx * rows], scratch),
        );
    }

    fn axis_y(&self, buf: &mut [Complex32], plan: &Arc<dyn Fft<f32>>, planes: usize) {
        let [nx, ny, _] = self.dims;
        buf.par_chunks_mut(nx * ny).take(planes).for_each_init(
            || {
                (
                    vec![Complex32::default(); nx * ny],
                    vec![Complex32::default(); plan.get_inplace_scratch_len()],
                )
            },
            |(lines, scratch), plane| {
                // Transpose the plane so that its y lines are contiguous, transform, transpose back.
                for y in 0..ny {
                    for x in 0..nx {
                        lines[x * ny + y] = plane[x + nx * y];
                    }
                }
                plan.process_with_scratch(lines, scratch);
                for y in 0..ny {
                    for x in 0..nx {
                        plane[x + nx * y] = lines[x * ny + y];
                    }
                }
            },
        );
    }

    fn axis_z(&self, buf: &mut [Complex32], plan: &Arc<dyn Fft<f32>>) {
        let [nx, ny, nz] = self.dims;
        if buf.len() < nx * ny * nz {
            return;
        }
        let ptr = SharedPtr(buf.as_mut_ptr());
        (0..ny).into_par_iter().for_each_init(
            || {
                (
                    vec![Complex32::default(); nx * nz],
                    vec![Complex32::default(); plan.get_inplace_scratch_len()],
                )
            },
            |(lines, scratch), y| {
                let p = ptr;
                // Gather the z lines of row y of every plane (x·nz + z), transform, scatter.
                for z in 0..nz {
                    let row = nx * (y + ny * z);
                    for x in 0..nx {
                        // SAFETY: row + x < nx·ny·nz ≤ buf.len() (checked above), and only
                        // this task touches elements of row index y.
                        lines[x * nz + z] = unsafe { *p.0.add(row + x) };
                    }
                }
                plan.process_with_scratch(lines, scratch);
                for z in 0..nz {
                    let row = nx * (y + ny * z);
                    for x in 0..nx {
                        // SAFETY: as above.
                        unsafe { *p.0.add(row + x) = lines[x * nz + z] };
                    }
                }
            },
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lengths_are_smooth() {
        assert_eq!(fft_len(272), 280);
        assert_eq!(fft_len(258), 270);
        assert_eq!(fft_len(170), 175);
        assert_eq!(fft_len(11), 12);
        assert_eq!(fft_len(0), 1);
    }

    #[test]
    fn pruned_transforms_invert_and_match_a_direct_dft() {
        let dims = [6, 5, 7];
        let f = Fft3::new(dims);
        let live = [4, 3, 5];
        let mut buf = vec![Complex32::default(); f.len()];
        let mut input = buf.clone();
        for z in 0..live[2] {
            for y in 0..live[1] {
                for x in 0..live[0] {
                    let i = x + 6 * (y + 5 * z);
                    input[i] = Complex32::new((i % 7) as f32 - 3.0, (i % 3) as f32);
                }
            }
        }
        buf.copy_from_slice(&input);
        f.forward(&mut buf, live);
        // One coefficient against the direct DFT.
        let k = [1usize, 2, 3];
        let mut direct = rustfft::num_complex::Complex64::default();
        for (i, v) in input.iter().enumerate() {
            let (x, y, z) = (i % 6, (i / 6) % 5, i / 30);
            let ph = -2.0
                * std::f64::consts::PI
                * ((k[0] * x) as f64 / 6.0 + (k[1] * y) as f64 / 5.0 + (k[2] * z) as f64 / 7.0);
            direct += rustfft::num_complex::Complex64::new(v.re as f64, v.im as f64)
                * rustfft::num_complex::Complex64::from_polar(1.0, ph);
        }
        let got = buf[k[0] + 6 * (k[1] + 5 * k[2])];
        assert!((got.re as f64 - direct.re).abs() < 1e-3 && (got.im as f64 - direct.im).abs() < 1e-3);
        f.inverse(&mut buf, live);
        let n = f.len() as f32;
        for z in 0..live[2] {
            for y in 0..live[1] {
                for x in 0..live[0] {
                    let i = x + 6 * (y + 5 * z);
                    assert!((buf[i] / n - input[i]).norm() < 1e-4, "{i}");
                }
            }
        }
    }
}
