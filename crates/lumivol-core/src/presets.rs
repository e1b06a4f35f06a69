//! Built-in transfer functions. CT presets are in Hounsfield units ([`TfSpace::Value`]), so
//! they need data that is in HU (DICOM with rescale, most NIfTI CT); the others are in
//! normalised space and fit any range. [`auto`] derives one from the histogram.

use crate::tf::{TfSpace, TransferFunction};
use crate::volume::Histogram;

/// Names of the presets [`preset`] knows, with a line each.
pub const PRESETS: [(&str, &str); 7] = [
    ("auto", "from the histogram: transparent background peak, warm ramp above it"),
    ("ct-bone", "CT in HU: bone opaque white, soft tissue transparent"),
    ("ct-skin-bone", "CT in HU: translucent skin over opaque bone"),
    ("ct-vessels", "CT angiography in HU: contrast-filled vessels red, bone faint"),
    ("mri-head", "T1 MRI, normalised: skin faint, brain tissue warm"),
    ("ao-scene", "the built-in ao-scene: one matte material, an emissive sphere"),
    ("grey-ramp", "normalised linear ramp in grey: a neutral look at anything"),
];

fn tf(
    name: &str,
    space: TfSpace,
    color: &[[f64; 4]],
    opacity: &[[f64; 2]],
    emission: &[[f64; 2]],
) -> TransferFunction {
    TransferFunction {
        name: name.into(),
        space,
        color: color.to_vec(),
        opacity: opacity.to_vec(),
        emission: emission.to_vec(),
    }
}

/// A preset by name; `hist` is needed by `auto` (the others ignore it).
pub fn preset(name: &str, hist: &Histogram) -> Option<TransferFunction> {
    use TfSpace::*;
    Some(match name {
        "auto" => auto(hist),
        "ct-bone" => tf(
            name,
            Value,
            &[
                [-1000.0, 0.0, 0.0, 0.0],
                [150.0, 0.85, 0.6, 0.45],
                [400.0, 0.95, 0.9, 0.8],
                [2000.0, 1.0, 1.0, 1.0],
            ],
            &[[-1000.0, 0.0], [150.0, 0.0], [300.0, 0.35], [700.0, 0.85], [3000.0, 0.95]],
            &[],
        ),
        "ct-skin-bone" => tf(
            name,
            Value,
            &[
                [-1000.0, 0.0, 0.0, 0.0],
                [-500.0, 0.75, 0.5, 0.4],
                [0.0, 0.9, 0.65, 0.55],
                [300.0, 1.0, 0.95, 0.85],
            ],
            &[
                [-1000.0, 0.0],
                [-600.0, 0.0],
                [-400.0, 0.06],
                [100.0, 0.06],
                [250.0, 0.0],
                [300.0, 0.5],
                [1500.0, 0.9],
            ],
            &[],
        ),
        "ct-vessels" => tf(
            name,
            Value,
            &[
                [-1000.0, 0.0, 0.0, 0.0],
                [150.0, 0.7, 0.1, 0.05],
                [350.0, 0.95, 0.3, 0.2],
                [700.0, 1.0, 0.95, 0.9],
            ],
            &[[-1000.0, 0.0], [120.0, 0.0], [200.0, 0.5], [500.0, 0.6], [700.0, 0.1], [3000.0, 0.15]],
            &[],
        ),
        "mri-head" => tf(
            name,
            Normalized,
            &[[0.0, 0.0, 0.0, 0.0], [0.15, 0.6, 0.4, 0.35], [0.4, 0.9, 0.7, 0.6], [1.0, 1.0, 1.0, 0.95]],
            &[[0.0, 0.0], [0.12, 0.0], [0.2, 0.04], [0.45, 0.25], [1.0, 0.6]],
            &[],
        ),
        "ao-scene" => tf(
            name,
            Value,
            // One matte material everywhere: the boundary ramps of the objects pass through the
            // walls' value, so colour per object would fringe; emission marks the emitter.
            &[
                [0.0, 0.0, 0.0, 0.0],
                [30.0, 0.85, 0.82, 0.76],
                [225.0, 0.9, 0.86, 0.8],
                [250.0, 1.0, 0.85, 0.45],
            ],
            &[[0.0, 0.0], [20.0, 0.0], [50.0, 0.6], [255.0, 0.6]],
            &[[0.0, 0.0], [225.0, 0.0], [250.0, 4.0]],
        ),
        "grey-ramp" => tf(
            name,
            Normalized,
            &[[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0, 1.0]],
            &[[0.0, 0.0], [1.0, 0.5]],
            &[],
        ),
        _ => return None,
    })
}

/// A transfer function from the histogram: the dominant peak (air, background) and what lies
/// below it transparent; opacity ramps from where that peak has fallen to 5 % of its height up
/// to the 99.5 % quantile; colours from dark red through orange to white.
pub fn auto(hist: &Histogram) -> TransferFunction {
    let n = hist.counts.len();
    let peak = (0..n).max_by_key(|&i| hist.counts[i]).unwrap_or(0);
    let height = hist.counts.get(peak).copied().unwrap_or(0);
    let mut end = peak;
    while end + 1 < n && hist.counts[end] * 20 > height {
        end += 1;
    }
    let mut lo = hist.bin_center(end);
    let mut hi = hist.quantile(0.995);
    if hi <= lo {
        // No background peak apart from the rest: every bin above the peak holds more than a
        // twentieth of it (a phantom, a smooth field, a uniform ramp), so the scan ran to the
        // top and a ramp from there would leave everything transparent. Nothing to hide: the
        // ramp spans the value range.
        lo = hist.range.min;
        hi = hist.range.max.max(lo + 1e-6);
    }
    let mid = lo + 0.35 * (hi - lo);
    TransferFunction {
        name: "auto".into(),
        space: TfSpace::Value,
        color: vec![[lo, 0.55, 0.2, 0.1], [mid, 0.9, 0.55, 0.3], [hi, 1.0, 0.95, 0.85]],
        opacity: vec![[lo, 0.0], [mid, 0.08], [hi, 0.6]],
        emission: vec![],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::volume::Range;

    #[test]
    fn every_preset_is_valid() {
        let h = Histogram { range: Range { min: 0.0, max: 255.0 }, counts: vec![1; 256] };
        for (name, _) in PRESETS {
            let tf = preset(name, &h).unwrap();
            tf.validated().unwrap();
        }
        assert!(preset("nope", &h).is_none());
    }

    #[test]
    fn auto_hides_the_background_peak() {
        // A big peak of air at 0..10, tissue spread over 50..200.
        let mut counts = vec![0u64; 256];
        counts[..10].iter_mut().for_each(|c| *c = 10_000);
        counts[50..200].iter_mut().for_each(|c| *c = 100);
        let h = Histogram { range: Range { min: 0.0, max: 256.0 }, counts };
        let tf = auto(&h);
        assert_eq!(tf.opacity_at(5.0), 0.0);
        assert!(tf.opacity_at(150.0) > 0.05);
    }

    #[test]
    fn auto_without_a_background_peak_shows_the_values() {
        // A flat histogram (the Marschner–Lobb field, a 0..63 ramp): it used to put the ramp
        // at the top bin, leaving every voxel transparent and the picture black.
        let h = Histogram { range: Range { min: 0.0, max: 64.0 }, counts: vec![100; 64] };
        let tf = auto(&h);
        assert!(tf.opacity_at(32.0) > 0.05, "{tf:?}");
        assert!(tf.opacity_at(60.0) > 0.4, "{tf:?}");
    }
}
