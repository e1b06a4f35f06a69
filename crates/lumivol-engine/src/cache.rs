//! The keyed cache of illumination volumes, and the counters that show what ran.
//!
//! Results are kept under their [`PassKey`] (volume, τ version, lights, parameters, each only
//! where the pass depends on it), a few per pass, so a camera move finds every volume it
//! needs, a τ change misses exactly the passes that depend on τ, a light change only GLP's
//! light volume, and going back to an earlier τ or light finds its volumes again.

use crate::pass::{Illum, PassKey, PassKind};
use std::collections::VecDeque;

/// Results kept per pass kind (the oldest goes first).
pub const KEPT_PER_PASS: usize = 2;

/// How many times each pass ran (cache misses), and what else was rebuilt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    /// LAO volumes computed.
    pub lao: u64,
    /// GLP light volumes computed.
    pub glp_light: u64,
    /// "Global + ambient" volumes put together (light beside ambient).
    pub glp_combine: u64,
    /// DAO preprocessings (computed or read from the cache file).
    pub dao_precompute: u64,
    /// DAO modulations (one per τ).
    pub dao: u64,
    /// Vicinity volumes computed.
    pub vicinity: u64,
    /// Illumination volumes handed to the renderer.
    pub illum_uploads: u64,
    /// τ lookup tables baked.
    pub lut_bakes: u64,
    /// Bytes read back from the device (frames, and illumination volumes a CPU renderer or an
    /// export needed); 0 until a device is opened.
    pub gpu_bytes_read_back: u64,
    /// Volumes uploaded to the device (one per volume: the renderer and every pass share it).
    pub gpu_volume_uploads: u64,
    /// Blocked (multiresolution) volumes built: one per volume and block size.
    pub multires_builds: u64,
    /// Level selections made (one per τ or budget change of a multiresolution view).
    pub lod_selections: u64,
    /// Blocks written into atlases (only those whose level changed, after the first).
    pub lod_blocks_repacked: u64,
    /// Bytes of multiresolution atlases uploaded to the device (the first upload whole, then
    /// the ranges each update wrote).
    pub lod_atlas_bytes_uploaded: u64,
    /// Illumination passes run on the blocks of a multiresolution frame (`LodIllum::Blocks`;
    /// also counted as their pass).
    pub lod_block_passes: u64,
}

impl Counters {
    /// The passes' runs added up (combining and uploads aside).
    pub fn passes(&self) -> u64 {
        self.lao + self.glp_light + self.dao_precompute + self.dao + self.vicinity
    }

    pub(crate) fn count(&mut self, kind: PassKind) {
        match kind {
            PassKind::Lao => self.lao += 1,
            PassKind::GlpLight => self.glp_light += 1,
            PassKind::DaoPrecompute => self.dao_precompute += 1,
            PassKind::Dao => self.dao += 1,
            PassKind::Vicinity => self.vicinity += 1,
        }
    }
}

/// Illumination volumes by key (see the module documentation).
#[derive(Debug, Default)]
pub struct IllumCache {
    entries: VecDeque<(PassKey, Illum)>,
}

impl IllumCache {
    /// The result kept under `key`, if any (and marks it the newest of its kind).
    pub fn get(&mut self, key: &PassKey) -> Option<Illum> {
        let i = self.entries.iter().position(|(k, _)| k == key)?;
        let e = self.entries.remove(i)?;
        let v = e.1.clone();
        self.entries.push_back(e);
        Some(v)
    }

    /// Keeps `value` under `key`, dropping the oldest result of the same kind beyond
    /// [`KEPT_PER_PASS`].
    pub fn insert(&mut self, key: PassKey, value: Illum) {
        self.entries.retain(|(k, _)| k != &key);
        self.entries.push_back((key, value));
        while self.entries.iter().filter(|(k, _)| k.kind == key.kind).count() > KEPT_PER_PASS {
            if let Some(i) = self.entries.iter().position(|(k, _)| k.kind == key.kind) {
                self.entries.remove(i);
            }
        }
    }

    /// Drops everything (a new volume).
    pub fn clear(&mut self) {
        self.entries.clear();
    }

    /// Results kept.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// True if nothing is kept.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}
