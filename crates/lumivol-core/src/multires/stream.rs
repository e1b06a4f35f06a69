//! Volumes larger than memory: a multiresolution volume whose blocks are read on demand from a
//! [`BlockSource`] (an OME-Zarr pyramid in `lumivol-zarr`, a volume in memory for tests) into
//! a least-recently-used cache under a host-memory budget (TECHNIQUES.md §4, "out-of-core";
//! BigVolumeViewer's and neuroglancer's block caches, on Ljung's flat blocks).
//!
//! Step 1, open ([`StreamedVolume::open`]): every block is read at a base level `b₀`, the
//! finest whose blocks together take at most a quarter of the budget, and kept; the coarser
//! levels follow by 2×2×2 averaging, as [`super::build_block`] makes them. The block statistics
//! of τ-based selection (Ljung 2004) are estimated from the base samples: the range and the
//! histogram of the base samples (each weighted by the voxels it covers), the RMS deviation of
//! the levels above the base exactly from them, and below it extrapolated (halving per finer
//! level, the rate of smooth data; 0 at level 0). So a feature thinner than 2^b₀ voxels
//! weighs less in the selection than it would in memory, and a block whose base samples τ
//! maps to α = 0 is skipped as transparent.
//!
//! Step 2, select: the selection of the in-memory path ([`super::select`]) runs on those
//! statistics, under an atlas budget no larger than the cache ([`StreamedVolume::cache_budget`]).
//!
//! Step 3, the picture at once ([`StreamedVolume::snapshot`]): each block at the finest level
//! it holds between its selected level and the base; a frame of that is drawn now.
//!
//! Step 4, refine ([`StreamedVolume::plan`], [`StreamedVolume::fetch`]): the blocks the
//! selection wants and the cache lacks are read, in parallel and cancellable, most wanted first
//! (the τ error their level removes, times the view's weight of the block: the engine's, from
//! whether the camera sees it and how near it is), and the snapshot is taken again, until none is missing: then it is the selection
//! itself, the picture the in-memory path draws of the same blocks.
//!
//! Resident bytes (the base, the statistics, the cache and the atlas packed from it) never
//! exceed the budget: the base takes at most a quarter, the cache half of the rest and evicts
//! its least recently used blocks first ([`StreamCounters::peak_bytes`] shows it), the atlas is
//! at most the cache.
//! Invalidated by: data (reopen); τ or budget reselects and replans; the camera reorders the
//! plan only.

use super::{BlockLayout, BlockSize, BlockStats, MultiresVolume, Selection, HIST_BINS, MAX_LEVELS};
use crate::progress::Progress;
use crate::volume::{Range, Volume, VolumeInfo};
use crate::{CoreError, Result};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};

/// Where a streamed volume's blocks come from.
pub trait BlockSource: Send + Sync {
    /// The volume without its voxels (its raw range is not read: the open sets it from
    /// [`BlockSource::raw_range_hint`] and the base samples).
    fn info(&self) -> &VolumeInfo;

    /// Block `b` of `layout` at level `l`: `(B >> l)³` samples, x fastest, each the mean of the
    /// `2ˡ`-voxel cell it covers, clamped at the far faces as [`super::build_block`] clamps.
    fn read_block(&self, layout: &BlockLayout, b: usize, l: usize) -> Result<Vec<f32>>;

    /// Every block at level `l`, block `b` at `b·s³` (what the open reads). The default reads
    /// block by block; a source that reads a level whole is faster.
    fn read_level(&self, layout: &BlockLayout, l: usize, progress: &dyn Progress) -> Result<Vec<f32>> {
        let n = layout.samples3(l);
        let mut out = Vec::with_capacity(layout.block_count() * n);
        for b in 0..layout.block_count() {
            if progress.cancelled() {
                return Err(CoreError::Cancelled);
            }
            out.extend(self.read_block(layout, b, l)?);
            progress.advance(1);
        }
        Ok(out)
    }

    /// The raw values the source may hold, when it knows without reading them all (a
    /// volume in memory; a store's 8- and 16-bit integer type): τ's table covers it, so the
    /// voxels finer than the base never fall outside. `None`: the base samples' range.
    fn raw_range_hint(&self) -> Option<Range> {
        None
    }

    /// Which read block `key` belongs to: the blocks of one group are cheapest read together
    /// ([`BlockSource::read_group`]; a store's blocks inside one chunk). By default every
    /// block is its own group.
    fn group_of(&self, _layout: &BlockLayout, key: BlockKey) -> u64 {
        key.0 as u64 * MAX_LEVELS as u64 + key.1 as u64
    }

    /// The blocks `keys` of one group ([`BlockSource::group_of`]), in order. By default one
    /// [`BlockSource::read_block`] each.
    fn read_group(&self, layout: &BlockLayout, keys: &[BlockKey]) -> Vec<Result<Vec<f32>>> {
        keys.iter().map(|&(b, l)| self.read_block(layout, b as usize, l as usize)).collect()
    }

    /// What the reads so far found that the user should know (chunks missing from a store).
    fn warnings(&self) -> Vec<String> {
        Vec::new()
    }
}

/// A volume in memory as a [`BlockSource`]: the reference the streamed path is tested against
/// (its blocks are those of the volume's in-memory [`MultiresVolume`] in blocks of `size`),
/// counting its block reads.
#[derive(Debug)]
pub struct VolumeSource {
    blocks: Vec<(BlockSize, MultiresVolume)>,
    info: VolumeInfo,
    reads: AtomicU64,
}

impl VolumeSource {
    /// The source of `volume`'s blocks (each block size built once, here).
    pub fn new(volume: Arc<Volume>) -> VolumeSource {
        let info = volume.info();
        let blocks = [BlockSize::B8, BlockSize::B16, BlockSize::B32]
            .into_iter()
            .filter_map(|s| MultiresVolume::build_serial(volume.clone(), s).ok().map(|m| (s, m)))
            .collect();
        VolumeSource { blocks, info, reads: AtomicU64::new(0) }
    }

    /// Blocks read so far.
    pub fn reads(&self) -> u64 {
        self.reads.load(Ordering::Relaxed)
    }
}

impl BlockSource for VolumeSource {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    fn raw_range_hint(&self) -> Option<Range> {
        Some(self.blocks.first()?.1.volume()?.raw_range())
    }

    fn read_block(&self, layout: &BlockLayout, b: usize, l: usize) -> Result<Vec<f32>> {
        let mr = self.blocks.iter().find(|(_, m)| m.layout() == layout).map(|(_, m)| m);
        let Some(mr) = mr.filter(|_| b < layout.block_count() && l < layout.levels) else {
            return Err(CoreError::InvalidParameter(format!("no block {b} at level {l}")));
        };
        self.reads.fetch_add(1, Ordering::Relaxed);
        Ok(super::blend::own_samples(mr, b, l))
    }
}

/// How [`StreamedVolume::open_with`] maps the blocks to their statistics.
pub type StatsMap = dyn Fn(usize, &(dyn Fn(usize) -> BlockStats + Sync)) -> Vec<BlockStats> + Sync;

/// A block's key in the cache: (block, level).
pub type BlockKey = (u32, u8);

/// The least-recently-used cache of blocks below the base level.
#[derive(Debug, Default)]
struct BlockCache {
    budget: u64,
    bytes: u64,
    tick: u64,
    entries: HashMap<BlockKey, (Arc<[f32]>, u64)>,
    order: BTreeMap<u64, BlockKey>,
    evicted: u64,
}

impl BlockCache {
    fn touch(&mut self, k: BlockKey) -> Option<Arc<[f32]>> {
        self.tick += 1;
        let tick = self.tick;
        let (data, t) = self.entries.get_mut(&k)?;
        self.order.remove(t);
        *t = tick;
        self.order.insert(tick, k);
        Some(data.clone())
    }

    /// Inserts `data` at `k`, evicting the least recently used blocks until it fits.
    fn insert(&mut self, k: BlockKey, data: Arc<[f32]>) {
        let n = data.len() as u64 * 4;
        if n > self.budget || self.entries.contains_key(&k) {
            return;
        }
        while self.bytes + n > self.budget {
            let Some((_, old)) = self.order.pop_first() else { break };
            if let Some((d, _)) = self.entries.remove(&old) {
                self.bytes -= d.len() as u64 * 4;
                self.evicted += 1;
            }
        }
        self.tick += 1;
        self.bytes += n;
        self.entries.insert(k, (data, self.tick));
        self.order.insert(self.tick, k);
    }
}

/// Counters of a streamed volume, for tests, `--timings` and the viewer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StreamCounters {
    /// Bytes resident now: the base levels, the statistics and the cache (the atlas, at most
    /// the cache, aside).
    pub resident_bytes: u64,
    /// The most that were ever resident.
    pub peak_bytes: u64,
    /// The budget they stay under.
    pub budget_bytes: u64,
    /// Blocks read since the open (the base aside).
    pub blocks_read: u64,
    /// Blocks evicted from the cache.
    pub evicted: u64,
    /// Blocks whose read failed (drawn at a coarser level).
    pub failed: u64,
}

/// What one [`StreamedVolume::fetch`] did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FetchReport {
    /// Blocks read into the cache.
    pub read: usize,
    /// Their bytes (f32 samples).
    pub bytes: u64,
    /// Blocks whose read failed, with why (they stay at a coarser level and are not asked
    /// again).
    pub failed: Vec<(BlockKey, String)>,
}

/// A multiresolution volume streamed from a [`BlockSource`] under a memory budget.
pub struct StreamedVolume {
    source: Arc<dyn BlockSource>,
    info: Arc<VolumeInfo>,
    layout: BlockLayout,
    size: BlockSize,
    base: usize,
    stats: Arc<Vec<BlockStats>>,
    pyramid: Arc<Vec<Vec<f32>>>,
    fixed_bytes: u64,
    budget: u64,
    cache: Mutex<BlockCache>,
    failed: Mutex<HashSet<BlockKey>>,
    peak: AtomicU64,
    reads: AtomicU64,
}

impl std::fmt::Debug for StreamedVolume {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamedVolume")
            .field("dims", &self.info.dims)
            .field("block", &self.layout.block)
            .field("base", &self.base)
            .field("budget", &self.budget)
            .finish()
    }
}

/// Bytes of one block's statistics.
const STATS_BYTES: u64 = std::mem::size_of::<BlockStats>() as u64;

impl StreamedVolume {
    /// The base level for `budget` bytes: the finest level ≥ 1 whose blocks (with the coarser
    /// levels and the statistics) take at most a quarter of it.
    pub fn base_level(layout: &BlockLayout, budget: u64) -> Result<usize> {
        let n = layout.block_count() as u64;
        (1..layout.levels)
            .find(|&l| {
                let levels: u64 = (l..layout.levels).map(|k| layout.samples3(k) as u64 * 4).sum();
                n.saturating_mul(levels + STATS_BYTES) <= budget / 4
            })
            .ok_or_else(|| {
                let least = n.saturating_mul(4 + STATS_BYTES).saturating_mul(4);
                CoreError::InvalidParameter(format!(
                    "a memory budget of {} MiB is too small for {} blocks of {}³ (at least {} MiB)",
                    budget >> 20,
                    n,
                    layout.block,
                    least.div_ceil(1 << 20)
                ))
            })
    }

    /// Opens `source` in blocks of `size` under `budget` bytes: reads the base level and
    /// estimates the block statistics (step 1), block after block. Reports a unit per block;
    /// cancellable.
    pub fn open(
        source: Arc<dyn BlockSource>,
        size: BlockSize,
        budget: u64,
        progress: &dyn Progress,
    ) -> Result<StreamedVolume> {
        Self::open_with(source, size, budget, progress, &|n, f| (0..n).map(f).collect())
    }

    /// [`StreamedVolume::open`], the statistics made by `map(n, f)` = `[f(0), …, f(n − 1)]`
    /// (a backend runs it in parallel).
    pub fn open_with(
        source: Arc<dyn BlockSource>,
        size: BlockSize,
        budget: u64,
        progress: &dyn Progress,
        map: &StatsMap,
    ) -> Result<StreamedVolume> {
        let mut info = source.info().clone();
        info.validate()?;
        if info.dims.iter().any(|&n| n < 2) {
            return Err(CoreError::InvalidVolume(
                "a multiresolution volume needs 2 voxels along every axis".into(),
            ));
        }
        let layout = BlockLayout::new(info.dims, size);
        let base = Self::base_level(&layout, budget)?;
        progress.start("base level", layout.block_count() as u64);
        let samples = source.read_level(&layout, base, progress)?;
        progress.finish();
        if samples.len() != layout.block_count() * layout.samples3(base)
            || samples.iter().any(|v| !v.is_finite())
        {
            return Err(CoreError::InvalidVolume(format!(
                "the source gave {} base samples ({} expected, all finite)",
                samples.len(),
                layout.block_count() * layout.samples3(base)
            )));
        }
        let mut pyramid: Vec<Vec<f32>> = vec![Vec::new(); layout.levels - 1];
        pyramid[base - 1] = samples;
        for l in base + 1..layout.levels {
            pyramid[l - 1] = halve_blocks(&layout, l - 1, &pyramid[l - 2]);
        }
        let stats = map(layout.block_count(), &|b| estimate_block(&layout, base, &pyramid, b));
        let (lo, hi) = stats.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
            (lo.min(s.range[0] as f64), hi.max(s.range[1] as f64))
        });
        info.raw_range = match source.raw_range_hint() {
            Some(r) if r.min <= r.max => Range { min: r.min.min(lo), max: r.max.max(hi) },
            _ => Range { min: lo, max: hi },
        };
        let fixed_bytes =
            pyramid.iter().map(|p| p.len() as u64 * 4).sum::<u64>() + stats.len() as u64 * STATS_BYTES;
        // Half of the rest for the cache, half for the atlas packed from it.
        let cache = BlockCache { budget: (budget - fixed_bytes) / 2, ..Default::default() };
        Ok(StreamedVolume {
            source,
            info: Arc::new(info),
            layout,
            size,
            base,
            stats: Arc::new(stats),
            pyramid: Arc::new(pyramid),
            fixed_bytes,
            budget,
            cache: Mutex::new(cache),
            failed: Mutex::new(HashSet::new()),
            peak: AtomicU64::new(fixed_bytes),
            reads: AtomicU64::new(0),
        })
    }

    /// The volume without its voxels (its raw range: the base samples').
    pub fn info(&self) -> &Arc<VolumeInfo> {
        &self.info
    }

    /// The block geometry.
    pub fn layout(&self) -> &BlockLayout {
        &self.layout
    }

    /// The block size.
    pub fn block_size(&self) -> BlockSize {
        self.size
    }

    /// The base level every block is held at.
    pub fn base(&self) -> usize {
        self.base
    }

    /// The source's warnings (chunks missing, …).
    pub fn warnings(&self) -> Vec<String> {
        self.source.warnings()
    }

    /// Bytes the cache may hold: half of what the base leaves of the budget, the other half
    /// being the atlas's. The most an atlas budget can ask for (every selected block below the
    /// base must be in the cache at once).
    pub fn cache_budget(&self) -> u64 {
        (self.budget - self.fixed_bytes) / 2
    }

    fn cache(&self) -> MutexGuard<'_, BlockCache> {
        self.cache.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn failed(&self) -> MutexGuard<'_, HashSet<BlockKey>> {
        self.failed.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The counters now.
    pub fn counters(&self) -> StreamCounters {
        let c = self.cache();
        StreamCounters {
            resident_bytes: self.fixed_bytes + c.bytes,
            peak_bytes: self.peak.load(Ordering::Relaxed),
            budget_bytes: self.budget,
            blocks_read: self.reads.load(Ordering::Relaxed),
            evicted: c.evicted,
            failed: self.failed().len() as u64,
        }
    }

    /// The blocks as held now, with no block below the base (for selection: the statistics
    /// and the layout).
    pub fn skeleton(&self) -> Result<MultiresVolume> {
        MultiresVolume::streamed(
            self.info.clone(),
            self.size,
            self.stats.clone(),
            self.pyramid.clone(),
            self.base,
            HashMap::new(),
        )
    }

    /// Per block the level drawn now for the wanted `levels` (step 3): the finest level held
    /// between the wanted one and the base. Returns those levels and a volume holding their
    /// blocks (marked recently used).
    pub fn snapshot(&self, levels: &[u8]) -> Result<(MultiresVolume, Vec<u8>)> {
        if levels.len() != self.layout.block_count() {
            return Err(CoreError::InvalidParameter("levels of another volume".into()));
        }
        let mut cache = self.cache();
        let mut held = HashMap::new();
        let mut out = Vec::with_capacity(levels.len());
        for (b, &want) in levels.iter().enumerate() {
            let mut got = (want as usize).max(self.base);
            for l in want as usize..self.base {
                if let Some(d) = cache.touch((b as u32, l as u8)) {
                    held.insert((b as u32, l as u8), d);
                    got = l;
                    break;
                }
            }
            out.push(got as u8);
        }
        drop(cache);
        let mr = MultiresVolume::streamed(
            self.info.clone(),
            self.size,
            self.stats.clone(),
            self.pyramid.clone(),
            self.base,
            held,
        )?;
        Ok((mr, out))
    }

    /// The blocks `sel` wants that are not held (nor failed before), most wanted first (step
    /// 4): by the error their level removes under `errors` ([`super::select::level_errors`]),
    /// times the view's `weight` of the block (the engine's: whether the camera sees it, and
    /// how near it is; 1 without one).
    pub fn plan(
        &self,
        sel: &Selection,
        errors: &[[f32; MAX_LEVELS]],
        weight: Option<&(dyn Fn(usize) -> f32 + Sync)>,
    ) -> Vec<BlockKey> {
        let (_, now) = match self.snapshot(&sel.levels) {
            Ok(s) => s,
            Err(_) => return Vec::new(),
        };
        let failed = self.failed();
        let mut want: Vec<(f32, BlockKey)> = sel
            .levels
            .iter()
            .enumerate()
            .filter(|&(b, &l)| !sel.empty[b] && (l as usize) < now[b] as usize)
            .filter(|&(b, &l)| !failed.contains(&(b as u32, l)))
            .map(|(b, &l)| {
                let e = errors.get(b).map_or(0.0, |e| e[now[b] as usize] - e[l as usize]);
                (e.max(0.0) * weight.map_or(1.0, |w| w(b)), (b as u32, l))
            })
            .collect();
        want.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        want.into_iter().map(|(_, k)| k).collect()
    }

    /// Reads block `key` into the cache: its bytes, or why it failed (the block is then
    /// drawn at a coarser level and not asked again). Thread-safe: a backend reads several
    /// blocks at once (`lumivol_engine::stream`).
    pub fn fetch_one(&self, key: BlockKey) -> std::result::Result<u64, String> {
        let (b, l) = key;
        let got = self.source.read_block(&self.layout, b as usize, l as usize);
        self.keep(key, got)
    }

    /// Which read `key` belongs to ([`BlockSource::group_of`]).
    pub fn group_of(&self, key: BlockKey) -> u64 {
        self.source.group_of(&self.layout, key)
    }

    /// Reads the blocks `keys` of one group together ([`BlockSource::read_group`]) into the
    /// cache, as [`StreamedVolume::fetch_one`] reads one.
    pub fn fetch_group(&self, keys: &[BlockKey]) -> Vec<std::result::Result<u64, String>> {
        let got = self.source.read_group(&self.layout, keys);
        if got.len() != keys.len() {
            return keys
                .iter()
                .map(|&k| self.keep(k, Err(CoreError::InvalidVolume("a short group read".into()))))
                .collect();
        }
        keys.iter().zip(got).map(|(&k, g)| self.keep(k, g)).collect()
    }

    /// Keeps a block read (checked) in the cache, or marks it failed.
    fn keep(&self, key: BlockKey, got: Result<Vec<f32>>) -> std::result::Result<u64, String> {
        let l = key.1;
        let why = match got {
            Ok(d) if d.len() == self.layout.samples3(l as usize) && d.iter().all(|v| v.is_finite()) => {
                let n = d.len() as u64 * 4;
                self.reads.fetch_add(1, Ordering::Relaxed);
                let mut c = self.cache();
                c.insert(key, d.into());
                self.peak.fetch_max(self.fixed_bytes + c.bytes, Ordering::Relaxed);
                return Ok(n);
            }
            Ok(d) => format!("{} samples, or not all finite", d.len()),
            Err(e) => e.to_string(),
        };
        self.failed().insert(key);
        Err(why)
    }

    /// Reads `keys` into the cache one after another ([`StreamedVolume::fetch_one`]), a
    /// progress unit each; cancellable between blocks (what was read stays).
    pub fn fetch(&self, keys: &[BlockKey], progress: &dyn Progress) -> Result<FetchReport> {
        let mut r = FetchReport::default();
        for &k in keys {
            if progress.cancelled() {
                return Err(CoreError::Cancelled);
            }
            r.add(k, self.fetch_one(k));
            progress.advance(1);
        }
        Ok(r)
    }
}

impl FetchReport {
    /// Counts one [`StreamedVolume::fetch_one`].
    pub fn add(&mut self, key: BlockKey, got: std::result::Result<u64, String>) {
        match got {
            Ok(n) => {
                self.read += 1;
                self.bytes += n;
            }
            Err(why) => self.failed.push((key, why)),
        }
    }
}

/// Level `l + 1` of every block from level `l` (block-major): 2×2×2 means, as
/// [`super::build_block`] averages.
fn halve_blocks(layout: &BlockLayout, l: usize, src: &[f32]) -> Vec<f32> {
    let n = layout.samples(l);
    src.chunks_exact(n * n * n).flat_map(|blk| super::halve_cube(blk, n)).collect()
}

/// Block `b`'s statistics estimated from the base level (step 1): what the open computes
/// for every block (a backend may run it in parallel, [`StreamedVolume::open_with`]).
pub fn estimate_block(layout: &BlockLayout, base: usize, pyramid: &[Vec<f32>], b: usize) -> BlockStats {
    let s = layout.samples(base);
    let n3 = s * s * s;
    let cell = 1usize << base;
    let own = &pyramid[base - 1][b * n3..(b + 1) * n3];
    let c = layout.coords(b);
    // Range over the block's base samples and a one-sample border: the facing layer of each
    // of the up to 26 neighbours.
    let (mut lo, mut hi) =
        own.iter().fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    for k in 0..27usize {
        let d = [k % 3, (k / 3) % 3, k / 9].map(|v| v as i64 - 1);
        let n = [0, 1, 2].map(|a| c[a] as i64 + d[a]);
        if d == [0; 3] || (0..3).any(|a| n[a] < 0 || n[a] >= layout.grid[a] as i64) {
            continue;
        }
        let nb = layout.linear(n.map(|v| v as usize));
        let r = d.map(|v| match v {
            -1 => s - 1..s,
            0 => 0..s,
            _ => 0..1,
        });
        let src = &pyramid[base - 1][nb * n3..(nb + 1) * n3];
        for z in r[2].clone() {
            for y in r[1].clone() {
                for x in r[0].clone() {
                    let v = src[x + s * (y + s * z)];
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
        }
    }
    // Histogram, each sample weighted by the voxels of its cell inside the volume, and the
    // deviation of the base samples from the coarser levels.
    let mut hist = [0u16; HIST_BINS];
    let width = (hi - lo).max(f32::MIN_POSITIVE);
    let mut sq = [0f64; MAX_LEVELS];
    let mut count = 0f64;
    let inside = |a: usize, i: usize| layout.dims[a].saturating_sub(c[a] * layout.block + i * cell).min(cell);
    for z in 0..s {
        for y in 0..s {
            for x in 0..s {
                let w = inside(0, x) * inside(1, y) * inside(2, z);
                if w == 0 {
                    continue;
                }
                let v = own[x + s * (y + s * z)];
                let bin = (((v - lo) / width) * HIST_BINS as f32) as usize;
                let h = &mut hist[bin.min(HIST_BINS - 1)];
                *h = h.saturating_add(w as u16);
                count += w as f64;
                for l in base + 1..layout.levels {
                    let k = layout.samples(l);
                    let sh = l - base;
                    let a = pyramid[l - 1][b * k * k * k + (x >> sh) + k * ((y >> sh) + k * (z >> sh))];
                    sq[l] += w as f64 * ((v - a) as f64).powi(2);
                }
            }
        }
    }
    let mut rms = [0f32; MAX_LEVELS];
    for l in base + 1..layout.levels {
        rms[l] = ((sq[l] / count.max(1.0)).sqrt() as f32).max(rms[l - 1]);
    }
    // Below the base, unknown: halved per finer level from the first one known (a quarter of
    // the range where the base is the 1³ level).
    let known = if base + 1 < layout.levels { rms[base + 1] } else { (hi - lo) / 4.0 };
    for (l, r) in rms.iter_mut().enumerate().take(base + 1).skip(1) {
        *r = known * 0.5f32.powi((base + 1 - l) as i32);
    }
    for l in base + 1..layout.levels {
        rms[l] = rms[l].max(rms[l - 1]);
    }
    let top = layout.levels - 1;
    let mean = pyramid[top - 1][b];
    BlockStats { range: [lo, hi], mean, hist, rms }
}

#[cfg(test)]
mod tests;
