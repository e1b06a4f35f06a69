//! MetaImage volumes (`.mhd` detached header, `.mha` attached data): reader, following the
//! MetaIO documentation (ITK "MetaIO/Documentation", section "Reference: Tags of MetaImage").
//!
//! The header is `Key = Value` lines; `ElementDataFile` is the last one. Tags read:
//! - `ObjectType` (must be `Image` when present), `NDims` (3, or 2 read as one slice),
//!   `DimSize`, `ElementNumberOfChannels` (1 only).
//! - `ElementType`: `MET_UCHAR`, `MET_CHAR`, `MET_USHORT`, `MET_SHORT`, `MET_UINT`, `MET_INT`,
//!   `MET_FLOAT`, `MET_DOUBLE`; others (64-bit, arrays, strings) are [`IoError::Unsupported`].
//! - `ElementSpacing` (else `ElementSize`, else 1), `Offset`/`Position`/`Origin`.
//! - `TransformMatrix`/`Rotation`/`Orientation`: 9 numbers which, read in order, are the
//!   **columns** of the direction matrix (number `k·3 + j` is component j of the world direction
//!   of index axis k). This is how ITK's `MetaImageIO` writes and reads it
//!   (`transformMatrix[ii·n + jj] = GetDirection(ii)[jj]`). Columns are normalised.
//! - `BinaryDataByteOrderMSB`/`ElementByteOrderMSB` (`True`: big-endian), `BinaryData`
//!   (`False`: ASCII numbers), `CompressedData` (zlib stream, inflated straight into the voxels;
//!   it must end at the size the header implies) with optional `CompressedDataSize`, `HeaderSize` (bytes skipped in the data
//!   file; −1: the data is the last bytes of the file).
//! - `ElementDataFile`: `LOCAL` (data follows the header line in the same file), a file name
//!   relative to the header's directory, `LIST` (one file name per following line) or the
//!   format-string form `name%03d.raw <min> <max> <step>` (not with compression). Data files
//!   must lie in the header's directory or below it (symlinks followed), unless
//!   [`ReadOptions::allow_outside_dir`] is set ([`read_with`]); only regular files are read,
//!   and each one's size is checked before any is read.
//!
//! MetaImage world coordinates are LPS (ITK's), so no conversion is made. `AnatomicalOrientation`,
//! `CenterOfRotation` and `ElementMin/Max` are ignored.

use crate::files::{data_file_path, open_regular, read_file};
use crate::raw::{geometry_from_axes, numbered_files, parse_ascii};
use crate::stream::{inflate_into, inflate_reserve, Voxels};
use crate::util::{bad, decode_voxels, parse_numbers};
use crate::{IoError, ReadOptions, Result};
use lumivol_core::{Limits, ScalarType, Volume};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

const FORMAT: &str = "MetaImage";

fn scalar_type(name: &str) -> Result<ScalarType> {
    Ok(match name.trim().to_ascii_uppercase().as_str() {
        "MET_UCHAR" => ScalarType::U8,
        "MET_CHAR" => ScalarType::I8,
        "MET_USHORT" => ScalarType::U16,
        "MET_SHORT" => ScalarType::I16,
        "MET_UINT" => ScalarType::U32,
        "MET_INT" => ScalarType::I32,
        "MET_FLOAT" => ScalarType::F32,
        "MET_DOUBLE" => ScalarType::F64,
        n if n.starts_with("MET_") => {
            return Err(IoError::Unsupported { format: FORMAT, msg: format!("ElementType {name}") })
        }
        _ => return Err(bad(FORMAT, format!("unknown ElementType {name:?}"))),
    })
}

/// The header tags (key lower-cased) and the offset just past the `ElementDataFile` line.
struct Header {
    tags: Vec<(String, String)>,
    data_start: usize,
    list: Vec<String>,
}

impl Header {
    fn get(&self, names: &[&str]) -> Option<&str> {
        names.iter().find_map(|n| self.tags.iter().find(|(k, _)| k == n).map(|(_, v)| v.as_str()))
    }
    fn require(&self, name: &str) -> Result<&str> {
        self.get(&[name]).ok_or_else(|| bad(FORMAT, format!("required tag {name:?} is missing")))
    }
    fn flag(&self, names: &[&str]) -> Result<bool> {
        match self.get(names).map(|v| v.to_ascii_lowercase()) {
            None => Ok(false),
            Some(v) if v == "true" || v == "1" => Ok(true),
            Some(v) if v == "false" || v == "0" => Ok(false),
            Some(v) => Err(bad(FORMAT, format!("{}: {v:?} is neither True nor False", names[0]))),
        }
    }
}

fn parse_header(bytes: &[u8]) -> Result<Header> {
    let mut h = Header { tags: Vec::new(), data_start: 0, list: Vec::new() };
    let mut pos = 0;
    while pos < bytes.len() {
        let end = bytes[pos..].iter().position(|&b| b == b'\n').map_or(bytes.len(), |i| pos + i);
        let line = String::from_utf8_lossy(&bytes[pos..end]).trim().to_string();
        pos = (end + 1).min(bytes.len());
        if line.is_empty() {
            continue;
        }
        let kv = line.split_once('=').map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()));
        let Some((key, value)) =
            kv.filter(|(k, _)| !k.is_empty() && k.bytes().all(|c| c.is_ascii_alphanumeric() || c == b'_'))
        else {
            let shown: String = line.chars().take(60).collect();
            return Err(bad(
                FORMAT,
                format!("header line {shown:?} is not `Key = Value`: not a MetaImage header"),
            ));
        };
        let last = key == "elementdatafile";
        let is_list = last && value.split_whitespace().next().is_some_and(|w| w.eq_ignore_ascii_case("LIST"));
        h.tags.push((key, value));
        if last {
            h.data_start = pos;
            if is_list {
                let rest = String::from_utf8_lossy(&bytes[pos..]);
                h.list = rest.lines().map(str::trim).filter(|l| !l.is_empty()).map(String::from).collect();
            }
            return Ok(h);
        }
    }
    Err(bad(FORMAT, "no ElementDataFile tag: not a MetaImage header"))
}

/// The `n` numbers of the first tag of `names` present, then `pad` (the entries a 2-D image lacks).
fn numbers(h: &Header, names: &[&str], n: usize, pad: &[f64]) -> Result<Option<Vec<f64>>> {
    let Some(v) = h.get(names) else { return Ok(None) };
    let mut nums: Vec<f64> = parse_numbers(FORMAT, names[0], v)?;
    if nums.len() != n {
        return Err(bad(FORMAT, format!("{}: {} numbers, {n} expected", names[0], nums.len())));
    }
    nums.extend_from_slice(pad);
    Ok(Some(nums))
}

/// Reads a MetaImage `.mhd`/`.mha` file (see the module docs), with `limits` and the other
/// [`ReadOptions`] at their defaults (data files must lie in the header's folder).
pub fn read(path: &Path, limits: &Limits) -> Result<Volume> {
    read_with(path, &ReadOptions { limits: *limits, ..ReadOptions::default() })
}

/// [`read()`] with every option: the limits, and whether data files may lie outside the
/// header's folder ([`ReadOptions::allow_outside_dir`]).
pub fn read_with(path: &Path, opts: &ReadOptions) -> Result<Volume> {
    let limits = &opts.limits;
    let file = read_file(path)?;
    let h = parse_header(&file)?;
    if let Some(t) = h.get(&["objecttype"]) {
        if !t.eq_ignore_ascii_case("image") {
            return Err(IoError::Unsupported { format: FORMAT, msg: format!("ObjectType {t}") });
        }
    }
    let ndims: usize = h.require("ndims")?.parse().map_err(|_| bad(FORMAT, "NDims is not a number"))?;
    if ndims != 2 && ndims != 3 {
        return Err(IoError::Unsupported {
            format: FORMAT,
            msg: format!("NDims {ndims}: only 3-D volumes are read"),
        });
    }
    if let Some(c) = h.get(&["elementnumberofchannels"]) {
        if c.trim() != "1" {
            return Err(IoError::Unsupported { format: FORMAT, msg: format!("{c} channels per voxel") });
        }
    }
    let mut sizes: Vec<usize> = parse_numbers(FORMAT, "DimSize", h.require("dimsize")?)?;
    if sizes.len() != ndims {
        return Err(bad(FORMAT, format!("DimSize has {} numbers for NDims {ndims}", sizes.len())));
    }
    sizes.resize(3, 1);
    let dims = [sizes[0], sizes[1], sizes[2]];
    let ty = scalar_type(h.require("elementtype")?)?;
    let count = limits.check(dims, ty)?;
    let need = count as u64 * ty.size() as u64;

    // Geometry: LPS already. 2-D images get a unit third axis.
    let pad_n = 3 - ndims;
    let spacing = numbers(&h, &["elementspacing", "elementsize"], ndims, &[1.0][..pad_n])?
        .unwrap_or_else(|| vec![1.0; 3]);
    let origin = numbers(&h, &["offset", "position", "origin"], ndims, &[0.0][..pad_n])?
        .unwrap_or_else(|| vec![0.0; 3]);
    let cols: [[f64; 3]; 3] = match h.get(&["transformmatrix", "rotation", "orientation"]) {
        None => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        Some(v) => {
            let m: Vec<f64> = parse_numbers(FORMAT, "TransformMatrix", v)?;
            if m.len() != ndims * ndims {
                return Err(bad(
                    FORMAT,
                    format!("TransformMatrix has {} numbers, {} expected", m.len(), ndims * ndims),
                ));
            }
            std::array::from_fn(|k| {
                std::array::from_fn(|j| {
                    if k < ndims && j < ndims {
                        m[k * ndims + j]
                    } else {
                        (k == j) as u8 as f64
                    }
                })
            })
        }
    };
    let mut axes = [[0.0; 3]; 3];
    for k in 0..3 {
        let c = cols[k];
        let len = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        if !(len > 0.0 && len.is_finite()) {
            return Err(bad(FORMAT, format!("TransformMatrix column {k} is {c:?}")));
        }
        axes[k] = c.map(|x| x / len * spacing[k]);
    }
    let geometry = geometry_from_axes(FORMAT, axes, [origin[0], origin[1], origin[2]])?;

    let big = h.flag(&["binarydatabyteordermsb", "elementbyteordermsb"])?;
    let compressed = h.flag(&["compresseddata"])?;
    let binary = h.get(&["binarydata"]).is_none() || h.flag(&["binarydata"])?;
    let header_size: i64 = match h.get(&["headersize"]) {
        None => 0,
        Some(v) => {
            v.parse().ok().filter(|&s| s >= -1).ok_or_else(|| bad(FORMAT, format!("HeaderSize {v:?}")))?
        }
    };
    let compressed_size: Option<u64> = match h.get(&["compresseddatasize"]) {
        None => None,
        Some(v) => Some(v.parse().map_err(|_| bad(FORMAT, format!("CompressedDataSize {v:?}")))?),
    };

    // The data file(s).
    let desc = h.require("elementdatafile")?;
    let words: Vec<&str> = desc.split_whitespace().collect();
    let local = desc.eq_ignore_ascii_case("LOCAL");
    let names = if local {
        vec![]
    } else if words.first().is_some_and(|w| w.eq_ignore_ascii_case("LIST")) {
        h.list.clone()
    } else if words.len() >= 4 && words[0].contains('%') {
        numbered_files(FORMAT, words[0], &words[1..4])?
    } else {
        vec![desc.to_string()]
    };
    if !local {
        if names.is_empty() || names.len() > count || count / names.len() * names.len() != count {
            return Err(bad(FORMAT, format!("{} data files for {count} voxels", names.len())));
        }
        if compressed && names.len() > 1 {
            return Err(IoError::Unsupported {
                format: FORMAT,
                msg: "compressed data in several files".into(),
            });
        }
    }
    let files: Vec<PathBuf> = names
        .iter()
        .map(|n| data_file_path(FORMAT, path, n, opts.allow_outside_dir))
        .collect::<Result<_>>()?;
    let parts = files.len().max(1);
    let per_file = need / parts as u64;
    let start =
        |len: u64, data: u64| if header_size == -1 { len.saturating_sub(data) } else { header_size as u64 };
    // Raw binary files: every file's size checked before any is read.
    if binary && !compressed {
        for f in &files {
            let len = open_regular(f)?.1;
            if len < start(len, per_file).saturating_add(per_file) {
                let found = len.saturating_sub(start(len, per_file)).min(per_file) * parts as u64;
                return Err(IoError::Truncated { format: FORMAT, expected: need, found });
            }
        }
    }
    let skip = |b: &[u8], len: u64| -> Result<(usize, usize)> {
        let s = start(b.len() as u64, len);
        if s > b.len() as u64 {
            return Err(IoError::Truncated { format: FORMAT, expected: need, found: 0 });
        }
        Ok((s as usize, b.len()))
    };
    let voxels = if !binary {
        let mut text = Vec::new();
        let mut add = |b: &[u8]| -> Result<()> {
            let (s, e) = skip(b, 0)?;
            text.extend_from_slice(&b[s..e]);
            text.push(b'\n');
            Ok(())
        };
        if local {
            add(&file[h.data_start..])?;
        }
        for f in &files {
            add(&read_file(f)?)?;
        }
        parse_ascii(FORMAT, ty, &text, count)?
    } else if compressed {
        let owned;
        let b: &[u8] = match files.first() {
            Some(f) => {
                owned = read_file(f)?;
                &owned
            }
            None => &file[h.data_start..],
        };
        let (s, e) = match compressed_size {
            Some(c) => {
                let (s, _) = skip(b, c)?;
                (s, (s as u64).saturating_add(c).min(b.len() as u64) as usize)
            }
            None if header_size == -1 => {
                return Err(bad(FORMAT, "HeaderSize -1 with compression needs CompressedDataSize"))
            }
            None => skip(b, 0)?,
        };
        let mut out = Voxels::new(FORMAT, ty, count, inflate_reserve(e - s, ty), !big);
        inflate_into(&mut out, &b[s..e], true, 0, count)?;
        out.finish()?
    } else if local {
        let (s, _) = skip(&file[h.data_start..], per_file)?;
        decode_voxels(FORMAT, ty, &file[h.data_start + s..], count, !big)?
    } else {
        // Straight from the files into the voxels, no more than each one's share read.
        let mut out = Voxels::new(FORMAT, ty, count, count, !big);
        for f in &files {
            let io = |err| IoError::Io { path: f.clone(), err };
            let (mut data, len) = open_regular(f)?;
            data.seek(SeekFrom::Start(start(len, per_file))).map_err(io)?;
            let per = count / parts;
            let got = out.read(&mut data.take(per_file), per).map_err(io)?;
            if got < per {
                let found = (got * ty.size()) as u64 * parts as u64;
                return Err(IoError::Truncated { format: FORMAT, expected: need, found });
            }
        }
        out.finish()?
    };
    Ok(Volume::new(dims, voxels, geometry)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raw::test_util::*;
    use crate::testdata::shared_file;
    use lumivol_core::{Geometry, VoxelData};
    use std::io::Write;

    fn met_type(ty: ScalarType) -> &'static str {
        ["MET_UCHAR", "MET_CHAR", "MET_USHORT", "MET_SHORT", "MET_UINT", "MET_INT", "MET_FLOAT", "MET_DOUBLE"]
            [TYPES.iter().position(|&t| t == ty).unwrap()]
    }

    /// A header for `g` (TransformMatrix written as ITK does: the columns, in order).
    fn header(dims: [usize; 3], ty: ScalarType, g: &Geometry, extra: &str) -> String {
        let j = |v: &[f64]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(" ");
        format!(
            "ObjectType = Image\nNDims = 3\nDimSize = {} {} {}\nElementType = {}\nElementSpacing = {}\n\
             Offset = {}\nTransformMatrix = {}\n{extra}",
            dims[0],
            dims[1],
            dims[2],
            met_type(ty),
            j(&g.spacing.to_array()),
            j(&g.origin.to_array()),
            j(&g.direction.to_cols_array())
        )
    }

    fn be_bytes(d: &VoxelData) -> Vec<u8> {
        let s = d.scalar_type().size();
        d.to_le_bytes().chunks(s).flat_map(|c| c.iter().rev().copied().collect::<Vec<_>>()).collect()
    }

    fn zlib(b: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(b).unwrap();
        e.finish().unwrap()
    }

    #[test]
    fn metaimage_local_round_trips_every_type_both_byte_orders() {
        let dir = tempfile::tempdir().unwrap();
        for ty in TYPES {
            let vol = sample(ty, [4, 3, 2]);
            for msb in [false, true] {
                let extra = format!(
                    "BinaryDataByteOrderMSB = {}\nElementDataFile = LOCAL\n",
                    if msb { "True" } else { "False" }
                );
                let mut b = header(vol.dims(), ty, &vol.geometry, &extra).into_bytes();
                b.extend(if msb { be_bytes(vol.data()) } else { vol.data().to_le_bytes() });
                let back = read(&put(dir.path(), "v.mha", &b), &Limits::default()).unwrap();
                assert_eq!((back.dims(), back.data()), (vol.dims(), vol.data()), "{ty:?} msb {msb}");
                assert_geometry_close(&back.geometry, &vol.geometry, 1e-12);
            }
        }
    }

    #[test]
    fn metaimage_transform_matrix_numbers_are_the_direction_columns() {
        let dir = tempfile::tempdir().unwrap();
        let text = "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementSpacing = 2 3 4\n\
                    Position = 10 20 30\nTransformMatrix = 0 1 0 -1 0 0 0 0 1\nElementDataFile = LOCAL\n";
        let mut b = text.as_bytes().to_vec();
        b.extend([0u8; 8]);
        let g = read(&put(dir.path(), "t.mha", &b), &Limits::default()).unwrap().geometry;
        // Index axis 0 runs along world +y (posterior), axis 1 along world −x (right).
        assert_close(world(&g, [1.0, 0.0, 0.0]), [10.0, 22.0, 30.0], 1e-12);
        assert_close(world(&g, [0.0, 1.0, 0.0]), [7.0, 20.0, 30.0], 1e-12);
        assert_eq!(g.orientation_code(), "PRS");
    }

    #[test]
    fn metaimage_detached_header_size_tail_compression_ascii_and_list() {
        let dir = tempfile::tempdir().unwrap();
        let vals: Vec<u16> = (0..24).map(|i| i * 2731).collect();
        let le: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
        let want = VoxelData::U16(vals.clone().into());
        let base = "NDims = 3\nDimSize = 4 3 2\nElementType = MET_USHORT\nElementSize = 1.5 1.5 2\n";
        let check = |name: &str, header: String, data: Option<(&str, Vec<u8>)>| {
            if let Some((f, d)) = data {
                put(dir.path(), f, &d);
            }
            let v = read(&put(dir.path(), name, header.as_bytes()), &Limits::default()).unwrap();
            assert_eq!(v.data(), &want, "{name}");
            assert_eq!(v.geometry.spacing.to_array(), [1.5, 1.5, 2.0]);
        };
        let skipped = [b"12345".as_slice(), &le].concat();
        check("a.mhd", format!("{base}HeaderSize = 5\nElementDataFile = a.raw\n"), Some(("a.raw", skipped)));
        let tail = [b"anything at all".as_slice(), &le].concat();
        check("b.mhd", format!("{base}HeaderSize = -1\nElementDataFile = b.raw\n"), Some(("b.raw", tail)));
        let z = zlib(&le);
        check(
            "c.mhd",
            format!("{base}CompressedData = True\nElementDataFile = c.zraw\n"),
            Some(("c.zraw", z.clone())),
        );
        let local = format!(
            "{base}CompressedData = True\nCompressedDataSize = {}\nElementDataFile = LOCAL\n",
            z.len()
        );
        let v =
            read(&put(dir.path(), "d.mha", &[local.as_bytes(), &z].concat()), &Limits::default()).unwrap();
        assert_eq!(v.data(), &want);
        let text: Vec<String> = vals.iter().map(|v| v.to_string()).collect();
        let ascii = format!("{base}BinaryData = False\nElementDataFile = LOCAL\n{}\n", text.join(" "));
        assert_eq!(
            read(&put(dir.path(), "e.mha", ascii.as_bytes()), &Limits::default()).unwrap().data(),
            &want
        );
        put(dir.path(), "z0.raw", &le[..24]);
        check(
            "f.mhd",
            format!("{base}ElementDataFile = LIST\nz0.raw\nz1.raw\n"),
            Some(("z1.raw", le[24..].to_vec())),
        );
        check("g.mhd", format!("{base}ElementDataFile = z%d.raw 0 1 1\n"), None);
    }

    #[test]
    fn metaimage_refuses_bad_input_without_panicking() {
        let dir = tempfile::tempdir().unwrap();
        let try_read = |text: &str, data: &[u8]| {
            read(&put(dir.path(), "x.mha", &[text.as_bytes(), data].concat()), &Limits::default())
                .unwrap_err()
        };
        let h = |dims: &str, ty: &str| {
            format!("NDims = 3\nDimSize = {dims}\nElementType = {ty}\nElementDataFile = LOCAL\n")
        };
        for ty in ["MET_LONG_LONG", "MET_ULONG", "MET_FLOAT_ARRAY"] {
            assert!(matches!(try_read(&h("2 2 2", ty), &[0; 64]), IoError::Unsupported { .. }), "{ty}");
        }
        assert!(matches!(try_read(&h("2 2 2", "float32"), &[0; 64]), IoError::Format { .. }));
        let e = try_read(&h("4 4 4", "MET_SHORT"), &[0; 100]);
        assert!(matches!(e, IoError::Truncated { expected: 128, found: 100, .. }), "{e}");
        let e = try_read(&h("100000 100000 100000", "MET_UCHAR"), &[]);
        assert!(e.to_string().contains("limit"), "{e}");
        let e = try_read(
            "NDims = 4\nDimSize = 2 2 2 2\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n",
            &[0; 16],
        );
        assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
        let garbage: Vec<u8> = (0..600u32).map(|i| (i.wrapping_mul(2654435761) >> 24) as u8).collect();
        assert!(matches!(try_read("", &garbage), IoError::Format { .. }));
        assert!(matches!(try_read("NDims = 3\nDimSize = 2 2 2\n", &[]), IoError::Format { .. }));
        let mut z = zlib(&garbage);
        let n = z.len();
        z[n / 2..n - 4].iter_mut().for_each(|b| *b ^= 0x33);
        let text = "NDims = 3\nDimSize = 8 8 8\nElementType = MET_UCHAR\nCompressedData = True\nElementDataFile = LOCAL\n";
        assert!(read(&put(dir.path(), "z.mha", &[text.as_bytes(), &z].concat()), &Limits::default()).is_err());
        let e = try_read(
            "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = missing.raw\n",
            &[],
        );
        assert!(matches!(e, IoError::Io { .. }), "{e}");
    }

    #[test]
    fn metaimage_reads_shared_head_mr_volume() {
        let Some(p) = shared_file("mri/HeadMRVolume.mhd", "metaimage_reads_shared_head_mr_volume") else {
            return;
        };
        let v = read(&p, &Limits::default()).unwrap();
        assert_eq!((v.dims(), v.scalar_type()), ([48, 62, 42], ScalarType::U8));
        assert_eq!(v.geometry.spacing.to_array(), [4.0; 3]);
        assert_eq!(v.geometry.orientation_code(), "LPS");
        assert_eq!(raw_sum(&v), 3058332.0);
        assert_eq!(v.raw_range(), lumivol_core::Range { min: 0.0, max: 255.0 });
    }
}
