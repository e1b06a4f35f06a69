//! The session: the one front door of the engine. It owns the volume's context, the renderer
//! the policy chose, the passes' results in their keyed cache, and the DAO preprocessing;
//! [`Session::render`] computes what the view's shading samples (or finds it in the cache),
//! hands it to the renderer and renders. The CLI, the Python package and scene files render
//! through it; the viewer drives the same pieces (context, passes, frames) from its threads.

use crate::backend::{BackendRequest, Device};
use crate::cache::{Counters, IllumCache};
use crate::context::VolumeContext;
use crate::frames::Frames;
use crate::pass::{Illum, PassKey, PassKind};
use crate::passes::dao::{DaoCache, DaoModulation, Precomputed};
use crate::passes::{self, PassBackends};
use crate::view::View;
use crate::{EngineError, Result};
use lumivol_core::multires::LodIllum;
use lumivol_core::progress::Progress;
use lumivol_core::render::Image;
use lumivol_core::Volume;
use std::sync::Arc;
use std::time::Instant;

/// How a session runs its work.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct SessionOptions {
    /// Where frames are rendered.
    pub backend: BackendRequest,
    /// Where the LAO and GLP passes run.
    pub passes: PassBackends,
    /// Where DAO's preprocessing is cached.
    pub dao_cache: DaoCache,
}

/// One pass of the last [`Session::prepare`]: what it was, how long it took, whether it came
/// from the cache, and where it ran.
#[derive(Debug, Clone, PartialEq)]
pub struct PassRun {
    /// The pass.
    pub kind: PassKind,
    /// Milliseconds (≈ 0 from the cache).
    pub ms: f64,
    /// True if the result was kept from before (or, for DAO's preprocessing, read from its
    /// cache file).
    pub cached: bool,
    /// Where it ran.
    pub device: Device,
}

/// The engine's session (see the module documentation).
pub struct Session {
    options: SessionOptions,
    ctx: Option<Arc<VolumeContext>>,
    frames: Option<Frames>,
    cache: IllumCache,
    combined: Option<((PassKey, Option<PassKey>), Illum)>,
    dao: Option<(PassKey, Precomputed)>,
    /// LAO on the blocks of a multiresolution view: its pass key, the atlas generation, the
    /// values.
    block_illum: Option<(PassKey, u64, Arc<Vec<f32>>)>,
    counters: Counters,
    runs: Vec<PassRun>,
    notes: Vec<String>,
}

impl Session {
    /// A session without a volume yet.
    pub fn new(options: SessionOptions) -> Session {
        Session {
            options,
            ctx: None,
            frames: None,
            cache: IllumCache::default(),
            combined: None,
            dao: None,
            block_illum: None,
            counters: Counters::default(),
            runs: Vec::new(),
            notes: Vec::new(),
        }
    }

    /// A session over `volume` (see [`Session::open`]).
    pub fn with_volume(options: SessionOptions, volume: Arc<Volume>) -> Result<Session> {
        let mut s = Session::new(options);
        s.open(volume)?;
        Ok(s)
    }

    /// Makes `volume` the session's: a new context (brick grid and τ tables built on first
    /// use), the renderer the policy chooses (uploading it to a GPU), every kept result
    /// dropped.
    pub fn open(&mut self, volume: Arc<Volume>) -> Result<()> {
        // One device for the session: the next volume goes to the device the last one used.
        let gpu = self.ctx.as_ref().and_then(|c| c.opened_gpu());
        let ctx = VolumeContext::with_gpu(volume, gpu);
        self.frames = None;
        self.frames = Some(Frames::open(&ctx, self.options.backend)?);
        self.ctx = Some(ctx);
        self.cache.clear();
        self.combined = None;
        self.dao = None;
        self.block_illum = None;
        Ok(())
    }

    /// The volume's context.
    pub fn context(&self) -> Result<&Arc<VolumeContext>> {
        self.ctx.as_ref().ok_or_else(|| EngineError::Usage("no volume opened".into()))
    }

    /// The volume.
    pub fn volume(&self) -> Result<&Arc<Volume>> {
        Ok(self.context()?.volume())
    }

    fn frames(&mut self) -> Result<&mut Frames> {
        self.frames.as_mut().ok_or_else(|| EngineError::Usage("no volume opened".into()))
    }

    /// The options.
    pub fn options(&self) -> &SessionOptions {
        &self.options
    }

    /// Computes (or finds kept) every illumination volume `view` samples, and hands the
    /// result and τ to the renderer. [`Session::runs`] then says what ran.
    pub fn prepare(&mut self, view: &View, progress: &dyn Progress) -> Result<()> {
        view.validate()?;
        self.runs.clear();
        let on_blocks =
            view.lod.is_some_and(|l| l.illumination == LodIllum::Blocks) && !view.passes().is_empty();
        let illum = if on_blocks { None } else { self.illumination(view, progress)? };
        let frames = self.frames()?;
        frames.set_transfer_function(&view.tf);
        frames.set_illumination(illum);
        frames.set_lod(view.lod);
        let blocks = if on_blocks { Some(self.block_illumination(view, progress)?) } else { None };
        self.frames()?.set_block_illumination(blocks);
        Ok(())
    }

    /// A multiresolution view's LAO run on its blocks (`LodIllum::Blocks`), kept while τ, the
    /// pass's parameters and the level selection stay: a camera move reruns nothing, a budget
    /// change that changes levels runs it again.
    fn block_illumination(&mut self, view: &View, progress: &dyn Progress) -> Result<(u64, Arc<Vec<f32>>)> {
        if view.passes() != [PassKind::Lao] {
            return Err(EngineError::Usage(format!(
                "{} shading does not sample illumination on blocks (the LAO shadings do): use --lod-illum full",
                view.params.shading
            )));
        }
        let key = self.key(PassKind::Lao, view)?;
        let lut = self.frames()?.prepare_lod(progress)?;
        let no_lod = || EngineError::Usage("no level of detail".into());
        let gen = self.frames()?.lod_state().ok_or_else(no_lod)?.generation();
        if let Some((k, g, v)) = &self.block_illum {
            if *k == key && *g == gen {
                let v = v.clone();
                self.runs.push(PassRun { kind: PassKind::Lao, ms: 0.0, cached: true, device: Device::Cpu });
                return Ok((gen, v));
            }
        }
        let t = Instant::now();
        let state = self.frames()?.lod_state().ok_or_else(no_lod)?;
        let v = Arc::new(state.illumination_blocks(PassKind::Lao, &lut, &view.illum, progress)?);
        let ms = t.elapsed().as_secs_f64() * 1e3;
        self.counters.count(PassKind::Lao);
        self.counters.lod_block_passes += 1;
        self.runs.push(PassRun { kind: PassKind::Lao, ms, cached: false, device: Device::Cpu });
        self.block_illum = Some((key, gen, v.clone()));
        Ok((gen, v))
    }

    /// Renders `view`: [`Session::prepare`], then the frame. A camera move between two calls
    /// recomputes nothing.
    pub fn render(&mut self, view: &View, progress: &dyn Progress) -> Result<Image> {
        self.prepare(view, progress)?;
        let before = self.frames()?.illum_uploads();
        let img = self.frames()?.render(&view.camera, &view.params, progress)?;
        let after = self.frames()?.illum_uploads();
        self.counters.illum_uploads += after - before;
        Ok(img)
    }

    /// The illumination volume `view`'s shading samples (`None` for the local shadings and
    /// MIP), from the cache or computed.
    pub fn illumination(&mut self, view: &View, progress: &dyn Progress) -> Result<Option<Illum>> {
        let kinds = view.passes();
        match kinds.first() {
            None => Ok(None),
            Some(PassKind::GlpLight) => {
                let (light_key, light) = self.pass(PassKind::GlpLight, view, progress)?;
                let ambient = match kinds.get(1) {
                    Some(PassKind::Lao) => Some(self.pass(PassKind::Lao, view, progress)?),
                    _ => None,
                };
                let key = (light_key, ambient.as_ref().map(|a| a.0));
                if let Some((k, v)) = &self.combined {
                    if *k == key {
                        return Ok(Some(v.clone()));
                    }
                }
                let ctx = self.context()?.clone();
                let v = passes::glp::global_ambient(&ctx, ambient.as_ref().map(|a| &a.1), &light)?;
                self.counters.glp_combine += 1;
                self.combined = Some((key, v.clone()));
                Ok(Some(v))
            }
            Some(PassKind::DaoPrecompute) => Ok(Some(self.pass(PassKind::Dao, view, progress)?.1)),
            Some(&k) => Ok(Some(self.pass(k, view, progress)?.1)),
        }
    }

    /// The key of pass `kind` for `view` ([`View::key`]).
    pub fn key(&self, kind: PassKind, view: &View) -> Result<PassKey> {
        Ok(view.key(kind, self.context()?))
    }

    /// The result of pass `kind` for `view` with its key: kept, or computed now (on the backend
    /// the options and the policy name; DAO's modulation after its preprocessing).
    pub fn pass(&mut self, kind: PassKind, view: &View, progress: &dyn Progress) -> Result<(PassKey, Illum)> {
        let key = self.key(kind, view)?;
        if let Some(v) = self.cache.get(&key) {
            let device = if matches!(v, Illum::Gpu(_)) { Device::Gpu } else { Device::Cpu };
            self.runs.push(PassRun { kind, ms: 0.0, cached: true, device });
            return Ok((key, v));
        }
        let ctx = self.context()?.clone();
        // DAO's preprocessing is a run of its own (timed and counted apart).
        let pre = match kind {
            PassKind::Dao | PassKind::DaoPrecompute => Some(self.dao_precompute(view, progress)?),
            _ => None,
        };
        let t = Instant::now();
        let lut = ctx.lut(&view.tf)?;
        let (mut pass, reason) = match (kind, pre) {
            (_, Some(pre)) => {
                let p: Box<dyn crate::pass::IllumPass> =
                    Box::new(DaoModulation::new(pre.precomp, &lut, view.illum.dao.bleeding));
                (p, None)
            }
            (_, None) => {
                passes::make(kind, &ctx, &lut, &view.pass_params(), self.options.passes.request(kind))?
            }
        };
        if let Some(r) = reason {
            self.note(r);
        }
        let device = pass.device();
        let v = pass.run(progress)?;
        self.counters.count(pass.kind());
        self.cache.insert(key, v.clone());
        self.runs.push(PassRun {
            kind: pass.kind(),
            ms: t.elapsed().as_secs_f64() * 1e3,
            cached: false,
            device,
        });
        Ok((key, v))
    }

    /// DAO's preprocessing for `view` (β aside): kept, or read from its cache file, or
    /// computed.
    pub fn dao_precompute(&mut self, view: &View, progress: &dyn Progress) -> Result<Precomputed> {
        let key = self.key(PassKind::DaoPrecompute, view)?;
        if let Some((k, p)) = &self.dao {
            if *k == key {
                self.runs.push(PassRun {
                    kind: PassKind::DaoPrecompute,
                    ms: 0.0,
                    cached: true,
                    device: Device::Cpu,
                });
                return Ok(p.clone());
            }
        }
        let ctx = self.context()?.clone();
        let t = Instant::now();
        let mut warnings = Vec::new();
        let pre = passes::dao::precompute(
            &ctx,
            &view.illum.dao,
            &view.params.clip,
            &self.options.dao_cache,
            progress,
            &mut |w| warnings.push(w),
        )?;
        for w in warnings {
            self.note(w);
        }
        self.counters.count(PassKind::DaoPrecompute);
        self.runs.push(PassRun {
            kind: PassKind::DaoPrecompute,
            ms: t.elapsed().as_secs_f64() * 1e3,
            cached: pre.cached,
            device: Device::Cpu,
        });
        self.dao = Some((key, pre.clone()));
        Ok(pre)
    }

    fn note(&mut self, n: String) {
        if !self.notes.contains(&n) {
            self.notes.push(n);
        }
    }

    /// The passes of the last [`Session::prepare`] (or [`Session::pass`]), in order.
    pub fn runs(&self) -> &[PassRun] {
        &self.runs
    }

    /// What ran since the session began (the device's counters since it was opened).
    pub fn counters(&self) -> Counters {
        let mut c = self.counters;
        c.lut_bakes = self.ctx.as_ref().map_or(0, |x| x.lut_bakes());
        if let Some(x) = &self.ctx {
            [c.multires_builds, c.lod_selections, c.lod_blocks_repacked] = x.lod_counts();
        }
        c.lod_atlas_bytes_uploaded = self.frames.as_ref().map_or(0, |f| f.lod_bytes_uploaded());
        if let Some(g) = self.ctx.as_ref().and_then(|x| x.opened_gpu()) {
            c.gpu_bytes_read_back = g.bytes_read_back();
            c.gpu_volume_uploads = g.volume_uploads();
        }
        c
    }

    /// Notes for the user gathered so far (where `auto` put a pass and why, a DAO cache that
    /// could not be used), each once; taking them empties the list.
    pub fn take_notes(&mut self) -> Vec<String> {
        std::mem::take(&mut self.notes)
    }

    /// The renderer that drew the last frame.
    pub fn renderer_name(&self) -> String {
        self.frames.as_ref().map_or_else(|| "none".into(), |f| f.name())
    }

    /// Why `auto` chose the renderer it chose, if it did.
    pub fn backend_reason(&self) -> Option<String> {
        self.frames.as_ref().and_then(|f| f.reason().map(String::from))
    }

    /// Where the last frame was drawn.
    pub fn device(&self) -> Option<Device> {
        self.frames.as_ref().map(|f| f.device())
    }

    /// Samples the last CPU frame reconstructed.
    pub fn samples(&self) -> Option<u64> {
        self.frames.as_ref().and_then(|f| f.samples())
    }

    /// Fraction of bricks τ leaves non-empty.
    pub fn occupied_fraction(&self) -> f64 {
        self.frames.as_ref().map_or(0.0, |f| f.occupied_fraction())
    }

    /// The level of detail of the last multiresolution frame (blocks per level, reduction,
    /// selection and packing times).
    pub fn lod_report(&self) -> Option<crate::lod::LodReport> {
        self.frames.as_ref().and_then(|f| f.lod_report())
    }

    /// Builds what the first frame would otherwise build (the CPU's normal volume), so a
    /// frame's time is its ray casting alone.
    pub fn prepare_renderer(&mut self, view: &View) -> Result<()> {
        let f = self.frames()?;
        f.set_transfer_function(&view.tf);
        f.prepare(&view.params)
    }

    /// Runs pass `kind` (LAO or GLP's light) on `view`'s multiresolution volume: the blocks
    /// selected for its τ and budget, each at its level ([`crate::lod::BlockIllum`]).
    pub fn lod_pass(
        &mut self,
        kind: PassKind,
        view: &View,
        progress: &dyn Progress,
    ) -> Result<crate::lod::BlockIllum> {
        view.validate()?;
        if view.lod.is_none() {
            return Err(EngineError::Usage(
                "a pass on the multiresolution volume needs a level of detail".into(),
            ));
        }
        self.prepare_lod(view, progress)?;
        let lut = self.context()?.lut(&view.tf)?;
        let state =
            self.frames()?.lod_state().ok_or_else(|| EngineError::Usage("no level of detail".into()))?;
        state.illumination(kind, &lut, &view.illum, progress)
    }

    /// For a multiresolution view, builds the blocked volume (once per block size, with
    /// progress), selects the levels for τ and the budget and packs them, so a frame's time is
    /// its rays alone. Nothing for a full-resolution view.
    pub fn prepare_lod(&mut self, view: &View, progress: &dyn Progress) -> Result<()> {
        let f = self.frames()?;
        f.set_transfer_function(&view.tf);
        f.set_lod(view.lod);
        f.prepare_lod(progress).map(|_| ())
    }
}
