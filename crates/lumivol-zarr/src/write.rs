//! Writing a volume as a multiscale OME-Zarr image: NGFF 0.5 on Zarr v3 (default) or 0.4 on
//! Zarr v2, zstd-compressed chunks (optionally in shards, v3 only), a pyramid of 2×2×2 means
//! down to a level that fits one chunk, axes `z, y, x` in millimetres with scale and
//! translation per level.
//!
//! OME-Zarr stores only scale and translation, so a volume whose axes are flipped in the
//! world (a negative direction column, as NIfTI's RAS converted to LPS gives) is written with
//! its voxels flipped along that axis: the world position of every voxel stays the same. A
//! rotated (oblique) volume is refused. A value rescale (NIfTI slope, DICOM rescale) is
//! applied: such a volume is written as f32 values.

use crate::array_meta::MAX_CHUNK_BYTES;
use crate::error::{Result, ZarrContext, ZarrError};
use crate::meta::NgffVersion;
use crate::pyramid::{factors, halve};
use lumivol_core::progress::Progress;
use lumivol_core::volume::Voxel;
use lumivol_core::{with_voxels, CoreError, Geometry, Rescale, ScalarType, Volume, VoxelData};
use rayon::prelude::*;
use serde_json::{json, Value};
use std::path::Path;
use std::sync::Arc;
use zarrs::array::codec::ZstdCodec;
use zarrs::array::{Array, ArrayBuilder, ArrayMetadata, Element, FillValue};
use zarrs::filesystem::FilesystemStore;

/// How to write.
#[derive(Debug, Clone, PartialEq)]
pub struct WriteOptions {
    /// NGFF 0.5 (Zarr v3) or 0.4 (Zarr v2).
    pub version: NgffVersion,
    /// Chunk edge in voxels (chunks are cubes, clipped to the level).
    pub chunk: usize,
    /// Chunks per shard edge (Zarr v3 only): shards of `shard³` chunks.
    pub shard: Option<usize>,
    /// zstd compression level (1–22).
    pub zstd_level: i32,
    /// Levels to write; default: halve until the coarsest level fits in one chunk.
    pub levels: Option<usize>,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions { version: NgffVersion::V05, chunk: 64, shard: None, zstd_level: 3, levels: None }
    }
}

/// What was written.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WriteReport {
    /// The levels' dimensions (x, y, z), finest first.
    pub levels: Vec<[usize; 3]>,
    /// Things the user should know (flipped axes, an applied rescale).
    pub notes: Vec<String>,
}

impl WriteOptions {
    fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(ZarrError::Unsupported(m));
        if self.chunk == 0 || (self.chunk as u64).pow(3) * 8 > MAX_CHUNK_BYTES {
            return bad(format!("chunk edge {} (1 to 512)", self.chunk));
        }
        match self.shard {
            Some(_) if self.version == NgffVersion::V04 => {
                return bad("sharding needs Zarr v3 (NGFF 0.5)".into())
            }
            Some(s) if s == 0 || s * self.chunk > 1024 => {
                return bad(format!(
                    "{s} chunks of {} per shard edge (shards of at most 1024 voxels an edge)",
                    self.chunk
                ))
            }
            _ => {}
        }
        if !(1..=22).contains(&self.zstd_level) {
            return bad(format!("zstd level {} (1 to 22)", self.zstd_level));
        }
        if self.levels == Some(0) {
            return bad("0 levels".into());
        }
        Ok(())
    }

    /// The level count for a volume of `dims`.
    fn level_count(&self, dims: [usize; 3]) -> usize {
        let mut d = dims;
        let mut n = 1;
        while self.levels.map_or(d.iter().any(|&x| x > self.chunk), |l| n < l) && d.iter().any(|&x| x > 1) {
            let f = factors(d);
            d = [0, 1, 2].map(|k| d[k].div_ceil(f[k]));
            n += 1;
        }
        n
    }
}

/// Writes `vol` as a multiscale OME-Zarr image at `out` (which must not exist, or be an empty
/// folder), reporting progress per chunk written.
pub fn write(vol: &Volume, out: &Path, opts: &WriteOptions, progress: &dyn Progress) -> Result<WriteReport> {
    opts.validate()?;
    let io = |err| ZarrError::Io { path: out.to_path_buf(), err };
    if out.exists() && (!out.is_dir() || std::fs::read_dir(out).map_err(io)?.next().is_some()) {
        return Err(ZarrError::Unsupported(format!("{} exists (refusing to overwrite it)", out.display())));
    }
    std::fs::create_dir_all(out).map_err(io)?;
    let mut report = WriteReport::default();
    let mut level = storable(vol, &mut report.notes)?;
    let n = opts.level_count(level.dims());
    let grid = (opts.chunk * opts.shard.unwrap_or(1)) as u64;
    let total: u64 = (0..n)
        .scan(level.dims(), |d, _| {
            let chunks = d.iter().map(|&x| (x as u64).div_ceil(grid)).product::<u64>();
            let f = factors(*d);
            *d = [0, 1, 2].map(|k| d[k].div_ceil(f[k]));
            Some(chunks)
        })
        .sum();
    progress.start("writing", total);
    let store = Arc::new(FilesystemStore::new(out).zarr_ctx(|| out.display().to_string())?);
    let mut datasets = Vec::with_capacity(n);
    for l in 0..n {
        if l > 0 {
            level = halve(&level)?;
        }
        write_level(&store, &l.to_string(), &level, opts, progress)?;
        datasets.push(dataset(l, &level.geometry));
        report.levels.push(level.dims());
    }
    progress.finish();
    write_group(out, opts.version, &vol.name, datasets)?;
    Ok(report)
}

/// The volume as OME-Zarr can hold it: axes flipped to point along +x, +y, +z, the rescale
/// applied.
fn storable(vol: &Volume, notes: &mut Vec<String>) -> Result<Volume> {
    let g = vol.geometry;
    let mut flips = [false; 3];
    for (k, flip) in flips.iter_mut().enumerate() {
        let c = g.direction.col(k).to_array();
        let aligned =
            (0..3).all(|i| if i == k { (c[i].abs() - 1.0).abs() < 1e-6 } else { c[i].abs() < 1e-6 });
        if !aligned {
            return Err(ZarrError::Unsupported(format!(
                "the volume's axes are rotated in the world (direction {:?}); OME-Zarr stores only scale and translation (resample it first)",
                g.direction.to_cols_array()
            )));
        }
        *flip = c[k] < 0.0;
    }
    let d = vol.dims();
    let data = if vol.rescale != Rescale::default() {
        notes.push(format!(
            "value rescale {} * raw + {} applied: written as f32 values",
            vol.rescale.slope, vol.rescale.intercept
        ));
        let v = vol.rescale;
        with_voxels!(vol.data(), x => VoxelData::F32(x.iter().map(|&r| v.apply(r.to_f64()) as f32).collect()))
    } else {
        vol.data().clone()
    };
    let mut origin = g.origin;
    if flips.iter().any(|&f| f) {
        let names: Vec<&str> = (0..3).filter(|&k| flips[k]).map(|k| ["i", "j", "k"][k]).collect();
        notes.push(format!("axes {} point backwards in the world: written flipped", names.join(", ")));
        for k in (0..3).filter(|&k| flips[k]) {
            origin += g.direction.col(k) * g.spacing[k] * (d[k] - 1) as f64;
        }
    }
    let data = with_voxels!(&data, x => Voxel::into_data(flipped(x, d, flips)));
    let geometry = Geometry { spacing: g.spacing, origin, direction: glam::DMat3::IDENTITY };
    Ok(Volume::new(d, data, geometry)?.with_name(vol.name.clone()))
}

/// `v` with the axes of `flips` reversed.
fn flipped<T: Voxel>(v: &[T], d: [usize; 3], flips: [bool; 3]) -> Vec<T> {
    let at = |i: usize, k: usize| if flips[k] { d[k] - 1 - i } else { i };
    let mut out = Vec::with_capacity(v.len());
    for z in 0..d[2] {
        for y in 0..d[1] {
            let row = d[0] * (at(y, 1) + d[1] * at(z, 2));
            out.extend((0..d[0]).map(|x| v[row + at(x, 0)]));
        }
    }
    out
}

/// One level's `datasets` entry: scale and translation in z, y, x order.
fn dataset(l: usize, g: &Geometry) -> Value {
    json!({
        "path": l.to_string(),
        "coordinateTransformations": [
            {"type": "scale", "scale": [g.spacing.z, g.spacing.y, g.spacing.x]},
            {"type": "translation", "translation": [g.origin.z, g.origin.y, g.origin.x]},
        ]
    })
}

/// Writes the image group's metadata (`zarr.json`, or `.zgroup` and `.zattrs`).
fn write_group(out: &Path, version: NgffVersion, name: &str, datasets: Vec<Value>) -> Result<()> {
    let axis = |n: &str| json!({"name": n, "type": "space", "unit": "millimeter"});
    let mut ms = json!({
        "name": name,
        "axes": [axis("z"), axis("y"), axis("x")],
        "datasets": datasets,
        "type": "mean",
        "metadata": {"description": "means of 2x2x2 cells", "method": "lumivol convert"},
    });
    let put = |file: &str, v: &Value| -> Result<()> {
        let p = out.join(file);
        let text = serde_json::to_string_pretty(v).map_err(|e| ZarrError::Zarr(e.to_string()))?;
        std::fs::write(&p, text).map_err(|err| ZarrError::Io { path: p, err })
    };
    match version {
        NgffVersion::V05 => put(
            "zarr.json",
            &json!({"zarr_format": 3, "node_type": "group", "attributes": {"ome": {"version": "0.5", "multiscales": [ms]}}}),
        ),
        NgffVersion::V04 => {
            ms["version"] = json!("0.4");
            put(".zgroup", &json!({"zarr_format": 2}))?;
            put(".zattrs", &json!({"multiscales": [ms]}))
        }
    }
}

/// Zarr v3 and v2 names of a voxel type.
fn dtype_names(t: ScalarType) -> (&'static str, &'static str) {
    match t {
        ScalarType::U8 => ("uint8", "|u1"),
        ScalarType::I8 => ("int8", "|i1"),
        ScalarType::U16 => ("uint16", "<u2"),
        ScalarType::I16 => ("int16", "<i2"),
        ScalarType::U32 => ("uint32", "<u4"),
        ScalarType::I32 => ("int32", "<i4"),
        ScalarType::F32 => ("float32", "<f4"),
        ScalarType::F64 => ("float64", "<f8"),
    }
}

/// Creates level `path`'s array of `d` voxels of `ty` and stores its metadata.
fn create_array(
    store: &Arc<FilesystemStore>,
    path: &str,
    d: [usize; 3],
    ty: ScalarType,
    opts: &WriteOptions,
) -> Result<Array<FilesystemStore>> {
    let shape = vec![d[2] as u64, d[1] as u64, d[0] as u64];
    let chunk = opts.chunk as u64;
    let grid = chunk * opts.shard.unwrap_or(1) as u64;
    let (v3, v2) = dtype_names(ty);
    let key = format!("/{path}");
    let what = || format!("writing level {path}");
    let array = match opts.version {
        NgffVersion::V05 => {
            let fill = FillValue::from(vec![0u8; ty.size()]);
            let mut b = ArrayBuilder::new(shape.clone(), vec![grid; 3], v3, fill);
            b.bytes_to_bytes_codecs(vec![Arc::new(ZstdCodec::new(opts.zstd_level, false))]);
            if opts.shard.is_some() {
                b.subchunk_shape(vec![chunk; 3]);
            }
            b.dimension_names(Some(["z", "y", "x"]));
            b.build(store.clone(), &key).zarr_ctx(what)?
        }
        NgffVersion::V04 => {
            let meta = json!({
                "zarr_format": 2, "shape": shape, "chunks": [chunk, chunk, chunk], "dtype": v2,
                "compressor": {"id": "zstd", "level": opts.zstd_level}, "fill_value": 0,
                "order": "C", "filters": null, "dimension_separator": "/",
            });
            let meta = serde_json::from_value(meta).zarr_ctx(what)?;
            Array::new_with_metadata(store.clone(), &key, ArrayMetadata::V2(meta)).zarr_ctx(what)?
        }
    };
    array.store_metadata().zarr_ctx(what)?;
    Ok(array)
}

/// Stores every chunk (or shard) of `array` (`d` voxels, `g` per chunk edge) in parallel, the
/// `g`³ cube of chunk `c` (x, y, z chunk indices; z slowest, zero past the edge) made by
/// `make(c)`; a progress unit each, cancellable.
fn store_chunks<T: Element + Send + Sync>(
    array: &Array<FilesystemStore>,
    path: &str,
    d: [usize; 3],
    g: usize,
    progress: &dyn Progress,
    make: impl Fn([usize; 3]) -> Vec<T> + Sync,
) -> Result<()> {
    let counts = d.map(|x| x.div_ceil(g));
    let indices: Vec<[usize; 3]> = (0..counts[2])
        .flat_map(|z| (0..counts[1]).flat_map(move |y| (0..counts[0]).map(move |x| [x, y, z])))
        .collect();
    indices.par_iter().try_for_each(|&c| {
        if progress.cancelled() {
            return Err(ZarrError::Core(CoreError::Cancelled));
        }
        let buf = make(c);
        array
            .store_chunk(&[c[2] as u64, c[1] as u64, c[0] as u64], buf.as_slice())
            .zarr_ctx(|| format!("writing level {path}"))?;
        progress.advance(1);
        Ok(())
    })
}

/// Creates level `path`'s array and writes its chunks (or shards), in parallel.
fn write_level(
    store: &Arc<FilesystemStore>,
    path: &str,
    vol: &Volume,
    opts: &WriteOptions,
    progress: &dyn Progress,
) -> Result<()> {
    let d = vol.dims();
    let array = create_array(store, path, d, vol.scalar_type(), opts)?;
    let g = opts.chunk * opts.shard.unwrap_or(1);
    with_voxels!(vol.data(), v => store_chunks(&array, path, d, g, progress, |c| chunk_of(v, d, c, g)))
}

/// Writes a multiscale image of `dims` voxels whose level-`l` voxel `[x, y, z]` is
/// `f(l, [x, y, z])`, chunk by chunk in parallel, never holding a level in memory: stores
/// larger than memory (the out-of-core benchmark, `examples/big_store.rs`). `geometry` is
/// level 0's; each next level halves the previous one as [`write`]'s pyramid does (so `f`
/// should give the mean of the cell a coarse voxel covers, or near it).
pub fn write_generated<T: Voxel + Element + Send + Sync>(
    out: &Path,
    name: &str,
    dims: [usize; 3],
    geometry: Geometry,
    opts: &WriteOptions,
    f: &(dyn Fn(usize, [usize; 3]) -> T + Sync),
    progress: &dyn Progress,
) -> Result<WriteReport> {
    opts.validate()?;
    let io = |err| ZarrError::Io { path: out.to_path_buf(), err };
    if out.exists() {
        return Err(ZarrError::Unsupported(format!("{} exists (refusing to overwrite it)", out.display())));
    }
    std::fs::create_dir_all(out).map_err(io)?;
    let store = Arc::new(FilesystemStore::new(out).zarr_ctx(|| out.display().to_string())?);
    let n = opts.level_count(dims);
    let g = opts.chunk * opts.shard.unwrap_or(1);
    let (mut d, mut geo) = (dims, geometry);
    let mut report = WriteReport::default();
    let mut datasets = Vec::with_capacity(n);
    for l in 0..n {
        if l > 0 {
            let fk = factors(d);
            let fv = glam::DVec3::new(fk[0] as f64, fk[1] as f64, fk[2] as f64);
            geo = Geometry { spacing: geo.spacing * fv, origin: geo.index_to_world((fv - 1.0) * 0.5), ..geo };
            d = [0, 1, 2].map(|k| d[k].div_ceil(fk[k]));
        }
        progress.start(&format!("writing level {l}"), d.iter().map(|&x| x.div_ceil(g) as u64).product());
        let path = l.to_string();
        let array = create_array(&store, &path, d, T::TYPE, opts)?;
        store_chunks(&array, &path, d, g, progress, |c| {
            let o = c.map(|i| i * g);
            let mut buf = vec![T::from_f64(0.0); g * g * g];
            for z in 0..g.min(d[2] - o[2]) {
                for y in 0..g.min(d[1] - o[1]) {
                    for x in 0..g.min(d[0] - o[0]) {
                        buf[x + g * (y + g * z)] = f(l, [o[0] + x, o[1] + y, o[2] + z]);
                    }
                }
            }
            buf
        })?;
        progress.finish();
        datasets.push(dataset(l, &geo));
        report.levels.push(d);
    }
    write_group(out, opts.version, name, datasets)?;
    Ok(report)
}

/// The `g`³ cube of chunk `c` (x, y, z chunk indices) out of `v` (dims `d`), zero past the edge,
/// z slowest.
fn chunk_of<T: Voxel + Element>(v: &[T], d: [usize; 3], c: [usize; 3], g: usize) -> Vec<T> {
    let o = c.map(|i| i * g);
    let mut buf = vec![T::from_f64(0.0); g * g * g];
    let w = g.min(d[0] - o[0]);
    for z in 0..g.min(d[2] - o[2]) {
        for y in 0..g.min(d[1] - o[1]) {
            let src = o[0] + d[0] * (o[1] + y + d[1] * (o[2] + z));
            let dst = g * (y + g * z);
            buf[dst..dst + w].copy_from_slice(&v[src..src + w]);
        }
    }
    buf
}
