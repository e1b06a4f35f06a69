//! The viewer's whole frame rendered headless (egui_kittest on wgpu; lavapipe here): the
//! volume is in the image area, the editor is drawn, and a τ edit made through the UI changes
//! the picture. Without a wgpu adapter the picture test says SKIPPED, except under `CI=true`,
//! where it fails.

use egui_kittest::kittest::Queryable;
use egui_kittest::Harness;
use lumivol_engine::BackendRequest;
use lumivol_viewer::load::Source;
use lumivol_viewer::{ViewerApp, ViewerOptions};
use std::time::{Duration, Instant};

type App = Option<ViewerApp>;

fn harness() -> Harness<'static, App> {
    let options = ViewerOptions {
        source: Some(Source::Builtin { name: "ao-scene".into(), size: 40 }),
        backend: BackendRequest::Auto,
        ..Default::default()
    };
    Harness::builder().with_size(egui::Vec2::new(1000.0, 760.0)).wgpu().build_ui_state(
        move |ui, app: &mut App| {
            app.get_or_insert_with(|| ViewerApp::new(ui.ctx(), options.clone())).show(ui)
        },
        None,
    )
}

/// Steps the UI until the viewer has loaded, refined and shown its frame.
fn settle(h: &mut Harness<'static, App>) {
    let t0 = Instant::now();
    loop {
        h.step();
        if h.state().as_ref().is_some_and(|a| a.is_settled()) {
            // One more pass so that the texture uploaded last is painted.
            h.step();
            return;
        }
        let said = h.state().as_ref().map(|a| a.message().to_string()).unwrap_or_default();
        assert!(t0.elapsed() < Duration::from_secs(120), "the viewer did not settle in 120 s: {said}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Pixels of `img` in `r` (points; the harness renders at 1 pixel per point).
fn region(img: &image::RgbaImage, r: egui::Rect) -> Vec<[f32; 3]> {
    let (x0, y0) = (r.left().max(0.0) as u32, r.top().max(0.0) as u32);
    let (x1, y1) = ((r.right() as u32).min(img.width()), (r.bottom() as u32).min(img.height()));
    let mut out = vec![];
    for y in y0..y1 {
        for x in x0..x1 {
            let p = img.get_pixel(x, y).0;
            out.push([p[0] as f32 / 255.0, p[1] as f32 / 255.0, p[2] as f32 / 255.0]);
        }
    }
    out
}

fn lit_fraction(px: &[[f32; 3]]) -> f64 {
    px.iter().filter(|p| p.iter().any(|&c| c > 0.1)).count() as f64 / px.len().max(1) as f64
}

#[test]
fn the_frame_shows_the_volume_and_the_editor_and_follows_a_tf_edit() {
    let mut h = harness();
    settle(&mut h);
    let img = match h.render() {
        Ok(i) => i,
        Err(e) => {
            // No wgpu adapter at all (not even lavapipe): say so loudly, and fail under CI.
            let ci = std::env::var("CI").is_ok_and(|v| v == "true");
            assert!(!ci, "CI=true: cannot render the viewer headless: {e}");
            eprintln!("SKIPPED the viewer picture test: cannot render headless: {e}");
            return;
        }
    };
    let (view, editor) = h.state().as_ref().unwrap().layout();
    let (view, editor) = (view.expect("image area drawn"), editor.expect("editor drawn"));
    // The volume: the ao-scene fills a good part of the image area (background black).
    let v = region(&img, view);
    let lit = lit_fraction(&v);
    assert!(lit > 0.2, "only {:.1} % of the image area is lit", lit * 100.0);
    // The editor: histogram bars (grey 70) and the opacity curve (white) in its plot.
    let e = region(&img, editor);
    let grey = e.iter().filter(|p| p.iter().all(|&c| (c - 70.0 / 255.0).abs() < 0.02)).count();
    let white = e.iter().filter(|p| p.iter().all(|&c| c > 0.95)).count();
    assert!(grey > 500 && white > 50, "editor: {grey} histogram pixels, {white} curve pixels");
    assert!(h.query_by_label("Transfer function").is_some());
    assert!(h.query_by_label("LAO × diffuse").is_some(), "technique menu");
    // A τ edit through the UI: apply the `auto` preset in place of the ao-scene's own.
    let before_tf = h.state().as_ref().unwrap().state.tf().clone();
    let frames = h.state().as_ref().unwrap().frames_shown();
    h.get_by_label("Apply preset").click();
    settle(&mut h);
    let app = h.state().as_ref().unwrap();
    assert_ne!(app.state.tf(), &before_tf, "the click changed τ");
    assert!(app.frames_shown() > frames, "a new frame was shown");
    let img2 = h.render().unwrap();
    let v2 = region(&img2, view);
    let rmse =
        (v.iter().zip(&v2).map(|(a, b)| (0..3).map(|c| (a[c] - b[c]).powi(2)).sum::<f32>()).sum::<f32>()
            / (3 * v.len()) as f32)
            .sqrt();
    assert!(rmse > 0.02, "the picture did not change with τ (RMSE {rmse})");
    assert!(lit_fraction(&v2) > 0.05, "the volume is still there");
}

#[test]
fn a_drag_orbits_without_restarting_lao_and_a_tf_edit_restarts_it() {
    let mut h = harness();
    settle(&mut h);
    h.get_by_label("LAO").click();
    settle(&mut h);
    let app = h.state().as_ref().unwrap();
    assert_eq!(app.state.technique(), lumivol_core::scene::Technique::Lao);
    let key = app.refine_key().expect("LAO is refining or refined");
    let k = key.params.directions;
    assert_eq!(app.refine_progress(), (k, k));
    let (az, frames) = (app.state.camera().orbit.azimuth, app.frames_shown());
    let c = app.layout().0.unwrap().center();
    // A drag of 50 points to the right on the image: the azimuth turns by −50·0.4 = −20°.
    h.hover_at(c);
    h.step();
    h.drag_at(c);
    h.step();
    for i in 1..=5 {
        h.hover_at(c + egui::vec2(10.0 * i as f32, 0.0));
        h.step();
    }
    h.drop_at(c + egui::vec2(50.0, 0.0));
    settle(&mut h);
    let app = h.state().as_ref().unwrap();
    let turned = app.state.camera().orbit.azimuth - az;
    assert!((turned + 20.0).abs() < 1e-9, "the drag turned the azimuth by {turned}°");
    assert!(app.frames_shown() > frames, "the drag redrew");
    assert_eq!(app.refine_key(), Some(key), "a camera move must not restart LAO");
    assert_eq!(app.refine_progress(), (k, k));
    let (f, p) = (&app.last_frame().unwrap().image, app.state.render_params());
    assert_eq!((f.width, f.height), (p.width, p.height), "at rest the frame has the full resolution");
    // A τ edit restarts it (and it refines to the end again).
    h.get_by_label("Apply preset").click();
    settle(&mut h);
    let app = h.state().as_ref().unwrap();
    assert_ne!(app.refine_key(), Some(key), "a τ edit must restart LAO");
    assert_eq!(app.refine_progress(), (k, k));
}
