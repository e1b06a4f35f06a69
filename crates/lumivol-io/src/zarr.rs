//! OME-Zarr stores, read through `lumivol-zarr` (feature `zarr`): the selected level whole,
//! checked against the limits before it is read.

use crate::{IoError, ReadOptions, Result};
use lumivol_core::Volume;
use std::path::Path;

/// True for a folder holding Zarr metadata, or an `http://` / `https://` URL (a store served
/// over HTTP: the only thing lumivol opens by URL).
pub(crate) fn looks_like_store(path: &Path) -> bool {
    let url = path.to_str().is_some_and(|s| s.starts_with("http://") || s.starts_with("https://"));
    url || (path.is_dir() && ["zarr.json", ".zattrs", ".zgroup"].iter().any(|f| path.join(f).is_file()))
}

/// Reads the level, channel and time point `opts.store` selects, with the store's warnings.
#[cfg(feature = "zarr")]
pub(crate) fn read(path: &Path, opts: &ReadOptions) -> Result<(Volume, Vec<String>)> {
    use lumivol_zarr::{OmeZarr, ZarrError};
    let convert = |e: ZarrError| match e {
        ZarrError::Core(c) => IoError::Core(c),
        ZarrError::Io { path, err } => IoError::Io { path, err },
        ZarrError::Unsupported(msg) => IoError::Unsupported { format: "OME-Zarr", msg },
        other => IoError::Format { format: "OME-Zarr", msg: other.to_string() },
    };
    let z = OmeZarr::open(path).map_err(convert)?;
    let (vol, report) = z.read_level(&opts.store, &opts.limits).map_err(convert)?;
    let mut warnings = z.warnings.clone();
    warnings.extend(report.warnings);
    Ok((vol, warnings))
}

/// Without the `zarr` feature a store is refused with the reason.
#[cfg(not(feature = "zarr"))]
pub(crate) fn read(_path: &Path, _opts: &ReadOptions) -> Result<(Volume, Vec<String>)> {
    Err(IoError::Unsupported {
        format: "OME-Zarr",
        msg: "lumivol-io was built without its zarr feature".into(),
    })
}
