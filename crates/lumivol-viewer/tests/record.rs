//! The viewer's turntable recorder: the scene on screen recorded in the background, its frames
//! the session's renders of the turned cameras, the passes run once, a cancel leaving no file.

use lumivol_core::phantom::Builtin;
use lumivol_core::progress::NoProgress;
use lumivol_core::scene::{SceneInput, Technique};
use lumivol_engine::{BackendRequest, DaoCache, PassBackends, Session, SessionOptions, View};
use lumivol_viewer::record::{Recorder, Turntable};
use lumivol_viewer::ViewerState;
use std::sync::Arc;

fn state() -> ViewerState {
    let vol = Arc::new(Builtin::AoScene.generate(24).unwrap());
    let input = SceneInput::Builtin { name: "ao-scene".into(), size: 24 };
    let tf = lumivol_viewer::load::default_tf(&input, &vol);
    let mut s = ViewerState::new();
    s.set_volume(vol, input, tf).unwrap();
    s.set_technique(Technique::LaoDiffuse);
    s.set_size(40, 30).unwrap();
    s.orbit(15.0, 5.0);
    s
}

const CPU: PassBackends = PassBackends { lao: BackendRequest::Cpu, glp: BackendRequest::Cpu };

fn start(s: &ViewerState, t: &Turntable) -> Recorder {
    let vol = s.context().unwrap().volume().clone();
    Recorder::start(s.scene().unwrap(), vol, BackendRequest::Cpu, CPU, DaoCache::Off, t, || {}).unwrap()
}

#[test]
fn a_recorded_turntable_is_the_sessions_renders_of_its_cameras() {
    let dir = tempfile::tempdir().unwrap();
    let s = state();
    let t = Turntable { out: dir.path().join("frames/"), frames: 3, degrees: 90.0, fps: 10.0 };
    let rec = start(&s, &t).wait().unwrap();
    assert_eq!(rec.frame_ms.len(), 3);
    assert_eq!(rec.passes_during_frames, 0);
    assert_eq!(rec.passes.iter().map(|p| p.kind.name()).collect::<Vec<_>>(), ["LAO"]);
    // The same frames from a fresh session of the scene with the azimuth turned 0, 45, 90°.
    let scene = s.scene().unwrap();
    let vol = s.context().unwrap().volume().clone();
    let options = SessionOptions { backend: BackendRequest::Cpu, passes: CPU, dao_cache: DaoCache::Off };
    let mut session = Session::with_volume(options, vol.clone()).unwrap();
    for (i, turn) in [0.0, 45.0, 90.0].into_iter().enumerate() {
        let mut sc = scene.clone();
        sc.camera.orbit.azimuth += turn;
        let want = session.render(&View::from_scene(&sc, &vol), &NoProgress).unwrap().to_rgba8();
        let got = lumivol_io::png::read_rgba8(&t.out.join(format!("frame-{i:04}.png"))).unwrap().2;
        assert!(got == want, "frame {i} is not the render of its camera");
    }
}

#[test]
fn a_cancelled_recording_leaves_no_movie_and_bad_outputs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let s = state();
    let t = Turntable { out: dir.path().join("t.gif"), frames: 400, degrees: 360.0, fps: 24.0 };
    let r = start(&s, &t);
    r.cancel();
    let e = r.wait().unwrap_err();
    assert!(e.is_cancelled(), "{e}");
    assert!(!t.out.exists(), "a cancelled recording left {}", t.out.display());
    let bad = Turntable { out: dir.path().join("t.avi"), ..Turntable::default() };
    let vol = s.context().unwrap().volume().clone();
    let e = Recorder::start(s.scene().unwrap(), vol, BackendRequest::Cpu, CPU, DaoCache::Off, &bad, || {});
    assert!(e.err().unwrap().to_string().contains("write .mp4, .gif, .png"));
}
