//! The core's error type.

use thiserror::Error;

/// Errors of the data model: inconsistent volumes, bad transfer functions, bad parameters.
#[derive(Debug, Error)]
pub enum CoreError {
    /// A volume whose voxel count does not match its dimensions, or with a zero dimension.
    #[error("invalid volume: {0}")]
    InvalidVolume(String),
    /// A transfer function that cannot be evaluated (no points, NaN, unsorted, out of range).
    #[error("invalid transfer function: {0}")]
    InvalidTransferFunction(String),
    /// A camera or render parameter out of its domain.
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
    /// JSON that does not parse.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// The user asked the work to stop.
    #[error("cancelled")]
    Cancelled,
}

/// Shorthand for results of the core.
pub type Result<T, E = CoreError> = std::result::Result<T, E>;
