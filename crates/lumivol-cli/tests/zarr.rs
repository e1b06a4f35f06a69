//! `lumivol convert`, `lumivol info` and `lumivol render` on OME-Zarr stores, end to end:
//! a converted volume renders to the same picture as the volume itself, `info` describes the
//! store's levels, and bad stores or flags give one `error:` line, never a panic.

use std::path::Path;
use std::process::{Command, Output};

fn lumivol(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lumivol")).args(args).output().expect("could not run lumivol")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn ok(args: &[&str]) -> String {
    let out = lumivol(args);
    assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
    text(&out.stdout)
}

/// Fails with exactly one `error:` line on stderr, no panic; returns it.
fn one_error(args: &[&str]) -> String {
    let out = lumivol(args);
    let stderr = text(&out.stderr);
    assert!(!out.status.success() && !stderr.contains("panicked"), "{args:?}: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(lines.len() == 1 && lines[0].starts_with("error: "), "{args:?}: {stderr}");
    lines[0].to_string()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A raw u8 file of n³ voxels (a sphere with a gradient); the flags that read it.
fn raw_volume(dir: &Path, n: usize) -> (std::path::PathBuf, String) {
    let c = n as f64 / 2.0;
    let mut v = Vec::with_capacity(n * n * n);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let r = ((x as f64 - c).powi(2) + (y as f64 - c).powi(2) + (z as f64 - c).powi(2)).sqrt();
                v.push(if r < 0.4 * n as f64 { (100 + 3 * x) as u8 } else { 0 });
            }
        }
    }
    let p = dir.join("vol.raw");
    std::fs::write(&p, v).unwrap();
    (p, format!("{n},{n},{n}"))
}

/// An n³ raw volume converted (16³ chunks) to the store `dir/name`, with the flags that read
/// the raw volume, and `convert`'s output.
fn converted(dir: &Path, n: usize, name: &str) -> (std::path::PathBuf, [String; 3], String) {
    let store = dir.join(name);
    let (raw, dims) = raw_volume(dir, n);
    let input = [s(&raw).to_string(), "--raw-dims".to_string(), dims];
    let input_str: Vec<&str> = input.iter().map(String::as_str).collect();
    let out = ok(&[&["convert"][..], &input_str, &[s(&store), "--chunk", "16"]].concat());
    (store, input, out)
}

#[test]
fn converted_store_renders_the_same_picture_and_describes_itself() {
    let dir = tempfile::tempdir().unwrap();
    let (store, input, out) = converted(dir.path(), 48, "head.ome.zarr");
    let input: Vec<&str> = input.iter().map(String::as_str).collect();
    assert!(out.contains("OME-NGFF 0.5, 3 levels"), "{out}");
    let info = ok(&["info", s(&store)]);
    for want in [
        "OME-NGFF 0.5 on Zarr v3",
        "levels       3",
        "level 2",
        "[16, 16, 16]",
        "bytes, zstd",
        "x, y, z: 12 x 12 x 12",
    ] {
        assert!(info.contains(want), "{want:?} not in\n{info}");
    }
    // The store's level 0 is the volume: the same picture, byte for byte.
    let a = dir.path().join("a.png");
    let b = dir.path().join("b.png");
    ok(&[&["render"][..], &input, &["--preset", "auto", "--size", "48x48", "--out", s(&a)]].concat());
    ok(&["render", s(&store), "--preset", "auto", "--size", "48x48", "--out", s(&b)]);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    // A coarser level renders too, and info reads it.
    ok(&["render", s(&store), "--level", "1", "--size", "32x32", "--out", s(&b)]);
    assert!(ok(&["info", s(&store), "--level", "2"]).contains("dims         12 x 12 x 12"));

    let v2 = dir.path().join("v2.zarr");
    ok(&["convert", s(&store), s(&v2), "--ngff", "0.4", "--level", "1"]);
    assert!(ok(&["info", s(&v2)]).contains("OME-NGFF 0.4 on Zarr v2"));
    let sharded = dir.path().join("sh.zarr");
    ok(&[&["convert"][..], &input, &[s(&sharded), "--chunk", "8", "--shard", "2"]].concat());
    assert!(ok(&["info", s(&sharded)]).contains("in shards of [16, 16, 16]"));
}

#[test]
fn bad_stores_and_flags_give_one_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let (store, input, _) = converted(dir.path(), 32, "s.zarr");
    let input: Vec<&str> = input.iter().map(String::as_str).collect();
    let e = one_error(&[&["convert"][..], &input, &[s(&store)]].concat());
    assert!(e.contains("refusing to overwrite"), "{e}");
    assert!(one_error(&[&["convert"][..], &input].concat()).contains("OUTPUT"));
    let x = dir.path().join("x.zarr");
    let e = one_error(&[&["convert"][..], &input, &[s(&x), "--ngff", "0.4", "--shard", "2"]].concat());
    assert!(e.contains("sharding needs Zarr v3"), "{e}");
    assert!(one_error(&["render", s(&store), "--level", "7"]).contains("levels 0 to 1"));
    let e = one_error(&["render", s(&store), "--max-voxels", "5000"]);
    assert!(e.contains("--level 1"), "{e}");
    // A missing chunk renders with a warning, and is an error with --strict-chunks.
    std::fs::remove_file(store.join("0/c/0/0/0")).unwrap();
    let png = dir.path().join("m.png");
    let out = lumivol(&["render", s(&store), "--size", "16x16", "--out", s(&png)]);
    assert!(
        out.status.success() && text(&out.stderr).contains("warning: 1 of 8 chunks"),
        "{}",
        text(&out.stderr)
    );
    assert!(one_error(&["render", s(&store), "--strict-chunks"]).contains("1 of 8 chunks"));
    std::fs::write(store.join("zarr.json"), b"{").unwrap();
    assert!(one_error(&["info", s(&store)]).contains("invalid OME-Zarr metadata"));
}

/// `render --stream`: under a memory budget smaller than the volume the store renders out of
/// core, the resident bytes stay under the budget, `--progressive` writes the pictures as the
/// blocks arrive, and the complete picture is the in-memory multiresolution one.
#[test]
fn a_store_renders_out_of_core_under_a_memory_budget() {
    let dir = tempfile::tempdir().unwrap();
    let (store, _, _) = converted(dir.path(), 64, "s.zarr");
    let tf = dir.path().join("tf.json");
    std::fs::write(
        &tf,
        r#"{"name": "t", "space": "value", "color": [[0, 0.2, 0.4, 0.9], [255, 1, 0.9, 0.6]],
            "opacity": [[0, 0], [90, 0], [255, 0.8]], "emission": []}"#,
    )
    .unwrap();
    let look = ["--tf", s(&tf), "--size", "96x96", "--lod-block", "8", "--lod-budget", "64MiB"];
    let out = dir.path().join("stream.png");
    let frames = dir.path().join("frames");
    let stdout = ok(&[
        &[
            "render",
            s(&store),
            "--stream",
            "--memory",
            "512KiB",
            "--progressive",
            s(&frames),
            "--stream-batch",
            "100",
        ][..],
        &look,
        &["--out", s(&out), "--timings"],
    ]
    .concat());
    let json: serde_json::Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    let budget = json["memory_budget"].as_u64().unwrap();
    assert_eq!(budget, 512 << 10);
    assert!(json["peak_resident_bytes"].as_u64().unwrap() <= budget, "{json}");
    assert_eq!(json["missing"], 0, "{json}");
    assert!(json["first_picture_missing"].as_u64().unwrap() > 0, "{json}");
    let n = json["progressive_pictures"].as_u64().unwrap();
    assert!(n >= 2, "{json}");
    for i in 0..n {
        assert!(frames.join(format!("frame-{i:03}.png")).is_file());
    }
    assert!(stdout.contains("streamed:"), "{stdout}");
    // The same store in memory, at the budget the streamed one was held to (its cache).
    let mem = dir.path().join("mem.png");
    let cache = json["atlas_bytes"].as_u64().unwrap();
    let budget = format!("{cache}B");
    let mut look_mem = look.to_vec();
    look_mem[7] = &budget;
    ok(&[&["render", s(&store)][..], &look_mem, &["--out", s(&mem), "--backend", "cpu"]].concat());
    let c = ok(&["compare", s(&out), s(&mem)]);
    let c: serde_json::Value = serde_json::from_str(c.lines().last().unwrap()).unwrap();
    let psnr = c["psnr_db"].as_f64().unwrap();
    // The selections differ where the streamed block statistics (estimated from the base
    // level) rank blocks otherwise: measured 33.0 dB (2026-12-20), held to 30 dB.
    eprintln!("streamed against in memory: {psnr:.1} dB");
    assert!(psnr > 30.0, "{c}");
    // With memory for every block, the in-memory picture up to τ's table (it spans the u8
    // type's range streamed, the voxels' range in memory): measured 79.1 dB, one 8-bit step at
    // most (2026-12-20), held to 70 dB and two steps.
    let all = dir.path().join("all.png");
    let full = dir.path().join("full.png");
    ok(&[&["render", s(&store), "--stream", "--memory", "64MiB"][..], &look, &["--out", s(&all)]].concat());
    ok(&[&["render", s(&store)][..], &look, &["--out", s(&full), "--backend", "cpu"]].concat());
    let c = ok(&["compare", s(&all), s(&full)]);
    let c: serde_json::Value = serde_json::from_str(c.lines().last().unwrap()).unwrap();
    assert!(c["psnr_db"].as_f64().unwrap() >= 70.0 && c["max_abs"].as_f64().unwrap() <= 2.0 / 255.0, "{c}");
    // Bad requests: one error line each.
    assert!(one_error(&[&["render", s(&store), "--stream", "--memory", "1KiB"][..], &look].concat())
        .contains("too small"));
    assert!(one_error(&["render", "--progressive", s(&frames)]).contains("--stream"));
    assert!(one_error(&["render", "--stream"]).contains("OME-Zarr"));
}

/// A scene that streams its store (`"stream": {"memory": …}`, scene version 6) renders out
/// of core through `render --scene`, to the picture the same scene draws in memory; a scene
/// that would stream a built-in volume or with no memory is refused in one line.
#[test]
fn a_scene_streams_its_store() {
    use lumivol_core::scene::{Scene, SceneInput, StreamScene, Technique, ViewCamera, SCENE_VERSION};
    let dir = tempfile::tempdir().unwrap();
    converted(dir.path(), 48, "s.zarr");
    let tf = lumivol_core::TransferFunction::from_json_str(
        r#"{"name": "t", "space": "value", "color": [[0, 0.2, 0.4, 0.9], [255, 1, 0.9, 0.6]],
            "opacity": [[0, 0], [90, 0], [255, 0.8]], "emission": []}"#,
    )
    .unwrap();
    let scene = |stream: Option<StreamScene>, input: SceneInput| Scene {
        version: SCENE_VERSION,
        input,
        transfer_function: tf.clone(),
        camera: ViewCamera::default(),
        // Central-difference gradients, as a multiresolution frame takes them.
        render: lumivol_core::render::RenderParams {
            width: 64,
            height: 64,
            gradient: lumivol_core::render::Gradient::Central,
            ..Default::default()
        },
        technique: Technique::Phong,
        lao: Default::default(),
        glp: Default::default(),
        dao: Default::default(),
        vicinity: Default::default(),
        glp_ambient: true,
        lod: None,
        stream,
    };
    let file = SceneInput::File { path: "s.zarr".into() };
    let write = |name: &str, s: &Scene| {
        let p = dir.path().join(name);
        std::fs::write(&p, s.to_json_string()).unwrap();
        p
    };
    let streamed = write("streamed.json", &scene(Some(StreamScene { memory: 64 << 20 }), file.clone()));
    let memory = write("memory.json", &scene(None, file));
    let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
    let out = ok(&["render", "--scene", s(&streamed), "--out", s(&a)]);
    assert!(out.contains("streamed:"), "{out}");
    ok(&["render", "--scene", s(&memory), "--out", s(&b), "--backend", "cpu"]);
    let c = ok(&["compare", s(&a), s(&b)]);
    let c: serde_json::Value = serde_json::from_str(c.lines().last().unwrap()).unwrap();
    // The streamed multiresolution frame against the full-resolution one, every block whole:
    // measured 78.6 dB (2026-12-20; τ's table spans the u8 type streamed), held to 60 dB.
    eprintln!("streamed scene against in memory: {}", c["psnr_db"]);
    assert!(c["psnr_db"].as_f64().unwrap_or(f64::INFINITY) >= 60.0, "{c}");
    let builtin = write(
        "builtin.json",
        &scene(
            Some(StreamScene { memory: 64 << 20 }),
            SceneInput::Builtin { name: "ao-scene".into(), size: 24 },
        ),
    );
    assert!(one_error(&["render", "--scene", s(&builtin)]).contains("OME-Zarr store"));
}
