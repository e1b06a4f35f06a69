//! Dynamic ambient occlusion with colour bleeding (Ropinski et al. 2008) in two passes: the
//! preprocessing (local histograms by FFT convolution, vector quantisation: data only, kept
//! in a cache file named by the data's checksum) and the per-τ modulation into the ambient
//! colour volume `I_rgb` (cheap: a table per cluster). A τ change reruns only the second.

use crate::backend::Device;
use crate::context::VolumeContext;
use crate::pass::{Illum, IllumPass, PassKind};
use crate::{EngineError, Result};
use lumivol_core::clip::Clip;
use lumivol_core::illum::dao::DaoParams;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use lumivol_core::Volume;
use lumivol_cpu::illum::dao::{self as cpu_dao, DaoCacheError, DaoPrecomp};
use std::path::PathBuf;
use std::sync::Arc;

/// Where the preprocessing is cached.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum DaoCache {
    /// The user's cache folder (`$XDG_CACHE_HOME/lumivol` or `~/.cache/lumivol`), a file named
    /// by the data's checksum and the parameters: shared by the CLI, the viewer and Python.
    #[default]
    Default,
    /// No cache file: always preprocess.
    Off,
    /// A file of this folder, named as in the default one.
    Dir(PathBuf),
    /// This file.
    File(PathBuf),
}

/// The preprocessing and how it was had.
#[derive(Debug, Clone)]
pub struct Precomputed {
    /// The local histograms' clusters.
    pub precomp: Arc<DaoPrecomp>,
    /// True if it was read from the cache file.
    pub cached: bool,
    /// The cache file, if any.
    pub file: Option<PathBuf>,
}

/// The preprocessing of `ctx`'s volume clipped by `clip` under `params` (β aside), through
/// `cache`: read when the file's key matches, else computed (reporting to `progress`) and
/// written. A cache that cannot be used or written is only a warning (given to `warn`): the
/// result is the same.
///
/// With a clip, the local histograms are those of the clipped volume
/// ([`Clip::clipped_volume`]: removed voxels hold the data's lowest value, transparent under
/// any τ that leaves it transparent); its voxels differ, so its cache file does too.
pub fn precompute(
    ctx: &VolumeContext,
    params: &DaoParams,
    clip: &Clip,
    cache: &DaoCache,
    progress: &dyn Progress,
    warn: &mut dyn FnMut(String),
) -> Result<Precomputed> {
    params.validate()?;
    let cut;
    let vol: &Volume = if clip.is_none() {
        ctx.volume()
    } else {
        cut = clip.clipped_volume(ctx.volume())?;
        &cut
    };
    let file = match cache {
        DaoCache::Off => None,
        DaoCache::File(f) => Some(f.clone()),
        DaoCache::Default => cpu_dao::default_cache_dir(),
        DaoCache::Dir(d) => Some(d.clone()),
    };
    let Some(place) = file else {
        let p = cpu_dao::precompute(vol, params, progress)?;
        return Ok(Precomputed { precomp: Arc::new(p), cached: false, file: None });
    };
    // The key (a pass over every voxel) is computed once, for the file's name and its check.
    let key = cpu_dao::cache_key(vol, params)?;
    let path = match cache {
        DaoCache::File(_) => place,
        _ => place.join(cpu_dao::cache_file_name(&key)),
    };
    let warnings = std::cell::RefCell::new(Vec::new());
    let note = |e: &DaoCacheError| warnings.borrow_mut().push(format!("DAO cache: {e}; computing it again"));
    let r = DaoPrecomp::load_or_compute(&path, vol, params, &key, progress, &note);
    for w in warnings.into_inner() {
        warn(w);
    }
    match r {
        Ok((p, cached)) => Ok(Precomputed { precomp: Arc::new(p), cached, file: Some(path) }),
        Err(DaoCacheError::Core(e)) => Err(e.into()),
        Err(e) => Err(EngineError::Usage(format!("DAO cache {}: {e}", path.display()))),
    }
}

/// The per-τ modulation as an [`IllumPass`] of one step.
pub struct DaoModulation {
    pre: Arc<DaoPrecomp>,
    lut: TfLut,
    bleeding: f64,
    done: Option<Arc<IllumVolume>>,
}

impl DaoModulation {
    /// The modulation of `pre` under τ `lut` with colour bleeding β = `bleeding`.
    pub fn new(pre: Arc<DaoPrecomp>, lut: &TfLut, bleeding: f64) -> DaoModulation {
        DaoModulation { pre, lut: lut.clone(), bleeding, done: None }
    }
}

impl IllumPass for DaoModulation {
    fn kind(&self) -> PassKind {
        PassKind::Dao
    }
    fn device(&self) -> Device {
        Device::Cpu
    }
    fn units(&self) -> (usize, usize) {
        (self.done.is_some() as usize, 1)
    }
    fn advance(&mut self, _n: usize, _progress: &dyn Progress) -> Result<usize> {
        let v = self.pre.ambient_volume_with_bleeding(&self.lut, self.bleeding)?;
        self.done = Some(Arc::new(v));
        Ok(1)
    }
    fn result(&self) -> Result<Illum> {
        self.done.clone().map(Illum::Host).ok_or_else(|| EngineError::Usage("DAO: not modulated yet".into()))
    }
}

/// `[E_r, E_g, E_b, O_env]` per voxel (the environment colour and occlusion of each voxel's
/// cluster under τ `lut`, Ropinski et al. 2008 eq. 3–4): the per-cluster table expanded through
/// the cluster ids, for export.
pub fn env_volume(pre: &DaoPrecomp, lut: &TfLut) -> Result<IllumVolume> {
    let table = pre.cluster_table(lut)?;
    let mut data = Vec::with_capacity(pre.ids().len() * 4);
    for &id in pre.ids() {
        let e = table
            .get(id as usize)
            .ok_or_else(|| EngineError::Usage("DAO: a cluster id outside the code book".into()))?;
        data.extend_from_slice(e);
    }
    Ok(IllumVolume {
        dims: pre.dims(),
        channels: 4,
        data,
        geometry: lumivol_core::illum::Resolution::Full.geometry(pre.dims(), pre.geometry())?,
    })
}
