//! # lumivol-py
//!
//! The native half of the Python package `lumivol` (the module `lumivol._lumivol`); the
//! Python half (`python/lumivol`) builds scenes and transfer functions from keyword arguments
//! and wraps these classes.
//!
//! ```text
//! numpy array ─copy─▶ Volume (Arc<lumivol_core::Volume>) ─▶ Session (lumivol_engine::Session)
//!                                 ▲                               │ scene JSON ─▶ View
//! lumivol.open(path) ─lumivol_io──┘                               ▼
//!                               numpy (H, W, 4) uint8 ◀── Image ◀─ render, off the GIL
//! ```
//!
//! - [`volume`]: `Volume` (numpy in, a read-only numpy view out), `open`, `builtin`.
//! - [`session`]: `Session`, the engine's session: frames and illumination volumes, kept.
//! - [`work`]: running engine work off the GIL on a worker thread, Ctrl-C cancelling it.
//! - [`extras`]: transfer functions, scenes, metrics, the Monte Carlo reference, PNG bytes.
//! - [`error`]: engine errors as Python exceptions (ValueError, OSError, KeyboardInterrupt).
//!
//! Like every front end it talks to the engine through a `View` made from a scene
//! (`View::from_scene`), so a Python frame is the CLI's frame of the same scene.

mod error;
mod extras;
mod session;
mod volume;
mod work;

use pyo3::prelude::*;

/// The native module `lumivol._lumivol` (use the package `lumivol`).
#[pymodule]
fn _lumivol(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<volume::PyVolume>()?;
    m.add_class::<session::PySession>()?;
    m.add_function(wrap_pyfunction!(volume::open, m)?)?;
    m.add_function(wrap_pyfunction!(volume::builtin, m)?)?;
    extras::register(m)?;
    Ok(())
}
