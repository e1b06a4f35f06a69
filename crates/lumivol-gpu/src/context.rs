//! One device shared by the renderer and every illumination pass, the volume uploaded to it
//! once, and illumination volumes that stay on it.
//!
//! ```text
//! GpuContext::open()                 adapter + device + queue (device.rs), once per session
//! GpuVolume::upload(ctx, vol, grid)  the 3D texture in the voxels' own precision (upload.rs),
//!                                    its TexturePlan, the caller's BrickGrid, brick ranges
//! GpuRenderer::with_volume(ctx, v)   ┐
//! GpuLaoPass::with_volume(ctx, v, …) ├ share v's texture view: no device opened, no upload
//! GpuGlpPass::with_volume(ctx, v, …) ┘
//! lao.illum_on_gpu(), glp.compute_on_gpu(), illum::global_ambient_on_gpu(…)
//!                                    → Arc<GpuIllum>: a storage buffer on the device
//! renderer.set_illumination_on_gpu(illum)
//!                                    binds that buffer: nothing read back, nothing uploaded
//! ```
//!
//! What crosses the bus is counted: [`GpuContext::bytes_read_back`] adds the size of every
//! buffer mapped for reading, [`GpuContext::volume_uploads`] every volume texture uploaded, so
//! tests can check that the illumination never leaves the device.

use crate::device::{self, Gpu};
use crate::error::GpuError;
use crate::upload::{self, check_volume_fits, TexturePlan, VolumeLimits};
use lumivol_core::grid::BrickGrid;
use lumivol_core::illum::IllumVolume;
use lumivol_core::{CoreError, Geometry, Volume};
use std::sync::Arc;

/// One device shared by the renderer and every pass (a cheap `Clone`: an `Arc` inside).
#[derive(Clone)]
pub struct GpuContext {
    pub(crate) gpu: Arc<Gpu>,
}

// A context, and what lives on it, can move to and be shared with worker threads.
const _: fn() = || {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<GpuContext>();
    send_sync::<GpuVolume>();
    send_sync::<GpuIllum>();
};

impl GpuContext {
    /// Opens a headless device (the adapter wgpu chooses among the platform's primary backends,
    /// see `WGPU_BACKEND`, `WGPU_ADAPTER_NAME`): fails with [`GpuError::NoAdapter`] without a
    /// GPU or a software Vulkan such as lavapipe.
    pub fn open() -> Result<GpuContext, GpuError> {
        Ok(GpuContext { gpu: Arc::new(Gpu::open("GpuContext::device")?) })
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

    /// Total bytes of every buffer mapped for reading through this context (frames, host
    /// illumination volumes, [`GpuIllum::read_back`]).
    pub fn bytes_read_back(&self) -> u64 {
        self.gpu.bytes_read_back()
    }

    /// How many volume textures were uploaded through this context.
    pub fn volume_uploads(&self) -> u64 {
        self.gpu.volume_uploads()
    }

    /// The device's limits that a volume must fit.
    pub fn volume_limits(&self) -> VolumeLimits {
        VolumeLimits::from_device(&self.gpu.limits)
    }

    /// True if both are the same device.
    pub fn same(&self, other: &GpuContext) -> bool {
        Arc::ptr_eq(&self.gpu, &other.gpu)
    }
}

/// Fails unless `gpu` is the device the resource `what` was made on.
pub(crate) fn same_device(ctx: &Arc<Gpu>, made_on: &Arc<Gpu>, what: &str) -> Result<(), GpuError> {
    if Arc::ptr_eq(ctx, made_on) {
        return Ok(());
    }
    Err(CoreError::InvalidParameter(format!(
        "{what} was made on another GPU context: a device's resources cannot be used on another"
    ))
    .into())
}

/// A volume uploaded once: the 3D texture in its own precision ([`crate::upload`]), its
/// [`TexturePlan`], the [`BrickGrid`] the caller built (shared with CPU code) and the
/// per-brick value ranges the ray caster skips with.
pub struct GpuVolume {
    pub(crate) gpu: Arc<Gpu>,
    volume: Arc<Volume>,
    grid: Arc<BrickGrid>,
    pub(crate) plan: TexturePlan,
    /// Kept alive with the views and bind groups that read it.
    _texture: wgpu::Texture,
    pub(crate) view: wgpu::TextureView,
    /// `BrickGrid::ranges`, two f32 per coarse brick.
    pub(crate) brick_ranges: wgpu::Buffer,
}

impl GpuVolume {
    /// Uploads `volume` to the device of `ctx` with `grid` (which must be
    /// `BrickGrid::new(&volume)`'s layout: its brick counts are checked). Errors: a volume with
    /// fewer than 2 voxels along an axis or a grid of another volume
    /// ([`CoreError::InvalidVolume`]), a volume beyond the device's limits
    /// ([`GpuError::VolumeTooLarge`]).
    pub fn upload(
        ctx: &GpuContext,
        volume: Arc<Volume>,
        grid: Arc<BrickGrid>,
    ) -> Result<Arc<GpuVolume>, GpuError> {
        let d = volume.dims();
        check_castable(d)?;
        let bricks = d.map(|n| (n - 1).div_ceil(lumivol_core::grid::BRICK));
        let fine = d.map(|n| (n - 1).div_ceil(lumivol_core::grid::FINE));
        if grid.dims != bricks
            || grid.fine_dims != fine
            || grid.ranges.len() != bricks.iter().product::<usize>()
            || grid.fine_ranges.len() != fine.iter().product::<usize>()
        {
            return Err(CoreError::InvalidVolume(format!(
                "the brick grid has {:?} bricks, a {}x{}x{} volume {:?}: it belongs to another volume",
                grid.dims, d[0], d[1], d[2], bricks
            ))
            .into());
        }
        let gpu = ctx.gpu.clone();
        let plan = TexturePlan::choose(volume.scalar_type(), volume.raw_range().min, gpu.features);
        check_volume_fits(d, plan.texel_bytes(), &VolumeLimits::from_device(&gpu.limits))?;
        let texture = upload::upload_volume(&gpu, &volume, &plan)?;
        let (view, brick_ranges) = gpu.scoped("GpuVolume::upload", || {
            let view = texture.create_view(&wgpu::TextureViewDescriptor {
                label: Some("GpuVolume::view"),
                ..Default::default()
            });
            let ranges = gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("GpuVolume::brick_ranges"),
                size: (grid.ranges.len() * 8).max(8) as u64,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            gpu.queue.write_buffer(&ranges, 0, bytemuck::cast_slice(&grid.ranges));
            (view, ranges)
        })?;
        Ok(Arc::new(GpuVolume { gpu, volume, grid, plan, _texture: texture, view, brick_ranges }))
    }

    /// The volume.
    pub fn volume(&self) -> &Arc<Volume> {
        &self.volume
    }

    /// Its brick grid.
    pub fn grid(&self) -> &Arc<BrickGrid> {
        &self.grid
    }

    /// How the voxels are stored on the GPU.
    pub fn texture_plan(&self) -> TexturePlan {
        self.plan
    }

    /// Bytes of the texture.
    pub fn texture_bytes(&self) -> usize {
        self.volume.dims().iter().product::<usize>() * self.plan.texel_bytes()
    }
}

/// Every dimension needs at least 2 voxels to be ray-cast (and to be a texture the passes
/// interpolate in).
pub(crate) fn check_castable(d: [usize; 3]) -> Result<(), GpuError> {
    if d.iter().any(|&n| n < 2) {
        return Err(CoreError::InvalidVolume(format!(
            "{}x{}x{} cannot be ray-cast: every dimension needs at least 2 voxels",
            d[0], d[1], d[2]
        ))
        .into());
    }
    Ok(())
}

/// Opens a context and uploads `volume` with its own brick grid: what the constructors that
/// take a bare volume do.
pub(crate) fn open_with(volume: Arc<Volume>) -> Result<(GpuContext, Arc<GpuVolume>), GpuError> {
    check_castable(volume.dims())?;
    let ctx = GpuContext::open()?;
    let grid = Arc::new(BrickGrid::new(&volume));
    let v = GpuVolume::upload(&ctx, volume, grid)?;
    Ok((ctx, v))
}

/// Refuses an illumination volume of `dims` × `channels` f32 that does not fit one storage
/// binding of the device (the ray caster binds it whole), suggesting a lower resolution.
pub(crate) fn check_illum_binding(
    dims: [usize; 3],
    channels: usize,
    limits: &wgpu::Limits,
) -> Result<(), GpuError> {
    let bytes = dims.iter().map(|&d| d as u64).product::<u64>() * channels as u64 * 4;
    let max = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
    if bytes > max {
        return Err(CoreError::InvalidParameter(format!(
            "illumination volume {}x{}x{} with {channels} channels needs {} MiB; this GPU binds at most {} MiB \
             (use a lower illumination resolution)",
            dims[0],
            dims[1],
            dims[2],
            bytes >> 20,
            max >> 20
        ))
        .into());
    }
    Ok(())
}

/// An illumination volume resident on the device: the values a host [`IllumVolume`] would
/// hold (interleaved f32, channels per voxel, x fastest) in one storage buffer, with its
/// dimensions, channel count and geometry. Immutable once made: a pass makes a new one for
/// each result, so a renderer may keep sampling an older one.
pub struct GpuIllum {
    pub(crate) gpu: Arc<Gpu>,
    /// `STORAGE | COPY_SRC | COPY_DST`, exactly `byte_size()` bytes.
    pub(crate) buffer: wgpu::Buffer,
    dims: [usize; 3],
    channels: usize,
    geometry: Geometry,
}

impl GpuIllum {
    /// An uninitialised (zeroed) volume of `dims` × `channels` on `gpu`, refused when its
    /// layout is not one the ray caster samples or it does not fit one storage binding.
    pub(crate) fn alloc(
        gpu: &Arc<Gpu>,
        dims: [usize; 3],
        channels: usize,
        geometry: Geometry,
        label: &str,
    ) -> Result<GpuIllum, GpuError> {
        if ![1, 3, 4].contains(&channels) || dims.iter().any(|&d| d < 2) {
            return Err(CoreError::InvalidParameter(format!(
                "illumination volume {}x{}x{} with {channels} channels: 1, 3 or 4 channels and at least 2 voxels \
                 per axis",
                dims[0], dims[1], dims[2]
            ))
            .into());
        }
        check_illum_binding(dims, channels, &gpu.limits)?;
        let size = (dims.iter().product::<usize>() * channels * 4) as u64;
        let buffer = gpu.scoped(label, || {
            gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::STORAGE
                    | wgpu::BufferUsages::COPY_SRC
                    | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        })?;
        Ok(GpuIllum { gpu: gpu.clone(), buffer, dims, channels, geometry })
    }

    /// Uploads a host illumination volume (one computed on the CPU, or loaded) to the device
    /// of `ctx`, refused as [`crate::GpuRenderer::set_illumination_gpu`] refuses (its layout,
    /// the storage-binding limit).
    pub fn upload(ctx: &GpuContext, illum: &IllumVolume) -> Result<Arc<GpuIllum>, GpuError> {
        illum.validate()?;
        let out = GpuIllum::alloc(&ctx.gpu, illum.dims, illum.channels, illum.geometry, "GpuIllum::upload")?;
        ctx.gpu.scoped("GpuIllum::upload", || {
            ctx.gpu.queue.write_buffer(&out.buffer, 0, bytemuck::cast_slice(&illum.data));
        })?;
        Ok(Arc::new(out))
    }

    /// Voxels along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Values per voxel (1, 3 or 4).
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Where its voxels are in world space.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// Bytes on the device: 4 per value.
    pub fn byte_size(&self) -> usize {
        self.dims.iter().product::<usize>() * self.channels * 4
    }

    /// Reads the values back into a host [`IllumVolume`] (for export and tests: the renderer
    /// samples a `GpuIllum` where it is).
    pub fn read_back(&self) -> Result<IllumVolume, GpuError> {
        let data = read_f32(&self.gpu, &self.buffer, self.byte_size() as u64, "GpuIllum::read_back")?;
        Ok(IllumVolume { dims: self.dims, channels: self.channels, data, geometry: self.geometry })
    }
}

/// Reads the first `bytes` of `buffer` (which has `COPY_SRC`) back as f32s, through a staging
/// buffer.
pub(crate) fn read_f32(
    gpu: &Gpu,
    buffer: &wgpu::Buffer,
    bytes: u64,
    what: &str,
) -> Result<Vec<f32>, GpuError> {
    let staging = gpu.scoped(what, || {
        let staging = gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(what),
            size: bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = gpu.device.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(buffer, 0, &staging, 0, bytes);
        gpu.queue.submit([enc.finish()]);
        staging
    })?;
    gpu.map_read(&staging)?;
    let mut data = Vec::with_capacity(bytes as usize / 4);
    let read = staging.slice(..).get_mapped_range().map(|view| {
        data.extend(view.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])));
    });
    staging.unmap();
    read.map_err(|e| GpuError::Readback(e.to_string()))?;
    Ok(data)
}

/// The values of an illumination volume to upload for a ray caster, checked (its layout, the
/// device's storage-binding limit), or four zeros standing in for none.
pub(crate) fn illum_values<'a>(
    illum: Option<&'a IllumVolume>,
    limits: &wgpu::Limits,
) -> Result<&'a [f32], GpuError> {
    match illum {
        Some(i) => {
            i.validate()?;
            check_illum_binding(i.dims, i.channels, limits)?;
            Ok(&i.data)
        }
        None => Ok(&[0.0; 4]),
    }
}
