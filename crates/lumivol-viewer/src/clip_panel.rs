//! The left panel's clipping control (issue #20): one clipping plane set by sliders (its
//! normal's azimuth and elevation, its offset from the volume's centre along the normal, in
//! world millimetres), not a 3D gizmo. The plane keeps `n·x ≤ d`; "flip" keeps the other side.
//! The panel holds no state of its own: it reads the plane from the state's render parameters
//! and writes it back through [`ViewerState::set_clip`] (a crop box from a scene file is kept
//! and shown as such; a scene's extra planes are kept, the sliders edit the first). A
//! multiresolution frame refuses a clip (the engine says so in the status line).

use crate::state::ViewerState;
use glam::DVec3;
use lumivol_core::clip::Clip;

/// The unit normal of azimuth `az` and elevation `el` (degrees): +x at (0, 0), +z at el = 90.
fn normal(az: f64, el: f64) -> DVec3 {
    let (a, e) = (az.to_radians(), el.to_radians());
    DVec3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin())
}

/// Draws the control; an error when the core refuses the plane.
pub(crate) fn show(ui: &mut egui::Ui, state: &mut ViewerState) -> lumivol_core::Result<()> {
    let Some((center, radius)) = state.context().map(|c| {
        let (lo, hi) = c.volume().world_bounds();
        (c.volume().world_center(), 0.5 * (hi - lo).length())
    }) else {
        ui.label("(no volume)");
        return Ok(());
    };
    let clip = state.render_params().clip;
    let mut planes = clip.planes().to_vec();
    let mut on = !planes.is_empty();
    ui.checkbox(&mut on, "clip plane (lighting sees the cut)");
    if !on {
        if !planes.is_empty() {
            state.set_clip(Clip::new(&[], clip.crop())?);
        }
        return crop_line(ui, state, &clip);
    }
    // The first plane as angles and an offset from the centre (a new one: +x through it).
    let p = planes.first().copied().unwrap_or([1.0, 0.0, 0.0, center.x]);
    let n = DVec3::new(p[0], p[1], p[2]);
    let len = n.length().max(1e-12);
    let u = n / len;
    let mut az = u.y.atan2(u.x).to_degrees();
    let mut el = u.z.clamp(-1.0, 1.0).asin().to_degrees();
    let mut offset = p[3] / len - u.dot(center);
    // Written back only on an edit: the angles' round trip would move the plane by a rounding
    // error every frame, and every pass would run again.
    let mut edited = ui.add(egui::Slider::new(&mut az, -180.0..=180.0).text("normal azimuth °")).changed();
    edited |= ui.add(egui::Slider::new(&mut el, -90.0..=90.0).text("normal elevation °")).changed();
    edited |= ui.add(egui::Slider::new(&mut offset, -radius..=radius).text("offset (mm)")).changed();
    let flip = ui.button("flip the kept side").clicked();
    if edited || flip || planes.is_empty() {
        let (n, offset) = if flip { (-normal(az, el), -offset) } else { (normal(az, el), offset) };
        let plane = [n.x, n.y, n.z, offset + n.dot(center)];
        if planes.is_empty() {
            planes.push(plane);
        } else {
            planes[0] = plane;
        }
        state.set_clip(Clip::new(&planes, clip.crop())?);
    }
    crop_line(ui, state, &clip)
}

/// A crop box from a scene: shown, with a button that drops it.
fn crop_line(ui: &mut egui::Ui, state: &mut ViewerState, clip: &Clip) -> lumivol_core::Result<()> {
    if let Some(c) = clip.crop() {
        ui.horizontal(|ui| -> lumivol_core::Result<()> {
            ui.label(format!("crop box {:.0?}", c));
            if ui.button("drop").clicked() {
                state.set_clip(Clip::new(state.render_params().clip.planes(), None)?);
            }
            Ok(())
        })
        .inner?;
    }
    Ok(())
}
