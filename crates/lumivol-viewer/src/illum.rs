//! The viewer's illumination volumes, computed in the background, each restarted exactly when
//! its key changes (see [`crate::state`] for the keys and what changes them):
//!
//! | technique | volumes | threads |
//! |---|---|---|
//! | LAO, LAO × diffuse | the LAO volume (Hernell et al. 2007), refined a few directions per step | [`Refiner`] |
//! | global + ambient | the GLP light volume (Hernell et al. 2008) once per [`GlpKey`]; beside the LAO ambient term ([`lumivol_cpu::illum::glp::global_ambient`]) after every LAO step or new light | [`Refiner`], two [`Job`]s |
//! | DAO | the preprocessing (Ropinski et al. 2008) once per [`DaoKey`], through the cache file the CLI uses; the per-τ modulation once per [`DaoTfKey`] | two [`Job`]s |
//!
//! [`Illumination::sync`] starts what the state's keys need; [`Illumination::poll`] returns the
//! volume to show when a better one is there. A frame may be drawn ([`Illumination::usable`])
//! when the volume shown belongs to the technique and τ of the state: for "global + ambient"
//! the ambient term must be of the current key while the light volume may still be that of the
//! previous light (a light move is answered at once, the new light follows).

use crate::job::{Finished, Job, Work};
use crate::refine::{Refiner, Update};
use crate::state::{DaoKey, DaoTfKey, GlpKey, LaoKey, ViewerState};
use lumivol_core::grid::BrickGrid;
use lumivol_core::illum::IllumVolume;
use lumivol_core::progress::Progress;
use lumivol_core::scene::Technique;
use lumivol_core::tf::TfLut;
use lumivol_core::{Result, Volume};
use lumivol_cpu::illum::dao::DaoPrecomp;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, Weak};
use std::time::{Duration, Instant};

/// Where the DAO preprocessing is cached.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum DaoCache {
    /// The user's cache folder (`lumivol_cpu::illum::dao::default_cache_dir`), shared with the
    /// CLI.
    #[default]
    Default,
    /// No cache file: always preprocess.
    Off,
    /// This folder.
    Dir(PathBuf),
}

/// What a "global + ambient" volume was made of.
#[derive(Debug, Clone, PartialEq)]
pub struct CombineKey {
    /// The LAO ambient term's key.
    pub lao: LaoKey,
    /// Its directions done.
    pub lao_done: usize,
    /// The light volume's key.
    pub glp: GlpKey,
}

/// Which volume the renderer was given last.
#[derive(Debug, Clone, PartialEq)]
pub enum Shown {
    /// An LAO estimate of `key` with `done` directions.
    Lao {
        /// Its key.
        key: LaoKey,
        /// Directions in it.
        done: usize,
    },
    /// A "global + ambient" volume.
    Glp(CombineKey),
    /// A DAO volume.
    Dao(DaoTfKey),
}

/// How many computations each part started (for tests of what invalidates what).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Restarts {
    /// LAO refinements.
    pub lao: u64,
    /// GLP light volumes.
    pub glp: u64,
    /// DAO preprocessings.
    pub dao_pre: u64,
    /// DAO modulations.
    pub dao_tf: u64,
}

/// The background illumination of the viewer (see the module documentation).
pub struct Illumination {
    lao: Refiner,
    lao_restarts: u64,
    lao_last: Option<Update>,
    glp: Job<GlpKey, IllumVolume>,
    glp_last: Option<Finished<GlpKey, IllumVolume>>,
    combine: Job<CombineKey, IllumVolume>,
    combined: Option<Finished<CombineKey, IllumVolume>>,
    dao_pre: Job<DaoKey, DaoPrecomp>,
    dao_pre_last: Option<Finished<DaoKey, DaoPrecomp>>,
    dao_tf: Job<DaoTfKey, IllumVolume>,
    dao_tf_last: Option<Finished<DaoTfKey, IllumVolume>>,
    dao_cache: DaoCache,
    /// The brick grid of the volume the GLP pass last ran on (it depends on the data only),
    /// kept across light and τ changes.
    grid: GridCache,
    shown: Option<Shown>,
    warning: Option<String>,
}

/// A volume's brick grid, built once per volume by the first GLP job that needs it. The volume
/// is held weakly and compared by address: its allocation lives while the weak reference does,
/// so the address cannot be taken by another volume.
type GridCache = Arc<Mutex<Option<(Weak<Volume>, Arc<BrickGrid>)>>>;

/// The brick grid of `v` from `cache`, or built (and kept) when the cache holds another's.
fn grid_of(cache: &GridCache, v: &Arc<Volume>) -> Arc<BrickGrid> {
    let mut held = cache.lock().unwrap_or_else(|e| e.into_inner());
    match &*held {
        Some((w, g)) if Weak::ptr_eq(w, &Arc::downgrade(v)) => g.clone(),
        _ => {
            let g = Arc::new(BrickGrid::new(v));
            *held = Some((Arc::downgrade(v), g.clone()));
            g
        }
    }
}

impl Illumination {
    /// The threads; LAO steps of about `budget`; `wake` is called after every result (the app
    /// passes `egui::Context::request_repaint`).
    pub fn new(
        budget: Duration,
        dao_cache: DaoCache,
        wake: impl Fn() + Clone + Send + 'static,
    ) -> Illumination {
        Illumination {
            lao: Refiner::new(budget, wake.clone()),
            lao_restarts: 0,
            lao_last: None,
            glp: Job::new("lumivol-glp", wake.clone()),
            glp_last: None,
            combine: Job::new("lumivol-glp-ambient", wake.clone()),
            combined: None,
            dao_pre: Job::new("lumivol-dao-pre", wake.clone()),
            dao_pre_last: None,
            dao_tf: Job::new("lumivol-dao-tf", wake),
            dao_tf_last: None,
            dao_cache,
            grid: GridCache::default(),
            shown: None,
            warning: None,
        }
    }

    /// The LAO refiner.
    pub fn refiner(&self) -> &Refiner {
        &self.lao
    }

    /// Computations started so far.
    pub fn restarts(&self) -> Restarts {
        Restarts {
            lao: self.lao_restarts,
            glp: self.glp.started(),
            dao_pre: self.dao_pre.started(),
            dao_tf: self.dao_tf.started(),
        }
    }

    /// Which volume [`Illumination::poll`] returned last.
    pub fn shown(&self) -> Option<&Shown> {
        self.shown.as_ref()
    }

    /// Starts the computations the state's keys need and are not under way or done. Errors:
    /// τ or parameters a pass refuses (the message for the status line).
    pub fn sync(&mut self, state: &ViewerState) -> Result<()> {
        let Some(volume) = state.volume().cloned() else { return Ok(()) };
        // Step 1: the LAO refinement (LAO techniques, and the ambient term of GLP).
        if let Some(k) = state.lao_key() {
            if self.lao.key() != Some(k) {
                self.lao_last = None;
                self.lao_restarts += 1;
                self.lao.restart(k, volume.clone(), state.tf())?;
            }
        }
        // Step 2: the GLP light volume.
        if let Some(k) = state.glp_key().filter(|k| self.glp.key() != Some(k)) {
            let lut = TfLut::for_volume(state.tf(), &volume)?;
            let (v, p, cache) = (volume.clone(), k.params.clone(), self.grid.clone());
            let work: Work<IllumVolume> = Box::new(move |pr: &dyn Progress| {
                lumivol_cpu::illum::glp::compute_with_grid(&v, &grid_of(&cache, &v), &lut, &p, pr)
            });
            self.glp.start(k, work)?;
        }
        // Step 3: the DAO preprocessing, then its modulation under τ and β.
        if let Some(k) = state.dao_key().filter(|k| self.dao_pre.key() != Some(k)) {
            self.dao_pre_last = None;
            let (v, cache) = (volume.clone(), self.dao_cache.clone());
            let work: Work<DaoPrecomp> =
                Box::new(move |pr: &dyn Progress| dao_precompute(&v, &k, &cache, pr));
            self.dao_pre.start(k, work)?;
        }
        if let (Some(k), Some(pre)) = (state.dao_tf_key(), &self.dao_pre_last) {
            if pre.key == k.pre && self.dao_tf.key() != Some(&k) {
                let lut = TfLut::for_volume(state.tf(), &volume)?;
                let pre = pre.value.clone();
                let work: Work<IllumVolume> =
                    Box::new(move |_: &dyn Progress| pre.ambient_volume_with_bleeding(&lut, k.bleeding));
                self.dao_tf.start(k, work)?;
            }
        }
        Ok(())
    }

    /// Takes what the threads finished and returns the volume to show now for the state's
    /// technique, when it differs from the one returned last.
    pub fn poll(&mut self, state: &ViewerState) -> Option<Arc<IllumVolume>> {
        // Step 1: the threads' results for their current keys.
        if let Some(u) = self.lao.poll() {
            self.lao_last = Some(u);
        }
        if let Some(f) = self.glp.poll() {
            self.glp_last = Some(f);
        }
        if let Some(f) = self.combine.poll() {
            self.combined = Some(f);
        }
        if let Some(f) = self.dao_pre.poll() {
            self.dao_pre_last = Some(f);
            // The modulation can start now (the app calls sync after poll).
        }
        if let Some(f) = self.dao_tf.poll() {
            self.dao_tf_last = Some(f);
        }
        // Step 2: "global + ambient": the newest ambient term beside the newest light volume.
        if let (Some(lao), Some(glp)) = (&self.lao_last, &self.glp_last) {
            let want = CombineKey { lao: lao.key, lao_done: lao.done, glp: glp.key.clone() };
            let fresh = state.lao_key() == Some(lao.key) && glp.key.volume == lao.key.volume;
            if fresh && state.technique().uses_glp() && self.combine.key() != Some(&want) {
                let (a, l) = (lao.illum.clone(), glp.value.clone());
                let work: Work<IllumVolume> =
                    Box::new(move |_: &dyn Progress| lumivol_cpu::illum::glp::global_ambient(Some(&a), &l));
                if let Err(e) = self.combine.start(want, work) {
                    self.warning = Some(e.to_string());
                }
            }
        }
        // Step 3: the candidate for the technique.
        let (shown, volume) = self.candidate(state)?;
        if self.shown.as_ref() == Some(&shown) {
            return None;
        }
        self.shown = Some(shown);
        Some(volume)
    }

    fn candidate(&self, state: &ViewerState) -> Option<(Shown, Arc<IllumVolume>)> {
        match state.technique() {
            Technique::Lao | Technique::LaoDiffuse | Technique::LaoPhong => {
                let u = self.lao_last.as_ref().filter(|u| Some(u.key) == state.lao_key())?;
                Some((Shown::Lao { key: u.key, done: u.done }, u.illum.clone()))
            }
            Technique::GlobalAmbient => {
                let c = self.combined.as_ref().filter(|c| Some(c.key.lao) == state.lao_key())?;
                Some((Shown::Glp(c.key.clone()), c.value.clone()))
            }
            Technique::Dao => {
                let d = self.dao_tf_last.as_ref().filter(|d| Some(d.key) == state.dao_tf_key())?;
                Some((Shown::Dao(d.key), d.value.clone()))
            }
            Technique::None | Technique::Phong | Technique::Vicinity | Technique::VicinityDiffuse => None,
        }
    }

    /// True when a frame of the state may be drawn with the volume shown (see the module
    /// documentation); always for techniques without one.
    pub fn usable(&self, state: &ViewerState) -> bool {
        let shown = self.shown.as_ref();
        match state.technique() {
            Technique::None | Technique::Phong | Technique::Vicinity | Technique::VicinityDiffuse => true,
            Technique::Lao | Technique::LaoDiffuse | Technique::LaoPhong => {
                matches!(shown, Some(Shown::Lao { key, .. }) if Some(*key) == state.lao_key())
            }
            Technique::GlobalAmbient => {
                matches!(shown, Some(Shown::Glp(c)) if Some(c.lao) == state.lao_key())
            }
            Technique::Dao => matches!(shown, Some(Shown::Dao(k)) if Some(*k) == state.dao_tf_key()),
        }
    }

    /// True when the volume shown is the final one for the state: every key current and the
    /// LAO refinement complete.
    pub fn complete(&self, state: &ViewerState) -> bool {
        if !self.usable(state) {
            return false;
        }
        match &self.shown {
            Some(Shown::Lao { key, done })
                if state.technique().uses_lao() && !state.technique().uses_glp() =>
            {
                *done == key.params.directions
            }
            Some(Shown::Glp(c)) if state.technique().uses_glp() => {
                c.lao_done == c.lao.params.directions && Some(&c.glp) == state.glp_key().as_ref()
            }
            _ => true,
        }
    }

    /// True while something for the state's technique is computing.
    pub fn busy(&self, state: &ViewerState) -> bool {
        let t = state.technique();
        (t.uses_lao() && self.lao.is_refining())
            || (t.uses_glp() && (self.glp.is_running() || self.combine.is_running()))
            || (t.uses_dao() && (self.dao_pre.is_running() || self.dao_tf.is_running()))
            || (t != Technique::None
                && t != Technique::Phong
                && !self.complete(state)
                && self.failure(state).is_none())
    }

    /// Why a computation of the state's technique failed, if one did.
    pub fn failure(&self, state: &ViewerState) -> Option<String> {
        let t = state.technique();
        let lao = t.uses_lao().then(|| self.lao.failure().map(|e| format!("LAO: {e}"))).flatten();
        let glp = t.uses_glp().then(|| self.glp.failure().map(|e| format!("GLP: {e}"))).flatten();
        let comb = t.uses_glp().then(|| self.combine.failure().map(|e| format!("GLP: {e}"))).flatten();
        let pre = t.uses_dao().then(|| self.dao_pre.failure().map(|e| format!("DAO: {e}"))).flatten();
        let tf = t.uses_dao().then(|| self.dao_tf.failure().map(|e| format!("DAO: {e}"))).flatten();
        lao.or(glp).or(comb).or(pre).or(tf).or_else(|| self.warning.clone())
    }

    /// The status line's account of the state's technique: LAO directions, GLP and DAO
    /// progress.
    pub fn status(&self, state: &ViewerState) -> Option<String> {
        let t = state.technique();
        let mut parts = vec![];
        if t.uses_lao() {
            let (k, n) = self.lao.progress();
            parts.push(format!("LAO {k}/{n} directions"));
        }
        if t.uses_glp() {
            parts.push(match self.glp.progress() {
                Some((_, f)) => format!("GLP light {:.0} %", f * 100.0),
                None => match &self.glp_last {
                    Some(g) => format!("GLP light {:.0} ms", g.ms),
                    None => "GLP light waiting".into(),
                },
            });
        }
        if t.uses_dao() {
            parts.push(match (self.dao_pre.progress(), &self.dao_pre_last) {
                (Some((stage, f)), _) => format!("DAO preprocessing: {stage} {:.0} %", f * 100.0),
                (None, Some(p)) => match &self.dao_tf_last {
                    Some(d) => format!("DAO {} clusters, τ {:.0} ms", p.value.clusters(), d.ms),
                    None => format!("DAO {} clusters", p.value.clusters()),
                },
                (None, None) => "DAO waiting".into(),
            });
        }
        (!parts.is_empty()).then(|| parts.join(" · "))
    }

    /// Runs sync and poll until the state's volume is complete (or `timeout`), returning it:
    /// for tests, benchmarks and the scene check.
    pub fn wait_complete(&mut self, state: &ViewerState, timeout: Duration) -> Option<Arc<IllumVolume>> {
        let t0 = Instant::now();
        let mut last = None;
        while t0.elapsed() < timeout {
            if self.sync(state).is_err() || self.failure(state).is_some() {
                return None;
            }
            if let Some(v) = self.poll(state) {
                last = Some(v);
            }
            if self.complete(state) {
                return last.or_else(|| self.candidate(state).map(|c| c.1));
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }
}

/// The DAO preprocessing of `volume` for `key`, through the cache file (a file that cannot be
/// used is computed again; one that cannot be written only loses the cache).
fn dao_precompute(volume: &Volume, key: &DaoKey, cache: &DaoCache, pr: &dyn Progress) -> Result<DaoPrecomp> {
    use lumivol_cpu::illum::dao;
    let dir = match cache {
        DaoCache::Off => None,
        DaoCache::Default => dao::default_cache_dir(),
        DaoCache::Dir(d) => Some(d.clone()),
    };
    let Some(dir) = dir else { return dao::precompute(volume, &key.params, pr) };
    let ckey = dao::cache_key(volume, &key.params)?;
    let path = dir.join(dao::cache_file_name(&ckey));
    let r = DaoPrecomp::load_or_compute(&path, volume, &key.params, &ckey, pr, &|_| {});
    match r {
        Ok((p, _)) => Ok(p),
        Err(dao::DaoCacheError::Core(e)) => Err(e),
        Err(e) => Err(lumivol_core::CoreError::InvalidParameter(e.to_string())),
    }
}

#[cfg(test)]
mod grid_tests {
    use super::*;

    /// The same volume gets the kept grid; another volume (even of the same size) its own,
    /// which replaces it.
    #[test]
    fn the_brick_grid_is_kept_per_volume() {
        let cache = GridCache::default();
        let a = Arc::new(lumivol_core::phantom::shepp_logan(24).unwrap());
        let b = Arc::new(lumivol_core::phantom::shepp_logan(24).unwrap());
        let ga = grid_of(&cache, &a);
        assert!(Arc::ptr_eq(&ga, &grid_of(&cache, &a)), "the same volume builds its grid once");
        let gb = grid_of(&cache, &b);
        assert!(!Arc::ptr_eq(&ga, &gb), "another volume gets its own grid");
        assert!(Arc::ptr_eq(&gb, &grid_of(&cache, &b)));
        assert!(!Arc::ptr_eq(&ga, &grid_of(&cache, &a)), "a is rebuilt after b replaced it");
    }
}
