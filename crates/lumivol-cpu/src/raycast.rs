//! The ray caster's per-ray loops, one per [`Mode`], in voxel-index space.
//!
//! A world ray `o + t·d` (d unit, t in world units) is mapped to index space once per ray; the
//! march steps `t` by `Δt = step · min(spacing)`, so every step is the same world length and
//! one opacity-corrected τ table serves all samples (a last partial step is corrected exactly).

use crate::normals::{NormalVolume, ShadeTable};
use crate::sample::{IllumSampler, Sampler};
use crate::shading::{combine, terms};
use glam::{Mat3, Vec3, Vec4};
use lumivol_core::correct_opacity;
use lumivol_core::grid::{BrickGrid, Occupancy, BRICK};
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
    pub grid: &'a BrickGrid,
    /// Brick occupancy for the mode (DVR: τ-classified; iso: range holds the iso-value).
    pub occupancy: &'a Occupancy,
    /// Index-space box around the occupied bricks (DVR), `None` when none is occupied.
    pub occupied_box: Option<(Vec3, Vec3)>,
    pub skip: bool,
    /// World step.
    pub dt: f32,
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

/// `⌈x⌉` for x ≥ 0 without a libm call.
#[inline(always)]
fn ceil_pos(x: f32) -> u32 {
    let i = x as u32;
    i + ((i as f32) < x) as u32
}

/// The bricks a ray crosses between `t0` and `t1`, front to back, by a 3D DDA (Amanatides &
/// Woo 1987; pbrt-v4's majorant-grid walk): yields `(brick, t_enter, t_exit)`.
pub(crate) struct BrickWalk {
    cell: [i32; 3],
    dims: [i32; 3],
    stride: [i32; 3],
    step: [i32; 3],
    t_max: [f32; 3],
    t_delta: [f32; 3],
    t_enter: f32,
    t1: f32,
    done: bool,
}

impl BrickWalk {
    /// Starts the walk at `t0`.
    #[inline(always)]
    pub fn new(grid: &BrickGrid, ray: &IndexRay, t0: f32, t1: f32) -> BrickWalk {
        let b = BRICK as f32;
        let p = ray.o + ray.d * t0;
        let cell = grid.brick_of(p.to_array()).map(|c| c as i32);
        let dims = grid.dims.map(|d| d as i32);
        let mut step = [0i32; 3];
        let mut t_max = [f32::INFINITY; 3];
        let mut t_delta = [f32::INFINITY; 3];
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
        let stride = [1, dims[0], dims[0] * dims[1]];
        BrickWalk { cell, dims, stride, step, t_max, t_delta, t_enter: t0, t1, done: false }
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
            // The axis whose brick face comes first, branching on scalars so the state stays
            // in registers (indexing the arrays by a variable axis would spill them).
            let [tx, ty, tz] = self.t_max;
            let axis = if tx < ty {
                if tx < tz {
                    0
                } else {
                    2
                }
            } else if ty < tz {
                1
            } else {
                2
            };
            let t_in = self.t_enter;
            let t_face = match axis {
                0 => tx,
                1 => ty,
                _ => tz,
            };
            // (Not `f32::min`: neither is NaN, and its NaN handling costs instructions here.)
            let t_out = if t_face < self.t1 { t_face } else { self.t1 };
            let [cx, cy, cz] = self.cell;
            let idx = (cx * self.stride[0] + cy * self.stride[1] + cz * self.stride[2]) as usize;
            // Advance to the next brick (or end the walk) before yielding this one.
            if t_out >= self.t1 {
                self.done = true;
            } else {
                let (c, n) = match axis {
                    0 => (cx + self.step[0], self.dims[0]),
                    1 => (cy + self.step[1], self.dims[1]),
                    _ => (cz + self.step[2], self.dims[2]),
                };
                self.done = c < 0 || c >= n;
                match axis {
                    0 => {
                        self.cell[0] = c;
                        self.t_max[0] = tx + self.t_delta[0];
                    }
                    1 => {
                        self.cell[1] = c;
                        self.t_max[1] = ty + self.t_delta[1];
                    }
                    _ => {
                        self.cell[2] = c;
                        self.t_max[2] = tz + self.t_delta[2];
                    }
                }
                self.t_enter = t_out;
            }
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
            // Walk only the box around the occupied bricks; samples keep their places on the
            // grid t0 + k·Δt of the whole volume.
            if f.skip {
                let Some((lo, hi)) = f.occupied_box else { return none };
                let shifted = IndexRay { o: ray.o - lo, ..*ray };
                let Some((a, b)) = shifted.clip(hi - lo) else { return none };
                return march_dvr(s, f, ray, t0, t1, a.max(t0), b.min(t1));
            }
            march_dvr(s, f, ray, t0, t1, t0, t1)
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

/// Direct volume rendering: front-to-back compositing `C += (1−A)·α·c, A += (1−A)·α`
/// (TECHNIQUES.md §0), with empty-space skipping and early ray termination.
/// The ray crosses the volume over `[t0, t1]`; only `[w0, w1]` ⊂ it can hold visible samples.
fn march_dvr<T: Voxel>(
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
    let step = ray.d * f.dt;
    if w1 <= w0 {
        return RayResult { rgba: [0.0; 4], depth, samples };
    }
    'bricks: for (brick, t_in, t_out) in BrickWalk::new(f.grid, ray, w0, w1) {
        // Step 1: skip bricks that τ maps to zero opacity.
        if f.skip && !f.occupancy.coarse[brick] {
            continue;
        }
        let k_start = ceil_pos((t_in - t0) / f.dt);
        let k_end = ceil_pos((t_out - t0) / f.dt).min(n_full + 1);
        // Positions advance incrementally inside a brick, from an exact start at its entry.
        let mut p = ray.o + ray.d * (t0 + k_start as f32 * f.dt);
        for k in k_start..k_end {
            let here = p;
            p += step;
            // Step 2: skip samples in fine bricks τ leaves empty, else reconstruct and classify.
            let (cell, frac) = s.cell_coords_inside(here.to_array());
            if f.skip && !f.occupancy.fine_occupied(f.grid.fine_of_cell(cell)) {
                continue;
            }
            let base = s.linear(cell);
            let v = s.interpolate(base, frac);
            samples += 1;
            let i = f.lut.index(v);
            debug_assert!(i < f.lut_step.len());
            // SAFETY: `index` clamps into the table, and `lut_step` has the table's length.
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
            if f.shading != Shading::None {
                c = Vec4::from_array(shade_in_cell(s, f, here, Some((base, frac)), c.to_array(), ray));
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
    'bricks: for (brick, t_in, t_out) in BrickWalk::new(f.grid, ray, t0, t1) {
        // Step 1: skip bricks wholly outside the surface (no value at or beyond the iso-value).
        if f.skip && !f.occupancy.coarse[brick] {
            continue;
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
    for (brick, t_in, t_out) in BrickWalk::new(f.grid, ray, t0, t1) {
        let r = f.grid.ranges[brick];
        let brick_best = if sign > 0.0 { r[1] } else { -r[0] };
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
