//! # lumivol-gpu
//!
//! The GPU ray caster: a wgpu compute shader ported line by line from the CPU reference
//! (`lumivol-cpu`: `raycast.rs`, `sample.rs`, `shading.rs`, `normals.rs` → `raycast.wgsl`,
//! `sample.wgsl`, `shading.wgsl`, `normals.wgsl`, with the same function names and `// Step N:`
//! comments), which is its specification and the picture it is tested against. Same camera
//! rays, same world→index transform, samples at `t0 + k·Δt` with the last partial step
//! corrected exactly, the same opacity-corrected τ table, the same two-level brick skipping
//! (coarse DDA, fine bits, occupied-box clipping), the same Blinn-Phong from the same
//! gradients: [`Gradient::Central`] by the same central differences of the trilinear
//! reconstruction at each sample, [`Gradient::Precomputed`] from the same normal codes
//! (lumivol-core's [`NormalVolume`](lumivol_core::normals::NormalVolume), built by the builder
//! the CPU runs and uploaded) lit by the same per-frame shade table and interpolated over a
//! cell's 8 corners in the same order (`normals.rs`, `normals.wgsl`).
//!
//! [`Gradient::Central`]: lumivol_core::render::Gradient::Central
//! [`Gradient::Precomputed`]: lumivol_core::render::Gradient::Precomputed
//!
//! ## Data flow
//!
//! ```text
//! GpuContext::open()            adapter + device (headless, no surface), once per session,
//!                               shared by the renderer and every pass (context.rs)
//! GpuVolume::upload(ctx, v, g)  volume → 3D texture in its own precision (upload.rs), the
//!                               caller's brick grid (lumivol-core), brick value ranges: once
//! GpuRenderer::with_volume      uniform/τ/occupancy buffers, compute pipeline (raycast.rs);
//!                               GpuRenderer::new(volume) opens a context and uploads itself
//! set_transfer_function(τ)      TfLut + classify → τ table and occupancy bits re-uploaded
//! render(camera, params)        first frame shaded from precomputed normals: normal codes
//!                               built on the CPU (lumivol-core) and uploaded, once per
//!                               renderer (normals.rs);
//!                               the shade table recomputed on the GPU when light, view
//!                               direction or material changed (one dispatch, a code per
//!                               invocation); uniforms written, one compute dispatch per band
//!                               of rows
//!                               (8×8 pixels per workgroup, one invocation per pixel),
//!                               colour + depth storage buffers read back → Image
//! GpuMultires::new(ctx, mr, a)  a multiresolution atlas (lumivol-core's multires) in storage
//!                               buffers, no 3D texture; update(atlas, up) re-uploads only the
//!                               ranges τ changed; render(lut, camera, params, adaptive): a port
//!                               of lumivol-cpu's multires caster (multires.rs, multires.wgsl)
//! set_illumination_on_gpu(i)    binds a GpuIllum an illumination pass left on the device
//!                               (illum::lao, illum::glp, illum::global_ambient_on_gpu)
//! ```
//!
//! ## What invalidates what
//!
//! | change | recomputed or re-uploaded |
//! |---|---|
//! | volume | everything: make a new renderer |
//! | τ | the τ table, the occupancy bits and their bounding box |
//! | illumination volume (`set_illumination`) | its storage buffer (and the bind group when its size changes) |
//! | illumination volume on the device (`set_illumination_on_gpu`) | the bind group only (its buffer is bound as it is) |
//! | step | the step-corrected half of the τ table |
//! | iso-value (iso mode), DVR ↔ iso | the occupancy bits |
//! | image size, band limit | the output buffers |
//! | camera, light, material, mode, background, ERT | the uniform buffer; with precomputed normals the shade table (on the GPU) when the view direction, light or material changed |
//!
//! ## Differences from the CPU reference
//!
//! - Gradients are the CPU's (above): with `Precomputed` both backends read the same normal
//!   codes and use the camera's view direction for the whole frame, with `Central` both take
//!   the same central differences and each ray's own view direction. Only the shade table is
//!   computed apart (by `shade_table_new` on the GPU, by `ShadeTable::new` on the CPU), so its
//!   entries agree to float rounding rather than bitwise (the GPU's division and square root
//!   may round differently). Measured on lavapipe over every built-in volume and three CTs,
//!   every mode, unshaded and Phong with both gradients: PSNR ≥ 60 dB, ≥ 102 dB for Phong
//!   from precomputed normals (`tests/cpu_vs_gpu.rs` states the minimum per case, and holds
//!   every case to 45 dB); the default built-in scene's 384² Phong pictures agree to 84.3 dB,
//!   where they differed by 39.6 dB when the GPU took central differences for both settings.
//! - The illumination shadings (LAO, vicinity, DAO, global + ambient) sample the
//!   [`IllumVolume`] given to [`Renderer::set_illumination`] (or the [`GpuIllum`] given to
//!   [`GpuRenderer::set_illumination_on_gpu`]) from a storage buffer, with the CPU's trilinear
//!   interpolation (`IllumSampler`); a volume larger than the device's storage-binding limit
//!   is refused with an error that suggests a lower resolution.
//! - Ray directions are formed per pixel in f32 on the GPU (the CPU uses f64 and rounds), so
//!   sample positions differ by float rounding. Where that flips a discrete decision a pixel
//!   differs more: above all where a ray enters the box on a plateau of the data, whose
//!   central-difference gradient is exactly zero or a rounding residue, which `blinn_phong`
//!   lights differently (the CPU flips such pixels under a 10⁻⁵ mm nudge of its own camera;
//!   the precomputed normals give both backends the same code there). The tests state the
//!   bounds measured.
//! - Voxel types are kept in their own precision (see [`upload`]); u32/i32 beyond 2²⁴ and f64
//!   are rounded to f32, exactly as the CPU sampler rounds them.
//!
//! Errors: validation and out-of-memory errors are caught with error scopes and returned as
//! [`GpuError`]; none is a panic. This crate must never depend on the CLI, the viewer, a file
//! format or a terminal: it takes a [`Volume`] and gives an [`Image`].
#![warn(missing_docs)]

mod context;
mod device;
pub mod error;
pub mod illum;
pub mod multires;
mod normals;
pub mod raycast;
pub mod uniforms;
pub mod upload;

pub use context::{GpuContext, GpuIllum, GpuVolume};

/// Every shader module of the crate, with its prelude, by name, and the files it is made of
/// (the naga test validates each and checks that every `.wgsl` file is in one).
pub fn wgsl_sources() -> Vec<(&'static str, Vec<&'static str>, String)> {
    vec![
        ("raycast", raycast::RAYCAST_FILES.iter().map(|(n, _)| *n).collect(), raycast::raycast_source()),
        ("multires", multires::MULTIRES_FILES.iter().map(|(n, _)| *n).collect(), multires::multires_source()),
    ]
}
pub use device::probe;
pub use error::GpuError;
pub use multires::{plan_atlas, AtlasPlan, GpuMultires};
pub use upload::{check_volume_fits, TexturePlan, VolumeLimits};

use device::Gpu;
use lumivol_core::camera::Camera;
use lumivol_core::grid::Occupancy;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use lumivol_core::render::{Gradient, Image, Mode, RenderParams, Renderer, Shading};
use lumivol_core::tf::{TfLut, TransferFunction, TF_LUT_SIZE};
use lumivol_core::{CoreError, Result, Volume};
use raycast::{Output, Raycaster};
use std::sync::Arc;
use uniforms::FrameUniforms;

/// Which occupancy the occupancy buffer holds now.
#[derive(Debug, Clone, Copy, PartialEq)]
enum OccupancyKey {
    /// τ-classified (DVR).
    Dvr,
    /// `classify_iso` at this raw iso-value (bits of the f32).
    Iso(u32),
}

/// The wgpu ray caster over one volume.
pub struct GpuRenderer {
    gpu: Arc<Gpu>,
    /// The volume's texture, plan, brick grid and brick ranges (shared with the passes).
    gv: Arc<GpuVolume>,
    rc: Raycaster,
    uniforms: wgpu::Buffer,
    lut_buffer: wgpu::Buffer,
    occupancy_buffer: wgpu::Buffer,
    /// The illumination volume's values the scene binds: uploaded by `set_illumination`, the
    /// buffer of `resident_illum` when one is set, one dummy value when there is none.
    illum_buffer: wgpu::Buffer,
    /// The device-resident illumination volume bound, kept alive while bound.
    resident_illum: Option<Arc<GpuIllum>>,
    /// The illumination volume's dimensions and channels, if one is set.
    illum: Option<([usize; 3], usize)>,
    scene: wgpu::BindGroup,
    fine_word_offset: u32,
    lut: Option<TfLut>,
    dvr_occupancy: Occupancy,
    /// `Occupancy::bounding_box` of `dvr_occupancy`.
    occupied_box: Option<([f32; 3], [f32; 3])>,
    uploaded_occupancy: Option<OccupancyKey>,
    /// The step (f32 bits) the step-corrected τ table was made for.
    uploaded_step: Option<u32>,
    output: Option<Output>,
    band_rows_limit: Option<usize>,
    last_gpu_ms: Option<f64>,
    /// The precomputed normals and their shade table (bind group 2; a dummy until a frame
    /// shades from them).
    normals: normals::GpuNormals,
}

// A renderer can move to a worker thread (a viewer renders off its UI thread).
const _: fn() = || {
    fn send<T: Send>() {}
    send::<GpuRenderer>();
};

/// Occupancy bits, 32 per word: the coarse bricks from word 0, the fine ones (the core's
/// 64-bit words split low half first) from `fine_word_offset`.
fn pack_bits(occ: &Occupancy, fine_word_offset: usize, words: usize) -> Vec<u32> {
    let mut w = vec![0u32; words];
    for (i, _) in occ.coarse.iter().enumerate().filter(|(_, &b)| b) {
        w[i >> 5] |= 1 << (i & 31);
    }
    let fine = occ.fine_bits.iter().flat_map(|&b| [b as u32, (b >> 32) as u32]);
    for (dst, src) in w[fine_word_offset..].iter_mut().zip(fine) {
        *dst = src;
    }
    w
}

impl GpuRenderer {
    /// Opens a headless GPU device of its own and uploads the volume (with a brick grid of its
    /// own): fails with [`GpuError::NoAdapter`] without a GPU (or software Vulkan), and with
    /// [`GpuError::VolumeTooLarge`] when the volume breaks the device's limits. To share the
    /// device and the volume with the illumination passes use [`GpuRenderer::with_volume`].
    pub fn new(volume: Arc<Volume>) -> Result<GpuRenderer, GpuError> {
        let (ctx, gv) = context::open_with(volume)?;
        GpuRenderer::with_volume(&ctx, gv)
    }

    /// The ray caster over a volume already uploaded through `ctx`: opens no device and
    /// uploads no voxels (only its own τ, occupancy and uniform buffers and its pipelines).
    /// Fails when `volume` was uploaded through another context.
    pub fn with_volume(ctx: &GpuContext, volume: Arc<GpuVolume>) -> Result<GpuRenderer, GpuError> {
        let gpu = ctx.gpu.clone();
        context::same_device(&gpu, &volume.gpu, "the volume")?;
        let gv = volume;
        let grid = gv.grid().clone();
        let rc = Raycaster::new(&gpu)?;
        let coarse_words = grid.ranges.len().div_ceil(32);
        let words = coarse_words + grid.fine_ranges.len().div_ceil(32);
        let (uniforms, lut_buffer, occupancy_buffer, illum_buffer) =
            gpu.scoped("GpuRenderer::scene", || {
                let dev = &gpu.device;
                let buffer = |label, size: usize, usage| {
                    dev.create_buffer(&wgpu::BufferDescriptor {
                        label: Some(label),
                        size: size as u64,
                        usage: usage | wgpu::BufferUsages::COPY_DST,
                        mapped_at_creation: false,
                    })
                };
                let storage = wgpu::BufferUsages::STORAGE;
                let uniforms = buffer(
                    "GpuRenderer::uniforms",
                    std::mem::size_of::<FrameUniforms>(),
                    wgpu::BufferUsages::UNIFORM,
                );
                let lut = buffer("GpuRenderer::lut", 2 * TF_LUT_SIZE * 16, storage);
                let occ = buffer("GpuRenderer::occupancy", words * 4, storage);
                let illum = buffer("GpuRenderer::illum", 16, storage);
                (uniforms, lut, occ, illum)
            })?;
        let scene = scene_bind_group(
            &gpu,
            &rc,
            [&uniforms, &lut_buffer, &gv.brick_ranges, &occupancy_buffer, &illum_buffer],
            &gv.view,
        )?;
        let normals = normals::GpuNormals::dummy(&gpu, &rc)?;
        Ok(GpuRenderer {
            gpu,
            gv,
            rc,
            uniforms,
            lut_buffer,
            occupancy_buffer,
            illum_buffer,
            resident_illum: None,
            illum: None,
            scene,
            fine_word_offset: coarse_words as u32,
            lut: None,
            dvr_occupancy: Occupancy::default(),
            occupied_box: None,
            uploaded_occupancy: None,
            uploaded_step: None,
            output: None,
            band_rows_limit: None,
            last_gpu_ms: None,
            normals,
        })
    }

    /// The context (device) the renderer runs on.
    pub fn context(&self) -> GpuContext {
        GpuContext { gpu: self.gpu.clone() }
    }

    /// The volume as uploaded (texture, brick grid).
    pub fn gpu_volume(&self) -> &Arc<GpuVolume> {
        &self.gv
    }

    /// The adapter: name, backend and device type, e.g. `"llvmpipe (LLVM 15.0.6, 256 bits)
    /// (Vulkan, Cpu)"`.
    pub fn adapter_info(&self) -> String {
        device::describe(&self.gpu.info)
    }

    /// True if the adapter is a software rasteriser (lavapipe, llvmpipe, WARP).
    pub fn is_software(&self) -> bool {
        self.gpu.info.device_type == wgpu::DeviceType::Cpu
    }

    /// The volume.
    pub fn volume(&self) -> &Arc<Volume> {
        self.gv.volume()
    }

    /// How the voxels are stored on the GPU.
    pub fn texture_plan(&self) -> TexturePlan {
        self.gv.plan
    }

    /// The device's limits that a volume must fit.
    pub fn volume_limits(&self) -> VolumeLimits {
        VolumeLimits::from_device(&self.gpu.limits)
    }

    /// Caps the rows cast by one dispatch (`None`: as many as the device's buffers hold).
    /// Shorter dispatches keep a GPU that also drives a display responsive and under its
    /// watchdog, and let cancellation act between bands; the image is the same.
    pub fn set_band_rows_limit(&mut self, rows: Option<usize>) {
        self.band_rows_limit = rows.map(|r| r.max(1));
    }

    /// The GPU time of the last frame's ray casting in milliseconds (timestamp queries around
    /// the compute passes, readback excluded), where the device has timestamp queries.
    pub fn last_gpu_ms(&self) -> Option<f64> {
        self.last_gpu_ms
    }

    /// Fraction of bricks τ leaves non-empty.
    pub fn occupied_fraction(&self) -> f64 {
        self.dvr_occupancy.fraction()
    }

    fn upload_occupancy(&mut self, key: OccupancyKey, raw_iso: f32) -> Result<(), GpuError> {
        if self.uploaded_occupancy == Some(key) {
            return Ok(());
        }
        let iso;
        let occ = match key {
            OccupancyKey::Dvr => &self.dvr_occupancy,
            OccupancyKey::Iso(_) => {
                iso = self.gv.grid().classify_iso(raw_iso, rs_sign(self.gv.volume().rescale.slope));
                &iso
            }
        };
        let words = (self.occupancy_buffer.size() / 4) as usize;
        let bits = pack_bits(occ, self.fine_word_offset as usize, words);
        self.gpu.scoped("GpuRenderer::occupancy upload", || {
            self.gpu.queue.write_buffer(&self.occupancy_buffer, 0, bytemuck::cast_slice(&bits));
        })?;
        self.uploaded_occupancy = Some(key);
        Ok(())
    }

    /// Renders a frame (the [`Renderer::render`] of this backend, with the GPU's own error).
    pub fn render_gpu(
        &mut self,
        camera: &Camera,
        p: &RenderParams,
        progress: &dyn Progress,
    ) -> Result<Image, GpuError> {
        p.validate()?;
        let shading = shading_code(p.shading)?;
        p.check_illumination(self.illum.map(|(_, c)| c))?;
        self.gpu.check()?;
        let lut = self
            .lut
            .as_ref()
            .ok_or_else(|| CoreError::InvalidParameter("no transfer function set before rendering".into()))?;
        // Step 1: per-mode tables and brick occupancy (as the CPU's render_typed).
        let rs = self.gv.volume().rescale;
        let raw_iso = ((p.iso - rs.intercept) / rs.slope) as f32;
        let ic = lut.rgba[lut.index(raw_iso)];
        let (lut_raw_min, lut_scale) = (lut.raw_min, lut.scale);
        let step_bits = (p.step as f32).to_bits();
        if self.uploaded_step != Some(step_bits) {
            let table = lut.for_step(p.step as f32);
            self.gpu.scoped("GpuRenderer::lut upload", || {
                let at = (TF_LUT_SIZE * 16) as u64;
                self.gpu.queue.write_buffer(&self.lut_buffer, at, bytemuck::cast_slice(&table));
            })?;
            self.uploaded_step = Some(step_bits);
        }
        match p.mode {
            Mode::Dvr => self.upload_occupancy(OccupancyKey::Dvr, raw_iso)?,
            Mode::Iso => self.upload_occupancy(OccupancyKey::Iso(raw_iso.to_bits()), raw_iso)?,
            Mode::Mip | Mode::MinIp | Mode::Average => {}
        }
        let u = self.frame_uniforms(camera, p, raw_iso, [ic[0], ic[1], ic[2], 1.0], lut_raw_min, lut_scale);
        // (The precomputed normals, uploaded once, and this frame's table of their terms.)
        let gradient = gradient_code(p);
        if gradient == raycast::GRADIENT_PRECOMPUTED {
            self.prepare_normals(&u)?;
        }
        // Step 2: cast the rays, band by band of rows that fit the device's buffers.
        let mode = match p.mode {
            Mode::Dvr => raycast::MODE_DVR,
            Mode::Iso => raycast::MODE_ISO,
            Mode::Mip | Mode::MinIp => raycast::MODE_MIP,
            Mode::Average => raycast::MODE_AVERAGE,
        };
        let pipeline = self.rc.pipeline(&self.gpu, mode, shading, gradient)?.clone();
        let bands = raycast::Bands {
            gpu: &self.gpu,
            output_layout: &self.rc.output_layout,
            uniforms: &self.uniforms,
            band_rows_limit: self.band_rows_limit,
        };
        let (image, gpu_ms) =
            bands.cast(&mut self.output, &pipeline, [&self.scene, &self.normals.bind_group], u, progress)?;
        self.last_gpu_ms = gpu_ms;
        Ok(image)
    }

    /// Uploads the illumination volume the LAO, vicinity, DAO and GLP shadings sample (or frees
    /// it); it stays across camera moves. Refused when its layout is invalid or it exceeds
    /// the device's storage-buffer limit (use a lower illumination resolution then).
    pub fn set_illumination_gpu(&mut self, illum: Option<&IllumVolume>) -> Result<(), GpuError> {
        let values = context::illum_values(illum, &self.gpu.limits)?;
        let size = std::mem::size_of_val(values) as u64;
        // A resident volume's buffer is never written: it gets a buffer of its own back.
        if self.resident_illum.take().is_some() || self.illum_buffer.size() != size {
            let buffer = self.gpu.scoped("GpuRenderer::illum buffer", || {
                self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("GpuRenderer::illum"),
                    size,
                    usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                })
            })?;
            self.bind_illumination(buffer)?;
        }
        self.gpu.scoped("GpuRenderer::illum upload", || {
            self.gpu.queue.write_buffer(&self.illum_buffer, 0, bytemuck::cast_slice(values));
        })?;
        self.illum = illum.map(|i| (i.dims, i.channels));
        Ok(())
    }

    /// Samples an illumination volume where it lies on the device (or frees it, `None`): its
    /// buffer is bound as it is, nothing is read back or uploaded, and it is kept alive while
    /// bound. Refused as [`GpuRenderer::set_illumination_gpu`] refuses (a layout the shadings
    /// do not sample, beyond the storage-binding limit), and when it was made on another
    /// context.
    pub fn set_illumination_on_gpu(&mut self, illum: Option<Arc<GpuIllum>>) -> Result<(), GpuError> {
        let Some(i) = illum else {
            return self.set_illumination_gpu(None);
        };
        context::same_device(&self.gpu, &i.gpu, "the illumination volume")?;
        if ![1, 3, 4].contains(&i.channels()) {
            return Err(CoreError::InvalidParameter(format!(
                "an illumination volume has 1, 3 or 4 channels, not {}",
                i.channels()
            ))
            .into());
        }
        context::check_illum_binding(i.dims(), i.channels(), &self.gpu.limits)?;
        self.bind_illumination(i.buffer.clone())?;
        self.illum = Some((i.dims(), i.channels()));
        self.resident_illum = Some(i);
        Ok(())
    }

    /// Makes `buffer` the illumination the scene bind group binds.
    fn bind_illumination(&mut self, buffer: wgpu::Buffer) -> Result<(), GpuError> {
        self.scene = scene_bind_group(
            &self.gpu,
            &self.rc,
            [&self.uniforms, &self.lut_buffer, &self.gv.brick_ranges, &self.occupancy_buffer, &buffer],
            &self.gv.view,
        )?;
        self.illum_buffer = buffer;
        Ok(())
    }

    /// Index-space upper corner of the volume's box, `n − 1` per axis.
    fn box_max(&self) -> [f32; 3] {
        self.gv.volume().dims().map(|n| (n - 1) as f32)
    }

    /// The uniforms of a frame (rows 0..height).
    fn frame_uniforms(
        &self,
        camera: &Camera,
        p: &RenderParams,
        raw_iso: f32,
        iso_color: [f32; 4],
        lut_raw_min: f32,
        lut_scale: f32,
    ) -> FrameUniforms {
        let grid = self.gv.grid();
        let (lo, hi, has_box) = match self.occupied_box {
            Some((lo, hi)) => (lo, hi, 1.0),
            None => ([0.0; 3], [0.0; 3], 0.0),
        };
        let base = uniforms::view_uniforms(
            &self.gv.volume().info(),
            camera,
            p,
            raw_iso,
            iso_color,
            lut_raw_min,
            lut_scale,
        );
        FrameUniforms {
            occupied_lo: [lo[0], lo[1], lo[2], has_box],
            occupied_hi: [hi[0], hi[1], hi[2], 0.0],
            illum_scale: uniforms::illum_scale(self.illum, self.gv.volume().dims()),
            illum_dims: uniforms::illum_dims(self.illum),
            grid_x: grid.dims[0] as u32,
            grid_y: grid.dims[1] as u32,
            grid_z: grid.dims[2] as u32,
            fine_word_offset: self.fine_word_offset,
            fine_x: grid.fine_dims[0] as u32,
            fine_y: grid.fine_dims[1] as u32,
            fine_z: grid.fine_dims[2] as u32,
            raw_round: self.gv.plan.raw_round as u32,
            raw_scale: self.gv.plan.raw_scale,
            ..base
        }
    }
}

/// The shader's code for a shading model (vicinity shading samples its volume as LAO does).
pub(crate) fn shading_code(s: Shading) -> Result<u32, GpuError> {
    Ok(match s {
        Shading::None => raycast::SHADING_NONE,
        Shading::Phong => raycast::SHADING_PHONG,
        Shading::Lao | Shading::Vicinity => raycast::SHADING_LAO,
        Shading::LaoDiffuse | Shading::VicinityDiffuse => raycast::SHADING_LAO_DIFFUSE,
        Shading::LaoPhong => raycast::SHADING_LAO_PHONG,
        Shading::Dao => raycast::SHADING_DAO,
        Shading::Glp => raycast::SHADING_GLP,
    })
}

/// The shader's gradient for a frame: the precomputed normals' shade table where the CPU uses
/// it (a shaded DVR or iso frame with [`Gradient::Precomputed`] and a model that needs the
/// gradient), else central differences (which unshaded pipelines never take).
fn gradient_code(p: &RenderParams) -> u32 {
    match p.gradient {
        Gradient::Precomputed if p.shading.needs_gradient() && !p.mode.is_projection() => {
            raycast::GRADIENT_PRECOMPUTED
        }
        _ => raycast::GRADIENT_CENTRAL,
    }
}

/// The scene bind group (group 0 of frame.wgsl): uniforms, volume, τ table, brick ranges,
/// occupancy bits, illumination volume.
fn scene_bind_group(
    gpu: &Gpu,
    rc: &Raycaster,
    [uniforms, lut, ranges, occ, illum]: [&wgpu::Buffer; 5],
    view: &wgpu::TextureView,
) -> Result<wgpu::BindGroup, GpuError> {
    gpu.scoped("GpuRenderer::scene_bind_group", || {
        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("GpuRenderer::scene_bind_group"),
            layout: &rc.scene_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: uniforms.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 1, resource: wgpu::BindingResource::TextureView(view) },
                wgpu::BindGroupEntry { binding: 2, resource: lut.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 3, resource: ranges.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 4, resource: occ.as_entire_binding() },
                wgpu::BindGroupEntry { binding: 5, resource: illum.as_entire_binding() },
            ],
        })
    })
}

fn rs_sign(slope: f64) -> f32 {
    slope.signum() as f32
}

impl Renderer for GpuRenderer {
    fn name(&self) -> String {
        format!("gpu: {}", self.adapter_info())
    }

    fn set_transfer_function(&mut self, tf: &TransferFunction) -> Result<()> {
        let lut = TfLut::for_volume(tf, self.gv.volume())?;
        self.dvr_occupancy = self.gv.grid().classify(&lut);
        self.occupied_box = self.dvr_occupancy.bounding_box(self.gv.grid(), self.box_max());
        self.gpu
            .scoped("GpuRenderer::lut upload", || {
                self.gpu.queue.write_buffer(&self.lut_buffer, 0, bytemuck::cast_slice(&lut.rgba));
            })
            .map_err(CoreError::from)?;
        self.lut = Some(lut);
        self.uploaded_step = None;
        self.uploaded_occupancy = None;
        self.upload_occupancy(OccupancyKey::Dvr, 0.0)?;
        Ok(())
    }

    fn set_illumination(&mut self, illum: Option<Arc<IllumVolume>>) -> Result<()> {
        Ok(self.set_illumination_gpu(illum.as_deref())?)
    }

    fn render(&mut self, camera: &Camera, params: &RenderParams, progress: &dyn Progress) -> Result<Image> {
        Ok(self.render_gpu(camera, params, progress)?)
    }
}
