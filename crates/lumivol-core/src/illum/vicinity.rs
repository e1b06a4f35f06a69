//! Vicinity shading: A. James Stewart, "Vicinity Shading for Enhanced Perception of Volumetric
//! Data", IEEE Visualization 2003 (TECHNIQUES.md §1).
//!
//! Stewart lights an isosurface with uniform diffuse light arriving equally from every
//! direction, attenuated by what occludes each surface point in its *vicinity*: crevices and
//! concave corners darken, convex edges and open surfaces stay bright. The vicinity volume is
//! precomputed once per data set for **every iso-value at once**, and the ray caster multiplies
//! the isosurface colour by it (`Shading::Vicinity`: `c·V`, `Shading::VicinityDiffuse`:
//! `c·V·(k_a + k_d·n·l)`).
//!
//! ## What is computed (what every backend computes)
//! For a voxel `x` of value `f(x)` the isosurface through it is the one of iso-value `f(x)`;
//! its inside is where the data value exceeds `f(x)` (with a negative rescale slope: where the
//! *raw* value is smaller, as the ray caster's `iso_sign`). For each of `D` world directions
//! `ω_k` ([`directions`]):
//!
//! 1. **The digital line.** `x` lies on exactly one of the direction's parallel 3D Bresenham
//!    lines ([`DigitalLines`]); the voxels met from `x` toward `ω_k` are the voxels of that line
//!    on `ω_k`'s side of `x`, in order.
//! 2. **The occluder.** The first of them whose value exceeds `f(x)` (strictly: a voxel of equal
//!    value lies on the same isosurface). It is found for all voxels of a line in one sweep, in
//!    amortised O(1) per voxel, by a monotonic stack: sweeping the line *against* `ω_k`, the
//!    stack holds the voxels not yet shadowed by a nearer one of larger or equal value, their
//!    values strictly decreasing from bottom to top; a voxel pops every entry whose value does
//!    not exceed its own, reads its occluder off the top, and is pushed.
//! 3. **The light it lets through.** With `s` the number of line steps to the occluder and `ℓ_k`
//!    the world length of one step along `ω_k` (in units of the smallest voxel spacing, so the
//!    vicinity is a sphere in world space also for anisotropic voxels), its distance is
//!    `d = s·ℓ_k` and direction `k` contributes the irradiance
//!    `ρ(d) = min(d / R_v, 1)`, and `ρ = 1` when the line leaves the volume without an occluder.
//! 4. **The vicinity value.** `V(x) = (1/D)·Σ_k ρ(d_k(x))` ∈ `[0, 1]`: the unoccluded fraction of
//!    the sphere, with partial credit for distant occluders.
//!
//! Consequences, each tested: an isolated bright voxel, or any voxel of the largest value, has
//! `V = 1`; a constant volume is `V = 1` everywhere; a voxel on a flat boundary, its inside
//! filling a half space, has about half its directions occluded.
//!
//! ## Why one volume serves every iso-value
//! The occluder of `x` is defined against `f(x)`, not against the iso-value `c` a frame uses.
//! The ray caster samples `V` by trilinear interpolation at the isosurface hit, between voxels
//! just below and just above `c`, each of which computed its occlusion for the surface through
//! itself; for data that vary smoothly across the surface this is the occlusion of the
//! `c`-surface (Stewart's approximation). So moving the iso-value recomputes nothing.
//!
//! ## The irradiance rule and the vicinity radius
//! Stewart adds, for an occluded direction, irradiance that grows with the distance of the
//! occluder (the slides: "added irradiance based on distance between voxel location and
//! occluding voxel"), and calls the method "independent of the vicinity radius"; the form of
//! the growth is ours to choose. We take the linear ramp `ρ(d) = min(d/R_v, 1)` (the simplest
//! obscurance function in the sense of Zhukov, Iones and Kronin 1998): an adjacent occluder
//! lets in `ℓ/R_v`, one at or beyond `R_v` is no occluder at all (the vicinity of radius
//! `R_v`), and in between the light grows linearly, so the shading has no hard edge where an
//! occluder crosses the vicinity's border.
//!
//! What is independent of `R_v` here, and what is not:
//! - **The work.** The stack finds the *nearest* occluder at any distance in amortised O(1);
//!   the search is never cut at `R_v`, so the time of a direction is the same for every radius
//!   (a march over a window, like LAO's, costs O(R)). This is the sense of Stewart's claim.
//! - **The stored value** depends on `R_v` through `ρ`. With one value per voxel (the
//!   `channels = 1` volume the ray caster samples) this cannot be avoided for any rule whose
//!   light grows with distance: such a rule has a length scale, and `Σ_k ρ(d_k/R)` is no
//!   function of a fixed per-voxel statistic for every `R`. A volume valid for any radius would
//!   keep per voxel the distribution of its occluder distances, e.g. the fraction `U(r)` of
//!   directions unoccluded within `r` at `B` radii, since `V_R = (1/R)·∫_0^R U(r) dr` for this
//!   `ρ`: `B` counters per voxel (8 × u16 = 16 bytes, 268 MB at 256³ against 67 MB) and `B`
//!   times the memory traffic of every direction. We keep the single value and make `R_v` a
//!   parameter of the pass, like LAO's `R_Ω`; a radius `R_v` beyond the volume's diagonal gives
//!   the pure visibility fraction (every occluder in the volume counts fully).
//!
//! ## The digital lines ([`DigitalLines`])
//! In index space the direction is `w = L⁻¹ω` (`L = D·diag(spacing)` the index-to-world map).
//! Its largest component picks the *dominant axis* `r`; the other two are the lateral axes `p`
//! (the one with the smaller memory stride) and `q`, with slopes `s_p = w_p/w_r`,
//! `s_q = w_q/w_r` ∈ `[−1, 1]`. Line `(i, j)` visits, in slice `r` of the dominant axis, the
//! voxel `(p, q) = (i + o_p(r), j + o_q(r))` with `o(r) = ⌊r·s + ½⌋`: a shear of slice `r` by
//! the rounded offset of the ideal line (shear-warp). Hence:
//! - **Bijection.** In every slice, `(i, j) ↦ (p, q)` is a translation, so every voxel lies on
//!   exactly one line, at exactly one step: `(i, j) = (p − o_p(r), q − o_q(r))`. The lines that
//!   meet the box are `i ∈ [−max(o_p), n_p − min(o_p))`, likewise `j`.
//! - **Bresenham.** `o(r)` is monotone and changes by at most 1 per slice, and lies within ½
//!   voxel of the ideal `r·s`: each line is the 3D Bresenham (26-connected) digitisation of a
//!   line parallel to `w`, and all lines are translates of each other.
//! - **Contiguity.** As the offsets are monotone, a line enters and leaves the box once: it is
//!   one run of slices, entering through the `r = 0` face or a side face.
//! - **Antipodes.** `w` and `−w` give the same slopes, hence the same lines, swept the other way:
//!   [`directions`] returns antipodal pairs, and a backend sweeps each line of a pair in both
//!   senses (the CPU backend in one stack pass).
//!
//! The volume's box ends the lines: beyond it there is no occluder (the sky).
//!
//! ## What invalidates it
//! The data alone ([`DEPENDS`]): not τ, not the iso-value, not the camera or the lights.

use crate::error::{CoreError, Result};
use crate::illum::Depends;
use crate::volume::Geometry;
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// What the vicinity volume depends on: the data and the clip (valid for every iso-value and τ).
pub const DEPENDS: Depends = Depends { data: true, tf: false, light: false, camera: false, clip: true };

/// The paper's smaller direction set.
pub const DIRECTIONS_SMALL: usize = 312;
/// The paper's larger direction set.
pub const DIRECTIONS_LARGE: usize = 1272;
/// Most directions [`VicinityParams::validate`] accepts.
pub const MAX_DIRECTIONS: usize = 65536;
/// Largest vicinity radius, in voxels of the smallest spacing.
pub const MAX_RADIUS: f64 = 1e9;

/// The parameters of vicinity shading (Stewart 2003).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct VicinityParams {
    /// `D`: the number of directions, an even number (antipodal pairs, see [`directions`]).
    pub directions: usize,
    /// `R_v`: the vicinity radius in voxels of the smallest spacing: an occluder at distance `d`
    /// lets in `min(d/R_v, 1)` of its direction's light.
    pub radius: f64,
}

impl Default for VicinityParams {
    /// D = 312 (the paper's smaller set), R_v = 16 voxels (LAO's default R_Ω, for comparison).
    fn default() -> Self {
        VicinityParams { directions: DIRECTIONS_SMALL, radius: 16.0 }
    }
}

impl VicinityParams {
    /// Checks the parameters: `D` even, 2 ≤ D ≤ 65536; `R_v` finite, 0 < R_v ≤ 10⁹.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(CoreError::InvalidParameter(m));
        if !(2..=MAX_DIRECTIONS).contains(&self.directions) || !self.directions.is_multiple_of(2) {
            return bad(format!(
                "vicinity directions {} must be an even number between 2 and {MAX_DIRECTIONS}",
                self.directions
            ));
        }
        if !(self.radius.is_finite() && self.radius > 0.0 && self.radius <= MAX_RADIUS) {
            return bad(format!(
                "vicinity radius {} must be a number in (0, {MAX_RADIUS}] voxels",
                self.radius
            ));
        }
        Ok(())
    }
}

/// `ρ(d) = min(d/R_v, 1)`: the irradiance a direction contributes when its occluder lies at
/// distance `d` (units of the smallest spacing). `None` (no occluder in the volume) gives 1.
pub fn irradiance(distance: Option<f64>, radius: f64) -> f64 {
    match distance {
        Some(d) => (d / radius).clamp(0.0, 1.0),
        None => 1.0,
    }
}

/// `D` unit world directions spread evenly over the sphere, in antipodal pairs: entries `2m` and
/// `2m + 1` are `ω_m` and `−ω_m`, with `ω_m` (m = 0 … D/2 − 1) the upper half of a spherical
/// Fibonacci set of `D` points (González 2010): height `z_m = 1 − (2m + 1)/D` ∈ (0, 1), azimuth
/// `m·π(3 − √5)`. Each point stands for an equal area `4π/D`, so every direction has weight
/// `1/D`; none lies on the equator. Deterministic; an odd `D` gives `D − 1` directions.
pub fn directions(d: usize) -> Vec<[f64; 3]> {
    let golden_angle = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let half = d / 2;
    let mut out = Vec::with_capacity(2 * half);
    for m in 0..half {
        let z = 1.0 - (2 * m + 1) as f64 / d as f64;
        let rho = (1.0 - z * z).max(0.0).sqrt();
        let phi = golden_angle * m as f64;
        let w = [rho * phi.cos(), rho * phi.sin(), z];
        out.push(w);
        out.push(w.map(|c| -c));
    }
    out
}

/// The parallel 3D Bresenham lines of one direction, covering the grid with every voxel on
/// exactly one line (see the module documentation, "The digital lines").
///
/// Lines are numbered `line = a + b·row_len()` for `(i, j) = (i₀ + a, j₀ + b)`; a line's voxels
/// are its slices `r ∈ span(line)` of the dominant axis, `r` ascending. Some lines of the
/// numbering miss the box (an empty span).
#[derive(Debug, Clone, PartialEq)]
pub struct DigitalLines {
    dims: [usize; 3],
    /// `[p, q, r]`: the lateral axes (p the lower index axis) and the dominant axis.
    axes: [usize; 3],
    /// `o_p(r)` and `o_q(r)` for every slice `r`.
    op: Vec<i64>,
    oq: Vec<i64>,
    /// The first `i` and `j`, and how many of each.
    i0: i64,
    j0: i64,
    ni: usize,
    nj: usize,
    /// True when the direction points toward larger `r` (`w_r > 0`): a voxel's occluder lies at
    /// larger `r`, so the sweep that finds it runs toward smaller `r`.
    ascending: bool,
    /// World length of one step (one slice) along the direction, in units of the smallest
    /// spacing.
    step: f64,
    /// The index-space direction, normalised to `w_r = ±1`.
    slope: [f64; 3],
}

impl DigitalLines {
    /// The lines of world direction `direction` (any length > 0) through a grid of `dims` with
    /// `geometry`.
    pub fn new(dims: [usize; 3], geometry: &Geometry, direction: [f64; 3]) -> Result<DigitalLines> {
        let omega = DVec3::from_array(direction);
        if dims.contains(&0) {
            return Err(CoreError::InvalidVolume(format!("dimensions {dims:?} contain a zero")));
        }
        if !omega.is_finite() || omega.length() < 1e-12 {
            return Err(CoreError::InvalidParameter(format!(
                "vicinity direction {direction:?} must be a non-zero finite vector"
            )));
        }
        geometry.validate()?;
        // Step 1: the index-space direction w = L⁻¹ω and its dominant axis.
        let lin = geometry.index_to_world_linear();
        let w = lin.inverse() * omega.normalize();
        let a = w.abs();
        let r_axis = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let (p_axis, q_axis) = match r_axis {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let wr = w[r_axis];
        // Step 2: the slopes of the lateral axes, |s| ≤ 1, and the rounded offsets per slice,
        // kept monotone and 1-Lipschitz against rounding of r·s.
        let (sp, sq) = ((w[p_axis] / wr).clamp(-1.0, 1.0), (w[q_axis] / wr).clamp(-1.0, 1.0));
        let nr = dims[r_axis];
        let offsets = |s: f64| {
            let mut o: Vec<i64> = Vec::with_capacity(nr);
            for r in 0..nr {
                let v = (r as f64 * s + 0.5).floor() as i64;
                let v = match o.last() {
                    Some(&prev) if s >= 0.0 => v.clamp(prev, prev + 1),
                    Some(&prev) => v.clamp(prev - 1, prev),
                    None => v,
                };
                o.push(v);
            }
            o
        };
        let (op, oq) = (offsets(sp), offsets(sq));
        // Step 3: the line numbering covers every (i, j) whose line meets the box.
        let range = |o: &[i64], n: usize| {
            let (lo, hi) = o.iter().fold((0i64, 0i64), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            (-hi, (n as i64 - lo + hi) as usize)
        };
        let (i0, ni) = range(&op, dims[p_axis]);
        let (j0, nj) = range(&oq, dims[q_axis]);
        // Step 4: the world length of one slice step, in units of the smallest spacing.
        let mut slope = [0.0; 3];
        slope[r_axis] = wr.signum();
        slope[p_axis] = sp * wr.signum();
        slope[q_axis] = sq * wr.signum();
        let step = (lin * DVec3::from_array(slope)).length() / geometry.spacing.min_element();
        Ok(DigitalLines {
            dims,
            axes: [p_axis, q_axis, r_axis],
            op,
            oq,
            i0,
            j0,
            ni,
            nj,
            ascending: wr > 0.0,
            step,
            slope,
        })
    }

    /// The grid's dimensions.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// `[p, q, r]`: the lateral index axes and the dominant one.
    pub fn axes(&self) -> [usize; 3] {
        self.axes
    }

    /// True when the direction points toward larger `r`: a voxel's occluder is at larger `r`.
    pub fn ascending(&self) -> bool {
        self.ascending
    }

    /// The world length of one line step along the direction, in units of the smallest spacing
    /// (≥ 1 for isotropic voxels, at most √3).
    pub fn step_length(&self) -> f64 {
        self.step
    }

    /// The index-space direction scaled so that its dominant component is ±1.
    pub fn slope(&self) -> [f64; 3] {
        self.slope
    }

    /// Lines per row (the `i` count).
    pub fn row_len(&self) -> usize {
        self.ni
    }

    /// Rows (the `j` count).
    pub fn rows(&self) -> usize {
        self.nj
    }

    /// Lines in the numbering, `row_len() · rows()` (some may miss the box).
    pub fn len(&self) -> usize {
        self.ni * self.nj
    }

    /// True if there are no lines (never, for a valid grid).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The lateral offsets `(o_p(r), o_q(r))` of slice `r` (`r < n_r`).
    pub fn offsets(&self, r: usize) -> Option<(i64, i64)> {
        Some((*self.op.get(r)?, *self.oq.get(r)?))
    }

    /// The first `i` and `j` of the numbering.
    pub fn origin(&self) -> (i64, i64) {
        (self.i0, self.j0)
    }

    /// The slices `[lo, hi)` where lateral coordinate `i + o(r)` (offsets `o`, monotone) stays
    /// within `[0, n)`.
    fn lateral_span(o: &[i64], i: i64, n: usize) -> (usize, usize) {
        let (lo, hi) = (-i, n as i64 - 1 - i);
        let rising = o.last().is_none_or(|&l| l >= 0);
        if rising {
            (o.partition_point(|&v| v < lo), o.partition_point(|&v| v <= hi))
        } else {
            (o.partition_point(|&v| v > hi), o.partition_point(|&v| v >= lo))
        }
    }

    /// The slices `[lo, hi)` where lines of lateral index `i` (first coordinate) stay in the box.
    pub fn p_span(&self, i: i64) -> (usize, usize) {
        Self::lateral_span(&self.op, i, self.dims[self.axes[0]])
    }

    /// The slices `[lo, hi)` where lines of row index `j` stay in the box.
    pub fn q_span(&self, j: i64) -> (usize, usize) {
        Self::lateral_span(&self.oq, j, self.dims[self.axes[1]])
    }

    /// The `(i, j)` of a line number.
    pub fn line_ij(&self, line: usize) -> (i64, i64) {
        (self.i0 + (line % self.ni.max(1)) as i64, self.j0 + (line / self.ni.max(1)) as i64)
    }

    /// The slices `[lo, hi)` of line `line` inside the box (`lo ≥ hi`: the line misses it).
    pub fn span(&self, line: usize) -> (usize, usize) {
        let (i, j) = self.line_ij(line);
        let (a, b) = self.p_span(i);
        let (c, d) = self.q_span(j);
        (a.max(c), b.min(d).max(a.max(c)))
    }

    /// The voxel (x, y, z) of line `line` in slice `r`, if it is inside the box.
    pub fn voxel(&self, line: usize, r: usize) -> Option<[usize; 3]> {
        let (i, j) = self.line_ij(line);
        let (op, oq) = self.offsets(r)?;
        let (p, q) = (i + op, j + oq);
        let [pa, qa, ra] = self.axes;
        if line >= self.len() || p < 0 || q < 0 || p as usize >= self.dims[pa] || q as usize >= self.dims[qa]
        {
            return None;
        }
        let mut v = [0; 3];
        v[pa] = p as usize;
        v[qa] = q as usize;
        v[ra] = r;
        Some(v)
    }

    /// The voxels of line `line` in ascending `r`.
    pub fn voxels(&self, line: usize) -> impl Iterator<Item = [usize; 3]> + '_ {
        let (lo, hi) = self.span(line);
        (lo..hi).filter_map(move |r| self.voxel(line, r))
    }

    /// The line and slice of voxel `v`: the inverse of [`DigitalLines::voxel`].
    pub fn locate(&self, v: [usize; 3]) -> Option<(usize, usize)> {
        let [pa, qa, ra] = self.axes;
        if (0..3).any(|a| v[a] >= self.dims[a]) {
            return None;
        }
        let r = v[ra];
        let (op, oq) = self.offsets(r)?;
        let (a, b) = (v[pa] as i64 - op - self.i0, v[qa] as i64 - oq - self.j0);
        if a < 0 || b < 0 || a as usize >= self.ni || b as usize >= self.nj {
            return None;
        }
        Some((a as usize + b as usize * self.ni, r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_validate_and_round_trip() {
        let p = VicinityParams::default();
        p.validate().unwrap();
        let back: VicinityParams = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
        let partial: VicinityParams = serde_json::from_str(r#"{"directions": 1272}"#).unwrap();
        assert_eq!(partial, VicinityParams { directions: 1272, radius: 16.0 });
        for bad in [
            VicinityParams { directions: 0, ..p },
            VicinityParams { directions: 311, ..p },
            VicinityParams { radius: 0.0, ..p },
            VicinityParams { radius: f64::NAN, ..p },
            VicinityParams { radius: -3.0, ..p },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn vicinity_depends_on_data_only() {
        assert!(!DEPENDS.invalidated_by(Depends {
            tf: true,
            camera: true,
            light: true,
            data: false,
            clip: false
        }));
        assert!(DEPENDS.invalidated_by(Depends { data: true, ..Default::default() }));
    }

    #[test]
    fn irradiance_ramps_to_one_at_the_radius() {
        assert_eq!(irradiance(None, 16.0), 1.0);
        assert_eq!(irradiance(Some(4.0), 16.0), 0.25);
        assert_eq!(irradiance(Some(40.0), 16.0), 1.0);
    }

    /// Unit length, antipodal pairs, none on the equator; evenly spread: the mean |z| of a
    /// uniform sphere is ½ and the mean of z² is ⅓ (measured within 1e-4 for D = 312).
    #[test]
    fn directions_are_unit_antipodal_and_even() {
        for d in [2, 4, 312, 1272] {
            let dirs = directions(d);
            assert_eq!(dirs.len(), d);
            for pair in dirs.chunks(2) {
                assert_eq!(pair[1], pair[0].map(|c| -c));
                assert!(pair[0][2] > 0.0);
            }
            for v in &dirs {
                assert!((DVec3::from_array(*v).length() - 1.0).abs() < 1e-12);
            }
        }
        let dirs = directions(312);
        let n = dirs.len() as f64;
        let mean_abs_z = dirs.iter().map(|v| v[2].abs()).sum::<f64>() / n;
        let mean_z2 = dirs.iter().map(|v| v[2] * v[2]).sum::<f64>() / n;
        let mean_x2 = dirs.iter().map(|v| v[0] * v[0]).sum::<f64>() / n;
        assert!((mean_abs_z - 0.5).abs() < 1e-4, "{mean_abs_z}");
        assert!((mean_z2 - 1.0 / 3.0).abs() < 1e-4, "{mean_z2}");
        assert!((mean_x2 - 1.0 / 3.0).abs() < 0.01, "{mean_x2}");
    }

    /// Every voxel on exactly one line, `locate` inverts `voxel`, and every line is a
    /// 26-connected digital line within ½ voxel of the ideal one.
    #[test]
    fn lines_cover_the_grid_once() {
        let dims = [7, 5, 6];
        let g = Geometry::default();
        for dir in [[1.0, 0.0, 0.0], [0.3, -0.7, 0.2], [-1.0, 1.0, 1.0], [0.0, 0.1, -1.0]] {
            let l = DigitalLines::new(dims, &g, dir).unwrap();
            let mut seen = vec![0u32; dims.iter().product()];
            for line in 0..l.len() {
                let vox: Vec<[usize; 3]> = l.voxels(line).collect();
                for (k, v) in vox.iter().enumerate() {
                    seen[v[0] + dims[0] * (v[1] + dims[1] * v[2])] += 1;
                    assert_eq!(l.locate(*v), Some((line, v[l.axes()[2]])));
                    if k > 0 {
                        let u = vox[k - 1];
                        assert!((0..3).all(|a| (v[a] as i64 - u[a] as i64).abs() <= 1), "{u:?} {v:?}");
                        assert_eq!(v[l.axes()[2]], u[l.axes()[2]] + 1);
                    }
                }
            }
            assert!(seen.iter().all(|&c| c == 1), "direction {dir:?}: {seen:?}");
        }
    }
}
