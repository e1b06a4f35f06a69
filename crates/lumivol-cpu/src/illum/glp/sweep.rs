//! Step 4, scattering, by a line sweep per direction: the gather of [`super::scatter`]
//! (Hernell 2008 §5, LAO's integral, Hernell 2007 eq. 1–2, with the direct light `I_d` as the
//! emission) computed once per *line* of a direction instead of once per voxel, the structure
//! of the LAO sweep ([`crate::illum::lao`]'s module docs, steps 1–5):
//!
//! 1. **Frame.** In light-grid index space the sample step along `d_k` is `w = Δ_s·v/r`. Its
//!    largest component picks the plane axis `z'` (mirrored so that `w_{z'} > 0`); the other two
//!    are the row axis `x'` and `y'`. If `w_{z'} > 1`, the lattice step is `u = w/q`,
//!    `q = ⌈w_{z'}⌉`, and a window takes every `q`-th plane, so planes are at most a voxel apart.
//! 2. **Lattice.** Lattice point `(i, j, t)` sits at `(i + t·u_x, j + t·u_y, t·u_z)`; its first
//!    sample is `q·(a/Δ_s + ½)` lattice steps further along its line.
//! 3. **Sample planes.** Per lattice point one sample: `B = 1 − α_{Δ_s}` of the data there (1
//!    outside the data's box) and `E = I_d` there (trilinear in the light grid, clamped).
//! 4. **Window sums** by two running sums along each line, planes taken from the far end:
//!    `C(t) = E(t) + B(t)·C(t + q)`, `P(t) = Π_{m<M_s} B(t + qm)`,
//!    `S(t) = C(t) − P(t)·C(t + q·M_s) = Σ_{m<M_s} E(t + qm)·Π_{l<m} B(t + ql)`.
//! 5. **Back to the grid.** Light voxel `(x', y', z')` lies on the line through lattice position
//!    `(x' − t*·u_x, y' − t*·u_y)` at `t* = z'/u_z`; its sum is the trilinear interpolation of
//!    `S` around it. This interpolation is the only difference from the per-voxel gather
//!    (tests bound it).
//!
//! A lattice point costs one data and one light-grid sample and `M_s + 7` multiply-adds, against
//! `M_s` samples per voxel for the gather; there are `1/u_z` lattice points per voxel.
//! Directions run in parallel, each into its own buffer, summed in direction order: the result
//! is the same for any thread count.

use super::medium::{trilinear_grid, Grids, Medium};
use glam::DVec3;
use lumivol_core::illum::glp::GlpScattering;
use lumivol_core::illum::lao::directions;
use lumivol_core::progress::Progress;
use lumivol_core::{CoreError, Result, Voxel};
use rayon::prelude::*;

/// Step 4 by the sweep: `I_d + I_bias + (1/K)·Σ_k S_k/M_s` per channel, `S_k` the window sums of
/// direction `k` interpolated at every light voxel (module docs). `direct` holds RGB per light
/// voxel. Progress: `g_z` units over the `K` directions; a cancellation returns
/// [`CoreError::Cancelled`].
pub(crate) fn scattering_sweep<T: Voxel>(
    medium: &Medium<T>,
    grids: &Grids,
    params: &GlpScattering,
    direct: &[f32],
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    let step = params.spacing();
    let table = medium.table(step);
    let dirs: Vec<DVec3> = directions(params.directions)
        .into_iter()
        .map(|(d, _)| grids.data_step(DVec3::from_array(d)))
        .collect();
    let k = dirs.len();
    let units = grids.g[2];
    let mut acc = vec![0f32; direct.len()];
    let chunk = rayon::current_num_threads().max(1);
    for (c, group) in dirs.chunks(chunk).enumerate() {
        if progress.cancelled() {
            return Err(CoreError::Cancelled);
        }
        let sums: Vec<Vec<f32>> = group
            .par_iter()
            .map(|&v| Sweep::new(grids, params, v).run(medium, grids, direct, step, &table))
            .collect();
        for s in &sums {
            for (a, x) in acc.iter_mut().zip(s) {
                *a += x;
            }
        }
        let (d0, d1) = (c * chunk, c * chunk + group.len());
        progress.advance((d1 * units / k - d0 * units / k) as u64);
    }
    let norm = 1.0 / (params.directions * params.samples) as f32;
    let bias = params.bias as f32;
    Ok(direct.iter().zip(&acc).map(|(d, s)| d + bias + s * norm).collect())
}

/// One direction's frame, lattice and plane layout (module docs, steps 1–2).
struct Sweep {
    /// Light-grid axes of `x'`, `y'`, `z'`.
    axes: [usize; 3],
    /// `z'` runs against the light-grid axis.
    flip: bool,
    /// The lattice step in frame coordinates, `u_z ∈ (0, 1]`.
    u: [f64; 3],
    /// Lattice steps per sample.
    q: usize,
    /// `M_s`.
    m: usize,
    /// Lattice steps from a lattice point to its first sample.
    off: f64,
    /// Light voxels along `x'`, `y'`, `z'`.
    dims: [usize; 3],
    /// Lines beyond the box kept on each side of a plane, along `x'` and `y'`.
    pad: [i64; 2],
    /// Lines per plane along `x'` and `y'`.
    width: [usize; 2],
    /// The farthest plane.
    top: i64,
}

impl Sweep {
    fn new(grids: &Grids, params: &GlpScattering, v: DVec3) -> Sweep {
        let w = v * params.spacing() / grids.r;
        let c = if w.x.abs() >= w.y.abs() && w.x.abs() >= w.z.abs() {
            0
        } else if w.y.abs() >= w.z.abs() {
            1
        } else {
            2
        };
        let (a, b) = match c {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let q = w[c].abs().ceil().max(1.0) as usize;
        let u = [w[a] / q as f64, w[b] / q as f64, w[c].abs() / q as f64];
        let m = params.samples;
        let dims = [grids.g[a], grids.g[b], grids.g[c]];
        let span = (q * m + 1) as f64;
        let pad = [(span * u[0].abs()).ceil() as i64 + 3, (span * u[1].abs()).ceil() as i64 + 3];
        let width = [dims[0] + 2 * pad[0] as usize + 2, dims[1] + 2 * pad[1] as usize + 2];
        let t_max = ((dims[2] - 1) as f64 / u[2]).ceil() as i64;
        Sweep {
            axes: [a, b, c],
            flip: w[c] < 0.0,
            u,
            q,
            m,
            off: q as f64 * (params.offset / params.spacing() + 0.5),
            dims,
            pad,
            width,
            top: t_max + 1 + (q * m) as i64,
        }
    }

    /// The first line stored in plane `t`, along `x'` and `y'`.
    #[inline]
    fn origin(&self, t: i64) -> [i64; 2] {
        [
            (-(t as f64) * self.u[0]).floor() as i64 - self.pad[0],
            (-(t as f64) * self.u[1]).floor() as i64 - self.pad[1],
        ]
    }

    /// The storage index of line `(i, j)` in plane `t`, if it is stored there.
    #[inline]
    fn index(&self, t: i64, i: i64, j: i64) -> Option<usize> {
        let o = self.origin(t);
        let (x, y) = (i - o[0], j - o[1]);
        let ok = x >= 0 && y >= 0 && (x as usize) < self.width[0] && (y as usize) < self.width[1];
        ok.then(|| x as usize + self.width[0] * y as usize)
    }

    /// Frame coordinates to light-grid index coordinates.
    #[inline]
    fn to_grid(&self, f: [f64; 3]) -> DVec3 {
        let mut p = DVec3::ZERO;
        p[self.axes[0]] = f[0];
        p[self.axes[1]] = f[1];
        p[self.axes[2]] = if self.flip { (self.dims[2] - 1) as f64 - f[2] } else { f[2] };
        p
    }

    /// The window sums `S` of this direction interpolated at every light voxel (3 channels).
    fn run<T: Voxel>(
        &self,
        medium: &Medium<T>,
        grids: &Grids,
        direct: &[f32],
        step: f64,
        table: &[f32],
    ) -> Vec<f32> {
        let plane = self.width[0] * self.width[1];
        let ring = self.q * self.m + 1;
        let mut b = vec![vec![1f32; plane]; ring];
        let mut c = vec![vec![[0f32; 3]; plane]; ring];
        let (mut s_here, mut s_next) = (vec![[0f32; 3]; plane], vec![[0f32; 3]; plane]);
        let mut out = vec![0f32; direct.len()];
        let top = [(grids.n[0] - 1) as f64, (grids.n[1] - 1) as f64, (grids.n[2] - 1) as f64];
        let slot = |t: i64| (t as usize) % ring;
        let (q, m) = (self.q as i64, self.m as i64);
        let mut z = self.dims[2] as i64 - 1;
        for t in (0..=self.top).rev() {
            // Step 3: the sample plane; step 4: the running sums.
            let o = self.origin(t);
            let s = t as f64 + self.off;
            let here = slot(t);
            for y in 0..self.width[1] {
                let j = o[1] + y as i64;
                for x in 0..self.width[0] {
                    let i = o[0] + x as i64;
                    let k = x + self.width[0] * y;
                    let g = self.to_grid([i as f64 + s * self.u[0], j as f64 + s * self.u[1], s * self.u[2]]);
                    let e = trilinear_grid::<3>(direct, grids.g, g);
                    let p = g * grids.r;
                    let inside = (0..3).all(|a| p[a] >= 0.0 && p[a] <= top[a]);
                    let bt = if inside { medium.sample(p, step, step, table) } else { 1.0 };
                    b[here][k] = bt;
                    let prev = if t + q <= self.top {
                        self.index(t + q, i, j).map_or([0.0; 3], |n| c[slot(t + q)][n])
                    } else {
                        [0.0; 3]
                    };
                    let ct = [e[0] + bt * prev[0], e[1] + bt * prev[1], e[2] + bt * prev[2]];
                    let mut pw = bt;
                    for l in 1..m {
                        let tl = t + q * l;
                        if tl <= self.top {
                            pw *= self.index(tl, i, j).map_or(1.0, |n| b[slot(tl)][n]);
                        }
                    }
                    let far = if t + q * m <= self.top {
                        self.index(t + q * m, i, j).map_or([0.0; 3], |n| c[slot(t + q * m)][n])
                    } else {
                        [0.0; 3]
                    };
                    s_here[k] = [ct[0] - pw * far[0], ct[1] - pw * far[1], ct[2] - pw * far[2]];
                    c[here][k] = ct;
                }
            }
            // Step 5: the slices between planes t and t + 1.
            while z >= 0 {
                let ts = z as f64 / self.u[2];
                if (ts.floor() as i64) < t {
                    break;
                }
                self.interpolate(z as usize, ts - t as f64, t, &s_here, &s_next, grids, &mut out);
                z -= 1;
            }
            std::mem::swap(&mut s_here, &mut s_next);
        }
        out
    }

    /// Writes slice `z'` (at `t* = t + ft`) of `out` from the window sums of planes `t` and
    /// `t + 1`: the trilinear interpolation of step 5.
    #[allow(clippy::too_many_arguments)]
    fn interpolate(
        &self,
        z: usize,
        ft: f64,
        t: i64,
        s0: &[[f32; 3]],
        s1: &[[f32; 3]],
        grids: &Grids,
        out: &mut [f32],
    ) {
        let ts = t as f64 + ft;
        let [g0, g1, _] = grids.g;
        let ft = ft as f32;
        for y in 0..self.dims[1] {
            let js = y as f64 - ts * self.u[1];
            let j0 = js.floor();
            let fj = (js - j0) as f32;
            for x in 0..self.dims[0] {
                let is = x as f64 - ts * self.u[0];
                let i0 = is.floor();
                let fi = (is - i0) as f32;
                let (i0, j0) = (i0 as i64, j0 as i64);
                let mut v = [0f32; 3];
                for (plane, tt, wt) in [(s0, t, 1.0 - ft), (s1, t + 1, ft)] {
                    for (dj, wj) in [(0, 1.0 - fj), (1, fj)] {
                        for (di, wi) in [(0, 1.0 - fi), (1, fi)] {
                            let w = wt * wj * wi;
                            if let Some(n) = self.index(tt, i0 + di, j0 + dj) {
                                for (o, s) in v.iter_mut().zip(plane[n]) {
                                    *o += w * s;
                                }
                            }
                        }
                    }
                }
                let g = self.to_grid([x as f64, y as f64, z as f64]);
                let idx = g.x as usize + g0 * (g.y as usize + g1 * g.z as usize);
                if let Some(px) = out.get_mut(3 * idx..3 * idx + 3) {
                    px.copy_from_slice(&v);
                }
            }
        }
    }
}
