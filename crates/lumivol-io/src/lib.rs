//! # lumivol-io
//!
//! Readers (and a few writers) for the formats volume data comes in. Every reader returns a
//! [`lumivol_core::Volume`] in its stored voxel type, with spacing, origin and direction
//! converted to lumivol's LPS world (see [`lumivol_core::volume`]), and the file's value
//! rescale.
//!
//! Every file is treated as possibly hostile (lumivol renders uploads in services and batch
//! jobs). Every reader checks the header against [`lumivol_core::Limits`] before it allocates,
//! reserves no more than the file's size can justify, checks that the file holds as many bytes
//! as the header claims, and returns an [`IoError`] instead of panicking on malformed input.
//! Only regular files are opened (no FIFOs or devices), none is read past its size, and a
//! detached header's data files must lie in its folder unless
//! [`ReadOptions::allow_outside_dir`] is set.
//!
//! | format | module | extensions |
//! |---|---|---|
//! | NIfTI-1 | [`nifti`] | `.nii`, `.nii.gz` |
//! | NRRD | [`nrrd`] | `.nrrd`, `.nhdr` |
//! | MetaImage | [`metaimage`] | `.mhd`, `.mha` |
//! | VTK legacy STRUCTURED_POINTS | [`vtk_legacy`] | `.vtk` |
//! | VTK XML ImageData | [`vti`] | `.vti` |
//! | VolVis SLC | [`slc`] | `.slc` |
//! | DICOM series | [`dicom`] | a directory of slices, `.dcm` |
//! | raw | [`raw`] | anything, with [`RawSpec`] |
//! | OME-Zarr (NGFF 0.4, 0.5) | `lumivol-zarr` (feature `zarr`, default) | a store folder, `.zarr` |
//!
//! This crate depends on the core only; it must never depend on a renderer.
#![warn(missing_docs)]

pub mod anim;
pub mod dicom;
mod files;
pub mod memory;
pub mod metaimage;
pub mod nifti;
pub mod nrrd;
pub mod png;
pub mod raw;
pub mod slc;
mod stream;
pub mod testdata;
mod util;
pub mod vti;
pub mod vtk_legacy;
mod zarr;

use lumivol_core::{CoreError, Limits, Volume};
use std::path::{Path, PathBuf};
use thiserror::Error;

pub use raw::RawSpec;

/// Errors of the readers and writers. Messages are one line, name the file and say what is wrong.
#[derive(Debug, Error)]
pub enum IoError {
    /// The operating system could not read or write the file.
    #[error("{}: {err}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error (not a `source`: the message already holds it, so an error chain
        /// printed with its causes does not repeat it).
        err: std::io::Error,
    },
    /// The header or data is malformed.
    #[error("{format}: {msg}")]
    Format {
        /// Format name, e.g. "NIfTI".
        format: &'static str,
        /// What is wrong.
        msg: String,
    },
    /// The file holds fewer bytes than the header claims.
    #[error("{format}: file is truncated: {expected} bytes of voxel data expected, {found} found")]
    Truncated {
        /// Format name.
        format: &'static str,
        /// Bytes the header claims.
        expected: u64,
        /// Bytes there are.
        found: u64,
    },
    /// A valid file using a feature lumivol does not read (e.g. a compressed DICOM transfer syntax).
    #[error("{format}: unsupported: {msg}")]
    Unsupported {
        /// Format name.
        format: &'static str,
        /// What is not supported.
        msg: String,
    },
    /// The file's extension names no format lumivol reads.
    #[error("{0}: unknown volume format (expected .nii, .nii.gz, .nrrd, .nhdr, .mhd, .mha, .vtk, .vti, .slc, a DICOM directory, an OME-Zarr store, or raw with --raw-dims)")]
    UnknownFormat(PathBuf),
    /// The volume the file describes is invalid (bad dims, NaNs, over the limits).
    #[error(transparent)]
    Core(#[from] CoreError),
    /// Another error, with the file it happened in.
    #[error("{}: {inner}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        inner: Box<IoError>,
    },
}

impl IoError {
    /// The same error naming `path`, unless it names a file already.
    pub fn in_file(self, path: &Path) -> IoError {
        match self {
            e @ (IoError::Io { .. } | IoError::UnknownFormat(_) | IoError::InFile { .. }) => e,
            e => IoError::InFile { path: path.to_path_buf(), inner: Box::new(e) },
        }
    }
}

/// Shorthand for results of this crate.
pub type Result<T, E = IoError> = std::result::Result<T, E>;

/// Options every reader takes.
#[derive(Debug, Clone, Default)]
pub struct ReadOptions {
    /// Size limits checked before allocation.
    pub limits: Limits,
    /// When set, the file is read as raw voxels with this layout, whatever its extension.
    pub raw: Option<RawSpec>,
    /// Lets a detached header (NRRD `data file`, MetaImage `ElementDataFile`) name data files
    /// by absolute path or outside its own folder (after following symlinks and `..`). Off by
    /// default: a header from an upload could otherwise make the reader read and render any
    /// file the process can read, such as `/etc/passwd`.
    pub allow_outside_dir: bool,
    /// Which level, channel and time point of a multiscale store (OME-Zarr) to read.
    #[cfg(feature = "zarr")]
    pub store: StoreSelection,
}

/// Which part of an OME-Zarr store a read takes: one level, read whole, of one channel at one
/// time point.
#[cfg(feature = "zarr")]
pub use lumivol_zarr::Selection as StoreSelection;

/// The formats [`load`] recognises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// NIfTI-1
    Nifti,
    /// NRRD
    Nrrd,
    /// MetaImage
    MetaImage,
    /// VTK legacy
    VtkLegacy,
    /// VTK XML ImageData
    Vti,
    /// VolVis SLC
    Slc,
    /// DICOM series (directory) or single file
    Dicom,
    /// OME-Zarr multiscale image (a store folder)
    OmeZarr,
}

/// Guesses the format from the path: a folder holding Zarr metadata (`zarr.json`, `.zattrs`,
/// `.zgroup`) or named `*.zarr`, or an `http://` URL, is an OME-Zarr store, another directory a DICOM series,
/// otherwise the extension decides.
pub fn detect_format(path: &Path) -> Option<Format> {
    let name = path.file_name().map(|n| n.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    if zarr::looks_like_store(path) || (path.is_dir() && name.ends_with(".zarr")) {
        return Some(Format::OmeZarr);
    }
    if path.is_dir() {
        return Some(Format::Dicom);
    }
    let f = if name.ends_with(".nii") || name.ends_with(".nii.gz") {
        Format::Nifti
    } else if name.ends_with(".nrrd") || name.ends_with(".nhdr") {
        Format::Nrrd
    } else if name.ends_with(".mhd") || name.ends_with(".mha") {
        Format::MetaImage
    } else if name.ends_with(".vtk") {
        Format::VtkLegacy
    } else if name.ends_with(".vti") {
        Format::Vti
    } else if name.ends_with(".slc") {
        Format::Slc
    } else if name.ends_with(".dcm") {
        Format::Dicom
    } else {
        return None;
    };
    Some(f)
}

/// Reads a volume from `path`, choosing the reader by [`detect_format`] (or raw, when
/// `opts.raw` is set). The volume's name is set to the file name.
pub fn load(path: &Path, opts: &ReadOptions) -> Result<Volume> {
    load_with_warnings(path, opts).map(|(v, _)| v)
}

/// [`load`], with what the reader warns about besides (for a store: chunks missing and read as
/// the fill value, a channel chosen by default, an unknown unit), one line each.
pub fn load_with_warnings(path: &Path, opts: &ReadOptions) -> Result<(Volume, Vec<String>)> {
    let (vol, warnings) = load_unnamed(path, opts).map_err(|e| e.in_file(path))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    Ok((vol.with_name(name), warnings))
}

fn load_unnamed(path: &Path, opts: &ReadOptions) -> Result<(Volume, Vec<String>)> {
    let vol = if let Some(spec) = &opts.raw {
        raw::read(path, spec, &opts.limits)?
    } else {
        if !path.exists() && !zarr::looks_like_store(path) {
            return Err(IoError::Io {
                path: path.to_path_buf(),
                err: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or directory"),
            });
        }
        match detect_format(path).ok_or_else(|| IoError::UnknownFormat(path.to_path_buf()))? {
            Format::Nifti => nifti::read(path, &opts.limits)?,
            Format::Nrrd => nrrd::read_with(path, opts)?,
            Format::MetaImage => metaimage::read_with(path, opts)?,
            Format::VtkLegacy => vtk_legacy::read(path, &opts.limits)?,
            Format::Vti => vti::read(path, &opts.limits)?,
            Format::Slc => slc::read(path, &opts.limits)?,
            Format::Dicom => dicom::read(path, &opts.limits)?,
            Format::OmeZarr => return zarr::read(path, opts),
        }
    };
    Ok((vol, Vec::new()))
}
