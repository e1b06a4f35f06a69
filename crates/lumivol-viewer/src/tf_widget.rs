//! The transfer-function editor widget over the histogram, and the light gizmo.
//!
//! The plot shows the histogram (linear or log), the opacity curve (white) and the emission
//! curve (orange, 0..[`MAX_EMISSION`]); the bar under it shows τ's colour with its colour
//! points. In the plot: a click on empty space adds a point to the active curve, dragging a
//! point moves it, a right click deletes it. On the bar: a click adds a colour point (with
//! τ's colour there), a click on a marker selects it for the colour picker, dragging moves it,
//! a right click deletes it. The point operations are [`crate::tf_edit`]'s.

use crate::state::ViewerState;
use crate::tf_edit::{self, Curve, MAX_EMISSION};
use egui::{Color32, Pos2, Rect, Sense, Stroke, Vec2};
use lumivol_core::presets::PRESETS;
use lumivol_core::TransferFunction;

/// The editor's own state.
#[derive(Debug, Clone)]
pub struct EditorState {
    /// The curve a click in the plot edits (opacity or emission).
    pub curve: Curve,
    /// The selected point.
    pub selected: Option<(Curve, usize)>,
    dragging: Option<(Curve, usize)>,
    /// Logarithmic histogram.
    pub log: bool,
    preset: String,
    path: String,
    /// Where the plot and colour bar were drawn last (for tests).
    pub rect: Option<Rect>,
}

impl Default for EditorState {
    fn default() -> Self {
        EditorState {
            curve: Curve::Opacity,
            selected: None,
            dragging: None,
            log: true,
            preset: "auto".into(),
            path: "tf.json".into(),
            rect: None,
        }
    }
}

const PICK_PX: f64 = 8.0;

fn rgb(c: [f64; 3]) -> Color32 {
    Color32::from_rgb((c[0] * 255.0) as u8, (c[1] * 255.0) as u8, (c[2] * 255.0) as u8)
}

/// Applies `op` to a copy of τ and sets it; returns the op's value or the error message.
fn apply<T>(
    state: &mut ViewerState,
    op: impl FnOnce(&mut TransferFunction) -> lumivol_core::Result<T>,
) -> Result<T, String> {
    let mut tf = state.tf().clone();
    let v = op(&mut tf).map_err(|e| e.to_string())?;
    state.set_tf(tf).map_err(|e| e.to_string())?;
    Ok(v)
}

/// Shows the editor; returns a message for the status line (errors, files written).
pub fn show(ui: &mut egui::Ui, state: &mut ViewerState, ed: &mut EditorState) -> Option<String> {
    let mut msg = None;
    ui.horizontal(|ui| {
        ui.strong("Transfer function");
        ui.radio_value(&mut ed.curve, Curve::Opacity, "opacity");
        ui.radio_value(&mut ed.curve, Curve::Emission, "emission");
        ui.checkbox(&mut ed.log, "log histogram");
        ui.separator();
        egui::ComboBox::from_label("preset").selected_text(ed.preset.clone()).show_ui(ui, |ui| {
            for (name, what) in PRESETS {
                ui.selectable_value(&mut ed.preset, name.to_string(), name).on_hover_text(what);
            }
        });
        if ui.button("Apply preset").clicked() {
            let hist = state.histogram().cloned().unwrap_or(lumivol_core::Histogram {
                range: lumivol_core::Range { min: 0.0, max: 1.0 },
                counts: vec![],
            });
            if let Some(tf) = lumivol_core::presets::preset(&ed.preset, &hist) {
                ed.selected = None;
                msg = state.set_tf(tf).err().map(|e| e.to_string());
            }
        }
        ui.separator();
        let l = ui.label("τ file:");
        ui.add(egui::TextEdit::singleline(&mut ed.path).desired_width(110.0)).labelled_by(l.id);
        if ui.button("Load τ").on_hover_text("our JSON or a ParaView preset").clicked() {
            msg = Some(match std::fs::read_to_string(&ed.path) {
                Ok(text) => match TransferFunction::from_any_json(&text).and_then(|tf| state.set_tf(tf)) {
                    Ok(()) => {
                        ed.selected = None;
                        format!("loaded {}", ed.path)
                    }
                    Err(e) => format!("{}: {e}", ed.path),
                },
                Err(e) => format!("{}: {e}", ed.path),
            });
        }
        if ui.button("Save τ").clicked() {
            msg = Some(write(&ed.path, &state.tf().to_json_string()));
        }
        if ui.button("Save ParaView").clicked() {
            msg = Some(write(&ed.path, &tf_edit::to_paraview_json(state.tf())));
        }
    });
    if let Some(m) = plot(ui, state, ed) {
        msg = Some(m);
    }
    if let Some(m) = selected_row(ui, state, ed) {
        msg = Some(m);
    }
    msg
}

fn write(path: &str, text: &str) -> String {
    match std::fs::write(path, text) {
        Ok(()) => format!("wrote {path}"),
        Err(e) => format!("{path}: {e}"),
    }
}

/// The value range the editor spans.
fn range(state: &ViewerState) -> (f64, f64) {
    match state.histogram() {
        Some(h) if h.range.max > h.range.min => (h.range.min, h.range.max),
        _ => (0.0, 1.0),
    }
}

fn plot(ui: &mut egui::Ui, state: &mut ViewerState, ed: &mut EditorState) -> Option<String> {
    let width = ui.available_width().max(100.0);
    let (plot_rect, resp) = ui.allocate_exact_size(Vec2::new(width, 130.0), Sense::click_and_drag());
    let (bar_rect, bar) = ui.allocate_exact_size(Vec2::new(width, 22.0), Sense::click_and_drag());
    ed.rect = Some(plot_rect.union(bar_rect));
    let (lo, hi) = range(state);
    let to_px = move |r: Rect, x: f64, y: f64| {
        (r.left() as f64 + (x - lo) / (hi - lo) * r.width() as f64, r.bottom() as f64 - y * r.height() as f64)
    };
    let from_px = move |r: Rect, p: Pos2| {
        (
            lo + (p.x - r.left()) as f64 / r.width() as f64 * (hi - lo),
            (r.bottom() - p.y) as f64 / r.height() as f64,
        )
    };
    let scale = |c: Curve| if c == Curve::Emission { 1.0 / MAX_EMISSION } else { 1.0 };
    let painter = ui.painter();
    painter.rect_filled(plot_rect, 2.0, Color32::from_gray(24));
    // Step 1: the histogram.
    if let Some(h) = state.histogram() {
        let bars = tf_edit::histogram_heights(h, ed.log);
        let bw = plot_rect.width() / bars.len().max(1) as f32;
        for (i, &b) in bars.iter().enumerate() {
            let x0 = plot_rect.left() + i as f32 * bw;
            let r = Rect::from_min_max(
                Pos2::new(x0, plot_rect.bottom() - b * plot_rect.height()),
                Pos2::new(x0 + bw, plot_rect.bottom()),
            );
            painter.rect_filled(r, 0.0, Color32::from_gray(70));
        }
    }
    // Step 2: the opacity and emission curves with their points.
    let tf = state.tf().clone();
    for (curve, color) in
        [(Curve::Opacity, Color32::WHITE), (Curve::Emission, Color32::from_rgb(255, 150, 40))]
    {
        let pts: Vec<Pos2> = (0..tf_edit::len(&tf, curve))
            .filter_map(|i| tf_edit::point(&tf, curve, i))
            .map(|(x, y)| {
                let (px, py) = to_px(plot_rect, x, y * scale(curve));
                Pos2::new(px as f32, py as f32)
            })
            .collect();
        if pts.len() > 1 {
            painter.line(pts.clone(), Stroke::new(1.5, color));
        }
        for (i, p) in pts.iter().enumerate() {
            let sel = ed.selected == Some((curve, i));
            painter.circle_filled(*p, if sel { 5.0 } else { 3.5 }, if sel { Color32::YELLOW } else { color });
        }
    }
    // Step 3: the colour bar and its markers.
    let n = (bar_rect.width() as usize).clamp(2, 512);
    for i in 0..n {
        let x = lo + (i as f64 + 0.5) / n as f64 * (hi - lo);
        let x0 = bar_rect.left() + i as f32 * bar_rect.width() / n as f32;
        let r = Rect::from_min_max(
            Pos2::new(x0, bar_rect.top()),
            Pos2::new(x0 + bar_rect.width() / n as f32 + 1.0, bar_rect.bottom()),
        );
        painter.rect_filled(r, 0.0, rgb(tf.color_at(x)));
    }
    for (i, p) in tf.color.iter().enumerate() {
        let (px, _) = to_px(bar_rect, p[0], 0.0);
        let sel = ed.selected == Some((Curve::Color, i));
        painter.rect_stroke(
            Rect::from_center_size(
                Pos2::new(px as f32, bar_rect.center().y),
                Vec2::new(6.0, bar_rect.height()),
            ),
            1.0,
            Stroke::new(if sel { 2.5 } else { 1.5 }, if sel { Color32::YELLOW } else { Color32::BLACK }),
            egui::StrokeKind::Middle,
        );
    }
    // Step 4: interaction with the plot (the active curve) and the bar (colour points).
    let mut msg = None;
    for (r, rect, curve) in [(&resp, plot_rect, ed.curve), (&bar, bar_rect, Curve::Color)] {
        let Some(pos) = r.interact_pointer_pos() else { continue };
        let (x, y) = from_px(rect, pos);
        let y = y / scale(curve);
        let px = |x: f64, y: f64| to_px(rect, x, y * scale(curve));
        let hit = tf_edit::nearest(state.tf(), curve, (x, y), PICK_PX, px);
        if r.drag_started() {
            ed.dragging = match hit {
                Some(i) => Some((curve, i)),
                None => apply(state, |tf| tf_edit::add_point(tf, curve, x, y, None)).ok().map(|i| (curve, i)),
            };
            ed.selected = ed.dragging;
        } else if r.dragged() {
            if let Some((c, i)) = ed.dragging.filter(|d| d.0 == curve) {
                match apply(state, |tf| tf_edit::move_point(tf, c, i, x.clamp(lo, hi), y)) {
                    Ok(j) => {
                        ed.dragging = Some((c, j));
                        ed.selected = ed.dragging;
                    }
                    Err(e) => msg = Some(e),
                }
            }
        } else if r.secondary_clicked() {
            if let Some(i) = hit {
                msg = apply(state, |tf| tf_edit::delete_point(tf, curve, i)).err();
                ed.selected = None;
            }
        } else if r.clicked() {
            ed.selected = match hit {
                Some(i) => Some((curve, i)),
                None => apply(state, |tf| tf_edit::add_point(tf, curve, x, y, None)).ok().map(|i| (curve, i)),
            };
        }
        if r.drag_stopped() {
            ed.dragging = None;
        }
    }
    msg
}

/// The selected point's values: x, α or c_E, or the colour picker.
fn selected_row(ui: &mut egui::Ui, state: &mut ViewerState, ed: &mut EditorState) -> Option<String> {
    let (curve, i) = ed.selected?;
    let tf = state.tf().clone();
    let (mut x, mut y) = tf_edit::point(&tf, curve, i)?;
    let mut msg = None;
    ui.horizontal(|ui| {
        ui.label(format!("{curve:?} point {i}: x"));
        let mut changed =
            ui.add(egui::DragValue::new(&mut x).speed((range(state).1 - range(state).0) / 500.0)).changed();
        match curve {
            Curve::Color => {
                let c = tf.color[i];
                let mut c3 = [c[1] as f32, c[2] as f32, c[3] as f32];
                if ui.color_edit_button_rgb(&mut c3).changed() {
                    msg = apply(state, |tf| tf_edit::set_color(tf, i, c3.map(f64::from))).err();
                }
            }
            Curve::Opacity => {
                ui.label("α");
                changed |= ui.add(egui::DragValue::new(&mut y).speed(0.005).range(0.0..=1.0)).changed();
            }
            Curve::Emission => {
                ui.label("c_E");
                changed |=
                    ui.add(egui::DragValue::new(&mut y).speed(0.01).range(0.0..=MAX_EMISSION)).changed();
            }
        }
        if changed {
            match apply(state, |tf| tf_edit::move_point(tf, curve, i, x, y)) {
                Ok(j) => ed.selected = Some((curve, j)),
                Err(e) => msg = Some(e),
            }
        }
        if ui.button("Delete").clicked() {
            msg = apply(state, |tf| tf_edit::delete_point(tf, curve, i)).err();
            ed.selected = None;
        }
    });
    msg
}

/// A small sphere showing the light direction seen from the default camera (azimuth 0):
/// drag on it to move the light. Returns the new (azimuth, elevation) in degrees if dragged.
pub fn light_gizmo(ui: &mut egui::Ui, az: f64, el: f64) -> Option<(f64, f64)> {
    let (rect, resp) = ui.allocate_exact_size(Vec2::splat(90.0), Sense::drag());
    let c = rect.center();
    let r = rect.width() * 0.45;
    let p = ui.painter();
    p.circle_stroke(c, r, Stroke::new(1.0, Color32::GRAY));
    // Orthographic view from the front (−y toward the viewer, +z up): x right, z up.
    let (a, e) = (az.to_radians(), el.to_radians());
    let d = [a.sin() * e.cos(), -a.cos() * e.cos(), e.sin()];
    let dot = Pos2::new(c.x + d[0] as f32 * r, c.y - d[2] as f32 * r);
    let front = d[1] <= 0.0;
    p.line_segment([c, dot], Stroke::new(1.0, Color32::YELLOW));
    p.circle_filled(dot, 5.0, if front { Color32::YELLOW } else { Color32::from_rgb(120, 110, 40) });
    let pos = resp.interact_pointer_pos().filter(|_| resp.dragged())?;
    let (x, z) = (((pos.x - c.x) / r).clamp(-1.0, 1.0) as f64, ((c.y - pos.y) / r).clamp(-1.0, 1.0) as f64);
    let el = z.asin().to_degrees();
    let horiz = (1.0 - z * z).max(0.0).sqrt();
    let az = if horiz < 1e-9 { az } else { (x / horiz).clamp(-1.0, 1.0).asin().to_degrees() };
    Some((az, el))
}
