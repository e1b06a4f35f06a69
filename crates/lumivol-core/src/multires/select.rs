//! Level selection from τ under a memory budget (Ljung, Lundström, Ynnerman, VolVis 2004,
//! "Transfer function based adaptive decompression for volume rendering").
//!
//! Step 1, the error of a level: τ maps each value to an opacity-weighted colour `α·rgb`,
//! taken to CIELAB (sRGB, D65). Replacing a block by its 1³ level (its mean) costs
//! `E_L = Σ_i h_i · ΔE(τ(v_i), τ(mean))` over the block's histogram bins (Ljung 2004 §4:
//! the distortion from the histogram, not the voxels). A finer level `l` costs
//! `E_l = E_L · rms_l / rms_L`: the same τ sensitivity scaled by how far the level's values lie
//! from the voxels (Ljung's interpolation of intermediate levels by the RMS of the removed
//! detail). A block whose bordered range τ maps to α = 0 everywhere is transparent: rays
//! skip it. It is empty (not stored: its mean stands in) when its 26 neighbours are
//! transparent too; a transparent block beside a visible one stays, with no error of its own,
//! because its values shape its neighbour's interpolation and gradients at their common face
//! (so an unlimited budget stores it whole and the picture is the full-resolution one).
//!
//! Step 2, the allocation: every block starts at 1³; upgrades (one level finer) are taken in
//! order of error removed per sample added, the best first, until the next one would exceed the
//! budget. The order does not depend on the budget, so a larger budget takes a longer prefix of
//! the same sequence and the total error falls monotonically as the budget grows.

use super::{atlas::Interblock, MultiresVolume, EMPTY_FLAG, HIST_BINS, MAX_LEVELS, TRANSPARENT_FLAG};
use crate::tf::TfLut;
use crate::{CoreError, Result};
use std::cmp::Ordering;
use std::collections::BinaryHeap;

/// Bytes of one atlas sample (f32).
pub const SAMPLE_BYTES: u64 = 4;

/// How much memory the selected blocks may take.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LodBudget {
    /// Every non-empty block at full resolution.
    #[default]
    Unlimited,
    /// At most this many atlas bytes (`--lod-budget 256MiB`).
    Bytes(u64),
    /// At most the full-resolution samples divided by this (`--lod-ratio 8`, Ljung's
    /// data-reduction ratio).
    Ratio(f64),
}

impl LodBudget {
    /// Parses a size: a number with an optional unit (B, KB, MB, GB, KiB, MiB, GiB).
    pub fn parse_bytes(s: &str) -> Result<LodBudget> {
        let t = s.trim();
        let split = t.find(|c: char| c.is_ascii_alphabetic()).unwrap_or(t.len());
        let (num, unit) = t.split_at(split);
        let mul: f64 = match unit.trim().to_ascii_lowercase().as_str() {
            "" | "b" => 1.0,
            "kb" | "k" => 1e3,
            "mb" | "m" => 1e6,
            "gb" | "g" => 1e9,
            "kib" => 1024.0,
            "mib" => 1024.0 * 1024.0,
            "gib" => 1024.0 * 1024.0 * 1024.0,
            u => {
                return Err(CoreError::InvalidParameter(format!(
                    "unknown size unit {u:?} in {s:?} (use B, KB, MB, GB, KiB, MiB or GiB)"
                )))
            }
        };
        let n: f64 = num
            .trim()
            .parse()
            .map_err(|_| CoreError::InvalidParameter(format!("{s:?} is not a size (e.g. 256MiB)")))?;
        let bytes = n * mul;
        if !(1.0..1e18).contains(&bytes) {
            return Err(CoreError::InvalidParameter(format!("size {s:?} is out of range")));
        }
        Ok(LodBudget::Bytes(bytes as u64))
    }

    /// A data-reduction ratio, at least 1.
    pub fn ratio(r: f64) -> Result<LodBudget> {
        if !(r.is_finite() && r >= 1.0) {
            return Err(CoreError::InvalidParameter(format!("a reduction ratio must be ≥ 1, not {r}")));
        }
        Ok(LodBudget::Ratio(r))
    }

    /// The budget in atlas samples for a volume of `full` full-resolution samples.
    pub fn samples(self, full: u64) -> u64 {
        match self {
            LodBudget::Unlimited => u64::MAX,
            LodBudget::Bytes(b) => b / SAMPLE_BYTES,
            LodBudget::Ratio(r) => (full as f64 / r).floor() as u64,
        }
    }
}

impl std::fmt::Display for LodBudget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LodBudget::Unlimited => f.write_str("unlimited"),
            LodBudget::Bytes(b) => write!(f, "{:.1} MiB", *b as f64 / (1024.0 * 1024.0)),
            LodBudget::Ratio(r) => write!(f, "{r}:1"),
        }
    }
}

/// A level per block for one τ and budget.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// Per block, its level (0 = full resolution; empty blocks sit at the coarsest).
    pub levels: Vec<u8>,
    /// Per block, whether it is empty: transparent, and its neighbours too (not stored).
    pub empty: Vec<bool>,
    /// Per block, whether τ leaves it fully transparent (rays skip it).
    pub transparent: Vec<bool>,
    /// Atlas samples the selection takes (in the layout it was made for).
    pub samples: u64,
    /// The budget it was made under, in samples.
    pub budget_samples: u64,
    /// Estimated total error, Σ over blocks of voxels × mean ΔE (CIELAB).
    pub error: f64,
    /// The same divided by the volume's voxels: the mean ΔE per voxel.
    pub mean_delta_e: f64,
    /// Blocks per level (non-empty ones).
    pub per_level: [usize; MAX_LEVELS],
    /// Empty blocks.
    pub empty_blocks: usize,
}

impl Selection {
    /// Every block at `level(block coordinates)`, none empty or transparent, in `layout`'s
    /// slots: for tests and benchmarks that need given levels side by side.
    pub fn forced(mr: &MultiresVolume, layout: Interblock, level: impl Fn([usize; 3]) -> u8) -> Selection {
        let lay = mr.layout();
        let levels: Vec<u8> = (0..lay.block_count())
            .map(|b| (level(lay.coords(b)) as usize).min(lay.levels - 1) as u8)
            .collect();
        let n = levels.len();
        let mut per_level = [0usize; MAX_LEVELS];
        for &l in &levels {
            per_level[l as usize] += 1;
        }
        Selection {
            samples: levels.iter().map(|&l| layout.slot_samples(lay.samples(l as usize)) as u64).sum(),
            budget_samples: u64::MAX,
            levels,
            empty: vec![false; n],
            transparent: vec![false; n],
            error: 0.0,
            mean_delta_e: 0.0,
            per_level,
            empty_blocks: 0,
        }
    }

    /// This selection with `levels` drawn instead (a streamed volume's blocks as held now,
    /// `stream::StreamedVolume::snapshot`): samples, blocks per level and error recomputed,
    /// the error under `errors` ([`level_errors`]).
    pub fn with_levels(
        &self,
        levels: Vec<u8>,
        mr: &MultiresVolume,
        layout: Interblock,
        errors: &[[f32; MAX_LEVELS]],
    ) -> Result<Selection> {
        let lay = mr.layout();
        if levels.len() != self.levels.len() || errors.len() != levels.len() {
            return Err(CoreError::InvalidParameter("levels of another selection".into()));
        }
        let mut per_level = [0usize; MAX_LEVELS];
        let mut error = 0f64;
        let mut samples = 0u64;
        for (b, &l) in levels.iter().enumerate() {
            let l = (l as usize).min(lay.levels - 1);
            samples += layout.slot_samples(lay.samples(l)) as u64;
            if !self.empty[b] {
                per_level[l] += 1;
                error += errors[b][l] as f64;
            }
        }
        let voxels = (lay.dims[0] * lay.dims[1] * lay.dims[2]) as f64;
        Ok(Selection { levels, samples, error, mean_delta_e: error / voxels, per_level, ..self.clone() })
    }

    /// Block `b`'s index flags: [`EMPTY_FLAG`], [`TRANSPARENT_FLAG`].
    pub fn flags(&self, b: usize) -> u32 {
        (if self.empty[b] { EMPTY_FLAG } else { 0 })
            | (if self.transparent[b] { TRANSPARENT_FLAG } else { 0 })
    }

    /// Atlas bytes.
    pub fn bytes(&self) -> u64 {
        self.samples * SAMPLE_BYTES
    }
}

/// CIELAB (D65) of an sRGB colour with components in [0, 1].
pub fn srgb_to_lab(c: [f32; 3]) -> [f32; 3] {
    let lin = c.map(|v| {
        let v = v.clamp(0.0, 1.0);
        if v <= 0.04045 {
            v / 12.92
        } else {
            ((v + 0.055) / 1.055).powf(2.4)
        }
    });
    let x = (0.4124 * lin[0] + 0.3576 * lin[1] + 0.1805 * lin[2]) / 0.95047;
    let y = 0.2126 * lin[0] + 0.7152 * lin[1] + 0.0722 * lin[2];
    let z = (0.0193 * lin[0] + 0.1192 * lin[1] + 0.9505 * lin[2]) / 1.08883;
    let f = |t: f32| if t > 0.008856 { t.cbrt() } else { 7.787 * t + 16.0 / 116.0 };
    let (fx, fy, fz) = (f(x), f(y), f(z));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// τ's opacity-weighted colour `α·rgb` in CIELAB per lookup-table entry.
pub fn lab_table(lut: &TfLut) -> Vec<[f32; 3]> {
    lut.rgba.iter().map(|e| srgb_to_lab([e[0] * e[3], e[1] * e[3], e[2] * e[3]])).collect()
}

/// Per block, the estimated error of each level under τ (step 1; `errors[b][l]`), and
/// whether τ leaves the block transparent.
pub fn level_errors(
    mr: &MultiresVolume,
    lut: &TfLut,
    lab: &[[f32; 3]],
) -> (Vec<[f32; MAX_LEVELS]>, Vec<bool>) {
    let top = mr.layout().levels - 1;
    let mut errors = Vec::with_capacity(mr.stats().len());
    let mut empty = Vec::with_capacity(mr.stats().len());
    for st in mr.stats() {
        let is_empty = !lut.any_opaque(st.range[0], st.range[1]);
        empty.push(is_empty);
        let mut e = [0f32; MAX_LEVELS];
        if !is_empty && st.rms[top] > 0.0 {
            let m = lab[lut.index(st.mean)];
            let mut sum = 0f32;
            for i in 0..HIST_BINS {
                let h = st.hist[i];
                if h == 0 {
                    continue;
                }
                let c = lab[lut.index(st.bin_center(i))];
                let d = [c[0] - m[0], c[1] - m[1], c[2] - m[2]];
                sum += h as f32 * (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            }
            for (e, rms) in e.iter_mut().zip(&st.rms).take(top + 1).skip(1) {
                *e = sum * rms / st.rms[top];
            }
        }
        errors.push(e);
    }
    (errors, empty)
}

/// An upgrade of `block` from `level` to `level − 1`, ordered by error removed per sample.
struct Upgrade {
    gain: f64,
    block: u32,
    level: u8,
}

impl PartialEq for Upgrade {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Upgrade {}
impl PartialOrd for Upgrade {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Upgrade {
    /// Larger gain first; among equal gains the lower block index (deterministic).
    fn cmp(&self, o: &Self) -> Ordering {
        self.gain.total_cmp(&o.gain).then(o.block.cmp(&self.block)).then(o.level.cmp(&self.level))
    }
}

/// Selects a level per block of `mr` under τ (`lut`) and `budget` for atlas `layout`
/// (step 2). Refuses a budget below one sample per block, the least any selection holds.
pub fn select(mr: &MultiresVolume, lut: &TfLut, budget: LodBudget, layout: Interblock) -> Result<Selection> {
    let lay = mr.layout();
    let top = lay.levels - 1;
    let lab = lab_table(lut);
    let (errors, transparent) = level_errors(mr, lut, &lab);
    // Empty: transparent with every neighbour transparent.
    let g = lay.grid.map(|n| n as i64);
    let empty: Vec<bool> = (0..transparent.len())
        .map(|b| {
            let c = lay.coords(b).map(|v| v as i64);
            transparent[b]
                && (0..27).all(|k| {
                    let n = [c[0] + k % 3 - 1, c[1] + (k / 3) % 3 - 1, c[2] + k / 9 - 1];
                    (0..3).any(|a| n[a] < 0 || n[a] >= g[a]) || transparent[lay.linear(n.map(|v| v as usize))]
                })
        })
        .collect();
    let slot = |l: usize| layout.slot_samples(lay.samples(l)) as u64;
    let n = errors.len();
    let budget_samples = budget.samples(lay.full_voxels());
    let base = n as u64 * slot(top);
    if budget_samples < base {
        return Err(CoreError::InvalidParameter(format!(
            "a level-of-detail budget of {} samples ({} bytes) is below the {base} samples every block \
             needs at its coarsest level",
            budget_samples,
            budget_samples * SAMPLE_BYTES
        )));
    }
    let mut levels = vec![top as u8; n];
    let mut samples = base;
    let gain = |b: usize, l: usize| (errors[b][l] - errors[b][l - 1]) as f64 / (slot(l - 1) - slot(l)) as f64;
    let mut heap: BinaryHeap<Upgrade> = (0..n)
        .filter(|&b| !empty[b] && top > 0)
        .map(|b| Upgrade { gain: gain(b, top), block: b as u32, level: top as u8 })
        .collect();
    while let Some(u) = heap.pop() {
        let (b, l) = (u.block as usize, u.level as usize);
        let extra = slot(l - 1) - slot(l);
        if samples + extra > budget_samples {
            break;
        }
        samples += extra;
        levels[b] = (l - 1) as u8;
        if l > 1 {
            heap.push(Upgrade { gain: gain(b, l - 1), block: u.block, level: u.level - 1 });
        }
    }
    let mut per_level = [0usize; MAX_LEVELS];
    let mut error = 0f64;
    for b in 0..n {
        if !empty[b] {
            per_level[levels[b] as usize] += 1;
            error += errors[b][levels[b] as usize] as f64;
        }
    }
    let voxels = (lay.dims[0] * lay.dims[1] * lay.dims[2]) as f64;
    Ok(Selection {
        empty_blocks: empty.iter().filter(|&&e| e).count(),
        levels,
        empty,
        transparent,
        samples,
        budget_samples,
        error,
        mean_delta_e: error / voxels,
        per_level,
    })
}
