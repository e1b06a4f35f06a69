//! Hostile files (found by a black-box mutation run on the readers): each must give a clear
//! error, never a panic, an abort, a hang or a read of some other file on the machine.
//!
//! The cases whose failure mode is an allocation abort run in a child process (this test binary
//! again) under `ulimit -v` ([`CAP_KIB`]), so that a regression fails instead of passing on a
//! machine whose overcommit lets a huge reservation through; the child also checks its peak
//! resident memory where the regression would be a second copy of the data.

use lumivol_core::{Limits, ScalarType};
use lumivol_io::{load, memory::peak_rss_mib, metaimage, nrrd, IoError, ReadOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Address space of the child that runs the allocation cases: 1 GiB.
const CAP_KIB: u64 = 1 << 20;
/// Set in the child's environment to the folder holding the files the parent prepared.
const CHILD_ENV: &str = "LUMIVOL_HOSTILE_CHILD_DIR";
/// Voxels (u16) of the gzip volume whose peak memory the child checks: 256 MiB of data.
const GZ_VOXELS: usize = 128 << 20;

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

fn nhdr(fields: &str) -> String {
    format!("NRRD0004\ntype: uchar\ndimension: 3\nencoding: raw\n{fields}\n")
}

/// Runs `f` on a thread and fails if it has not returned within `secs` seconds (a hang).
fn within<T: Send + 'static>(secs: u64, what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(secs)).unwrap_or_else(|_| panic!("{what}: no answer in {secs} s"))
}

#[test]
fn data_file_ranges_that_overflow_are_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    for (i, range) in ["9223372036854775807 -1 -1", "-9223372036854775808 0 -1", "0 9223372036854775807 1"]
        .iter()
        .enumerate()
    {
        let h = nhdr(&format!("sizes: 2 2 2\ndata file: %d {range}"));
        let e = nrrd::read(&put(dir.path(), &format!("r{i}.nhdr"), h.as_bytes()), &Limits::default());
        let e = e.unwrap_err().to_string();
        assert!(e.contains("range"), "{range}: {e}");
        let m = format!(
            "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = s%d.raw {range}\n"
        );
        let e = metaimage::read(&put(dir.path(), &format!("r{i}.mhd"), m.as_bytes()), &Limits::default());
        let e = e.unwrap_err().to_string();
        assert!(e.contains("range"), "{range}: {e}");
    }
}

#[cfg(unix)]
#[test]
fn fifos_and_devices_are_refused_without_blocking() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("pipe.raw");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    assert!(made.is_ok_and(|s| s.success()), "mkfifo failed");
    let header = put(dir.path(), "a.nhdr", nhdr("sizes: 2 2 2\ndata file: pipe.raw").as_bytes());
    let named_fifo = dir.path().join("pipe.nrrd");
    std::process::Command::new("mkfifo").arg(&named_fifo).status().unwrap();
    let e = within(5, "a FIFO data file", move || nrrd::read(&header, &Limits::default()).unwrap_err());
    assert!(e.to_string().contains("not a regular file"), "{e}");
    let e = within(5, "a FIFO header", move || load(&named_fifo, &ReadOptions::default()).unwrap_err());
    assert!(e.to_string().contains("not a regular file"), "{e}");
    // /dev/zero never ends: refused (as absolute by default, as a device when allowed).
    let header = put(dir.path(), "z.nhdr", nhdr("sizes: 2 2 2\ndata file: /dev/zero").as_bytes());
    let allow = ReadOptions { allow_outside_dir: true, ..ReadOptions::default() };
    let e = within(5, "/dev/zero", move || nrrd::read_with(&header, &allow).unwrap_err());
    assert!(e.to_string().contains("not a regular file"), "{e}");
    let m = "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = pipe.raw\n";
    let mhd = put(dir.path(), "f.mhd", m.as_bytes());
    let e = within(5, "a FIFO MetaImage data file", move || {
        metaimage::read(&mhd, &Limits::default()).unwrap_err()
    });
    assert!(e.to_string().contains("not a regular file"), "{e}");
}

#[test]
fn data_files_outside_the_header_folder_are_refused_unless_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let secret = put(dir.path(), "secret.raw", &[7u8; 8]);
    std::fs::create_dir(dir.path().join("up")).unwrap();
    let allow = ReadOptions { allow_outside_dir: true, ..ReadOptions::default() };
    let absolute = format!("sizes: 2 2 2\ndata file: {}", secret.display());
    let mut headers = vec![
        put(dir.path(), "up/abs.nhdr", nhdr(&absolute).as_bytes()),
        put(dir.path(), "up/rel.nhdr", nhdr("sizes: 2 2 2\ndata file: ../secret.raw").as_bytes()),
        put(dir.path(), "up/list.nhdr", nhdr("sizes: 2 2 2\ndata file: LIST\n../secret.raw").as_bytes()),
        put(
            dir.path(),
            "up/rel.mhd",
            b"NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = ../secret.raw\n",
        ),
    ];
    #[cfg(unix)]
    {
        // A symlink inside the folder that points out of it counts as outside.
        std::os::unix::fs::symlink(&secret, dir.path().join("up/link.raw")).unwrap();
        headers.push(put(dir.path(), "up/link.nhdr", nhdr("sizes: 2 2 2\ndata file: link.raw").as_bytes()));
    }
    for h in &headers {
        let e = load(h, &ReadOptions::default()).unwrap_err().to_string();
        assert!(e.contains("allow_outside_dir") && e.contains("header's folder"), "{}: {e}", h.display());
        let v = load(h, &allow).unwrap_or_else(|e| panic!("{}: {e}", h.display()));
        assert_eq!(v.voxel_count(), 8);
    }
    // A data file beside the header, or below it, is read as before.
    put(dir.path(), "up/inside.raw", &[3u8; 8]);
    std::fs::create_dir(dir.path().join("up/deeper")).unwrap();
    put(dir.path(), "up/deeper/d.raw", &[3u8; 8]);
    for (name, file) in
        [("in.nhdr", "inside.raw"), ("dot.nhdr", "./deeper/../inside.raw"), ("d.nhdr", "deeper/d.raw")]
    {
        let h = put(
            dir.path(),
            &format!("up/{name}"),
            nhdr(&format!("sizes: 2 2 2\ndata file: {file}")).as_bytes(),
        );
        assert_eq!(load(&h, &ReadOptions::default()).unwrap().voxel_count(), 8, "{name}");
    }
}

#[test]
fn gzip_streams_longer_than_the_header_claims_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let h = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 2 2 2\nencoding: gzip\n\n";
    let p = put(dir.path(), "long.nrrd", &[h.as_bytes(), &gz(&[1u8; 9])].concat());
    let e = nrrd::read(&p, &Limits::default()).unwrap_err().to_string();
    assert!(e.contains("more than the 8 bytes"), "{e}");
    let p = put(dir.path(), "exact.nrrd", &[h.as_bytes(), &gz(&[1u8; 8])].concat());
    assert_eq!(nrrd::read(&p, &Limits::default()).unwrap().voxel_count(), 8);
}

#[test]
fn a_list_of_short_files_fails_before_reading_them() {
    let dir = tempfile::tempdir().unwrap();
    put(dir.path(), "s.raw", &[1u8; 4]);
    put(dir.path(), "short.raw", &[1u8; 3]);
    let list = format!("sizes: 2 2 4\ndata file: LIST\n{}short.raw", "s.raw\n".repeat(3));
    let h = put(dir.path(), "l.nhdr", nhdr(&list).as_bytes());
    let e = nrrd::read(&h, &Limits::default()).unwrap_err();
    assert!(matches!(e, IoError::Truncated { expected: 16, found: 12, .. }), "{e}");
    let m = "NDims = 3\nDimSize = 2 2 4\nElementType = MET_UCHAR\nElementDataFile = LIST\ns.raw\ns.raw\ns.raw\nshort.raw\n";
    let e = metaimage::read(&put(dir.path(), "l.mhd", m.as_bytes()), &Limits::default()).unwrap_err();
    assert!(matches!(e, IoError::Truncated { expected: 16, .. }), "{e}");
}

/// Writes the files of the allocation cases into `dir`: small headers whose claims (2 to 16
/// GiB) no data backs, a LIST of 64 names of one 16 MiB file whose share is larger, and a gzip
/// NRRD of exactly [`GZ_VOXELS`] u16 voxels.
fn write_allocation_cases(dir: &Path) {
    let vtk = |ty: &str| {
        format!(
            "# vtk DataFile Version 3.0\nhostile\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 2048 1024 1024\n\
             POINT_DATA 2147483648\nSCALARS s {ty} 1\n1 2 3\n"
        )
    };
    put(dir, "float.vtk", vtk("float").as_bytes());
    put(dir, "uchar.vtk", vtk("unsigned_char").as_bytes());
    let vti = |array: &str, tail: &[u8]| {
        let head = format!(
            "<VTKFile type=\"ImageData\" header_type=\"UInt32\" compressor=\"vtkZLibDataCompressor\">\
             <ImageData WholeExtent=\"0 2047 0 1023 0 1023\"><Piece Extent=\"0 2047 0 1023 0 1023\">\
             <PointData Scalars=\"s\">{array}</PointData></Piece></ImageData>"
        );
        [head.as_bytes(), tail].concat()
    };
    let ascii = "<DataArray type=\"UInt8\" Name=\"s\" format=\"ascii\">1 2 3</DataArray>";
    put(dir, "ascii.vti", &vti(ascii, b"</VTKFile>"));
    let appended = "<DataArray type=\"UInt8\" Name=\"s\" format=\"appended\" offset=\"0\"/>";
    let mut blob = b"<AppendedData encoding=\"raw\">_".to_vec();
    for w in [1u32, 1 << 31, 0, 10] {
        blob.extend(w.to_le_bytes());
    }
    blob.extend([0x78, 0x9c, 3, 0, 0, 0, 0, 1, 0, 0]);
    put(dir, "zlib.vti", &vti(appended, &blob));
    put(dir, "rle.slc", b"11111 2048 1024 1024 8\n1 1 1\n0 0 0 1\n0 0 X2 X\x81\x05");
    // 64 × 16 MiB named, each share 16 KiB larger than the file.
    std::fs::write(dir.join("big.raw"), vec![0u8; 16 << 20]).unwrap();
    let list = format!("sizes: 1024 1024 1025\ndata file: LIST\n{}", "big.raw\n".repeat(64));
    put(dir, "list.nhdr", nhdr(&list).as_bytes());
    let m = format!(
        "NDims = 3\nDimSize = 1024 1024 1025\nElementType = MET_UCHAR\nElementDataFile = LIST\n{}",
        "big.raw\n".repeat(64)
    );
    put(dir, "list.mhd", m.as_bytes());
    let head = format!(
        "NRRD0004\ntype: uint16\ndimension: 3\nsizes: 1024 1024 {}\nendian: little\nencoding: gzip\n\n",
        GZ_VOXELS >> 20
    );
    // The header in plain text, then the gzip stream after it.
    let mut e = flate2::write::GzEncoder::new(head.into_bytes(), flate2::Compression::fast());
    let zeros = vec![0u8; 1 << 20];
    for _ in 0..(2 * GZ_VOXELS) >> 20 {
        e.write_all(&zeros).unwrap();
    }
    std::fs::write(dir.join("big.nrrd"), e.finish().unwrap()).unwrap();
}

/// Runs the allocation cases in this binary again, under `ulimit -v`.
#[cfg(unix)]
#[test]
fn huge_claims_fail_fast_under_a_memory_cap() {
    let dir = tempfile::tempdir().unwrap();
    write_allocation_cases(dir.path());
    let exe = std::env::current_exe().unwrap();
    let out = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!("ulimit -v {CAP_KIB} && exec \"$0\" --exact capped_cases --test-threads=1 --nocapture"))
        .arg(&exe)
        .env(CHILD_ENV, dir.path())
        .output()
        .unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    println!("{text}");
    assert!(out.status.success() && text.contains("capped cases done"), "child failed:\n{text}");
}

/// The allocation cases, run only in the child [`huge_claims_fail_fast_under_a_memory_cap`]
/// starts (elsewhere it returns at once).
#[test]
fn capped_cases() {
    let Some(dir) = std::env::var_os(CHILD_ENV).map(PathBuf::from) else { return };
    // First, while the peak is still low: a gzip volume is inflated straight into its voxels.
    let before = peak_rss_mib();
    let v = nrrd::read(&dir.join("big.nrrd"), &Limits::default()).unwrap();
    assert_eq!((v.voxel_count(), v.scalar_type()), (GZ_VOXELS, ScalarType::U16));
    let claim = ((2 * GZ_VOXELS) >> 20) as f64;
    let grew = peak_rss_mib() - before;
    assert!(grew < 1.25 * claim, "reading {claim} MiB of gzip data raised the peak by {grew:.0} MiB");
    drop(v);
    for name in ["float.vtk", "uchar.vtk", "ascii.vti", "zlib.vti", "rle.slc", "list.nhdr", "list.mhd"] {
        let t = Instant::now();
        let e = load(&dir.join(name), &ReadOptions::default()).unwrap_err();
        let secs = t.elapsed().as_secs_f64();
        println!("{name}: {e} ({secs:.3} s)");
        assert!(secs < 2.0, "{name}: {secs} s");
        // The LIST's files are each too short for their share: found before reading them.
        if name.starts_with("list") {
            assert!(e.to_string().contains("truncated"), "{name}: {e}");
        }
    }
    println!("capped cases done");
}
