//! Opening sources: bad input gives an error naming what is wrong, a scene's relative input
//! path is read relative to the scene file.

use lumivol_core::scene::SceneInput;
use lumivol_viewer::load::{load_now, Loader, Source};
use lumivol_viewer::ViewerState;
use std::time::Duration;

#[test]
fn bad_sources_are_errors_not_panics() {
    let e = load_now(&Source::File("/nonexistent/ct.nii.gz".into())).unwrap_err().to_string();
    assert!(e.contains("/nonexistent/ct.nii.gz"), "{e}");
    let e = load_now(&Source::Builtin { name: "teapot".into(), size: 16 }).unwrap_err().to_string();
    assert!(e.contains("teapot") && e.contains("ao-scene"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.json");
    std::fs::write(&p, "{\"version\": 1}").unwrap();
    let e = load_now(&Source::Scene(p.clone())).unwrap_err().to_string();
    assert!(e.contains("s.json") && e.contains("missing field"), "{e}");
    // In the background too: the loader reports the error.
    let l = Loader::start(Source::Scene(dir.path().join("absent.json")), || {});
    let r = l.wait(Duration::from_secs(10)).expect("the loader answered");
    assert!(r.unwrap_err().contains("absent.json"));
}

#[test]
fn a_scene_opens_with_its_view_and_a_relative_path_is_beside_it() {
    let l = load_now(&Source::Builtin { name: "ao-scene".into(), size: 16 }).unwrap();
    let mut s = ViewerState::new();
    s.set_volume(l.volume, l.input, l.tf).unwrap();
    s.orbit(40.0, 0.0);
    let mut scene = s.scene().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("view.json");
    std::fs::write(&p, scene.to_json_string()).unwrap();
    let back = load_now(&Source::Scene(p.clone())).unwrap();
    assert_eq!(back.scene.as_ref().unwrap().camera.orbit.azimuth, 70.0);
    assert_eq!(back.volume.dims(), [16, 16, 16]);
    // A relative file path: looked for in the scene's folder.
    scene.input = SceneInput::File { path: "data/ct.nii.gz".into() };
    std::fs::write(&p, scene.to_json_string()).unwrap();
    let e = load_now(&Source::Scene(p)).unwrap_err().to_string();
    let want = dir.path().join("data/ct.nii.gz");
    assert!(e.contains(&want.display().to_string()), "{e}");
}
