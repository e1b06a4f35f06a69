//! Dynamic ambient occlusion from the command line: the `--dao-*` flags as [`DaoParams`], the
//! preprocessing through its cache file, and `lumivol illum dao`, which writes the DAO volume
//! (and the cluster ids) as NRRD.

use crate::args::{DaoArgs, FalloffArg, IllumDaoArgs};
use crate::input;
use anyhow::{Context, Result};
use lumivol_core::illum::dao::{CacheKey, DaoParams, Falloff};
use lumivol_core::illum::{IllumVolume, Resolution};
use lumivol_core::tf::TfLut;
use lumivol_core::{Geometry, Volume, VoxelData};
use lumivol_cpu::illum::dao::DaoPrecomp;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// The library's parameters from the `--dao-*` flags, checked.
pub fn params(a: &DaoArgs) -> Result<DaoParams> {
    let p = DaoParams {
        radius: a.dao_radius,
        bits: a.dao_bits,
        packed_bins: a.dao_bins,
        code_words: a.dao_words,
        falloff: match a.dao_falloff {
            FalloffArg::Constant => Falloff::Constant,
            FalloffArg::Linear => Falloff::Linear,
            FalloffArg::InverseSquare => Falloff::InverseSquare,
        },
        bleeding: a.dao_bleeding,
        ..DaoParams::default()
    };
    p.validate().context("DAO")?;
    Ok(p)
}

/// The cache file for the cache key `key`: `--dao-cache`, else one in the user's cache folder
/// named by the data's checksum and the preprocessing parameters; `None` when there is no
/// home folder.
fn cache_path(file: Option<&Path>, key: &CacheKey) -> Option<PathBuf> {
    if let Some(f) = file {
        return Some(f.to_path_buf());
    }
    let dir = lumivol_cpu::illum::dao::default_cache_dir()?;
    Some(dir.join(lumivol_cpu::illum::dao::cache_file_name(key)))
}

/// The preprocessing of `vol`: from the cache file when its key matches, else computed (with a
/// progress bar) and written there. Returns it, whether it came from the file, and the file.
pub fn precompute(vol: &Arc<Volume>, a: &DaoArgs) -> Result<(DaoPrecomp, bool, Option<PathBuf>)> {
    precompute_params(vol, &params(a)?, a.dao_cache.as_deref(), a.no_dao_cache)
}

/// [`precompute`] with parameters `p`, the cache file `file` (else the default one) and
/// `no_cache` (neither read nor write a cache).
pub fn precompute_params(
    vol: &Arc<Volume>,
    p: &DaoParams,
    file: Option<&Path>,
    no_cache: bool,
) -> Result<(DaoPrecomp, bool, Option<PathBuf>)> {
    p.validate().context("DAO")?;
    let p = *p;
    let bar = crate::progress::Bar::new();
    // The key (a pass over every voxel) is computed once, for the file's name and its check.
    let key = if no_cache { None } else { Some(lumivol_cpu::illum::dao::cache_key(vol, &p)?) };
    match key.as_ref().and_then(|k| cache_path(file, k).map(|path| (k, path))) {
        Some((key, path)) => {
            let warn = |e: &lumivol_cpu::illum::dao::DaoCacheError| {
                eprintln!("warning: DAO cache: {e}; computing it again");
            };
            let (pre, cached) = DaoPrecomp::load_or_compute(&path, vol, &p, key, &bar, &warn)
                .with_context(|| format!("DAO cache {}", path.display()))?;
            Ok((pre, cached, Some(path)))
        }
        None => Ok((lumivol_cpu::illum::dao::precompute(vol, &p, &bar)?, false, None)),
    }
}

/// Runs `lumivol illum dao`.
pub fn run(a: &IllumDaoArgs) -> Result<()> {
    crate::illum::threads(&a.out)?;
    let p = params(&a.dao)?;
    let vol = Arc::new(input::load(&a.input)?);
    let tf = input::transfer_function(&a.tf, &a.input, &vol)?;
    let t0 = Instant::now();
    let (pre, cached, cache) = precompute(&vol, &a.dao)?;
    let pre_ms = t0.elapsed().as_secs_f64() * 1e3;
    let lut = TfLut::for_volume(&tf, &vol)?;
    let t = Instant::now();
    let v = if a.env { env_volume(&pre, &lut)? } else { pre.ambient_volume(&lut)? };
    let modulate_ms = t.elapsed().as_secs_f64() * 1e3;
    if let Some(ids) = &a.ids {
        let g: Geometry = v.geometry;
        let ids_vol = Volume::new(pre.dims(), VoxelData::U16(pre.ids().to_vec()), g)?;
        lumivol_io::nrrd::write(ids, &ids_vol, a.out.gzip)?;
    }
    let what = format!(
        "DAO {} of {} clusters, r = {}{}",
        if a.env { "[E_env, O_env]" } else { "I_rgb" },
        pre.clusters(),
        p.radius,
        if cached { ", preprocessing from the cache" } else { "" }
    );
    let extra = serde_json::json!({
        "cached": cached,
        "cache": cache.map(|c| c.display().to_string()),
        "clusters": pre.clusters(),
        "precompute_ms": pre_ms,
        "modulate_ms": modulate_ms,
    });
    crate::illum::write_report(&a.out, "dao.nrrd", &vol, &v, t0, &what, extra)
}

/// `[E_r, E_g, E_b, O_env]` per voxel: the per-cluster table expanded through the ids.
fn env_volume(pre: &DaoPrecomp, lut: &TfLut) -> Result<IllumVolume> {
    let table = pre.cluster_table(lut)?;
    let mut data = Vec::with_capacity(pre.ids().len() * 4);
    for &id in pre.ids() {
        data.extend_from_slice(table.get(id as usize).context("DAO: a cluster id outside the code book")?);
    }
    Ok(IllumVolume {
        dims: pre.dims(),
        channels: 4,
        data,
        geometry: Resolution::Full.geometry(pre.dims(), pre.geometry())?,
    })
}
