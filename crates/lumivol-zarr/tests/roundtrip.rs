//! Stores written by `lumivol_zarr::write` read back to the same voxels, world transform and
//! levels: every level of every variant (NGFF 0.5, 0.4, 0.5 sharded), against closed forms.

mod common;

use common::{assert_near, generated, value, written, DIMS};
use glam::{DMat3, DVec3};
use lumivol_core::progress::Counter;
use lumivol_core::{Geometry, Limits, Rescale, Volume};
use lumivol_zarr::{write, NgffVersion, Selection, WriteOptions};

fn variants() -> Vec<(&'static str, WriteOptions)> {
    let base = WriteOptions { chunk: 16, ..WriteOptions::default() };
    vec![
        ("v05", base.clone()),
        ("v04", WriteOptions { version: NgffVersion::V04, ..base.clone() }),
        ("v05-sharded", WriteOptions { shard: Some(2), chunk: 8, ..base }),
    ]
}

/// The mean of level 0's cell of level-1 voxel (x, y, z), rounded: computed here directly.
fn level1(x: usize, y: usize, z: usize) -> u16 {
    let (mut sum, mut n) = (0u32, 0u32);
    for zz in 2 * z..(2 * z + 2).min(DIMS[2]) {
        for yy in 2 * y..(2 * y + 2).min(DIMS[1]) {
            for xx in 2 * x..(2 * x + 2).min(DIMS[0]) {
                sum += value(xx, yy, zz) as u32;
                n += 1;
            }
        }
    }
    (sum as f64 / n as f64).round() as u16
}

#[test]
fn every_level_of_every_variant_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let vol = generated();
    for (name, opts) in variants() {
        let z = written(&vol, dir.path(), name, &opts);
        assert_eq!(z.multiscale.version, opts.version, "{name}");
        // Halved until the coarsest fits one chunk (edge 16 or 8).
        let dims: Vec<[usize; 3]> = z.levels.iter().map(|l| l.dims).collect();
        let expect = if opts.chunk == 16 {
            vec![[37, 29, 23], [19, 15, 12], [10, 8, 6]]
        } else {
            vec![[37, 29, 23], [19, 15, 12], [10, 8, 6], [5, 4, 3]]
        };
        assert_eq!(dims, expect, "{name}");
        for (l, level) in z.levels.iter().enumerate() {
            // Level l: spacing · 2^l, origin at the centre of its first cell.
            let f = (1u32 << l) as f64;
            let s = DVec3::new(0.5, 0.75, 1.25);
            assert_near(level.geometry.spacing, s * f, name);
            assert_near(level.geometry.origin, DVec3::new(10.0, -5.0, 3.0) + s * (f - 1.0) * 0.5, name);
            assert_eq!(level.geometry.direction, DMat3::IDENTITY);
            let sel = Selection { level: l, strict: true, ..Selection::default() };
            let (v, report) = z.read_level(&sel, &Limits::default()).unwrap();
            assert!(report.warnings.is_empty(), "{name}: {:?}", report.warnings);
            assert_eq!(v.dims(), level.dims);
            assert_eq!(v.geometry, level.geometry);
            let [nx, ny, nz] = v.dims();
            for zz in 0..nz {
                for yy in 0..ny {
                    for xx in 0..nx {
                        let want = match l {
                            0 => value(xx, yy, zz),
                            1 => level1(xx, yy, zz),
                            _ => continue,
                        };
                        assert_eq!(v.value(xx, yy, zz), want as f64, "{name} level {l} at {xx},{yy},{zz}");
                    }
                }
            }
        }
    }
}

#[test]
fn sharded_store_has_shards_of_chunks() {
    let dir = tempfile::tempdir().unwrap();
    let z = written(&generated(), dir.path(), "s.ome.zarr", &variants()[2].1);
    let m = &z.levels[0].meta;
    assert_eq!(m.chunks, vec![16, 16, 16]);
    assert_eq!(m.inner_chunks, Some(vec![8, 8, 8]));
    assert!(m.codecs[0].starts_with("sharding_indexed(bytes, zstd"), "{:?}", m.codecs);
    // 3 × 2 × 2 shard files at level 0.
    let shards = walk(&z.root().join("0")).into_iter().filter(|p| !p.ends_with("zarr.json")).count();
    assert_eq!(shards, 12);
}

fn walk(d: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = vec![];
    for e in std::fs::read_dir(d).unwrap().flatten() {
        if e.path().is_dir() {
            out.extend(walk(&e.path()));
        } else {
            out.push(e.path());
        }
    }
    out
}

#[test]
fn flipped_axes_keep_every_voxel_in_its_world_place() {
    let dir = tempfile::tempdir().unwrap();
    let mut vol = generated();
    // As NIfTI's RAS read into LPS: i and j point backwards.
    vol.geometry.direction = DMat3::from_diagonal(DVec3::new(-1.0, -1.0, 1.0));
    let out = dir.path().join("flipped.ome.zarr");
    let report = write(&vol, &out, &WriteOptions::default(), &lumivol_core::progress::NoProgress).unwrap();
    assert!(report.notes.iter().any(|n| n.contains("flipped")), "{:?}", report.notes);
    let z = lumivol_zarr::OmeZarr::open(&out).unwrap();
    let (back, _) = z.read_level(&Selection::default(), &Limits::default()).unwrap();
    assert_eq!(back.geometry.direction, DMat3::IDENTITY);
    for idx in [[0, 0, 0], [36, 0, 5], [3, 28, 22], [17, 11, 9]] {
        let w = vol.geometry.index_to_world(DVec3::new(idx[0] as f64, idx[1] as f64, idx[2] as f64));
        let j = back.geometry.world_to_index(w).round();
        assert_near(back.geometry.index_to_world(j), w, "world position");
        let [x, y, zz] = [j.x as usize, j.y as usize, j.z as usize];
        assert_eq!(back.value(x, y, zz), vol.value(idx[0], idx[1], idx[2]), "{idx:?}");
    }
}

#[test]
fn rescaled_volume_is_written_as_its_values() {
    let dir = tempfile::tempdir().unwrap();
    let vol = generated().with_rescale(Rescale { slope: 2.0, intercept: -10.0 }).unwrap();
    let z = written(&vol, dir.path(), "r.ome.zarr", &WriteOptions::default());
    let (back, _) = z.read_level(&Selection::default(), &Limits::default()).unwrap();
    assert_eq!(back.scalar_type(), lumivol_core::ScalarType::F32);
    assert_eq!(back.value(5, 6, 7), 2.0 * value(5, 6, 7) as f64 - 10.0);
}

#[test]
fn refused_writes() {
    let dir = tempfile::tempdir().unwrap();
    let mut vol = generated();
    let a = std::f64::consts::FRAC_PI_6;
    vol.geometry.direction = DMat3::from_rotation_z(a);
    let e =
        write(&vol, &dir.path().join("rot"), &WriteOptions::default(), &lumivol_core::progress::NoProgress)
            .unwrap_err();
    assert!(e.to_string().contains("rotated"), "{e}");
    let full = dir.path().join("full");
    std::fs::create_dir(&full).unwrap();
    std::fs::write(full.join("x"), b"keep me").unwrap();
    let e = write(&generated(), &full, &WriteOptions::default(), &lumivol_core::progress::NoProgress)
        .unwrap_err();
    assert!(e.to_string().contains("refusing to overwrite"), "{e}");
    for bad in [
        WriteOptions { shard: Some(2), version: NgffVersion::V04, ..WriteOptions::default() },
        WriteOptions { chunk: 0, ..WriteOptions::default() },
        WriteOptions { shard: Some(64), ..WriteOptions::default() },
        WriteOptions { zstd_level: 0, ..WriteOptions::default() },
    ] {
        assert!(
            write(&generated(), &dir.path().join("b"), &bad, &lumivol_core::progress::NoProgress).is_err(),
            "{bad:?}"
        );
    }
}

#[test]
fn progress_counts_every_chunk_and_cancel_stops() {
    let dir = tempfile::tempdir().unwrap();
    let c = Counter::default();
    write(&generated(), &dir.path().join("p"), &WriteOptions { chunk: 16, ..WriteOptions::default() }, &c)
        .unwrap();
    // 3·2·2 + 2·1·1 + 1 chunks over the three levels.
    assert_eq!(c.done.load(std::sync::atomic::Ordering::Relaxed), 15);
    assert_eq!(c.total.load(std::sync::atomic::Ordering::Relaxed), 15);
    let c = Counter::default();
    c.cancel.store(true, std::sync::atomic::Ordering::Relaxed);
    let e = write(&generated(), &dir.path().join("q"), &WriteOptions::default(), &c).unwrap_err();
    assert!(e.to_string().to_lowercase().contains("cancel"), "{e}");
}

#[test]
fn a_level_over_the_memory_limit_names_one_that_fits() {
    let dir = tempfile::tempdir().unwrap();
    let z = written(&generated(), dir.path(), "l", &WriteOptions { chunk: 16, ..WriteOptions::default() });
    let limits = Limits { max_voxels: 2000, ..Limits::default() };
    let e = z.read_level(&Selection::default(), &limits).unwrap_err().to_string();
    assert!(e.contains("level 0") && e.contains("--level 2 (10x8x6 fits)"), "{e}");
    let (v, _) = z.read_level(&Selection { level: 2, ..Selection::default() }, &limits).unwrap();
    assert_eq!(v.dims(), [10, 8, 6]);
    let e = z.read_level(&Selection { level: 3, ..Selection::default() }, &limits).unwrap_err().to_string();
    assert!(e.contains("levels 0 to 2"), "{e}");
}

#[test]
fn box_reads_match_the_level() {
    let dir = tempfile::tempdir().unwrap();
    let z = written(&generated(), dir.path(), "b", &WriteOptions { chunk: 8, ..WriteOptions::default() });
    let (data, report) = z.read_box(&Selection::default(), [5, 3, 7], [10, 9, 4]).unwrap();
    // x 5..15 touches chunks 0..1, y 3..12 0..1, z 7..11 0..1: 8 chunks.
    assert_eq!(report.chunks, 8);
    let v = Volume::new([10, 9, 4], data, Geometry::default()).unwrap();
    assert_eq!(v.value(0, 0, 0), value(5, 3, 7) as f64);
    assert_eq!(v.value(9, 8, 3), value(14, 11, 10) as f64);
    assert!(z.read_box(&Selection::default(), [30, 0, 0], [10, 1, 1]).is_err());
}

#[test]
fn axes_in_another_order_are_permuted_to_x_fastest() {
    let dir = tempfile::tempdir().unwrap();
    let z = written(
        &generated(),
        dir.path(),
        "p",
        &WriteOptions { chunk: 16, levels: Some(1), ..Default::default() },
    );
    // Name the stored axes x, y, z instead of z, y, x: the first array dimension is now x.
    let p = z.root().join("zarr.json");
    let mut j: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    let axes = &mut j["attributes"]["ome"]["multiscales"][0]["axes"];
    for (k, name) in ["x", "y", "z"].iter().enumerate() {
        axes[k]["name"] = serde_json::json!(name);
    }
    std::fs::write(&p, serde_json::to_vec(&j).unwrap()).unwrap();
    let z = lumivol_zarr::OmeZarr::open(z.root()).unwrap();
    let (v, _) = z.read_level(&Selection::default(), &Limits::default()).unwrap();
    assert_eq!(v.dims(), [23, 29, 37]);
    // Stored scale (z, y, x) = (1.25, 0.75, 0.5) now reads as (x, y, z).
    assert_near(v.geometry.spacing, DVec3::new(1.25, 0.75, 0.5), "spacing");
    for (a, b, c) in [(0, 0, 0), (22, 28, 36), (5, 17, 30), (11, 3, 1)] {
        assert_eq!(v.value(a, b, c), value(c, b, a) as f64, "{a},{b},{c}");
    }
}

/// `write_generated` (stores larger than memory, written chunk by chunk): every level reads
/// back to the function it was written from, with `write`'s geometry per level.
#[test]
fn generated_stores_read_back_to_their_function() {
    let dir = tempfile::tempdir().unwrap();
    let f = |l: usize, p: [usize; 3]| (100 * l + 7 * p[0] + 3 * p[1] + p[2]) as u16;
    let geo = Geometry {
        spacing: DVec3::new(0.5, 0.75, 1.25),
        origin: DVec3::new(1.0, 2.0, 3.0),
        ..Geometry::default()
    };
    for (name, opts) in variants() {
        let out = dir.path().join(name);
        let r = lumivol_zarr::write::write_generated(&out, "g", DIMS, geo, &opts, &f, &Counter::default())
            .unwrap();
        let z = lumivol_zarr::OmeZarr::open(&out).unwrap();
        assert_eq!(r.levels.len(), z.levels.len());
        // The same levels and geometry `write` gives the volume of these dims.
        let vol = Volume::new(DIMS, lumivol_core::VoxelData::U16(vec![0; DIMS.iter().product()].into()), geo)
            .unwrap();
        let w = written(&vol, dir.path(), &format!("{name}-ref"), &opts);
        for (a, b) in z.levels.iter().zip(&w.levels) {
            assert_eq!(a.dims, b.dims, "{name}");
            assert_near(a.geometry.origin, b.geometry.origin, name);
            assert_near(a.geometry.spacing, b.geometry.spacing, name);
        }
        for l in 0..z.levels.len() {
            let (v, _) =
                z.read_level(&Selection { level: l, ..Selection::default() }, &Limits::default()).unwrap();
            let [nx, ny, nz] = v.dims();
            for (x, y, zz) in [(0, 0, 0), (nx - 1, ny - 1, nz - 1), (nx / 2, ny / 3, nz / 2)] {
                assert_eq!(v.value(x, y, zz), f(l, [x, y, zz]) as f64, "{name} level {l}");
            }
        }
        assert!(lumivol_zarr::write::write_generated(&out, "g", DIMS, geo, &opts, &f, &Counter::default())
            .is_err());
    }
}
