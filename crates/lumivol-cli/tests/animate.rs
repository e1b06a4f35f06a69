//! `lumivol animate`: every frame equals `lumivol render` of its camera, the passes run once,
//! each output format is what it says, and bad requests are one clean error line.

use lumivol_core::illum::lao::LaoParams;
use lumivol_core::scene::{Scene, SceneInput, Technique, ViewCamera, SCENE_VERSION};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn lumivol(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_lumivol")).args(args).output().expect("could not run lumivol")
}

fn ok(out: Output, what: &str) -> Output {
    let t = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
    assert!(out.status.success(), "{what}: {}\n{}", t(&out.stdout), t(&out.stderr));
    out
}

/// Exit ≠ 0, one `error:` line on stderr containing `needle`, no panic.
fn clean_error(out: Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success() && out.status.code().is_some(), "{stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(lines[0].starts_with("error:") && lines[0].contains(needle), "{needle:?} not in {stderr}");
}

/// The scene every test animates: LAO on the AO phantom, small.
const LOOK: &[&str] = &[
    "--builtin",
    "ao-scene",
    "--builtin-size",
    "24",
    "--size",
    "40x32",
    "--shading",
    "lao",
    "--lao-directions",
    "4",
    "--lao-radius",
    "4",
    "--backend",
    "cpu",
    "--lao-backend",
    "cpu",
];

fn with(extra: &[&str]) -> Vec<String> {
    LOOK.iter().chain(extra).map(|s| s.to_string()).collect()
}

fn run(args: &[String]) -> Output {
    lumivol(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

/// `lumivol render` of the look at `azimuth`: its RGBA bytes.
fn single(dir: &Path, azimuth: f64) -> Vec<u8> {
    let p = dir.join(format!("single-{azimuth}.png"));
    let mut a = vec!["render".to_string()];
    a.extend(with(&["--azimuth", &azimuth.to_string(), "--elevation", "20", "-o", p.to_str().unwrap()]));
    ok(run(&a), "render");
    lumivol_io::png::read_rgba8(&p).unwrap().2
}

/// Every frame of an animated PNG, RGBA, with the frame count its acTL announced.
fn apng_frames(path: &Path) -> (u32, Vec<Vec<u8>>) {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let n = r.info().animation_control().expect("no acTL: not an animated PNG").num_frames;
    let mut frames = vec![];
    for _ in 0..n {
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        buf.truncate(info.buffer_size());
        frames.push(buf);
    }
    (n, frames)
}

#[test]
fn a_turntable_is_single_renders_of_its_cameras_with_the_passes_run_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("turn.png");
    let mut a = vec!["animate".to_string()];
    a.extend(with(&["--frames", "4", "--orbit", "360", "--timings", "-o", out.to_str().unwrap()]));
    let o = ok(run(&a), "animate");
    let line: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(line["frames"], 4);
    assert_eq!(line["passes_during_frames"], 0, "{line}");
    let passes = line["passes"].as_array().unwrap();
    assert_eq!(passes.len(), 1, "{line}");
    assert_eq!(passes[0]["pass"], "LAO");
    let (n, frames) = apng_frames(&out);
    assert_eq!((n, frames.len()), (4, 4));
    // A full turn in 4 frames: azimuth 30, 120, 210, 300 (360 would repeat the first).
    for (i, f) in frames.iter().enumerate() {
        let want = single(dir.path(), 30.0 + 90.0 * i as f64);
        assert!(f == &want, "frame {i} differs from lumivol render of its camera");
    }
    assert!(frames[0] != frames[1], "the camera did not move");
}

#[test]
fn gif_and_a_folder_of_frames() {
    let dir = tempfile::tempdir().unwrap();
    let gif = dir.path().join("t.gif");
    let mut a = vec!["animate".to_string()];
    a.extend(with(&["--frames", "3", "--orbit", "60", "-o", gif.to_str().unwrap()]));
    ok(run(&a), "gif");
    let bytes = std::fs::read(&gif).unwrap();
    assert!(bytes.starts_with(b"GIF89a"), "not a GIF");
    // Three image descriptors (0x2C after a graphic control extension 0x21 0xF9) and the
    // NETSCAPE loop extension.
    let frames = bytes.windows(3).filter(|w| w[0] == 0x21 && w[1] == 0xF9 && w[2] == 4).count();
    assert_eq!(frames, 3);
    assert!(bytes.windows(11).any(|w| w == b"NETSCAPE2.0"));

    let folder = format!("{}/", dir.path().join("frames").display());
    let mut a = vec!["animate".to_string()];
    a.extend(with(&["--frames", "3", "--orbit", "60", "-o", &folder]));
    ok(run(&a), "folder");
    // A part turn ends on its angle: 30, 60, 90.
    for (i, az) in [30.0, 60.0, 90.0].into_iter().enumerate() {
        let p = PathBuf::from(&folder).join(format!("frame-{i:04}.png"));
        assert!(lumivol_io::png::read_rgba8(&p).unwrap().2 == single(dir.path(), az), "frame {i}");
    }
}

fn key(dir: &Path, name: &str, azimuth: f64, tf_opacity: f64) -> PathBuf {
    let mut tf = lumivol_core::presets::preset(
        "grey-ramp",
        &lumivol_core::Histogram { range: lumivol_core::Range { min: 0.0, max: 1.0 }, counts: vec![] },
    )
    .unwrap();
    tf.opacity[1][1] = tf_opacity;
    let mut camera = ViewCamera::default();
    camera.orbit.azimuth = azimuth;
    let s = Scene {
        version: SCENE_VERSION,
        input: SceneInput::Builtin { name: "ao-scene".into(), size: 24 },
        transfer_function: tf,
        camera,
        render: lumivol_core::render::RenderParams { width: 40, height: 32, ..Default::default() },
        technique: Technique::Lao,
        lao: LaoParams { directions: 4, radius: 4.0, ..Default::default() },
        glp: Default::default(),
        dao: Default::default(),
        vicinity: Default::default(),
        glp_ambient: true,
        lod: None,
        stream: None,
    };
    let p = dir.join(name);
    std::fs::write(&p, s.to_json_string()).unwrap();
    p
}

#[test]
fn a_flight_passes_through_its_key_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (key(dir.path(), "a.json", 0.0, 0.5), key(dir.path(), "b.json", 90.0, 0.5));
    let out = dir.path().join("flight/");
    let o = lumivol(&[
        "animate",
        "--backend",
        "cpu",
        "--frames",
        "3",
        "--keys",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    ok(o, "flight");
    let frame = |i: usize| lumivol_io::png::read_rgba8(&out.join(format!("frame-{i:04}.png"))).unwrap().2;
    for (i, k) in [(0, &a), (2, &b)] {
        let p = dir.path().join(format!("key{i}.png"));
        ok(
            lumivol(&[
                "render",
                "--scene",
                k.to_str().unwrap(),
                "--backend",
                "cpu",
                "-o",
                p.to_str().unwrap(),
            ]),
            "key",
        );
        assert!(frame(i) == lumivol_io::png::read_rgba8(&p).unwrap().2, "frame {i} is not its key scene");
    }
    assert!(frame(1) != frame(0) && frame(1) != frame(2));
    // A key that changes τ, not only the camera, is refused.
    let c = key(dir.path(), "c.json", 90.0, 0.9);
    clean_error(
        lumivol(&[
            "animate",
            "--keys",
            a.to_str().unwrap(),
            c.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]),
        "may change only the camera",
    );
}

#[test]
fn mp4_goes_through_ffmpeg_and_its_absence_is_said() {
    let dir = tempfile::tempdir().unwrap();
    let mp4 = dir.path().join("t.mp4");
    let mut a = vec!["animate".to_string()];
    a.extend(with(&["--frames", "2", "-o", mp4.to_str().unwrap()]));
    let args: Vec<&str> = a.iter().map(String::as_str).collect();
    let none = Command::new(env!("CARGO_BIN_EXE_lumivol"))
        .args(&args)
        .env("PATH", dir.path())
        .env_remove("LUMIVOL_FFMPEG")
        .output()
        .unwrap();
    clean_error(none, "MP4 needs ffmpeg, which is not installed");
    // A stand-in ffmpeg that keeps what it is fed: 2 raw RGBA frames of 40×32.
    let fake = dir.path().join("fake-ffmpeg");
    std::fs::write(&fake, "#!/bin/sh\nfor last; do :; done\ncat > \"$last\"\n").unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    let fed = Command::new(env!("CARGO_BIN_EXE_lumivol"))
        .args(&args)
        .env("LUMIVOL_FFMPEG", &fake)
        .output()
        .unwrap();
    ok(fed, "fake ffmpeg");
    assert_eq!(std::fs::metadata(&mp4).unwrap().len(), 2 * 40 * 32 * 4);
    // A failing encoder is reported, not ignored.
    std::fs::write(&fake, "#!/bin/sh\ncat > /dev/null\necho 'Unknown encoder libx264' >&2\nexit 1\n")
        .unwrap();
    let failed = Command::new(env!("CARGO_BIN_EXE_lumivol"))
        .args(&args)
        .env("LUMIVOL_FFMPEG", &fake)
        .output()
        .unwrap();
    clean_error(failed, "Unknown encoder libx264");
}

#[test]
fn bad_animations_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    let o = |name: &str| dir.path().join(name).to_str().unwrap().to_string();
    for (extra, needle) in [
        (vec!["--frames", "0", "-o", &o("a.gif")], "at least 1 frame"),
        (vec!["-o", &o("a.avi")], "write .mp4, .gif, .png"),
        (vec!["--fps", "0", "-o", &o("a.gif")], "frames per second"),
        (vec!["--repeat", "2", "-o", &o("a.gif")], "--repeat does not go with animate"),
    ] {
        let mut a = vec!["animate".to_string()];
        a.extend(with(&extra));
        clean_error(run(&a), needle);
    }
    let gif = o("a.gif");
    let reference = lumivol(&["animate", "--builtin-size", "16", "--shading", "reference", "-o", &gif]);
    clean_error(reference, "--shading reference does not go with animate");
    assert!(!Path::new(&gif).exists(), "a refused animation left a file");
}
