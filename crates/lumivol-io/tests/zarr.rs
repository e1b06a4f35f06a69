//! OME-Zarr stores open through `lumivol_io::load` like any file (feature `zarr`).
#![cfg(feature = "zarr")]

use lumivol_core::{Geometry, Limits, Volume, VoxelData};
use lumivol_io::{detect_format, load, load_with_warnings, Format, ReadOptions, StoreSelection};

fn volume() -> Volume {
    let v: Vec<i16> = (0..20 * 12 * 9).map(|i| (i % 1000) as i16 - 300).collect();
    Volume::new(
        [20, 12, 9],
        VoxelData::I16(v.into()),
        Geometry::with_spacing(glam::DVec3::new(0.5, 0.5, 2.0)),
    )
    .unwrap()
}

#[test]
fn a_store_loads_like_a_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("scan.ome.zarr");
    let opts = lumivol_zarr::WriteOptions { chunk: 8, ..Default::default() };
    lumivol_zarr::write(&volume(), &out, &opts, &lumivol_core::progress::NoProgress).unwrap();
    assert_eq!(detect_format(&out), Some(Format::OmeZarr));
    // An empty folder named *.zarr is a store too (and then a clear error), not a DICOM series.
    let empty = dir.path().join("empty.zarr");
    std::fs::create_dir(&empty).unwrap();
    assert_eq!(detect_format(&empty), Some(Format::OmeZarr));
    assert!(load(&empty, &ReadOptions::default()).unwrap_err().to_string().contains("no zarr.json"));

    let v = load(&out, &ReadOptions::default()).unwrap();
    assert_eq!(v.name, "scan.ome.zarr");
    assert_eq!(v.data(), volume().data());
    assert_eq!(v.geometry, volume().geometry);
    let coarse =
        ReadOptions { store: StoreSelection { level: 1, ..Default::default() }, ..Default::default() };
    let (v, warnings) = load_with_warnings(&out, &coarse).unwrap();
    assert_eq!(v.dims(), [10, 6, 5]);
    assert!(warnings.is_empty(), "{warnings:?}");
    let small = ReadOptions { limits: Limits { max_voxels: 500, ..Limits::default() }, ..Default::default() };
    let e = load(&out, &small).unwrap_err().to_string();
    assert!(e.contains("scan.ome.zarr") && e.contains("--level 1"), "{e}");
}
