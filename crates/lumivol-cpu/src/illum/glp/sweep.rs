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
/// voxel. With `coarsen > 1` the sums are computed on a light grid `coarsen` times coarser per
/// axis (over the same box, `I_d` interpolated onto it trilinearly) and interpolated back
/// trilinearly: about `coarsen²` times less work, an approximation of its own (tests measure
/// it). Progress: `g_z` units over the `K` directions; a cancellation returns
/// [`CoreError::Cancelled`].
pub(crate) fn scattering_sweep<T: Voxel>(
    medium: &Medium<T>,
    grids: &Grids,
    params: &GlpScattering,
    direct: &[f32],
    coarsen: usize,
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    let sums = if coarsen <= 1 {
        window_sums(medium, grids, params, direct, grids.g[2], progress)?
    } else {
        let g = grids.g.map(|m| ((m - 1).div_ceil(coarsen) + 1).max(2));
        let r = DVec3::new(
            (grids.n[0] - 1) as f64 / (g[0] - 1) as f64,
            (grids.n[1] - 1) as f64 / (g[1] - 1) as f64,
            (grids.n[2] - 1) as f64 / (g[2] - 1) as f64,
        );
        let coarse = Grids { g, r, ..*grids };
        let resample = |values: &[f32], from: &Grids, to: &Grids| -> Vec<f32> {
            let [t0, t1, _] = to.g;
            let mut out = vec![0f32; 3 * to.light_voxels()];
            out.par_chunks_mut(3).enumerate().for_each(|(i, px)| {
                let p = to.light_voxel(i % t0, (i / t0) % t1, i / (t0 * t1));
                px.copy_from_slice(&trilinear_grid::<3>(values, from.g, p / from.r));
            });
            out
        };
        let direct_c = resample(direct, grids, &coarse);
        let sums_c = window_sums(medium, &coarse, params, &direct_c, grids.g[2], progress)?;
        resample(&sums_c, &coarse, grids)
    };
    let norm = 1.0 / (params.directions * params.samples) as f32;
    let bias = params.bias as f32;
    Ok(direct.iter().zip(&sums).map(|(d, s)| d + bias + s * norm).collect())
}

/// `Σ_k S_k` at every voxel of `grids`' light grid (3 channels), `units` progress units.
fn window_sums<T: Voxel>(
    medium: &Medium<T>,
    grids: &Grids,
    params: &GlpScattering,
    direct: &[f32],
    units: usize,
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    let step = params.spacing();
    let table = medium.table(step);
    let dirs: Vec<DVec3> = directions(params.directions)
        .into_iter()
        .map(|(d, _)| grids.data_step(DVec3::from_array(d)))
        .collect();
    let k = dirs.len();
    let sweeps: Vec<Sweep> = dirs.iter().map(|&v| Sweep::new(grids, params, v)).collect();
    // Rows run along y where the plane axis is x: y-fastest copies keep them contiguous.
    let natural = Layout::natural(medium.data, grids.n, direct, grids.g);
    let (data_y, light_y) = if sweeps.iter().any(|s| s.axes[2] == 0) {
        (y_fastest(medium.data, grids.n, 1), y_fastest(direct, grids.g, 3))
    } else {
        (vec![], vec![])
    };
    let transposed = Layout {
        data: &data_y,
        ds: [grids.n[1], 1, grids.n[0] * grids.n[1]],
        light: &light_y,
        ls: [grids.g[1], 1, grids.g[0] * grids.g[1]],
    };
    // The directions in GROUPS fixed groups (direction d in group d mod GROUPS), the groups in
    // parallel, each adding its directions in order into its own sum: the same result for any
    // thread count.
    // Each direction adds into a sum in its own layout (there x' is the fastest axis, so the
    // interpolation writes runs). The directions of a layout go into GROUPS fixed groups (its
    // i-th direction into group i mod GROUPS), the groups in parallel, each adding its
    // directions in order: the same result for any thread count.
    let done = std::sync::atomic::AtomicUsize::new(0);
    let of = |x_plane: bool| sweeps.iter().filter(move |s| (s.axes[2] == 0) == x_plane);
    let groups: Vec<(bool, usize)> =
        [false, true].into_iter().flat_map(|x| (0..GROUPS.min(of(x).count())).map(move |g| (x, g))).collect();
    let sums: Vec<Result<(bool, Vec<f32>)>> = groups
        .into_par_iter()
        .map(|(x_plane, g)| {
            let layout = if x_plane { &transposed } else { &natural };
            let mut acc = crate::zeroed_sum::<f32>(direct.len());
            for sw in of(x_plane).skip(g).step_by(GROUPS) {
                if progress.cancelled() {
                    return Err(CoreError::Cancelled);
                }
                sw.run(medium, layout, grids, &table, &mut acc);
                let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                progress.advance(((d + 1) * units / k - d * units / k) as u64);
            }
            Ok((x_plane, acc))
        })
        .collect();
    let mut acc = crate::zeroed_sum::<f32>(direct.len());
    let mut acc_y: Option<Vec<f32>> = None;
    for s in sums {
        let (x_plane, v) = s?;
        let into = if x_plane {
            acc_y.get_or_insert_with(|| crate::zeroed_sum::<f32>(direct.len()))
        } else {
            &mut acc
        };
        into.par_iter_mut().zip(&v).for_each(|(a, x)| *a += x);
    }
    if let Some(y) = acc_y {
        add_x_fastest(&y, grids.g, 3, &mut acc);
    }
    Ok(acc)
}

/// Directions summed apart (and in parallel) by [`window_sums`], per layout: a fixed number,
/// so that the order of the sums, and the result, do not depend on the thread count.
const GROUPS: usize = 2;

/// Adds `src` (`c` values per voxel of `n`, y fastest, then x, then z: [`y_fastest`]'s layout)
/// into `dst` (x fastest).
fn add_x_fastest(src: &[f32], n: [usize; 3], c: usize, dst: &mut [f32]) {
    dst.par_chunks_mut(c * n[0] * n[1]).zip(src.par_chunks(c * n[0] * n[1])).for_each(|(d, s)| {
        for y in 0..n[1] {
            for x in 0..n[0] {
                let (di, si) = (c * (x + n[0] * y), c * (y + n[1] * x));
                if let (Some(dv), Some(sv)) = (d.get_mut(di..di + c), s.get(si..si + c)) {
                    dv.iter_mut().zip(sv).for_each(|(a, b)| *a += b);
                }
            }
        }
    });
}

/// Where the data and the direct light are read: element strides per axis (x, y, z).
struct Layout<'a, T> {
    data: &'a [T],
    ds: [usize; 3],
    /// 3 floats per light voxel; `ls` counts light voxels.
    light: &'a [f32],
    ls: [usize; 3],
}

impl<'a, T> Layout<'a, T> {
    fn natural(data: &'a [T], n: [usize; 3], light: &'a [f32], g: [usize; 3]) -> Self {
        Layout { data, ds: [1, n[0], n[0] * n[1]], light, ls: [1, g[0], g[0] * g[1]] }
    }
}

/// A copy of `values` (`c` per voxel, x fastest over `n`) with y fastest, then x, then z.
fn y_fastest<V: Copy + Send + Sync>(values: &[V], n: [usize; 3], c: usize) -> Vec<V> {
    let mut out = values.to_vec();
    out.par_chunks_mut(c * n[0] * n[1]).enumerate().for_each(|(z, slab)| {
        for x in 0..n[0] {
            for y in 0..n[1] {
                let src = c * (x + n[0] * (y + n[1] * z));
                let dst = c * (y + n[1] * x);
                if let (Some(d), Some(v)) = (slab.get_mut(dst..dst + c), values.get(src..src + c)) {
                    d.copy_from_slice(v);
                }
            }
        }
    });
    out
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

    /// Adds the window sums `S` of this direction, interpolated at every light voxel (3
    /// channels), into `out`.
    fn run<T: Voxel>(
        &self,
        medium: &Medium<T>,
        layout: &Layout<T>,
        grids: &Grids,
        table: &[f32],
        out: &mut [f32],
    ) {
        let [wa, wb] = self.width;
        let plane = wa * wb;
        let ring = self.q * self.m + 1;
        let mut b = vec![vec![1f32; plane]; ring];
        let mut c = vec![vec![[0f32; 3]; plane]; ring];
        let (mut s_here, mut s_next) = (vec![[0f32; 3]; plane], vec![[0f32; 3]; plane]);
        let mut rows = Rows::new(self, medium, layout, grids);
        let slot = |t: i64| (t as usize) % ring;
        let (q, m) = (self.q as i64, self.m as i64);
        let mut z = self.dims[2] as i64 - 1;
        let mut e_row = vec![[0f32; 3]; wa];
        let mut p_row = vec![0f32; wa];
        let (mut prev_row, mut far_row) = (vec![[0f32; 3]; wa], vec![[0f32; 3]; wa]);
        for t in (0..=self.top).rev() {
            let o = self.origin(t);
            let s = t as f64 + self.off;
            let here = slot(t);
            // The planes t + q·l (l = 1 … M_s) this one reads, as shifts of (x, y); `None`
            // beyond the farthest plane (B = 1, C = 0 there).
            let shifts: Vec<Option<(i64, i64, usize)>> = (1..=m)
                .map(|l| {
                    let tl = t + q * l;
                    (tl <= self.top).then(|| {
                        let ol = self.origin(tl);
                        (o[0] - ol[0], o[1] - ol[1], slot(tl))
                    })
                })
                .collect();
            for y in 0..wb {
                // Step 3: the sample row.
                let j = o[1] + y as i64;
                let row = y * wa;
                rows.sample(
                    [o[0] as f64 + s * self.u[0], j as f64 + s * self.u[1], s * self.u[2]],
                    table,
                    &mut b[here][row..row + wa],
                    &mut e_row,
                );
                // Step 4: the running sums. P starts as B(t); C(t + q) and C(t + q·M_s) are
                // read as rows of their planes (0 where a line is not stored: lines that far
                // out feed no voxel).
                p_row.copy_from_slice(&b[here][row..row + wa]);
                prev_row.fill([0.0; 3]);
                far_row.fill([0.0; 3]);
                for (l, sh) in shifts.iter().enumerate() {
                    let Some((dx, dy, sl)) = *sh else { continue };
                    let yl = y as i64 + dy;
                    if yl < 0 || yl >= wb as i64 {
                        continue;
                    }
                    let (x0, x1) = ((-dx).max(0) as usize, (wa as i64 - dx).clamp(0, wa as i64) as usize);
                    if x0 >= x1 {
                        continue;
                    }
                    let s0 = (yl * wa as i64 + dx + x0 as i64) as usize;
                    let span = s0..s0 + (x1 - x0);
                    if l + 1 < self.m {
                        if let Some(bl) = b[sl].get(span.clone()) {
                            for (p, v) in p_row[x0..x1].iter_mut().zip(bl) {
                                *p *= v;
                            }
                        }
                    }
                    if let Some(cl) = c[sl].get(span) {
                        if l == 0 {
                            prev_row[x0..x1].copy_from_slice(cl);
                        }
                        if l + 1 == self.m {
                            far_row[x0..x1].copy_from_slice(cl);
                        }
                    }
                }
                let rows_out = s_here[row..row + wa].iter_mut().zip(&mut c[here][row..row + wa]);
                for (x, (sv, cv)) in rows_out.enumerate() {
                    let (bt, e, pw, pv, fv) = (b[here][row + x], e_row[x], p_row[x], prev_row[x], far_row[x]);
                    let ct = [e[0] + bt * pv[0], e[1] + bt * pv[1], e[2] + bt * pv[2]];
                    *sv = [ct[0] - pw * fv[0], ct[1] - pw * fv[1], ct[2] - pw * fv[2]];
                    *cv = ct;
                }
            }
            // Step 5: the slices between planes t and t + 1.
            while z >= 0 {
                let ts = z as f64 / self.u[2];
                if (ts.floor() as i64) < t {
                    break;
                }
                self.interpolate(z as usize, ts - t as f64, t, &s_here, &s_next, layout.ls, out);
                z -= 1;
            }
            std::mem::swap(&mut s_here, &mut s_next);
        }
    }

    /// Adds into slice `z'` (at `t* = t + ft`) of `out` (light voxels at element `stride` per
    /// axis: the direction's layout, in which `x'` is the fastest axis) the window sums of planes
    /// `t` and `t + 1`: the trilinear interpolation of step 5, its weights constant over the
    /// slice.
    #[allow(clippy::too_many_arguments)]
    fn interpolate(
        &self,
        z: usize,
        ft: f64,
        t: i64,
        s0: &[[f32; 3]],
        s1: &[[f32; 3]],
        stride: [usize; 3],
        out: &mut [f32],
    ) {
        let ts = t as f64 + ft;
        let (ci, cj) = ((-ts * self.u[0]).floor(), (-ts * self.u[1]).floor());
        let (fi, fj) = ((-ts * self.u[0] - ci) as f32, (-ts * self.u[1] - cj) as f32);
        let ft = ft as f32;
        let wa = self.width[0] as i64;
        let (sa, sb) = (stride[self.axes[0]], stride[self.axes[1]]);
        let zc = if self.flip { self.dims[2] - 1 - z } else { z };
        let zbase = zc * stride[self.axes[2]];
        let w = [
            (1.0 - ft) * (1.0 - fj) * (1.0 - fi),
            (1.0 - ft) * (1.0 - fj) * fi,
            (1.0 - ft) * fj * (1.0 - fi),
            (1.0 - ft) * fj * fi,
            ft * (1.0 - fj) * (1.0 - fi),
            ft * (1.0 - fj) * fi,
            ft * fj * (1.0 - fi),
            ft * fj * fi,
        ];
        let start = |tt: i64| {
            let o = self.origin(tt);
            (ci as i64 - o[0]) + wa * (cj as i64 - o[1])
        };
        let (k0, k1) = (start(t), start(t + 1));
        let (nx, ny) = (self.dims[0], self.dims[1]);
        // The taps of the slice's last voxel; planes are wide enough that they are always in
        // (the padding), which the fast path checks once per slice.
        let last = (nx as i64 - 1) + wa * (ny as i64 - 1) + wa + 1;
        let fits = |k: i64, plane: &[[f32; 3]]| k >= 0 && k + last < plane.len() as i64;
        if !(fits(k0, s0) && fits(k1, s1)) {
            return self.interpolate_checked(z, [k0, k1], &w, s0, s1, stride, out);
        }
        for y in 0..ny {
            let (b0, b1) = ((k0 + wa * y as i64) as usize, (k1 + wa * y as i64) as usize);
            let wu = wa as usize;
            // The four rows of taps: plane t at rows y and y + 1, plane t + 1 likewise.
            let rows = [
                &s0[b0..b0 + nx + 1],
                &s0[b0 + wu..b0 + wu + nx + 1],
                &s1[b1..b1 + nx + 1],
                &s1[b1 + wu..b1 + wu + nx + 1],
            ];
            for x in 0..nx {
                let mut v = [0f32; 3];
                for (r, pair) in rows.iter().enumerate() {
                    let (a, b) = (pair[x], pair[x + 1]);
                    let (wl, wr) = (w[2 * r], w[2 * r + 1]);
                    for c in 0..3 {
                        v[c] += wl * a[c] + wr * b[c];
                    }
                }
                let idx = 3 * (x * sa + y * sb + zbase);
                if let Some(px) = out.get_mut(idx..idx + 3) {
                    for c in 0..3 {
                        px[c] += v[c];
                    }
                }
            }
        }
    }

    /// [`Self::interpolate`] with every tap checked (taps outside the planes count 0).
    #[allow(clippy::too_many_arguments)]
    fn interpolate_checked(
        &self,
        z: usize,
        [k0, k1]: [i64; 2],
        w: &[f32; 8],
        s0: &[[f32; 3]],
        s1: &[[f32; 3]],
        stride: [usize; 3],
        out: &mut [f32],
    ) {
        let wa = self.width[0] as i64;
        let (sa, sb) = (stride[self.axes[0]], stride[self.axes[1]]);
        let zc = if self.flip { self.dims[2] - 1 - z } else { z };
        let zbase = zc * stride[self.axes[2]];
        for y in 0..self.dims[1] {
            for x in 0..self.dims[0] {
                let d = x as i64 + wa * y as i64;
                let mut v = [0f32; 3];
                for (plane, k, ws) in [(s0, k0 + d, &w[..4]), (s1, k1 + d, &w[4..])] {
                    for (n, wt) in [0, 1, wa, wa + 1].iter().zip(ws) {
                        if let Some(sv) = usize::try_from(k + n).ok().and_then(|i| plane.get(i)) {
                            for (o, s) in v.iter_mut().zip(sv) {
                                *o += wt * s;
                            }
                        }
                    }
                }
                let idx = x * sa + y * sb + zbase;
                if let Some(px) = out.get_mut(3 * idx..3 * idx + 3) {
                    for (o, s) in px.iter_mut().zip(v) {
                        *o += s;
                    }
                }
            }
        }
    }
}

/// Step 3 one row at a time: along a row of a plane only the `x'` coordinate changes, so the
/// light grid is interpolated bilinearly across the row once (constant weights) and linearly
/// along it, and the data likewise; a row whose coarse bricks are all transparent under τ is 1
/// without reconstructing it.
struct Rows<'a, T> {
    sweep: &'a Sweep,
    medium: &'a Medium<'a, T>,
    layout: &'a Layout<'a, T>,
    g: [usize; 3],
    n: [usize; 3],
    r: DVec3,
    /// The light grid bilinearly across the current row, per light voxel along `x'`.
    light: Vec<[f32; 3]>,
    /// The data bilinearly across the current row, per data voxel along `x'`.
    data: Vec<f32>,
}

impl<'a, T: Voxel> Rows<'a, T> {
    fn new(sweep: &'a Sweep, medium: &'a Medium<'a, T>, layout: &'a Layout<'a, T>, grids: &Grids) -> Self {
        let a = sweep.axes[0];
        Rows {
            sweep,
            medium,
            layout,
            g: grids.g,
            n: grids.n,
            r: grids.r,
            light: vec![[0.0; 3]; grids.g[a]],
            data: vec![0.0; grids.n[a]],
        }
    }

    /// The row of plane samples starting at frame position `f` (then one light voxel further
    /// along `x'` per entry): `B` into `b`, `E` into `e`.
    fn sample(&mut self, f: [f64; 3], table: &[f32], b: &mut [f32], e: &mut [[f32; 3]]) {
        let [a, ab, ac] = self.sweep.axes;
        let fc = if self.sweep.flip { (self.g[ac] - 1) as f64 - f[2] } else { f[2] };
        // E: the four light-grid rows around (f_y, f_z), blended across, then along x'.
        let gs = self.layout.ls;
        let (cb, wb) = cell1(self.g[ab], f[1]);
        let (cc, wc) = cell1(self.g[ac], fc);
        let corners = [
            (cb * gs[ab] + cc * gs[ac], (1.0 - wb) * (1.0 - wc)),
            ((cb + 1) * gs[ab] + cc * gs[ac], wb * (1.0 - wc)),
            (cb * gs[ab] + (cc + 1) * gs[ac], (1.0 - wb) * wc),
            ((cb + 1) * gs[ab] + (cc + 1) * gs[ac], wb * wc),
        ];
        self.light.fill([0.0; 3]);
        for &(base, w) in &corners {
            let Some(src) = self.layout.light.get(3 * base..) else { continue };
            for (q, d) in self.light.iter_mut().zip(src.chunks_exact(3).step_by(gs[a])) {
                if let [r, g, bl] = *d {
                    *q = [q[0] + w * r, q[1] + w * g, q[2] + w * bl];
                }
            }
        }
        let top = (self.g[a] - 1) as f64;
        for (x, ex) in e.iter_mut().enumerate() {
            let xa = f[0] + x as f64;
            *ex = if xa <= 0.0 {
                self.light[0]
            } else if xa >= top {
                self.light[self.g[a] - 1]
            } else {
                let i = xa as usize;
                let w = (xa - i as f64) as f32;
                let (l0, l1) = (self.light[i], self.light[i + 1]);
                [l0[0] + w * (l1[0] - l0[0]), l0[1] + w * (l1[1] - l0[1]), l0[2] + w * (l1[2] - l0[2])]
            };
        }
        // B: 1 outside the data's box and where τ is transparent for the whole row.
        b.fill(1.0);
        let (pb, pc) = (f[1] * self.r[ab], fc * self.r[ac]);
        let (tb, tc, ta) = ((self.n[ab] - 1) as f64, (self.n[ac] - 1) as f64, (self.n[a] - 1) as f64);
        if !(pb >= 0.0 && pb <= tb && pc >= 0.0 && pc <= tc) {
            return;
        }
        let mut lo = DVec3::ZERO;
        lo[ab] = pb;
        lo[ac] = pc;
        let mut hi = lo;
        hi[a] = ta;
        if self.medium.box_is_clear(lo, hi) {
            return;
        }
        let ns = self.layout.ds;
        let (cb, wb) = cell1(self.n[ab], pb);
        let (cc, wc) = cell1(self.n[ac], pc);
        let corners = [
            (cb * ns[ab] + cc * ns[ac], (1.0 - wb) * (1.0 - wc)),
            ((cb + 1) * ns[ab] + cc * ns[ac], wb * (1.0 - wc)),
            (cb * ns[ab] + (cc + 1) * ns[ac], (1.0 - wb) * wc),
            ((cb + 1) * ns[ab] + (cc + 1) * ns[ac], wb * wc),
        ];
        let data = self.layout.data;
        self.data.fill(0.0);
        for &(base, w) in &corners {
            let Some(src) = data.get(base..) else { continue };
            for (dv, v) in self.data.iter_mut().zip(src.iter().step_by(ns[a])) {
                *dv += w * v.to_f32();
            }
        }
        let last = self.n[a] - 2;
        for (x, bx) in b.iter_mut().enumerate() {
            let pa = (f[0] + x as f64) * self.r[a];
            if pa >= 0.0 && pa <= ta {
                let i = (pa as usize).min(last);
                let w = (pa - i as f64) as f32;
                let (d0, d1) = (self.data[i], self.data[i + 1]);
                *bx = self.medium.transmittance_of(d0 + w * (d1 - d0), table);
            }
        }
    }
}

/// The cell of coordinate `x` clamped into `[0, n − 1]` (`n ≥ 2`) and the fraction within it.
#[inline]
fn cell1(n: usize, x: f64) -> (usize, f32) {
    let x = x.clamp(0.0, (n - 1) as f64);
    let i = (x as usize).min(n - 2);
    (i, (x - i as f64) as f32)
}
