//! Step 3's data access: where the voxels are in memory ([`Layout`], [`transpose_yzx`]) and
//! τ sampled along a row of lattice points ([`sample_row`]).

use super::sweep::floor;
use super::tables::Tables;
use lumivol_core::{interp, Voxel};
use rayon::prelude::*;

/// Where the voxels are in memory: the real dimensions and the stride of each real axis (the
/// data as stored, or a copy with y fastest for sweeps whose rows run along y).
#[derive(Debug, Clone, Copy)]
pub(super) struct Layout {
    n: [usize; 3],
    strides: [usize; 3],
}

impl Layout {
    /// x fastest, as a [`Volume`] stores its voxels.
    pub(super) fn xyz(n: [usize; 3]) -> Layout {
        Layout { n, strides: [1, n[0], n[0] * n[1]] }
    }

    /// y fastest, then z, then x ([`transpose_yzx`]).
    pub(super) fn yzx(n: [usize; 3]) -> Layout {
        Layout { n, strides: [n[1] * n[2], 1, n[1]] }
    }
}

/// A copy of x-fastest voxels with y fastest, then z, then x.
pub(super) fn transpose_yzx<T: Copy + Send + Sync + Default>(v: &[T], n: [usize; 3]) -> Vec<T> {
    let [nx, ny, nz] = n;
    let mut out = vec![T::default(); v.len()];
    out.par_chunks_mut(ny * nz).enumerate().for_each(|(x, plane)| {
        for (z, row) in plane.chunks_mut(ny).enumerate() {
            for (y, o) in row.iter_mut().enumerate() {
                if let Some(&val) = v.get(x + nx * (y + ny * z)) {
                    *o = val;
                }
            }
        }
    });
    out
}

/// Samples τ along a row of lattice points whose first sample sits at data position `p0`, the
/// others `step` apart along data axis `axis`: `b = 1 − α_Δ`, `g = 1 + c_E`. Positions are
/// clamped into the data box. The data are interpolated across the row once per data voxel
/// along it (bilinear, constant weights), then along the row per sample (linear): together the
/// trilinear interpolation. Returns true if the whole row is empty (`B = G = 1`).
#[allow(clippy::too_many_arguments)]
pub(super) fn sample_row<T: Voxel>(
    data: &[T],
    layout: &Layout,
    tables: &Tables,
    p0: [f64; 3],
    axis: usize,
    step: f64,
    line: &mut [f32],
    b: &mut [f32],
    g: Option<&mut [f32]>,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { sample_row_avx2(data, layout, tables, p0, axis, step, line, b, g) };
    }
    sample_row_impl(data, layout, tables, p0, axis, step, line, b, g)
}

/// [`sample_row`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn sample_row_avx2<T: Voxel>(
    data: &[T],
    layout: &Layout,
    tables: &Tables,
    p0: [f64; 3],
    axis: usize,
    step: f64,
    line: &mut [f32],
    b: &mut [f32],
    g: Option<&mut [f32]>,
) -> bool {
    sample_row_impl(data, layout, tables, p0, axis, step, line, b, g)
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sample_row_impl<T: Voxel>(
    data: &[T],
    layout: &Layout,
    tables: &Tables,
    p0: [f64; 3],
    axis: usize,
    step: f64,
    line: &mut [f32],
    b: &mut [f32],
    g: Option<&mut [f32]>,
) -> bool {
    let n = layout.n;
    let (o1, o2) = ((axis + 1) % 3, (axis + 2) % 3);
    // The cell of a clamped coordinate and the fraction. For a row along x, steps 1 and 2 are
    // the lerps of `interp::lerp_yzx` split across the row (y and z once per data voxel, then x
    // per sample); rows along y or z rotate the axes.
    let cell = |v: f64, a: usize| {
        let (i, f) = interp::cell_axis(v, n[a]);
        (i, f as f32)
    };
    let w = b.len();
    if w == 0 {
        return true;
    }
    let x0 = p0[axis];
    // Step 1: across the row, the bilinear interpolation of the two constant axes, once per
    // data voxel along it.
    let ((c1, f1), (c2, f2)) = (cell(p0[o1], o1), cell(p0[o2], o2));
    let (s1, s2, sa) = (layout.strides[o1], layout.strides[o2], layout.strides[axis]);
    let first = cell(x0, axis).0;
    let last = cell(x0 + (w - 1) as f64 * step, axis).0 + 1;
    let base = c1 * s1 + c2 * s2;
    let lerp = |a: f32, b: f32, t: f32| a + t * (b - a);
    if sa == 1 {
        let span = base + first..base + last + 1;
        let rows = (
            data.get(span.clone()),
            data.get(span.start + s1..span.end + s1),
            data.get(span.start + s2..span.end + s2),
            data.get(span.start + s1 + s2..span.end + s1 + s2),
        );
        if let (Some(r00), Some(r10), Some(r01), Some(r11)) = rows {
            for ((l, (&v00, &v10)), (&v01, &v11)) in
                line[first..last + 1].iter_mut().zip(r00.iter().zip(r10)).zip(r01.iter().zip(r11))
            {
                *l = lerp(lerp(v00.to_f32(), v10.to_f32(), f1), lerp(v01.to_f32(), v11.to_f32(), f1), f2);
            }
        }
    } else {
        let at = |k: usize| data.get(k).map_or(0.0, |v| v.to_f32());
        for (xi, l) in line.iter_mut().enumerate().take(last + 1).skip(first) {
            let k = base + xi * sa;
            *l = lerp(lerp(at(k), at(k + s1), f1), lerp(at(k + s2), at(k + s1 + s2), f1), f2);
        }
    }
    // Step 2: along the row, the linear interpolation at each sample.
    if step == 1.0 {
        // Full resolution: the cells follow each other and the fraction is constant. Samples
        // before the first cell take the first voxel, those past the last cell the last.
        let c0 = floor(x0);
        let phi = (x0 - c0 as f64) as f32;
        let nx = n[axis] as i64;
        let lo = (-c0).clamp(0, w as i64) as usize;
        let hi = (nx - 1 - c0).clamp(lo as i64, w as i64) as usize;
        b[..lo].fill(line[0]);
        b[hi..].fill(line[n[axis] - 1]);
        if hi > lo {
            let c = (c0 + lo as i64) as usize;
            let (l0, l1) = (&line[c..c + hi - lo], &line[c + 1..c + 1 + hi - lo]);
            for (v, (&a, &bb)) in b[lo..hi].iter_mut().zip(l0.iter().zip(l1)) {
                *v = lerp(a, bb, phi);
            }
        }
    } else {
        for (i, v) in b.iter_mut().enumerate() {
            let (c, f) = cell(x0 + i as f64 * step, axis);
            *v = lerp(line[c], line[c + 1], f);
        }
    }
    // Step 3: the clip. Samples outside the kept region are empty space (B = G = 1); the
    // region is convex, so the row keeps one run of its samples.
    let kept = if tables.clip.is_none() { 0..w } else { tables.clip.kept_run(p0, axis, step, w) };
    let fill = |v: &mut [f32], r: &std::ops::Range<usize>| {
        v[..r.start].fill(1.0);
        v[r.end..].fill(1.0);
    };
    // Step 4: τ, unless the whole kept run maps to empty space (then B = G = 1 exactly, as the
    // table would give, without the look-ups).
    let (lo, hi) = b[kept.clone()]
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    if kept.is_empty() || tables.empty(lo, hi) {
        b.fill(1.0);
        if let Some(g) = g {
            g.fill(1.0);
        }
        return true;
    }
    let trans = tables.trans.as_slice();
    match (g, tables.glow.as_ref()) {
        (Some(g), Some(glow)) => {
            for (v, g) in b[kept.clone()].iter_mut().zip(g[kept.clone()].iter_mut()) {
                let e = tables.index(*v);
                *v = trans.get(e).copied().unwrap_or(1.0);
                *g = glow.get(e).copied().unwrap_or(1.0);
            }
            fill(g, &kept);
        }
        (g, _) => {
            for v in b[kept.clone()].iter_mut() {
                *v = trans.get(tables.index(*v)).copied().unwrap_or(1.0);
            }
            if let Some(g) = g {
                fill(g, &kept);
            }
        }
    }
    fill(b, &kept);
    false
}
