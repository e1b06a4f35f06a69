//! Volumes larger than memory (`lumivol_core::multires::stream`): a [`Streamed`] session owns
//! a [`StreamedVolume`] (the base level, the block cache under the memory budget), τ, the level
//! selection it makes, the atlas packed from the blocks held now and the ray caster (CPU or
//! GPU), so every front end asks it for frames and for refinement alike.
//!
//! ```text
//! open ─▶ base level read, statistics ─▶ select (τ, budget ≤ cache) ─▶ plan (wanted, missing)
//!   frame ◀─ atlas of the blocks held now ◀─ snapshot ◀─ fetch (parallel, cancellable) ◀─┘
//! ```
//!
//! Invalidated by: τ or the level-of-detail budget (reselect, replan; the cache is kept, so a
//! τ change reads only the blocks it newly wants); the camera reorders the plan only; a fetch
//! updates the atlas in place (the blocks whose level changed).

use crate::backend::{self, BackendRequest, Device};
use crate::context::{hash_of, TfKey};
use crate::{EngineError, Result};
use lumivol_core::camera::Camera;
use lumivol_core::illum::lao::LaoParams;
use lumivol_core::multires::select::{lab_table, level_errors};
use lumivol_core::multires::stream::{
    BlockKey, BlockSource, FetchReport, StatsMap, StreamCounters, StreamedVolume,
};
use lumivol_core::multires::{
    select, Atlas, BlockSize, Interblock, LodBudget, LodParams, Selection, MAX_LEVELS,
};
use lumivol_core::progress::Progress;
use lumivol_core::render::Shading;
use lumivol_core::render::{Image, RenderParams};
use lumivol_core::tf::{TfLut, TransferFunction};
use lumivol_core::CoreError;
use lumivol_gpu::{GpuContext, GpuMultires};
use rayon::prelude::*;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// What LAO on the packed blocks was computed for: (atlas generation, τ, parameters' hash).
type BlockLaoKey = (u64, TfKey, u64);

/// What [`Streamed::render_complete`] calls with each progressive picture.
pub type OnPicture<'a> = &'a mut dyn FnMut(&Image, &StreamReport) -> Result<()>;

/// The level selection for one τ and budget, with the errors the plan orders by.
struct Wanted {
    key: (TfKey, LodBudget),
    selection: Selection,
    errors: Vec<[f32; MAX_LEVELS]>,
}

/// The atlas of the blocks held at one snapshot, and the selection it packs.
struct Packed {
    selection: Selection,
    atlas: Atlas,
    mr: Arc<lumivol_core::multires::MultiresVolume>,
    generation: u64,
}

/// Where a streamed picture stands, for a terminal, the viewer and tests.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamReport {
    /// The memory counters (resident bytes never exceed the budget).
    pub counters: StreamCounters,
    /// Blocks the selection wants that are not held yet.
    pub missing: usize,
    /// Blocks drawn at their selected level.
    pub complete_blocks: usize,
    /// Non-empty blocks.
    pub blocks: usize,
    /// The level every block is held at from the open.
    pub base: usize,
    /// Atlas bytes of the selection wanted.
    pub atlas_bytes: u64,
    /// The mean ΔE (CIELAB, per voxel) the selection wants and the one drawn now.
    pub wanted_delta_e: f64,
    /// The same, of the blocks held now.
    pub drawn_delta_e: f64,
    /// Where the last frame was drawn.
    pub device: Device,
    /// Notes for the user: the source's warnings, a budget limited to the cache.
    pub notes: Vec<String>,
}

impl StreamReport {
    /// True when every wanted block is drawn at its selected level.
    pub fn is_complete(&self) -> bool {
        self.missing == 0
    }

    /// One line for a terminal.
    pub fn line(&self) -> String {
        let c = &self.counters;
        format!(
            "streamed: {}/{} blocks at their level ({} missing), base level {}, {:.1} of {:.1} MiB resident \
             (peak {:.1}), {} blocks read, {} evicted, {} failed, mean ΔE {:.3} (wanted {:.3})",
            self.complete_blocks,
            self.blocks,
            self.missing,
            self.base,
            c.resident_bytes as f64 / 1048576.0,
            c.budget_bytes as f64 / 1048576.0,
            c.peak_bytes as f64 / 1048576.0,
            c.blocks_read,
            c.evicted,
            c.failed,
            self.drawn_delta_e,
            self.wanted_delta_e
        )
    }
}

/// What one [`Streamed::refine`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Refined {
    /// The reads.
    pub fetch: FetchReport,
    /// Blocks still missing after it.
    pub remaining: usize,
    /// Milliseconds it took.
    pub ms: f64,
}

/// MIP, MinIP and average read every sample along the ray, empty space too, which a
/// streamed volume does not keep.
fn refuse_projection(params: &RenderParams) -> Result<()> {
    if params.mode.is_projection() {
        return Err(EngineError::Usage(format!(
            "--mode {}: a streamed volume keeps no samples of empty space, which this projection reads",
            params.mode.name()
        )));
    }
    Ok(())
}

/// A session on a streamed volume: the engine's front door for data larger than memory.
pub struct Streamed {
    sv: Arc<StreamedVolume>,
    tf: TransferFunction,
    lut: Option<(TfKey, Arc<TfLut>)>,
    lod: LodParams,
    backend: BackendRequest,
    wanted: Option<Wanted>,
    packed: Option<Packed>,
    gpu: Option<(GpuContext, GpuMultires, u64)>,
    device: Device,
    notes: Vec<String>,
    lao: LaoParams,
    /// Atlases packed or updated so far: the generation of the newest.
    generations: u64,
    /// LAO on the packed blocks, for (atlas generation, τ, parameters).
    block_lao: Option<(BlockLaoKey, Arc<Vec<f32>>)>,
}

impl Streamed {
    /// Opens `source` under `memory` bytes in blocks of `block` (reads the base level) with τ
    /// `tf` and the level of detail `lod` (its budget is the atlas's, at most the cache).
    pub fn open(
        source: Arc<dyn BlockSource>,
        memory: u64,
        block: BlockSize,
        tf: TransferFunction,
        lod: LodParams,
        progress: &dyn Progress,
    ) -> Result<Streamed> {
        lod.validate()?;
        let par: &StatsMap = &|n, f| (0..n).into_par_iter().map(f).collect();
        let sv = Arc::new(StreamedVolume::open_with(source, block, memory, progress, par)?);
        Ok(Streamed {
            sv,
            tf,
            lut: None,
            lod: LodParams { block, ..lod },
            backend: BackendRequest::Cpu,
            wanted: None,
            packed: None,
            gpu: None,
            device: Device::Cpu,
            notes: Vec::new(),
            lao: LaoParams::default(),
            generations: 0,
            block_lao: None,
        })
    }

    /// The streamed volume (its info, layout, counters).
    pub fn volume(&self) -> &Arc<StreamedVolume> {
        &self.sv
    }

    /// The selection wanted for τ and the budget (made on first use).
    pub fn selection(&mut self) -> Result<&Selection> {
        Ok(&self.wanted()?.selection)
    }

    /// Where the last frame was drawn.
    pub fn device(&self) -> Device {
        self.device
    }

    /// Sets τ: the next frame reselects (the cache is kept).
    pub fn set_transfer_function(&mut self, tf: TransferFunction) {
        self.tf = tf;
    }

    /// Sets the level of detail (its block size stays the one opened with).
    pub fn set_lod(&mut self, lod: LodParams) -> Result<()> {
        lod.validate()?;
        if lod.interblock == Interblock::Padded {
            return Err(EngineError::Usage(
                "a streamed volume draws with --interblock blend or baked (padded reads neighbours not held)"
                    .into(),
            ));
        }
        self.lod = LodParams { block: self.sv.block_size(), ..lod };
        Ok(())
    }

    /// LAO's parameters for the LAO shadings, which sample LAO run on the packed blocks
    /// (Hernell 2007 on Ljung's blocks, `lumivol_cpu::multires::lao_blocks`): computed again
    /// when the blocks held, τ or these change, never for a camera move.
    pub fn set_lao(&mut self, lao: LaoParams) {
        self.lao = lao;
    }

    /// Where frames are drawn (`auto`: a hardware GPU, else the CPU).
    pub fn set_backend(&mut self, backend: BackendRequest) {
        self.backend = backend;
    }

    fn lut(&mut self) -> Result<Arc<TfLut>> {
        let key = TfKey::of(&self.tf);
        if let Some((k, l)) = &self.lut {
            if *k == key {
                return Ok(l.clone());
            }
        }
        let lut = Arc::new(TfLut::for_info(&self.tf, self.sv.info())?);
        self.lut = Some((key, lut.clone()));
        Ok(lut)
    }

    /// The atlas budget: the level of detail's, at most what the cache holds.
    fn budget(&mut self) -> LodBudget {
        let cache = self.sv.cache_budget();
        let full = self.sv.layout().full_voxels();
        let asked = self.lod.budget.samples(full).saturating_mul(4);
        if asked > cache {
            let note = format!(
                "the atlas budget is limited to the block cache, {:.1} MiB: raise --memory for more detail",
                cache as f64 / 1048576.0
            );
            if !self.notes.contains(&note) && self.lod.budget != LodBudget::Unlimited {
                self.notes.push(note);
            }
            LodBudget::Bytes(cache)
        } else {
            self.lod.budget
        }
    }

    /// The selection for τ and the budget (made again only when either changed).
    fn wanted(&mut self) -> Result<&Wanted> {
        let lut = self.lut()?;
        let budget = self.budget();
        let key = (TfKey::of(&self.tf), budget);
        if self.wanted.as_ref().is_none_or(|w| w.key != key) {
            let sk = self.sv.skeleton()?;
            let selection = select(&sk, &lut, budget, self.lod.interblock)?;
            let (errors, _) = level_errors(&sk, &lut, &lab_table(&lut));
            self.wanted = Some(Wanted { key, selection, errors });
        }
        self.wanted.as_ref().ok_or_else(|| EngineError::Usage("no selection".into()))
    }

    /// The blocks wanted and not held, most wanted first for `camera`: by the τ error their
    /// level removes, times the view's weight of the block: one over one plus its distance
    /// from the eye in blocks, and a tenth of that when its centre lies outside the picture
    /// (with a margin of a fifth of the picture).
    pub fn plan(&mut self, camera: Option<&Camera>) -> Result<Vec<BlockKey>> {
        let sv = self.sv.clone();
        let (lay, geo) = (*sv.layout(), sv.info().geometry);
        let rays = camera.map(|c| c.rays(100, 100));
        let weight = |b: usize| -> f32 {
            let Some(r) = &rays else { return 1.0 };
            let bs = lay.block as f64;
            let c = glam::DVec3::from_array(lay.coords(b).map(|c| (c as f64 + 0.5) * bs - 0.5));
            let seen = r
                .pixel_of(geo.index_to_world(c))
                .is_some_and(|(x, y)| (-20.0..120.0).contains(&x) && (-20.0..120.0).contains(&y));
            let dist = (c - geo.world_to_index(r.eye)).length() / bs;
            (if seen { 1.0 } else { 0.1 }) / (1.0 + dist as f32)
        };
        let w = self.wanted()?;
        Ok(sv.plan(&w.selection, &w.errors, Some(&weight)))
    }

    /// Reads up to `max_blocks` of the plan (in parallel, cancellable; what was read stays).
    pub fn refine(
        &mut self,
        camera: Option<&Camera>,
        max_blocks: usize,
        progress: &dyn Progress,
    ) -> Result<Refined> {
        let t = Instant::now();
        let plan = self.plan(camera)?;
        let take = &plan[..plan.len().min(max_blocks)];
        progress.start("blocks", take.len() as u64);
        let report = Mutex::new(FetchReport::default());
        let sv = &self.sv;
        // The blocks one read serves together (a store's chunk), in the plan's order.
        let mut groups: Vec<Vec<BlockKey>> = Vec::new();
        let mut index = std::collections::HashMap::new();
        for &k in take {
            let g = *index.entry(sv.group_of(k)).or_insert_with(|| {
                groups.push(Vec::new());
                groups.len() - 1
            });
            groups[g].push(k);
        }
        groups.par_iter().try_for_each(|keys| {
            if progress.cancelled() {
                return Err(CoreError::Cancelled);
            }
            let got = sv.fetch_group(keys);
            let mut r = report.lock().unwrap_or_else(|e| e.into_inner());
            for (&k, g) in keys.iter().zip(got) {
                r.add(k, g);
            }
            drop(r);
            progress.advance(keys.len() as u64);
            Ok(())
        })?;
        progress.finish();
        let fetch = report.into_inner().unwrap_or_else(|e| e.into_inner());
        let remaining = self.plan(camera)?.len();
        Ok(Refined { fetch, remaining, ms: t.elapsed().as_secs_f64() * 1e3 })
    }

    /// The atlas of the blocks held now (packed anew, or updated in place where levels
    /// changed).
    fn pack(&mut self) -> Result<()> {
        let interblock = self.lod.interblock;
        let sv = self.sv.clone();
        let w = self.wanted()?;
        let (mr, levels) = sv.snapshot(&w.selection.levels)?;
        let selection = w.selection.with_levels(levels, &mr, interblock, &w.errors)?;
        let mr = Arc::new(mr);
        match self.packed.take() {
            Some(p) if p.atlas.layout() == interblock && p.selection == selection => {
                self.packed = Some(p);
            }
            Some(mut p) if p.atlas.layout() == interblock => {
                let up = p.atlas.update(&mr, &selection)?;
                self.generations += 1;
                let generation = self.generations;
                if let Some((_, g, gen)) = &mut self.gpu {
                    if *gen + 1 == generation {
                        g.update(&p.atlas, &up)?;
                        *gen = generation;
                    }
                }
                self.packed = Some(Packed { selection, atlas: p.atlas, mr, generation });
            }
            _ => {
                let atlas = Atlas::new(&mr, &selection, interblock)?;
                self.gpu = None;
                self.generations += 1;
                self.packed = Some(Packed { selection, atlas, mr, generation: self.generations });
            }
        }
        Ok(())
    }

    /// A frame of the blocks held now (step 3): at once, coarse where blocks are missing.
    pub fn render(
        &mut self,
        camera: &Camera,
        params: &RenderParams,
        progress: &dyn Progress,
    ) -> Result<Image> {
        refuse_projection(params)?;
        let lao = matches!(params.shading, Shading::Lao | Shading::LaoDiffuse | Shading::LaoPhong);
        if params.shading.needs_illumination() && !lao {
            return Err(EngineError::Usage(format!(
                "{} shading is not built for a streamed volume (local shading and the LAO shadings are)",
                params.shading
            )));
        }
        let lut = self.lut()?;
        self.pack()?;
        if lao && self.backend == BackendRequest::Gpu {
            return Err(EngineError::Usage(
                "the GPU's multiresolution caster samples no illumination on blocks: use --backend cpu"
                    .into(),
            ));
        }
        let choice = backend::choose(self.backend, "the streamed frame", backend::adapter());
        if choice.device == Device::Gpu && !lao {
            match self.render_gpu(&lut, camera, params, progress) {
                Ok(img) => {
                    self.device = Device::Gpu;
                    return Ok(img);
                }
                Err(e) if self.backend == BackendRequest::Gpu => return Err(e),
                Err(e) => self.notes.push(backend::fallback_reason("the streamed frame", &e)),
            }
        }
        let occlusion = if lao { Some(self.block_lao(&lut, progress)?) } else { None };
        let p = self.packed.as_ref().ok_or_else(|| EngineError::Usage("nothing packed".into()))?;
        let scene = lumivol_cpu::multires::MultiresScene {
            volume: &p.mr,
            atlas: &p.atlas,
            lut: &lut,
            illum: occlusion.as_deref().map(|v| lumivol_cpu::multires::MultiresIllum::Blocks(v)),
            adaptive: self.lod.adaptive,
            overlay: self.lod.overlay,
        };
        let (img, _) = lumivol_cpu::multires::render(&scene, camera, params, progress)?;
        self.device = Device::Cpu;
        Ok(img)
    }

    /// LAO on the packed blocks, kept while they, τ and the parameters stay.
    fn block_lao(&mut self, lut: &TfLut, progress: &dyn Progress) -> Result<Arc<Vec<f32>>> {
        let p = self.packed.as_ref().ok_or_else(|| EngineError::Usage("nothing packed".into()))?;
        let key = (p.generation, TfKey::of(&self.tf), hash_of(&self.lao));
        if let Some((k, v)) = &self.block_lao {
            if *k == key {
                return Ok(v.clone());
            }
        }
        let v = Arc::new(lumivol_cpu::multires::lao_blocks(&p.mr, &p.atlas, lut, &self.lao, progress)?);
        self.block_lao = Some((key, v.clone()));
        Ok(v)
    }

    fn render_gpu(
        &mut self,
        lut: &TfLut,
        camera: &Camera,
        p: &RenderParams,
        progress: &dyn Progress,
    ) -> Result<Image> {
        GpuMultires::supports(&self.lod)?;
        let packed = self.packed.as_ref().ok_or_else(|| EngineError::Usage("nothing packed".into()))?;
        let fresh = !matches!(&self.gpu, Some((_, _, g)) if *g == packed.generation);
        if fresh {
            let ctx = match self.gpu.take() {
                Some((c, _, _)) => c,
                None => GpuContext::open().map_err(|e| EngineError::GpuUnavailable(e.to_string()))?,
            };
            let r = GpuMultires::new(&ctx, &packed.mr, &packed.atlas)?;
            self.gpu = Some((ctx, r, packed.generation));
        }
        let (_, g, _) = self.gpu.as_mut().ok_or_else(|| EngineError::Usage("no GPU atlas".into()))?;
        Ok(g.render(lut, camera, p, self.lod.adaptive, progress)?)
    }

    /// The preview: every block two levels above the base (at most the coarsest), packed
    /// apart from the frame's atlas and drawn on the CPU with local shading and without
    /// empty-space skipping: the picture before the base level's, a few times cheaper to draw
    /// (its adaptive step is 4× longer).
    pub fn render_preview(
        &mut self,
        camera: &Camera,
        params: &RenderParams,
        progress: &dyn Progress,
    ) -> Result<Image> {
        refuse_projection(params)?;
        let lut = self.lut()?;
        let interblock = self.lod.interblock;
        let sv = self.sv.clone();
        let level = (sv.base() + 2).min(sv.layout().levels - 1) as u8;
        let w = self.wanted()?;
        let mr = sv.skeleton()?;
        let levels = w.selection.levels.iter().map(|&l| l.max(level)).collect();
        let selection = w.selection.with_levels(levels, &mr, interblock, &w.errors)?;
        let atlas = Atlas::new(&mr, &selection, interblock)?;
        let scene = lumivol_cpu::multires::MultiresScene {
            volume: &mr,
            atlas: &atlas,
            lut: &lut,
            illum: None,
            adaptive: self.lod.adaptive,
            overlay: self.lod.overlay,
        };
        // Local shading, and no empty-space skipping: at these levels the rays meet nearly
        // every block, and classifying their cells costs more than skipping them saves
        // (measured on the 32 GiB store: 1.0 s against 2.5 s at 512²).
        let shading = if params.shading.needs_illumination() { Shading::Phong } else { params.shading };
        let local = RenderParams { shading, empty_space_skipping: false, ..*params };
        Ok(lumivol_cpu::multires::render(&scene, camera, &local, progress)?.0)
    }

    /// Reads every missing block, `batch` at a time, drawing a frame after each batch when
    /// `frames` is given (the progressive pictures), then the complete frame.
    pub fn render_complete(
        &mut self,
        camera: &Camera,
        params: &RenderParams,
        batch: usize,
        progress: &dyn Progress,
        mut frames: Option<OnPicture<'_>>,
    ) -> Result<Image> {
        loop {
            if let Some(f) = frames.as_deref_mut() {
                let img = self.render(camera, params, progress)?;
                f(&img, &self.report()?)?;
            }
            let r = self.refine(Some(camera), batch.max(1), progress)?;
            if r.remaining == 0 || r.fetch.read == 0 {
                break;
            }
        }
        self.render(camera, params, progress)
    }

    /// Where the picture stands.
    pub fn report(&mut self) -> Result<StreamReport> {
        let missing = self.plan(None)?.len();
        let sv = self.sv.clone();
        let mut notes = sv.warnings();
        notes.extend(self.notes.iter().cloned());
        let device = self.device;
        let w = self.wanted()?;
        let (_, held) = sv.snapshot(&w.selection.levels)?;
        let sel = &w.selection;
        let blocks = sel.empty.iter().filter(|&&e| !e).count();
        let complete_blocks = (0..held.len()).filter(|&b| !sel.empty[b] && held[b] == sel.levels[b]).count();
        let voxels = sv.layout().dims.iter().product::<usize>() as f64;
        let drawn: f64 =
            (0..held.len()).filter(|&b| !sel.empty[b]).map(|b| w.errors[b][held[b] as usize] as f64).sum();
        Ok(StreamReport {
            counters: sv.counters(),
            missing,
            complete_blocks,
            blocks,
            base: sv.base(),
            atlas_bytes: sel.bytes(),
            wanted_delta_e: sel.mean_delta_e,
            drawn_delta_e: drawn / voxels,
            device,
            notes,
        })
    }
}
