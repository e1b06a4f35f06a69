//! A scene saved by the viewer renders again with `lumivol render --scene` to the same
//! picture as the viewer's renderer showed.
#![cfg(feature = "viewer")]

use lumivol_core::illum::dao::DaoParams;
use lumivol_core::illum::glp::{GlpParams, GlpScattering};
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::vicinity::VicinityParams;
use lumivol_core::illum::Resolution;
use lumivol_core::metrics::{compare, Rgb};
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Light, Mode};
use lumivol_core::scene::Technique;
use lumivol_engine::{BackendRequest, PassBackends};
use lumivol_viewer::frame::open_frames;
use lumivol_viewer::illum::{DaoCache, Illumination};
use lumivol_viewer::load::{load_now, Source};
use lumivol_viewer::ViewerState;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

fn read_png(path: &Path) -> Rgb {
    let (width, height, bytes) = lumivol_io::png::read_rgba8(path).unwrap();
    let pixels = bytes.chunks_exact(4).map(|p| [p[0], p[1], p[2]].map(|c| c as f32 / 255.0)).collect();
    Rgb { width, height, pixels }
}

/// The viewer's picture of `state` (its illumination computed to the end in the viewer's
/// background threads: LAO refined, GLP light, DAO through the cache folder `dao_cache`,
/// vicinity), on the CPU, with the viewer's renderer.
fn viewer_frame(state: &ViewerState, dao_cache: &Path) -> Rgb {
    let ctx = state.context().unwrap();
    let mut f = open_frames(ctx, BackendRequest::Cpu).unwrap();
    f.set_transfer_function(state.tf());
    if !state.passes().is_empty() {
        let cpu = PassBackends { lao: BackendRequest::Cpu, glp: BackendRequest::Cpu };
        let mut il =
            Illumination::new(Duration::from_millis(50), DaoCache::Dir(dao_cache.into()), cpu, || {});
        let v = il.wait_complete(state, Duration::from_secs(300)).expect("illumination did not complete");
        if let Some(key) = state.lao_key() {
            assert_eq!(il.refiner().progress(), (key.params.directions, key.params.directions));
        }
        f.set_illumination(Some(v));
    }
    let img = f.render(&state.frame_camera().unwrap(), &state.render_params(), &NoProgress).unwrap();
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

/// `lumivol render --scene` of the state's scene; its DAO cache folder is `dir/lumivol`.
fn render_scene(state: &ViewerState, dir: &Path) -> Rgb {
    let scene = dir.join("scene.json");
    std::fs::write(&scene, state.scene().unwrap().to_json_string()).unwrap();
    let out = dir.join("cli.png");
    let o = Command::new(env!("CARGO_BIN_EXE_lumivol"))
        .args(["render", "--backend", "cpu", "--scene"])
        .arg(&scene)
        .arg("--out")
        .arg(&out)
        .env("XDG_CACHE_HOME", dir)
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
    let mut glp = edited_state(Technique::GlobalAmbient);
    glp.set_lao_params(LaoParams { directions: 6, radius: 4.0, samples: 4, ..LaoParams::default() }).unwrap();
    glp.set_light(ViewerState::light_from_angles(60.0, 35.0).unwrap()).unwrap();
    glp.set_glp_params(GlpParams {
        segment_length: 8.0,
        samples: 8,
        scattering: Some(GlpScattering {
            radius: 4.0,
            directions: 6,
            samples: 4,
            ..GlpScattering::default()
        }),
        ..glp.glp_params().clone()
    })
    .unwrap();
    let mut dao = edited_state(Technique::Dao);
    dao.set_dao_params(DaoParams { radius: 4.0, code_words: 64, bleeding: 0.5, ..DaoParams::default() })
        .unwrap();
    let mut lao_phong = edited_state(Technique::LaoPhong);
    lao_phong
        .set_lao_params(LaoParams { directions: 6, radius: 4.0, samples: 4, ..LaoParams::default() })
        .unwrap();
    lao_phong.set_light(ViewerState::light_from_angles(-40.0, 30.0).unwrap()).unwrap();
    let mut glp_alone = edited_state(Technique::GlobalAmbient);
    glp_alone.set_glp_ambient(false);
    glp_alone.set_light(ViewerState::light_from_angles(120.0, 20.0).unwrap()).unwrap();
    glp_alone
        .set_glp_params(GlpParams { segment_length: 8.0, samples: 8, ..glp_alone.glp_params().clone() })
        .unwrap();
    let mut vicinity = edited_state(Technique::VicinityDiffuse);
    assert_eq!(vicinity.render_params().mode, Mode::Iso);
    vicinity.set_vicinity_params(VicinityParams { directions: 16, radius: 6.0 }).unwrap();
    let r = vicinity.volume().unwrap().value_range();
    vicinity.set_iso(r.min + 0.15 * (r.max - r.min)).unwrap();
    let mut mip = edited_state(Technique::LaoDiffuse);
    mip.set_mode(Mode::Mip);
    let cache = dir.path().join("lumivol");
    std::fs::create_dir_all(&cache).unwrap();
    for (what, s) in [
        ("lao-diffuse", lao),
        ("phong, orthographic, directional light", phong),
        ("global + ambient with scattering", glp),
        ("dao", dao),
        ("lao-phong, directional light", lao_phong),
        ("global + ambient without the ambient term", glp_alone),
        ("vicinity × diffuse, iso mode", vicinity),
        ("mip (no illumination)", mip),
    ] {
        let want = viewer_frame(&s, &cache);
        let got = render_scene(&s, dir.path());
        let c = compare(&got, &want).unwrap();
        eprintln!(
            "{what}: viewer vs render --scene: PSNR {:.1} dB, largest difference {:.4}",
            c.psnr, c.max_abs
        );
        // Same renderer, same LAO directions in the same order, the same light pass, the same
        // DAO preprocessing (the CLI reads the viewer's cache file): at most one 8-bit step
        // apart.
        assert!(c.max_abs <= 1.0 / 255.0 + 1e-6, "{what}: {c:?}");
        // And the picture is not empty.
        let lit = want.pixels.iter().filter(|p| p[0] > 0.1).count() as f64 / want.pixels.len() as f64;
        let brightest = want.pixels.iter().map(|p| p[0]).fold(0f32, f32::max);
        eprintln!("{what}: {:.0} % lit, brightest red {brightest:.3}", lit * 100.0);
        assert!(lit > 0.1, "{what}: empty");
    }
    // The CLI found the viewer's DAO cache file and wrote no other.
    assert_eq!(std::fs::read_dir(&cache).unwrap().count(), 1, "one DAO cache file, shared");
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
