//! The per-τ modulation (Ropinski et al. 2008, eq. 3–4): per cluster
//! `O_env = 1/N·Σ_j τ_α(j)·LH_j` and `E_env = 1/N·Σ_j τ_α(j)·τ_rgb(j)·LH_j` (`N = W/2`), then
//! `I_rgb = clamp(1 − O_env, 0, 1) + β·E_env`, expanded from clusters to voxels
//! (see [`lumivol_core::illum::dao`]).
//!
//! The code words hold fractions `LH_j/W`, so with `W/N = 2` the per-bin factors are
//! `2·[τ_α·τ_r, τ_α·τ_g, τ_α·τ_b, τ_α](j)` ([`bin_terms`]), and a cluster's terms are one dot
//! product of `j` per channel: `m·j·4` multiply-adds for the whole table.

use super::packing::Packing;
use lumivol_core::tf::{TfLut, TF_LUT_SIZE};
use lumivol_core::{CoreError, Range, Result};

/// `W/N`: the code words are fractions of the whole sphere's weight, the normaliser is half.
pub const WEIGHT_TO_NORMALISER: f32 = 2.0;

/// τ per packed bin as the modulation uses it, times `W/N`: `2·[α·r, α·g, α·b, α]`.
///
/// τ of a fine bin is the mean over its raw value interval (sampled at `max(1, 4096/n)` evenly
/// spaced points, each looked up as the LAO pass looks τ up: `lut.rgba[lut.index(raw)]`, α
/// the opacity per reference length); τ of a packed bin is the mean over its fine bins
/// weighted by the global histogram (the expected τ of a voxel in it), or the plain mean if
/// the data have no voxel there.
pub fn bin_terms(packing: &Packing, raw_range: Range, lut: &TfLut) -> Result<Vec<[f32; 4]>> {
    packing.check()?;
    if lut.rgba.is_empty() {
        return Err(CoreError::InvalidTransferFunction("an empty τ table".into()));
    }
    let n = packing.map.len();
    let samples = (TF_LUT_SIZE / n.max(1)).max(1);
    let span = raw_range.max - raw_range.min;
    // Step 1: τ of every fine bin, premultiplied.
    let fine: Vec<[f64; 4]> = (0..n)
        .map(|k| {
            let mut acc = [0.0f64; 4];
            for s in 0..samples {
                let raw = raw_range.min + span * (k as f64 + (s as f64 + 0.5) / samples as f64) / n as f64;
                let e = lut.rgba[lut.index(raw as f32)];
                let a = e[3] as f64;
                for (c, v) in acc.iter_mut().zip([a * e[0] as f64, a * e[1] as f64, a * e[2] as f64, a]) {
                    *c += v / samples as f64;
                }
            }
            acc
        })
        .collect();
    // Step 2: the histogram-weighted mean over each packed bin, times W/N.
    Ok((0..packing.packed_bins)
        .map(|p| {
            let r = packing.fine_range(p);
            let total: u64 = packing.counts[r.clone()].iter().sum();
            let mut acc = [0.0f64; 4];
            for k in r.clone() {
                let w =
                    if total > 0 { packing.counts[k] as f64 / total as f64 } else { 1.0 / r.len() as f64 };
                for (c, v) in acc.iter_mut().zip(fine[k]) {
                    *c += w * v;
                }
            }
            acc.map(|v| v as f32 * WEIGHT_TO_NORMALISER)
        })
        .collect())
}

/// `[E_r, E_g, E_b, O_env]` of a histogram of fractions `h` (`LH_j/W`).
#[inline]
pub fn env_terms(terms: &[[f32; 4]], h: &[f32]) -> [f32; 4] {
    let mut out = [0.0f32; 4];
    for (t, &x) in terms.iter().zip(h) {
        for c in 0..4 {
            out[c] += t[c] * x;
        }
    }
    out
}

/// `I_rgb = clamp(1 − O_env, 0, 1) + β·E_env` of `[E_r, E_g, E_b, O_env]`.
#[inline]
pub fn ambient_light(env: [f32; 4], beta: f32) -> [f32; 3] {
    let base = (1.0 - env[3]).clamp(0.0, 1.0);
    [base + beta * env[0], base + beta * env[1], base + beta * env[2]]
}

/// Cluster → voxel: `out[3v..3v + 3] = light[ids[v]]` (`light` has an entry for every u16,
/// so the look-up needs no bounds check). Streaming (non-temporal) stores were tried and
/// measured slower here (CT_AVM: 67 ms against 35–45 ms reusing the output, on the busy 2-core
/// machine), so the plain loop stays.
pub(crate) fn expand(out: &mut [f32], ids: &[u16], light: &[[f32; 3]]) {
    if light.len() < 1 << 16 {
        return;
    }
    for (px, &id) in out.chunks_exact_mut(3).zip(ids) {
        px.copy_from_slice(&light[id as usize]);
    }
}
