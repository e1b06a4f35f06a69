//! NRRD reader/writer tests (bytes built here, per the teem NRRD format spec), and the shared real
//! volumes (read through `lumivol_io::load`, and the NIfTI ones checked against nibabel). NIfTI,
//! MetaImage and raw have their unit tests in their modules.

use lumivol_core::{Geometry, Limits, Rescale, ScalarType, Volume, VoxelData};
use lumivol_io::{nifti, nrrd, testdata::shared_file, IoError, ReadOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

fn put(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn gz(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

/// Geometry from spacing, origin and (unit) direction columns, without naming glam's types.
fn geom(spacing: [f64; 3], origin: [f64; 3], cols: [[f64; 3]; 3]) -> Geometry {
    let mut g = Geometry { spacing: spacing.into(), origin: origin.into(), ..Default::default() };
    for (j, c) in cols.iter().enumerate() {
        let col = g.direction.col_mut(j);
        (col.x, col.y, col.z) = (c[0], c[1], c[2]);
    }
    g
}

fn world(g: &Geometry, i: [f64; 3]) -> [f64; 3] {
    g.index_to_world(i.into()).to_array()
}

fn assert_close(a: &[f64], b: &[f64], tol: f64) {
    assert!(a.len() == b.len() && a.iter().zip(b).all(|(p, q)| (p - q).abs() <= tol), "{a:?} vs {b:?}");
}

fn assert_geometry_close(a: &Geometry, b: &Geometry, tol: f64) {
    assert_close(&a.spacing.to_array(), &b.spacing.to_array(), tol);
    assert_close(&a.origin.to_array(), &b.origin.to_array(), tol);
    assert_close(&a.direction.to_cols_array(), &b.direction.to_cols_array(), tol);
}

const TYPES: [ScalarType; 8] = [
    ScalarType::U8,
    ScalarType::I8,
    ScalarType::U16,
    ScalarType::I16,
    ScalarType::U32,
    ScalarType::I32,
    ScalarType::F32,
    ScalarType::F64,
];

fn sample(ty: ScalarType, dims: [usize; 3], g: Geometry) -> Volume {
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
    Volume::new(dims, data, g).unwrap()
}

fn oblique() -> Geometry {
    let (s, c) = 30f64.to_radians().sin_cos();
    geom([0.5, 1.25, 3.0], [-12.5, 40.25, 7.0], [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, -1.0]])
}

fn raw_sum(v: &Volume) -> f64 {
    (0..v.voxel_count()).map(|i| v.data().get_f64(i)).sum()
}

/// An attached NRRD: `fields` (one per line) then a blank line then `data`.
fn attached(fields: &str, data: &[u8]) -> Vec<u8> {
    [format!("NRRD0004\n# test\n{}\n\n", fields.trim_end()).as_bytes(), data].concat()
}

fn read_attached(fields: &str, data: &[u8]) -> Result<Volume, IoError> {
    let dir = tempfile::tempdir().unwrap();
    nrrd::read(&put(dir.path(), "t.nrrd", &attached(fields, data)), &Limits::default())
}

#[test]
fn nrrd_round_trips_every_type_raw_and_gzip() {
    let dir = tempfile::tempdir().unwrap();
    for ty in TYPES {
        let vol = sample(ty, [5, 4, 3], oblique());
        for (gzip, rescale) in
            [(false, Rescale::default()), (true, Rescale { slope: 0.25, intercept: -1024.0 })]
        {
            let vol = vol.clone().with_rescale(rescale).unwrap();
            let p = dir.path().join("v.nrrd");
            nrrd::write(&p, &vol, gzip).unwrap();
            let text = String::from_utf8_lossy(&std::fs::read(&p).unwrap()).into_owned();
            assert!(text.starts_with("NRRD0004\n") && text.contains("space: left-posterior-superior\n"));
            let back = nrrd::read(&p, &Limits::default()).unwrap();
            assert_eq!((back.dims(), back.data()), (vol.dims(), vol.data()), "{ty:?} gzip {gzip}");
            assert_eq!(back.rescale, rescale);
            assert_geometry_close(&back.geometry, &vol.geometry, 1e-12);
        }
    }
}

#[test]
fn nrrd_write_f32_volume_round_trips_and_checks_length() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("illum.nrrd");
    let data: Vec<f32> = (0..60).map(|i| i as f32 / 60.0).collect();
    nrrd::write_f32_volume(&p, [5, 4, 3], &data, &oblique(), true).unwrap();
    let v = nrrd::read(&p, &Limits::default()).unwrap();
    assert_eq!(v.data(), &VoxelData::F32(data.clone().into()));
    assert_geometry_close(&v.geometry, &oblique(), 1e-12);
    assert!(nrrd::write_f32_volume(&p, [5, 4, 4], &data, &oblique(), false).is_err());
}

#[test]
fn nrrd_detached_big_endian_raw_and_gzip() {
    let dir = tempfile::tempdir().unwrap();
    let vals: Vec<i16> = (0..24).map(|i| (i * 1500 - 17000) as i16).collect();
    let be: Vec<u8> = vals.iter().flat_map(|v| v.to_be_bytes()).collect();
    put(dir.path(), "d.raw", &be);
    put(dir.path(), "d.raw.gz", &gz(&be));
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    for (name, field, enc) in
        [("a.nhdr", "data file: d.raw", "raw"), ("sub/b.nhdr", "datafile: ../d.raw.gz", "gzip")]
    {
        let h = format!(
            "NRRD0005\ntype: short\ndimension: 3\nsizes: 4 3 2\nspacings: 0.5 0.75 2\nendian: big\n\
             encoding: {enc}\n{field}\n"
        );
        let p = put(dir.path(), name, h.as_bytes());
        // `../d.raw.gz` lies outside the header's folder: read only when that is allowed.
        let outside = field.contains("..");
        assert_eq!(nrrd::read(&p, &Limits::default()).is_err(), outside, "{name}");
        let v = nrrd::read_with(&p, &ReadOptions { allow_outside_dir: outside, ..ReadOptions::default() })
            .unwrap();
        assert_eq!(v.data(), &VoxelData::I16(vals.clone().into()), "{name}");
        assert_eq!(v.geometry.spacing.to_array(), [0.5, 0.75, 2.0]);
        assert_eq!(v.geometry.origin.to_array(), [0.0; 3]);
    }
}

#[test]
fn nrrd_ras_and_las_spaces_are_converted_to_lps() {
    let dirs = "space directions: (-2,0,0) (0,3,0) (0,0,4)\nspace origin: (10,-20,30)";
    let v = read_attached(
        &format!("type: uchar\ndimension: 3\nspace: RAS\nsizes: 5 2 2\n{dirs}\nencoding: raw\n"),
        &[9; 20],
    )
    .unwrap();
    // RAS (10, -20, 30) = LPS (-10, 20, 30); x steps toward the left, y toward anterior.
    assert_close(&world(&v.geometry, [0.0, 0.0, 0.0]), &[-10.0, 20.0, 30.0], 1e-12);
    assert_close(&world(&v.geometry, [4.0, 0.0, 0.0]), &[-2.0, 20.0, 30.0], 1e-12);
    assert_eq!(v.geometry.orientation_code(), "LAS");
    let fields = format!(
        "type: uchar\ndimension: 3\nspace: left-anterior-superior\nsizes: 5 2 2\n{dirs}\nencoding: raw\n"
    );
    let v = read_attached(&fields, &[9; 20]).unwrap();
    assert_close(&world(&v.geometry, [4.0, 1.0, 0.0]), &[2.0, 17.0, 30.0], 1e-12);
    assert_eq!(v.geometry.orientation_code(), "RAS");
    let fields = "type: uchar\ndimension: 3\nspace: left-posterior-superior\nsizes: 5 2 2\n\
                  space directions: (0,-2,0) (3,0,0) (0,0,4)\nencoding: raw\n";
    assert_eq!(read_attached(fields, &[9; 20]).unwrap().geometry.orientation_code(), "ALS");
}

#[test]
fn nrrd_dimension_4_with_unit_first_axis_and_key_values() {
    let fields =
        "type: float\ndimension: 4\nspace: scanner-xyz\nsizes: 1 2 2 2\nkinds: scalar domain domain domain\n\
                  space directions: none (0,0,1.5) (0,2,0) (3,0,0)\nspace origin: (1,2,3)\nendian: little\n\
                  encoding: raw\nsome key:=some: value\nlumivol_rescale:=2 -1";
    let data: Vec<u8> = (0..8).flat_map(|i| (i as f32).to_le_bytes()).collect();
    let v = read_attached(fields, &data).unwrap();
    assert_eq!(v.dims(), [2, 2, 2]);
    assert_eq!(v.geometry.spacing.to_array(), [1.5, 2.0, 3.0]);
    assert_close(&world(&v.geometry, [1.0, 1.0, 1.0]), &[4.0, 4.0, 4.5], 1e-12);
    assert_eq!(v.rescale, Rescale { slope: 2.0, intercept: -1.0 });
    assert_eq!(v.value(1, 0, 0), 1.0);
}

#[test]
fn nrrd_skips_encodings_and_multi_file_forms() {
    let dir = tempfile::tempdir().unwrap();
    let vals: Vec<u16> = (0..8).map(|i| i * 8191).collect();
    let le: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let want = VoxelData::U16(vals.clone().into());
    let base = "type: uint16\ndimension: 3\nsizes: 2 2 2\nendian: little";
    let cases: Vec<(String, Vec<u8>)> = vec![
        (format!("{base}\nencoding: raw\nbyte skip: -1"), [b"junk before".as_slice(), &le].concat()),
        (
            format!("{base}\nencoding: raw\nline skip: 2\nbyte skip: 3"),
            [b"l1\nline 2\nabc".as_slice(), &le].concat(),
        ),
        (format!("{base}\nencoding: gzip\nbyte skip: 4"), gz(&[b"skip".as_slice(), &le].concat())),
        (
            format!("{base}\nencoding: ascii"),
            vals.iter().map(|v| format!("{v}\n")).collect::<String>().into_bytes(),
        ),
        (
            format!("{base}\nencoding: hex"),
            le.iter().map(|b| format!("{b:02X} ")).collect::<String>().into_bytes(),
        ),
    ];
    for (fields, data) in cases {
        assert_eq!(read_attached(&fields, &data).unwrap().data(), &want, "{fields}");
    }
    for (i, chunk) in le.chunks(8).enumerate() {
        put(dir.path(), &format!("slice{:02}.raw", i + 1), chunk);
    }
    let list = format!("NRRD0004\n{base}\nencoding: raw\ndata file: LIST 2\nslice01.raw\nslice02.raw\n");
    let fmt = format!("NRRD0004\n{base}\nencoding: raw\ndata file: slice%02d.raw 1 2 1 2\n");
    for (name, h) in [("list.nhdr", list), ("fmt.nhdr", fmt)] {
        assert_eq!(
            nrrd::read(&put(dir.path(), name, h.as_bytes()), &Limits::default()).unwrap().data(),
            &want
        );
    }
}

#[test]
fn nrrd_accepts_every_type_spelling() {
    let spellings: [(&[&str], ScalarType); 8] = [
        (&["signed char", "int8", "int8_t"], ScalarType::I8),
        (&["uchar", "unsigned char", "uint8", "uint8_t"], ScalarType::U8),
        (&["short", "short int", "signed short", "signed short int", "int16", "int16_t"], ScalarType::I16),
        (&["ushort", "unsigned short", "unsigned short int", "uint16", "uint16_t"], ScalarType::U16),
        (&["int", "signed int", "int32", "int32_t"], ScalarType::I32),
        (&["uint", "unsigned int", "uint32", "uint32_t"], ScalarType::U32),
        (&["float"], ScalarType::F32),
        (&["double"], ScalarType::F64),
    ];
    for (names, ty) in spellings {
        for name in names {
            let fields = format!("type: {name}\ndimension: 3\nsizes: 1 1 1\nendian: big\nencoding: raw");
            assert_eq!(read_attached(&fields, &[0; 8]).unwrap().scalar_type(), ty, "{name}");
        }
    }
}

#[test]
fn nrrd_refuses_bad_input_without_panicking() {
    let f = |ty: &str, sizes: &str, enc: &str| {
        format!("type: {ty}\ndimension: 3\nsizes: {sizes}\nendian: little\nencoding: {enc}")
    };
    for ty in ["int64", "unsigned long long int", "block"] {
        assert!(
            matches!(read_attached(&f(ty, "2 2 2", "raw"), &[0; 64]), Err(IoError::Unsupported { .. })),
            "{ty}"
        );
    }
    assert!(matches!(
        read_attached(&f("uint8", "2 2 2", "bzip2"), &[0; 8]),
        Err(IoError::Unsupported { .. })
    ));
    assert!(matches!(read_attached(&f("quad", "2 2 2", "raw"), &[0; 8]), Err(IoError::Format { .. })));
    let e = read_attached(&f("int16", "4 4 4", "raw"), &[0; 100]).unwrap_err();
    assert!(matches!(e, IoError::Truncated { expected: 128, found: 100, .. }), "{e}");
    let e = read_attached(&f("int16", "4 4 4", "gzip"), &gz(&[0; 100])).unwrap_err();
    assert!(matches!(e, IoError::Truncated { expected: 128, found: 100, .. }), "{e}");
    let big = gz(&(0..50000u32).map(|i| (i.wrapping_mul(2654435761) >> 24) as u8).collect::<Vec<_>>());
    let e = read_attached(&f("uint8", "50 50 20", "gzip"), &big[..big.len() / 2]).unwrap_err();
    assert!(matches!(e, IoError::Truncated { .. }), "{e}");
    let mut corrupt = big.clone();
    let n = corrupt.len();
    corrupt[n / 2..n - 8].iter_mut().for_each(|b| *b ^= 0x5a);
    assert!(read_attached(&f("uint8", "50 50 20", "gzip"), &corrupt).is_err());
    let e = read_attached(&f("uint8", "100000 100000 100000", "raw"), &[0; 16]).unwrap_err();
    assert!(e.to_string().contains("limit"), "{e}");
    let no_endian = "type: short\ndimension: 3\nsizes: 2 2 2\nencoding: raw";
    assert!(matches!(read_attached(no_endian, &[0; 16]), Err(IoError::Format { .. })));
    let five = "type: uchar\ndimension: 5\nsizes: 2 2 2 2 2\nencoding: raw";
    assert!(matches!(read_attached(five, &[0; 32]), Err(IoError::Unsupported { .. })));
    let bad_dirs = format!("{}\nspace: RAS\nspace directions: (1,0,0) (0,1,0)", f("uchar", "2 2 2", "raw"));
    assert!(matches!(read_attached(&bad_dirs, &[0; 8]), Err(IoError::Format { .. })));
    let dir = tempfile::tempdir().unwrap();
    let garbage: Vec<u8> = (0..700u32).map(|i| (i.wrapping_mul(40503) >> 5) as u8).collect();
    let e = nrrd::read(&put(dir.path(), "g.nrrd", &garbage), &Limits::default()).unwrap_err();
    assert!(matches!(e, IoError::Format { .. }), "{e}");
    let missing =
        "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: raw\ndata file: nowhere.raw\n";
    let e = nrrd::read(&put(dir.path(), "m.nhdr", missing.as_bytes()), &Limits::default()).unwrap_err();
    assert!(matches!(e, IoError::Io { .. }), "{e}");
}

/// The shared real volumes (facts from nibabel 5.5 / numpy on the files), read by extension.
#[test]
fn load_reads_shared_volumes() {
    struct Case(&'static str, [usize; 3], ScalarType, [f64; 3], f64, f64);
    let cases = [
        Case("ct/headsq_quarter.nhdr", [64, 64, 93], ScalarType::I16, [3.2, 3.2, 1.5], 193392317.0, 3926.0),
        Case(
            "ct/lidc2_chest_ct.nhdr",
            [256, 256, 133],
            ScalarType::U8,
            [1.40625, 1.40625, 2.5],
            61489178.0,
            255.0,
        ),
        Case("mri/HeadMRVolume.mhd", [48, 62, 42], ScalarType::U8, [4.0; 3], 3058332.0, 255.0),
        Case(
            "ct/CT_AVM.nii.gz",
            [256, 242, 154],
            ScalarType::U8,
            [0.71994257, 0.7209136, 1.0],
            22359514.0,
            255.0,
        ),
        Case("ct/bonsai.nii.gz", [256, 256, 256], ScalarType::U8, [1.0; 3], 225901147.0, 255.0),
        Case(
            "mri/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz",
            [197, 233, 189],
            ScalarType::U8,
            [1.0; 3],
            333468829.0,
            255.0,
        ),
    ];
    for Case(rel, dims, ty, spacing, sum, max) in cases {
        let Some(p) = shared_file(rel, "load_reads_shared_volumes") else { continue };
        let v = lumivol_io::load(&p, &ReadOptions::default()).unwrap();
        assert_eq!((v.dims(), v.scalar_type()), (dims, ty), "{rel}");
        assert_close(&v.geometry.spacing.to_array(), &spacing, 1e-6);
        assert_eq!(raw_sum(&v), sum, "{rel}");
        assert_eq!((v.raw_range().min, v.raw_range().max), (0.0, max), "{rel}");
        assert!(rel.ends_with(&v.name), "{rel}: {}", v.name);
        let code = v.geometry.orientation_code();
        assert_eq!(code, if rel.ends_with(".nii.gz") { "RAS" } else { "LPS" }, "{rel}");
    }
}

/// Real files: dims, type, voxel sums and affines checked against nibabel 5.5
/// (`aff2axcodes` gives RAS for all of them: ours names the same anatomical directions).
#[test]
fn nifti_reads_shared_volumes_like_nibabel() {
    struct Case(&'static str, [usize; 3], [f64; 3], [f64; 3], f64, f64);
    let cases = [
        Case(
            "ct/CT_AVM.nii.gz",
            [256, 242, 154],
            [0.71994257, 0.7209136, 1.0],
            [73.39769, 69.694199, -64.11],
            22359514.0,
            2.2086275,
        ),
        Case("ct/bonsai.nii.gz", [256, 256, 256], [1.0; 3], [127.0, 127.0, -128.0], 225901147.0, 1.0),
        Case(
            "mri/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz",
            [197, 233, 189],
            [1.0; 3],
            [98.0, 134.0, -72.0],
            333468829.0,
            1.0,
        ),
        Case(
            "ct/CT_pitch.nii.gz",
            [175, 248, 58],
            [0.8125, 0.8125, 2.3970494],
            [69.02076, 134.385605, -13.568821],
            95678796.0,
            1.0,
        ),
    ];
    for Case(rel, dims, spacing, origin, sum, slope) in cases {
        let Some(p) = shared_file(rel, "nifti_reads_shared_volumes_like_nibabel") else { continue };
        let v = nifti::read(&p, &Limits::default()).unwrap();
        assert_eq!((v.dims(), v.scalar_type()), (dims, ScalarType::U8), "{rel}");
        assert_close(&v.geometry.spacing.to_array(), &spacing, 1e-5);
        assert_close(&v.geometry.origin.to_array(), &origin, 1e-4);
        assert_eq!(raw_sum(&v), sum, "{rel}");
        assert!((v.rescale.slope - slope).abs() < 1e-6, "{rel}: {:?}", v.rescale);
        assert_eq!(v.geometry.orientation_code(), "RAS", "{rel}");
    }
    if let Some(p) = shared_file("ct/CT_AVM.nii.gz", "nifti_reads_shared_volumes_like_nibabel") {
        let r = nifti::read(&p, &Limits::default()).unwrap().value_range();
        assert!(r.min == 0.0 && (r.max - 563.2).abs() < 1e-3, "{r:?}");
    }
    if let Some(p) = shared_file("ct/CT_pitch.nii.gz", "nifti_reads_shared_volumes_like_nibabel") {
        // The oblique (pitched) slice axis: RAS (0, 0.68079877, 2.29833841) per voxel.
        let g = nifti::read(&p, &Limits::default()).unwrap().geometry;
        let step = g.index_to_world_linear().z_axis.to_array();
        assert_close(&step, &[0.0, -0.68079877, 2.29833841], 1e-5);
    }
}
