//! Global light propagation on the GPU (Hernell, Ljung, Ynnerman, "Interactive Global Light
//! Propagation in Direct Volume Rendering using Local Piecewise Integration", VG 2008;
//! TECHNIQUES.md §5), a compute-shader port of `lumivol_cpu::illum::glp::compute_with_grid`.
//!
//! What is computed is specified in [`lumivol_core::illum::glp`]: for every voxel `x` of the
//! light grid and every light,
//!
//! ```text
//! T_lp(x)  = 1 − α_lp(x) = Π_{n<M} (1 − α(n))                                 (Hernell eq. 3)
//! α_g(s_0) = 1 − Π_{i=0}^{k} (1 − α_lp(s_i)),   s_i = x + i·L·ω               (eq. 4)
//! I_d(s_0) = I_0 · (1 − α_g(s_1)) · (1 − α_lp(s_0))                            (eq. 5)
//! ```
//!
//! summed over the lights, plus first-order scattering (the direct light gathered over `R_Ω`
//! LAO-style, `I_bias` added) when [`GlpParams::scattering`] is set.
//!
//! ## How (`glp.wgsl`)
//! The CPU's steps, with its function names and step comments, one invocation per light voxel:
//! 1. `local_integration_main`: `T_lp` of one light for every light voxel in parallel (the CPU's
//!    `direct::local_integration`: `M` trilinear data samples, the midpoint rule with a shorter
//!    last sample where the ray ends, samples in fine bricks τ leaves transparent read as 1, as
//!    `Medium::entry` does).
//! 2. `direct_light_main` (steps 2 and 3): per light voxel, the chain `Π_{i≥1} T_lp(s_i)` interpolated
//!    trilinearly in the `T_lp` grid of step 1 (`global_attenuation`, which is why step 1 is
//!    finished for the whole grid before it starts), times `T_lp(x)` and `I_0·c`, added to the
//!    RGB light (`direct_light`). Once per light.
//! 3. `scattering_main` (step 4, with scattering): the per-voxel gather of the CPU's
//!    `scatter::scattering` (its readable specification, `glp::scattering_reference`) over the
//!    direct light of every light; sample offsets `s_m·v_k` computed in f64 on the CPU.
//!
//! [`GpuGlpPass::compute`] reads the light back (the scattered light, or the three planes of
//! the direct light interleaved on the host); [`GpuGlpPass::compute_on_gpu`] leaves it on the
//! device as a [`GpuIllum`] (copied, or interleaved by `glp_interleave.wgsl`).
//!
//! ## Differences from the CPU pass
//! - Positions, distances and ray ends are formed in f32 (the CPU: f64), so a sample a rounding
//!   error from a τ table boundary may take the neighbouring entry, and a segment ending a
//!   rounding error below a whole number of steps gets no extra short sample (the CPU's margin
//!   1e-12 is 1e-5 here).
//! - The CPU's shortcut for a light-grid cell with all corners 1 (its value is 1) is not taken:
//!   the GPU interpolates and gets the same 1. The other, a segment whose box lies in coarse
//!   bricks τ leaves transparent is 1 without sampling (`Medium::box_is_clear`), is ported.
//! - With scattering the CPU's `compute_with_grid` gathers a row of light voxels at a time,
//!   the transmittance between light voxels interpolated; the GPU runs the gather itself, the
//!   data reconstructed at every sample, as `glp::scattering_reference` does.
//!
//! ## Device limits
//! The volume is a 3D texture in its own precision ([`crate::upload`], checked against the
//! device's texture limits). A chain may read any `T_lp` and a gather any direct light, so
//! `T_lp` and each channel of the direct light are bound over the whole light grid (the three
//! channels as planes of one buffer, 4 bytes per light voxel each: a 256³ grid binds 64 MiB
//! where lavapipe allows 128); a light grid beyond that is refused with
//! [`GpuError::VolumeTooLarge`] ([`slab_ranges`]). Dispatches are cut into slabs of z-slices
//! within the device's workgroup limit, and the scattered light, which each voxel only writes,
//! is bound slab by slab. Validation and out-of-memory errors are caught by error
//! scopes and returned as [`GpuError`]s.

pub use super::glp_shader::{
    glp_source, plane_bytes, prelude, slab_ranges, GlpUniforms, GLP_FILES, GLP_WORKGROUP, KIND_DIRECTIONAL,
    KIND_POINT,
};

use super::glp_shader::{occupancy_words, tables};
use super::plumbing::{entry, layout_entry, part, storage};
use super::resident::{self, InterleaveUniforms};
use crate::context::{same_device, GpuContext, GpuIllum, GpuVolume};
use crate::device::Gpu;
use crate::error::GpuError;
use glam::{DMat3, DVec3};
use lumivol_core::clip::{Clip, MAX_HALFSPACES};
use lumivol_core::grid::BrickGrid;
use lumivol_core::illum::glp::{GlpLight, GlpParams, LightSource};
use lumivol_core::illum::lao::directions;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use lumivol_core::{CoreError, Geometry, Volume};
use std::ops::Range;
use std::sync::Arc;

/// One slab of z-slices: its uniforms and bind group.
struct Slab {
    z: Range<usize>,
    uniforms: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// The buffers every slab binds.
struct Buffers {
    tables: wgpu::Buffer,
    fine: wgpu::Buffer,
    t_lp: wgpu::Buffer,
    /// The direct light: three planes (R, G, B) of `plane` bytes each.
    rgb: wgpu::Buffer,
    plane: u64,
    /// The scattered light, RGB interleaved, bound slab by slab.
    scattered: wgpu::Buffer,
    offsets: wgpu::Buffer,
}

/// The pipelines of the three entry points, in the order they run.
struct Pipelines {
    local: wgpu::ComputePipeline,
    direct: wgpu::ComputePipeline,
    scatter: wgpu::ComputePipeline,
}

/// A pass computing the light volume of one volume, τ and set of lights on the GPU.
///
/// [`GpuGlpPass::compute`] gives the light volume; [`GpuGlpPass::set_lights`] and
/// [`GpuGlpPass::set_transfer_function`] change what it depends on without uploading the volume
/// again (a light change recomputes the light volume only).
pub struct GpuGlpPass {
    gpu: Arc<Gpu>,
    /// The volume's texture (shared with the renderer and the other passes) and brick grid.
    gv: Arc<GpuVolume>,
    params: GlpParams,
    dims: [usize; 3],
    geometry: Geometry,
    /// World vector to data-index vector, and the reference length.
    w2i: DMat3,
    h: f64,
    grid: Arc<BrickGrid>,
    /// The uniforms every slab and light shares.
    base: GlpUniforms,
    pipelines: Pipelines,
    buffers: Buffers,
    slabs: Vec<Slab>,
}

// A pass can move to a worker thread, as the renderer can.
const _: fn() = || {
    fn send<T: Send>() {}
    send::<GpuGlpPass>();
};

fn v4(v: DVec3, w: f32) -> [f32; 4] {
    [v.x as f32, v.y as f32, v.z as f32, w]
}

/// What step 1 of making a pass derives from its inputs, checked before any GPU work.
struct Checked {
    params: GlpParams,
    dims: [usize; 3],
    geometry: Geometry,
    table: Vec<[f32; 4]>,
    i2w: DMat3,
    w2i: DMat3,
    h: f64,
    offsets: Vec<[f32; 4]>,
}

impl Checked {
    /// Step 1: check everything the CPU pass checks, before any GPU work.
    fn new(volume: &Volume, lut: &TfLut, params: GlpParams) -> Result<Checked, GpuError> {
        params.validate()?;
        let n = volume.dims();
        let dims = params.grid_dims(n)?;
        let geometry = params.grid_geometry(n, &volume.geometry)?;
        let scatter_step = params.scattering.map_or(1.0, |s| s.spacing());
        let table = tables(lut, params.spacing(), scatter_step)?;
        let i2w = volume.geometry.index_to_world_linear();
        let w2i = i2w.inverse();
        let h = volume.geometry.spacing.min_element();
        let mut offsets: Vec<[f32; 4]> = Vec::new();
        if let Some(s) = &params.scattering {
            for (d, _) in directions(s.directions) {
                let v = h * (w2i * DVec3::from_array(d));
                offsets.extend((0..s.samples).map(|m| v4(v * s.sample_distance(m), 0.0)));
            }
        }
        Ok(Checked { params, dims, geometry, table, i2w, w2i, h, offsets })
    }
}

impl GpuGlpPass {
    /// Prepares the pass over `volume` with τ baked into `lut` (as the renderer bakes it,
    /// [`TfLut::for_volume`]): checks the parameters (before opening anything), opens a headless
    /// device, uploads the volume. Errors: invalid parameters ([`GlpParams::validate`]), a
    /// volume with fewer than 2 voxels along an axis, an empty lookup table, a volume or light
    /// grid beyond the device's limits ([`GpuError::VolumeTooLarge`]), no adapter.
    pub fn new(volume: Arc<Volume>, lut: &TfLut, params: GlpParams) -> Result<GpuGlpPass, GpuError> {
        GpuGlpPass::with_slab_limit(volume, lut, params, None)
    }

    /// [`GpuGlpPass::new`] with dispatches cut into slabs of at most `max_slices` z-slices
    /// (`None`: as many as the device dispatches at once). The result is the same for any slab
    /// size.
    pub fn with_slab_limit(
        volume: Arc<Volume>,
        lut: &TfLut,
        params: GlpParams,
        max_slices: Option<usize>,
    ) -> Result<GpuGlpPass, GpuError> {
        let checked = Checked::new(&volume, lut, params)?;
        let (ctx, gv) = crate::context::open_with(volume)?;
        GpuGlpPass::build(&ctx, gv, lut, checked, max_slices)
    }

    /// The pass over a volume already uploaded through `ctx` (its texture and brick grid are
    /// shared: no device is opened, no voxel uploaded). Errors as [`GpuGlpPass::new`], and a
    /// volume uploaded through another context.
    pub fn with_volume(
        ctx: &GpuContext,
        volume: Arc<GpuVolume>,
        lut: &TfLut,
        params: GlpParams,
    ) -> Result<GpuGlpPass, GpuError> {
        let checked = Checked::new(volume.volume(), lut, params)?;
        GpuGlpPass::build(ctx, volume, lut, checked, None)
    }

    fn build(
        ctx: &GpuContext,
        gv: Arc<GpuVolume>,
        lut: &TfLut,
        checked: Checked,
        max_slices: Option<usize>,
    ) -> Result<GpuGlpPass, GpuError> {
        let Checked { params, dims, geometry, table, i2w, w2i, h, offsets } = checked;
        let gpu = ctx.gpu.clone();
        same_device(&gpu, &gv.gpu, "the volume")?;
        // Step 2: the limits the light grid must fit (the volume's were checked on upload).
        let n = gv.volume().dims();
        let plan = gv.texture_plan();
        let ranges = slab_ranges(n, dims, params.scattering.is_some(), &gpu.limits, max_slices)?;
        if gpu.limits.max_storage_buffers_per_shader_stage < 8 {
            return Err(GpuError::VolumeTooLarge {
                dims: n,
                max: gpu.limits.max_texture_dimension_3d,
                reason: "the GLP pass binds 8 storage buffers, the device fewer".into(),
            });
        }
        let binding = gpu.limits.max_storage_buffer_binding_size.min(gpu.limits.max_buffer_size);
        if (offsets.len() * 16) as u64 > binding {
            return Err(GpuError::VolumeTooLarge {
                dims: n,
                max: gpu.limits.max_texture_dimension_3d,
                reason: format!("{} scattering sample offsets exceed one buffer binding", offsets.len()),
            });
        }
        let grid = gv.grid().clone();
        let (fine, sat_offset) = occupancy_words(&grid, lut);
        let top = |a: usize| (n[a] - 1) as f32;
        let scale = |a: usize| ((n[a] - 1) as f64 / (dims[a] - 1) as f64) as f32;
        let (k, m) = params.scattering.map_or((0, 1), |s| (s.directions, s.samples));
        let base = GlpUniforms {
            data_max: [top(0), top(1), top(2), 0.0],
            grid_scale: [scale(0), scale(1), scale(2), 0.0],
            light_max: [(dims[0] - 1) as f32, (dims[1] - 1) as f32, (dims[2] - 1) as f32, 0.0],
            toward: [0.0; 4],
            radiance: [0.0; 4],
            i2r_x: v4(i2w.x_axis / h, 0.0),
            i2r_y: v4(i2w.y_axis / h, 0.0),
            i2r_z: v4(i2w.z_axis / h, 0.0),
            dims_x: dims[0] as u32,
            dims_y: dims[1] as u32,
            z0: 0,
            slices: 0,
            kind: KIND_DIRECTIONAL,
            samples: params.samples as u32,
            raw_round: plan.raw_round as u32,
            scatter_directions: k as u32,
            scatter_samples: m as u32,
            fine_x: grid.fine_dims[0] as u32,
            fine_y: grid.fine_dims[1] as u32,
            sat_offset,
            bricks_x: grid.dims[0] as u32,
            bricks_y: grid.dims[1] as u32,
            bricks_z: grid.dims[2] as u32,
            clip_count: 0,
            segment: params.segment_length as f32,
            step: params.spacing() as f32,
            raw_scale: plan.raw_scale,
            lut_raw_min: lut.raw_min,
            lut_scale: lut.scale,
            lut_top: (table.len() - 1) as f32,
            scatter_bias: params.scattering.map_or(0.0, |s| s.bias as f32),
            scatter_norm: 1.0 / (k.max(1) * m) as f32,
            clip_planes: [[0.0; 4]; MAX_HALFSPACES],
        };
        // Step 3: the pipelines, the buffers, one uniform buffer and bind group per slab.
        let voxels: u64 = dims.iter().map(|&d| d as u64).product();
        let (pipelines, buffers, slabs) = gpu.scoped("GpuGlpPass::new", || {
            let d = &gpu.device;
            let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("GpuGlpPass::shader"),
                source: wgpu::ShaderSource::Wgsl(glp_source().into()),
            });
            let uniform = wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            };
            let texture_ty = wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: false },
                view_dimension: wgpu::TextureViewDimension::D3,
                multisampled: false,
            };
            let layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("GpuGlpPass::bind_group_layout"),
                entries: &[
                    layout_entry(0, uniform),
                    layout_entry(1, texture_ty),
                    layout_entry(2, storage(true)),
                    layout_entry(3, storage(true)),
                    layout_entry(4, storage(false)),
                    layout_entry(5, storage(false)),
                    layout_entry(6, storage(false)),
                    layout_entry(7, storage(false)),
                    layout_entry(8, storage(false)),
                    layout_entry(9, storage(true)),
                ],
            });
            let pipeline_layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("GpuGlpPass::pipeline_layout"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
            let pipeline = |entry: &str| {
                d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some("GpuGlpPass::pipeline"),
                    layout: Some(&pipeline_layout),
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    cache: None,
                })
            };
            let pipelines = Pipelines {
                local: pipeline("local_integration_main"),
                direct: pipeline("direct_light_main"),
                scatter: pipeline("scattering_main"),
            };
            let buffer = |label, size: u64, usage| {
                d.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size: size.max(16),
                    usage,
                    mapped_at_creation: false,
                })
            };
            let dst = wgpu::BufferUsages::COPY_DST;
            let st = wgpu::BufferUsages::STORAGE;
            let src = wgpu::BufferUsages::COPY_SRC;
            let scattered_bytes = if params.scattering.is_some() { voxels * 12 } else { 16 };
            let plane = plane_bytes(dims, &gpu.limits);
            let buffers = Buffers {
                tables: buffer("GpuGlpPass::tables", (table.len() * 16) as u64, st | dst),
                fine: buffer("GpuGlpPass::fine_bits", (fine.len() * 4) as u64, st | dst),
                t_lp: buffer("GpuGlpPass::t_lp", voxels * 4, st),
                rgb: buffer("GpuGlpPass::rgb", 3 * plane, st | src | dst),
                plane,
                scattered: buffer("GpuGlpPass::scattered", scattered_bytes, st | src),
                offsets: buffer("GpuGlpPass::offsets", (offsets.len() * 16) as u64, st | dst),
            };
            let q = &gpu.queue;
            q.write_buffer(&buffers.tables, 0, bytemuck::cast_slice(&table));
            q.write_buffer(&buffers.fine, 0, bytemuck::cast_slice(&fine));
            if !offsets.is_empty() {
                q.write_buffer(&buffers.offsets, 0, bytemuck::cast_slice(&offsets));
            }
            let view = &gv.view;
            let slabs: Vec<Slab> = ranges
                .into_iter()
                .map(|z| {
                    let size = std::mem::size_of::<GlpUniforms>() as u64;
                    let uniforms = buffer("GpuGlpPass::uniforms", size, wgpu::BufferUsages::UNIFORM | dst);
                    let b = &buffers;
                    let slice = 12 * (dims[0] * dims[1]) as u64;
                    let scattered_part = |binding, z: &Range<usize>| {
                        if params.scattering.is_some() {
                            part(binding, &b.scattered, z.start as u64 * slice, z.len() as u64 * slice)
                        } else {
                            entry(binding, &b.scattered)
                        }
                    };
                    let bind_group = d.create_bind_group(&wgpu::BindGroupDescriptor {
                        label: Some("GpuGlpPass::bind_group"),
                        layout: &layout,
                        entries: &[
                            entry(0, &uniforms),
                            wgpu::BindGroupEntry {
                                binding: 1,
                                resource: wgpu::BindingResource::TextureView(view),
                            },
                            entry(2, &b.tables),
                            entry(3, &b.fine),
                            entry(4, &b.t_lp),
                            part(5, &b.rgb, 0, voxels * 4),
                            part(6, &b.rgb, plane, voxels * 4),
                            part(7, &b.rgb, 2 * plane, voxels * 4),
                            scattered_part(8, &z),
                            entry(9, &b.offsets),
                        ],
                    });
                    Slab { z, uniforms, bind_group }
                })
                .collect();
            (pipelines, buffers, slabs)
        })?;
        Ok(GpuGlpPass { gpu, gv, params, dims, geometry, w2i, h, grid, base, pipelines, buffers, slabs })
    }

    /// The adapter: name, backend and device type.
    pub fn adapter_info(&self) -> String {
        crate::device::describe(&self.gpu.info)
    }

    /// True if the adapter is a software rasteriser (lavapipe, llvmpipe, WARP).
    pub fn is_software(&self) -> bool {
        self.gpu.info.device_type == wgpu::DeviceType::Cpu
    }

    /// The context (device) the pass runs on.
    pub fn context(&self) -> GpuContext {
        GpuContext { gpu: self.gpu.clone() }
    }

    /// The parameters.
    pub fn params(&self) -> &GlpParams {
        &self.params
    }

    /// The light grid's dimensions.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The slabs of z-slices each dispatch is cut into.
    pub fn slabs(&self) -> Vec<Range<usize>> {
        self.slabs.iter().map(|s| s.z.clone()).collect()
    }

    /// Bytes the pass uses on the GPU: the volume texture (shared with whatever else was built
    /// on its [`GpuVolume`]) and its buffers.
    pub fn byte_size(&self) -> usize {
        let texture = self.gv.texture_bytes();
        let b = &self.buffers;
        let bufs = [&b.tables, &b.fine, &b.t_lp, &b.rgb, &b.scattered, &b.offsets];
        let sum: u64 = bufs.iter().map(|x| x.size()).sum::<u64>()
            + self.slabs.iter().map(|s| s.uniforms.size()).sum::<u64>();
        texture + sum as usize
    }

    /// Replaces the lights (a light change: the volume and τ stay on the GPU). Errors: the
    /// lights [`GlpParams::validate`] refuses; the pass keeps its old lights then.
    pub fn set_lights(&mut self, lights: Vec<GlpLight>) -> Result<(), GpuError> {
        let p = GlpParams { lights, ..self.params.clone() };
        p.validate()?;
        self.params = p;
        Ok(())
    }

    /// Replaces τ (baked as for [`GpuGlpPass::new`], with as many entries): the tables and the
    /// fine occupancy are rewritten; the volume stays on the GPU.
    pub fn set_transfer_function(&mut self, lut: &TfLut) -> Result<(), GpuError> {
        let scatter_step = self.params.scattering.map_or(1.0, |s| s.spacing());
        let table = tables(lut, self.params.spacing(), scatter_step)?;
        if (table.len() * 16) as u64 != self.buffers.tables.size() {
            return Err(CoreError::InvalidTransferFunction(format!(
                "a table of {} entries, the pass was made for {}",
                table.len(),
                self.buffers.tables.size() / 16
            ))
            .into());
        }
        let (fine, _) = occupancy_words(&self.grid, lut);
        self.gpu.scoped("GpuGlpPass::set_transfer_function", || {
            self.gpu.queue.write_buffer(&self.buffers.tables, 0, bytemuck::cast_slice(&table));
            self.gpu.queue.write_buffer(&self.buffers.fine, 0, bytemuck::cast_slice(&fine));
        })?;
        self.base.lut_raw_min = lut.raw_min;
        self.base.lut_scale = lut.scale;
        Ok(())
    }

    /// The uniforms of light `light` (as the CPU's `Light::new` prepares it) for slab `z`.
    fn uniforms(&self, light: &GlpLight, z: &Range<usize>) -> GlpUniforms {
        let (kind, toward) = match light.source {
            LightSource::Directional { toward } => {
                (KIND_DIRECTIONAL, self.h * (self.w2i * DVec3::from_array(toward).normalize()))
            }
            LightSource::Point { position } => {
                (KIND_POINT, self.gv.volume().geometry.world_to_index(DVec3::from_array(position)))
            }
        };
        let c = light.radiance().map(|c| c as f32);
        GlpUniforms {
            toward: v4(toward, 0.0),
            radiance: [c[0], c[1], c[2], 0.0],
            kind,
            z0: z.start as u32,
            slices: z.len() as u32,
            ..self.base
        }
    }

    /// Records one dispatch of `pipeline` per slab and waits for it to finish.
    fn run(&self, what: &str, pipeline: &wgpu::ComputePipeline, clear: bool) -> Result<(), GpuError> {
        self.gpu.scoped(what, || {
            let mut enc = self.gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("GpuGlpPass::encoder"),
            });
            if clear {
                enc.clear_buffer(&self.buffers.rgb, 0, None);
            }
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("GpuGlpPass::pass"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(pipeline);
                for s in &self.slabs {
                    pass.set_bind_group(0, &s.bind_group, &[]);
                    let [wx, wy, wz] = GLP_WORKGROUP;
                    pass.dispatch_workgroups(
                        (self.dims[0] as u32).div_ceil(wx),
                        (self.dims[1] as u32).div_ceil(wy),
                        (s.z.len() as u32).div_ceil(wz),
                    );
                }
            }
            self.gpu.queue.submit([enc.finish()]);
        })?;
        self.gpu
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::DeviceLost(format!("waiting for the GLP dispatch: {e}")))?;
        self.gpu.check()
    }

    /// The light volume: RGB light at every light voxel, the direct light of every light summed,
    /// plus first-order scattering when the parameters have it, read back from the GPU in the
    /// layout of `lumivol_cpu::illum::glp::compute`. A progress stage `"glp"` with the CPU's
    /// units (one per light slice and step); a cancellation between steps returns
    /// [`CoreError::Cancelled`].
    pub fn compute(&self, progress: &dyn Progress) -> Result<IllumVolume, GpuError> {
        self.staged(progress)?;
        let voxels = self.dims.iter().product::<usize>();
        let data = if self.params.scattering.is_some() {
            self.read(&self.buffers.scattered, 12 * voxels as u64)?
        } else {
            // The three planes, interleaved as the CPU lays the light out.
            let planes = self.read(&self.buffers.rgb, 3 * self.buffers.plane)?;
            let stride = (self.buffers.plane / 4) as usize;
            let (r, rest) = planes.split_at(stride);
            let (g, b) = rest.split_at(stride);
            (0..voxels).flat_map(|i| [r[i], g[i], b[i]]).collect()
        };
        Ok(IllumVolume { dims: self.dims, channels: 3, data, geometry: self.geometry })
    }

    /// The same pass over the volume clipped by `clip` (`lumivol_core::clip`; `clip_keeps` in
    /// glp.wgsl, as the CPU's `Medium::clipped`): where the clip removes the volume τ is
    /// transparent, so shadows and scattering see only the kept part.
    pub fn clipped(mut self, clip: &Clip) -> Result<GpuGlpPass, GpuError> {
        let (planes, count) = clip.in_index_space(&self.gv.volume().geometry).to_f32();
        self.base.clip_planes = planes;
        self.base.clip_count = count as u32;
        Ok(self)
    }

    /// The light volume of [`GpuGlpPass::compute`] (the same values, the same progress and
    /// cancellation), left on the device: the scattered light copied, or the three planes of
    /// the direct light interleaved by `glp_interleave.wgsl`. Nothing is read back. A new
    /// volume each call. Refused when the light grid's RGB does not fit one storage binding
    /// (the ray caster binds it whole; use [`GpuGlpPass::compute`] or a smaller light grid).
    pub fn compute_on_gpu(&self, progress: &dyn Progress) -> Result<Arc<GpuIllum>, GpuError> {
        let out = GpuIllum::alloc(&self.gpu, self.dims, 3, self.geometry, "GpuIllum::glp")?;
        self.staged(progress)?;
        let voxels = self.dims.iter().product::<usize>() as u64;
        if self.params.scattering.is_some() {
            self.gpu.scoped("GpuGlpPass::compute_on_gpu", || {
                let mut enc = self.gpu.device.create_command_encoder(&Default::default());
                enc.copy_buffer_to_buffer(&self.buffers.scattered, 0, &out.buffer, 0, 12 * voxels);
                self.gpu.queue.submit([enc.finish()]);
            })?;
        } else {
            let d = self.dims;
            let u = InterleaveUniforms { dims: [d[0] as u32, d[1] as u32, d[2] as u32, 0] };
            let plane = |c: u64| {
                wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &self.buffers.rgb,
                    offset: c * self.buffers.plane,
                    size: wgpu::BufferSize::new(4 * voxels),
                })
            };
            resident::dispatch(
                &self.gpu,
                "glp_interleave",
                d,
                bytemuck::bytes_of(&u),
                &[plane(0), plane(1), plane(2), out.buffer.as_entire_binding()],
                |_| {},
            )?;
        }
        Ok(Arc::new(out))
    }

    /// Runs the steps inside the progress stage `"glp"`.
    fn staged(&self, progress: &dyn Progress) -> Result<(), GpuError> {
        let g2 = self.dims[2] as u64;
        let lights = self.params.lights.len() as u64;
        progress.start("glp", g2 * (2 * lights + self.params.scattering.is_some() as u64));
        let r = self.steps(progress);
        progress.finish();
        r
    }

    fn steps(&self, progress: &dyn Progress) -> Result<(), GpuError> {
        self.gpu.check()?;
        let g2 = self.dims[2] as u64;
        let cancelled =
            || if progress.cancelled() { Err(GpuError::from(CoreError::Cancelled)) } else { Ok(()) };
        for (k, light) in self.params.lights.iter().enumerate() {
            cancelled()?;
            for s in &self.slabs {
                let u = self.uniforms(light, &s.z);
                self.gpu.queue.write_buffer(&s.uniforms, 0, bytemuck::bytes_of(&u));
            }
            // Step 1, local piecewise integration, for the whole grid before step 2 chains it.
            self.run("GpuGlpPass::local_integration", &self.pipelines.local, k == 0)?;
            progress.advance(g2);
            cancelled()?;
            // Steps 2 and 3, global attenuation and the improved direct light.
            self.run("GpuGlpPass::direct_light", &self.pipelines.direct, false)?;
            progress.advance(g2);
        }
        if self.params.scattering.is_some() {
            cancelled()?;
            // Step 4, scattering over the direct light of every light.
            self.run("GpuGlpPass::scattering", &self.pipelines.scatter, false)?;
            progress.advance(g2);
        }
        Ok(())
    }

    /// Reads the first `bytes` of `buffer` back as f32s.
    fn read(&self, buffer: &wgpu::Buffer, bytes: u64) -> Result<Vec<f32>, GpuError> {
        crate::context::read_f32(&self.gpu, buffer, bytes, "GpuGlpPass::readback")
    }
}

/// Computes the light volume on the GPU, as `lumivol_cpu::illum::glp::compute` does on the
/// CPU (a progress stage `"glp"`): opens a device, uploads the volume, runs the pass.
pub fn compute(
    volume: Arc<Volume>,
    lut: &TfLut,
    params: &GlpParams,
    progress: &dyn Progress,
) -> Result<IllumVolume, GpuError> {
    GpuGlpPass::new(volume, lut, params.clone())?.compute(progress)
}
