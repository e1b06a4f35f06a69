//! Image metrics: how far a picture is from a reference.
//!
//! RMSE and PSNR over the RGB channels of images in 0..1, and SSIM (Wang, Bovik, Sheikh,
//! Simoncelli 2004, "Image quality assessment: from error visibility to structural
//! similarity", eq. 13) on the luma, with their 8×8 sliding window variant (uniform weights,
//! step 4) and the usual constants C1 = (0.01·L)², C2 = (0.03·L)², L = 1. The perceptual
//! error is the mean CIELAB ΔE76 over pixels (the pixels read as sRGB, D65 white, through
//! [`srgb_to_lab`], the conversion the multiresolution selection uses). A difference image
//! shows where they differ.

use crate::error::{CoreError, Result};
use crate::multires::select::srgb_to_lab;

/// An RGB image in 0..1, rows top to bottom.
#[derive(Debug, Clone, PartialEq)]
pub struct Rgb {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// `[r, g, b]` per pixel.
    pub pixels: Vec<[f32; 3]>,
}

/// The metrics of one image against a reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    /// Root mean square error over all RGB values.
    pub rmse: f64,
    /// Peak signal-to-noise ratio in dB, 20·log10(1/RMSE); infinite for identical images.
    pub psnr: f64,
    /// Mean structural similarity of the luma, 1 for identical images.
    pub ssim: f64,
    /// The largest absolute difference of any channel.
    pub max_abs: f64,
    /// Mean CIELAB ΔE76 over pixels (sRGB, D65): about 1 is a just noticeable difference.
    pub mean_delta_e: f64,
}

fn check(a: &Rgb, b: &Rgb) -> Result<()> {
    if a.width != b.width || a.height != b.height {
        return Err(CoreError::InvalidParameter(format!(
            "images differ in size: {}x{} and {}x{}",
            a.width, a.height, b.width, b.height
        )));
    }
    if a.pixels.len() != a.width * a.height || b.pixels.len() != b.width * b.height || a.pixels.is_empty() {
        return Err(CoreError::InvalidParameter("image pixel count does not match its size".into()));
    }
    Ok(())
}

/// Compares `a` with the reference `b`.
pub fn compare(a: &Rgb, b: &Rgb) -> Result<Comparison> {
    check(a, b)?;
    let mut se = 0f64;
    let mut max_abs = 0f64;
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        for c in 0..3 {
            let d = (p[c] - q[c]) as f64;
            se += d * d;
            max_abs = max_abs.max(d.abs());
        }
    }
    let rmse = (se / (a.pixels.len() * 3) as f64).sqrt();
    let psnr = if rmse > 0.0 { 20.0 * (1.0 / rmse).log10() } else { f64::INFINITY };
    Ok(Comparison { rmse, psnr, ssim: ssim(a, b)?, max_abs, mean_delta_e: mean_delta_e(a, b)? })
}

/// CIELAB ΔE76 between two sRGB colours in [0, 1] (components clamped): the Euclidean
/// distance of their L*a*b* (D65).
pub fn delta_e76(p: [f32; 3], q: [f32; 3]) -> f64 {
    let (a, b) = (srgb_to_lab(p), srgb_to_lab(q));
    (0..3).map(|c| ((a[c] - b[c]) as f64).powi(2)).sum::<f64>().sqrt()
}

/// Mean CIELAB ΔE76 over pixels of `a` against `b`, both read as sRGB (D65).
pub fn mean_delta_e(a: &Rgb, b: &Rgb) -> Result<f64> {
    check(a, b)?;
    let sum: f64 = a.pixels.iter().zip(&b.pixels).map(|(p, q)| delta_e76(*p, *q)).sum();
    Ok(sum / a.pixels.len() as f64)
}

fn luma(p: &[f32; 3]) -> f64 {
    0.299 * p[0] as f64 + 0.587 * p[1] as f64 + 0.114 * p[2] as f64
}

/// Mean SSIM of the luma over 8×8 windows placed every 4 pixels (one window for images
/// smaller than 8 pixels).
pub fn ssim(a: &Rgb, b: &Rgb) -> Result<f64> {
    check(a, b)?;
    let (w, h) = (a.width, a.height);
    let (c1, c2) = (0.01f64.powi(2), 0.03f64.powi(2));
    let win = 8.min(w).min(h);
    let starts = |n: usize| -> Vec<usize> {
        let mut v: Vec<usize> = (0..=n - win).step_by(4).collect();
        if *v.last().unwrap_or(&0) != n - win {
            v.push(n - win);
        }
        v
    };
    let (xs, ys) = (starts(w), starts(h));
    let mut total = 0f64;
    for &y0 in &ys {
        for &x0 in &xs {
            let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0f64, 0f64, 0f64, 0f64, 0f64);
            for y in y0..y0 + win {
                for x in x0..x0 + win {
                    let (u, v) = (luma(&a.pixels[x + y * w]), luma(&b.pixels[x + y * w]));
                    sa += u;
                    sb += v;
                    saa += u * u;
                    sbb += v * v;
                    sab += u * v;
                }
            }
            let n = (win * win) as f64;
            let (ma, mb) = (sa / n, sb / n);
            let va = (saa / n - ma * ma).max(0.0);
            let vb = (sbb / n - mb * mb).max(0.0);
            let cov = sab / n - ma * mb;
            total += ((2.0 * ma * mb + c1) * (2.0 * cov + c2)) / ((ma * ma + mb * mb + c1) * (va + vb + c2));
        }
    }
    Ok(total / (xs.len() * ys.len()) as f64)
}

/// A difference image: |a − b| per channel, scaled by `gain` and clamped to 1.
pub fn difference(a: &Rgb, b: &Rgb, gain: f32) -> Result<Rgb> {
    check(a, b)?;
    let pixels = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| [0, 1, 2].map(|c| ((p[c] - q[c]).abs() * gain).min(1.0)))
        .collect();
    Ok(Rgb { width: a.width, height: a.height, pixels })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pattern(w: usize, h: usize) -> Rgb {
        let pixels = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32, (i / w) as f32);
                let v = 0.5 + 0.4 * ((x * 0.7).sin() * (y * 0.3).cos());
                [v, v * 0.8, 1.0 - v]
            })
            .collect();
        Rgb { width: w, height: h, pixels }
    }

    #[test]
    fn identical_images() {
        let a = pattern(40, 30);
        let c = compare(&a, &a).unwrap();
        assert_eq!(c.rmse, 0.0);
        assert!(c.psnr.is_infinite());
        assert!((c.ssim - 1.0).abs() < 1e-12);
        assert_eq!(c.mean_delta_e, 0.0);
    }

    #[test]
    fn delta_e_of_known_colours() {
        // Hand-computed with the sRGB (D65) formulas: white is L* = 100, a* ≈ b* ≈ 0 (0.005,
        // −0.010: the matrix's rows round the white point) and black L* = 0, so ΔE(white,
        // black) = 100. Pure red: linear (1, 0, 0) gives X/Xn = 0.4124/0.95047 = 0.433891,
        // Y = 0.2126, Z/Zn = 0.0193/1.08883 = 0.017725; their cube roots 0.757054, 0.596835,
        // 0.260733; L* = 116·0.596835 − 16 = 53.2329, a* = 500·(0.757054 − 0.596835) = 80.109,
        // b* = 200·(0.596835 − 0.260733) = 67.220; its ΔE from black is
        // √(53.2329² + 80.109² + 67.220²) = 117.3447.
        assert!((delta_e76([1.0; 3], [0.0; 3]) - 100.0).abs() < 1e-3);
        let red = srgb_to_lab([1.0, 0.0, 0.0]);
        assert!(
            (red[0] - 53.2329).abs() < 5e-3
                && (red[1] - 80.109).abs() < 5e-3
                && (red[2] - 67.220).abs() < 5e-3,
            "{red:?}"
        );
        assert!((delta_e76([1.0, 0.0, 0.0], [0.0; 3]) - 117.3447).abs() < 5e-3);
        // Over an image: half the pixels white-vs-black (100), half equal (0): the mean is 50.
        let a = Rgb { width: 2, height: 1, pixels: vec![[1.0; 3], [0.3, 0.5, 0.7]] };
        let b = Rgb { width: 2, height: 1, pixels: vec![[0.0; 3], [0.3, 0.5, 0.7]] };
        let c = compare(&a, &b).unwrap();
        assert!((c.mean_delta_e - 50.0).abs() < 1e-3, "{}", c.mean_delta_e);
    }

    #[test]
    fn a_known_offset() {
        // Adding 0.1 to every channel: RMSE exactly 0.1, PSNR 20 dB, max 0.1; SSIM falls only
        // through the luminance term, and little.
        let a = pattern(40, 30);
        let b = Rgb { pixels: a.pixels.iter().map(|p| p.map(|v| v + 0.1)).collect(), ..a.clone() };
        let c = compare(&b, &a).unwrap();
        assert!((c.rmse - 0.1).abs() < 1e-6, "{}", c.rmse);
        assert!((c.psnr - 20.0).abs() < 1e-4);
        assert!((c.max_abs - 0.1).abs() < 1e-6);
        assert!(c.ssim > 0.9 && c.ssim < 1.0, "{}", c.ssim);
    }

    #[test]
    fn a_known_blur_lowers_ssim_more_than_psnr_suggests() {
        // A 3×3 box blur of a one-pixel checkerboard keeps the mean (about) but removes the
        // structure: SSIM falls far while the RMSE is only about a third of the contrast.
        let pixels = (0..48 * 48).map(|i| [if (i % 48 + i / 48) % 2 == 0 { 0.2 } else { 0.8 }; 3]).collect();
        let a = Rgb { width: 48, height: 48, pixels };
        let mut b = a.clone();
        for y in 1..47 {
            for x in 1..47 {
                let mut s = [0f32; 3];
                for dy in 0..3 {
                    for dx in 0..3 {
                        let p = a.pixels[(x + dx - 1) + (y + dy - 1) * 48];
                        (0..3).for_each(|c| s[c] += p[c] / 9.0);
                    }
                }
                b.pixels[x + y * 48] = s;
            }
        }
        let c = compare(&b, &a).unwrap();
        // Measured 0.29 (the unblurred one-pixel border keeps some structure in the edge windows).
        assert!(c.ssim < 0.4, "blur SSIM {}", c.ssim);
        assert!(c.rmse > 0.01);
        let d = difference(&b, &a, 4.0).unwrap();
        assert!(d.pixels.iter().any(|p| p[0] > 0.0));
        assert_eq!(d.pixels[0], [0.0; 3], "the unblurred border is unchanged");
    }

    #[test]
    fn size_mismatch_is_an_error() {
        assert!(compare(&pattern(4, 4), &pattern(4, 5)).is_err());
    }
}
