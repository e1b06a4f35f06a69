//! The engine's error: one type over the backends' errors, with the same messages.

use lumivol_core::CoreError;
use lumivol_gpu::GpuError;

/// What can go wrong in a session.
#[derive(Debug, thiserror::Error)]
pub enum EngineError {
    /// Bad parameters, a bad volume, a cancelled pass (from the core and the CPU backend).
    #[error(transparent)]
    Core(#[from] CoreError),
    /// The GPU backend (no adapter, a volume beyond its limits, a device error).
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// The GPU cannot be had (no adapter), or cannot take the volume; the backend's message,
    /// kept from the first attempt.
    #[error("{0}")]
    GpuUnavailable(String),
    /// Reading a volume.
    #[error(transparent)]
    Io(#[from] lumivol_io::IoError),
    /// Something the engine was asked out of order (no volume opened, say).
    #[error("{0}")]
    Usage(String),
}

impl EngineError {
    /// True if the user cancelled the work (a cancelled pass is not a failure to fall back from).
    pub fn is_cancelled(&self) -> bool {
        matches!(
            self,
            EngineError::Core(CoreError::Cancelled) | EngineError::Gpu(GpuError::Core(CoreError::Cancelled))
        )
    }
}

/// The engine's result.
pub type Result<T> = std::result::Result<T, EngineError>;
