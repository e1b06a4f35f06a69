//! `lumivol.Volume`: a numpy array (or a file) as the engine's volume, and back.
//!
//! **Axis order.** The array is indexed `[z, y, x]` (numpy's C order with x fastest, as
//! SimpleITK's `GetArrayFromImage` gives it); `spacing` and `origin` are given along x, y, z;
//! `direction` is the 3×3 matrix whose columns are the x, y, z index axes in world space (LPS),
//! row-major as ITK's `GetDirection` returns it. A nibabel array is indexed `[x, y, z]`: pass
//! `img.get_fdata().T` (or `lumivol.Volume.from_nibabel(img)`).
//!
//! **Memory.** A C-contiguous, aligned array of a supported dtype is not copied: the volume's
//! voxels are the array's memory ([`VoxelStore::shared`]), and the volume keeps the array
//! alive. Don't write to the array while the volume lives (its value range and empty-space
//! tables are computed once, and a render may be reading it). Any other layout (Fortran order,
//! strided views) is copied once into owned storage, as is every array with `copy=True`.
//! `Volume.to_numpy()` is a read-only view of the volume's voxels, no copy, either way.

use crate::error;
use glam::{DMat3, DVec3};
use lumivol_core::phantom::Builtin;
use lumivol_core::{with_voxels, Geometry, Limits, Rescale, Volume, VoxelData, VoxelStore};
use lumivol_io::ReadOptions;
use numpy::ndarray::ArrayView3;
use numpy::{Element, PyArray, PyArray3, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::path::PathBuf;
use std::sync::Arc;

/// Where a volume came from: what pickling it writes.
#[derive(Debug, Clone)]
pub enum Source {
    /// `lumivol.open(path, max_voxels)`: pickled by path.
    File(PathBuf, usize),
    /// `lumivol.builtin(name, size)`: pickled by name.
    Builtin(String, usize),
    /// A numpy array: pickled by its voxels.
    Array,
}

/// A scalar volume: voxels in their own type, spacing, origin, direction (LPS), rescale.
///
/// `Volume(array, spacing=(1, 1, 1), origin=(0, 0, 0), direction=None, rescale=(1, 0),
/// name="", copy=False)`: `array` is a 3-D numpy array indexed `[z, y, x]` of u8, i8, u16,
/// i16, u32, i32, f32 or f64 — shared without a copy when C-contiguous (don't write to it while
/// the volume lives), copied once otherwise or with `copy=True`; `spacing` and `origin` along
/// x, y, z; `direction` a 3×3 matrix whose columns are the index axes (identity by default);
/// `rescale` (slope, intercept) maps stored values to data values.
#[pyclass(name = "Volume", module = "lumivol", frozen)]
pub struct PyVolume {
    /// The engine's volume.
    pub vol: Arc<Volume>,
    /// Where it came from.
    pub source: Source,
}

/// `what` as `n` floats, from any sequence or numpy array.
fn floats(obj: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Vec<f64>> {
    let np = obj.py().import("numpy")?;
    let arr = np
        .call_method1("asarray", (obj, "float64"))
        .map_err(|_| error::value(format!("{what}: expected {n} numbers")))?;
    let flat: Vec<f64> = arr.call_method0("ravel")?.call_method0("tolist")?.extract()?;
    if flat.len() != n {
        return Err(error::value(format!("{what}: expected {n} numbers, got {}", flat.len())));
    }
    Ok(flat)
}

/// Keeps a numpy array (and so its memory) alive for the volume that shares it.
struct KeepAlive(#[allow(dead_code)] Py<PyAny>);

/// The voxels of a 3-D array of element type `T`, in C order (x fastest), if it is one:
/// shared with the array when it is C-contiguous and aligned (and `copy` is false), else
/// copied.
fn voxels_of<T: Element + Copy + lumivol_core::Voxel>(
    a: &Bound<'_, PyAny>,
    copy: bool,
) -> Option<PyResult<(VoxelData, [usize; 3])>> {
    let arr = a.cast::<PyArray3<T>>().ok()?;
    let shape = arr.shape();
    let dims = [shape[2], shape[1], shape[0]];
    let ptr = arr.data() as *const T;
    let aligned = ptr.is_aligned();
    if !copy && arr.is_c_contiguous() && aligned && !ptr.is_null() {
        let owner = std::sync::Arc::new(KeepAlive(arr.clone().into_any().unbind()));
        // SAFETY: a C-contiguous, aligned array of `len` values of `T` at `ptr`; the memory
        // lives as long as the array, which `owner` keeps alive. That nothing writes it while
        // the volume lives is the documented rule of `Volume` (see the module docs).
        let store = unsafe { VoxelStore::shared(ptr, arr.len(), owner) };
        return Some(Ok((T::store_into_data(store), dims)));
    }
    let ro = match arr.try_readonly() {
        Ok(r) => r,
        Err(e) => return Some(Err(error::value(format!("the array cannot be read: {e}")))),
    };
    let v: Vec<T> = ro.as_array().iter().copied().collect();
    Some(Ok((T::into_data(v), dims)))
}

fn array_voxels(array: &Bound<'_, PyAny>, copy: bool) -> PyResult<(VoxelData, [usize; 3])> {
    let untyped = array.cast::<PyUntypedArray>().map_err(|_| {
        error::value(format!(
            "expected a numpy array indexed [z, y, x], got {}",
            array.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    })?;
    if untyped.ndim() != 3 {
        return Err(error::value(format!(
            "expected a 3-D array indexed [z, y, x], got shape {:?}",
            untyped.shape()
        )));
    }
    let found = voxels_of::<u8>(array, copy)
        .or_else(|| voxels_of::<i8>(array, copy))
        .or_else(|| voxels_of::<u16>(array, copy))
        .or_else(|| voxels_of::<i16>(array, copy))
        .or_else(|| voxels_of::<u32>(array, copy))
        .or_else(|| voxels_of::<i32>(array, copy))
        .or_else(|| voxels_of::<f32>(array, copy))
        .or_else(|| voxels_of::<f64>(array, copy));
    found.unwrap_or_else(|| {
        let dtype: String = untyped.dtype().getattr("str").and_then(|s| s.extract()).unwrap_or_default();
        Err(error::value(format!(
            "unsupported dtype {dtype}: lumivol stores uint8, int8, uint16, int16, uint32, int32, float32 \
             or float64 in native byte order (convert with array.astype(...))"
        )))
    })
}

impl PyVolume {
    /// Wraps an engine volume.
    pub fn wrap(vol: Volume, source: Source) -> PyVolume {
        PyVolume { vol: Arc::new(vol), source }
    }
}

#[pymethods]
impl PyVolume {
    #[new]
    #[pyo3(signature = (array, spacing=None, origin=None, direction=None, rescale=None, name=None, copy=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        array: &Bound<'_, PyAny>,
        spacing: Option<&Bound<'_, PyAny>>,
        origin: Option<&Bound<'_, PyAny>>,
        direction: Option<&Bound<'_, PyAny>>,
        rescale: Option<(f64, f64)>,
        name: Option<String>,
        copy: bool,
    ) -> PyResult<PyVolume> {
        let (data, dims) = array_voxels(array, copy)?;
        let mut g = Geometry::default();
        if let Some(s) = spacing {
            g.spacing = DVec3::from_slice(&floats(s, 3, "spacing")?);
        }
        if let Some(o) = origin {
            g.origin = DVec3::from_slice(&floats(o, 3, "origin")?);
        }
        if let Some(d) = direction {
            let rows = floats(d, 9, "direction (a 3x3 matrix)")?;
            g.direction = DMat3::from_cols_slice(&rows).transpose();
        }
        let mut vol = Volume::new(dims, data, g).map_err(error::core)?;
        if let Some((slope, intercept)) = rescale {
            vol = vol.with_rescale(Rescale { slope, intercept }).map_err(error::core)?;
        }
        Ok(PyVolume::wrap(vol.with_name(name.unwrap_or_default()), Source::Array))
    }

    /// The voxels as a read-only numpy array indexed `[z, y, x]`, in their stored type (before
    /// `rescale`): a view of the volume's memory, no copy.
    fn to_numpy<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let vol = slf.get().vol.clone();
        let [nx, ny, nz] = vol.dims();
        let owner = slf.clone().into_any();
        let arr = with_voxels!(vol.data(), v => {
            let view = ArrayView3::from_shape((nz, ny, nx), &v[..]).map_err(|e| error::value(e.to_string()))?;
            // SAFETY: the array borrows the volume's voxels, which never change after the
            // volume is built (it is frozen) and live as long as `owner`, which the array
            // keeps alive as its base.
            unsafe { PyArray::borrow_from_array(&view, owner) }.into_any()
        });
        let kw = PyDict::new(slf.py());
        kw.set_item("write", false)?;
        arr.call_method("setflags", (), Some(&kw))?;
        Ok(arr)
    }

    /// `(nz, ny, nx)`: the shape of `to_numpy()`.
    #[getter]
    fn shape(&self) -> (usize, usize, usize) {
        let [x, y, z] = self.vol.dims();
        (z, y, x)
    }

    /// `(nx, ny, nz)`: voxels along x, y, z.
    #[getter]
    fn dims(&self) -> (usize, usize, usize) {
        let [x, y, z] = self.vol.dims();
        (x, y, z)
    }

    /// The stored type: `"u8"`, `"i16"`, `"f32"`, …
    #[getter]
    fn dtype(&self) -> &'static str {
        self.vol.scalar_type().name()
    }

    /// Spacing along x, y, z (world units, millimetres).
    #[getter]
    fn spacing(&self) -> (f64, f64, f64) {
        let s = self.vol.geometry.spacing;
        (s.x, s.y, s.z)
    }

    /// World (LPS) position of voxel (0, 0, 0).
    #[getter]
    fn origin(&self) -> (f64, f64, f64) {
        let o = self.vol.geometry.origin;
        (o.x, o.y, o.z)
    }

    /// The 3×3 direction matrix, rows; its columns are the x, y, z index axes in LPS.
    #[getter]
    fn direction(&self) -> Vec<Vec<f64>> {
        let m = self.vol.geometry.direction.transpose().to_cols_array_2d();
        m.iter().map(|r| r.to_vec()).collect()
    }

    /// `(slope, intercept)`: data value = slope · stored value + intercept.
    #[getter]
    fn rescale(&self) -> (f64, f64) {
        (self.vol.rescale.slope, self.vol.rescale.intercept)
    }

    /// `(min, max)` of the data values (after rescale).
    #[getter]
    fn value_range(&self) -> (f64, f64) {
        let r = self.vol.value_range();
        (r.min, r.max)
    }

    /// The file name or built-in name it came from (empty for arrays unless given).
    #[getter]
    fn name(&self) -> String {
        self.vol.name.clone()
    }

    /// The file it was opened from, or None.
    #[getter]
    fn path(&self) -> Option<PathBuf> {
        match &self.source {
            Source::File(p, _) => Some(p.clone()),
            _ => None,
        }
    }

    /// `(name, size)` of the built-in volume it is, or None.
    #[getter]
    fn builtin(&self) -> Option<(String, usize)> {
        match &self.source {
            Source::Builtin(n, s) => Some((n.clone(), *s)),
            _ => None,
        }
    }

    /// True if the voxels are the numpy array's memory (no copy was made).
    #[getter]
    fn is_shared(&self) -> bool {
        self.vol.data().is_shared()
    }

    /// Bytes of voxel storage.
    #[getter]
    fn nbytes(&self) -> usize {
        self.vol.byte_size()
    }

    /// Pickled by path (opened files), by name (built-ins) or by voxels (arrays).
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let pkg = py.import("lumivol")?;
        let me = slf.get();
        match &me.source {
            Source::File(p, max) => (pkg.getattr("open")?, (p.clone(), *max)).into_pyobject(py),
            Source::Builtin(n, s) => (pkg.getattr("builtin")?, (n.clone(), *s)).into_pyobject(py),
            Source::Array => {
                let args = (
                    Self::to_numpy(slf)?,
                    me.spacing(),
                    me.origin(),
                    me.direction(),
                    me.rescale(),
                    me.vol.name.clone(),
                );
                (slf.get_type(), args).into_pyobject(py)
            }
        }
    }

    fn __repr__(&self) -> String {
        let [x, y, z] = self.vol.dims();
        let s = self.vol.geometry.spacing;
        let what = match &self.source {
            Source::File(p, _) => format!(" from {}", p.display()),
            Source::Builtin(n, _) => format!(" built-in {n}"),
            Source::Array => String::new(),
        };
        format!(
            "<lumivol.Volume{what} {x}x{y}x{z} (x, y, z) {} spacing ({}, {}, {}) {}>",
            self.vol.scalar_type().name(),
            s.x,
            s.y,
            s.z,
            self.vol.geometry.orientation_code()
        )
    }
}

/// Reads a volume file (NIfTI, NRRD, MetaImage, VTK, VTI, SLC, a DICOM directory) as
/// `lumivol render` does: `OSError` (`FileNotFoundError`) when it cannot be read.
#[pyfunction]
#[pyo3(signature = (path, max_voxels=1usize << 31))]
pub fn open(py: Python<'_>, path: PathBuf, max_voxels: usize) -> PyResult<PyVolume> {
    let limits = Limits { max_voxels, ..Limits::default() };
    let opts = ReadOptions { limits, ..ReadOptions::default() };
    let vol = py.detach(|| lumivol_io::load(&path, &opts)).map_err(error::file)?;
    Ok(PyVolume::wrap(vol, Source::File(path, max_voxels)))
}

/// A built-in volume: `"shepp-logan"`, `"marschner-lobb"` or `"ao-scene"`, `size`³ voxels.
#[pyfunction]
#[pyo3(signature = (name="shepp-logan", size=64))]
pub fn builtin(name: &str, size: usize) -> PyResult<PyVolume> {
    let b = Builtin::parse(name).ok_or_else(|| {
        error::value(format!("unknown built-in volume {name:?} (choose from {})", Builtin::NAMES.join(", ")))
    })?;
    if !(2..=1024).contains(&size) {
        return Err(error::value(format!("built-in size {size} must be between 2 and 1024")));
    }
    let vol = b.generate(size).map_err(error::core)?;
    Ok(PyVolume::wrap(vol, Source::Builtin(name.to_string(), size)))
}
