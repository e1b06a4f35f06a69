//! What the Python half needs beside volumes and sessions: transfer functions (our JSON,
//! ParaView presets, the built-in presets), scenes (checked, read, their volumes), image
//! metrics, the Monte Carlo reference, PNG bytes for Jupyter.

use crate::error;
use crate::session::{rgba8, scene};
use crate::volume::{PyVolume, Source};
use crate::work;
use lumivol_core::metrics::Rgb;
use lumivol_core::presets::{self, PRESETS};
use lumivol_core::render::RenderParams;
use lumivol_core::scene::{Scene, SceneInput, ViewCamera, SCENE_VERSION};
use lumivol_core::{Histogram, TransferFunction};
use lumivol_engine::reference::ReferenceParams;
use lumivol_engine::{View, VolumeContext};
use numpy::{PyArray3, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyFileNotFoundError;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Adds the functions to the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(tf_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(tf_preset, m)?)?;
    m.add_function(wrap_pyfunction!(preset_names, m)?)?;
    m.add_function(wrap_pyfunction!(default_iso, m)?)?;
    m.add_function(wrap_pyfunction!(default_scene_json, m)?)?;
    m.add_function(wrap_pyfunction!(scene_check, m)?)?;
    m.add_function(wrap_pyfunction!(scene_read, m)?)?;
    m.add_function(wrap_pyfunction!(scene_volume, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(png_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(reference, m)?)?;
    m.add("SCENE_VERSION", SCENE_VERSION)?;
    Ok(())
}

fn tf_json(tf: &TransferFunction) -> PyResult<String> {
    serde_json::to_string(tf).map_err(|e| error::value(e.to_string()))
}

fn tf_of(json: &str) -> PyResult<TransferFunction> {
    TransferFunction::from_any_json(json).map_err(error::core)
}

/// Our JSON or a ParaView preset, checked, as our JSON.
#[pyfunction]
fn tf_from_json(text: &str) -> PyResult<String> {
    tf_json(&tf_of(text)?)
}

/// The built-in preset `name` for `volume` (`auto` reads its histogram), as our JSON.
#[pyfunction]
fn tf_preset(volume: &Bound<'_, PyVolume>, name: &str) -> PyResult<String> {
    let vol = &volume.get().vol;
    let hist = if name == "auto" {
        vol.histogram(256)
    } else {
        Histogram { range: vol.value_range(), counts: vec![] }
    };
    let names: Vec<&str> = PRESETS.iter().map(|p| p.0).collect();
    let tf = presets::preset(name, &hist)
        .ok_or_else(|| error::value(format!("unknown preset {name:?} (choose from {})", names.join(", "))))?;
    tf_json(&tf)
}

/// The built-in presets: `[(name, description)]`.
#[pyfunction]
fn preset_names() -> Vec<(&'static str, &'static str)> {
    PRESETS.to_vec()
}

/// The iso-value `lumivol render` takes when none is given: where τ's opacity starts.
#[pyfunction]
fn default_iso(volume: &Bound<'_, PyVolume>, tf: &str) -> PyResult<f64> {
    let resolved = tf_of(tf)?.resolved(volume.get().vol.value_range());
    Ok(resolved.opacity.iter().find(|p| p[1] > 0.0).map_or(0.0, |p| p[0]))
}

/// A scene with every default (the CLI's and the viewer's), as JSON.
#[pyfunction]
fn default_scene_json() -> PyResult<String> {
    let range = Histogram { range: lumivol_core::Range { min: 0.0, max: 1.0 }, counts: vec![] };
    let tf = presets::preset("grey-ramp", &range).ok_or_else(|| error::value("no grey-ramp preset"))?;
    let s = Scene {
        version: SCENE_VERSION,
        input: SceneInput::Builtin { name: "shepp-logan".into(), size: 64 },
        transfer_function: tf,
        camera: ViewCamera::default(),
        render: RenderParams::default(),
        technique: Default::default(),
        lao: Default::default(),
        glp: Default::default(),
        dao: Default::default(),
        vicinity: Default::default(),
        glp_ambient: true,
        lod: None,
        stream: None,
    };
    Ok(s.to_json_string())
}

/// A scene's JSON checked (every error says what is wrong), as the CLI writes it.
#[pyfunction]
fn scene_check(json: &str) -> PyResult<String> {
    Ok(scene(json)?.to_json_string())
}

/// Reads and checks a scene file as `lumivol render --scene` does: `path: message`.
#[pyfunction]
fn scene_read(path: PathBuf) -> PyResult<String> {
    let text = std::fs::read_to_string(&path).map_err(|e| {
        let msg = format!("{}: {e}", path.display());
        if e.kind() == std::io::ErrorKind::NotFound {
            PyFileNotFoundError::new_err(msg)
        } else {
            pyo3::exceptions::PyOSError::new_err(msg)
        }
    })?;
    let s = Scene::from_json_str(&text).map_err(|e| error::value(format!("{}: {e}", path.display())))?;
    Ok(s.to_json_string())
}

/// The volume a scene names; a relative path is relative to `dir` (the scene file's folder).
#[pyfunction]
fn scene_volume(py: Python<'_>, json: &str, dir: PathBuf) -> PyResult<PyVolume> {
    let s = scene(json)?;
    let input = s.input.resolve(&dir);
    let source = match &input {
        SceneInput::File { path } => Source::File(path.clone(), lumivol_core::Limits::default().max_voxels),
        SceneInput::Builtin { name, size } => Source::Builtin(name.clone(), *size),
    };
    let vol = py.detach(|| lumivol_engine::input::load(&input, Path::new(""), &Default::default()));
    Ok(PyVolume::wrap(vol.map_err(error::engine)?, source))
}

fn rgb(a: &PyReadonlyArray3<'_, f32>, what: &str) -> PyResult<Rgb> {
    let shape = a.shape();
    if shape[2] != 3 {
        return Err(error::value(format!("{what}: expected (H, W, 3) RGB, got {shape:?}")));
    }
    let s = a.as_slice().map_err(|e| error::value(format!("{what}: {e}")))?;
    let pixels = s.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    Ok(Rgb { width: shape[1], height: shape[0], pixels })
}

/// `lumivol compare`'s metrics of RGB float images in 0..1, `a` against the reference `b`.
#[pyfunction]
fn compare<'py>(
    py: Python<'py>,
    a: PyReadonlyArray3<'py, f32>,
    b: PyReadonlyArray3<'py, f32>,
) -> PyResult<Bound<'py, PyDict>> {
    let c =
        lumivol_core::metrics::compare(&rgb(&a, "image")?, &rgb(&b, "reference")?).map_err(error::core)?;
    let d = PyDict::new(py);
    d.set_item("rmse", c.rmse)?;
    d.set_item("psnr", c.psnr)?;
    d.set_item("ssim", c.ssim)?;
    d.set_item("max_abs", c.max_abs)?;
    d.set_item("mean_delta_e", c.mean_delta_e)?;
    Ok(d)
}

/// An 8-bit `(H, W, 3|4)` image as PNG bytes.
#[pyfunction]
fn png_bytes<'py>(py: Python<'py>, image: PyReadonlyArray3<'py, u8>) -> PyResult<Bound<'py, PyBytes>> {
    let shape = image.shape();
    let color = match shape[2] {
        3 => png::ColorType::Rgb,
        4 => png::ColorType::Rgba,
        c => return Err(error::value(format!("{c} channels per pixel cannot be written as PNG"))),
    };
    let bytes = image.as_slice().map_err(|e| error::value(e.to_string()))?;
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, shape[1] as u32, shape[0] as u32);
        enc.set_color(color);
        enc.set_depth(png::BitDepth::Eight);
        let err = |e: png::EncodingError| error::value(e.to_string());
        let mut w = enc.write_header().map_err(err)?;
        w.write_image_data(bytes).map_err(err)?;
        w.finish().map_err(err)?;
    }
    Ok(PyBytes::new(py, &out))
}

/// The Monte Carlo ground truth (`lumivol render --shading reference`) of the scene's view:
/// ambient light within `radius` from `offset` with `bias` and τ's emission, exact shadow rays
/// toward `lights` (`[(direction, intensity)]`, at most two), `passes` passes of `spp`
/// samples averaged, `progress` told of them (as `Session.render`'s). numpy `(H, W, 4)` uint8.
#[pyfunction]
#[pyo3(signature = (volume, scene_json, spp=16, seed=1, radius=16.0, offset=1.0, bias=0.0, emission=true, lights=vec![], ambient_weight=1.0, passes=1, progress=None))]
#[allow(clippy::too_many_arguments)]
fn reference<'py>(
    py: Python<'py>,
    volume: &Bound<'py, PyVolume>,
    scene_json: &str,
    spp: u32,
    seed: u64,
    radius: f64,
    offset: f64,
    bias: f64,
    emission: bool,
    lights: Vec<([f64; 3], f64)>,
    ambient_weight: f64,
    passes: u32,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    if lights.len() > 2 {
        return Err(error::value(format!("reference: at most 2 lights, got {}", lights.len())));
    }
    let mut ls = [None, None];
    for (slot, (d, i)) in ls.iter_mut().zip(&lights) {
        let d = glam::DVec3::from_array(*d);
        if !(d.is_finite() && d.length() > 1e-12) {
            return Err(error::value("reference: a light direction must be a non-zero finite vector"));
        }
        *slot = Some((d.normalize(), *i));
    }
    let rp = ReferenceParams {
        spp,
        seed,
        radius,
        offset,
        bias,
        emission,
        lights: ls,
        ambient_weight,
        ..Default::default()
    };
    let s = scene(scene_json)?;
    let vol: Arc<lumivol_core::Volume> = volume.get().vol.clone();
    let view = View::from_scene(&s, &vol);
    let img = work::run(py, progress, move |p| {
        let lut = VolumeContext::new(vol.clone()).lut(&view.tf)?;
        let img = lumivol_engine::reference::render_progressive(
            &vol,
            &lut,
            &view.camera,
            &view.params,
            &rp,
            passes,
            p,
            |_, _| true,
        )?;
        Ok(img)
    })?;
    rgba8(py, &img)
}
