//! NRRD volumes (`.nrrd` attached, `.nhdr` detached): reader and writer, written from the
//! teem "NRRD file format" specification (versions NRRD0001–NRRD0005).
//!
//! The header is the magic line `NRRD000X`, then `field: description` lines, `key:=value`
//! pairs and `#` comments, ended by a blank line (or, for a detached header, the end of the
//! file). Fields read (spec section "Basic field specifications" and "Per-axis fields"):
//! - `type`: every spelling of the spec's signed/unsigned 8, 16 and 32-bit integers, `float`
//!   and `double`; 64-bit integers and `block` are [`IoError::Unsupported`].
//! - `dimension`: 3, or 4 when the first (or last) axis has size 1 (it is dropped); `sizes`.
//! - `endian` (`little`/`big`, required for multi-byte types), `encoding` (`raw`, `gzip`/`gz`,
//!   `ascii`/`text`/`txt`, `hex`; `bzip2`/`bz2` is unsupported).
//! - `byte skip` (−1 with raw: the data is the last bytes of the file; with gzip it applies to
//!   the inflated data), `line skip` (lines skipped before decoding).
//! - `data file`/`datafile`: a file name relative to the header's directory, the format-string
//!   form `name%03d.raw <min> <max> <step> [<subdim>]`, or `LIST [<subdim>]` followed by one
//!   file name per line. Each file holds an equal share of the data; skips apply to each file.
//! - Orientation ("Space and orientation information"): `space` (`left-posterior-superior`/
//!   `LPS`, `right-anterior-superior`/`RAS`, `left-anterior-superior`/`LAS`, `scanner-xyz`,
//!   `3D-right-handed`, `3D-left-handed`) or `space dimension: 3`, `space directions`
//!   (`(x,y,z)` per axis, `none` for the dropped non-spatial axis), `space origin`. RAS and LAS
//!   are converted to LPS; the others are taken as LPS already. Without `space directions`,
//!   `spacings` give an axis-aligned geometry (NaN spacing: 1). `space units` are assumed mm.
//! - Key/value `lumivol_rescale:=slope intercept` (written by [`write()`]) sets the rescale; other
//!   pairs, `kinds`, `centerings`, `labels`, `content`, `axis mins`, … are ignored.

use crate::files::{data_file_path, open_regular, read_file};
use crate::raw::{geometry_from_axes, numbered_files, parse_ascii};
use crate::stream::{inflate_into, inflate_reserve, Voxels};
use crate::util::{bad, parse_numbers};
use crate::{IoError, ReadOptions, Result};
use lumivol_core::{Geometry, Limits, Rescale, ScalarType, Volume, VoxelData};
use std::borrow::Cow;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

const FORMAT: &str = "NRRD";

/// The spec's type spellings (section "type"), lower-case with single spaces.
fn scalar_type(name: &str) -> Result<ScalarType> {
    let n = name.split_whitespace().collect::<Vec<_>>().join(" ").to_ascii_lowercase();
    Ok(match n.as_str() {
        "signed char" | "int8" | "int8_t" => ScalarType::I8,
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => ScalarType::U8,
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => ScalarType::I16,
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => ScalarType::U16,
        "int" | "signed int" | "int32" | "int32_t" => ScalarType::I32,
        "uint" | "unsigned int" | "uint32" | "uint32_t" => ScalarType::U32,
        "float" => ScalarType::F32,
        "double" => ScalarType::F64,
        "longlong"
        | "long long"
        | "long long int"
        | "signed long long"
        | "signed long long int"
        | "int64"
        | "int64_t"
        | "ulonglong"
        | "unsigned long long"
        | "unsigned long long int"
        | "uint64"
        | "uint64_t"
        | "block" => {
            return Err(IoError::Unsupported { format: FORMAT, msg: format!("type {name:?}") });
        }
        _ => return Err(bad(FORMAT, format!("unknown type {name:?}"))),
    })
}

fn type_name(ty: ScalarType) -> &'static str {
    match ty {
        ScalarType::U8 => "uint8",
        ScalarType::I8 => "int8",
        ScalarType::U16 => "uint16",
        ScalarType::I16 => "int16",
        ScalarType::U32 => "uint32",
        ScalarType::I32 => "int32",
        ScalarType::F32 => "float",
        ScalarType::F64 => "double",
    }
}

#[derive(Clone, Copy, PartialEq)]
enum Encoding {
    Raw,
    Gzip,
    Ascii,
    Hex,
}

/// The parsed header: every field as text, the rescale pair, the LIST file names, and where
/// attached data begins.
#[derive(Default)]
struct Header {
    fields: Vec<(String, String)>,
    rescale: Option<String>,
    list: Vec<String>,
    data_start: usize,
}

impl Header {
    fn get(&self, names: &[&str]) -> Option<&str> {
        self.fields.iter().rev().find(|(k, _)| names.contains(&k.as_str())).map(|(_, v)| v.as_str())
    }
    fn require(&self, name: &str) -> Result<&str> {
        self.get(&[name]).ok_or_else(|| bad(FORMAT, format!("required field {name:?} is missing")))
    }
}

/// Splits the header from the bytes: lines up to the first blank line (`\n` or `\r\n`).
fn parse_header(bytes: &[u8]) -> Result<Header> {
    let mut h = Header::default();
    let mut pos = 0;
    let mut first = true;
    let mut in_list = false;
    while pos < bytes.len() {
        let end = bytes[pos..].iter().position(|&b| b == b'\n').map_or(bytes.len(), |i| pos + i);
        let raw = &bytes[pos..end];
        pos = (end + 1).min(bytes.len());
        let line = String::from_utf8_lossy(raw.strip_suffix(b"\r").unwrap_or(raw));
        if first {
            first = false;
            let v = line.strip_prefix("NRRD000").and_then(|v| v.parse::<u8>().ok());
            if !matches!(v, Some(1..=5)) {
                let shown: String = line.chars().take(16).collect();
                return Err(bad(
                    FORMAT,
                    format!("magic {shown:?} is not NRRD0001..NRRD0005: not an NRRD file"),
                ));
            }
            continue;
        }
        if line.trim().is_empty() {
            h.data_start = pos;
            return Ok(h);
        }
        if in_list {
            h.list.push(line.trim().to_string());
        } else if line.starts_with('#') {
            continue;
        } else if let Some((k, v)) = line.split_once(":=").filter(|(k, _)| !k.contains(": ")) {
            if k == "lumivol_rescale" {
                h.rescale = Some(v.to_string());
            }
        } else if let Some((k, v)) = line.split_once(':') {
            let k = k.trim().to_ascii_lowercase();
            let v = v.trim().to_string();
            in_list = (k == "data file" || k == "datafile") && v.split_whitespace().next() == Some("LIST");
            h.fields.push((k, v));
        } else {
            let shown: String = line.chars().take(60).collect();
            return Err(bad(
                FORMAT,
                format!("header line {shown:?} is neither a field nor a key/value pair"),
            ));
        }
    }
    h.data_start = bytes.len();
    Ok(h)
}

/// Parses `(x,y,z)` vectors and `none` (section "space directions").
fn parse_vectors(what: &str, s: &str) -> Result<Vec<Option<Vec<f64>>>> {
    let mut out = Vec::new();
    let mut rest = s.trim();
    while !rest.is_empty() {
        if let Some(r) = rest.strip_prefix("none") {
            out.push(None);
            rest = r.trim_start();
        } else if let (Some(r), Some(end)) = (rest.strip_prefix('('), rest.find(')')) {
            out.push(Some(parse_numbers(FORMAT, what, &r[..end - 1])?));
            rest = rest[end + 1..].trim_start();
        } else {
            return Err(bad(FORMAT, format!("{what}: cannot parse {rest:?} as (x,y,z) vectors")));
        }
    }
    Ok(out)
}

/// Signs taking a space's coordinates to LPS, or an error for a space that is not 3-D.
fn space_signs(h: &Header) -> Result<Option<[f64; 3]>> {
    if let Some(space) = h.get(&["space"]) {
        let s = space.to_ascii_lowercase();
        return Ok(Some(match s.as_str() {
            "left-posterior-superior" | "lps" => [1.0, 1.0, 1.0],
            "right-anterior-superior" | "ras" => [-1.0, -1.0, 1.0],
            "left-anterior-superior" | "las" => [1.0, -1.0, 1.0],
            "scanner-xyz" | "3d-right-handed" | "3d-left-handed" => [1.0, 1.0, 1.0],
            _ => return Err(IoError::Unsupported { format: FORMAT, msg: format!("space {space:?}") }),
        }));
    }
    match h.get(&["space dimension"]) {
        None => Ok(None),
        Some(d) if d.trim() == "3" => Ok(Some([1.0; 3])),
        Some(d) => Err(IoError::Unsupported { format: FORMAT, msg: format!("space dimension {d}") }),
    }
}

/// Reads an NRRD file, attached or detached (see the module docs), with `limits` and the other
/// [`ReadOptions`] at their defaults (detached data files must lie in the header's folder).
pub fn read(path: &Path, limits: &Limits) -> Result<Volume> {
    read_with(path, &ReadOptions { limits: *limits, ..ReadOptions::default() })
}

/// [`read()`] with every option: the limits, and whether detached data files may lie outside
/// the header's folder ([`ReadOptions::allow_outside_dir`]).
pub fn read_with(path: &Path, opts: &ReadOptions) -> Result<Volume> {
    let limits = &opts.limits;
    let file = read_file(path)?;
    let h = parse_header(&file)?;
    let ty = scalar_type(h.require("type")?)?;
    let ndim: usize =
        h.require("dimension")?.trim().parse().map_err(|_| bad(FORMAT, "dimension is not a number"))?;
    let sizes: Vec<usize> = parse_numbers(FORMAT, "sizes", h.require("sizes")?)?;
    if sizes.len() != ndim {
        return Err(bad(FORMAT, format!("{} sizes for dimension {ndim}", sizes.len())));
    }
    // The axes that are kept: all three, or three of four when one end axis has size 1.
    let keep: [usize; 3] = match (ndim, sizes.as_slice()) {
        (3, _) => [0, 1, 2],
        (4, [1, ..]) => [1, 2, 3],
        (4, [.., 1]) => [0, 1, 2],
        _ => {
            let msg = format!("dimension {ndim} with sizes {sizes:?}: only 3-D scalar volumes are read");
            return Err(IoError::Unsupported { format: FORMAT, msg });
        }
    };
    let dims = keep.map(|a| sizes[a]);
    let count = limits.check(dims, ty)?;

    let encoding = match h.require("encoding")?.to_ascii_lowercase().as_str() {
        "raw" => Encoding::Raw,
        "gzip" | "gz" => Encoding::Gzip,
        "ascii" | "text" | "txt" => Encoding::Ascii,
        "hex" => Encoding::Hex,
        e @ ("bzip2" | "bz2") => {
            return Err(IoError::Unsupported { format: FORMAT, msg: format!("encoding {e}") })
        }
        e => return Err(bad(FORMAT, format!("unknown encoding {e:?}"))),
    };
    let little = match h.get(&["endian"]).map(|e| e.to_ascii_lowercase()) {
        Some(e) if e == "little" => true,
        Some(e) if e == "big" => false,
        Some(e) => return Err(bad(FORMAT, format!("endian {e:?} is neither little nor big"))),
        None if ty.size() > 1 && encoding != Encoding::Ascii => {
            return Err(bad(FORMAT, "the endian field is missing for a multi-byte type"))
        }
        None => true,
    };
    let skip_field = |names: &[&str]| -> Result<i64> {
        h.get(names)
            .map_or(Ok(0), |v| v.trim().parse().map_err(|_| bad(FORMAT, format!("{}: {v:?}", names[0]))))
    };
    let byte_skip = skip_field(&["byte skip", "byteskip"])?;
    let line_skip = skip_field(&["line skip", "lineskip"])?;
    if byte_skip < -1 || line_skip < 0 || (byte_skip == -1 && encoding != Encoding::Raw) {
        return Err(bad(
            FORMAT,
            format!("byte skip {byte_skip} / line skip {line_skip} invalid for this encoding"),
        ));
    }
    let skips = Skips { line: line_skip as u64, byte: byte_skip };

    let geometry = geometry(&h, ndim, keep)?;
    let voxels = match data_files(path, &h, opts.allow_outside_dir)? {
        None => decode(encoding, ty, &[Part::Bytes(&file[h.data_start..])], skips, count, little)?,
        Some(names) => {
            if names.is_empty() || names.len() > count {
                return Err(bad(FORMAT, format!("{} data files for {count} voxels", names.len())));
            }
            let parts: Vec<Part> = names.iter().map(|n| Part::File(n.as_path())).collect();
            decode(encoding, ty, &parts, skips, count, little)?
        }
    };
    let vol = Volume::new(dims, voxels, geometry)?;
    match &h.rescale {
        None => Ok(vol),
        Some(r) => match parse_numbers::<f64>(FORMAT, "lumivol_rescale", r)?.as_slice() {
            &[slope, intercept] => Ok(vol.with_rescale(Rescale { slope, intercept })?),
            _ => Err(bad(FORMAT, format!("lumivol_rescale {r:?} is not two numbers"))),
        },
    }
}

#[derive(Clone, Copy)]
struct Skips {
    line: u64,
    byte: i64,
}

/// Where one share of the data is: the attached bytes after the header, or a detached file.
enum Part<'a> {
    Bytes(&'a [u8]),
    File(&'a Path),
}

impl Part<'_> {
    /// The part's bytes (a detached file read whole, at most its size).
    fn bytes(&self) -> Result<Cow<'_, [u8]>> {
        match self {
            Part::Bytes(b) => Ok(Cow::Borrowed(b)),
            Part::File(p) => Ok(Cow::Owned(read_file(p)?)),
        }
    }
}

/// Decodes the voxels split evenly over `parts` (one per data file), applying the skips to each.
/// Every detached file is checked first (a regular file, and for raw data large enough), so a
/// bad file fails before any is read; then the parts are read one at a time, raw files and gzip
/// streams straight into the voxels.
fn decode(
    enc: Encoding,
    ty: ScalarType,
    parts: &[Part],
    sk: Skips,
    count: usize,
    le: bool,
) -> Result<VoxelData> {
    if count / parts.len() * parts.len() != count {
        return Err(bad(
            FORMAT,
            format!("{count} voxels do not split evenly over {} data files", parts.len()),
        ));
    }
    let per = count / parts.len();
    let per_file = per as u64 * ty.size() as u64;
    let truncated = |found: u64| IoError::Truncated {
        format: FORMAT,
        expected: per_file * parts.len() as u64,
        found: found * parts.len() as u64,
    };
    // Every part's size, before anything is read.
    let mut input = 0u64;
    for p in parts {
        let len = match p {
            Part::Bytes(b) => b.len() as u64,
            Part::File(path) => open_regular(path)?.1,
        };
        if let (Encoding::Raw, Part::File(_), 0) = (enc, p, sk.line) {
            let start = sk.byte.max(0) as u64;
            if len < start.saturating_add(per_file) {
                return Err(truncated(len.saturating_sub(start)));
            }
        }
        input = input.saturating_add(len);
    }
    if enc == Encoding::Ascii {
        let mut text = Vec::new();
        for p in parts {
            text.extend_from_slice(byte_skipped(line_skipped(&p.bytes()?, sk.line)?, sk.byte)?);
            text.push(b'\n');
        }
        return parse_ascii(FORMAT, ty, &text, count);
    }
    let input = usize::try_from(input).unwrap_or(usize::MAX);
    let reserve = match enc {
        Encoding::Gzip => inflate_reserve(input, ty),
        Encoding::Hex => input / 2 / ty.size(),
        _ => input / ty.size(),
    };
    let mut out = Voxels::new(FORMAT, ty, count, reserve, le);
    for p in parts {
        let before = out.len();
        if let (Encoding::Raw, Part::File(path), 0) = (enc, p, sk.line) {
            read_raw_file(&mut out, path, sk.byte, per)?;
            continue;
        }
        let bytes = p.bytes()?;
        let b = line_skipped(&bytes, sk.line)?;
        let data: Cow<[u8]> = match enc {
            Encoding::Raw if sk.byte == -1 => Cow::Borrowed(&b[b.len().saturating_sub(per_file as usize)..]),
            Encoding::Raw => Cow::Borrowed(byte_skipped(b, sk.byte)?),
            Encoding::Gzip => {
                inflate_into(&mut out, b, false, sk.byte as u64, per)?;
                if out.len() - before < per {
                    return Err(truncated(((out.len() - before) * ty.size()) as u64));
                }
                continue;
            }
            Encoding::Hex | Encoding::Ascii => Cow::Owned(unhex(byte_skipped(b, sk.byte)?, per_file)?),
        };
        if (data.len() as u64) < per_file {
            return Err(truncated(data.len() as u64));
        }
        out.read(&mut &data[..], per).map_err(|e| bad(FORMAT, e.to_string()))?;
    }
    out.finish()
}

/// Reads `per` voxels of a raw detached file into `out`: after `skip` bytes, or its last bytes
/// for a skip of −1. The file's size was checked by the caller; no more than the voxels' bytes
/// are read from it, however large it is.
fn read_raw_file(out: &mut Voxels, path: &Path, skip: i64, per: usize) -> Result<()> {
    let io = |err| IoError::Io { path: path.to_path_buf(), err };
    let (mut file, len) = open_regular(path)?;
    let need = (per * out.scalar_size()) as u64;
    let start = if skip == -1 { len.saturating_sub(need) } else { skip as u64 };
    file.seek(SeekFrom::Start(start)).map_err(io)?;
    let got = out.read(&mut file.take(need), per).map_err(io)?;
    if got < per {
        return Err(IoError::Truncated {
            format: FORMAT,
            expected: need,
            found: (got * out.scalar_size()) as u64,
        });
    }
    Ok(())
}

fn line_skipped(mut b: &[u8], lines: u64) -> Result<&[u8]> {
    for i in 0..lines {
        let nl = b.iter().position(|&c| c == b'\n');
        b = &b[nl.ok_or_else(|| bad(FORMAT, format!("line skip {lines}: data ends after {i} lines")))? + 1..];
    }
    Ok(b)
}

fn byte_skipped(b: &[u8], skip: i64) -> Result<&[u8]> {
    let skip = skip.max(0) as u64;
    if skip > b.len() as u64 {
        return Err(IoError::Truncated { format: FORMAT, expected: skip, found: b.len() as u64 });
    }
    Ok(&b[skip as usize..])
}

/// Decodes pairs of hex digits (whitespace ignored), at most `max` bytes.
fn unhex(text: &[u8], max: u64) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let mut digits = text.iter().filter(|c| !c.is_ascii_whitespace()).map(|&c| {
        (c as char).to_digit(16).ok_or_else(|| bad(FORMAT, format!("hex data holds {:?}", c as char)))
    });
    while (out.len() as u64) < max {
        match (digits.next(), digits.next()) {
            (Some(hi), Some(lo)) => out.push((hi? * 16 + lo?) as u8),
            _ => break,
        }
    }
    Ok(out)
}

/// The geometry from `space directions`/`space origin` (converted to LPS), else `spacings`.
fn geometry(h: &Header, ndim: usize, keep: [usize; 3]) -> Result<Geometry> {
    let signs = space_signs(h)?.unwrap_or([1.0; 3]);
    let lps = |v: &[f64]| [v[0] * signs[0], v[1] * signs[1], v[2] * signs[2]];
    let origin = match h.get(&["space origin"]) {
        None => [0.0; 3],
        Some(o) => match parse_vectors("space origin", o)?.as_slice() {
            [Some(v)] if v.len() == 3 => lps(v),
            _ => return Err(bad(FORMAT, format!("space origin {o:?} is not one (x,y,z) vector"))),
        },
    };
    if let Some(d) = h.get(&["space directions"]) {
        let vecs = parse_vectors("space directions", d)?;
        if vecs.len() != ndim {
            return Err(bad(FORMAT, format!("{} space directions for dimension {ndim}", vecs.len())));
        }
        let mut axes = [[0.0; 3]; 3];
        for (j, &a) in keep.iter().enumerate() {
            match &vecs[a] {
                Some(v) if v.len() == 3 => axes[j] = lps(v),
                _ => {
                    return Err(bad(FORMAT, format!("space direction of axis {a} is not an (x,y,z) vector")))
                }
            }
        }
        return geometry_from_axes(FORMAT, axes, origin);
    }
    let spacings = match h.get(&["spacings"]) {
        Some(s) => parse_numbers::<f64>(FORMAT, "spacings", s)?,
        None => vec![1.0; ndim],
    };
    if spacings.len() != ndim {
        return Err(bad(FORMAT, format!("{} spacings for dimension {ndim}", spacings.len())));
    }
    let axes = std::array::from_fn(|j| {
        let s = spacings[keep[j]];
        let s = if s.is_nan() { 1.0 } else { s };
        std::array::from_fn(|i| if i == j { s } else { 0.0 })
    });
    geometry_from_axes(FORMAT, axes, origin)
}

/// The detached data files, or `None` for attached data (section "Detached headers"), each in
/// the header's folder unless `allow_outside` ([`data_file_path`]).
fn data_files(header_path: &Path, h: &Header, allow_outside: bool) -> Result<Option<Vec<PathBuf>>> {
    let Some(desc) = h.get(&["data file", "datafile"]) else { return Ok(None) };
    let resolve = |n: &String| data_file_path(FORMAT, header_path, n, allow_outside);
    let words: Vec<&str> = desc.split_whitespace().collect();
    let names = if words.first() == Some(&"LIST") {
        h.list.clone()
    } else if words.len() >= 4 && words[0].contains('%') {
        numbered_files(FORMAT, words[0], &words[1..4])?
    } else {
        vec![desc.to_string()]
    };
    names.iter().map(resolve).collect::<Result<_>>().map(Some)
}

/// Writes `vol` as an attached NRRD (NRRD0004): LPS space, space directions and origin from the
/// geometry, little-endian, raw or gzip. A non-identity rescale goes into the key/value pair
/// `lumivol_rescale:=slope intercept`, which [`read()`] applies (other readers ignore it).
pub fn write(path: &Path, vol: &Volume, gzip: bool) -> Result<()> {
    let [nx, ny, nz] = vol.dims();
    let g = &vol.geometry;
    let axes = g.index_to_world_linear().to_cols_array_2d();
    let vec = |v: [f64; 3]| format!("({},{},{})", v[0], v[1], v[2]);
    let mut head = format!(
        "NRRD0004\n# written by lumivol\ntype: {}\ndimension: 3\nspace: left-posterior-superior\n\
         sizes: {nx} {ny} {nz}\nspace directions: {} {} {}\nkinds: domain domain domain\n\
         endian: little\nencoding: {}\nspace origin: {}\n",
        type_name(vol.scalar_type()),
        vec(axes[0]),
        vec(axes[1]),
        vec(axes[2]),
        if gzip { "gzip" } else { "raw" },
        vec(g.origin.to_array()),
    );
    if vol.rescale != Rescale::default() {
        head.push_str(&format!("lumivol_rescale:={} {}\n", vol.rescale.slope, vol.rescale.intercept));
    }
    head.push('\n');
    let io = |err| IoError::Io { path: path.to_path_buf(), err };
    let mut out = head.into_bytes();
    let data = vol.data().to_le_bytes();
    if gzip {
        let mut e = flate2::write::GzEncoder::new(out, flate2::Compression::default());
        e.write_all(&data).map_err(io)?;
        out = e.finish().map_err(io)?;
    } else {
        out.extend_from_slice(&data);
    }
    std::fs::write(path, out).map_err(io)
}

/// Writes f32 voxels (x fastest) with `geometry` as an attached NRRD, e.g. an illumination
/// volume for inspection in another tool. Fails if `data` does not hold `dims` voxels, the
/// geometry is invalid or a value is NaN or infinite.
pub fn write_f32_volume(
    path: &Path,
    dims: [usize; 3],
    data: &[f32],
    geometry: &Geometry,
    gzip: bool,
) -> Result<()> {
    let vol = Volume::new(dims, VoxelData::F32(data.to_vec().into()), *geometry)?;
    write(path, &vol, gzip)
}

/// Writes an illumination volume of `channels` interleaved f32 values per voxel (x fastest) as
/// an attached NRRD: 3-D for one channel ([`write_f32_volume`]), else 4-D with the channels as
/// a first `vector` axis (`sizes: C X Y Z`, `space directions: none …`), as 3D Slicer and
/// teem read colour and vector volumes. Fails on a size mismatch, a bad geometry or a value
/// that is NaN or infinite.
pub fn write_f32_channels(
    path: &Path,
    dims: [usize; 3],
    channels: usize,
    data: &[f32],
    geometry: &Geometry,
    gzip: bool,
) -> Result<()> {
    if channels == 1 {
        return write_f32_volume(path, dims, data, geometry, gzip);
    }
    let bad = |msg: String| Err(IoError::Format { format: "NRRD", msg }.in_file(path));
    let n = dims.iter().product::<usize>();
    if channels == 0 || data.len() != n * channels {
        return bad(format!("{} values for {dims:?} voxels of {channels} channels", data.len()));
    }
    if let Some(v) = data.iter().find(|v| !v.is_finite()) {
        return bad(format!("the values hold {v}, which NRRD readers would take literally"));
    }
    geometry.validate()?;
    let axes = geometry.index_to_world_linear().to_cols_array_2d();
    let vec = |v: [f64; 3]| format!("({},{},{})", v[0], v[1], v[2]);
    let head = format!(
        "NRRD0004\n# written by lumivol\ntype: float\ndimension: 4\nspace: left-posterior-superior\n\
         sizes: {channels} {} {} {}\nspace directions: none {} {} {}\nkinds: vector domain domain domain\n\
         endian: little\nencoding: {}\nspace origin: {}\n\n",
        dims[0],
        dims[1],
        dims[2],
        vec(axes[0]),
        vec(axes[1]),
        vec(axes[2]),
        if gzip { "gzip" } else { "raw" },
        vec(geometry.origin.to_array()),
    );
    let io = |err| IoError::Io { path: path.to_path_buf(), err };
    let mut out = head.into_bytes();
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    if gzip {
        let mut e = flate2::write::GzEncoder::new(out, flate2::Compression::default());
        e.write_all(&bytes).map_err(io)?;
        out = e.finish().map_err(io)?;
    } else {
        out.extend_from_slice(&bytes);
    }
    std::fs::write(path, out).map_err(io)
}
