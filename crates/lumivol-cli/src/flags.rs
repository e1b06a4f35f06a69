//! The flags resolved into the library's configuration (the second layer of argument
//! parsing; no I/O): the techniques' parameters, the session's options, the view.

use crate::args::{DaoArgs, GlpArgs, LaoArgs, LodArgs, RenderArgs, ShadingFlag, VicinityArgs};
use crate::input::triplet;
use anyhow::{bail, Context, Result};
use glam::DVec3;
use lumivol_core::camera::{Camera, Orbit};
use lumivol_core::illum::dao::DaoParams;
use lumivol_core::illum::glp::{GlpLight, GlpParams, GlpScattering, LightSource};
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::vicinity::VicinityParams;
use lumivol_core::multires::{LodBudget, LodParams};
use lumivol_core::render::{Gradient, Light, Mode, RenderParams, Shading};
use lumivol_core::Volume;
use lumivol_engine::{DaoCache, IllumParams, PassBackends, SessionOptions, View};
use std::path::Path;

/// The LAO parameters of the `--lao-*` flags (checked by the engine).
pub fn lao(a: &LaoArgs) -> LaoParams {
    LaoParams {
        directions: a.lao_directions,
        radius: a.lao_radius,
        samples: a.lao_samples,
        offset: a.lao_offset,
        bias: a.lao_bias,
        resolution: a.lao_resolution,
        emission: !a.no_emission,
    }
}

/// The vicinity parameters of the `--vicinity-*` flags.
pub fn vicinity(a: &VicinityArgs) -> VicinityParams {
    VicinityParams { directions: a.vicinity_directions, radius: a.vicinity_radius }
}

/// The DAO parameters of the `--dao-*` flags.
pub fn dao(a: &DaoArgs) -> DaoParams {
    DaoParams {
        radius: a.dao_radius,
        bits: a.dao_bits,
        packed_bins: a.dao_bins,
        code_words: a.dao_words,
        falloff: a.dao_falloff,
        bleeding: a.dao_bleeding,
        ..DaoParams::default()
    }
}

/// Where DAO's preprocessing is cached: `--no-dao-cache`, `--dao-cache FILE`, else the user's
/// cache folder.
pub fn dao_cache(a: &DaoArgs) -> DaoCache {
    match (&a.dao_cache, a.no_dao_cache) {
        (_, true) => DaoCache::Off,
        (Some(f), false) => DaoCache::File(f.clone()),
        (None, false) => DaoCache::Default,
    }
}

/// Parses one `--glp-light`: `dir:X,Y,Z` or `point:X,Y,Z`, then `:R,G,B` and `:I`.
pub fn light(s: &str) -> Result<GlpLight> {
    let what = format!("--glp-light {s:?}");
    let mut parts = s.split(':');
    let kind = parts.next().unwrap_or_default();
    let xyz = triplet::<f64>(
        parts.next().with_context(|| format!("{what}: expected dir:X,Y,Z or point:X,Y,Z"))?,
        &what,
    )?;
    let source = match kind {
        "dir" | "directional" => LightSource::Directional { toward: xyz },
        "point" => LightSource::Point { position: xyz },
        k => bail!("{what}: unknown kind {k:?} (dir or point)"),
    };
    let color = match parts.next() {
        Some(c) => triplet::<f64>(c, &what)?,
        None => [1.0; 3],
    };
    let intensity = match parts.next() {
        Some(i) => {
            i.trim().parse::<f64>().with_context(|| format!("{what}: intensity {i:?} is not a number"))?
        }
        None => 1.0,
    };
    if parts.next().is_some() {
        bail!("{what}: expected at most kind:X,Y,Z:R,G,B:I");
    }
    Ok(GlpLight { source, color, intensity })
}

/// The GLP parameters of the `--glp-*` flags for `vol`: without `--glp-scatter-samples`, the
/// scattering takes one sample per light voxel ([`GlpScattering::samples_per_light_voxel`]).
pub fn glp(a: &GlpArgs, vol: &Volume) -> Result<GlpParams> {
    let lights = if a.glp_lights.is_empty() {
        GlpParams::default().lights
    } else {
        a.glp_lights.iter().map(|s| light(s)).collect::<Result<_>>()?
    };
    let scattering = (a.glp_scatter_radius > 0.0).then_some(GlpScattering {
        radius: a.glp_scatter_radius,
        bias: a.glp_scatter_bias,
        directions: a.glp_scatter_directions,
        samples: a.glp_scatter_samples.unwrap_or(1),
        ..GlpScattering::default()
    });
    let mut p = GlpParams {
        lights,
        segment_length: a.glp_segment,
        samples: a.glp_samples,
        resolution: a.glp_resolution,
        light_dims: a.glp_size.as_deref().map(|s| triplet::<usize>(s, "--glp-size")).transpose()?,
        scattering,
    };
    if a.glp_scatter_samples.is_none() && p.scattering.is_some() {
        p.validate().context("GLP")?;
        let h = p.light_voxel_length(vol.dims(), vol.geometry.spacing.to_array()).context("GLP")?;
        if let Some(s) = p.scattering.as_mut() {
            s.samples = s.samples_per_light_voxel(h);
        }
    }
    Ok(p)
}

/// Every technique's parameters from a render's flags.
pub fn illum(a: &RenderArgs, vol: &Volume) -> Result<IllumParams> {
    Ok(IllumParams {
        lao: lao(&a.lao),
        glp: glp(&a.glp, vol)?,
        glp_no_ambient: a.glp.glp_no_ambient,
        dao: dao(&a.dao),
        vicinity: vicinity(&a.vicinity),
        clip: crate::clip::clip(a)?,
    })
}

/// The session's options of a render's flags.
pub fn session(a: &RenderArgs) -> SessionOptions {
    SessionOptions {
        backend: a.backend,
        passes: PassBackends { lao: a.lao.lao_backend, glp: a.glp.glp_backend },
        dao_cache: dao_cache(&a.dao),
    }
}

/// Parses `WxH`.
pub fn size(s: &str) -> Result<(usize, usize)> {
    let (w, h) =
        s.split_once(['x', 'X']).with_context(|| format!("--size {s:?}: expected WxH, e.g. 512x512"))?;
    Ok((w.trim().parse().context("--size width")?, h.trim().parse().context("--size height")?))
}

/// Refuses flags that the chosen mode or shading would silently ignore, with the reason.
pub fn check_applies(a: &RenderArgs) -> Result<()> {
    let shading = match a.shading {
        ShadingFlag::Model(s) => s,
        ShadingFlag::Reference => {
            if a.mode != Mode::Dvr {
                bail!("--shading reference renders DVR only: drop --mode {}", a.mode);
            }
            if a.backend == lumivol_engine::BackendRequest::Gpu {
                bail!("--shading reference runs on the CPU only: drop --backend gpu");
            }
            if a.repeat != 1 {
                bail!("--shading reference renders once (use --passes to refine): drop --repeat");
            }
            if a.beside.is_some() {
                bail!("--beside does not go with --shading reference");
            }
            if !a.clip.is_empty() || a.crop.is_some() {
                bail!("--shading reference does not clip: drop --clip / --crop");
            }
            if a.lod.lod_budget.is_some() || a.lod.lod_ratio.is_some() {
                bail!(
                    "--shading reference renders the full-resolution volume: drop --lod-budget / --lod-ratio"
                );
            }
            return Ok(());
        }
    };
    let lod = a.lod.lod_budget.is_some() || a.lod.lod_ratio.is_some();
    if lod && (!a.clip.is_empty() || a.crop.is_some()) {
        bail!("--clip and --crop apply to full-resolution frames: drop --lod-budget / --lod-ratio");
    }
    if lod && a.gradient == Some(Gradient::Precomputed) {
        bail!("--gradient precomputed is for full-resolution frames: a multiresolution frame shades from central differences of its blocks");
    }
    if a.mode.is_projection() && shading.needs_illumination() {
        bail!(
            "--shading {shading} samples an illumination volume, which --mode {} does not use: use --shading none (or phong) with a projection",
            a.mode
        );
    }
    if let Some(b) = a.beside {
        if b.needs_illumination() {
            bail!("--beside {b}: only the local shadings none and phong can be put beside");
        }
    }
    Ok(())
}

/// The level of detail the flags ask for: `None` (full resolution) without --lod-budget or
/// --lod-ratio, which the other --lod flags need.
pub fn lod(a: &LodArgs) -> Result<Option<LodParams>> {
    let budget = match (&a.lod_budget, a.lod_ratio) {
        (Some(s), _) => LodBudget::parse_bytes(s)?,
        (None, Some(r)) => LodBudget::ratio(r)?,
        (None, None) => {
            if a.lod_block.is_some()
                || a.interblock.is_some()
                || a.lod_fixed_step
                || a.lod_overlay
                || a.lod_illum.is_some()
            {
                bail!("--lod-block, --interblock, --lod-fixed-step, --lod-overlay and --lod-illum shape a multiresolution frame: add --lod-budget SIZE or --lod-ratio R");
            }
            return Ok(None);
        }
    };
    let d = LodParams::with_budget(budget);
    Ok(Some(LodParams {
        block: a.lod_block.unwrap_or(d.block),
        interblock: a.interblock.unwrap_or(d.interblock),
        adaptive: !a.lod_fixed_step,
        overlay: a.lod_overlay,
        illumination: a.lod_illum.unwrap_or(d.illumination),
        ..d
    }))
}

/// The camera of a render's flags for `vol` and an image of `width`×`height`.
pub fn camera(a: &RenderArgs, vol: &Volume, width: usize, height: usize) -> Result<Camera> {
    if !(a.fov > 0.0 && a.fov < 180.0) {
        bail!("--fov {} must be between 0 and 180 degrees", a.fov);
    }
    if !a.roll.is_finite() {
        bail!("--roll {} must be a finite angle in degrees", a.roll);
    }
    Ok(camera_with_orbit(a, &orbit(a), vol, width, height))
}

/// The orbit the camera flags give.
pub fn orbit(a: &RenderArgs) -> Orbit {
    Orbit {
        azimuth: a.azimuth,
        elevation: a.elevation,
        distance: a.distance,
        fov_y_deg: a.fov,
        orthographic: a.ortho,
    }
}

/// [`camera`] with another orbit (an animation's frame): `--roll` applied the same way.
pub fn camera_with_orbit(a: &RenderArgs, orbit: &Orbit, vol: &Volume, width: usize, height: usize) -> Camera {
    let (lo, hi) = vol.world_bounds();
    let mut camera =
        Camera::orbit(orbit, vol.world_center(), (hi - lo).length() * 0.5, width as f64 / height as f64);
    if a.roll != 0.0 {
        // The up vector turned about the forward axis f (into the screen), right-handed: the
        // camera turns clockwise as the viewer sees it, so the picture turns counter-clockwise.
        let (_, up, f) = camera.basis();
        camera.up = glam::DQuat::from_axis_angle(f, a.roll.to_radians()) * up;
    }
    camera
}

/// The view a render's flags describe for `vol` under τ `tf`.
pub fn view(a: &RenderArgs, vol: &Volume, tf: lumivol_core::TransferFunction) -> Result<View> {
    let (width, height) = size(&a.size)?;
    let light = match a.light.as_str() {
        "headlight" => Light::Headlight,
        s => Light::Directional { direction: DVec3::from_array(triplet::<f64>(s, "--light")?) },
    };
    let bg = triplet::<f32>(&a.background, "--background")?;
    let resolved = tf.resolved(vol.value_range());
    let iso = a.iso.unwrap_or_else(|| resolved.opacity.iter().find(|p| p[1] > 0.0).map_or(0.0, |p| p[0]));
    let shading = match a.shading {
        ShadingFlag::Model(s) => s,
        ShadingFlag::Reference => Shading::None,
    };
    let params = RenderParams {
        width,
        height,
        mode: a.mode,
        step: a.step,
        iso,
        shading,
        light,
        background: [bg[0], bg[1], bg[2], 1.0],
        empty_space_skipping: !a.no_skip,
        clip: crate::clip::clip(a)?,
        gradient: a.gradient.unwrap_or(if a.lod.lod_budget.is_some() || a.lod.lod_ratio.is_some() {
            Gradient::Central
        } else {
            Gradient::Precomputed
        }),
        ..RenderParams::default()
    };
    params.validate()?;
    Ok(View { camera: camera(a, vol, width, height)?, params, illum: illum(a, vol)?, tf, lod: lod(&a.lod)? })
}

/// The folder a scene file's relative paths are relative to.
pub fn scene_dir(path: &Path) -> &Path {
    path.parent().unwrap_or(Path::new(""))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::args::{Cli, Command, IllumPass};
    use clap::Parser;

    /// The flags' defaults are the library's defaults.
    #[test]
    fn flag_defaults_are_the_library_defaults() {
        let Command::Illum(i) = Cli::parse_from(["lumivol", "illum", "lao"]).command else {
            panic!("not illum")
        };
        let IllumPass::Lao(a) = i.pass else { panic!("not lao") };
        assert_eq!(lao(&a.lao), LaoParams::default());
        let Command::Illum(i) = Cli::parse_from(["lumivol", "illum", "vicinity"]).command else { panic!() };
        let IllumPass::Vicinity(v) = i.pass else { panic!("not vicinity") };
        assert_eq!(vicinity(&v.vicinity), VicinityParams::default());
        let Command::Illum(i) = Cli::parse_from(["lumivol", "illum", "dao"]).command else { panic!() };
        let IllumPass::Dao(d) = i.pass else { panic!("not dao") };
        assert_eq!(dao(&d.dao), DaoParams::default());
    }

    #[test]
    fn lights_parse_and_bad_ones_are_errors() {
        let l = light("dir:1,-1,1:1,0.5,0.25:2").unwrap();
        assert_eq!(l.source, LightSource::Directional { toward: [1.0, -1.0, 1.0] });
        assert_eq!((l.color, l.intensity), ([1.0, 0.5, 0.25], 2.0));
        assert_eq!(light("point:0,0,50").unwrap(), GlpLight::point([0.0, 0.0, 50.0]));
        for bad in
            ["", "dir", "spot:1,2,3", "dir:1,2", "dir:1,2,3:1,1", "dir:1,2,3:1,1,1:x", "dir:1,2,3:1,1,1:1:5"]
        {
            assert!(light(bad).is_err(), "{bad:?}");
        }
    }

    /// The GLP flags' defaults are the library's (scattering off); one scattering sample per
    /// light voxel unless --glp-scatter-samples says otherwise.
    #[test]
    fn glp_flag_defaults_are_the_library_defaults() {
        let parse = |args: &[&str]| {
            let Command::Illum(i) = Cli::parse_from(args).command else { panic!("not illum") };
            let IllumPass::Glp(g) = i.pass else { panic!("not glp") };
            g
        };
        let vol = lumivol_core::phantom::shepp_logan(17).unwrap();
        assert_eq!(glp(&parse(&["lumivol", "illum", "glp"]).glp, &vol).unwrap(), GlpParams::default());
        let g = parse(&["lumivol", "illum", "glp", "--glp-scatter-radius", "8", "--glp-size", "9,9,9"]);
        let p = glp(&g.glp, &vol).unwrap();
        assert_eq!(p.scattering.map(|s| s.radius), Some(8.0));
        assert_eq!(p.light_dims, Some([9, 9, 9]));
        // 17 voxels on 9 light voxels, h = 2, ⌈7/2⌉ = 4; an explicit --glp-scatter-samples wins.
        assert_eq!(p.scattering.map(|s| s.samples), Some(4));
        let g =
            parse(&["lumivol", "illum", "glp", "--glp-scatter-radius", "8", "--glp-scatter-samples", "16"]);
        assert_eq!(glp(&g.glp, &vol).unwrap().scattering.map(|s| s.samples), Some(16));
    }

    /// Flags the mode or shading would ignore are refused with the reason.
    #[test]
    fn flags_that_do_not_apply_are_refused() {
        let render = |args: &[&str]| {
            let mut v = vec!["lumivol", "render"];
            v.extend_from_slice(args);
            let Command::Render(r) = Cli::parse_from(v).command else { panic!("not render") };
            check_applies(&r).map_err(|e| e.to_string())
        };
        for (args, why) in [
            (&["--shading", "lao", "--mode", "mip"][..], "--mode mip does not use"),
            (&["--shading", "glp", "--mode", "mip"][..], "--mode mip does not use"),
            (&["--shading", "dao", "--mode", "mip"][..], "--mode mip does not use"),
            (&["--shading", "reference", "--mode", "iso"][..], "DVR only"),
            (&["--shading", "reference", "--backend", "gpu"][..], "CPU only"),
            (&["--shading", "reference", "--repeat", "3"][..], "drop --repeat"),
            (&["--shading", "glp", "--beside", "lao"][..], "only the local shadings"),
        ] {
            let e = render(args).unwrap_err();
            assert!(e.contains(why), "{args:?}: {e}");
        }
        for ok in [
            &["--shading", "none", "--mode", "mip"][..],
            &["--shading", "lao"][..],
            &["--shading", "reference"][..],
        ] {
            assert!(render(ok).is_ok(), "{ok:?}");
        }
        assert!(Cli::try_parse_from(["lumivol", "render", "--shading", "gouraud"]).is_err());
        assert!(Cli::try_parse_from(["lumivol", "render", "--mode", "xray"]).is_err());
    }
}
