//! What every step of the GLP pass samples: the data reconstructed trilinearly and looked up in
//! τ, the rays toward a light (where they end), and trilinear interpolation in the light grid.

use glam::{DMat3, DVec3};
use lumivol_core::clip::{Clip, IndexClip};
use lumivol_core::grid::{BrickGrid, Occupancy, BRICK, FINE};
use lumivol_core::illum::glp::{GlpLight, GlpParams, LightSource};
use lumivol_core::interp;
use lumivol_core::tf::{correct_opacity, TfLut};
use lumivol_core::{CoreError, Geometry, Result, Volume, Voxel};

/// The data and light grids: dimensions, the scale between them, the world-to-index map.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Grids {
    /// Data voxels per axis.
    pub n: [usize; 3],
    /// Light voxels per axis.
    pub g: [usize; 3],
    /// Data voxels per light voxel, per axis: `(n − 1)/(g − 1)`.
    pub r: DVec3,
    /// World vector to data-index vector.
    pub w2i: DMat3,
    /// Data index to world.
    pub geometry: Geometry,
    /// The light grid's geometry.
    pub light_geometry: Geometry,
    /// The reference length: the smallest spacing.
    pub h: f64,
    /// `L`, the segment length in reference lengths.
    pub segment: f64,
}

impl Grids {
    pub fn new(n: [usize; 3], geo: &Geometry, params: &GlpParams) -> Result<Grids> {
        let g = params.grid_dims(n)?;
        let r = DVec3::new(
            (n[0] - 1) as f64 / (g[0] - 1) as f64,
            (n[1] - 1) as f64 / (g[1] - 1) as f64,
            (n[2] - 1) as f64 / (g[2] - 1) as f64,
        );
        let geo = *geo;
        Ok(Grids {
            n,
            g,
            r,
            w2i: geo.index_to_world_linear().inverse(),
            geometry: geo,
            light_geometry: params.grid_geometry(n, &geo)?,
            h: geo.spacing.min_element(),
            segment: params.segment_length,
        })
    }

    /// The data-index position of light voxel `(i, j, k)`.
    #[inline]
    pub fn light_voxel(&self, i: usize, j: usize, k: usize) -> DVec3 {
        DVec3::new(i as f64, j as f64, k as f64) * self.r
    }

    /// The data-index displacement of one reference length along world direction `d`.
    pub fn data_step(&self, d: DVec3) -> DVec3 {
        self.h * (self.w2i * d)
    }

    /// Voxels of the light grid.
    pub fn light_voxels(&self) -> usize {
        self.g.iter().product()
    }

    /// Distance (reference lengths) from data position `x` (inside the box) along the index
    /// displacement `v` per reference length until the ray leaves the box `[0, n − 1]³`.
    #[inline]
    pub fn exit_distance(&self, x: DVec3, v: DVec3) -> f64 {
        let mut t = f64::INFINITY;
        for a in 0..3 {
            let top = (self.n[a] - 1) as f64;
            if v[a] > 0.0 {
                t = t.min((top - x[a]) / v[a]);
            } else if v[a] < 0.0 {
                t = t.min(-x[a] / v[a]);
            }
        }
        t.max(0.0)
    }
}

/// A light as the pass uses it: in data-index space.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Toward {
    /// The index displacement of one reference length toward the light.
    Directional(DVec3),
    /// The light's data-index position.
    Point(DVec3),
}

/// One light prepared for the grids: where it is and its `I_0·colour`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Light {
    pub toward: Toward,
    pub radiance: [f32; 3],
}

impl Light {
    pub fn new(grids: &Grids, light: &GlpLight) -> Light {
        let toward = match light.source {
            LightSource::Directional { toward } => {
                Toward::Directional(grids.data_step(DVec3::from_array(toward).normalize()))
            }
            LightSource::Point { position } => {
                Toward::Point(grids.geometry.world_to_index(DVec3::from_array(position)))
            }
        };
        Light { toward, radiance: light.radiance().map(|c| c as f32) }
    }

    /// The ray from data position `x` toward the light: the index displacement per reference
    /// length and the distance `D(x)` where it ends (the box's exit, or the point light).
    #[inline]
    pub fn ray(&self, grids: &Grids, x: DVec3) -> (DVec3, f64) {
        match self.toward {
            Toward::Directional(v) => (v, grids.exit_distance(x, v)),
            Toward::Point(p) => {
                let d = p - x;
                let dist = (grids.geometry.index_to_world_linear() * d).length() / grids.h;
                if dist <= 1e-12 {
                    return (DVec3::ZERO, 0.0);
                }
                let v = d / dist;
                (v, dist.min(grids.exit_distance(x, v)))
            }
        }
    }
}

/// The data with τ, for sampling transmittance along rays.
pub(crate) struct Medium<'a, T> {
    pub data: &'a [T],
    pub n: [usize; 3],
    lut: &'a TfLut,
    grid: &'a BrickGrid,
    occupancy: Occupancy,
    /// Summed-area table of the occupied coarse bricks: entry `(i, j, k)` (dims + 1 per axis)
    /// counts the occupied bricks below `(i, j, k)`, so a box of bricks is tested in O(1).
    occupied_sum: Vec<u32>,
    /// The clip in data-index space: samples outside it are empty (`1 − α = 1`).
    clip: IndexClip,
}

impl<'a, T: Voxel> Medium<'a, T> {
    pub fn new(
        volume: &'a Volume,
        data: &'a [T],
        lut: &'a TfLut,
        grid: &'a BrickGrid,
    ) -> Result<Medium<'a, T>> {
        if lut.rgba.is_empty() || lut.rgba.len() != lut.emission.len() {
            return Err(CoreError::InvalidTransferFunction("empty or inconsistent lookup table".into()));
        }
        let cells = volume.dims().map(|n| (n - 1).max(1));
        if grid.fine_dims != cells.map(|c| c.div_ceil(FINE)) || grid.dims != cells.map(|c| c.div_ceil(BRICK))
        {
            return Err(CoreError::InvalidParameter(format!(
                "the brick grid ({:?} bricks) was not built for this {:?} volume",
                grid.dims,
                volume.dims()
            )));
        }
        let occupancy = grid.classify(lut);
        let occupied_sum = summed_area(&occupancy.coarse, grid.dims);
        Ok(Medium { data, n: volume.dims(), lut, grid, occupancy, occupied_sum, clip: IndexClip::NONE })
    }

    /// The same medium clipped by `clip` (`lumivol_core::clip`): where the clip removes the
    /// volume, τ is transparent, so shadows and scattering see only the kept part.
    pub fn clipped(mut self, clip: &Clip, geometry: &Geometry) -> Self {
        self.clip = clip.in_index_space(geometry);
        self
    }

    /// True if every trilinear sample in the box spanned by data positions `a` and `b` lies in
    /// a coarse brick that τ maps to α = 0 (then any transmittance inside it is exactly 1).
    #[inline]
    pub fn box_is_clear(&self, a: DVec3, b: DVec3) -> bool {
        let (lo, hi) = (a.min(b), a.max(b));
        let brick = |v: f64, ax: usize| (v.clamp(0.0, (self.n[ax] - 2) as f64) as usize) / BRICK;
        let l = [brick(lo.x, 0), brick(lo.y, 1), brick(lo.z, 2)];
        let h = [brick(hi.x, 0) + 1, brick(hi.y, 1) + 1, brick(hi.z, 2) + 1];
        let d = self.grid.dims;
        let at = |x: usize, y: usize, z: usize| -> i64 {
            self.occupied_sum.get(x + (d[0] + 1) * (y + (d[1] + 1) * z)).map_or(1, |&v| v as i64)
        };
        let count = at(h[0], h[1], h[2]) - at(l[0], h[1], h[2]) - at(h[0], l[1], h[2]) - at(h[0], h[1], l[2])
            + at(l[0], l[1], h[2])
            + at(l[0], h[1], l[2])
            + at(h[0], l[1], l[2])
            - at(l[0], l[1], l[2]);
        count == 0
    }

    /// `1 − α_Δ` per τ entry for samples `step` reference lengths apart.
    pub fn table(&self, step: f64) -> Vec<f32> {
        self.lut.rgba.iter().map(|e| 1.0 - correct_opacity(e[3], step as f32)).collect()
    }

    /// The τ entry at data position `p` (inside the box), or `None` where the clip removes `p`
    /// or τ is transparent for every value the sample's fine brick holds (then `1 − α = 1`
    /// without reconstructing it).
    #[inline]
    pub fn entry(&self, p: DVec3) -> Option<usize> {
        // Written out per axis: `[0, 1, 2].map(…)` is not inlined here and costs 12 % of the pass.
        let n = self.n;
        if !self.clip.is_none() && !self.clip.keeps(p.to_array()) {
            return None;
        }
        let c = [
            p.x.clamp(0.0, (n[0] - 2) as f64) as u32,
            p.y.clamp(0.0, (n[1] - 2) as f64) as u32,
            p.z.clamp(0.0, (n[2] - 2) as f64) as u32,
        ];
        if !self.occupancy.fine_occupied(self.grid.fine_of_cell(c)) {
            return None;
        }
        Some(self.lut.index(trilinear_data(self.data, self.n, p)))
    }

    /// The transmittance `1 − α` of the sample at `p` standing for `len` reference lengths, with
    /// `table` = [`Medium::table`]`(step)` used when `len == step`.
    #[inline]
    pub fn sample(&self, p: DVec3, len: f64, step: f64, table: &[f32]) -> f32 {
        match self.entry(p) {
            None => 1.0,
            Some(e) if len == step => table[e],
            Some(e) => 1.0 - correct_opacity(self.lut.rgba[e][3], len as f32),
        }
    }

    /// Transmittance along `x + t·v`, `t ∈ [0, end]`, by the midpoint rule with samples `step`
    /// apart and a shorter last one for what is left (its opacity corrected to its length), so
    /// that a homogeneous medium gives `(1 − α_ref)^end` exactly.
    #[inline]
    pub fn transmittance(&self, x: DVec3, v: DVec3, end: f64, step: f64, table: &[f32]) -> f32 {
        if end <= 0.0 || self.box_is_clear(x, x + v * end) {
            return 1.0;
        }
        let full = ((end / step) * (1.0 + 1e-12)).floor();
        let rest = end - full * step;
        let mut t = 1f32;
        for i in 0..full as usize {
            t *= self.sample(x + v * ((i as f64 + 0.5) * step), step, step, table);
            if t == 0.0 {
                return 0.0;
            }
        }
        if rest > 1e-9 * step {
            t *= self.sample(x + v * (full * step + 0.5 * rest), rest, step, table);
        }
        t
    }
}

/// The summed-area table of `occupied` (x fastest over `d`): `(d + 1)` entries per axis.
fn summed_area(occupied: &[bool], d: [usize; 3]) -> Vec<u32> {
    let (sx, sy) = (d[0] + 1, (d[0] + 1) * (d[1] + 1));
    let mut s = vec![0u32; sy * (d[2] + 1)];
    for z in 0..d[2] {
        for y in 0..d[1] {
            for x in 0..d[0] {
                let o = occupied.get(x + d[0] * (y + d[1] * z)).is_some_and(|&b| b) as u32;
                let k = (x + 1) + sx * (y + 1) + sy * (z + 1);
                // Inclusion–exclusion over the three lower neighbours.
                s[k] = o + s[k - 1] + s[k - sx] + s[k - sy] - s[k - 1 - sx] - s[k - 1 - sy] - s[k - sx - sy]
                    + s[k - 1 - sx - sy];
            }
        }
    }
    s
}

/// The raw value at data position `p` (clamped into the box) by trilinear interpolation
/// ([`interp::lerp_xyz`], the order `trilinear_data` in `glp.wgsl` mirrors).
#[inline]
pub(crate) fn trilinear_data<T: Voxel>(data: &[T], n: [usize; 3], p: DVec3) -> f32 {
    let (c, f) = cell(n, p);
    let (sy, sz) = (n[0], n[0] * n[1]);
    let k = c[0] + sy * c[1] + sz * c[2];
    let corners = interp::corner_offsets(sy, sz).map(|o| data.get(k + o).map_or(0.0, |v| v.to_f32()));
    interp::lerp_xyz(corners, f)
}

/// `C` channels at grid position `p` (grid of `g`, clamped into it) by trilinear
/// interpolation as a weighted sum ([`interp::weighted_sum`], the order `trilinear_grid` in
/// `glp.wgsl` and `ambient.wgsl` mirrors); `values` holds `C` floats per voxel, x fastest.
#[inline]
pub(crate) fn trilinear_grid<const C: usize>(values: &[f32], g: [usize; 3], p: DVec3) -> [f32; C] {
    let (c, f) = cell(g, p);
    let (sy, sz) = (g[0], g[0] * g[1]);
    let k = c[0] + sy * c[1] + sz * c[2];
    // A corner past the end (a grid shorter than `g`, which no caller passes) counts as 0.
    let corners = interp::corner_offsets(sy, sz).map(|o| {
        values.get(C * (k + o)..C * (k + o + 1)).and_then(|v| v.try_into().ok()).unwrap_or([0.0; C])
    });
    interp::weighted_sum(corners, f)
}

/// The cell of `p` clamped into a grid of `n` (each ≥ 2) and the fractions within it
/// ([`interp::cell`], the fractions rounded to f32; `cell` in `glp.wgsl` mirrors it).
#[inline]
pub(crate) fn cell(n: [usize; 3], p: DVec3) -> ([usize; 3], [f32; 3]) {
    let (c, f) = interp::cell(p.to_array(), n);
    (c, [f[0] as f32, f[1] as f32, f[2] as f32])
}
