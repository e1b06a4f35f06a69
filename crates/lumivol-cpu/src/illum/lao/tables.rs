//! τ baked for one sample spacing ([`Tables`]) and the data and LAO grids ([`Grids`]).

use glam::{DMat3, DVec3};
use lumivol_core::clip::IndexClip;
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::tf::{correct_opacity, TfLut};
use lumivol_core::{Geometry, Result};

/// τ for one sample spacing, indexed like the [`TfLut`] it came from.
#[derive(Debug, Clone)]
pub(crate) struct Tables {
    pub(crate) lut: TfLut,
    /// `1 − α_Δ` per entry.
    pub(crate) trans: Vec<f32>,
    /// `1 + c_E` per entry; `None` when emission is off or τ emits nothing.
    pub(crate) glow: Option<Vec<f32>>,
    /// `active[i]` = number of entries below `i` that attenuate or emit (`B ≠ 1` or `G ≠ 1`),
    /// so that a range of values is tested for emptiness in O(1).
    pub(crate) active: Vec<u32>,
    /// The clip in data-index space: samples outside it are empty space (`B = G = 1`).
    pub(crate) clip: IndexClip,
}

impl Tables {
    /// [`TfLut::index`] without its saturating conversion: the position is clamped into the
    /// table first (clamping never yields NaN), then truncated.
    #[inline(always)]
    pub(crate) fn index(&self, raw: f32) -> usize {
        let top = (self.trans.len() - 1) as f32;
        let x = ((raw - self.lut.raw_min) * self.lut.scale + 0.5).max(0.0).min(top);
        // SAFETY: x is finite and in [0, len − 1] (clamped just above), so it fits a u32.
        (unsafe { x.to_int_unchecked::<u32>() }) as usize
    }

    pub(crate) fn new(lut: &TfLut, spacing: f64, emission: bool) -> Tables {
        let trans: Vec<f32> = lut.rgba.iter().map(|e| 1.0 - correct_opacity(e[3], spacing as f32)).collect();
        let glow: Option<Vec<f32>> = (emission && lut.emission.iter().any(|&e| e != 0.0))
            .then(|| lut.emission.iter().map(|&e| 1.0 + e).collect());
        let mut active = Vec::with_capacity(trans.len() + 1);
        let mut acc = 0u32;
        active.push(0);
        for (i, &b) in trans.iter().enumerate() {
            acc += (b != 1.0 || glow.as_ref().is_some_and(|g| g[i] != 1.0)) as u32;
            active.push(acc);
        }
        Tables { lut: lut.clone(), trans, glow, active, clip: IndexClip::NONE }
    }

    /// True if every raw value in `[lo, hi]` maps to `B = G = 1` (no attenuation, no glow).
    #[inline]
    pub(crate) fn empty(&self, lo: f32, hi: f32) -> bool {
        let (a, b) = (self.index(lo), self.index(hi));
        self.active.get(b + 1).zip(self.active.get(a)).is_some_and(|(x, y)| x == y)
    }
}

/// The data and LAO grids: dimensions, the scale between them, the world-to-index map.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Grids {
    /// Data voxels per axis.
    pub(crate) n: [usize; 3],
    /// LAO voxels per axis.
    pub(crate) g: [usize; 3],
    /// Data voxels per LAO voxel, per axis: `(n − 1)/(g − 1)`.
    pub(crate) r: [f64; 3],
    /// World vector to data-index vector.
    pub(crate) w2i: DMat3,
    /// The reference length: the smallest spacing.
    pub(crate) h: f64,
}

impl Grids {
    pub(crate) fn new(n: [usize; 3], geo: &Geometry, params: &LaoParams) -> Result<Grids> {
        let g = params.resolution.dims(n)?;
        let r = [0, 1, 2].map(|a| (n[a] - 1) as f64 / (g[a] - 1) as f64);
        Ok(Grids { n, g, r, w2i: geo.index_to_world_linear().inverse(), h: geo.spacing.min_element() })
    }

    /// The data-index displacement of one reference length along world direction `d`.
    pub(crate) fn data_step(&self, d: [f64; 3]) -> DVec3 {
        self.h * (self.w2i * DVec3::from_array(d))
    }

    pub(crate) fn lao_voxels(&self) -> usize {
        self.g.iter().product()
    }
}
