//! The viewer's background illumination (`Illumination`) on real threads: what each change
//! recomputes (counted), and the volumes it ends at against the one-shot passes.

use lumivol_core::illum::dao::DaoParams;
use lumivol_core::illum::glp::GlpParams;
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::{IllumVolume, Resolution};
use lumivol_core::phantom::Builtin;
use lumivol_core::progress::NoProgress;
use lumivol_core::render::Mode;
use lumivol_core::scene::{SceneInput, Technique};
use lumivol_core::tf::TfLut;
use lumivol_engine::{BackendRequest, PassBackends};
use lumivol_viewer::illum::{DaoCache, Illumination, Restarts};
use lumivol_viewer::ViewerState;
use std::sync::Arc;
use std::time::Duration;

const WAIT: Duration = Duration::from_secs(180);

/// The passes on the CPU: these tests compare with the CPU's one-shot passes exactly.
const CPU: PassBackends = PassBackends { lao: BackendRequest::Cpu, glp: BackendRequest::Cpu };

fn illumination(cache: DaoCache) -> Illumination {
    Illumination::new(Duration::from_millis(2), cache, CPU, || {})
}

fn loaded(technique: Technique) -> ViewerState {
    let vol = Arc::new(Builtin::AoScene.generate(24).unwrap());
    let input = SceneInput::Builtin { name: "ao-scene".into(), size: 24 };
    let tf = lumivol_viewer::load::default_tf(&input, &vol);
    let mut s = ViewerState::new();
    s.set_volume(vol, input, tf).unwrap();
    s.set_technique(technique);
    s.set_lao_params(LaoParams {
        directions: 6,
        radius: 4.0,
        samples: 4,
        resolution: Resolution::Full,
        ..LaoParams::default()
    })
    .unwrap();
    s.set_glp_params(GlpParams { segment_length: 8.0, samples: 8, ..GlpParams::default() }).unwrap();
    s.set_dao_params(DaoParams { radius: 4.0, code_words: 64, bleeding: 0.5, ..DaoParams::default() })
        .unwrap();
    s
}

fn max_diff(a: &IllumVolume, b: &IllumVolume) -> f32 {
    assert_eq!((a.dims, a.channels), (b.dims, b.channels));
    a.data.iter().zip(&b.data).map(|(x, y)| (x - y).abs()).fold(0.0, f32::max)
}

/// The one-shot "global + ambient" volume of the state: LAO and GLP passes, side by side.
fn glp_one_shot(s: &ViewerState) -> IllumVolume {
    let vol = s.volume().unwrap();
    let lut = TfLut::for_volume(s.tf(), vol).unwrap();
    let lao = lumivol_cpu::illum::lao::compute(vol.clone(), &lut, s.lao_params(), &NoProgress).unwrap();
    let light = lumivol_cpu::illum::glp::compute(vol, &lut, s.glp_params(), &NoProgress).unwrap();
    lumivol_cpu::illum::glp::global_ambient(Some(&lao), &light).unwrap()
}

fn restarts(lao: u64, glp: u64, dao_pre: u64, dao_tf: u64) -> Restarts {
    Restarts { lao, glp, dao_pre, dao_tf, vicinity: 0 }
}

#[test]
fn glp_a_camera_move_recomputes_nothing_a_light_move_only_the_light() {
    let mut s = loaded(Technique::GlobalAmbient);
    s.set_light(ViewerState::light_from_angles(30.0, 45.0).unwrap()).unwrap();
    let mut il = illumination(DaoCache::Off);
    let v1 = il.wait_complete(&s, WAIT).expect("GLP did not complete").host().unwrap();
    assert_eq!(il.restarts(), restarts(1, 1, 0, 0));
    // The refined ambient term beside the light volume is the one-shot volume (the same
    // directions summed in the same order; the light pass is deterministic).
    let d = max_diff(&v1, &glp_one_shot(&s));
    assert!(d <= 1e-6, "viewer vs one-shot global + ambient: {d}");
    assert_eq!(v1.channels, 4);

    // A camera move: nothing.
    s.orbit(40.0, 10.0);
    s.zoom_by(1.5);
    il.sync(&s).unwrap();
    assert!(il.poll(&s).is_none());
    assert_eq!(il.restarts(), restarts(1, 1, 0, 0));
    assert!(il.usable(&s) && il.complete(&s));

    // A light move: the light volume only; the old light is shown meanwhile (usable at once).
    s.set_light(ViewerState::light_from_angles(-120.0, -20.0).unwrap()).unwrap();
    il.sync(&s).unwrap();
    assert_eq!(il.restarts(), restarts(1, 2, 0, 0));
    assert!(il.usable(&s), "a light move must not hold the frame");
    assert!(!il.complete(&s));
    let v2 = il.wait_complete(&s, WAIT).expect("the new light did not arrive").host().unwrap();
    assert_eq!(il.restarts(), restarts(1, 2, 0, 0));
    let ambient_same = v1.data.chunks(4).zip(v2.data.chunks(4)).all(|(a, b)| a[0] == b[0]);
    assert!(ambient_same, "the LAO ambient term (channel 0) must be kept");
    assert!(max_diff(&v1, &v2) > 0.05, "the light moved: the light channels must change");
    assert!(max_diff(&v2, &glp_one_shot(&s)) <= 1e-6);

    // A technique switch and back: nothing recomputed.
    s.set_technique(Technique::LaoDiffuse);
    il.sync(&s).unwrap();
    assert!(il.poll(&s).is_some(), "the LAO volume alone is shown");
    assert!(il.usable(&s));
    s.set_technique(Technique::GlobalAmbient);
    il.sync(&s).unwrap();
    il.poll(&s);
    assert!(il.usable(&s));
    assert_eq!(il.restarts(), restarts(1, 2, 0, 0));

    // A τ edit: both, and the frame waits for the new ambient term's first estimate.
    s.edit_tf(|tf| tf.opacity[1][1] = 0.3).unwrap();
    il.sync(&s).unwrap();
    assert_eq!(il.restarts(), restarts(2, 3, 0, 0));
    assert!(!il.usable(&s));
    let v3 = il.wait_complete(&s, WAIT).expect("τ edit did not complete").host().unwrap();
    assert!(max_diff(&v3, &glp_one_shot(&s)) <= 1e-6);
    assert!(il.status(&s).unwrap().contains("LAO 6/6"), "{:?}", il.status(&s));
}

#[test]
fn dao_a_tau_edit_only_modulates_and_the_cache_is_shared() {
    let cache = tempfile::tempdir().unwrap();
    let mut s = loaded(Technique::Dao);
    let mut il = illumination(DaoCache::Dir(cache.path().into()));
    let v1 = il.wait_complete(&s, WAIT).expect("DAO did not complete").host().unwrap();
    assert_eq!(il.restarts(), restarts(0, 0, 1, 1));
    let vol = s.volume().unwrap().clone();
    let p = *s.dao_params();
    let mut pre = lumivol_cpu::illum::dao::precompute(&vol, &p, &NoProgress).unwrap();
    pre.set_bleeding(p.bleeding).unwrap();
    let dao = |s: &ViewerState, pre: &lumivol_cpu::illum::dao::DaoPrecomp| {
        pre.ambient_volume(&TfLut::for_volume(s.tf(), &vol).unwrap()).unwrap()
    };
    // The preprocessing is deterministic: the same volume exactly.
    assert_eq!(max_diff(&v1, &dao(&s, &pre)), 0.0);
    let files: Vec<_> = std::fs::read_dir(cache.path()).unwrap().collect();
    assert_eq!(files.len(), 1, "one cache file");

    // A τ edit: the modulation only, the preprocessing kept.
    s.edit_tf(|tf| tf.opacity[1][1] = 0.9).unwrap();
    // (Checked before the next poll: the modulation takes milliseconds, so a poll may already
    // bring the new volume.)
    assert!(!il.usable(&s), "the old τ's volume is not shown for the new τ");
    il.sync(&s).unwrap();
    let v2 = il.wait_complete(&s, WAIT).expect("DAO τ edit did not complete").host().unwrap();
    assert_eq!(il.restarts(), restarts(0, 0, 1, 2));
    assert_eq!(max_diff(&v2, &dao(&s, &pre)), 0.0);
    assert!(max_diff(&v1, &v2) > 0.01, "a more opaque τ darkens the DAO volume");

    // β: the modulation only.
    s.set_dao_params(DaoParams { bleeding: 2.0, ..p }).unwrap();
    let v3 = il.wait_complete(&s, WAIT).unwrap().host().unwrap();
    assert_eq!(il.restarts(), restarts(0, 0, 1, 3));
    pre.set_bleeding(2.0).unwrap();
    assert_eq!(max_diff(&v3, &dao(&s, &pre)), 0.0);

    // A second viewer (or the CLI) finds the cache file: the same volume.
    let mut il2 = illumination(DaoCache::Dir(cache.path().into()));
    let v4 = il2.wait_complete(&s, WAIT).unwrap().host().unwrap();
    assert_eq!(max_diff(&v3, &v4), 0.0);
    assert_eq!(std::fs::read_dir(cache.path()).unwrap().count(), 1);
    assert!(il2.status(&s).unwrap().contains("clusters"), "{:?}", il2.status(&s));

    // A bad parameter never reaches the threads: the state refuses it.
    assert!(s.set_dao_params(DaoParams { packed_bins: 1, ..p }).is_err());
}

/// "Global + ambient" without its ambient term: no LAO pass at all, the light volume beside a
/// constant ambient of 1; a τ edit reruns the light only, a camera move nothing.
#[test]
fn glp_without_the_ambient_term_runs_no_lao() {
    let mut s = loaded(Technique::GlobalAmbient);
    s.set_glp_ambient(false);
    assert_eq!(s.lao_key(), None);
    let mut il = illumination(DaoCache::Off);
    let v = il.wait_complete(&s, WAIT).expect("GLP did not complete").host().unwrap();
    assert_eq!(il.restarts(), restarts(0, 1, 0, 0));
    let vol = s.volume().unwrap();
    let lut = TfLut::for_volume(s.tf(), vol).unwrap();
    let light = lumivol_cpu::illum::glp::compute(vol, &lut, s.glp_params(), &NoProgress).unwrap();
    let want = lumivol_cpu::illum::glp::global_ambient(None, &light).unwrap();
    assert_eq!(max_diff(&v, &want), 0.0, "the same light pass, the same combination");
    s.orbit(30.0, 0.0);
    il.sync(&s).unwrap();
    assert!(il.poll(&s).is_none() && il.complete(&s));
    s.edit_tf(|tf| tf.opacity[1][1] = 0.3).unwrap();
    il.wait_complete(&s, WAIT).expect("τ edit did not complete");
    assert_eq!(il.restarts(), restarts(0, 2, 0, 0));
    // The ambient term back on: LAO runs, the light volume is kept.
    s.set_glp_ambient(true);
    il.wait_complete(&s, WAIT).expect("the ambient term did not complete");
    assert_eq!(il.restarts(), restarts(1, 2, 0, 0));
}

/// Vicinity shading (iso mode): computed once per volume and parameters; a camera move, an
/// iso-value move or a τ edit recompute nothing; the volume is the one-shot pass's.
#[test]
fn vicinity_is_computed_once_for_every_iso_value_and_tau() {
    let mut s = loaded(Technique::Vicinity);
    assert_eq!(s.render_params().mode, Mode::Iso, "vicinity shading switches to iso mode");
    s.set_vicinity_params(lumivol_core::illum::vicinity::VicinityParams { directions: 8, radius: 6.0 })
        .unwrap();
    let mut il = illumination(DaoCache::Off);
    let v = il.wait_complete(&s, WAIT).expect("vicinity did not complete").host().unwrap();
    let once = Restarts { vicinity: 1, ..Restarts::default() };
    assert_eq!(il.restarts(), once);
    let want =
        lumivol_cpu::illum::vicinity::compute(s.volume().unwrap(), s.vicinity_params(), &NoProgress).unwrap();
    assert_eq!(max_diff(&v, &want), 0.0);
    s.orbit(20.0, 5.0);
    let r = s.volume().unwrap().value_range();
    s.set_iso(r.min + 0.3 * (r.max - r.min)).unwrap();
    s.edit_tf(|tf| tf.opacity[1][1] = 0.3).unwrap();
    il.sync(&s).unwrap();
    il.poll(&s);
    assert!(il.usable(&s) && il.complete(&s));
    assert_eq!(il.restarts(), once);
    // Out of iso mode the technique is Phong: nothing to compute, nothing restarted.
    s.set_mode(Mode::Dvr);
    assert_eq!((s.technique(), s.vicinity_key()), (Technique::Phong, None));
    il.sync(&s).unwrap();
    assert_eq!(il.restarts(), once);
}

/// LAO + Phong refines the same LAO volume as the other LAO techniques (a switch between them
/// restarts nothing); MIP samples no illumination, so it needs none.
#[test]
fn lao_phong_shares_the_lao_volume_and_mip_needs_none() {
    let mut s = loaded(Technique::LaoPhong);
    let mut il = illumination(DaoCache::Off);
    let v = il.wait_complete(&s, WAIT).expect("LAO did not complete").host().unwrap();
    assert_eq!(il.restarts(), restarts(1, 0, 0, 0));
    let vol = s.volume().unwrap();
    let lut = TfLut::for_volume(s.tf(), vol).unwrap();
    let full = lumivol_cpu::illum::lao::compute(vol.clone(), &lut, s.lao_params(), &NoProgress).unwrap();
    assert!(max_diff(&v, &full) <= 1e-6);
    s.set_technique(Technique::Lao);
    il.sync(&s).unwrap();
    il.poll(&s);
    assert!(il.complete(&s));
    s.set_mode(Mode::Mip);
    assert_eq!(s.lao_key(), None);
    s.edit_tf(|tf| tf.opacity[1][1] = 0.3).unwrap();
    il.sync(&s).unwrap();
    assert!(il.usable(&s) && !il.busy(&s), "MIP frames wait for nothing");
    assert_eq!(il.restarts(), restarts(1, 0, 0, 0));
}
