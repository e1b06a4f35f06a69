//! What a frame is made of besides the volume: τ, the camera, the render parameters (whose
//! shading names the technique) and every technique's parameters; checked once, here.

use crate::context::{hash_of, TfKey, VolumeContext};
use crate::pass::{PassKey, PassKind};
use crate::passes::IllumParams;
use crate::{EngineError, Result};
use lumivol_core::camera::Camera;
use lumivol_core::render::{Mode, RenderParams, Shading};
use lumivol_core::scene::Scene;
use lumivol_core::{TransferFunction, Volume};

/// Why a clip with a level of detail is refused (the multiresolution casters do not clip).
pub(crate) const NO_CLIP_WITH_LOD: &str =
    "clipping is not applied to multiresolution frames: render at full resolution (without a level of detail)";

/// A frame's request (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct View {
    /// τ.
    pub tf: TransferFunction,
    /// The camera.
    pub camera: Camera,
    /// Image size, mode, step, shading, light, material…
    pub params: RenderParams,
    /// The techniques' parameters (only those the shading uses matter).
    pub illum: IllumParams,
    /// Render from the multiresolution volume at this level of detail; `None`: full
    /// resolution.
    pub lod: Option<lumivol_core::multires::LodParams>,
}

impl View {
    /// The view a scene describes, for its volume `volume`.
    pub fn from_scene(scene: &Scene, volume: &Volume) -> View {
        let params = scene.render_params();
        View {
            tf: scene.transfer_function.clone(),
            camera: scene.camera.camera(volume, params.width as f64 / params.height as f64),
            params,
            illum: IllumParams {
                lao: scene.lao,
                glp: scene.glp.clone(),
                glp_no_ambient: !scene.glp_ambient,
                dao: scene.dao,
                vicinity: scene.vicinity,
                clip: params.clip,
            },
            lod: scene.lod,
        }
    }

    /// The passes the shading samples, in the order they run: none in the projections (MIP,
    /// MinIP, average: they sample no illumination), LAO for the LAO shadings, GLP's light volume and (unless
    /// `glp_no_ambient`) LAO for "global + ambient", DAO's preprocessing then its modulation,
    /// vicinity shading.
    pub fn passes(&self) -> Vec<PassKind> {
        if self.params.mode.is_projection() {
            return vec![];
        }
        match self.params.shading {
            Shading::None | Shading::Phong => vec![],
            Shading::Lao | Shading::LaoDiffuse | Shading::LaoPhong => vec![PassKind::Lao],
            Shading::Glp if self.illum.glp_no_ambient => vec![PassKind::GlpLight],
            Shading::Glp => vec![PassKind::GlpLight, PassKind::Lao],
            Shading::Dao => vec![PassKind::DaoPrecompute, PassKind::Dao],
            Shading::Vicinity | Shading::VicinityDiffuse => vec![PassKind::Vicinity],
        }
    }

    /// The key of pass `kind` for this view over `ctx`: τ's version, the lights' hash (GLP's lights are
    /// its light part, the rest of its parameters its own) and the hash of the parameters the
    /// pass reads (DAO's preprocessing without β, which only its modulation applies). Every
    /// front end forms its keys here, so the viewer's threads and a [`crate::Session`] agree.
    pub fn key(&self, kind: PassKind, ctx: &VolumeContext) -> PassKey {
        let p = &self.illum;
        let (params, light) = match kind {
            PassKind::Lao => (hash_of(&p.lao), 0),
            PassKind::GlpLight => {
                let without = lumivol_core::illum::glp::GlpParams { lights: vec![], ..p.glp.clone() };
                (hash_of(&without), hash_of(&p.glp.lights))
            }
            PassKind::DaoPrecompute => {
                (hash_of(&lumivol_core::illum::dao::DaoParams { bleeding: 0.0, ..p.dao }), 0)
            }
            PassKind::Dao => (hash_of(&p.dao), 0),
            PassKind::Vicinity => (hash_of(&p.vicinity), 0),
        };
        PassKey::new(kind, ctx, TfKey::of(&self.tf), light, params).clipped(self.params.clip.key())
    }

    /// The techniques' parameters with the clip the passes see: the frame's
    /// (`params.clip`), so that the ray caster and every pass cut the same region.
    pub fn pass_params(&self) -> IllumParams {
        IllumParams { clip: self.params.clip, ..self.illum.clone() }
    }

    /// Checks everything once: the render parameters, τ, and the parameters of each pass the
    /// shading needs; vicinity shading only shades isosurfaces.
    pub fn validate(&self) -> Result<()> {
        self.params.validate()?;
        self.tf.clone().validated()?;
        if let Some(l) = &self.lod {
            l.validate()?;
            if matches!(self.params.mode, Mode::MinIp | Mode::Average) {
                return Err(EngineError::Usage(format!(
                    "--mode {} reads every sample, empty space too, which a multiresolution volume does not keep: drop --lod-budget / --lod-ratio",
                    self.params.mode
                )));
            }
        }
        let p = &self.illum;
        for kind in self.passes() {
            match kind {
                PassKind::Lao => p.lao.validate()?,
                PassKind::GlpLight => p.glp.validate()?,
                PassKind::DaoPrecompute | PassKind::Dao => p.dao.validate()?,
                PassKind::Vicinity => p.vicinity.validate()?,
            }
        }
        if self.lod.is_some() && !self.params.clip.is_none() {
            return Err(EngineError::Usage(NO_CLIP_WITH_LOD.into()));
        }
        let vicinity = matches!(self.params.shading, Shading::Vicinity | Shading::VicinityDiffuse);
        if vicinity && self.params.mode != Mode::Iso {
            return Err(EngineError::Usage("vicinity shading is for isosurfaces: use --mode iso".into()));
        }
        Ok(())
    }
}
