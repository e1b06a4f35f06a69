//! Voxel storage: owned by the volume, or borrowed from an owner kept alive beside it.
//!
//! A [`VoxelStore<T>`] dereferences to `[T]`, so code that reads voxels does not care which it
//! is. Owned storage is a `Vec<T>`; shared storage points into memory someone else owns (a
//! numpy array, a memory-mapped file) and holds that owner, type-erased, until the last clone
//! of the store is dropped. Front ends use it to render their arrays without copying them.

use std::any::Any;
use std::fmt;
use std::ops::Deref;
use std::sync::Arc;

/// Voxels of type `T`, owned or shared (see the module documentation).
pub struct VoxelStore<T> {
    inner: Inner<T>,
}

enum Inner<T> {
    Owned(Vec<T>),
    Shared {
        ptr: *const T,
        len: usize,
        /// Keeps the memory alive; never read.
        _owner: Arc<dyn Any + Send + Sync>,
    },
}

// SAFETY: a shared store only reads its memory, which `VoxelStore::shared`'s contract keeps
// valid and unwritten while the owner lives; the owner itself is `Send + Sync`. So the store is
// as thread-safe as a `&[T]`.
unsafe impl<T: Send + Sync> Send for VoxelStore<T> {}
// SAFETY: see above.
unsafe impl<T: Send + Sync> Sync for VoxelStore<T> {}

impl<T> VoxelStore<T> {
    /// Voxels the store owns.
    pub fn owned(v: Vec<T>) -> VoxelStore<T> {
        VoxelStore { inner: Inner::Owned(v) }
    }

    /// Voxels borrowed from `owner`: the `len` values at `ptr`.
    ///
    /// # Safety
    /// `ptr` must be non-null, aligned for `T` and point to `len` initialised values of `T`
    /// that stay valid, and are not written, for as long as `owner` lives.
    pub unsafe fn shared(ptr: *const T, len: usize, owner: Arc<dyn Any + Send + Sync>) -> VoxelStore<T> {
        VoxelStore { inner: Inner::Shared { ptr, len, _owner: owner } }
    }

    /// The voxels as a slice (as `Vec::as_slice`).
    pub fn as_slice(&self) -> &[T] {
        self
    }

    /// True if the voxels are borrowed from an owner rather than owned.
    pub fn is_shared(&self) -> bool {
        matches!(self.inner, Inner::Shared { .. })
    }

    /// The voxels as an owned, growable `Vec`, copying them first if they are shared.
    pub fn make_owned(&mut self) -> &mut Vec<T>
    where
        T: Clone,
    {
        if let Inner::Shared { ptr, len, .. } = self.inner {
            // SAFETY: `shared`'s contract: `len` valid values at `ptr` while the owner lives,
            // and it lives until `self.inner` is replaced below.
            let copy = unsafe { std::slice::from_raw_parts(ptr, len) }.to_vec();
            self.inner = Inner::Owned(copy);
        }
        match &mut self.inner {
            Inner::Owned(v) => v,
            Inner::Shared { .. } => unreachable!("made owned above"),
        }
    }
}

impl<T> Deref for VoxelStore<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        match &self.inner {
            Inner::Owned(v) => v,
            // SAFETY: `shared`'s contract, the owner being held by `self`.
            Inner::Shared { ptr, len, .. } => unsafe { std::slice::from_raw_parts(*ptr, *len) },
        }
    }
}

impl<T: Clone> Clone for VoxelStore<T> {
    /// Owned voxels are copied; shared ones share the same owner (no copy).
    fn clone(&self) -> Self {
        match &self.inner {
            Inner::Owned(v) => VoxelStore::owned(v.clone()),
            Inner::Shared { ptr, len, _owner } => {
                VoxelStore { inner: Inner::Shared { ptr: *ptr, len: *len, _owner: _owner.clone() } }
            }
        }
    }
}

impl<T: PartialEq> PartialEq for VoxelStore<T> {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl<T: fmt::Debug> fmt::Debug for VoxelStore<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(&**self, f)
    }
}

impl<T> From<Vec<T>> for VoxelStore<T> {
    fn from(v: Vec<T>) -> Self {
        VoxelStore::owned(v)
    }
}

impl<T> FromIterator<T> for VoxelStore<T> {
    fn from_iter<I: IntoIterator<Item = T>>(iter: I) -> Self {
        VoxelStore::owned(iter.into_iter().collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shared_voxels_read_the_owners_memory_and_keep_it_alive() {
        let owner: Arc<Vec<u16>> = Arc::new((0..10).collect());
        let ptr = owner.as_ptr();
        // SAFETY: the Vec in the Arc is never written and lives as long as the store's owner.
        let s = unsafe { VoxelStore::shared(ptr, owner.len(), owner.clone()) };
        assert!(s.is_shared());
        assert_eq!(s.as_ptr(), ptr, "no copy");
        assert_eq!(Arc::strong_count(&owner), 2);
        let c = s.clone();
        assert_eq!(c.as_ptr(), ptr, "a clone shares too");
        drop(s);
        drop(c);
        assert_eq!(Arc::strong_count(&owner), 1, "the last clone lets the owner go");
    }

    #[test]
    fn owned_and_shared_compare_by_value_and_make_owned_copies() {
        let owner: Arc<Vec<f32>> = Arc::new(vec![1.0, 2.0, 3.0]);
        // SAFETY: as above.
        let mut s = unsafe { VoxelStore::shared(owner.as_ptr(), 3, owner.clone()) };
        let o: VoxelStore<f32> = vec![1.0, 2.0, 3.0].into();
        assert_eq!(s, o);
        s.make_owned().push(4.0);
        assert!(!s.is_shared());
        assert_eq!(&s[..], &[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(**owner, vec![1.0, 2.0, 3.0], "the owner's memory is untouched");
        assert_eq!(Arc::strong_count(&owner), 1);
        let collected: VoxelStore<u8> = (0..3u8).collect();
        assert_eq!(format!("{collected:?}"), "[0, 1, 2]");
    }
}
