//! The left panel: technique, mode (DVR, isosurface with its iso-value, MIP), camera, light,
//! and the parameters of LAO (Hernell et al. 2007), "global + ambient" GLP (Hernell et al.
//! 2008), DAO (Ropinski et al. 2008) and vicinity shading (Stewart 2003, isosurfaces only:
//! choosing it switches to iso mode). Every edit goes through a [`ViewerState`] setter
//! (validated; what it invalidates is the state's business).

use crate::state::ViewerState;
use crate::tf_widget;
use lumivol_core::illum::dao::{DaoParams, Falloff};
use lumivol_core::illum::glp::GlpScattering;
use lumivol_core::illum::vicinity::VicinityParams;
use lumivol_core::illum::Resolution;
use lumivol_core::render::{Light, Mode};
use lumivol_core::scene::Technique;

const RESOLUTIONS: [Resolution; 3] = [Resolution::Full, Resolution::Half, Resolution::Quarter];

/// Draws the panel; returns an error message when an edit was refused.
pub(crate) fn show(
    ui: &mut egui::Ui,
    state: &mut ViewerState,
    light_angles: &mut (f64, f64),
) -> Option<String> {
    let mut msg = None;
    let mut report = |r: lumivol_core::Result<()>| {
        if let Err(e) = r {
            msg = Some(e.to_string());
        }
    };
    egui::ScrollArea::vertical().show(ui, |ui| {
        ui.heading("Technique");
        let mut t = state.technique();
        for opt in Technique::ALL {
            ui.radio_value(&mut t, opt, opt.label());
        }
        state.set_technique(t);

        ui.separator();
        ui.heading("Mode");
        report(mode(ui, state));
        let t = state.technique();

        ui.separator();
        ui.heading("Camera");
        let mut ortho = state.camera().orbit.orthographic;
        ui.horizontal(|ui| {
            ui.radio_value(&mut ortho, false, "perspective");
            ui.radio_value(&mut ortho, true, "orthographic");
        });
        state.set_orthographic(ortho);
        if ui.button("Reset view").clicked() {
            state.reset_view();
        }
        let mut step = state.render_params().step;
        if ui.add(egui::Slider::new(&mut step, 0.1..=4.0).logarithmic(true).text("step (voxels)")).changed() {
            report(state.set_step(step));
        }

        ui.separator();
        ui.heading("Light");
        report(light(ui, state, light_angles));

        if t.uses_lao() {
            ui.separator();
            ui.heading(if t.uses_glp() { "Ambient (LAO)" } else { "Local ambient occlusion" });
            report(lao(ui, state));
        }
        if t.uses_glp() {
            ui.separator();
            ui.heading("Global light (GLP)");
            report(glp(ui, state));
        }
        if t.uses_dao() {
            ui.separator();
            ui.heading("Dynamic ambient occlusion");
            report(dao(ui, state));
        }
        if t.uses_vicinity() {
            ui.separator();
            ui.heading("Vicinity shading");
            report(vicinity(ui, state));
        }
    });
    msg
}

/// Headlight or the gizmo's direction. GLP always takes the gizmo's direction (a light volume
/// that followed the camera would be recomputed on every camera move), so there is no
/// headlight under "global + ambient".
fn light(ui: &mut egui::Ui, state: &mut ViewerState, angles: &mut (f64, f64)) -> lumivol_core::Result<()> {
    let glp = state.technique().uses_glp();
    let mut head = matches!(state.render_params().light, Light::Headlight) && !glp;
    ui.add_enabled(!glp, egui::Checkbox::new(&mut head, "headlight"));
    let (mut az, mut el) = *angles;
    if !head {
        ui.add(egui::Slider::new(&mut az, -180.0..=180.0).text("azimuth °"));
        ui.add(egui::Slider::new(&mut el, -90.0..=90.0).text("elevation °"));
        if let Some((a, e)) = tf_widget::light_gizmo(ui, az, el) {
            (az, el) = (a, e);
        }
    }
    *angles = (az, el);
    let l = if head { Light::Headlight } else { ViewerState::light_from_angles(az, el)? };
    state.set_light(l)
}

/// DVR, isosurface (with the iso-value over the volume's range) or MIP. Vicinity shading is
/// for isosurfaces: leaving iso mode under it switches to Phong (the state's rule).
fn mode(ui: &mut egui::Ui, state: &mut ViewerState) -> lumivol_core::Result<()> {
    let mut m = state.render_params().mode;
    ui.horizontal(|ui| {
        ui.radio_value(&mut m, Mode::Dvr, "DVR");
        ui.radio_value(&mut m, Mode::Iso, "isosurface");
        ui.radio_value(&mut m, Mode::Mip, "MIP");
    });
    state.set_mode(m);
    let range = state.volume().map(|v| v.value_range());
    if let (Mode::Iso, Some(r)) = (m, range) {
        let mut iso = state.render_params().iso;
        if ui.add(egui::Slider::new(&mut iso, r.min..=r.max).text("iso-value")).changed() {
            return state.set_iso(iso);
        }
    }
    Ok(())
}

fn resolution_combo(ui: &mut egui::Ui, id: &str, r: &mut Resolution) {
    egui::ComboBox::new(id, "resolution").selected_text(r.name()).show_ui(ui, |ui| {
        for o in RESOLUTIONS {
            ui.selectable_value(r, o, o.name());
        }
    });
}

fn lao(ui: &mut egui::Ui, state: &mut ViewerState) -> lumivol_core::Result<()> {
    let mut p = *state.lao_params();
    ui.add(egui::Slider::new(&mut p.directions, 1..=256).logarithmic(true).text("K directions"));
    ui.add(egui::Slider::new(&mut p.radius, 2.0..=64.0).text("R_Ω (voxels)"));
    ui.add(egui::Slider::new(&mut p.samples, 2..=64).text("M samples"));
    ui.add(egui::Slider::new(&mut p.bias, 0.0..=1.0).text("bias"));
    resolution_combo(ui, "lao-resolution", &mut p.resolution);
    ui.checkbox(&mut p.emission, "emission");
    if p != *state.lao_params() {
        return state.set_lao_params(p);
    }
    Ok(())
}

/// The GLP light (its direction is the light gizmo's), intensity, segment length `L`, samples
/// `M`, light-grid resolution and first-order scattering (`R_Ω`, `I_bias`, `K`).
fn glp(ui: &mut egui::Ui, state: &mut ViewerState) -> lumivol_core::Result<()> {
    let mut p = state.glp_params().clone();
    if let Some(l) = p.lights.first_mut() {
        ui.add(egui::Slider::new(&mut l.intensity, 0.0..=4.0).text("intensity I₀"));
    }
    if p.lights.len() > 1 {
        ui.weak(format!("{} lights (from the scene); the gizmo moves the first", p.lights.len()));
    }
    let mut ambient = state.glp_ambient();
    ui.checkbox(&mut ambient, "LAO ambient term (off: a constant ambient of 1)");
    state.set_glp_ambient(ambient);
    ui.add(egui::Slider::new(&mut p.segment_length, 1.0..=64.0).logarithmic(true).text("segment L (voxels)"));
    ui.add(egui::Slider::new(&mut p.samples, 1..=64).text("M samples / segment"));
    resolution_combo(ui, "glp-resolution", &mut p.resolution);
    if let Some(d) = p.light_dims {
        ui.weak(format!("light grid {}×{}×{} (from the scene)", d[0], d[1], d[2]));
        if ui.button("use the resolution").clicked() {
            p.light_dims = None;
        }
    }
    let mut on = p.scattering.is_some();
    ui.checkbox(&mut on, "first-order scattering");
    match (on, &mut p.scattering) {
        (true, None) => p.scattering = Some(GlpScattering::default()),
        (false, Some(_)) => p.scattering = None,
        _ => {}
    }
    if let Some(s) = &mut p.scattering {
        ui.add(egui::Slider::new(&mut s.radius, 2.0..=64.0).text("scatter R_Ω (voxels)"));
        ui.add(egui::Slider::new(&mut s.bias, 0.0..=1.0).text("scatter I_bias"));
        ui.add(egui::Slider::new(&mut s.directions, 1..=64).text("scatter K directions"));
    }
    if p != *state.glp_params() {
        return state.set_glp_params(p);
    }
    Ok(())
}

/// DAO's radius `r`, histogram bits `b`, packed bins `j`, code words `m`, fall-off (all
/// preprocessing) and colour bleeding β (per τ, cheap).
fn dao(ui: &mut egui::Ui, state: &mut ViewerState) -> lumivol_core::Result<()> {
    let mut p: DaoParams = *state.dao_params();
    ui.add(egui::Slider::new(&mut p.bleeding, 0.0..=4.0).text("colour bleeding β"));
    ui.weak("preprocessing (once per volume, cached):");
    ui.add(egui::Slider::new(&mut p.radius, 1.0..=64.0).text("radius r (voxels)"));
    ui.add(egui::Slider::new(&mut p.bits, 4..=12).text("histogram bits b"));
    let j_max = p.fine_bins().min(lumivol_core::illum::dao::MAX_PACKED_BINS);
    p.packed_bins = p.packed_bins.min(j_max);
    ui.add(egui::Slider::new(&mut p.packed_bins, 2..=j_max).text("packed bins j"));
    ui.add(egui::Slider::new(&mut p.code_words, 16..=8192).logarithmic(true).text("code words m"));
    p.train_samples = p.train_samples.max(p.code_words);
    egui::ComboBox::new("dao-falloff", "fall-off").selected_text(format!("{:?}", p.falloff)).show_ui(
        ui,
        |ui| {
            for f in [Falloff::Constant, Falloff::Linear, Falloff::InverseSquare] {
                ui.selectable_value(&mut p.falloff, f, format!("{f:?}"));
            }
        },
    );
    if p != *state.dao_params() {
        return state.set_dao_params(p);
    }
    Ok(())
}

/// Vicinity shading's directions `D` (even) and radius `R_v` (once per volume, for every
/// iso-value).
fn vicinity(ui: &mut egui::Ui, state: &mut ViewerState) -> lumivol_core::Result<()> {
    let mut p: VicinityParams = *state.vicinity_params();
    let mut pairs = p.directions / 2;
    ui.add(egui::Slider::new(&mut pairs, 1..=512).logarithmic(true).text("D/2 direction pairs"));
    p.directions = 2 * pairs;
    ui.add(egui::Slider::new(&mut p.radius, 1.0..=128.0).logarithmic(true).text("R_v (voxels)"));
    if p != *state.vicinity_params() {
        return state.set_vicinity_params(p);
    }
    Ok(())
}
