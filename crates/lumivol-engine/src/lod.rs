//! Multiresolution frames (Ljung et al.; TECHNIQUES.md §4): the blocked volume built once per
//! block size ([`VolumeContext::multires`]), a selection per (τ, budget) and the atlas it
//! packs, updated in place, so a τ or budget change repacks only the blocks whose level
//! changed and a camera move touches nothing.

use crate::context::{hash_of, TfKey, VolumeContext};
use crate::Result;
use lumivol_core::multires::{select, Atlas, AtlasUpdate, LodParams, MultiresVolume, Selection};
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use std::sync::Arc;
use std::time::Instant;

/// What a multiresolution frame samples: the blocked volume, the selection and the atlas it
/// packs, with what the last update did.
pub struct LodState {
    key: (TfKey, u64),
    /// Bumped by every update of the atlas: a backend's copy that holds the one before
    /// applies [`LodState::last_update`], any older one uploads anew.
    generation: u64,
    mr: Arc<MultiresVolume>,
    selection: Selection,
    atlas: Atlas,
    last: AtlasUpdate,
    select_ms: f64,
    pack_ms: f64,
}

/// How a [`LodState`] came to be, for `--timings` and the viewer.
#[derive(Debug, Clone, PartialEq)]
pub struct LodReport {
    /// The selection's summary.
    pub selection: Selection,
    /// Milliseconds of the last level selection.
    pub select_ms: f64,
    /// Milliseconds of the last packing (the atlas update).
    pub pack_ms: f64,
    /// What the last update wrote.
    pub update: AtlasUpdate,
    /// Atlas bytes held (with freed slots) and the index.
    pub atlas_bytes: usize,
    /// Full-resolution samples of the blocks (the reduction's reference).
    pub full_samples: u64,
}

impl LodReport {
    /// The data reduction, full-resolution samples per resident sample.
    pub fn ratio(&self) -> f64 {
        self.full_samples as f64 / self.selection.samples.max(1) as f64
    }

    /// One line for a terminal: blocks per level, the reduction and the times.
    pub fn line(&self, block: usize) -> String {
        let s = &self.selection;
        let levels: Vec<String> = s
            .per_level
            .iter()
            .enumerate()
            .filter(|(_, &n)| n > 0)
            .map(|(l, n)| format!("{}³ {n}", block >> l))
            .collect();
        format!(
            "level of detail: {} blocks ({}, empty {}), {:.1} MiB resident, {:.1}:1, mean ΔE {:.3}, \
             selected in {:.1} ms, packed in {:.1} ms ({} blocks written)",
            s.levels.len(),
            levels.join(", "),
            s.empty_blocks,
            s.bytes() as f64 / 1048576.0,
            self.ratio(),
            s.mean_delta_e,
            self.select_ms,
            self.pack_ms,
            self.update.repacked
        )
    }
}

impl LodState {
    /// The state for `lod` under τ (`lut`, version `tf`), from `prev` when there is one of
    /// the same blocked volume: reselects only when τ or the budget changed, and updates the
    /// atlas in place (the blocks whose level changed), packing anew only when the interblock
    /// layout changed.
    pub fn bring(
        prev: Option<LodState>,
        ctx: &VolumeContext,
        lod: &LodParams,
        tf: TfKey,
        lut: &TfLut,
        progress: &dyn Progress,
    ) -> Result<LodState> {
        // The overlay recolours the frame and selects nothing: toggling it keeps the selection.
        // What shapes the selection and the atlas (not the overlay, nor where passes run).
        let shape = LodParams { overlay: false, illumination: Default::default(), ..*lod };
        let key = (tf, hash_of(&shape));
        let mr = ctx.multires(lod.block, progress)?;
        let prev = match prev.filter(|p| Arc::ptr_eq(&p.mr, &mr)) {
            Some(p) if p.key == key => return Ok(p),
            other => other,
        };
        let generation = prev.as_ref().map_or(0, |p| p.generation + 1);
        let t = Instant::now();
        let selection = select(&mr, lut, lod.budget, lod.interblock)?;
        let select_ms = t.elapsed().as_secs_f64() * 1e3;
        ctx.count_selection();
        let t = Instant::now();
        let (atlas, last) = match prev {
            Some(mut p) if p.atlas.layout() == lod.interblock => {
                let up = p.atlas.update(&mr, &selection)?;
                (p.atlas, up)
            }
            _ => {
                let atlas = Atlas::new(&mr, &selection, lod.interblock)?;
                let up = atlas.full_update();
                (atlas, up)
            }
        };
        let pack_ms = t.elapsed().as_secs_f64() * 1e3;
        ctx.count_repacked(last.repacked as u64);
        Ok(LodState { key, generation, mr, selection, atlas, last, select_ms, pack_ms })
    }

    /// The atlas's version ([`LodState::bring`] bumps it at every update).
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// The blocked volume.
    pub fn volume(&self) -> &Arc<MultiresVolume> {
        &self.mr
    }

    /// The atlas.
    pub fn atlas(&self) -> &Atlas {
        &self.atlas
    }

    /// The selection.
    pub fn selection(&self) -> &Selection {
        &self.selection
    }

    /// What the last update wrote (a backend re-uploads these ranges).
    pub fn last_update(&self) -> &AtlasUpdate {
        &self.last
    }

    /// The summary.
    pub fn report(&self) -> LodReport {
        LodReport {
            selection: self.selection.clone(),
            select_ms: self.select_ms,
            pack_ms: self.pack_ms,
            update: self.last.clone(),
            atlas_bytes: self.atlas.byte_size(),
            full_samples: self.mr.layout().full_voxels(),
        }
    }
}

/// An illumination pass run on the multiresolution volume itself (Hernell et al. on Ljung's
/// blocks): LAO (Hernell 2007) or GLP's direct light (Hernell 2008) per atlas slot sample, at
/// each block's level, so coarse blocks take fewer samples.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockIllum {
    /// One value per atlas sample (`lumivol_cpu::multires::MultiresIllum::Blocks`).
    pub blocks: Vec<f32>,
    /// The same reconstructed at the voxels (interblock interpolation), to write or compare.
    pub grid: lumivol_core::illum::IllumVolume,
    /// Milliseconds of the pass on the blocks (the reconstruction aside).
    pub ms: f64,
}

impl LodState {
    /// Runs `kind` (LAO or GLP's light) on the blocks under τ `lut` with `params`, and
    /// reconstructs the result at the voxels.
    pub fn illumination(
        &self,
        kind: crate::PassKind,
        lut: &TfLut,
        params: &crate::IllumParams,
        progress: &dyn Progress,
    ) -> Result<BlockIllum> {
        let t = Instant::now();
        let blocks = self.illumination_blocks(kind, lut, params, progress)?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        let s = lumivol_cpu::multires::MultiresSampler::with_data(self.mr.layout(), &self.atlas, &blocks);
        let vol = self.mr.info();
        let d = vol.dims;
        let mut data = Vec::with_capacity(d[0] * d[1] * d[2]);
        for z in 0..d[2] {
            for y in 0..d[1] {
                for x in 0..d[0] {
                    data.push(s.sample([x as f32, y as f32, z as f32]));
                }
            }
        }
        let grid = lumivol_core::illum::IllumVolume { dims: d, channels: 1, data, geometry: vol.geometry };
        Ok(BlockIllum { blocks, grid, ms })
    }

    /// [`LodState::illumination`]'s values on the blocks alone: one per atlas sample, what a
    /// multiresolution frame samples (`LodIllum::Blocks`).
    pub fn illumination_blocks(
        &self,
        kind: crate::PassKind,
        lut: &TfLut,
        params: &crate::IllumParams,
        progress: &dyn Progress,
    ) -> Result<Vec<f32>> {
        Ok(match kind {
            crate::PassKind::Lao => {
                lumivol_cpu::multires::lao_blocks(&self.mr, &self.atlas, lut, &params.lao, progress)?
            }
            crate::PassKind::GlpLight => {
                lumivol_cpu::multires::glp_blocks(&self.mr, &self.atlas, lut, &params.glp, progress)?
            }
            k => {
                return Err(crate::EngineError::Usage(format!(
                    "{} does not run on the multiresolution volume (LAO and GLP's light do)",
                    k.name()
                )))
            }
        })
    }
}
