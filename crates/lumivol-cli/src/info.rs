//! `lumivol info` and `lumivol presets`.

use crate::args::InfoArgs;
use crate::input;
use crate::out::outln;
use anyhow::Result;
use lumivol_core::phantom::Builtin;
use lumivol_core::presets::PRESETS;

/// Runs `info`.
pub fn run(a: &InfoArgs) -> Result<()> {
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
