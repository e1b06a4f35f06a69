//! Local ambient occlusion (LAO): Hernell, Ljung and Ynnerman, "Efficient Ambient and Emissive
//! Tissue Illumination using Local Occlusion in Multiresolution Volume Rendering", IEEE/EG
//! Volume Graphics 2007 (TECHNIQUES.md §3).
//!
//! For every point `x` of the illumination grid, the ambient light that reaches it through
//! semi-transparent material from `K` directions `d_k`, each integrated over the ray segment
//! from the start offset `a` to the radius `R_Ω` of a spherical neighbourhood:
//!
//! ```text
//! I_k(x) = ∫_a^{R_Ω} (1 + c_E(s)) / (R_Ω − a) · exp(−∫_a^s τ(u) du) ds          (Hernell eq. 1–2)
//! I(x)   = I_bias + (1/K) · Σ_k w_k · I_k(x)
//! ```
//!
//! with `c_E` the transfer function's emission (`c_E = 0` when emission is off) and `τ` its
//! extinction, `τ = −ln(1 − α_ref)` per reference length for the opacity `α_ref` a user sets.
//!
//! ## The discretisation (what every backend computes)
//! Distances are in reference lengths (voxels of the data's smallest spacing, the unit of τ's
//! opacity, see [`crate::tf`]); directions are world-space unit vectors, so the neighbourhood is
//! a sphere in world space also for anisotropic voxels. With `Δ = (R_Ω − a)/M`:
//!
//! ```text
//! I_k(x) = Σ_{m=0}^{M−1} (1/M) · (1 + c_{E,m}) · Π_{i=0}^{m−1} (1 − α_i)
//! ```
//!
//! - Sample `i` (i = 0 … M−1) sits at distance `s_i = a + (i + ½)·Δ` from `x` along `d_k`, the
//!   middle of the `i`-th segment `[a + iΔ, a + (i+1)Δ]`. The data are reconstructed there by
//!   trilinear interpolation, and looked up in τ's table.
//! - `α_i = correct_opacity(α_ref(s_i), Δ)`, τ's opacity corrected to the sample spacing:
//!   `1 − (1 − α_ref)^Δ`, the opacity of segment `i` ([`crate::tf::correct_opacity`]).
//! - `c_{E,m}` is τ's emission at sample `m`: the light segment `m` emits, attenuated by the
//!   segments before it. Term `m` is the outer integral's sample at the segment's start
//!   `a + mΔ` (the left Riemann sum of the ds-integral, as in Hernell's formula).
//! - Positions outside the data's box (`[0, n−1]` on each index axis) are clamped into it, as
//!   the ray caster's sampler and a GPU texture's clamp-to-edge do: material cut by the box
//!   (a CT's body at its first and last slice) continues beyond it, empty borders stay empty.
//!
//! Consequences, each tested: an empty volume gives `I_k = 1` exactly. A homogeneous medium of
//! opacity `α_ref` gives the geometric sum `I_k = (1/M)·(1 − q^M)/(1 − q)`, `q = (1 − α_ref)^Δ`,
//! which exceeds the continuous integral `(1 − e^{−σL})/(σL)` (`σ = −ln(1 − α_ref)`,
//! `L = R_Ω − a`) by the factor `σΔ/(1 − e^{−σΔ}) ∈ [1, 1 + σΔ/2 + (σΔ)²/12]`: the left
//! Riemann sum over-estimates a falling integrand. Inside opaque material (α_ref = 1) every
//! product is 0 after the first term, so `I_k = 1/M` exactly: the first sample, at the start
//! offset, is always counted as lit.
//!
//! The range of `I`: without emission `I ∈ [I_bias + 1/M, I_bias + 1]`; with emission
//! `I ∈ [I_bias + 1/M, I_bias + 1 + max c_E]`. Nothing is clamped: values above 1 brighten
//! (luminous tissue lighting its surroundings), and the shading models multiply colour by `I`.
//!
//! ## The direction set
//! [`directions`] gives a spherical Fibonacci set (González 2010, "Measurement of areas on a
//! sphere using Fibonacci and latitude–longitude lattices"): point `j` at height
//! `z_j = 1 − (2j + 1)/K` and azimuth `j·π(3 − √5)` (the golden angle). The points are spread
//! evenly over the sphere, each standing for an equal area `4π/K`, so every weight is
//! `w_k = 1` and `(1/K)·Σ w_k = 1`. They are returned in farthest-point order (each next
//! direction the one farthest from those before it), so that the first few directions of an
//! incremental refinement already cover the sphere instead of one pole.
//!
//! ## What invalidates it
//! The LAO volume depends on the data and τ ([`DEPENDS`]); a camera or light change keeps it.
//! After a τ change it is recomputed incrementally, a few directions per frame, each step a
//! valid estimate normalised by the directions done so far.

use crate::error::{CoreError, Result};
use crate::illum::{Depends, Resolution};
use serde::{Deserialize, Serialize};

/// What the LAO volume depends on: the data, the transfer function and the clip, never the
/// camera or the lights.
pub const DEPENDS: Depends = Depends { data: true, tf: true, light: false, camera: false, clip: true };

/// The parameters of local ambient occlusion (Hernell et al. 2007).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LaoParams {
    /// `K`: the number of directions, spread evenly over the sphere ([`directions`]).
    pub directions: usize,
    /// `R_Ω`: the radius of the neighbourhood, in voxels of the smallest spacing.
    pub radius: f64,
    /// `M`: samples per direction.
    pub samples: usize,
    /// `a`: the start offset in voxels, which keeps a point from occluding itself.
    pub offset: f64,
    /// `I_bias`: added to the occlusion everywhere.
    pub bias: f64,
    /// The resolution of the LAO volume relative to the data.
    pub resolution: Resolution,
    /// Use τ's emission `c_E` (the `(1 + c_E)` factor), so luminous tissue lights its neighbours.
    pub emission: bool,
}

impl Default for LaoParams {
    /// K = 16, R_Ω = 16, M = 16, a = 1, I_bias = 0, half resolution, emission on.
    fn default() -> Self {
        LaoParams {
            directions: 16,
            radius: 16.0,
            samples: 16,
            offset: 1.0,
            bias: 0.0,
            resolution: Resolution::Half,
            emission: true,
        }
    }
}

/// Most directions [`LaoParams::validate`] accepts.
pub const MAX_DIRECTIONS: usize = 4096;
/// Most samples per direction.
pub const MAX_SAMPLES: usize = 1024;
/// Largest radius in voxels.
pub const MAX_RADIUS: f64 = 256.0;
/// Smallest sample spacing `(R_Ω − a)/M` in voxels.
pub const MIN_SPACING: f64 = 1.0 / 64.0;

impl LaoParams {
    /// Checks the parameters: 1 ≤ K ≤ 4096, 1 ≤ M ≤ 1024, 0 ≤ a < R_Ω ≤ 256, a finite
    /// I_bias ≥ 0, and a sample spacing `(R_Ω − a)/M` of at least 1/64 voxel.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(CoreError::InvalidParameter(m));
        if !(1..=MAX_DIRECTIONS).contains(&self.directions) {
            return bad(format!("LAO directions {} must be between 1 and {MAX_DIRECTIONS}", self.directions));
        }
        if !(1..=MAX_SAMPLES).contains(&self.samples) {
            return bad(format!("LAO samples {} must be between 1 and {MAX_SAMPLES}", self.samples));
        }
        if !(self.offset.is_finite() && self.offset >= 0.0) {
            return bad(format!("LAO offset {} must be a finite number ≥ 0", self.offset));
        }
        if !(self.radius.is_finite() && self.radius > self.offset && self.radius <= MAX_RADIUS) {
            return bad(format!(
                "LAO radius {} must be greater than the offset {} and at most {MAX_RADIUS} voxels",
                self.radius, self.offset
            ));
        }
        if !(self.bias.is_finite() && self.bias >= 0.0) {
            return bad(format!("LAO bias {} must be a finite number ≥ 0", self.bias));
        }
        if self.spacing() < MIN_SPACING {
            return bad(format!(
                "LAO sample spacing (radius − offset)/samples = {:.5} voxels is below 1/64: use fewer samples",
                self.spacing()
            ));
        }
        Ok(())
    }

    /// `Δ = (R_Ω − a)/M`: the distance between samples, in voxels of the smallest spacing.
    pub fn spacing(&self) -> f64 {
        (self.radius - self.offset) / self.samples as f64
    }

    /// The distance of sample `i` from the point: `a + (i + ½)·Δ`.
    pub fn sample_distance(&self, i: usize) -> f64 {
        self.offset + (i as f64 + 0.5) * self.spacing()
    }
}

/// `K` unit directions spread evenly over the sphere, with their weights (all 1, summing to
/// `K`): a spherical Fibonacci set in farthest-point order (see the module documentation).
/// Deterministic; `k = 0` gives none. O(K²) to order them.
pub fn directions(k: usize) -> Vec<([f64; 3], f64)> {
    let golden_angle = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let points: Vec<[f64; 3]> = (0..k)
        .map(|i| {
            let z = 1.0 - (2 * i + 1) as f64 / k as f64;
            let rho = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden_angle * i as f64;
            [rho * phi.cos(), rho * phi.sin(), z]
        })
        .collect();
    farthest_point_order(&points).into_iter().map(|i| (points[i], 1.0)).collect()
}

/// A greedy farthest-point ordering: the first point, then each time the point farthest from
/// all chosen so far (ties to the lowest index), so every prefix is spread over the sphere.
fn farthest_point_order(points: &[[f64; 3]]) -> Vec<usize> {
    let dist2 =
        |a: &[f64; 3], b: &[f64; 3]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2);
    let mut order = Vec::with_capacity(points.len());
    let mut nearest = vec![f64::INFINITY; points.len()];
    let mut chosen = vec![false; points.len()];
    let mut next = 0;
    while order.len() < points.len() {
        order.push(next);
        chosen[next] = true;
        let p = points[next];
        let mut best = (f64::NEG_INFINITY, 0);
        for (i, q) in points.iter().enumerate() {
            if chosen[i] {
                continue;
            }
            nearest[i] = nearest[i].min(dist2(&p, q));
            if nearest[i] > best.0 {
                best = (nearest[i], i);
            }
        }
        next = best.1;
    }
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_round_trip() {
        let p = LaoParams::default();
        p.validate().unwrap();
        assert_eq!(p.spacing(), 15.0 / 16.0);
        assert_eq!(p.sample_distance(0), 1.0 + 15.0 / 32.0);
        let back: LaoParams = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
        let partial: LaoParams = serde_json::from_str(r#"{"directions": 4, "resolution": "full"}"#).unwrap();
        assert_eq!((partial.directions, partial.resolution, partial.radius), (4, Resolution::Full, 16.0));
        for bad in [
            LaoParams { directions: 0, ..p },
            LaoParams { samples: 0, ..p },
            LaoParams { radius: 1.0, ..p },
            LaoParams { radius: f64::NAN, ..p },
            LaoParams { offset: -1.0, ..p },
            LaoParams { bias: f64::INFINITY, ..p },
            LaoParams { samples: 1024, radius: 4.0, ..p },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn directions_are_unit_spread_and_weighted_to_k() {
        for k in [1, 2, 3, 16, 17, 64, 100] {
            let d = directions(k);
            assert_eq!(d.len(), k);
            let w: f64 = d.iter().map(|x| x.1).sum();
            assert!((w - k as f64).abs() < 1e-12);
            for (v, _) in &d {
                let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                assert!((len - 1.0).abs() < 1e-12);
            }
            // A permutation of the Fibonacci set: all heights distinct.
            let mut z: Vec<i64> = d.iter().map(|x| (x.0[2] * 1e9).round() as i64).collect();
            z.sort();
            z.dedup();
            assert_eq!(z.len(), k);
        }
        // Evenly spread: the mean of all directions is the centre of the sphere (measured 0.002),
        // and the first quarter's mean is near it (measured 0.10; in the Fibonacci set's own
        // order, from one pole, it would be 0.75).
        let d = directions(64);
        for (n, tol) in [(16, 0.15), (64, 0.01)] {
            let m = d[..n].iter().fold([0.0; 3], |a, x| [a[0] + x.0[0], a[1] + x.0[1], a[2] + x.0[2]]);
            let len = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt() / n as f64;
            assert!(len < tol, "mean of the first {n} directions has length {len}");
        }
        assert!(directions(0).is_empty());
    }

    #[test]
    fn lao_depends_on_data_and_tf_only() {
        use crate::illum::Depends;
        assert!(!DEPENDS.invalidated_by(Depends { camera: true, light: true, ..Default::default() }));
        assert!(DEPENDS.invalidated_by(Depends { tf: true, ..Default::default() }));
        assert!(DEPENDS.invalidated_by(Depends { data: true, ..Default::default() }));
    }
}
