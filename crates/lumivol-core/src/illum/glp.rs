//! Global light propagation (GLP): Hernell, Ljung and Ynnerman, "Interactive Global Light
//! Propagation in Direct Volume Rendering using Local Piecewise Integration", IEEE/EG Volume
//! Graphics 2008 (TECHNIQUES.md §5; the EG 2009 tutorial's "global + ambient lighting").
//!
//! For every point `x` of a light grid and every light, the light that arrives there through
//! the semi-transparent material between `x` and the light, computed from short segments of
//! length `L` toward the light instead of one ray per voxel:
//!
//! ```text
//! T_lp(x)  = exp(−∫_x^{x+L·ω} τ(u) du),   α_lp(x) = 1 − Π_{n<M} (1 − α(n))      (local piecewise integration)
//! α_g(s_0) = 1 − Π_{i=0}^{k} (1 − α_lp(s_i)),   s_i = x + i·L·ω               (global attenuation)
//! I_d(s_0) = I_0 · (1 − α_g(s_1)) · (1 − α_lp(s_0))                            (improved direct light)
//! ```
//!
//! `ω` is the unit direction toward the light. The first segment, `α_lp(s_0)`, is integrated
//! at the data's full resolution from `x` itself; the rest, `α_g(s_1)`, chains the values of
//! the (coarse) light grid, interpolated trilinearly at `s_1, s_2, …`.
//!
//! ## The discretisation (what every backend computes)
//! Distances are in reference lengths (voxels of the data's smallest spacing, the unit of τ's
//! opacity, see [`crate::tf`]); directions are world-space (LPS) vectors.
//! - **Where a ray ends.** A ray from `x` toward the light ends at `D(x)`: where it leaves the
//!   data's box (`[0, n−1]` on each index axis; nothing outside the box attenuates, the light is
//!   outside, as the Monte Carlo reference's shadow rays) or, for a point light inside the box,
//!   at the light. There is no fall-off with distance: an empty volume leaves `I_0` everywhere.
//! - **Local segment.** `α_lp(x)` covers `[0, min(L, D(x))]` with `M` samples of spacing
//!   `Δ = L/M`: sample `n` at the middle of `[nΔ, (n+1)Δ]`, reconstructed trilinearly from the
//!   data, with opacity `α(n) = 1 − (1 − α_ref)^{Δ_n}` ([`crate::tf::correct_opacity`]) for its
//!   length `Δ_n` (`Δ`, or what is left of it where the ray ends). A homogeneous medium of
//!   opacity `α_ref` so gives `T = (1 − α_ref)^d = exp(−σ d)`, `σ = −ln(1 − α_ref)`, exactly.
//! - **Chaining.** `s_i = x + i·L·ω` for `i = 1, 2, …` while `i·L < D(x)`; the light grid's
//!   `T_lp = 1 − α_lp` is interpolated trilinearly there. The product stops early once it falls
//!   below [`MIN_TRANSMITTANCE`] (the light it leaves out is below that fraction of `I_0`).
//! - **Light grid.** Like every illumination volume ([`Resolution`]): its first and last voxels
//!   sit on the data's first and last voxels along each axis; [`GlpParams::light_dims`]
//!   replaces the resolution by an explicit size (32³ … 256³ in the benchmark).
//!
//! ## First-order scattering
//! When [`GlpParams::scattering`] is set, the direct light is gathered over a spherical
//! neighbourhood of radius `R_Ω` in the way local ambient occlusion gathers emission
//! ([`crate::illum::lao`], Hernell 2007 eq. 1–2, with the direct light in place of `1 + c_E`):
//!
//! ```text
//! I_s(x) = I_bias + (1/K) · Σ_k Σ_{m<M_s} (1/M_s) · I_d(x + s_m·d_k) · Π_{i<m} (1 − α_{k,i})
//! ```
//!
//! with `d_k` the LAO direction set ([`crate::illum::lao::directions`]), `s_m = a + (m + ½)·Δ_s`,
//! `Δ_s = (R_Ω − a)/M_s`, `α_{k,i}` τ's opacity corrected to `Δ_s` (nothing outside the box
//! attenuates) and `I_d` interpolated trilinearly in the light grid (clamped to its box). The
//! light volume is then `I_d + I_s` per channel. An empty neighbourhood under a uniform direct
//! light `I_d` gives `I_s = I_bias + I_d`.
//!
//! ## What invalidates it
//! The light volume depends on the data, τ and the lights ([`DEPENDS`]); a camera move keeps it.

use crate::error::{CoreError, Result};
use crate::illum::{Depends, Resolution};
use crate::volume::Geometry;
use serde::{Deserialize, Serialize};

/// What the light volume depends on: the data, the transfer function, the lights and the clip
/// (shadows and scattering see only the kept part), never the camera.
pub const DEPENDS: Depends = Depends { data: true, tf: true, light: true, camera: false, clip: true };

/// Below this transmittance the chaining of segments stops (the light left out is less than
/// this fraction of `I_0`).
pub const MIN_TRANSMITTANCE: f32 = 1e-6;
/// Most lights [`GlpParams::validate`] accepts.
pub const MAX_LIGHTS: usize = 64;
/// Shortest segment length in voxels.
pub const MIN_SEGMENT: f64 = 0.25;
/// Longest segment length in voxels.
pub const MAX_SEGMENT: f64 = 256.0;
/// Most samples per segment (and per scattering direction).
pub const MAX_SAMPLES: usize = 1024;
/// Smallest sample spacing in voxels (segment length / samples, and `(R_Ω − a)/M_s`).
pub const MIN_SPACING: f64 = 1.0 / 64.0;
/// Most voxels along an axis of an explicit light grid.
pub const MAX_LIGHT_DIM: usize = 4096;
/// Most scattering directions.
pub const MAX_DIRECTIONS: usize = 4096;
/// Largest scattering radius in voxels.
pub const MAX_RADIUS: f64 = 256.0;

/// Where a light is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LightSource {
    /// A light at infinity: `toward` points from the volume toward the light, in world (LPS)
    /// coordinates; any length > 0 (it is normalised).
    Directional {
        /// The direction toward the light.
        toward: [f64; 3],
    },
    /// A light at a world (LPS) position, inside or outside the volume's box.
    Point {
        /// The light's position.
        position: [f64; 3],
    },
}

/// One light: where it is, its colour and its intensity `I_0`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GlpLight {
    /// Directional or point.
    pub source: LightSource,
    /// RGB colour, each ≥ 0.
    pub color: [f64; 3],
    /// `I_0` ≥ 0: the light arriving where nothing attenuates is `I_0 · color`.
    pub intensity: f64,
}

impl GlpLight {
    /// A white directional light of intensity 1 toward world direction `toward`.
    pub fn directional(toward: [f64; 3]) -> GlpLight {
        GlpLight { source: LightSource::Directional { toward }, color: [1.0; 3], intensity: 1.0 }
    }

    /// A white point light of intensity 1 at world position `position`.
    pub fn point(position: [f64; 3]) -> GlpLight {
        GlpLight { source: LightSource::Point { position }, color: [1.0; 3], intensity: 1.0 }
    }

    /// The same light with colour `color` and intensity `intensity`.
    pub fn with(self, color: [f64; 3], intensity: f64) -> GlpLight {
        GlpLight { color, intensity, ..self }
    }

    /// `I_0 · color`.
    pub fn radiance(&self) -> [f64; 3] {
        self.color.map(|c| c * self.intensity)
    }

    fn validate(&self, k: usize) -> Result<()> {
        let bad = |m: String| Err(CoreError::InvalidParameter(format!("GLP light {k}: {m}")));
        match self.source {
            LightSource::Directional { toward } => {
                let len2: f64 = toward.iter().map(|v| v * v).sum();
                if !(toward.iter().all(|v| v.is_finite()) && len2 > 1e-24) {
                    return bad(format!("direction {toward:?} must be finite and non-zero"));
                }
            }
            LightSource::Point { position } => {
                if !position.iter().all(|v| v.is_finite()) {
                    return bad(format!("position {position:?} must be finite"));
                }
            }
        }
        if !self.color.iter().all(|c| c.is_finite() && *c >= 0.0) {
            return bad(format!("colour {:?} must be finite and ≥ 0", self.color));
        }
        if !(self.intensity.is_finite() && self.intensity >= 0.0) {
            return bad(format!("intensity {} must be finite and ≥ 0", self.intensity));
        }
        Ok(())
    }
}

/// First-order scattering: the direct light gathered over a neighbourhood, LAO-style.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GlpScattering {
    /// `R_Ω`: the radius of the neighbourhood, in voxels of the smallest spacing.
    pub radius: f64,
    /// `I_bias`: added to the scattered light everywhere (every channel).
    pub bias: f64,
    /// `K`: directions ([`crate::illum::lao::directions`]).
    pub directions: usize,
    /// `M_s`: samples per direction.
    pub samples: usize,
    /// `a`: the start offset in voxels.
    pub offset: f64,
}

impl Default for GlpScattering {
    /// R_Ω = 16, I_bias = 0, K = 16, M_s = 16, a = 1 (the LAO defaults).
    fn default() -> Self {
        GlpScattering { radius: 16.0, bias: 0.0, directions: 16, samples: 16, offset: 1.0 }
    }
}

impl GlpScattering {
    /// `Δ_s = (R_Ω − a)/M_s`.
    pub fn spacing(&self) -> f64 {
        (self.radius - self.offset) / self.samples as f64
    }

    /// The distance of sample `m` from the point: `a + (m + ½)·Δ_s`.
    pub fn sample_distance(&self, m: usize) -> f64 {
        self.offset + (m as f64 + 0.5) * self.spacing()
    }

    /// The `M_s` that puts the samples about one light voxel apart, `⌈(R_Ω − a)/h⌉`, `h` the
    /// light voxel's shortest edge in voxels of the smallest spacing
    /// ([`GlpParams::light_voxel_length`]). Finer sampling than the light grid resolves adds
    /// little here: the gathered direct light is interpolated from that grid, and the
    /// attenuation between samples is corrected to `Δ_s` (TECHNIQUES.md §0). It is what
    /// `lumivol --glp-scatter-samples` defaults to; `glp_bench --light-change --gather`
    /// measures its error against `M_s = 16`.
    pub fn samples_per_light_voxel(&self, h: f64) -> usize {
        let m = ((self.radius - self.offset) / h).ceil();
        if m.is_finite() {
            (m as usize).clamp(1, MAX_SAMPLES)
        } else {
            1
        }
    }

    fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(CoreError::InvalidParameter(format!("GLP scattering {m}")));
        if !(1..=MAX_DIRECTIONS).contains(&self.directions) {
            return bad(format!("directions {} must be between 1 and {MAX_DIRECTIONS}", self.directions));
        }
        if !(1..=MAX_SAMPLES).contains(&self.samples) {
            return bad(format!("samples {} must be between 1 and {MAX_SAMPLES}", self.samples));
        }
        if !(self.offset.is_finite() && self.offset >= 0.0) {
            return bad(format!("offset {} must be a finite number ≥ 0", self.offset));
        }
        if !(self.radius.is_finite() && self.radius > self.offset && self.radius <= MAX_RADIUS) {
            return bad(format!(
                "radius {} must be greater than the offset {} and at most {MAX_RADIUS} voxels",
                self.radius, self.offset
            ));
        }
        if !(self.bias.is_finite() && self.bias >= 0.0) {
            return bad(format!("bias {} must be a finite number ≥ 0", self.bias));
        }
        if self.spacing() < MIN_SPACING {
            return bad(format!(
                "sample spacing {:.5} voxels is below 1/64: use fewer samples",
                self.spacing()
            ));
        }
        Ok(())
    }
}

/// The parameters of global light propagation (Hernell et al. 2008).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GlpParams {
    /// The lights (at least one); their light adds.
    pub lights: Vec<GlpLight>,
    /// `L`: the segment length in voxels of the smallest spacing.
    pub segment_length: f64,
    /// `M`: samples per segment (spacing `Δ = L/M`).
    pub samples: usize,
    /// The light grid's resolution relative to the data (unless `light_dims` is set).
    pub resolution: Resolution,
    /// An explicit light grid size (each ≥ 2), replacing `resolution`.
    pub light_dims: Option<[usize; 3]>,
    /// First-order scattering; `None`: direct light only.
    pub scattering: Option<GlpScattering>,
}

impl Default for GlpParams {
    /// One white directional light from above (+z, superior), L = 16, M = 16, half
    /// resolution, no scattering.
    fn default() -> Self {
        GlpParams {
            lights: vec![GlpLight::directional([0.0, 0.0, 1.0])],
            segment_length: 16.0,
            samples: 16,
            resolution: Resolution::Half,
            light_dims: None,
            scattering: None,
        }
    }
}

impl GlpParams {
    /// Checks the parameters: 1 to 64 valid lights (finite, non-zero directions, finite
    /// positions, colour and intensity ≥ 0), 1/4 ≤ L ≤ 256, 1 ≤ M ≤ 1024, `L/M ≥ 1/64`, an
    /// explicit light grid of 2 … 4096 voxels per axis, and valid scattering parameters.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(CoreError::InvalidParameter(m));
        if self.lights.is_empty() || self.lights.len() > MAX_LIGHTS {
            return bad(format!("GLP needs 1 to {MAX_LIGHTS} lights, got {}", self.lights.len()));
        }
        for (k, l) in self.lights.iter().enumerate() {
            l.validate(k)?;
        }
        let l = self.segment_length;
        if !(l.is_finite() && (MIN_SEGMENT..=MAX_SEGMENT).contains(&l)) {
            return bad(format!(
                "GLP segment length {l} must be between {MIN_SEGMENT} and {MAX_SEGMENT} voxels"
            ));
        }
        if !(1..=MAX_SAMPLES).contains(&self.samples) {
            return bad(format!(
                "GLP samples per segment {} must be between 1 and {MAX_SAMPLES}",
                self.samples
            ));
        }
        if self.spacing() < MIN_SPACING {
            return bad(format!(
                "GLP sample spacing segment length/samples = {:.5} voxels is below 1/64: use fewer samples",
                self.spacing()
            ));
        }
        if let Some(d) = self.light_dims {
            if d.iter().any(|&m| !(2..=MAX_LIGHT_DIM).contains(&m)) {
                return bad(format!(
                    "GLP light grid {d:?} must have 2 to {MAX_LIGHT_DIM} voxels along every axis"
                ));
            }
        }
        if let Some(s) = &self.scattering {
            s.validate()?;
        }
        Ok(())
    }

    /// `Δ = L/M`: the distance between samples of a segment, in voxels.
    pub fn spacing(&self) -> f64 {
        self.segment_length / self.samples as f64
    }

    /// The light grid's dimensions for data of `dims` (every dimension ≥ 2): `light_dims` if
    /// set, else [`Resolution::dims`].
    pub fn grid_dims(&self, dims: [usize; 3]) -> Result<[usize; 3]> {
        let m = self.resolution.dims(dims)?;
        Ok(self.light_dims.unwrap_or(m))
    }

    /// The shortest edge of a light voxel for data of `dims` with `spacing`, in voxels of the
    /// smallest spacing (the unit of `R_Ω` and the segment length): `min_i r_i·spacing_i /
    /// min(spacing)`, `r_i = (n_i − 1)/(m_i − 1)`.
    pub fn light_voxel_length(&self, dims: [usize; 3], spacing: [f64; 3]) -> Result<f64> {
        let m = self.grid_dims(dims)?;
        let unit = spacing.iter().copied().fold(f64::INFINITY, f64::min);
        let h = (0..3)
            .map(|i| (dims[i].max(2) - 1) as f64 / (m[i].max(2) - 1) as f64 * spacing[i] / unit)
            .fold(f64::INFINITY, f64::min);
        if h.is_finite() && h > 0.0 {
            Ok(h)
        } else {
            Err(CoreError::InvalidParameter(format!("GLP: spacing {spacing:?} must be finite and > 0")))
        }
    }

    /// The light grid's geometry for data of `dims` with `geometry`: the same origin and axes,
    /// the spacing scaled by `(n − 1)/(m − 1)` so that it covers the data's box.
    pub fn grid_geometry(&self, dims: [usize; 3], geometry: &Geometry) -> Result<Geometry> {
        Ok(super::covering_geometry(dims, self.grid_dims(dims)?, geometry))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_per_light_voxel_put_the_samples_a_light_voxel_apart() {
        let p = GlpParams::default();
        // Half resolution of 257³: light voxels of exactly 2 voxels; of 256³: 255/128.
        assert_eq!(p.light_voxel_length([257; 3], [1.0; 3]).unwrap(), 2.0);
        assert_eq!(p.light_voxel_length([256; 3], [1.0; 3]).unwrap(), 255.0 / 128.0);
        // Anisotropic: the shortest edge in units of the smallest spacing.
        assert_eq!(p.light_voxel_length([257, 257, 129], [1.0, 1.0, 4.0]).unwrap(), 2.0);
        assert!(p.light_voxel_length([257; 3], [0.0, 1.0, 1.0]).is_err());
        let s = GlpScattering { radius: 8.0, ..Default::default() };
        assert_eq!(s.samples_per_light_voxel(2.0), 4); // ⌈7/2⌉
        assert_eq!(s.samples_per_light_voxel(7.0), 1);
        assert_eq!(s.samples_per_light_voxel(0.001), MAX_SAMPLES);
        assert_eq!(s.samples_per_light_voxel(f64::NAN), 1);
    }

    #[test]
    fn defaults_validate_and_round_trip() {
        let p = GlpParams::default();
        p.validate().unwrap();
        assert_eq!(p.spacing(), 1.0);
        let back: GlpParams = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
        let partial: GlpParams = serde_json::from_str(
            r#"{"segment_length": 8, "lights": [{"source": {"point": {"position": [1, 2, 3]}},
                "color": [1, 0.5, 0], "intensity": 2}], "scattering": {"radius": 8}}"#,
        )
        .unwrap();
        assert_eq!(partial.segment_length, 8.0);
        assert_eq!(partial.lights[0].radiance(), [2.0, 1.0, 0.0]);
        assert_eq!(partial.scattering.unwrap().directions, 16);
        partial.validate().unwrap();
    }

    #[test]
    fn bad_parameters_are_errors() {
        let p = GlpParams::default();
        let s = GlpScattering::default();
        let light = GlpLight::directional([1.0, 0.0, 0.0]);
        for bad in [
            GlpParams { lights: vec![], ..p.clone() },
            GlpParams { lights: vec![GlpLight::directional([0.0; 3])], ..p.clone() },
            GlpParams { lights: vec![GlpLight::point([f64::NAN, 0.0, 0.0])], ..p.clone() },
            GlpParams { lights: vec![light.with([1.0, -1.0, 0.0], 1.0)], ..p.clone() },
            GlpParams { lights: vec![light.with([1.0; 3], f64::INFINITY)], ..p.clone() },
            GlpParams { segment_length: 0.0, ..p.clone() },
            GlpParams { segment_length: f64::NAN, ..p.clone() },
            GlpParams { segment_length: 1000.0, ..p.clone() },
            GlpParams { samples: 0, ..p.clone() },
            GlpParams { samples: 1024, segment_length: 4.0, ..p.clone() },
            GlpParams { light_dims: Some([32, 1, 32]), ..p.clone() },
            GlpParams { scattering: Some(GlpScattering { directions: 0, ..s }), ..p.clone() },
            GlpParams { scattering: Some(GlpScattering { radius: 0.5, ..s }), ..p.clone() },
            GlpParams { scattering: Some(GlpScattering { bias: -0.1, ..s }), ..p.clone() },
            GlpParams { scattering: Some(GlpScattering { samples: 0, ..s }), ..p.clone() },
        ] {
            let e = bad.validate();
            assert!(matches!(e, Err(CoreError::InvalidParameter(_))), "{bad:?}");
        }
    }

    #[test]
    fn light_grid_covers_the_data_box() {
        let p = GlpParams { light_dims: Some([32, 32, 16]), ..Default::default() };
        assert_eq!(p.grid_dims([256, 256, 128]).unwrap(), [32, 32, 16]);
        let g = Geometry::with_spacing(glam::DVec3::new(0.5, 1.0, 2.0));
        let lg = p.grid_geometry([256, 256, 128], &g).unwrap();
        let last = lg.index_to_world(glam::DVec3::new(31.0, 31.0, 15.0));
        assert!((last - g.index_to_world(glam::DVec3::new(255.0, 255.0, 127.0))).length() < 1e-9);
        let half = GlpParams::default();
        assert_eq!(half.grid_dims([9, 9, 4]).unwrap(), Resolution::Half.dims([9, 9, 4]).unwrap());
        assert!(half.grid_dims([9, 1, 4]).is_err());
    }

    #[test]
    fn glp_depends_on_lights_not_on_the_camera() {
        assert!(!DEPENDS.invalidated_by(Depends { camera: true, ..Default::default() }));
        for change in [
            Depends { light: true, ..Default::default() },
            Depends { tf: true, ..Default::default() },
            Depends { data: true, ..Default::default() },
        ] {
            assert!(DEPENDS.invalidated_by(change));
        }
    }
}
