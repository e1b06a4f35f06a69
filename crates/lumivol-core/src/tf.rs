//! 1D transfer functions τ: piecewise-linear colour, opacity and emission over the data's own
//! values, and their lookup tables with opacity corrected for the step size.
//!
//! Opacity correction (TECHNIQUES.md §0, Engel et al. "Real-Time Volume Graphics" eq. 1.17):
//! the opacity `α_ref` a user sets is the opacity of a slab one reference length thick
//! (Δ_ref = one voxel of the smallest spacing, VTK's "scalar opacity unit distance"); a sample
//! taken every Δ voxels uses `α_Δ = 1 − (1 − α_ref)^(Δ/Δ_ref)`, so the picture does not change
//! when the step does.
//!
//! The JSON format (ours): `{"name": "...", "space": "value" | "normalized",
//! "color": [[x, r, g, b], …], "opacity": [[x, a], …], "emission": [[x, e], …]}` with `x` a
//! data value (Hounsfield units for CT) or, in `"normalized"` space, a fraction of the data's
//! value range. ParaView's preset JSON (`"RGBPoints"`, `"Points"`) is imported by
//! [`TransferFunction::from_paraview_json`].

use crate::error::{CoreError, Result};
use crate::volume::{Range, Rescale};
use serde::{Deserialize, Serialize};

/// How the `x` of the control points is read.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TfSpace {
    /// Data values (after rescale).
    #[default]
    Value,
    /// Fractions of the data's value range, 0 at its minimum, 1 at its maximum.
    Normalized,
}

/// A 1D transfer function: colour, opacity and emission control points.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransferFunction {
    /// A name for menus and messages.
    #[serde(default)]
    pub name: String,
    /// How the `x` of the points is read.
    #[serde(default)]
    pub space: TfSpace,
    /// `[x, r, g, b]`, colours in 0..1.
    #[serde(default)]
    pub color: Vec<[f64; 4]>,
    /// `[x, α]`, α in 0..1 per reference length (one voxel).
    pub opacity: Vec<[f64; 2]>,
    /// `[x, c_E]`, emission ≥ 0 (Hernell 2007's emissive term; 0 when absent).
    #[serde(default)]
    pub emission: Vec<[f64; 2]>,
}

/// Piecewise-linear interpolation of `(x, y)` points sorted by x, clamped at the ends.
fn lerp_points<const N: usize>(pts: &[[f64; N]], x: f64, k: usize) -> f64 {
    match pts {
        [] => 0.0,
        [p] => p[k],
        _ => {
            if x <= pts[0][0] {
                return pts[0][k];
            }
            let last = pts[pts.len() - 1];
            if x >= last[0] {
                return last[k];
            }
            let i = pts.partition_point(|p| p[0] <= x);
            let (a, b) = (pts[i - 1], pts[i]);
            let w = b[0] - a[0];
            if w <= 0.0 {
                return b[k];
            }
            let t = (x - a[0]) / w;
            a[k] + t * (b[k] - a[k])
        }
    }
}

impl TransferFunction {
    /// Parses our JSON format and validates it.
    pub fn from_json_str(s: &str) -> Result<TransferFunction> {
        let tf: TransferFunction = serde_json::from_str(s)?;
        tf.validated()
    }

    /// Our JSON format, pretty-printed.
    pub fn to_json_string(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Imports a ParaView transfer-function preset: a JSON object or an array of them (the
    /// first with `RGBPoints` or `Points` is taken, or the one named `name`), with
    /// `"RGBPoints": [x, r, g, b, …]` and `"Points": [x, α, midpoint, sharpness, …]` (the
    /// midpoint and sharpness are ignored: linear ramps). A preset without opacity points
    /// gets a linear ramp from 0 to 1 over the colour range.
    pub fn from_paraview_json(s: &str, name: Option<&str>) -> Result<TransferFunction> {
        let v: serde_json::Value = serde_json::from_str(s)?;
        let list: Vec<&serde_json::Value> = match &v {
            serde_json::Value::Array(a) => a.iter().collect(),
            o => vec![o],
        };
        let has_points = |o: &&&serde_json::Value| o.get("RGBPoints").is_some() || o.get("Points").is_some();
        let chosen = match name {
            Some(n) => list.iter().find(|o| o.get("Name").and_then(|x| x.as_str()) == Some(n)),
            None => list.iter().find(has_points),
        }
        .ok_or_else(|| {
            CoreError::InvalidTransferFunction(match name {
                Some(n) => format!("no ParaView preset named {n:?}"),
                None => "no ParaView preset with RGBPoints or Points".into(),
            })
        })?;
        let nums = |key: &str| -> Result<Vec<f64>> {
            match chosen.get(key) {
                None => Ok(vec![]),
                Some(serde_json::Value::Array(a)) => a
                    .iter()
                    .map(|x| {
                        x.as_f64().ok_or_else(|| {
                            CoreError::InvalidTransferFunction(format!("{key} holds a non-number"))
                        })
                    })
                    .collect(),
                Some(_) => Err(CoreError::InvalidTransferFunction(format!("{key} is not an array"))),
            }
        };
        let rgb = nums("RGBPoints")?;
        let pts = nums("Points")?;
        if rgb.len() % 4 != 0 {
            return Err(CoreError::InvalidTransferFunction("RGBPoints length is not a multiple of 4".into()));
        }
        if pts.len() % 4 != 0 {
            return Err(CoreError::InvalidTransferFunction("Points length is not a multiple of 4".into()));
        }
        let color: Vec<[f64; 4]> = rgb.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
        let mut opacity: Vec<[f64; 2]> = pts.chunks_exact(4).map(|c| [c[0], c[1]]).collect();
        if opacity.is_empty() {
            if let (Some(a), Some(b)) = (color.first(), color.last()) {
                opacity = vec![[a[0], 0.0], [b[0], 1.0]];
            }
        }
        let tf = TransferFunction {
            name: chosen.get("Name").and_then(|x| x.as_str()).unwrap_or("paraview").to_string(),
            space: TfSpace::Value,
            color,
            opacity,
            emission: vec![],
        };
        tf.validated()
    }

    /// Parses either format: ParaView's when the text has `RGBPoints` or `Points` keys, else ours.
    pub fn from_any_json(s: &str) -> Result<TransferFunction> {
        if s.contains("\"RGBPoints\"") || s.contains("\"Points\"") {
            Self::from_paraview_json(s, None)
        } else {
            Self::from_json_str(s)
        }
    }

    /// Checks the points (at least one opacity point, finite, colours and opacities in 0..1,
    /// emission ≥ 0) and sorts them by x.
    pub fn validated(mut self) -> Result<TransferFunction> {
        let bad = |m: String| Err(CoreError::InvalidTransferFunction(m));
        if self.opacity.is_empty() {
            return bad(format!("transfer function {:?} has no opacity points", self.name));
        }
        for p in &self.color {
            if p.iter().any(|v| !v.is_finite()) || p[1..].iter().any(|&c| !(0.0..=1.0).contains(&c)) {
                return bad(format!("colour point {p:?} must be finite with r, g, b in 0..1"));
            }
        }
        for p in &self.opacity {
            if !p[0].is_finite() || !(0.0..=1.0).contains(&p[1]) {
                return bad(format!("opacity point {p:?} must be finite with α in 0..1"));
            }
        }
        for p in &self.emission {
            if !p[0].is_finite() || !p[1].is_finite() || p[1] < 0.0 {
                return bad(format!("emission point {p:?} must be finite and ≥ 0"));
            }
        }
        self.color.sort_by(|a, b| a[0].total_cmp(&b[0]));
        self.opacity.sort_by(|a, b| a[0].total_cmp(&b[0]));
        self.emission.sort_by(|a, b| a[0].total_cmp(&b[0]));
        Ok(self)
    }

    /// The same function with normalised points turned into data values over `range`.
    pub fn resolved(&self, range: Range) -> TransferFunction {
        let mut tf = self.clone();
        if tf.space == TfSpace::Normalized {
            let map = |x: f64| range.min + x * (range.max - range.min);
            tf.color.iter_mut().for_each(|p| p[0] = map(p[0]));
            tf.opacity.iter_mut().for_each(|p| p[0] = map(p[0]));
            tf.emission.iter_mut().for_each(|p| p[0] = map(p[0]));
            tf.space = TfSpace::Value;
        }
        tf
    }

    /// Colour at data value `x` (white when there are no colour points).
    pub fn color_at(&self, x: f64) -> [f64; 3] {
        if self.color.is_empty() {
            return [1.0; 3];
        }
        [lerp_points(&self.color, x, 1), lerp_points(&self.color, x, 2), lerp_points(&self.color, x, 3)]
    }

    /// Opacity per reference length at data value `x`.
    pub fn opacity_at(&self, x: f64) -> f64 {
        lerp_points(&self.opacity, x, 1)
    }

    /// Emission at data value `x`.
    pub fn emission_at(&self, x: f64) -> f64 {
        lerp_points(&self.emission, x, 1)
    }
}

/// Opacity for a step of `step` reference lengths: `α_Δ = 1 − (1 − α)^Δ` (TECHNIQUES.md §0).
#[inline]
pub fn correct_opacity(alpha: f32, step: f32) -> f32 {
    if alpha >= 1.0 {
        1.0
    } else {
        1.0 - (1.0 - alpha).powf(step)
    }
}

/// Number of entries of a [`TfLut`].
pub const TF_LUT_SIZE: usize = 4096;

/// A transfer function baked over a volume's raw value range, indexed by raw value.
///
/// Entry `i` holds τ at raw value `raw_min + i / scale`; `rgba[i]` is colour and the opacity
/// per reference length (uncorrected), `emission[i]` c_E. [`TfLut::for_step`] gives the
/// table a ray caster uses at one step size.
#[derive(Debug, Clone, PartialEq)]
pub struct TfLut {
    /// Smallest raw value covered.
    pub raw_min: f32,
    /// Entries per raw unit: index = (raw − raw_min) · scale.
    pub scale: f32,
    /// `[r, g, b, α_ref]` per entry.
    pub rgba: Vec<[f32; 4]>,
    /// c_E per entry.
    pub emission: Vec<f32>,
    /// `nonzero_prefix[i]` = number of entries below `i` with α > 0 (for O(1) brick tests).
    nonzero_prefix: Vec<u32>,
}

impl TfLut {
    /// Bakes `tf` over raw values `raw` of a volume with value rescale `rescale`.
    pub fn new(tf: &TransferFunction, raw: Range, rescale: Rescale, value_range: Range) -> Result<TfLut> {
        let tf = tf.resolved(value_range).validated()?;
        let n = TF_LUT_SIZE;
        let span = (raw.max - raw.min).max(1e-12);
        let scale = ((n - 1) as f64 / span) as f32;
        let mut rgba = Vec::with_capacity(n);
        let mut emission = Vec::with_capacity(n);
        for i in 0..n {
            let r = raw.min + span * i as f64 / (n - 1) as f64;
            let v = rescale.apply(r);
            let c = tf.color_at(v);
            rgba.push([c[0] as f32, c[1] as f32, c[2] as f32, tf.opacity_at(v) as f32]);
            emission.push(tf.emission_at(v) as f32);
        }
        let mut nonzero_prefix = Vec::with_capacity(n + 1);
        let mut acc = 0u32;
        nonzero_prefix.push(0);
        for e in &rgba {
            acc += (e[3] > 0.0) as u32;
            nonzero_prefix.push(acc);
        }
        Ok(TfLut { raw_min: raw.min as f32, scale, rgba, emission, nonzero_prefix })
    }

    /// Bakes `tf` over the raw values of `vol`, as every renderer and pass does.
    pub fn for_volume(tf: &TransferFunction, vol: &crate::volume::Volume) -> Result<TfLut> {
        TfLut::new(tf, vol.raw_range(), vol.rescale, vol.value_range())
    }

    /// [`TfLut::for_volume`] of a volume known without its voxels (a streamed one).
    pub fn for_info(tf: &TransferFunction, info: &crate::volume::VolumeInfo) -> Result<TfLut> {
        TfLut::new(tf, info.raw_range, info.rescale, info.value_range())
    }

    /// The entry index of a raw value (clamped).
    #[inline(always)]
    pub fn index(&self, raw: f32) -> usize {
        let i = ((raw - self.raw_min) * self.scale + 0.5) as i32;
        i.clamp(0, (self.rgba.len() - 1) as i32) as usize
    }

    /// True if any raw value in `[lo, hi]` maps to a non-zero opacity.
    pub fn any_opaque(&self, lo: f32, hi: f32) -> bool {
        let (a, b) = (self.index(lo), self.index(hi));
        self.nonzero_prefix[b + 1] > self.nonzero_prefix[a]
    }

    /// The table with opacity corrected for a step of `step` reference lengths and colour
    /// premultiplied by it: entry = `[α_Δ·r, α_Δ·g, α_Δ·b, α_Δ]`.
    pub fn for_step(&self, step: f32) -> Vec<[f32; 4]> {
        self.rgba
            .iter()
            .map(|e| {
                let a = correct_opacity(e[3], step);
                [e[0] * a, e[1] * a, e[2] * a, a]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> TransferFunction {
        TransferFunction {
            name: "t".into(),
            space: TfSpace::Value,
            color: vec![[0.0, 0.0, 0.0, 0.0], [10.0, 1.0, 0.5, 0.0]],
            opacity: vec![[0.0, 0.0], [10.0, 1.0]],
            emission: vec![],
        }
    }

    #[test]
    fn piecewise_linear_and_clamped() {
        let tf = ramp();
        assert_eq!(tf.opacity_at(5.0), 0.5);
        assert_eq!(tf.opacity_at(-3.0), 0.0);
        assert_eq!(tf.opacity_at(30.0), 1.0);
        assert_eq!(tf.color_at(5.0), [0.5, 0.25, 0.0]);
        assert_eq!(tf.emission_at(5.0), 0.0);
    }

    #[test]
    fn no_points_is_an_error() {
        let e = TransferFunction::from_json_str(r#"{"opacity": []}"#).unwrap_err();
        assert!(e.to_string().contains("no opacity points"), "{e}");
        assert!(TransferFunction::from_json_str(r#"{"opacity": [[0, 1.5]]}"#).is_err());
        assert!(TransferFunction::from_json_str("not json").is_err());
    }

    #[test]
    fn json_round_trip() {
        let tf = ramp();
        let back = TransferFunction::from_json_str(&tf.to_json_string()).unwrap();
        assert_eq!(tf, back);
    }

    #[test]
    fn paraview_preset_import() {
        let pv = r#"[{"ColorSpace":"RGB","Name":"Bone","RGBPoints":[-1000,0,0,0, 500,1,1,0.9],
                     "Points":[-1000,0,0.5,0, 200,0,0.5,0, 1000,0.8,0.5,0]}]"#;
        let tf = TransferFunction::from_paraview_json(pv, None).unwrap();
        assert_eq!(tf.name, "Bone");
        assert_eq!(tf.opacity.len(), 3);
        assert!((tf.opacity_at(600.0) - 0.4).abs() < 1e-12);
        assert_eq!(tf.color_at(500.0), [1.0, 1.0, 0.9]);
        assert!(TransferFunction::from_paraview_json(r#"{"RGBPoints":[1,2,3]}"#, None).is_err());
        assert!(TransferFunction::from_any_json(pv).is_ok());
    }

    #[test]
    fn opacity_correction_composes() {
        // Two half steps must attenuate exactly like one full step: (1-α_½)² = 1-α.
        let a = 0.3f32;
        let h = correct_opacity(a, 0.5);
        assert!(((1.0 - h) * (1.0 - h) - (1.0 - a)).abs() < 1e-6);
    }

    #[test]
    fn lut_brick_test_is_exact() {
        let tf = TransferFunction { opacity: vec![[0.0, 0.0], [100.0, 0.0], [101.0, 1.0]], ..ramp() };
        let raw = Range { min: 0.0, max: 255.0 };
        let lut = TfLut::new(&tf, raw, Rescale::default(), raw).unwrap();
        assert!(!lut.any_opaque(0.0, 99.0));
        assert!(lut.any_opaque(0.0, 102.0));
        assert!(lut.any_opaque(150.0, 160.0));
    }

    #[test]
    fn normalized_space_resolves_over_range() {
        let tf =
            TransferFunction { space: TfSpace::Normalized, opacity: vec![[0.0, 0.0], [1.0, 1.0]], ..ramp() };
        let r = tf.resolved(Range { min: -1000.0, max: 1000.0 });
        assert_eq!(r.opacity_at(0.0), 0.5);
    }
}
