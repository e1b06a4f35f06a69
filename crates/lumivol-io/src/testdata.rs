//! Where the shared real volumes are, for tests and benchmarks.
//!
//! The volumes in `../shared/data` (beside the repository's root) are read in place, never
//! copied into the repository. `LUMIVOL_DATA` overrides the location. On a machine without
//! them, tests that need them skip with a message on stderr.

use std::path::PathBuf;

/// The shared data directory, if it exists: `$LUMIVOL_DATA`, else `../shared/data` from the
/// workspace root (found from this crate's manifest directory at compile time, or the
/// current directory at run time).
pub fn shared_data_dir() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("LUMIVOL_DATA") {
        let p = PathBuf::from(p);
        return p.is_dir().then_some(p);
    }
    let from_manifest = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data");
    if from_manifest.is_dir() {
        return Some(from_manifest);
    }
    let cwd = std::env::current_dir().ok()?;
    cwd.ancestors().map(|a| a.join("../shared/data")).find(|p| p.is_dir())
}

/// A file in the shared data directory, or `None` after printing a loud skip message naming
/// `test`. Under CI (`CI` set, as `.ci/run` sets it) a missing file fails the test instead: CI
/// has the data beside the clone, so a skip there would hide a broken path. (For tests and
/// benchmarks only: this is the one place the library panics.)
pub fn shared_file(rel: &str, test: &str) -> Option<PathBuf> {
    match shared_data_dir().map(|d| d.join(rel)) {
        Some(p) if p.exists() => Some(p),
        _ => {
            assert!(
                std::env::var_os("CI").is_none(),
                "{test}: shared data file {rel} not found under CI (../shared/data beside the clone, or LUMIVOL_DATA)"
            );
            eprintln!("SKIPPED {test}: shared data file {rel} not found (set LUMIVOL_DATA or put ../shared/data beside the repository)");
            None
        }
    }
}
