//! Illumination passes from the command line: the LAO parameters from the flags, the pass with
//! a progress bar, and `lumivol illum lao`, which writes the LAO volume as NRRD.

use crate::args::{IllumLaoArgs, LaoArgs, ResolutionArg};
use crate::input;
use anyhow::{Context, Result};
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::{IllumVolume, Resolution};
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use lumivol_core::{TransferFunction, Volume};
use std::sync::Arc;
use std::time::Instant;

/// The library's LAO parameters from the `--lao-*` flags (checked by the pass).
pub fn lao_params(a: &LaoArgs) -> LaoParams {
    LaoParams {
        directions: a.lao_directions,
        radius: a.lao_radius,
        samples: a.lao_samples,
        offset: a.lao_offset,
        bias: a.lao_bias,
        resolution: match a.lao_resolution {
            ResolutionArg::Full => Resolution::Full,
            ResolutionArg::Half => Resolution::Half,
            ResolutionArg::Quarter => Resolution::Quarter,
        },
        emission: !a.no_emission,
    }
}

/// Computes the LAO volume of `vol` under `tf` (baked as the renderer bakes it), all K
/// directions, reporting to `progress`.
pub fn compute_lao(
    vol: &Arc<Volume>,
    tf: &TransferFunction,
    params: &LaoParams,
    progress: &dyn Progress,
) -> Result<IllumVolume> {
    params.validate().context("LAO")?;
    let lut = TfLut::for_volume(tf, vol)?;
    Ok(lumivol_cpu::illum::lao::compute(vol.clone(), &lut, params, progress)?)
}

/// Runs `lumivol illum lao`.
pub fn run_lao(a: &IllumLaoArgs) -> Result<()> {
    if let Some(n) = a.threads {
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("--threads")?;
    }
    let params = lao_params(&a.lao);
    params.validate().context("LAO")?;
    let vol = Arc::new(input::load(&a.input)?);
    let tf = input::transfer_function(&a.tf, &a.input, &vol)?;
    let t = Instant::now();
    let lao = compute_lao(&vol, &tf, &params, &crate::progress::Bar::new())?;
    let illum_ms = t.elapsed().as_secs_f64() * 1e3;
    lumivol_io::nrrd::write_f32_volume(&a.out, lao.dims, &lao.data, &lao.geometry, a.gzip)?;
    let (lo, hi) =
        lao.data.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
    let d = lao.dims;
    if a.timings {
        let line = serde_json::json!({
            "input": vol.name,
            "dims": vol.dims(),
            "lao_dims": d,
            "directions": params.directions,
            "radius": params.radius,
            "samples": params.samples,
            "resolution": params.resolution.name(),
            "illum_ms": illum_ms,
            "min": lo,
            "max": hi,
            "peak_rss_mib": crate::render::peak_rss_mib(),
        });
        println!("{line}");
    } else {
        eprintln!(
            "wrote {} ({}x{}x{} f32, LAO of {} directions, I in {lo:.4}..{hi:.4}, {illum_ms:.0} ms)",
            a.out.display(),
            d[0],
            d[1],
            d[2],
            params.directions
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use crate::args::Cli;
    use clap::Parser;

    /// The flags' defaults are the library's defaults.
    #[test]
    fn lao_flag_defaults_are_the_library_defaults() {
        let cli = Cli::parse_from(["lumivol", "illum", "lao"]);
        let crate::args::Command::Illum(i) = cli.command else { panic!("not illum") };
        let crate::args::IllumPass::Lao(a) = i.pass;
        assert_eq!(super::lao_params(&a.lao), lumivol_core::illum::lao::LaoParams::default());
    }
}
