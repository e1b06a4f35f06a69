//! A scene saved by the viewer renders again with `lumivol render --scene` to the same
//! picture as the viewer's renderer showed.
#![cfg(feature = "viewer")]

use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::Resolution;
use lumivol_core::metrics::{compare, Rgb};
use lumivol_core::render::Light;
use lumivol_core::scene::Technique;
use lumivol_viewer::frame::{BackendChoice, FrameRenderer};
use lumivol_viewer::load::{load_now, Source};
use lumivol_viewer::refine::Refiner;
use lumivol_viewer::ViewerState;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

fn read_png(path: &Path) -> Rgb {
    let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgba);
    let pixels = buf[..info.buffer_size()]
        .chunks_exact(4)
        .map(|p| [p[0], p[1], p[2]].map(|c| c as f32 / 255.0))
        .collect();
    Rgb { width: info.width as usize, height: info.height as usize, pixels }
}

/// The viewer's picture of `state` (LAO refined to the end on the viewer's refiner), on the CPU.
fn viewer_frame(state: &ViewerState) -> Rgb {
    let vol = state.volume().unwrap().clone();
    let mut f = FrameRenderer::new(vol.clone(), BackendChoice::Cpu).unwrap();
    f.set_transfer_function(state.tf().clone());
    if let Some(key) = state.lao_key() {
        let mut r = Refiner::new(Duration::from_millis(50), || {});
        r.restart(key, vol, state.tf()).unwrap();
        let u = r.wait_complete(Duration::from_secs(300)).expect("LAO refinement did not complete");
        assert_eq!(u.done, key.params.directions);
        f.set_illumination(Some(u.illum));
    }
    let (img, _) = f.render(&state.frame_camera().unwrap(), &state.render_params()).unwrap();
    // Through 8 bits, as the PNG is.
    let rgba = img.to_rgba8();
    Rgb {
        width: img.width,
        height: img.height,
        pixels: rgba.chunks_exact(4).map(|p| [p[0], p[1], p[2]].map(|c| c as f32 / 255.0)).collect(),
    }
}

fn edited_state(technique: Technique) -> ViewerState {
    let l = load_now(&Source::Builtin { name: "ao-scene".into(), size: 32 }).unwrap();
    let mut s = ViewerState::new();
    s.set_volume(l.volume, l.input, l.tf).unwrap();
    s.set_size(96, 72).unwrap();
    s.orbit(25.0, 10.0);
    s.zoom_by(1.3);
    s.pan_by(0.05, -0.03);
    s.edit_tf(|tf| tf.opacity[2][1] = 0.35).unwrap();
    s.set_technique(technique);
    s
}

fn render_scene(state: &ViewerState, dir: &Path) -> Rgb {
    let scene = dir.join("scene.json");
    std::fs::write(&scene, state.scene().unwrap().to_json_string()).unwrap();
    let out = dir.join("cli.png");
    let o = Command::new(env!("CARGO_BIN_EXE_lumivol"))
        .args(["render", "--backend", "cpu", "--scene"])
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "lumivol render --scene failed: {}", String::from_utf8_lossy(&o.stderr));
    read_png(&out)
}

#[test]
fn a_saved_scene_renders_the_viewers_picture_again() {
    let dir = tempfile::tempdir().unwrap();
    let mut lao = edited_state(Technique::LaoDiffuse);
    lao.set_lao_params(LaoParams {
        directions: 8,
        radius: 6.0,
        samples: 8,
        resolution: Resolution::Full,
        ..LaoParams::default()
    })
    .unwrap();
    let mut phong = edited_state(Technique::Phong);
    phong.set_orthographic(true);
    phong.set_light(Light::Directional { direction: glam::DVec3::new(1.0, -1.0, 1.0) }).unwrap();
    for (what, s) in [("lao-diffuse", lao), ("phong, orthographic, directional light", phong)] {
        let want = viewer_frame(&s);
        let got = render_scene(&s, dir.path());
        let c = compare(&got, &want).unwrap();
        eprintln!(
            "{what}: viewer vs render --scene: PSNR {:.1} dB, largest difference {:.4}",
            c.psnr, c.max_abs
        );
        // Same renderer, same LAO directions in the same order: at most one 8-bit step apart.
        assert!(c.max_abs <= 1.0 / 255.0 + 1e-6, "{what}: {c:?}");
        // And the picture is not empty.
        assert!(want.pixels.iter().filter(|p| p[0] > 0.1).count() > want.pixels.len() / 10, "{what}: empty");
    }
}

#[test]
fn a_bad_scene_is_one_error_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.json");
    for (text, want) in
        [("{\"input\": 1}", "no \"version\""), ("{\"version\": 7}", "version 7"), ("not json", "JSON")]
    {
        std::fs::write(&p, text).unwrap();
        let o =
            Command::new(env!("CARGO_BIN_EXE_lumivol")).args(["render", "--scene"]).arg(&p).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.starts_with("error: ") && err.contains(want), "{want}: {err}");
    }
}
