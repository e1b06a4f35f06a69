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
