//! Dynamic ambient occlusion with colour bleeding on the CPU (Ropinski et al., Eurographics
//! 2008; TECHNIQUES.md §2). What is computed is specified in [`lumivol_core::illum::dao`].
//!
//! ## The preprocessing ([`precompute`], once per data set and parameters)
//! 1. [`packing`]: the global histogram over `n = 2^b` fine bins and its packing into `j` bins.
//! 2. [`histogram`]: every voxel's packed local histogram `LH_j/W`, as `j` FFT convolutions of
//!    indicator volumes with the sphere's kernel (why FFT: see that module); 2·j bytes a voxel.
//! 3. [`vq`]: a tree-structured code book of `m` words trained on a sample, every voxel
//!    assigned by descending the tree, each word the mean of its voxels.
//!
//! The result, a [`DaoPrecomp`] (packing, code book, a u16 cluster id per voxel), is what the
//! [`cache`] file stores; the histograms are dropped.
//!
//! ## Per τ ([`DaoPrecomp::ambient_volume`])
//! [`modulate`]: τ per packed bin, the terms `[E_env, O_env]` per cluster
//! ([`DaoPrecomp::cluster_table`], `m × j` work), `I_rgb` per cluster, then cluster → voxel in
//! parallel. A GPU port uploads [`DaoPrecomp::ids`] and the per-cluster table and does the
//! last step in the ray caster (two fetches).

pub mod cache;
mod fft3;
pub mod histogram;
pub mod modulate;
pub mod packing;
pub mod vq;

pub use cache::{cache_file_name, cache_key, data_checksum, default_cache_dir, DaoCacheError};
pub use histogram::{histograms, reference_histogram, Kernel, PackedHistograms};
pub use lumivol_core::illum::dao::{CacheKey, DaoParams, Falloff, DEPENDS, PRECOMP_DEPENDS};
pub use packing::Packing;

use lumivol_core::illum::{IllumVolume, Resolution};
use lumivol_core::progress::Progress;
use lumivol_core::tf::TfLut;
use lumivol_core::{CoreError, Geometry, Range, Result, Volume};
use rayon::prelude::*;

/// Voxels per expansion task.
const EXPAND_CHUNK: usize = 1 << 15;

/// The τ-independent result of the DAO preprocessing of one volume.
#[derive(Debug, Clone, PartialEq)]
pub struct DaoPrecomp {
    key: CacheKey,
    dims: [usize; 3],
    geometry: Geometry,
    raw_range: Range,
    weight_sum: f64,
    packing: Packing,
    /// `clusters × j` fractions `LH_j/W`.
    code_book: Vec<f32>,
    ids: Vec<u16>,
    bleeding: f32,
}

/// Histograms, packing, code book and cluster ids of `volume` (the three steps of the module
/// documentation). Progress in three stages; cancellable between units of work.
pub fn precompute(volume: &Volume, params: &DaoParams, progress: &dyn Progress) -> Result<DaoPrecomp> {
    params.validate()?;
    // Resolution::Full's grid: the checks an illumination volume needs (≥ 2 voxels an axis).
    Resolution::Full.dims(volume.dims())?;
    let key = cache_key(volume, params)?;
    let packing = Packing::new(volume, params)?;
    let hist = histograms(volume, params, &packing, progress)?;
    DaoPrecomp::from_histograms(volume, params, key, packing, &hist, progress)
}

impl DaoPrecomp {
    /// Steps 3–4 from histograms computed already (tests reuse one set of histograms for
    /// several `m`).
    pub fn from_histograms(
        volume: &Volume,
        params: &DaoParams,
        key: CacheKey,
        packing: Packing,
        hist: &PackedHistograms,
        progress: &dyn Progress,
    ) -> Result<DaoPrecomp> {
        params.validate()?;
        if hist.dims != volume.dims() || hist.bins != packing.packed_bins {
            return Err(CoreError::InvalidParameter(
                "DAO histograms do not match the volume or packing".into(),
            ));
        }
        let tree = vq::train(hist, params.train_samples, params.code_words, progress)?;
        let (ids, code_book) = vq::assign(hist, &tree, progress)?;
        Ok(DaoPrecomp {
            key,
            dims: volume.dims(),
            geometry: volume.geometry,
            raw_range: volume.raw_range(),
            weight_sum: hist.weight_sum,
            packing,
            code_book,
            ids,
            bleeding: params.bleeding as f32,
        })
    }

    /// The key this result was made for.
    pub fn key(&self) -> &CacheKey {
        &self.key
    }

    /// Voxels along x, y, z (the data grid).
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The data's geometry.
    pub fn geometry(&self) -> &Geometry {
        &self.geometry
    }

    /// The data's raw value range (the fine bins' range).
    pub fn raw_range(&self) -> Range {
        self.raw_range
    }

    /// `W`, the sphere's weight sum (`N = W/2`).
    pub fn weight_sum(&self) -> f64 {
        self.weight_sum
    }

    /// The packing map and global histogram.
    pub fn packing(&self) -> &Packing {
        &self.packing
    }

    /// `j`.
    pub fn packed_bins(&self) -> usize {
        self.packing.packed_bins
    }

    /// Clusters (≤ m: fewer when the data hold fewer distinct histograms).
    pub fn clusters(&self) -> usize {
        self.code_book.len() / self.packed_bins().max(1)
    }

    /// The code book: `clusters × j` fractions `LH_j/W`, cluster-major.
    pub fn code_book(&self) -> &[f32] {
        &self.code_book
    }

    /// The code word of cluster `c` (empty if there is none).
    pub fn code_word(&self, c: usize) -> &[f32] {
        let j = self.packed_bins();
        self.code_book.get(c * j..(c + 1) * j).unwrap_or(&[])
    }

    /// The cluster id of every voxel, x fastest (what a GPU port uploads as an R16Uint texture).
    pub fn ids(&self) -> &[u16] {
        &self.ids
    }

    /// `β`.
    pub fn bleeding(&self) -> f32 {
        self.bleeding
    }

    /// Sets `β` (a per-τ parameter: the preprocessing stays valid).
    pub fn set_bleeding(&mut self, beta: f64) -> Result<()> {
        if !(beta.is_finite() && beta >= 0.0) {
            return Err(CoreError::InvalidParameter(format!("DAO colour bleeding β = {beta} must be ≥ 0")));
        }
        self.bleeding = beta as f32;
        Ok(())
    }

    /// The mean squared quantisation error of these clusters over histograms `hist`.
    pub fn quantisation_error(&self, hist: &PackedHistograms) -> f64 {
        vq::quantisation_error(hist, &self.ids, &self.code_book)
    }

    /// τ per packed bin times `W/N` ([`modulate::bin_terms`]).
    pub fn bin_terms(&self, lut: &TfLut) -> Result<Vec<[f32; 4]>> {
        modulate::bin_terms(&self.packing, self.raw_range, lut)
    }

    /// `[E_r, E_g, E_b, O_env]` of every cluster under τ (eq. 3–4): the table a GPU port
    /// uploads beside [`DaoPrecomp::ids`].
    pub fn cluster_table(&self, lut: &TfLut) -> Result<Vec<[f32; 4]>> {
        let terms = self.bin_terms(lut)?;
        let j = self.packed_bins();
        Ok(self.code_book.chunks_exact(j).map(|w| modulate::env_terms(&terms, w)).collect())
    }

    /// `I_rgb` of every cluster: `clamp(1 − O_env, 0, 1) + β·E_env`.
    pub fn cluster_light(&self, lut: &TfLut) -> Result<Vec<[f32; 3]>> {
        self.cluster_light_with(lut, self.bleeding)
    }

    fn cluster_light_with(&self, lut: &TfLut, beta: f32) -> Result<Vec<[f32; 3]>> {
        Ok(self.cluster_table(lut)?.into_iter().map(|e| modulate::ambient_light(e, beta)).collect())
    }

    /// [`DaoPrecomp::ambient_volume`] with `β = beta` in place of [`DaoPrecomp::bleeding`]:
    /// for a front end that shares one preprocessing between threads (β is a per-τ
    /// parameter). Errors: a β that is not finite and ≥ 0, and those of `ambient_volume`.
    pub fn ambient_volume_with_bleeding(&self, lut: &TfLut, beta: f64) -> Result<IllumVolume> {
        if !(beta.is_finite() && beta >= 0.0) {
            return Err(CoreError::InvalidParameter(format!("DAO colour bleeding β = {beta} must be ≥ 0")));
        }
        let mut out = IllumVolume {
            dims: self.dims,
            channels: 3,
            data: Vec::new(),
            geometry: Resolution::Full.geometry(self.dims, &self.geometry)?,
        };
        self.expand_into(self.cluster_light_with(lut, beta as f32)?, &mut out)?;
        Ok(out)
    }

    /// The DAO volume under τ: `I_rgb` per voxel, 3 channels on the data grid
    /// ([`Resolution::Full`]'s geometry).
    pub fn ambient_volume(&self, lut: &TfLut) -> Result<IllumVolume> {
        let mut out = IllumVolume {
            dims: self.dims,
            channels: 3,
            data: Vec::new(),
            geometry: Resolution::Full.geometry(self.dims, &self.geometry)?,
        };
        self.ambient_volume_into(lut, &mut out)?;
        Ok(out)
    }

    /// [`DaoPrecomp::ambient_volume`] into a volume of an earlier τ, reusing its memory (an
    /// interactive front end keeps one: no page faults on a τ change).
    pub fn ambient_volume_into(&self, lut: &TfLut, out: &mut IllumVolume) -> Result<()> {
        self.expand_into(self.cluster_light(lut)?, out)
    }

    /// Cluster → voxel of the per-cluster light `light` into `out`.
    fn expand_into(&self, mut light: Vec<[f32; 3]>, out: &mut IllumVolume) -> Result<()> {
        // A table over every u16, so that the expansion indexes it without a bounds check.
        light.resize(1 << 16, [1.0; 3]);
        let n = self.ids.len() * 3;
        if out.data.len() != n {
            out.data = vec![0.0; n];
        }
        out.dims = self.dims;
        out.channels = 3;
        out.geometry = Resolution::Full.geometry(self.dims, &self.geometry)?;
        // Cluster → voxel, in parallel.
        out.data
            .par_chunks_mut(EXPAND_CHUNK * 3)
            .zip(self.ids.par_chunks(EXPAND_CHUNK))
            .for_each(|(o, ids)| modulate::expand(o, ids, &light));
        Ok(())
    }
}
