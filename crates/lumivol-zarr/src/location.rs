//! Where a store lives: a folder on the file system, or a URL served over HTTP
//! ([`crate::http`]). Metadata is read through [`Location::read_meta`] (at most 16 MiB a file,
//! regular files only on disk), chunks through the [`crate::guard`] over either.

use crate::error::{Result, ZarrError};
use crate::http::HttpRoot;
use std::path::{Path, PathBuf};

/// Largest metadata file read (a hostile store could name a huge one).
pub(crate) const MAX_METADATA_BYTES: u64 = 16 << 20;

/// A store's root.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// A folder (canonical).
    Dir(PathBuf),
    /// An `http://` URL.
    Http(HttpRoot),
}

impl Location {
    /// True for a name that is a URL (`http://`, `https://`): the readers then open a remote
    /// store instead of a file.
    pub fn is_url(name: &Path) -> bool {
        name.to_str().is_some_and(|s| s.starts_with("http://") || s.starts_with("https://"))
    }

    /// The location `name` names: a URL, or a folder (made canonical).
    pub fn of(name: &Path) -> Result<Location> {
        if Location::is_url(name) {
            let url = name.to_str().unwrap_or_default();
            return HttpRoot::parse(url).map(Location::Http).map_err(ZarrError::Unsupported);
        }
        name.canonicalize().map(Location::Dir).map_err(|err| ZarrError::Io { path: name.to_path_buf(), err })
    }

    /// How to name it to a user.
    pub fn display(&self) -> String {
        match self {
            Location::Dir(p) => p.display().to_string(),
            Location::Http(h) => h.url(""),
        }
    }

    /// The metadata file `rel` (below the root), or `None` when absent; refused when it is not
    /// a regular file or is over 16 MiB.
    pub fn read_meta(&self, rel: &str) -> Result<Option<Vec<u8>>> {
        let too_big = |what: String, n: u64| {
            ZarrError::Metadata(format!(
                "{what} is {n} bytes, more than the {} MiB a metadata file may have",
                MAX_METADATA_BYTES >> 20
            ))
        };
        match self {
            Location::Dir(root) => {
                let path = root.join(rel);
                let io = |err| ZarrError::Io { path: path.clone(), err };
                let md = match std::fs::metadata(&path) {
                    Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
                    other => other.map_err(io)?,
                };
                if !md.is_file() {
                    return Err(ZarrError::Metadata(format!("{} is not a regular file", path.display())));
                }
                if md.len() > MAX_METADATA_BYTES {
                    return Err(too_big(path.display().to_string(), md.len()));
                }
                std::fs::read(&path).map(Some).map_err(io)
            }
            Location::Http(h) => match h.get(rel, 0, None, MAX_METADATA_BYTES) {
                Ok(b) => Ok(b),
                Err(m) if m.contains("more than the") => Err(too_big(h.url(rel), MAX_METADATA_BYTES + 1)),
                Err(m) => Err(ZarrError::Zarr(m)),
            },
        }
    }

    /// The metadata file `rel` as JSON; an error naming it when absent.
    pub fn read_json(&self, rel: &str) -> Result<serde_json::Value> {
        let name = format!("{}/{rel}", self.display().trim_end_matches('/'));
        let bytes = self.read_meta(rel)?.ok_or_else(|| ZarrError::Metadata(format!("{name}: not found")))?;
        serde_json::from_slice(&bytes).map_err(|e| ZarrError::Metadata(format!("{name}: {e}")))
    }
}
