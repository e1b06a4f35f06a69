//! The viewer's multiresolution frames on its real threads (the render thread's `Frames` on the
//! CPU, the background LAO pass): a budget change reselects levels and reruns no pass, the
//! blocked volume is built once per block size, and the overlay recolours without reselecting.

use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::Resolution;
use lumivol_core::multires::{BlockSize, LodBudget, LodParams};
use lumivol_core::phantom::Builtin;
use lumivol_core::scene::{SceneInput, Technique};
use lumivol_engine::{BackendRequest, PassBackends};
use lumivol_viewer::frame::{Frame, RenderWorker};
use lumivol_viewer::illum::{DaoCache, Illumination, Restarts};
use lumivol_viewer::ViewerState;
use std::sync::Arc;
use std::time::Duration;

const WAIT: Duration = Duration::from_secs(180);

fn loaded() -> ViewerState {
    let vol = Arc::new(Builtin::AoScene.generate(32).unwrap());
    let input = SceneInput::Builtin { name: "ao-scene".into(), size: 32 };
    let tf = lumivol_viewer::load::default_tf(&input, &vol);
    let mut s = ViewerState::new();
    s.set_volume(vol, input, tf).unwrap();
    s.set_technique(Technique::LaoPhong);
    s.set_size(64, 48).unwrap();
    let lao = LaoParams {
        directions: 6,
        radius: 4.0,
        samples: 4,
        resolution: Resolution::Full,
        ..Default::default()
    };
    s.set_lao_params(lao).unwrap();
    s
}

/// Renders the state's frame on the worker and waits for it.
fn frame(w: &mut RenderWorker, s: &ViewerState) -> Frame {
    let id = w.request(s.frame_camera().unwrap(), s.render_params(), s.lod().copied());
    w.wait_frame(id, WAIT).unwrap()
}

#[test]
fn a_budget_change_reselects_levels_and_reruns_no_pass() {
    let mut s = loaded();
    let ctx = s.context().unwrap().clone();
    let mut il = Illumination::new(
        Duration::from_millis(2),
        DaoCache::Off,
        PassBackends { lao: BackendRequest::Cpu, glp: BackendRequest::Cpu },
        || {},
    );
    let lao = il.wait_complete(&s, WAIT).expect("LAO did not complete");
    let ran = il.restarts();
    assert_eq!(ran, Restarts { lao: 1, glp: 0, dao_pre: 0, dao_tf: 0, vicinity: 0 });
    let mut w = RenderWorker::new(|| {});
    w.set_volume(ctx.clone(), BackendRequest::Cpu);
    w.set_transfer_function(s.tf().clone());
    w.set_illumination(Some(lao));

    // Full resolution: no blocked volume.
    let full = frame(&mut w, &s);
    assert!(full.lod.is_none());
    assert_eq!(ctx.lod_counts()[..2], [0, 0]);

    // 4:1: the blocked volume is built and levels selected once.
    let lod = LodParams { budget: LodBudget::Ratio(4.0), block: BlockSize::B8, ..LodParams::default() };
    s.set_lod(Some(lod)).unwrap();
    assert!(s.take_changes().frame);
    il.sync(&s).unwrap();
    let f4 = frame(&mut w, &s);
    let (at, r4) = f4.lod.clone().expect("a multiresolution frame says its level of detail");
    assert_eq!(at, lod);
    assert!(r4.ratio() > 3.0, "{}", r4.line(8));
    assert_eq!(ctx.lod_counts()[..2], [1, 1]);

    // 16:1: levels reselected, nothing built, no pass run again; fewer samples resident.
    s.set_lod(Some(LodParams { budget: LodBudget::Ratio(16.0), ..lod })).unwrap();
    il.sync(&s).unwrap();
    il.poll(&s);
    let f16 = frame(&mut w, &s);
    let r16 = f16.lod.clone().unwrap().1;
    assert_eq!(ctx.lod_counts()[..2], [1, 2]);
    assert!(r16.selection.samples < r4.selection.samples, "{} vs {}", r16.line(8), r4.line(8));
    assert_eq!(il.restarts(), ran, "a budget change reruns no pass");
    assert!(il.complete(&s));
    assert_ne!(f16.image.pixels, f4.image.pixels);

    // A camera move and the overlay select nothing; the overlay recolours the frame.
    s.orbit(10.0, 0.0);
    let moved = frame(&mut w, &s);
    s.set_lod(Some(LodParams { budget: LodBudget::Ratio(16.0), overlay: true, ..lod })).unwrap();
    let over = frame(&mut w, &s);
    assert_eq!(ctx.lod_counts()[..2], [1, 2]);
    assert_ne!(over.image.pixels, moved.image.pixels, "the overlay should recolour the frame");

    // Another block size builds its blocked volume once.
    s.set_lod(Some(LodParams { block: BlockSize::B16, ..lod })).unwrap();
    frame(&mut w, &s);
    assert_eq!(ctx.lod_counts()[..2], [2, 3]);
    assert_eq!(il.restarts(), ran);
    assert!(w.preparing().is_none(), "no preparation once the frame is back");
}
