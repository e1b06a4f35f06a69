//! Illumination passes from the command line: their parameters from the flags, the passes with
//! a progress bar, and `lumivol illum lao|vicinity`, which write the volume as NRRD.

use crate::args::{
    BackendArg, IllumLaoArgs, IllumOutArgs, IllumVicinityArgs, LaoArgs, ResolutionArg, VicinityArgs,
};
use crate::input;
use anyhow::{Context, Result};
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::illum::vicinity::VicinityParams;
use lumivol_core::illum::{IllumVolume, Resolution};
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use lumivol_core::{CoreError, TransferFunction, Volume};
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
/// directions, reporting to `progress`, on the backend `--lao-backend` names (the CPU's
/// sweep or the GPU pass: the same volume within the GPU tests' tolerance).
pub fn compute_lao(
    vol: &Arc<Volume>,
    tf: &TransferFunction,
    params: &LaoParams,
    backend: BackendArg,
    progress: &dyn Progress,
) -> Result<IllumVolume> {
    params.validate().context("LAO")?;
    let lut = TfLut::for_volume(tf, vol)?;
    on_backend(
        "LAO",
        backend,
        || lumivol_gpu::illum::lao::compute(vol.clone(), &lut, params, progress),
        || lumivol_cpu::illum::lao::compute(vol.clone(), &lut, params, progress),
    )
}

/// Runs an illumination pass on the backend a `--*-backend` flag names: `gpu` the GPU pass,
/// `cpu` the CPU pass, `auto` the GPU pass on a hardware GPU (a software one is slower than the
/// CPU), falling back to the CPU with a warning when the GPU pass fails (a volume beyond its
/// buffers, say) unless it was cancelled.
pub fn on_backend(
    name: &str,
    backend: BackendArg,
    gpu: impl FnOnce() -> std::result::Result<IllumVolume, lumivol_gpu::GpuError>,
    cpu: impl FnOnce() -> lumivol_core::Result<IllumVolume>,
) -> Result<IllumVolume> {
    let on_gpu = match backend {
        BackendArg::Cpu => false,
        BackendArg::Gpu => true,
        BackendArg::Auto => matches!(lumivol_gpu::probe(), Ok((_, false))),
    };
    if on_gpu {
        match gpu() {
            Ok(v) => return Ok(v),
            Err(e)
                if backend == BackendArg::Auto
                    && !matches!(e, lumivol_gpu::GpuError::Core(CoreError::Cancelled)) =>
            {
                eprintln!("warning: the GPU {name} pass failed ({e}); computing it on the CPU");
            }
            Err(e) => return Err(e).context(format!("GPU {name}")),
        }
    }
    Ok(cpu()?)
}

/// The library's vicinity parameters from the `--vicinity-*` flags (checked by the pass).
pub fn vicinity_params(a: &VicinityArgs) -> VicinityParams {
    VicinityParams { directions: a.vicinity_directions, radius: a.vicinity_radius }
}

/// Runs `lumivol illum lao`.
pub fn run_lao(a: &IllumLaoArgs) -> Result<()> {
    threads(&a.out)?;
    let params = lao_params(&a.lao);
    params.validate().context("LAO")?;
    let vol = Arc::new(input::load(&a.input)?);
    let tf = input::transfer_function(&a.tf, &a.input, &vol)?;
    let t = Instant::now();
    let lao = compute_lao(&vol, &tf, &params, a.lao.lao_backend, &crate::progress::Bar::new())?;
    let what = format!("LAO of {} directions", params.directions);
    let extra = serde_json::json!({
        "directions": params.directions,
        "radius": params.radius,
        "samples": params.samples,
        "resolution": params.resolution.name(),
    });
    write_report(&a.out, "lao.nrrd", &vol, &lao, t, &what, extra)
}

/// Runs `lumivol illum vicinity`.
pub fn run_vicinity(a: &IllumVicinityArgs) -> Result<()> {
    threads(&a.out)?;
    let params = vicinity_params(&a.vicinity);
    params.validate().context("vicinity")?;
    let vol = Arc::new(input::load(&a.input)?);
    let t = Instant::now();
    let v = lumivol_cpu::illum::vicinity::compute(&vol, &params, &crate::progress::Bar::new())?;
    let what = format!("vicinity of {} directions, radius {}", params.directions, params.radius);
    let extra = serde_json::json!({ "directions": params.directions, "radius": params.radius });
    write_report(&a.out, "vicinity.nrrd", &vol, &v, t, &what, extra)
}

/// Sets the worker threads of `--threads`.
pub(crate) fn threads(a: &IllumOutArgs) -> Result<()> {
    if let Some(n) = a.threads {
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("--threads")?;
    }
    Ok(())
}

/// Writes a pass's volume as NRRD (to `--out`, else `default_out`) and reports it: one line on
/// stderr, or with `--timings` a JSON line holding `extra`'s fields too.
pub fn write_report(
    a: &IllumOutArgs,
    default_out: &str,
    vol: &Volume,
    illum: &IllumVolume,
    started: Instant,
    what: &str,
    extra: serde_json::Value,
) -> Result<()> {
    let illum_ms = started.elapsed().as_secs_f64() * 1e3;
    let out = a.out.clone().unwrap_or_else(|| default_out.into());
    lumivol_io::nrrd::write_f32_channels(
        &out,
        illum.dims,
        illum.channels,
        &illum.data,
        &illum.geometry,
        a.gzip,
    )?;
    let (lo, hi) =
        illum.data.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
    let d = illum.dims;
    if a.timings {
        let mut line = serde_json::json!({
            "input": vol.name,
            "dims": vol.dims(),
            "illum_dims": d,
            "channels": illum.channels,
            "illum_ms": illum_ms,
            "min": lo,
            "max": hi,
            "peak_rss_mib": crate::render::peak_rss_mib(),
        });
        if let (Some(l), serde_json::Value::Object(e)) = (line.as_object_mut(), extra) {
            l.extend(e);
        }
        println!("{line}");
    } else {
        eprintln!(
            "wrote {} ({}x{}x{}x{} f32, {what}, values in {lo:.4}..{hi:.4}, {illum_ms:.0} ms)",
            out.display(),
            d[0],
            d[1],
            d[2],
            illum.channels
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
        let crate::args::IllumPass::Lao(a) = i.pass else { panic!("not lao") };
        assert_eq!(super::lao_params(&a.lao), lumivol_core::illum::lao::LaoParams::default());
        let cli = Cli::parse_from(["lumivol", "illum", "vicinity"]);
        let crate::args::Command::Illum(i) = cli.command else { panic!("not illum") };
        let crate::args::IllumPass::Vicinity(v) = i.pass else { panic!("not vicinity") };
        assert_eq!(super::vicinity_params(&v.vicinity), super::VicinityParams::default());
    }
}
