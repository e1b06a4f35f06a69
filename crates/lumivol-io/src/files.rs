//! The files a reader opens, treated as possibly hostile: only regular files are opened (a FIFO
//! would block forever, `/dev/zero` never ends), no file is read past its size at opening, and
//! a detached data file named by a header must lie in the header's folder unless the caller
//! allows otherwise ([`crate::ReadOptions::allow_outside_dir`]).

use crate::util::bad;
use crate::{IoError, Result};
use std::fs::File;
use std::io::{ErrorKind, Read};
use std::path::{Path, PathBuf};

/// Bytes read beyond a file's size at opening: a file that grows while it is read is cut there.
const SLACK: u64 = 4096;

/// The error for a path that is not a regular file.
fn not_regular(path: &Path) -> IoError {
    let err = std::io::Error::new(
        ErrorKind::InvalidInput,
        "not a regular file (FIFOs, devices and directories are not read)",
    );
    IoError::Io { path: path.to_path_buf(), err }
}

/// Opens `path` (symlinks followed) if it is a regular file, with its size in bytes. The check
/// is made before opening, so that opening a FIFO never blocks, and again on the opened file.
pub(crate) fn open_regular(path: &Path) -> Result<(File, u64)> {
    let io = |err| IoError::Io { path: path.to_path_buf(), err };
    if !std::fs::metadata(path).map_err(io)?.is_file() {
        return Err(not_regular(path));
    }
    let file = File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(not_regular(path));
    }
    Ok((file, meta.len()))
}

/// Reads a whole regular file, with the path in the error: at most its size at opening (plus a
/// small slack), so a file that keeps growing cannot make the reader allocate without bound.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>> {
    let (file, len) = open_regular(path)?;
    let mut out = Vec::with_capacity(usize::try_from(len).unwrap_or(0));
    file.take(len.saturating_add(SLACK))
        .read_to_end(&mut out)
        .map_err(|err| IoError::Io { path: path.to_path_buf(), err })?;
    Ok(out)
}

/// The path of the detached data file `name` that the header at `header` names, relative to the
/// header's folder. Unless `allow_outside` is set, an absolute name and a name that resolves
/// (after following symlinks and `..`) outside that folder are refused: a header from an upload
/// must not make the reader read (and render) any other file on the machine. The file must
/// exist (the check resolves it); the resolved path is returned.
pub(crate) fn data_file_path(
    format: &'static str,
    header: &Path,
    name: &str,
    allow_outside: bool,
) -> Result<PathBuf> {
    let dir = header.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let path = dir.join(name);
    if allow_outside {
        return Ok(path);
    }
    let refuse = |why: &str| {
        bad(
            format,
            format!(
                "data file {name:?} {why}: refused, a detached data file must lie in the header's \
                 folder (`lumivol --allow-data-outside`, ReadOptions::allow_outside_dir, allows it)"
            ),
        )
    };
    if Path::new(name).is_absolute() {
        return Err(refuse("is an absolute path"));
    }
    let canonical = |p: &Path| p.canonicalize().map_err(|err| IoError::Io { path: p.to_path_buf(), err });
    let (dir, resolved) = (canonical(dir)?, canonical(&path)?);
    if !resolved.starts_with(&dir) {
        return Err(refuse("lies outside the header's folder"));
    }
    Ok(resolved)
}
