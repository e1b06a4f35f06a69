//! Packing: the selected blocks in one allocation with an index of block → offset and level
//! (TECHNIQUES.md §4; BigVolumeViewer's cache texture and lookup texture, Tuvok's brick pool).
//!
//! The atlas is a flat array of f32 samples cut into slots, one per block, of the block's
//! level size: `s³` for interblock interpolation ([`Interblock::Blend`], no replicated
//! samples), `(s + 2)³` for the padded fallback ([`Interblock::Padded`], each block with a
//! border of its neighbours' samples at its own level). A τ or budget change
//! ([`Atlas::update`]) frees the slots of the blocks whose level changed and writes only those
//! blocks, reusing freed slots of the same size, so a backend re-uploads only the ranges it
//! reports; the atlas is packed anew when freed slots reach half of it.
//!
//! The index entry of block `b` is `[offset, level | flags]` ([`Selection::flags`]: empty,
//! transparent), the layout
//! `sample_multires` (CPU) and `multires.wgsl` (GPU) read.

use super::{blend, MultiresVolume, Selection};
use crate::volume::Voxel;
use crate::{with_voxels, CoreError, Result};
use std::borrow::Cow;

/// How samples between blocks of different levels are reconstructed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Interblock {
    /// Ljung 2006's interblock interpolation: near a face, the up to 8 neighbouring blocks
    /// are sampled (each clamped to its own samples) and blended by the distance to their
    /// boundaries. No seams, no replicated samples.
    #[default]
    Blend,
    /// Nearest block only, each block stored with a one-sample border of its neighbours'
    /// samples at its own level: seamless between blocks of one level, a seam where levels
    /// differ. The fallback to compare against.
    Padded,
    /// [`Interblock::Blend`] baked into a padded slot: each block's one-sample border set
    /// when it is packed so that one trilinear lookup gives the blend at the block's faces
    /// (exact across a face, within the bilinear error along it; [`super::blend`]). Sampled
    /// as [`Interblock::Padded`] (one lookup a sample); a level change rewrites the
    /// neighbours' borders too.
    Baked,
}
crate::named_enum!(
    Interblock,
    "interblock interpolation",
    [(Interblock::Blend, "blend"), (Interblock::Padded, "padded"), (Interblock::Baked, "baked")]
);

impl Interblock {
    /// Samples per edge of a slot holding `s` samples per edge.
    pub fn slot_edge(self, s: usize) -> usize {
        match self {
            Interblock::Blend => s,
            Interblock::Padded | Interblock::Baked => s + 2,
        }
    }

    /// True for the layouts with a one-sample border, sampled by the nearest block alone.
    pub fn padded(self) -> bool {
        self != Interblock::Blend
    }

    /// Samples of a slot holding `s` samples per edge.
    pub fn slot_samples(self, s: usize) -> usize {
        self.slot_edge(s).pow(3)
    }
}

/// What an [`Atlas::update`] changed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AtlasUpdate {
    /// Blocks whose samples were written.
    pub repacked: usize,
    /// Blocks whose index entry changed (level or flags).
    pub index_changed: usize,
    /// Sample ranges `[start, end)` of the atlas that were written.
    pub ranges: Vec<(usize, usize)>,
    /// The atlas was packed anew (every block written; its length may have changed).
    pub full: bool,
}

/// The selected blocks of a [`MultiresVolume`], packed.
#[derive(Debug, Clone)]
pub struct Atlas {
    layout: Interblock,
    data: Vec<f32>,
    index: Vec<[u32; 2]>,
    /// Per level, offsets of free slots of that level's size.
    free: Vec<Vec<u32>>,
    /// Samples in live slots.
    live: usize,
}

impl Atlas {
    /// Packs `sel`'s blocks of `mr` in `layout`.
    pub fn new(mr: &MultiresVolume, sel: &Selection, layout: Interblock) -> Result<Atlas> {
        let lay = mr.layout();
        if sel.levels.len() != lay.block_count() {
            return Err(CoreError::InvalidParameter("a selection of another volume".into()));
        }
        check_resident(mr, &sel.levels, layout)?;
        let total: usize = sel.levels.iter().map(|&l| layout.slot_samples(lay.samples(l as usize))).sum();
        if total > u32::MAX as usize {
            return Err(CoreError::InvalidParameter(format!(
                "an atlas of {total} samples exceeds the 2³² samples an index entry can address: \
                 lower the level-of-detail budget"
            )));
        }
        let mut data = vec![0f32; total];
        let mut index = Vec::with_capacity(sel.levels.len());
        let mut off = 0usize;
        // Baking reads every block's own samples 27 times: the full-resolution ones once.
        let level0: Vec<Option<Vec<f32>>> = match layout {
            Interblock::Baked => (0..sel.levels.len())
                .map(|b| (sel.levels[b] == 0).then(|| blend::own_samples(mr, b, 0)))
                .collect(),
            _ => Vec::new(),
        };
        let own = |n: usize| match level0.get(n) {
            Some(Some(v)) => Cow::Borrowed(v.as_slice()),
            _ => own_at(mr, n, sel.levels[n] as usize),
        };
        for (b, &l) in sel.levels.iter().enumerate() {
            let n = layout.slot_samples(lay.samples(l as usize));
            let dst = &mut data[off..off + n];
            match layout {
                Interblock::Baked => blend::write_baked(lay, &sel.levels, b, dst, &own),
                _ => write_block(mr, &sel.levels, b, l as usize, layout, dst),
            }
            index.push([off as u32, l as u32 | sel.flags(b)]);
            off += n;
        }
        Ok(Atlas { layout, data, index, free: vec![Vec::new(); lay.levels], live: total })
    }

    /// Brings the atlas to selection `sel`: writes only the blocks whose level changed and
    /// rewrites the flags that changed.
    pub fn update(&mut self, mr: &MultiresVolume, sel: &Selection) -> Result<AtlasUpdate> {
        let lay = mr.layout();
        if sel.levels.len() != self.index.len() {
            return Err(CoreError::InvalidParameter("a selection of another volume".into()));
        }
        check_resident(mr, &sel.levels, self.layout)?;
        let mut up = AtlasUpdate::default();
        let mut changed = Vec::new();
        for (b, &l) in sel.levels.iter().enumerate() {
            let [off, entry] = self.index[b];
            let old = (entry & 0xff) as usize;
            let flag = sel.flags(b);
            if old == l as usize {
                if entry != l as u32 | flag {
                    self.index[b][1] = l as u32 | flag;
                    up.index_changed += 1;
                }
                continue;
            }
            let (n_old, n_new) = (
                self.layout.slot_samples(lay.samples(old)),
                self.layout.slot_samples(lay.samples(l as usize)),
            );
            self.free[old].push(off);
            self.live -= n_old;
            let start = match self.free[l as usize].pop() {
                Some(o) => o as usize,
                None => {
                    let o = self.data.len();
                    if o + n_new > u32::MAX as usize {
                        // Packing anew drops the free slots.
                        *self = Atlas::new(mr, sel, self.layout)?;
                        return Ok(self.full_update());
                    }
                    self.data.resize(o + n_new, 0.0);
                    o
                }
            };
            write_block(mr, &sel.levels, b, l as usize, self.layout, &mut self.data[start..start + n_new]);
            self.live += n_new;
            self.index[b] = [start as u32, l as u32 | flag];
            up.repacked += 1;
            up.index_changed += 1;
            up.ranges.push((start, start + n_new));
            changed.push(b);
        }
        if self.data.len() > 2 * self.live + (1 << 20) {
            *self = Atlas::new(mr, sel, self.layout)?;
            return Ok(self.full_update());
        }
        if self.layout == Interblock::Baked {
            self.rebake_neighbours(mr, sel, &changed, &mut up);
        }
        Ok(up)
    }

    /// [`Interblock::Baked`]: a block's border depends on its neighbours' levels, so the
    /// unchanged neighbours of the blocks whose level changed are written again in place.
    fn rebake_neighbours(
        &mut self,
        mr: &MultiresVolume,
        sel: &Selection,
        changed: &[usize],
        up: &mut AtlasUpdate,
    ) {
        let lay = mr.layout();
        let changed: std::collections::HashSet<usize> = changed.iter().copied().collect();
        let mut again = std::collections::BTreeSet::new();
        for &b in &changed {
            let c = lay.coords(b);
            for k in 0..27usize {
                let n = [k % 3, (k / 3) % 3, k / 9].map(|v| v as i64 - 1);
                let q = [0, 1, 2].map(|a| c[a] as i64 + n[a]);
                if (0..3).all(|a| q[a] >= 0 && q[a] < lay.grid[a] as i64) {
                    let nb = lay.linear(q.map(|v| v as usize));
                    if !changed.contains(&nb) {
                        again.insert(nb);
                    }
                }
            }
        }
        for nb in again {
            let [off, e] = self.index[nb];
            let l = (e & 0xff) as usize;
            let (start, n) = (off as usize, self.layout.slot_samples(lay.samples(l)));
            write_block(mr, &sel.levels, nb, l, self.layout, &mut self.data[start..start + n]);
            up.repacked += 1;
            up.ranges.push((start, start + n));
        }
    }

    /// What packing the whole atlas anew writes: every block, every sample.
    pub fn full_update(&self) -> AtlasUpdate {
        let blocks = self.index.len();
        AtlasUpdate {
            repacked: blocks,
            index_changed: blocks,
            ranges: vec![(0, self.data.len())],
            full: true,
        }
    }

    /// The layout of the slots.
    pub fn layout(&self) -> Interblock {
        self.layout
    }

    /// The samples (live and freed slots).
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// Per block `[offset, level | flags]` ([`Selection::flags`]).
    pub fn index(&self) -> &[[u32; 2]] {
        &self.index
    }

    /// Samples in live slots.
    pub fn live_samples(&self) -> usize {
        self.live
    }

    /// Bytes held: samples (with freed slots) and the index.
    pub fn byte_size(&self) -> usize {
        self.data.len() * 4 + self.index.len() * 8
    }
}

/// Block `n`'s own samples at level `l`, borrowed where they are held as a block.
fn own_at(mr: &MultiresVolume, n: usize, l: usize) -> Cow<'_, [f32]> {
    match mr.try_level(n, l) {
        Some(d) => Cow::Borrowed(d),
        None => Cow::Owned(blend::own_samples(mr, n, l)),
    }
}

/// Refuses to pack a streamed volume's selection with a block at a level not read yet, or in
/// [`Interblock::Padded`], whose borders read the neighbours at the block's own level.
fn check_resident(mr: &MultiresVolume, levels: &[u8], layout: Interblock) -> Result<()> {
    if !mr.is_streamed() {
        return Ok(());
    }
    if layout == Interblock::Padded {
        return Err(CoreError::InvalidParameter(
            "a streamed volume packs with interblock interpolation (blend or baked), not padded".into(),
        ));
    }
    match levels.iter().enumerate().find(|&(b, &l)| !mr.is_resident(b, l as usize)) {
        Some((b, l)) => Err(CoreError::InvalidParameter(format!(
            "block {b} of the streamed volume is not held at level {l}: read it first"
        ))),
        None => Ok(()),
    }
}

/// Writes block `b` at level `l` into `dst` (one slot of `layout`): its samples, x fastest,
/// and for [`Interblock::Padded`] a border of the neighbours' level-`l` samples (clamped at the
/// volume's faces), for [`Interblock::Baked`] a border baked from the blend of the selection
/// `levels` (one level per block; only [`Interblock::Baked`] reads it).
pub fn write_block(
    mr: &MultiresVolume,
    levels: &[u8],
    b: usize,
    l: usize,
    layout: Interblock,
    dst: &mut [f32],
) {
    let lay = mr.layout();
    let s = lay.samples(l);
    let c = lay.coords(b);
    match layout {
        Interblock::Baked => blend::write_baked(lay, levels, b, dst, &|n| own_at(mr, n, levels[n] as usize)),
        Interblock::Blend => match (l, mr.volume()) {
            (0, Some(vol)) => {
                with_voxels!(vol.data(), v => copy_level0(v, lay.dims, c.map(|c| c * s), s, dst))
            }
            // (Atlas::new and update checked that the block is held; its mean otherwise.)
            _ => match mr.try_level(b, l) {
                Some(src) if src.len() == dst.len() => dst.copy_from_slice(src),
                _ => dst.fill(mr.stats()[b].mean),
            },
        },
        Interblock::Padded => {
            let e = s + 2;
            let o = c.map(|c| (c * s) as i64 - 1);
            for z in 0..e {
                for y in 0..e {
                    for x in 0..e {
                        dst[x + e * (y + e * z)] =
                            mr.sample_at_level(l, [o[0] + x as i64, o[1] + y as i64, o[2] + z as i64]);
                    }
                }
            }
        }
    }
}

/// The voxels of the block at voxel origin `o`, `s` per edge, clamped at the far faces.
fn copy_level0<T: Voxel>(v: &[T], d: [usize; 3], o: [usize; 3], s: usize, dst: &mut [f32]) {
    for z in 0..s {
        for y in 0..s {
            let row = d[0] * ((o[1] + y).min(d[1] - 1) + d[1] * (o[2] + z).min(d[2] - 1));
            for x in 0..s {
                dst[x + s * (y + s * z)] = v[row + (o[0] + x).min(d[0] - 1)].to_f32();
            }
        }
    }
}
