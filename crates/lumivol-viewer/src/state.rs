//! The viewer's state, without any window: the volume (its engine context), τ, the camera, the
//! render parameters, the technique and its parameters, and what each change invalidates.
//!
//! Every setter records what it touched in [`Changes`] (taken once per frame by the app with
//! [`ViewerState::take_changes`]). Each illumination volume is identified by the engine's
//! key ([`lumivol_engine::View::key`], the one a `lumivol_engine::Session` uses): the
//! volume's context, τ's version (the hash of its JSON, so an edit undone is the old version),
//! the lights and the pass's parameters, each only where the technique's paper says the result
//! depends on it (`lumivol_core::illum::{lao, glp, dao, vicinity}::DEPENDS`). A computation
//! restarts exactly when its key changes:
//! - [`LaoKey`] (Hernell et al. 2007): volume, τ, LAO parameters. A camera move, a step or
//!   light change, or a technique switch keeps it; a τ edit does not.
//! - [`GlpKey`] (Hernell et al. 2008's light volume): volume, τ, the lights and the GLP
//!   parameters. A light move changes it and not the [`LaoKey`] of the ambient term; a camera
//!   move changes neither. The GLP light is the light gizmo's direction
//!   ([`ViewerState::set_light`] with a directional light moves it).
//! - [`DaoKey`] (Ropinski et al. 2008's preprocessing: histograms, packing, code book): the
//!   volume and the preprocessing parameters only, so a τ edit keeps it; [`DaoTfKey`] (the
//!   cheap per-τ modulation) adds τ and the bleeding β.
//! - [`VicinityKey`] (Stewart 2003): the volume and the vicinity parameters, for every
//!   iso-value at once (moving the iso-value keeps it).
//!
//! Which keys a state has is the engine's `View::passes`: none in MIP mode, LAO for the LAO
//! techniques and as GLP's ambient term (unless [`ViewerState::glp_ambient`] is off), vicinity
//! in iso mode (vicinity shading is for isosurfaces, so choosing it switches to iso mode).

use glam::DVec3;
use lumivol_core::illum::dao::DaoParams;
use lumivol_core::illum::glp::{GlpParams, LightSource};
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::vicinity::VicinityParams;
use lumivol_core::multires::LodParams;
use lumivol_core::render::{Light, Mode, RenderParams};
use lumivol_core::scene::{Scene, SceneInput, Technique, ViewCamera, SCENE_VERSION};
use lumivol_core::{CoreError, Histogram, Result, TransferFunction, Volume};
use lumivol_engine::VolumeContext;
use std::sync::Arc;

mod keys;
pub use keys::{DaoKey, DaoTfKey, GlpKey, LaoKey, VicinityKey};

/// Histogram bins of the transfer-function editor.
pub const HISTOGRAM_BINS: usize = 256;
/// Elevation is kept within ±this many degrees, so the orbit never flips over a pole.
pub const MAX_ELEVATION: f64 = 89.0;
/// Zoom limits.
pub const ZOOM_RANGE: (f64, f64) = (0.05, 50.0);

/// What changed since the app last looked.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Changes {
    /// A new volume: new renderers, a new histogram.
    pub volume: bool,
    /// τ changed: the renderers' lookup tables.
    pub tf: bool,
    /// Something the next frame shows changed (camera, params, technique, τ…).
    pub frame: bool,
}

impl Changes {
    fn merge(&mut self, o: Changes) {
        self.volume |= o.volume;
        self.tf |= o.tf;
        self.frame |= o.frame;
    }
}

/// The viewer's state (see the module documentation).
#[derive(Debug, Clone)]
pub struct ViewerState {
    input: Option<SceneInput>,
    ctx: Option<Arc<VolumeContext>>,
    histogram: Option<Histogram>,
    tf: TransferFunction,
    /// The camera (orbit, zoom, pan).
    camera: ViewCamera,
    render: RenderParams,
    technique: Technique,
    lao: LaoParams,
    glp: GlpParams,
    dao: DaoParams,
    vicinity: VicinityParams,
    glp_ambient: bool,
    /// Render from the multiresolution volume at this level of detail (`None`: full
    /// resolution).
    lod: Option<LodParams>,
    changes: Changes,
}

impl Default for ViewerState {
    fn default() -> Self {
        ViewerState::new()
    }
}

impl ViewerState {
    /// No volume yet; Phong, default camera, 800×600, the default LAO parameters.
    pub fn new() -> ViewerState {
        ViewerState {
            input: None,
            ctx: None,
            histogram: None,
            tf: TransferFunction {
                name: "none".into(),
                space: Default::default(),
                color: vec![],
                opacity: vec![[0.0, 0.0]],
                emission: vec![],
            },
            camera: ViewCamera::default(),
            render: RenderParams { width: 800, height: 600, ..RenderParams::default() },
            technique: Technique::Phong,
            lao: LaoParams::default(),
            glp: GlpParams::default(),
            dao: DaoParams::default(),
            vicinity: VicinityParams::default(),
            glp_ambient: true,
            lod: None,
            changes: Changes::default(),
        }
    }

    fn touch(&mut self, c: Changes) {
        self.changes.merge(c);
    }

    const FRAME: Changes = Changes { volume: false, tf: false, frame: true };

    /// Takes the changes recorded since the last call.
    pub fn take_changes(&mut self) -> Changes {
        std::mem::take(&mut self.changes)
    }

    /// Shows a new volume from `input` with `tf` (resolved to data values over the volume's
    /// range: the editor works in data units), and the camera reset. The volume gets its engine
    /// context ([`VolumeContext`]: its brick grid, τ tables and, on the GPU, the volume
    /// uploaded once, shared by the render thread and every illumination pass; the device of
    /// the last volume serves it).
    pub fn set_volume(&mut self, volume: Arc<Volume>, input: SceneInput, tf: TransferFunction) -> Result<()> {
        let tf = tf.resolved(volume.value_range()).validated()?;
        self.histogram = Some(volume.histogram(HISTOGRAM_BINS));
        // The device the last volume used, if any, serves the next one (as in a session).
        let gpu = self.ctx.as_ref().and_then(|c| c.opened_gpu());
        self.ctx = Some(VolumeContext::with_gpu(volume, gpu));
        self.input = Some(input);
        self.tf = tf;
        let ortho = self.camera.orbit.orthographic;
        self.camera = ViewCamera::default();
        self.camera.orbit.orthographic = ortho;
        self.touch(Changes { volume: true, tf: true, frame: true });
        Ok(())
    }

    /// The volume, once one is loaded.
    pub fn volume(&self) -> Option<&Arc<Volume>> {
        self.ctx.as_ref().map(|c| c.volume())
    }

    /// The volume's engine context, once a volume is loaded.
    pub fn context(&self) -> Option<&Arc<VolumeContext>> {
        self.ctx.as_ref()
    }

    /// Where the volume came from.
    pub fn input(&self) -> Option<&SceneInput> {
        self.input.as_ref()
    }

    /// The volume's histogram ([`HISTOGRAM_BINS`] bins over its value range).
    pub fn histogram(&self) -> Option<&Histogram> {
        self.histogram.as_ref()
    }

    /// τ, in data values.
    pub fn tf(&self) -> &TransferFunction {
        &self.tf
    }

    /// Replaces τ (validated; normalised points are resolved over the volume's range).
    pub fn set_tf(&mut self, tf: TransferFunction) -> Result<()> {
        let tf = match self.volume() {
            Some(v) => tf.resolved(v.value_range()),
            None => tf,
        }
        .validated()?;
        if tf != self.tf {
            self.tf = tf;
            self.touch(Changes { tf: true, frame: true, ..Changes::default() });
        }
        Ok(())
    }

    /// Edits τ in place with `edit`; the result is validated, and refused (τ unchanged) if bad.
    pub fn edit_tf(&mut self, edit: impl FnOnce(&mut TransferFunction)) -> Result<()> {
        let mut tf = self.tf.clone();
        edit(&mut tf);
        self.set_tf(tf)
    }

    /// The camera.
    pub fn camera(&self) -> &ViewCamera {
        &self.camera
    }

    /// Replaces the camera (validated).
    pub fn set_camera(&mut self, camera: ViewCamera) -> Result<()> {
        camera.validate()?;
        if camera != self.camera {
            self.camera = camera;
            self.touch(Self::FRAME);
        }
        Ok(())
    }

    /// Orbits by `d_az`, `d_el` degrees (the elevation kept within ±[`MAX_ELEVATION`], the
    /// azimuth wrapped to −180..180).
    pub fn orbit(&mut self, d_az: f64, d_el: f64) {
        if !(d_az.is_finite() && d_el.is_finite()) || (d_az == 0.0 && d_el == 0.0) {
            return;
        }
        let o = &mut self.camera.orbit;
        o.azimuth = (o.azimuth + d_az + 180.0).rem_euclid(360.0) - 180.0;
        o.elevation = (o.elevation + d_el).clamp(-MAX_ELEVATION, MAX_ELEVATION);
        self.touch(Self::FRAME);
    }

    /// Multiplies the zoom by `factor` (kept within [`ZOOM_RANGE`]).
    pub fn zoom_by(&mut self, factor: f64) {
        if !(factor.is_finite() && factor > 0.0) || factor == 1.0 {
            return;
        }
        self.camera.zoom = (self.camera.zoom * factor).clamp(ZOOM_RANGE.0, ZOOM_RANGE.1);
        self.touch(Self::FRAME);
    }

    /// Pans by `dx`, `dy` in units of the bounding radius (right and up in the view).
    pub fn pan_by(&mut self, dx: f64, dy: f64) {
        if !(dx.is_finite() && dy.is_finite()) || (dx == 0.0 && dy == 0.0) {
            return;
        }
        self.camera.pan[0] += dx;
        self.camera.pan[1] += dy;
        self.touch(Self::FRAME);
    }

    /// The default view (azimuth 30°, elevation 20°, zoom 1, no pan), keeping the projection.
    pub fn reset_view(&mut self) {
        let ortho = self.camera.orbit.orthographic;
        let fov = self.camera.orbit.fov_y_deg;
        let mut c = ViewCamera::default();
        c.orbit.orthographic = ortho;
        c.orbit.fov_y_deg = fov;
        if c != self.camera {
            self.camera = c;
            self.touch(Self::FRAME);
        }
    }

    /// Orthographic (true) or perspective projection.
    pub fn set_orthographic(&mut self, ortho: bool) {
        if self.camera.orbit.orthographic != ortho {
            self.camera.orbit.orthographic = ortho;
            self.touch(Self::FRAME);
        }
    }

    /// The render parameters the next frame uses (the shading is the technique's).
    pub fn render_params(&self) -> RenderParams {
        RenderParams { shading: self.technique.shading(), ..self.render }
    }

    /// Sets the image size (the view's size in pixels).
    pub fn set_size(&mut self, width: usize, height: usize) -> Result<()> {
        let p = RenderParams { width, height, ..self.render };
        p.validate()?;
        if p != self.render {
            self.render = p;
            self.touch(Self::FRAME);
        }
        Ok(())
    }

    /// Sets the step along the ray in voxels (0.01..64); the LAO volume is kept.
    pub fn set_step(&mut self, step: f64) -> Result<()> {
        let p = RenderParams { step, ..self.render };
        p.validate()?;
        if p != self.render {
            self.render = p;
            self.touch(Self::FRAME);
        }
        Ok(())
    }

    /// Sets the light: a headlight, or a direction toward the light (world). A direction also
    /// moves the first GLP light there (a new [`GlpKey`]); the LAO volume is kept (it does not
    /// depend on the light), and a headlight leaves the GLP light where it was (a light volume
    /// that followed the camera would be computed again on every camera move).
    pub fn set_light(&mut self, light: Light) -> Result<()> {
        let p = RenderParams { light, ..self.render };
        p.validate()?;
        if let Light::Directional { direction } = light {
            let mut glp = self.glp.clone();
            if let Some(l) = glp.lights.first_mut() {
                l.source = LightSource::Directional { toward: direction.to_array() };
            }
            self.set_glp_params(glp)?;
        }
        if p != self.render {
            self.render = p;
            self.touch(Self::FRAME);
        }
        Ok(())
    }

    /// Sets the clipping planes and crop box (world coordinates, `lumivol_core::clip`): the
    /// frame changes, and every illumination pass the technique samples runs again (its key
    /// holds the clip); going back to an earlier clip finds its volumes kept.
    pub fn set_clip(&mut self, clip: lumivol_core::clip::Clip) {
        if clip != self.render.clip {
            self.render.clip = clip;
            self.touch(Self::FRAME);
        }
    }

    /// Replaces every render parameter but the size (from a scene); outside iso mode a
    /// vicinity technique becomes Phong (as [`ViewerState::set_mode`]).
    pub fn set_render_params(&mut self, params: RenderParams) -> Result<()> {
        let p = RenderParams { width: self.render.width, height: self.render.height, ..params };
        p.validate()?;
        if p != self.render {
            self.render = p;
            self.touch(Self::FRAME);
        }
        if p.mode != Mode::Iso && self.technique.uses_vicinity() {
            self.technique = Technique::Phong;
        }
        Ok(())
    }

    /// The technique.
    pub fn technique(&self) -> Technique {
        self.technique
    }

    /// Switches the technique; the illumination volumes are kept for switching back. Vicinity
    /// shading shades isosurfaces only (Stewart 2003), so choosing it switches to iso mode.
    pub fn set_technique(&mut self, t: Technique) {
        if t != self.technique {
            self.technique = t;
            self.touch(Self::FRAME);
        }
        if t.uses_vicinity() {
            self.set_mode(Mode::Iso);
        }
    }

    /// Sets the mode: DVR, isosurface or MIP. Entering iso mode with an iso-value outside the
    /// volume's range puts it in the middle of the range; leaving it under a vicinity technique
    /// switches to Phong (vicinity shading has no volume to shade outside iso mode).
    pub fn set_mode(&mut self, mode: Mode) {
        if mode == self.render.mode {
            return;
        }
        if mode == Mode::Iso {
            if let Some(r) = self.volume().map(|v| v.value_range()) {
                if !(r.min < self.render.iso && self.render.iso < r.max) {
                    self.render.iso = 0.5 * (r.min + r.max);
                }
            }
        } else if self.technique.uses_vicinity() {
            self.technique = Technique::Phong;
        }
        self.render.mode = mode;
        self.touch(Self::FRAME);
    }

    /// Sets the iso-value of iso mode (data units, finite); every illumination volume is kept
    /// (vicinity's serves every iso-value).
    pub fn set_iso(&mut self, iso: f64) -> Result<()> {
        let p = RenderParams { iso, ..self.render };
        p.validate()?;
        if p != self.render {
            self.render = p;
            self.touch(Self::FRAME);
        }
        Ok(())
    }

    /// The LAO parameters.
    pub fn lao_params(&self) -> &LaoParams {
        &self.lao
    }

    /// Sets the LAO parameters (validated); a change restarts the refinement (new [`LaoKey`]).
    pub fn set_lao_params(&mut self, p: LaoParams) -> Result<()> {
        p.validate()?;
        if p != self.lao {
            self.lao = p;
            self.touch(Self::FRAME);
        }
        Ok(())
    }

    /// The GLP parameters of "global + ambient".
    pub fn glp_params(&self) -> &GlpParams {
        &self.glp
    }

    /// Sets the GLP parameters (validated); a change recomputes the light volume (new
    /// [`GlpKey`]) and keeps the LAO ambient term.
    pub fn set_glp_params(&mut self, p: GlpParams) -> Result<()> {
        p.validate()?;
        if p != self.glp {
            self.glp = p;
            self.touch(Self::FRAME);
        }
        Ok(())
    }

    /// The DAO parameters.
    pub fn dao_params(&self) -> &DaoParams {
        &self.dao
    }

    /// Sets the DAO parameters (validated): a change of β only modulates again (new
    /// [`DaoTfKey`]), a change of any other parameter preprocesses again (new [`DaoKey`]).
    pub fn set_dao_params(&mut self, p: DaoParams) -> Result<()> {
        p.validate()?;
        if p != self.dao {
            self.dao = p;
            self.touch(Self::FRAME);
        }
        Ok(())
    }

    /// The vicinity parameters.
    pub fn vicinity_params(&self) -> &VicinityParams {
        &self.vicinity
    }

    /// Sets the vicinity parameters (validated); a change recomputes the vicinity volume (new
    /// [`VicinityKey`]).
    pub fn set_vicinity_params(&mut self, p: VicinityParams) -> Result<()> {
        p.validate()?;
        if p != self.vicinity {
            self.vicinity = p;
            self.touch(Self::FRAME);
        }
        Ok(())
    }

    /// True if "global + ambient" takes the LAO volume as its ambient term (the default), false
    /// for a constant ambient of 1 (no LAO pass).
    pub fn glp_ambient(&self) -> bool {
        self.glp_ambient
    }

    /// Sets whether "global + ambient" takes the LAO ambient term.
    pub fn set_glp_ambient(&mut self, on: bool) {
        if on != self.glp_ambient {
            self.glp_ambient = on;
            self.touch(Self::FRAME);
        }
    }

    /// The level of detail frames render at (`None`: full resolution).
    pub fn lod(&self) -> Option<&LodParams> {
        self.lod.as_ref()
    }

    /// Renders from the multiresolution volume at `lod` (validated; `None`: full resolution).
    /// A change redraws the frame and keeps every illumination volume (no key holds the level
    /// of detail): the renderer reselects levels, and builds the blocked volume only for a
    /// block size it has not built yet.
    pub fn set_lod(&mut self, lod: Option<LodParams>) -> Result<()> {
        if let Some(l) = &lod {
            l.validate()?;
        }
        if lod != self.lod {
            self.lod = lod;
            self.touch(Self::FRAME);
        }
        Ok(())
    }

    /// The camera for the current volume and image size.
    pub fn frame_camera(&self) -> Option<lumivol_core::camera::Camera> {
        let v = self.volume()?;
        Some(self.camera.camera(v, self.render.width as f64 / self.render.height as f64))
    }

    /// The scene of the current view (`None` before a volume is loaded).
    pub fn scene(&self) -> Option<Scene> {
        Some(Scene {
            version: SCENE_VERSION,
            input: self.input.clone()?,
            transfer_function: self.tf.clone(),
            camera: self.camera,
            render: self.render_params(),
            technique: self.technique,
            lao: self.lao,
            glp: self.glp.clone(),
            dao: self.dao,
            vicinity: self.vicinity,
            glp_ambient: self.glp_ambient,
            lod: self.lod,
            stream: None,
        })
    }

    /// Takes a scene's τ, camera, technique, render parameters (its image size and mode too),
    /// its LAO, GLP, DAO and vicinity parameters and its level of detail; its input is loaded
    /// by the caller, before (τ is resolved over the volume).
    pub fn apply_scene(&mut self, scene: &Scene) -> Result<()> {
        scene.validate()?;
        // The technique before the render parameters, so the scene's mode and iso-value are
        // the ones kept (a vicinity technique switches to iso mode).
        self.set_technique(scene.technique);
        self.set_tf(scene.transfer_function.clone())?;
        self.set_camera(scene.camera)?;
        self.set_render_params(scene.render)?;
        self.set_size(scene.render.width, scene.render.height)?;
        self.set_lao_params(scene.lao)?;
        // A version-1 scene has the default GLP and DAO parameters (validated only when used).
        if scene.glp.validate().is_ok() {
            self.set_glp_params(scene.glp.clone())?;
        }
        if scene.dao.validate().is_ok() {
            self.set_dao_params(scene.dao)?;
        }
        if scene.vicinity.validate().is_ok() {
            self.set_vicinity_params(scene.vicinity)?;
        }
        self.set_glp_ambient(scene.glp_ambient);
        self.set_lod(scene.lod)?;
        Ok(())
    }

    /// The gizmo's azimuth and elevation in degrees of the light the state has (the inverse
    /// of [`ViewerState::light_from_angles`]): under "global + ambient" the first GLP light's
    /// direction, else the render light's; `None` for a headlight or a point light (after a
    /// scene is applied the app takes these, so the gizmo does not move the scene's light).
    pub fn light_angles(&self) -> Option<(f64, f64)> {
        let d =
            match (self.technique.uses_glp(), self.glp.lights.first().map(|l| l.source), self.render.light) {
                (true, Some(LightSource::Directional { toward }), _) => DVec3::from_array(toward),
                (false, _, Light::Directional { direction }) => direction,
                _ => return None,
            }
            .normalize_or_zero();
        if d == DVec3::ZERO {
            return None;
        }
        Some((d.x.atan2(-d.y).to_degrees(), d.z.clamp(-1.0, 1.0).asin().to_degrees()))
    }

    /// A directional light from azimuth and elevation in degrees (VTK's orbit convention, as
    /// the camera: `(sin az·cos el, −cos az·cos el, sin el)`), for the light gizmo.
    pub fn light_from_angles(azimuth: f64, elevation: f64) -> Result<Light> {
        if !(azimuth.is_finite() && elevation.is_finite()) {
            return Err(CoreError::InvalidParameter("light angles must be finite".into()));
        }
        let (a, e) = (azimuth.to_radians(), elevation.to_radians());
        Ok(Light::Directional { direction: DVec3::new(a.sin() * e.cos(), -a.cos() * e.cos(), e.sin()) })
    }
}
