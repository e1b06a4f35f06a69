//! Helpers shared by the readers: bounded gzip/zlib inflation, voxel decoding with truncation
//! errors, header-field parsing.

use crate::{IoError, Result};
use flate2::read::{GzDecoder, ZlibDecoder};
use lumivol_core::{ScalarType, VoxelData};
use std::io::Read;

/// True if `bytes` start with the gzip magic number.
pub(crate) fn is_gzip(bytes: &[u8]) -> bool {
    bytes.len() >= 2 && bytes[0] == 0x1f && bytes[1] == 0x8b
}

/// Inflates a gzip stream, reading at most `max` bytes (so a hostile file cannot make us
/// allocate without bound). `format` names the reader for errors.
pub(crate) fn gunzip(bytes: &[u8], max: u64, format: &'static str) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    GzDecoder::new(bytes)
        .take(max)
        .read_to_end(&mut out)
        .map_err(|e| IoError::Format { format, msg: format!("gzip data is corrupt: {e}") })?;
    Ok(out)
}

/// Inflates a zlib stream, at most `max` bytes.
pub(crate) fn inflate_zlib(bytes: &[u8], max: u64, format: &'static str) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    ZlibDecoder::new(bytes)
        .take(max)
        .read_to_end(&mut out)
        .map_err(|e| IoError::Format { format, msg: format!("zlib data is corrupt: {e}") })?;
    Ok(out)
}

/// Decodes `count` voxels of `ty` from `bytes`, or a [`IoError::Truncated`] naming `format`.
pub(crate) fn decode_voxels(
    format: &'static str,
    ty: ScalarType,
    bytes: &[u8],
    count: usize,
    little_endian: bool,
) -> Result<VoxelData> {
    let expected = (count as u64) * ty.size() as u64;
    VoxelData::from_bytes(ty, bytes, count, little_endian).ok_or(IoError::Truncated {
        format,
        expected,
        found: bytes.len() as u64,
    })
}

/// Parses whitespace-separated numbers, with a format error naming `what`.
pub(crate) fn parse_numbers<T: std::str::FromStr>(
    format: &'static str,
    what: &str,
    s: &str,
) -> Result<Vec<T>> {
    s.split(|c: char| c.is_whitespace() || c == ',')
        .filter(|t| !t.is_empty())
        .map(|t| {
            t.parse::<T>().map_err(|_| IoError::Format { format, msg: format!("{what}: cannot parse {t:?}") })
        })
        .collect()
}

/// A format error.
pub(crate) fn bad(format: &'static str, msg: impl Into<String>) -> IoError {
    IoError::Format { format, msg: msg.into() }
}
