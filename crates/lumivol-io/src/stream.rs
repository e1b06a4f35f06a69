//! Voxels decoded from byte streams a chunk at a time ([`Voxels`]): a data file or a gzip/zlib
//! stream goes straight into the final voxel buffer, so no byte copy of the whole data is held
//! beside it, and reservations are capped by what the input can hold rather than by what the
//! header claims ([`inflate_into`] for compressed data).

use crate::util::bad;
use crate::{IoError, Result};
use lumivol_core::{ScalarType, Voxel, VoxelData};
use std::io::{ErrorKind, Read};

/// The largest ratio of inflated to compressed size deflate can reach (a 258-byte match coded
/// in 2 bits: 1032:1), used to cap the reservation for compressed data.
pub(crate) const MAX_INFLATE_RATIO: u64 = 1032;

/// Bytes read from a stream at a time.
const CHUNK: usize = 64 << 10;

/// Voxels of one type collected from one or more streams, for a volume of `count` voxels.
pub(crate) struct Voxels {
    format: &'static str,
    data: VoxelData,
    count: usize,
    le: bool,
    buf: Vec<u8>,
}

impl Voxels {
    /// An empty buffer for `count` voxels of `ty` (byte order `le`), reserving room for at most
    /// `reserve` of them up front: the caller caps it by what its input can hold.
    pub(crate) fn new(
        format: &'static str,
        ty: ScalarType,
        count: usize,
        reserve: usize,
        le: bool,
    ) -> Voxels {
        let n = count.min(reserve);
        let data = match ty {
            ScalarType::U8 => VoxelData::U8(Vec::with_capacity(n).into()),
            ScalarType::I8 => VoxelData::I8(Vec::with_capacity(n).into()),
            ScalarType::U16 => VoxelData::U16(Vec::with_capacity(n).into()),
            ScalarType::I16 => VoxelData::I16(Vec::with_capacity(n).into()),
            ScalarType::U32 => VoxelData::U32(Vec::with_capacity(n).into()),
            ScalarType::I32 => VoxelData::I32(Vec::with_capacity(n).into()),
            ScalarType::F32 => VoxelData::F32(Vec::with_capacity(n).into()),
            ScalarType::F64 => VoxelData::F64(Vec::with_capacity(n).into()),
        };
        Voxels { format, data, count, le, buf: Vec::new() }
    }

    /// Bytes per voxel.
    pub(crate) fn scalar_size(&self) -> usize {
        self.data.scalar_type().size()
    }

    /// Voxels read so far.
    pub(crate) fn len(&self) -> usize {
        self.data.len()
    }

    /// Reads up to `n` more voxels from `r` (never past `count` in all) and returns how many it
    /// got: fewer than `n` when the stream ends first. A trailing partial voxel is dropped.
    pub(crate) fn read(&mut self, r: &mut dyn Read, n: usize) -> std::io::Result<usize> {
        let size = self.data.scalar_type().size();
        let n = n.min(self.count - self.len());
        let before = self.len();
        if self.buf.len() < CHUNK {
            self.buf.resize(CHUNK, 0);
        }
        let mut left = n;
        while left > 0 {
            let want = (left * size).min(CHUNK / size * size);
            let got = fill(r, &mut self.buf[..want])?;
            let whole = got / size;
            append(&mut self.data, &self.buf[..whole * size], self.le);
            left -= whole;
            if got < want {
                break;
            }
        }
        Ok(self.len() - before)
    }

    /// The voxels, or [`IoError::Truncated`] if fewer than `count` were read.
    pub(crate) fn finish(self) -> Result<VoxelData> {
        let size = self.data.scalar_type().size() as u64;
        if self.len() < self.count {
            return Err(IoError::Truncated {
                format: self.format,
                expected: self.count as u64 * size,
                found: self.len() as u64 * size,
            });
        }
        Ok(self.data)
    }
}

/// Reads into `buf` until it is full or the stream ends; returns the bytes read.
fn fill(r: &mut dyn Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match r.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// Appends the voxels in `bytes` (a whole number of them) to `data`.
fn append(data: &mut VoxelData, bytes: &[u8], le: bool) {
    fn typed<T: Voxel>(v: &mut Vec<T>, bytes: &[u8], le: bool) {
        v.extend(bytes.chunks_exact(std::mem::size_of::<T>()).map(|c| T::from_bytes(c, le)));
    }
    match data {
        // A reader's buffer is always owned: `make_owned` copies nothing here.
        VoxelData::U8(v) => v.make_owned().extend_from_slice(bytes),
        VoxelData::I8(v) => v.make_owned().extend(bytes.iter().map(|&b| b as i8)),
        VoxelData::U16(v) => typed(v.make_owned(), bytes, le),
        VoxelData::I16(v) => typed(v.make_owned(), bytes, le),
        VoxelData::U32(v) => typed(v.make_owned(), bytes, le),
        VoxelData::I32(v) => typed(v.make_owned(), bytes, le),
        VoxelData::F32(v) => typed(v.make_owned(), bytes, le),
        VoxelData::F64(v) => typed(v.make_owned(), bytes, le),
    }
}

/// How many voxels of `ty` a compressed stream of `compressed` bytes can inflate to, at most:
/// the reservation [`Voxels::new`] gets for it.
pub(crate) fn inflate_reserve(compressed: usize, ty: ScalarType) -> usize {
    let bytes = (compressed as u64).saturating_mul(MAX_INFLATE_RATIO).saturating_add(1024);
    usize::try_from(bytes / ty.size() as u64).unwrap_or(usize::MAX)
}

/// Inflates a gzip (`zlib == false`; concatenated members, e.g. BGZF, read as one stream) or
/// zlib stream straight into `out`: the first `skip` inflated bytes are dropped, then `n` voxels
/// are read, and the stream must end there with a valid checksum. A stream that holds more than
/// that is a format error (the header does not describe it); one that ends early leaves `out`
/// short, for [`Voxels::finish`]'s [`IoError::Truncated`]; a corrupt one is a format error.
pub(crate) fn inflate_into(out: &mut Voxels, bytes: &[u8], zlib: bool, skip: u64, n: usize) -> Result<()> {
    use flate2::read::{MultiGzDecoder, ZlibDecoder};
    let (format, what) = (out.format, if zlib { "zlib" } else { "gzip" });
    let corrupt = |e: std::io::Error| bad(format, format!("{what} data is corrupt: {e}"));
    let mut dec: Box<dyn Read + '_> =
        if zlib { Box::new(ZlibDecoder::new(bytes)) } else { Box::new(MultiGzDecoder::new(bytes)) };
    let short = |e: &std::io::Error| e.kind() == ErrorKind::UnexpectedEof;
    match std::io::copy(&mut dec.by_ref().take(skip), &mut std::io::sink()) {
        Ok(s) if s == skip => {}
        Ok(_) => return Ok(()),
        Err(e) if short(&e) => return Ok(()),
        Err(e) => return Err(corrupt(e)),
    }
    match out.read(&mut dec, n) {
        Ok(got) if got == n => {}
        Ok(_) => return Ok(()),
        Err(e) if short(&e) => return Ok(()),
        Err(e) => return Err(corrupt(e)),
    }
    // One byte more: the end of the stream (its checksum checked), or data the header does not
    // account for.
    let size = out.data.scalar_type().size() as u64;
    match dec.read(&mut [0u8; 1]) {
        Ok(0) => Ok(()),
        Ok(_) => Err(bad(
            format,
            format!(
                "{what} stream holds more than the {} bytes the header describes",
                skip.saturating_add(n as u64 * size)
            ),
        )),
        Err(e) if short(&e) => {
            Err(bad(format, format!("{what} stream ends before its checksum: the file is cut")))
        }
        Err(e) => Err(corrupt(e)),
    }
}
