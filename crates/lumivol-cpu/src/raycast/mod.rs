//! The ray caster's per-ray loops, one per [`Mode`], in voxel-index space.
//!
//! A world ray `o + t·d` (d unit, t in world units) is mapped to index space once per ray; the
//! march steps `t` by `Δt = step · min(spacing)`, so every step is the same world length and
//! one opacity-corrected τ table serves all samples (a last partial step is corrected exactly).

use crate::normals::{NormalVolume, ShadeTable};
use crate::sample::{IllumSampler, Sampler};
use crate::shading::{combine, terms};
use glam::{Mat3, Vec3, Vec3A, Vec4};
use lumivol_core::clip::{clip_segment_f32, MAX_HALFSPACES};
use lumivol_core::correct_opacity;
use lumivol_core::grid::Occupancy;
use lumivol_core::render::{Material, Mode, Shading};
use lumivol_core::tf::TfLut;
use lumivol_core::Voxel;

mod index;
mod walk;

pub(crate) use index::{FineIndex, LutIndex};
pub(crate) use walk::WalkGrid;
use walk::{BrickWalk, EMPTY, OCCUPIED};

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
    /// Brick occupancy for the mode (DVR: τ-classified; iso: range holds the iso-value); the
    /// march reads its fine level, the walk grid holds the coarse one.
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
    /// Raw iso-value and [`Mode::projection_sign`]: the rescale slope's sign (inside:
    /// sign·(raw − iso) ≥ 0; MIP maximises sign·raw), negated for MinIP.
    pub raw_iso: f32,
    pub iso_sign: f32,
    /// Premultiplied colour of the isosurface, `[r, g, b, 1]`.
    pub iso_color: [f32; 4],
    /// The clip's half-spaces in index space and how many are used ([`lumivol_core::clip`];
    /// `clip_planes` in frame.wgsl).
    pub clip: ([[f32; 4]; MAX_HALFSPACES], usize),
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

/// Casts one ray of `mode` through the volume sampled by `s`; a DVR or iso ray with skipping
/// walks only `span`, outside which it can meet no occupied brick (samples keep their places
/// on the grid of the whole volume).
#[inline(always)]
pub(crate) fn cast<T: Voxel>(s: &Sampler<T>, f: &FrameCtx, ray: &IndexRay, span: [f32; 2]) -> RayResult {
    let none = RayResult { rgba: [0.0; 4], depth: f32::INFINITY, samples: 0 };
    // Step 0: the ray's segment inside the volume's box, cut to the clip's kept region (the
    // samples start on the cut, so a cut surface is sampled where it lies).
    let Some((t0, t1)) = ray.clip(f.box_max) else { return none };
    let (planes, count) = &f.clip;
    let Some((t0, t1)) = clip_segment_f32(&planes[..*count], ray.o, ray.d, t0, t1) else { return none };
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
                return march(s, f, ray, t0, t1, a.max(t0).max(span[0]), b.min(t1).min(span[1]));
            }
            march(s, f, ray, t0, t1, t0, t1)
        }
        Mode::Iso => march_iso(s, f, ray, t0, t1, span),
        // MinIP is MIP of the opposite sign (the brick walk's bounds follow the sign).
        Mode::Mip | Mode::MinIp => march_mip(s, f, ray, t0, t1),
        Mode::Average => march_average(s, f, ray, t0, t1),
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
    let inv_dt = 1.0 / f.dt;
    let step = Vec3A::from(ray.d * f.dt);
    if w1 <= w0 {
        return RayResult { rgba: [0.0; 4], depth, samples };
    }
    'bricks: for (brick, t_in, t_out) in BrickWalk::new(f.walk, ray, w0, w1) {
        // Step 1: skip bricks that τ maps to zero opacity.
        // (The walk grid's border ends the ray, as leaving the grid does on the GPU.)
        match f.walk.occupied.get(brick) {
            Some(&OCCUPIED) => {}
            Some(&EMPTY) if f.skip => continue,
            Some(&EMPTY) => {}
            _ => break,
        }
        // (Times 1/Δt rather than over Δt: a division's latency stood at every occupied
        // brick's start. The two ends use the same expression, so bricks still share no sample
        // and miss none.)
        let k_start = ceil_pos((t_in - t0) * inv_dt);
        let k_end = ceil_pos((t_out - t0) * inv_dt).min(n_full + 1);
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
///
/// The walk covers only `span` (bricks outside it hold no part of the surface); samples keep
/// their places on the grid t0 + k·Δt.
fn march_iso<T: Voxel>(
    s: &Sampler<T>,
    f: &FrameCtx,
    ray: &IndexRay,
    t0: f32,
    t1: f32,
    span: [f32; 2],
) -> RayResult {
    let inside = |v: f32| (v - f.raw_iso) * f.iso_sign;
    let mut samples = 0u32;
    let n = ceil_pos((t1 - t0) / f.dt);
    let mut prev: Option<f32> = None;
    let mut hit: Option<f32> = None;
    'bricks: for (brick, t_in, t_out) in BrickWalk::new(f.walk, ray, t0.max(span[0]).min(t1), t1.min(span[1]))
    {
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

/// Average intensity projection: the mean data value of the samples t0 + k·Δt (k = 0…n, the
/// last at t1) through the box, coloured by τ there (α uncorrected, as MIP's). Every sample
/// counts, empty space too, so nothing is skipped.
fn march_average<T: Voxel>(s: &Sampler<T>, f: &FrameCtx, ray: &IndexRay, t0: f32, t1: f32) -> RayResult {
    let n = ceil_pos((t1 - t0) / f.dt);
    // Step 1: the sum of the raw samples (the rescale is linear: the mean commutes with it).
    let mut sum = 0f64;
    for k in 0..=n {
        let t = (t0 + k as f32 * f.dt).min(t1);
        sum += s.trilinear((ray.o + ray.d * t).to_array()) as f64;
    }
    // Step 2: τ at the mean.
    let mean = (sum / (n + 1) as f64) as f32;
    let e = f.lut.rgba[f.lut.index(mean)];
    RayResult { rgba: [e[0] * e[3], e[1] * e[3], e[2] * e[3], e[3]], depth: t0, samples: n + 1 }
}

#[cfg(test)]
pub(crate) mod test_util {
    use super::IndexRay;
    use glam::Vec3;
    use lumivol_core::grid::BrickGrid;
    use lumivol_core::volume::{Geometry, Volume, VoxelData};

    /// The brick grid of an empty n³ byte volume.
    pub fn grid(n: usize) -> BrickGrid {
        let v = Volume::new([n; 3], VoxelData::U8(vec![0; n * n * n].into()), Geometry::default()).unwrap();
        BrickGrid::new(&v)
    }

    /// An index-space ray from `o` along `d` (normalised).
    pub fn ray(o: Vec3, d: Vec3) -> IndexRay {
        let d = d.normalize();
        IndexRay { o, d, inv_d: d.recip(), to_eye: -d }
    }

    /// A tiny deterministic generator of numbers in [0, 1) (the tests need no crate for it).
    pub fn lcg(state: &mut u64) -> f32 {
        *state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (*state >> 40) as f32 / (1u64 << 24) as f32
    }
}
