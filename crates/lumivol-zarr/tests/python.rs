//! Interoperability with the Python ecosystem: stores written by the `ome-zarr` and `zarr`
//! packages (made here from a generated volume, tests/make_store.py) read back to the voxels,
//! world transform and levels the script wrote; stores written by lumivol read in Python
//! (tests/check_store.py) give the shapes, voxel sums and transforms lumivol wrote.
//!
//! The Python is `$LUMIVOL_PYTHON`, else /var/tmp/lumivol-venv/bin/python (what .ci/run
//! makes, with .ci/requirements.txt). Without one that imports zarr, ome_zarr and numpy, the
//! tests skip loudly, and fail under CI.

mod common;

use common::{assert_near, generated, written};
use glam::DVec3;
use lumivol_core::Limits;
use lumivol_zarr::{NgffVersion, OmeZarr, Selection, WriteOptions};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The Python to run, or `None` after a SKIPPED line (a failure under CI).
fn python(test: &str) -> Option<PathBuf> {
    let p = std::env::var_os("LUMIVOL_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/var/tmp/lumivol-venv/bin/python"));
    let ok = Command::new(&p)
        .args(["-c", "import zarr, ome_zarr, numpy"])
        .output()
        .is_ok_and(|o| o.status.success());
    if ok {
        return Some(p);
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "{test}: {} cannot import zarr, ome_zarr and numpy under CI (.ci/run installs .ci/requirements.txt)",
        p.display()
    );
    eprintln!("SKIPPED {test}: no Python with zarr, ome_zarr and numpy (set LUMIVOL_PYTHON)");
    None
}

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join(name)
}

fn run(py: &Path, args: &[&std::ffi::OsStr]) -> String {
    let out = Command::new(py).args(args).output().unwrap();
    assert!(out.status.success(), "{:?} failed: {}", args, String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// Voxel (t, c, z, y, x) of make_store.py's level 0.
fn py_value(t: usize, c: usize, x: usize, y: usize, z: usize) -> f64 {
    ((7 * x + 13 * y + 29 * z + 1000 * c + 500 * t) % 4096) as f64
}

#[test]
fn stores_written_by_python_read_back() {
    let Some(py) = python("stores_written_by_python_read_back") else { return };
    let dir = tempfile::tempdir().unwrap();
    for variant in ["v04", "v05", "v05-sharded"] {
        let out = dir.path().join(format!("{variant}.zarr"));
        run(&py, &[script("make_store.py").as_os_str(), out.as_os_str(), variant.as_ref()]);
        let z = OmeZarr::open(&out).unwrap();
        let version = if variant == "v04" { NgffVersion::V04 } else { NgffVersion::V05 };
        assert_eq!(z.multiscale.version, version, "{variant}");
        assert_eq!(z.levels.len(), 2);
        assert_eq!(z.levels[0].dims, [37, 29, 23]);
        assert_eq!(z.levels[1].dims, [19, 15, 12]);
        // Micrometres in the store, millimetres in lumivol's world.
        let g0 = &z.levels[0].geometry;
        assert_near(g0.spacing, DVec3::new(0.5, 0.75, 1.25) * 1e-3, variant);
        assert_near(g0.origin, DVec3::new(10.0, -5.0, 3.0) * 1e-3, variant);
        let g1 = &z.levels[1].geometry;
        assert_near(g1.spacing, DVec3::new(1.0, 1.5, 2.5) * 1e-3, variant);
        assert_near(g1.origin, DVec3::new(10.25, -4.625, 3.625) * 1e-3, variant);
        let times = if variant == "v04" { 2 } else { 1 };
        for t in 0..times {
            for c in 0..2 {
                for level in 0..2 {
                    let sel = Selection { level, channel: Some(c), time: Some(t), strict: true };
                    let (v, report) = z.read_level(&sel, &Limits::default()).unwrap();
                    assert!(report.warnings.is_empty(), "{variant}: {:?}", report.warnings);
                    let step = 1 << level;
                    let [nx, ny, nz] = v.dims();
                    for (x, y, zz) in
                        (0..nz).flat_map(|zz| (0..ny).flat_map(move |y| (0..nx).map(move |x| (x, y, zz))))
                    {
                        let want = py_value(t, c, step * x, step * y, step * zz);
                        assert_eq!(
                            v.value(x, y, zz),
                            want,
                            "{variant} t{t} c{c} level {level} at {x},{y},{zz}"
                        );
                    }
                }
            }
        }
        // Without --channel: channel 0, with a warning.
        let (v, report) = z.read_level(&Selection::default(), &Limits::default()).unwrap();
        assert_eq!(v.value(1, 0, 0), 7.0);
        assert!(report.warnings.iter().any(|w| w.contains("2 channels")), "{:?}", report.warnings);
        let bad = Selection { channel: Some(2), ..Selection::default() };
        assert!(z.read_level(&bad, &Limits::default()).unwrap_err().to_string().contains("channel 2"));
    }
}

#[test]
fn stores_written_by_lumivol_read_in_python() {
    let Some(py) = python("stores_written_by_lumivol_read_in_python") else { return };
    let dir = tempfile::tempdir().unwrap();
    let vol = generated();
    let variants = [
        ("v05", WriteOptions { chunk: 16, ..WriteOptions::default() }, 0.5),
        ("v04", WriteOptions { chunk: 16, version: NgffVersion::V04, ..WriteOptions::default() }, 0.4),
        ("v05-sharded", WriteOptions { chunk: 8, shard: Some(2), ..WriteOptions::default() }, 0.5),
    ];
    for (name, opts, version) in variants {
        let z = written(&vol, dir.path(), name, &opts);
        let json: Value =
            serde_json::from_str(&run(&py, &[script("check_store.py").as_os_str(), z.root().as_os_str()]))
                .unwrap();
        assert_eq!(json["version"].as_str().unwrap(), format!("{version}"), "{name}");
        let axes: Vec<&str> =
            json["axes"].as_array().unwrap().iter().map(|a| a["name"].as_str().unwrap()).collect();
        assert_eq!(axes, ["z", "y", "x"]);
        let levels = json["levels"].as_array().unwrap();
        assert_eq!(levels.len(), z.levels.len(), "{name}");
        for (l, (py_level, level)) in levels.iter().zip(&z.levels).enumerate() {
            let d = level.dims;
            let shape: Vec<u64> =
                py_level["shape"].as_array().unwrap().iter().map(|s| s.as_u64().unwrap()).collect();
            assert_eq!(shape, vec![d[2] as u64, d[1] as u64, d[0] as u64], "{name} level {l}");
            let (v, _) =
                z.read_level(&Selection { level: l, ..Selection::default() }, &Limits::default()).unwrap();
            let sum: f64 = (0..v.voxel_count()).map(|i| v.data().get_f64(i)).sum();
            assert_eq!(py_level["sum"].as_f64().unwrap(), sum, "{name} level {l}");
            if l == 0 {
                let expect = (0..v.voxel_count()).map(|i| vol.data().get_f64(i)).sum::<f64>();
                assert_eq!(sum, expect);
            }
            let t = &py_level["transforms"];
            let g = &level.geometry;
            let scale: Vec<f64> =
                t[0]["scale"].as_array().unwrap().iter().map(|s| s.as_f64().unwrap()).collect();
            let shift: Vec<f64> =
                t[1]["translation"].as_array().unwrap().iter().map(|s| s.as_f64().unwrap()).collect();
            assert_near(DVec3::new(scale[2], scale[1], scale[0]), g.spacing, name);
            assert_near(DVec3::new(shift[2], shift[1], shift[0]), g.origin, name);
        }
    }
}

/// A store Python wrote, read block by block (`lumivol render --stream`): level 0's blocks are
/// its voxels and level 1's its decimated level (ome-zarr's pyramid, not means), in every
/// variant, with the channel chosen; blocks past its levels are averaged from level 1.
#[test]
fn stores_written_by_python_stream_block_by_block() {
    use lumivol_core::multires::stream::BlockSource;
    use lumivol_core::multires::{BlockLayout, BlockSize};
    let Some(py) = python("stores_written_by_python_stream_block_by_block") else { return };
    let dir = tempfile::tempdir().unwrap();
    for variant in ["v04", "v05-sharded"] {
        let out = dir.path().join(format!("{variant}.zarr"));
        run(&py, &[script("make_store.py").as_os_str(), out.as_os_str(), variant.as_ref()]);
        let z = OmeZarr::open(&out).unwrap();
        let sel = Selection { channel: Some(1), time: Some(0), strict: true, ..Selection::default() };
        let src = lumivol_zarr::ZarrBlocks::open(z, sel).unwrap();
        assert_eq!(src.usable_levels(), 2, "{variant}");
        let lay = BlockLayout::new([37, 29, 23], BlockSize::B8);
        for b in 0..lay.block_count() {
            let o = lay.coords(b).map(|c| c * 8);
            for (l, step) in [(0usize, 1usize), (1, 2)] {
                let s = 8 >> l;
                let got = src.read_block(&lay, b, l).unwrap();
                for (i, &v) in got.iter().enumerate() {
                    let (x, y, zz) = (i % s, (i / s) % s, i / (s * s));
                    // Clamped at the far faces to the level's last sample.
                    let at =
                        |a: usize, n: usize, q: usize| ((o[a] / step + q).min(n.div_ceil(step) - 1)) * step;
                    let want = py_value(0, 1, at(0, 37, x), at(1, 29, y), at(2, 23, zz));
                    assert_eq!(v as f64, want, "{variant} block {b} level {l} sample {i}");
                }
            }
            let l2 = src.read_block(&lay, b, 2).unwrap();
            let l1 = src.read_block(&lay, b, 1).unwrap();
            let mean =
                (0..8).map(|k| l1[(k & 1) + 4 * ((k >> 1) & 1) + 16 * (k >> 2)] as f64).sum::<f64>() / 8.0;
            assert!((l2[0] as f64 - mean).abs() < 1e-3, "{variant} block {b}: level 2 averages level 1");
        }
        assert!(src.warnings().iter().all(|w| !w.contains("missing")), "{:?}", src.warnings());
    }
}
