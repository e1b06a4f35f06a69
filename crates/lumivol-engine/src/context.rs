//! The volume context: a volume and what is derived from it once and shared by the ray caster
//! and every pass: its brick grid (data only) and τ's lookup tables (one per τ version).

use crate::Result;
use lumivol_core::grid::BrickGrid;
use lumivol_core::tf::{TfLut, TransferFunction};
use lumivol_core::Volume;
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
#[derive(Debug)]
pub struct VolumeContext {
    volume: Arc<Volume>,
    id: u64,
    grid: OnceLock<Arc<BrickGrid>>,
    luts: Mutex<Vec<(TfKey, Arc<TfLut>)>>,
    lut_bakes: AtomicU64,
}

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

impl VolumeContext {
    /// A context for `volume`; each context has its own [`VolumeContext::id`], so results of
    /// another volume are never mistaken for this one's.
    pub fn new(volume: Arc<Volume>) -> Arc<VolumeContext> {
        Arc::new(VolumeContext {
            volume,
            id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
            grid: OnceLock::new(),
            luts: Mutex::new(Vec::new()),
            lut_bakes: AtomicU64::new(0),
        })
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

    /// How many lookup tables were baked (tests: a camera move bakes none).
    pub fn lut_bakes(&self) -> u64 {
        self.lut_bakes.load(Ordering::Relaxed)
    }
}
