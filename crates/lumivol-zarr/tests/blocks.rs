//! A store's pyramid read block by block (`ZarrBlocks`, the source of `lumivol render
//! --stream`): the blocks of a store `convert` wrote are the in-memory blocks, sample for
//! sample, at every level (the levels past the store's last averaged from it); a streamed
//! volume over it converges to the in-memory blocks; a missing chunk reads as the fill value
//! with a warning (an error when strict) and a corrupt one fails its block, reported, never a
//! panic.

mod common;

use lumivol_core::multires::stream::{BlockSource, StreamedVolume};
use lumivol_core::multires::{build_block, BlockLayout, BlockSize, Interblock, Selection as LodSelection};
use lumivol_core::progress::NoProgress;
use lumivol_core::{Geometry, Volume, VoxelData};
use lumivol_zarr::{write, OmeZarr, Selection, WriteOptions, ZarrBlocks};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// An f32 field of 64×48×32 voxels (whole 16³ blocks, every store level an exact half).
fn field() -> Volume {
    let (nx, ny, nz) = (64, 48, 32);
    let mut v = Vec::with_capacity(nx * ny * nz);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let (fx, fy, fz) = (x as f32, y as f32, z as f32);
                v.push(
                    100.0 * ((fx * 0.21).sin() * (fy * 0.13).cos() + 0.01 * fz * fz)
                        + 3.0 * ((x * 7 + y * 3 + z) % 5) as f32,
                );
            }
        }
    }
    Volume::new([nx, ny, nz], VoxelData::F32(v.into()), Geometry::default()).unwrap()
}

fn store(dir: &Path, vol: &Volume) -> PathBuf {
    let out = dir.join("f.ome.zarr");
    let opts = WriteOptions { chunk: 16, ..WriteOptions::default() };
    write(vol, &out, &opts, &NoProgress).unwrap();
    out
}

fn blocks(root: &Path, strict: bool) -> ZarrBlocks {
    let z = OmeZarr::open(root).unwrap();
    ZarrBlocks::open(z, Selection { strict, ..Selection::default() }).unwrap()
}

#[test]
fn the_blocks_of_a_converted_store_are_the_in_memory_blocks() {
    let dir = tempfile::tempdir().unwrap();
    let vol = field();
    let root = store(dir.path(), &vol);
    let src = blocks(&root, false);
    assert_eq!(src.usable_levels(), 3, "levels 64, 32 and 16 voxels wide");
    let lay = BlockLayout::new(vol.dims(), BlockSize::B16);
    for b in 0..lay.block_count() {
        let want = build_block(&vol, &lay, b);
        for l in 1..lay.levels {
            let got = src.read_block(&lay, b, l).unwrap();
            assert_eq!(got, want.levels[l - 1], "block {b} level {l}");
        }
        let got = src.read_block(&lay, b, 0).unwrap();
        let o = lay.coords(b).map(|c| c * 16);
        assert_eq!(got[5 + 16 * (6 + 16 * 7)], vol.value(o[0] + 5, o[1] + 6, o[2] + 7) as f32);
    }
    // Reading a level whole (the streamed volume's base) gives the same blocks.
    let whole = src.read_level(&lay, 2, &NoProgress).unwrap();
    for b in 0..lay.block_count() {
        assert_eq!(
            &whole[b * 64..(b + 1) * 64],
            build_block(&vol, &lay, b).levels[1].as_slice(),
            "block {b}"
        );
    }
    assert!(src.read_block(&lay, lay.block_count(), 0).is_err());
    // Read by chunk (the groups one read serves), the same blocks: 16³ blocks in 16³ chunks
    // at level 0, 8³ boxes eight to a chunk at level 1, and the whole 16×12×8 level 2 (one
    // chunk) for the 24 blocks at level 2 and past it.
    for l in 0..lay.levels {
        let mut groups: std::collections::BTreeMap<u64, Vec<(u32, u8)>> = Default::default();
        for b in 0..lay.block_count() {
            groups.entry(src.group_of(&lay, (b as u32, l as u8))).or_default().push((b as u32, l as u8));
        }
        let most = groups.values().map(Vec::len).max().unwrap();
        assert_eq!(most, [1, 8, 24, 24, 24][l], "level {l}: blocks per chunk");
        for keys in groups.values() {
            for (&(b, _), got) in keys.iter().zip(src.read_group(&lay, keys)) {
                assert_eq!(got.unwrap(), src.read_block(&lay, b as usize, l).unwrap(), "block {b} level {l}");
            }
        }
    }
}

#[test]
fn a_streamed_store_converges_to_the_in_memory_blocks() {
    let dir = tempfile::tempdir().unwrap();
    let vol = Arc::new(field());
    let root = store(dir.path(), &vol);
    let sv =
        StreamedVolume::open(Arc::new(blocks(&root, false)), BlockSize::B16, 4 << 20, &NoProgress).unwrap();
    let sk = sv.skeleton().unwrap();
    let sel = LodSelection::forced(&sk, Interblock::Blend, |c| (c[0] % 3) as u8);
    let plan = sv.plan(&sel, &[], None);
    let r = sv.fetch(&plan, &NoProgress).unwrap();
    assert!(r.failed.is_empty() && r.read == plan.len(), "{r:?}");
    let (mr, levels) = sv.snapshot(&sel.levels).unwrap();
    assert_eq!(levels, sel.levels);
    let mem = lumivol_core::multires::MultiresVolume::build_serial(vol.clone(), BlockSize::B16).unwrap();
    let a = lumivol_core::multires::Atlas::new(&mr, &sel, Interblock::Blend).unwrap();
    let b = lumivol_core::multires::Atlas::new(&mem, &sel, Interblock::Blend).unwrap();
    assert_eq!(a.data(), b.data());
    assert!(sv.counters().resident_bytes <= 4 << 20);
}

/// The file of level 0's chunk (x, y, z) in a Zarr v3 store (array order z, y, x).
fn chunk(root: &Path, x: usize, y: usize, z: usize) -> PathBuf {
    root.join(format!("0/c/{z}/{y}/{x}"))
}

#[test]
fn missing_and_corrupt_chunks_are_reported_never_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let vol = field();
    let root = store(dir.path(), &vol);
    let lay = BlockLayout::new(vol.dims(), BlockSize::B16);
    std::fs::remove_file(chunk(&root, 1, 0, 0)).unwrap();
    std::fs::write(chunk(&root, 2, 0, 0), b"not zstd at all").unwrap();
    let src = blocks(&root, false);
    // Missing: the fill value, and a warning.
    let got = src.read_block(&lay, lay.linear([1, 0, 0]), 0).unwrap();
    assert!(got.iter().all(|&v| v == 0.0));
    assert!(src.warnings().iter().any(|w| w.contains("missing")), "{:?}", src.warnings());
    // Corrupt: an error naming the level.
    let e = src.read_block(&lay, lay.linear([2, 0, 0]), 0).unwrap_err().to_string();
    assert!(e.contains("level 0"), "{e}");
    // Strict: the missing chunk is an error too.
    let strict = blocks(&root, true);
    let e = strict.read_block(&lay, lay.linear([1, 0, 0]), 0).unwrap_err().to_string();
    assert!(e.contains("missing"), "{e}");
    // Streamed: the corrupt block fails, is reported, and stays at its base level.
    let sv = StreamedVolume::open(Arc::new(src), BlockSize::B16, 4 << 20, &NoProgress).unwrap();
    let keys = [(lay.linear([2, 0, 0]) as u32, 0u8), (lay.linear([3, 0, 0]) as u32, 0u8)];
    let r = sv.fetch(&keys, &NoProgress).unwrap();
    assert_eq!((r.read, r.failed.len()), (1, 1), "{r:?}");
    assert_eq!(sv.counters().failed, 1);
}
