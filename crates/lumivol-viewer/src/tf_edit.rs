//! Editing τ's control points, without a window: add, move, delete, recolour; the histogram
//! the editor draws under them; ParaView preset export.
//!
//! τ is piecewise linear between its points (`lumivol_core::tf`): colour points `[x, r, g, b]`,
//! opacity points `[x, α]` (α per voxel length, in 0..1) and emission points `[x, c_E]`
//! (c_E ≥ 0, Hernell 2007's emissive term). Every operation keeps the points sorted by x and
//! returns the new index of the point it touched, so a drag can follow its point.

use lumivol_core::{CoreError, Histogram, Result, TransferFunction};

/// Which curve of τ a point belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Curve {
    /// Colour `[x, r, g, b]`.
    Color,
    /// Opacity `[x, α]`.
    Opacity,
    /// Emission `[x, c_E]`.
    Emission,
}

/// Largest emission the editor's vertical axis shows.
pub const MAX_EMISSION: f64 = 4.0;

fn clamp_y(curve: Curve, y: f64) -> f64 {
    match curve {
        Curve::Opacity | Curve::Color => y.clamp(0.0, 1.0),
        Curve::Emission => y.clamp(0.0, MAX_EMISSION),
    }
}

/// Number of points on `curve`.
pub fn len(tf: &TransferFunction, curve: Curve) -> usize {
    match curve {
        Curve::Color => tf.color.len(),
        Curve::Opacity => tf.opacity.len(),
        Curve::Emission => tf.emission.len(),
    }
}

/// `(x, y)` of point `i` of `curve` (y: α, c_E, or the colour's luminance for colour points).
pub fn point(tf: &TransferFunction, curve: Curve, i: usize) -> Option<(f64, f64)> {
    match curve {
        Curve::Color => tf.color.get(i).map(|p| (p[0], 0.2126 * p[1] + 0.7152 * p[2] + 0.0722 * p[3])),
        Curve::Opacity => tf.opacity.get(i).map(|p| (p[0], p[1])),
        Curve::Emission => tf.emission.get(i).map(|p| (p[0], p[1])),
    }
}

fn sort_tracking<const N: usize>(pts: &mut [[f64; N]], i: usize) -> usize {
    let moved = pts[i];
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]));
    // Among equal points take the first: any index of an identical point is the same point.
    pts.iter().position(|p| p == &moved).unwrap_or(i)
}

/// Adds a point at `x` with value `y` (α or c_E; ignored for colour, whose point takes τ's
/// colour at `x`, or `rgb` if given) and returns its index. `x` and `y` must be finite.
pub fn add_point(
    tf: &mut TransferFunction,
    curve: Curve,
    x: f64,
    y: f64,
    rgb: Option<[f64; 3]>,
) -> Result<usize> {
    if !(x.is_finite() && y.is_finite()) {
        return Err(CoreError::InvalidTransferFunction(format!("point ({x}, {y}) must be finite")));
    }
    let y = clamp_y(curve, y);
    Ok(match curve {
        Curve::Color => {
            let c = rgb.unwrap_or_else(|| tf.color_at(x)).map(|v| v.clamp(0.0, 1.0));
            tf.color.push([x, c[0], c[1], c[2]]);
            let i = tf.color.len() - 1;
            sort_tracking(&mut tf.color, i)
        }
        Curve::Opacity => {
            tf.opacity.push([x, y]);
            let i = tf.opacity.len() - 1;
            sort_tracking(&mut tf.opacity, i)
        }
        Curve::Emission => {
            tf.emission.push([x, y]);
            let i = tf.emission.len() - 1;
            sort_tracking(&mut tf.emission, i)
        }
    })
}

/// Moves point `i` to `x` (and, for opacity and emission, to value `y`, clamped to its range;
/// a colour point keeps its colour) and returns its new index.
pub fn move_point(tf: &mut TransferFunction, curve: Curve, i: usize, x: f64, y: f64) -> Result<usize> {
    if i >= len(tf, curve) {
        return Err(CoreError::InvalidParameter(format!("no point {i} on the {curve:?} curve")));
    }
    if !(x.is_finite() && y.is_finite()) {
        return Err(CoreError::InvalidTransferFunction(format!("point ({x}, {y}) must be finite")));
    }
    let y = clamp_y(curve, y);
    Ok(match curve {
        Curve::Color => {
            tf.color[i][0] = x;
            sort_tracking(&mut tf.color, i)
        }
        Curve::Opacity => {
            tf.opacity[i] = [x, y];
            sort_tracking(&mut tf.opacity, i)
        }
        Curve::Emission => {
            tf.emission[i] = [x, y];
            sort_tracking(&mut tf.emission, i)
        }
    })
}

/// Deletes point `i`; the last opacity point cannot go (τ needs one).
pub fn delete_point(tf: &mut TransferFunction, curve: Curve, i: usize) -> Result<()> {
    if i >= len(tf, curve) {
        return Err(CoreError::InvalidParameter(format!("no point {i} on the {curve:?} curve")));
    }
    match curve {
        Curve::Color => {
            tf.color.remove(i);
        }
        Curve::Opacity if tf.opacity.len() == 1 => {
            return Err(CoreError::InvalidTransferFunction(
                "the last opacity point cannot be deleted: τ needs one".into(),
            ))
        }
        Curve::Opacity => {
            tf.opacity.remove(i);
        }
        Curve::Emission => {
            tf.emission.remove(i);
        }
    }
    Ok(())
}

/// Sets the colour of colour point `i` (components clamped to 0..1).
pub fn set_color(tf: &mut TransferFunction, i: usize, rgb: [f64; 3]) -> Result<()> {
    let p = tf.color.get_mut(i).ok_or_else(|| CoreError::InvalidParameter(format!("no colour point {i}")))?;
    if rgb.iter().any(|c| !c.is_finite()) {
        return Err(CoreError::InvalidTransferFunction("colour must be finite".into()));
    }
    p[1..].copy_from_slice(&rgb.map(|c| c.clamp(0.0, 1.0)));
    Ok(())
}

/// The point of `curve` nearest to `(x, y)` within `radius`, distances measured after mapping
/// both coordinates to the editor's pixels by `to_px`.
pub fn nearest(
    tf: &TransferFunction,
    curve: Curve,
    at: (f64, f64),
    radius: f64,
    to_px: impl Fn(f64, f64) -> (f64, f64),
) -> Option<usize> {
    let (ax, ay) = to_px(at.0, at.1);
    (0..len(tf, curve))
        .filter_map(|i| {
            let (x, y) = point(tf, curve, i)?;
            let (px, py) = to_px(x, if curve == Curve::Color { at.1 } else { y });
            let d = ((px - ax).powi(2) + (py - ay).powi(2)).sqrt();
            (d <= radius).then_some((d, i))
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, i)| i)
}

/// Bar heights in 0..1 of the histogram, linear (`c / max`) or logarithmic
/// (`ln(1 + c) / ln(1 + max)`, so that small peaks beside a large background peak show).
pub fn histogram_heights(h: &Histogram, log: bool) -> Vec<f32> {
    let max = h.counts.iter().copied().max().unwrap_or(0);
    if max == 0 {
        return vec![0.0; h.counts.len()];
    }
    h.counts
        .iter()
        .map(|&c| {
            if log {
                ((1.0 + c as f64).ln() / (1.0 + max as f64).ln()) as f32
            } else {
                (c as f64 / max as f64) as f32
            }
        })
        .collect()
}

/// τ as a ParaView preset (an array of one object with `Name`, `ColorSpace`, `RGBPoints`,
/// `Points` with midpoint 0.5 and sharpness 0, ParaView's linear ramp), for ParaView's
/// "Import preset"; emission has no ParaView counterpart and is left out. Points must be in
/// data values ([`TransferFunction::resolved`]).
pub fn to_paraview_json(tf: &TransferFunction) -> String {
    let rgb: Vec<f64> = tf.color.iter().flat_map(|p| p.iter().copied()).collect();
    let pts: Vec<f64> = tf.opacity.iter().flat_map(|p| [p[0], p[1], 0.5, 0.0]).collect();
    let v = serde_json::json!([{
        "Name": if tf.name.is_empty() { "lumivol" } else { tf.name.as_str() },
        "ColorSpace": "RGB",
        "RGBPoints": rgb,
        "Points": pts,
    }]);
    serde_json::to_string_pretty(&v).unwrap_or_default()
}
