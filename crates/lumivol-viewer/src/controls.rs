//! The left panel: technique, mode (DVR, isosurface with its iso-value, MIP), camera, light,
//! and the parameters of LAO (Hernell et al. 2007), "global + ambient" GLP (Hernell et al.
//! 2008), DAO (Ropinski et al. 2008) and vicinity shading (Stewart 2003, isosurfaces only:
//! choosing it switches to iso mode), and the multiresolution volume (Ljung et al.: the budget,
//! the block size, the interblock sampling, adaptive steps, the overlay colouring blocks by
//! level). Every edit goes through a [`ViewerState`] setter (validated; what it invalidates is
//! the state's business).

use crate::state::ViewerState;
use crate::tf_widget;
use lumivol_core::illum::dao::{DaoParams, Falloff};
use lumivol_core::illum::glp::GlpScattering;
use lumivol_core::illum::vicinity::VicinityParams;
use lumivol_core::illum::Resolution;
use lumivol_core::multires::{BlockSize, Interblock, LodBudget, LodIllum, LodParams, LEVEL_COLORS};
use lumivol_core::render::{Light, Mode};
use lumivol_core::scene::Technique;

const RESOLUTIONS: [Resolution; 3] = [Resolution::Full, Resolution::Half, Resolution::Quarter];

/// The data-reduction ratios the budget slider spans (logarithmic).
const RATIOS: std::ops::RangeInclusive<f64> = 1.0..=64.0;

/// What the render thread says of the multiresolution volume, for the panel.
pub(crate) struct LodStatus<'a> {
    /// The preparation under way (the blocked volume's build): stage and fraction done.
    pub preparing: Option<(String, f64)>,
    /// The level of detail of the last frame and its selection.
    pub report: Option<&'a (LodParams, lumivol_engine::LodReport)>,
}

/// Draws the panel; returns an error message when an edit was refused.
pub(crate) fn show(
    ui: &mut egui::Ui,
    state: &mut ViewerState,
    light_angles: &mut (f64, f64),
    lod: &LodStatus,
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

        ui.separator();
        ui.heading("Clipping");
        report(crate::clip_panel::show(ui, state));

        ui.separator();
        ui.heading("Multiresolution");
        report(multires(ui, state, lod));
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

/// DVR, isosurface (with the iso-value over the volume's range), MIP, MinIP or average. Vicinity shading is
/// for isosurfaces: leaving iso mode under it switches to Phong (the state's rule).
fn mode(ui: &mut egui::Ui, state: &mut ViewerState) -> lumivol_core::Result<()> {
    let mut m = state.render_params().mode;
    ui.horizontal(|ui| {
        ui.radio_value(&mut m, Mode::Dvr, "DVR");
        ui.radio_value(&mut m, Mode::Iso, "isosurface");
        ui.radio_value(&mut m, Mode::Mip, "MIP");
        ui.radio_value(&mut m, Mode::MinIp, "MinIP");
        ui.radio_value(&mut m, Mode::Average, "average");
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

/// The level of detail (Ljung et al.): on or off (the parameters kept while off), the budget
/// as a data-reduction ratio (1:1 … 64:1, logarithmic), a size in MiB or unlimited, the block
/// size (a new size builds its blocked volume once, on the render thread), interblock blend
/// or padded, adaptive steps, the overlay with its palette, and the last frame's selection.
fn multires(ui: &mut egui::Ui, state: &mut ViewerState, status: &LodStatus) -> lumivol_core::Result<()> {
    let kept_id = ui.scope_id().with("lumivol-lod-kept");
    let kept: LodParams =
        ui.data(|d| d.get_temp(kept_id)).unwrap_or_else(|| LodParams::with_budget(LodBudget::Ratio(8.0)));
    let mut on = state.lod().is_some();
    ui.checkbox(&mut on, "render from the multiresolution volume");
    let Some(mut p) = on.then(|| state.lod().copied().unwrap_or(kept)) else {
        return state.set_lod(None);
    };
    // The budget: a ratio, a size or unlimited.
    let full_mib = state.volume().map_or(64.0, |v| {
        let b = p.block.voxels();
        let blocks: usize = v.dims().iter().map(|n| n.div_ceil(b)).product();
        (blocks * b.pow(3) * 4) as f64 / 1048576.0
    });
    let (mut ratio, mut mib) = match p.budget {
        LodBudget::Ratio(r) => (r, full_mib / r),
        LodBudget::Bytes(n) => (full_mib * 1048576.0 / n.max(1) as f64, n as f64 / 1048576.0),
        LodBudget::Unlimited => (1.0, full_mib),
    };
    let old = match p.budget {
        LodBudget::Ratio(_) => 0,
        LodBudget::Bytes(_) => 1,
        LodBudget::Unlimited => 2,
    };
    let mut kind = old;
    ui.horizontal(|ui| {
        ui.label("budget");
        ui.radio_value(&mut kind, 0, "ratio");
        ui.radio_value(&mut kind, 1, "MiB");
        ui.radio_value(&mut kind, 2, "unlimited");
    });
    // The budget changes only when the user changes it (a scene's budget outside the
    // sliders' ranges stays as it is).
    let lo = (full_mib / RATIOS.end()).max(0.01);
    let mib_range = lo..=full_mib.max(lo);
    let changed = match kind {
        0 => {
            let s = egui::Slider::new(&mut ratio, RATIOS).logarithmic(true).text(": 1 reduction");
            ui.add(s).changed()
        }
        1 => ui.add(egui::Slider::new(&mut mib, mib_range.clone()).logarithmic(true).text("MiB")).changed(),
        _ => false,
    };
    if changed || kind != old {
        p.budget = match kind {
            0 => LodBudget::Ratio(ratio.clamp(*RATIOS.start(), *RATIOS.end())),
            1 => LodBudget::Bytes(
                ((mib.clamp(*mib_range.start(), *mib_range.end()) * 1048576.0) as u64).max(1),
            ),
            _ => LodBudget::Unlimited,
        };
    }
    egui::ComboBox::new("lod-block", "block size").selected_text(format!("{}³", p.block.voxels())).show_ui(
        ui,
        |ui| {
            for b in [BlockSize::B8, BlockSize::B16, BlockSize::B32] {
                ui.selectable_value(&mut p.block, b, format!("{}³", b.voxels()));
            }
        },
    );
    ui.horizontal(|ui| {
        ui.label("between blocks");
        ui.radio_value(&mut p.interblock, Interblock::Blend, "blend");
        ui.radio_value(&mut p.interblock, Interblock::Padded, "padded");
        ui.radio_value(&mut p.interblock, Interblock::Baked, "baked");
    });
    ui.checkbox(&mut p.adaptive, "adaptive steps (longer in coarser blocks)");
    ui.horizontal(|ui| {
        ui.label("LAO computed");
        ui.radio_value(&mut p.illumination, LodIllum::Full, "at full resolution");
        ui.radio_value(&mut p.illumination, LodIllum::Blocks, "on the blocks");
    });
    ui.checkbox(&mut p.overlay, "colour blocks by level");
    if p.overlay {
        ui.horizontal_wrapped(|ui| {
            for (l, c) in LEVEL_COLORS.iter().enumerate().take(p.block.levels()) {
                let c = egui::Rgba::from_rgb(c[0], c[1], c[2]);
                ui.colored_label(egui::Color32::from(c), format!("■ {}³", p.block.voxels() >> l));
            }
        });
    }
    if let Some((stage, done)) = &status.preparing {
        ui.horizontal(|ui| {
            ui.spinner();
            ui.label(format!("{stage} {:.0} %", done * 100.0));
        });
    } else if let Some((at, r)) = status.report {
        ui.weak(r.line(at.block.voxels()));
    }
    ui.data_mut(|d| d.insert_temp(kept_id, p));
    state.set_lod(Some(p))
}
