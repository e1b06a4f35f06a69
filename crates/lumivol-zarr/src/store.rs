//! An opened OME-Zarr image: its multiscale metadata, each level's array, and reading a level
//! (or a box of it) into lumivol's x-fastest voxels in the LPS world.
//!
//! Axis mapping: the spatial axes named `x`, `y`, `z` (or, unnamed, the last spatial axis as
//! x, the one before as y, the first of three as z) become lumivol's index axes i, j, k. NGFF
//! 0.4/0.5 has no anatomical orientation, so the store's physical axes are taken as the world's
//! (x, y, z): `world = translation + scale·index`, converted to millimetres from the axes'
//! units. A negative scale is a flipped axis (direction −1). A 2-D image has one slice in z.

use crate::array_meta::{read_array_meta, ArrayMeta};
use crate::error::{Result, ZarrContext, ZarrError};
use crate::guard::GuardedStore;
use crate::location::Location;
use crate::meta::{read_multiscale, AxisKind, Multiscale};
use glam::{DMat3, DVec3};
use lumivol_core::{Geometry, Limits, ScalarType, Volume, Voxel, VoxelData};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use zarrs::array::{Array, ArraySubset, ElementOwned};

/// Most chunks one read may touch (a store chunked in single voxels would otherwise take
/// hours to read).
const MAX_CHUNKS_PER_READ: u64 = 1 << 22;

/// Which part of the image a read takes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Selection {
    /// The pyramid level (0: full resolution).
    pub level: usize,
    /// The channel, on a `c` axis (default 0, with a warning when there are several).
    pub channel: Option<usize>,
    /// The time point, on a `t` axis (default 0, likewise).
    pub time: Option<usize>,
    /// Refuse a read with missing chunks instead of reading them as the fill value.
    pub strict: bool,
}

/// What a read found besides the voxels.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReadReport {
    /// Chunk files the read needed.
    pub chunks: u64,
    /// Those absent from the store (read as the fill value, as Zarr specifies).
    pub missing: u64,
    /// Bytes read from the store.
    pub bytes_read: u64,
    /// Things the user should know (a channel chosen for them, chunks missing, a unit unknown).
    pub warnings: Vec<String>,
}

/// One pyramid level.
#[derive(Debug, Clone)]
pub struct Level {
    /// The array's path below the group.
    pub path: String,
    /// Its array metadata.
    pub meta: ArrayMeta,
    /// Its geometry in the LPS world (millimetres).
    pub geometry: Geometry,
    /// Its voxels along lumivol's i, j, k.
    pub dims: [usize; 3],
}

/// An opened OME-Zarr multiscale image on the local file system.
#[derive(Debug, Clone)]
pub struct OmeZarr {
    root: PathBuf,
    location: Location,
    /// The multiscale metadata.
    pub multiscale: Multiscale,
    /// The levels, finest first.
    pub levels: Vec<Level>,
    /// The array dimension of lumivol's i, j, k (k absent in a 2-D image).
    spatial: [Option<usize>; 3],
    /// Warnings found while opening (unknown units).
    pub warnings: Vec<String>,
}

/// Millimetres per unit of a UDUNITS length name; `None` for an unknown unit.
fn millimetres_per(unit: &str) -> Option<f64> {
    Some(match unit {
        "millimeter" | "millimetre" | "mm" => 1.0,
        "micrometer" | "micrometre" | "micron" | "um" | "µm" => 1e-3,
        "nanometer" | "nanometre" | "nm" => 1e-6,
        "picometer" | "pm" => 1e-9,
        "angstrom" => 1e-7,
        "centimeter" | "centimetre" | "cm" => 10.0,
        "decimeter" => 100.0,
        "meter" | "metre" | "m" => 1e3,
        "kilometer" => 1e6,
        _ => return None,
    })
}

impl OmeZarr {
    /// Opens the image group at `root`: reads and checks its multiscale metadata and every
    /// level's array metadata (shapes, chunks, data type, codecs). Reads no voxels.
    pub fn open(root: &Path) -> Result<OmeZarr> {
        let location = Location::of(root)?;
        let root = match &location {
            Location::Dir(p) => p.clone(),
            Location::Http(h) => PathBuf::from(h.url("")),
        };
        let multiscale = read_multiscale(&location)?;
        let spatial = spatial_dims(&multiscale);
        let mut warnings = Vec::new();
        let mut mm = [1.0; 3];
        for (k, d) in spatial.iter().enumerate() {
            let Some(unit) = d.and_then(|d| multiscale.axes[d].unit.as_deref()) else { continue };
            match millimetres_per(unit) {
                Some(f) => mm[k] = f,
                None => warnings.push(format!("unknown length unit {unit:?}: taken as millimetres")),
            }
        }
        let n = multiscale.axes.len();
        let mut levels = Vec::with_capacity(multiscale.datasets.len());
        let mut dtype = None;
        for d in &multiscale.datasets {
            let meta = read_array_meta(&location, &d.path, multiscale.version, n)?;
            if dtype.is_some_and(|t| t != meta.dtype) {
                return Err(ZarrError::Metadata(format!(
                    "level {:?} has another data type than level 0",
                    d.path
                )));
            }
            dtype = Some(meta.dtype);
            let dims = spatial.map(|s| s.map_or(Some(1), |s| usize::try_from(meta.shape[s]).ok()));
            let [Some(i), Some(j), Some(k)] = dims else {
                return Err(ZarrError::Metadata(format!(
                    "level {:?}: shape {:?} too large",
                    d.path, meta.shape
                )));
            };
            let pick = |v: &[f64], k: usize, default: f64| spatial[k].map_or(default, |s| v[s] * mm[k]);
            let scale = DVec3::new(pick(&d.scale, 0, 1.0), pick(&d.scale, 1, 1.0), pick(&d.scale, 2, 1.0));
            let origin = DVec3::new(
                pick(&d.translation, 0, 0.0),
                pick(&d.translation, 1, 0.0),
                pick(&d.translation, 2, 0.0),
            );
            let direction = DMat3::from_diagonal(scale.signum());
            let geometry = Geometry { spacing: scale.abs(), origin, direction };
            geometry.validate()?;
            levels.push(Level { path: d.path.clone(), meta, geometry, dims: [i, j, k] });
        }
        Ok(OmeZarr { root, location, multiscale, levels, spatial, warnings })
    }

    /// The store's folder (canonical), or its URL.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Level `l`'s chunk edge along lumivol's axis `k` (1 for an axis the store lacks).
    pub(crate) fn chunk_edge(&self, l: usize, k: usize) -> u64 {
        match (self.levels.get(l), self.spatial[k]) {
            (Some(lv), Some(d)) => lv.meta.chunks[d],
            _ => 1,
        }
    }

    /// Where the store lives.
    pub fn location(&self) -> &Location {
        &self.location
    }

    /// The voxel type (the same on every level).
    pub fn scalar_type(&self) -> ScalarType {
        self.levels[0].meta.dtype
    }

    /// Size of the axis of `kind` (1 when there is none).
    pub fn axis_len(&self, kind: AxisKind) -> u64 {
        self.multiscale.axes.iter().position(|a| a.kind == kind).map_or(1, |d| self.levels[0].meta.shape[d])
    }

    /// Reads the selected level whole into a volume, after checking it against `limits`.
    pub fn read_level(&self, sel: &Selection, limits: &Limits) -> Result<(Volume, ReadReport)> {
        let level = self.level(sel.level)?;
        if let Err(e) = limits.check(level.dims, level.meta.dtype) {
            let msg = match e {
                lumivol_core::CoreError::InvalidVolume(m) => m,
                other => other.to_string(),
            };
            let hint = self.coarser_hint(limits);
            return Err(ZarrError::TooLarge(format!("level {} of the store: {msg}; {hint}", sel.level)));
        }
        let [nx, ny, nz] = level.dims.map(|d| d as u64);
        let (data, report) = self.read_box(sel, [0, 0, 0], [nx, ny, nz])?;
        let vol = Volume::new(level.dims, data, level.geometry)?;
        Ok((vol, report))
    }

    /// The level, or an error naming how many there are.
    pub fn level(&self, l: usize) -> Result<&Level> {
        self.levels.get(l).ok_or_else(|| {
            ZarrError::Unsupported(format!(
                "level {l} asked for; the store has levels 0 to {}",
                self.levels.len() - 1
            ))
        })
    }

    /// "level N (dims) fits", or that none does.
    fn coarser_hint(&self, limits: &Limits) -> String {
        match self.levels.iter().position(|l| limits.check(l.dims, l.meta.dtype).is_ok()) {
            Some(k) => {
                let d = self.levels[k].dims;
                format!("choose a coarser level with --level {k} ({}x{}x{} fits)", d[0], d[1], d[2])
            }
            None => "no level of the store fits".to_string(),
        }
    }

    /// Reads the box `origin .. origin + size` (in lumivol's i, j, k voxels) of the selected
    /// level, x fastest.
    pub fn read_box(
        &self,
        sel: &Selection,
        origin: [u64; 3],
        size: [u64; 3],
    ) -> Result<(VoxelData, ReadReport)> {
        let level = self.level(sel.level)?;
        let meta = &level.meta;
        let mut report = ReadReport::default();
        let ranges = self.ranges(sel, origin, size, &mut report)?;
        let subset = ArraySubset::new_with_ranges(&ranges);
        let chunks: u64 = ranges
            .iter()
            .zip(&meta.chunks)
            .map(|(r, c)| r.end.div_ceil(*c) - r.start / c)
            .try_fold(1u64, |a, n| a.checked_mul(n))
            .unwrap_or(u64::MAX);
        if chunks > MAX_CHUNKS_PER_READ {
            return Err(ZarrError::Unsupported(format!(
                "the read touches {chunks} chunks of {:?} (at most {MAX_CHUNKS_PER_READ}): the store's chunks are too small",
                meta.chunks
            )));
        }
        let store = Arc::new(
            GuardedStore::new(&self.location, meta.compression, meta.decoded_chunk_bytes())
                .map_err(ZarrError::Zarr)?,
        );
        let path = format!("/{}", level.path);
        let array =
            Array::open(store.clone(), &path).zarr_ctx(|| format!("level {}: opening {path}", sel.level))?;
        store.reset();
        let what = || format!("level {}: reading", sel.level);
        let data = fetch_as(meta.dtype, &array, &subset).zarr_ctx(what)?;
        report.chunks = chunks;
        report.missing = store.missing();
        report.bytes_read = store.bytes_read();
        if report.missing > 0 {
            if sel.strict {
                return Err(ZarrError::MissingChunks {
                    level: sel.level,
                    missing: report.missing,
                    total: chunks,
                });
            }
            report.warnings.push(format!(
                "{} of {chunks} chunks of level {} are missing: read as the fill value",
                report.missing, sel.level
            ));
        }
        let sizes: Vec<u64> = ranges.iter().map(|r| r.end - r.start).collect();
        Ok((self.to_x_fastest(data, &sizes), report))
    }

    /// The array ranges of the box `origin .. origin + size` (lumivol's i, j, k) of the selected
    /// level, with the channel and time point chosen (warnings into `report`).
    pub(crate) fn ranges(
        &self,
        sel: &Selection,
        origin: [u64; 3],
        size: [u64; 3],
        report: &mut ReadReport,
    ) -> Result<Vec<std::ops::Range<u64>>> {
        let meta = &self.level(sel.level)?.meta;
        let mut ranges = Vec::with_capacity(meta.shape.len());
        for (d, axis) in self.multiscale.axes.iter().enumerate() {
            if let Some(k) = self.spatial.iter().position(|s| *s == Some(d)) {
                let end = origin[k].checked_add(size[k]).filter(|&e| e <= meta.shape[d] && size[k] > 0);
                let end = end.ok_or_else(|| {
                    ZarrError::Unsupported(format!("box {origin:?}+{size:?} outside level {}", sel.level))
                })?;
                ranges.push(origin[k]..end);
                continue;
            }
            let chosen = match axis.kind {
                AxisKind::Channel => sel.channel,
                AxisKind::Time => sel.time,
                _ => None,
            };
            let len = meta.shape[d];
            let i = chosen.unwrap_or(0) as u64;
            if i >= len {
                return Err(ZarrError::Unsupported(format!(
                    "{} {i} asked for; axis {:?} has {len}",
                    axis_word(axis.kind),
                    axis.name
                )));
            }
            if chosen.is_none() && len > 1 {
                if axis.kind == AxisKind::Other {
                    return Err(ZarrError::Unsupported(format!(
                        "axis {:?} of length {len} (only c and t can be chosen)",
                        axis.name
                    )));
                }
                report.warnings.push(format!(
                    "{len} {}s on axis {:?}: reading {} 0 (choose with --{})",
                    axis_word(axis.kind),
                    axis.name,
                    axis_word(axis.kind),
                    axis_word(axis.kind)
                ));
            }
            ranges.push(i..i + 1);
        }
        Ok(ranges)
    }

    /// Reorders a C-order buffer of the subset `sizes` so that i runs fastest, then j, then k.
    pub(crate) fn to_x_fastest(&self, data: VoxelData, sizes: &[u64]) -> VoxelData {
        let stride = |d: Option<usize>| d.map_or(0, |d| sizes[d + 1..].iter().product::<u64>() as usize);
        let [sx, sy, sz] = self.spatial.map(stride);
        let [nx, ny, nz] = [0, 1, 2].map(|k| self.spatial[k].map_or(1, |d| sizes[d] as usize));
        if sx == 1 && (ny == 1 || sy == nx) && (nz == 1 || sz == nx * ny) {
            return data;
        }
        lumivol_core::with_voxels!(data, v => {
            let mut out = Vec::with_capacity(v.len());
            for z in 0..nz {
                for y in 0..ny {
                    out.extend((0..nx).map(|x| v[x * sx + y * sy + z * sz]));
                }
            }
            Voxel::into_data(out)
        })
    }
}

/// "channel", "time", or "index".
fn axis_word(kind: AxisKind) -> &'static str {
    match kind {
        AxisKind::Channel => "channel",
        AxisKind::Time => "time",
        _ => "index",
    }
}

/// Reads `subset` as voxels of the store's type `ty`.
pub(crate) fn fetch_as(
    ty: ScalarType,
    array: &Array<GuardedStore>,
    subset: &ArraySubset,
) -> std::result::Result<VoxelData, zarrs::array::ArrayError> {
    match ty {
        ScalarType::U8 => fetch::<u8>(array, subset),
        ScalarType::I8 => fetch::<i8>(array, subset),
        ScalarType::U16 => fetch::<u16>(array, subset),
        ScalarType::I16 => fetch::<i16>(array, subset),
        ScalarType::U32 => fetch::<u32>(array, subset),
        ScalarType::I32 => fetch::<i32>(array, subset),
        ScalarType::F32 => fetch::<f32>(array, subset),
        ScalarType::F64 => fetch::<f64>(array, subset),
    }
}

/// Reads `subset` as voxels of `T`.
fn fetch<T: ElementOwned + Voxel>(
    array: &Array<GuardedStore>,
    subset: &ArraySubset,
) -> std::result::Result<VoxelData, zarrs::array::ArrayError> {
    array.retrieve_array_subset::<Vec<T>>(subset).map(T::into_data)
}

/// The array dimensions of lumivol's i, j, k: the spatial axes named x, y, z, or else by order.
fn spatial_dims(ms: &Multiscale) -> [Option<usize>; 3] {
    let space: Vec<usize> = (0..ms.axes.len()).filter(|&d| ms.axes[d].kind == AxisKind::Space).collect();
    let by_name =
        ["x", "y", "z"].map(|n| space.iter().copied().find(|&d| ms.axes[d].name.eq_ignore_ascii_case(n)));
    let named = by_name.iter().flatten().count();
    if named == space.len() {
        return by_name;
    }
    let mut r = space.iter().rev().copied();
    [r.next(), r.next(), r.next()]
}
