//! DICOM reader tests, on series a small test-only writer produces (explicit VR little and big
//! endian with preamble and meta group, implicit VR little endian, with and without preamble).
//! The VTK legacy, VTK XML and SLC readers are tested in their modules.

use lumivol_core::Limits;
use lumivol_io::{dicom, IoError};
use std::path::Path;

#[derive(Clone, Copy, PartialEq)]
enum Syntax {
    ExplicitLe,
    ImplicitLe,
    ExplicitBe,
}

/// What one test slice holds.
#[derive(Clone)]
struct Spec {
    syntax: Syntax,
    ts_uid: Option<&'static str>,
    preamble: bool,
    meta: bool,
    series: String,
    rows: u16,
    cols: u16,
    spacing: [f64; 2],
    pos: [f64; 3],
    /// Write ImagePositionPatient.
    with_pos: bool,
    orient: [f64; 6],
    slope: f64,
    intercept: f64,
    instance: i32,
    frames: Option<&'static str>,
    samples: u16,
    pixels: Vec<i16>,
}

struct Enc {
    explicit: bool,
    be: bool,
    out: Vec<u8>,
}

impl Enc {
    fn new(s: Syntax) -> Enc {
        Enc { explicit: s != Syntax::ImplicitLe, be: s == Syntax::ExplicitBe, out: Vec::new() }
    }
    fn u16(&mut self, v: u16) {
        self.out.extend(if self.be { v.to_be_bytes() } else { v.to_le_bytes() });
    }
    fn u32(&mut self, v: u32) {
        self.out.extend(if self.be { v.to_be_bytes() } else { v.to_le_bytes() });
    }
    fn head(&mut self, tag: u32, vr: &str, len: u32) {
        self.u16((tag >> 16) as u16);
        self.u16(tag as u16);
        if !self.explicit || tag >> 16 == 0xFFFE {
            return self.u32(len); // items and delimiters never carry a VR
        }
        self.out.extend(vr.as_bytes());
        if ["OB", "OW", "SQ", "UN", "UT"].contains(&vr) {
            self.out.extend([0, 0]);
            self.u32(len);
        } else {
            self.u16(len as u16);
        }
    }
    fn raw(&mut self, tag: u32, vr: &str, v: &[u8]) {
        let mut v = v.to_vec();
        if v.len() % 2 == 1 {
            v.push(if vr == "UI" { 0 } else { b' ' });
        }
        self.head(tag, vr, v.len() as u32);
        self.out.extend(v);
    }
    fn text(&mut self, tag: u32, vr: &str, s: &str) {
        self.raw(tag, vr, s.as_bytes());
    }
    fn us(&mut self, tag: u32, v: u16) {
        let b = if self.be { v.to_be_bytes() } else { v.to_le_bytes() };
        self.raw(tag, "US", &b);
    }
    fn ds(&mut self, tag: u32, v: &[f64]) {
        let s: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
        self.text(tag, "DS", &s.join("\\"));
    }
    /// An undefined-length sequence holding an undefined-length item (with a nested
    /// defined-length sequence that holds a decoy Rows) and a defined-length item.
    fn sequence(&mut self) {
        self.head(0x0008_1140, "SQ", 0xFFFF_FFFF);
        self.head(0xFFFE_E000, "", 0xFFFF_FFFF);
        self.text(0x0008_1150, "UI", "1.2.3");
        let mut inner = Enc { out: Vec::new(), ..*self };
        inner.head(0xFFFE_E000, "", 10);
        inner.us(0x0028_0010, 9999);
        self.raw(0x0008_9121, "SQ", &inner.out);
        self.head(0xFFFE_E00D, "", 0);
        let mut item = Enc { out: Vec::new(), ..*self };
        item.text(0x0008_1155, "UI", "1.2.3.4");
        self.head(0xFFFE_E000, "", item.out.len() as u32);
        self.out.extend(item.out);
        self.head(0xFFFE_E0DD, "", 0);
    }
}

fn write(path: &Path, s: &Spec) {
    let ts = s.ts_uid.unwrap_or(match s.syntax {
        Syntax::ImplicitLe => "1.2.840.10008.1.2",
        Syntax::ExplicitLe => "1.2.840.10008.1.2.1",
        Syntax::ExplicitBe => "1.2.840.10008.1.2.2",
    });
    let mut out = Vec::new();
    if s.preamble {
        out.extend([0u8; 128]);
        out.extend(b"DICM");
    }
    if s.meta {
        let mut m = Enc::new(Syntax::ExplicitLe);
        m.raw(0x0002_0001, "OB", &[0, 1]);
        m.text(0x0002_0002, "UI", "1.2.840.10008.5.1.4.1.1.2");
        m.text(0x0002_0003, "UI", &format!("1.2.826.0.1.{}", s.instance));
        m.text(0x0002_0010, "UI", ts);
        let mut g = Enc::new(Syntax::ExplicitLe);
        g.raw(0x0002_0000, "UL", &(m.out.len() as u32).to_le_bytes());
        out.extend(g.out);
        out.extend(m.out);
    }
    let mut d = Enc::new(s.syntax);
    d.text(0x0008_0016, "UI", "1.2.840.10008.5.1.4.1.1.2");
    d.text(0x0008_0060, "CS", "CT");
    d.sequence();
    d.ds(0x0018_0050, &[1.25]);
    d.text(0x0020_000E, "UI", &s.series);
    d.text(0x0020_0013, "IS", &s.instance.to_string());
    if s.with_pos {
        d.ds(0x0020_0032, &s.pos);
    }
    d.ds(0x0020_0037, &s.orient);
    d.us(0x0028_0002, s.samples);
    d.text(0x0028_0004, "CS", "MONOCHROME2");
    if let Some(f) = s.frames {
        d.text(0x0028_0008, "IS", f);
    }
    d.us(0x0028_0010, s.rows);
    d.us(0x0028_0011, s.cols);
    d.ds(0x0028_0030, &s.spacing);
    d.us(0x0028_0100, 16);
    d.us(0x0028_0101, 12);
    d.us(0x0028_0103, 1);
    d.ds(0x0028_1052, &[s.intercept]);
    d.ds(0x0028_1053, &[s.slope]);
    let px: Vec<u8> =
        s.pixels.iter().flat_map(|v| if d.be { v.to_be_bytes() } else { v.to_le_bytes() }).collect();
    d.raw(0x7FE0_0010, "OW", &px);
    out.extend(d.out);
    std::fs::write(path, out).unwrap();
}

const C: f64 = 0.866_025_403_784_438_6; // cos 30°
const ROW: [f64; 3] = [C, 0.5, 0.0];
const COL: [f64; 3] = [0.0, 0.0, -1.0];
const NORMAL: [f64; 3] = [-0.5, C, 0.0]; // ROW × COL
const BASE: [f64; 3] = [10.0, -20.0, 30.0];

fn raw_value(x: usize, y: usize, z: usize) -> i16 {
    (z * 100 + y * 10 + x) as i16 - 500
}

/// Slice `k` of a 4 (columns) x 3 (rows) series stepping 2.5 mm along the normal.
fn slice(k: usize, syntax: Syntax) -> Spec {
    Spec {
        syntax,
        ts_uid: None,
        preamble: true,
        meta: true,
        series: "1.2.826.0.1.3680043.2.1125.1".into(),
        rows: 3,
        cols: 4,
        spacing: [0.7, 0.9],
        pos: [0, 1, 2].map(|i| BASE[i] + 2.5 * k as f64 * NORMAL[i]),
        with_pos: true,
        orient: [ROW[0], ROW[1], ROW[2], COL[0], COL[1], COL[2]],
        slope: 2.0,
        intercept: -1024.0,
        instance: 10 - k as i32, // reversed: positions must win
        frames: None,
        samples: 1,
        pixels: (0..12).map(|i| raw_value(i % 4, i / 4, k)).collect(),
    }
}

/// Writes `specs` into a new directory in a shuffled order, with a non-DICOM file beside.
fn series_dir(specs: &[Spec]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (i, s) in specs.iter().enumerate() {
        let disk = (i * 3 + 1) % specs.len(); // a permutation for 5 slices
        let ext = if i % 2 == 0 { ".dcm" } else { "" };
        write(&dir.path().join(format!("IM{disk:04}{ext}")), s);
    }
    std::fs::write(dir.path().join("README.txt"), "not a DICOM file\n").unwrap();
    dir
}

fn close(a: [f64; 3], b: [f64; 3]) -> bool {
    (0..3).all(|i| (a[i] - b[i]).abs() < 1e-9)
}

fn check_series(v: &lumivol_core::Volume) {
    assert_eq!(v.dims(), [4, 3, 5]);
    assert_eq!(v.scalar_type(), lumivol_core::ScalarType::I16);
    assert!(close(v.geometry.spacing.to_array(), [0.9, 0.7, 2.5]), "{:?}", v.geometry.spacing);
    assert!(close(v.geometry.direction.col(0).to_array(), ROW));
    assert!(close(v.geometry.direction.col(1).to_array(), COL));
    assert!(close(v.geometry.direction.col(2).to_array(), NORMAL));
    assert!(close(v.geometry.origin.to_array(), BASE));
    for z in 0..5 {
        for y in 0..3 {
            for x in 0..4 {
                assert_eq!(v.value(x, y, z), 2.0 * raw_value(x, y, z) as f64 - 1024.0, "({x},{y},{z})");
            }
        }
    }
}

#[test]
fn dicom_explicit_le_series_sorted_in_hu() {
    let dir = series_dir(&(0..5).map(|k| slice(k, Syntax::ExplicitLe)).collect::<Vec<_>>());
    check_series(&dicom::read(dir.path(), &Limits::default()).unwrap());
    // Through the format detection too: a directory is a DICOM series.
    let v = lumivol_io::load(dir.path(), &Default::default()).unwrap();
    assert_eq!(v.dims(), [4, 3, 5]);
}

#[test]
fn dicom_implicit_le_and_explicit_be_series() {
    let specs: Vec<Spec> = (0..5)
        .map(|k| {
            let mut s = slice(k, Syntax::ImplicitLe);
            s.preamble = k % 2 == 0; // a data set with meta group but no preamble
            s.meta = k != 3; // and one with neither: implicit VR guessed
            s.meta |= s.preamble;
            s
        })
        .collect();
    check_series(&dicom::read(series_dir(&specs).path(), &Limits::default()).unwrap());
    let dir = series_dir(&(0..5).map(|k| slice(k, Syntax::ExplicitBe)).collect::<Vec<_>>());
    check_series(&dicom::read(dir.path(), &Limits::default()).unwrap());
}

#[test]
fn dicom_single_file_and_instance_order() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("one");
    write(&f, &slice(2, Syntax::ExplicitLe));
    let v = dicom::read(&f, &Limits::default()).unwrap();
    assert_eq!(v.dims(), [4, 3, 1]);
    assert!(close(v.geometry.spacing.to_array(), [0.9, 0.7, 1.25])); // SliceThickness
    assert_eq!(v.value(3, 2, 0), 2.0 * raw_value(3, 2, 2) as f64 - 1024.0);
    // Without positions the slices follow InstanceNumber (10 - k), 1.25 mm (SliceThickness) apart.
    let specs: Vec<Spec> = (0..5).map(|k| Spec { with_pos: false, ..slice(k, Syntax::ImplicitLe) }).collect();
    let v = dicom::read(series_dir(&specs).path(), &Limits::default()).unwrap();
    assert!(close(v.geometry.spacing.to_array(), [0.9, 0.7, 1.25]));
    for z in 0..5 {
        assert_eq!(v.value(1, 2, z), 2.0 * raw_value(1, 2, 4 - z) as f64 - 1024.0);
    }
}

#[test]
fn dicom_gantry_tilt_keeps_slices_at_their_positions() {
    let specs: Vec<Spec> = (0..5)
        .map(|k| {
            let mut s = slice(k, Syntax::ExplicitLe);
            s.pos = [0, 1, 2].map(|i| BASE[i] + k as f64 * (2.5 * NORMAL[i] + 0.4 * ROW[i]));
            s
        })
        .collect();
    let v = dicom::read(series_dir(&specs).path(), &Limits::default()).unwrap();
    for (k, s) in specs.iter().enumerate() {
        let p = v.geometry.origin + v.geometry.index_to_world_linear().col(2) * k as f64;
        assert!(close(p.to_array(), s.pos), "slice {k}: {p:?} vs {:?}", s.pos);
    }
}

fn err(specs: &[Spec]) -> IoError {
    dicom::read(series_dir(specs).path(), &Limits::default()).unwrap_err()
}

#[test]
fn dicom_refuses_bad_series() {
    let good: Vec<Spec> = (0..5).map(|k| slice(k, Syntax::ExplicitLe)).collect();
    let mut s = good.clone();
    s[2].ts_uid = Some("1.2.840.10008.1.2.4.50");
    let e = err(&s);
    eprintln!("{e}");
    assert!(
        matches!(e, IoError::Unsupported { .. }) && e.to_string().contains("1.2.840.10008.1.2.4.50"),
        "{e}"
    );
    let mut s = good.clone();
    s[1].series = "1.2.3.999".into();
    let e = err(&s);
    eprintln!("{e}");
    assert!(matches!(e, IoError::Format { .. }) && e.to_string().contains("1.2.3.999"), "{e}");
    assert!(e.to_string().contains("1.2.826.0.1.3680043.2.1125.1\" (4 slices)"), "{e}");
    let mut s = good.clone();
    s[4].rows = 2;
    s[4].pixels.truncate(8);
    let e = err(&s);
    eprintln!("{e}");
    assert!(matches!(e, IoError::Format { .. }), "{e}");
    let e = err(&[&good[..2], &good[3..]].concat());
    eprintln!("{e}");
    assert!(matches!(e, IoError::Format { .. }) && e.to_string().contains("uneven"), "{e}");
    let mut s = good.clone();
    s[4].pos = [0, 1, 2].map(|i| s[4].pos[i] + 0.5 * NORMAL[i]); // 3 mm instead of 2.5
    assert!(err(&s).to_string().contains("uneven"));
    let mut s = good.clone();
    s[3].pos = s[2].pos;
    assert!(matches!(err(&s), IoError::Format { .. }));
    let mut s = good.clone();
    s[0].intercept = 0.0;
    assert!(matches!(err(&s), IoError::Format { .. }));
    let mut s = good.clone();
    s[0].frames = Some("3");
    assert!(matches!(err(&s), IoError::Unsupported { .. }));
    let mut s = good.clone();
    s[0].samples = 3;
    assert!(matches!(err(&s), IoError::Unsupported { .. }));
    let dir = series_dir(&good);
    let small = Limits { max_voxels: 50, max_bytes: 1 << 20 };
    let e = dicom::read(dir.path(), &small).unwrap_err();
    assert!(e.to_string().contains("limit"), "{e}");
    let mut s = good.clone();
    (s[0].rows, s[0].cols) = (65535, 65535);
    let e = err(&s);
    assert!(e.to_string().contains("limit"), "{e}");
    let empty = tempfile::tempdir().unwrap();
    assert!(matches!(dicom::read(empty.path(), &Limits::default()), Err(IoError::Format { .. })));
}

#[test]
fn dicom_refuses_truncated_and_garbage_files() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("x.dcm");
    write(&f, &slice(0, Syntax::ExplicitLe));
    let bytes = std::fs::read(&f).unwrap();
    std::fs::write(&f, &bytes[..bytes.len() - 5]).unwrap();
    let e = dicom::read(&f, &Limits::default()).unwrap_err();
    assert!(matches!(e, IoError::Truncated { expected: 24, found: 19, .. }), "{e}");
    for n in 0..bytes.len() {
        std::fs::write(&f, &bytes[..n]).unwrap();
        assert!(dicom::read(&f, &Limits::default()).is_err(), "prefix {n}");
        std::fs::write(&f, [&bytes[..n], &[0xFF; 7][..]].concat()).unwrap();
        let _ = dicom::read(&f, &Limits::default()); // no panic on junk after any prefix
    }
    std::fs::write(&f, b"\x89PNG\r\n\x1a\n not dicom at all").unwrap();
    assert!(matches!(dicom::read(&f, &Limits::default()), Err(IoError::Format { .. })));
    // Sequences nested 10000 deep: an error, not a stack overflow.
    let mut deep = vec![0u8; 128];
    deep.extend(b"DICM");
    for _ in 0..10000 {
        deep.extend([0x08, 0x00, 0x40, 0x11, b'S', b'Q', 0, 0, 0xFF, 0xFF, 0xFF, 0xFF]);
        deep.extend([0xFE, 0xFF, 0x00, 0xE0, 0xFF, 0xFF, 0xFF, 0xFF]);
    }
    std::fs::write(&f, deep).unwrap();
    let e = dicom::read(&f, &Limits::default()).unwrap_err();
    assert!(e.to_string().contains("deep"), "{e}");
}

/// A multi-channel illumination volume written as a 4-D vector NRRD: the header says what a
/// reader needs, and the bytes are the values in order.
#[test]
fn multichannel_nrrd_has_a_vector_axis_and_the_values_in_order() {
    use lumivol_core::volume::Geometry;
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("glp.nrrd");
    let g = Geometry::with_spacing(glam::DVec3::new(0.5, 1.0, 2.0));
    let data: Vec<f32> = (0..2 * 3 * 2 * 3).map(|i| i as f32 * 0.25).collect();
    lumivol_io::nrrd::write_f32_channels(&p, [2, 3, 2], 3, &data, &g, false).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let end = bytes.windows(2).position(|w| w == b"\n\n").unwrap();
    let head = std::str::from_utf8(&bytes[..end]).unwrap();
    assert!(head.contains("dimension: 4") && head.contains("sizes: 3 2 3 2"), "{head}");
    assert!(head.contains("space directions: none (0.5,0,0) (0,1,0) (0,0,2)"), "{head}");
    assert!(head.contains("kinds: vector domain domain domain"), "{head}");
    let body: Vec<f32> =
        bytes[end + 2..].chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    assert_eq!(body, data);
    // A size mismatch and a NaN are errors naming the file.
    let e = lumivol_io::nrrd::write_f32_channels(&p, [2, 3, 2], 4, &data, &g, false).unwrap_err();
    assert!(e.to_string().contains("glp.nrrd"), "{e}");
    let mut nan = data.clone();
    nan[5] = f32::NAN;
    assert!(lumivol_io::nrrd::write_f32_channels(&p, [2, 3, 2], 3, &nan, &g, true).is_err());
}
