//! What invalidates what, counted: a camera move runs no pass, a τ change reruns exactly the
//! passes that depend on τ, a light change only GLP's light volume; and a session's picture
//! is the one the backend's own calls give (the engine adds no difference).

use glam::DVec3;
use lumivol_core::illum::glp::GlpLight;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::{Mode, Renderer, Shading};
use lumivol_core::Volume;
use lumivol_engine::{BackendRequest, Counters, DaoCache, PassBackends, Session, SessionOptions, View};
use std::sync::Arc;

mod common;
use common::{camera, tf, volume};

fn view(vol: &Volume, shading: Shading, mode: Mode) -> View {
    common::view(vol, shading, mode, 6, 40)
}

fn cpu_session(vol: &Arc<Volume>) -> Session {
    let options = SessionOptions {
        backend: BackendRequest::Cpu,
        passes: PassBackends { lao: BackendRequest::Cpu, glp: BackendRequest::Cpu },
        dao_cache: DaoCache::Off,
    };
    Session::with_volume(options, vol.clone()).unwrap()
}

/// Counters after rendering `v` once more.
fn after(s: &mut Session, v: &View) -> Counters {
    s.render(v, &NoProgress).unwrap();
    s.counters()
}

#[test]
fn a_camera_move_runs_no_pass() {
    let vol = volume();
    for (shading, mode) in [
        (Shading::Lao, Mode::Dvr),
        (Shading::LaoPhong, Mode::Dvr),
        (Shading::Glp, Mode::Dvr),
        (Shading::Dao, Mode::Dvr),
        (Shading::Vicinity, Mode::Iso),
        (Shading::Phong, Mode::Dvr),
    ] {
        let mut s = cpu_session(&vol);
        let mut v = view(&vol, shading, mode);
        let first = after(&mut s, &v);
        for az in [60.0, 90.0, 200.0] {
            v.camera = camera(&vol, az);
            assert_eq!(
                after(&mut s, &v),
                Counters { illum_uploads: first.illum_uploads, ..first },
                "{shading:?}"
            );
        }
        assert!(s.runs().iter().all(|r| r.cached), "{shading:?}: {:?}", s.runs());
        let expected_passes = v.passes().len() as u64;
        assert_eq!(first.passes(), expected_passes, "{shading:?}: {first:?}");
        assert_eq!(first.illum_uploads, (expected_passes > 0) as u64, "{shading:?}");
        assert_eq!(first.lut_bakes, (expected_passes > 0) as u64, "{shading:?}");
    }
}

#[test]
fn a_tf_change_reruns_exactly_the_tf_passes() {
    let vol = volume();
    // (shading, mode, what a τ change adds)
    let cases = [
        (Shading::Lao, Mode::Dvr, Counters { lao: 1, ..Default::default() }),
        (Shading::Glp, Mode::Dvr, Counters { lao: 1, glp_light: 1, glp_combine: 1, ..Default::default() }),
        (Shading::Dao, Mode::Dvr, Counters { dao: 1, ..Default::default() }),
        (Shading::Vicinity, Mode::Iso, Counters::default()),
    ];
    for (shading, mode, added) in cases {
        let mut s = cpu_session(&vol);
        let mut v = view(&vol, shading, mode);
        let a = after(&mut s, &v);
        v.tf = tf(0.3);
        let b = after(&mut s, &v);
        let d = |f: fn(&Counters) -> u64| f(&b) - f(&a);
        let got = Counters {
            lao: d(|c| c.lao),
            glp_light: d(|c| c.glp_light),
            glp_combine: d(|c| c.glp_combine),
            dao_precompute: d(|c| c.dao_precompute),
            dao: d(|c| c.dao),
            vicinity: d(|c| c.vicinity),
            ..Default::default()
        };
        assert_eq!(got, added, "{shading:?}");
        // Back to the first τ: its volumes are still kept.
        v.tf = tf(0.6);
        let c = after(&mut s, &v);
        assert_eq!(c.passes(), b.passes(), "{shading:?}: going back to a kept τ ran a pass");
    }
}

#[test]
fn a_light_change_reruns_only_the_light_volume() {
    let vol = volume();
    let mut s = cpu_session(&vol);
    let mut v = view(&vol, Shading::Glp, Mode::Dvr);
    let a = after(&mut s, &v);
    v.illum.glp.lights = vec![GlpLight::directional([1.0, -1.0, 0.5])];
    let b = after(&mut s, &v);
    assert_eq!((b.glp_light - a.glp_light, b.lao - a.lao, b.lut_bakes - a.lut_bakes), (1, 0, 0));
    // The renderer's own light (Phong's) changes no illumination pass.
    let mut p = view(&vol, Shading::LaoPhong, Mode::Dvr);
    let c = after(&mut s, &p);
    p.params.light = lumivol_core::render::Light::Directional { direction: DVec3::new(0.0, 1.0, 1.0) };
    assert_eq!(after(&mut s, &p).passes(), c.passes());
}

/// The session's picture is bitwise the one the CPU backend's own calls give for LAO, and for
/// a local shading; MIP asks for no pass.
#[test]
fn the_session_adds_nothing_to_the_picture() {
    let vol = volume();
    let v = view(&vol, Shading::LaoDiffuse, Mode::Dvr);
    let mut s = cpu_session(&vol);
    let img = s.render(&v, &NoProgress).unwrap();
    let lut = lumivol_core::TfLut::for_volume(&v.tf, &vol).unwrap();
    let lao = lumivol_cpu::illum::lao::compute(vol.clone(), &lut, &v.illum.lao, &NoProgress).unwrap();
    let mut r = lumivol_cpu::CpuRenderer::new(vol.clone()).unwrap();
    r.set_transfer_function(&v.tf).unwrap();
    r.set_illumination(Some(Arc::new(lao))).unwrap();
    assert_eq!(img, r.render(&v.camera, &v.params, &NoProgress).unwrap());
    let mip = view(&vol, Shading::Lao, Mode::Mip);
    assert!(mip.passes().is_empty());
    let before = s.counters();
    s.render(&mip, &NoProgress).unwrap();
    assert_eq!(s.counters().passes(), before.passes());
}

/// Checked once, with the message the user sees.
#[test]
fn bad_views_are_refused_before_any_work() {
    let vol = volume();
    let mut s = cpu_session(&vol);
    let mut v = view(&vol, Shading::Vicinity, Mode::Dvr);
    let e = s.render(&v, &NoProgress).unwrap_err().to_string();
    assert!(e.contains("use --mode iso"), "{e}");
    v = view(&vol, Shading::Lao, Mode::Dvr);
    v.illum.lao.directions = 0;
    let e = s.render(&v, &NoProgress).unwrap_err().to_string();
    assert!(e.contains("LAO directions 0"), "{e}");
    v = view(&vol, Shading::Glp, Mode::Dvr);
    v.illum.glp.lights.clear();
    let e = s.render(&v, &NoProgress).unwrap_err().to_string();
    assert!(e.contains("GLP needs 1 to"), "{e}");
    v = view(&vol, Shading::Phong, Mode::Dvr);
    v.tf.opacity.clear();
    assert!(s.render(&v, &NoProgress).is_err());
    assert_eq!(s.counters().passes(), 0);
}
