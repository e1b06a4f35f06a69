//! End-to-end tests of the `lumivol` binary: it renders and describes built-in and file volumes,
//! prints machine-readable timings, and answers bad input with exit code ≠ 0 and exactly one
//! `error: …` line on stderr, never a panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn lumivol(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lumivol")).args(args).output().expect("could not run lumivol")
}

fn lumivol_path(args: &[&str], path: &Path, more: &[&str]) -> Output {
    let mut all: Vec<&str> = args.to_vec();
    all.push(path.to_str().unwrap());
    all.extend_from_slice(more);
    lumivol(&all)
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

/// Exit code ≠ 0 (a normal exit, not a signal), exactly one non-empty line on stderr, starting
/// with `error:`, and no panic message.
fn assert_clean_error(out: &Output, what: &str) {
    let stderr = text(&out.stderr);
    assert!(!stderr.contains("panicked"), "{what}: the binary panicked:\n{stderr}");
    assert!(!out.status.success(), "{what}: succeeded (exit 0) instead of failing\nstderr: {stderr}");
    assert!(out.status.code().is_some(), "{what}: killed by a signal\nstderr: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{what}: expected one line on stderr, got:\n{stderr}");
    assert!(lines[0].starts_with("error:"), "{what}: stderr does not start with \"error:\": {stderr}");
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// An attached NRRD: the header fields, a blank line, the data.
fn nrrd(fields: &str, data: &[u8]) -> Vec<u8> {
    let mut v = format!("NRRD0004\n{fields}\n").into_bytes();
    v.extend_from_slice(data);
    v
}

const TINY_U8_FIELDS: &str = "type: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n";

fn tiny_u8_nrrd() -> Vec<u8> {
    nrrd(TINY_U8_FIELDS, &(0u8..64).collect::<Vec<_>>())
}

// ---------------------------------------------------------------------------------------------
// Rendering
// ---------------------------------------------------------------------------------------------

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

/// Decodes an 8-bit RGBA PNG: (width, height, pixels).
fn decode_png(path: &Path) -> (u32, u32, Vec<u8>) {
    let (w, h, px) = lumivol_io::png::read_rgba8(path).unwrap();
    (w as u32, h as u32, px)
}

/// The default built-in (Shepp–Logan 128³) renders to a real 64×64 PNG that is not one flat
/// colour.
#[test]
fn render_builtin_writes_a_png() {
    let dir = tempfile::tempdir().unwrap();
    let out_png = dir.path().join("x.png");
    let out = lumivol_path(&["render", "--out"], &out_png, &["--size", "64x64"]);
    assert_success(&out, "render built-in");
    let bytes = std::fs::read(&out_png).expect("no PNG written");
    assert_eq!(bytes[..8], PNG_SIGNATURE, "not a PNG");
    assert!(bytes.len() > 200, "PNG of {} bytes only", bytes.len());
    let (w, h, px) = decode_png(&out_png);
    assert_eq!((w, h), (64, 64));
    assert_eq!(px.len(), 64 * 64 * 4);
    let first = &px[..4];
    let differing = px.chunks(4).filter(|p| *p != first).count();
    assert!(differing > 64 * 64 / 20, "the image is nearly uniform ({differing} pixels differ)");
    // The corner is background (black, opaque), the centre is the head.
    assert_eq!(&px[..4], &[0, 0, 0, 255]);
    let c = &px[(32 * 64 + 32) * 4..][..4];
    assert!(c[..3].iter().any(|&v| v > 0), "centre pixel is black: {c:?}");
}

/// `--timings` prints exactly one line of JSON on stdout, with load_ms, preprocess_ms and
/// render_ms (one entry per `--repeat` frame), all non-negative numbers.
#[test]
fn render_timings_is_one_json_line() {
    let dir = tempfile::tempdir().unwrap();
    let out_png = dir.path().join("t.png");
    let out = lumivol_path(
        &["render", "--out"],
        &out_png,
        &["--size", "32x32", "--builtin-size", "32", "--timings", "--repeat", "3"],
    );
    assert_success(&out, "render --timings");
    let stdout = text(&out.stdout);
    let lines: Vec<&str> = stdout.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "expected one line on stdout:\n{stdout}");
    let v: serde_json::Value = serde_json::from_str(lines[0]).expect("timings line is not JSON");
    for key in ["load_ms", "preprocess_ms"] {
        let x = v[key].as_f64().unwrap_or_else(|| panic!("{key} missing or not a number: {v}"));
        assert!(x >= 0.0 && x.is_finite(), "{key} = {x}");
    }
    let frames = v["render_ms"].as_array().unwrap_or_else(|| panic!("render_ms missing or not a list: {v}"));
    assert_eq!(frames.len(), 3, "render_ms has one entry per --repeat frame");
    assert!(frames.iter().all(|f| f.as_f64().is_some_and(|x| x >= 0.0)), "{v}");
    assert!(out_png.exists());
}

/// Every mode and shading renders the built-ins (ao-scene with its own preset, marschner-lobb).
#[test]
fn render_modes_and_builtins() {
    let dir = tempfile::tempdir().unwrap();
    let out_png = dir.path().join("m.png");
    let mut pictures: Vec<Vec<u8>> = vec![];
    for (builtin, mode, shading, extra) in [
        ("ao-scene", "dvr", "phong", vec![]),
        ("ao-scene", "iso", "phong", vec!["--iso", "45"]),
        ("marschner-lobb", "mip", "none", vec![]),
        ("shepp-logan", "dvr", "none", vec!["--ortho", "--no-skip", "--step", "1"]),
        ("shepp-logan", "iso", "phong", vec!["--light", "1,0,0", "--background", "0.2,0.3,0.4"]),
    ] {
        let mut args = vec!["render", "--builtin", builtin, "--builtin-size", "24", "--size", "24x16"];
        args.extend(["--mode", mode, "--shading", shading, "--out", out_png.to_str().unwrap()]);
        args.extend(extra);
        let out = lumivol(&args);
        assert_success(&out, &args.join(" "));
        let (w, h, px) = decode_png(&out_png);
        assert_eq!((w, h), (24, 16));
        // The volume is in the picture: pixels other than the background's colour (measured 132,
        // 132, 132, 47, 44: Marschner–Lobb's auto τ drew none before it spanned the value
        // range), and every row of the list draws a picture of its own.
        let bg = px[..4].to_vec();
        let drawn = px.chunks(4).filter(|p| *p != &bg[..]).count();
        println!("{}: {drawn} of {} pixels differ from the corner's", args.join(" "), w * h);
        assert!(drawn >= 40, "{args:?}: {drawn} pixels drawn");
        assert!(!pictures.contains(&px), "{args:?}: the same picture as an earlier row");
        pictures.push(px);
    }
}

// ---------------------------------------------------------------------------------------------
// Info
// ---------------------------------------------------------------------------------------------

#[test]
fn info_on_builtins_prints_dims() {
    let out = lumivol(&["info", "--builtin-size", "16"]);
    assert_success(&out, "info built-in");
    let s = text(&out.stdout);
    assert!(s.contains("dims         16 x 16 x 16"), "{s}");
    assert!(s.contains("shepp-logan"), "{s}");
    let out = lumivol(&["info", "--builtin", "ao-scene", "--builtin-size", "20"]);
    assert_success(&out, "info ao-scene");
    assert!(text(&out.stdout).contains("20 x 20 x 20"));
}

/// A hand-written 4×4×4 uchar NRRD holding 0..63.
#[test]
fn info_on_a_tiny_nrrd() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "tiny.nrrd", &tiny_u8_nrrd());
    let out = lumivol_path(&["info"], &p, &[]);
    assert_success(&out, "info tiny.nrrd");
    let s = text(&out.stdout);
    assert!(s.contains("4 x 4 x 4"), "{s}");
    assert!(s.contains("(64 voxels)"), "{s}");
    assert!(s.contains("type         u8"), "{s}");
    assert!(s.contains("raw range    0 .. 63"), "{s}");
    assert!(s.contains("tiny.nrrd"), "{s}");
}

/// The tiny NRRD renders too (4 voxels a side is enough to ray-cast).
#[test]
fn render_a_tiny_nrrd() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "tiny.nrrd", &tiny_u8_nrrd());
    let out_png = dir.path().join("tiny.png");
    let out = lumivol_path(&["render"], &p, &["--size", "16x16", "--out", out_png.to_str().unwrap()]);
    assert_success(&out, "render tiny.nrrd");
    let (w, h, px) = decode_png(&out_png);
    assert_eq!((w, h), (16, 16));
    // Its auto τ draws the cube: pixels brighter than the black background (measured 88 of 256;
    // the auto τ of a flat histogram drew none before it spanned the value range).
    let drawn = px.chunks(4).filter(|p| p[..3].iter().any(|&c| c > 8)).count();
    println!("tiny.nrrd: {drawn} of 256 pixels drawn");
    assert!(drawn >= 70, "{drawn} pixels drawn");
}

#[test]
fn presets_lists_presets_and_builtins() {
    let out = lumivol(&["presets"]);
    assert_success(&out, "presets");
    let s = text(&out.stdout);
    for name in ["auto", "ct-bone", "grey-ramp", "shepp-logan", "ao-scene", "marschner-lobb"] {
        assert!(s.contains(name), "{name} missing:\n{s}");
    }
}

// ---------------------------------------------------------------------------------------------
// Bad input: exit ≠ 0, one "error:" line, no panic
// ---------------------------------------------------------------------------------------------

/// Runs `info FILE` and `render FILE` on a file holding `bytes` and expects a clean error from
/// both.
fn expect_clean_error_on_file(name: &str, bytes: &[u8], what: &str) {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), name, bytes);
    let out_png = dir.path().join("never.png");
    assert_clean_error(&lumivol_path(&["info"], &p, &[]), &format!("info: {what}"));
    let out = lumivol_path(&["render"], &p, &["--size", "8x8", "--out", out_png.to_str().unwrap()]);
    assert_clean_error(&out, &format!("render: {what}"));
    assert!(!out_png.exists(), "{what}: a PNG was written");
}

#[test]
fn truncated_nrrd_is_an_error() {
    expect_clean_error_on_file("trunc.nrrd", &nrrd(TINY_U8_FIELDS, &[7u8; 10]), "truncated NRRD");
}

#[test]
fn huge_nrrd_header_is_an_error() {
    let fields = "type: uchar\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw\n";
    expect_clean_error_on_file("huge.nrrd", &nrrd(fields, &[0u8; 64]), "NRRD claiming 10^15 voxels");
}

#[test]
fn unknown_nrrd_type_is_an_error() {
    let fields = "type: quaternion\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n";
    expect_clean_error_on_file("type.nrrd", &nrrd(fields, &[0u8; 256]), "unknown NRRD type");
}

#[test]
fn nrrd_with_nan_is_an_error() {
    let mut data: Vec<f32> = (0..64).map(|i| i as f32).collect();
    data[17] = f32::NAN;
    let bytes: Vec<u8> = data.iter().flat_map(|x| x.to_le_bytes()).collect();
    let fields = "type: float\ndimension: 3\nsizes: 4 4 4\nendian: little\nencoding: raw\n";
    expect_clean_error_on_file("nan.nrrd", &nrrd(fields, &bytes), "float NRRD with a NaN");
}

#[test]
fn garbage_nrrd_is_an_error() {
    expect_clean_error_on_file("junk.nrrd", b"this is not a NRRD file\n\x00\x01\x02", "not a NRRD");
    expect_clean_error_on_file("empty.nrrd", b"", "empty file");
}

#[test]
fn unknown_extension_is_an_error() {
    expect_clean_error_on_file("volume.xyz", &tiny_u8_nrrd(), "unknown extension");
}

#[test]
fn nonexistent_file_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("does-not-exist.nrrd");
    assert_clean_error(&lumivol_path(&["info"], &p, &[]), "info on a missing file");
    let o = dir.path().join("never.png");
    let out = lumivol_path(&["render"], &p, &["--size", "8x8", "--out", o.to_str().unwrap()]);
    assert_clean_error(&out, "render a missing file");
}

#[test]
fn tf_without_opacity_points_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let tf = write(dir.path(), "tf.json", br#"{"name": "empty", "color": [[0, 1, 1, 1]], "opacity": []}"#);
    let out_png = dir.path().join("never.png");
    let out = lumivol(&[
        "render",
        "--builtin-size",
        "16",
        "--size",
        "8x8",
        "--tf",
        tf.to_str().unwrap(),
        "--out",
        out_png.to_str().unwrap(),
    ]);
    assert_clean_error(&out, "--tf with no opacity points");
    assert!(text(&out.stderr).contains("opacity"), "the message should say what is wrong");
    // Not JSON at all, and a missing --tf file.
    let bad = write(dir.path(), "bad.json", b"{ not json");
    let o = out_png.to_str().unwrap();
    let out = lumivol(&[
        "render",
        "--builtin-size",
        "16",
        "--size",
        "8x8",
        "--out",
        o,
        "--tf",
        bad.to_str().unwrap(),
    ]);
    assert_clean_error(&out, "--tf with broken JSON");
    let missing = dir.path().join("missing.json");
    let out = lumivol(&[
        "render",
        "--builtin-size",
        "16",
        "--size",
        "8x8",
        "--out",
        o,
        "--tf",
        missing.to_str().unwrap(),
    ]);
    assert_clean_error(&out, "--tf naming a missing file");
}

#[test]
fn size_0x0_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let out_png = dir.path().join("never.png");
    let out =
        lumivol(&["render", "--builtin-size", "16", "--size", "0x0", "--out", out_png.to_str().unwrap()]);
    assert_clean_error(&out, "--size 0x0");
    assert!(!out_png.exists());
}

#[test]
fn unknown_preset_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("never.png");
    let out = lumivol(&[
        "render",
        "--builtin-size",
        "16",
        "--size",
        "8x8",
        "--out",
        o.to_str().unwrap(),
        "--preset",
        "nope",
    ]);
    assert_clean_error(&out, "--preset nope");
    assert!(text(&out.stderr).contains("nope"));
}

/// Other values a user can get wrong, each a clean one-line error.
#[test]
fn bad_flag_values_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out_png = dir.path().join("never.png");
    let o = out_png.to_str().unwrap();
    let cases: [&[&str]; 12] = [
        &["--size", "abc"],
        &["--size", "64x"],
        &["--size", "100000x100000"],
        &["--step", "0"],
        &["--step", "NaN"],
        &["--iso", "NaN", "--mode", "iso"],
        &["--fov", "0"],
        &["--background", "1,2"],
        &["--light", "0,0,0"],
        &["--repeat", "0"],
        &["--builtin", "nope"],
        &["--builtin-size", "2"],
    ];
    for extra in cases {
        let mut args = vec!["render", "--out", o];
        for (flag, default) in [("--builtin-size", "16"), ("--size", "8x8")] {
            if !extra.contains(&flag) {
                args.extend([flag, default]);
            }
        }
        args.extend_from_slice(extra);
        assert_clean_error(&lumivol(&args), &extra.join(" "));
    }
    // Raw input with a malformed --raw-dims, and an output that cannot be written.
    let raw = write(dir.path(), "v.raw", &[0u8; 64]);
    let out = lumivol_path(&["info"], &raw, &["--raw-dims", "4,4"]);
    assert_clean_error(&out, "--raw-dims 4,4");
    let out =
        lumivol(&["render", "--builtin-size", "16", "--size", "8x8", "--out", "/nonexistent-dir/x.png"]);
    assert_clean_error(&out, "unwritable --out");
}

/// lumivol-io's contract (`IoError`): "Messages are one line, name the file and say what is
/// wrong". The CLI's line is the error chain joined by ": ", so the same text must not appear
/// twice in a row either.
#[test]
fn file_errors_name_the_file_once() {
    let dir = tempfile::tempdir().unwrap();
    let nan: Vec<u8> =
        (0..64).flat_map(|i| if i == 17 { f32::NAN } else { i as f32 }.to_le_bytes()).collect();
    let files: [(&str, Vec<u8>); 5] = [
        ("trunc.nrrd", nrrd(TINY_U8_FIELDS, &[7u8; 10])),
        (
            "huge.nrrd",
            nrrd("type: uchar\ndimension: 3\nsizes: 100000 100000 100000\nencoding: raw\n", &[0; 64]),
        ),
        ("type.nrrd", nrrd("type: quaternion\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n", &[0; 64])),
        ("nan.nrrd", nrrd("type: float\ndimension: 3\nsizes: 4 4 4\nendian: little\nencoding: raw\n", &nan)),
        ("volume.xyz", tiny_u8_nrrd()),
    ];
    let mut bad = vec![];
    for (name, bytes) in &files {
        let p = write(dir.path(), name, bytes);
        let line = text(&lumivol_path(&["info"], &p, &[]).stderr).trim().to_string();
        if !line.contains(name) {
            bad.push(format!("{name}: the message does not name the file: {line}"));
        }
    }
    let missing = dir.path().join("missing.nrrd");
    let line = text(&lumivol_path(&["info"], &missing, &[]).stderr).trim().to_string();
    let parts: Vec<&str> = line.split(": ").collect();
    if parts.windows(2).any(|w| w[0] == w[1]) {
        bad.push(format!("missing file: the message repeats itself: {line}"));
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

// ---------------------------------------------------------------------------------------------
// Real data
// ---------------------------------------------------------------------------------------------

/// The head CT from the shared data (175×248×58 u8, anisotropic, pitched acquisition).
#[test]
fn render_real_ct_pitch() {
    let Some(p) = lumivol_io::testdata::shared_file("ct/CT_pitch.nii.gz", "render_real_ct_pitch") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let out_png = dir.path().join("pitch.png");
    let out = lumivol_path(&["render"], &p, &["--size", "64x64", "--out", out_png.to_str().unwrap()]);
    assert_success(&out, "render CT_pitch.nii.gz");
    let (w, h, px) = decode_png(&out_png);
    assert_eq!((w, h), (64, 64));
    assert!(px.chunks(4).any(|p| p[..3].iter().any(|&v| v > 20)), "the CT render is black");
    let out = lumivol_path(&["info"], &p, &[]);
    assert_success(&out, "info CT_pitch.nii.gz");
    assert!(text(&out.stdout).contains("175 x 248 x 58"), "{}", text(&out.stdout));
}

#[test]
fn compare_gives_metrics_and_a_difference_image() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.png");
    let b = dir.path().join("b.png");
    let d = dir.path().join("d.png");
    for (out, az) in [(&a, "30"), (&b, "32")] {
        let o = lumivol(&[
            "render",
            "--size",
            "48x48",
            "--builtin-size",
            "32",
            "--backend",
            "cpu",
            "--azimuth",
            az,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_success(&o, "render for compare");
    }
    // Identical images: RMSE 0, PSNR infinite, SSIM 1.
    let same = lumivol(&["compare", a.to_str().unwrap(), a.to_str().unwrap()]);
    assert_success(&same, "compare identical");
    let v: serde_json::Value = serde_json::from_str(text(&same.stdout).trim()).unwrap();
    assert_eq!(v["rmse"], 0.0);
    assert_eq!(v["psnr_db"], "inf");
    assert!((v["ssim"].as_f64().unwrap() - 1.0).abs() < 1e-12);
    // A rotated view differs, and the difference image is written.
    let diff = lumivol(&["compare", a.to_str().unwrap(), b.to_str().unwrap(), "--diff", d.to_str().unwrap()]);
    assert_success(&diff, "compare different");
    let v: serde_json::Value = serde_json::from_str(text(&diff.stdout).trim()).unwrap();
    assert!(v["rmse"].as_f64().unwrap() > 0.0 && v["psnr_db"].as_f64().unwrap().is_finite());
    assert_eq!(lumivol_io::png::read_rgb(&d).unwrap().width, 48);
    // Bad input: a missing file and images of different sizes give one clean error line.
    assert_clean_error(&lumivol(&["compare", a.to_str().unwrap(), "/nonexistent.png"]), "compare missing");
    let small = dir.path().join("s.png");
    assert_success(
        &lumivol(&[
            "render",
            "--size",
            "16x16",
            "--builtin-size",
            "16",
            "--backend",
            "cpu",
            "--out",
            small.to_str().unwrap(),
        ]),
        "small render",
    );
    assert_clean_error(&lumivol(&["compare", a.to_str().unwrap(), small.to_str().unwrap()]), "compare sizes");
}

#[test]
fn reference_shading_renders_and_says_what_it_is() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.png");
    let o = lumivol(&[
        "render",
        "--builtin",
        "ao-scene",
        "--builtin-size",
        "24",
        "--size",
        "24x24",
        "--shading",
        "reference",
        "--spp",
        "2",
        "--lao-radius",
        "4",
        "--timings",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_success(&o, "reference render");
    let v: serde_json::Value = serde_json::from_str(text(&o.stdout).trim().lines().last().unwrap()).unwrap();
    assert!(v["renderer"].as_str().unwrap().starts_with("reference"));
    assert_eq!(v["spp"], 2);
    // Progressive: 3 passes of 2 samples are 6 per view sample, and the file holds the last.
    let args = [
        "render",
        "--builtin",
        "ao-scene",
        "--builtin-size",
        "24",
        "--size",
        "24x24",
        "--shading",
        "reference",
    ];
    let o = lumivol(
        &[
            &args[..],
            &[
                "--spp",
                "2",
                "--passes",
                "3",
                "--lao-radius",
                "4",
                "--timings",
                "--out",
                out.to_str().unwrap(),
            ],
        ]
        .concat(),
    );
    assert_success(&o, "progressive reference render");
    let v: serde_json::Value = serde_json::from_str(text(&o.stdout).trim().lines().last().unwrap()).unwrap();
    assert_eq!((v["spp"].as_u64(), v["passes"].as_u64()), (Some(6), Some(3)));
    assert!(out.exists());
    assert_clean_error(
        &lumivol(&[&args[..], &["--passes", "0", "--out", out.to_str().unwrap()]].concat()),
        "passes 0",
    );
    assert_clean_error(
        &lumivol(&[
            "render",
            "--size",
            "8x8",
            "--shading",
            "reference",
            "--spp",
            "0",
            "--out",
            out.to_str().unwrap(),
        ]),
        "spp 0",
    );
}

#[test]
fn vicinity_shading_is_for_isosurfaces() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("v.png");
    let o = lumivol(&[
        "render",
        "--builtin",
        "ao-scene",
        "--builtin-size",
        "24",
        "--size",
        "24x24",
        "--mode",
        "iso",
        "--iso",
        "45",
        "--shading",
        "vicinity",
        "--vicinity-directions",
        "8",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_success(&o, "vicinity iso render");
    assert_clean_error(
        &lumivol(&["render", "--size", "8x8", "--shading", "vicinity", "--out", out.to_str().unwrap()]),
        "vicinity in DVR",
    );
    assert_clean_error(
        &lumivol(&[
            "render",
            "--size",
            "8x8",
            "--mode",
            "iso",
            "--shading",
            "vicinity",
            "--vicinity-directions",
            "7",
            "--out",
            out.to_str().unwrap(),
        ]),
        "odd directions",
    );
}

/// `--roll` turns the picture about its centre: 180° is the unrolled picture turned half way
/// (pixel (x, y) at (w−1−x, h−1−y)), 90° a quarter turn counter-clockwise (pixel (x, y) of the
/// unrolled picture at (y, w−1−x)). Tolerance: mean difference ≤ 0.25 of an 8-bit level per
/// channel (the rays of turned pixels are the same up to rounding: measured 0.000; the picture
/// read unturned differs by 19.8). A non-finite roll is a clean error.
#[test]
fn roll_turns_the_picture() {
    let dir = tempfile::tempdir().unwrap();
    let render = |roll: &str| {
        let out = dir.path().join(format!("roll{roll}.png"));
        let o = lumivol(&[
            "render",
            "--builtin",
            "ao-scene",
            "--builtin-size",
            "32",
            "--size",
            "40x40",
            "--backend",
            "cpu",
            "--azimuth",
            "20",
            "--elevation",
            "35",
            "--roll",
            roll,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_success(&o, "roll render");
        decode_png(&out).2
    };
    let (flat, half, quarter) = (render("0"), render("180"), render("90"));
    let n = 40usize;
    let mean_diff = |img: &[u8], map: &dyn Fn(usize, usize) -> (usize, usize)| {
        let mut d = 0u64;
        for y in 0..n {
            for x in 0..n {
                let (tx, ty) = map(x, y);
                for c in 0..4 {
                    d +=
                        (flat[4 * (y * n + x) + c] as i64 - img[4 * (ty * n + tx) + c] as i64).unsigned_abs();
                }
            }
        }
        d as f64 / (n * n * 4) as f64
    };
    // The comparison can fail: the turned picture read unturned differs from the unrolled one.
    let unturned = mean_diff(&half, &|x, y| (x, y));
    let turned = mean_diff(&half, &|x, y| (n - 1 - x, n - 1 - y));
    let ccw = mean_diff(&quarter, &|x, y| (y, n - 1 - x));
    let cw = mean_diff(&quarter, &|x, y| (n - 1 - y, x));
    println!("roll: 180° read unturned {unturned:.3}, turned {turned:.3}; 90° ccw {ccw:.3}, cw {cw:.3}");
    assert!(unturned > 4.0 * turned.max(0.25), "180°: unturned {unturned}, turned {turned}");
    assert!(turned <= 0.25, "180°: mean difference {turned}");
    assert!(ccw <= 0.25 && cw > 4.0 * ccw.max(0.25), "90°: counter-clockwise {ccw}, clockwise {cw}");
    let out = dir.path().join("bad.png");
    assert_clean_error(
        &lumivol(&["render", "--size", "8x8", "--roll", "nan", "--out", out.to_str().unwrap()]),
        "roll nan",
    );
}

/// `--beside phong` puts the same view with Phong shading right of the `--shading` picture: the
/// left half equals the `--shading glp` picture alone and the right half the `--shading phong`
/// picture under the GLP light's direction, byte for byte; a non-local `--beside` is a clean
/// error before anything is rendered.
#[test]
fn beside_puts_plain_shading_next_to_global_light() {
    let dir = tempfile::tempdir().unwrap();
    let render = |name: &str, extra: &[&str]| {
        let out = dir.path().join(name);
        let mut args = vec!["render", "--builtin", "ao-scene", "--builtin-size", "24", "--size", "32x24"];
        args.extend_from_slice(&["--backend", "cpu", "--glp-light", "dir:1,-1,1", "--glp-no-ambient"]);
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        let o = lumivol(&args);
        assert_success(&o, name);
        decode_png(&out)
    };
    let (w, h, both) = render("both.png", &["--shading", "glp", "--beside", "phong"]);
    assert_eq!((w, h), (64, 24));
    let (_, _, glp) = render("glp.png", &["--shading", "glp"]);
    let (_, _, phong) = render("phong.png", &["--shading", "phong", "--light", "1,-1,1"]);
    assert_ne!(glp, phong, "the two shadings must differ for the test to mean anything");
    for y in 0..24 {
        let row = &both[4 * 64 * y..4 * 64 * (y + 1)];
        assert_eq!(&row[..4 * 32], &glp[4 * 32 * y..4 * 32 * (y + 1)], "left, row {y}");
        assert_eq!(&row[4 * 32..], &phong[4 * 32 * y..4 * 32 * (y + 1)], "right, row {y}");
    }
    let out = dir.path().join("bad.png");
    assert_clean_error(
        &lumivol(&["render", "--size", "8x8", "--beside", "lao", "--out", out.to_str().unwrap()]),
        "beside lao",
    );
    assert!(!out.exists(), "nothing is rendered before the flag is checked");
}

// ---------------------------------------------------------------------------------------------
// Pipes
// ---------------------------------------------------------------------------------------------

/// `lumivol info … | head -1`, `presets` and `--help` into a reader that closes after the
/// first bytes: the program ends quietly (exit 0, nothing on stderr), as Unix tools do, not
/// with "failed printing to stdout: Broken pipe" and a panic.
#[test]
fn a_reader_that_closes_early_ends_the_program_quietly() {
    use std::io::Read;
    use std::process::Stdio;
    for args in [
        &["info", "--builtin", "ao-scene", "--builtin-size", "16", "--bins", "4000"][..],
        &["presets"][..],
        &["render", "--help"][..],
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_lumivol"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut first = [0u8; 1];
        child.stdout.take().unwrap().read_exact(&mut first).unwrap();
        // The pipe's read end is closed here; the program writes on into it.
        let out = child.wait_with_output().unwrap();
        let stderr = text(&out.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: panicked:\n{stderr}");
        assert!(out.status.code().is_some_and(|c| c == 0), "{args:?}: {:?}\n{stderr}", out.status);
    }
}

/// A header whose detached data file lies outside its folder is refused with the flag that
/// allows it named, and read with that flag.
#[test]
fn data_files_outside_the_header_folder_need_a_flag() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    write(dir.path(), "d.raw", &(0u8..64).collect::<Vec<_>>());
    let h = write(
        &dir.path().join("sub"),
        "h.nhdr",
        b"NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 4 4\nencoding: raw\ndata file: ../d.raw\n",
    );
    let out = dir.path().join("o.png");
    let o = lumivol_path(&["render"], &h, &["--size", "8x8", "--out", out.to_str().unwrap()]);
    assert_clean_error(&o, "data file outside");
    assert!(text(&o.stderr).contains("--allow-data-outside"), "{}", text(&o.stderr));
    let o = lumivol_path(
        &["render"],
        &h,
        &["--size", "8x8", "--allow-data-outside", "--out", out.to_str().unwrap()],
    );
    assert_success(&o, "--allow-data-outside");
}

/// `--lod-illum blocks`: an LAO frame of the multiresolution volume lit by LAO on its blocks
/// (the one pass a block pass, in `--timings`); the flag alone, without a budget, is refused.
#[test]
fn render_lod_illum_blocks_runs_lao_on_the_blocks() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("l.png");
    let args = [
        "--size",
        "48x48",
        "--shading",
        "lao",
        "--lod-ratio",
        "4",
        "--lod-block",
        "8",
        "--lod-illum",
        "blocks",
    ];
    let mut more = args.to_vec();
    more.extend(["--backend", "cpu", "--timings", "--lao-directions", "4"]);
    let out = lumivol_path(&["render", "--out"], &png, &more);
    assert_success(&out, "render --lod-illum blocks");
    let t: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(t["passes"].as_array().map(|p| p.len()), Some(1), "{t}");
    assert_eq!(t["passes"][0]["pass"], "LAO", "{t}");
    let (_, _, px) = decode_png(&png);
    assert!(px.chunks(4).any(|p| p[..3].iter().any(|&v| v > 0)), "a black picture");
    let out = lumivol(&["render", "--out", png.to_str().unwrap(), "--lod-illum", "blocks"]);
    assert_clean_error(&out, "--lod-illum without a budget");
}

/// The projections MinIP and average render (each its own picture, not MIP's), and what they
/// cannot do is refused: illumination (they composite nothing) and multiresolution volumes
/// (which keep no samples of the empty space these read).
#[test]
fn minip_and_average_render_and_refuse_what_they_cannot_do() {
    let dir = tempfile::tempdir().unwrap();
    let mut pictures = vec![];
    for mode in ["mip", "minip", "average"] {
        let out = dir.path().join(format!("{mode}.png"));
        let o = lumivol_path(
            &["render", "--builtin-size", "32", "--size", "48x48", "--shading", "none", "--mode", mode, "-o"],
            &out,
            &[],
        );
        assert_success(&o, mode);
        let (_, _, px) = decode_png(&out);
        // (MinIP of the phantom is τ of the air around it, black: the minimum of every ray.)
        if mode != "minip" {
            assert!(px.chunks_exact(4).any(|p| p[..3] != [0, 0, 0]), "{mode}: a black picture");
        }
        pictures.push(px);
    }
    assert!(pictures[0] != pictures[1] && pictures[1] != pictures[2] && pictures[0] != pictures[2]);
    let out = dir.path().join("x.png");
    let o = lumivol_path(
        &["render", "--builtin-size", "32", "--mode", "minip", "--shading", "lao", "-o"],
        &out,
        &[],
    );
    assert_clean_error(&o, "minip with lao");
    assert!(text(&o.stderr).contains("which --mode minip does not use"), "{}", text(&o.stderr));
    let o = lumivol_path(
        &[
            "render",
            "--builtin-size",
            "32",
            "--mode",
            "average",
            "--shading",
            "none",
            "--lod-ratio",
            "8",
            "-o",
        ],
        &out,
        &[],
    );
    assert_clean_error(&o, "average with --lod-ratio");
    assert!(text(&o.stderr).contains("drop --lod-budget / --lod-ratio"), "{}", text(&o.stderr));
}
