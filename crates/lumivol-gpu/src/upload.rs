//! The volume on the GPU: which texture format holds each voxel type, the checks against the
//! device's limits, and the upload (in slabs of z-slices, so a conversion never copies the
//! whole volume at once).
//!
//! | voxel | format | back to raw in the shader | exact? |
//! |---|---|---|---|
//! | u8 | `R8Unorm` | round(texel·255) | yes |
//! | i8 | `R8Snorm` (`R32Float` if −128 occurs, which snorm clamps to −127) | round(texel·127) | yes |
//! | u16 | `R16Unorm` with `TEXTURE_FORMAT_16BIT_NORM`, else `R32Float` | round(texel·65535) | yes |
//! | i16 | `R16Snorm` with the feature and no −32768, else `R32Float` | round(texel·32767) | yes |
//! | u32, i32, f32, f64 | `R32Float` | texel | as the CPU's `to_f32` |
//!
//! u32/i32 beyond 2²⁴ and f64 lose precision in f32, exactly as the CPU reference's sampler,
//! which reads every type through `Voxel::to_f32`: both backends see the same rounded values.

use crate::error::GpuError;
use lumivol_core::{with_voxels, ScalarType, Volume, Voxel};

/// How a volume's voxels are stored in its texture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TexturePlan {
    /// The texture format.
    pub format: wgpu::TextureFormat,
    /// Texel value × `raw_scale` = raw value.
    pub raw_scale: f32,
    /// The texel is a normalised integer: round after scaling.
    pub raw_round: bool,
}

impl TexturePlan {
    /// Chooses the format for voxels of `ty` whose smallest raw value is `raw_min`, given the
    /// device's `features`.
    pub fn choose(ty: ScalarType, raw_min: f64, features: wgpu::Features) -> TexturePlan {
        use wgpu::TextureFormat as F;
        let norm16 = features.contains(wgpu::Features::TEXTURE_FORMAT_16BIT_NORM);
        let norm = |format, scale| TexturePlan { format, raw_scale: scale, raw_round: true };
        let float = TexturePlan { format: F::R32Float, raw_scale: 1.0, raw_round: false };
        match ty {
            ScalarType::U8 => norm(F::R8Unorm, 255.0),
            ScalarType::I8 if raw_min > -128.0 => norm(F::R8Snorm, 127.0),
            ScalarType::U16 if norm16 => norm(F::R16Unorm, 65535.0),
            ScalarType::I16 if norm16 && raw_min > -32768.0 => norm(F::R16Snorm, 32767.0),
            _ => float,
        }
    }

    /// Bytes per texel.
    pub fn texel_bytes(&self) -> usize {
        match self.format {
            wgpu::TextureFormat::R8Unorm | wgpu::TextureFormat::R8Snorm => 1,
            wgpu::TextureFormat::R16Unorm | wgpu::TextureFormat::R16Snorm => 2,
            _ => 4,
        }
    }
}

/// The device limits a volume is checked against (from `wgpu::Limits`, or made up in tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VolumeLimits {
    /// `max_texture_dimension_3d`.
    pub max_texture_dimension_3d: u32,
    /// The most bytes one storage buffer binding may hold (per-brick tables must fit).
    pub max_storage_buffer_binding_size: u64,
    /// The most bytes the volume texture may take; `None` = only the device can tell (its
    /// out-of-memory error, caught on creation, becomes [`GpuError::VolumeTooLarge`] too).
    pub max_texture_bytes: Option<u64>,
}

impl VolumeLimits {
    /// The limits of a device.
    pub fn from_device(l: &wgpu::Limits) -> VolumeLimits {
        VolumeLimits {
            max_texture_dimension_3d: l.max_texture_dimension_3d,
            max_storage_buffer_binding_size: l.max_storage_buffer_binding_size,
            max_texture_bytes: None,
        }
    }
}

/// Checks that a volume of `dims` stored as `texel_bytes` per voxel fits `limits`: every
/// dimension at most the largest 3D texture dimension, the texture within the byte limit, and
/// the per-brick value ranges (two f32 per coarse brick) within one storage buffer binding.
pub fn check_volume_fits(
    dims: [usize; 3],
    texel_bytes: usize,
    limits: &VolumeLimits,
) -> Result<(), GpuError> {
    let max = limits.max_texture_dimension_3d;
    let too_large = |reason: String| GpuError::VolumeTooLarge { dims, max, reason };
    if let Some(a) = (0..3).find(|&a| dims[a] > max as usize) {
        return Err(too_large(format!(
            "dimension {} along {} exceeds the device's limit",
            dims[a],
            ["x", "y", "z"][a]
        )));
    }
    let bytes = dims.iter().map(|&d| d as u64).product::<u64>() * texel_bytes as u64;
    if let Some(cap) = limits.max_texture_bytes {
        if bytes > cap {
            return Err(too_large(format!("its texture takes {bytes} bytes, the device allows {cap}")));
        }
    }
    let bricks: u64 =
        dims.iter().map(|&d| (d.max(2) as u64 - 1).div_ceil(lumivol_core::grid::BRICK as u64)).product();
    if bricks * 8 > limits.max_storage_buffer_binding_size {
        return Err(too_large(format!(
            "its {bricks} bricks need {} bytes of value ranges, one buffer binding holds {}",
            bricks * 8,
            limits.max_storage_buffer_binding_size
        )));
    }
    Ok(())
}

/// The texel bytes of `v` in the format of `plan` (little-endian).
fn texels<T: Voxel + bytemuck::Pod>(v: &[T], plan: &TexturePlan) -> Vec<u8> {
    if plan.format == wgpu::TextureFormat::R32Float {
        v.iter().flat_map(|x| x.to_f32().to_le_bytes()).collect()
    } else {
        // Normalised formats hold the integer's own bits (little-endian, like the GPU).
        bytemuck::cast_slice(v).to_vec()
    }
}

/// Most bytes converted and written in one `write_texture` call.
const SLAB_BYTES: usize = 64 << 20;

/// Creates the volume texture and uploads the voxels, slab by slab (counted in the device's
/// [`crate::GpuContext::volume_uploads`]).
pub(crate) fn upload_volume(
    gpu: &crate::device::Gpu,
    vol: &Volume,
    plan: &TexturePlan,
) -> Result<wgpu::Texture, GpuError> {
    let d = vol.dims();
    let size = wgpu::Extent3d { width: d[0] as u32, height: d[1] as u32, depth_or_array_layers: d[2] as u32 };
    let texture = gpu
        .scoped("GpuVolume::texture", || {
            gpu.device.create_texture(&wgpu::TextureDescriptor {
                label: Some("GpuVolume::texture"),
                size,
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D3,
                format: plan.format,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            })
        })
        .map_err(|e| match e {
            GpuError::OutOfMemory { message, .. } => GpuError::VolumeTooLarge {
                dims: d,
                max: gpu.limits.max_texture_dimension_3d,
                reason: format!("the device has no memory for its texture ({message})"),
            },
            e => e,
        })?;
    gpu.count_volume_upload();
    let slice = d[0] * d[1];
    let slices_per_slab = (SLAB_BYTES / (slice * plan.texel_bytes())).clamp(1, d[2]);
    for z0 in (0..d[2]).step_by(slices_per_slab) {
        let z1 = (z0 + slices_per_slab).min(d[2]);
        let bytes = with_voxels!(vol.data(), v => texels(&v[z0 * slice..z1 * slice], plan));
        gpu.scoped("GpuVolume::texture upload", || {
            gpu.queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d { x: 0, y: 0, z: z0 as u32 },
                    aspect: wgpu::TextureAspect::All,
                },
                &bytes,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some((d[0] * plan.texel_bytes()) as u32),
                    rows_per_image: Some(d[1] as u32),
                },
                wgpu::Extent3d { depth_or_array_layers: (z1 - z0) as u32, ..size },
            );
        })?;
    }
    Ok(texture)
}
