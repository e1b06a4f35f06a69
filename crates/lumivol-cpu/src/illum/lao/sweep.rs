//! One direction's sweep ([`Sweep`]): the frame and lattice (module docs, steps 1–2), the
//! transmittance and sum planes (steps 3–4) and the way back to the LAO grid (step 5).

use super::chunk::ChunkState;
use super::kernels::{taps, trilerp_row, window_sums};
use super::sample::{sample_row, Layout};
use super::shared_sum::SharedSum;
use super::tables::{Grids, Tables};
use super::MAX_SCRATCH_BYTES;
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::{CoreError, Result, Voxel};
use rayon::prelude::*;

/// `⌊x⌋` for finite `x` of moderate size, without a libm call.
#[inline(always)]
pub(super) fn floor(x: f64) -> i64 {
    let i = x as i64;
    i - ((i as f64) > x) as i64
}

/// Most slices whose sum planes are computed together.
const GROUP: usize = 8;

/// One direction's sweep: the frame, the lattice and the window sizes (module docs, steps 1–2).
#[derive(Debug, Clone)]
pub(super) struct Sweep {
    pub(super) grids: Grids,
    /// Real LAO axes of the row axis x', the other axis y', the plane axis z'.
    pub(super) axes: [usize; 3],
    /// z' runs against the real axis.
    pub(super) flip: bool,
    /// LAO voxels along x', y', z'.
    pub(super) gp: [usize; 3],
    /// The lattice step ũ along a line, in the (x', y', z') frame, `ũ_z ∈ (0, 1]`.
    pub(super) u: [f64; 3],
    /// Lattice steps per sample.
    pub(super) q: usize,
    /// M.
    pub(super) m: usize,
    /// Lattice steps from a point to its first sample.
    pub(super) c_off: f64,
    /// `q·(M − 1)`: the planes a window spans beyond its own.
    pub(super) span: i64,
    /// Window of a sum plane: `gp[0] + 5` by `gp[1] + 5`.
    pub(super) wi: usize,
    pub(super) hi: usize,
    /// Window of a transmittance plane.
    pub(super) wa: usize,
    pub(super) ha: usize,
    /// Slices per group.
    pub(super) group: usize,
    /// Transmittance planes kept in the ring.
    pub(super) ring: usize,
}

impl Sweep {
    pub(super) fn new(grids: &Grids, params: &LaoParams, dir: [f64; 3]) -> Result<Sweep> {
        let v = grids.data_step(dir);
        let delta = params.spacing();
        let u = [0, 1, 2].map(|a| v[a] / grids.r[a] * delta);
        // Step 1: the plane axis is the largest component (ties to z, then y).
        let c = if u[2].abs() >= u[0].abs() && u[2].abs() >= u[1].abs() {
            2
        } else if u[1].abs() >= u[0].abs() {
            1
        } else {
            0
        };
        let (a0, a1) = match c {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let uz = u[c].abs();
        if !(uz.is_finite() && uz > 0.0) {
            return Err(CoreError::InvalidParameter(format!("LAO direction {dir:?} has no extent")));
        }
        let q = if uz <= 1.0 { 1 } else { uz.ceil() as usize };
        let ut = [u[a0] / q as f64, u[a1] / q as f64, uz / q as f64];
        let m = params.samples;
        let span = (q * (m - 1)) as i64;
        let gp = [grids.g[a0], grids.g[a1], grids.g[c]];
        let (wi, hi) = (gp[0] + 5, gp[1] + 5);
        let spread = |x: f64| (span as f64 * x.abs()).ceil() as usize + 1;
        // Group only slices whose planes share transmittance planes (within one span).
        let group = (1 + (span as f64 * ut[2]).floor() as usize).clamp(1, GROUP);
        let range = ((group - 1) as f64 / ut[2]).ceil() as usize + 2 + span as usize;
        Ok(Sweep {
            grids: *grids,
            axes: [a0, a1, c],
            flip: u[c] < 0.0,
            gp,
            u: ut,
            q,
            m,
            c_off: q as f64 * (params.offset / delta + 0.5),
            span,
            wi,
            hi,
            wa: wi + spread(ut[0]),
            ha: hi + spread(ut[1]),
            group,
            ring: range + 2,
        })
    }

    /// Sum planes a group keeps.
    pub(super) fn sum_slots(&self) -> usize {
        2 * self.group
    }

    /// Scratch bytes of all chunks.
    pub(super) fn scratch_bytes(&self, glow: bool) -> usize {
        let per = self.ring * self.wa * self.ha * if glow { 2 } else { 1 }
            + self.sum_slots() * self.wi * self.hi
            + 2 * self.m
            + self.wa
            + self.grids.n.iter().copied().max().unwrap_or(0)
            + if self.axes[0] != 0 { self.group * self.gp[0] * self.gp[1] } else { 0 };
        per.saturating_mul(4).saturating_mul(self.chunks())
    }

    pub(super) fn check_scratch(&self, glow: bool) -> Result<()> {
        let b = self.scratch_bytes(glow);
        if b > MAX_SCRATCH_BYTES {
            return Err(CoreError::InvalidParameter(format!(
                "LAO would need {} MiB of scratch per direction: use fewer samples or a lower resolution",
                b >> 20
            )));
        }
        Ok(())
    }

    /// Chunks of slices run in parallel: one per thread, at least 8 slices each.
    fn chunks(&self) -> usize {
        rayon::current_num_threads().min(self.gp[2] / 8).max(1)
    }

    /// Origin `(i, j)` of sum plane `t`'s window.
    #[inline]
    fn origin_i(&self, t: i64) -> (i64, i64) {
        let t = t as f64;
        (floor(-t * self.u[0]) - 2, floor(-t * self.u[1]) - 2)
    }

    /// Origin of transmittance plane `t`'s window: it covers the windows of the sum planes
    /// `t − span ..= t` that read it.
    #[inline]
    fn origin_a(&self, t: i64) -> (i64, i64) {
        let (a, b) = (self.origin_i(t), self.origin_i(t - self.span));
        (a.0.min(b.0), a.1.min(b.1))
    }

    /// The data position of lattice position `(x', y', z')` (frame coordinates).
    #[inline]
    fn data_pos(&self, p: [f64; 3]) -> [f64; 3] {
        let mut real = [0f64; 3];
        real[self.axes[0]] = p[0];
        real[self.axes[1]] = p[1];
        real[self.axes[2]] = if self.flip { (self.gp[2] - 1) as f64 - p[2] } else { p[2] };
        [0, 1, 2].map(|a| real[a] * self.grids.r[a])
    }

    /// Line parameter `t* = z/ũ_z` of slice `z`, the plane below it and the fraction.
    #[inline]
    fn slice_t(&self, z: usize) -> (f64, i64, f32) {
        let ts = z as f64 / self.u[2];
        let t0 = floor(ts);
        (ts, t0, (ts - t0 as f64) as f32)
    }

    /// Runs the sweep over every slice, adding `weight·I_k` into `sum`.
    pub(super) fn run<T: Voxel>(
        &self,
        data: &[T],
        layout: &Layout,
        tables: &Tables,
        weight: f32,
        sum: &SharedSum,
        scratch: &mut Vec<ChunkState>,
    ) {
        let gz = self.gp[2];
        let chunks = self.chunks();
        if scratch.len() < chunks {
            scratch.resize_with(chunks, ChunkState::default);
        }
        scratch[..chunks].par_iter_mut().enumerate().for_each(|(c, st)| {
            let (z0, z1) = (c * gz / chunks, (c + 1) * gz / chunks);
            st.prepare(self, tables.glow.is_some());
            // Slices from the far end of the direction backwards, a group at a time.
            let mut top = z1;
            while top > z0 {
                let bottom = top.saturating_sub(self.group).max(z0);
                let zs: Vec<usize> = (bottom..top).rev().collect();
                self.sum_planes(data, layout, tables, st, &zs);
                for (k, &z) in zs.iter().enumerate() {
                    self.slice(st, z, k, zs.len(), weight, sum);
                }
                self.flush_group(st, &zs, sum);
                top = bottom;
            }
        });
    }

    /// Step 5 for slice `z` (frame coordinates), the `k`-th of its group: the trilinear
    /// interpolation of the sums of the planes `t0` and `t0 + 1` around each voxel, added into
    /// the running sum (rows along a real axis other than x go to the group buffer first).
    fn slice(&self, st: &mut ChunkState, z: usize, k: usize, n: usize, weight: f32, sum: &SharedSum) {
        let (ts, t0, ft) = self.slice_t(z);
        let slot = |t: i64| st.sum_tags.iter().position(|&x| x == t);
        let (Some(s0), Some(s1)) = (slot(t0), slot(t0 + 1)) else { return };
        // The voxel's line through the lattice: constant fractions over the slice. The weights
        // are computed once per slice and scaled by the direction's weight, so the row kernel
        // takes weights rather than `interp`'s fractions; their products keep this order (no
        // WGSL mirrors the sweep, but another order would change its LAO volumes' last bits).
        let (xi, yi) = (-ts * self.u[0], -ts * self.u[1]);
        let (bi, bj) = (floor(xi), floor(yi));
        let (fx, fy) = ((xi - bi as f64) as f32, (yi - bj as f64) as f32);
        let w = [
            (1.0 - ft) * (1.0 - fy) * (1.0 - fx),
            (1.0 - ft) * (1.0 - fy) * fx,
            (1.0 - ft) * fy * (1.0 - fx),
            (1.0 - ft) * fy * fx,
            ft * (1.0 - fy) * (1.0 - fx),
            ft * (1.0 - fy) * fx,
            ft * fy * (1.0 - fx),
            ft * fy * fx,
        ]
        .map(|x| x * weight);
        let g = self.grids.g;
        let strides = [1, g[0], g[0] * g[1]];
        let [a0, a1, c] = self.axes;
        let zr = if self.flip { self.gp[2] - 1 - z } else { z };
        let plane = self.wi * self.hi;
        let ChunkState { sums, row, group_buf, .. } = st;
        let (p0, p1) = (&sums[s0 * plane..(s0 + 1) * plane], &sums[s1 * plane..(s1 + 1) * plane]);
        let (o0, o1) = (self.origin_i(t0), self.origin_i(t0 + 1));
        let (wi, gx, gy) = (self.wi, self.gp[0], self.gp[1]);
        let row = &mut row[..gx];
        for y in 0..gy {
            let j = y as i64 + bj;
            let r0 = ((j - o0.1) as usize * wi) + (bi - o0.0) as usize;
            let r1 = ((j - o1.1) as usize * wi) + (bi - o1.0) as usize;
            let ((a, a1_), (b, b1)) = (taps(p0, r0, gx), taps(p0, r0 + wi, gx));
            let ((cc, c1), (d, d1)) = (taps(p1, r1, gx), taps(p1, r1 + wi, gx));
            trilerp_row(row, [a, a1_, b, b1, cc, c1, d, d1], w);
            if strides[a0] == 1 {
                sum.add_row(y * strides[a1] + zr * strides[c], 1, row);
            } else {
                // Interleaved: voxel x's values of the group's n slices side by side, in the
                // order of their real coordinate (the order they lie in memory).
                let km = if self.flip { k } else { n - 1 - k };
                let dst = &mut group_buf[y * gx * n..(y + 1) * gx * n];
                for (o, &v) in dst.iter_mut().skip(km).step_by(n).zip(row.iter()) {
                    *o = v;
                }
            }
        }
    }

    /// Adds a group's buffered slices into the running sum when the rows run along a strided
    /// axis (plane axis x): for every voxel of the slice plane, the group's slices are
    /// consecutive voxels in memory.
    fn flush_group(&self, st: &mut ChunkState, zs: &[usize], sum: &SharedSum) {
        let [a0, a1, c] = self.axes;
        let g = self.grids.g;
        let strides = [1, g[0], g[0] * g[1]];
        if strides[a0] == 1 || zs.is_empty() {
            return;
        }
        let (gx, gy, n) = (self.gp[0], self.gp[1], zs.len());
        let real = |z: usize| if self.flip { self.gp[2] - 1 - z } else { z };
        // In memory the group starts at its smallest real coordinate.
        let start = zs.iter().map(|&z| real(z)).min().unwrap_or(0);
        for y in 0..gy {
            let buf = &st.group_buf[y * gx * n..(y + 1) * gx * n];
            sum.add_runs(start * strides[c] + y * strides[a1], strides[a0], n, buf);
        }
    }

    /// Step 4 for the slices `zs` of a group: the sum planes `t0`, `t0 + 1` of each (those not
    /// already kept), computed together so that each transmittance row is loaded once for all.
    fn sum_planes<T: Voxel>(
        &self,
        data: &[T],
        layout: &Layout,
        tables: &Tables,
        st: &mut ChunkState,
        zs: &[usize],
    ) {
        let mut need: Vec<i64> =
            zs.iter().flat_map(|&z| [self.slice_t(z).1, self.slice_t(z).1 + 1]).collect();
        need.sort_unstable();
        need.dedup();
        // Slots: keep the planes computed before that are needed again.
        let mut new: Vec<(i64, usize)> = vec![];
        let mut free = (0..self.sum_slots()).filter(|&s| !need.contains(&st.sum_tags[s]));
        for &t in &need {
            if !st.sum_tags.contains(&t) {
                if let Some(s) = free.next() {
                    new.push((t, s));
                }
            }
        }
        if new.is_empty() {
            return;
        }
        // The transmittance planes they read.
        for &(t, _) in &new {
            for m in 0..self.m {
                self.trans_plane(data, layout, tables, st, t + (self.q * m) as i64);
            }
        }
        let (wi, hi, wa) = (self.wi, self.hi, self.wa);
        let plane_a = wa * self.ha;
        let ring = self.ring as i64;
        let inv_m = 1.0 / self.m as f32;
        let origins: Vec<(i64, i64)> = new.iter().map(|&(t, _)| self.origin_i(t)).collect();
        let j_lo = origins.iter().map(|o| o.1).min().unwrap_or(0);
        let j_hi = origins.iter().map(|o| o.1).max().unwrap_or(0) + hi as i64;
        let t_first = new[0].0;
        let oas: Vec<(i64, i64)> =
            (t_first..=new[new.len() - 1].0 + self.span).map(|tau| self.origin_a(tau)).collect();
        let ChunkState { sums, trans, glow, offsets, empty_rows, .. } = st;
        let ha = self.ha;
        let ones = self.m as f32 * inv_m;
        let plane_i = wi * hi;
        let m = self.m;
        offsets.resize(m, 0);
        for j in j_lo..j_hi {
            for (k, &(t, slot)) in new.iter().enumerate() {
                if j < origins[k].1 || j >= origins[k].1 + hi as i64 {
                    continue;
                }
                // Where row j of each transmittance plane t + qm starts, in this plane's columns.
                let mut all_empty = true;
                for (mm, o) in offsets.iter_mut().enumerate() {
                    let tau = t + (self.q * mm) as i64;
                    let oa = oas[(tau - t_first) as usize];
                    let (ring_slot, row) = (tau.rem_euclid(ring) as usize, (j - oa.1) as usize);
                    *o = ring_slot * plane_a + row * wa + (origins[k].0 - oa.0) as usize;
                    all_empty &= empty_rows.get(ring_slot * ha + row).copied().unwrap_or(false);
                }
                let jl = (j - origins[k].1) as usize;
                let out = &mut sums[slot * plane_i + jl * wi..slot * plane_i + (jl + 1) * wi];
                if all_empty {
                    // Every factor is 1: the sum is M·(1/M), as the kernel would compute it.
                    out.fill(ones);
                } else {
                    window_sums(trans, glow.as_deref(), offsets, out, inv_m);
                }
            }
        }
        for &(t, s) in &new {
            st.sum_tags[s] = t;
        }
    }

    /// Step 3: makes sure transmittance plane `t` is in its ring slot.
    fn trans_plane<T: Voxel>(
        &self,
        data: &[T],
        layout: &Layout,
        tables: &Tables,
        st: &mut ChunkState,
        t: i64,
    ) {
        let slot = t.rem_euclid(self.ring as i64) as usize;
        if st.trans_tags[slot] == t {
            return;
        }
        let (wa, ha) = (self.wa, self.ha);
        let oa = self.origin_a(t);
        let tau = t as f64 + self.c_off;
        let plane = wa * ha;
        let a0 = self.axes[0];
        let ChunkState { trans, glow, line, empty_rows, .. } = st;
        let b_plane = &mut trans[slot * plane..(slot + 1) * plane];
        let mut g_plane = glow.as_mut().map(|g| &mut g[slot * plane..(slot + 1) * plane]);
        for jl in 0..ha {
            let j = oa.1 + jl as i64;
            let p0 =
                self.data_pos([oa.0 as f64 + tau * self.u[0], j as f64 + tau * self.u[1], tau * self.u[2]]);
            let b = &mut b_plane[jl * wa..(jl + 1) * wa];
            let g = g_plane.as_mut().map(|g| &mut g[jl * wa..(jl + 1) * wa]);
            let empty = sample_row(data, layout, tables, p0, a0, self.grids.r[a0], line, b, g);
            if let Some(e) = empty_rows.get_mut(slot * ha + jl) {
                *e = empty;
            }
        }
        st.trans_tags[slot] = t;
    }
}
