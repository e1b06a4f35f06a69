//! Engine errors as Python exceptions, with the messages the CLI prints: a file that cannot be
//! read is an `OSError` (`FileNotFoundError` when it is missing), a cancelled pass a
//! `KeyboardInterrupt`, the GPU's failures a `RuntimeError`, everything else a `ValueError`.

use lumivol_core::CoreError;
use lumivol_engine::EngineError;
use lumivol_io::IoError;
use pyo3::exceptions::{PyFileNotFoundError, PyKeyboardInterrupt, PyOSError, PyRuntimeError, PyValueError};
use pyo3::PyErr;

/// An engine error as the Python exception its kind calls for.
pub fn engine(e: EngineError) -> PyErr {
    if e.is_cancelled() {
        return PyKeyboardInterrupt::new_err("cancelled");
    }
    match e {
        EngineError::Io(io) => file(io),
        EngineError::Gpu(_) | EngineError::GpuUnavailable(_) => PyRuntimeError::new_err(e.to_string()),
        e => PyValueError::new_err(e.to_string()),
    }
}

/// A reader's error: `FileNotFoundError` for a missing file, else `OSError`.
pub fn file(e: IoError) -> PyErr {
    let missing = match &e {
        IoError::Io { err, .. } => err.kind() == std::io::ErrorKind::NotFound,
        IoError::InFile { inner, .. } => {
            matches!(&**inner, IoError::Io { err, .. } if err.kind() == std::io::ErrorKind::NotFound)
        }
        _ => false,
    };
    if missing {
        PyFileNotFoundError::new_err(e.to_string())
    } else {
        PyOSError::new_err(e.to_string())
    }
}

/// A core error (bad parameters, a bad volume or τ) as a `ValueError`.
pub fn core(e: CoreError) -> PyErr {
    engine(EngineError::Core(e))
}

/// A `ValueError` with `msg`.
pub fn value(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}
