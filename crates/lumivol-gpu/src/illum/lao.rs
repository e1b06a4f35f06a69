//! Local ambient occlusion on the GPU (Hernell, Ljung, Ynnerman, "Efficient Ambient and
//! Emissive Tissue Illumination using Local Occlusion in Multiresolution Volume Rendering", VG
//! 2007; TECHNIQUES.md §3), a compute-shader port of `lumivol_cpu::illum::lao`.
//!
//! What is computed is specified in [`lumivol_core::illum::lao`]: for every point `x` of the
//! LAO grid and direction `d_k`,
//!
//! ```text
//! I_k(x) = Σ_{m=0}^{M−1} (1/M)·(1 + c_{E,m})·Π_{i<m}(1 − α_i)                  (Hernell eq. 1–2)
//! I(x)   = I_bias + (1/k_done)·Σ_{k done} w_k·I_k(x)
//! ```
//!
//! with sample `i` at distance `a + (i + ½)Δ` along `d_k`, `Δ = (R_Ω − a)/M`, the data
//! reconstructed there by trilinear interpolation (positions clamped into the data box) and
//! `α_i = 1 − (1 − α_ref)^Δ`, `c_E` from τ's table.
//!
//! ## How (`lao.wgsl`)
//! One invocation per LAO voxel evaluates the per-voxel formula exactly as the CPU's
//! `reference_direction` does (its step comments and `Tables::index` are ported; its
//! `trilinear` is `cell_coords` + `interpolate`): `M` trilinear samples per voxel and direction,
//! each looked up in a table of `(B, G) = (1 − α_Δ, 1 + c_E)` built on the CPU as the CPU pass
//! builds its own. Empty space is skipped exactly: a sample whose cell lies in a fine brick
//! (`lumivol_core::grid`, 2³ cells) that τ maps to `B = G = 1` throughout adds `t` without
//! reading the voxels, which is what the table would give (`inert_bits`; on lavapipe, which
//! runs both sides of a branch, it gains nothing measurable; on real GPUs it is unmeasured). The
//! sample offsets `(a + (i + ½)Δ)·v_k` (`v_k` the data-index displacement of one reference
//! length along `d_k`) are computed in f64 on the CPU and uploaded per batch of directions. A
//! running sum `Σ w_k I_k` stays on the GPU; [`GpuLaoPass::add_directions`] adds one batch of
//! directions per dispatch (in order, so batches of any size give the same sum), and
//! [`GpuLaoPass::volume`] reads it back and normalises it, or [`GpuLaoPass::illum_on_gpu`]
//! normalises it on the device (`lao_estimate.wgsl`, the same f32 operations) into a
//! [`GpuIllum`] the ray caster samples where it is.
//!
//! ## Differences from the CPU pass
//! - The CPU's `LaoPass` sweeps lines of each direction and interpolates a voxel's `I_k` from
//!   the lattice around it (mean error 0.006–0.013 against the formula on the ao-scene at full
//!   resolution). The GPU evaluates the formula itself: it agrees with `reference_direction` to
//!   float precision and with `LaoPass` to the sweep's interpolation error (tests/gpu_lao.rs).
//! - Positions are formed in f32 on the GPU (`x·r + offset`; the CPU uses f64), so a sample a
//!   rounding error from a τ table boundary may take the neighbouring entry.
//!
//! ## Device limits
//! The volume is a 3D texture in its own precision ([`crate::upload`], checked against the
//! device's texture limits). The running sum is cut into slabs of whole z-slices, each its own
//! storage buffer within the device's binding and buffer limits ([`slab_ranges`]), so LAO grids
//! larger than one binding still work. Validation and out-of-memory errors are caught by error
//! scopes and returned as [`GpuError`]s; a lost device is reported by the next call.

pub use super::lao_shader::{lao_source, prelude, slab_ranges, LaoUniforms, LAO_FILES, LAO_WORKGROUP};

use super::lao_shader::{inert_bits, tables};
use super::plumbing::{entry, layout_entry, storage};
use super::resident::{self, EstimateUniforms};
use crate::context::{same_device, GpuContext, GpuIllum, GpuVolume};
use crate::device::Gpu;
use crate::error::GpuError;
use crate::upload::VolumeLimits;
use glam::DVec3;
use lumivol_core::clip::{Clip, MAX_HALFSPACES};
use lumivol_core::grid::BrickGrid;
use lumivol_core::illum::lao::{directions, LaoParams};
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use lumivol_core::{CoreError, Geometry, Volume};
use std::ops::Range;
use std::sync::Arc;

/// Most directions one dispatch adds ([`GpuLaoPass::set_max_batch`]).
pub const MAX_BATCH: usize = 64;
/// Directions per dispatch unless set otherwise.
pub const DEFAULT_BATCH: usize = 8;

/// One slab of the running sum: its slices, uniforms, sum buffer and bind group.
struct Slab {
    z: Range<usize>,
    uniforms: wgpu::Buffer,
    sum: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// A pass computing the LAO volume of one volume and τ on the GPU, a batch of directions per
/// dispatch.
///
/// After every [`GpuLaoPass::add_directions`] the pass holds a valid estimate
/// `I = I_bias + (1/k_done)·Σ_{k done} w_k I_k(x)` ([`GpuLaoPass::volume`]); after all `K` it is
/// the full LAO volume. Directions are taken in the order of [`directions`], as on the CPU.
pub struct GpuLaoPass {
    gpu: Arc<Gpu>,
    /// The volume's texture (shared with the renderer and the other passes) and brick grid.
    gv: Arc<GpuVolume>,
    params: LaoParams,
    dirs: Vec<([f64; 3], f64)>,
    /// Per direction, the data-index displacement of one reference length along it.
    data_steps: Vec<DVec3>,
    dims: [usize; 3],
    geometry: Geometry,
    /// The uniforms every slab and batch shares.
    base: LaoUniforms,
    pipeline: wgpu::ComputePipeline,
    tables: wgpu::Buffer,
    steps: wgpu::Buffer,
    /// The brick grid whose fine bricks `inert` flags.
    grid: Arc<BrickGrid>,
    /// [`inert_bits`] for the current τ, and whether the buffer holds them (else zeros).
    inert_words: Vec<u32>,
    skipping: bool,
    inert: wgpu::Buffer,
    slabs: Vec<Slab>,
    max_batch: usize,
    done: usize,
}

// A pass can move to a worker thread, as the renderer can.
const _: fn() = || {
    fn send<T: Send>() {}
    send::<GpuLaoPass>();
};

/// What step 1 of making a pass derives from its inputs, checked before any GPU work.
struct Checked {
    params: LaoParams,
    dirs: Vec<([f64; 3], f64)>,
    table: Vec<[f32; 2]>,
    dims: [usize; 3],
    geometry: Geometry,
    data_steps: Vec<DVec3>,
}

impl Checked {
    /// Step 1: check everything the CPU pass checks, before any GPU work.
    fn new(
        volume: &Volume,
        lut: &TfLut,
        mut params: LaoParams,
        dirs: Vec<([f64; 3], f64)>,
    ) -> Result<Checked, GpuError> {
        params.directions = dirs.len();
        params.validate()?;
        for (d, w) in &dirs {
            let len = DVec3::from_array(*d).length();
            if !(len.is_finite() && (len - 1.0).abs() < 1e-6 && w.is_finite() && *w >= 0.0) {
                return Err(CoreError::InvalidParameter(format!(
                    "LAO direction {d:?} with weight {w} must be a unit vector with a finite weight ≥ 0"
                ))
                .into());
            }
        }
        let table = tables(lut, params.spacing(), params.emission)?;
        let n = volume.dims();
        let dims = params.resolution.dims(n)?;
        let geometry = params.resolution.geometry(n, &volume.geometry)?;
        let w2i = volume.geometry.index_to_world_linear().inverse();
        let h = volume.geometry.spacing.min_element();
        let data_steps = dirs.iter().map(|(d, _)| h * (w2i * DVec3::from_array(*d))).collect();
        Ok(Checked { params, dirs, table, dims, geometry, data_steps })
    }
}

impl GpuLaoPass {
    /// Prepares the pass over `volume` with τ baked into `lut` (as the renderer bakes it,
    /// [`TfLut::for_volume`]), for the direction set [`directions`]`(K)`: checks the parameters
    /// (before opening anything), opens a headless device, uploads the volume.
    pub fn new(volume: Arc<Volume>, lut: &TfLut, params: LaoParams) -> Result<GpuLaoPass, GpuError> {
        params.validate()?;
        let dirs = directions(params.directions);
        GpuLaoPass::with_directions(volume, lut, params, dirs)
    }

    /// The same with a direction set of one's own (unit world vectors and weights ≥ 0);
    /// `params.directions` is replaced by its length.
    pub fn with_directions(
        volume: Arc<Volume>,
        lut: &TfLut,
        params: LaoParams,
        dirs: Vec<([f64; 3], f64)>,
    ) -> Result<GpuLaoPass, GpuError> {
        GpuLaoPass::with_slab_limit(volume, lut, params, dirs, None)
    }

    /// [`GpuLaoPass::with_directions`] with the running sum cut into slabs of at most
    /// `max_slices` z-slices (`None`: as many as the device's buffers hold). The result is the
    /// same for any slab size; smaller slabs only mean more dispatches.
    pub fn with_slab_limit(
        volume: Arc<Volume>,
        lut: &TfLut,
        params: LaoParams,
        dirs: Vec<([f64; 3], f64)>,
        max_slices: Option<usize>,
    ) -> Result<GpuLaoPass, GpuError> {
        let checked = Checked::new(&volume, lut, params, dirs)?;
        let (ctx, gv) = crate::context::open_with(volume)?;
        GpuLaoPass::build(&ctx, gv, lut, checked, max_slices)
    }

    /// The pass over a volume already uploaded through `ctx` (its texture and brick grid are
    /// shared: no device is opened, no voxel uploaded), for the direction set `dirs` (unit world
    /// vectors and weights ≥ 0, e.g. [`directions`]`(params.directions)`; `params.directions`
    /// is replaced by its length).
    pub fn with_volume(
        ctx: &GpuContext,
        volume: Arc<GpuVolume>,
        lut: &TfLut,
        params: LaoParams,
        dirs: Vec<([f64; 3], f64)>,
    ) -> Result<GpuLaoPass, GpuError> {
        let checked = Checked::new(volume.volume(), lut, params, dirs)?;
        GpuLaoPass::build(ctx, volume, lut, checked, None)
    }

    fn build(
        ctx: &GpuContext,
        gv: Arc<GpuVolume>,
        lut: &TfLut,
        checked: Checked,
        max_slices: Option<usize>,
    ) -> Result<GpuLaoPass, GpuError> {
        let Checked { params, dirs, table, dims, geometry, data_steps } = checked;
        let gpu = ctx.gpu.clone();
        same_device(&gpu, &gv.gpu, "the volume")?;
        // Step 2: the limits the sum must fit (the volume's were checked on upload).
        let n = gv.volume().dims();
        let plan = gv.texture_plan();
        let ranges = slab_ranges(n, dims, &gpu.limits, max_slices)?;
        let grid = gv.grid().clone();
        let inert_words = inert_bits(&grid, lut, &table);
        let scale = |a: usize| ((n[a] - 1) as f64 / (dims[a] - 1) as f64) as f32;
        let base = LaoUniforms {
            data_max: [(n[0] - 1) as f32, (n[1] - 1) as f32, (n[2] - 1) as f32, 0.0],
            grid_scale: [scale(0), scale(1), scale(2), 0.0],
            dims_x: dims[0] as u32,
            dims_y: dims[1] as u32,
            z0: 0,
            slices: 0,
            directions: 0,
            samples: params.samples as u32,
            raw_round: plan.raw_round as u32,
            clip_count: 0,
            raw_scale: plan.raw_scale,
            lut_raw_min: lut.raw_min,
            lut_scale: lut.scale,
            lut_top: (table.len() - 1) as f32,
            inv_m: 1.0 / params.samples as f32,
            _pad1: [0.0; 3],
            fine_x: grid.fine_dims[0] as u32,
            fine_y: grid.fine_dims[1] as u32,
            fine_z: grid.fine_dims[2] as u32,
            _pad4: 0,
            clip_planes: [[0.0; 4]; MAX_HALFSPACES],
        };
        // Step 3: the pipeline, the tables, and one sum buffer and bind group per slab.
        let (pipeline, tables, steps, inert, slabs) = gpu.scoped("GpuLaoPass::new", || {
            let d = &gpu.device;
            let module = d.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("GpuLaoPass::shader"),
                source: wgpu::ShaderSource::Wgsl(lao_source().into()),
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
                label: Some("GpuLaoPass::bind_group_layout"),
                entries: &[
                    layout_entry(0, uniform),
                    layout_entry(1, texture_ty),
                    layout_entry(2, storage(true)),
                    layout_entry(3, storage(true)),
                    layout_entry(4, storage(false)),
                    layout_entry(5, storage(true)),
                ],
            });
            let pipeline_layout = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("GpuLaoPass::pipeline_layout"),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
            let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("GpuLaoPass::pipeline"),
                layout: Some(&pipeline_layout),
                module: &module,
                entry_point: Some("main"),
                compilation_options: Default::default(),
                cache: None,
            });
            let buffer = |label, size: u64, usage| {
                d.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size,
                    usage,
                    mapped_at_creation: false,
                })
            };
            let dst = wgpu::BufferUsages::COPY_DST;
            let tables =
                buffer("GpuLaoPass::tables", (table.len() * 8) as u64, wgpu::BufferUsages::STORAGE | dst);
            gpu.queue.write_buffer(&tables, 0, bytemuck::cast_slice(&table));
            let steps_bytes = (MAX_BATCH * params.samples * 16) as u64;
            let steps = buffer("GpuLaoPass::steps", steps_bytes, wgpu::BufferUsages::STORAGE | dst);
            let inert_bytes = (inert_words.len() * 4) as u64;
            let inert = buffer("GpuLaoPass::inert_bits", inert_bytes, wgpu::BufferUsages::STORAGE | dst);
            gpu.queue.write_buffer(&inert, 0, bytemuck::cast_slice(&inert_words));
            let view = &gv.view;
            let slabs: Vec<Slab> = ranges
                .into_iter()
                .map(|z| {
                    let size = std::mem::size_of::<LaoUniforms>() as u64;
                    let uniforms = buffer("GpuLaoPass::uniforms", size, wgpu::BufferUsages::UNIFORM | dst);
                    let bytes = (z.len() * dims[0] * dims[1] * 4) as u64;
                    // New buffers are zeroed: the sum starts at 0.
                    let usage = wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | dst;
                    let sum = buffer("GpuLaoPass::sum", bytes, usage);
                    let bind_group = d.create_bind_group(&wgpu::BindGroupDescriptor {
                        label: Some("GpuLaoPass::bind_group"),
                        layout: &layout,
                        entries: &[
                            entry(0, &uniforms),
                            wgpu::BindGroupEntry {
                                binding: 1,
                                resource: wgpu::BindingResource::TextureView(view),
                            },
                            entry(2, &tables),
                            entry(3, &steps),
                            entry(4, &sum),
                            entry(5, &inert),
                        ],
                    });
                    Slab { z, uniforms, sum, bind_group }
                })
                .collect();
            (pipeline, tables, steps, inert, slabs)
        })?;
        Ok(GpuLaoPass {
            gpu,
            gv,
            params,
            dirs,
            data_steps,
            dims,
            geometry,
            base,
            pipeline,
            tables,
            steps,
            grid,
            inert_words,
            skipping: true,
            inert,
            slabs,
            max_batch: DEFAULT_BATCH,
            done: 0,
        })
    }

    /// The adapter: name, backend and device type.
    pub fn adapter_info(&self) -> String {
        crate::device::describe(&self.gpu.info)
    }

    /// True if the adapter is a software rasteriser (lavapipe, llvmpipe, WARP).
    pub fn is_software(&self) -> bool {
        self.gpu.info.device_type == wgpu::DeviceType::Cpu
    }

    /// The volume.
    pub fn source(&self) -> &Arc<Volume> {
        self.gv.volume()
    }

    /// The context (device) the pass runs on.
    pub fn context(&self) -> GpuContext {
        GpuContext { gpu: self.gpu.clone() }
    }

    /// The parameters (with `directions` = the size of the direction set).
    pub fn params(&self) -> &LaoParams {
        &self.params
    }

    /// The direction set, in processing order.
    pub fn direction_set(&self) -> &[([f64; 3], f64)] {
        &self.dirs
    }

    /// The same pass over the volume clipped by `clip` (`lumivol_core::clip`; `clip_keeps` in
    /// lao.wgsl, as the CPU's `reference_direction_clipped`): samples outside the kept region
    /// neither attenuate nor glow. Only before the first direction (the sums would mix clips).
    pub fn clipped(mut self, clip: &Clip) -> Result<GpuLaoPass, GpuError> {
        if self.done > 0 {
            return Err(CoreError::InvalidParameter(
                "LAO: the clip is set before the first direction".into(),
            )
            .into());
        }
        let (planes, count) = clip.in_index_space(&self.gv.volume().geometry).to_f32();
        self.base.clip_planes = planes;
        self.base.clip_count = count as u32;
        Ok(self)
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
        self.dims
    }

    /// The device's limits that a volume must fit.
    pub fn volume_limits(&self) -> VolumeLimits {
        VolumeLimits::from_device(&self.gpu.limits)
    }

    /// The slabs of z-slices the running sum is cut into.
    pub fn slabs(&self) -> Vec<Range<usize>> {
        self.slabs.iter().map(|s| s.z.clone()).collect()
    }

    /// Caps the directions one dispatch adds (1 to [`MAX_BATCH`]; default [`DEFAULT_BATCH`]).
    /// Shorter dispatches keep a GPU that drives a display under its watchdog and let
    /// cancellation act sooner; the result is the same.
    pub fn set_max_batch(&mut self, n: usize) {
        self.max_batch = n.clamp(1, MAX_BATCH);
    }

    /// Bytes the pass uses on the GPU: the volume texture (shared with whatever else was built
    /// on its [`GpuVolume`]), the running sum, the tables and the sample offsets.
    pub fn byte_size(&self) -> usize {
        let texture = self.gv.texture_bytes();
        let sums: u64 = self.slabs.iter().map(|s| s.sum.size() + s.uniforms.size()).sum();
        texture + (sums + self.tables.size() + self.steps.size() + self.inert.size()) as usize
    }

    /// Adds the next `n` directions (fewer if fewer are left) and returns how many it added:
    /// one dispatch per batch of at most [`GpuLaoPass::set_max_batch`] directions, waiting for
    /// each to finish. Reports one progress unit per direction; a cancellation between batches
    /// returns [`CoreError::Cancelled`] and keeps the estimate of the directions done before.
    pub fn add_directions(&mut self, n: usize, progress: &dyn Progress) -> Result<usize, GpuError> {
        self.gpu.check()?;
        let start = self.done;
        let end = (start + n).min(self.dirs.len());
        while self.done < end {
            if progress.cancelled() {
                return Err(CoreError::Cancelled.into());
            }
            let batch = self.done..(self.done + self.max_batch).min(end);
            self.dispatch(batch.clone())?;
            self.done = batch.end;
            progress.advance(batch.len() as u64);
        }
        Ok(end - start)
    }

    /// One dispatch per slab adding the directions `batch` to the running sum.
    fn dispatch(&self, batch: Range<usize>) -> Result<(), GpuError> {
        let m = self.params.samples;
        let mut steps = Vec::with_capacity(batch.len() * m);
        for k in batch.clone() {
            let (v, w) = (self.data_steps[k], self.dirs[k].1 as f32);
            for i in 0..m {
                let o = v * self.params.sample_distance(i);
                steps.push([o.x as f32, o.y as f32, o.z as f32, w]);
            }
        }
        self.gpu.scoped("GpuLaoPass::add_directions", || {
            let q = &self.gpu.queue;
            q.write_buffer(&self.steps, 0, bytemuck::cast_slice(&steps));
            let mut enc = self.gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("GpuLaoPass::encoder"),
            });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("GpuLaoPass::pass"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&self.pipeline);
                for s in &self.slabs {
                    let u = LaoUniforms {
                        z0: s.z.start as u32,
                        slices: s.z.len() as u32,
                        directions: batch.len() as u32,
                        ..self.base
                    };
                    q.write_buffer(&s.uniforms, 0, bytemuck::bytes_of(&u));
                    pass.set_bind_group(0, &s.bind_group, &[]);
                    let [wx, wy, wz] = LAO_WORKGROUP;
                    pass.dispatch_workgroups(
                        (self.dims[0] as u32).div_ceil(wx),
                        (self.dims[1] as u32).div_ceil(wy),
                        (s.z.len() as u32).div_ceil(wz),
                    );
                }
            }
            q.submit([enc.finish()]);
        })?;
        self.gpu
            .device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::DeviceLost(format!("waiting for the LAO dispatch: {e}")))?;
        self.gpu.check()
    }

    /// Starts over with another τ (the LAO volume depends on it): the tables are rewritten and
    /// the running sum cleared; the volume stays on the GPU.
    pub fn set_transfer_function(&mut self, lut: &TfLut) -> Result<(), GpuError> {
        let table = tables(lut, self.params.spacing(), self.params.emission)?;
        if (table.len() * 8) as u64 != self.tables.size() {
            return Err(CoreError::InvalidTransferFunction(format!(
                "a table of {} entries, the pass was made for {}",
                table.len(),
                self.tables.size() / 8
            ))
            .into());
        }
        let inert = inert_bits(&self.grid, lut, &table);
        let uploaded = if self.skipping { inert.clone() } else { vec![0; inert.len()] };
        self.gpu.scoped("GpuLaoPass::set_transfer_function", || {
            self.gpu.queue.write_buffer(&self.tables, 0, bytemuck::cast_slice(&table));
            self.gpu.queue.write_buffer(&self.inert, 0, bytemuck::cast_slice(&uploaded));
            let mut enc = self.gpu.device.create_command_encoder(&Default::default());
            for s in &self.slabs {
                enc.clear_buffer(&s.sum, 0, None);
            }
            self.gpu.queue.submit([enc.finish()]);
        })?;
        self.base.lut_raw_min = lut.raw_min;
        self.base.lut_scale = lut.scale;
        self.inert_words = inert;
        self.done = 0;
        Ok(())
    }

    /// Turns the exact empty-space skipping on (the default) or off. The result is the same
    /// either way (tests/gpu_lao.rs checks it bit for bit); off, every sample reads its voxels.
    pub fn set_empty_space_skipping(&mut self, on: bool) -> Result<(), GpuError> {
        let words = if on { self.inert_words.clone() } else { vec![0; self.inert_words.len()] };
        self.gpu.scoped("GpuLaoPass::set_empty_space_skipping", || {
            self.gpu.queue.write_buffer(&self.inert, 0, bytemuck::cast_slice(&words));
        })?;
        self.skipping = on;
        Ok(())
    }

    /// Fraction of fine bricks that τ leaves inert (their samples are skipped).
    pub fn inert_fraction(&self) -> f64 {
        let ones: u32 = self.inert_words.iter().map(|w| w.count_ones()).sum();
        ones as f64 / self.grid.fine_ranges.len().max(1) as f64
    }

    /// The current estimate `I = I_bias + (1/k_done)·Σ w_k I_k`, read back from the GPU, as an
    /// illumination volume over the data's world box (before any direction: `I = 1 + I_bias`,
    /// the unoccluded light), exactly as the CPU pass lays it out.
    pub fn volume(&self) -> Result<IllumVolume, GpuError> {
        let bias = self.params.bias as f32;
        let voxels = self.dims.iter().product();
        let out = |data| IllumVolume { dims: self.dims, channels: 1, data, geometry: self.geometry };
        if self.done == 0 {
            return Ok(out(vec![1.0 + bias; voxels]));
        }
        let inv = 1.0 / self.done as f32;
        let mut data = Vec::with_capacity(voxels);
        for s in &self.slabs {
            let staging = self.gpu.scoped("GpuLaoPass::readback", || {
                let staging = self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("GpuLaoPass::staging"),
                    size: s.sum.size(),
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                let mut enc = self.gpu.device.create_command_encoder(&Default::default());
                enc.copy_buffer_to_buffer(&s.sum, 0, &staging, 0, s.sum.size());
                self.gpu.queue.submit([enc.finish()]);
                staging
            })?;
            self.gpu.map_read(&staging)?;
            let read = staging.slice(..).get_mapped_range().map(|view| {
                data.extend(view.chunks_exact(4).map(|b| {
                    let s = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                    bias + s * inv
                }));
            });
            staging.unmap();
            read.map_err(|e| GpuError::Readback(e.to_string()))?;
        }
        Ok(out(data))
    }
}

impl GpuLaoPass {
    /// The current estimate `I = I_bias + (1/k_done)·Σ w_k I_k` as [`GpuLaoPass::volume`] gives
    /// it (the same f32 operations; before any direction `1 + I_bias`), made on the device and
    /// left there: the running sum's slabs are copied into one buffer and `lao_estimate.wgsl`
    /// normalises it in place. Nothing is read back. A new volume each call (a renderer may
    /// keep sampling an older one while more directions are added). Refused when the LAO grid
    /// does not fit one storage binding (the ray caster binds it whole; use
    /// [`GpuLaoPass::volume`] or a lower resolution).
    pub fn illum_on_gpu(&self) -> Result<Arc<GpuIllum>, GpuError> {
        self.gpu.check()?;
        let out = GpuIllum::alloc(&self.gpu, self.dims, 1, self.geometry, "GpuIllum::lao")?;
        let bias = self.params.bias as f32;
        let (offset, scale) = if self.done == 0 { (1.0 + bias, 0.0) } else { (bias, 1.0 / self.done as f32) };
        let d = self.dims;
        let u = EstimateUniforms {
            dims: [d[0] as u32, d[1] as u32, d[2] as u32, 0],
            offset,
            scale,
            _pad: [0.0; 2],
        };
        let slice = (d[0] * d[1] * 4) as u64;
        resident::dispatch(
            &self.gpu,
            "lao_estimate",
            d,
            bytemuck::bytes_of(&u),
            &[out.buffer.as_entire_binding()],
            |enc| {
                // Before any direction the sum is all zeros and the output already is.
                if self.done > 0 {
                    for s in &self.slabs {
                        enc.copy_buffer_to_buffer(
                            &s.sum,
                            0,
                            &out.buffer,
                            s.z.start as u64 * slice,
                            s.sum.size(),
                        );
                    }
                }
            },
        )?;
        Ok(Arc::new(out))
    }
}

/// Computes the whole LAO volume (all `K` directions) on the GPU with a progress stage `"lao"`
/// of `K` units, as `lumivol_cpu::illum::lao::compute` does on the CPU.
pub fn compute(
    volume: Arc<Volume>,
    lut: &TfLut,
    params: &LaoParams,
    progress: &dyn Progress,
) -> Result<IllumVolume, GpuError> {
    let mut pass = GpuLaoPass::new(volume, lut, *params)?;
    progress.start("lao", params.directions as u64);
    let r = pass.add_directions(params.directions, progress);
    progress.finish();
    r?;
    pass.volume()
}
