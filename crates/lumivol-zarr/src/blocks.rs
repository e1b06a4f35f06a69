//! An OME-Zarr pyramid as the block source of a streamed multiresolution volume
//! (`lumivol_core::multires::stream`): Ljung block `b` at level `l` is the box of the store's
//! level `l` that the block covers, `(B >> l)³` samples from `b·(B >> l)` on each axis, read on
//! demand (only the chunks it touches), clamped at the far faces.
//!
//! A store level serves as level `l` when its spatial shape is the previous level's halved
//! (rounded up or down, an axis of one voxel kept) and its scale doubled: the pyramids
//! `lumivol convert`, `ome-zarr-py` and most tools write. Levels beyond the store's last such
//! level are made from it by 2×2×2 averaging of the block's box there. A store level made by
//! means (what `convert` writes) gives the in-memory blocks inside the volume; one made by
//! nearest sampling (ome-zarr-py's default) gives its own values, which are still the data.
//!
//! Every read goes through the [`crate::guard`] (one per level, opened once); missing chunks
//! read as the fill value and are reported ([`BlockSource::warnings`]), or with `strict` fail
//! the block (it is then drawn at a coarser level and reported).

use crate::error::{Result, ZarrContext, ZarrError};
use crate::guard::GuardedStore;
use crate::store::{fetch_as, OmeZarr, ReadReport, Selection};
use lumivol_core::multires::stream::{BlockKey, BlockSource};
use lumivol_core::multires::BlockLayout;
use lumivol_core::progress::Progress;
use lumivol_core::volume::{Range, VolumeInfo};
use lumivol_core::{CoreError, ScalarType, VoxelData};
use std::sync::{Arc, Mutex};
use zarrs::array::{Array, ArraySubset};

/// One store level opened for block reads.
struct OpenLevel {
    array: Array<GuardedStore>,
    store: Arc<GuardedStore>,
    dims: [usize; 3],
}

/// An OME-Zarr image read block by block.
pub struct ZarrBlocks {
    z: OmeZarr,
    sel: Selection,
    info: VolumeInfo,
    /// The store levels that halve the previous one, finest first.
    levels: Vec<OpenLevel>,
    warnings: Mutex<Vec<String>>,
}

impl std::fmt::Debug for ZarrBlocks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ZarrBlocks")
            .field("root", &self.z.root())
            .field("levels", &self.levels.len())
            .finish()
    }
}

/// True when `next` is `prev` halved (rounded either way; an axis of one voxel kept).
fn halves(prev: [usize; 3], next: [usize; 3]) -> bool {
    (0..3).all(|a| {
        if prev[a] == 1 {
            next[a] == 1
        } else {
            next[a] == prev[a] / 2 || next[a] == prev[a].div_ceil(2)
        }
    })
}

impl ZarrBlocks {
    /// Opens the image at `z` with channel, time and strictness from `sel` (its level is
    /// ignored: every usable level is opened). Reads no voxels.
    pub fn open(z: OmeZarr, sel: Selection) -> Result<ZarrBlocks> {
        let l0 = z.level(0)?;
        let info = VolumeInfo {
            dims: l0.dims,
            scalar_type: z.scalar_type(),
            geometry: l0.geometry,
            rescale: Default::default(),
            name: z.root().file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            raw_range: Range { min: 0.0, max: 0.0 },
        };
        let mut levels: Vec<OpenLevel> = Vec::new();
        let mut warnings = z.warnings.clone();
        for (k, lv) in z.levels.iter().enumerate() {
            if let Some(prev) = levels.last() {
                let ratio = [0, 1, 2].map(|a| lv.geometry.spacing[a] / z.levels[k - 1].geometry.spacing[a]);
                let doubled = (0..3).all(|a| {
                    let want = if prev.dims[a] == 1 { 1.0 } else { 2.0 };
                    (ratio[a] - want).abs() < 0.05 * want || prev.dims[a] == 1
                });
                if !halves(prev.dims, lv.dims) || !doubled {
                    warnings.push(format!(
                        "store level {k} ({:?}) does not halve level {} ({:?}): coarser levels are averaged from level {}",
                        lv.dims,
                        k - 1,
                        prev.dims,
                        k - 1
                    ));
                    break;
                }
            }
            let meta = &lv.meta;
            let store = Arc::new(
                GuardedStore::new(z.location(), meta.compression, meta.decoded_chunk_bytes())
                    .map_err(ZarrError::Zarr)?,
            );
            let path = format!("/{}", lv.path);
            let array =
                Array::open(store.clone(), &path).zarr_ctx(|| format!("level {k}: opening {path}"))?;
            store.reset();
            levels.push(OpenLevel { array, store, dims: lv.dims });
        }
        Ok(ZarrBlocks { z, sel, info, levels, warnings: Mutex::new(warnings) })
    }

    /// The store levels used as block levels.
    pub fn usable_levels(&self) -> usize {
        self.levels.len()
    }

    /// Chunks found missing so far, over every level.
    pub fn missing_chunks(&self) -> u64 {
        self.levels.iter().map(|l| l.store.missing()).sum()
    }

    /// Bytes read from the store so far.
    pub fn bytes_read(&self) -> u64 {
        self.levels.iter().map(|l| l.store.bytes_read()).sum()
    }

    /// The box `origin .. origin + size` of store level `k` (clamped to it), as f32, x fastest,
    /// with its size.
    fn read_box(&self, k: usize, origin: [usize; 3], size: [usize; 3]) -> Result<(Vec<f32>, [usize; 3])> {
        let lv = &self.levels[k];
        let o = [0, 1, 2].map(|a| origin[a].min(lv.dims[a] - 1));
        let n = [0, 1, 2].map(|a| size[a].min(lv.dims[a] - o[a]).max(1));
        let sel = Selection { level: k, ..self.sel };
        let mut report = ReadReport::default();
        let ranges = self.z.ranges(&sel, o.map(|v| v as u64), n.map(|v| v as u64), &mut report)?;
        let subset = ArraySubset::new_with_ranges(&ranges);
        let before = lv.store.missing();
        let what = || format!("level {k}: reading a block");
        let data = fetch_as(self.info.scalar_type, &lv.array, &subset).zarr_ctx(what)?;
        let missing = lv.store.missing() - before;
        if missing > 0 && self.sel.strict {
            return Err(ZarrError::MissingChunks { level: k, missing, total: missing });
        }
        let mut w = self.warnings.lock().unwrap_or_else(|e| e.into_inner());
        for m in report.warnings {
            if !w.contains(&m) {
                w.push(m);
            }
        }
        drop(w);
        let sizes: Vec<u64> = ranges.iter().map(|r| r.end - r.start).collect();
        let data = self.z.to_x_fastest(data, &sizes);
        Ok((to_f32(&data)?, n))
    }

    /// Block `b` of `layout` at Ljung level `l`.
    fn block(&self, layout: &BlockLayout, b: usize, l: usize) -> Result<Vec<f32>> {
        let k = l.min(self.levels.len() - 1);
        let e = layout.block >> k;
        let c = layout.coords(b);
        let (src, n) = self.read_box(k, c.map(|c| c * e), [e; 3])?;
        Ok(cut(&src, n, [0; 3], e, l - k))
    }
}

/// The `e³` box at `o` of `src` (`n` samples, x fastest; clamped at its far faces), then
/// halved `halvings` times by 2×2×2 means (the levels past the store's last).
fn cut(src: &[f32], n: [usize; 3], o: [usize; 3], e: usize, halvings: usize) -> Vec<f32> {
    let mut v = Vec::with_capacity(e * e * e);
    for z in 0..e {
        for y in 0..e {
            for x in 0..e {
                let p = [(o[0] + x).min(n[0] - 1), (o[1] + y).min(n[1] - 1), (o[2] + z).min(n[2] - 1)];
                v.push(src[p[0] + n[0] * (p[1] + n[1] * p[2])]);
            }
        }
    }
    let mut e = e;
    for _ in 0..halvings {
        v = lumivol_core::multires::halve_cube(&v, e);
        e /= 2;
    }
    v
}

/// The voxels as f32 (raw values).
fn to_f32(d: &VoxelData) -> Result<Vec<f32>> {
    let v: Vec<f32> =
        lumivol_core::with_voxels!(d, v => v.iter().map(|&x| lumivol_core::Voxel::to_f32(x)).collect());
    if v.iter().any(|x| !x.is_finite()) {
        return Err(ZarrError::Metadata("a chunk holds NaN or infinite values".into()));
    }
    Ok(v)
}

fn core_err(e: ZarrError) -> CoreError {
    match e {
        ZarrError::Core(c) => c,
        other => CoreError::InvalidVolume(other.to_string()),
    }
}

impl BlockSource for ZarrBlocks {
    fn info(&self) -> &VolumeInfo {
        &self.info
    }

    /// An 8- or 16-bit integer type's whole range (τ's table then holds every value a finer
    /// block can have); none for wider types (the base samples' range).
    fn raw_range_hint(&self) -> Option<Range> {
        let (min, max) = match self.info.scalar_type {
            ScalarType::U8 => (0.0, 255.0),
            ScalarType::I8 => (-128.0, 127.0),
            ScalarType::U16 => (0.0, 65535.0),
            ScalarType::I16 => (-32768.0, 32767.0),
            _ => return None,
        };
        Some(Range { min, max })
    }

    fn read_block(&self, layout: &BlockLayout, b: usize, l: usize) -> lumivol_core::Result<Vec<f32>> {
        if layout.dims != self.info.dims || b >= layout.block_count() || l >= layout.levels {
            return Err(CoreError::InvalidParameter(format!("no block {b} at level {l} in this store")));
        }
        self.block(layout, b, l).map_err(core_err)
    }

    /// The blocks in one chunk of the store level they are read from (at the same block level)
    /// share a group: one read of their chunk serves them all.
    fn group_of(&self, layout: &BlockLayout, key: BlockKey) -> u64 {
        let (b, l) = (key.0 as usize, key.1 as usize);
        let k = l.min(self.levels.len() - 1);
        let e = (layout.block >> k) as u64;
        let c = layout.coords(b);
        let ch = [0, 1, 2].map(|a| c[a] as u64 * e / self.z.chunk_edge(k, a).max(1));
        // (level, chunk x, y, z) in one number: 4 bits of level, 20 bits a chunk index.
        (l as u64) << 60 | (ch[2] & 0xfffff) << 40 | (ch[1] & 0xfffff) << 20 | (ch[0] & 0xfffff)
    }

    /// One read of the box the blocks cover together (inside one chunk), cut into blocks.
    fn read_group(&self, layout: &BlockLayout, keys: &[BlockKey]) -> Vec<lumivol_core::Result<Vec<f32>>> {
        let Some(&(_, l)) = keys.first() else { return Vec::new() };
        let (l, bad) = (l as usize, |m: String| CoreError::InvalidParameter(m));
        if layout.dims != self.info.dims
            || keys.iter().any(|&(b, kl)| b as usize >= layout.block_count() || kl as usize != l)
            || l >= layout.levels
        {
            return keys
                .iter()
                .map(|_| Err(bad("blocks of another store or level in one group".into())))
                .collect();
        }
        let k = l.min(self.levels.len() - 1);
        let e = layout.block >> k;
        let origin = |b: u32| layout.coords(b as usize).map(|c| c * e);
        let lo = keys.iter().fold([usize::MAX; 3], |m, &(b, _)| {
            let o = origin(b);
            [0, 1, 2].map(|a| m[a].min(o[a]))
        });
        let hi = keys.iter().fold([0; 3], |m, &(b, _)| {
            let o = origin(b);
            [0, 1, 2].map(|a| m[a].max(o[a] + e))
        });
        match self.read_box(k, lo, [0, 1, 2].map(|a| hi[a] - lo[a])) {
            Ok((src, n)) => keys
                .iter()
                .map(|&(b, _)| {
                    let o = origin(b);
                    Ok(cut(&src, n, [0, 1, 2].map(|a| o[a] - lo[a]), e, l - k))
                })
                .collect(),
            Err(e) => {
                let msg = e.to_string();
                keys.iter().map(|_| Err(CoreError::InvalidVolume(msg.clone()))).collect()
            }
        }
    }

    /// The level read in slabs of whole chunks along z (each a box of the store level holding
    /// one or more block rows), so that no chunk is decoded twice.
    fn read_level(
        &self,
        layout: &BlockLayout,
        l: usize,
        progress: &dyn Progress,
    ) -> lumivol_core::Result<Vec<f32>> {
        let s = layout.samples(l);
        let n3 = s * s * s;
        let mut out = vec![0f32; layout.block_count() * n3];
        let g = layout.grid;
        let k = l.min(self.levels.len() - 1);
        let e = layout.block >> k;
        let dims = self.levels[k].dims;
        let rows = (self.z.chunk_edge(k, 2) as usize / e).max(1);
        for bz0 in (0..g[2]).step_by(rows) {
            if progress.cancelled() {
                return Err(CoreError::Cancelled);
            }
            let nz = rows.min(g[2] - bz0);
            let (src, n) = self.read_box(k, [0, 0, bz0 * e], [dims[0], dims[1], nz * e]).map_err(core_err)?;
            for bz in bz0..bz0 + nz {
                for by in 0..g[1] {
                    for bx in 0..g[0] {
                        let b = layout.linear([bx, by, bz]);
                        let v = cut(&src, n, [bx * e, by * e, (bz - bz0) * e], e, l - k);
                        out[b * n3..(b + 1) * n3].copy_from_slice(&v);
                    }
                }
            }
            progress.advance((nz * g[0] * g[1]) as u64);
        }
        Ok(out)
    }

    fn warnings(&self) -> Vec<String> {
        let mut w = self.warnings.lock().unwrap_or_else(|e| e.into_inner()).clone();
        let missing = self.missing_chunks();
        if missing > 0 {
            w.push(format!("{missing} chunks of the store are missing: read as the fill value"));
        }
        w
    }
}
