//! The viewer's illumination volumes, computed in the background by the engine's passes, each
//! restarted exactly when its key changes (see [`crate::state`] for the keys and what changes
//! them). The passes are the engine's (`lumivol_engine::passes`), over the volume's one
//! `VolumeContext` (its brick grid and τ tables, shared with the render thread); the threads
//! are the viewer's way of driving them without blocking the window:
//!
//! | technique | volumes | threads |
//! |---|---|---|
//! | LAO, LAO × diffuse, LAO + Phong | the LAO volume (Hernell et al. 2007), refined a few directions per step | [`Refiner`] |
//! | global + ambient | the GLP light volume (Hernell et al. 2008, `passes::make(PassKind::GlpLight, …)`) once per [`GlpKey`]; beside the LAO ambient term, or a constant ambient of 1 ([`ViewerState::glp_ambient`]), by `passes::glp::global_ambient` after every LAO step or new light | [`Refiner`], two [`Job`]s |
//! | DAO | the preprocessing (Ropinski et al. 2008, `passes::dao::precompute`) once per [`DaoKey`], through the cache file the CLI uses; the per-τ modulation (`DaoModulation`) once per [`DaoTfKey`] | two [`Job`]s |
//! | vicinity, vicinity × diffuse (iso mode) | the vicinity volume (Stewart 2003) once per [`VicinityKey`] | a [`Job`] |
//!
//! The LAO and GLP passes run where the backend policy puts the viewer's request
//! ([`PassBackends`]; `auto`: a hardware GPU, else the CPU). [`Illumination::sync`] starts what
//! the state's keys need; [`Illumination::poll`] returns the volume to show when a better one
//! is there. A frame may be drawn ([`Illumination::usable`]) when the volume shown belongs to
//! the technique and τ of the state: for "global + ambient" the ambient term must be of the
//! current key while the light volume may still be that of the previous light (a light move
//! is answered at once, the new light follows).

mod report;

use crate::job::{Finished, Job, Work};
use crate::refine::{Refiner, Update};
use crate::state::{DaoKey, DaoTfKey, GlpKey, LaoKey, VicinityKey, ViewerState};
use lumivol_core::progress::Progress;
use lumivol_engine::passes::dao::{DaoModulation, Precomputed};
use lumivol_engine::passes::{self, PassBackends};
use lumivol_engine::{BackendRequest, Device, Illum, IllumParams, IllumPass, PassKind, VolumeContext};
use std::sync::Arc;
use std::time::Duration;

pub use lumivol_engine::DaoCache;

/// What a "global + ambient" volume was made of.
#[derive(Debug, Clone, PartialEq)]
pub struct CombineKey {
    /// The LAO ambient term's key (`None`: a constant ambient of 1).
    pub lao: Option<LaoKey>,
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
    /// A vicinity volume.
    Vicinity(VicinityKey),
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
    /// Vicinity volumes.
    pub vicinity: u64,
}

/// A one-step pass's result, where it ran and the policy's note.
#[derive(Debug)]
struct Ran {
    /// The volume.
    illum: Illum,
    /// Where it ran.
    device: Device,
    /// Why the policy put it there (`auto`), if it said.
    note: Option<String>,
}

/// DAO's preprocessing and the warnings of its cache file.
#[derive(Debug)]
struct Pre {
    /// The preprocessing.
    pre: Precomputed,
    /// What went wrong with the cache file (the result is the same).
    warnings: Vec<String>,
}

/// The background illumination of the viewer (see the module documentation).
pub struct Illumination {
    lao: Refiner,
    lao_restarts: u64,
    lao_last: Option<Update>,
    glp: Job<GlpKey, Ran>,
    glp_last: Option<Finished<GlpKey, Ran>>,
    combine: Job<CombineKey, Illum>,
    combined: Option<Finished<CombineKey, Illum>>,
    dao_pre: Job<DaoKey, Pre>,
    dao_pre_last: Option<Finished<DaoKey, Pre>>,
    dao_tf: Job<DaoTfKey, Illum>,
    dao_tf_last: Option<Finished<DaoTfKey, Illum>>,
    vicinity: Job<VicinityKey, Ran>,
    vicinity_last: Option<Finished<VicinityKey, Ran>>,
    dao_cache: DaoCache,
    passes: PassBackends,
    shown: Option<Shown>,
    warning: Option<String>,
    notes: Vec<String>,
    said: Vec<String>,
}

/// A one-step pass of `kind` made by the engine (`passes::make`) and run.
fn run_pass(
    kind: PassKind,
    ctx: &Arc<VolumeContext>,
    tf: &lumivol_core::TransferFunction,
    params: IllumParams,
    request: BackendRequest,
) -> lumivol_engine::Result<Work<Ran>> {
    let (ctx, lut) = (ctx.clone(), ctx.lut(tf)?);
    Ok(Box::new(move |pr: &dyn Progress| {
        let (mut pass, note) = passes::make(kind, &ctx, &lut, &params, request)?;
        let illum = pass.run(pr)?;
        Ok(Ran { illum, device: pass.device(), note })
    }))
}

impl Illumination {
    /// The threads; LAO steps of about `budget`; DAO's preprocessing cached in `dao_cache`; the
    /// LAO and GLP passes where the policy puts `passes`. `wake` is called after every result
    /// (the app passes `egui::Context::request_repaint`).
    pub fn new(
        budget: Duration,
        dao_cache: DaoCache,
        passes: PassBackends,
        wake: impl Fn() + Clone + Send + 'static,
    ) -> Illumination {
        Illumination {
            lao: Refiner::new(budget, passes.lao, wake.clone()),
            lao_restarts: 0,
            lao_last: None,
            glp: Job::new("lumivol-glp", wake.clone()),
            glp_last: None,
            combine: Job::new("lumivol-glp-ambient", wake.clone()),
            combined: None,
            dao_pre: Job::new("lumivol-dao-pre", wake.clone()),
            dao_pre_last: None,
            dao_tf: Job::new("lumivol-dao-tf", wake.clone()),
            dao_tf_last: None,
            vicinity: Job::new("lumivol-vicinity", wake),
            vicinity_last: None,
            dao_cache,
            passes,
            shown: None,
            warning: None,
            notes: Vec::new(),
            said: Vec::new(),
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
            vicinity: self.vicinity.started(),
        }
    }

    /// Which volume [`Illumination::poll`] returned last.
    pub fn shown(&self) -> Option<&Shown> {
        self.shown.as_ref()
    }

    /// Starts the computations the state's keys need and are not under way or done. Errors:
    /// τ or parameters a pass refuses (the message for the status line).
    pub fn sync(&mut self, state: &ViewerState) -> lumivol_engine::Result<()> {
        let Some(ctx) = state.context().cloned() else { return Ok(()) };
        let tf = state.tf();
        // The clip every pass sees: the state's (each key holds its hash, `PassKey::clip`).
        let clip = state.render_params().clip;
        // Step 1: the LAO refinement (LAO techniques, and the ambient term of GLP).
        if let Some(k) = state.lao_key().filter(|k| self.lao.key() != Some(*k)) {
            self.lao_last = None;
            self.lao_restarts += 1;
            self.lao.restart(k, clip, ctx.clone(), ctx.lut(tf)?)?;
        }
        // Step 2: the GLP light volume.
        if let Some(k) = state.glp_key().filter(|k| self.glp.key() != Some(k)) {
            let params = IllumParams { glp: k.params.clone(), clip, ..IllumParams::default() };
            let work = run_pass(PassKind::GlpLight, &ctx, tf, params, self.passes.glp)?;
            self.glp.start(k, work)?;
        }
        // Step 3: the DAO preprocessing, then its modulation under τ and β.
        if let Some(k) = state.dao_key().filter(|k| self.dao_pre.key() != Some(k)) {
            self.dao_pre_last = None;
            let (c, cache) = (ctx.clone(), self.dao_cache.clone());
            let work: Work<Pre> = Box::new(move |pr: &dyn Progress| {
                let mut warnings = Vec::new();
                let pre =
                    passes::dao::precompute(&c, &k.params, &clip, &cache, pr, &mut |w| warnings.push(w))?;
                Ok(Pre { pre, warnings })
            });
            self.dao_pre.start(k, work)?;
        }
        if let (Some(k), Some(pre)) = (state.dao_tf_key(), &self.dao_pre_last) {
            if pre.key == k.pre && self.dao_tf.key() != Some(&k) {
                let (lut, pre) = (ctx.lut(tf)?, pre.value.pre.precomp.clone());
                let work: Work<Illum> =
                    Box::new(move |pr: &dyn Progress| DaoModulation::new(pre, &lut, k.bleeding).run(pr));
                self.dao_tf.start(k, work)?;
            }
        }
        // Step 4: the vicinity volume (iso mode), on the CPU (its only backend).
        if let Some(k) = state.vicinity_key().filter(|k| self.vicinity.key() != Some(k)) {
            let params = IllumParams { vicinity: k.params, clip, ..IllumParams::default() };
            let work =
                run_pass(PassKind::Vicinity, &ctx, tf, params, self.passes.request(PassKind::Vicinity))?;
            self.vicinity.start(k, work)?;
        }
        Ok(())
    }

    /// Takes what the threads finished and returns the volume to show now for the state's
    /// technique, when it differs from the one returned last.
    pub fn poll(&mut self, state: &ViewerState) -> Option<Illum> {
        // Step 1: the threads' results for their current keys (and what they had to say).
        if let Some(u) = self.lao.poll() {
            self.lao_last = Some(u);
        }
        for n in self.lao.take_notes() {
            self.note(n);
        }
        if let Some(f) = self.glp.poll() {
            if let Some(n) = &f.value.note {
                self.note(n.clone());
            }
            self.glp_last = Some(f);
        }
        if let Some(f) = self.combine.poll() {
            self.combined = Some(f);
        }
        if let Some(f) = self.dao_pre.poll() {
            for w in &f.value.warnings {
                self.note(w.clone());
            }
            // The modulation can start now (the app calls sync after poll).
            self.dao_pre_last = Some(f);
        }
        if let Some(f) = self.dao_tf.poll() {
            self.dao_tf_last = Some(f);
        }
        if let Some(f) = self.vicinity.poll() {
            self.vicinity_last = Some(f);
        }
        // Step 2: "global + ambient": the newest ambient term (or none) beside the newest
        // light volume of the same data.
        self.combine_glp(state);
        // Step 3: the candidate for the technique.
        let (shown, volume) = self.candidate(state)?;
        if self.shown.as_ref() == Some(&shown) {
            return None;
        }
        self.shown = Some(shown);
        Some(volume)
    }

    fn combine_glp(&mut self, state: &ViewerState) {
        let (Some(want_glp), Some(glp)) = (state.glp_key(), &self.glp_last) else { return };
        if glp.key.pass.data != want_glp.pass.data {
            return;
        }
        let ambient = match state.lao_key() {
            None => None,
            Some(k) => match &self.lao_last {
                Some(u) if u.key == k => Some(u),
                _ => return,
            },
        };
        let want = CombineKey {
            lao: ambient.map(|u| u.key),
            lao_done: ambient.map_or(0, |u| u.done),
            glp: glp.key.clone(),
        };
        if self.combine.key() == Some(&want) {
            return;
        }
        let Some(ctx) = state.context().cloned() else { return };
        let (a, l) = (ambient.map(|u| u.illum.clone()), glp.value.illum.clone());
        let work: Work<Illum> =
            Box::new(move |_: &dyn Progress| passes::glp::global_ambient(&ctx, a.as_ref(), &l));
        if let Err(e) = self.combine.start(want, work) {
            self.warning = Some(e.to_string());
        }
    }

    fn candidate(&self, state: &ViewerState) -> Option<(Shown, Illum)> {
        if let Some(k) = state.glp_key() {
            let c = self
                .combined
                .as_ref()
                .filter(|c| c.key.lao == state.lao_key() && c.key.glp.pass.data == k.pass.data)?;
            return Some((Shown::Glp(c.key.clone()), (*c.value).clone()));
        }
        if let Some(k) = state.lao_key() {
            let u = self.lao_last.as_ref().filter(|u| u.key == k)?;
            return Some((Shown::Lao { key: u.key, done: u.done }, u.illum.clone()));
        }
        if let Some(k) = state.dao_tf_key() {
            let d = self.dao_tf_last.as_ref().filter(|d| d.key == k)?;
            return Some((Shown::Dao(d.key), (*d.value).clone()));
        }
        let k = state.vicinity_key()?;
        let v = self.vicinity_last.as_ref().filter(|v| v.key == k)?;
        Some((Shown::Vicinity(v.key), v.value.illum.clone()))
    }

    /// Keeps a note for the status line, each only once per viewer.
    fn note(&mut self, n: String) {
        if !self.said.contains(&n) {
            self.said.push(n.clone());
            self.notes.push(n);
        }
    }

    /// Notes for the user gathered since the last call (where the policy put a pass and why,
    /// a DAO cache file that could not be used), each once.
    pub fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }
}
