//! Generated volumes whose voxels the tests know in closed form.
#![allow(dead_code)]

use glam::{DMat3, DVec3};
use lumivol_core::{Geometry, Volume, VoxelData};
use lumivol_zarr::{write, OmeZarr, WriteOptions};
use std::path::Path;

/// Dimensions of the generated volume: odd, and no multiple of the chunk edge.
pub const DIMS: [usize; 3] = [37, 29, 23];

/// Voxel (x, y, z) of the generated volume.
pub fn value(x: usize, y: usize, z: usize) -> u16 {
    ((7 * x + 13 * y + 29 * z) % 4096) as u16
}

/// The generated u16 volume, spacing (0.5, 0.75, 1.25), origin (10, -5, 3), axes along +x, +y, +z.
pub fn generated() -> Volume {
    let [nx, ny, nz] = DIMS;
    let mut v = Vec::with_capacity(nx * ny * nz);
    for z in 0..nz {
        for y in 0..ny {
            v.extend((0..nx).map(|x| value(x, y, z)));
        }
    }
    let g = Geometry {
        spacing: DVec3::new(0.5, 0.75, 1.25),
        origin: DVec3::new(10.0, -5.0, 3.0),
        direction: DMat3::IDENTITY,
    };
    Volume::new(DIMS, VoxelData::U16(v.into()), g).unwrap().with_name("generated")
}

/// Writes `vol` at `dir/name` with `opts` and opens it.
pub fn written(vol: &Volume, dir: &Path, name: &str, opts: &WriteOptions) -> OmeZarr {
    let out = dir.join(name);
    write(vol, &out, opts, &lumivol_core::progress::NoProgress).unwrap();
    OmeZarr::open(&out).unwrap()
}

/// Asserts two vectors agree to 1e-9.
pub fn assert_near(a: DVec3, b: DVec3, what: &str) {
    assert!((a - b).abs().max_element() < 1e-9, "{what}: {a} vs {b}");
}
