//! `lumivol.Session`: the engine's session over one volume. Frames and illumination volumes
//! are computed (or found kept) by `lumivol_engine::Session`, so a camera move between two
//! renders reruns no pass, a τ change reruns exactly the passes that depend on τ.

use crate::error;
use crate::volume::PyVolume;
use crate::work;
use lumivol_core::render::Image;
use lumivol_core::scene::Scene;
use lumivol_engine::{BackendRequest, DaoCache, PassBackends, PassKind, Session, SessionOptions, View};
use numpy::ndarray::{Array3, ArrayD, IxDyn};
use numpy::{PyArray, PyArray3, PyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// Parses a scene's JSON (the format of `lumivol render --scene`), checked.
pub fn scene(json: &str) -> PyResult<Scene> {
    Scene::from_json_str(json).map_err(error::core)
}

fn backend(s: &str, what: &str) -> PyResult<BackendRequest> {
    s.parse().map_err(|e: lumivol_core::CoreError| error::value(format!("{what}: {e}")))
}

/// An image as numpy `(H, W, 4)` uint8, as `lumivol render` writes it to PNG.
pub fn rgba8<'py>(py: Python<'py>, img: &Image) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let a = Array3::from_shape_vec((img.height, img.width, 4), img.to_rgba8())
        .map_err(|e| error::value(e.to_string()))?;
    Ok(PyArray::from_owned_array(py, a))
}

/// A pass's kind by the name Python gives it.
fn pass_kind(name: &str) -> PyResult<PassKind> {
    Ok(match name {
        "lao" => PassKind::Lao,
        "glp" => PassKind::GlpLight,
        "dao" => PassKind::Dao,
        "vicinity" => PassKind::Vicinity,
        n => return Err(error::value(format!("unknown pass {n:?} (lao, glp, dao, vicinity)"))),
    })
}

/// The engine's session over one volume.
///
/// `Session(volume, backend="auto", lao_backend="auto", glp_backend="auto", dao_cache=True)`:
/// `backend` is where frames are drawn (`auto`: a hardware GPU when there is one, else the
/// CPU), `lao_backend`/`glp_backend` where those passes run, `dao_cache` True (the user's
/// cache folder, shared with the CLI and viewer), False (none) or a file path.
#[pyclass(name = "Session", module = "lumivol._lumivol")]
pub struct PySession {
    session: Session,
    volume: Py<PyVolume>,
}

#[pymethods]
impl PySession {
    #[new]
    #[pyo3(signature = (volume, backend="auto", lao_backend="auto", glp_backend="auto", dao_cache=None))]
    fn new(
        py: Python<'_>,
        volume: Bound<'_, PyVolume>,
        backend: &str,
        lao_backend: &str,
        glp_backend: &str,
        dao_cache: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PySession> {
        let dao_cache = match dao_cache {
            None => DaoCache::Default,
            Some(v) => match v.extract::<bool>() {
                Ok(true) => DaoCache::Default,
                Ok(false) => DaoCache::Off,
                Err(_) => DaoCache::File(v.extract::<PathBuf>()?),
            },
        };
        let options = SessionOptions {
            backend: self::backend(backend, "backend")?,
            passes: PassBackends {
                lao: self::backend(lao_backend, "lao_backend")?,
                glp: self::backend(glp_backend, "glp_backend")?,
            },
            dao_cache,
        };
        let vol = volume.get().vol.clone();
        let session = work::run(py, None, move |_| Session::with_volume(options, vol))?;
        Ok(PySession { session, volume: volume.unbind() })
    }

    /// Renders the scene (its JSON) of this session's volume: numpy `(H, W, 4)` uint8. The
    /// illumination volumes the shading samples are kept for the next call. `progress`: a
    /// callable `progress(label, done, total)` told of each stage (a pass's directions…), or None.
    #[pyo3(signature = (scene_json, progress=None))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        scene_json: &str,
        progress: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let s = scene(scene_json)?;
        let vol = self.volume.get().vol.clone();
        let view = View::from_scene(&s, &vol);
        let session = &mut self.session;
        let img = work::run(py, progress, move |p| session.render(&view, p))?;
        rgba8(py, &img)
    }

    /// The illumination volume of pass `kind` (`"lao"`, `"glp"`, `"dao"`, `"vicinity"`) for
    /// the scene: float32 indexed `[z, y, x]` (one channel) or `[z, y, x, c]` (several), at the
    /// pass's resolution over the data's world box. Kept like a frame's. `progress` as `render`'s.
    #[pyo3(signature = (kind, scene_json, progress=None))]
    fn illumination<'py>(
        &mut self,
        py: Python<'py>,
        kind: &str,
        scene_json: &str,
        progress: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let kind = pass_kind(kind)?;
        let s = scene(scene_json)?;
        let vol = self.volume.get().vol.clone();
        let view = View::from_scene(&s, &vol);
        view.validate().map_err(error::engine)?;
        let session = &mut self.session;
        let v = work::run(py, progress, move |p| session.pass(kind, &view, p).and_then(|(_, v)| v.host()))?;
        let [nx, ny, nz] = v.dims;
        let shape = if v.channels == 1 { vec![nz, ny, nx] } else { vec![nz, ny, nx, v.channels] };
        let a =
            ArrayD::from_shape_vec(IxDyn(&shape), v.data.clone()).map_err(|e| error::value(e.to_string()))?;
        Ok(PyArray::from_owned_array(py, a))
    }

    /// What ran since the session began: `{"lao": n, "glp_light": n, …, "passes": total}`.
    fn counters<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.session.counters();
        let d = PyDict::new(py);
        for (k, v) in [
            ("lao", c.lao),
            ("glp_light", c.glp_light),
            ("glp_combine", c.glp_combine),
            ("dao_precompute", c.dao_precompute),
            ("dao", c.dao),
            ("vicinity", c.vicinity),
            ("illum_uploads", c.illum_uploads),
            ("lut_bakes", c.lut_bakes),
            ("passes", c.passes()),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// The passes of the last render: `[{"pass": "LAO", "ms": …, "cached": bool, "device": "cpu"}]`.
    fn runs<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.session
            .runs()
            .iter()
            .map(|r| {
                let d = PyDict::new(py);
                d.set_item("pass", r.kind.name())?;
                d.set_item("ms", r.ms)?;
                d.set_item("cached", r.cached)?;
                d.set_item("device", format!("{:?}", r.device).to_lowercase())?;
                Ok(d)
            })
            .collect()
    }

    /// The renderer that draws the frames, e.g. `"cpu (2 threads)"`.
    #[getter]
    fn renderer(&self) -> String {
        self.session.renderer_name()
    }

    /// Why `auto` chose the renderer it chose, or None.
    #[getter]
    fn backend_reason(&self) -> Option<String> {
        self.session.backend_reason()
    }

    /// Notes gathered so far (where `auto` put a pass and why…), each once; taking them
    /// empties the list.
    fn take_notes(&mut self) -> Vec<String> {
        self.session.take_notes()
    }

    /// The volume.
    #[getter]
    fn volume(&self, py: Python<'_>) -> Py<PyVolume> {
        self.volume.clone_ref(py)
    }
}
