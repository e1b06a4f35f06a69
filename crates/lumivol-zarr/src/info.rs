//! `lumivol info STORE`: what a store holds, from its metadata (no voxels read).

use crate::store::OmeZarr;
use std::fmt::Write;
use std::path::Path;

/// Bytes of the files under `dir` (symlinks not followed; at most a million entries looked at).
pub fn stored_bytes(dir: &Path) -> u64 {
    let mut total = 0;
    let mut stack = vec![dir.to_path_buf()];
    let mut seen = 0u32;
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            seen += 1;
            if seen > 1_000_000 {
                return total;
            }
            match e.file_type() {
                Ok(t) if t.is_dir() => stack.push(e.path()),
                Ok(t) if t.is_file() => total += e.metadata().map_or(0, |m| m.len()),
                _ => {}
            }
        }
    }
    total
}

fn mib(b: u64) -> f64 {
    b as f64 / 1048576.0
}

/// A description of the store: version, axes, and per level its shape, chunks, data type,
/// codecs, size decoded and on disk, and world transform.
pub fn describe(z: &OmeZarr) -> String {
    let ms = &z.multiscale;
    let mut s = String::new();
    let axes: Vec<String> = ms
        .axes
        .iter()
        .map(|a| match &a.unit {
            Some(u) => format!("{} ({:?}, {u})", a.name, a.kind),
            None => format!("{} ({:?})", a.name, a.kind),
        })
        .collect();
    let _ = writeln!(s, "store        {}", z.root().display());
    let _ = writeln!(s, "format       OME-NGFF {} on Zarr v{}", ms.version.name(), ms.version.zarr_format());
    let _ = writeln!(s, "name         {}", ms.name.as_deref().unwrap_or(""));
    let _ = writeln!(s, "axes         {}", axes.join(", "));
    let _ = writeln!(s, "type         {}", z.scalar_type().name());
    let _ = writeln!(s, "levels       {}", z.levels.len());
    for (i, l) in z.levels.iter().enumerate() {
        let m = &l.meta;
        let stored = stored_bytes(&z.root().join(&l.path));
        let ratio = if stored > 0 { m.decoded_bytes() as f64 / stored as f64 } else { 0.0 };
        let _ = writeln!(s, "level {i}      path {:?}", l.path);
        let _ = writeln!(
            s,
            "  shape      {:?}  (x, y, z: {} x {} x {})",
            m.shape, l.dims[0], l.dims[1], l.dims[2]
        );
        match &m.inner_chunks {
            Some(inner) => {
                let _ = writeln!(s, "  chunks     {inner:?} in shards of {:?}", m.chunks);
            }
            None => {
                let _ = writeln!(s, "  chunks     {:?}", m.chunks);
            }
        }
        let _ = writeln!(s, "  codecs     {}", m.codecs.join(", "));
        let _ = writeln!(
            s,
            "  bytes      {:.2} MiB decoded, {:.2} MiB stored ({ratio:.1}:1)",
            mib(m.decoded_bytes()),
            mib(stored)
        );
        let g = &l.geometry;
        let _ = writeln!(s, "  spacing    {:.6} {:.6} {:.6}  (mm)", g.spacing.x, g.spacing.y, g.spacing.z);
        let _ = writeln!(s, "  origin     {:.6} {:.6} {:.6}  (LPS, mm)", g.origin.x, g.origin.y, g.origin.z);
    }
    for w in &z.warnings {
        let _ = writeln!(s, "warning      {w}");
    }
    s
}
