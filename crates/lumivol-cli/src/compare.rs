//! `lumivol compare a.png b.png`: RMSE, PSNR, SSIM and the largest difference of an image
//! against a reference, and optionally a difference image.

use anyhow::{bail, Context, Result};
use lumivol_core::metrics::{self, Rgb};
use std::path::Path;

/// Reads a PNG (8- or 16-bit; grey, grey+alpha, RGB or RGBA) as RGB in 0..1.
pub fn read_png(path: &Path) -> Result<Rgb> {
    let file = std::fs::File::open(path).with_context(|| format!("{}", path.display()))?;
    let mut dec = png::Decoder::new(std::io::BufReader::new(file));
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().with_context(|| format!("{}: not a PNG", path.display()))?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).with_context(|| format!("{}: corrupt PNG", path.display()))?;
    let (w, h) = (info.width as usize, info.height as usize);
    let channels = info.color_type.samples();
    let wide = info.bit_depth == png::BitDepth::Sixteen;
    let sample = |i: usize| -> f32 {
        if wide {
            u16::from_be_bytes([buf[2 * i], buf[2 * i + 1]]) as f32 / 65535.0
        } else {
            buf[i] as f32 / 255.0
        }
    };
    if !(1..=4).contains(&channels) {
        bail!("{}: unsupported PNG colour type", path.display());
    }
    let pixels = (0..w * h)
        .map(|p| {
            let b = p * channels;
            if channels < 3 {
                [sample(b); 3]
            } else {
                [sample(b), sample(b + 1), sample(b + 2)]
            }
        })
        .collect();
    Ok(Rgb { width: w, height: h, pixels })
}

/// Writes an RGB image as an 8-bit PNG.
pub fn write_rgb_png(path: &Path, img: &Rgb) -> Result<()> {
    let bytes: Vec<u8> =
        img.pixels.iter().flat_map(|p| p.map(|c| (c.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)).collect();
    crate::render::write_png_bytes(path, img.width, img.height, png::ColorType::Rgb, &bytes)
}

/// Runs the command: prints one JSON line with the metrics of `image` against `reference`.
pub fn run(image: &Path, reference: &Path, diff: Option<&Path>, gain: f32) -> Result<()> {
    let a = read_png(image)?;
    let b = read_png(reference)?;
    let c = metrics::compare(&a, &b)?;
    if let Some(d) = diff {
        write_rgb_png(d, &metrics::difference(&a, &b, gain)?)?;
    }
    let psnr = if c.psnr.is_finite() { serde_json::json!(c.psnr) } else { serde_json::json!("inf") };
    println!(
        "{}",
        serde_json::json!({
            "image": image.display().to_string(),
            "reference": reference.display().to_string(),
            "rmse": c.rmse,
            "psnr_db": psnr,
            "ssim": c.ssim,
            "max_abs": c.max_abs,
        })
    );
    Ok(())
}
