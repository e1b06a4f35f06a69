//! NIfTI-1 single-file volumes (`.nii`, `.nii.gz`): reader and writer.
//!
//! Field offsets and meanings follow the NIfTI-1 header (`nifti1.h`, the 348-byte
//! `nifti_1_header`): `sizeof_hdr` (0), `dim[8]` (40), `datatype` (70), `pixdim[8]` (76),
//! `vox_offset` (108), `scl_slope`/`scl_inter` (112/116), `xyzt_units` (123), `qform_code`/
//! `sform_code` (252/254), `quatern_b..d` and `qoffset_x..z` (256–276), `srow_x/y/z` (280–324),
//! `magic` (344, `"n+1\0"` for a single file).
//!
//! What the reader does:
//! - gzip is detected by its magic number, whatever the extension; after [`Limits::check`] the
//!   stream is inflated straight into the voxels, and must end at `vox_offset + voxels·size`,
//!   the size the header implies (a longer stream is a format error).
//! - Byte order is found from `sizeof_hdr` (348 read little- or big-endian), as the spec says.
//! - Datatypes 2 (u8), 256 (i8), 4 (i16), 512 (u16), 8 (i32), 768 (u32), 16 (f32), 64 (f64);
//!   others (binary, complex, RGB, 64-bit ints, float128) are [`IoError::Unsupported`].
//! - `dim[0]` 3, or 4 with `dim[4] == 1`, or 2 (then nz = 1). Time series and higher are refused.
//! - `vox_offset` is honoured (0, which some writers put, means 352).
//! - `scl_slope`/`scl_inter` become the volume's [`Rescale`] (slope 0 or NaN: no scaling).
//! - Orientation ("ORIENTATION AND LOCATION IN SPACE" in `nifti1.h`): method 3 (sform, when
//!   `sform_code > 0` and the matrix is invertible), else method 2 (qform quaternion with `qfac =
//!   pixdim[0]`, when `qform_code > 0`), else method 1 (`pixdim` scaling only). Spatial units in
//!   `xyzt_units` (metres, microns) are converted to millimetres. NIfTI's world is RAS: the
//!   affine is converted to LPS (`diag(-1,-1,1)·A`) and then split into spacing (column norms),
//!   direction (unit columns) and origin.
//!
//! Not read: NIfTI-2 (`sizeof_hdr` 540), the two-file `.hdr`/`.img` form (`"ni1"`), header
//! extensions (skipped with `vox_offset`), intent codes.

use crate::files::read_file;
use crate::raw::geometry_from_axes;
use crate::stream::{inflate_into, inflate_reserve, Voxels};
use crate::util::{bad, decode_voxels, gunzip, is_gzip};
use crate::{IoError, Result};
use lumivol_core::{Geometry, Limits, Rescale, ScalarType, Volume};
use std::io::Write;
use std::path::Path;

const FORMAT: &str = "NIfTI";
const HEADER_SIZE: usize = 348;
/// Where the voxels start in a single file without extensions (header + 4 extension bytes).
const MIN_VOX_OFFSET: usize = 352;

/// NIfTI datatype codes (`NIFTI_TYPE_*` in `nifti1.h`) of the types lumivol stores.
fn scalar_type(code: i16) -> Option<ScalarType> {
    Some(match code {
        2 => ScalarType::U8,
        256 => ScalarType::I8,
        4 => ScalarType::I16,
        512 => ScalarType::U16,
        8 => ScalarType::I32,
        768 => ScalarType::U32,
        16 => ScalarType::F32,
        64 => ScalarType::F64,
        _ => return None,
    })
}

fn type_code(ty: ScalarType) -> i16 {
    match ty {
        ScalarType::U8 => 2,
        ScalarType::I8 => 256,
        ScalarType::I16 => 4,
        ScalarType::U16 => 512,
        ScalarType::I32 => 8,
        ScalarType::U32 => 768,
        ScalarType::F32 => 16,
        ScalarType::F64 => 64,
    }
}

/// The 348 header bytes with their byte order.
struct Header<'a> {
    b: &'a [u8],
    le: bool,
}

impl Header<'_> {
    fn i16(&self, off: usize) -> i16 {
        let a = [self.b[off], self.b[off + 1]];
        if self.le {
            i16::from_le_bytes(a)
        } else {
            i16::from_be_bytes(a)
        }
    }
    fn f32(&self, off: usize) -> f64 {
        let a = [self.b[off], self.b[off + 1], self.b[off + 2], self.b[off + 3]];
        f64::from(if self.le { f32::from_le_bytes(a) } else { f32::from_be_bytes(a) })
    }
    fn f32s<const N: usize>(&self, off: usize) -> [f64; N] {
        std::array::from_fn(|i| self.f32(off + 4 * i))
    }
}

/// Finds the byte order from `sizeof_hdr`, or says why these bytes are not a NIfTI-1 header.
fn byte_order(b: &[u8]) -> Result<bool> {
    if b.len() < HEADER_SIZE {
        return Err(bad(FORMAT, format!("{} bytes, shorter than the 348-byte header", b.len())));
    }
    let a = [b[0], b[1], b[2], b[3]];
    let (le, be) = (i32::from_le_bytes(a), i32::from_be_bytes(a));
    let le = match (le, be) {
        (348, _) => true,
        (_, 348) => false,
        (540, _) | (_, 540) => {
            return Err(IoError::Unsupported { format: FORMAT, msg: "NIfTI-2 headers are not read".into() })
        }
        _ => return Err(bad(FORMAT, format!("sizeof_hdr is {le}, not 348: not a NIfTI-1 file"))),
    };
    match &b[344..348] {
        b"n+1\0" => Ok(le),
        b"ni1\0" => Err(IoError::Unsupported {
            format: FORMAT,
            msg: "two-file NIfTI (.hdr/.img) is not read; convert it to a single .nii".into(),
        }),
        m => Err(bad(FORMAT, format!("magic {:?} is not \"n+1\"", String::from_utf8_lossy(m)))),
    }
}

/// Reads a NIfTI-1 `.nii` or `.nii.gz` file (see the module docs for what is supported).
pub fn read(path: &Path, limits: &Limits) -> Result<Volume> {
    let file = read_file(path)?;
    let gz = is_gzip(&file);
    let inflated_head;
    let head: &[u8] = if gz {
        inflated_head = gunzip(&file, MIN_VOX_OFFSET as u64, FORMAT)?;
        &inflated_head
    } else {
        &file
    };
    let le = byte_order(head)?;
    let h = Header { b: &head[..HEADER_SIZE], le };

    let dim: [i16; 8] = std::array::from_fn(|i| h.i16(40 + 2 * i));
    let dims = volume_dims(&dim)?;
    let code = h.i16(70);
    let ty = scalar_type(code).ok_or_else(|| IoError::Unsupported {
        format: FORMAT,
        msg: format!("datatype {code} (only u8, i8, i16, u16, i32, u32, f32, f64 are read)"),
    })?;
    let count = limits.check(dims, ty)?;
    let vox = h.f32(108);
    if !vox.is_finite() || vox < 0.0 || vox.fract() != 0.0 || vox > 1e15 {
        return Err(bad(FORMAT, format!("vox_offset {vox} is not a byte offset")));
    }
    let offset = if vox == 0.0 { MIN_VOX_OFFSET } else { vox as usize };
    if offset < MIN_VOX_OFFSET {
        return Err(bad(FORMAT, format!("vox_offset {offset} lies inside the 352-byte header")));
    }
    let geometry = geometry(&h)?;
    let (slope, inter) = (h.f32(112), h.f32(116));

    let voxels = if gz {
        // Inflated straight into the voxels: no inflated copy beside them.
        let mut out = Voxels::new(FORMAT, ty, count, inflate_reserve(file.len(), ty), le);
        inflate_into(&mut out, &file, false, offset as u64, count)?;
        out.finish()?
    } else {
        decode_voxels(FORMAT, ty, file.get(offset..).unwrap_or(&[]), count, le)?
    };
    let vol = Volume::new(dims, voxels, geometry)?;
    if slope == 0.0 || slope.is_nan() {
        return Ok(vol);
    }
    let intercept = if inter.is_finite() { inter } else { 0.0 };
    Ok(vol.with_rescale(Rescale { slope, intercept })?)
}

/// The three volume dims from `dim[]`, refusing time series and malformed counts.
fn volume_dims(dim: &[i16; 8]) -> Result<[usize; 3]> {
    let n = dim[0];
    if !(1..=7).contains(&n) {
        return Err(bad(FORMAT, format!("dim[0] is {n}, not 1..7")));
    }
    let used = &dim[1..=n as usize];
    if let Some(d) = used.iter().find(|&&d| d < 1) {
        return Err(bad(FORMAT, format!("dimension {d} in dim {:?} is not positive", &dim[..=n as usize])));
    }
    match n {
        2 => Ok([dim[1] as usize, dim[2] as usize, 1]),
        3 => Ok([dim[1] as usize, dim[2] as usize, dim[3] as usize]),
        4 if dim[4] == 1 => Ok([dim[1] as usize, dim[2] as usize, dim[3] as usize]),
        _ => Err(IoError::Unsupported {
            format: FORMAT,
            msg: format!("{n}-D image with dim {:?}: only 3-D volumes are read", &dim[1..=n as usize]),
        }),
    }
}

/// Millimetres per unit of `xyzt_units & 7` (`NIFTI_UNITS_METER` 1, `_MM` 2, `_MICRON` 3;
/// unknown is taken as mm).
fn unit_scale(xyzt_units: u8) -> f64 {
    match xyzt_units & 7 {
        1 => 1000.0,
        3 => 0.001,
        _ => 1.0,
    }
}

/// The voxel-to-world affine of the header (RAS, mm), by method 3, 2 or 1 of `nifti1.h`, then
/// converted to an LPS [`Geometry`]. `axes[j]` is column j of the affine's linear part.
fn geometry(h: &Header) -> Result<Geometry> {
    let pixdim: [f64; 8] = h.f32s(76);
    // pixdim must be positive; zero or non-finite values (seen in the wild) are read as 1.
    let zoom = |i: usize| if pixdim[i].is_finite() && pixdim[i] != 0.0 { pixdim[i].abs() } else { 1.0 };
    let (qform_code, sform_code) = (h.i16(252), h.i16(254));

    let mut affine = None;
    if sform_code > 0 {
        let rows: [[f64; 4]; 3] = [h.f32s(280), h.f32s(296), h.f32s(312)];
        let axes: [[f64; 3]; 3] = std::array::from_fn(|j| [rows[0][j], rows[1][j], rows[2][j]]);
        let det = det3(&axes);
        if det.is_finite() && det.abs() > 1e-12 {
            affine = Some((axes, [rows[0][3], rows[1][3], rows[2][3]]));
        }
    }
    if affine.is_none() && qform_code > 0 {
        let [b, c, d]: [f64; 3] = h.f32s(256);
        let qfac = if pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let r = quaternion_columns(b, c, d);
        let z = [zoom(1), zoom(2), qfac * zoom(3)];
        affine = Some((std::array::from_fn(|j| r[j].map(|v| v * z[j])), h.f32s(268)));
    }
    let (mut axes, mut origin) = affine.unwrap_or_else(|| {
        let z = [zoom(1), zoom(2), zoom(3)];
        (std::array::from_fn(|j| std::array::from_fn(|i| if i == j { z[j] } else { 0.0 })), [0.0; 3])
    });
    let units = unit_scale(h.b[123]);
    for v in axes.iter_mut().chain(std::iter::once(&mut origin)) {
        // RAS -> LPS: negate the x and y rows; then to millimetres.
        *v = [-v[0] * units, -v[1] * units, v[2] * units];
    }
    geometry_from_axes(FORMAT, axes, origin)
}

/// Determinant of the 3x3 matrix with columns `m`.
fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[2][1] * m[1][2]) - m[1][0] * (m[0][1] * m[2][2] - m[2][1] * m[0][2])
        + m[2][0] * (m[0][1] * m[1][2] - m[1][1] * m[0][2])
}

/// The columns of the rotation of the unit quaternion (a, b, c, d) with a = sqrt(1 − b² − c² −
/// d²), as `nifti1.h` gives it (method 2). A slightly denormalised (b, c, d) is renormalised.
fn quaternion_columns(b: f64, c: f64, d: f64) -> [[f64; 3]; 3] {
    let s = b * b + c * c + d * d;
    let (a, b, c, d) = if s > 1.0 {
        let n = s.sqrt();
        (0.0, b / n, c / n, d / n)
    } else {
        ((1.0 - s).sqrt(), b, c, d)
    };
    [
        [a * a + b * b - c * c - d * d, 2.0 * (b * c + a * d), 2.0 * (b * d - a * c)],
        [2.0 * (b * c - a * d), a * a + c * c - b * b - d * d, 2.0 * (c * d + a * b)],
        [2.0 * (b * d + a * c), 2.0 * (c * d - a * b), a * a + d * d - c * c - b * b],
    ]
}

/// Writes `vol` as a little-endian NIfTI-1 single file: `.nii`, or gzip-compressed when the
/// name ends with `.gz`. The geometry goes into the sform (code 1, scanner anat), converted back
/// from LPS to RAS; qform code 0; `pixdim` holds the spacing; `scl_slope`/`scl_inter` hold the
/// rescale; the voxels keep their type. Dimensions above 32767 cannot be written.
pub fn write(path: &Path, vol: &Volume) -> Result<()> {
    let dims = vol.dims();
    if let Some(d) = dims.iter().find(|&&d| d > i16::MAX as usize) {
        return Err(IoError::Unsupported {
            format: FORMAT,
            msg: format!("dimension {d} exceeds NIfTI-1's 32767"),
        });
    }
    let ty = vol.scalar_type();
    let g = &vol.geometry;
    // LPS -> RAS: negate the x and y rows of the affine.
    let ras = |v: [f64; 3]| [-v[0], -v[1], v[2]];
    let axes = g.index_to_world_linear().to_cols_array_2d().map(ras);
    let t = ras(g.origin.to_array());

    let mut h = vec![0u8; MIN_VOX_OFFSET];
    let put_i16 = |h: &mut Vec<u8>, off: usize, v: i16| h[off..off + 2].copy_from_slice(&v.to_le_bytes());
    let put_f32 =
        |h: &mut Vec<u8>, off: usize, v: f64| h[off..off + 4].copy_from_slice(&(v as f32).to_le_bytes());
    h[0..4].copy_from_slice(&(HEADER_SIZE as i32).to_le_bytes());
    h[38] = b'r'; // regular
    let dim = [3, dims[0] as i16, dims[1] as i16, dims[2] as i16, 1, 1, 1, 1];
    for (i, d) in dim.iter().enumerate() {
        put_i16(&mut h, 40 + 2 * i, *d);
    }
    put_i16(&mut h, 70, type_code(ty));
    put_i16(&mut h, 72, (ty.size() * 8) as i16);
    let pixdim = [1.0, g.spacing.x, g.spacing.y, g.spacing.z, 1.0, 1.0, 1.0, 1.0];
    for (i, p) in pixdim.iter().enumerate() {
        put_f32(&mut h, 76 + 4 * i, *p);
    }
    put_f32(&mut h, 108, MIN_VOX_OFFSET as f64);
    put_f32(&mut h, 112, vol.rescale.slope);
    put_f32(&mut h, 116, vol.rescale.intercept);
    h[123] = 2; // NIFTI_UNITS_MM
    h[148..155].copy_from_slice(b"lumivol");
    put_i16(&mut h, 252, 0);
    put_i16(&mut h, 254, 1);
    for r in 0..3 {
        let row = [axes[0][r], axes[1][r], axes[2][r], t[r]];
        for (k, v) in row.iter().enumerate() {
            put_f32(&mut h, 280 + 16 * r + 4 * k, *v);
        }
    }
    h[344..348].copy_from_slice(b"n+1\0");
    h.extend_from_slice(&vol.data().to_le_bytes());

    let gz = path.to_string_lossy().to_ascii_lowercase().ends_with(".gz");
    let bytes = if gz {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
        e.write_all(&h)
            .and_then(|_| e.finish())
            .map_err(|err| IoError::Io { path: path.to_path_buf(), err })?
    } else {
        h
    };
    std::fs::write(path, bytes).map_err(|err| IoError::Io { path: path.to_path_buf(), err })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raw::test_util::*;

    /// A NIfTI-1 header built field by field (offsets from `nifti1.h`), independent of [`write()`].
    struct Hdr {
        dim: [i16; 8],
        datatype: i16,
        pixdim: [f32; 8],
        vox_offset: f32,
        scl: [f32; 2],
        qform_code: i16,
        sform_code: i16,
        quat: [f32; 6],
        srow: [[f32; 4]; 3],
    }

    impl Hdr {
        fn new(dims: [i16; 3], datatype: i16) -> Hdr {
            Hdr {
                dim: [3, dims[0], dims[1], dims[2], 1, 1, 1, 1],
                datatype,
                pixdim: [1.0; 8],
                vox_offset: 352.0,
                scl: [0.0, 0.0],
                qform_code: 0,
                sform_code: 0,
                quat: [0.0; 6],
                srow: [[0.0; 4]; 3],
            }
        }
        fn bytes(&self, le: bool, data: &[u8]) -> Vec<u8> {
            let mut b = vec![0u8; (self.vox_offset as usize).max(352)];
            let mut put = |off: usize, v: &[u8]| {
                let mut v = v.to_vec();
                if !le {
                    v.reverse();
                }
                b[off..off + v.len()].copy_from_slice(&v);
            };
            put(0, &348i32.to_le_bytes());
            for (i, d) in self.dim.iter().enumerate() {
                put(40 + 2 * i, &d.to_le_bytes());
            }
            put(70, &self.datatype.to_le_bytes());
            for (i, p) in self.pixdim.iter().enumerate() {
                put(76 + 4 * i, &p.to_le_bytes());
            }
            put(108, &self.vox_offset.to_le_bytes());
            put(112, &self.scl[0].to_le_bytes());
            put(116, &self.scl[1].to_le_bytes());
            put(252, &self.qform_code.to_le_bytes());
            put(254, &self.sform_code.to_le_bytes());
            for (i, q) in self.quat.iter().enumerate() {
                put(256 + 4 * i, &q.to_le_bytes());
            }
            for (r, row) in self.srow.iter().enumerate() {
                for (k, v) in row.iter().enumerate() {
                    put(280 + 16 * r + 4 * k, &v.to_le_bytes());
                }
            }
            b[344..348].copy_from_slice(b"n+1\0");
            b.extend_from_slice(data);
            b
        }
    }

    fn read_bytes(bytes: &[u8]) -> Result<Volume> {
        let dir = tempfile::tempdir().unwrap();
        read(&put(dir.path(), "t.nii", bytes), &Limits::default())
    }

    #[test]
    fn nifti_round_trips_every_type_plain_and_gzip() {
        let dir = tempfile::tempdir().unwrap();
        for ty in TYPES {
            let vol = sample(ty, [5, 4, 3]).with_rescale(Rescale { slope: 2.5, intercept: -1024.0 }).unwrap();
            for name in ["v.nii", "v.nii.gz"] {
                let p = dir.path().join(name);
                write(&p, &vol).unwrap();
                assert_eq!(is_gzip(&std::fs::read(&p).unwrap()), name.ends_with(".gz"));
                let back = read(&p, &Limits::default()).unwrap();
                assert_eq!(back.dims(), [5, 4, 3]);
                assert_eq!(back.data(), vol.data(), "{ty:?} {name}");
                assert_eq!(back.rescale, vol.rescale);
                assert_geometry_close(&back.geometry, &vol.geometry, 1e-5);
            }
        }
    }

    #[test]
    fn nifti_gzip_is_detected_by_magic_not_extension() {
        let dir = tempfile::tempdir().unwrap();
        let vol = sample(ScalarType::I16, [3, 3, 3]);
        let p = dir.path().join("v.nii.gz");
        write(&p, &vol).unwrap();
        let renamed = put(dir.path(), "plain-name.nii", &std::fs::read(&p).unwrap());
        assert_eq!(read(&renamed, &Limits::default()).unwrap().data(), vol.data());
    }

    #[test]
    fn nifti_flipped_x_sform_maps_to_lps() {
        let mut h = Hdr::new([5, 2, 2], 2);
        h.sform_code = 1;
        h.srow = [[-2.0, 0.0, 0.0, 10.0], [0.0, 3.0, 0.0, -20.0], [0.0, 0.0, 4.0, 30.0]];
        let v = read_bytes(&h.bytes(true, &[7u8; 20])).unwrap();
        // RAS (10, -20, 30) is LPS (-10, 20, 30); x steps 2 mm toward the left.
        assert_close(world(&v.geometry, [0.0, 0.0, 0.0]), [-10.0, 20.0, 30.0], 1e-9);
        assert_close(world(&v.geometry, [4.0, 0.0, 0.0]), [-2.0, 20.0, 30.0], 1e-9);
        assert_close(v.geometry.spacing.to_array(), [2.0, 3.0, 4.0], 1e-9);
        assert_eq!(v.geometry.orientation_code(), "LAS");
    }

    #[test]
    fn nifti_qform_quaternion_90_degrees_about_z() {
        let mut h = Hdr::new([2, 2, 2], 2);
        h.qform_code = 1;
        h.pixdim = [1.0, 2.0, 3.0, 4.0, 1.0, 1.0, 1.0, 1.0];
        let s = std::f32::consts::FRAC_1_SQRT_2;
        h.quat = [0.0, 0.0, s, 5.0, 6.0, 7.0];
        let v = read_bytes(&h.bytes(true, &[0u8; 8])).unwrap();
        // RAS: i -> +y (2 mm), j -> -x (3 mm), k -> +z; origin RAS (5, 6, 7) = LPS (-5, -6, 7).
        assert_close(world(&v.geometry, [0.0, 0.0, 0.0]), [-5.0, -6.0, 7.0], 1e-6);
        assert_close(world(&v.geometry, [1.0, 0.0, 0.0]), [-5.0, -8.0, 7.0], 1e-6);
        assert_close(world(&v.geometry, [0.0, 1.0, 0.0]), [-2.0, -6.0, 7.0], 1e-6);
        assert_close(world(&v.geometry, [0.0, 0.0, 1.0]), [-5.0, -6.0, 11.0], 1e-6);
        assert_eq!(v.geometry.orientation_code(), "ALS");
        // qfac = pixdim[0] = -1 flips the third axis.
        h.pixdim[0] = -1.0;
        let v = read_bytes(&h.bytes(true, &[0u8; 8])).unwrap();
        assert_close(world(&v.geometry, [0.0, 0.0, 1.0]), [-5.0, -6.0, 3.0], 1e-6);
    }

    #[test]
    fn nifti_without_qform_or_sform_uses_pixdim() {
        let mut h = Hdr::new([2, 2, 2], 2);
        h.pixdim = [0.0, 0.5, 0.75, 2.0, 1.0, 1.0, 1.0, 1.0];
        let v = read_bytes(&h.bytes(true, &[0u8; 8])).unwrap();
        assert_close(v.geometry.spacing.to_array(), [0.5, 0.75, 2.0], 1e-9);
        assert_close(world(&v.geometry, [1.0, 1.0, 1.0]), [-0.5, -0.75, 2.0], 1e-9);
        let mut b = h.bytes(true, &[0u8; 8]);
        b[123] = 1; // xyzt_units: NIFTI_UNITS_METER
        let v = read_bytes(&b).unwrap();
        assert_close(v.geometry.spacing.to_array(), [500.0, 750.0, 2000.0], 1e-6);
    }

    #[test]
    fn nifti_big_endian_vox_offset_and_scaling() {
        let mut h = Hdr::new([3, 1, 1], 4);
        h.dim[0] = 4; // 4-D with one time point is a volume
        h.vox_offset = 400.0;
        h.scl = [0.5, -3.0];
        let data: Vec<u8> = [-2i16, 300, 32767].iter().flat_map(|v| v.to_be_bytes()).collect();
        let v = read_bytes(&h.bytes(false, &data)).unwrap();
        assert_eq!(v.data(), &lumivol_core::VoxelData::I16(vec![-2, 300, 32767].into()));
        assert_eq!(v.rescale, Rescale { slope: 0.5, intercept: -3.0 });
        for slope in [0.0, f32::NAN] {
            h.scl = [slope, 5.0];
            assert_eq!(read_bytes(&h.bytes(false, &data)).unwrap().rescale, Rescale::default());
        }
    }

    #[test]
    fn nifti_two_d_and_time_series_dims() {
        let mut h = Hdr::new([3, 2, 9], 2);
        h.dim[0] = 2;
        assert_eq!(read_bytes(&h.bytes(true, &[1u8; 6])).unwrap().dims(), [3, 2, 1]);
        h.dim[0] = 4;
        h.dim[4] = 2;
        let e = read_bytes(&h.bytes(true, &[1u8; 108])).unwrap_err();
        assert!(matches!(e, IoError::Unsupported { .. }), "{e}");
    }

    #[test]
    fn nifti_refuses_bad_input_without_panicking() {
        let garbage: Vec<u8> = (0..1000u32).map(|i| (i.wrapping_mul(7919) >> 3) as u8).collect();
        // Unknown datatype (RGB24, int64).
        for code in [128, 1024, 3] {
            let e = read_bytes(&Hdr::new([2, 2, 2], code).bytes(true, &[0u8; 64])).unwrap_err();
            assert!(matches!(e, IoError::Unsupported { .. }), "{code}: {e}");
        }
        // Truncated data, plain and inside a valid gzip stream.
        let full = Hdr::new([4, 4, 4], 512).bytes(true, &[0u8; 128]);
        for bytes in [full[..352].to_vec(), full[..400].to_vec(), gz(&full[..400])] {
            let e = read_bytes(&bytes).unwrap_err();
            assert!(matches!(e, IoError::Truncated { expected: 128, .. }), "{e}");
        }
        // A cut gzip file: the stream ends early.
        let big = gz(&Hdr::new([40, 40, 40], 2).bytes(true, &garbage.repeat(64)));
        let e = read_bytes(&big[..big.len() / 2]).unwrap_err();
        assert!(matches!(e, IoError::Truncated { expected: 64000, .. }), "{e}");
        // A cut header is malformed, not truncated data.
        assert!(matches!(read_bytes(&full[..300]).unwrap_err(), IoError::Format { .. }));
        // A header claiming 30000³ voxels: refused by the limits before any allocation.
        for bytes in
            [Hdr::new([30000; 3], 16).bytes(true, &[]), gz(&Hdr::new([30000; 3], 2).bytes(true, &[]))]
        {
            let e = read_bytes(&bytes).unwrap_err();
            assert!(e.to_string().contains("limit"), "{e}");
        }
        // Garbage, empty, a corrupt gzip stream.
        assert!(matches!(read_bytes(&garbage).unwrap_err(), IoError::Format { .. }));
        assert!(matches!(read_bytes(&[]).unwrap_err(), IoError::Format { .. }));
        let mut z = gz(&Hdr::new([8, 8, 8], 2).bytes(true, &garbage[..512]));
        let n = z.len();
        z[n / 2..n - 8].iter_mut().for_each(|b| *b ^= 0x5a);
        assert!(read_bytes(&z).is_err());
        let mut h = Hdr::new([2, 2, 2], 2);
        h.vox_offset = 100.0;
        assert!(matches!(read_bytes(&h.bytes(true, &[0u8; 8])).unwrap_err(), IoError::Format { .. }));
    }
}
