//! # lumivol-cpu
//!
//! The CPU reference renderer: the readable specification that every GPU path is checked
//! against, and the path users without a GPU run. It ray-casts the volume in its own voxel
//! type ([`sample`]), composites front to back with early ray termination and empty-space
//! skipping over the core's brick grid ([`raycast`]), and shades with Blinn-Phong
//! ([`shading`]). Work is split into 16×16 pixel tiles run in parallel by rayon; each pixel
//! depends on nothing but its ray, so the output is the same for any thread count.
//!
//! Frame flow: [`CpuRenderer::new`] builds the brick grid once per volume;
//! [`Renderer::set_transfer_function`] bakes τ into a lookup table and classifies the grid;
//! [`Renderer::render`] only casts rays, so a camera move recomputes nothing else.
//!
//! This crate must never depend on a GPU API, a file format or a terminal.
#![warn(missing_docs)]

pub mod illum;
pub mod multires;
pub mod normals;
mod raycast;
pub mod reference;
pub mod sample;
pub mod shading;

use glam::{DMat3, DVec3, Vec3};
use lumivol_core::camera::{Camera, RayGen};
use lumivol_core::grid::{BrickGrid, Occupancy};
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use lumivol_core::render::{Gradient, Image, Light, Mode, RenderParams, Renderer};
use lumivol_core::tf::{TfLut, TransferFunction};
use lumivol_core::{with_voxels, CoreError, Geometry, Result, Volume, Voxel};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use normals::{NormalVolume, ShadeTable};
use raycast::{FrameCtx, IndexRay};
use sample::Sampler;

/// Pixels per tile edge.
const TILE: usize = 16;

/// Counters of the last frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Rays cast (pixels).
    pub rays: u64,
    /// Volume samples reconstructed (trilinear), excluding gradient fetches.
    pub samples: u64,
}

/// The CPU ray caster over one volume.
pub struct CpuRenderer {
    volume: Arc<Volume>,
    grid: Arc<BrickGrid>,
    lut: Option<TfLut>,
    occupancy: Occupancy,
    normals: Option<NormalVolume>,
    illum: Option<Arc<IllumVolume>>,
    last: RenderStats,
}

impl CpuRenderer {
    /// The volume's brick grid (data only), for passes that take one
    /// ([`illum::glp::compute_with_grid`]) instead of building their own.
    pub fn grid(&self) -> &BrickGrid {
        &self.grid
    }

    /// Prepares a renderer: checks the volume can be ray-cast (at least 2 voxels along every
    /// axis) and builds its brick grid.
    pub fn new(volume: Arc<Volume>) -> Result<CpuRenderer> {
        let grid = Arc::new(BrickGrid::new(&volume));
        CpuRenderer::with_grid(volume, grid)
    }

    /// [`CpuRenderer::new`] with the volume's brick grid built by the caller ([`BrickGrid::new`]
    /// of this volume: the engine builds it once and shares it with the passes).
    pub fn with_grid(volume: Arc<Volume>, grid: Arc<BrickGrid>) -> Result<CpuRenderer> {
        let d = volume.dims();
        if d.iter().any(|&n| n < 2) {
            return Err(CoreError::InvalidVolume(format!(
                "{}x{}x{} cannot be ray-cast: every dimension needs at least 2 voxels",
                d[0], d[1], d[2]
            )));
        }
        if !grid.fits(d) {
            return Err(CoreError::InvalidParameter(format!(
                "a brick grid of {:?} bricks does not belong to a volume of {d:?} voxels",
                grid.dims
            )));
        }
        Ok(CpuRenderer {
            volume,
            grid,
            lut: None,
            occupancy: Occupancy::default(),
            normals: None,
            illum: None,
            last: RenderStats::default(),
        })
    }

    /// The volume.
    pub fn volume(&self) -> &Arc<Volume> {
        &self.volume
    }

    /// Counters of the last frame.
    pub fn last_stats(&self) -> RenderStats {
        self.last
    }

    /// Builds what `params` needs that depends on the data alone (the normal volume for
    /// precomputed-gradient shading), so that the first frame's time is the ray casting alone.
    /// Render calls it too; calling it again is free.
    pub fn prepare(&mut self, params: &RenderParams) {
        let shaded = params.shading.needs_gradient() && !params.mode.is_projection();
        if shaded && params.gradient == Gradient::Precomputed && self.normals.is_none() {
            let vol = &self.volume;
            let g2w = lumivol_core::normals::grad_to_world(&vol.geometry);
            self.normals = with_voxels!(vol.data(), v => {
                Sampler::new(v, vol.dims()).and_then(|s| NormalVolume::build(&s, v, g2w))
            });
        }
    }

    /// Bytes of derived data held (brick grid, normals).
    pub fn derived_bytes(&self) -> usize {
        (self.grid.ranges.len() + self.grid.fine_ranges.len()) * 8
            + self.normals.as_ref().map_or(0, |n| n.byte_size())
    }

    /// Fraction of bricks τ leaves non-empty (for `--timings` and docs).
    pub fn occupied_fraction(&self) -> f64 {
        self.occupancy.fraction()
    }
}

impl Renderer for CpuRenderer {
    fn name(&self) -> String {
        format!("cpu ({} threads)", rayon::current_num_threads())
    }

    fn set_transfer_function(&mut self, tf: &TransferFunction) -> Result<()> {
        let lut = TfLut::for_volume(tf, &self.volume)?;
        self.occupancy = self.grid.classify(&lut);
        self.lut = Some(lut);
        Ok(())
    }

    fn set_illumination(&mut self, illum: Option<Arc<IllumVolume>>) -> Result<()> {
        if let Some(i) = &illum {
            i.validate()?;
        }
        self.illum = illum;
        Ok(())
    }

    fn render(&mut self, camera: &Camera, params: &RenderParams, progress: &dyn Progress) -> Result<Image> {
        params.validate()?;
        self.prepare(params);
        let normals = match params.gradient {
            Gradient::Precomputed => self.normals.as_ref(),
            Gradient::Central => None,
        };
        let lut = self
            .lut
            .as_ref()
            .ok_or_else(|| CoreError::InvalidParameter("no transfer function set before rendering".into()))?;
        params.check_illumination(self.illum.as_ref().map(|i| i.channels))?;
        let illum = self.illum.as_deref();
        let (image, stats) = with_voxels!(self.volume.data(), v => {
            render_typed(v.as_slice(), &self.volume, &self.grid, lut, &self.occupancy, normals, illum, camera, params, progress)
        })?;
        self.last = stats;
        Ok(image)
    }
}

#[allow(clippy::too_many_arguments)]
fn render_typed<T: Voxel>(
    data: &[T],
    vol: &Volume,
    grid: &BrickGrid,
    lut: &TfLut,
    dvr_occupancy: &Occupancy,
    normals: Option<&NormalVolume>,
    illum: Option<&IllumVolume>,
    camera: &Camera,
    p: &RenderParams,
    progress: &dyn Progress,
) -> Result<(Image, RenderStats)> {
    let sampler = Sampler::new(data, vol.dims())
        .ok_or_else(|| CoreError::InvalidVolume("volume too small to sample".into()))?;
    let geo = &vol.geometry;
    let lin = geo.index_to_world_linear();
    let w2i: DMat3 = lin.inverse();
    let min_spacing = geo.spacing.min_element();
    let dt = (p.step * min_spacing) as f32;
    let (_, _, forward) = camera.basis();
    let to_light = match p.light {
        Light::Headlight => -forward,
        Light::Directional { direction } => direction.normalize(),
    }
    .as_vec3();
    // Step 1: per-mode tables and brick occupancy.
    let rs = vol.rescale;
    let raw_iso = ((p.iso - rs.intercept) / rs.slope) as f32;
    let iso_occupancy;
    let occupancy = match p.mode {
        Mode::Dvr => dvr_occupancy,
        Mode::Iso => {
            iso_occupancy = grid.classify_iso(raw_iso, rs.slope.signum() as f32);
            &iso_occupancy
        }
        Mode::Mip | Mode::MinIp | Mode::Average => dvr_occupancy,
    };
    let lut_step = lut.for_step(p.step as f32);
    let ic = lut.rgba[lut.index(raw_iso)];
    let d = vol.dims();
    let box_max = Vec3::new((d[0] - 1) as f32, (d[1] - 1) as f32, (d[2] - 1) as f32);
    let occupied_box = occupancy
        .bounding_box(grid, box_max.to_array())
        .map(|(lo, hi)| (Vec3::from_array(lo), Vec3::from_array(hi)));
    let walk = raycast::WalkGrid::new(
        grid,
        occupancy,
        matches!(p.mode, Mode::Mip | Mode::MinIp).then(|| p.mode.projection_sign(rs.slope)),
    );
    let table;
    let normals = match normals {
        Some(n) if p.shading.needs_gradient() => {
            table = ShadeTable::new(to_light, -forward.as_vec3(), &p.material);
            Some((n, &table))
        }
        _ => None,
    };
    let ctx = FrameCtx {
        mode: p.mode,
        shading: p.shading,
        material: p.material,
        lut_step: &lut_step,
        lut,
        lut_index: raycast::LutIndex::new(lut),
        walk: &walk,
        fine: raycast::FineIndex::new(grid),
        occupancy,
        occupied_box,
        skip: p.empty_space_skipping,
        dt,
        step_vox: p.step as f32,
        box_max,
        grad_to_world: w2i.transpose().as_mat3(),
        normals,
        illum: illum.filter(|_| p.shading.needs_illumination()).and_then(|i| {
            let s = sample::IllumSampler::new(i)?;
            let scale = Vec3::new(
                (i.dims[0] - 1) as f32 / (d[0] - 1) as f32,
                (i.dims[1] - 1) as f32 / (d[1] - 1) as f32,
                (i.dims[2] - 1) as f32 / (d[2] - 1) as f32,
            );
            Some((s, scale))
        }),
        to_light,
        ert: p.ert_threshold,
        raw_iso,
        iso_sign: p.mode.projection_sign(rs.slope),
        iso_color: [ic[0], ic[1], ic[2], 1.0],
        clip: p.clip.in_index_space(&vol.geometry).to_f32(),
    };
    // Step 2: cast the rays of every tile in parallel.
    let (w, h) = (p.width, p.height);
    let rays = camera.rays(w, h);
    // Pixels whose ray cannot meet the box the march clips to get the background without a ray.
    let box_of_rays = match (p.mode, p.empty_space_skipping) {
        (Mode::Dvr, true) => ctx.occupied_box,
        _ => Some((Vec3::ZERO, box_max)),
    };
    let screen = screen_rect(&rays, geo, box_of_rays, w, h);
    // Where each tile's rays can meet an occupied brick (DVR and iso with skipping; MIP skips
    // by the running maximum instead).
    let spans = match (p.mode, p.empty_space_skipping) {
        (Mode::Dvr | Mode::Iso, true) => tile_spans(&rays, geo, grid, occupancy, box_max, [w, h]),
        _ => Vec::new(),
    };
    cast_tiles(&rays, geo, p, screen, &spans, progress, |ray, span| raycast::cast(&sampler, &ctx, ray, span))
}

/// Casts the rays of a `p.width`×`p.height` image in [`TILE`]² tiles in parallel: pixels
/// outside `screen` (`[x0, x1) × [y0, y1)`) and tiles whose span (`spans[tile]`, none: the
/// whole ray) is empty get the background; every other pixel's ray, mapped to `geo`'s index
/// space, goes to `cast` with its tile's span, and its result is composited over the
/// background.
pub(crate) fn cast_tiles(
    rays: &RayGen,
    geo: &Geometry,
    p: &RenderParams,
    screen: [usize; 4],
    spans: &[[f32; 2]],
    progress: &dyn Progress,
    cast: impl Fn(&IndexRay, [f32; 2]) -> raycast::RayResult + Sync,
) -> Result<(Image, RenderStats)> {
    let w2i: DMat3 = geo.index_to_world_linear().inverse();
    let (w, h) = (p.width, p.height);
    let tiles_x = w.div_ceil(TILE);
    let tiles = tiles_x * h.div_ceil(TILE);
    progress.start("render", tiles as u64);
    let samples = AtomicU64::new(0);
    let bg = p.background;
    let results: Vec<Vec<([f32; 4], f32)>> = (0..tiles)
        .into_par_iter()
        .map(|tile| {
            if progress.cancelled() {
                return Err(CoreError::Cancelled);
            }
            let (tx, ty) = ((tile % tiles_x) * TILE, (tile / tiles_x) * TILE);
            let mut out = Vec::with_capacity(TILE * TILE);
            let mut n = 0u64;
            let span = spans.get(tile).copied().unwrap_or([0.0, f32::INFINITY]);
            for y in ty..(ty + TILE).min(h) {
                for x in tx..(tx + TILE).min(w) {
                    let inside = screen[0] <= x && x < screen[1] && screen[2] <= y && y < screen[3];
                    if !inside || span[0] > span[1] {
                        out.push(([bg[0] * bg[3], bg[1] * bg[3], bg[2] * bg[3], bg[3]], f32::INFINITY));
                        continue;
                    }
                    let r = rays.ray(x as f64, y as f64);
                    let o = (w2i * (r.origin - geo.origin)).as_vec3();
                    let dir = (w2i * r.dir).as_vec3();
                    let ray = IndexRay { o, d: dir, inv_d: dir.recip(), to_eye: -r.dir.as_vec3() };
                    let res = cast(&ray, span);
                    n += res.samples as u64;
                    // Step 3: composite over the background.
                    let c = res.rgba;
                    let a = 1.0 - c[3];
                    let px = [
                        c[0] + a * bg[0] * bg[3],
                        c[1] + a * bg[1] * bg[3],
                        c[2] + a * bg[2] * bg[3],
                        c[3] + a * bg[3],
                    ];
                    out.push((px, res.depth));
                }
            }
            samples.fetch_add(n, Ordering::Relaxed);
            progress.advance(1);
            Ok(out)
        })
        .collect::<Result<_>>()?;
    progress.finish();
    // Step 4: assemble the tiles.
    let mut pixels = vec![[0f32; 4]; w * h];
    let mut depth = vec![f32::INFINITY; w * h];
    for (tile, out) in results.into_iter().enumerate() {
        let (tx, ty) = ((tile % tiles_x) * TILE, (tile / tiles_x) * TILE);
        let tw = (tx + TILE).min(w) - tx;
        for (j, (px, dp)) in out.into_iter().enumerate() {
            let (x, y) = (tx + j % tw, ty + j / tw);
            pixels[x + y * w] = px;
            depth[x + y * w] = dp;
        }
    }
    let stats = RenderStats { rays: (w * h) as u64, samples: samples.into_inner() };
    Ok((Image { width: w, height: h, pixels, depth }, stats))
}

/// Per [`TILE`]² tile of a `w`×`h` image, bounds `[lo, hi]` on the ray parameter (world units
/// from the ray's origin) where any of the tile's rays can be inside an occupied brick
/// (`lo > hi` where none can): for each occupied brick, the tiles its screen rectangle
/// ([`screen_rect`]) covers get the distances from the eye to the near and far side of the
/// brick's bounding sphere (along the view direction for an orthographic camera). Rays walk
/// only that span, not the empty bricks in front of the data and behind it: measured, three
/// quarters of the empty bricks a bonsai frame walked lay before the ray's first occupied
/// brick. Samples stay on the ray's grid t0 + k·Δt, so the picture is the same.
fn tile_spans(
    rays: &RayGen,
    geo: &Geometry,
    grid: &BrickGrid,
    occupancy: &Occupancy,
    box_max: Vec3,
    [w, h]: [usize; 2],
) -> Vec<[f32; 2]> {
    let (tiles_x, tiles_y) = (w.div_ceil(TILE), h.div_ceil(TILE));
    let lin = geo.index_to_world_linear();
    let b = lumivol_core::grid::BRICK as f64;
    // The largest half-diagonal of a brick in world space (the same for every brick).
    let radius = [[1.0, 1.0, 1.0], [-1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, -1.0]]
        .iter()
        .map(|s| (lin * (DVec3::from_array(*s) * (0.5 * b))).length())
        .fold(0.0, f64::max);
    let d = grid.dims;
    let bound = |i: usize| -> Option<([usize; 4], [f32; 2])> {
        let c = [i % d[0], (i / d[0]) % d[1], i / (d[0] * d[1])];
        let lo = Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32) * b as f32;
        let hi = (lo + Vec3::splat(b as f32)).min(box_max);
        let r = screen_rect(rays, geo, Some((lo, hi)), w, h);
        if r[0] >= r[1] || r[2] >= r[3] {
            return None;
        }
        let centre = geo.index_to_world(((lo + hi) * 0.5).as_dvec3());
        let dist = if rays.is_orthographic() {
            (centre - rays.eye).dot(rays.forward)
        } else {
            (centre - rays.eye).length()
        };
        Some((r, [(dist - radius).max(0.0) as f32, (dist + radius) as f32]))
    };
    let none = [f32::INFINITY, f32::NEG_INFINITY];
    let occupied: Vec<usize> = (0..occupancy.coarse.len()).filter(|&i| occupancy.coarse[i]).collect();
    occupied
        .par_chunks(256)
        .map(|chunk| {
            let mut t = vec![none; tiles_x * tiles_y];
            for (r, tb) in chunk.iter().filter_map(|&i| bound(i)) {
                for ty in r[2] / TILE..=(r[3] - 1) / TILE {
                    for tx in r[0] / TILE..=(r[1] - 1) / TILE {
                        let e = &mut t[tx + tiles_x * ty];
                        *e = [e[0].min(tb[0]), e[1].max(tb[1])];
                    }
                }
            }
            t
        })
        .reduce(
            || vec![none; tiles_x * tiles_y],
            |a, b| a.iter().zip(&b).map(|(x, y)| [x[0].min(y[0]), x[1].max(y[1])]).collect(),
        )
}

/// The pixels `[x0, x1) × [y0, y1)` whose rays may meet the index-space box `b` (`None`: no
/// ray does): the bounding rectangle of its corners' projections, a pixel wider on every side;
/// the whole image when a corner lies behind a perspective eye.
pub(crate) fn screen_rect(
    rays: &RayGen,
    geo: &Geometry,
    b: Option<(Vec3, Vec3)>,
    w: usize,
    h: usize,
) -> [usize; 4] {
    let Some((lo, hi)) = b else { return [0, 0, 0, 0] };
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for c in 0..8 {
        let pick = |a: usize| if c >> a & 1 == 0 { lo[a] } else { hi[a] } as f64;
        let Some((px, py)) = rays.pixel_of(geo.index_to_world(DVec3::new(pick(0), pick(1), pick(2)))) else {
            return [0, w, 0, h];
        };
        (x0, x1, y0, y1) = (x0.min(px), x1.max(px), y0.min(py), y1.max(py));
    }
    let clamp = |v: f64, n: usize| v.clamp(0.0, n as f64) as usize;
    [
        clamp(x0.floor() - 1.0, w),
        clamp(x1.ceil() + 2.0, w),
        clamp(y0.floor() - 1.0, h),
        clamp(y1.ceil() + 2.0, h),
    ]
}

/// `n` zeros whose memory pages are already written. A sum that is read before its first write
/// (`+=` into `vec![0.0; n]`) maps the shared zero page on the read and faults again on the
/// write, and that second fault flushes the TLB of every core the process runs on: measured, a
/// fifth of the GLP scattering's time and more in a one-shot `lumivol render`. Writing one
/// element per page first (through `black_box`, so that the store is not dropped as redundant
/// on zeroed memory) makes each page one ordinary fault.
pub(crate) fn zeroed_sum<T: Copy + Default>(n: usize) -> Vec<T> {
    let mut v = vec![T::default(); n];
    let per_page = (4096 / std::mem::size_of::<T>().max(1)).max(1);
    for chunk in v.chunks_mut(per_page) {
        if let Some(x) = chunk.first_mut() {
            *x = std::hint::black_box(T::default());
        }
    }
    v
}
