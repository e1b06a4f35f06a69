//! The result volume of a direction, written by its rows in parallel at disjoint voxels
//! ([`Shared`]).

/// A volume of results written by the rows of a direction in parallel.
pub(super) struct Shared<A> {
    ptr: *mut A,
    len: usize,
}

// SAFETY: during one `Frame::run` each voxel is written by one row only (every voxel lies on
// exactly one line of the direction: `DigitalLines` is a bijection, tested), and the borrow
// `Shared::new` took outlives the run.
unsafe impl<A: Send> Sync for Shared<A> {}

impl<A: Copy> Shared<A> {
    pub(super) fn new(v: &mut [A]) -> Shared<A> {
        Shared { ptr: v.as_mut_ptr(), len: v.len() }
    }

    /// `f(voxel start + l, run[l])` for every `l`; a run past the end (which cannot occur) is
    /// ignored.
    #[inline(always)]
    pub(super) fn update(&self, start: usize, run: &[A], f: impl Fn(&mut A, A)) {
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
    pub(super) fn update_at(&self, base: i64, off: &[i64], run: &[A], f: impl Fn(&mut A, A)) {
        for (&o, &v) in off.iter().zip(run) {
            if let Some(i) = usize::try_from(base + o).ok().filter(|&i| i < self.len) {
                // SAFETY: in bounds, and not shared (see the `Sync` impl).
                f(unsafe { &mut *self.ptr.add(i) }, v);
            }
        }
    }
}
