//! The GPU backend's error type, and its mapping onto the core's.

use lumivol_core::CoreError;
use thiserror::Error;

/// What can go wrong on the GPU path. No GPU error is a panic: validation and out-of-memory
/// errors are caught with error scopes and end up here.
#[derive(Debug, Error)]
pub enum GpuError {
    /// No adapter matched (no GPU, no Vulkan driver, not even a software one such as lavapipe).
    #[error("no GPU adapter found ({0}); install a Vulkan driver (e.g. Mesa's lavapipe)")]
    NoAdapter(String),
    /// The adapter refused to open a device.
    #[error("could not open the GPU device: {0}")]
    RequestDevice(String),
    /// The device was lost (driver reset, out of memory in the driver, …).
    #[error("the GPU device was lost: {0}")]
    DeviceLost(String),
    /// The volume does not fit the device's 3D textures or buffers.
    #[error("volume {}x{}x{} is too large for the GPU: {reason} (max 3D texture dimension {max})", dims[0], dims[1], dims[2])]
    VolumeTooLarge {
        /// The volume's dimensions.
        dims: [usize; 3],
        /// The device's largest 3D texture dimension.
        max: u32,
        /// What limit it breaks.
        reason: String,
    },
    /// A multiresolution atlas (or its block index) does not fit the device's storage
    /// buffers, even split into the pages the shader binds.
    #[error("multiresolution atlas of {samples} samples is too large for the GPU: {reason}")]
    AtlasTooLarge {
        /// Samples of the atlas.
        samples: usize,
        /// What limit it breaks, and what to do.
        reason: String,
    },
    /// The image does not fit the device's buffers even one row at a time.
    #[error("image {width}x{height} is too large for the GPU: {reason}")]
    ImageTooLarge {
        /// Width.
        width: usize,
        /// Height.
        height: usize,
        /// What limit it breaks.
        reason: String,
    },
    /// A validation error caught by an error scope (a bug in this crate, or a limit missed).
    #[error("GPU validation error in {what}: {message}")]
    Validation {
        /// The operation.
        what: String,
        /// wgpu's message.
        message: String,
    },
    /// The device ran out of memory.
    #[error("GPU out of memory in {what}: {message}")]
    OutOfMemory {
        /// The operation.
        what: String,
        /// wgpu's message.
        message: String,
    },
    /// Mapping the result buffer for reading failed.
    #[error("reading the image back from the GPU failed: {0}")]
    Readback(String),
    /// An error of the data model (bad volume, parameters, transfer function; cancelled).
    #[error(transparent)]
    Core(#[from] CoreError),
}

impl From<GpuError> for CoreError {
    /// The [`lumivol_core::render::Renderer`] interface speaks [`CoreError`]: core errors pass
    /// through, a volume too large becomes `InvalidVolume`, and device failures, which the core
    /// has no variant for, become `InvalidParameter` with the GPU's message.
    fn from(e: GpuError) -> CoreError {
        match e {
            GpuError::Core(c) => c,
            e @ (GpuError::VolumeTooLarge { .. } | GpuError::AtlasTooLarge { .. }) => {
                CoreError::InvalidVolume(e.to_string())
            }
            e => CoreError::InvalidParameter(format!("GPU backend: {e}")),
        }
    }
}
