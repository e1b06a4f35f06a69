//! "Global + ambient lighting" (Hernell et al. 2008, §6; the EG 2009 tutorial): the light
//! volume beside the LAO volume in one 4-channel volume for the ray caster.

use super::medium::trilinear_grid;
use glam::DVec3;
use lumivol_core::illum::IllumVolume;
use lumivol_core::{CoreError, Result};
use rayon::prelude::*;

/// The 4-channel volume the ray caster samples for "global + ambient" shading
/// `rgb = c_rgb ⊙ (k_a·I_a + k_d·L_rgb)`: channel 0 is the ambient light `I_a` (the LAO volume,
/// 1 everywhere when `ambient` is `None`), channels 1–3 the light `L_rgb` of
/// [`super::compute`]. On the light volume's grid; an LAO volume on another grid of the same
/// world box is resampled trilinearly (its positions clamped into its grid).
///
/// Errors: `light` without 3 channels or `ambient` without 1, values that do not match the
/// dimensions, or an `ambient` volume that does not cover the same world box (its corners more
/// than 1e-6 of the box's diagonal from the light volume's).
pub fn global_ambient(ambient: Option<&IllumVolume>, light: &IllumVolume) -> Result<IllumVolume> {
    check(light, 3, "light")?;
    let g = light.dims;
    let voxels = g.iter().product::<usize>();
    let mut data = vec![0f32; 4 * voxels];
    match ambient {
        None => {
            data.par_chunks_mut(4).zip(light.data.par_chunks(3)).for_each(|(o, l)| {
                o[0] = 1.0;
                o[1..].copy_from_slice(l);
            });
        }
        Some(a) => {
            check(a, 1, "ambient")?;
            let same = a.dims == g;
            if !same {
                same_box(a, light)?;
            }
            let to_ambient = |i: usize| -> DVec3 {
                let p = DVec3::new((i % g[0]) as f64, ((i / g[0]) % g[1]) as f64, (i / (g[0] * g[1])) as f64);
                a.geometry.world_to_index(light.geometry.index_to_world(p))
            };
            data.par_chunks_mut(4).zip(light.data.par_chunks(3)).enumerate().for_each(|(i, (o, l))| {
                o[0] = if same { a.data[i] } else { trilinear_grid::<1>(&a.data, a.dims, to_ambient(i))[0] };
                o[1..].copy_from_slice(l);
            });
        }
    }
    Ok(IllumVolume { dims: g, channels: 4, data, geometry: light.geometry })
}

fn check(v: &IllumVolume, channels: usize, what: &str) -> Result<()> {
    let n = v.dims.iter().product::<usize>();
    if v.channels != channels || v.data.len() != n * channels || v.dims.iter().any(|&d| d < 2) {
        return Err(CoreError::InvalidVolume(format!(
            "{what} volume: {}x{}x{} with {} channels and {} values, expected {channels} channel(s) per voxel and at least 2 voxels per axis",
            v.dims[0], v.dims[1], v.dims[2], v.channels, v.data.len()
        )));
    }
    Ok(())
}

/// The world corners of an illumination volume's box.
fn corners(v: &IllumVolume) -> (DVec3, DVec3) {
    let last = DVec3::new((v.dims[0] - 1) as f64, (v.dims[1] - 1) as f64, (v.dims[2] - 1) as f64);
    (v.geometry.index_to_world(DVec3::ZERO), v.geometry.index_to_world(last))
}

fn same_box(a: &IllumVolume, l: &IllumVolume) -> Result<()> {
    let (a0, a1) = corners(a);
    let (l0, l1) = corners(l);
    let tol = 1e-6 * (l1 - l0).length().max(1e-12);
    if (a0 - l0).length() > tol || (a1 - l1).length() > tol {
        return Err(CoreError::InvalidVolume(format!(
            "the ambient volume covers {a0:?}–{a1:?}, the light volume {l0:?}–{l1:?}: not the same world box"
        )));
    }
    Ok(())
}
