//! `lumivol illum lao|vicinity|glp|dao`: one illumination pass through the engine's session,
//! written as NRRD (f32, the data's world geometry; a vector axis first for several channels)
//! to inspect in other tools.

use crate::args::{
    IllumDaoArgs, IllumGlpArgs, IllumLaoArgs, IllumOutArgs, IllumPass, IllumVicinityArgs, InputArgs, TfArgs,
};
use crate::flags;
use crate::out::outln;
use anyhow::{Context, Result};
use lumivol_core::illum::IllumVolume;
use lumivol_core::render::{Mode, RenderParams, Shading};
use lumivol_core::{Geometry, Volume, VoxelData};
use lumivol_engine::{
    BackendRequest, DaoCache, IllumParams, PassBackends, PassKind, Session, SessionOptions, View,
};
use std::sync::Arc;
use std::time::Instant;

/// Runs `lumivol illum PASS`.
pub fn run(pass: &IllumPass) -> Result<()> {
    match pass {
        IllumPass::Lao(a) => run_lao(a),
        IllumPass::Vicinity(a) => run_vicinity(a),
        IllumPass::Glp(a) => run_glp(a),
        IllumPass::Dao(a) => run_dao(a),
    }
}

/// A session over the volume of `input` with the view of one pass: τ of `tf` (a data-only
/// pass takes none), `shading` naming the pass, `illum` its parameters.
struct One {
    session: Session,
    view: View,
    vol: Arc<Volume>,
}

impl One {
    fn open(
        input: &InputArgs,
        tf: Option<&TfArgs>,
        shading: Shading,
        mode: Mode,
        options: SessionOptions,
        illum: impl FnOnce(&Volume) -> Result<IllumParams>,
    ) -> Result<One> {
        let vol = Arc::new(crate::input::load(input)?);
        let tf = match tf {
            Some(t) => crate::input::transfer_function(t, input, &vol)?,
            // A data-only pass: any τ; the preset needs the value range, not a histogram.
            None => {
                let range = lumivol_core::Histogram { range: vol.value_range(), counts: vec![] };
                lumivol_core::presets::preset("grey-ramp", &range).context("grey-ramp")?
            }
        };
        let params = RenderParams { shading, mode, ..RenderParams::default() };
        let camera = lumivol_core::scene::ViewCamera::default().camera(&vol, 1.0);
        let view = View { tf, camera, params, illum: illum(&vol)?, lod: None };
        view.validate()?;
        let session =
            Session::with_volume(SessionOptions { backend: BackendRequest::Cpu, ..options }, vol.clone())?;
        Ok(One { session, view, vol })
    }

    fn pass(&mut self, kind: PassKind) -> Result<IllumVolume> {
        if self.view.lod.is_some() {
            let b = self.session.lod_pass(kind, &self.view, &crate::progress::Bar::new())?;
            if let Some(r) = self.session.lod_report() {
                eprintln!(
                    "{} (the pass on the blocks: {:.0} ms)",
                    r.line(self.view.lod.map_or(16, |l| l.block.voxels())),
                    b.ms
                );
            }
            return Ok(b.grid);
        }
        let (_, v) = self.session.pass(kind, &self.view, &crate::progress::Bar::new())?;
        for n in self.session.take_notes() {
            eprintln!("note: {n}");
        }
        Ok(v.host()?.as_ref().clone())
    }
}

fn options(lao: BackendRequest, glp: BackendRequest, dao_cache: DaoCache) -> SessionOptions {
    SessionOptions { backend: BackendRequest::Cpu, passes: PassBackends { lao, glp }, dao_cache }
}

/// `lumivol illum lao`.
fn run_lao(a: &IllumLaoArgs) -> Result<()> {
    threads(&a.out)?;
    let lao = flags::lao(&a.lao);
    let o = options(a.lao.lao_backend, BackendRequest::Auto, DaoCache::Off);
    let mut one = One::open(&a.input, Some(&a.tf), Shading::Lao, Mode::Dvr, o, |_| {
        Ok(IllumParams { lao, ..IllumParams::default() })
    })?;
    one.view.lod = flags::lod(&a.lod)?;
    let t = Instant::now();
    let v = one.pass(PassKind::Lao)?;
    let what = format!("LAO of {} directions", lao.directions);
    let extra = serde_json::json!({
        "directions": lao.directions,
        "radius": lao.radius,
        "samples": lao.samples,
        "resolution": lao.resolution.name(),
    });
    write_report(&a.out, "lao.nrrd", &one.vol, &v, t, &what, extra)
}

/// `lumivol illum vicinity`.
fn run_vicinity(a: &IllumVicinityArgs) -> Result<()> {
    threads(&a.out)?;
    let p = flags::vicinity(&a.vicinity);
    let o = options(BackendRequest::Cpu, BackendRequest::Cpu, DaoCache::Off);
    let mut one = One::open(&a.input, None, Shading::Vicinity, Mode::Iso, o, |_| {
        Ok(IllumParams { vicinity: p, ..IllumParams::default() })
    })?;
    let t = Instant::now();
    let v = one.pass(PassKind::Vicinity)?;
    let what = format!("vicinity of {} directions, radius {}", p.directions, p.radius);
    let extra = serde_json::json!({ "directions": p.directions, "radius": p.radius });
    write_report(&a.out, "vicinity.nrrd", &one.vol, &v, t, &what, extra)
}

/// `lumivol illum glp`.
fn run_glp(a: &IllumGlpArgs) -> Result<()> {
    threads(&a.out)?;
    let o = options(BackendRequest::Auto, a.glp.glp_backend, DaoCache::Off);
    let mut one = One::open(&a.input, Some(&a.tf), Shading::Glp, Mode::Dvr, o, |vol| {
        Ok(IllumParams { glp: flags::glp(&a.glp, vol)?, glp_no_ambient: true, ..IllumParams::default() })
    })?;
    one.view.lod = flags::lod(&a.lod)?;
    let t = Instant::now();
    let light = one.pass(PassKind::GlpLight)?;
    let p = &one.view.illum.glp;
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
    write_report(&a.out, "glp.nrrd", &one.vol, &light, t, &what, extra)
}

/// `lumivol illum dao`.
fn run_dao(a: &IllumDaoArgs) -> Result<()> {
    threads(&a.out)?;
    let p = flags::dao(&a.dao);
    let o = options(BackendRequest::Cpu, BackendRequest::Cpu, flags::dao_cache(&a.dao));
    let mut one = One::open(&a.input, Some(&a.tf), Shading::Dao, Mode::Dvr, o, |_| {
        Ok(IllumParams { dao: p, ..IllumParams::default() })
    })?;
    let t0 = Instant::now();
    let pre = one.session.dao_precompute(&one.view, &crate::progress::Bar::new())?;
    let pre_ms = t0.elapsed().as_secs_f64() * 1e3;
    let t = Instant::now();
    let v = if a.env {
        let lut = one.session.context()?.lut(&one.view.tf)?;
        lumivol_engine::passes::dao::env_volume(&pre.precomp, &lut)?
    } else {
        one.pass(PassKind::Dao)?
    };
    let modulate_ms = t.elapsed().as_secs_f64() * 1e3;
    if let Some(ids) = &a.ids {
        let g: Geometry = v.geometry;
        let ids_vol = Volume::new(pre.precomp.dims(), VoxelData::U16(pre.precomp.ids().to_vec().into()), g)?;
        lumivol_io::nrrd::write(ids, &ids_vol, a.out.gzip)?;
    }
    let what = format!(
        "DAO {} of {} clusters, r = {}{}",
        if a.env { "[E_env, O_env]" } else { "I_rgb" },
        pre.precomp.clusters(),
        p.radius,
        if pre.cached { ", preprocessing from the cache" } else { "" }
    );
    let extra = serde_json::json!({
        "cached": pre.cached,
        "cache": pre.file.map(|c| c.display().to_string()),
        "clusters": pre.precomp.clusters(),
        "precompute_ms": pre_ms,
        "modulate_ms": modulate_ms,
    });
    write_report(&a.out, "dao.nrrd", &one.vol, &v, t0, &what, extra)
}

/// Sets the worker threads of `--threads`.
fn threads(a: &IllumOutArgs) -> Result<()> {
    if let Some(n) = a.threads {
        rayon::ThreadPoolBuilder::new().num_threads(n).build_global().context("--threads")?;
    }
    Ok(())
}

/// Writes a pass's volume as NRRD (to `--out`, else `default_out`) and reports it: one line on
/// stderr, or with `--timings` a JSON line holding `extra`'s fields too.
fn write_report(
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
            "peak_rss_mib": lumivol_io::memory::peak_rss_mib(),
        });
        if let (Some(l), serde_json::Value::Object(e)) = (line.as_object_mut(), extra) {
            l.extend(e);
        }
        outln!("{line}");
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
