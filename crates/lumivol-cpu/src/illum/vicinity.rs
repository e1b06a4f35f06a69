//! Vicinity shading on the CPU (Stewart, IEEE Visualization 2003; TECHNIQUES.md §1).
//!
//! What is computed is specified in [`lumivol_core::illum::vicinity`]: for every voxel `x` and
//! direction `ω_k`, the nearest voxel along `ω_k` on `x`'s digital line whose value exceeds
//! `f(x)` (its occluder, at distance `d_k`), and `V(x) = (1/D)·Σ_k min(d_k/R_v, 1)` (1 for a
//! direction without occluder). [`occluder_steps`] gives the occluders of one direction with
//! the plain monotonic stack of [`sweep_line`], the readable specification (and what tests
//! compare with a brute-force march); [`compute`] gives the vicinity volume, with the two
//! directions of each antipodal pair found in one stack pass ([`sweep_pair`]).
//!
//! ## The sweep (how [`compute`] does a pair of directions)
//! 1. **Lines.** The directions come in antipodal pairs `ω, −ω`, which share their digital
//!    lines ([`DigitalLines`]): the lines of a pair are built once, with the memory offset of
//!    every slice `r` of the dominant axis, `o_p(r)·stride_p + o_q(r)·stride_q + r·stride_r`, so
//!    that voxel `r` of line `(i, j)` is at `i·stride_p + j·stride_q + offset(r)`.
//! 2. **Gather a row.** The lines of one row (fixed `j`) are neighbours along the lateral axis
//!    `p`, the index axis of smaller stride: in every slice the row's voxels are one run along
//!    `p`. The row is copied a slice at a time into a row buffer (one column per line), in the
//!    voxels' own type ([`Key`]: order-reversed when the rescale slope is negative, so that
//!    "exceeds" is always `>`; the type's largest value is the stacks' sentinel). When x is
//!    the dominant axis, `p` would be y; those pairs sweep a copy of the volume with x and y
//!    exchanged (the same digital lines, made once and kept for all such pairs), where `p` is
//!    the fastest axis again, into a sum of their own. Working a slice at a time is what makes
//!    the pass fast: a single line steps by a whole slice (64 KiB in a 256³ volume), so
//!    line-by-line access puts each of its voxels into the same cache set, and for x-dominant
//!    lines each cache line of the data would serve two voxels before it is evicted. Rows run
//!    in parallel.
//! 3. **One stack pass per line.** Each line is swept once toward larger `r`; the stack gives
//!    every voxel its nearest earlier voxel of larger value (its occluder toward smaller `r`)
//!    when it is pushed, and its nearest later one (toward larger `r`) when it is popped.
//! 4. **Irradiance.** `ρ = min(s·ℓ/R_v, 1)` is read from a table indexed by the step count `s`
//!    (`ℓ` the step's world length), 1 for a voxel without occluder; the pair's two `ρ` are
//!    summed per voxel in the row buffer and added to the running sum a slice at a time: one
//!    read-modify-write per voxel and pair.
//! 5. **Normalise.** After all pairs, the exchanged copy's sum is added back (transposed), and
//!    `V = sum/D`.
//!
//! [`occluder_steps`] runs the same frames with [`sweep_line`], without the exchanged copy: for
//! x-dominant directions its rows are gathered a line at a time (`p` = y, each line then runs
//! along x).
//!
//! Each voxel lies on exactly one line of a pair, so the rows write disjoint voxels; each
//! voxel's sums are added in the same order (pair by pair) whatever the thread count, so the
//! result is deterministic. Memory: the sum (4 bytes per voxel), and once an x-dominant pair
//! comes, the exchanged copy and its sum (the voxel size + 4 bytes per voxel), plus a row
//! buffer per thread (6 to 12 bytes per voxel of a row).

pub use lumivol_core::illum::vicinity::{directions, DigitalLines, VicinityParams, DEPENDS};

use glam::{DMat3, DVec3};
use lumivol_core::illum::vicinity::irradiance;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use lumivol_core::{with_voxels, CoreError, Geometry, Result, Volume, Voxel};
use rayon::prelude::*;

/// The vicinity volume of `volume` (Stewart 2003): one value per voxel, `V ∈ [0, 1]`, on the
/// volume's own grid and geometry, valid for every iso-value. Progress is one unit per
/// direction; cancellation is checked between pairs of directions.
pub fn compute(volume: &Volume, params: &VicinityParams, progress: &dyn Progress) -> Result<IllumVolume> {
    params.validate()?;
    check_dims(volume)?;
    let data = with_voxels!(volume.data(), v => compute_typed(v, volume, params, progress))?;
    Ok(IllumVolume { dims: volume.dims(), channels: 1, data, geometry: volume.geometry })
}

/// [`compute`] on the voxels in their own type.
fn compute_typed<T: Key>(
    data: &[T],
    volume: &Volume,
    params: &VicinityParams,
    progress: &dyn Progress,
) -> Result<Vec<f32>> {
    let dirs = directions(params.directions);
    let (dims, geometry) = (volume.dims(), &volume.geometry);
    let invert = volume.rescale.slope < 0.0;
    let mut sum = crate::zeroed_sum::<f32>(volume.voxel_count());
    // The directions with dominant axis x sweep a copy with x and y exchanged (y fastest): the
    // same digital lines, but their rows are then runs along the fastest axis (step 2).
    let swapped_dims = [dims[1], dims[0], dims[2]];
    let swapped_geometry = swap_xy(geometry);
    let mut swapped: Option<(Vec<T>, Vec<f32>)> = None;
    progress.start("vicinity", dirs.len() as u64);
    for pair in dirs.chunks_exact(2) {
        if progress.cancelled() {
            return Err(CoreError::Cancelled);
        }
        // Step 1: the pair's lines and slice offsets, and the irradiance per step count.
        let frame = Frame::new(dims, geometry, pair[0])?;
        let tables = Tables::new(frame.nr, frame.lines.step_length(), params.radius);
        let alt = if frame.lines.axes()[2] == 0 {
            Some(Frame::new(swapped_dims, &swapped_geometry, pair[0])?)
                .filter(|f| f.lines.axes() == [0, 2, 1])
        } else {
            None
        };
        match alt {
            Some(alt) => {
                let (copy, alt_sum) = swapped
                    .get_or_insert_with(|| (transpose_xy(data, dims), crate::zeroed_sum::<f32>(data.len())));
                alt.run_pair(copy, invert, &tables, &Shared::new(alt_sum));
            }
            None => frame.run_pair(data, invert, &tables, &Shared::new(&mut sum)),
        }
        progress.advance(2);
    }
    progress.finish();
    // Step 5: the exchanged directions' sum back, and normalise.
    if let Some((_, alt_sum)) = swapped {
        add_transposed_xy(&alt_sum, swapped_dims, &mut sum);
    }
    let inv = 1.0 / dirs.len() as f32;
    sum.par_iter_mut().for_each(|s| *s = (*s * inv).clamp(0.0, 1.0));
    Ok(sum)
}

/// The geometry of the grid with index axes x and y exchanged: the same world positions.
fn swap_xy(g: &Geometry) -> Geometry {
    Geometry {
        spacing: DVec3::new(g.spacing.y, g.spacing.x, g.spacing.z),
        origin: g.origin,
        direction: DMat3::from_cols(g.direction.y_axis, g.direction.x_axis, g.direction.z_axis),
    }
}

/// Tile edge of the x–y transposes.
const TILE: usize = 32;

/// `data` (dims `d`, x fastest) with x and y exchanged: voxel `(x, y, z)` at `y + d₁·(x + d₀·z)`.
fn transpose_xy<T: Copy + Send + Sync>(data: &[T], d: [usize; 3]) -> Vec<T> {
    let plane = d[0] * d[1];
    let Some(&fill) = data.first() else { return vec![] };
    let mut out = vec![fill; data.len()];
    out.par_chunks_mut(plane.max(1)).zip(data.par_chunks(plane.max(1))).for_each(|(dst, src)| {
        for y0 in (0..d[1]).step_by(TILE) {
            for x0 in (0..d[0]).step_by(TILE) {
                for y in y0..(y0 + TILE).min(d[1]) {
                    for x in x0..(x0 + TILE).min(d[0]) {
                        dst[y + d[1] * x] = src[x + d[0] * y];
                    }
                }
            }
        }
    });
    out
}

/// Adds `alt` (dims `d`, the x–y exchanged grid) into `sum` (the original grid).
fn add_transposed_xy(alt: &[f32], d: [usize; 3], sum: &mut [f32]) {
    let plane = d[0] * d[1];
    sum.par_chunks_mut(plane.max(1)).zip(alt.par_chunks(plane.max(1))).for_each(|(dst, src)| {
        // `src` has x' = original y fastest (d[0] = original ny), `dst` original x fastest.
        for y0 in (0..d[0]).step_by(TILE) {
            for x0 in (0..d[1]).step_by(TILE) {
                for y in y0..(y0 + TILE).min(d[0]) {
                    for x in x0..(x0 + TILE).min(d[1]) {
                        dst[x + d[1] * y] += src[y + d[0] * x];
                    }
                }
            }
        }
    });
}

/// The occluders of one world direction: per voxel (x fastest) the number of line steps from
/// the voxel to the nearest voxel toward `direction` on its digital line whose value exceeds
/// its own (for a negative rescale slope: whose raw value is smaller), or 0 where there is none.
/// The distance is `steps · DigitalLines::step_length()`.
pub fn occluder_steps(volume: &Volume, direction: [f64; 3]) -> Result<Vec<u32>> {
    check_dims(volume)?;
    let frame = Frame::new(volume.dims(), &volume.geometry, direction)?;
    let mut steps = vec![0u32; volume.voxel_count()];
    let out = Shared::new(&mut steps);
    let invert = volume.rescale.slope < 0.0;
    with_voxels!(volume.data(), v => frame.run_single(v, invert, &out));
    Ok(steps)
}

/// Refuses grids whose lines cannot be indexed by the sweep's 32-bit positions.
fn check_dims(volume: &Volume) -> Result<()> {
    let d = volume.dims();
    if d.iter().any(|&n| n > MAX_LINE) {
        return Err(CoreError::InvalidVolume(format!(
            "{}x{}x{}: more than {MAX_LINE} voxels along an axis for the vicinity pass",
            d[0], d[1], d[2]
        )));
    }
    Ok(())
}

/// Longest line the sweeps index (positions are i32, and the tables hold `2·n` entries).
const MAX_LINE: usize = 1 << 24;

/// A voxel type as the sweeps compare it: in its own type, with the order reversed for a volume
/// whose rescale slope is negative (there the inside of an isosurface is the smaller raw value),
/// so that "exceeds" in data values is always `>`. The largest value of the type (∞ for floats,
/// whose data are finite) is the stacks' bottom sentinel: no value exceeds it, and the sweeps
/// never pop it.
pub trait Key: Voxel + PartialOrd {
    /// The largest value: the sentinel.
    const TOP: Self;
    /// An order-reversing bijection of the type: the bitwise complement (integers, `MAX − v` for
    /// unsigned ones), the negation (floats).
    fn rev(self) -> Self;
}

macro_rules! key_int {
    ($($t:ty),*) => {$(
        impl Key for $t {
            const TOP: $t = <$t>::MAX;
            #[inline(always)]
            fn rev(self) -> $t {
                !self
            }
        }
    )*};
}
key_int!(u8, i8, u16, i16, u32, i32);

macro_rules! key_float {
    ($($t:ty),*) => {$(
        impl Key for $t {
            const TOP: $t = <$t>::INFINITY;
            #[inline(always)]
            fn rev(self) -> $t {
                -self
            }
        }
    )*};
}
key_float!(f32, f64);

/// The irradiance per step count for one pair: `rho[s] = ρ(s·ℓ)` for `s < n` (`n` the longest
/// line), and 1 (the open sky) for `n ≤ s < 2n`, where the pair sweep's sentinel, at position
/// `−n`, puts every voxel without occluder; `rho_m1 = rho − 1` (ρ less the open sky) for the
/// pass's corrections.
struct Tables {
    rho: Vec<f32>,
    rho_m1: Vec<f32>,
}

impl Tables {
    fn new(n: usize, ell: f64, radius: f64) -> Tables {
        let rho: Vec<f32> = (0..2 * n.max(1))
            .map(|s| if s < n { irradiance(Some(s as f64 * ell), radius) as f32 } else { 1.0 })
            .collect();
        let rho_m1 = rho.iter().map(|r| r - 1.0).collect();
        Tables { rho, rho_m1 }
    }
}

/// A stack entry of [`sweep_line`]: a key and the line position it was met at.
#[derive(Debug, Clone, Copy)]
pub struct Entry<K> {
    key: K,
    pos: i32,
}

impl<K: Copy> Entry<K> {
    /// An entry of key `key` (to allocate stacks: the sweep sets every entry it reads).
    pub fn new(key: K) -> Entry<K> {
        Entry { key, pos: 0 }
    }
}

/// A stack entry of [`sweep_pair`]: a key, its position, and the position of its nearest
/// earlier voxel of larger key (`npg`).
#[derive(Debug, Clone, Copy)]
pub struct PairEntry<K> {
    key: K,
    pos: i32,
    npg: i32,
}

impl<K: Copy> PairEntry<K> {
    /// An entry of key `key` (to allocate stacks: the sweep sets every entry it reads).
    pub fn new(key: K) -> PairEntry<K> {
        PairEntry { key, pos: 0, npg: 0 }
    }
}

/// A line of a row buffer: `n` voxels at `first + t·stride`, `t = 0 … n−1` in ascending `r`.
pub type Line = (usize, usize, usize);

/// True if the line fits buffers of `len` elements.
fn line_fits((first, n, stride): Line, len: usize) -> bool {
    let last = n.checked_sub(1).and_then(|m| m.checked_mul(stride)).and_then(|e| e.checked_add(first));
    last.is_some_and(|l| l < len) && n <= MAX_LINE
}

/// Step 3 for one direction, the specification: one stack sweep along `line` of `keys`, toward
/// larger `t` (`REV = false`) or smaller (`REV = true`). For each `t` in sweep order,
/// `apply(&mut acc[first + t·stride], s)` gets the number of steps `s` back to the nearest
/// earlier position whose key exceeds the key at `t`, or `s ≥ n` where there is none.
///
/// The stack holds the positions not yet shadowed by a later one of larger or equal key; its
/// keys decrease strictly from bottom to top, so the entries that do not exceed the new key are
/// all on top: pop them, and the top is the occluder; then push the new one. Every position is
/// pushed and popped at most once: amortised O(1) per voxel. The bottom is a sentinel (key
/// `top`, which no key exceeds, at position `−n`, or `2n − 1` for `REV`), never popped: a voxel
/// that reaches it has no occluder.
///
/// `stack` needs `n + 1` entries; a line that does not fit `keys`, `acc` or `stack` (which the
/// callers never pass) is skipped.
pub fn sweep_line<K: Copy + PartialOrd, A, const REV: bool>(
    keys: &[K],
    line: Line,
    top: K,
    stack: &mut [Entry<K>],
    acc: &mut [A],
    mut apply: impl FnMut(&mut A, u32),
) {
    let (first, n, stride) = line;
    if !line_fits(line, keys.len()) || !line_fits(line, acc.len()) || stack.len() <= n {
        return;
    }
    let n = n as i32;
    let mut len = 1usize;
    stack[0] = Entry { key: top, pos: if REV { 2 * n - 1 } else { -n } };
    for k in 0..n {
        let t = if REV { n - 1 - k } else { k };
        let at = first + t as usize * stride;
        let v = keys[at];
        // Pop the entries the new voxel shadows (keys not exceeding its own); the sentinel
        // stops the loop.
        while len > 1 && stack[len - 1].key <= v {
            len -= 1;
        }
        // The top is the nearest earlier voxel of larger key.
        let s = (t - stack[len - 1].pos).unsigned_abs();
        apply(&mut acc[at], s);
        stack[len] = Entry { key: v, pos: t };
        len += 1;
    }
}

/// Step 3 for a pair of directions: one stack pass along `line` of `keys`, toward larger `t`,
/// that writes into `acc[first + t·stride]` the irradiance of both directions,
/// `rho[s₋] + rho[s₊]`, with `s₋` the steps to the nearest voxel of larger key at smaller `t`
/// and `s₊` at larger `t`. The tables hold `2m` entries for lines of up to `m` voxels, the
/// second half the open sky's irradiance (1): the sentinel sits at position `−m`, so a voxel
/// without occluder on a side reads an index in `[m, 2m)`.
///
/// The stack is the monotonic stack of [`sweep_line`] with the pop condition made strict
/// (entries of *smaller* key are popped, equal keys stay), which gives both answers at once:
/// - an entry popped by the voxel at `t` has `t` as its nearest later voxel of larger key: the
///   pop adds `rho_m1[t − pos] = rho[t − pos] − sky` (every voxel starts with the open sky,
///   `sky = rho[2m − 1]`, for its later side);
/// - after the pops the top's key is ≥ the new key: the top is the nearest earlier voxel of
///   larger key if its key is larger, and if it is equal, that voxel's own `npg` is, which
///   every entry carries.
///
/// The bottom is a sentinel of key `top`, which no key exceeds, at position `−m` with `npg`
/// `−m`: it stops every pop loop, and a voxel that reaches it (or an equal key resting on it)
/// has no earlier occluder.
///
/// Speed: the top of the stack is always the previous voxel. It is kept in registers, so
/// whether it is popped is a comparison of two neighbouring keys, and the new candidate is
/// either the top or the entry below it, read before the comparison is known; only a voxel
/// that pops two entries or more runs the pop loop. The previous voxel's value is kept
/// pending in a register until its pop (or not) by the current voxel is known, so that the
/// common case stores each voxel once. `mem` needs `n + 2` entries; a line that does not fit
/// `keys`, `acc`, `mem` or the tables (which the callers never pass) is skipped.
pub fn sweep_pair<K: Copy + PartialOrd>(
    keys: &[K],
    line: Line,
    top: K,
    mem: &mut [PairEntry<K>],
    acc: &mut [f32],
    (rho, rho_m1): (&[f32], &[f32]),
) {
    let (first, n, stride) = line;
    let m = rho.len() / 2;
    if !line_fits(line, keys.len()) || !line_fits(line, acc.len()) || mem.len() < n + 2 {
        return;
    }
    if n > m || rho_m1.len() < 2 * m || n < 2 {
        if let (1, Some(a), Some(&sky)) = (n, acc.get_mut(first), rho.get(2 * m - 1)) {
            // A lone voxel: the open sky on either side.
            *a = 2.0 * sky;
        }
        return;
    }
    let (n, m) = (n as i32, m as i32);
    let sentinel = PairEntry { key: top, pos: -m, npg: -m };
    // SAFETY (every unchecked access below): positions `at = first + t·stride` with `t < n` are
    // in `keys` and `acc` (`line_fits`); `mem` holds the sentinel at 0 and at most one entry per
    // voxel swept so far, so every index is < n + 2 ≤ mem.len(); table indices are `t − pos`
    // with `−m ≤ pos < t < n ≤ m`, so in `[1, 2m)`.
    mem[0] = sentinel;
    let mut len = 1usize;
    let mut top = sentinel;
    // The value of the previous voxel, stored once the current voxel has decided its pop.
    let mut pending = 0f32;
    let mut prev_at = first;
    let mut at = first;
    let d1 = rho_m1[1];
    let sky = rho[2 * m as usize - 1];
    for t in 0..n {
        let v = unsafe { *keys.get_unchecked(at) };
        // The previous voxel (the top) is popped if its key is smaller: its later occluder is
        // then this voxel, one step away.
        let pop = top.key < v;
        pending += if pop { d1 } else { 0.0 };
        // For t = 0 this stores into the first voxel, which its own value overwrites below.
        unsafe { *acc.get_unchecked_mut(prev_at) = pending };
        let below = unsafe { *mem.get_unchecked(len - 1) };
        let mut e = if pop { below } else { top };
        if pop && below.key < v {
            // Two pops or more: the memory stack ends with the sentinel, which stops the loop.
            while e.key < v {
                let a = unsafe { acc.get_unchecked_mut(first + e.pos as usize * stride) };
                *a += unsafe { *rho_m1.get_unchecked((t - e.pos) as usize) };
                len -= 1;
                e = unsafe { *mem.get_unchecked(len - 1) };
            }
        }
        // Keep the previous voxel unless it was popped (the store is harmless then: slot `len`
        // is above the memory stack).
        unsafe { *mem.get_unchecked_mut(len) = top };
        len += usize::from(!pop);
        // The nearest earlier voxel of larger key: `e`, or, if `e`'s key equals v, e's own.
        let npg = if e.key > v { e.pos } else { e.npg };
        top = PairEntry { key: v, pos: t, npg };
        pending = unsafe { *rho.get_unchecked((t - npg) as usize) } + sky;
        prev_at = at;
        at += stride;
    }
    unsafe { *acc.get_unchecked_mut(prev_at) = pending };
}

/// How a row buffer holds a row: voxel `r` of line `a` at `a·lane + (r − r₀)·slice`.
#[derive(Debug, Clone, Copy)]
struct Layout {
    lane: usize,
    slice: usize,
}

/// One direction's lines with the memory layout of the volume (sweep step 1).
struct Frame {
    lines: DigitalLines,
    /// Slices along the dominant axis, voxels along `p`, lines per row.
    nr: usize,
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
    fn new(dims: [usize; 3], geometry: &Geometry, direction: [f64; 3]) -> Result<Frame> {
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
    fn run_pair<T: Key>(&self, data: &[T], invert: bool, tables: &Tables, out: &Shared<f32>) {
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
    fn run_single<T: Key>(&self, data: &[T], invert: bool, out: &Shared<u32>) {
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

/// A volume of results written by the rows of a direction in parallel.
struct Shared<A> {
    ptr: *mut A,
    len: usize,
}

// SAFETY: during one `Frame::run` each voxel is written by one row only (every voxel lies on
// exactly one line of the direction: `DigitalLines` is a bijection, tested), and the borrow
// `Shared::new` took outlives the run.
unsafe impl<A: Send> Sync for Shared<A> {}

impl<A: Copy> Shared<A> {
    fn new(v: &mut [A]) -> Shared<A> {
        Shared { ptr: v.as_mut_ptr(), len: v.len() }
    }

    /// `f(voxel start + l, run[l])` for every `l`; a run past the end (which cannot occur) is
    /// ignored.
    #[inline(always)]
    fn update(&self, start: usize, run: &[A], f: impl Fn(&mut A, A)) {
        if start.checked_add(run.len()).is_none_or(|end| end > self.len) {
            return;
        }
        // SAFETY: `start + run.len() ≤ len` (checked above), and no other thread touches these
        // voxels during the run (see the `Sync` impl).
        let dst = unsafe { std::slice::from_raw_parts_mut(self.ptr.add(start), run.len()) };
        dst.iter_mut().zip(run).for_each(|(d, &v)| f(d, v));
    }

    /// `f(voxel base + off[l], run[l])` for every `l`; voxels outside (which cannot occur) are
    /// skipped.
    #[inline(always)]
    fn update_at(&self, base: i64, off: &[i64], run: &[A], f: impl Fn(&mut A, A)) {
        for (&o, &v) in off.iter().zip(run) {
            if let Some(i) = usize::try_from(base + o).ok().filter(|&i| i < self.len) {
                // SAFETY: in bounds, and not shared (see the `Sync` impl).
                f(unsafe { &mut *self.ptr.add(i) }, v);
            }
        }
    }
}
