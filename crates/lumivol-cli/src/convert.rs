//! `lumivol convert IN OUT.ome.zarr`: any volume lumivol reads, written as a multiscale
//! OME-Zarr store.

use crate::args::ConvertArgs;
use crate::input;
use crate::out::outln;
use anyhow::{Context, Result};
use lumivol_zarr::{NgffVersion, WriteOptions};

/// Runs `convert`.
pub fn run(a: &ConvertArgs) -> Result<()> {
    let Some(out) = a.output.as_deref() else {
        anyhow::bail!("convert needs an INPUT and an OUTPUT store: lumivol convert IN OUT.ome.zarr");
    };
    let opts = WriteOptions {
        version: if a.ngff == "0.4" { NgffVersion::V04 } else { NgffVersion::V05 },
        chunk: a.chunk,
        shard: a.shard,
        zstd_level: a.zstd_level,
        levels: a.levels,
    };
    let vol = input::load(&a.input)?;
    let t = std::time::Instant::now();
    let report = lumivol_zarr::write(&vol, out, &opts, &crate::progress::Bar::new())
        .with_context(|| format!("writing {}", out.display()))?;
    for n in &report.notes {
        eprintln!("note: {n}");
    }
    let stored = lumivol_zarr::info::stored_bytes(out);
    let secs = t.elapsed().as_secs_f64();
    outln!(
        "wrote {}: OME-NGFF {}, {} levels, {:.2} MiB stored ({:.2} MiB of voxels) in {secs:.2} s",
        out.display(),
        opts.version.name(),
        report.levels.len(),
        stored as f64 / 1048576.0,
        vol.byte_size() as f64 / 1048576.0
    );
    for (l, d) in report.levels.iter().enumerate() {
        outln!("  level {l}  {} x {} x {}", d[0], d[1], d[2]);
    }
    Ok(())
}
