//! The crate's one error type.

use lumivol_core::CoreError;
use std::path::PathBuf;
use thiserror::Error;

/// What can go wrong opening, reading or writing a store. Messages are one line and say what
/// is wrong and where.
#[derive(Debug, Error)]
pub enum ZarrError {
    /// The operating system could not read or write a file of the store.
    #[error("{}: {err}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        err: std::io::Error,
    },
    /// The store's metadata is malformed or contradicts itself.
    #[error("invalid OME-Zarr metadata: {0}")]
    Metadata(String),
    /// A valid store using something lumivol does not read (a data type, an axis layout).
    #[error("unsupported OME-Zarr store: {0}")]
    Unsupported(String),
    /// The Zarr layer (codecs, chunk reads) failed.
    #[error("{0}")]
    Zarr(String),
    /// Chunks are missing and the read asked for every chunk to be there.
    #[error("{missing} of {total} chunks of level {level} are missing (read them as the fill value with the default, non-strict read)")]
    MissingChunks {
        /// The level read.
        level: usize,
        /// Chunks absent from the store.
        missing: u64,
        /// Chunks the read needed.
        total: u64,
    },
    /// The level asked for is over the memory limits (the message names one that fits).
    #[error("{0}")]
    TooLarge(String),
    /// The volume is invalid or over the limits.
    #[error(transparent)]
    Core(#[from] CoreError),
}

/// Shorthand for this crate's results.
pub type Result<T, E = ZarrError> = std::result::Result<T, E>;

/// Wraps a `zarrs` (or other displayable) error with what was being done.
pub(crate) trait ZarrContext<T> {
    /// The error as [`ZarrError::Zarr`], prefixed by `what`.
    fn zarr_ctx(self, what: impl FnOnce() -> String) -> Result<T>;
}

impl<T, E: std::fmt::Display> ZarrContext<T> for std::result::Result<T, E> {
    fn zarr_ctx(self, what: impl FnOnce() -> String) -> Result<T> {
        self.map_err(|e| ZarrError::Zarr(format!("{}: {e}", what())))
    }
}
