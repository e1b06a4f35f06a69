//! The ray caster's per-ray loops, one per [`Mode`], in voxel-index space.
//!
//! A world ray `o + t·d` (d unit, t in world units) is mapped to index space once per ray; the
//! march steps `t` by `Δt = step · min(spacing)`, so every step is the same world length and
//! one opacity-corrected τ table serves all samples (a last partial step is corrected exactly).

use crate::normals::{NormalVolume, ShadeTable};
use crate::sample::{truncate, IllumSampler, Sampler};
use crate::shading::{combine, terms};
use glam::{Mat3, Vec3, Vec3A, Vec3Swizzles, Vec4};
use lumivol_core::correct_opacity;
use lumivol_core::grid::{BrickGrid, Occupancy, BRICK, FINE};
use lumivol_core::render::{Material, Mode, Shading};
use lumivol_core::tf::TfLut;
use lumivol_core::Voxel;

/// Everything a ray needs that does not change within a frame.
pub(crate) struct FrameCtx<'a> {
    pub mode: Mode,
    pub shading: Shading,
    pub material: Material,
    /// τ corrected for the step, premultiplied: `[α_Δ·rgb, α_Δ]`.
    pub lut_step: &'a [[f32; 4]],
    /// τ as set (uncorrected α), for partial steps, MIP and iso colours.
    pub lut: &'a TfLut,
    /// The entry of a raw value in either table.
    pub lut_index: LutIndex,
    /// The grid as the walk indexes it, with the mode's occupancy.
    pub walk: &'a WalkGrid,
    /// The grid's fine level, for the per-sample test.
    pub fine: FineIndex,
    /// Brick occupancy for the mode (DVR: τ-classified; iso: range holds the iso-value).
    pub occupancy: &'a Occupancy,
    /// Index-space box around the occupied bricks (DVR), `None` when none is occupied.
    pub occupied_box: Option<(Vec3, Vec3)>,
    pub skip: bool,
    /// World step, and its inverse.
    pub dt: f32,
    pub inv_dt: f32,
    /// Step in reference lengths (voxels of the smallest spacing).
    pub step_vox: f32,
    /// Index-space upper corner (n − 1 per axis).
    pub box_max: Vec3,
    /// Maps an index-space gradient to a world-space one: `(D·diag(s))^{-T}`.
    pub grad_to_world: Mat3,
    /// The illumination volume and the scale from data index to its index, when the shading
    /// model samples one.
    pub illum: Option<(IllumSampler<'a>, Vec3)>,
    /// Precomputed normals and this frame's table of their lighting terms, when shading uses
    /// them.
    pub normals: Option<(&'a NormalVolume, &'a ShadeTable)>,
    /// Unit vector toward the light, world.
    pub to_light: Vec3,
    pub ert: f32,
    /// Raw iso-value and the sign of the rescale slope (inside: sign·(raw − iso) ≥ 0; MIP
    /// maximises sign·raw).
    pub raw_iso: f32,
    pub iso_sign: f32,
    /// Premultiplied colour of the isosurface, `[r, g, b, 1]`.
    pub iso_color: [f32; 4],
}

/// The fine brick ([`FINE`]³ cells) of a sample position: the position scaled to fine-brick
/// units and clamped in floats (one SIMD `min` for the three axes), then truncated. It gives
/// the fine brick of the sample's clamped cell ([`Sampler::cell_coords_inside`]), since
/// ⌊p / F⌋ = ⌊⌊p⌋ / F⌋ for p ≥ 0.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FineIndex {
    /// Largest fine-brick coordinate per axis.
    max: Vec3A,
    stride_y: u32,
    stride_z: u32,
}

impl FineIndex {
    pub fn new(grid: &BrickGrid) -> FineIndex {
        let d = grid.fine_dims;
        FineIndex {
            max: Vec3A::new((d[0] - 1) as f32, (d[1] - 1) as f32, (d[2] - 1) as f32),
            stride_y: d[0] as u32,
            stride_z: (d[0] * d[1]) as u32,
        }
    }

    /// The linear index of the fine brick holding `p` (an index-space sample position). A NaN
    /// lane lands on the last fine brick (`minps` gives the bound), so the index is always in
    /// the grid.
    #[inline(always)]
    pub fn of(&self, p: Vec3A) -> usize {
        let q = (p * (1.0 / FINE as f32)).min(self.max);
        let [x, y, z, _] = truncate(q).map(|v| v as u32);
        x.wrapping_add(y.wrapping_mul(self.stride_y)).wrapping_add(z.wrapping_mul(self.stride_z)) as usize
    }
}

/// [`TfLut::index`] for the march's inner loop: the same entry, clamped in floats before one
/// truncation instead of after a saturating conversion.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LutIndex {
    raw_min: f32,
    scale: f32,
    /// The last entry, as a float.
    last: f32,
}

impl LutIndex {
    pub fn new(lut: &TfLut) -> LutIndex {
        LutIndex { raw_min: lut.raw_min, scale: lut.scale, last: lut.rgba.len().saturating_sub(1) as f32 }
    }

    /// The entry of raw value `v`, in `[0, last]` (NaN gives 0, as [`TfLut::index`] does).
    #[inline(always)]
    pub fn of(&self, v: f32) -> usize {
        let x = (v - self.raw_min) * self.scale + 0.5;
        // (`if` selects: maxss/minss, where `f32::clamp` adds NaN handling; NaN > 0 is false.)
        let x = if x > 0.0 { x } else { 0.0 };
        let x = if x < self.last { x } else { self.last };
        truncate(Vec3A::splat(x))[0] as usize
    }
}

/// What one ray returns.
#[derive(Debug, Clone, Copy)]
pub(crate) struct RayResult {
    /// Premultiplied colour and opacity.
    pub rgba: [f32; 4],
    /// First contributing ray parameter, or infinity.
    pub depth: f32,
    /// Samples reconstructed.
    pub samples: u32,
}

/// The ray in index space: `p(t) = o + t·d` for world parameter t.
#[derive(Debug, Clone, Copy)]
pub(crate) struct IndexRay {
    pub o: Vec3,
    pub d: Vec3,
    pub inv_d: Vec3,
    /// Unit vector toward the eye, world (for shading).
    pub to_eye: Vec3,
}

impl IndexRay {
    /// Entry and exit parameters of the box `[0, max]`, or `None` if the ray misses it.
    /// An axis the ray runs parallel to constrains nothing while the origin lies within the
    /// slab (a ray along a face sees the volume), and rules the ray out otherwise.
    pub fn clip(&self, max: Vec3) -> Option<(f32, f32)> {
        let (mut near, mut far) = (0f32, f32::INFINITY);
        for a in 0..3 {
            if self.d[a] == 0.0 {
                if self.o[a] < 0.0 || self.o[a] > max[a] {
                    return None;
                }
                continue;
            }
            let t0 = (0.0 - self.o[a]) * self.inv_d[a];
            let t1 = (max[a] - self.o[a]) * self.inv_d[a];
            near = near.max(t0.min(t1));
            far = far.min(t0.max(t1));
        }
        (far > near && far.is_finite()).then_some((near, far))
    }
}

/// A [`WalkGrid`] brick τ leaves empty.
pub(crate) const EMPTY: u8 = 0;
/// A [`WalkGrid`] brick that may hold visible samples.
pub(crate) const OCCUPIED: u8 = 1;
/// A [`WalkGrid`] brick outside the grid: the ray has left the volume.
pub(crate) const BORDER: u8 = 2;

/// The brick grid as [`BrickWalk`] indexes it, with one brick of border on every side: a walk
/// that rounding carries one face past the grid (the last ulp before t1) lands on a border
/// brick, where the marches stop, so the walk needs no test of its own for leaving the grid. Built per frame from the grid and
/// the mode's occupancy (40 000 entries for a 256³ volume).
pub(crate) struct WalkGrid {
    /// Bricks of the grid along x, y, z (without the border).
    dims: [i32; 3],
    /// Linear-index strides of the padded grid.
    stride: [i32; 3],
    /// Per padded brick: [`EMPTY`], [`OCCUPIED`] (may hold visible samples under the mode's
    /// occupancy: DVR, iso) or [`BORDER`].
    pub occupied: Vec<u8>,
    /// Per padded brick: the largest `sign·raw` a sample there can reach (MIP; −∞ on the
    /// border).
    pub best: Vec<f32>,
}

impl WalkGrid {
    /// The walk grid of `grid` under `occupancy`, with MIP's per-brick bests when `mip_sign`
    /// is given (the sign of the rescale slope).
    pub fn new(grid: &BrickGrid, occupancy: &Occupancy, mip_sign: Option<f32>) -> WalkGrid {
        let d = grid.dims;
        let p = d.map(|n| n + 2);
        let mut occupied = vec![BORDER; p[0] * p[1] * p[2]];
        let mut best = vec![f32::NEG_INFINITY; if mip_sign.is_some() { occupied.len() } else { 0 }];
        for z in 0..d[2] {
            for y in 0..d[1] {
                for x in 0..d[0] {
                    let (i, j) = (x + d[0] * (y + d[1] * z), x + 1 + p[0] * (y + 1 + p[1] * (z + 1)));
                    occupied[j] =
                        if occupancy.coarse.get(i).copied().unwrap_or(true) { OCCUPIED } else { EMPTY };
                    if let Some(sign) = mip_sign {
                        let r = grid.ranges[i];
                        best[j] = if sign > 0.0 { r[1] } else { -r[0] };
                    }
                }
            }
        }
        WalkGrid { dims: d.map(|n| n as i32), stride: [1, p[0] as i32, (p[0] * p[1]) as i32], occupied, best }
    }

    /// The grid brick holding index-space position `p`, clamped into the grid.
    #[inline(always)]
    fn brick_of(&self, p: Vec3) -> [i32; 3] {
        [0, 1, 2].map(|a| ((p[a].max(0.0) as i32) / BRICK as i32).min(self.dims[a] - 1))
    }
}

/// `⌈x⌉` for x ≥ 0 without a libm call.
#[inline(always)]
fn ceil_pos(x: f32) -> u32 {
    let i = x as u32;
    i + ((i as f32) < x) as u32
}

/// The bricks a ray crosses between `t0` and `t1`, front to back, by a 3D DDA (Amanatides &
/// Woo 1987; pbrt-v4's majorant-grid walk): yields `(brick, t_enter, t_exit)`.
///
/// Each step advances every axis whose brick face comes first (several at once where the ray
/// crosses an edge or a corner, which skips only bricks it would cross over zero length), by
/// masks rather than branches: which axis comes next is as good as random from brick to brick,
/// and branching on it cost a branch mispredicted per two bricks (measured by callgrind).
pub(crate) struct BrickWalk {
    /// The brick's linear index in the [`WalkGrid`], and its change for each mask of axes
    /// advanced at once.
    idx: i32,
    idx_step: [i32; 8],
    t_max: Vec3A,
    t_delta: Vec3A,
    t_enter: f32,
    t1: f32,
    done: bool,
}

impl BrickWalk {
    /// Starts the walk at `t0`.
    #[inline(always)]
    pub fn new(grid: &WalkGrid, ray: &IndexRay, t0: f32, t1: f32) -> BrickWalk {
        let b = BRICK as f32;
        let p = ray.o + ray.d * t0;
        let cell = grid.brick_of(p);
        let stride = grid.stride;
        let mut step = [0i32; 3];
        let mut t_max = [f32::INFINITY; 3];
        // An axis the ray runs along never reaches a face: t_max stays infinite (and t_delta
        // 0, so that the masked advance never forms ∞·0).
        let mut t_delta = [0f32; 3];
        for a in 0..3 {
            if ray.d[a] > 0.0 {
                step[a] = 1;
                t_max[a] = ((cell[a] + 1) as f32 * b - ray.o[a]) * ray.inv_d[a];
                t_delta[a] = b * ray.inv_d[a];
            } else if ray.d[a] < 0.0 {
                step[a] = -1;
                t_max[a] = (cell[a] as f32 * b - ray.o[a]) * ray.inv_d[a];
                t_delta[a] = -b * ray.inv_d[a];
            }
        }
        // Padded coordinates: brick c of the grid is c + 1 in the walk grid.
        let idx = (0..3).map(|a| (cell[a] + 1) * stride[a]).sum();
        // Bit a of the mask is axis a.
        let [sx, sy, sz] = [0, 1, 2].map(|a| step[a] * stride[a]);
        let idx_step = [0, sx, sy, sx + sy, sz, sx + sz, sy + sz, sx + sy + sz];
        BrickWalk {
            idx,
            idx_step,
            t_max: Vec3A::from_array(t_max),
            t_delta: Vec3A::from_array(t_delta),
            t_enter: t0,
            t1,
            done: false,
        }
    }
}

impl Iterator for BrickWalk {
    type Item = (usize, f32, f32);

    #[inline(always)]
    fn next(&mut self) -> Option<(usize, f32, f32)> {
        loop {
            if self.done {
                return None;
            }
            // The first brick face and the axes that reach it, in SIMD lanes: a comparison
            // lands in a mask and the advance is masked, where scalar code would branch. An
            // axis reaches it when its face comes no later than the other two: comparing with
            // the lanes rotated keeps the minimum off the path from one t_max to the next
            // (measured: the walk is bound by that path's latency).
            let t = self.t_max;
            let reach = t.cmple(t.yzx()) & t.cmple(t.zxy());
            let t_face = t.min_element();
            let t_in = self.t_enter;
            // (Not `f32::min`: neither is NaN, and its NaN handling costs instructions here.)
            let t_out = if t_face < self.t1 { t_face } else { self.t1 };
            let idx = self.idx as usize;
            // Advance to the next brick (or end the walk) before yielding this one.
            // SAFETY: a 3-lane mask has 3 bits; the table has all 8 of their values.
            self.idx += unsafe { *self.idx_step.get_unchecked(reach.bitmask() as usize & 7) };
            self.t_max += Vec3A::select(reach, self.t_delta, Vec3A::ZERO);
            // The ray's [t0, t1] lies in the grid, so the walk ends by t1; where rounding puts
            // a face just before t1 it steps once more, onto the walk grid's empty border.
            self.done = t_out >= self.t1;
            self.t_enter = t_out;
            if t_out > t_in {
                return Some((idx, t_in, t_out));
            }
        }
    }
}

/// Casts one ray of `mode` through the volume sampled by `s`.
#[inline(always)]
pub(crate) fn cast<T: Voxel>(s: &Sampler<T>, f: &FrameCtx, ray: &IndexRay) -> RayResult {
    let none = RayResult { rgba: [0.0; 4], depth: f32::INFINITY, samples: 0 };
    let Some((t0, t1)) = ray.clip(f.box_max) else { return none };
    match f.mode {
        Mode::Dvr => {
            // One loop per way of shading, so that the common ones carry no tests of the others.
            let march = match (f.shading, f.normals.is_some(), f.illum.is_some()) {
                (Shading::None, _, _) => march_dvr::<T, SHADE_NONE>,
                (Shading::Phong, true, false) => march_dvr::<T, SHADE_PHONG_TABLE>,
                _ => march_dvr::<T, SHADE_ANY>,
            };
            // Walk only the box around the occupied bricks; samples keep their places on the
            // grid t0 + k·Δt of the whole volume.
            if f.skip {
                let Some((lo, hi)) = f.occupied_box else { return none };
                let shifted = IndexRay { o: ray.o - lo, ..*ray };
                let Some((a, b)) = shifted.clip(hi - lo) else { return none };
                return march(s, f, ray, t0, t1, a.max(t0), b.min(t1));
            }
            march(s, f, ray, t0, t1, t0, t1)
        }
        Mode::Iso => march_iso(s, f, ray, t0, t1),
        Mode::Mip => march_mip(s, f, ray, t0, t1),
    }
}

/// The gradient at `p` in world space, by central differences.
#[inline(always)]
fn world_gradient<T: Voxel>(s: &Sampler<T>, f: &FrameCtx, p: Vec3) -> Vec3 {
    f.grad_to_world * Vec3::from(s.gradient(p.to_array()))
}

/// Shades a premultiplied sample at index-space position `p` with the frame's model.
#[inline(always)]
fn shade_at<T: Voxel>(s: &Sampler<T>, f: &FrameCtx, p: Vec3, c: [f32; 4], ray: &IndexRay) -> [f32; 4] {
    shade_in_cell(s, f, p, None, c, ray)
}

/// [`shade_at`] with `p`'s cell already found (its lower corner's linear index and the
/// fraction), as the DVR march has it.
#[inline(always)]
fn shade_in_cell<T: Voxel>(
    s: &Sampler<T>,
    f: &FrameCtx,
    p: Vec3,
    cell: Option<(usize, [f32; 3])>,
    c: [f32; 4],
    ray: &IndexRay,
) -> [f32; 4] {
    let (d, sp) = if !f.shading.needs_gradient() {
        (0.0, 0.0)
    } else if let Some((normals, table)) = f.normals {
        match cell {
            Some((base, frac)) => normals.terms_in_cell(s, table, base, frac),
            None => normals.sample_terms(s, table, p.to_array()),
        }
    } else {
        terms(world_gradient(s, f, p), f.to_light, ray.to_eye, &f.material)
    };
    let illum = match &f.illum {
        Some((i, scale)) => i.sample((p * *scale).to_array()),
        None => [1.0; 4],
    };
    combine(c, f.shading, illum, d, sp, &f.material)
}

/// [`march_dvr`] without shading.
const SHADE_NONE: u8 = 0;
/// [`march_dvr`] with Blinn-Phong from the precomputed normals' table and no illumination
/// volume.
const SHADE_PHONG_TABLE: u8 = 1;
/// [`march_dvr`] with any shading the frame asks for.
const SHADE_ANY: u8 = 2;

/// Direct volume rendering: front-to-back compositing `C += (1−A)·α·c, A += (1−A)·α`
/// (TECHNIQUES.md §0), with empty-space skipping and early ray termination.
/// The ray crosses the volume over `[t0, t1]`; only `[w0, w1]` ⊂ it can hold visible samples.
fn march_dvr<T: Voxel, const SHADE: u8>(
    s: &Sampler<T>,
    f: &FrameCtx,
    ray: &IndexRay,
    t0: f32,
    t1: f32,
    w0: f32,
    w1: f32,
) -> RayResult {
    let mut acc = Vec4::ZERO;
    let mut depth = f32::INFINITY;
    let mut samples = 0u32;
    // Samples sit at t0 + k·Δt whatever is skipped, so skipping never moves them; the n_full
    // full steps are followed by one partial step of length t1 − (t0 + n_full·Δt).
    let n_full = ((t1 - t0) / f.dt) as u32;
    let step = Vec3A::from(ray.d * f.dt);
    if w1 <= w0 {
        return RayResult { rgba: [0.0; 4], depth, samples };
    }
    'bricks: for (brick, t_in, t_out) in BrickWalk::new(f.walk, ray, w0, w1) {
        // Step 1: skip bricks that τ maps to zero opacity; the border ends the ray.
        match f.walk.occupied.get(brick) {
            Some(&OCCUPIED) => {}
            Some(&EMPTY) if f.skip => continue,
            Some(&EMPTY) => {}
            _ => break,
        }
        // (Times 1/Δt rather than over Δt: a division's latency stood at every occupied
        // brick's start. The two ends use the same expression, so bricks still share no sample
        // and miss none.)
        let k_start = ceil_pos((t_in - t0) * f.inv_dt);
        let k_end = ceil_pos((t_out - t0) * f.inv_dt).min(n_full + 1);
        // Positions advance incrementally inside a brick, from an exact start at its entry.
        let mut p = Vec3A::from(ray.o + ray.d * (t0 + k_start as f32 * f.dt));
        for k in k_start..k_end {
            let here = p;
            p += step;
            // Step 2: skip samples in fine bricks τ leaves empty, else reconstruct and classify.
            if f.skip && !f.occupancy.fine_occupied(f.fine.of(here)) {
                continue;
            }
            let (cell, frac) = s.cell_coords_inside(here);
            let base = s.linear(cell);
            let v = s.interpolate(base, frac);
            samples += 1;
            let i = f.lut_index.of(v);
            debug_assert!(i < f.lut_step.len());
            // SAFETY: `of` clamps into the table, and `lut_step` has the table's length.
            let mut c = Vec4::from_array(unsafe { *f.lut_step.get_unchecked(i) });
            if c.w <= 0.0 {
                continue;
            }
            // Step 3: the last sample stands for a partial step; correct its opacity exactly.
            if k == n_full {
                let seg = t1 - (t0 + k as f32 * f.dt);
                if seg <= f.dt * 1e-4 {
                    break 'bricks;
                }
                let e = f.lut.rgba[i];
                let a = correct_opacity(e[3], f.step_vox * seg / f.dt);
                c = Vec4::new(e[0] * a, e[1] * a, e[2] * a, a);
            }
            if depth.is_infinite() {
                depth = t0 + k as f32 * f.dt;
            }
            // Step 4: shade from the gradient and the illumination volume.
            match SHADE {
                SHADE_NONE => {}
                SHADE_PHONG_TABLE => {
                    if let Some((normals, table)) = f.normals {
                        let (d, sp) = normals.terms_in_cell(s, table, base, frac);
                        c = Vec4::from_array(combine(
                            c.to_array(),
                            Shading::Phong,
                            [1.0; 4],
                            d,
                            sp,
                            &f.material,
                        ));
                    }
                }
                _ => {
                    c = Vec4::from_array(shade_in_cell(
                        s,
                        f,
                        here.into(),
                        Some((base, frac)),
                        c.to_array(),
                        ray,
                    ))
                }
            }
            // Step 5: composite front to back; stop once nearly opaque.
            acc += c * (1.0 - acc.w);
            if acc.w >= f.ert {
                break 'bricks;
            }
        }
    }
    RayResult { rgba: acc.to_array(), depth, samples }
}

/// Isosurface: the first sample at or beyond the iso-value, refined by bisection between it and
/// the sample before, shaded with the gradient there.
fn march_iso<T: Voxel>(s: &Sampler<T>, f: &FrameCtx, ray: &IndexRay, t0: f32, t1: f32) -> RayResult {
    let inside = |v: f32| (v - f.raw_iso) * f.iso_sign;
    let mut samples = 0u32;
    let n = ceil_pos((t1 - t0) / f.dt);
    let mut prev: Option<f32> = None;
    let mut hit: Option<f32> = None;
    'bricks: for (brick, t_in, t_out) in BrickWalk::new(f.walk, ray, t0, t1) {
        // Step 1: skip bricks wholly outside the surface (no value at or beyond the iso-value).
        match f.walk.occupied.get(brick) {
            Some(&OCCUPIED) => {}
            Some(&EMPTY) if f.skip => continue,
            Some(&EMPTY) => {}
            _ => break,
        }
        let k_end = ceil_pos((t_out - t0) / f.dt).min(n + 1);
        let k_start = ceil_pos((t_in - t0) / f.dt);
        // The sample before this brick's first was outside: sampled there, or in a skipped
        // brick, which lies wholly outside. It brackets the surface for bisection.
        if k_start > 0 {
            prev = Some(t0 + (k_start - 1) as f32 * f.dt);
        }
        for k in k_start..k_end {
            let t = (t0 + k as f32 * f.dt).min(t1);
            samples += 1;
            if inside(s.trilinear((ray.o + ray.d * t).to_array())) >= 0.0 {
                // Step 2: bisection between the last sample outside and this one.
                let mut th = t;
                if let Some(mut tl) = prev {
                    for _ in 0..12 {
                        let tm = 0.5 * (tl + th);
                        samples += 1;
                        if inside(s.trilinear((ray.o + ray.d * tm).to_array())) >= 0.0 {
                            th = tm;
                        } else {
                            tl = tm;
                        }
                    }
                }
                hit = Some(th);
                break 'bricks;
            }
            prev = Some(t);
        }
    }
    let Some(th) = hit else {
        return RayResult { rgba: [0.0; 4], depth: f32::INFINITY, samples };
    };
    // Step 3: shade at the refined hit.
    let rgba = shade_at(s, f, ray.o + ray.d * th, f.iso_color, ray);
    RayResult { rgba, depth: th, samples }
}

/// Maximum intensity projection, coloured by τ at the maximum (α uncorrected: there is no
/// compositing). Bricks whose maximum cannot beat the running maximum are skipped.
fn march_mip<T: Voxel>(s: &Sampler<T>, f: &FrameCtx, ray: &IndexRay, t0: f32, t1: f32) -> RayResult {
    // Maximum of the data value: with a negative rescale slope that is the minimum raw value,
    // so compare sign·raw.
    let sign = f.iso_sign;
    let mut best = f32::NEG_INFINITY;
    let mut depth = f32::INFINITY;
    let mut samples = 0u32;
    let n = ceil_pos((t1 - t0) / f.dt);
    for (brick, t_in, t_out) in BrickWalk::new(f.walk, ray, t0, t1) {
        let (Some(&brick_best), Some(&EMPTY | &OCCUPIED)) =
            (f.walk.best.get(brick), f.walk.occupied.get(brick))
        else {
            break;
        };
        if f.skip && brick_best <= best {
            continue;
        }
        let k_end = ceil_pos((t_out - t0) / f.dt).min(n + 1);
        for k in ceil_pos((t_in - t0) / f.dt)..k_end {
            let t = (t0 + k as f32 * f.dt).min(t1);
            let v = sign * s.trilinear((ray.o + ray.d * t).to_array());
            samples += 1;
            if v > best {
                best = v;
                depth = t;
            }
        }
    }
    if best == f32::NEG_INFINITY {
        return RayResult { rgba: [0.0; 4], depth, samples };
    }
    let e = f.lut.rgba[f.lut.index(sign * best)];
    RayResult { rgba: [e[0] * e[3], e[1] * e[3], e[2] * e[3], e[3]], depth, samples }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lumivol_core::volume::{Geometry, Volume, VoxelData};

    fn grid(n: usize) -> BrickGrid {
        let v = Volume::new([n; 3], VoxelData::U8(vec![0; n * n * n]), Geometry::default()).unwrap();
        BrickGrid::new(&v)
    }

    fn ray(o: Vec3, d: Vec3) -> IndexRay {
        let d = d.normalize();
        IndexRay { o, d, inv_d: d.recip(), to_eye: -d }
    }

    /// A tiny deterministic generator (the tests need no crate for it).
    fn lcg(state: &mut u64) -> f32 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*state >> 40) as f32 / (1u64 << 24) as f32
    }

    /// The walk's segments tile [t0, t1] without gaps or overlaps, and each one's midpoint lies
    /// in the brick it names: for random rays, rays along axes and faces, and rays through
    /// brick edges and corners (where several axes advance at once).
    #[test]
    fn brick_walk_tiles_the_ray_with_the_bricks_it_crosses() {
        let n = 37; // 36 cells: 4.5 bricks per axis, a partial last brick
        let g = grid(n);
        let all = Occupancy { coarse: vec![true; g.ranges.len()], fine_bits: vec![] };
        let w = WalkGrid::new(&g, &all, None);
        let max = Vec3::splat((n - 1) as f32);
        let mut rays = vec![
            ray(Vec3::new(-5.0, 3.0, 4.0), Vec3::X),
            ray(Vec3::new(40.0, 0.0, 36.0), -Vec3::X),
            ray(Vec3::new(-1.0, -1.0, -1.0), Vec3::ONE),
            ray(Vec3::new(0.0, 8.0, 16.0), Vec3::new(1.0, 1.0, 0.0)),
            ray(Vec3::new(36.0, 36.0, 0.5), Vec3::new(-1.0, -1.0, 0.0)),
        ];
        let mut st = 7u64;
        for _ in 0..500 {
            let o = Vec3::new(lcg(&mut st), lcg(&mut st), lcg(&mut st)) * 60.0 - 12.0;
            let d = Vec3::new(lcg(&mut st), lcg(&mut st), lcg(&mut st)) * 2.0 - 1.0;
            if d.length() > 0.1 {
                rays.push(ray(o, d));
            }
        }
        let mut walked = 0;
        for r in &rays {
            let Some((t0, t1)) = r.clip(max) else { continue };
            let mut t = t0;
            for (idx, a, b) in BrickWalk::new(&w, r, t0, t1) {
                assert!((a - t).abs() <= 1e-4 * t1.abs().max(1.0), "gap or overlap at {t}: {a} ({r:?})");
                assert!(b > a && b <= t1, "{a}..{b} outside ..{t1}");
                let m = r.o + r.d * (0.5 * (a + b));
                let c = g.brick_of(m.to_array());
                let pd = g.dims.map(|n| n + 2);
                let want = c[0] + 1 + pd[0] * (c[1] + 1 + pd[1] * (c[2] + 1));
                if w.occupied[idx] == BORDER {
                    // Only the rounding error before t1, at the very end.
                    assert!(
                        b == t1 && b - a <= 1e-5 * t1.abs().max(1.0),
                        "border at {a}..{b} of ..{t1} ({r:?})"
                    );
                } else {
                    assert_eq!(idx, want, "segment {a}..{b} midpoint {m} ({r:?})");
                }
                t = b;
                walked += 1;
            }
            assert!((t - t1).abs() <= 1e-4 * t1.abs().max(1.0), "walk ended at {t}, not {t1}");
        }
        assert!(walked > 500, "{walked} segments");
    }

    /// The fine index of a position is the fine brick of the sampler's clamped cell there,
    /// inside the volume, a rounding error outside it, and on its last face; and the LUT
    /// index is [`TfLut::index`], NaN and out-of-range values included.
    #[test]
    fn fast_indices_agree_with_their_definitions() {
        for n in [36, 37] {
            let g = grid(n);
            let data = vec![0u8; n * n * n];
            let s = Sampler::new(&data, [n; 3]).unwrap();
            let fine = FineIndex::new(&g);
            let last = (n - 1) as f32;
            let mut st = 3u64;
            let mut ps: Vec<Vec3A> =
                (0..2000).map(|_| Vec3A::new(lcg(&mut st), lcg(&mut st), lcg(&mut st)) * last).collect();
            ps.extend([
                Vec3A::ZERO,
                Vec3A::splat(last),
                Vec3A::new(-1e-5, last + 1e-4, 1.9999),
                Vec3A::splat(2.0),
            ]);
            for p in ps {
                let (cell, _) = s.cell_coords_inside(p);
                assert_eq!(fine.of(p), g.fine_of_cell(cell), "n {n}, p {p}");
            }
            assert!(fine.of(Vec3A::splat(f32::NAN)) < g.fine_dims.iter().product(), "NaN lands in the grid");
        }
        let tf = lumivol_core::TransferFunction {
            name: "test".into(),
            space: lumivol_core::tf::TfSpace::Value,
            color: vec![[-1000.0, 0.0, 0.0, 0.0], [3000.0, 1.0, 1.0, 1.0]],
            opacity: vec![[-1000.0, 0.0], [200.0, 0.0], [3000.0, 1.0]],
            emission: vec![],
        };
        let range = lumivol_core::Range { min: -1000.0, max: 3000.0 };
        let lut = TfLut::new(&tf, range, lumivol_core::Rescale::default(), range).unwrap();
        let li = LutIndex::new(&lut);
        let mut st = 5u64;
        let mut vs: Vec<f32> = (0..5000).map(|_| lcg(&mut st) * 6000.0 - 1500.0).collect();
        vs.extend([f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -1000.0, 3000.0, 1e30, -1e30]);
        for v in vs {
            assert_eq!(li.of(v), lut.index(v), "raw {v}");
        }
    }
}
