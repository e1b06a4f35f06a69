//! The rays through a packed multiresolution volume: DVR with adaptive sampling and empty
//! blocks skipped, isosurfaces and MIP, all reconstructing with [`MultiresSampler::sample`].
//! `march_multires` in `multires.wgsl` mirrors [`MarchCtx::cast`]'s DVR loop step by step;
//! the level overlay ([`MarchCtx::shade`]'s overlay mode) is the CPU's only (the GPU caster
//! refuses it: `lumivol_gpu::multires::GpuMultires::supports`).

use super::{cells, MultiresIllum, MultiresSampler, MultiresScene};
use crate::raycast::{IndexRay, RayResult};
use crate::sample::IllumSampler;
use crate::shading::{combine, terms};
use glam::{Mat3, Vec3, Vec4};
use lumivol_core::correct_opacity;
use lumivol_core::multires::{LEVEL_COLORS, MAX_LEVELS};
use lumivol_core::render::{Material, Mode, RenderParams, Shading};
use lumivol_core::tf::TfLut;
use lumivol_core::Result;

/// Everything the rays of one frame share.
pub(super) struct MarchCtx<'a> {
    s: MultiresSampler<'a>,
    ranges: Vec<[f32; 2]>,
    /// Per block, its occupied cells ([`cells::block_occupancy`], made on a ray's first visit);
    /// empty without skipping.
    cells: Vec<std::sync::OnceLock<u64>>,
    /// Cell width in voxels, and its inverse.
    cell_w: f32,
    inv_cell_w: f32,
    lut: &'a TfLut,
    /// Per level, τ premultiplied and corrected for that level's step.
    lut_steps: Vec<Vec<[f32; 4]>>,
    illum: Option<(MultiresIllumSampler<'a>, Vec3)>,
    mode: Mode,
    shading: Shading,
    material: Material,
    to_light: Vec3,
    grad_to_world: Mat3,
    dt: f32,
    step_vox: f32,
    adaptive: bool,
    overlay: bool,
    skip: bool,
    ert: f32,
    raw_iso: f32,
    iso_sign: f32,
    iso_color: [f32; 4],
    box_max: Vec3,
}

/// An illumination volume in either layout.
enum MultiresIllumSampler<'a> {
    Grid(IllumSampler<'a>),
    Blocks(MultiresSampler<'a>),
}

impl<'a> MarchCtx<'a> {
    pub fn new(
        sc: &MultiresScene<'a>,
        p: &RenderParams,
        to_light: Vec3,
        cells: bool,
    ) -> Result<MarchCtx<'a>> {
        let vol = sc.volume.info();
        let lay = sc.volume.layout();
        let d = vol.dims;
        let geo = &vol.geometry;
        let rs = vol.rescale;
        let raw_iso = ((p.iso - rs.intercept) / rs.slope) as f32;
        let ic = sc.lut.rgba[sc.lut.index(raw_iso)];
        let levels = if sc.adaptive { lay.levels } else { 1 };
        let lut_steps = (0..levels).map(|l| sc.lut.for_step(p.step as f32 * (1u32 << l) as f32)).collect();
        let illum = match sc.illum.filter(|_| p.shading.needs_illumination()) {
            Some(MultiresIllum::Grid(i)) => IllumSampler::new(i).map(|s| {
                let scale = Vec3::from_array([0, 1, 2].map(|a| (i.dims[a] - 1) as f32 / (d[a] - 1) as f32));
                (MultiresIllumSampler::Grid(s), scale)
            }),
            Some(MultiresIllum::Blocks(data)) => Some((
                MultiresIllumSampler::Blocks(MultiresSampler::with_data(lay, sc.atlas, data)),
                Vec3::ONE,
            )),
            None => None,
        };
        let s = MultiresSampler::new(sc.volume, sc.atlas);
        let cells = match cells && p.empty_space_skipping && p.mode == Mode::Dvr {
            true => (0..lay.block_count()).map(|_| std::sync::OnceLock::new()).collect(),
            false => Vec::new(),
        };
        let cell_w = lay.block as f32 / cells::CELLS as f32;
        Ok(MarchCtx {
            s,
            ranges: sc.volume.stats().iter().map(|s| s.range).collect(),
            cells,
            cell_w,
            inv_cell_w: 1.0 / cell_w,
            lut: sc.lut,
            lut_steps,
            illum,
            mode: p.mode,
            shading: p.shading,
            material: p.material,
            to_light,
            grad_to_world: geo.index_to_world_linear().inverse().transpose().as_mat3(),
            dt: (p.step * geo.spacing.min_element()) as f32,
            step_vox: p.step as f32,
            adaptive: sc.adaptive,
            overlay: sc.overlay,
            skip: p.empty_space_skipping,
            ert: p.ert_threshold,
            raw_iso,
            iso_sign: rs.slope.signum() as f32,
            iso_color: [ic[0], ic[1], ic[2], 1.0],
            box_max: Vec3::from_array(d.map(|n| (n - 1) as f32)),
        })
    }

    /// One ray of the frame's mode.
    pub fn cast(&self, ray: &IndexRay) -> RayResult {
        let none = RayResult { rgba: [0.0; 4], depth: f32::INFINITY, samples: 0 };
        let Some((t0, t1)) = ray.clip(self.box_max) else { return none };
        match self.mode {
            Mode::Dvr => self.march_dvr(ray, t0, t1),
            Mode::Iso => self.march_iso(ray, t0, t1),
            Mode::Mip => self.march_mip(ray, t0, t1),
            // Refused for multiresolution frames (lumivol_engine's View::validate): τ-empty
            // blocks keep no samples, and these projections read empty space too.
            Mode::MinIp | Mode::Average => none,
        }
    }

    /// The ray parameter where `ray` leaves block `b`'s box `[b·B − ½, (b+1)·B − ½]`.
    fn block_exit(&self, ray: &IndexRay, b: [usize; 3]) -> f32 {
        let bs = self.s.layout().block as f32;
        Self::box_exit(ray, b.map(|c| c as f32 * bs - 0.5), bs)
    }

    /// The ray parameter where `ray` leaves the box `[lo, lo + w]` (per axis).
    fn box_exit(ray: &IndexRay, lo: [f32; 3], w: f32) -> f32 {
        let mut far = f32::INFINITY;
        for (a, &l) in lo.iter().enumerate() {
            if ray.d[a] == 0.0 {
                continue;
            }
            let (t0, t1) = ((l - ray.o[a]) * ray.inv_d[a], (l + w - ray.o[a]) * ray.inv_d[a]);
            far = far.min(t0.max(t1));
        }
        far
    }

    /// The unoccupied cell of block `b` holding `p`, as its lower corner, if it is one.
    #[inline(always)]
    fn empty_cell(&self, b: [usize; 3], p: [f32; 3]) -> Option<[f32; 3]> {
        let mask = *self
            .cells
            .get(self.s.layout().linear(b))?
            .get_or_init(|| cells::block_occupancy(&self.s, self.lut, b));
        let bs = self.s.layout().block as f32;
        let n = cells::CELLS;
        let i = [0, 1, 2].map(|a| {
            let local = p[a] + 0.5 - b[a] as f32 * bs;
            ((local * self.inv_cell_w).max(0.0) as usize).min(n - 1)
        });
        if mask >> (i[0] + n * (i[1] + n * i[2])) & 1 == 1 {
            return None;
        }
        Some([0, 1, 2].map(|a| b[a] as f32 * bs - 0.5 + i[a] as f32 * self.cell_w))
    }

    /// Samples to advance in block `b` at level `l`: 2ˡ with adaptive sampling, else 1.
    #[inline(always)]
    fn stride(&self, l: usize) -> u32 {
        if self.adaptive {
            1 << l.min(MAX_LEVELS - 1)
        } else {
            1
        }
    }

    /// Direct volume rendering, front to back (TECHNIQUES.md §0) over the sample grid
    /// `t0 + k·Δt`, k advancing by the block's stride.
    fn march_dvr(&self, ray: &IndexRay, t0: f32, t1: f32) -> RayResult {
        let mut acc = Vec4::ZERO;
        let mut depth = f32::INFINITY;
        let mut samples = 0u32;
        let n_full = ((t1 - t0) / self.dt) as u32;
        let mut k = 0u32;
        while k <= n_full {
            let t = t0 + k as f32 * self.dt;
            let p = ray.o + ray.d * t;
            // Step 1: the block here; skip it to its exit when it is empty (not stored) or,
            // with empty-space skipping, transparent.
            let b = self.s.block_of(p.to_array());
            let (l, skip) = self.s.march_entry(b, self.skip);
            if skip {
                let next = ((self.block_exit(ray, b) - t0) / self.dt).ceil();
                k = (next as u32).max(k + 1);
                continue;
            }
            // Step 1b: skip an unoccupied cell of the block to its exit, by whole strides
            // (the samples taken are those the march takes without it; the GPU's march has
            // no cells).
            let m = self.stride(l);
            if let Some(lo) = self.empty_cell(b, p.to_array()) {
                let past = (Self::box_exit(ray, lo, self.cell_w) - t0) / self.dt - k as f32;
                k += m * (((past - 1e-3).max(0.0) / m as f32) as u32).max(1);
                continue;
            }
            // Step 2: reconstruct with interblock interpolation and classify, the opacity
            // corrected for the block's step (2ˡ·Δt with adaptive sampling).
            let v = self.s.sample_in(&self.s.slot(b), p.to_array());
            samples += 1;
            let i = self.lut.index(v);
            let lvl = if self.adaptive { l } else { 0 };
            let mut c = Vec4::from_array(self.lut_steps[lvl][i]);
            let here = k;
            k += m;
            if c.w <= 0.0 {
                continue;
            }
            // Step 3: a step cut short by the ray's exit is corrected exactly.
            // (With a stride of 1 that is the last sample, k = n_full, as at full resolution.)
            if here + m > n_full {
                let seg = t1 - t;
                if seg <= self.dt * 1e-4 {
                    break;
                }
                let e = self.lut.rgba[i];
                let a = correct_opacity(e[3], self.step_vox * seg / self.dt);
                c = Vec4::new(e[0] * a, e[1] * a, e[2] * a, a);
            }
            if depth.is_infinite() {
                depth = t;
            }
            // Step 4: shade from the gradient and the illumination volume.
            c = Vec4::from_array(self.shade(p, c.to_array(), ray));
            // Step 5: composite front to back; stop once nearly opaque.
            acc += c * (1.0 - acc.w);
            if acc.w >= self.ert {
                break;
            }
        }
        RayResult { rgba: acc.to_array(), depth, samples }
    }

    /// Shades a premultiplied sample at `p` with the frame's model; with the overlay, in its
    /// block's level colour.
    fn shade(&self, p: Vec3, c: [f32; 4], ray: &IndexRay) -> [f32; 4] {
        let (d, sp) = if self.shading.needs_gradient() {
            let g = self.grad_to_world * Vec3::from(self.s.gradient(p.to_array()));
            terms(g, self.to_light, ray.to_eye, &self.material)
        } else {
            (0.0, 0.0)
        };
        let illum = match &self.illum {
            Some((MultiresIllumSampler::Grid(i), scale)) => i.sample((p * *scale).to_array()),
            Some((MultiresIllumSampler::Blocks(s), _)) => [s.sample(p.to_array()); 4],
            None => [1.0; 4],
        };
        let c = combine(c, self.shading, illum, d, sp, &self.material);
        // Overlay mode: the shaded sample tinted by its block's level.
        if self.overlay {
            return self.tint(p, c);
        }
        c
    }

    /// The overlay: a premultiplied sample at `p` recoloured to its block's level colour
    /// ([`LEVEL_COLORS`]) at the sample's brightness (its largest channel), its opacity kept;
    /// so a pixel composited from blocks of one level has exactly that level's hue.
    fn tint(&self, p: Vec3, c: [f32; 4]) -> [f32; 4] {
        let (l, _) = self.s.level_of(self.s.block_of(p.to_array()));
        let k = LEVEL_COLORS[l.min(MAX_LEVELS - 1)];
        let v = c[0].max(c[1]).max(c[2]);
        [k[0] * v, k[1] * v, k[2] * v, c[3]]
    }

    /// Isosurface: the first sample at or beyond the iso-value, refined by bisection, shaded
    /// there; blocks whose range holds no value at or beyond it are skipped.
    fn march_iso(&self, ray: &IndexRay, t0: f32, t1: f32) -> RayResult {
        let inside = |t: f32| (self.s.sample((ray.o + ray.d * t).to_array()) - self.raw_iso) * self.iso_sign;
        let n = ((t1 - t0) / self.dt).ceil() as u32;
        let (mut k, mut samples) = (0u32, 0u32);
        let mut prev: Option<f32> = None;
        while k <= n {
            let t = (t0 + k as f32 * self.dt).min(t1);
            let p = (ray.o + ray.d * t).to_array();
            let b = self.s.block_of(p);
            let r = self.ranges[self.s.layout().linear(b)];
            let reach = if self.iso_sign > 0.0 { r[1] >= self.raw_iso } else { r[0] <= self.raw_iso };
            if !reach && self.skip {
                let next = (((self.block_exit(ray, b) - t0) / self.dt).ceil() as u32).max(k + 1);
                prev = Some(t0 + (next - 1) as f32 * self.dt);
                k = next;
                continue;
            }
            samples += 1;
            if inside(t) >= 0.0 {
                let mut th = t;
                if let Some(mut tl) = prev {
                    for _ in 0..12 {
                        let tm = 0.5 * (tl + th);
                        samples += 1;
                        if inside(tm) >= 0.0 {
                            th = tm;
                        } else {
                            tl = tm;
                        }
                    }
                }
                let rgba = self.shade(ray.o + ray.d * th, self.iso_color, ray);
                return RayResult { rgba, depth: th, samples };
            }
            prev = Some(t);
            k += self.stride(self.s.level_of(b).0);
        }
        RayResult { rgba: [0.0; 4], depth: f32::INFINITY, samples }
    }

    /// Maximum intensity projection, coloured by τ at the maximum.
    fn march_mip(&self, ray: &IndexRay, t0: f32, t1: f32) -> RayResult {
        let sign = self.iso_sign;
        let (mut best, mut depth, mut samples) = (f32::NEG_INFINITY, f32::INFINITY, 0u32);
        let n = ((t1 - t0) / self.dt).ceil() as u32;
        let mut k = 0u32;
        while k <= n {
            let t = (t0 + k as f32 * self.dt).min(t1);
            let p = (ray.o + ray.d * t).to_array();
            let v = sign * self.s.sample(p);
            samples += 1;
            if v > best {
                best = v;
                depth = t;
            }
            k += self.stride(self.s.level_of(self.s.block_of(p)).0);
        }
        if best == f32::NEG_INFINITY {
            return RayResult { rgba: [0.0; 4], depth, samples };
        }
        let e = self.lut.rgba[self.lut.index(sign * best)];
        let mut rgba = [e[0] * e[3], e[1] * e[3], e[2] * e[3], e[3]];
        // Overlay mode: the maximum's colour tinted by the level of its block.
        if self.overlay {
            rgba = self.tint(ray.o + ray.d * depth, rgba);
        }
        RayResult { rgba, depth, samples }
    }
}
