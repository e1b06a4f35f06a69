//! Scalar volumes kept in their own voxel type, with the geometry the file gives.
//!
//! A [`Volume`] stores voxels x-fastest (index `x + nx·(y + ny·z)`), in the type the file
//! stored them in ([`VoxelData`]), with an affine rescale `value = slope·raw + intercept`
//! (NIfTI `scl_slope`/`scl_inter`, DICOM rescale) applied on read, never to the storage.
//!
//! World space is **LPS** (x toward the patient's Left, y Posterior, z Superior), the convention
//! of DICOM, ITK and most NRRD files; readers of RAS formats (NIfTI) convert. The
//! [`Geometry`] maps voxel indices to world millimetres: `world = origin + D·diag(spacing)·index`,
//! with `D` the orthonormal-ish direction matrix whose columns are the index axes.

use crate::error::{CoreError, Result};
pub use crate::store::VoxelStore;
use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

/// The storage type of a voxel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScalarType {
    /// unsigned 8-bit
    U8,
    /// signed 8-bit
    I8,
    /// unsigned 16-bit
    U16,
    /// signed 16-bit
    I16,
    /// unsigned 32-bit
    U32,
    /// signed 32-bit
    I32,
    /// 32-bit float
    F32,
    /// 64-bit float
    F64,
}

impl ScalarType {
    /// Bytes per voxel.
    pub fn size(self) -> usize {
        match self {
            ScalarType::U8 | ScalarType::I8 => 1,
            ScalarType::U16 | ScalarType::I16 => 2,
            ScalarType::U32 | ScalarType::I32 | ScalarType::F32 => 4,
            ScalarType::F64 => 8,
        }
    }

    /// Lower-case name, as `lumivol info` prints it and `--raw-type` takes it.
    pub fn name(self) -> &'static str {
        match self {
            ScalarType::U8 => "u8",
            ScalarType::I8 => "i8",
            ScalarType::U16 => "u16",
            ScalarType::I16 => "i16",
            ScalarType::U32 => "u32",
            ScalarType::I32 => "i32",
            ScalarType::F32 => "f32",
            ScalarType::F64 => "f64",
        }
    }

    /// Parses the names [`ScalarType::name`] prints, plus common aliases (`uint8`, `float`, …).
    pub fn parse(s: &str) -> Option<ScalarType> {
        Some(match s.to_ascii_lowercase().as_str() {
            "u8" | "uint8" | "uchar" | "unsigned char" => ScalarType::U8,
            "i8" | "int8" | "char" | "signed char" => ScalarType::I8,
            "u16" | "uint16" | "ushort" | "unsigned short" => ScalarType::U16,
            "i16" | "int16" | "short" => ScalarType::I16,
            "u32" | "uint32" | "uint" | "unsigned int" => ScalarType::U32,
            "i32" | "int32" | "int" => ScalarType::I32,
            "f32" | "float32" | "float" => ScalarType::F32,
            "f64" | "float64" | "double" => ScalarType::F64,
            _ => return None,
        })
    }
}

/// A voxel type the renderer can sample without conversion of the whole volume.
pub trait Voxel: Copy + Send + Sync + 'static {
    /// The matching [`ScalarType`].
    const TYPE: ScalarType;
    /// The raw value as f32 (before the volume's rescale).
    fn to_f32(self) -> f32;
    /// The raw value as f64 (before the volume's rescale).
    fn to_f64(self) -> f64;
    /// Decodes one voxel from its bytes (`Self::TYPE.size()` of them).
    fn from_bytes(b: &[u8], little_endian: bool) -> Self;
    /// A raw value in this type: rounded to the nearest integer and saturated for integer
    /// types.
    fn from_f64(v: f64) -> Self;
    /// Voxels of this type as [`VoxelData`].
    fn into_data(v: Vec<Self>) -> VoxelData {
        Self::store_into_data(VoxelStore::owned(v))
    }
    /// Voxels of this type, owned or shared, as [`VoxelData`].
    fn store_into_data(v: VoxelStore<Self>) -> VoxelData;
    /// The voxels themselves as bytes when the type is `u8` (a sampler then loads a cell's
    /// corners two at a time), `None` for every other type.
    #[inline(always)]
    fn as_bytes(_v: &[Self]) -> Option<&[u8]> {
        None
    }
}

macro_rules! impl_voxel {
    ($t:ty, $st:ident $(, $bytes:ident)?) => {
        impl Voxel for $t {
            const TYPE: ScalarType = ScalarType::$st;
            $(
                #[inline(always)]
                fn as_bytes($bytes: &[u8]) -> Option<&[u8]> {
                    Some($bytes)
                }
            )?
            #[inline(always)]
            fn to_f32(self) -> f32 {
                self as f32
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            fn store_into_data(v: VoxelStore<Self>) -> VoxelData {
                VoxelData::$st(v)
            }
            #[inline(always)]
            fn from_f64(v: f64) -> Self {
                let float = matches!(ScalarType::$st, ScalarType::F32 | ScalarType::F64);
                (if float { v } else { v.round() }) as $t
            }
            #[inline]
            fn from_bytes(b: &[u8], little_endian: bool) -> Self {
                let mut a = [0u8; std::mem::size_of::<$t>()];
                a.copy_from_slice(&b[..std::mem::size_of::<$t>()]);
                if little_endian {
                    <$t>::from_le_bytes(a)
                } else {
                    <$t>::from_be_bytes(a)
                }
            }
        }
    };
}
impl_voxel!(u8, U8, v);
impl_voxel!(i8, I8);
impl_voxel!(u16, U16);
impl_voxel!(i16, I16);
impl_voxel!(u32, U32);
impl_voxel!(i32, I32);
impl_voxel!(f32, F32);
impl_voxel!(f64, F64);

/// Voxels in their own type, owned or shared with an owner kept alive ([`VoxelStore`]: it
/// dereferences to a slice, `VoxelData::U8(vec.into())` makes one from a `Vec`).
#[derive(Debug, Clone, PartialEq)]
#[allow(missing_docs)]
pub enum VoxelData {
    U8(VoxelStore<u8>),
    I8(VoxelStore<i8>),
    U16(VoxelStore<u16>),
    I16(VoxelStore<i16>),
    U32(VoxelStore<u32>),
    I32(VoxelStore<i32>),
    F32(VoxelStore<f32>),
    F64(VoxelStore<f64>),
}

/// Runs `$body` with `$v` bound to the typed [`VoxelStore`] (a slice) inside a [`VoxelData`].
#[macro_export]
macro_rules! with_voxels {
    ($data:expr, $v:ident => $body:expr) => {
        match $data {
            $crate::volume::VoxelData::U8($v) => $body,
            $crate::volume::VoxelData::I8($v) => $body,
            $crate::volume::VoxelData::U16($v) => $body,
            $crate::volume::VoxelData::I16($v) => $body,
            $crate::volume::VoxelData::U32($v) => $body,
            $crate::volume::VoxelData::I32($v) => $body,
            $crate::volume::VoxelData::F32($v) => $body,
            $crate::volume::VoxelData::F64($v) => $body,
        }
    };
}

impl VoxelData {
    /// The storage type.
    pub fn scalar_type(&self) -> ScalarType {
        match self {
            VoxelData::U8(_) => ScalarType::U8,
            VoxelData::I8(_) => ScalarType::I8,
            VoxelData::U16(_) => ScalarType::U16,
            VoxelData::I16(_) => ScalarType::I16,
            VoxelData::U32(_) => ScalarType::U32,
            VoxelData::I32(_) => ScalarType::I32,
            VoxelData::F32(_) => ScalarType::F32,
            VoxelData::F64(_) => ScalarType::F64,
        }
    }

    /// Number of voxels.
    pub fn len(&self) -> usize {
        with_voxels!(self, v => v.len())
    }

    /// True when there are no voxels.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// True if the voxels are borrowed from an owner (a numpy array, say) rather than owned.
    pub fn is_shared(&self) -> bool {
        with_voxels!(self, v => v.is_shared())
    }

    /// Raw value of voxel `i` as f64 (no rescale). Panics if `i` is out of range; for tests and
    /// one-off lookups, not for inner loops.
    pub fn get_f64(&self, i: usize) -> f64 {
        with_voxels!(self, v => v[i].to_f64())
    }

    /// Decodes `count` voxels of type `ty` from `bytes` (which must hold at least
    /// `count·ty.size()` bytes). Returns `None` if `bytes` is too short.
    pub fn from_bytes(ty: ScalarType, bytes: &[u8], count: usize, little_endian: bool) -> Option<VoxelData> {
        fn decode<T: Voxel>(bytes: &[u8], count: usize, le: bool) -> Option<Vec<T>> {
            let s = std::mem::size_of::<T>();
            let need = count.checked_mul(s)?;
            if bytes.len() < need {
                return None;
            }
            Some(bytes[..need].chunks_exact(s).map(|c| T::from_bytes(c, le)).collect())
        }
        Some(match ty {
            ScalarType::U8 => VoxelData::U8(bytes.get(..count)?.to_vec().into()),
            ScalarType::I8 => VoxelData::I8(bytes.get(..count)?.iter().map(|&b| b as i8).collect()),
            ScalarType::U16 => VoxelData::U16(decode(bytes, count, little_endian)?.into()),
            ScalarType::I16 => VoxelData::I16(decode(bytes, count, little_endian)?.into()),
            ScalarType::U32 => VoxelData::U32(decode(bytes, count, little_endian)?.into()),
            ScalarType::I32 => VoxelData::I32(decode(bytes, count, little_endian)?.into()),
            ScalarType::F32 => VoxelData::F32(decode(bytes, count, little_endian)?.into()),
            ScalarType::F64 => VoxelData::F64(decode(bytes, count, little_endian)?.into()),
        })
    }

    /// Little-endian bytes of the voxels (for writers).
    pub fn to_le_bytes(&self) -> Vec<u8> {
        match self {
            VoxelData::U8(v) => v.to_vec(),
            VoxelData::I8(v) => v.iter().map(|&x| x as u8).collect(),
            VoxelData::U16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            VoxelData::I16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            VoxelData::U32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            VoxelData::I32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            VoxelData::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            VoxelData::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
        }
    }
}

/// Where the voxels sit in world space (LPS millimetres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// Distance between voxel centres along each index axis, > 0.
    pub spacing: DVec3,
    /// World position of voxel (0, 0, 0).
    pub origin: DVec3,
    /// Unit direction of each index axis in world space (the columns).
    pub direction: DMat3,
}

impl Default for Geometry {
    fn default() -> Self {
        Geometry { spacing: DVec3::ONE, origin: DVec3::ZERO, direction: DMat3::IDENTITY }
    }
}

impl Geometry {
    /// Axis-aligned geometry with the given spacing, origin at zero.
    pub fn with_spacing(spacing: DVec3) -> Self {
        Geometry { spacing, ..Default::default() }
    }

    /// The matrix taking index offsets to world offsets: `D · diag(spacing)`.
    pub fn index_to_world_linear(&self) -> DMat3 {
        self.direction * DMat3::from_diagonal(self.spacing)
    }

    /// World position of a (fractional) voxel index.
    pub fn index_to_world(&self, index: DVec3) -> DVec3 {
        self.origin + self.index_to_world_linear() * index
    }

    /// Fractional voxel index of a world position.
    pub fn world_to_index(&self, world: DVec3) -> DVec3 {
        self.index_to_world_linear().inverse() * (world - self.origin)
    }

    /// Checks spacing and direction: spacing finite and > 0, direction invertible and finite.
    pub fn validate(&self) -> Result<()> {
        if !self.spacing.is_finite() || self.spacing.min_element() <= 0.0 {
            return Err(CoreError::InvalidVolume(format!(
                "spacing {:?} must be finite and > 0",
                self.spacing.to_array()
            )));
        }
        if !self.origin.is_finite() {
            return Err(CoreError::InvalidVolume("origin is not finite".into()));
        }
        let det = self.direction.determinant();
        if !det.is_finite() || det.abs() < 1e-6 {
            return Err(CoreError::InvalidVolume("direction matrix is singular or not finite".into()));
        }
        Ok(())
    }

    /// The name of the closest anatomical orientation of each index axis, e.g. `"LPS"` or
    /// `"RAS"`: for every axis the world axis it runs along most, with its sign.
    pub fn orientation_code(&self) -> String {
        let names = [('L', 'R'), ('P', 'A'), ('S', 'I')];
        (0..3)
            .map(|c| {
                let col = self.direction.col(c);
                let a = col.abs();
                let w = if a.x >= a.y && a.x >= a.z {
                    0
                } else if a.y >= a.z {
                    1
                } else {
                    2
                };
                if col[w] >= 0.0 {
                    names[w].0
                } else {
                    names[w].1
                }
            })
            .collect()
    }
}

/// A scalar volume: dims, voxels in their own type, geometry, and the value rescale.
#[derive(Debug, Clone, PartialEq)]
pub struct Volume {
    dims: [usize; 3],
    data: VoxelData,
    /// Where the voxels are in world space.
    pub geometry: Geometry,
    /// `value = slope·raw + intercept` (1, 0 when the file gives none).
    pub rescale: Rescale,
    /// Free text naming where the volume came from (file name, built-in name).
    pub name: String,
    /// The raw value range, derived from `data` once (the voxels never change after `new`).
    raw_range: Range,
}

/// The affine map from stored raw values to data values (e.g. Hounsfield units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rescale {
    /// Multiplier.
    pub slope: f64,
    /// Offset.
    pub intercept: f64,
}

impl Default for Rescale {
    fn default() -> Self {
        Rescale { slope: 1.0, intercept: 0.0 }
    }
}

impl Rescale {
    /// Applies the rescale.
    #[inline]
    pub fn apply(&self, raw: f64) -> f64 {
        self.slope * raw + self.intercept
    }
}

/// Minimum and maximum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Range {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

/// A histogram of data values over `[range.min, range.max]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// The value range the bins cover.
    pub range: Range,
    /// Voxel count per bin.
    pub counts: Vec<u64>,
}

impl Histogram {
    /// The data value at the centre of bin `i`.
    pub fn bin_center(&self, i: usize) -> f64 {
        let w = (self.range.max - self.range.min) / self.counts.len() as f64;
        self.range.min + (i as f64 + 0.5) * w
    }

    /// The value below which a fraction `q` (0..1) of the voxels lie (bin resolution).
    pub fn quantile(&self, q: f64) -> f64 {
        let total: u64 = self.counts.iter().sum();
        let target = (q.clamp(0.0, 1.0) * total as f64).ceil() as u64;
        let mut acc = 0;
        for (i, &c) in self.counts.iter().enumerate() {
            acc += c;
            if acc >= target.max(1) {
                return self.bin_center(i);
            }
        }
        self.range.max
    }
}

impl Volume {
    /// Builds a volume, checking that the voxel count matches `dims`, that no dimension is
    /// zero, that the geometry is valid and that float data holds no NaN or infinity.
    pub fn new(dims: [usize; 3], data: VoxelData, geometry: Geometry) -> Result<Volume> {
        if dims.contains(&0) {
            return Err(CoreError::InvalidVolume(format!("dimensions {dims:?} contain a zero")));
        }
        let n = dims[0]
            .checked_mul(dims[1])
            .and_then(|v| v.checked_mul(dims[2]))
            .ok_or_else(|| CoreError::InvalidVolume(format!("dimensions {dims:?} overflow")))?;
        if data.len() != n {
            return Err(CoreError::InvalidVolume(format!(
                "{} voxels for dimensions {}x{}x{} ({} expected)",
                data.len(),
                dims[0],
                dims[1],
                dims[2],
                n
            )));
        }
        geometry.validate()?;
        let bad = match &data {
            VoxelData::F32(v) => v.iter().filter(|x| !x.is_finite()).count(),
            VoxelData::F64(v) => v.iter().filter(|x| !x.is_finite()).count(),
            _ => 0,
        };
        if bad > 0 {
            return Err(CoreError::InvalidVolume(format!("{bad} voxels are NaN or infinite")));
        }
        let raw_range = min_max_of(&data);
        Ok(Volume { dims, data, geometry, rescale: Rescale::default(), name: String::new(), raw_range })
    }

    /// Sets the value rescale (builder style). Fails on a zero or non-finite slope.
    pub fn with_rescale(mut self, rescale: Rescale) -> Result<Volume> {
        if !rescale.slope.is_finite() || !rescale.intercept.is_finite() || rescale.slope == 0.0 {
            return Err(CoreError::InvalidVolume(format!(
                "rescale slope {} / intercept {} invalid",
                rescale.slope, rescale.intercept
            )));
        }
        self.rescale = rescale;
        Ok(self)
    }

    /// Sets the name (builder style).
    pub fn with_name(mut self, name: impl Into<String>) -> Volume {
        self.name = name.into();
        self
    }

    /// Voxels along x, y, z.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// The voxels.
    pub fn data(&self) -> &VoxelData {
        &self.data
    }

    /// The storage type.
    pub fn scalar_type(&self) -> ScalarType {
        self.data.scalar_type()
    }

    /// Number of voxels.
    pub fn voxel_count(&self) -> usize {
        self.data.len()
    }

    /// Linear index of voxel (x, y, z).
    #[inline]
    pub fn index(&self, x: usize, y: usize, z: usize) -> usize {
        x + self.dims[0] * (y + self.dims[1] * z)
    }

    /// Data value (rescaled) of voxel (x, y, z). Panics out of range; not for inner loops.
    pub fn value(&self, x: usize, y: usize, z: usize) -> f64 {
        self.rescale.apply(self.data.get_f64(self.index(x, y, z)))
    }

    /// Range of the raw stored values (computed once, when the volume was built).
    pub fn raw_range(&self) -> Range {
        self.raw_range
    }

    /// Range of the data values (after rescale).
    pub fn value_range(&self) -> Range {
        let r = self.raw_range();
        let (a, b) = (self.rescale.apply(r.min), self.rescale.apply(r.max));
        Range { min: a.min(b), max: a.max(b) }
    }

    /// Histogram of the data values with `bins` bins over the value range.
    pub fn histogram(&self, bins: usize) -> Histogram {
        let bins = bins.max(1);
        let range = self.value_range();
        let mut counts = vec![0u64; bins];
        let width = range.max - range.min;
        let rs = self.rescale;
        with_voxels!(&self.data, v => {
            for &x in v.iter() {
                let val = rs.apply(x.to_f64());
                let b = if width > 0.0 { (((val - range.min) / width) * bins as f64) as usize } else { 0 };
                counts[b.min(bins - 1)] += 1;
            }
        });
        Histogram { range, counts }
    }

    /// The world-space axis-aligned bounding box of the voxel centres (min, max corners).
    pub fn world_bounds(&self) -> (DVec3, DVec3) {
        let d = self.dims.map(|v| (v - 1) as f64);
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for c in 0..8 {
            let idx = DVec3::new(
                if c & 1 != 0 { d[0] } else { 0.0 },
                if c & 2 != 0 { d[1] } else { 0.0 },
                if c & 4 != 0 { d[2] } else { 0.0 },
            );
            let w = self.geometry.index_to_world(idx);
            lo = lo.min(w);
            hi = hi.max(w);
        }
        (lo, hi)
    }

    /// The world-space centre of the volume.
    pub fn world_center(&self) -> DVec3 {
        let d = DVec3::new(self.dims[0] as f64 - 1.0, self.dims[1] as f64 - 1.0, self.dims[2] as f64 - 1.0);
        self.geometry.index_to_world(d * 0.5)
    }

    /// Bytes the voxels occupy.
    pub fn byte_size(&self) -> usize {
        self.voxel_count() * self.scalar_type().size()
    }
}

/// A volume without its voxels: what a renderer needs of its box (dims, geometry, value
/// rescale, raw range). A streamed multiresolution volume (`multires::stream`) has only this
/// in memory; an in-memory one gives it by [`Volume::info`].
#[derive(Debug, Clone, PartialEq)]
pub struct VolumeInfo {
    /// Voxels along x, y, z at full resolution.
    pub dims: [usize; 3],
    /// The stored voxel type.
    pub scalar_type: ScalarType,
    /// Where the voxels are in world space.
    pub geometry: Geometry,
    /// `value = slope·raw + intercept`.
    pub rescale: Rescale,
    /// Free text naming where the volume came from.
    pub name: String,
    /// The raw value range (for a streamed volume: what the source could tell without reading
    /// every voxel, e.g. its coarsest levels).
    pub raw_range: Range,
}

impl VolumeInfo {
    /// Checks the dims (no zero, no overflow), the geometry, the rescale and the range.
    pub fn validate(&self) -> Result<()> {
        if self.dims.contains(&0) {
            return Err(CoreError::InvalidVolume(format!("dimensions {:?} contain a zero", self.dims)));
        }
        self.dims
            .iter()
            .try_fold(1usize, |a, &n| a.checked_mul(n))
            .ok_or_else(|| CoreError::InvalidVolume(format!("dimensions {:?} overflow", self.dims)))?;
        self.geometry.validate()?;
        let rs = self.rescale;
        if !rs.slope.is_finite() || !rs.intercept.is_finite() || rs.slope == 0.0 {
            return Err(CoreError::InvalidVolume("an invalid value rescale".into()));
        }
        let r = self.raw_range;
        if !(r.min.is_finite() && r.max.is_finite() && r.min <= r.max) {
            return Err(CoreError::InvalidVolume(format!("raw range {}..{} invalid", r.min, r.max)));
        }
        Ok(())
    }

    /// Range of the data values (after rescale).
    pub fn value_range(&self) -> Range {
        let r = self.raw_range;
        let (a, b) = (self.rescale.apply(r.min), self.rescale.apply(r.max));
        Range { min: a.min(b), max: a.max(b) }
    }

    /// Bytes the voxels would occupy in memory (saturating).
    pub fn byte_size(&self) -> u64 {
        self.dims.iter().fold(self.scalar_type.size() as u64, |a, &n| a.saturating_mul(n as u64))
    }
}

impl Volume {
    /// The volume without its voxels.
    pub fn info(&self) -> VolumeInfo {
        VolumeInfo {
            dims: self.dims,
            scalar_type: self.scalar_type(),
            geometry: self.geometry,
            rescale: self.rescale,
            name: self.name.clone(),
            raw_range: self.raw_range,
        }
    }
}

/// Range of raw values of `data`.
fn min_max_of(data: &VoxelData) -> Range {
    fn min_max<T: Voxel + PartialOrd>(v: &[T]) -> Range {
        let Some(&first) = v.first() else { return Range { min: 0.0, max: 0.0 } };
        // Compare in the native type (vectorises for integers); NaN is excluded by `new`.
        let (lo, hi) = v
            .iter()
            .fold((first, first), |(lo, hi), &x| (if x < lo { x } else { lo }, if x > hi { x } else { hi }));
        Range { min: lo.to_f64(), max: hi.to_f64() }
    }
    with_voxels!(data, v => min_max(v))
}

/// Limits a reader checks before it allocates what a header claims.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Most voxels a volume may have.
    pub max_voxels: usize,
    /// Most bytes the voxels may occupy.
    pub max_bytes: usize,
}

impl Default for Limits {
    /// 2³¹ voxels and 8 GiB: a 2048×1024×1024 volume.
    fn default() -> Self {
        Limits { max_voxels: 1 << 31, max_bytes: 8 << 30 }
    }
}

impl Limits {
    /// Checks `dims` of `ty` against the limits, with overflow-safe arithmetic. Returns the
    /// voxel count on success.
    pub fn check(&self, dims: [usize; 3], ty: ScalarType) -> Result<usize> {
        if dims.contains(&0) {
            return Err(CoreError::InvalidVolume(format!(
                "dimensions {}x{}x{} contain a zero",
                dims[0], dims[1], dims[2]
            )));
        }
        let n = dims[0].checked_mul(dims[1]).and_then(|v| v.checked_mul(dims[2]));
        let bytes = n.and_then(|n| n.checked_mul(ty.size()));
        match (n, bytes) {
            (Some(n), Some(b)) if n <= self.max_voxels && b <= self.max_bytes => Ok(n),
            _ => Err(CoreError::InvalidVolume(format!(
                "{}x{}x{} {} voxels exceed the limit of {} voxels / {} MiB",
                dims[0],
                dims[1],
                dims[2],
                ty.name(),
                self.max_voxels,
                self.max_bytes >> 20
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_wrong_count_and_nan() {
        assert!(Volume::new([2, 2, 2], VoxelData::U8(vec![0; 7].into()), Geometry::default()).is_err());
        let mut v = vec![0.0f32; 8];
        v[3] = f32::NAN;
        let e = Volume::new([2, 2, 2], VoxelData::F32(v.into()), Geometry::default()).unwrap_err();
        assert!(e.to_string().contains("NaN"), "{e}");
    }

    #[test]
    fn limits_refuse_huge_headers_without_overflow() {
        let l = Limits::default();
        assert!(l.check([100000, 100000, 100000], ScalarType::U8).is_err());
        assert!(l.check([usize::MAX, 2, 2], ScalarType::F64).is_err());
        assert_eq!(l.check([4, 4, 4], ScalarType::U16).unwrap(), 64);
    }

    #[test]
    fn geometry_round_trip_and_orientation_code() {
        let g = Geometry {
            spacing: DVec3::new(0.5, 1.0, 2.5),
            origin: DVec3::new(10.0, -3.0, 7.0),
            direction: DMat3::from_cols(-DVec3::X, DVec3::Y, -DVec3::Z),
        };
        let i = DVec3::new(3.0, 4.0, 5.0);
        let w = g.index_to_world(i);
        assert!((w - DVec3::new(10.0 - 1.5, 1.0, 7.0 - 12.5)).length() < 1e-12);
        assert!((g.world_to_index(w) - i).length() < 1e-12);
        assert_eq!(g.orientation_code(), "RPI");
    }

    #[test]
    fn histogram_and_range_use_rescale() {
        let v = Volume::new([4, 1, 1], VoxelData::U8(vec![0, 1, 2, 3].into()), Geometry::default())
            .unwrap()
            .with_rescale(Rescale { slope: 2.0, intercept: -1000.0 })
            .unwrap();
        assert_eq!(v.value_range(), Range { min: -1000.0, max: -994.0 });
        let h = v.histogram(4);
        assert_eq!(h.counts, vec![1, 1, 1, 1]);
        assert_eq!(v.value(2, 0, 0), -996.0);
    }
}
