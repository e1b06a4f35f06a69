//! `lumivol info` and `lumivol presets`.

use crate::args::InfoArgs;
use crate::input;
use crate::out::outln;
use anyhow::{Context, Result};
use lumivol_core::phantom::Builtin;
use lumivol_core::presets::PRESETS;

/// Runs `info`.
pub fn run(a: &InfoArgs) -> Result<()> {
    if let Some(path) = a.input.input.as_deref() {
        if lumivol_io::detect_format(path) == Some(lumivol_io::Format::OmeZarr) && !store(a, path)? {
            return Ok(());
        }
    }
    let v = input::load(&a.input)?;
    let d = v.dims();
    let g = &v.geometry;
    let r = v.value_range();
    let raw = v.raw_range();
    outln!("name         {}", v.name);
    outln!("dims         {} x {} x {}  ({} voxels)", d[0], d[1], d[2], v.voxel_count());
    outln!("type         {}  ({:.1} MiB)", v.scalar_type().name(), v.byte_size() as f64 / 1048576.0);
    outln!("spacing      {:.6} {:.6} {:.6}", g.spacing.x, g.spacing.y, g.spacing.z);
    outln!("origin       {:.3} {:.3} {:.3}  (LPS, world units)", g.origin.x, g.origin.y, g.origin.z);
    outln!("orientation  {}  (index axes i, j, k point to)", g.orientation_code());
    for c in 0..3 {
        let col = g.direction.col(c);
        outln!("  axis {}     ({:+.4}, {:+.4}, {:+.4})", ["i", "j", "k"][c], col.x, col.y, col.z);
    }
    outln!("rescale      value = {} * raw + {}", v.rescale.slope, v.rescale.intercept);
    outln!("raw range    {} .. {}", raw.min, raw.max);
    outln!("value range  {} .. {}", r.min, r.max);
    let h = v.histogram(a.bins.max(1));
    outln!(
        "quantiles    1%: {:.4}  50%: {:.4}  99%: {:.4}",
        h.quantile(0.01),
        h.quantile(0.5),
        h.quantile(0.99)
    );
    // A log-scaled bar per bin.
    let max = h.counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    outln!("histogram    ({} bins, log scale)", h.counts.len());
    for (i, &c) in h.counts.iter().enumerate() {
        let len =
            if c == 0 { 0 } else { (((c as f64).ln() + 1.0) / (max.ln() + 1.0) * 50.0).round() as usize };
        outln!("  {:>12.4}  {:>10}  {}", h.bin_center(i), c, "#".repeat(len));
    }
    if a.lod {
        lod(a, std::sync::Arc::new(v))?;
    }
    Ok(())
}

/// An OME-Zarr store's description; true when the selected level fits the limits, so that the
/// volume's own description can follow.
fn store(a: &InfoArgs, path: &std::path::Path) -> Result<bool> {
    let z = lumivol_zarr::OmeZarr::open(path).with_context(|| path.display().to_string())?;
    for line in lumivol_zarr::info::describe(&z).lines() {
        outln!("{line}");
    }
    let level = z.level(a.input.level)?;
    if input::limits(&a.input).check(level.dims, level.meta.dtype).is_err() {
        outln!("(level {} is over the memory limit: not read; choose one with --level)", a.input.level);
        return Ok(false);
    }
    outln!("level {} read:", a.input.level);
    Ok(true)
}

/// `--lod`: the multiresolution volume's blocks per level under τ at the budget.
fn lod(a: &InfoArgs, v: std::sync::Arc<lumivol_core::Volume>) -> Result<()> {
    use lumivol_core::multires::{select, LodBudget, LodParams};
    let tf = input::transfer_function(&a.tf, &a.input, &v)?;
    let lod = crate::flags::lod(&a.lod_args)?.unwrap_or(LodParams::with_budget(LodBudget::Ratio(8.0)));
    let ctx = lumivol_engine::VolumeContext::new(v);
    let t = std::time::Instant::now();
    let mr = ctx.multires(lod.block, &crate::progress::Bar::new())?;
    let build_ms = t.elapsed().as_secs_f64() * 1e3;
    let lut = ctx.lut(&tf)?;
    let t = std::time::Instant::now();
    let sel = select(&mr, &lut, lod.budget, lod.interblock)?;
    let select_ms = t.elapsed().as_secs_f64() * 1e3;
    let lay = mr.layout();
    outln!(
        "multiresolution  {} blocks of {}³ ({} x {} x {}), built in {build_ms:.0} ms, {:.1} MiB of levels",
        lay.block_count(),
        lay.block,
        lay.grid[0],
        lay.grid[1],
        lay.grid[2],
        mr.byte_size() as f64 / 1048576.0
    );
    outln!("  budget         {} ({} interpolation), τ {:?}", lod.budget, lod.interblock, tf.name);
    for (l, &n) in sel.per_level.iter().enumerate().take(lay.levels) {
        let s = lay.samples(l);
        let samples = n as u64 * lod.interblock.slot_samples(s) as u64;
        outln!("  level {l} {s:>2}³    {n:>8} blocks  {:>10.2} MiB", samples as f64 * 4.0 / 1048576.0);
    }
    outln!("  empty          {:>8} blocks (kept at 1³ for their neighbours)", sel.empty_blocks);
    outln!(
        "  resident       {:.2} MiB, {:.1}:1 against full resolution, mean ΔE {:.4}, selected in {select_ms:.1} ms",
        sel.bytes() as f64 / 1048576.0,
        lay.full_voxels() as f64 / sel.samples.max(1) as f64,
        sel.mean_delta_e
    );
    Ok(())
}

/// Runs `presets`.
pub fn presets() {
    outln!("transfer-function presets (--preset NAME):");
    for (name, what) in PRESETS {
        outln!("  {name:<14} {what}");
    }
    outln!("  {:<14} the built-in shepp-logan's look", "shepp-logan");
    outln!("built-in volumes (--builtin NAME, without INPUT):");
    for name in Builtin::NAMES {
        outln!("  {name}");
    }
}
