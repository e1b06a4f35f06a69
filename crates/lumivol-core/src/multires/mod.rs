//! Multiresolution volumes by flat blocking (Ljung et al., VolVis 2004, EuroVis 2006, VG 2006;
//! TECHNIQUES.md §4).
//!
//! The volume is cut into blocks of B³ voxels (B = 8, 16 or 32, [`BlockSize`]). Each block is
//! kept at the levels B³, (B/2)³, …, 1³: level `l` has `s = B >> l` samples per edge, each the
//! mean of the 2ˡ×2ˡ×2ˡ voxels it covers (a box low-pass, built by repeated 2×2×2 averaging;
//! [`build_block`]). Block `b`'s level-`l` sample `i` sits at voxel-index position
//! `b·B − ½ + (i + ½)·2ˡ` on each axis, so the samples of every level tile the block's extent
//! `[b·B − ½, (b+1)·B − ½]` without replicated borders and level 0 is the voxels themselves.
//!
//! Per block the build keeps a [`BlockStats`]: the value range (with a one-voxel border, as
//! the brick grid's), a 64-bin histogram of its own voxels over that range and, per level, the
//! RMS deviation of the voxels from the level's piecewise-constant reconstruction. A transfer
//! function then selects a level per block ([`select`], Ljung 2004) under a memory budget, the
//! selected blocks are packed into one [`atlas::Atlas`], and the backends sample it with
//! interblock interpolation (Ljung 2006; `sample_multires` in `lumivol-cpu` and
//! `multires.wgsl` in `lumivol-gpu`).
//!
//! Invalidated by: data (rebuild), τ or budget (reselect, repack the blocks whose level
//! changed). The camera invalidates nothing.
//!
//! This module is the data model; building it in parallel with progress is the CPU crate's
//! (`lumivol_cpu::multires::build`), from [`build_block`] here.

pub mod atlas;
pub mod blend;
pub mod select;
pub mod stream;

pub use atlas::{Atlas, AtlasUpdate, Interblock};
pub use select::{select, LodBudget, Selection};

use crate::volume::{Volume, VolumeInfo, Voxel};
use crate::{with_voxels, CoreError, Result};
use std::collections::HashMap;
use std::sync::Arc;

/// Bins of a block's value histogram.
pub const HIST_BINS: usize = 64;
/// The most levels a block has (32³ … 1³).
pub const MAX_LEVELS: usize = 6;
/// The overlay's colour of each level (linear RGB), finest first: level 0 (B³) red, then
/// yellow, green, cyan, level 4 blue, level 5 magenta: hues about 60° apart, so a picture's
/// hue says the level. Every backend's overlay takes these.
pub const LEVEL_COLORS: [[f32; 3]; MAX_LEVELS] = [
    [1.0, 0.1, 0.1],
    [0.95, 0.9, 0.1],
    [0.1, 0.9, 0.15],
    [0.1, 0.85, 0.95],
    [0.15, 0.3, 1.0],
    [0.9, 0.15, 0.9],
];
/// A block's index entry flag: the block and its neighbours are fully transparent under τ; it
/// is not stored (its 1³ mean stands in) and rays skip it.
pub const EMPTY_FLAG: u32 = 1 << 8;
/// A block's index entry flag: τ leaves the block fully transparent (rays skip it); without
/// [`EMPTY_FLAG`] it is stored for its visible neighbours' interpolation.
pub const TRANSPARENT_FLAG: u32 = 1 << 9;

/// What a user asks of a multiresolution frame (`--lod-budget`, `--lod-ratio`,
/// `--lod-block`, `--interblock`, `--lod-fixed-step`; a scene file's `lod`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct LodParams {
    /// How much memory the selected blocks may take.
    pub budget: LodBudget,
    /// Voxels per block edge.
    pub block: BlockSize,
    /// How samples between blocks of different levels are reconstructed.
    pub interblock: Interblock,
    /// The step along the ray follows the block's level (Ljung 2006b); off: the frame's step
    /// everywhere.
    pub adaptive: bool,
    /// Colour each sample by its block's level ([`LEVEL_COLORS`]) instead of τ's colour, to see
    /// where the budget went (the viewer's overlay, `--lod-overlay`). Scenes without it read
    /// false.
    pub overlay: bool,
    /// Where a frame's illumination volume (LAO) is computed: at full resolution, or on the
    /// selected blocks at their levels (`--lod-illum`). Scenes without it read `full`.
    pub illumination: LodIllum,
}

/// Where a multiresolution frame's illumination pass runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LodIllum {
    /// The full-resolution pass, which the frame samples (needs the full volume in memory).
    #[default]
    Full,
    /// The pass on the atlas's blocks, one value per slot sample at the block's level
    /// (`lumivol_cpu::multires::lao_blocks`), sampled as the volume is: no full-resolution
    /// pass, fewer samples where the data is coarse.
    Blocks,
}
crate::named_enum!(LodIllum, "illumination", [(LodIllum::Full, "full"), (LodIllum::Blocks, "blocks")]);

impl Default for LodParams {
    fn default() -> Self {
        LodParams::with_budget(LodBudget::Unlimited)
    }
}

impl LodParams {
    /// Checks the budget (a ratio of at least 1, a size of at least a byte).
    pub fn validate(&self) -> Result<()> {
        match self.budget {
            LodBudget::Ratio(r) => LodBudget::ratio(r).map(|_| ()),
            LodBudget::Bytes(0) => {
                Err(CoreError::InvalidParameter("a level-of-detail budget of 0 bytes".into()))
            }
            _ => Ok(()),
        }
    }

    /// The defaults with `budget`: 16³ blocks, interblock interpolation, adaptive steps.
    pub fn with_budget(budget: LodBudget) -> LodParams {
        LodParams {
            budget,
            block: BlockSize::B16,
            interblock: Interblock::Blend,
            adaptive: true,
            overlay: false,
            illumination: LodIllum::Full,
        }
    }
}

/// Voxels per block edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
pub enum BlockSize {
    /// 8³ blocks (levels 8³ … 1³).
    B8,
    /// 16³ blocks, Ljung's choice.
    #[default]
    B16,
    /// 32³ blocks, BigVolumeViewer's.
    B32,
}
crate::named_enum!(
    BlockSize,
    "block size",
    [(BlockSize::B8, "8"), (BlockSize::B16, "16"), (BlockSize::B32, "32")]
);

impl BlockSize {
    /// Voxels per edge.
    pub fn voxels(self) -> usize {
        match self {
            BlockSize::B8 => 8,
            BlockSize::B16 => 16,
            BlockSize::B32 => 32,
        }
    }

    /// Levels per block: log2(B) + 1 (B³ down to 1³).
    pub fn levels(self) -> usize {
        self.voxels().trailing_zeros() as usize + 1
    }
}

/// The geometry of a blocked volume, shared by every backend (the GPU's `MultiresUniform`
/// carries the same numbers).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BlockLayout {
    /// Voxels per block edge, B.
    pub block: usize,
    /// Levels per block, log2(B) + 1.
    pub levels: usize,
    /// Voxels of the volume along x, y, z.
    pub dims: [usize; 3],
    /// Blocks along x, y, z: ⌈n / B⌉.
    pub grid: [usize; 3],
}

impl BlockLayout {
    /// The layout of a volume of `dims` voxels in blocks of `size`.
    pub fn new(dims: [usize; 3], size: BlockSize) -> BlockLayout {
        let block = size.voxels();
        BlockLayout { block, levels: size.levels(), dims, grid: dims.map(|n| n.div_ceil(block)) }
    }

    /// Number of blocks.
    pub fn block_count(&self) -> usize {
        self.grid[0] * self.grid[1] * self.grid[2]
    }

    /// Samples per edge at level `l`.
    pub fn samples(&self, level: usize) -> usize {
        self.block >> level
    }

    /// Samples of a block at level `l`.
    pub fn samples3(&self, level: usize) -> usize {
        self.samples(level).pow(3)
    }

    /// The linear index of block `b` (x fastest).
    pub fn linear(&self, b: [usize; 3]) -> usize {
        b[0] + self.grid[0] * (b[1] + self.grid[1] * b[2])
    }

    /// The block coordinates of linear index `i`.
    pub fn coords(&self, i: usize) -> [usize; 3] {
        [i % self.grid[0], (i / self.grid[0]) % self.grid[1], i / (self.grid[0] * self.grid[1])]
    }

    /// Voxels of the full-resolution blocks: the reference of every data-reduction ratio.
    pub fn full_voxels(&self) -> u64 {
        self.block_count() as u64 * self.samples3(0) as u64
    }
}

/// What the build keeps of one block for level selection.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockStats {
    /// Smallest and largest raw value of the block's voxels and a one-voxel border (clamped to
    /// the volume): every interpolated sample in the block lies in this range.
    pub range: [f32; 2],
    /// Mean raw value of the block's voxels (the 1³ level).
    pub mean: f32,
    /// Counts of the block's own voxels (inside the volume) in [`HIST_BINS`] equal bins over
    /// `range`.
    pub hist: [u16; HIST_BINS],
    /// Per level, the RMS deviation of the voxels from the level's piecewise-constant
    /// reconstruction (0 at level 0; non-increasing toward finer levels).
    pub rms: [f32; MAX_LEVELS],
}

impl BlockStats {
    /// The raw value at the centre of histogram bin `i`.
    pub fn bin_center(&self, i: usize) -> f32 {
        let [lo, hi] = self.range;
        lo + (hi - lo) * (i as f32 + 0.5) / HIST_BINS as f32
    }
}

/// One block as the build made it: its statistics and its levels 1 … L (level 0 stays in the
/// volume).
#[derive(Debug, Clone, PartialEq)]
pub struct BuiltBlock {
    /// For level selection.
    pub stats: BlockStats,
    /// Levels 1 … L, each `s³` samples, x fastest.
    pub levels: Vec<Vec<f32>>,
}

/// A volume cut into flat blocks: in memory, every block at every level ([`build_block`] per
/// block, [`MultiresVolume::from_blocks`] to assemble), or streamed, with the levels at and
/// above a base level for every block and finer ones for the blocks read so far
/// ([`MultiresVolume::streamed`], made by [`stream::StreamedVolume`]).
#[derive(Debug, Clone)]
pub struct MultiresVolume {
    info: Arc<VolumeInfo>,
    /// Level 0 in memory (absent when streamed: level-0 blocks are in `blocks`).
    volume: Option<Arc<Volume>>,
    layout: BlockLayout,
    size: BlockSize,
    stats: Arc<Vec<BlockStats>>,
    /// `pyramid[l − 1]` holds level `l` of every block, block `i` at `i·s³` (a streamed volume:
    /// the levels at and above its base; finer ones are empty).
    pyramid: Arc<Vec<Vec<f32>>>,
    /// Blocks held individually, by (block, level): a streamed volume's levels below its base.
    blocks: HashMap<(u32, u8), Arc<[f32]>>,
}

impl MultiresVolume {
    /// Assembles the blocks of `volume` built by [`build_block`] (in block order).
    pub fn from_blocks(
        volume: Arc<Volume>,
        size: BlockSize,
        blocks: Vec<BuiltBlock>,
    ) -> Result<MultiresVolume> {
        let layout = BlockLayout::new(volume.dims(), size);
        if blocks.len() != layout.block_count() {
            return Err(CoreError::InvalidParameter(format!(
                "{} blocks given for a volume of {} blocks",
                blocks.len(),
                layout.block_count()
            )));
        }
        let mut pyramid: Vec<Vec<f32>> = (1..layout.levels)
            .map(|l| Vec::with_capacity(layout.block_count() * layout.samples3(l)))
            .collect();
        let mut stats = Vec::with_capacity(blocks.len());
        for b in blocks {
            if b.levels.len() != layout.levels - 1 {
                return Err(CoreError::InvalidParameter("a block with the wrong number of levels".into()));
            }
            for (l, data) in b.levels.into_iter().enumerate() {
                if data.len() != layout.samples3(l + 1) {
                    return Err(CoreError::InvalidParameter("a block level of the wrong size".into()));
                }
                pyramid[l].extend_from_slice(&data);
            }
            stats.push(b.stats);
        }
        Ok(MultiresVolume {
            info: Arc::new(volume.info()),
            volume: Some(volume),
            layout,
            size,
            stats: Arc::new(stats),
            pyramid: Arc::new(pyramid),
            blocks: HashMap::new(),
        })
    }

    /// A streamed volume: `info` without voxels, per block `stats`, `pyramid[l − 1]` holding
    /// level `l` of every block for `l` ≥ `base` (finer entries empty), and the finer `blocks`
    /// resident now, by (block, level).
    pub fn streamed(
        info: Arc<VolumeInfo>,
        size: BlockSize,
        stats: Arc<Vec<BlockStats>>,
        pyramid: Arc<Vec<Vec<f32>>>,
        base: usize,
        blocks: HashMap<(u32, u8), Arc<[f32]>>,
    ) -> Result<MultiresVolume> {
        info.validate()?;
        let layout = BlockLayout::new(info.dims, size);
        let n = layout.block_count();
        if stats.len() != n || pyramid.len() != layout.levels - 1 || base == 0 || base >= layout.levels {
            return Err(CoreError::InvalidParameter("a streamed volume of another layout".into()));
        }
        for l in base..layout.levels {
            if pyramid[l - 1].len() != n * layout.samples3(l) {
                return Err(CoreError::InvalidParameter(format!("streamed level {l} of the wrong size")));
            }
        }
        for (&(b, l), data) in &blocks {
            if b as usize >= n || l as usize >= base || data.len() != layout.samples3(l as usize) {
                return Err(CoreError::InvalidParameter("a streamed block of another layout".into()));
            }
        }
        Ok(MultiresVolume { info, volume: None, layout, size, stats, pyramid, blocks })
    }

    /// Builds every block on this thread (the CPU crate's `multires::build` runs
    /// [`build_block`] in parallel with progress).
    pub fn build_serial(volume: Arc<Volume>, size: BlockSize) -> Result<MultiresVolume> {
        let layout = BlockLayout::new(volume.dims(), size);
        let blocks = (0..layout.block_count()).map(|i| build_block(&volume, &layout, i)).collect();
        MultiresVolume::from_blocks(volume, size, blocks)
    }

    /// The full-resolution volume, when it is in memory (not for a streamed one).
    pub fn volume(&self) -> Option<&Arc<Volume>> {
        self.volume.as_ref()
    }

    /// The volume's box, geometry and values, without its voxels.
    pub fn info(&self) -> &VolumeInfo {
        &self.info
    }

    /// True for a streamed volume (only some blocks at the finer levels).
    pub fn is_streamed(&self) -> bool {
        self.volume.is_none()
    }

    /// The block geometry.
    pub fn layout(&self) -> &BlockLayout {
        &self.layout
    }

    /// The block size.
    pub fn block_size(&self) -> BlockSize {
        self.size
    }

    /// Per block statistics, in block order.
    pub fn stats(&self) -> &[BlockStats] {
        &self.stats
    }

    /// Block `b`'s samples at level `l` ≥ 1 where they are held (level 0 of a streamed
    /// volume too); `None` for a streamed block not read, or level 0 in memory (in the volume).
    pub fn try_level(&self, b: usize, l: usize) -> Option<&[f32]> {
        if let Some(d) = self.blocks.get(&(b as u32, l as u8)) {
            return Some(d);
        }
        let n = self.layout.samples3(l);
        let p = self.pyramid.get(l.checked_sub(1)?)?;
        p.get(b * n..(b + 1) * n)
    }

    /// Block `b`'s samples at level `l` ≥ 1 (empty where [`MultiresVolume::try_level`] has
    /// none).
    pub fn level(&self, b: usize, l: usize) -> &[f32] {
        self.try_level(b, l).unwrap_or(&[])
    }

    /// True when block `b`'s level-`l` samples are held (always, in memory).
    pub fn is_resident(&self, b: usize, l: usize) -> bool {
        (l == 0 && self.volume.is_some()) || self.try_level(b, l).is_some()
    }

    /// Bytes held besides the volume (levels 1 … L, the blocks held and the statistics).
    pub fn byte_size(&self) -> usize {
        self.pyramid.iter().map(|p| p.len() * 4).sum::<usize>()
            + self.blocks.values().map(|d| d.len() * 4).sum::<usize>()
            + self.stats.len() * std::mem::size_of::<BlockStats>()
    }

    /// The level-`l` sample at global level coordinates `g` (block·s + i per axis), clamped to
    /// the blocks' extent: level 0 reads the volume (clamped to its voxels, so a partial
    /// block at the far faces repeats the last voxel), coarser levels the pyramid. A block
    /// not held (streamed) reads as its mean.
    pub fn sample_at_level(&self, l: usize, g: [i64; 3]) -> f32 {
        if let (0, Some(vol)) = (l, &self.volume) {
            let d = self.layout.dims;
            let c = [0, 1, 2].map(|a| g[a].clamp(0, d[a] as i64 - 1) as usize);
            return vol.data().get_f64(vol.index(c[0], c[1], c[2])) as f32;
        }
        let s = self.layout.samples(l);
        let c = [0, 1, 2].map(|a| g[a].clamp(0, (self.layout.grid[a] * s) as i64 - 1) as usize);
        let b = self.layout.linear(c.map(|v| v / s));
        let [x, y, z] = c.map(|v| v % s);
        match self.try_level(b, l) {
            Some(d) => d[x + s * (y + s * z)],
            None => self.stats[b].mean,
        }
    }
}

/// The next level of an `n`³ cube of samples (x fastest): the `(n/2)`³ means of its 2×2×2
/// cells, summed in f64. Every level of every block is made by it (built in memory, streamed,
/// or past a store's last level).
pub fn halve_cube(src: &[f32], n: usize) -> Vec<f32> {
    let m = n / 2;
    let mut out = Vec::with_capacity(m * m * m);
    for z in 0..m {
        for y in 0..m {
            for x in 0..m {
                let mut s = 0f64;
                for k in 0..8 {
                    let (dx, dy, dz) = (k & 1, (k >> 1) & 1, k >> 2);
                    s += src[2 * x + dx + n * (2 * y + dy + n * (2 * z + dz))] as f64;
                }
                out.push((s / 8.0) as f32);
            }
        }
    }
    out
}

/// Builds block `i` of `vol` in `layout`: reads its B³ voxels (clamped at the far faces),
/// averages them 2×2×2 down to 1³ and gathers its [`BlockStats`]. Depends on no other block,
/// so blocks build in any order and in parallel (Ljung 2006: no block depends on its
/// neighbours when levels are built).
pub fn build_block(vol: &Volume, layout: &BlockLayout, i: usize) -> BuiltBlock {
    with_voxels!(vol.data(), v => build_block_typed(v, layout, i))
}

fn build_block_typed<T: Voxel>(data: &[T], layout: &BlockLayout, i: usize) -> BuiltBlock {
    let (bs, d) = (layout.block, layout.dims);
    let o = layout.coords(i).map(|c| c * bs);
    let at = |x: usize, y: usize, z: usize| data[x + d[0] * (y + d[1] * z)].to_f32();
    // Step 1: the block's voxels, clamped at the far faces, and which lie inside the volume.
    let mut v0 = Vec::with_capacity(bs * bs * bs);
    let mut inside = Vec::with_capacity(bs * bs * bs);
    for z in 0..bs {
        for y in 0..bs {
            for x in 0..bs {
                let p = [o[0] + x, o[1] + y, o[2] + z];
                v0.push(at(p[0].min(d[0] - 1), p[1].min(d[1] - 1), p[2].min(d[2] - 1)));
                inside.push(p[0] < d[0] && p[1] < d[1] && p[2] < d[2]);
            }
        }
    }
    // Step 2: the range over the block and a one-voxel border.
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for z in o[2].saturating_sub(1)..(o[2] + bs + 1).min(d[2]) {
        for y in o[1].saturating_sub(1)..(o[1] + bs + 1).min(d[1]) {
            for x in o[0].saturating_sub(1)..(o[0] + bs + 1).min(d[0]) {
                let v = at(x, y, z);
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    // Step 3: levels 1 … L by 2×2×2 averaging.
    let mut levels: Vec<Vec<f32>> = Vec::with_capacity(layout.levels - 1);
    for l in 1..layout.levels {
        let (src, n) = match levels.last() {
            Some(p) => (p.as_slice(), layout.samples(l - 1)),
            None => (v0.as_slice(), bs),
        };
        levels.push(halve_cube(src, n));
    }
    // Step 4: histogram and per-level RMS deviation over the voxels inside the volume.
    let mut hist = [0u16; HIST_BINS];
    let mut sq = [0f64; MAX_LEVELS];
    let mut count = 0u64;
    let width = (hi - lo).max(f32::MIN_POSITIVE);
    for z in 0..bs {
        for y in 0..bs {
            for x in 0..bs {
                let j = x + bs * (y + bs * z);
                if !inside[j] {
                    continue;
                }
                count += 1;
                let v = v0[j];
                let bin = (((v - lo) / width) * HIST_BINS as f32) as usize;
                hist[bin.min(HIST_BINS - 1)] += 1;
                for (l, p) in levels.iter().enumerate() {
                    let s = layout.samples(l + 1);
                    let a = p[(x >> (l + 1)) + s * ((y >> (l + 1)) + s * (z >> (l + 1)))];
                    sq[l + 1] += ((v - a) as f64).powi(2);
                }
            }
        }
    }
    let mut rms = [0f32; MAX_LEVELS];
    for l in 1..layout.levels {
        // Nested averages make the deviation grow with the level; a partial block (whose
        // averages include repeated voxels) is held to that too, so no refinement adds error.
        rms[l] = ((sq[l] / count.max(1) as f64).sqrt() as f32).max(rms[l - 1]);
    }
    let mean = levels.last().map_or(v0[0], |p| p[0]);
    BuiltBlock { stats: BlockStats { range: [lo, hi], mean, hist, rms }, levels }
}

#[cfg(test)]
mod tests;
