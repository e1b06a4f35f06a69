//! The volume context: a volume and what is derived from it once and shared by the ray caster
//! and every pass: its brick grid (data only), τ's lookup tables (one per τ version), and on
//! the GPU one device ([`GpuContext`], given by the session so that it outlives a volume, or
//! opened on first use) with the volume uploaded to it once ([`GpuVolume`]).

use crate::{EngineError, Result};
use lumivol_core::grid::BrickGrid;
use lumivol_core::multires::{BlockSize, MultiresVolume};
use lumivol_core::progress::Progress;
use lumivol_core::tf::{TfLut, TransferFunction};
use lumivol_core::Volume;
use lumivol_gpu::{GpuContext, GpuVolume};
use std::collections::hash_map::DefaultHasher;
use std::hash::{Hash, Hasher};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock};

/// A version of τ: the hash of its canonical JSON, so the same τ reached twice (an edit undone)
/// is the same version, and any change of a point is another.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TfKey(pub u64);

impl TfKey {
    /// The version of `tf`.
    pub fn of(tf: &TransferFunction) -> TfKey {
        TfKey(hash_json(&tf.to_json_string()))
    }
}

/// A hash of a value's JSON text: the key of parameters that hold floats (which do not
/// implement `Hash`). Deterministic within a process.
pub fn hash_json(text: &str) -> u64 {
    let mut h = DefaultHasher::new();
    text.hash(&mut h);
    h.finish()
}

/// The hash of a serialisable value's JSON ([`hash_json`]).
pub fn hash_of<T: serde::Serialize>(v: &T) -> u64 {
    hash_json(&serde_json::to_string(v).unwrap_or_default())
}

/// Lookup tables kept per volume: a τ edit in the viewer and back reuses the old one.
const LUTS_KEPT: usize = 4;

/// A volume with its derived data, built once and shared (see the module documentation).
pub struct VolumeContext {
    volume: Arc<Volume>,
    id: u64,
    grid: OnceLock<Arc<BrickGrid>>,
    luts: Mutex<Vec<(TfKey, Arc<TfLut>)>>,
    lut_bakes: AtomicU64,
    /// The device, or why there is none (asked once).
    gpu: OnceLock<std::result::Result<GpuContext, String>>,
    /// The volume on that device, or why it does not fit (uploaded once).
    gpu_volume: OnceLock<std::result::Result<Arc<GpuVolume>, String>>,
    /// The blocked volumes built so far, one per block size.
    multires: Mutex<Vec<(BlockSize, Arc<MultiresVolume>)>>,
    /// Multiresolution counters: blocked volumes built, selections made, blocks written.
    lod_counts: [AtomicU64; 3],
}

impl std::fmt::Debug for VolumeContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("VolumeContext").field("id", &self.id).field("dims", &self.volume.dims()).finish()
    }
}

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

impl VolumeContext {
    /// A context for `volume`; each context has its own [`VolumeContext::id`], so results of
    /// another volume are never mistaken for this one's.
    pub fn new(volume: Arc<Volume>) -> Arc<VolumeContext> {
        VolumeContext::with_gpu(volume, None)
    }

    /// [`VolumeContext::new`] on the device `gpu` (a session keeps one device for all its
    /// volumes); `None` opens one on first GPU use.
    pub fn with_gpu(volume: Arc<Volume>, gpu: Option<GpuContext>) -> Arc<VolumeContext> {
        let slot = OnceLock::new();
        if let Some(g) = gpu {
            let _ = slot.set(Ok(g));
        }
        Arc::new(VolumeContext {
            volume,
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            grid: OnceLock::new(),
            luts: Mutex::new(Vec::new()),
            lut_bakes: AtomicU64::new(0),
            gpu: slot,
            gpu_volume: OnceLock::new(),
            multires: Mutex::new(Vec::new()),
            lod_counts: Default::default(),
        })
    }

    /// The device, opened on first use (the error, e.g. no adapter, is kept and said again).
    pub fn gpu_context(&self) -> Result<GpuContext> {
        match self.gpu.get_or_init(|| GpuContext::open().map_err(|e| e.to_string())) {
            Ok(g) => Ok(g.clone()),
            Err(e) => Err(EngineError::GpuUnavailable(e.clone())),
        }
    }

    /// The device if it was opened (counters read it without opening one).
    pub fn opened_gpu(&self) -> Option<GpuContext> {
        self.gpu.get().and_then(|g| g.as_ref().ok()).cloned()
    }

    /// The device and the volume uploaded to it, once, with the brick grid
    /// ([`VolumeContext::grid`]) the CPU uses too.
    pub fn gpu(&self) -> Result<(GpuContext, Arc<GpuVolume>)> {
        let ctx = self.gpu_context()?;
        let v = self.gpu_volume.get_or_init(|| {
            GpuVolume::upload(&ctx, self.volume.clone(), self.grid().clone()).map_err(|e| e.to_string())
        });
        match v {
            Ok(v) => Ok((ctx, v.clone())),
            Err(e) => Err(EngineError::GpuUnavailable(e.clone())),
        }
    }

    /// The volume.
    pub fn volume(&self) -> &Arc<Volume> {
        &self.volume
    }

    /// This context's identity (the data part of every cache key).
    pub fn id(&self) -> u64 {
        self.id
    }

    /// The min–max brick grid (data only), built on first use.
    pub fn grid(&self) -> &Arc<BrickGrid> {
        self.grid.get_or_init(|| Arc::new(BrickGrid::new(&self.volume)))
    }

    /// True once the brick grid was built.
    pub fn has_grid(&self) -> bool {
        self.grid.get().is_some()
    }

    /// τ baked over the volume's raw values ([`TfLut::for_volume`]), once per τ version.
    pub fn lut(&self, tf: &TransferFunction) -> Result<Arc<TfLut>> {
        let key = TfKey::of(tf);
        let mut luts = self.luts.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, l)) = luts.iter().find(|(k, _)| *k == key) {
            return Ok(l.clone());
        }
        let lut = Arc::new(TfLut::for_volume(tf, &self.volume)?);
        self.lut_bakes.fetch_add(1, Ordering::Relaxed);
        if luts.len() >= LUTS_KEPT {
            luts.remove(0);
        }
        luts.push((key, lut.clone()));
        Ok(lut)
    }

    /// The volume cut into blocks of `size` at every level, built on first use (in parallel,
    /// with progress) and kept for the context's life: a τ or budget change reselects levels
    /// only.
    pub fn multires(&self, size: BlockSize, progress: &dyn Progress) -> Result<Arc<MultiresVolume>> {
        let mut built = self.multires.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, m)) = built.iter().find(|(s, _)| *s == size) {
            return Ok(m.clone());
        }
        let m = Arc::new(lumivol_cpu::multires::build(self.volume.clone(), size, progress)?);
        self.lod_counts[0].fetch_add(1, Ordering::Relaxed);
        built.push((size, m.clone()));
        Ok(m)
    }

    pub(crate) fn count_selection(&self) {
        self.lod_counts[1].fetch_add(1, Ordering::Relaxed);
    }

    pub(crate) fn count_repacked(&self, blocks: u64) {
        self.lod_counts[2].fetch_add(blocks, Ordering::Relaxed);
    }

    /// Blocked volumes built, level selections made, and blocks written into atlases.
    pub fn lod_counts(&self) -> [u64; 3] {
        self.lod_counts.each_ref().map(|c| c.load(Ordering::Relaxed))
    }

    /// How many lookup tables were baked (tests: a camera move bakes none).
    pub fn lut_bakes(&self) -> u64 {
        self.lut_bakes.load(Ordering::Relaxed)
    }
}
