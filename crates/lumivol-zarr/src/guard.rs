//! A guard around the file-system store: every read `zarrs` makes of a store goes through it.
//!
//! It refuses what a hostile store could use to hang the process, exhaust its memory or read
//! files outside the store: a chunk that is a FIFO or a device, a symlink leading out of the
//! store, a byte range beyond the end of its file (a truncated shard, or a shard index that
//! claims gigabytes: `zarrs` would allocate the range before reading it), and compressed data
//! whose header declares more bytes than a chunk of the array can hold (a decompression bomb:
//! zstd's frame content size, gzip's ISIZE, blosc's nbytes). It also counts the chunk files
//! that are absent (read as the fill value) and the bytes read. Metadata files over 16 MiB are
//! not read.

use crate::http::HttpRoot;
use crate::location::Location;
use crate::location::MAX_METADATA_BYTES;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use zarrs::filesystem::FilesystemStore;
use zarrs::storage::byte_range::{ByteRange, ByteRangeIterator};
use zarrs::storage::{Bytes, MaybeBytesIterator, ReadableStorageTraits, StorageError, StoreKey};

/// The outermost compression of a chunk's bytes, whose header the guard checks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// zstd frames.
    Zstd,
    /// gzip members.
    Gzip,
    /// blosc buffers.
    Blosc,
    /// None, or one whose size the guard cannot read.
    Other,
}

/// What the guard reads from.
#[derive(Debug)]
enum Inner {
    Fs(FilesystemStore, PathBuf),
    Http(HttpRoot),
}

/// A read-only store (a folder or an HTTP URL) with the checks above.
#[derive(Debug)]
pub struct GuardedStore {
    inner: Inner,
    compression: Compression,
    max_decoded: u64,
    missing: AtomicU64,
    bytes_read: AtomicU64,
}

impl GuardedStore {
    /// A guard over the store at `root` whose chunks are compressed with `compression` and
    /// decode to at most `max_decoded` bytes each.
    pub fn new(root: &Location, compression: Compression, max_decoded: u64) -> Result<GuardedStore, String> {
        let inner = match root {
            Location::Dir(p) => {
                Inner::Fs(FilesystemStore::new(p).map_err(|e| format!("{}: {e}", p.display()))?, p.clone())
            }
            Location::Http(h) => Inner::Http(h.clone()),
        };
        Ok(GuardedStore {
            inner,
            compression,
            max_decoded,
            missing: AtomicU64::new(0),
            bytes_read: AtomicU64::new(0),
        })
    }

    /// Keys asked for that were absent since the last [`GuardedStore::reset`].
    pub fn missing(&self) -> u64 {
        self.missing.load(Ordering::Relaxed)
    }

    /// Bytes read since the last reset.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read.load(Ordering::Relaxed)
    }

    /// Zeroes the counters (after the metadata reads of opening an array).
    pub fn reset(&self) {
        self.missing.store(0, Ordering::Relaxed);
        self.bytes_read.store(0, Ordering::Relaxed);
    }

    /// The key's file and its size, or `None` when absent; an error for anything but a regular
    /// file inside the store.
    fn file_size(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        let (fs, root) = match &self.inner {
            Inner::Fs(fs, root) => (fs, root),
            Inner::Http(h) => return h.size(key.as_str()).map_err(StorageError::Other),
        };
        let path = fs.key_to_fspath(key);
        match std::fs::symlink_metadata(&path) {
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e.into()),
            Ok(_) => {}
        }
        let real = path.canonicalize()?;
        if !real.starts_with(root) {
            return Err(StorageError::Other(format!(
                "{}: leads outside the store (refused)",
                path.display()
            )));
        }
        let md = std::fs::metadata(&real)?;
        if !md.is_file() {
            return Err(StorageError::Other(format!("{}: not a regular file (refused)", path.display())));
        }
        Ok(Some(md.len()))
    }

    /// Refuses compressed bytes whose header declares more than a chunk can hold.
    fn check_declared_size(&self, key: &StoreKey, b: &[u8]) -> Result<(), StorageError> {
        let declared = match self.compression {
            Compression::Zstd => {
                zstd_content_size(b).map_err(|m| StorageError::Other(format!("{key}: {m}")))?
            }
            Compression::Gzip if b.len() >= 18 && b[..2] == [0x1f, 0x8b] => {
                Some(u32::from_le_bytes([b[b.len() - 4], b[b.len() - 3], b[b.len() - 2], b[b.len() - 1]])
                    as u64)
            }
            // A blosc buffer's header: nbytes at 4..8, cbytes (its own length) at 12..16.
            Compression::Blosc
                if b.len() >= 16 && u32::from_le_bytes([b[12], b[13], b[14], b[15]]) as usize == b.len() =>
            {
                Some(u32::from_le_bytes([b[4], b[5], b[6], b[7]]) as u64)
            }
            _ => None,
        };
        match declared {
            Some(n) if n > self.max_decoded => Err(StorageError::Other(format!(
                "{key}: compressed data declares {n} bytes, more than a chunk's {} (refused)",
                self.max_decoded
            ))),
            _ => Ok(()),
        }
    }
}

/// The content size a zstd frame's header declares (`None` when `b` is no zstd frame); an error
/// for a frame that declares none, which could decompress to any size.
fn zstd_content_size(b: &[u8]) -> Result<Option<u64>, String> {
    if b.len() < 5 || b[..4] != [0x28, 0xb5, 0x2f, 0xfd] {
        return Ok(None);
    }
    let fhd = b[4];
    let single_segment = fhd & 0x20 != 0;
    let fcs_len = match (fhd >> 6, single_segment) {
        (0, false) => {
            return Err("zstd frame without a content size (refused: it could decompress to any size)".into())
        }
        (0, true) => 1,
        (1, _) => 2,
        (2, _) => 4,
        _ => 8,
    };
    let did_len = [0usize, 1, 2, 4][(fhd & 3) as usize];
    let start = 5 + usize::from(!single_segment) + did_len;
    let field = b.get(start..start + fcs_len).ok_or("zstd frame header is truncated")?;
    let mut v = 0u64;
    for (i, &x) in field.iter().enumerate() {
        v |= (x as u64) << (8 * i);
    }
    Ok(Some(if fcs_len == 2 { v + 256 } else { v }))
}

/// Whether `range` lies inside a file of `size` bytes.
fn in_file(range: ByteRange, size: u64) -> bool {
    match range {
        ByteRange::FromStart(off, None) => off <= size,
        ByteRange::FromStart(off, Some(len)) => off.checked_add(len).is_some_and(|end| end <= size),
        ByteRange::Suffix(len) => len <= size,
    }
}

impl ReadableStorageTraits for GuardedStore {
    fn get_partial_many<'a>(
        &'a self,
        key: &StoreKey,
        byte_ranges: ByteRangeIterator<'a>,
    ) -> Result<MaybeBytesIterator<'a>, StorageError> {
        let name = key.as_str().rsplit('/').next().unwrap_or("");
        let metadata = [".zarray", ".zattrs", ".zgroup", "zarr.json"].contains(&name);
        let ranges: Vec<ByteRange> = byte_ranges.collect();
        // A whole file over HTTP: one GET, bounded, instead of a HEAD for its size and a GET.
        if let (Inner::Http(h), [ByteRange::FromStart(0, None)]) = (&self.inner, ranges.as_slice()) {
            let max = if metadata { MAX_METADATA_BYTES } else { crate::http::MAX_BODY_BYTES };
            let Some(b) = h.get(key.as_str(), 0, None, max).map_err(StorageError::Other)? else {
                self.missing.fetch_add(1, Ordering::Relaxed);
                return Ok(None);
            };
            self.bytes_read.fetch_add(b.len() as u64, Ordering::Relaxed);
            self.check_declared_size(key, &b)?;
            return Ok(Some(Box::new(std::iter::once(Ok(Bytes::from(b))))));
        }
        let Some(size) = self.file_size(key)? else {
            self.missing.fetch_add(1, Ordering::Relaxed);
            return Ok(None);
        };
        if metadata && size > MAX_METADATA_BYTES {
            return Err(StorageError::Other(format!(
                "{key}: {size} bytes of metadata, more than the {} MiB a metadata file may have",
                MAX_METADATA_BYTES >> 20
            )));
        }
        if let Some(r) = ranges.iter().find(|r| !in_file(**r, size)) {
            return Err(StorageError::Other(format!(
                "{key}: bytes {r:?} asked for, but the file has {size} (truncated chunk or shard, or a bad shard index)"
            )));
        }
        let parts: Box<dyn Iterator<Item = Result<Bytes, StorageError>> + 'a> = match &self.inner {
            Inner::Fs(fs, _) => match fs.get_partial_many(key, Box::new(ranges.into_iter()))? {
                Some(p) => p,
                None => {
                    self.missing.fetch_add(1, Ordering::Relaxed);
                    return Ok(None);
                }
            },
            // Each range by itself (the size above bounds every one of them).
            Inner::Http(h) => {
                let mut out = Vec::with_capacity(ranges.len());
                for r in ranges {
                    let (off, len) = match r {
                        ByteRange::FromStart(o, n) => (o, n),
                        ByteRange::Suffix(n) => (size - n, Some(n)),
                    };
                    match h
                        .get(key.as_str(), off, len, size.saturating_sub(off))
                        .map_err(StorageError::Other)?
                    {
                        Some(b) => out.push(Ok(Bytes::from(b))),
                        None => {
                            self.missing.fetch_add(1, Ordering::Relaxed);
                            return Ok(None);
                        }
                    }
                }
                Box::new(out.into_iter())
            }
        };
        let key = key.clone();
        let checked = parts.map(move |part| {
            let part: Bytes = part?;
            self.bytes_read.fetch_add(part.len() as u64, Ordering::Relaxed);
            self.check_declared_size(&key, &part)?;
            Ok(part)
        });
        Ok(Some(Box::new(checked)))
    }

    fn size_key(&self, key: &StoreKey) -> Result<Option<u64>, StorageError> {
        self.file_size(key)
    }

    fn supports_get_partial(&self) -> bool {
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zstd_header_sizes() {
        // Single segment, 1-byte content size 100.
        assert_eq!(zstd_content_size(&[0x28, 0xb5, 0x2f, 0xfd, 0x20, 100]).unwrap(), Some(100));
        // 2-byte field: value + 256.
        assert_eq!(zstd_content_size(&[0x28, 0xb5, 0x2f, 0xfd, 0x60, 1, 0]).unwrap(), Some(257));
        // 8-byte field after a window descriptor: 2^40.
        let mut b = vec![0x28, 0xb5, 0x2f, 0xfd, 0xc0, 0x00];
        b.extend_from_slice(&(1u64 << 40).to_le_bytes());
        assert_eq!(zstd_content_size(&b).unwrap(), Some(1 << 40));
        assert!(zstd_content_size(&[0x28, 0xb5, 0x2f, 0xfd, 0x00, 0x00]).is_err());
        assert_eq!(zstd_content_size(b"not zstd").unwrap(), None);
        // The real encoder's header agrees.
        let enc = zstd::bulk::compress(&[7u8; 5000], 3).unwrap();
        assert_eq!(zstd_content_size(&enc).unwrap(), Some(5000));
    }

    #[test]
    fn ranges_outside_the_file_are_refused() {
        assert!(in_file(ByteRange::FromStart(0, Some(10)), 10));
        assert!(!in_file(ByteRange::FromStart(5, Some(10)), 10));
        assert!(!in_file(ByteRange::FromStart(u64::MAX, Some(10)), 10));
        assert!(!in_file(ByteRange::Suffix(11), 10));
    }
}
