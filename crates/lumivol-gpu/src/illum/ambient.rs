//! "Global + ambient lighting" on the device (Hernell et al. 2008, §6; the EG 2009 tutorial):
//! the light volume beside the LAO volume in one 4-channel volume for the ray caster, a port of
//! `lumivol_cpu::illum::glp::global_ambient` (`ambient.wgsl`; the same checks, the same
//! resampling), from and to volumes that stay on the device.
//!
//! ## Differences from the CPU
//! - On another grid the ambient position of a light voxel is `o + A·j`, the map composed in
//!   f64 on the CPU and evaluated in f32 (the CPU evaluates
//!   `world_to_index(index_to_world(j))` in f64 per voxel), so the interpolation fractions
//!   differ by float rounding. On the same grid the values are copied: bitwise the CPU's.

use super::resident::{self, AmbientUniforms, AMBIENT_NONE, AMBIENT_RESAMPLE, AMBIENT_SAME};
use crate::context::{same_device, GpuContext, GpuIllum};
use crate::error::GpuError;
use glam::DVec3;
use lumivol_core::CoreError;
use std::sync::Arc;

/// The 4-channel volume the ray caster samples for "global + ambient" shading
/// `rgb = c_rgb ⊙ (k_a·I_a + k_d·L_rgb)`, made on the device: channel 0 is the ambient light
/// `I_a` (the LAO volume, 1 everywhere when `ambient` is `None`), channels 1–3 the light
/// `L_rgb` of [`super::glp::GpuGlpPass::compute_on_gpu`]. On the light volume's grid; an LAO
/// volume on another grid of the same world box is resampled trilinearly (its positions
/// clamped into its grid). Nothing is read back.
///
/// Errors: `light` without 3 channels or `ambient` without 1, an `ambient` volume that does not
/// cover the same world box (its corners more than 1e-6 of the box's diagonal from the light
/// volume's), as on the CPU; volumes made on another context; a result beyond one storage
/// binding.
pub fn global_ambient_on_gpu(
    ctx: &GpuContext,
    ambient: Option<&GpuIllum>,
    light: &GpuIllum,
) -> Result<Arc<GpuIllum>, GpuError> {
    let gpu = &ctx.gpu;
    same_device(gpu, &light.gpu, "the light volume")?;
    check(light, 3, "light")?;
    let g = light.dims();
    let mut u = AmbientUniforms {
        to_ambient_x: [0.0; 4],
        to_ambient_y: [0.0; 4],
        to_ambient_z: [0.0; 4],
        to_ambient_o: [0.0; 4],
        dims_x: g[0] as u32,
        dims_y: g[1] as u32,
        dims_z: g[2] as u32,
        mode: AMBIENT_NONE,
        ambient_x: 2,
        ambient_y: 2,
        ambient_z: 2,
        _pad0: 0,
    };
    let dummy;
    let ambient_values = match ambient {
        None => {
            dummy = gpu.scoped("global_ambient_on_gpu::dummy", || {
                gpu.device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("global_ambient_on_gpu::dummy"),
                    size: 16,
                    usage: wgpu::BufferUsages::STORAGE,
                    mapped_at_creation: false,
                })
            })?;
            &dummy
        }
        Some(a) => {
            same_device(gpu, &a.gpu, "the ambient volume")?;
            check(a, 1, "ambient")?;
            let same = a.dims() == g;
            if same {
                u.mode = AMBIENT_SAME;
            } else {
                same_box(a, light)?;
                // to_ambient(j) = a.world_to_index(light.index_to_world(j)) = o + A·j.
                let (ag, lg) = (a.geometry(), light.geometry());
                let m = ag.index_to_world_linear().inverse() * lg.index_to_world_linear();
                let o = ag.world_to_index(lg.index_to_world(DVec3::ZERO));
                let v4 = |v: DVec3| [v.x as f32, v.y as f32, v.z as f32, 0.0];
                u.to_ambient_x = v4(m.x_axis);
                u.to_ambient_y = v4(m.y_axis);
                u.to_ambient_z = v4(m.z_axis);
                u.to_ambient_o = v4(o);
                u.mode = AMBIENT_RESAMPLE;
                [u.ambient_x, u.ambient_y, u.ambient_z] = a.dims().map(|d| d as u32);
            }
            &a.buffer
        }
    };
    let out = GpuIllum::alloc(gpu, g, 4, *light.geometry(), "GpuIllum::global_ambient")?;
    resident::dispatch(
        gpu,
        "ambient",
        g,
        bytemuck::bytes_of(&u),
        &[
            light.buffer.as_entire_binding(),
            ambient_values.as_entire_binding(),
            out.buffer.as_entire_binding(),
        ],
        |_| {},
    )?;
    Ok(Arc::new(out))
}

fn check(v: &GpuIllum, channels: usize, what: &str) -> Result<(), GpuError> {
    if v.channels() != channels || v.dims().iter().any(|&d| d < 2) {
        let d = v.dims();
        return Err(CoreError::InvalidVolume(format!(
            "{what} volume: {}x{}x{} with {} channels, expected {channels} channel(s) per voxel and at least 2 \
             voxels per axis",
            d[0],
            d[1],
            d[2],
            v.channels()
        ))
        .into());
    }
    Ok(())
}

/// The world corners of an illumination volume's box.
fn corners(v: &GpuIllum) -> (DVec3, DVec3) {
    let d = v.dims();
    let last = DVec3::new((d[0] - 1) as f64, (d[1] - 1) as f64, (d[2] - 1) as f64);
    (v.geometry().index_to_world(DVec3::ZERO), v.geometry().index_to_world(last))
}

fn same_box(a: &GpuIllum, l: &GpuIllum) -> Result<(), GpuError> {
    let (a0, a1) = corners(a);
    let (l0, l1) = corners(l);
    let tol = 1e-6 * (l1 - l0).length().max(1e-12);
    if (a0 - l0).length() > tol || (a1 - l1).length() > tol {
        return Err(CoreError::InvalidVolume(format!(
            "the ambient volume covers {a0:?}–{a1:?}, the light volume {l0:?}–{l1:?}: not the same world box"
        ))
        .into());
    }
    Ok(())
}
