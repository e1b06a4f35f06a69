//! Dynamic ambient occlusion with colour bleeding (DAO): Ropinski, Meyer-Spradow, Diepenbrock,
//! Mensmann and Hinrichs, "Interactive Volume Rendering with Dynamic Ambient Occlusion and
//! Color Bleeding", Computer Graphics Forum 27(2) (Eurographics 2008) (TECHNIQUES.md §2).
//!
//! ## What is computed
//! Once per data set (independent of τ, [`PRECOMP_DEPENDS`]): for every voxel `x` the local
//! histogram of the values around it, over the sphere `S_r(x)` of radius `r`,
//!
//! ```text
//! LH_k(x) = Σ_{x̃ ∈ S_r(x), x̃ ≠ x} f_dist(|x − x̃|) · g(f(x̃), k)                 (Ropinski eq. 1)
//! ```
//!
//! - Distances are world distances in reference lengths (voxels of the smallest spacing, the
//!   unit of τ's opacity): `S_r(x)` is a sphere in world space, an ellipsoid of voxels for
//!   anisotropic data. Voxels outside the data's box are not counted (no material there).
//! - `g(v, k) = 1` if raw value `v` falls in fine bin `k` of `n = 2^b` equal bins over the
//!   volume's raw range ([`fine_bin`]), else 0.
//! - `f_dist` is [`Falloff`]: constant, linear to zero at the rim, or `1/d²`.
//!
//! The `n` fine bins are *packed* into `j` bins by iterative splitting of the value range
//! (Ropinski §4.1): starting from one interval of all fine bins, the interval with the largest
//! mass `½·count/V + ½·width/n` (voxel share plus range share, so that both common values and
//! wide value ranges get resolution) is split where its mass is halved, until there are `j`.
//! Each voxel's packed histogram is then replaced by the nearest of `m` code words (vector
//! quantisation, Ropinski §4.2); only a cluster id per voxel is kept.
//!
//! On every τ change (`DEPENDS`: data and τ), per cluster `c` with code word `LH^c`:
//!
//! ```text
//! O_env = 1/N · Σ_j τ_α(j) · LH_j^c                                                 (Ropinski eq. 3)
//! E_env = 1/N · Σ_j τ_α(j) · τ_rgb(j) · LH_j^c                                      (Ropinski eq. 4)
//! I_rgb = clamp(1 − O_env, 0, 1) + β · E_env
//! ```
//!
//! - `N = W/2` with `W = Σ_{x̃ ∈ S_r, x̃ ≠ x} f_dist` the weight of the whole sphere: for a
//!   constant `f_dist`, `W` is the voxel count of the sphere ≈ `4/3·πr³` and `N ≈ ⅔πr³`, the
//!   paper's normaliser (half the sphere: a voxel on a flat opaque surface has `O_env ≈ 1`).
//! - `τ_α(j)` is τ's opacity per reference length as the LAO pass takes it (`TfLut::rgba[·][3]`,
//!   uncorrected: a voxel is one reference length), and `τ_α(j)·τ_rgb(j)` the premultiplied
//!   colour; over a packed bin both are the means over its fine bins weighted by the data's
//!   global histogram, a fine bin's value the mean of τ over its value interval.
//! - A fully transparent τ gives `O_env = E_env = 0` and `I = 1`. A fully opaque τ gives
//!   `O_env = Σ_j LH_j / N`, the normalised weight sum: 2 deep inside the data, less near its
//!   border, so `1 − O_env` is clamped at 0 (fully occluded) — the clamp is what keeps
//!   `I ≥ 0`. `β·E_env` adds the light bled from coloured neighbours; `I_rgb` multiplies the
//!   sample's colour (`Shading::Dao`: `rgb = c_rgb ⊙ I_rgb`).
//!
//! ## The cache file (version [`CACHE_VERSION`])
//! The preprocessing result is stored beside the key it was made for, all numbers
//! little-endian, in this order:
//!
//! | bytes | field |
//! |---|---|
//! | 8 | magic [`CACHE_MAGIC`] `b"LUMIVDAO"` |
//! | 4 | version u32 = [`CACHE_VERSION`] |
//! | 8 | key: data checksum u64 ([`CacheKey::data`]) |
//! | 8 + 5·4 | key: radius f64, bits, packed bins, code words, falloff code, training samples (u32 each) |
//! | 3·4 | dims u32 |
//! | 15·8 | geometry: spacing, origin (3 f64 each), direction (9 f64, column-major) |
//! | 2·8 | the raw value range (min, max f64), which the fine bins divide |
//! | 8 | `W`, the sphere's weight sum, f64 |
//! | 4 + n·8 + n·2 | `n`, the global histogram (u64 per fine bin), the packing map (u16 packed bin per fine bin) |
//! | 4 + c·j·4 | `c` clusters (≤ m), the code book (f32 `LH_j/W` per cluster and packed bin) |
//! | V·2 | cluster id per voxel (u16, x fastest) |
//! | 8 | checksum u64 of every byte before it ([`checksum_words`]) |
//!
//! A file whose key differs from the expected one is a cache miss; a file that is short, has
//! another magic or version, a wrong checksum or inconsistent fields is an error.
//!
//! The data checksum hashes, with [`checksum_words`]' mixing, the dims, the scalar type, the
//! rescale, the geometry (as f64 bit patterns) and every raw voxel value as an f64 bit pattern.

use crate::error::{CoreError, Result};
use crate::illum::Depends;
use crate::volume::Range;
use serde::{Deserialize, Serialize};

/// What the preprocessing (histograms, packing, code book, cluster ids) depends on: the data
/// and the clip (the histograms are of the clipped volume). A τ, light or camera change keeps it.
pub const PRECOMP_DEPENDS: Depends =
    Depends { data: true, tf: false, light: false, camera: false, clip: true };

/// What the DAO volume (the per-τ modulation) depends on: the data, τ and the clip.
pub const DEPENDS: Depends = Depends { data: true, tf: true, light: false, camera: false, clip: true };

/// The cache file's magic bytes.
pub const CACHE_MAGIC: [u8; 8] = *b"LUMIVDAO";
/// The cache file's format version (also bumped when the algorithm's fixed constants change).
pub const CACHE_VERSION: u32 = 1;

/// Largest radius in reference lengths.
pub const MAX_RADIUS: f64 = 64.0;
/// Most histogram bits `b` (`n = 2^b` fine bins).
pub const MAX_BITS: u32 = 12;
/// Most packed bins `j`.
pub const MAX_PACKED_BINS: usize = 256;
/// Most code words `m` (cluster ids are u16).
pub const MAX_CODE_WORDS: usize = 65536;

/// The distance weight `f_dist(d)` of a neighbour at distance `d` (reference lengths).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Falloff {
    /// `f_dist = 1`: every neighbour counts alike.
    #[default]
    Constant,
    /// `f_dist = 1 − d/r`: falling linearly to 0 at the rim.
    Linear,
    /// `f_dist = 1/d²` (`d ≥ 1` for every neighbour, the centre excluded).
    InverseSquare,
}

crate::named_enum!(
    Falloff,
    "falloff",
    [
        (Falloff::Constant, "constant"),
        (Falloff::Linear, "linear"),
        (Falloff::InverseSquare, "inverse-square")
    ]
);

impl Falloff {
    /// `f_dist(d)` for a sphere of radius `r`.
    #[inline]
    pub fn weight(self, d: f64, r: f64) -> f64 {
        match self {
            Falloff::Constant => 1.0,
            Falloff::Linear => (1.0 - d / r).max(0.0),
            Falloff::InverseSquare => 1.0 / (d * d),
        }
    }

    /// The code stored in the cache key: 0, 1, 2.
    pub fn code(self) -> u32 {
        match self {
            Falloff::Constant => 0,
            Falloff::Linear => 1,
            Falloff::InverseSquare => 2,
        }
    }
}

/// The parameters of dynamic ambient occlusion (Ropinski et al. 2008).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DaoParams {
    /// `r`: the radius of the sphere, in reference lengths (voxels of the smallest spacing).
    pub radius: f64,
    /// `b`: histogram bits, `n = 2^b` fine bins over the raw value range.
    pub bits: u32,
    /// `j`: packed bins.
    pub packed_bins: usize,
    /// `m`: code words of the vector quantisation.
    pub code_words: usize,
    /// `f_dist`.
    pub falloff: Falloff,
    /// Voxels sampled to train the code book (all voxels are then assigned).
    pub train_samples: usize,
    /// `β`: the strength of the colour bleeding (per τ, not part of the cache key).
    pub bleeding: f64,
}

impl Default for DaoParams {
    /// r = 16, b = 8 (256 fine bins), j = 16, m = 2048, constant falloff, 262144 training
    /// samples, β = 1.
    fn default() -> Self {
        DaoParams {
            radius: 16.0,
            bits: 8,
            packed_bins: 16,
            code_words: 2048,
            falloff: Falloff::Constant,
            train_samples: 1 << 18,
            bleeding: 1.0,
        }
    }
}

impl DaoParams {
    /// Checks the parameters: 1 ≤ r ≤ 64, 1 ≤ b ≤ 12, 2 ≤ j ≤ min(2^b, 256),
    /// 1 ≤ m ≤ 65536, m ≤ training samples ≤ 2^24, a finite β ≥ 0.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(CoreError::InvalidParameter(m));
        if !(self.radius.is_finite() && (1.0..=MAX_RADIUS).contains(&self.radius)) {
            return bad(format!("DAO radius {} must be between 1 and {MAX_RADIUS} voxels", self.radius));
        }
        if !(1..=MAX_BITS).contains(&self.bits) {
            return bad(format!("DAO histogram bits {} must be between 1 and {MAX_BITS}", self.bits));
        }
        let j_max = self.fine_bins().min(MAX_PACKED_BINS);
        if !(2..=j_max).contains(&self.packed_bins) {
            return bad(format!("DAO packed bins {} must be between 2 and {j_max}", self.packed_bins));
        }
        if !(1..=MAX_CODE_WORDS).contains(&self.code_words) {
            return bad(format!("DAO code words {} must be between 1 and {MAX_CODE_WORDS}", self.code_words));
        }
        if !(self.code_words..=1 << 24).contains(&self.train_samples) {
            return bad(format!(
                "DAO training samples {} must be between the code words ({}) and 2^24",
                self.train_samples, self.code_words
            ));
        }
        if !(self.bleeding.is_finite() && self.bleeding >= 0.0) {
            return bad(format!("DAO colour bleeding β = {} must be a finite number ≥ 0", self.bleeding));
        }
        Ok(())
    }

    /// `n = 2^b`.
    pub fn fine_bins(&self) -> usize {
        1usize << self.bits.min(31)
    }
}

/// The fine bin `k ∈ [0, n)` of raw value `raw`: `⌊(raw − min)/(max − min)·n⌋`, clamped; 0 for
/// a constant volume.
#[inline]
pub fn fine_bin(raw: f64, range: Range, bins: usize) -> usize {
    let span = range.max - range.min;
    if span.is_nan() || span <= 0.0 {
        return 0;
    }
    let k = ((raw - range.min) / span * bins as f64).floor();
    if k <= 0.0 {
        0
    } else {
        (k as usize).min(bins - 1)
    }
}

/// What a cache file must have been made for to be reused: the data's checksum and the
/// preprocessing parameters (β is not among them: it acts per τ).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CacheKey {
    /// The data checksum (see the module documentation).
    pub data: u64,
    /// `r`.
    pub radius: f64,
    /// `b`.
    pub bits: u32,
    /// `j`.
    pub packed_bins: u32,
    /// `m`.
    pub code_words: u32,
    /// [`Falloff::code`].
    pub falloff: u32,
    /// Training samples.
    pub train_samples: u32,
}

impl CacheKey {
    /// The key of parameters `p` for data with checksum `data`.
    pub fn new(data: u64, p: &DaoParams) -> CacheKey {
        CacheKey {
            data,
            radius: p.radius,
            bits: p.bits,
            packed_bins: p.packed_bins as u32,
            code_words: p.code_words as u32,
            falloff: p.falloff.code(),
            train_samples: p.train_samples as u32,
        }
    }
}

/// One mixing step of the checksums: `h ← rotl₂₃((h ⊕ w) · 0x9E3779B97F4A7C15)`.
#[inline(always)]
pub fn checksum_mix(h: u64, w: u64) -> u64 {
    (h ^ w).wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(23)
}

/// The checksum of bytes: starting from `0xCBF29CE484222325`, [`checksum_mix`] of every
/// 8-byte little-endian word (the last one zero-padded), then of the byte length.
pub fn checksum_words(bytes: &[u8]) -> u64 {
    let mut h = 0xCBF2_9CE4_8422_2325u64;
    let mut chunks = bytes.chunks_exact(8);
    for c in &mut chunks {
        let mut a = [0u8; 8];
        a.copy_from_slice(c);
        h = checksum_mix(h, u64::from_le_bytes(a));
    }
    let rest = chunks.remainder();
    if !rest.is_empty() {
        let mut a = [0u8; 8];
        a[..rest.len()].copy_from_slice(rest);
        h = checksum_mix(h, u64::from_le_bytes(a));
    }
    checksum_mix(h, bytes.len() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip() {
        let p = DaoParams::default();
        p.validate().unwrap();
        assert_eq!(p.fine_bins(), 256);
        let back: DaoParams = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
        let partial: DaoParams =
            serde_json::from_str(r#"{"radius": 8, "falloff": "inverse-square"}"#).unwrap();
        assert_eq!((partial.radius, partial.falloff, partial.bits), (8.0, Falloff::InverseSquare, 8));
        for bad in [
            DaoParams { radius: 0.5, ..p },
            DaoParams { radius: f64::NAN, ..p },
            DaoParams { radius: 65.0, ..p },
            DaoParams { bits: 0, ..p },
            DaoParams { bits: 13, ..p },
            DaoParams { packed_bins: 1, ..p },
            DaoParams { bits: 3, packed_bins: 9, ..p },
            DaoParams { code_words: 0, ..p },
            DaoParams { code_words: 70000, ..p },
            DaoParams { train_samples: 100, ..p },
            DaoParams { bleeding: -1.0, ..p },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn fine_bins_cover_the_range() {
        let r = Range { min: -10.0, max: 10.0 };
        assert_eq!(fine_bin(-10.0, r, 4), 0);
        assert_eq!(fine_bin(-5.0, r, 4), 1);
        assert_eq!(fine_bin(4.999, r, 4), 2);
        assert_eq!(fine_bin(10.0, r, 4), 3);
        assert_eq!(fine_bin(3.0, Range { min: 3.0, max: 3.0 }, 4), 0);
        assert_eq!(Falloff::Linear.weight(4.0, 16.0), 0.75);
        assert_eq!(Falloff::InverseSquare.weight(2.0, 16.0), 0.25);
    }

    #[test]
    fn checksums_see_every_byte_and_the_length() {
        let a = checksum_words(b"0123456789");
        assert_ne!(a, checksum_words(b"0123456788"));
        assert_ne!(checksum_words(b"ab"), checksum_words(b"ab\0"));
        assert_eq!(a, checksum_words(b"0123456789"));
    }

    #[test]
    fn preprocessing_survives_tf_changes() {
        assert!(!PRECOMP_DEPENDS.invalidated_by(Depends {
            tf: true,
            camera: true,
            light: true,
            data: false,
            clip: false
        }));
        assert!(DEPENDS.invalidated_by(Depends { tf: true, ..Default::default() }));
    }
}
