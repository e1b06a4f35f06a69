//! End-to-end tests of local ambient occlusion on the command line: `render --shading lao*`
//! computes the LAO volume first (and reports its time as `illum_ms`), `illum lao` writes it as
//! NRRD, and bad LAO flags are one-line errors.

use std::path::Path;
use std::process::{Command, Output};

fn lumivol(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lumivol")).args(args).output().expect("could not run lumivol")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn assert_success(out: &Output, what: &str) {
    assert!(
        out.status.success(),
        "{what}: exit {:?}\nstdout: {}\nstderr: {}",
        out.status.code(),
        text(&out.stdout),
        text(&out.stderr)
    );
}

/// The RGBA pixels of a PNG.
fn pixels(path: &Path) -> Vec<u8> {
    lumivol_io::png::read_rgba8(path).unwrap().2
}

fn timings(out: &Output) -> serde_json::Value {
    let stdout = text(&out.stdout);
    let line = stdout.lines().find(|l| !l.trim().is_empty()).expect("no timings line");
    serde_json::from_str(line).expect("timings line is not JSON")
}

/// The three LAO shadings render the ao-scene, each differently from Phong (mean |Δ| > 2 of
/// 255 per channel), and `--timings` reports the LAO pass as `illum_ms` (> 0; 0 for Phong).
#[test]
fn render_with_lao_shadings() {
    let dir = tempfile::tempdir().unwrap();
    let base = ["render", "--builtin", "ao-scene", "--builtin-size", "32", "--size", "48x48", "--timings"];
    let run = |shading: &str, file: &str, extra: &[&str]| {
        let png = dir.path().join(file);
        let mut args: Vec<&str> = base.to_vec();
        args.extend(["--shading", shading, "--out", png.to_str().unwrap()]);
        args.extend_from_slice(extra);
        let out = lumivol(&args);
        assert_success(&out, &args.join(" "));
        (timings(&out), pixels(&png))
    };
    let (t_phong, phong) = run("phong", "phong.png", &[]);
    assert_eq!(t_phong["illum_ms"].as_f64(), Some(0.0), "{t_phong}");
    for shading in ["lao", "lao-diffuse", "lao-phong"] {
        let (t, img) =
            run(shading, &format!("{shading}.png"), &["--lao-directions", "8", "--lao-radius", "8"]);
        let ms = t["illum_ms"].as_f64().unwrap_or(-1.0);
        assert!(ms > 0.0, "{shading}: illum_ms {ms}");
        let diff = img.iter().zip(&phong).map(|(a, b)| (*a as f64 - *b as f64).abs()).sum::<f64>()
            / img.len() as f64;
        println!("{shading}: mean |Δ| against Phong {diff:.2} of 255, LAO in {ms:.1} ms");
        assert!(diff > 2.0, "{shading} looks like Phong: {diff}");
    }
    // Every resolution and no emission are accepted.
    for r in ["full", "half", "quarter"] {
        run("lao", "r.png", &["--lao-resolution", r, "--no-emission", "--lao-directions", "2"]);
    }
}

/// `illum lao` writes a NRRD that reads back with the LAO grid's size and geometry, and values
/// in [1/M + bias, 1 + bias + max c_E].
#[test]
fn illum_lao_writes_nrrd() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("lao.nrrd");
    let o = out_path.to_str().unwrap();
    let args = ["illum", "lao", "--builtin", "ao-scene", "--builtin-size", "24", "--out", o];
    let more =
        ["--lao-directions", "6", "--lao-resolution", "full", "--lao-bias", "0.1", "--lao-samples", "8"];
    let out = lumivol(&[&args[..], &more[..]].concat());
    assert_success(&out, "illum lao");
    assert!(text(&out.stderr).contains("wrote"), "{}", text(&out.stderr));
    let vol = lumivol_io::load(&out_path, &Default::default()).unwrap();
    assert_eq!(vol.dims(), [24, 24, 24]);
    let r = vol.value_range();
    println!("LAO in {:.4}..{:.4}", r.min, r.max);
    assert!(r.min >= 0.1 + 1.0 / 8.0 - 1e-5 && r.max <= 0.1 + 1.0 + 4.0 + 1e-5 && r.max > r.min, "{r:?}");
    // The world box is the data's: same origin, spacing 100/23.
    assert!((vol.geometry.spacing.x - 100.0 / 23.0).abs() < 1e-9, "{:?}", vol.geometry);
    // Half resolution (the default), gzip, and a JSON line with --timings.
    let out = lumivol(&[&args[..], &["--gzip", "--timings"][..]].concat());
    assert_success(&out, "illum lao --gzip --timings");
    let t = timings(&out);
    assert_eq!(t["illum_dims"], serde_json::json!([13, 13, 13]), "{t}");
    assert_eq!(lumivol_io::load(&out_path, &Default::default()).unwrap().dims(), [13, 13, 13]);
}

/// Bad LAO values: exit ≠ 0, one `error:` line naming the problem, no panic, no file.
#[test]
fn bad_lao_flags_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("never.nrrd");
    let o = out_path.to_str().unwrap();
    for (flags, word) in [
        (&["--lao-directions", "0"][..], "directions"),
        (&["--lao-radius", "0.5"][..], "radius"),
        (&["--lao-samples", "0"][..], "samples"),
        (&["--lao-bias=-1"][..], "bias"),
        (&["--lao-radius", "2", "--lao-samples", "1024"][..], "spacing"),
    ] {
        for cmd in [&["illum", "lao", "--out", o][..], &["render", "--shading", "lao", "--out", o][..]] {
            let mut args: Vec<&str> = cmd.to_vec();
            args.extend(["--builtin-size", "16"]);
            args.extend_from_slice(flags);
            let out = lumivol(&args);
            let stderr = text(&out.stderr);
            assert!(!out.status.success(), "{args:?} succeeded");
            assert!(!stderr.contains("panicked"), "{stderr}");
            let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
            assert_eq!(lines.len(), 1, "{args:?}: {stderr}");
            assert!(lines[0].starts_with("error:") && lines[0].contains(word), "{args:?}: {stderr}");
            assert!(!out_path.exists());
        }
    }
}

/// `illum vicinity` writes the vicinity volume at the data's resolution with values in [0, 1],
/// 1 outside everything; bad parameters are one `error:` line.
#[test]
fn illum_vicinity_writes_nrrd() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("v.nrrd");
    let o = out_path.to_str().unwrap();
    let args = ["illum", "vicinity", "--builtin", "ao-scene", "--builtin-size", "24", "--out", o];
    let out = lumivol(&[&args[..], &["--vicinity-directions", "26", "--timings"][..]].concat());
    assert_success(&out, "illum vicinity");
    let t = timings(&out);
    assert_eq!(t["illum_dims"], serde_json::json!([24, 24, 24]), "{t}");
    assert_eq!(t["directions"], 26, "{t}");
    let vol = lumivol_io::load(&out_path, &Default::default()).unwrap();
    let r = vol.value_range();
    assert!(r.min >= 0.0 && r.max <= 1.0 + 1e-6 && r.min < r.max, "{r:?}");
    let out = lumivol(&[&args[..], &["--vicinity-directions", "7"][..]].concat());
    assert!(!out.status.success());
    let e = text(&out.stderr);
    assert!(e.starts_with("error:") && e.contains("even"), "{e}");
}

/// `illum glp` writes the 3-channel light volume; with an empty τ the light is I_0·colour
/// everywhere. `render --shading glp` runs the light pass and LAO once and renders with them;
/// bad lights are one `error:` line.
#[test]
fn illum_glp_and_render_glp() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("glp.nrrd");
    let o = out_path.to_str().unwrap();
    let args = ["illum", "glp", "--builtin", "ao-scene", "--builtin-size", "24", "--out", o, "--timings"];
    let out =
        lumivol(&[&args[..], &["--glp-light", "dir:1,0,0:1,0.5,0.25:2", "--glp-segment", "4"][..]].concat());
    assert_success(&out, "illum glp");
    let t = timings(&out);
    assert_eq!((t["channels"].as_u64(), t["lights"].as_u64()), (Some(3), Some(1)), "{t}");
    // The light never exceeds I_0·colour, and the walls cast shadows.
    let (lo, hi) = (t["min"].as_f64().unwrap(), t["max"].as_f64().unwrap());
    // Measured: light in [4.9e-9, 2] (the walls' shadows reach ~0).
    assert!(hi <= 2.0 + 1e-5 && lo < 0.01 * hi, "{t}");
    println!("illum glp, ao-scene: light in [{lo}, {hi}]");
    let bytes = std::fs::read(&out_path).unwrap();
    assert!(std::str::from_utf8(&bytes[..200]).unwrap_or("").contains("sizes: 3 13 13 13"));
    // An empty τ: nothing attenuates, every voxel holds I_0·colour = 2·(1, 0.5, 0.25).
    let clear = dir.path().join("clear.json");
    std::fs::write(
        &clear,
        r#"{"name":"clear","space":"normalized","color":[[0,1,1,1]],"opacity":[[0,0],[1,0]]}"#,
    )
    .unwrap();
    let out = lumivol(
        &[&args[..], &["--glp-light", "dir:1,0,0:1,0.5,0.25:2", "--tf", clear.to_str().unwrap()][..]]
            .concat(),
    );
    assert_success(&out, "illum glp, clear τ");
    // The attached NRRD's raw little-endian floats after its header, three channels a voxel.
    let bytes = std::fs::read(&out_path).unwrap();
    let start = bytes.windows(2).position(|w| w == b"\n\n").unwrap() + 2;
    assert!(std::str::from_utf8(&bytes[..start]).unwrap().contains("encoding: raw"));
    let v: Vec<f32> = bytes[start..].chunks(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect();
    assert_eq!(v.len(), 3 * 13 * 13 * 13);
    let want = [2.0f32, 1.0, 0.5];
    let worst =
        v.chunks(3).flat_map(|c| c.iter().zip(&want).map(|(a, b)| (a - b).abs())).fold(0f32, f32::max);
    println!("illum glp, clear τ: largest |L − I_0·c| = {worst:e}");
    assert!(worst <= 1e-5, "clear τ: light off I_0·colour by {worst}");
    let png = dir.path().join("glp.png");
    let p = png.to_str().unwrap();
    let r = ["render", "--builtin", "ao-scene", "--builtin-size", "24", "--size", "32x32", "--out", p];
    let out = lumivol(&[&r[..], &["--shading", "glp", "--lao-directions", "4", "--timings"][..]].concat());
    assert_success(&out, "render --shading glp");
    let t = timings(&out);
    assert!(t["glp_ms"].as_f64().unwrap() > 0.0 && t["illum_ms"].as_f64() >= t["glp_ms"].as_f64(), "{t}");
    for bad in ["spot:1,2,3", "dir:0,0,0", "dir:1,0,0:-1,1,1"] {
        let out = lumivol(&[&r[..], &["--shading", "glp", "--glp-light", bad][..]].concat());
        assert!(!out.status.success(), "{bad}");
        let e = text(&out.stderr);
        assert!(e.starts_with("error:") && !e.contains("panicked"), "{bad}: {e}");
    }
}

/// `illum dao` precomputes once into the cache file and reuses it; it writes I_rgb (3
/// channels), or [E_env, O_env] with --env, and the cluster ids; a fully transparent τ gives
/// I = 1 everywhere. `render --shading dao` renders with it.
#[test]
fn illum_dao_caches_and_writes_nrrd() {
    let dir = tempfile::tempdir().unwrap();
    let cache = dir.path().join("c.dao");
    let (out_path, ids_path) = (dir.path().join("dao.nrrd"), dir.path().join("ids.nrrd"));
    let (c, o, i) = (cache.to_str().unwrap(), out_path.to_str().unwrap(), ids_path.to_str().unwrap());
    let base = [
        "--builtin",
        "ao-scene",
        "--builtin-size",
        "24",
        "--dao-radius",
        "4",
        "--dao-words",
        "64",
        "--dao-cache",
        c,
    ];
    let illum = |more: &[&str]| {
        lumivol(&[&["illum", "dao"][..], &base[..], &["--out", o, "--timings"][..], more].concat())
    };
    let out = illum(&["--ids", i]);
    assert_success(&out, "illum dao");
    let t = timings(&out);
    assert_eq!((t["cached"].as_bool(), t["channels"].as_u64()), (Some(false), Some(3)), "{t}");
    assert!(cache.exists() && ids_path.exists());
    let ids = lumivol_io::load(&ids_path, &Default::default()).unwrap();
    assert_eq!(ids.dims(), [24, 24, 24]);
    assert!(ids.value_range().max < 64.0, "{:?}", ids.value_range());
    // Second run: from the cache; --env gives 4 channels.
    let out = illum(&["--env"]);
    assert_success(&out, "illum dao --env");
    let t = timings(&out);
    assert_eq!((t["cached"].as_bool(), t["channels"].as_u64()), (Some(true), Some(4)), "{t}");
    // A fully transparent τ: no occlusion, I = 1 exactly.
    let tf = dir.path().join("clear.json");
    std::fs::write(
        &tf,
        r#"{"name":"clear","space":"normalized","color":[[0,1,1,1]],"opacity":[[0,0],[1,0]]}"#,
    )
    .unwrap();
    let out = illum(&["--tf", tf.to_str().unwrap()]);
    assert_success(&out, "illum dao, clear τ");
    let t = timings(&out);
    assert_eq!((t["min"].as_f64(), t["max"].as_f64()), (Some(1.0), Some(1.0)), "{t}");
    // Rendering with it, from the cache.
    let png = dir.path().join("dao.png");
    let r = ["render", "--size", "32x32", "--shading", "dao", "--timings", "--out", png.to_str().unwrap()];
    let out = lumivol(&[&r[..], &base[..]].concat());
    assert_success(&out, "render --shading dao");
    assert_eq!(timings(&out)["dao"]["cached"].as_bool(), Some(true));
    // Bad parameters: one error line.
    let out = lumivol(&[&r[..], &base[..], &["--dao-words", "0"][..]].concat());
    assert!(!out.status.success());
    assert!(text(&out.stderr).starts_with("error:"), "{}", text(&out.stderr));
}

/// `illum lao --lao-backend gpu` runs the GPU pass (lavapipe under CI) and gives the CPU's
/// volume within the GPU tests' tolerance (the GPU evaluates the per-voxel formula, the CPU
/// its line sweep): mean difference measured 0.0059 on this 24³ ao-scene (2026-12-20, lavapipe),
/// held to 0.01 as gpu_lao.rs holds it.
#[test]
fn illum_lao_on_the_gpu_agrees_with_the_cpu() {
    let dir = tempfile::tempdir().unwrap();
    let (c, g) = (dir.path().join("c.nrrd"), dir.path().join("g.nrrd"));
    let base = [
        "illum",
        "lao",
        "--builtin",
        "ao-scene",
        "--builtin-size",
        "24",
        "--lao-directions",
        "8",
        "--lao-resolution",
        "full",
    ];
    if !on_cpu_and_gpu(&base, "--lao-backend", &c, &g) {
        return;
    }
    let read = |p: &Path| match lumivol_io::load(p, &Default::default()).unwrap().data() {
        lumivol_core::VoxelData::F32(v) => v.to_vec(),
        _ => panic!("not f32"),
    };
    let (a, b) = (read(&c), read(&g));
    let mean = a.iter().zip(&b).map(|(x, y)| (x - y).abs() as f64).sum::<f64>() / a.len() as f64;
    println!("LAO CPU sweep vs GPU pass: mean |Δ| = {mean:.4}");
    assert!(mean < 0.01, "mean difference {mean}");
}

/// Runs `base` with `flag cpu --out c`, then `flag gpu --out g`; false (with a SKIPPED line)
/// when the GPU run fails for want of an adapter outside CI.
fn on_cpu_and_gpu(base: &[&str], flag: &str, c: &Path, g: &Path) -> bool {
    let what = base[..2].join(" ");
    let out = lumivol(&[base, &[flag, "cpu", "--out", c.to_str().unwrap()][..]].concat());
    assert_success(&out, &format!("{what} {flag} cpu"));
    let out = lumivol(&[base, &[flag, "gpu", "--out", g.to_str().unwrap()][..]].concat());
    if !out.status.success() && std::env::var_os("CI").is_none() && text(&out.stderr).contains("adapter") {
        eprintln!("SKIPPED (no GPU adapter): {}", text(&out.stderr));
        return false;
    }
    assert_success(&out, &format!("{what} {flag} gpu"));
    true
}

/// `illum glp --glp-backend gpu` runs the GPU light pass (lavapipe under CI) and gives the
/// CPU's light volume (the same steps, f32 against f64 positions: mean ≤ 5e-7, largest ≤ 1e-5,
/// from the values measured here; gpu_glp.rs holds its scenes to 1e-6 and 1e-3), for two coloured lights with shadows on the ao-scene; `render
/// --shading glp --glp-backend gpu` renders with it.
#[test]
fn illum_glp_on_the_gpu_agrees_with_the_cpu() {
    let dir = tempfile::tempdir().unwrap();
    let (c, g) = (dir.path().join("c.nrrd"), dir.path().join("g.nrrd"));
    let base = [
        "illum",
        "glp",
        "--builtin",
        "ao-scene",
        "--builtin-size",
        "24",
        "--glp-light",
        "dir:1,-1,1:1,0.5,0.25:2",
        "--glp-light",
        "point:0,40,10",
        "--glp-segment",
        "4",
        "--glp-samples",
        "8",
    ];
    if !on_cpu_and_gpu(&base, "--glp-backend", &c, &g) {
        return;
    }
    // A vector NRRD (3 channels): the raw little-endian f32s after the header's blank line.
    let read = |p: &Path| {
        let bytes = std::fs::read(p).unwrap();
        let end = bytes.windows(2).position(|w| w == b"\n\n").expect("NRRD header") + 2;
        let header = std::str::from_utf8(&bytes[..end]).unwrap();
        assert!(header.contains("encoding: raw") && header.contains("type: float"), "{header}");
        assert!(!header.contains("endian: big"), "{header}");
        bytes[end..]
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect::<Vec<f32>>()
    };
    let (a, b) = (read(&c), read(&g));
    assert_eq!(a.len(), b.len());
    let mean = a.iter().zip(&b).map(|(x, y)| (x - y).abs() as f64).sum::<f64>() / a.len() as f64;
    let max = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0f32, f32::max);
    let shadowed = a.iter().filter(|&&x| x < 0.5).count();
    println!("GLP CPU vs GPU: mean |Δ| = {mean:.2e}, largest {max:.2e}; {shadowed} values below 0.5");
    // Measured mean 1.54e-7, largest 2.38e-6 (2026-12-20, lavapipe): held to 5e-7 and 1e-5.
    assert!(mean <= 5e-7 && max <= 1e-5, "mean {mean}, max {max}");
    assert!(shadowed > 0, "the scene must cast shadows for the test to mean anything");
    let png = dir.path().join("g.png");
    let r = ["render", "--builtin", "ao-scene", "--builtin-size", "24", "--size", "32x32"];
    let out = lumivol(
        &[
            &r[..],
            &["--shading", "glp", "--glp-backend", "gpu", "--lao-directions", "4", "--out"][..],
            &[png.to_str().unwrap()][..],
        ]
        .concat(),
    );
    assert_success(&out, "render --shading glp --glp-backend gpu");
    assert!(png.exists());
}
