//! The viewer's state without a window: what each change invalidates, the τ point operations,
//! the histogram, ParaView export, scenes.

use lumivol_core::phantom::Builtin;
use lumivol_core::render::Light;
use lumivol_core::scene::{SceneInput, Technique};
use lumivol_core::{Histogram, Range, TransferFunction};
use lumivol_viewer::state::{Changes, ViewerState, MAX_ELEVATION};
use lumivol_viewer::tf_edit::{self, Curve};
use std::sync::Arc;

fn loaded(technique: Technique) -> ViewerState {
    let vol = Arc::new(Builtin::AoScene.generate(24).unwrap());
    let input = SceneInput::Builtin { name: "ao-scene".into(), size: 24 };
    let tf = lumivol_viewer::load::default_tf(&input, &vol);
    let mut s = ViewerState::new();
    s.set_volume(vol, input, tf).unwrap();
    s.set_technique(technique);
    s.take_changes();
    s
}

const FRAME_ONLY: Changes = Changes { volume: false, tf: false, frame: true };

#[test]
fn camera_moves_redraw_but_keep_the_lao_volume() {
    let mut s = loaded(Technique::LaoDiffuse);
    let key = s.lao_key().expect("an LAO technique with a volume has a key");
    s.orbit(10.0, -5.0);
    assert_eq!(s.take_changes(), FRAME_ONLY);
    s.zoom_by(1.5);
    assert_eq!(s.take_changes(), FRAME_ONLY);
    s.pan_by(0.1, 0.2);
    assert_eq!(s.take_changes(), FRAME_ONLY);
    s.set_orthographic(true);
    assert_eq!(s.take_changes(), FRAME_ONLY);
    s.set_step(0.25).unwrap();
    s.set_light(Light::Directional { direction: glam::DVec3::X }).unwrap();
    assert_eq!(s.take_changes(), FRAME_ONLY);
    assert_eq!(s.lao_key(), Some(key), "camera, step and light changes must not restart LAO");
    // The camera really moved.
    let c = s.camera();
    assert_eq!((c.orbit.azimuth, c.orbit.elevation, c.zoom, c.pan), (40.0, 15.0, 1.5, [0.1, 0.2]));
    // Reset: the default orbit, the projection kept.
    s.reset_view();
    assert_eq!((s.camera().orbit.azimuth, s.camera().orbit.elevation, s.camera().zoom), (30.0, 20.0, 1.0));
    assert!(s.camera().orbit.orthographic);
    assert_eq!(s.lao_key(), Some(key));
    // No change, no redraw.
    s.take_changes();
    s.orbit(0.0, 0.0);
    s.zoom_by(1.0);
    s.reset_view();
    assert_eq!(s.take_changes(), Changes::default());
}

/// The clipping panel's setter: a new plane redraws and gives LAO and GLP new keys (holding
/// the clip, for their passes), the same plane again changes nothing, no clip gives back the
/// first keys.
#[test]
fn a_clip_gives_the_passes_new_keys() {
    let mut s = loaded(Technique::GlobalAmbient);
    let (lao, glp) = (s.lao_key().unwrap(), s.glp_key().unwrap());
    let cut = lumivol_core::clip::Clip::new(&[[1.0, 0.0, 0.0, 11.0]], None).unwrap();
    s.set_clip(cut);
    assert_eq!(s.take_changes(), FRAME_ONLY);
    let (l2, g2) = (s.lao_key().unwrap(), s.glp_key().unwrap());
    assert!(l2 != lao && g2 != glp);
    assert_eq!((l2.pass.clip, g2.pass.clip), (Some(cut.key()), Some(cut.key())));
    assert_eq!(s.render_params().clip, cut);
    s.set_clip(cut);
    assert_eq!(s.take_changes(), Changes::default());
    s.set_clip(lumivol_core::clip::Clip::NONE);
    assert_eq!((s.lao_key().unwrap(), s.glp_key().unwrap()), (lao, glp));
}

#[test]
fn orbit_clamps_the_elevation_and_wraps_the_azimuth() {
    let mut s = loaded(Technique::Phong);
    s.orbit(200.0, 500.0);
    assert_eq!(s.camera().orbit.elevation, MAX_ELEVATION);
    assert!((s.camera().orbit.azimuth - (-130.0)).abs() < 1e-12, "{}", s.camera().orbit.azimuth);
    s.zoom_by(1e6);
    assert_eq!(s.camera().zoom, lumivol_viewer::state::ZOOM_RANGE.1);
}

#[test]
fn a_tf_edit_restarts_lao_and_a_technique_switch_does_not() {
    let mut s = loaded(Technique::Lao);
    let key = s.lao_key().unwrap();
    s.edit_tf(|tf| tf.opacity[1][1] = 0.5).unwrap();
    assert_eq!(s.take_changes(), Changes { volume: false, tf: true, frame: true });
    let k2 = s.lao_key().unwrap();
    assert_ne!(k2, key, "a τ edit must invalidate the LAO volume");
    // Switching between the LAO techniques reuses the volume; Phong needs none.
    s.set_technique(Technique::LaoDiffuse);
    assert_eq!(s.take_changes(), FRAME_ONLY);
    assert_eq!(s.lao_key(), Some(k2));
    s.set_technique(Technique::Phong);
    assert_eq!(s.lao_key(), None);
    s.set_technique(Technique::Lao);
    assert_eq!(s.lao_key(), Some(k2), "switching back finds the same LAO volume");
    // LAO parameters restart it.
    let p = lumivol_core::illum::lao::LaoParams { radius: 8.0, ..*s.lao_params() };
    s.set_lao_params(p).unwrap();
    assert_ne!(s.lao_key(), Some(k2));
    // Bad input is refused and changes nothing.
    let before = s.lao_key();
    s.take_changes();
    assert!(s.set_lao_params(lumivol_core::illum::lao::LaoParams { directions: 0, ..p }).is_err());
    assert!(s.edit_tf(|tf| tf.opacity[0][1] = 2.0).is_err());
    assert!(s.set_step(0.0).is_err());
    assert_eq!((s.lao_key(), s.take_changes()), (before, Changes::default()));
    // Setting the same τ again is no change.
    let same = s.tf().clone();
    s.set_tf(same).unwrap();
    assert_eq!(s.lao_key(), before);
}

#[test]
fn a_new_volume_invalidates_everything() {
    let mut s = loaded(Technique::Lao);
    let key = s.lao_key().unwrap();
    let vol = Arc::new(Builtin::SheppLogan.generate(16).unwrap());
    let input = SceneInput::Builtin { name: "shepp-logan".into(), size: 16 };
    let tf = lumivol_viewer::load::default_tf(&input, &vol);
    s.orbit(5.0, 5.0);
    s.set_volume(vol, input, tf).unwrap();
    assert_eq!(s.take_changes(), Changes { volume: true, tf: true, frame: true });
    assert_ne!(s.lao_key(), Some(key));
    assert_eq!(s.camera().orbit.azimuth, 30.0, "a new volume resets the view");
    assert_eq!(s.histogram().unwrap().counts.iter().sum::<u64>(), 16 * 16 * 16);
}

fn tf() -> TransferFunction {
    TransferFunction {
        name: "t".into(),
        space: Default::default(),
        color: vec![[0.0, 0.0, 0.0, 0.0], [100.0, 1.0, 0.5, 0.0]],
        opacity: vec![[0.0, 0.0], [50.0, 0.2], [100.0, 1.0]],
        emission: vec![],
    }
}

#[test]
fn point_operations_keep_the_points_sorted_and_follow_the_point() {
    let mut t = tf();
    assert_eq!(tf_edit::add_point(&mut t, Curve::Opacity, 75.0, 0.4, None).unwrap(), 2);
    assert_eq!(t.opacity, vec![[0.0, 0.0], [50.0, 0.2], [75.0, 0.4], [100.0, 1.0]]);
    // Dragged past its neighbour: it is re-sorted and its new index returned; α is clamped.
    assert_eq!(tf_edit::move_point(&mut t, Curve::Opacity, 2, 25.0, 1.7).unwrap(), 1);
    assert_eq!(t.opacity[1], [25.0, 1.0]);
    // A colour point added without a colour takes τ's colour there (linear: half way).
    let i = tf_edit::add_point(&mut t, Curve::Color, 50.0, 0.0, None).unwrap();
    assert_eq!((i, t.color[1]), (1, [50.0, 0.5, 0.25, 0.0]));
    tf_edit::set_color(&mut t, 1, [0.1, 2.0, -1.0]).unwrap();
    assert_eq!(t.color[1], [50.0, 0.1, 1.0, 0.0]);
    // Emission is ≥ 0 and at most MAX_EMISSION.
    tf_edit::add_point(&mut t, Curve::Emission, 10.0, 99.0, None).unwrap();
    assert_eq!(t.emission, vec![[10.0, tf_edit::MAX_EMISSION]]);
    // Delete; the last opacity point stays.
    tf_edit::delete_point(&mut t, Curve::Emission, 0).unwrap();
    while t.opacity.len() > 1 {
        tf_edit::delete_point(&mut t, Curve::Opacity, 0).unwrap();
    }
    let e = tf_edit::delete_point(&mut t, Curve::Opacity, 0).unwrap_err().to_string();
    assert!(e.contains("last opacity point"), "{e}");
    assert!(tf_edit::move_point(&mut t, Curve::Opacity, 5, 0.0, 0.0).is_err());
    assert!(tf_edit::add_point(&mut t, Curve::Opacity, f64::NAN, 0.0, None).is_err());
    assert!(t.clone().validated().is_ok());
    // Picking: the nearest point within the radius, in pixels.
    let t = tf();
    let px = |x: f64, y: f64| (x * 2.0, 100.0 - y * 100.0);
    assert_eq!(tf_edit::nearest(&t, Curve::Opacity, (51.0, 0.21), 8.0, px), Some(1));
    assert_eq!(tf_edit::nearest(&t, Curve::Opacity, (70.0, 0.5), 8.0, px), None);
}

#[test]
fn histogram_heights_linear_and_log() {
    let h = Histogram { range: Range { min: 0.0, max: 1.0 }, counts: vec![0, 9, 99] };
    let lin = tf_edit::histogram_heights(&h, false);
    let log = tf_edit::histogram_heights(&h, true);
    let want_lin = [0.0, 9.0 / 99.0, 1.0];
    let want_log = [0.0, 0.5, 1.0]; // ln(10)/ln(100)
    for i in 0..3 {
        assert!(
            (lin[i] - want_lin[i]).abs() < 1e-6 && (log[i] - want_log[i]).abs() < 1e-6,
            "{lin:?} {log:?}"
        );
    }
    let empty = Histogram { range: h.range, counts: vec![0; 4] };
    assert_eq!(tf_edit::histogram_heights(&empty, true), vec![0.0; 4]);
}

#[test]
fn paraview_export_reads_back() {
    let t = tf();
    let back = TransferFunction::from_any_json(&tf_edit::to_paraview_json(&t)).unwrap();
    assert_eq!((back.color, back.opacity, back.name), (t.color, t.opacity, t.name));
}

#[test]
fn the_scene_records_the_state_and_restores_it() {
    let mut s = loaded(Technique::LaoDiffuse);
    s.orbit(15.0, 10.0);
    s.zoom_by(1.25);
    s.set_size(320, 240).unwrap();
    s.edit_tf(|tf| tf.opacity[1][1] = 0.3).unwrap();
    let scene = s.scene().unwrap();
    assert_eq!(scene.technique, Technique::LaoDiffuse);
    assert_eq!((scene.render.width, scene.render.height), (320, 240));
    let text = scene.to_json_string();
    let back = lumivol_core::scene::Scene::from_json_str(&text).unwrap();
    let mut t = loaded(Technique::Phong);
    t.apply_scene(&back).unwrap();
    assert_eq!(t.scene().unwrap(), scene);
    assert!(ViewerState::new().scene().is_none(), "no scene before a volume");
}

/// "Global + ambient": a camera move recomputes nothing, a light move the light volume only
/// (the LAO ambient kept), a τ edit both; a headlight leaves the GLP light where it was.
#[test]
fn glp_keys_follow_the_light_and_tau_not_the_camera() {
    use lumivol_core::illum::glp::LightSource;
    let mut s = loaded(Technique::GlobalAmbient);
    s.set_light(Light::Directional { direction: glam::DVec3::new(0.0, 0.0, 1.0) }).unwrap();
    let (lao, glp) = (s.lao_key().expect("GLP has an ambient term"), s.glp_key().expect("and a light"));
    assert_eq!(s.dao_key(), None);
    s.orbit(20.0, 5.0);
    s.zoom_by(1.2);
    s.pan_by(0.1, 0.0);
    s.set_step(0.3).unwrap();
    assert_eq!((s.lao_key(), s.glp_key()), (Some(lao), Some(glp.clone())), "a camera move");
    // A light move: a new light volume, the same ambient term; the GLP light is the gizmo's.
    let dir = ViewerState::light_from_angles(45.0, 30.0).unwrap();
    s.set_light(dir).unwrap();
    let glp2 = s.glp_key().unwrap();
    assert_ne!(glp2, glp);
    assert_eq!(s.lao_key(), Some(lao), "a light move must keep the LAO ambient term");
    let Light::Directional { direction } = dir else { unreachable!() };
    assert_eq!(glp2.params.lights[0].source, LightSource::Directional { toward: direction.to_array() });
    s.set_light(Light::Headlight).unwrap();
    assert_eq!(s.glp_key(), Some(glp2.clone()), "a headlight does not move the light volume");
    // GLP parameters: the light volume only.
    let mut p = s.glp_params().clone();
    p.lights[0].intensity = 2.0;
    p.segment_length = 8.0;
    s.set_glp_params(p.clone()).unwrap();
    let glp3 = s.glp_key().unwrap();
    assert_ne!(glp3, glp2);
    assert_eq!(s.lao_key(), Some(lao));
    // τ: both.
    s.edit_tf(|tf| tf.opacity[1][1] = 0.5).unwrap();
    assert_ne!(s.lao_key(), Some(lao));
    assert_ne!(s.glp_key(), Some(glp3.clone()));
    // Bad parameters are refused and change nothing.
    let before = s.glp_key();
    assert!(s
        .set_glp_params(lumivol_core::illum::glp::GlpParams { segment_length: 0.0, ..p.clone() })
        .is_err());
    assert!(s.set_glp_params(lumivol_core::illum::glp::GlpParams { lights: vec![], ..p }).is_err());
    assert_eq!(s.glp_key(), before);
    // Other techniques need no light volume; switching back finds the same key.
    s.set_technique(Technique::LaoDiffuse);
    assert_eq!(s.glp_key(), None);
    s.set_technique(Technique::GlobalAmbient);
    assert_eq!(s.glp_key(), before);
}

/// DAO: the preprocessing is kept across τ and β edits (only the modulation follows them);
/// any other DAO parameter or a new volume preprocesses again.
#[test]
fn dao_keys_keep_the_preprocessing_across_tau_edits() {
    use lumivol_core::illum::dao::DaoParams;
    let mut s = loaded(Technique::Dao);
    let (pre, tfk) = (s.dao_key().unwrap(), s.dao_tf_key().unwrap());
    assert_eq!((s.lao_key(), s.glp_key()), (None, None));
    s.orbit(10.0, 0.0);
    s.set_light(Light::Directional { direction: glam::DVec3::X }).unwrap();
    assert_eq!((s.dao_key(), s.dao_tf_key()), (Some(pre), Some(tfk)), "camera and light");
    s.edit_tf(|tf| tf.opacity[1][1] = 0.5).unwrap();
    assert_eq!(s.dao_key(), Some(pre), "a τ edit keeps the DAO preprocessing");
    let tfk2 = s.dao_tf_key().unwrap();
    assert_ne!(tfk2, tfk);
    s.set_dao_params(DaoParams { bleeding: 0.25, ..*s.dao_params() }).unwrap();
    assert_eq!(s.dao_key(), Some(pre), "β is per τ");
    assert_ne!(s.dao_tf_key(), Some(tfk2));
    s.set_dao_params(DaoParams { radius: 8.0, ..*s.dao_params() }).unwrap();
    assert_ne!(s.dao_key(), Some(pre), "the radius is preprocessing");
    let before = (s.dao_key(), s.dao_tf_key());
    assert!(s.set_dao_params(DaoParams { radius: 0.0, ..*s.dao_params() }).is_err());
    assert!(s.set_dao_params(DaoParams { bleeding: -1.0, ..*s.dao_params() }).is_err());
    assert_eq!((s.dao_key(), s.dao_tf_key()), before);
    let vol = Arc::new(Builtin::SheppLogan.generate(16).unwrap());
    let input = SceneInput::Builtin { name: "shepp-logan".into(), size: 16 };
    let tf = lumivol_viewer::load::default_tf(&input, &vol);
    s.set_volume(vol, input, tf).unwrap();
    assert_ne!(s.dao_key(), before.0, "a new volume");
}

/// GLP and DAO scenes carry their parameters through the viewer's state.
#[test]
fn glp_and_dao_scenes_restore_their_parameters() {
    use lumivol_core::illum::dao::DaoParams;
    use lumivol_core::illum::glp::GlpScattering;
    for t in [Technique::GlobalAmbient, Technique::Dao] {
        let mut s = loaded(t);
        s.set_light(ViewerState::light_from_angles(-60.0, 40.0).unwrap()).unwrap();
        let mut g = s.glp_params().clone();
        g.scattering = Some(GlpScattering { radius: 5.0, ..GlpScattering::default() });
        s.set_glp_params(g).unwrap();
        s.set_dao_params(DaoParams { radius: 5.0, bleeding: 0.5, ..DaoParams::default() }).unwrap();
        let scene = s.scene().unwrap();
        let back = lumivol_core::scene::Scene::from_json_str(&scene.to_json_string()).unwrap();
        let mut u = loaded(Technique::Phong);
        u.apply_scene(&back).unwrap();
        assert_eq!(u.scene().unwrap(), scene, "{t:?}");
        assert_eq!(u.glp_params(), s.glp_params(), "{t:?}");
        assert_eq!(u.dao_params(), s.dao_params(), "{t:?}");
        assert_eq!(u.technique(), t);
    }
}

/// The gizmo's angles of a light are the inverse of `light_from_angles`; under GLP they are the
/// GLP light's.
#[test]
fn light_angles_invert_light_from_angles() {
    let mut s = loaded(Technique::Phong);
    assert_eq!(s.light_angles(), None, "a headlight has no angles");
    for (az, el) in [(30.0, 30.0), (-120.0, -20.0), (170.0, 80.0), (0.0, 0.0)] {
        s.set_light(ViewerState::light_from_angles(az, el).unwrap()).unwrap();
        let (a, e) = s.light_angles().unwrap();
        assert!((a - az).abs() < 1e-9 && (e - el).abs() < 1e-9, "({az}, {el}) → ({a}, {e})");
    }
    s.set_technique(Technique::GlobalAmbient);
    let mut g = s.glp_params().clone();
    g.lights[0].source = lumivol_core::illum::glp::LightSource::Directional { toward: [1.0, -1.0, 0.0] };
    s.set_glp_params(g).unwrap();
    let (a, e) = s.light_angles().unwrap();
    assert!((a - 45.0).abs() < 1e-9 && e.abs() < 1e-9, "({a}, {e})");
}

/// The level of detail: its setter redraws the frame and keeps every illumination key (the
/// renderer only reselects levels), the view carries it, a bad budget is refused, the same
/// level again changes nothing, and scenes save and restore it (the overlay with it).
#[test]
fn the_level_of_detail_redraws_and_keeps_the_illumination() {
    use lumivol_core::multires::{BlockSize, LodBudget, LodParams};
    let mut s = loaded(Technique::LaoDiffuse);
    s.take_changes();
    let lao = s.lao_key();
    assert!(lao.is_some() && s.lod().is_none() && s.view().unwrap().lod.is_none());
    let lod = LodParams::with_budget(LodBudget::Ratio(8.0));
    s.set_lod(Some(lod)).unwrap();
    assert_eq!(s.take_changes(), FRAME_ONLY);
    assert_eq!(s.view().unwrap().lod, Some(lod));
    assert_eq!(s.lao_key(), lao, "a level of detail keeps the LAO volume");
    s.set_lod(Some(lod)).unwrap();
    assert_eq!(s.take_changes(), Changes::default(), "the same level of detail again");
    let coarser = LodParams { budget: LodBudget::Ratio(32.0), block: BlockSize::B8, overlay: true, ..lod };
    s.set_lod(Some(coarser)).unwrap();
    assert_eq!(s.take_changes(), FRAME_ONLY);
    assert_eq!((s.view().unwrap().lod, s.lao_key()), (Some(coarser), lao));
    let e = s.set_lod(Some(LodParams::with_budget(LodBudget::Ratio(0.5)))).unwrap_err();
    assert!(e.to_string().contains("ratio"), "{e}");
    assert_eq!(s.take_changes(), Changes::default(), "refused: nothing changed");
    assert_eq!(s.lod(), Some(&coarser));
    let scene = s.scene().unwrap();
    assert_eq!(scene.lod, Some(coarser));
    let mut t = loaded(Technique::LaoDiffuse);
    t.apply_scene(&lumivol_core::scene::Scene::from_json_str(&scene.to_json_string()).unwrap()).unwrap();
    assert_eq!(t.lod(), Some(&coarser));
    s.set_lod(None).unwrap();
    assert_eq!((s.take_changes(), s.view().unwrap().lod), (FRAME_ONLY, None));
}
