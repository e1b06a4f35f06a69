//! Step 3, the monotonic stack sweeps along one line: [`sweep_line`] for one direction (the
//! specification) and [`sweep_pair`] for both directions of an antipodal pair at once.

use super::MAX_LINE;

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
