//! One direction's lines laid over the volume's memory ([`Frame`], sweep step 1) and the
//! row-by-row gather, sweep and scatter (steps 2–4).

use super::key::Key;
use super::shared::Shared;
use super::sweep::{sweep_line, sweep_pair, Entry, Line, PairEntry};
use super::Tables;
use lumivol_core::illum::vicinity::DigitalLines;
use lumivol_core::{Geometry, Result};
use rayon::prelude::*;

/// How a row buffer holds a row: voxel `r` of line `a` at `a·lane + (r − r₀)·slice`.
#[derive(Debug, Clone, Copy)]
struct Layout {
    lane: usize,
    slice: usize,
}

/// One direction's lines with the memory layout of the volume (sweep step 1).
pub(super) struct Frame {
    pub(super) lines: DigitalLines,
    /// Slices along the dominant axis, voxels along `p`, lines per row.
    pub(super) nr: usize,
    np: usize,
    ni: usize,
    /// Slice-major rows (`p` is x) or line-major (`p` is y), and the buffer size.
    layout: Layout,
    size: usize,
    /// Memory offset and `p` offset of every slice `r`.
    off: Vec<i64>,
    op: Vec<i64>,
    /// The slices each `i` and each `j` keep in the box.
    p_spans: Vec<(usize, usize)>,
    q_spans: Vec<(usize, usize)>,
    /// Memory strides of the lateral axes p and q.
    stride: [i64; 2],
}

/// Per-thread buffers: a row's keys and results, and the stacks.
struct Scratch<K, A> {
    keys: Vec<K>,
    acc: Vec<A>,
    stacks: Stacks<K>,
}

/// The stacks of the two sweeps.
struct Stacks<K> {
    stack: Vec<Entry<K>>,
    pair: Vec<PairEntry<K>>,
}

impl Frame {
    pub(super) fn new(dims: [usize; 3], geometry: &Geometry, direction: [f64; 3]) -> Result<Frame> {
        let lines = DigitalLines::new(dims, geometry, direction)?;
        let strides = [1i64, dims[0] as i64, (dims[0] * dims[1]) as i64];
        let [pa, qa, ra] = lines.axes();
        let nr = dims[ra];
        let offsets: Vec<(i64, i64)> = (0..nr).map(|r| lines.offsets(r).unwrap_or((0, 0))).collect();
        let off = offsets
            .iter()
            .enumerate()
            .map(|(r, &(op, oq))| op * strides[pa] + oq * strides[qa] + r as i64 * strides[ra])
            .collect();
        let (i0, j0) = lines.origin();
        let ni = lines.row_len();
        let p_spans = (0..ni).map(|a| lines.p_span(i0 + a as i64)).collect();
        let q_spans = (0..lines.rows()).map(|b| lines.q_span(j0 + b as i64)).collect();
        // Slice-major rows are `ni` wide, rounded up to an odd multiple of 32 so that the
        // slices of one line spread over the cache sets; line-major rows are `nr` long.
        let layout = if strides[pa] == 1 {
            Layout { lane: 1, slice: (ni.div_ceil(32) | 1) * 32 }
        } else {
            Layout { lane: nr.div_ceil(32) * 32 + 8, slice: 1 }
        };
        let size = (ni.max(1) - 1) * layout.lane + (nr.max(1) - 1) * layout.slice + 1;
        Ok(Frame {
            nr,
            np: dims[pa],
            ni,
            layout,
            size,
            off,
            op: offsets.iter().map(|o| o.0).collect(),
            p_spans,
            q_spans,
            stride: [strides[pa], strides[qa]],
            lines,
        })
    }

    /// Row `b`'s slices `[lo, hi)` in the box.
    fn q_span(&self, b: usize) -> (usize, usize) {
        self.q_spans.get(b).copied().unwrap_or((0, 0))
    }

    /// The memory index of voxel `r` of line `a` of row `b` (which must be in the box).
    #[inline(always)]
    fn index(&self, a: usize, b: usize, r: usize) -> i64 {
        let (i0, j0) = self.lines.origin();
        (i0 + a as i64) * self.stride[0] + (j0 + b as i64) * self.stride[1] + self.off[r]
    }

    /// For a slice-major row `b`: for every slice `r` of its span, the lines `[la, lb)` whose
    /// voxel is in the box there (`0 ≤ i + o_p(r) < n_p`), the buffer position of line `la`'s
    /// voxel, and its memory index (line `a` at `+ (a − la)`: `p` is x), as
    /// `f(lb − la, buffer, index)`.
    #[inline(always)]
    fn slice_runs(&self, b: usize, mut f: impl FnMut(usize, usize, usize)) {
        let (qlo, qhi) = self.q_span(b);
        let i0 = self.lines.origin().0;
        for r in qlo..qhi {
            let p0 = i0 + self.op[r];
            let la = (-p0).clamp(0, self.ni as i64) as usize;
            let lb = (self.np as i64 - p0).clamp(0, self.ni as i64) as usize;
            let index = self.index(la, b, r);
            if la < lb && index >= 0 {
                f(lb - la, la * self.layout.lane + (r - qlo) * self.layout.slice, index as usize);
            }
        }
    }

    /// Row `b`'s lines that meet the box, as `(a, line in the row buffer, lo)`: the line's
    /// voxels `r ∈ [lo, lo + n)`.
    #[inline(always)]
    fn row_lines(&self, b: usize) -> impl Iterator<Item = (usize, Line, usize)> + '_ {
        let (qlo, qhi) = self.q_span(b);
        self.p_spans.iter().enumerate().filter_map(move |(a, &(plo, phi))| {
            let (lo, hi) = (plo.max(qlo), phi.min(qhi));
            (lo < hi).then(|| {
                (a, (a * self.layout.lane + (lo - qlo) * self.layout.slice, hi - lo, self.layout.slice), lo)
            })
        })
    }

    /// Steps 2–4 for every row, rows in parallel: gathers the row's keys, runs `sweep` on each
    /// of its lines, and hands the results to `store(index, run)`: voxel `index + l` gets
    /// `run[l]` (slice-major rows, a slice at a time), or to `store_line` (line-major rows,
    /// a line at a time: voxel `r` of the line at `base + off[r]`).
    fn run<T: Key, A: Copy + Send + Sync>(
        &self,
        data: &[T],
        invert: bool,
        zero: A,
        sweep: impl Fn(&[T], Line, &mut Stacks<T>, &mut [A]) + Sync,
        out: &Shared<A>,
        combine: impl Fn(&mut A, A) + Sync,
    ) {
        let init = || Scratch {
            keys: vec![T::TOP; self.size],
            acc: vec![zero; self.size],
            stacks: Stacks {
                stack: vec![Entry::new(T::TOP); self.nr + 2],
                pair: vec![PairEntry::new(T::TOP); self.nr + 2],
            },
        };
        let slice_major = self.layout.lane == 1;
        (0..self.lines.rows()).into_par_iter().for_each_init(init, |sc, b| {
            let (qlo, qhi) = self.q_span(b);
            if qlo >= qhi {
                return;
            }
            // Step 2: gather the row.
            if slice_major {
                self.slice_runs(b, |n, pos, index| {
                    if let (Some(dst), Some(src)) =
                        (sc.keys.get_mut(pos..pos + n), data.get(index..index + n))
                    {
                        to_keys(src, invert, dst);
                    }
                });
            } else {
                for (a, line, lo) in self.row_lines(b) {
                    let base = self.index(a, b, lo) - self.off[lo];
                    gather_line(data, base, &self.off[lo..lo + line.1], invert, &mut sc.keys[line.0..]);
                }
            }
            // Steps 3–4 on every line of the row.
            for (_, line, _) in self.row_lines(b) {
                sweep(&sc.keys, line, &mut sc.stacks, &mut sc.acc);
            }
            // Scatter the results.
            if slice_major {
                self.slice_runs(b, |n, pos, index| {
                    if let Some(run) = sc.acc.get(pos..pos + n) {
                        out.update(index, run, &combine);
                    }
                });
            } else {
                for (a, line, lo) in self.row_lines(b) {
                    let base = self.index(a, b, lo) - self.off[lo];
                    if let Some(run) = sc.acc.get(line.0..line.0 + line.1) {
                        out.update_at(base, &self.off[lo..lo + line.1], run, &combine);
                    }
                }
            }
        });
    }

    /// Sweep steps 2–4 for both directions of the pair: adds `ρ_ω + ρ_{−ω}` into `out`.
    pub(super) fn run_pair<T: Key>(&self, data: &[T], invert: bool, tables: &Tables, out: &Shared<f32>) {
        self.run(
            data,
            invert,
            0f32,
            |keys, line, st, acc| {
                sweep_pair(keys, line, T::TOP, &mut st.pair, acc, (&tables.rho, &tables.rho_m1))
            },
            out,
            |o, v| *o += v,
        );
    }

    /// The occluder steps of the frame's own direction, 0 where there is none. Its occluders
    /// lie at larger `r` when the direction is ascending: the sweep that finds them runs toward
    /// smaller `r`.
    pub(super) fn run_single<T: Key>(&self, data: &[T], invert: bool, out: &Shared<u32>) {
        let ascending = self.lines.ascending();
        self.run(
            data,
            invert,
            0u32,
            |keys, line, st, acc| {
                let steps = |a: &mut u32, s: u32| *a = if (s as usize) < line.1 { s } else { 0 };
                if ascending {
                    sweep_line::<_, _, true>(keys, line, T::TOP, &mut st.stack, acc, steps);
                } else {
                    sweep_line::<_, _, false>(keys, line, T::TOP, &mut st.stack, acc, steps);
                }
            },
            out,
            |o, v| *o = v,
        );
    }
}

/// `src` into `dst` (as many as both hold), order-reversed for an inverted volume.
#[inline(always)]
fn to_keys<T: Key>(src: &[T], invert: bool, dst: &mut [T]) {
    if invert {
        dst.iter_mut().zip(src).for_each(|(d, s)| *d = s.rev());
    } else {
        let n = src.len().min(dst.len());
        dst[..n].copy_from_slice(&src[..n]);
    }
}

/// The keys of the voxels at `base + off[t]` into `dst[t]`; voxels outside `data` (which cannot
/// occur) are skipped.
#[inline(always)]
fn gather_line<T: Key>(data: &[T], base: i64, off: &[i64], invert: bool, dst: &mut [T]) {
    for (d, &o) in dst.iter_mut().zip(off) {
        if let Some(&s) = usize::try_from(base + o).ok().and_then(|i| data.get(i)) {
            *d = if invert { s.rev() } else { s };
        }
    }
}
