//! `lumivol compare a.png b.png`: RMSE, PSNR, SSIM, the mean CIELAB ΔE76 and the largest difference of an image
//! against a reference, and optionally a difference image.

use crate::out::outln;
use anyhow::Result;
use lumivol_core::metrics;
use std::path::Path;

/// Runs the command: prints one JSON line with the metrics of `image` against `reference`.
pub fn run(image: &Path, reference: &Path, diff: Option<&Path>, gain: f32) -> Result<()> {
    let a = lumivol_io::png::read_rgb(image)?;
    let b = lumivol_io::png::read_rgb(reference)?;
    let c = metrics::compare(&a, &b)?;
    if let Some(d) = diff {
        lumivol_io::png::write_rgb(d, &metrics::difference(&a, &b, gain)?)?;
    }
    let psnr = if c.psnr.is_finite() { serde_json::json!(c.psnr) } else { serde_json::json!("inf") };
    outln!(
        "{}",
        serde_json::json!({
            "image": image.display().to_string(),
            "reference": reference.display().to_string(),
            "rmse": c.rmse,
            "psnr_db": psnr,
            "ssim": c.ssim,
            "max_abs": c.max_abs,
            "mean_delta_e": c.mean_delta_e,
        })
    );
    Ok(())
}
