//! A level's array metadata (Zarr v3 `zarr.json` or v2 `.zarray`), read and checked before
//! `zarrs` opens the array: shape, chunk (and shard) shape, data type, codecs.

use crate::error::{Result, ZarrError};
use crate::guard::Compression;
use crate::location::Location;
use crate::meta::NgffVersion;
use lumivol_core::ScalarType;
use serde_json::Value;

/// Largest decoded chunk (or inner chunk of a shard) read: 1 GiB.
pub const MAX_CHUNK_BYTES: u64 = 1 << 30;
/// Most inner chunks a shard may index (16 bytes each in its index).
const MAX_CHUNKS_PER_SHARD: u64 = 1 << 22;

/// What the metadata says about one level's array.
#[derive(Debug, Clone, PartialEq)]
pub struct ArrayMeta {
    /// Elements per dimension.
    pub shape: Vec<u64>,
    /// The chunk grid's chunk shape (the shard shape when sharded).
    pub chunks: Vec<u64>,
    /// The inner chunk shape of a sharded array.
    pub inner_chunks: Option<Vec<u64>>,
    /// The element type.
    pub dtype: ScalarType,
    /// The codecs, outermost last (`bytes`, `zstd`, `sharding_indexed(…)`, …).
    pub codecs: Vec<String>,
    /// The compression the store's guard checks.
    pub compression: Compression,
}

impl ArrayMeta {
    /// Bytes of one decoded chunk (inner chunk when sharded).
    pub fn decoded_chunk_bytes(&self) -> u64 {
        let c = self.inner_chunks.as_ref().unwrap_or(&self.chunks);
        c.iter().product::<u64>() * self.dtype.size() as u64
    }

    /// Bytes of the whole array, decoded.
    pub fn decoded_bytes(&self) -> u64 {
        self.shape.iter().product::<u64>() * self.dtype.size() as u64
    }
}

/// Reads and checks the array metadata of the level in folder `dir`, with `ndim` dimensions.
pub fn read_array_meta(root: &Location, dir: &str, version: NgffVersion, ndim: usize) -> Result<ArrayMeta> {
    let what = format!("{}/{dir}", root.display().trim_end_matches('/'));
    let bad = |m: String| ZarrError::Metadata(format!("{what}: {m}"));
    let (json, shape_key, chunks) = match version {
        NgffVersion::V05 => {
            let j = root.read_json(&format!("{dir}/zarr.json"))?;
            if j.get("node_type").and_then(Value::as_str) != Some("array") {
                return Err(bad("zarr.json is not an array".into()));
            }
            if j.pointer("/chunk_grid/name").and_then(Value::as_str) != Some("regular") {
                return Err(ZarrError::Unsupported(format!("{what}: a chunk grid other than regular")));
            }
            let c = j.pointer("/chunk_grid/configuration/chunk_shape").cloned();
            (j, "shape", c)
        }
        NgffVersion::V04 => {
            let j = root.read_json(&format!("{dir}/.zarray"))?;
            let c = j.get("chunks").cloned();
            (j, "shape", c)
        }
    };
    let shape = dims(json.get(shape_key), ndim, "shape").map_err(bad)?;
    let chunks = dims(chunks.as_ref(), ndim, "chunk shape").map_err(bad)?;
    if shape.contains(&0) {
        return Err(bad(format!("shape {shape:?} is empty")));
    }
    if shape.iter().try_fold(1u64, |a, &s| a.checked_mul(s)).is_none() {
        return Err(bad(format!("shape {shape:?} overflows")));
    }
    let dtype = match version {
        NgffVersion::V05 => v3_dtype(json.get("data_type"))?,
        NgffVersion::V04 => v2_dtype(json.get("dtype"))?,
    };
    let (codecs, inner_chunks, compression) = match version {
        NgffVersion::V05 => v3_codecs(&json, ndim).map_err(bad)?,
        NgffVersion::V04 => v2_codecs(&json),
    };
    let meta = ArrayMeta { shape, chunks, inner_chunks, dtype, codecs, compression };
    check_chunk_sizes(&meta).map_err(bad)?;
    Ok(meta)
}

/// A chunk (or inner chunk) decodes to at most 1 GiB; a shard indexes at most 2²² chunks.
fn check_chunk_sizes(m: &ArrayMeta) -> std::result::Result<(), String> {
    let elems = |c: &[u64]| c.iter().try_fold(1u64, |a, &s| a.checked_mul(s));
    let decoded = m.inner_chunks.as_deref().or(Some(&m.chunks)).and_then(elems);
    match decoded.and_then(|e| e.checked_mul(m.dtype.size() as u64)) {
        Some(b) if b <= MAX_CHUNK_BYTES => {}
        _ => return Err(format!("chunks of {:?} exceed {} MiB decoded", m.chunks, MAX_CHUNK_BYTES >> 20)),
    }
    if let Some(inner) = &m.inner_chunks {
        if m.chunks.iter().zip(inner).any(|(s, i)| s % i != 0) {
            return Err(format!("shard shape {:?} is not a multiple of its chunk shape {inner:?}", m.chunks));
        }
        let per_shard: Option<u64> =
            m.chunks.iter().zip(inner).try_fold(1u64, |a, (s, i)| a.checked_mul(s / i));
        if per_shard.is_none_or(|n| n > MAX_CHUNKS_PER_SHARD) {
            return Err(format!("shards of {:?} hold more than {MAX_CHUNKS_PER_SHARD} chunks", m.chunks));
        }
    }
    Ok(())
}

/// `ndim` positive integers.
fn dims(v: Option<&Value>, ndim: usize, what: &str) -> std::result::Result<Vec<u64>, String> {
    let list = v.and_then(Value::as_array).ok_or_else(|| format!("no {what}"))?;
    let d: Vec<u64> = list.iter().filter_map(Value::as_u64).collect();
    if d.len() != list.len() || d.len() != ndim {
        return Err(format!(
            "{what} {} does not give {ndim} non-negative integers (one per axis)",
            Value::Array(list.clone())
        ));
    }
    if what != "shape" && d.contains(&0) {
        return Err(format!("{what} {d:?} has a zero"));
    }
    Ok(d)
}

/// A Zarr v3 data type name.
fn v3_dtype(v: Option<&Value>) -> Result<ScalarType> {
    let name = v.and_then(Value::as_str).unwrap_or("");
    let t = match name {
        "uint8" => ScalarType::U8,
        "int8" => ScalarType::I8,
        "uint16" => ScalarType::U16,
        "int16" => ScalarType::I16,
        "uint32" => ScalarType::U32,
        "int32" => ScalarType::I32,
        "float32" => ScalarType::F32,
        "float64" => ScalarType::F64,
        _ => return Err(unsupported_dtype(v)),
    };
    Ok(t)
}

/// A Zarr v2 (NumPy) dtype string such as `<u2` or `|u1`.
fn v2_dtype(v: Option<&Value>) -> Result<ScalarType> {
    let s = v.and_then(Value::as_str).unwrap_or("");
    let t = match s.get(1..) {
        Some("u1") => ScalarType::U8,
        Some("i1") => ScalarType::I8,
        Some("u2") => ScalarType::U16,
        Some("i2") => ScalarType::I16,
        Some("u4") => ScalarType::U32,
        Some("i4") => ScalarType::I32,
        Some("f4") => ScalarType::F32,
        Some("f8") => ScalarType::F64,
        _ => return Err(unsupported_dtype(v)),
    };
    if !matches!(s.chars().next(), Some('<' | '>' | '|' | '=')) {
        return Err(unsupported_dtype(v));
    }
    Ok(t)
}

fn unsupported_dtype(v: Option<&Value>) -> ZarrError {
    let shown = v.map_or("none".to_string(), |v| v.to_string());
    ZarrError::Unsupported(format!("data type {shown} (u8, i8, u16, i16, u32, i32, f32 and f64 are read)"))
}

/// Name of a v3 codec entry.
fn codec_name(c: &Value) -> String {
    c.get("name").and_then(Value::as_str).unwrap_or("?").to_string()
}

/// The compression of the last bytes-to-bytes codec in `codecs`.
fn compression_of(names: &[String]) -> Compression {
    match names.last().map(String::as_str) {
        Some("zstd") => Compression::Zstd,
        Some("gzip") => Compression::Gzip,
        Some("blosc") => Compression::Blosc,
        _ => Compression::Other,
    }
}

/// A v3 array's codec names, its inner chunk shape when sharded, and its chunks' compression.
type Codecs = (Vec<String>, Option<Vec<u64>>, Compression);

fn v3_codecs(j: &Value, ndim: usize) -> std::result::Result<Codecs, String> {
    let list = j.get("codecs").and_then(Value::as_array).ok_or("no codecs")?;
    let names: Vec<String> = list.iter().map(codec_name).collect();
    let shard = list.iter().find(|c| codec_name(c) == "sharding_indexed");
    let Some(shard) = shard else {
        let comp = compression_of(&names);
        return Ok((names, None, comp));
    };
    let inner = dims(shard.pointer("/configuration/chunk_shape"), ndim, "inner chunk shape")?;
    let inner_list =
        shard.pointer("/configuration/codecs").and_then(Value::as_array).ok_or("sharding without codecs")?;
    let inner_names: Vec<String> = inner_list.iter().map(codec_name).collect();
    let comp = compression_of(&inner_names);
    let shown = names
        .iter()
        .map(|n| {
            if n == "sharding_indexed" {
                format!("sharding_indexed({})", inner_names.join(", "))
            } else {
                n.clone()
            }
        })
        .collect();
    Ok((shown, Some(inner), comp))
}

/// A v2 array's filters and compressor, as codec names.
fn v2_codecs(j: &Value) -> Codecs {
    let mut names: Vec<String> = j
        .get("filters")
        .and_then(Value::as_array)
        .map(|f| f.iter().map(|c| c.get("id").and_then(Value::as_str).unwrap_or("?").to_string()).collect())
        .unwrap_or_default();
    if let Some(id) = j.pointer("/compressor/id").and_then(Value::as_str) {
        names.push(id.to_string());
    }
    let comp = compression_of(&names);
    (names, None, comp)
}
