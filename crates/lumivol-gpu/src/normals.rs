//! The precomputed normals on the GPU ([`Gradient::Precomputed`]): the core's octahedral normal
//! codes ([`lumivol_core::normals::NormalVolume`], built on the CPU by the builder the CPU
//! renderer runs, so both backends shade from the same codes) in an `R16Uint` 3D texture, and
//! the frame's table of their lighting terms, computed on the GPU by `shade_table_new`
//! (`normals.wgsl`, a port of lumivol-cpu's `ShadeTable::new`) whenever the light, the view
//! direction or the material change. The ray loops interpolate a cell's 8 corner terms as the
//! CPU's `NormalVolume::terms_in_cell` does.
//!
//! Bind group 2 of the ray caster: a 1×1×1 dummy texture and table until a frame needs the
//! normals; the volume's codes are built and uploaded on the first such frame (2 bytes per
//! voxel, as on the CPU) and kept for every τ and camera.
//!
//! [`Gradient::Precomputed`]: lumivol_core::render::Gradient::Precomputed

use crate::device::Gpu;
use crate::error::GpuError;
use crate::raycast::{Raycaster, SHADE_TABLE_WORKGROUP};
use crate::uniforms::FrameUniforms;
use crate::GpuRenderer;
use lumivol_core::normals::{grad_to_world, NormalVolume, CODES};
use lumivol_core::{with_voxels, CoreError, Volume};

/// The normal texture and the shade table, and the bind group that holds them.
pub(crate) struct GpuNormals {
    /// Kept alive with the bind group.
    _texture: wgpu::Texture,
    _table: wgpu::Buffer,
    pub bind_group: wgpu::BindGroup,
    /// The volume's codes are uploaded (false: the dummy).
    built: bool,
    /// The light, view direction and material (f32 bits) the table holds the terms for.
    table_key: Option<[u32; 10]>,
}

impl GpuNormals {
    /// The dummy: a 1×1×1 texture and a one-entry table.
    pub fn dummy(gpu: &Gpu, rc: &Raycaster) -> Result<GpuNormals, GpuError> {
        let texture = normal_texture(gpu, [1, 1, 1])?;
        let table = table_buffer(gpu, 1)?;
        let bind_group = bind_group(gpu, rc, &texture, &table)?;
        Ok(GpuNormals { _texture: texture, _table: table, bind_group, built: false, table_key: None })
    }

    /// Builds the normal codes of `vol` and uploads them, with a table of every code.
    pub fn build(gpu: &Gpu, rc: &Raycaster, vol: &Volume) -> Result<GpuNormals, GpuError> {
        let normals = build_codes(vol)?;
        let texture = normal_texture(gpu, vol.dims())?;
        upload_codes(gpu, &texture, &normals)?;
        let table = table_buffer(gpu, CODES)?;
        let bind_group = bind_group(gpu, rc, &texture, &table)?;
        Ok(GpuNormals { _texture: texture, _table: table, bind_group, built: true, table_key: None })
    }

    /// Recomputes the table for the frame `u` (`shade_table_new`, one invocation per code)
    /// unless it holds that frame's light, view direction and material already. Writes `u` to
    /// `uniforms` first.
    fn update_table(
        &mut self,
        gpu: &Gpu,
        rc: &mut Raycaster,
        uniforms: &wgpu::Buffer,
        scene: &wgpu::BindGroup,
        u: &FrameUniforms,
    ) -> Result<(), GpuError> {
        let f = |v: [f32; 4]| v.map(f32::to_bits);
        let (l, e, m) = (f(u.to_light), f(u.forward_world), f(u.material));
        let key = [l[0], l[1], l[2], e[0], e[1], e[2], m[0], m[1], m[2], m[3]];
        if self.table_key == Some(key) {
            return Ok(());
        }
        let pipeline = rc.shade_table_pipeline(gpu)?;
        gpu.scoped("GpuNormals::shade_table", || {
            gpu.queue.write_buffer(uniforms, 0, bytemuck::bytes_of(u));
            let mut enc = gpu.device.create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("GpuNormals::shade_table_encoder"),
            });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("GpuNormals::shade_table_pass"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, scene, &[]);
                pass.set_bind_group(2, &self.bind_group, &[]);
                pass.dispatch_workgroups((CODES as u32).div_ceil(SHADE_TABLE_WORKGROUP), 1, 1);
            }
            gpu.queue.submit([enc.finish()]);
        })?;
        self.table_key = Some(key);
        Ok(())
    }
}

impl GpuRenderer {
    /// Step 1b of a frame shaded from precomputed normals: builds and uploads the volume's
    /// normal codes the first time, and brings the shade table up to the frame `u`.
    pub(crate) fn prepare_normals(&mut self, u: &FrameUniforms) -> Result<(), GpuError> {
        if !self.normals.built {
            self.normals = GpuNormals::build(&self.gpu, &self.rc, self.gv.volume())?;
        }
        self.normals.update_table(&self.gpu, &mut self.rc, &self.uniforms, &self.scene, u)
    }
}

/// The core's normal codes of `vol`, its z-slices split among the machine's cores (scoped
/// threads: the same codes as one thread, or as lumivol-cpu's rayon tasks, write).
fn build_codes(vol: &Volume) -> Result<NormalVolume, GpuError> {
    let dims = vol.dims();
    let g2w = grad_to_world(&vol.geometry);
    let slice = dims[0] * dims[1];
    let mut codes = vec![0u16; slice * dims[2]];
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, dims[2]);
    let per = dims[2].div_ceil(threads);
    let built = with_voxels!(vol.data(), v => {
        let data = v.as_slice();
        std::thread::scope(|s| {
            let workers: Vec<_> = codes
                .chunks_mut(per * slice)
                .enumerate()
                .map(|(i, out)| s.spawn(move || NormalVolume::build_slices(data, dims, g2w, i * per, out)))
                .collect();
            workers.into_iter().all(|w| w.join().unwrap_or(false))
        })
    });
    built
        .then(|| NormalVolume::from_codes(dims, codes))
        .flatten()
        .ok_or_else(|| CoreError::InvalidVolume(format!("no normals for a {dims:?} volume")).into())
}

fn normal_texture(gpu: &Gpu, d: [usize; 3]) -> Result<wgpu::Texture, GpuError> {
    gpu.scoped("GpuNormals::texture", || {
        gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("GpuNormals::texture"),
            size: wgpu::Extent3d {
                width: d[0] as u32,
                height: d[1] as u32,
                depth_or_array_layers: d[2] as u32,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D3,
            format: wgpu::TextureFormat::R16Uint,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        })
    })
}

/// Most bytes written in one `write_texture` call.
const SLAB_BYTES: usize = 64 << 20;

/// Writes the codes into `texture`, slab by slab of z-slices.
fn upload_codes(gpu: &Gpu, texture: &wgpu::Texture, n: &NormalVolume) -> Result<(), GpuError> {
    let d = n.dims();
    let slice = d[0] * d[1];
    let slices_per_slab = (SLAB_BYTES / (slice * 2)).clamp(1, d[2]);
    for z0 in (0..d[2]).step_by(slices_per_slab) {
        let z1 = (z0 + slices_per_slab).min(d[2]);
        let codes = n.codes().get(z0 * slice..z1 * slice).unwrap_or_default();
        gpu.scoped("GpuNormals::texture upload", || {
            gpu.queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d { x: 0, y: 0, z: z0 as u32 },
                    aspect: wgpu::TextureAspect::All,
                },
                bytemuck::cast_slice(codes),
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some((d[0] * 2) as u32),
                    rows_per_image: Some(d[1] as u32),
                },
                wgpu::Extent3d {
                    width: d[0] as u32,
                    height: d[1] as u32,
                    depth_or_array_layers: (z1 - z0) as u32,
                },
            );
        })?;
    }
    Ok(())
}

/// The shade table: `entries` pairs `(d, s)` of f32 (`array<vec2<f32>>` in normals.wgsl).
fn table_buffer(gpu: &Gpu, entries: usize) -> Result<wgpu::Buffer, GpuError> {
    gpu.scoped("GpuNormals::shade_table", || {
        gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("GpuNormals::shade_table"),
            size: (entries * 8) as u64,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        })
    })
}

/// Bind group 2 (normals.wgsl): the normal texture and the shade table.
fn bind_group(
    gpu: &Gpu,
    rc: &Raycaster,
    texture: &wgpu::Texture,
    table: &wgpu::Buffer,
) -> Result<wgpu::BindGroup, GpuError> {
    gpu.scoped("GpuNormals::bind_group", || {
        let view = texture.create_view(&wgpu::TextureViewDescriptor {
            label: Some("GpuNormals::texture_view"),
            ..Default::default()
        });
        gpu.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("GpuNormals::bind_group"),
            layout: &rc.normals_layout,
            entries: &[
                wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(&view) },
                wgpu::BindGroupEntry { binding: 1, resource: table.as_entire_binding() },
            ],
        })
    })
}
