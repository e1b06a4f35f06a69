//! The running sum of the directions done, written by the chunks of a sweep in parallel at
//! disjoint voxels ([`SharedSum`]).

/// The running sum, written by several threads at disjoint voxels.
pub(super) struct SharedSum {
    ptr: *mut f32,
    len: usize,
}

// SAFETY: the methods below are only called with voxels that no other thread touches during
// the same `Sweep::run` (each voxel belongs to exactly one slice and each slice to one chunk),
// and the borrow `SharedSum::new` took outlives the run.
unsafe impl Sync for SharedSum {}

impl SharedSum {
    pub(super) fn new(sum: &mut [f32]) -> SharedSum {
        SharedSum { ptr: sum.as_mut_ptr(), len: sum.len() }
    }

    /// Adds `v[x]` to voxel `start + x·stride` for every `x`; voxels past the end are ignored
    /// (they cannot occur).
    #[inline]
    pub(super) fn add_row(&self, start: usize, stride: usize, v: &[f32]) {
        let end = v.len().checked_sub(1).map(|l| start + l * stride);
        if end.is_none_or(|e| e >= self.len) {
            return;
        }
        if stride == 1 {
            // SAFETY: `start + v.len() − 1 < len` (checked above), and no other thread touches
            // these voxels (see the `Sync` impl).
            let row = unsafe { std::slice::from_raw_parts_mut(self.ptr.add(start), v.len()) };
            for (o, &x) in row.iter_mut().zip(v) {
                *o += x;
            }
        } else {
            for (k, &x) in v.iter().enumerate() {
                // SAFETY: in bounds (the last index was checked above), not shared.
                unsafe { *self.ptr.add(start + k * stride) += x }
            }
        }
    }
}

impl SharedSum {
    /// Adds `v` in runs of `run` consecutive voxels, run `r` starting at `start + r·stride`;
    /// nothing if the last voxel is past the end (it cannot be).
    #[inline]
    pub(super) fn add_runs(&self, start: usize, stride: usize, run: usize, v: &[f32]) {
        if run == 0 || v.is_empty() {
            return;
        }
        let runs = v.len() / run;
        if start + (runs - 1) * stride + run > self.len {
            return;
        }
        for (r, chunk) in v.chunks_exact(run).enumerate() {
            // SAFETY: in bounds (the last run was checked above); no other thread touches these
            // voxels (see the `Sync` impl).
            let row = unsafe { std::slice::from_raw_parts_mut(self.ptr.add(start + r * stride), run) };
            for (o, &x) in row.iter_mut().zip(chunk) {
                *o += x;
            }
        }
    }
}
