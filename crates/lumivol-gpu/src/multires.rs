//! The multiresolution ray caster on the GPU (Ljung et al.; TECHNIQUES.md §4): a packed
//! [`Atlas`] of flat blocks in storage buffers, sampled with interblock interpolation (or the
//! padded fallback) and marched with adaptive sampling by `multires.wgsl`, a port of
//! lumivol-cpu's `multires/sample.rs` and `multires/march.rs` under the same names and step
//! comments. The CPU's `lumivol_cpu::multires::render` is its specification and the picture
//! it is tested against (`tests/multires.rs`).
//!
//! ```text
//! GpuMultires::new(ctx, mr, atlas)  atlas samples → up to ATLAS_PAGES storage buffers
//!                                   (plan_atlas), block index, block ranges; no 3D texture,
//!                                   so max_texture_dimension_3d does not bound the volume
//! update(atlas, up)                 τ or budget changed: only up.ranges re-uploaded (one
//!                                   write per page touched) and the index rewritten; all
//!                                   re-uploaded when up.full or the atlas outgrew its pages
//! set_illumination(i)               a regular illumination volume (LAO family), as the
//!                                   full-resolution caster's
//! render(lut, camera, p, adaptive)  τ tables (as set, then one per level corrected for
//!                                   its step), uniforms, one dispatch per band, read back
//! ```
//!
//! Modes: DVR, iso, MIP. Shading: none, Phong (central differences of the multiresolution
//! reconstruction, as the CPU's), and the LAO family / DAO / GLP from a regular illumination
//! volume; an illumination volume stored in the atlas's slots
//! (`MultiresIllum::Blocks` on the CPU) is not supported here.

mod atlas;
mod pipeline;

pub use atlas::{plan_atlas, AtlasPlan, ATLAS_PAGES};

use crate::context::{self, GpuContext};
use crate::device::Gpu;
use crate::error::GpuError;
use crate::raycast::{self, module_source, Bands, Output};
use crate::uniforms;
use atlas::AtlasBuffers;
use bytemuck::{Pod, Zeroable};
use lumivol_core::camera::Camera;
use lumivol_core::illum::IllumVolume;
use lumivol_core::multires::{
    Atlas, AtlasUpdate, BlockLayout, Interblock, LodParams, MultiresVolume, MAX_LEVELS,
};
use lumivol_core::progress::Progress;
use lumivol_core::render::{Image, Mode, RenderParams};
use lumivol_core::tf::{TfLut, TF_LUT_SIZE};
use lumivol_core::volume::VolumeInfo;
use lumivol_core::CoreError;
use pipeline::{blocks_group, scene_group, MultiresPipelines};
use std::sync::Arc;

pub use crate::raycast::{INTERBLOCK_BLEND, INTERBLOCK_PADDED};

/// The WGSL files of the multiresolution caster's module, by name, without the prelude.
pub const MULTIRES_FILES: [(&str, &str); 6] = [
    ("frame.wgsl", include_str!("frame.wgsl")),
    ("ray.wgsl", include_str!("ray.wgsl")),
    ("illum_sample.wgsl", include_str!("illum_sample.wgsl")),
    ("shading.wgsl", include_str!("shading.wgsl")),
    ("multires_sample.wgsl", include_str!("multires_sample.wgsl")),
    ("multires.wgsl", include_str!("multires.wgsl")),
];

/// The multiresolution caster's module: the prelude, then its files in order.
pub fn multires_source() -> String {
    module_source(&MULTIRES_FILES)
}

/// The block layout, the atlas's mode, adaptive sampling and the page size. Mirrors
/// `struct Multires` in `multires.wgsl`; written on every render.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct MultiresUniforms {
    /// Voxels along x, y, z; w: voxels per block edge B.
    pub dims: [u32; 4],
    /// Blocks along x, y, z; w: levels per block.
    pub grid: [u32; 4],
    /// [`INTERBLOCK_BLEND`] or [`INTERBLOCK_PADDED`].
    pub interblock: u32,
    /// 1: the step follows the block's level.
    pub adaptive: u32,
    /// Samples per atlas page: 2^page_shift.
    pub page_shift: u32,
    /// Padding to the WGSL struct's 16-byte size.
    pub _pad: u32,
}

const _: () = assert!(std::mem::size_of::<MultiresUniforms>() == 48);

/// τ tables in the τ buffer: as set, then one per level.
const LUT_TABLES: usize = 1 + MAX_LEVELS;

/// A packed multiresolution volume on the device and its ray caster.
pub struct GpuMultires {
    gpu: Arc<Gpu>,
    volume: VolumeInfo,
    layout: BlockLayout,
    interblock: Interblock,
    max_binding_bytes: u64,
    buffers: AtlasBuffers,
    pipes: MultiresPipelines,
    frame_uniforms: wgpu::Buffer,
    mr_uniforms: wgpu::Buffer,
    lut_buffer: wgpu::Buffer,
    /// The τ (as set) and step the τ buffer holds.
    uploaded_lut: Option<(Vec<[f32; 4]>, u32)>,
    illum_buffer: wgpu::Buffer,
    /// The illumination volume's dimensions and channels, if one is set.
    illum: Option<([usize; 3], usize)>,
    scene: wgpu::BindGroup,
    blocks: wgpu::BindGroup,
    output: Option<Output>,
    atlas_bytes: u64,
    index_bytes: u64,
    band_rows_limit: Option<usize>,
}

// A caster can move to a worker thread, as GpuRenderer.
const _: fn() = || {
    fn send<T: Send>() {}
    send::<GpuMultires>();
};

impl GpuMultires {
    /// Uploads `atlas` (packed from `mr`) to the device of `ctx`. Fails with
    /// [`GpuError::AtlasTooLarge`] when it does not fit [`ATLAS_PAGES`] storage bindings.
    pub fn new(ctx: &GpuContext, mr: &MultiresVolume, atlas: &Atlas) -> Result<GpuMultires, GpuError> {
        let l = &ctx.gpu.limits;
        GpuMultires::with_binding_limit(
            ctx,
            mr,
            atlas,
            l.max_storage_buffer_binding_size.min(l.max_buffer_size),
        )
    }

    /// As [`GpuMultires::new`], with storage bindings of at most `max_binding_bytes` (lower
    /// than the device's: smaller pages, e.g. to test the paging); the device's own limit
    /// still applies.
    pub fn with_binding_limit(
        ctx: &GpuContext,
        mr: &MultiresVolume,
        atlas: &Atlas,
        max_binding_bytes: u64,
    ) -> Result<GpuMultires, GpuError> {
        let gpu = ctx.gpu.clone();
        let layout = *mr.layout();
        if atlas.index().len() != layout.block_count() {
            return Err(CoreError::InvalidParameter("an atlas of another volume".into()).into());
        }
        let l = &gpu.limits;
        let max_binding_bytes =
            max_binding_bytes.min(l.max_storage_buffer_binding_size.min(l.max_buffer_size));
        let pipes = MultiresPipelines::new(&gpu)?;
        let ranges = AtlasBuffers::ranges(&gpu, mr)?;
        let (buffers, atlas_bytes) = AtlasBuffers::create(&gpu, atlas, max_binding_bytes, ranges)?;
        let (frame_uniforms, mr_uniforms, lut_buffer, illum_buffer) =
            gpu.scoped("GpuMultires::buffers", || {
                let buffer = |label, size: usize, usage| {
                    gpu.device.create_buffer(&wgpu::BufferDescriptor {
                        label: Some(label),
                        size: size as u64,
                        usage: usage | wgpu::BufferUsages::COPY_DST,
                        mapped_at_creation: false,
                    })
                };
                let (uniform, storage) = (wgpu::BufferUsages::UNIFORM, wgpu::BufferUsages::STORAGE);
                (
                    buffer(
                        "GpuMultires::frame_uniforms",
                        std::mem::size_of::<uniforms::FrameUniforms>(),
                        uniform,
                    ),
                    buffer(
                        "GpuMultires::multires_uniforms",
                        std::mem::size_of::<MultiresUniforms>(),
                        uniform,
                    ),
                    buffer("GpuMultires::lut", LUT_TABLES * TF_LUT_SIZE * 16, storage),
                    buffer("GpuMultires::illum", 16, storage),
                )
            })?;
        let scene =
            scene_group(&gpu, &pipes, [&frame_uniforms, &lut_buffer, &buffers.ranges, &illum_buffer])?;
        let blocks = blocks_group(&gpu, &pipes, &mr_uniforms, &buffers)?;
        Ok(GpuMultires {
            gpu,
            volume: mr.info().clone(),
            layout,
            interblock: atlas.layout(),
            max_binding_bytes,
            buffers,
            pipes,
            frame_uniforms,
            mr_uniforms,
            lut_buffer,
            uploaded_lut: None,
            illum_buffer,
            illum: None,
            scene,
            blocks,
            output: None,
            atlas_bytes,
            index_bytes: layout.block_count() as u64 * 8,
            band_rows_limit: None,
        })
    }

    /// Brings the device's atlas to `atlas` after `up = atlas.update(…)`: writes only the
    /// sample ranges `up` reports and rewrites the index, or uploads everything anew when `up`
    /// is a full repack or the atlas outgrew the pages.
    pub fn update(&mut self, atlas: &Atlas, up: &AtlasUpdate) -> Result<(), GpuError> {
        if atlas.index().len() != self.layout.block_count() || atlas.layout() != self.interblock {
            return Err(CoreError::InvalidParameter("an atlas of another volume or layout".into()).into());
        }
        if up.full || !self.buffers.holds(atlas.data().len()) {
            return self.reupload(atlas);
        }
        for &(start, end) in &up.ranges {
            self.atlas_bytes += self.buffers.write_samples(&self.gpu, atlas.data(), start, end)?;
        }
        self.index_bytes += self.buffers.write_index(&self.gpu, atlas)?;
        Ok(())
    }

    /// New pages for `atlas`, uploaded whole.
    fn reupload(&mut self, atlas: &Atlas) -> Result<(), GpuError> {
        let ranges = self.buffers.ranges.clone();
        let (buffers, bytes) = AtlasBuffers::create(&self.gpu, atlas, self.max_binding_bytes, ranges)?;
        self.buffers = buffers;
        self.atlas_bytes += bytes;
        self.index_bytes += atlas.index().len() as u64 * 8;
        self.blocks = blocks_group(&self.gpu, &self.pipes, &self.mr_uniforms, &self.buffers)?;
        Ok(())
    }

    /// Whether this caster draws what `lod` asks for: everything but the level overlay
    /// (`LodParams::overlay`, colour by level), which only the CPU's march implements; a
    /// caller renders an overlay frame on the CPU (`lumivol_cpu::multires::render`).
    pub fn supports(lod: &LodParams) -> Result<(), GpuError> {
        if lod.overlay {
            return Err(CoreError::InvalidParameter(
                "the GPU multiresolution caster does not colour blocks by level (the overlay): \
                 render the overlay on the CPU"
                    .into(),
            )
            .into());
        }
        Ok(())
    }

    /// Bytes of atlas samples uploaded so far (the first upload included).
    pub fn atlas_bytes_uploaded(&self) -> u64 {
        self.atlas_bytes
    }

    /// Bytes of block index uploaded so far.
    pub fn index_bytes_uploaded(&self) -> u64 {
        self.index_bytes
    }

    /// How the atlas is laid out in device buffers now.
    pub fn plan(&self) -> AtlasPlan {
        self.buffers.plan
    }

    /// Caps the rows cast by one dispatch (`None`: as many as the device's buffers hold).
    pub fn set_band_rows_limit(&mut self, rows: Option<usize>) {
        self.band_rows_limit = rows.map(|r| r.max(1));
    }

    /// Uploads a regular illumination volume over the data's box for the LAO, vicinity, DAO
    /// and GLP shadings (or frees it), as `GpuRenderer::set_illumination_gpu` does.
    pub fn set_illumination(&mut self, illum: Option<&IllumVolume>) -> Result<(), GpuError> {
        let values = context::illum_values(illum, &self.gpu.limits)?;
        let buffer = self.gpu.scoped("GpuMultires::illum upload", || {
            let b = self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("GpuMultires::illum"),
                size: std::mem::size_of_val(values) as u64,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.gpu.queue.write_buffer(&b, 0, bytemuck::cast_slice(values));
            b
        })?;
        let group = [&self.frame_uniforms, &self.lut_buffer, &self.buffers.ranges, &buffer];
        self.scene = scene_group(&self.gpu, &self.pipes, group)?;
        self.illum_buffer = buffer;
        self.illum = illum.map(|i| (i.dims, i.channels));
        Ok(())
    }

    /// Renders a frame with τ `lut` (made for this volume), adaptive sampling on or off, as
    /// `lumivol_cpu::multires::render` does.
    pub fn render(
        &mut self,
        lut: &TfLut,
        camera: &Camera,
        p: &RenderParams,
        adaptive: bool,
        progress: &dyn Progress,
    ) -> Result<Image, GpuError> {
        p.validate()?;
        let shading = crate::shading_code(p.shading)?;
        p.check_illumination(self.illum.map(|(_, c)| c))?;
        self.gpu.check()?;
        // Step 1: τ as set and per level corrected for the level's step (MarchCtx::new).
        let step_bits = (p.step as f32).to_bits();
        if self.uploaded_lut.as_ref().is_none_or(|(rgba, s)| *s != step_bits || *rgba != lut.rgba) {
            let mut tables = lut.rgba.clone();
            for l in 0..MAX_LEVELS {
                tables.extend(lut.for_step(p.step as f32 * (1u32 << l) as f32));
            }
            self.gpu.scoped("GpuMultires::lut upload", || {
                self.gpu.queue.write_buffer(&self.lut_buffer, 0, bytemuck::cast_slice(&tables));
            })?;
            self.uploaded_lut = Some((lut.rgba.clone(), step_bits));
        }
        let m = self.uniforms(adaptive);
        self.gpu.scoped("GpuMultires::multires uniforms upload", || {
            self.gpu.queue.write_buffer(&self.mr_uniforms, 0, bytemuck::bytes_of(&m));
        })?;
        let rs = self.volume.rescale;
        let raw_iso = ((p.iso - rs.intercept) / rs.slope) as f32;
        let ic = lut.rgba[lut.index(raw_iso)];
        let u = uniforms::FrameUniforms {
            illum_scale: uniforms::illum_scale(self.illum, self.volume.dims),
            illum_dims: uniforms::illum_dims(self.illum),
            ..uniforms::view_uniforms(
                &self.volume,
                camera,
                p,
                raw_iso,
                [ic[0], ic[1], ic[2], 1.0],
                lut.raw_min,
                lut.scale,
            )
        };
        // Step 2: cast the rays, band by band.
        let mode = match p.mode {
            Mode::Dvr => raycast::MODE_DVR,
            Mode::Iso => raycast::MODE_ISO,
            Mode::Mip => raycast::MODE_MIP,
            Mode::MinIp | Mode::Average => {
                return Err(lumivol_core::CoreError::InvalidParameter(format!(
                    "--mode {}: a multiresolution volume keeps no samples of empty space, which this projection reads",
                    p.mode
                ))
                .into())
            }
        };
        let pipeline = self.pipes.pipeline(&self.gpu, mode, shading)?;
        let bands = Bands {
            gpu: &self.gpu,
            output_layout: &self.pipes.output_layout,
            uniforms: &self.frame_uniforms,
            band_rows_limit: self.band_rows_limit,
        };
        let (image, _) = bands.cast(&mut self.output, &pipeline, [&self.scene, &self.blocks], u, progress)?;
        Ok(image)
    }

    fn uniforms(&self, adaptive: bool) -> MultiresUniforms {
        let (d, g) = (self.layout.dims, self.layout.grid);
        MultiresUniforms {
            dims: [d[0] as u32, d[1] as u32, d[2] as u32, self.layout.block as u32],
            grid: [g[0] as u32, g[1] as u32, g[2] as u32, self.layout.levels as u32],
            interblock: match self.interblock {
                Interblock::Blend => INTERBLOCK_BLEND,
                Interblock::Padded | Interblock::Baked => INTERBLOCK_PADDED,
            },
            adaptive: adaptive as u32,
            page_shift: self.buffers.plan.page_shift(),
            _pad: 0,
        }
    }
}
