//! Bad stores: missing chunks, wrong or malicious metadata, truncated chunks and shards,
//! decompression bombs, files that are no files. Each gives a clear error (or, for missing
//! chunks, the fill value with a report), never a panic, a hang or a huge allocation.

mod common;

use common::{generated, written};
use lumivol_core::Limits;
use lumivol_zarr::{OmeZarr, Selection, WriteOptions, ZarrError};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

fn store(dir: &Path, name: &str, opts: WriteOptions) -> PathBuf {
    written(&generated(), dir, name, &opts).root().to_path_buf()
}

fn small() -> WriteOptions {
    WriteOptions { chunk: 16, levels: Some(1), ..WriteOptions::default() }
}

fn read(root: &Path, strict: bool) -> Result<lumivol_core::Volume, ZarrError> {
    let z = OmeZarr::open(root)?;
    let sel = Selection { strict, ..Selection::default() };
    z.read_level(&sel, &Limits::default()).map(|(v, _)| v)
}

fn err(root: &Path) -> String {
    match read(root, false) {
        Ok(_) => panic!("{} read without error", root.display()),
        Err(e) => e.to_string(),
    }
}

/// Edits the JSON value at `pointer` in the store's file `file`.
fn edit_json(root: &Path, file: &str, pointer: &str, f: &dyn Fn(&mut Value)) {
    let p = root.join(file);
    let mut j: Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    f(j.pointer_mut(pointer).unwrap());
    std::fs::write(&p, serde_json::to_vec(&j).unwrap()).unwrap();
}

/// Edits level 0's `zarr.json`.
fn edit_array(root: &Path, f: &dyn Fn(&mut Value)) {
    edit_json(root, "0/zarr.json", "", f)
}

/// Edits the group's `multiscales` entry.
fn edit_group(root: &Path, f: &dyn Fn(&mut Value)) {
    edit_json(root, "zarr.json", "/attributes/ome/multiscales/0", f)
}

/// An edit of a fresh store and the words its error must hold.
type Case = (Box<dyn Fn(&mut Value)>, &'static str);
/// Applies an edit to one of a store's metadata files.
type Editor = fn(&Path, &dyn Fn(&mut Value));

/// Applies each case's edit through `edit` to a fresh store and checks the error.
fn check_cases(dir: &Path, prefix: &str, edit: Editor, cases: Vec<Case>) {
    for (i, (f, want)) in cases.into_iter().enumerate() {
        let root = store(dir, &format!("{prefix}{i}"), small());
        edit(&root, &*f);
        let e = err(&root);
        assert!(e.contains(want), "{prefix} case {i}: {e}");
    }
}

#[test]
fn missing_chunk_is_fill_value_with_a_report_or_an_error_when_strict() {
    let dir = tempfile::tempdir().unwrap();
    let root = store(dir.path(), "m", small());
    // Chunk (z 1, y 0, x 2) covers x 32..37, y 0..16, z 16..23.
    std::fs::remove_file(root.join("0/c/1/0/2")).unwrap();
    let z = OmeZarr::open(&root).unwrap();
    let (v, report) = z.read_level(&Selection::default(), &Limits::default()).unwrap();
    assert_eq!((report.missing, report.chunks), (1, 12));
    assert!(report.warnings[0].contains("1 of 12 chunks of level 0 are missing"), "{:?}", report.warnings);
    assert_eq!(v.value(33, 5, 20), 0.0);
    assert_eq!(v.value(31, 5, 20), common::value(31, 5, 20) as f64);
    let e = read(&root, true).unwrap_err();
    assert!(matches!(e, ZarrError::MissingChunks { missing: 1, total: 12, .. }), "{e}");
}

#[test]
fn truncated_chunk_and_shard_give_errors() {
    let dir = tempfile::tempdir().unwrap();
    let root = store(dir.path(), "t", small());
    let chunk = root.join("0/c/0/0/0");
    let bytes = std::fs::read(&chunk).unwrap();
    std::fs::write(&chunk, &bytes[..bytes.len() / 2]).unwrap();
    let e = err(&root);
    assert!(e.contains("level 0: reading"), "{e}");

    let root = store(dir.path(), "s", WriteOptions { chunk: 8, shard: Some(2), ..small() });
    let shard = root.join("0/c/0/0/0");
    let bytes = std::fs::read(&shard).unwrap();
    for keep in [bytes.len() - 10, bytes.len() / 2, 3, 0] {
        std::fs::write(&shard, &bytes[..keep]).unwrap();
        let e = err(&root);
        assert!(e.contains("level 0: reading"), "{keep} bytes kept: {e}");
    }
}

#[test]
fn decompression_bomb_is_refused_before_decoding() {
    let dir = tempfile::tempdir().unwrap();
    let root = store(dir.path(), "b", small());
    // A zstd frame header claiming 2^40 bytes of content: zarrs would allocate that much.
    let mut frame = vec![0x28, 0xb5, 0x2f, 0xfd, 0xc0, 0x00];
    frame.extend_from_slice(&(1u64 << 40).to_le_bytes());
    frame.extend_from_slice(&[0; 16]);
    std::fs::write(root.join("0/c/0/0/0"), &frame).unwrap();
    let e = err(&root);
    assert!(e.contains("declares 1099511627776 bytes"), "{e}");
}

#[test]
fn huge_shapes_and_absurd_chunks_are_refused_without_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<Case> = vec![
        (Box::new(|j| j["shape"] = json!([1u64 << 40, 1u64 << 40, 1u64 << 40])), "overflows"),
        (Box::new(|j| j["shape"] = json!([100000, 100000, 100000])), "exceed the limit"),
        (
            Box::new(|j| j["chunk_grid"]["configuration"]["chunk_shape"] = json!([1 << 20, 1 << 20, 1])),
            "MiB decoded",
        ),
        (Box::new(|j| j["chunk_grid"]["configuration"]["chunk_shape"] = json!([1, 0, 1])), "has a zero"),
        (Box::new(|j| j["chunk_grid"]["configuration"]["chunk_shape"] = json!([1, 1])), "one per axis"),
        (Box::new(|j| j["shape"] = json!([-1, 4, 4])), "non-negative integers"),
        (Box::new(|j| j["shape"] = json!([0, 4, 4])), "empty"),
        (Box::new(|j| j["data_type"] = json!("complex64")), "data type \"complex64\""),
        (Box::new(|j| j["data_type"] = json!("uint64")), "unsupported"),
        (Box::new(|j| j["chunk_grid"]["name"] = json!("rectangular")), "chunk grid"),
        (Box::new(|j| j["node_type"] = json!("group")), "not an array"),
    ];
    check_cases(dir.path(), "h", edit_array, cases);
    // One chunk per voxel over a huge level: too many chunks to read.
    let root = store(dir.path(), "tiny", small());
    edit_array(&root, &|j| {
        j["shape"] = json!([1000, 1000, 1000]);
        j["chunk_grid"]["configuration"]["chunk_shape"] = json!([1, 1, 1]);
    });
    let z = OmeZarr::open(&root).unwrap();
    let e = z.read_level(&Selection::default(), &Limits::default()).unwrap_err().to_string();
    assert!(e.contains("chunks are too small"), "{e}");
}

#[test]
fn wrong_group_metadata_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<Case> = vec![
        (Box::new(|m| m["datasets"][0]["path"] = json!("../../etc")), "not a plain relative path"),
        (Box::new(|m| m["datasets"][0]["path"] = json!("/etc")), "not a plain relative path"),
        (Box::new(|m| m["datasets"][0]["path"] = json!("nothere")), "nothere"),
        (Box::new(|m| m["datasets"] = json!([])), "no datasets"),
        (Box::new(|m| m["axes"] = json!([{"name": "x", "type": "space"}])), "axes"),
        (Box::new(|m| m["datasets"][0]["coordinateTransformations"][0]["scale"] = json!([1, 2])), "3 axes"),
        (
            Box::new(|m| m["datasets"][0]["coordinateTransformations"][0]["scale"] = json!([1, 2, "x"])),
            "finite",
        ),
    ];
    check_cases(dir.path(), "g", edit_group, cases);
    let root = store(dir.path(), "garbage", small());
    std::fs::write(root.join("zarr.json"), b"{not json").unwrap();
    assert!(err(&root).contains("zarr.json"));
    std::fs::write(root.join("zarr.json"), br#"{"zarr_format": 3, "node_type": "group", "attributes": {}}"#)
        .unwrap();
    assert!(err(&root).contains("not an OME-Zarr"));
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    assert!(err(&empty).contains("no zarr.json or .zattrs"));
}

#[cfg(unix)]
#[test]
fn symlinks_out_of_the_store_and_fifos_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let root = store(dir.path(), "l", small());
    let secret = dir.path().join("secret");
    std::fs::write(&secret, vec![0u8; 16 * 16 * 16 * 2]).unwrap();
    let chunk = root.join("0/c/0/0/0");
    std::fs::remove_file(&chunk).unwrap();
    std::os::unix::fs::symlink(&secret, &chunk).unwrap();
    assert!(err(&root).contains("leads outside the store"));
    std::fs::remove_file(&chunk).unwrap();
    let status = std::process::Command::new("mkfifo").arg(&chunk).status().unwrap();
    assert!(status.success());
    // Opening a FIFO for reading would block for ever.
    assert!(err(&root).contains("not a regular file"));
}

#[test]
fn metadata_file_that_is_huge_is_not_read() {
    let dir = tempfile::tempdir().unwrap();
    let root = store(dir.path(), "big", small());
    let f = std::fs::File::create(root.join("zarr.json")).unwrap();
    f.set_len(1 << 30).unwrap(); // sparse: no disk used
    assert!(err(&root).contains("more than the 16 MiB"));
    // A level's own attributes file, which only zarrs reads (Zarr v2).
    let root = store(dir.path(), "v2", WriteOptions { version: lumivol_zarr::NgffVersion::V04, ..small() });
    let f = std::fs::File::create(root.join("0/.zattrs")).unwrap();
    f.set_len(1 << 30).unwrap();
    assert!(err(&root).contains("more than the 16 MiB"), "{}", err(&root));
}
