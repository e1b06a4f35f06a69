//! Global light propagation from the command line: the `--glp-*` flags as [`GlpParams`], the
//! pass with a progress bar, the "global + ambient" volume for `--shading glp`, and
//! `lumivol illum glp`, which writes the light volume as NRRD.

use crate::args::{BackendArg, GlpArgs, IllumGlpArgs, LaoArgs, ResolutionArg};
use crate::input::{self, triplet};
use anyhow::{bail, Context, Result};
use lumivol_core::grid::BrickGrid;
use lumivol_core::illum::glp::{GlpLight, GlpParams, GlpScattering, LightSource};
use lumivol_core::illum::{IllumVolume, Resolution};
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use lumivol_core::{TransferFunction, Volume};
use std::sync::Arc;
use std::time::Instant;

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

/// The library's parameters from the `--glp-*` flags (checked by [`GlpParams::validate`]) for
/// `vol`: without `--glp-scatter-samples`, the scattering takes one sample per light voxel
/// ([`GlpScattering::samples_per_light_voxel`]).
pub fn params(a: &GlpArgs, vol: &Volume) -> Result<GlpParams> {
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
        resolution: match a.glp_resolution {
            ResolutionArg::Full => Resolution::Full,
            ResolutionArg::Half => Resolution::Half,
            ResolutionArg::Quarter => Resolution::Quarter,
        },
        light_dims: a.glp_size.as_deref().map(|s| triplet::<usize>(s, "--glp-size")).transpose()?,
        scattering,
    };
    if a.glp_scatter_samples.is_none() && p.scattering.is_some() {
        let h = p.light_voxel_length(vol.dims(), vol.geometry.spacing.to_array()).context("GLP")?;
        if let Some(s) = p.scattering.as_mut() {
            s.samples = s.samples_per_light_voxel(h);
        }
    }
    p.validate().context("GLP")?;
    Ok(p)
}

/// The light volume of `vol` under `tf` (baked as the renderer bakes it), on the backend
/// `--glp-backend` names: the CPU pass or the GPU pass (the same volume within the GPU tests'
/// tolerance). `auto` takes a hardware GPU and falls back to the CPU, with a warning, when the
/// GPU pass fails (a light grid beyond its buffers, say). `grid`: the volume's brick grid when
/// the caller has one (the CPU renderer's), else the CPU pass builds it.
pub fn compute(
    vol: &Arc<Volume>,
    tf: &TransferFunction,
    p: &GlpParams,
    backend: BackendArg,
    grid: Option<&BrickGrid>,
    progress: &dyn Progress,
) -> Result<IllumVolume> {
    let lut = TfLut::for_volume(tf, vol)?;
    crate::illum::on_backend(
        "GLP",
        backend,
        || lumivol_gpu::illum::glp::compute(vol.clone(), &lut, p, progress),
        || match grid {
            Some(g) => lumivol_cpu::illum::glp::compute_with_grid(vol, g, &lut, p, progress),
            None => lumivol_cpu::illum::glp::compute(vol, &lut, p, progress),
        },
    )
}

/// The 4-channel "global + ambient" volume for `--shading glp`: the light volume beside the
/// LAO volume of the `--lao-*` flags (or a constant ambient with `--glp-no-ambient`). Returns
/// it with the milliseconds of the light pass and of the LAO pass. `grid` as for [`compute`].
pub fn global_ambient(
    vol: &Arc<Volume>,
    tf: &TransferFunction,
    glp: &GlpArgs,
    lao: &LaoArgs,
    grid: Option<&BrickGrid>,
) -> Result<(IllumVolume, f64, f64)> {
    let p = params(glp, vol)?;
    let t = Instant::now();
    let light = compute(vol, tf, &p, glp.glp_backend, grid, &crate::progress::Bar::new())?;
    let glp_ms = t.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let ambient = if glp.glp_no_ambient {
        None
    } else {
        Some(crate::illum::compute_lao(
            vol,
            tf,
            &crate::illum::lao_params(lao),
            lao.lao_backend,
            &crate::progress::Bar::new(),
        )?)
    };
    let lao_ms = t.elapsed().as_secs_f64() * 1e3;
    let v = lumivol_cpu::illum::glp::global_ambient(ambient.as_ref(), &light)?;
    Ok((v, glp_ms, lao_ms))
}

/// Runs `lumivol illum glp`.
pub fn run(a: &IllumGlpArgs) -> Result<()> {
    crate::illum::threads(&a.out)?;
    let vol = Arc::new(input::load(&a.input)?);
    let p = params(&a.glp, &vol)?;
    let tf = input::transfer_function(&a.tf, &a.input, &vol)?;
    let t = Instant::now();
    let light = compute(&vol, &tf, &p, a.glp.glp_backend, None, &crate::progress::Bar::new())?;
    let what = format!(
        "light of {} light(s), segments of {} voxels{}",
        p.lights.len(),
        p.segment_length,
        if p.scattering.is_some() { ", with scattering" } else { "" }
    );
    let extra = serde_json::json!({
        "lights": p.lights.len(),
        "segment_length": p.segment_length,
        "samples": p.samples,
        "scattering": p.scattering.is_some(),
    });
    crate::illum::write_report(&a.out, "glp.nrrd", &vol, &light, t, &what, extra)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::args::Cli;
    use clap::Parser;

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

    /// The flags' defaults are the library's defaults (scattering off).
    #[test]
    fn glp_flag_defaults_are_the_library_defaults() {
        let cli = Cli::parse_from(["lumivol", "illum", "glp"]);
        let crate::args::Command::Illum(i) = cli.command else { panic!("not illum") };
        let crate::args::IllumPass::Glp(g) = i.pass else { panic!("not glp") };
        let vol = lumivol_core::phantom::shepp_logan(17).unwrap();
        assert_eq!(params(&g.glp, &vol).unwrap(), GlpParams::default());
        let cli =
            Cli::parse_from(["lumivol", "illum", "glp", "--glp-scatter-radius", "8", "--glp-size", "9,9,9"]);
        let crate::args::Command::Illum(i) = cli.command else { panic!("not illum") };
        let crate::args::IllumPass::Glp(g) = i.pass else { panic!("not glp") };
        let p = params(&g.glp, &vol).unwrap();
        assert_eq!(p.scattering.map(|s| s.radius), Some(8.0));
        assert_eq!(p.light_dims, Some([9, 9, 9]));
        // One scattering sample per light voxel: 17 voxels on 9 light voxels, h = 2, ⌈7/2⌉ = 4;
        // an explicit --glp-scatter-samples wins.
        assert_eq!(p.scattering.map(|s| s.samples), Some(4));
        let cli = Cli::parse_from([
            "lumivol",
            "illum",
            "glp",
            "--glp-scatter-radius",
            "8",
            "--glp-scatter-samples",
            "16",
        ]);
        let crate::args::Command::Illum(i) = cli.command else { panic!("not illum") };
        let crate::args::IllumPass::Glp(g) = i.pass else { panic!("not glp") };
        assert_eq!(params(&g.glp, &vol).unwrap().scattering.map(|s| s.samples), Some(16));
    }
}
