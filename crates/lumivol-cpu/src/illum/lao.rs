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

pub use lumivol_core::illum::lao::{directions, LaoParams, DEPENDS};

use glam::{DMat3, DVec3};
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use lumivol_core::tf::{correct_opacity, TfLut};
use lumivol_core::{with_voxels, CoreError, Geometry, Result, Volume, Voxel, VoxelData};
use rayon::prelude::*;
use std::sync::Arc;

/// Most bytes of scratch planes one direction may use before the pass refuses the parameters.
const MAX_SCRATCH_BYTES: usize = 2 << 30;

/// τ for one sample spacing, indexed like the [`TfLut`] it came from.
#[derive(Debug, Clone)]
struct Tables {
    lut: TfLut,
    /// `1 − α_Δ` per entry.
    trans: Vec<f32>,
    /// `1 + c_E` per entry; `None` when emission is off or τ emits nothing.
    glow: Option<Vec<f32>>,
    /// `active[i]` = number of entries below `i` that attenuate or emit (`B ≠ 1` or `G ≠ 1`),
    /// so that a range of values is tested for emptiness in O(1).
    active: Vec<u32>,
}

impl Tables {
    /// [`TfLut::index`] without its saturating conversion: the position is clamped into the
    /// table first (clamping never yields NaN), then truncated.
    #[inline(always)]
    fn index(&self, raw: f32) -> usize {
        let top = (self.trans.len() - 1) as f32;
        let x = ((raw - self.lut.raw_min) * self.lut.scale + 0.5).max(0.0).min(top);
        // SAFETY: x is finite and in [0, len − 1] (clamped just above), so it fits a u32.
        (unsafe { x.to_int_unchecked::<u32>() }) as usize
    }

    fn new(lut: &TfLut, spacing: f64, emission: bool) -> Tables {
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
        Tables { lut: lut.clone(), trans, glow, active }
    }

    /// True if every raw value in `[lo, hi]` maps to `B = G = 1` (no attenuation, no glow).
    #[inline]
    fn empty(&self, lo: f32, hi: f32) -> bool {
        let (a, b) = (self.index(lo), self.index(hi));
        self.active.get(b + 1).zip(self.active.get(a)).is_some_and(|(x, y)| x == y)
    }
}

/// The data and LAO grids: dimensions, the scale between them, the world-to-index map.
#[derive(Debug, Clone, Copy)]
struct Grids {
    /// Data voxels per axis.
    n: [usize; 3],
    /// LAO voxels per axis.
    g: [usize; 3],
    /// Data voxels per LAO voxel, per axis: `(n − 1)/(g − 1)`.
    r: [f64; 3],
    /// World vector to data-index vector.
    w2i: DMat3,
    /// The reference length: the smallest spacing.
    h: f64,
}

impl Grids {
    fn new(volume: &Volume, params: &LaoParams) -> Result<Grids> {
        let n = volume.dims();
        let g = params.resolution.dims(n)?;
        let r = [0, 1, 2].map(|a| (n[a] - 1) as f64 / (g[a] - 1) as f64);
        let geo = &volume.geometry;
        Ok(Grids { n, g, r, w2i: geo.index_to_world_linear().inverse(), h: geo.spacing.min_element() })
    }

    /// The data-index displacement of one reference length along world direction `d`.
    fn data_step(&self, d: [f64; 3]) -> DVec3 {
        self.h * (self.w2i * DVec3::from_array(d))
    }

    fn lao_voxels(&self) -> usize {
        self.g.iter().product()
    }
}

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
        let grids = Grids::new(&volume, &params)?;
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
                VoxelData::U8(v) => VoxelData::U8(transpose_yzx(v, n)),
                VoxelData::I8(v) => VoxelData::I8(transpose_yzx(v, n)),
                VoxelData::U16(v) => VoxelData::U16(transpose_yzx(v, n)),
                VoxelData::I16(v) => VoxelData::I16(transpose_yzx(v, n)),
                VoxelData::U32(v) => VoxelData::U32(transpose_yzx(v, n)),
                VoxelData::I32(v) => VoxelData::I32(transpose_yzx(v, n)),
                VoxelData::F32(v) => VoxelData::F32(transpose_yzx(v, n)),
                VoxelData::F64(v) => VoxelData::F64(transpose_yzx(v, n)),
            }));
        }
        Ok(pass)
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
    let mut pass = LaoPass::new(volume, lut, *params)?;
    progress.start("lao", params.directions as u64);
    let r = pass.add_directions(params.directions, progress);
    progress.finish();
    r?;
    Ok(pass.volume())
}

/// `I_k` of one direction (unweighted, no bias) at every point of the LAO grid, evaluated point
/// by point exactly as the core's formula says: `M` trilinear samples per point. The readable
/// specification the sweep is checked against, and the per-voxel loop a GPU shader runs; slow
/// on the CPU (for tests and small volumes).
pub fn reference_direction(
    volume: &Volume,
    lut: &TfLut,
    params: &LaoParams,
    dir: [f64; 3],
) -> Result<Vec<f32>> {
    params.validate()?;
    let grids = Grids::new(volume, params)?;
    let tables = Tables::new(lut, params.spacing(), params.emission);
    let v = grids.data_step(dir);
    let steps: Vec<DVec3> = (0..params.samples).map(|i| v * params.sample_distance(i)).collect();
    let [g0, g1, g2] = grids.g;
    let inv_m = 1.0 / params.samples as f32;
    Ok(with_voxels!(volume.data(), data => {
        let data = data.as_slice();
        (0..g0 * g1 * g2)
            .into_par_iter()
            .map(|idx| {
                let p = [idx % g0, (idx / g0) % g1, idx / (g0 * g1)];
                let x = DVec3::new(
                    p[0] as f64 * grids.r[0],
                    p[1] as f64 * grids.r[1],
                    p[2] as f64 * grids.r[2],
                );
                // Step 1: walk the samples outwards, attenuating the light of each by those before.
                let (mut s, mut t) = (0f32, 1f32);
                for off in &steps {
                    let e = tables.index(trilinear(data, grids.n, (x + *off).to_array()));
                    let (b, g) = (tables.trans[e], tables.glow.as_ref().map_or(1.0, |g| g[e]));
                    s += t * g;
                    t *= b;
                }
                // Step 2: the mean over the samples.
                s * inv_m
            })
            .collect()
    }))
}

/// The raw value at data position `p` (clamped into the box `[0, n − 1]³`) by trilinear
/// interpolation.
fn trilinear<T: Voxel>(data: &[T], n: [usize; 3], p: [f64; 3]) -> f32 {
    let mut c = [0usize; 3];
    let mut f = [0f32; 3];
    for a in 0..3 {
        let x = p[a].clamp(0.0, (n[a] - 1) as f64);
        let i = (x.floor() as usize).min(n[a] - 2);
        c[a] = i;
        f[a] = (x - i as f64) as f32;
    }
    let (sy, sz) = (n[0], n[0] * n[1]);
    let at = |dx: usize, dy: usize, dz: usize| -> f32 {
        data.get(c[0] + dx + sy * (c[1] + dy) + sz * (c[2] + dz)).map_or(0.0, |v| v.to_f32())
    };
    let lerp = |a: f32, b: f32, t: f32| a + t * (b - a);
    // Across y and z first, then along x: the order the sweep's rows use.
    let l0 = lerp(lerp(at(0, 0, 0), at(0, 1, 0), f[1]), lerp(at(0, 0, 1), at(0, 1, 1), f[1]), f[2]);
    let l1 = lerp(lerp(at(1, 0, 0), at(1, 1, 0), f[1]), lerp(at(1, 0, 1), at(1, 1, 1), f[1]), f[2]);
    lerp(l0, l1, f[0])
}

/// `⌊x⌋` for finite `x` of moderate size, without a libm call.
#[inline(always)]
fn floor(x: f64) -> i64 {
    let i = x as i64;
    i - ((i as f64) > x) as i64
}

/// Most slices whose sum planes are computed together.
const GROUP: usize = 8;

/// The running sum, written by several threads at disjoint voxels.
struct SharedSum {
    ptr: *mut f32,
    len: usize,
}

// SAFETY: the methods below are only called with voxels that no other thread touches during
// the same `Sweep::run` (each voxel belongs to exactly one slice and each slice to one chunk),
// and the borrow `SharedSum::new` took outlives the run.
unsafe impl Sync for SharedSum {}

impl SharedSum {
    fn new(sum: &mut [f32]) -> SharedSum {
        SharedSum { ptr: sum.as_mut_ptr(), len: sum.len() }
    }

    /// Adds `v[x]` to voxel `start + x·stride` for every `x`; voxels past the end are ignored
    /// (they cannot occur).
    #[inline]
    fn add_row(&self, start: usize, stride: usize, v: &[f32]) {
        let end = v.len().checked_sub(1).map(|l| start + l * stride);
        if end.is_none_or(|e| e >= self.len) {
            return;
        }
        if stride == 1 {
            // SAFETY: `start + v.len() − 1 < len` (checked above), and no other thread touches
            // these voxels (see the `Sync` impl).
            let row = unsafe { std::slice::from_raw_parts_mut(self.ptr.add(start), v.len()) };
            for (o, &x) in row.iter_mut().zip(v) {
                *o += x;
            }
        } else {
            for (k, &x) in v.iter().enumerate() {
                // SAFETY: in bounds (the last index was checked above), not shared.
                unsafe { *self.ptr.add(start + k * stride) += x }
            }
        }
    }
}

impl SharedSum {
    /// Adds `v` in runs of `run` consecutive voxels, run `r` starting at `start + r·stride`;
    /// nothing if the last voxel is past the end (it cannot be).
    #[inline]
    fn add_runs(&self, start: usize, stride: usize, run: usize, v: &[f32]) {
        if run == 0 || v.is_empty() {
            return;
        }
        let runs = v.len() / run;
        if start + (runs - 1) * stride + run > self.len {
            return;
        }
        for (r, chunk) in v.chunks_exact(run).enumerate() {
            // SAFETY: in bounds (the last run was checked above); no other thread touches these
            // voxels (see the `Sync` impl).
            let row = unsafe { std::slice::from_raw_parts_mut(self.ptr.add(start + r * stride), run) };
            for (o, &x) in row.iter_mut().zip(chunk) {
                *o += x;
            }
        }
    }
}

/// One direction's sweep: the frame, the lattice and the window sizes (module docs, steps 1–2).
#[derive(Debug, Clone)]
struct Sweep {
    grids: Grids,
    /// Real LAO axes of the row axis x', the other axis y', the plane axis z'.
    axes: [usize; 3],
    /// z' runs against the real axis.
    flip: bool,
    /// LAO voxels along x', y', z'.
    gp: [usize; 3],
    /// The lattice step ũ along a line, in the (x', y', z') frame, `ũ_z ∈ (0, 1]`.
    u: [f64; 3],
    /// Lattice steps per sample.
    q: usize,
    /// M.
    m: usize,
    /// Lattice steps from a point to its first sample.
    c_off: f64,
    /// `q·(M − 1)`: the planes a window spans beyond its own.
    span: i64,
    /// Window of a sum plane: `gp[0] + 5` by `gp[1] + 5`.
    wi: usize,
    hi: usize,
    /// Window of a transmittance plane.
    wa: usize,
    ha: usize,
    /// Slices per group.
    group: usize,
    /// Transmittance planes kept in the ring.
    ring: usize,
}

impl Sweep {
    fn new(grids: &Grids, params: &LaoParams, dir: [f64; 3]) -> Result<Sweep> {
        let v = grids.data_step(dir);
        let delta = params.spacing();
        let u = [0, 1, 2].map(|a| v[a] / grids.r[a] * delta);
        // Step 1: the plane axis is the largest component (ties to z, then y).
        let c = if u[2].abs() >= u[0].abs() && u[2].abs() >= u[1].abs() {
            2
        } else if u[1].abs() >= u[0].abs() {
            1
        } else {
            0
        };
        let (a0, a1) = match c {
            0 => (1, 2),
            1 => (0, 2),
            _ => (0, 1),
        };
        let uz = u[c].abs();
        if !(uz.is_finite() && uz > 0.0) {
            return Err(CoreError::InvalidParameter(format!("LAO direction {dir:?} has no extent")));
        }
        let q = if uz <= 1.0 { 1 } else { uz.ceil() as usize };
        let ut = [u[a0] / q as f64, u[a1] / q as f64, uz / q as f64];
        let m = params.samples;
        let span = (q * (m - 1)) as i64;
        let gp = [grids.g[a0], grids.g[a1], grids.g[c]];
        let (wi, hi) = (gp[0] + 5, gp[1] + 5);
        let spread = |x: f64| (span as f64 * x.abs()).ceil() as usize + 1;
        // Group only slices whose planes share transmittance planes (within one span).
        let group = (1 + (span as f64 * ut[2]).floor() as usize).clamp(1, GROUP);
        let range = ((group - 1) as f64 / ut[2]).ceil() as usize + 2 + span as usize;
        Ok(Sweep {
            grids: *grids,
            axes: [a0, a1, c],
            flip: u[c] < 0.0,
            gp,
            u: ut,
            q,
            m,
            c_off: q as f64 * (params.offset / delta + 0.5),
            span,
            wi,
            hi,
            wa: wi + spread(ut[0]),
            ha: hi + spread(ut[1]),
            group,
            ring: range + 2,
        })
    }

    /// Sum planes a group keeps.
    fn sum_slots(&self) -> usize {
        2 * self.group
    }

    /// Scratch bytes of all chunks.
    fn scratch_bytes(&self, glow: bool) -> usize {
        let per = self.ring * self.wa * self.ha * if glow { 2 } else { 1 }
            + self.sum_slots() * self.wi * self.hi
            + 2 * self.m
            + self.wa
            + self.grids.n.iter().copied().max().unwrap_or(0)
            + if self.axes[0] != 0 { self.group * self.gp[0] * self.gp[1] } else { 0 };
        per.saturating_mul(4).saturating_mul(self.chunks())
    }

    fn check_scratch(&self, glow: bool) -> Result<()> {
        let b = self.scratch_bytes(glow);
        if b > MAX_SCRATCH_BYTES {
            return Err(CoreError::InvalidParameter(format!(
                "LAO would need {} MiB of scratch per direction: use fewer samples or a lower resolution",
                b >> 20
            )));
        }
        Ok(())
    }

    /// Chunks of slices run in parallel: one per thread, at least 8 slices each.
    fn chunks(&self) -> usize {
        rayon::current_num_threads().min(self.gp[2] / 8).max(1)
    }

    /// Origin `(i, j)` of sum plane `t`'s window.
    #[inline]
    fn origin_i(&self, t: i64) -> (i64, i64) {
        let t = t as f64;
        (floor(-t * self.u[0]) - 2, floor(-t * self.u[1]) - 2)
    }

    /// Origin of transmittance plane `t`'s window: it covers the windows of the sum planes
    /// `t − span ..= t` that read it.
    #[inline]
    fn origin_a(&self, t: i64) -> (i64, i64) {
        let (a, b) = (self.origin_i(t), self.origin_i(t - self.span));
        (a.0.min(b.0), a.1.min(b.1))
    }

    /// The data position of lattice position `(x', y', z')` (frame coordinates).
    #[inline]
    fn data_pos(&self, p: [f64; 3]) -> [f64; 3] {
        let mut real = [0f64; 3];
        real[self.axes[0]] = p[0];
        real[self.axes[1]] = p[1];
        real[self.axes[2]] = if self.flip { (self.gp[2] - 1) as f64 - p[2] } else { p[2] };
        [0, 1, 2].map(|a| real[a] * self.grids.r[a])
    }

    /// Line parameter `t* = z/ũ_z` of slice `z`, the plane below it and the fraction.
    #[inline]
    fn slice_t(&self, z: usize) -> (f64, i64, f32) {
        let ts = z as f64 / self.u[2];
        let t0 = floor(ts);
        (ts, t0, (ts - t0 as f64) as f32)
    }

    /// Runs the sweep over every slice, adding `weight·I_k` into `sum`.
    fn run<T: Voxel>(
        &self,
        data: &[T],
        layout: &Layout,
        tables: &Tables,
        weight: f32,
        sum: &SharedSum,
        scratch: &mut Vec<ChunkState>,
    ) {
        let gz = self.gp[2];
        let chunks = self.chunks();
        if scratch.len() < chunks {
            scratch.resize_with(chunks, ChunkState::default);
        }
        scratch[..chunks].par_iter_mut().enumerate().for_each(|(c, st)| {
            let (z0, z1) = (c * gz / chunks, (c + 1) * gz / chunks);
            st.prepare(self, tables.glow.is_some());
            // Slices from the far end of the direction backwards, a group at a time.
            let mut top = z1;
            while top > z0 {
                let bottom = top.saturating_sub(self.group).max(z0);
                let zs: Vec<usize> = (bottom..top).rev().collect();
                self.sum_planes(data, layout, tables, st, &zs);
                for (k, &z) in zs.iter().enumerate() {
                    self.slice(st, z, k, zs.len(), weight, sum);
                }
                self.flush_group(st, &zs, sum);
                top = bottom;
            }
        });
    }

    /// Step 5 for slice `z` (frame coordinates), the `k`-th of its group: the trilinear
    /// interpolation of the sums of the planes `t0` and `t0 + 1` around each voxel, added into
    /// the running sum (rows along a real axis other than x go to the group buffer first).
    fn slice(&self, st: &mut ChunkState, z: usize, k: usize, n: usize, weight: f32, sum: &SharedSum) {
        let (ts, t0, ft) = self.slice_t(z);
        let slot = |t: i64| st.sum_tags.iter().position(|&x| x == t);
        let (Some(s0), Some(s1)) = (slot(t0), slot(t0 + 1)) else { return };
        // The voxel's line through the lattice: constant fractions over the slice.
        let (xi, yi) = (-ts * self.u[0], -ts * self.u[1]);
        let (bi, bj) = (floor(xi), floor(yi));
        let (fx, fy) = ((xi - bi as f64) as f32, (yi - bj as f64) as f32);
        let w = [
            (1.0 - ft) * (1.0 - fy) * (1.0 - fx),
            (1.0 - ft) * (1.0 - fy) * fx,
            (1.0 - ft) * fy * (1.0 - fx),
            (1.0 - ft) * fy * fx,
            ft * (1.0 - fy) * (1.0 - fx),
            ft * (1.0 - fy) * fx,
            ft * fy * (1.0 - fx),
            ft * fy * fx,
        ]
        .map(|x| x * weight);
        let g = self.grids.g;
        let strides = [1, g[0], g[0] * g[1]];
        let [a0, a1, c] = self.axes;
        let zr = if self.flip { self.gp[2] - 1 - z } else { z };
        let plane = self.wi * self.hi;
        let ChunkState { sums, row, group_buf, .. } = st;
        let (p0, p1) = (&sums[s0 * plane..(s0 + 1) * plane], &sums[s1 * plane..(s1 + 1) * plane]);
        let (o0, o1) = (self.origin_i(t0), self.origin_i(t0 + 1));
        let (wi, gx, gy) = (self.wi, self.gp[0], self.gp[1]);
        let row = &mut row[..gx];
        for y in 0..gy {
            let j = y as i64 + bj;
            let r0 = ((j - o0.1) as usize * wi) + (bi - o0.0) as usize;
            let r1 = ((j - o1.1) as usize * wi) + (bi - o1.0) as usize;
            let ((a, a1_), (b, b1)) = (taps(p0, r0, gx), taps(p0, r0 + wi, gx));
            let ((cc, c1), (d, d1)) = (taps(p1, r1, gx), taps(p1, r1 + wi, gx));
            trilerp_row(row, [a, a1_, b, b1, cc, c1, d, d1], w);
            if strides[a0] == 1 {
                sum.add_row(y * strides[a1] + zr * strides[c], 1, row);
            } else {
                // Interleaved: voxel x's values of the group's n slices side by side, in the
                // order of their real coordinate (the order they lie in memory).
                let km = if self.flip { k } else { n - 1 - k };
                let dst = &mut group_buf[y * gx * n..(y + 1) * gx * n];
                for (o, &v) in dst.iter_mut().skip(km).step_by(n).zip(row.iter()) {
                    *o = v;
                }
            }
        }
    }

    /// Adds a group's buffered slices into the running sum when the rows run along a strided
    /// axis (plane axis x): for every voxel of the slice plane, the group's slices are
    /// consecutive voxels in memory.
    fn flush_group(&self, st: &mut ChunkState, zs: &[usize], sum: &SharedSum) {
        let [a0, a1, c] = self.axes;
        let g = self.grids.g;
        let strides = [1, g[0], g[0] * g[1]];
        if strides[a0] == 1 || zs.is_empty() {
            return;
        }
        let (gx, gy, n) = (self.gp[0], self.gp[1], zs.len());
        let real = |z: usize| if self.flip { self.gp[2] - 1 - z } else { z };
        // In memory the group starts at its smallest real coordinate.
        let start = zs.iter().map(|&z| real(z)).min().unwrap_or(0);
        for y in 0..gy {
            let buf = &st.group_buf[y * gx * n..(y + 1) * gx * n];
            sum.add_runs(start * strides[c] + y * strides[a1], strides[a0], n, buf);
        }
    }

    /// Step 4 for the slices `zs` of a group: the sum planes `t0`, `t0 + 1` of each (those not
    /// already kept), computed together so that each transmittance row is loaded once for all.
    fn sum_planes<T: Voxel>(
        &self,
        data: &[T],
        layout: &Layout,
        tables: &Tables,
        st: &mut ChunkState,
        zs: &[usize],
    ) {
        let mut need: Vec<i64> =
            zs.iter().flat_map(|&z| [self.slice_t(z).1, self.slice_t(z).1 + 1]).collect();
        need.sort_unstable();
        need.dedup();
        // Slots: keep the planes computed before that are needed again.
        let mut new: Vec<(i64, usize)> = vec![];
        let mut free = (0..self.sum_slots()).filter(|&s| !need.contains(&st.sum_tags[s]));
        for &t in &need {
            if !st.sum_tags.contains(&t) {
                if let Some(s) = free.next() {
                    new.push((t, s));
                }
            }
        }
        if new.is_empty() {
            return;
        }
        // The transmittance planes they read.
        for &(t, _) in &new {
            for m in 0..self.m {
                self.trans_plane(data, layout, tables, st, t + (self.q * m) as i64);
            }
        }
        let (wi, hi, wa) = (self.wi, self.hi, self.wa);
        let plane_a = wa * self.ha;
        let ring = self.ring as i64;
        let inv_m = 1.0 / self.m as f32;
        let origins: Vec<(i64, i64)> = new.iter().map(|&(t, _)| self.origin_i(t)).collect();
        let j_lo = origins.iter().map(|o| o.1).min().unwrap_or(0);
        let j_hi = origins.iter().map(|o| o.1).max().unwrap_or(0) + hi as i64;
        let t_first = new[0].0;
        let oas: Vec<(i64, i64)> =
            (t_first..=new[new.len() - 1].0 + self.span).map(|tau| self.origin_a(tau)).collect();
        let ChunkState { sums, trans, glow, offsets, empty_rows, .. } = st;
        let ha = self.ha;
        let ones = self.m as f32 * inv_m;
        let plane_i = wi * hi;
        let m = self.m;
        offsets.resize(m, 0);
        for j in j_lo..j_hi {
            for (k, &(t, slot)) in new.iter().enumerate() {
                if j < origins[k].1 || j >= origins[k].1 + hi as i64 {
                    continue;
                }
                // Where row j of each transmittance plane t + qm starts, in this plane's columns.
                let mut all_empty = true;
                for (mm, o) in offsets.iter_mut().enumerate() {
                    let tau = t + (self.q * mm) as i64;
                    let oa = oas[(tau - t_first) as usize];
                    let (ring_slot, row) = (tau.rem_euclid(ring) as usize, (j - oa.1) as usize);
                    *o = ring_slot * plane_a + row * wa + (origins[k].0 - oa.0) as usize;
                    all_empty &= empty_rows.get(ring_slot * ha + row).copied().unwrap_or(false);
                }
                let jl = (j - origins[k].1) as usize;
                let out = &mut sums[slot * plane_i + jl * wi..slot * plane_i + (jl + 1) * wi];
                if all_empty {
                    // Every factor is 1: the sum is M·(1/M), as the kernel would compute it.
                    out.fill(ones);
                } else {
                    window_sums(trans, glow.as_deref(), offsets, out, inv_m);
                }
            }
        }
        for &(t, s) in &new {
            st.sum_tags[s] = t;
        }
    }

    /// Step 3: makes sure transmittance plane `t` is in its ring slot.
    fn trans_plane<T: Voxel>(
        &self,
        data: &[T],
        layout: &Layout,
        tables: &Tables,
        st: &mut ChunkState,
        t: i64,
    ) {
        let slot = t.rem_euclid(self.ring as i64) as usize;
        if st.trans_tags[slot] == t {
            return;
        }
        let (wa, ha) = (self.wa, self.ha);
        let oa = self.origin_a(t);
        let tau = t as f64 + self.c_off;
        let plane = wa * ha;
        let a0 = self.axes[0];
        let ChunkState { trans, glow, line, empty_rows, .. } = st;
        let b_plane = &mut trans[slot * plane..(slot + 1) * plane];
        let mut g_plane = glow.as_mut().map(|g| &mut g[slot * plane..(slot + 1) * plane]);
        for jl in 0..ha {
            let j = oa.1 + jl as i64;
            let p0 =
                self.data_pos([oa.0 as f64 + tau * self.u[0], j as f64 + tau * self.u[1], tau * self.u[2]]);
            let b = &mut b_plane[jl * wa..(jl + 1) * wa];
            let g = g_plane.as_mut().map(|g| &mut g[jl * wa..(jl + 1) * wa]);
            let empty = sample_row(data, layout, tables, p0, a0, self.grids.r[a0], line, b, g);
            if let Some(e) = empty_rows.get_mut(slot * ha + jl) {
                *e = empty;
            }
        }
        st.trans_tags[slot] = t;
    }
}

/// The planes one chunk keeps.
#[derive(Debug, Clone, Default)]
struct ChunkState {
    /// Transmittance planes `B`, `ring` of them, `wa × ha` each; slot `t mod ring`.
    trans: Vec<f32>,
    /// Per row of every slot: true if the row is empty (`B = G = 1` throughout).
    empty_rows: Vec<bool>,
    /// Glow planes `G` beside them, when τ emits.
    glow: Option<Vec<f32>>,
    trans_tags: Vec<i64>,
    /// Sum planes `I_k`, `wi × hi` each, and the plane each slot holds.
    sums: Vec<f32>,
    sum_tags: Vec<i64>,
    /// Where a window's rows start in the transmittance ring.
    offsets: Vec<usize>,
    /// One line of data, interpolated across a row.
    line: Vec<f32>,
    /// One row of a slice's result.
    row: Vec<f32>,
    /// A group's slices, when their rows are strided in memory.
    group_buf: Vec<f32>,
}

impl ChunkState {
    /// Sizes the buffers for `s` (growing them, never shrinking, so that a pass reuses them
    /// from one direction to the next) and forgets every plane.
    fn prepare(&mut self, s: &Sweep, glow: bool) {
        let plane = s.wa * s.ha;
        let slots = s.sum_slots();
        let grow = |v: &mut Vec<f32>, n: usize| {
            if v.len() < n {
                v.resize(n, 0.0);
            }
        };
        grow(&mut self.trans, s.ring * plane);
        if self.empty_rows.len() < s.ring * s.ha {
            self.empty_rows.resize(s.ring * s.ha, false);
        }
        match (&mut self.glow, glow) {
            (Some(g), true) => grow(g, s.ring * plane),
            (g, true) => *g = Some(vec![0.0; s.ring * plane]),
            (g, false) => *g = None,
        }
        self.trans_tags.clear();
        self.trans_tags.resize(s.ring, i64::MIN);
        grow(&mut self.sums, slots * s.wi * s.hi);
        self.sum_tags.clear();
        self.sum_tags.resize(slots, i64::MIN);
        self.offsets.resize(s.m, 0);
        grow(&mut self.line, s.grids.n.iter().copied().max().unwrap_or(2));
        grow(&mut self.row, s.gp[0]);
        if s.axes[0] != 0 {
            grow(&mut self.group_buf, s.group * s.gp[0] * s.gp[1]);
        }
    }

    fn byte_size(&self) -> usize {
        4 * (self.trans.len()
            + self.glow.as_ref().map_or(0, |g| g.len())
            + self.sums.len()
            + self.line.len()
            + self.row.len()
            + self.group_buf.len())
            + 8 * (self.trans_tags.len() + self.sum_tags.len() + self.offsets.len())
            + self.empty_rows.len()
    }
}

/// Step 4's kernel: for every column `c` of `out`,
/// `out[c] = inv_m · Σ_m g[o_m + c]·Π_{l<m} b[o_l + c]` (`g` = 1 when absent), the rows of
/// the window's planes starting at `offsets`. Columns are taken 16 at a time with the running
/// products and sums in registers; with AVX2 where the CPU has it (the same operations, so the
/// same result).
fn window_sums(b: &[f32], g: Option<&[f32]>, offsets: &[usize], out: &mut [f32], inv_m: f32) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { window_sums_avx2(b, g, offsets, out, inv_m) };
        return;
    }
    window_sums_impl(b, g, offsets, out, inv_m);
}

/// [`window_sums`] with AVX2 intrinsics: 16 columns in four registers (running products and
/// sums), the same multiplications and additions in the same order as the portable loop.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn window_sums_avx2(b: &[f32], g: Option<&[f32]>, offsets: &[usize], out: &mut [f32], inv_m: f32) {
    use std::arch::x86_64::*;
    let w = out.len();
    let reach = offsets.iter().max().map_or(0, |&o| o + w);
    if reach > b.len() || g.is_some_and(|g| reach > g.len()) {
        return window_sums_impl(b, g, offsets, out, inv_m);
    }
    let k = _mm256_set1_ps(inv_m);
    let (pb, pg, po) = (b.as_ptr(), g.map(|g| g.as_ptr()), out.as_mut_ptr());
    let mut c = 0;
    // SAFETY (the blocks): every load is at o + c + 8r + 8 ≤ o + w ≤ reach ≤ the slice's length
    // (checked above), every store at c + 8R ≤ w = out.len().
    while c + 32 <= w {
        window_block_avx2::<4>(pb.add(c), pg.map(|g| g.add(c)), offsets, po.add(c), k);
        c += 32;
    }
    while c + 8 <= w {
        window_block_avx2::<1>(pb.add(c), pg.map(|g| g.add(c)), offsets, po.add(c), k);
        c += 8;
    }
    window_sums_columns(b, g, offsets, out, inv_m, c);
}

/// `8·R` columns of [`window_sums_avx2`], with `R` independent chains of products so that the
/// multiplications' latency overlaps.
///
/// # Safety
/// AVX2; `b + o`, `g + o` for every offset `o`, and `out`, valid for `8·R` floats.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn window_block_avx2<const R: usize>(
    b: *const f32,
    g: Option<*const f32>,
    offsets: &[usize],
    out: *mut f32,
    k: std::arch::x86_64::__m256,
) {
    use std::arch::x86_64::*;
    let mut t = [_mm256_set1_ps(1.0); R];
    let mut s = [_mm256_setzero_ps(); R];
    match g {
        Some(g) => {
            for &o in offsets {
                for r in 0..R {
                    s[r] = _mm256_add_ps(s[r], _mm256_mul_ps(t[r], _mm256_loadu_ps(g.add(o + 8 * r))));
                    t[r] = _mm256_mul_ps(t[r], _mm256_loadu_ps(b.add(o + 8 * r)));
                }
            }
        }
        None => {
            for &o in offsets {
                for r in 0..R {
                    s[r] = _mm256_add_ps(s[r], t[r]);
                    t[r] = _mm256_mul_ps(t[r], _mm256_loadu_ps(b.add(o + 8 * r)));
                }
            }
        }
    }
    for (r, &v) in s.iter().enumerate() {
        _mm256_storeu_ps(out.add(8 * r), _mm256_mul_ps(v, k));
    }
}

/// The portable [`window_sums`]: 8 columns at a time in arrays the compiler keeps in registers.
fn window_sums_impl(b: &[f32], g: Option<&[f32]>, offsets: &[usize], out: &mut [f32], inv_m: f32) {
    const CB: usize = 8;
    fn block(x: &[f32], o: usize, c: usize) -> Option<&[f32; 8]> {
        x.get(o + c..o + c + 8).and_then(|r| <&[f32; 8]>::try_from(r).ok())
    }
    let w = out.len();
    let mut c = 0;
    while c + CB <= w {
        let mut t = [1f32; CB];
        let mut s = [0f32; CB];
        for &o in offsets {
            let (Some(bb), gg) = (block(b, o, c), g.and_then(|g| block(g, o, c))) else { continue };
            match gg {
                Some(gg) => {
                    for l in 0..CB {
                        s[l] += t[l] * gg[l];
                    }
                }
                None => {
                    for l in 0..CB {
                        s[l] += t[l];
                    }
                }
            }
            for l in 0..CB {
                t[l] *= bb[l];
            }
        }
        for (o, &v) in out[c..c + CB].iter_mut().zip(&s) {
            *o = v * inv_m;
        }
        c += CB;
    }
    window_sums_columns(b, g, offsets, out, inv_m, c);
}

/// [`window_sums`] for the columns from `from` on, one at a time.
fn window_sums_columns(
    b: &[f32],
    g: Option<&[f32]>,
    offsets: &[usize],
    out: &mut [f32],
    inv_m: f32,
    from: usize,
) {
    for (cc, o) in out.iter_mut().enumerate().skip(from) {
        let (mut t, mut s) = (1f32, 0f32);
        for &off in offsets {
            s += match g {
                Some(g) => t * g.get(off + cc).copied().unwrap_or(1.0),
                None => t,
            };
            t *= b.get(off + cc).copied().unwrap_or(1.0);
        }
        *o = s * inv_m;
    }
}

/// Step 5's kernel: `out[x] = Σ_i w[i]·taps[i][x]`, with AVX2 where the CPU has it.
fn trilerp_row(out: &mut [f32], taps: [&[f32]; 8], w: [f32; 8]) {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { trilerp_row_avx2(out, taps, w) };
        return;
    }
    trilerp_row_impl(out, taps, w);
}

/// [`trilerp_row`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn trilerp_row_avx2(out: &mut [f32], taps: [&[f32]; 8], w: [f32; 8]) {
    trilerp_row_impl(out, taps, w);
}

#[inline(always)]
fn trilerp_row_impl(out: &mut [f32], taps: [&[f32]; 8], w: [f32; 8]) {
    let [a, a1, b, b1, c, c1, d, d1] = taps;
    for (o, ((((a, a1), (b, b1)), (c, c1)), (d, d1))) in
        out.iter_mut().zip(a.iter().zip(a1).zip(b.iter().zip(b1)).zip(c.iter().zip(c1)).zip(d.iter().zip(d1)))
    {
        *o = w[0] * a + w[1] * a1 + w[2] * b + w[3] * b1 + w[4] * c + w[5] * c1 + w[6] * d + w[7] * d1;
    }
}

/// Two neighbouring runs of `n` values of a row from `r`: `p[r..r+n]` and `p[r+1..r+n+1]`.
#[inline(always)]
fn taps(p: &[f32], r: usize, n: usize) -> (&[f32], &[f32]) {
    (&p[r..r + n], &p[r + 1..r + n + 1])
}

/// Where the voxels are in memory: the real dimensions and the stride of each real axis (the
/// data as stored, or a copy with y fastest for sweeps whose rows run along y).
#[derive(Debug, Clone, Copy)]
struct Layout {
    n: [usize; 3],
    strides: [usize; 3],
}

impl Layout {
    /// x fastest, as a [`Volume`] stores its voxels.
    fn xyz(n: [usize; 3]) -> Layout {
        Layout { n, strides: [1, n[0], n[0] * n[1]] }
    }

    /// y fastest, then z, then x ([`transpose_yzx`]).
    fn yzx(n: [usize; 3]) -> Layout {
        Layout { n, strides: [n[1] * n[2], 1, n[1]] }
    }
}

/// A copy of x-fastest voxels with y fastest, then z, then x.
fn transpose_yzx<T: Copy + Send + Sync + Default>(v: &[T], n: [usize; 3]) -> Vec<T> {
    let [nx, ny, nz] = n;
    let mut out = vec![T::default(); v.len()];
    out.par_chunks_mut(ny * nz).enumerate().for_each(|(x, plane)| {
        for (z, row) in plane.chunks_mut(ny).enumerate() {
            for (y, o) in row.iter_mut().enumerate() {
                if let Some(&val) = v.get(x + nx * (y + ny * z)) {
                    *o = val;
                }
            }
        }
    });
    out
}

/// Samples τ along a row of lattice points whose first sample sits at data position `p0`, the
/// others `step` apart along data axis `axis`: `b = 1 − α_Δ`, `g = 1 + c_E`. Positions are
/// clamped into the data box. The data are interpolated across the row once per data voxel
/// along it (bilinear, constant weights), then along the row per sample (linear): together the
/// trilinear interpolation. Returns true if the whole row is empty (`B = G = 1`).
#[allow(clippy::too_many_arguments)]
fn sample_row<T: Voxel>(
    data: &[T],
    layout: &Layout,
    tables: &Tables,
    p0: [f64; 3],
    axis: usize,
    step: f64,
    line: &mut [f32],
    b: &mut [f32],
    g: Option<&mut [f32]>,
) -> bool {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { sample_row_avx2(data, layout, tables, p0, axis, step, line, b, g) };
    }
    sample_row_impl(data, layout, tables, p0, axis, step, line, b, g)
}

/// [`sample_row`] compiled for AVX2.
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn sample_row_avx2<T: Voxel>(
    data: &[T],
    layout: &Layout,
    tables: &Tables,
    p0: [f64; 3],
    axis: usize,
    step: f64,
    line: &mut [f32],
    b: &mut [f32],
    g: Option<&mut [f32]>,
) -> bool {
    sample_row_impl(data, layout, tables, p0, axis, step, line, b, g)
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sample_row_impl<T: Voxel>(
    data: &[T],
    layout: &Layout,
    tables: &Tables,
    p0: [f64; 3],
    axis: usize,
    step: f64,
    line: &mut [f32],
    b: &mut [f32],
    g: Option<&mut [f32]>,
) -> bool {
    let n = layout.n;
    let (o1, o2) = ((axis + 1) % 3, (axis + 2) % 3);
    let top = |a: usize| (n[a] - 1) as f64;
    // The cell of a clamped coordinate (≥ 0, so truncation is the floor) and the fraction.
    let cell = |v: f64, a: usize| {
        let v = v.clamp(0.0, top(a));
        let i = (v as usize).min(n[a] - 2);
        (i, (v - i as f64) as f32)
    };
    let w = b.len();
    if w == 0 {
        return true;
    }
    let x0 = p0[axis];
    // Step 1: across the row, the bilinear interpolation of the two constant axes, once per
    // data voxel along it.
    let ((c1, f1), (c2, f2)) = (cell(p0[o1], o1), cell(p0[o2], o2));
    let (s1, s2, sa) = (layout.strides[o1], layout.strides[o2], layout.strides[axis]);
    let first = cell(x0, axis).0;
    let last = cell(x0 + (w - 1) as f64 * step, axis).0 + 1;
    let base = c1 * s1 + c2 * s2;
    let lerp = |a: f32, b: f32, t: f32| a + t * (b - a);
    if sa == 1 {
        let span = base + first..base + last + 1;
        let rows = (
            data.get(span.clone()),
            data.get(span.start + s1..span.end + s1),
            data.get(span.start + s2..span.end + s2),
            data.get(span.start + s1 + s2..span.end + s1 + s2),
        );
        if let (Some(r00), Some(r10), Some(r01), Some(r11)) = rows {
            for ((l, (&v00, &v10)), (&v01, &v11)) in
                line[first..last + 1].iter_mut().zip(r00.iter().zip(r10)).zip(r01.iter().zip(r11))
            {
                *l = lerp(lerp(v00.to_f32(), v10.to_f32(), f1), lerp(v01.to_f32(), v11.to_f32(), f1), f2);
            }
        }
    } else {
        let at = |k: usize| data.get(k).map_or(0.0, |v| v.to_f32());
        for (xi, l) in line.iter_mut().enumerate().take(last + 1).skip(first) {
            let k = base + xi * sa;
            *l = lerp(lerp(at(k), at(k + s1), f1), lerp(at(k + s2), at(k + s1 + s2), f1), f2);
        }
    }
    // Step 2: along the row, the linear interpolation at each sample.
    if step == 1.0 {
        // Full resolution: the cells follow each other and the fraction is constant. Samples
        // before the first cell take the first voxel, those past the last cell the last.
        let c0 = floor(x0);
        let phi = (x0 - c0 as f64) as f32;
        let nx = n[axis] as i64;
        let lo = (-c0).clamp(0, w as i64) as usize;
        let hi = (nx - 1 - c0).clamp(lo as i64, w as i64) as usize;
        b[..lo].fill(line[0]);
        b[hi..].fill(line[n[axis] - 1]);
        if hi > lo {
            let c = (c0 + lo as i64) as usize;
            let (l0, l1) = (&line[c..c + hi - lo], &line[c + 1..c + 1 + hi - lo]);
            for (v, (&a, &bb)) in b[lo..hi].iter_mut().zip(l0.iter().zip(l1)) {
                *v = lerp(a, bb, phi);
            }
        }
    } else {
        for (i, v) in b.iter_mut().enumerate() {
            let (c, f) = cell(x0 + i as f64 * step, axis);
            *v = lerp(line[c], line[c + 1], f);
        }
    }
    // Step 3: τ, unless the whole row maps to empty space (then B = G = 1 exactly, as the
    // table would give, without the look-ups).
    let (lo, hi) = b.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    if tables.empty(lo, hi) {
        b.fill(1.0);
        if let Some(g) = g {
            g.fill(1.0);
        }
        return true;
    }
    let trans = tables.trans.as_slice();
    match (g, tables.glow.as_ref()) {
        (Some(g), Some(glow)) => {
            for (v, g) in b.iter_mut().zip(g.iter_mut()) {
                let e = tables.index(*v);
                *v = trans.get(e).copied().unwrap_or(1.0);
                *g = glow.get(e).copied().unwrap_or(1.0);
            }
        }
        _ => {
            for v in b.iter_mut() {
                *v = trans.get(tables.index(*v)).copied().unwrap_or(1.0);
            }
        }
    }
    false
}
