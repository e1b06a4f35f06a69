//! Raw voxel files whose layout is given by the user ([`RawSpec`], e.g. `--raw-dims`), plus the
//! geometry helper the header readers share.
//!
//! A raw file is `header_bytes` bytes of anything followed by `nx·ny·nz` voxels, x fastest, in
//! one [`ScalarType`] and byte order. A gzip-compressed file (detected by its magic number) is
//! inflated first, at most `header_bytes + voxels·size` bytes, and `header_bytes` are skipped in
//! the inflated stream. An uncompressed file must hold exactly `header_bytes + voxels·size`
//! bytes: fewer is [`IoError::Truncated`], more is a format error (a wrong `--raw-dims` or type
//! is far likelier than trailing garbage). The geometry is axis-aligned with the given spacing
//! and origin zero.

use crate::files::{open_regular, read_file};
use crate::stream::{inflate_into, inflate_reserve, Voxels};
use crate::util::{bad, is_gzip, parse_numbers};
use crate::{IoError, Result};
use lumivol_core::{Geometry, Limits, ScalarType, Volume, VoxelData};
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

const FORMAT: &str = "raw";

/// The layout of a raw file, given on the command line.
#[derive(Debug, Clone, PartialEq)]
pub struct RawSpec {
    /// Voxels along x, y, z (x varies fastest in the file).
    pub dims: [usize; 3],
    /// The stored voxel type.
    pub scalar_type: ScalarType,
    /// Voxel spacing in mm along x, y, z.
    pub spacing: [f64; 3],
    /// Byte order of multi-byte voxels.
    pub little_endian: bool,
    /// Bytes to skip before the voxels (after inflation, for a gzip file).
    pub header_bytes: u64,
}

impl RawSpec {
    /// A spec with spacing 1, little-endian voxels and no header.
    pub fn new(dims: [usize; 3], scalar_type: ScalarType) -> RawSpec {
        RawSpec { dims, scalar_type, spacing: [1.0; 3], little_endian: true, header_bytes: 0 }
    }
}

/// Reads a raw volume laid out as `spec` says (see the module docs).
pub fn read(path: &Path, spec: &RawSpec, limits: &Limits) -> Result<Volume> {
    let ty = spec.scalar_type;
    let count = limits.check(spec.dims, ty)?;
    let need = count as u64 * ty.size() as u64;
    let total = need
        .checked_add(spec.header_bytes)
        .ok_or_else(|| bad(FORMAT, format!("header size {} is too large", spec.header_bytes)))?;
    let (mut file, len) = open_regular(path)?;
    let io = |err| IoError::Io { path: path.to_path_buf(), err };
    let mut magic = Vec::with_capacity(2);
    file.by_ref().take(2).read_to_end(&mut magic).map_err(io)?;
    // A raw file that happens to start with 0x1f 0x8b and has exactly the right size is raw.
    if is_gzip(&magic) && len != total {
        drop(file);
        let compressed = read_file(path)?;
        let mut out =
            Voxels::new(FORMAT, ty, count, inflate_reserve(compressed.len(), ty), spec.little_endian);
        inflate_into(&mut out, &compressed, false, spec.header_bytes, count)?;
        return volume(spec, out.finish()?);
    }
    if len < total {
        return Err(IoError::Truncated {
            format: FORMAT,
            expected: need,
            found: len.saturating_sub(spec.header_bytes),
        });
    }
    if len > total {
        return Err(bad(
            FORMAT,
            format!(
                "{}: file has {len} bytes but {}x{}x{} {} voxels{} need exactly {total}; check the dimensions, type and header size",
                path.display(),
                spec.dims[0],
                spec.dims[1],
                spec.dims[2],
                ty.name(),
                if spec.header_bytes > 0 { format!(" after a {}-byte header", spec.header_bytes) } else { String::new() },
            ),
        ));
    }
    file.seek(SeekFrom::Start(spec.header_bytes)).map_err(io)?;
    let mut out = Voxels::new(FORMAT, ty, count, count, spec.little_endian);
    out.read(&mut file.take(need), count).map_err(io)?;
    volume(spec, out.finish()?)
}

/// The volume of `data` with the spec's dims and an axis-aligned geometry of its spacing.
fn volume(spec: &RawSpec, data: VoxelData) -> Result<Volume> {
    let geometry = Geometry { spacing: spec.spacing.into(), ..Default::default() };
    Ok(Volume::new(spec.dims, data, geometry)?)
}

// Helpers the header readers (NIfTI, NRRD, MetaImage) share.

/// Builds a [`Geometry`] from index-axis vectors and an origin, without naming glam's types
/// (this crate does not depend on glam): `axes[j]` is the world offset (mm, LPS) of one step
/// along index axis j, i.e. column j of `D·diag(spacing)`. Spacing is each vector's length and
/// direction its unit vector. `format` names the reader in errors.
pub(crate) fn geometry_from_axes(
    format: &'static str,
    axes: [[f64; 3]; 3],
    origin: [f64; 3],
) -> Result<Geometry> {
    let mut g = Geometry::default();
    for (j, a) in axes.iter().enumerate() {
        let len = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        if !len.is_finite() || len <= 0.0 {
            return Err(bad(format, format!("index axis {j} has a zero or non-finite step {a:?}")));
        }
        let col = g.direction.col_mut(j);
        (col.x, col.y, col.z) = (a[0] / len, a[1] / len, a[2] / len);
        g.spacing[j] = len;
    }
    if origin.iter().any(|v| !v.is_finite()) {
        return Err(bad(format, format!("origin {origin:?} is not finite")));
    }
    g.origin = origin.into();
    Ok(g)
}

/// Parses `count` voxels of `ty` from whitespace- (or comma-) separated text. Too few values is
/// [`IoError::Truncated`]; a value that does not parse as `ty` is a format error.
pub(crate) fn parse_ascii(
    format: &'static str,
    ty: ScalarType,
    text: &[u8],
    count: usize,
) -> Result<VoxelData> {
    fn take<T: std::str::FromStr>(
        format: &'static str,
        text: &[u8],
        count: usize,
        size: usize,
    ) -> Result<Vec<T>> {
        let mut words = text.split(|b| b.is_ascii_whitespace() || *b == b',').filter(|w| !w.is_empty());
        let mut v = Vec::with_capacity(count.min(text.len() / 2 + 1));
        for i in 0..count {
            let w = words.next().ok_or(IoError::Truncated {
                format,
                expected: (count * size) as u64,
                found: (i * size) as u64,
            })?;
            let s = std::str::from_utf8(w).unwrap_or("");
            let shown = String::from_utf8_lossy(&w[..w.len().min(20)]).into_owned();
            v.push(
                s.parse().map_err(|_| bad(format, format!("ASCII value {shown:?} is not a valid voxel")))?,
            );
        }
        Ok(v)
    }
    let s = ty.size();
    Ok(match ty {
        ScalarType::U8 => VoxelData::U8(take(format, text, count, s)?.into()),
        ScalarType::I8 => VoxelData::I8(take(format, text, count, s)?.into()),
        ScalarType::U16 => VoxelData::U16(take(format, text, count, s)?.into()),
        ScalarType::I16 => VoxelData::I16(take(format, text, count, s)?.into()),
        ScalarType::U32 => VoxelData::U32(take(format, text, count, s)?.into()),
        ScalarType::I32 => VoxelData::I32(take(format, text, count, s)?.into()),
        ScalarType::F32 => VoxelData::F32(take(format, text, count, s)?.into()),
        ScalarType::F64 => VoxelData::F64(take(format, text, count, s)?.into()),
    })
}

/// The names `fmt` expands to for `<min> <max> <step>` (NRRD "data file" and MetaImage
/// "ElementDataFile" format-string forms), at most 2²⁰ of them.
pub(crate) fn numbered_files(format: &'static str, fmt: &str, range: &[&str]) -> Result<Vec<String>> {
    let nums: Vec<i64> = parse_numbers(format, "data file range", &range.join(" "))?;
    let &[min, max, step] = nums.as_slice() else {
        return Err(bad(format, format!("data file range {range:?} is not <min> <max> <step>")));
    };
    let too_long =
        || bad(format, format!("data file range {min} {max} {step} is empty, endless or too long"));
    // Checked throughout: a hostile range such as `i64::MAX -1 -1` overflows `(max − min)/step`.
    let n = max
        .checked_sub(min)
        .filter(|d| step != 0 && d.signum() * step.signum() >= 0)
        .and_then(|d| d.checked_div(step))
        .and_then(|q| q.checked_add(1));
    match n {
        Some(n) if n <= 1 << 20 => (0..n)
            .map(|k| {
                let v = k.checked_mul(step).and_then(|o| min.checked_add(o)).ok_or_else(too_long)?;
                printf_int(format, fmt, v)
            })
            .collect(),
        _ => Err(too_long()),
    }
}

/// Expands the one `%d`-style conversion (`%d`, `%i`, `%u`, with `0` flag and width) in `fmt`.
fn printf_int(format: &'static str, fmt: &str, v: i64) -> Result<String> {
    let unsupported = || IoError::Unsupported { format, msg: format!("data file format {fmt:?}") };
    let (pre, rest) = fmt.split_once('%').ok_or_else(unsupported)?;
    let zero = rest.starts_with('0');
    let width_len = rest.find(|c: char| !c.is_ascii_digit()).ok_or_else(unsupported)?;
    let width: usize =
        if width_len == 0 { 0 } else { rest[..width_len].parse().map_err(|_| unsupported())? };
    let post = rest[width_len..].strip_prefix(['d', 'i', 'u']).ok_or_else(unsupported)?;
    if post.contains('%') || width > 32 {
        return Err(unsupported());
    }
    let num = if zero { format!("{v:0width$}") } else { format!("{v:width$}") };
    Ok(format!("{pre}{num}{post}"))
}

/// Test helpers shared by the readers' unit tests.
#[cfg(test)]
pub(crate) mod test_util {
    use lumivol_core::{Geometry, ScalarType, Volume, VoxelData};
    use std::path::{Path, PathBuf};

    /// A geometry from spacing, origin and direction columns (made unit here).
    pub(crate) fn geom(spacing: [f64; 3], origin: [f64; 3], cols: [[f64; 3]; 3]) -> Geometry {
        let axes = std::array::from_fn(|j| {
            let n = cols[j].iter().map(|v| v * v).sum::<f64>().sqrt();
            cols[j].map(|v| v / n * spacing[j])
        });
        super::geometry_from_axes("test", axes, origin).unwrap()
    }

    /// An oblique geometry: 30° about z, z flipped, anisotropic spacing, off-centre origin.
    pub(crate) fn oblique() -> Geometry {
        let (s, c) = 30f64.to_radians().sin_cos();
        geom([0.5, 1.25, 3.0], [-12.5, 40.25, 7.0], [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, -1.0]])
    }

    /// A volume of `ty` whose voxels spread over the type's range (negatives for signed types).
    pub(crate) fn sample(ty: ScalarType, dims: [usize; 3]) -> Volume {
        let n = dims.iter().product::<usize>();
        let k = |i: usize| (i as u64).wrapping_mul(2654435761);
        let data = match ty {
            ScalarType::U8 => VoxelData::U8((0..n).map(|i| k(i) as u8).collect()),
            ScalarType::I8 => VoxelData::I8((0..n).map(|i| k(i) as i8).collect()),
            ScalarType::U16 => VoxelData::U16((0..n).map(|i| k(i) as u16).collect()),
            ScalarType::I16 => VoxelData::I16((0..n).map(|i| k(i) as i16).collect()),
            ScalarType::U32 => VoxelData::U32((0..n).map(|i| k(i) as u32).collect()),
            ScalarType::I32 => VoxelData::I32((0..n).map(|i| k(i) as i32).collect()),
            ScalarType::F32 => VoxelData::F32((0..n).map(|i| (i as f32 - 7.3) * 0.37).collect()),
            ScalarType::F64 => VoxelData::F64((0..n).map(|i| (i as f64 - 7.3) * 1e-3 + 1e10).collect()),
        };
        Volume::new(dims, data, oblique()).unwrap()
    }

    /// Every scalar type.
    pub(crate) const TYPES: [ScalarType; 8] = [
        ScalarType::U8,
        ScalarType::I8,
        ScalarType::U16,
        ScalarType::I16,
        ScalarType::U32,
        ScalarType::I32,
        ScalarType::F32,
        ScalarType::F64,
    ];

    /// Asserts two geometries agree within `tol` (absolute, per component).
    pub(crate) fn assert_geometry_close(a: &Geometry, b: &Geometry, tol: f64) {
        let close = |x: &[f64], y: &[f64]| x.iter().zip(y).all(|(p, q)| (p - q).abs() <= tol);
        assert!(
            close(&a.spacing.to_array(), &b.spacing.to_array()),
            "spacing {:?} vs {:?}",
            a.spacing,
            b.spacing
        );
        assert!(close(&a.origin.to_array(), &b.origin.to_array()), "origin {:?} vs {:?}", a.origin, b.origin);
        assert!(
            close(&a.direction.to_cols_array(), &b.direction.to_cols_array()),
            "direction {:?} vs {:?}",
            a.direction,
            b.direction
        );
    }

    /// World position of voxel `i` as an array.
    pub(crate) fn world(g: &Geometry, i: [f64; 3]) -> [f64; 3] {
        g.index_to_world(i.into()).to_array()
    }

    /// Asserts `a` is within `tol` of `b`.
    pub(crate) fn assert_close(a: [f64; 3], b: [f64; 3], tol: f64) {
        assert!(a.iter().zip(&b).all(|(p, q)| (p - q).abs() <= tol), "{a:?} vs {b:?}");
    }

    /// Writes `bytes` to `dir/name`.
    pub(crate) fn put(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }

    /// Gzip-compresses `bytes`.
    pub(crate) fn gz(bytes: &[u8]) -> Vec<u8> {
        use std::io::Write;
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(bytes).unwrap();
        e.finish().unwrap()
    }

    /// Sum of the raw voxel values.
    pub(crate) fn raw_sum(v: &Volume) -> f64 {
        (0..v.voxel_count()).map(|i| v.data().get_f64(i)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::test_util::*;
    use super::*;

    #[test]
    fn raw_spec_new_defaults() {
        let s = RawSpec::new([2, 3, 4], ScalarType::U16);
        assert_eq!((s.spacing, s.little_endian, s.header_bytes), ([1.0; 3], true, 0));
    }

    #[test]
    fn raw_reads_big_endian_with_header_and_spacing_plain_and_gzip() {
        let dir = tempfile::tempdir().unwrap();
        let vals: Vec<i16> = (0..24).map(|i| (i * 1000 - 9000) as i16).collect();
        let mut bytes = b"HEADER".to_vec();
        bytes.extend(vals.iter().flat_map(|v| v.to_be_bytes()));
        let spec = RawSpec {
            spacing: [0.5, 2.0, 3.0],
            little_endian: false,
            header_bytes: 6,
            ..RawSpec::new([4, 3, 2], ScalarType::I16)
        };
        for (name, b) in [("v.raw", bytes.clone()), ("v.raw.gz", gz(&bytes))] {
            let v = read(&put(dir.path(), name, &b), &spec, &Limits::default()).unwrap();
            assert_eq!(v.data(), &VoxelData::I16(vals.clone().into()), "{name}");
            assert_eq!(v.geometry.spacing.to_array(), [0.5, 2.0, 3.0]);
            assert_eq!(v.dims(), [4, 3, 2]);
        }
    }

    #[test]
    fn raw_refuses_wrong_sizes_and_huge_specs() {
        let dir = tempfile::tempdir().unwrap();
        let spec = RawSpec::new([4, 4, 4], ScalarType::U16);
        let short = put(dir.path(), "short.raw", &[1u8; 127]);
        let e = read(&short, &spec, &Limits::default()).unwrap_err();
        assert!(matches!(e, IoError::Truncated { expected: 128, found: 127, .. }), "{e}");
        let long = put(dir.path(), "long.raw", &[1u8; 130]);
        let e = read(&long, &spec, &Limits::default()).unwrap_err();
        assert!(matches!(e, IoError::Format { .. }) && e.to_string().contains("130"), "{e}");
        let short_gz = put(dir.path(), "short.raw.gz", &gz(&[1u8; 100]));
        assert!(matches!(read(&short_gz, &spec, &Limits::default()).unwrap_err(), IoError::Truncated { .. }));
        // A longer gzip stream is an error too, as a longer plain file is.
        let long_gz = put(dir.path(), "long.raw.gz", &gz(&[1u8; 200]));
        let e = read(&long_gz, &spec, &Limits::default()).unwrap_err();
        assert!(e.to_string().contains("more than the 128 bytes"), "{e}");
        let huge = RawSpec::new([100000; 3], ScalarType::U8);
        let e = read(&short, &huge, &Limits::default()).unwrap_err();
        assert!(e.to_string().contains("limit"), "{e}");
        let missing = read(&dir.path().join("none.raw"), &spec, &Limits::default()).unwrap_err();
        assert!(matches!(missing, IoError::Io { .. }));
    }

    #[test]
    fn raw_helpers_expand_names_and_parse_ascii() {
        let n = numbered_files("t", "s%03d.raw", &["8", "12", "2"]).unwrap();
        assert_eq!(n, ["s008.raw", "s010.raw", "s012.raw"]);
        assert_eq!(numbered_files("t", "a%d", &["3", "1", "-1"]).unwrap(), ["a3", "a2", "a1"]);
        assert!(numbered_files("t", "a%d", &["1", "3", "-1"]).is_err());
        assert!(numbered_files("t", "a%d", &["1", "3", "0"]).is_err());
        assert!(numbered_files("t", "a%s", &["1", "3", "1"]).is_err());
        assert!(numbered_files("t", "a%d", &["-9223372036854775808", "9223372036854775807", "1"]).is_err());
        let v = parse_ascii("t", ScalarType::I8, b" -3 4,\n 127 ", 3).unwrap();
        assert_eq!(v, VoxelData::I8(vec![-3, 4, 127].into()));
        assert!(matches!(parse_ascii("t", ScalarType::I8, b"1 2", 3), Err(IoError::Truncated { .. })));
        assert!(matches!(parse_ascii("t", ScalarType::U8, b"1 256 2", 3), Err(IoError::Format { .. })));
        assert_eq!(
            parse_ascii("t", ScalarType::F64, b"1e3 -0.5", 2).unwrap(),
            VoxelData::F64(vec![1e3, -0.5].into())
        );
    }
}
