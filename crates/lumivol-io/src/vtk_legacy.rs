//! VTK legacy `.vtk` files holding `DATASET STRUCTURED_POINTS` with one scalar array.
//!
//! The layout follows "VTK File Formats" (VTK User's Guide, section "Simple Legacy Formats"):
//! the `# vtk DataFile Version x.x` line, a title line, `ASCII` or `BINARY`, then
//! `DATASET STRUCTURED_POINTS` with `DIMENSIONS`, `SPACING` (or the version-1 `ASPECT_RATIO`)
//! and `ORIGIN` in any order, then `POINT_DATA n` and `SCALARS name type [numComp]`, an
//! optional `LOOKUP_TABLE name`, and the values. BINARY data is big-endian, as the document
//! specifies. Keywords are matched case-insensitively.
//!
//! Supported: scalar types `unsigned_char`, `char`, `unsigned_short`, `short`,
//! `unsigned_int`, `int`, `float`, `double`, one component. Refused ([`IoError::Unsupported`]):
//! other datasets (`STRUCTURED_GRID`, `POLYDATA`, …), other types (`bit`, `long`, …), more
//! than one component, `FIELD` / `VECTORS` / … arrays before the scalars, cell data.
//!
//! VTK has no anatomical convention: the axes are taken as lumivol's LPS world axes (identity
//! direction). A negative spacing flips its axis's direction instead of failing.

use crate::files::read_file;
use crate::util::{bad, decode_voxels};
use crate::{IoError, Result};
use lumivol_core::{Geometry, Limits, ScalarType, Volume, VoxelData};
use std::path::Path;

const FORMAT: &str = "VTK legacy";

/// Reads a legacy VTK STRUCTURED_POINTS file.
pub fn read(path: &Path, limits: &Limits) -> Result<Volume> {
    parse(&read_file(path)?, limits)
}

/// Parses the bytes of a legacy VTK file.
pub(crate) fn parse(bytes: &[u8], limits: &Limits) -> Result<Volume> {
    let mut c = Cursor { b: bytes, pos: 0 };
    let version = c.line();
    if !version.to_ascii_lowercase().starts_with("# vtk datafile") {
        return Err(bad(FORMAT, "missing the \"# vtk DataFile Version\" line"));
    }
    let _title = c.line();
    let binary = match c.word()? {
        w if w.eq_ignore_ascii_case("ascii") => false,
        w if w.eq_ignore_ascii_case("binary") => true,
        w => return Err(bad(FORMAT, format!("expected ASCII or BINARY, found {w:?}"))),
    };
    let kw = c.word()?;
    let ds = c.word()?;
    if !kw.eq_ignore_ascii_case("dataset") {
        return Err(bad(FORMAT, format!("expected DATASET, found {kw:?}")));
    }
    if !ds.eq_ignore_ascii_case("structured_points") {
        return Err(IoError::Unsupported {
            format: FORMAT,
            msg: format!("dataset {ds} (only STRUCTURED_POINTS)"),
        });
    }
    let (mut dims, mut spacing, mut origin) = (None, [1.0; 3], [0.0; 3]);
    let npoints = loop {
        let kw = c.word()?.to_ascii_uppercase();
        match kw.as_str() {
            "DIMENSIONS" => {
                dims = Some([c.num::<usize>("DIMENSIONS")?, c.num("DIMENSIONS")?, c.num("DIMENSIONS")?])
            }
            "SPACING" | "ASPECT_RATIO" => spacing = [c.num(&kw)?, c.num(&kw)?, c.num(&kw)?],
            "ORIGIN" => origin = [c.num("ORIGIN")?, c.num("ORIGIN")?, c.num("ORIGIN")?],
            "POINT_DATA" => break c.num::<usize>("POINT_DATA")?,
            "CELL_DATA" | "FIELD" => {
                return Err(IoError::Unsupported { format: FORMAT, msg: format!("{kw} before POINT_DATA") })
            }
            _ => {
                return Err(bad(FORMAT, format!("unexpected keyword {kw:?} in the STRUCTURED_POINTS header")))
            }
        }
    };
    let dims = dims.ok_or_else(|| bad(FORMAT, "no DIMENSIONS before POINT_DATA"))?;
    let kw = c.word()?;
    if !kw.eq_ignore_ascii_case("scalars") {
        return Err(IoError::Unsupported { format: FORMAT, msg: format!("{kw} point data (only SCALARS)") });
    }
    // `SCALARS name type [numComp]` sits on one line; binary data may start with whitespace
    // bytes, so the rest of this header is read line by line.
    let rest = c.line();
    let parts: Vec<&str> = rest.split_whitespace().collect();
    let (ty_name, ncomp) = match parts.as_slice() {
        [_, ty] => (*ty, "1"),
        [_, ty, n] => (*ty, *n),
        _ => return Err(bad(FORMAT, format!("malformed SCALARS line {:?}", rest.trim()))),
    };
    let ty = scalar_type(ty_name)?;
    if ncomp != "1" {
        return Err(IoError::Unsupported { format: FORMAT, msg: format!("{ncomp} components (only 1)") });
    }
    let count = limits.check(dims, ty)?;
    if npoints != count {
        return Err(bad(FORMAT, format!("POINT_DATA {npoints} does not match DIMENSIONS {dims:?}")));
    }
    let data = if binary {
        if c.rest().get(..12).is_some_and(|s| s.eq_ignore_ascii_case(b"lookup_table")) {
            c.line();
        }
        decode_voxels(FORMAT, ty, c.rest(), count, false)?
    } else {
        if c.peek_word().is_some_and(|w| w.eq_ignore_ascii_case("lookup_table")) {
            c.word()?;
            c.word()?;
        }
        parse_ascii_voxels(FORMAT, ty, c.rest(), count)?
    };
    Ok(Volume::new(
        dims,
        data,
        geometry(spacing, origin, [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
    )?)
}

/// The legacy type names of the VTK File Formats document.
fn scalar_type(name: &str) -> Result<ScalarType> {
    Ok(match name.to_ascii_lowercase().as_str() {
        "unsigned_char" => ScalarType::U8,
        "char" | "signed_char" => ScalarType::I8,
        "unsigned_short" => ScalarType::U16,
        "short" => ScalarType::I16,
        "unsigned_int" => ScalarType::U32,
        "int" => ScalarType::I32,
        "float" => ScalarType::F32,
        "double" => ScalarType::F64,
        _ => return Err(IoError::Unsupported { format: FORMAT, msg: format!("scalar type {name:?}") }),
    })
}

/// Builds a [`Geometry`] from plain arrays (this crate does not name glam's types): `cols` are
/// the world directions of the index axes. A negative spacing flips that axis's direction.
pub(crate) fn geometry(spacing: [f64; 3], origin: [f64; 3], cols: [[f64; 3]; 3]) -> Geometry {
    let mut g = Geometry::default();
    for (i, c) in cols.iter().enumerate() {
        let sign = if spacing[i] < 0.0 { -1.0 } else { 1.0 };
        let col = g.direction.col_mut(i);
        (col.x, col.y, col.z) = (sign * c[0], sign * c[1], sign * c[2]);
        g.spacing[i] = spacing[i].abs();
        g.origin[i] = origin[i];
    }
    g
}

/// Parses `count` whitespace-separated values of `ty` from ASCII text (the VTK ASCII
/// encodings). Integers must be in range for the type; extra text after them is ignored. The
/// buffer grows with the values actually found: it never reserves more than the text can hold
/// (a value and a separator take at least two bytes), whatever `count` the header claims.
pub(crate) fn parse_ascii_voxels(
    format: &'static str,
    ty: ScalarType,
    text: &[u8],
    count: usize,
) -> Result<VoxelData> {
    let mut words = text.split(|b| b.is_ascii_whitespace()).filter(|w| !w.is_empty());
    let room = count.min(text.len() / 2 + 1);
    fn ints<T: TryFrom<i64>>(
        format: &'static str,
        words: &mut dyn Iterator<Item = &[u8]>,
        count: usize,
        room: usize,
    ) -> Result<Vec<T>> {
        let mut v = Vec::with_capacity(room);
        for i in 0..count {
            let w = words.next().ok_or_else(|| missing(format, count, i))?;
            let x = std::str::from_utf8(w).ok().and_then(|s| s.parse::<i64>().ok());
            v.push(x.and_then(|x| T::try_from(x).ok()).ok_or_else(|| bad_value(format, w))?);
        }
        Ok(v)
    }
    /// Values parsed as f64 and stored with `conv` (f32 values are rounded from the f64, one at
    /// a time, with no f64 copy of the whole array).
    fn floats<T>(
        format: &'static str,
        words: &mut dyn Iterator<Item = &[u8]>,
        count: usize,
        room: usize,
        conv: fn(f64) -> T,
    ) -> Result<Vec<T>> {
        let mut v = Vec::with_capacity(room);
        for i in 0..count {
            let w = words.next().ok_or_else(|| missing(format, count, i))?;
            let x: f64 = std::str::from_utf8(w)
                .ok()
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| bad_value(format, w))?;
            v.push(conv(x));
        }
        Ok(v)
    }
    let w = &mut words;
    Ok(match ty {
        ScalarType::U8 => VoxelData::U8(ints(format, w, count, room)?.into()),
        ScalarType::I8 => VoxelData::I8(ints(format, w, count, room)?.into()),
        ScalarType::U16 => VoxelData::U16(ints(format, w, count, room)?.into()),
        ScalarType::I16 => VoxelData::I16(ints(format, w, count, room)?.into()),
        ScalarType::U32 => VoxelData::U32(ints(format, w, count, room)?.into()),
        ScalarType::I32 => VoxelData::I32(ints(format, w, count, room)?.into()),
        ScalarType::F32 => VoxelData::F32(floats(format, w, count, room, |x| x as f32)?.into()),
        ScalarType::F64 => VoxelData::F64(floats(format, w, count, room, |x| x)?.into()),
    })
}

fn missing(format: &'static str, count: usize, found: usize) -> IoError {
    bad(format, format!("ASCII data is truncated: {count} values expected, {found} found"))
}

fn bad_value(format: &'static str, w: &[u8]) -> IoError {
    let s = String::from_utf8_lossy(&w[..w.len().min(32)]).into_owned();
    bad(format, format!("ASCII data: {s:?} is not a value of the declared type"))
}

/// A read position in the file's bytes.
struct Cursor<'a> {
    b: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn rest(&self) -> &'a [u8] {
        self.b.get(self.pos..).unwrap_or(&[])
    }

    /// The rest of the current line (without the newline), moving past the newline.
    fn line(&mut self) -> String {
        let rest = self.rest();
        let end = rest.iter().position(|&b| b == b'\n').unwrap_or(rest.len());
        self.pos += (end + 1).min(rest.len());
        String::from_utf8_lossy(&rest[..end]).trim_end_matches('\r').to_string()
    }

    fn peek_word(&self) -> Option<&'a str> {
        let rest = self.rest();
        let start = rest.iter().position(|b| !b.is_ascii_whitespace())?;
        let len = rest[start..].iter().position(|b| b.is_ascii_whitespace()).unwrap_or(rest.len() - start);
        std::str::from_utf8(&rest[start..start + len]).ok()
    }

    /// The next whitespace-separated word of the header.
    fn word(&mut self) -> Result<&'a str> {
        let rest = self.rest();
        let start = rest.iter().position(|b| !b.is_ascii_whitespace());
        let start = start.ok_or_else(|| bad(FORMAT, "header ends before the data"))?;
        let len = rest[start..].iter().position(|b| b.is_ascii_whitespace()).unwrap_or(rest.len() - start);
        self.pos += start + len;
        std::str::from_utf8(&rest[start..start + len]).map_err(|_| bad(FORMAT, "header is not text"))
    }

    fn num<T: std::str::FromStr>(&mut self, what: &str) -> Result<T> {
        let w = self.word()?;
        w.parse().map_err(|_| bad(FORMAT, format!("{what}: cannot parse {w:?}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: Limits = Limits { max_voxels: 1 << 31, max_bytes: 8 << 30 };

    fn header(fmt: &str, ty: &str, extra: &str) -> String {
        format!(
            "# vtk DataFile Version 3.0\nsome title\n{fmt}\nDATASET STRUCTURED_POINTS\nORIGIN 1 2 3\n\
             DIMENSIONS 3 2 2\nSPACING 0.5 -2 4\nPOINT_DATA 12\nSCALARS density {ty}{extra}\nLOOKUP_TABLE default\n"
        )
    }

    fn check_shape(v: &Volume) {
        assert_eq!(v.dims(), [3, 2, 2]);
        assert_eq!(v.geometry.spacing.to_array(), [0.5, 2.0, 4.0]);
        assert_eq!(v.geometry.origin.to_array(), [1.0, 2.0, 3.0]);
        assert_eq!(v.geometry.direction.col(1).to_array(), [0.0, -1.0, 0.0]);
    }

    #[test]
    fn vtk_ascii_round_trip() {
        let text = header("ASCII", "short", " 1") + "-5 0 1 2 3 4\n5 6 7 8 9 32767\n";
        let v = parse(text.as_bytes(), &L).unwrap();
        check_shape(&v);
        assert_eq!(v.data(), &VoxelData::I16(vec![-5, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 32767].into()));
        let text =
            header("ascii", "double", "").replace("DATASET STRUCTURED_POINTS", "dataset structured_points");
        let v = parse((text + "0.5 1e3 2 3 4 5 6 7 8 9 10 -11.25").as_bytes(), &L).unwrap();
        assert_eq!(v.value(2, 1, 1), -11.25);
        assert_eq!(v.value(1, 0, 0), 1000.0);
    }

    #[test]
    fn vtk_binary_round_trip_is_big_endian() {
        let vals: Vec<f32> = (0..12).map(|i| i as f32 * 1.5 - 3.0).collect();
        let mut bytes = header("BINARY", "float", "").into_bytes();
        bytes.extend(vals.iter().flat_map(|x| x.to_be_bytes()));
        let v = parse(&bytes, &L).unwrap();
        check_shape(&v);
        assert_eq!(v.data(), &VoxelData::F32(vals.into()));
        // u16 whose first data byte is whitespace (0x0a), without a LOOKUP_TABLE line.
        let mut bytes =
            header("BINARY", "unsigned_short", "").replace("LOOKUP_TABLE default\n", "").into_bytes();
        bytes.extend((0..12u16).flat_map(|i| (0x0a00 + i).to_be_bytes()));
        let v = parse(&bytes, &L).unwrap();
        assert_eq!(v.value(0, 0, 0), 2560.0);
        assert_eq!(v.value(2, 1, 1), 2571.0);
    }

    #[test]
    fn vtk_bad_input_is_an_error() {
        let mut bytes = header("BINARY", "int", "").into_bytes();
        bytes.extend([0u8; 47]);
        assert!(matches!(parse(&bytes, &L), Err(IoError::Truncated { expected: 48, found: 47, .. })));
        let e = parse((header("ASCII", "int", "") + "1 2 3").as_bytes(), &L).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        let e = parse((header("ASCII", "unsigned_char", "") + "1 2 3 4 5 6 7 8 9 10 11 256").as_bytes(), &L);
        assert!(matches!(e, Err(IoError::Format { .. })));
        let e = parse(header("BINARY", "bit", "").as_bytes(), &L);
        assert!(matches!(e, Err(IoError::Unsupported { .. })));
        let e = parse(header("BINARY", "float", " 3").as_bytes(), &L);
        assert!(matches!(e, Err(IoError::Unsupported { .. })));
        let huge = header("BINARY", "float", "")
            .replace("DIMENSIONS 3 2 2", "DIMENSIONS 100000 100000 100000")
            .replace("POINT_DATA 12", "POINT_DATA 1000000000000000");
        let e = parse(huge.as_bytes(), &L).unwrap_err();
        assert!(e.to_string().contains("limit"), "{e}");
        let e = parse(header("BINARY", "float", "").replace("POINT_DATA 12", "POINT_DATA 13").as_bytes(), &L);
        assert!(matches!(e, Err(IoError::Format { .. })));
        let e = parse(header("BINARY", "float", "").replace("STRUCTURED_POINTS", "POLYDATA").as_bytes(), &L);
        assert!(matches!(e, Err(IoError::Unsupported { .. })));
        for garbage in
            [&b""[..], b"\x00\xff\x13garbage", b"# vtk DataFile Version 2.0\n", b"# vtk DataFile\nt\nASCII\n"]
        {
            assert!(matches!(parse(garbage, &L), Err(IoError::Format { .. })), "{garbage:?}");
        }
        // Every prefix of a valid file fails cleanly.
        let mut good = header("BINARY", "unsigned_char", "").into_bytes();
        good.extend(0..12u8);
        assert!(parse(&good, &L).is_ok());
        for n in 0..good.len() {
            assert!(parse(&good[..n], &L).is_err(), "prefix {n}");
        }
    }

    #[test]
    fn vtk_real_iron_protein() {
        let Some(p) = crate::testdata::shared_file("sim/ironProt.vtk", "vtk_real_iron_protein") else {
            return;
        };
        let v = read(&p, &Limits::default()).unwrap();
        assert_eq!(v.dims(), [68, 68, 68]);
        assert_eq!(v.scalar_type(), ScalarType::U8);
        assert_eq!(v.geometry.spacing.to_array(), [1.0; 3]);
        let r = v.raw_range();
        assert_eq!((r.min, r.max), (0.0, 255.0));
        // Reference facts computed from the file's bytes with Python.
        let sum: u64 = match v.data() {
            VoxelData::U8(d) => d.iter().map(|&x| x as u64).sum(),
            _ => unreachable!(),
        };
        assert_eq!(sum, 4131089);
        assert_eq!(v.value(34, 34, 34), 131.0);
    }
}
