//! Scenes: everything needed to render a view again — the input, τ, the camera, the render
//! parameters, the technique and its parameters — as a versioned JSON file.
//!
//! The viewer saves one (`Save scene`), `lumivol render --scene FILE` renders it, so a view
//! found interactively renders again from the command line. This module parses and writes the
//! text; the callers read and write the files (the core reads no files).
//!
//! ```json
//! {
//!   "version": 1,
//!   "input": {"kind": "builtin", "name": "ao-scene", "size": 64},
//!   "transfer_function": {"name": "ao-scene", "opacity": [[0, 0], [255, 1]], ...},
//!   "camera": {"orbit": {"azimuth": 30, "elevation": 20, "distance": null, "fov_y_deg": 30,
//!              "orthographic": false}, "zoom": 1, "pan": [0, 0]},
//!   "render": {"width": 800, "height": 600, "step": 0.5, ...},
//!   "technique": "lao-diffuse",
//!   "lao": {"directions": 16, "radius": 16, ...},
//!   "glp": {"lights": [...], "segment_length": 16, ...},
//!   "dao": {"radius": 16, "bits": 8, ...}
//! }
//! ```
//!
//! Versions: 1 had the techniques `none`, `phong`, `lao`, `lao-diffuse` and the `lao` block;
//! 2 adds `global-ambient` and `dao` with their `glp` and `dao` blocks; 3 adds `lao-phong`,
//! `vicinity` and `vicinity-diffuse` with the `vicinity` block, and `glp_ambient` (false: global
//! light without the LAO ambient term); 4 adds `lod`; 5 adds `render.clip` (clipping planes and a
//! crop box, [`crate::clip`]). Every field added since version 1 has a default, so an
//! older file reads as it did.
//!
//! A relative input path is read relative to the scene file's folder ([`SceneInput::resolve`]).

use crate::camera::{Camera, Orbit, Projection};
use crate::error::{CoreError, Result};
use crate::illum::dao::DaoParams;
use crate::illum::glp::GlpParams;
use crate::illum::lao::LaoParams;
use crate::illum::vicinity::VicinityParams;
use crate::render::{RenderParams, Shading};
use crate::tf::TransferFunction;
use crate::volume::Volume;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The scene format's version; a file with a larger one is refused.
pub const SCENE_VERSION: u32 = 6;

/// Where the volume comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "kind")]
pub enum SceneInput {
    /// A file or DICOM directory, read by `lumivol_io::load`.
    File {
        /// The path; relative paths are relative to the scene file's folder.
        path: PathBuf,
    },
    /// A built-in volume of [`crate::phantom::Builtin`].
    Builtin {
        /// Its name (`shepp-logan`, `marschner-lobb`, `ao-scene`).
        name: String,
        /// Its edge length in voxels.
        size: usize,
    },
}

impl SceneInput {
    /// The same input with a relative file path made relative to `scene_dir` (the folder of
    /// the scene file); built-in inputs and absolute paths are kept.
    pub fn resolve(&self, scene_dir: &Path) -> SceneInput {
        match self {
            SceneInput::File { path } if path.is_relative() => {
                SceneInput::File { path: scene_dir.join(path) }
            }
            other => other.clone(),
        }
    }
}

/// The shading technique, as the viewer's menu and scene files name it: one per shading model
/// of the ray caster ([`Technique::shading`], [`Technique::of_shading`]).
///
/// A technique names the illumination volume it samples: [`Technique::uses_lao`] (the LAO
/// volume, the ambient term of "global + ambient" too), [`Technique::uses_glp`] (the light
/// volume), [`Technique::uses_dao`] (the DAO volume), [`Technique::uses_vicinity`] (the
/// vicinity volume, for isosurfaces).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Technique {
    /// τ's colour only (emission–absorption).
    None,
    /// Gradient Blinn-Phong.
    #[default]
    Phong,
    /// Local ambient occlusion alone (Hernell et al. 2007).
    Lao,
    /// Local ambient occlusion times diffuse shading.
    LaoDiffuse,
    /// Local ambient occlusion as the ambient term of Blinn-Phong. Since version 3.
    LaoPhong,
    /// Vicinity shading of isosurfaces (Stewart 2003). Since version 3.
    Vicinity,
    /// Vicinity shading times diffuse. Since version 3.
    VicinityDiffuse,
    /// "Global + ambient" lighting (Hernell et al. 2008 §6): the light volume of global light
    /// propagation (shadows, optional first-order scattering) plus the LAO ambient term
    /// (`Shading::Glp`). Since version 2.
    GlobalAmbient,
    /// Dynamic ambient occlusion with colour bleeding (Ropinski et al. 2008, `Shading::Dao`).
    /// Since version 2.
    Dao,
}

impl Technique {
    /// Every technique, in menu order.
    pub const ALL: [Technique; 9] = [
        Technique::None,
        Technique::Phong,
        Technique::Lao,
        Technique::LaoDiffuse,
        Technique::LaoPhong,
        Technique::Vicinity,
        Technique::VicinityDiffuse,
        Technique::GlobalAmbient,
        Technique::Dao,
    ];

    /// The ray caster's shading model for this technique.
    pub fn shading(self) -> Shading {
        match self {
            Technique::None => Shading::None,
            Technique::Phong => Shading::Phong,
            Technique::Lao => Shading::Lao,
            Technique::LaoDiffuse => Shading::LaoDiffuse,
            Technique::LaoPhong => Shading::LaoPhong,
            Technique::Vicinity => Shading::Vicinity,
            Technique::VicinityDiffuse => Shading::VicinityDiffuse,
            Technique::GlobalAmbient => Shading::Glp,
            Technique::Dao => Shading::Dao,
        }
    }

    /// The technique of a shading model (the inverse of [`Technique::shading`]).
    pub fn of_shading(s: Shading) -> Technique {
        Technique::ALL.into_iter().find(|t| t.shading() == s).unwrap_or_default()
    }

    /// True if the technique samples a local-ambient-occlusion volume ("global + ambient"
    /// takes it as its ambient term).
    pub fn uses_lao(self) -> bool {
        matches!(
            self,
            Technique::Lao | Technique::LaoDiffuse | Technique::LaoPhong | Technique::GlobalAmbient
        )
    }

    /// True if the technique samples a vicinity volume (isosurfaces only).
    pub fn uses_vicinity(self) -> bool {
        matches!(self, Technique::Vicinity | Technique::VicinityDiffuse)
    }

    /// True if the technique samples a GLP light volume.
    pub fn uses_glp(self) -> bool {
        self == Technique::GlobalAmbient
    }

    /// True if the technique samples a DAO volume.
    pub fn uses_dao(self) -> bool {
        self == Technique::Dao
    }

    /// A label for menus.
    pub fn label(self) -> &'static str {
        match self {
            Technique::None => "none (τ colour)",
            Technique::Phong => "Phong",
            Technique::Lao => "LAO",
            Technique::LaoDiffuse => "LAO × diffuse",
            Technique::LaoPhong => "LAO as Phong's ambient",
            Technique::Vicinity => "vicinity (isosurfaces)",
            Technique::VicinityDiffuse => "vicinity × diffuse (iso)",
            Technique::GlobalAmbient => "global + ambient (GLP)",
            Technique::Dao => "dynamic AO (DAO)",
        }
    }
}

/// The camera of a scene: VTK's orbit ([`Orbit`]) around the volume's centre, a zoom factor
/// and a pan of the centre in the view plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ViewCamera {
    /// Azimuth, elevation, distance, field of view, projection.
    pub orbit: Orbit,
    /// Magnification: the eye distance (perspective) or the view height (orthographic) is
    /// divided by it. 1 = the volume fits the view.
    pub zoom: f64,
    /// Offset of the point looked at, along the view's right and up vectors, in units of the
    /// volume's bounding radius.
    pub pan: [f64; 2],
}

impl Default for ViewCamera {
    fn default() -> Self {
        ViewCamera { orbit: Orbit::default(), zoom: 1.0, pan: [0.0, 0.0] }
    }
}

impl ViewCamera {
    /// Checks the values a file can get wrong: finite angles, a zoom in 1e-3..1e3, a field of
    /// view in (0, 180), a positive finite distance if one is given.
    pub fn validate(&self) -> Result<()> {
        let o = &self.orbit;
        let bad = |m: String| Err(CoreError::InvalidParameter(m));
        if !(o.azimuth.is_finite() && o.elevation.is_finite()) {
            return bad("camera azimuth and elevation must be finite".into());
        }
        if !(o.fov_y_deg > 0.0 && o.fov_y_deg < 180.0) {
            return bad(format!("camera field of view {} must be between 0 and 180 degrees", o.fov_y_deg));
        }
        if let Some(d) = o.distance {
            if !(d.is_finite() && d > 0.0) {
                return bad(format!("camera distance {d} must be positive and finite"));
            }
        }
        if !(self.zoom.is_finite() && (1e-3..=1e3).contains(&self.zoom)) {
            return bad(format!("camera zoom {} must be between 0.001 and 1000", self.zoom));
        }
        if !self.pan.iter().all(|p| p.is_finite()) {
            return bad("camera pan must be finite".into());
        }
        Ok(())
    }

    /// The camera for `volume` and an image of `aspect` = width / height: [`Camera::orbit`]
    /// around the bounding sphere of the voxel centres, the distance (perspective) or view
    /// height (orthographic) divided by the zoom, then eye and centre moved together by the pan.
    pub fn camera(&self, volume: &Volume, aspect: f64) -> Camera {
        let (lo, hi) = volume.world_bounds();
        let radius = ((hi - lo).length() * 0.5).max(1e-9);
        self.camera_around(volume.world_center(), radius, aspect)
    }

    /// [`ViewCamera::camera`] around an explicit bounding sphere.
    pub fn camera_around(&self, center: DVec3, radius: f64, aspect: f64) -> Camera {
        let fit = Camera::orbit(&self.orbit, center, radius, aspect);
        let zoom = self.zoom.max(1e-9);
        let d = (fit.eye - center).length() / zoom;
        let dir = (fit.eye - center).normalize_or(DVec3::NEG_Y);
        let mut cam = Camera { eye: center + dir * d, ..fit };
        if let Projection::Orthographic { height } = cam.projection {
            cam.projection = Projection::Orthographic { height: height / zoom };
        }
        let (r, u, _) = cam.basis();
        let shift = (r * self.pan[0] + u * self.pan[1]) * radius;
        cam.eye += shift;
        cam.center += shift;
        cam
    }
}

/// A view to render again: input, τ, camera, render parameters, technique and its parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The format's version ([`SCENE_VERSION`]).
    pub version: u32,
    /// Where the volume comes from.
    pub input: SceneInput,
    /// τ.
    pub transfer_function: TransferFunction,
    /// The camera.
    pub camera: ViewCamera,
    /// Image size, mode, step, light, material, background… (its `shading` is replaced by the
    /// technique's, see [`Scene::render_params`]).
    pub render: RenderParams,
    /// The shading technique.
    pub technique: Technique,
    /// The LAO parameters (used by the LAO techniques and as the ambient term of "global +
    /// ambient").
    #[serde(default)]
    pub lao: LaoParams,
    /// The GLP parameters of "global + ambient" (since version 2; the default before).
    #[serde(default)]
    pub glp: GlpParams,
    /// The DAO parameters (since version 2; the default before).
    #[serde(default)]
    pub dao: DaoParams,
    /// The vicinity parameters (since version 3; the default before).
    #[serde(default)]
    pub vicinity: VicinityParams,
    /// "Global + ambient" with the LAO ambient term (true) or a constant ambient of 1 (since
    /// version 3; true before).
    #[serde(default = "yes")]
    pub glp_ambient: bool,
    /// A multiresolution frame's level of detail: the budget, block size, interblock
    /// interpolation and adaptive steps (since version 4; full resolution when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lod: Option<crate::multires::LodParams>,
    /// Render the input (an OME-Zarr store) out of core, its blocks read on demand
    /// (`render --stream`; since version 6; read into memory when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stream: Option<StreamScene>,
}

/// How a scene streams its store (`render --stream`'s flags).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct StreamScene {
    /// The memory budget in bytes (`--memory`).
    pub memory: u64,
}

fn yes() -> bool {
    true
}

impl Scene {
    /// Parses a scene and checks it: the version, τ, the camera, the render and LAO
    /// parameters. Every failure says what is wrong.
    pub fn from_json_str(s: &str) -> Result<Scene> {
        let v: serde_json::Value = serde_json::from_str(s)?;
        let version = v.get("version").ok_or_else(|| {
            CoreError::InvalidParameter("scene: no \"version\" field (is this a lumivol scene file?)".into())
        })?;
        match version.as_u64() {
            Some(n) if (1..=SCENE_VERSION as u64).contains(&n) => {}
            _ => {
                return Err(CoreError::InvalidParameter(format!(
                    "scene: version {version} is not one this lumivol reads (1..={SCENE_VERSION})"
                )))
            }
        }
        let mut scene: Scene =
            serde_json::from_value(v).map_err(|e| CoreError::InvalidParameter(format!("scene: {e}")))?;
        scene.transfer_function = scene.transfer_function.validated()?;
        scene.validate()?;
        Ok(scene)
    }

    /// Checks the camera, the render parameters, the technique's parameters and the input.
    pub fn validate(&self) -> Result<()> {
        if let Some(st) = self.stream {
            if st.memory == 0 {
                return Err(CoreError::InvalidParameter("scene: a stream memory budget of 0 bytes".into()));
            }
            if !matches!(self.input, SceneInput::File { .. }) {
                return Err(CoreError::InvalidParameter(
                    "scene: a streamed scene's input is an OME-Zarr store, not a built-in volume".into(),
                ));
            }
        }
        self.camera.validate()?;
        self.render_params().validate()?;
        if let Some(l) = &self.lod {
            l.validate()?;
        }
        if self.technique.uses_lao() {
            self.lao.validate()?;
        }
        if self.technique.uses_glp() {
            self.glp.validate()?;
        }
        if self.technique.uses_dao() {
            self.dao.validate()?;
        }
        if self.technique.uses_vicinity() {
            self.vicinity.validate()?;
        }
        if let SceneInput::Builtin { name, size } = &self.input {
            if crate::phantom::Builtin::parse(name).is_none() {
                return Err(CoreError::InvalidParameter(format!(
                    "scene: unknown built-in volume {name:?} (choose from {})",
                    crate::phantom::Builtin::NAMES.join(", ")
                )));
            }
            if !(2..=1024).contains(size) {
                return Err(CoreError::InvalidParameter(format!(
                    "scene: built-in size {size} must be between 2 and 1024"
                )));
            }
        }
        Ok(())
    }

    /// The scene as pretty-printed JSON.
    pub fn to_json_string(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// The render parameters with the technique's shading.
    pub fn render_params(&self) -> RenderParams {
        RenderParams { shading: self.technique.shading(), ..self.render }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        Scene {
            version: SCENE_VERSION,
            input: SceneInput::Builtin { name: "ao-scene".into(), size: 32 },
            transfer_function: crate::presets::preset(
                "grey-ramp",
                &crate::Histogram { range: crate::Range { min: 0.0, max: 1.0 }, counts: vec![] },
            )
            .unwrap(),
            camera: ViewCamera { zoom: 1.5, pan: [0.1, -0.2], ..Default::default() },
            render: RenderParams { width: 80, height: 60, ..Default::default() },
            technique: Technique::LaoDiffuse,
            lao: LaoParams { directions: 8, ..Default::default() },
            glp: GlpParams::default(),
            dao: DaoParams::default(),
            vicinity: VicinityParams::default(),
            glp_ambient: true,
            lod: Some(crate::multires::LodParams::with_budget(crate::multires::LodBudget::Ratio(8.0))),
            stream: None,
        }
    }

    #[test]
    fn round_trips_and_takes_the_technique_shading() {
        let s = scene();
        let back = Scene::from_json_str(&s.to_json_string()).unwrap();
        assert_eq!(back, s);
        assert_eq!(back.render_params().shading, Shading::LaoDiffuse);
        let rel = SceneInput::File { path: "ct.nii.gz".into() }.resolve(Path::new("/data/scenes"));
        assert_eq!(rel, SceneInput::File { path: "/data/scenes/ct.nii.gz".into() });
        // A streamed scene (version 6) of a store.
        let st = Scene {
            input: SceneInput::File { path: "big.ome.zarr".into() },
            stream: Some(StreamScene { memory: 256 << 20 }),
            ..scene()
        };
        assert_eq!(Scene::from_json_str(&st.to_json_string()).unwrap(), st);
    }

    #[test]
    fn clipped_scenes_round_trip_and_bad_clips_are_refused() {
        let mut s = scene();
        s.render.clip = crate::clip::Clip::new(
            &[[1.0, 0.0, 0.0, 12.5], [0.0, 1.0, 1.0, 30.0]],
            Some([0.0, 1.0, 2.0, 20.0, 21.0, 22.0]),
        )
        .unwrap();
        let text = s.to_json_string();
        assert!(text.contains("\"clip\"") && text.contains("\"crop\""), "{text}");
        assert_eq!(Scene::from_json_str(&text).unwrap(), s);
        // No clip: no field, and a file without one reads as unclipped.
        assert!(!scene().to_json_string().contains("\"clip\""));
        let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["render"]["clip"]["planes"][0] = serde_json::json!([0.0, 0.0, 0.0, 1.0]);
        let e = Scene::from_json_str(&v.to_string()).unwrap_err().to_string();
        assert!(e.contains("normal must not be zero"), "{e}");
    }

    #[test]
    fn bad_scenes_give_clear_errors() {
        let s = scene();
        let mut v: serde_json::Value = serde_json::from_str(&s.to_json_string()).unwrap();
        v.as_object_mut().unwrap().remove("version");
        let e = Scene::from_json_str(&v.to_string()).unwrap_err().to_string();
        assert!(e.contains("no \"version\""), "{e}");
        v["version"] = 99.into();
        let e = Scene::from_json_str(&v.to_string()).unwrap_err().to_string();
        assert!(e.contains("version 99"), "{e}");
        for (bad, what) in [
            (Scene { camera: ViewCamera { zoom: 0.0, ..s.camera }, ..s.clone() }, "zoom"),
            (Scene { input: SceneInput::Builtin { name: "teapot".into(), size: 32 }, ..s.clone() }, "teapot"),
            (Scene { lao: LaoParams { directions: 0, ..s.lao }, ..s.clone() }, "directions"),
            (
                Scene {
                    input: SceneInput::File { path: "s.zarr".into() },
                    stream: Some(StreamScene { memory: 0 }),
                    ..s.clone()
                },
                "0 bytes",
            ),
            (Scene { stream: Some(StreamScene { memory: 1 << 30 }), ..s.clone() }, "not a built-in"),
            (Scene { render: RenderParams { step: 0.0, ..s.render }, ..s.clone() }, "step"),
            (
                Scene {
                    technique: Technique::GlobalAmbient,
                    glp: GlpParams { segment_length: 0.0, ..GlpParams::default() },
                    ..s.clone()
                },
                "segment length",
            ),
            (
                Scene {
                    technique: Technique::Dao,
                    dao: DaoParams { radius: 0.5, ..DaoParams::default() },
                    ..s.clone()
                },
                "DAO radius",
            ),
        ] {
            let e = Scene::from_json_str(&bad.to_json_string()).unwrap_err().to_string();
            assert!(e.contains(what), "{what}: {e}");
        }
        assert!(Scene::from_json_str("{").is_err());
        let e = Scene::from_json_str(r#"{"version": 1}"#).unwrap_err().to_string();
        assert!(e.contains("scene: missing field"), "{e}");
    }

    /// GLP and DAO scenes round-trip with their parameters, and take their shading models.
    #[test]
    fn glp_and_dao_scenes_round_trip() {
        use crate::illum::glp::{GlpLight, GlpScattering};
        let glp = GlpParams {
            lights: vec![GlpLight::directional([1.0, -1.0, 0.5]).with([1.0, 0.9, 0.8], 1.5)],
            segment_length: 8.0,
            samples: 8,
            resolution: crate::illum::Resolution::Quarter,
            light_dims: None,
            scattering: Some(GlpScattering { radius: 6.0, ..GlpScattering::default() }),
        };
        let dao = DaoParams { radius: 6.0, bleeding: 0.5, code_words: 64, ..DaoParams::default() };
        for (t, shading, name) in [
            (Technique::GlobalAmbient, Shading::Glp, "global-ambient"),
            (Technique::Dao, Shading::Dao, "dao"),
        ] {
            let s = Scene { technique: t, glp: glp.clone(), dao, ..scene() };
            let text = s.to_json_string();
            assert!(text.contains(&format!("\"technique\": \"{name}\"")), "{text}");
            assert!(text.contains(&format!("\"version\": {SCENE_VERSION}")), "{text}");
            let back = Scene::from_json_str(&text).unwrap();
            assert_eq!(back, s);
            assert_eq!(back.render_params().shading, shading);
        }
    }

    /// A version-1 file (no `glp` or `dao` block) still reads, with the default parameters;
    /// a version-1 reader's techniques keep their names.
    #[test]
    fn version_1_files_still_read() {
        let s = scene();
        let mut v: serde_json::Value = serde_json::from_str(&s.to_json_string()).unwrap();
        let o = v.as_object_mut().unwrap();
        o.insert("version".into(), 1.into());
        o.remove("glp");
        o.remove("dao");
        o.remove("vicinity");
        o.remove("glp_ambient");
        let back = Scene::from_json_str(&v.to_string()).unwrap();
        assert_eq!(back.version, 1);
        assert_eq!((&back.glp, back.dao), (&GlpParams::default(), DaoParams::default()));
        assert_eq!(Scene { version: SCENE_VERSION, ..back }, s);
        let names: Vec<String> = [Technique::None, Technique::Phong, Technique::Lao, Technique::LaoDiffuse]
            .iter()
            .map(|t| serde_json::to_string(t).unwrap())
            .collect();
        assert_eq!(names, ["\"none\"", "\"phong\"", "\"lao\"", "\"lao-diffuse\""]);
    }

    /// Every shading model has its technique, and back; scene files spell each as the CLI's
    /// `--shading` does but "global + ambient", which keeps its version-2 name.
    #[test]
    fn every_shading_has_a_technique() {
        for s in [
            Shading::None,
            Shading::Phong,
            Shading::Lao,
            Shading::LaoDiffuse,
            Shading::LaoPhong,
            Shading::Vicinity,
            Shading::VicinityDiffuse,
            Shading::Dao,
            Shading::Glp,
        ] {
            let t = Technique::of_shading(s);
            assert_eq!(t.shading(), s);
            let name = serde_json::to_string(&t).unwrap();
            if s != Shading::Glp {
                assert_eq!(name, format!("\"{}\"", s.name()));
            }
        }
        assert_eq!(Technique::ALL.len(), Shading::NAMES.len());
        let e = "gouraud".parse::<Shading>().unwrap_err().to_string();
        assert!(e.contains("unknown shading \"gouraud\"") && e.contains("lao-phong"), "{e}");
        assert_eq!("lao-phong".parse::<Shading>().unwrap(), Shading::LaoPhong);
    }

    #[test]
    fn zoom_and_pan_move_the_camera_as_documented() {
        let c = DVec3::new(1.0, 2.0, 3.0);
        let base = ViewCamera::default();
        let fit = base.camera_around(c, 2.0, 1.0);
        let z = ViewCamera { zoom: 2.0, ..base }.camera_around(c, 2.0, 1.0);
        // Perspective: half the distance, same direction.
        assert!(((z.eye - c).length() * 2.0 - (fit.eye - c).length()).abs() < 1e-9);
        assert!(((z.eye - c).normalize() - (fit.eye - c).normalize()).length() < 1e-12);
        // Pan: eye and centre move by pan·radius along right and up; the view direction stays.
        let p = ViewCamera { pan: [0.5, 0.25], ..base }.camera_around(c, 2.0, 1.0);
        let (r, u, f) = fit.basis();
        assert!((p.center - (c + r * 1.0 + u * 0.5)).length() < 1e-9);
        assert!((p.basis().2 - f).length() < 1e-12);
        // Orthographic: the view height shrinks with the zoom.
        let o = Orbit { orthographic: true, ..Orbit::default() };
        let h =
            |zoom| match (ViewCamera { orbit: o, zoom, pan: [0.0; 2] }).camera_around(c, 2.0, 1.0).projection
            {
                Projection::Orthographic { height } => height,
                Projection::Perspective => f64::NAN,
            };
        assert!((h(1.0) - 4.0).abs() < 1e-12 && (h(4.0) - 1.0).abs() < 1e-12);
    }
}
