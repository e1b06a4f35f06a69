//! Local ambient occlusion on the CPU (Hernell, Ljung, Ynnerman, VG 2007; TECHNIQUES.md §3).
//!
//! What is computed is specified in [`lumivol_core::illum::lao`]: for every point of the LAO
//! grid and direction `d_k`,
//! `I_k(x) = Σ_{m=0}^{M−1} (1/M)·(1 + c_{E,m})·Π_{i<m}(1 − α_i)` with sample `i` at distance
//! `a + (i + ½)Δ`, `Δ = (R_Ω − a)/M`, and `I(x) = I_bias + (1/K)·Σ_k w_k I_k(x)`.
//! [`reference_direction`] evaluates that formula point by point: it is the readable
//! specification (and what a GPU shader does, one thread per voxel), at M trilinear samples per
//! point and direction.
//!
//! ## The sweep (how [`LaoPass`] computes a direction)
//! A point `x` and the point `x + Δ·d` one sample further along `d` share all but one of their
//! samples, so the samples are taken once per *line* of the direction rather than once per
//! voxel (the structure Stewart's vicinity shading sweeps with 3D Bresenham lines):
//!
//! 1. **Frame.** In LAO-grid index space the direction's sample step is `u = Δ·v` (`v` the index
//!    displacement of one reference length along `d`). Its largest component picks the *plane
//!    axis* `z'`; the other two are the row axis `x'` and `y'`, and `z'` is mirrored if needed so
//!    that `u_{z'} > 0`. If `u_{z'} > 1` the lattice step is `u/q` with `q = ⌈u_{z'}⌉` and the
//!    window below takes every `q`-th plane, so planes are never more than a voxel apart.
//! 2. **Lattice.** Lattice point `(i, j, t)` sits at `(i + t·ũ_x, j + t·ũ_y, t·ũ_z)`: lines of
//!    fixed `(i, j)` run along `d`, plane `t` is a grid of unit spacing at height `t·ũ_z`.
//! 3. **Transmittance planes.** For every lattice point one sample of the data, at the point's
//!    first sample position (offset `q·(a/Δ + ½)` lattice steps along its line):
//!    `B = 1 − α_Δ` and `G = 1 + c_E` from τ. A row of a plane is a line of data positions
//!    along one index axis, so it is reconstructed by a bilinear interpolation across the row
//!    (constant weights) followed by a linear one along it. Positions are clamped into the
//!    data box, as everywhere.
//! 4. **Window sums.** `I_k` at lattice point `(i, j, t)` is then a sum over planes
//!    `t, t + q, …, t + q(M−1)` at the same `(i, j)`:
//!    `S = Σ_m G_{t+qm}·Π_{l<m} B_{t+ql}`, `I_k = S/M`: `2M` multiply-adds per point on
//!    contiguous rows, no sampling.
//! 5. **Back to the grid.** A voxel of slice `z'` lies on the line through lattice position
//!    `(x' − t*ũ_x, y' − t*ũ_y)` at `t* = z'/ũ_z`: its `I_k` is the trilinear interpolation of the
//!    lattice values around it, with weights that are constant over the whole slice.
//!
//! Each data sample is reconstructed once per lattice point (≈ `1/ũ_z` ∈ [1.07, 1.85] per
//! voxel at full resolution and the default Δ) instead of `M` times, and a voxel's `I_k`
//! costs about `2M·1.5` multiply-adds plus one interpolation. The interpolation in step 5 is
//! the only approximation of the formula; tests bound it against [`reference_direction`]
//! (mean error ≈ 0.01 on surfaces with 2-voxel ramps) and against a Monte Carlo estimate of
//! the continuous integral. At half and quarter resolution the lines are a whole LAO voxel (2
//! or 4 data voxels) apart, too far for surfaces sharper than that: the interpolation then
//! aliases, and on synthetic flat walls (the ao-scene) a faint plaid shows that the per-voxel
//! formula does not have. Full resolution does not show it.
//!
//! ## Where the time goes, and what keeps it short
//! - Slices are processed from the far end of the direction backwards, a group of up to 8 at
//!   a time: the sum planes of a group are computed together, loading each transmittance row
//!   once for all of them, 32 columns at a time with the running products in registers (AVX2
//!   where the CPU has it, the same operations in the same order as the portable loop, so the
//!   same result). The transmittance planes live in a ring and are computed once each.
//! - Empty space: a transmittance row whose values τ maps to no attenuation and no emission
//!   (an O(1) test on the row's value range) is filled with 1 without table look-ups, and a
//!   window whose rows are all empty is `M·(1/M)` without arithmetic, exactly what the
//!   arithmetic would give.
//! - Memory order: rows run along the first axis that is not the plane axis. When the plane
//!   axis is x the rows run along y, so the pass keeps a y-fastest copy of the voxels for those
//!   directions, and writes a group's slices as runs of consecutive voxels.
//! - The slab of slices is cut into one chunk per thread (each chunk recomputes the
//!   `q(M − 1) + 2` planes it shares with its neighbour). Every value depends only on its
//!   lattice position, so the result is the same for any thread count and chunking.

mod chunk;
mod kernels;
mod reference;
mod sample;
mod shared_sum;
mod sweep;
pub(crate) mod tables;

pub use lumivol_core::illum::lao::{directions, LaoParams, DEPENDS};
pub use reference::{reference_direction, reference_direction_clipped};

use chunk::ChunkState;
use glam::DVec3;
use lumivol_core::clip::Clip;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use lumivol_core::{with_voxels, CoreError, Geometry, Result, Volume, VoxelData};
use rayon::prelude::*;
use sample::{transpose_yzx, Layout};
use shared_sum::SharedSum;
use std::sync::Arc;
use sweep::Sweep;
use tables::{Grids, Tables};

/// Most bytes of scratch planes one direction may use before the pass refuses the parameters.
const MAX_SCRATCH_BYTES: usize = 2 << 30;

/// A pass computing the LAO volume of one volume and τ, a few directions at a time.
///
/// After every [`LaoPass::add_directions`] the pass holds a valid estimate
/// `I = I_bias + (1/k_done)·Σ_{k done} w_k I_k(x)` ([`LaoPass::volume`]); after all `K` it is
/// the full LAO volume. Directions are taken in the order of [`directions`], whose prefixes are
/// spread over the sphere.
#[derive(Debug, Clone)]
pub struct LaoPass {
    volume: Arc<Volume>,
    params: LaoParams,
    dirs: Vec<([f64; 3], f64)>,
    grids: Grids,
    geometry: Geometry,
    tables: Tables,
    /// `Σ_{k done} w_k I_k` per LAO voxel, x fastest.
    sum: Vec<f32>,
    done: usize,
    /// Scratch planes, one set per chunk, kept from one direction to the next.
    scratch: Vec<ChunkState>,
    /// The voxels with y fastest, for directions whose plane axis is x (their rows run along
    /// y, and would read the data with a stride of a whole row otherwise).
    yzx: Option<Arc<VoxelData>>,
}

impl LaoPass {
    /// Prepares the pass over `volume` with τ baked into `lut` (as the renderer bakes it:
    /// [`TfLut::new`] over the volume's raw range), for the direction set [`directions`]`(K)`.
    pub fn new(volume: Arc<Volume>, lut: &TfLut, params: LaoParams) -> Result<LaoPass> {
        params.validate()?;
        let dirs = directions(params.directions);
        LaoPass::with_directions(volume, lut, params, dirs)
    }

    /// The same with a direction set of one's own (unit world vectors and weights ≥ 0);
    /// `params.directions` is replaced by its length.
    pub fn with_directions(
        volume: Arc<Volume>,
        lut: &TfLut,
        mut params: LaoParams,
        dirs: Vec<([f64; 3], f64)>,
    ) -> Result<LaoPass> {
        params.directions = dirs.len();
        params.validate()?;
        for (d, w) in &dirs {
            let len = DVec3::from_array(*d).length();
            if !(len.is_finite() && (len - 1.0).abs() < 1e-6 && w.is_finite() && *w >= 0.0) {
                return Err(CoreError::InvalidParameter(format!(
                    "LAO direction {d:?} with weight {w} must be a unit vector with a finite weight ≥ 0"
                )));
            }
        }
        if lut.rgba.is_empty() || lut.rgba.len() != lut.emission.len() {
            return Err(CoreError::InvalidTransferFunction("empty or inconsistent lookup table".into()));
        }
        let grids = Grids::new(volume.dims(), &volume.geometry, &params)?;
        let geometry = params.resolution.geometry(volume.dims(), &volume.geometry)?;
        let tables = Tables::new(lut, params.spacing(), params.emission);
        // Written, not calloc'ed: a zero page read first and written later costs a TLB
        // shootdown per page once several threads share the address space.
        let mut sum = Vec::new();
        sum.resize(grids.lao_voxels(), 0.0);
        let pass = LaoPass {
            sum,
            volume,
            params,
            dirs,
            grids,
            geometry,
            tables,
            done: 0,
            scratch: vec![],
            yzx: None,
        };
        // Refuse parameters whose scratch planes would not fit, before any work.
        let mut plane_axis_x = false;
        for (d, _) in &pass.dirs {
            let sweep = Sweep::new(&pass.grids, &pass.params, *d)?;
            sweep.check_scratch(pass.tables.glow.is_some())?;
            plane_axis_x |= sweep.axes[2] == 0;
        }
        let mut pass = pass;
        if plane_axis_x {
            let n = pass.volume.dims();
            pass.yzx = Some(Arc::new(match pass.volume.data() {
                VoxelData::U8(v) => VoxelData::U8(transpose_yzx(v, n).into()),
                VoxelData::I8(v) => VoxelData::I8(transpose_yzx(v, n).into()),
                VoxelData::U16(v) => VoxelData::U16(transpose_yzx(v, n).into()),
                VoxelData::I16(v) => VoxelData::I16(transpose_yzx(v, n).into()),
                VoxelData::U32(v) => VoxelData::U32(transpose_yzx(v, n).into()),
                VoxelData::I32(v) => VoxelData::I32(transpose_yzx(v, n).into()),
                VoxelData::F32(v) => VoxelData::F32(transpose_yzx(v, n).into()),
                VoxelData::F64(v) => VoxelData::F64(transpose_yzx(v, n).into()),
            }));
        }
        Ok(pass)
    }

    /// The same pass over the volume clipped by `clip` (`lumivol_core::clip`): samples outside
    /// the kept region neither attenuate nor glow, so a cut surface is lit as if the removed
    /// part were gone. Starts the estimate afresh.
    pub fn clipped(mut self, clip: &Clip) -> LaoPass {
        self.tables.clip = clip.in_index_space(&self.volume.geometry);
        self.sum.iter_mut().for_each(|s| *s = 0.0);
        self.done = 0;
        self
    }

    /// The parameters (with `directions` = the size of the direction set).
    pub fn params(&self) -> &LaoParams {
        &self.params
    }

    /// The direction set, in processing order.
    pub fn direction_set(&self) -> &[([f64; 3], f64)] {
        &self.dirs
    }

    /// Directions added so far.
    pub fn directions_done(&self) -> usize {
        self.done
    }

    /// True once every direction is in.
    pub fn is_complete(&self) -> bool {
        self.done == self.dirs.len()
    }

    /// The LAO grid's dimensions.
    pub fn dims(&self) -> [usize; 3] {
        self.grids.g
    }

    /// Adds the next `n` directions (fewer if fewer are left) and returns how many it added.
    /// Reports one progress unit per direction; a cancellation between directions returns
    /// [`CoreError::Cancelled`] and keeps the estimate of the directions done before it.
    pub fn add_directions(&mut self, n: usize, progress: &dyn Progress) -> Result<usize> {
        let end = (self.done + n).min(self.dirs.len());
        let start = self.done;
        for k in start..end {
            if progress.cancelled() {
                return Err(CoreError::Cancelled);
            }
            let (d, w) = self.dirs[k];
            let sweep = Sweep::new(&self.grids, &self.params, d)?;
            let tables = &self.tables;
            let sum = SharedSum::new(&mut self.sum);
            let scratch = &mut self.scratch;
            let n = self.volume.dims();
            let (data, layout) = match &self.yzx {
                Some(t) if sweep.axes[2] == 0 => (t.as_ref(), Layout::yzx(n)),
                _ => (self.volume.data(), Layout::xyz(n)),
            };
            with_voxels!(data, v => sweep.run(v.as_slice(), &layout, tables, w as f32, &sum, scratch));
            self.done = k + 1;
            progress.advance(1);
        }
        Ok(end - start)
    }

    /// The current estimate `I = I_bias + (1/k_done)·Σ w_k I_k` as an illumination volume over
    /// the data's world box (before any direction: `I = 1 + I_bias`, the unoccluded light).
    pub fn volume(&self) -> IllumVolume {
        let bias = self.params.bias as f32;
        let data = if self.done == 0 {
            vec![1.0 + bias; self.sum.len()]
        } else {
            let inv = 1.0 / self.done as f32;
            self.sum.par_iter().map(|&s| bias + s * inv).collect()
        };
        IllumVolume { dims: self.grids.g, channels: 1, data, geometry: self.geometry }
    }

    /// Bytes the pass holds: the running sum, the scratch planes (the most any direction needs,
    /// for all threads, or what the pass already holds if more) and the y-fastest copy of the
    /// voxels.
    pub fn byte_size(&self) -> usize {
        let glow = self.tables.glow.is_some();
        let needed = self
            .dirs
            .iter()
            .filter_map(|(d, _)| Sweep::new(&self.grids, &self.params, *d).ok())
            .map(|s| s.scratch_bytes(glow))
            .max()
            .unwrap_or(0);
        let held: usize = self.scratch.iter().map(ChunkState::byte_size).sum();
        let copy = self.yzx.as_ref().map_or(0, |_| self.volume.byte_size());
        self.sum.len() * 4 + needed.max(held) + copy
    }
}

/// Computes the whole LAO volume (all `K` directions) with a progress stage `"lao"` of `K`
/// units; a cancellation returns [`CoreError::Cancelled`].
pub fn compute(
    volume: Arc<Volume>,
    lut: &TfLut,
    params: &LaoParams,
    progress: &dyn Progress,
) -> Result<IllumVolume> {
    compute_clipped(volume, lut, params, &Clip::NONE, progress)
}

/// [`compute`] over the volume clipped by `clip` ([`LaoPass::clipped`]).
pub fn compute_clipped(
    volume: Arc<Volume>,
    lut: &TfLut,
    params: &LaoParams,
    clip: &Clip,
    progress: &dyn Progress,
) -> Result<IllumVolume> {
    let mut pass = LaoPass::new(volume, lut, *params)?.clipped(clip);
    progress.start("lao", params.directions as u64);
    let r = pass.add_directions(params.directions, progress);
    progress.finish();
    r?;
    Ok(pass.volume())
}
