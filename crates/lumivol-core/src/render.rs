//! What a backend draws: mode, shading, light, material, step. Backend-independent; the CPU
//! and GPU ray casters take the same [`RenderParams`].

use crate::clip::Clip;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// How samples along a ray become a pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Direct volume rendering: front-to-back compositing, `C += (1−A)·α·c, A += (1−A)·α`.
    #[default]
    Dvr,
    /// First hit of `f = iso`, refined by bisection, shaded there with τ's colour at iso.
    Iso,
    /// Maximum intensity projection, coloured by τ at the maximum.
    Mip,
    /// Minimum intensity projection (airways, vessels in contrast-free CT), coloured by τ at
    /// the minimum along the ray through the volume's box.
    #[serde(rename = "minip")]
    MinIp,
    /// Average intensity projection (a radiograph-like picture): the mean of the samples
    /// along the ray through the box, coloured by τ at that mean.
    Average,
}

impl Mode {
    /// True for the projections (MIP, MinIP, average), which composite nothing: they sample no
    /// illumination and use no gradient.
    pub fn is_projection(self) -> bool {
        matches!(self, Mode::Mip | Mode::MinIp | Mode::Average)
    }

    /// The sign that orders raw values: the rescale slope's (iso's inside is sign·(raw − iso)
    /// ≥ 0, and MIP maximises sign·raw, the data value slope · raw + intercept), negated for
    /// MinIP, which minimises the data value by maximising −sign·raw.
    pub fn projection_sign(self, slope: f64) -> f32 {
        let s = slope.signum() as f32;
        if self == Mode::MinIp {
            -s
        } else {
            s
        }
    }
}

/// The illumination model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Shading {
    /// Emission–absorption only: τ's colour.
    None,
    /// Gradient Blinn-Phong with ambient, diffuse and specular terms ("diffuse surface shading").
    #[default]
    Phong,
    /// Ambient light from the illumination volume alone: `c·I(x)` (Hernell 2007's LAO).
    Lao,
    /// The illumination volume times diffuse shading: `c·I(x)·(k_a + k_d·max(n·l, 0))`, the
    /// seed's "virtual autopsy" look.
    LaoDiffuse,
    /// The illumination volume as the ambient term of Blinn-Phong:
    /// `c·(k_a·I(x) + k_d·max(n·l, 0)) + k_s·(n·h)^p`.
    LaoPhong,
    /// Vicinity shading (Stewart 2003) for isosurfaces: `c·V(x)`, V the vicinity volume's
    /// unoccluded fraction (sampled like the LAO volume).
    Vicinity,
    /// Vicinity times diffuse: `c·V(x)·(k_a + k_d·max(n·l, 0))`.
    VicinityDiffuse,
    /// Dynamic ambient occlusion with colour bleeding (Ropinski et al. 2008): `c ⊙ I_rgb(x)`,
    /// the ambient light colour `I_rgb = (1 − O_env) + β·E_env` of the DAO volume (3 channels;
    /// a 1-channel volume is taken as grey).
    Dao,
    /// "Global + ambient" lighting (Hernell et al. 2008): `c ⊙ (k_a·I_a(x) + k_d·L_rgb(x))`,
    /// `I_a` the LAO ambient term (channel 0) and `L_rgb` the light volume's shadowed and
    /// scattered light (channels 1–3) of a 4-channel illumination volume.
    Glp,
}

crate::named_enum!(
    Mode,
    "mode",
    [
        (Mode::Dvr, "dvr"),
        (Mode::Iso, "iso"),
        (Mode::Mip, "mip"),
        (Mode::MinIp, "minip"),
        (Mode::Average, "average")
    ]
);
crate::named_enum!(
    Shading,
    "shading",
    [
        (Shading::None, "none"),
        (Shading::Phong, "phong"),
        (Shading::Lao, "lao"),
        (Shading::LaoDiffuse, "lao-diffuse"),
        (Shading::LaoPhong, "lao-phong"),
        (Shading::Vicinity, "vicinity"),
        (Shading::VicinityDiffuse, "vicinity-diffuse"),
        (Shading::Dao, "dao"),
        (Shading::Glp, "glp"),
    ]
);
crate::named_enum!(
    Gradient,
    "gradient",
    [(Gradient::Central, "central"), (Gradient::Precomputed, "precomputed")]
);

impl Shading {
    /// True if the model needs the gradient.
    pub fn needs_gradient(self) -> bool {
        matches!(self, Shading::Phong | Shading::LaoDiffuse | Shading::LaoPhong | Shading::VicinityDiffuse)
    }

    /// True if the model samples an illumination volume.
    pub fn needs_illumination(self) -> bool {
        !matches!(self, Shading::None | Shading::Phong)
    }

    /// True if the model can sample an illumination volume of `channels` values per voxel
    /// (see [`crate::illum::IllumVolume`] for what each layout holds).
    pub fn accepts_channels(self, channels: usize) -> bool {
        match self {
            Shading::None | Shading::Phong => true,
            Shading::Lao | Shading::LaoDiffuse | Shading::LaoPhong => channels == 1,
            Shading::Vicinity | Shading::VicinityDiffuse => channels == 1,
            Shading::Dao => channels == 1 || channels == 3,
            Shading::Glp => channels == 4,
        }
    }
}

/// Where the light comes from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase", tag = "kind")]
pub enum Light {
    /// A light at the eye, shining along the view direction.
    #[default]
    Headlight,
    /// A directional light; `direction` points from the scene toward the light (world).
    Directional {
        /// Toward the light.
        direction: DVec3,
    },
}

/// How shading gets the gradient ∇f.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Gradient {
    /// Central differences of the trilinear reconstruction at every shaded sample (six extra
    /// samples; exact to the reconstruction, no memory).
    Central,
    /// A normal volume precomputed once per data set (unit world-space normals as 16-bit
    /// octahedral codes, 2 bytes per voxel: [`crate::normals`]) whose lighting terms, one
    /// table per frame for the camera's view direction, are interpolated trilinearly over a
    /// cell's corners: eight 2-byte fetches per shaded sample instead of six samples. The CPU
    /// and GPU ray casters read the same codes.
    #[default]
    Precomputed,
}

/// Blinn-Phong coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// k_a
    pub ambient: f32,
    /// k_d
    pub diffuse: f32,
    /// k_s
    pub specular: f32,
    /// Specular exponent.
    pub shininess: f32,
}

impl Default for Material {
    /// The coefficients the VTK comparison uses too: 0.2, 0.7, 0.2, 16.
    fn default() -> Self {
        Material { ambient: 0.2, diffuse: 0.7, specular: 0.2, shininess: 16.0 }
    }
}

/// Everything about a frame except the volume, τ and the camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RenderParams {
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// The mode.
    pub mode: Mode,
    /// Step along the ray in voxels of the smallest spacing.
    pub step: f64,
    /// Iso-value (data units) for [`Mode::Iso`].
    pub iso: f64,
    /// The shading.
    pub shading: Shading,
    /// The light.
    pub light: Light,
    /// Where shading gets its gradients.
    pub gradient: Gradient,
    /// The material.
    pub material: Material,
    /// Background colour, RGBA in 0..1, composited behind the volume.
    pub background: [f32; 4],
    /// Early ray termination threshold on the accumulated opacity.
    pub ert_threshold: f32,
    /// Skip bricks that τ maps to zero opacity.
    pub empty_space_skipping: bool,
    /// Clipping planes and a crop box (world coordinates): the ray caster and the
    /// illumination passes see only the kept part ([`crate::clip`]). None by default.
    #[serde(default, skip_serializing_if = "Clip::is_none")]
    pub clip: Clip,
}

impl Default for RenderParams {
    fn default() -> Self {
        RenderParams {
            width: 512,
            height: 512,
            mode: Mode::Dvr,
            step: 0.5,
            iso: 0.0,
            shading: Shading::Phong,
            light: Light::Headlight,
            gradient: Gradient::Precomputed,
            material: Material::default(),
            background: [0.0, 0.0, 0.0, 1.0],
            ert_threshold: 0.99,
            empty_space_skipping: true,
            clip: Clip::NONE,
        }
    }
}

impl RenderParams {
    /// Checks that a frame's shading gets the illumination it samples: `channels` is the
    /// channel count of the illumination volume the renderer holds (`None`: none). MIP and the
    /// local shadings need none.
    pub fn check_illumination(&self, channels: Option<usize>) -> crate::Result<()> {
        if !self.shading.needs_illumination() || self.mode.is_projection() {
            return Ok(());
        }
        match channels {
            None => Err(crate::CoreError::InvalidParameter(format!(
                "shading {:?} needs an illumination volume (compute one with an illumination pass)",
                self.shading
            ))),
            Some(c) if !self.shading.accepts_channels(c) => Err(crate::CoreError::InvalidParameter(format!(
                "shading {:?} cannot use an illumination volume with {c} channels",
                self.shading
            ))),
            Some(_) => Ok(()),
        }
    }

    /// Checks the parameters a user can get wrong.
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |m: String| Err(crate::CoreError::InvalidParameter(m));
        if self.width == 0 || self.height == 0 || self.width > 16384 || self.height > 16384 {
            return bad(format!("image size {}x{} must be between 1 and 16384", self.width, self.height));
        }
        if !(self.step.is_finite() && self.step >= 0.01 && self.step <= 64.0) {
            return bad(format!("step {} must be between 0.01 and 64 voxels", self.step));
        }
        if !self.iso.is_finite() {
            return bad("iso-value must be finite".into());
        }
        if let Light::Directional { direction } = self.light {
            if !direction.is_finite() || direction.length() < 1e-12 {
                return bad("light direction must be a non-zero finite vector".into());
            }
        }
        if !(0.0..=1.0).contains(&self.ert_threshold) {
            return bad("early ray termination threshold must be in 0..1".into());
        }
        Ok(())
    }
}

/// An RGBA image, rows top to bottom, linear 0..1 values, plus the first-hit depth.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// `[r, g, b, a]` per pixel, composited over the background.
    pub pixels: Vec<[f32; 4]>,
    /// Ray parameter (world distance from the ray origin) of the first contributing sample
    /// (DVR: α > 0; iso: the refined hit; MIP: the maximum); infinity where there is none.
    pub depth: Vec<f32>,
}

impl Image {
    /// 8-bit RGBA, for PNG writing.
    pub fn to_rgba8(&self) -> Vec<u8> {
        self.pixels.iter().flat_map(|p| p.map(|c| (c.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)).collect()
    }
}

/// What a change of the scene touches; backends use it to recompute only what it invalidates
/// (see [`crate::illum::Depends`]).
pub use crate::illum::Depends as Change;

/// One interface over every backend (CPU reference, wgpu): tests are written once against it.
pub trait Renderer {
    /// A name for messages, e.g. `"cpu (2 threads)"` or the GPU adapter's name.
    fn name(&self) -> String;
    /// Sets τ (re-bakes the lookup table, reclassifies empty space; the volume stays).
    fn set_transfer_function(&mut self, tf: &crate::tf::TransferFunction) -> crate::Result<()>;
    /// Sets (or clears) the illumination volume the LAO shading models sample. It covers the
    /// data's world box at its own resolution; a camera change keeps it.
    fn set_illumination(
        &mut self,
        _illum: Option<std::sync::Arc<crate::illum::IllumVolume>>,
    ) -> crate::Result<()> {
        Err(crate::CoreError::InvalidParameter(format!(
            "{} does not sample illumination volumes",
            self.name()
        )))
    }
    /// Renders a frame. A camera change alone reuses everything already computed.
    fn render(
        &mut self,
        camera: &crate::camera::Camera,
        params: &RenderParams,
        progress: &dyn crate::progress::Progress,
    ) -> crate::Result<Image>;
}
